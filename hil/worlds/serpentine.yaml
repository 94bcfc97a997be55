description: >-
  Three walls across the room, 2 m apart, each with a 1.0 m gap at alternating ends (right,
  left, right): the robot must weave through a serpentine to reach the goal.
robot: {x_m: 0, y_m: 0, theta_deg: 0}
obstacles:
  - wall: {x1_m: 1.5, y1_m: 2.5, x2_m: 1.5, y2_m: -1.5}
  - wall: {x1_m: 3.5, y1_m: -2.5, x2_m: 3.5, y2_m: 1.5}
  - wall: {x1_m: 5.5, y1_m: 2.5, x2_m: 5.5, y2_m: -1.5}
goal: {x_m: 7, y_m: 0, radius_m: 0.4}
bounds: {x_min_m: -1, x_max_m: 8, y_min_m: -2.5, y_max_m: 2.5, walled: true}
time_limit_s: 150
