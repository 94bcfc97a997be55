description: >-
  The floor and nothing else: ground-plane calibration (the paper's D_g) and free driving. No
  walls; a run ends when the robot leaves the bounds or at the time limit.
robot: {x_m: 0.0, y_m: 0.0, theta_rad: 0.0}
bounds: {x_min_m: -5.0, x_max_m: 10.0, y_min_m: -5.0, y_max_m: 5.0}
time_limit_s: 30
