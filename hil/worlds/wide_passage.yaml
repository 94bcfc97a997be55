description: >-
  A wall across the room 3 m ahead with a 1.2 m gap on the path, wide enough for the robot
  (0.425 m) with margin: the open-space law (3) should carry it through to the goal.
robot: {x_m: 0.0, y_m: 0.1, theta_rad: 0.0}
obstacles:
  - wall: {x1_m: 3.05, y1_m: -2.0, x2_m: 3.05, y2_m: -0.65}
  - wall: {x1_m: 3.05, y1_m: 0.65, x2_m: 3.05, y2_m: 2.0}
goal: {x_m: 4.5, y_m: 0.0, radius_m: 0.4}
bounds: {x_min_m: -1.0, x_max_m: 5.5, y_min_m: -2.0, y_max_m: 2.0, walled: true}
time_limit_s: 60
