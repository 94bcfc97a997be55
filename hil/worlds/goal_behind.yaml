description: >-
  The goal is 3 m behind the start and the robot faces a wall 1.5 m ahead: it must turn round
  (the camera sees nothing behind) and find the goal it cannot see at the start.
robot: {x_m: 0, y_m: 0, theta_deg: 0}
obstacles:
  - wall: {x1_m: 1.8, y1_m: -1.2, x2_m: 1.8, y2_m: 1.2}
goal: {x_m: -3, y_m: 0.5, radius_m: 0.4}
bounds: {x_min_m: -4, x_max_m: 2, y_min_m: -2, y_max_m: 2, walled: true}
time_limit_s: 60
