description: >-
  Two walls converge from 3.6 m apart at x = 1 m to a 0.9 m opening at x = 4 m (free width
  between the wall faces); beyond it a room with the goal. The walls are seen obliquely and the
  opening narrows into the 'narrow' regime near the end.
robot: {x_m: 0, y_m: 0, theta_deg: 0}
obstacles:
  - wall: {x1_m: 1, y1_m: 1.8, x2_m: 4, y2_m: 0.5}
  - wall: {x1_m: 1, y1_m: -1.8, x2_m: 4, y2_m: -0.5}
  - wall: {x1_m: 4, y1_m: 0.5, x2_m: 4, y2_m: 2.5}
  - wall: {x1_m: 4, y1_m: -0.5, x2_m: 4, y2_m: -2.5}
goal: {x_m: 6, y_m: -0.5, radius_m: 0.4}
bounds: {x_min_m: -1, x_max_m: 7.5, y_min_m: -2.5, y_max_m: 2.5, walled: true}
time_limit_s: 90
