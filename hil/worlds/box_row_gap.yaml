description: >-
  A row of 0.5 m boxes right across the room 3 m ahead with a single 0.9 m opening at the left
  (y 1.0-1.9 m); the goal is behind the row, straight ahead of the start.
robot: {x_m: 0, y_m: 0, theta_deg: 0}
obstacles:
  - box: {x_m: 3, y_m: -2.25, length_m: 0.5, width_m: 0.5, height_m: 0.7}
  - box: {x_m: 3, y_m: -1.75, length_m: 0.5, width_m: 0.5, height_m: 0.7}
  - box: {x_m: 3, y_m: -1.25, length_m: 0.5, width_m: 0.5, height_m: 0.7}
  - box: {x_m: 3, y_m: -0.75, length_m: 0.5, width_m: 0.5, height_m: 0.7}
  - box: {x_m: 3, y_m: -0.25, length_m: 0.5, width_m: 0.5, height_m: 0.7}
  - box: {x_m: 3, y_m: 0.25, length_m: 0.5, width_m: 0.5, height_m: 0.7}
  - box: {x_m: 3, y_m: 0.75, length_m: 0.5, width_m: 0.5, height_m: 0.7}
  - box: {x_m: 3, y_m: 2.15, length_m: 0.5, width_m: 0.5, height_m: 0.7}
  - box: {x_m: 3, y_m: 2.45, length_m: 0.5, width_m: 0.1, height_m: 0.7}
goal: {x_m: 5, y_m: 0, radius_m: 0.4}
bounds: {x_min_m: -1, x_max_m: 6.5, y_min_m: -2.5, y_max_m: 2.5, walled: true}
time_limit_s: 90
