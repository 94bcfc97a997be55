description: >-
  An L-shaped corridor 1.6 m wide: 5 m straight ahead, then a left turn and 4 m up to the goal.
robot: {x_m: 0.0, y_m: 0.0, theta_rad: 0.0}
obstacles:
  - wall: {x1_m: -1.0, y1_m: -0.8, x2_m: 5.8, y2_m: -0.8}
  - wall: {x1_m: 5.8, y1_m: -0.8, x2_m: 5.8, y2_m: 5.0}
  - wall: {x1_m: -1.0, y1_m: 0.8, x2_m: 4.2, y2_m: 0.8}
  - wall: {x1_m: 4.2, y1_m: 0.8, x2_m: 4.2, y2_m: 5.0}
  - wall: {x1_m: -1.0, y1_m: -0.8, x2_m: -1.0, y2_m: 0.8}
goal: {x_m: 5.0, y_m: 4.3, radius_m: 0.4}
bounds: {x_min_m: -1.0, x_max_m: 5.8, y_min_m: -0.8, y_max_m: 5.0}
time_limit_s: 90
