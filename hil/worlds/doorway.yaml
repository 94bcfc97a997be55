description: >-
  Two rooms joined by a 0.9 m doorway that is offset 1 m to the left of the start line; the
  robot must find and pass the door to reach the goal in the second room.
robot: {x_m: 0.0, y_m: 0.0, theta_rad: 0.0}
obstacles:
  - wall: {x1_m: 3.0, y1_m: -2.5, x2_m: 3.0, y2_m: 0.5}
  - wall: {x1_m: 3.0, y1_m: 1.5, x2_m: 3.0, y2_m: 2.5}
goal: {x_m: 5.5, y_m: 0.5, radius_m: 0.5}
bounds: {x_min_m: -1.0, x_max_m: 7.0, y_min_m: -2.5, y_max_m: 2.5, walled: true}
time_limit_s: 90
