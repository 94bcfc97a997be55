description: >-
  A wall across the room with a 0.75 m opening (free width) 0.6 m right of the start line:
  passable by the 0.52 m disc with 0.115 m to spare each side, narrower than the guidance's
  0.425 m + 2 x 0.15 m passage test.
robot: {x_m: 0, y_m: 0, theta_deg: 0}
obstacles:
  - wall: {x1_m: 3, y1_m: 2.5, x2_m: 3, y2_m: -0.175}
  - wall: {x1_m: 3, y1_m: -1.025, x2_m: 3, y2_m: -2.5}
goal: {x_m: 5, y_m: 0, radius_m: 0.4}
bounds: {x_min_m: -1, x_max_m: 6.5, y_min_m: -2.5, y_max_m: 2.5, walled: true}
time_limit_s: 90
