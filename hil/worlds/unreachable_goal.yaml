description: >-
  The goal is inside a closed 1.6 x 1.6 m box room 4 m ahead: unreachable. The metrics count
  this run apart (no SPL, no stall); the robot should keep moving and not collide.
robot: {x_m: 0, y_m: 0, theta_deg: 0}
obstacles:
  - wall: {x1_m: 3.2, y1_m: -0.8, x2_m: 4.8, y2_m: -0.8}
  - wall: {x1_m: 4.8, y1_m: -0.8, x2_m: 4.8, y2_m: 0.8}
  - wall: {x1_m: 4.8, y1_m: 0.8, x2_m: 3.2, y2_m: 0.8}
  - wall: {x1_m: 3.2, y1_m: 0.8, x2_m: 3.2, y2_m: -0.8}
goal: {x_m: 4, y_m: 0, radius_m: 0.3}
bounds: {x_min_m: -1, x_max_m: 6, y_min_m: -2.5, y_max_m: 2.5, walled: true}
time_limit_s: 40
