name: clutter_field
description: A seeded clutter field (from cpsnav worlds generate --kind clutter --seed 11 (attempt
  0). 7.4 x 6.0 m walled room, 18 boxes and cylinders (2-25 cm posts included, heights 0.12-1.2 m).
  Goal reachable, shortest collision-free path about 6.9 m for a 0.26 m disc.) Shipped as a fixed
  world so it can be compared run to run; the suite's fresh generated worlds are separate.
robot: {x_m: 0.6, y_m: 3.446, theta_deg: -22.49}
goal: {x_m: 6.686, y_m: 0.926, radius_m: 0.4}
bounds: {x_min_m: 0.0, x_max_m: 7.386, y_min_m: 0.0, y_max_m: 5.999, walled: true}
time_limit_s: 70.0
obstacles:
  - {cylinder: {x_m: 1.233, y_m: 5.397, radius_m: 0.25, height_m: 0.12}}
  - {box: {x_m: 4.544, y_m: 2.266, length_m: 0.393, width_m: 0.269, yaw_deg: 51.847, height_m: 0.9}}
  - {box: {x_m: 4.883, y_m: 3.069, length_m: 0.887, width_m: 0.302, yaw_deg: 9.671, height_m: 1.2}}
  - {cylinder: {x_m: 3.578, y_m: 2.178, radius_m: 0.15, height_m: 0.9}}
  - {box: {x_m: 3.463, y_m: 1.752, length_m: 0.501, width_m: 0.274, yaw_deg: 31.205, height_m: 0.12}}
  - {cylinder: {x_m: 1.613, y_m: 5.247, radius_m: 0.05, height_m: 0.3}}
  - {box: {x_m: 2.615, y_m: 2.825, length_m: 0.438, width_m: 0.208, yaw_deg: -61.232, height_m: 1.2}}
  - {cylinder: {x_m: 7.161, y_m: 2.774, radius_m: 0.02, height_m: 0.9}}
  - {cylinder: {x_m: 6.109, y_m: 3.491, radius_m: 0.02, height_m: 0.6}}
  - {box: {x_m: 1.406, y_m: 0.338, length_m: 0.289, width_m: 0.57, yaw_deg: -54.782, height_m: 1.2}}
  - {cylinder: {x_m: 5.824, y_m: 1.265, radius_m: 0.05, height_m: 0.12}}
  - {cylinder: {x_m: 5.279, y_m: 2.961, radius_m: 0.05, height_m: 1.2}}
  - {cylinder: {x_m: 2.003, y_m: 5.677, radius_m: 0.1, height_m: 1.2}}
  - {cylinder: {x_m: 2.396, y_m: 4.379, radius_m: 0.1, height_m: 0.12}}
  - {box: {x_m: 1.912, y_m: 4.932, length_m: 0.663, width_m: 0.546, yaw_deg: 50.59, height_m: 0.9}}
  - {box: {x_m: 4.574, y_m: 1.004, length_m: 0.826, width_m: 0.58, yaw_deg: -83.627, height_m: 0.6}}
  - {cylinder: {x_m: 2.711, y_m: 1.113, radius_m: 0.05, height_m: 1.2}}
  - {box: {x_m: 2.695, y_m: 0.541, length_m: 0.312, width_m: 0.449, yaw_deg: -75.839, height_m: 1.2}}
