description: >-
  A 1.5 m corridor ends 5 m ahead in a T junction (a wall across the end); the goal is 3 m down
  the right-hand branch, the left branch is a 3.75 m dead end.
robot: {x_m: 0, y_m: 0, theta_deg: 0}
obstacles:
  - wall: {x1_m: -1, y1_m: 0.75, x2_m: 5, y2_m: 0.75}
  - wall: {x1_m: -1, y1_m: -0.75, x2_m: 5, y2_m: -0.75}
  - wall: {x1_m: 6.7, y1_m: -4.5, x2_m: 6.7, y2_m: 4.5}
  - wall: {x1_m: 5, y1_m: 0.75, x2_m: 5, y2_m: 4.5}
  - wall: {x1_m: 5, y1_m: -0.75, x2_m: 5, y2_m: -4.5}
goal: {x_m: 5.8, y_m: -3, radius_m: 0.4}
bounds: {x_min_m: -1, x_max_m: 6.8, y_min_m: -4.5, y_max_m: 4.5, walled: true}
time_limit_s: 90
