description: >-
  A wall across the room 3 m ahead with a 0.45 m gap on the path: narrower than the robot
  (0.425 m wide, 0.52 m disc) plus a margin, so the guidance must not try to pass; the far side
  is unreachable and the robot has to turn away.
robot: {x_m: 0.0, y_m: 0.0, theta_rad: 0.0}
obstacles:
  - wall: {x1_m: 3.05, y1_m: -2.0, x2_m: 3.05, y2_m: -0.275}
  - wall: {x1_m: 3.05, y1_m: 0.275, x2_m: 3.05, y2_m: 2.0}
goal: {x_m: 4.5, y_m: 0.0, radius_m: 0.4}
bounds: {x_min_m: -1.0, x_max_m: 5.5, y_min_m: -2.0, y_max_m: 2.0, walled: true}
time_limit_s: 60
