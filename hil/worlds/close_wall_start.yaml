description: >-
  The start is 0.24 m from a long wall (robot centre 0.50 m from its surface) that the heading
  meets at 40 deg: the wall fills the near view, partly inside the Kinect's 0.5 m minimum range.
  The goal lies along the wall, 4 m on the acute-angle side (a right turn of 40 deg). Stall
  regression: the robot must turn and go, not rock in place.
robot: {x_m: 0, y_m: 0, theta_deg: 0}
obstacles:
  - wall: {x1_m: 4.184, y1_m: -2.793, x2_m: -1.945, y2_m: 2.35, thickness_m: 0.1}
goal: {x_m: 2.839, y_m: -2.839, radius_m: 0.4}
bounds: {x_min_m: -2, x_max_m: 4.5, y_min_m: -4.5, y_max_m: 2.5, walled: true}
time_limit_s: 60
