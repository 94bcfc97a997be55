description: >-
  A U-shaped dead end: a 1.5 m wide bay closed 3.5 m ahead. The robot starts inside facing the
  closed end and must turn around to leave through the open side behind it.
robot: {x_m: 0.0, y_m: 0.0, theta_rad: 0.0}
obstacles:
  - wall: {x1_m: -0.5, y1_m: 0.8, x2_m: 3.55, y2_m: 0.8}
  - wall: {x1_m: -0.5, y1_m: -0.8, x2_m: 3.55, y2_m: -0.8}
  - wall: {x1_m: 3.55, y1_m: -0.8, x2_m: 3.55, y2_m: 0.8}
goal: {x_m: -2.5, y_m: 0.0, radius_m: 0.5}
bounds: {x_min_m: -4.0, x_max_m: 4.5, y_min_m: -2.5, y_max_m: 2.5, walled: true}
time_limit_s: 90
