description: >-
  Thin posts (radius 0.06-0.12 m, 1.2 m tall) on a jittered grid with about 1.2 m spacing
  between the start and the goal: the depth image holds many narrow obstacles and gaps.
robot: {x_m: 0.0, y_m: 0.0, theta_rad: 0.0}
obstacles:
  - cylinder: {x_m: 1.5, y_m: -1.1, radius_m: 0.08, height_m: 1.2}
  - cylinder: {x_m: 1.6, y_m: 0.15, radius_m: 0.10, height_m: 1.2}
  - cylinder: {x_m: 1.4, y_m: 1.3, radius_m: 0.06, height_m: 1.2}
  - cylinder: {x_m: 2.7, y_m: -0.5, radius_m: 0.12, height_m: 1.2}
  - cylinder: {x_m: 2.8, y_m: 0.8, radius_m: 0.08, height_m: 1.2}
  - cylinder: {x_m: 2.6, y_m: -1.7, radius_m: 0.10, height_m: 1.2}
  - cylinder: {x_m: 2.9, y_m: 1.9, radius_m: 0.07, height_m: 1.2}
  - cylinder: {x_m: 3.9, y_m: -1.1, radius_m: 0.09, height_m: 1.2}
  - cylinder: {x_m: 4.0, y_m: 0.2, radius_m: 0.11, height_m: 1.2}
  - cylinder: {x_m: 4.1, y_m: 1.4, radius_m: 0.08, height_m: 1.2}
  - cylinder: {x_m: 5.2, y_m: -0.4, radius_m: 0.10, height_m: 1.2}
  - cylinder: {x_m: 5.1, y_m: 0.9, radius_m: 0.06, height_m: 1.2}
  - cylinder: {x_m: 5.3, y_m: -1.8, radius_m: 0.12, height_m: 1.2}
  - cylinder: {x_m: 5.0, y_m: 2.0, radius_m: 0.09, height_m: 1.2}
goal: {x_m: 6.5, y_m: 0.0, radius_m: 0.5}
bounds: {x_min_m: -1.0, x_max_m: 7.5, y_min_m: -2.5, y_max_m: 2.5, walled: true}
time_limit_s: 120
