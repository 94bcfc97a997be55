description: >-
  A straight corridor 1.6 m wide and 10 m long, open at the far end onto the goal area; the
  robot starts 0.2 m off the centre line heading 5 deg towards the left wall.
robot: {x_m: 0.0, y_m: -0.2, theta_deg: 5.0}
obstacles:
  - wall: {x1_m: -1.0, y1_m: 0.85, x2_m: 10.0, y2_m: 0.85}
  - wall: {x1_m: -1.0, y1_m: -0.85, x2_m: 10.0, y2_m: -0.85}
  - wall: {x1_m: -1.0, y1_m: -0.85, x2_m: -1.0, y2_m: 0.85}
goal: {x_m: 11.0, y_m: 0.0, radius_m: 0.5}
bounds: {x_min_m: -1.0, x_max_m: 12.0, y_min_m: -3.0, y_max_m: 3.0, walled: true}
time_limit_s: 90
