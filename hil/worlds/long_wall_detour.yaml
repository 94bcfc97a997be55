description: >-
  A 5.5 m wall across the path 2.5 m ahead; the only way past is round its left end, 1.8 m to
  the side of the start line, and the goal is straight ahead behind the wall.
robot: {x_m: 0, y_m: 0, theta_deg: 0}
obstacles:
  - wall: {x1_m: 2.5, y1_m: -4, x2_m: 2.5, y2_m: 1.8}
goal: {x_m: 5, y_m: 0, radius_m: 0.4}
bounds: {x_min_m: -1, x_max_m: 6.5, y_min_m: -4, y_max_m: 4, walled: true}
time_limit_s: 90
