description: >-
  Three 4 m shelving rows (0.6 m deep, 2 m tall) with 1.2 m aisles; the start is at the head of
  one aisle and the goal at the far end of the next aisle over.
robot: {x_m: 0.3, y_m: 0, theta_deg: 0}
obstacles:
  - box: {x_m: 3, y_m: -2.1, length_m: 4, width_m: 0.6, height_m: 2}
  - box: {x_m: 3, y_m: -0.3, length_m: 4, width_m: 0.6, height_m: 2}
  - box: {x_m: 3, y_m: 1.5, length_m: 4, width_m: 0.6, height_m: 2}
goal: {x_m: 5.7, y_m: 1.1, radius_m: 0.4}
bounds: {x_min_m: -1, x_max_m: 7, y_min_m: -3.5, y_max_m: 3.5, walled: true}
time_limit_s: 90
