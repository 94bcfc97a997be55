description: >-
  Default scenario, after the paper's two-obstacle experiment (Sec. VIII-A, Fig. 17). The paper
  gives no layout; Fig. 17(a) shows a path of about 1.5 m over about 8 s that swerves around two
  obstacles. Here: a 0.4 m box 1.6 m ahead, slightly right of the path (the robot turns left),
  and a second box 2.9 m ahead on the left (the robot turns back right), in a walled 7 x 4 m room.
robot: {x_m: 0.0, y_m: 0.0, theta_rad: 0.0}
obstacles:
  - box: {x_m: 1.6, y_m: -0.15, length_m: 0.4, width_m: 0.4, height_m: 0.5}
  - box: {x_m: 2.9, y_m: 0.55, length_m: 0.4, width_m: 0.4, height_m: 0.5}
goal: {x_m: 5.0, y_m: 0.0, radius_m: 0.4}
bounds: {x_min_m: -1.0, x_max_m: 6.0, y_min_m: -2.0, y_max_m: 2.0, walled: true}
time_limit_s: 60
