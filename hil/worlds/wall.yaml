description: >-
  Fig. 11 infinite wall (paper Sec. IV, docs/paper.md §6.2): a straight wall 60 m long at
  perpendicular distance x_rel = 5 m ahead of the robot, robot heading 2 deg off the wall normal
  (counter-clockwise). The wall is far longer than the 4.5 m sensor range, so it looks infinite.
  The run ends on collision or after the time limit (the paper's run lasts about 20 s).
robot: {x_m: 0.0, y_m: 0.0, theta_deg: 2.0}
obstacles:
  - wall: {x1_m: 5.05, y1_m: -30.0, x2_m: 5.05, y2_m: 30.0, thickness_m: 0.1, height_m: 2.0}
bounds: {x_min_m: -3.0, x_max_m: 5.0, y_min_m: -30.0, y_max_m: 30.0}
time_limit_s: 60
