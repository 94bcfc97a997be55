description: >-
  A 9 x 6 m hall with twelve 0.45 m square pillars in four rows, alternate rows offset by 0.5 m;
  the goal is in the far corner, so the robot crosses the hall diagonally between pillars.
robot: {x_m: -0.5, y_m: -2.5, theta_deg: 20}
obstacles:
  - box: {x_m: 1, y_m: -2, length_m: 0.45, width_m: 0.45, height_m: 2.5}
  - box: {x_m: 1, y_m: 0, length_m: 0.45, width_m: 0.45, height_m: 2.5}
  - box: {x_m: 1, y_m: 2, length_m: 0.45, width_m: 0.45, height_m: 2.5}
  - box: {x_m: 3, y_m: -1.5, length_m: 0.45, width_m: 0.45, height_m: 2.5}
  - box: {x_m: 3, y_m: 0.5, length_m: 0.45, width_m: 0.45, height_m: 2.5}
  - box: {x_m: 3, y_m: 2.5, length_m: 0.45, width_m: 0.45, height_m: 2.5}
  - box: {x_m: 5, y_m: -2, length_m: 0.45, width_m: 0.45, height_m: 2.5}
  - box: {x_m: 5, y_m: 0, length_m: 0.45, width_m: 0.45, height_m: 2.5}
  - box: {x_m: 5, y_m: 2, length_m: 0.45, width_m: 0.45, height_m: 2.5}
  - box: {x_m: 7, y_m: -1.5, length_m: 0.45, width_m: 0.45, height_m: 2.5}
  - box: {x_m: 7, y_m: 0.5, length_m: 0.45, width_m: 0.45, height_m: 2.5}
  - box: {x_m: 7, y_m: 2.5, length_m: 0.45, width_m: 0.45, height_m: 2.5}
goal: {x_m: 8, y_m: 2.3, radius_m: 0.4}
bounds: {x_min_m: -1, x_max_m: 8.5, y_min_m: -3, y_max_m: 3, walled: true}
time_limit_s: 120
