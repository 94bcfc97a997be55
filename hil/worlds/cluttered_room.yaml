description: >-
  A walled 8 x 6 m room with nine obstacles of mixed shape, size, height and orientation,
  including a low box the camera sees from above.
robot: {x_m: 0.0, y_m: 0.0, theta_rad: 0.0}
obstacles:
  - box: {x_m: 1.8, y_m: 0.3, length_m: 0.5, width_m: 0.4, height_m: 0.6}
  - box: {x_m: 3.0, y_m: -1.2, length_m: 0.8, width_m: 0.4, yaw_deg: 30, height_m: 0.8}
  - box: {x_m: 4.2, y_m: 1.0, length_m: 0.6, width_m: 0.6, yaw_deg: 45, height_m: 0.5}
  - box: {x_m: 2.6, y_m: 1.9, length_m: 1.2, width_m: 0.5, height_m: 0.75}
  - box: {x_m: 5.6, y_m: -0.6, length_m: 0.4, width_m: 1.0, yaw_deg: -15, height_m: 0.2}
  - cylinder: {x_m: 3.4, y_m: 0.2, radius_m: 0.2, height_m: 0.9}
  - cylinder: {x_m: 1.2, y_m: -1.6, radius_m: 0.25, height_m: 0.7}
  - cylinder: {x_m: 5.0, y_m: 2.2, radius_m: 0.15, height_m: 1.2}
  - cylinder: {x_m: 6.4, y_m: 1.0, radius_m: 0.3, height_m: 0.4}
goal: {x_m: 6.3, y_m: -2.2, radius_m: 0.4}
bounds: {x_min_m: -1.0, x_max_m: 7.0, y_min_m: -3.0, y_max_m: 3.0, walled: true}
time_limit_s: 120
