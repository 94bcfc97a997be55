description: >-
  A U-shaped trap (2 m wide, 1.4 m deep, open towards the start) straight ahead between the
  start and the goal. Driving straight at the goal leads into the U; the robot has to leave it
  and go round an arm.
robot: {x_m: 0, y_m: 0, theta_deg: 0}
obstacles:
  - wall: {x1_m: 3.2, y1_m: -1, x2_m: 3.2, y2_m: 1}
  - wall: {x1_m: 1.8, y1_m: 1, x2_m: 3.2, y2_m: 1}
  - wall: {x1_m: 1.8, y1_m: -1, x2_m: 3.2, y2_m: -1}
goal: {x_m: 5.5, y_m: 0, radius_m: 0.4}
bounds: {x_min_m: -1, x_max_m: 7, y_min_m: -3, y_max_m: 3, walled: true}
time_limit_s: 120
