description: >-
  Four boxes alternating right/left of the straight path every 1.5 m, each overlapping the path
  by about 0.25 m, so the robot has to weave.
robot: {x_m: 0.0, y_m: 0.0, theta_rad: 0.0}
obstacles:
  - box: {x_m: 1.5, y_m: -0.35, length_m: 0.3, width_m: 1.2, height_m: 0.6}
  - box: {x_m: 3.0, y_m: 0.35, length_m: 0.3, width_m: 1.2, height_m: 0.6}
  - box: {x_m: 4.5, y_m: -0.35, length_m: 0.3, width_m: 1.2, height_m: 0.6}
  - box: {x_m: 6.0, y_m: 0.35, length_m: 0.3, width_m: 1.2, height_m: 0.6}
goal: {x_m: 7.5, y_m: 0.0, radius_m: 0.5}
bounds: {x_min_m: -1.0, x_max_m: 8.5, y_min_m: -2.0, y_max_m: 2.0, walled: true}
time_limit_s: 120
