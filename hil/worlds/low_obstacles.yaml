description: >-
  Low obstacles below the camera (0.12-0.25 m): a kerb-like box across part of the path and a
  low stool, seen partly from above (their top faces); tests segmentation of small height steps.
robot: {x_m: 0.0, y_m: 0.0, theta_rad: 0.0}
obstacles:
  - box: {x_m: 2.0, y_m: 0.3, length_m: 0.3, width_m: 1.0, height_m: 0.12}
  - cylinder: {x_m: 3.3, y_m: -0.3, radius_m: 0.2, height_m: 0.25}
goal: {x_m: 4.5, y_m: 0.0, radius_m: 0.4}
bounds: {x_min_m: -1.0, x_max_m: 5.5, y_min_m: -2.0, y_max_m: 2.0, walled: true}
time_limit_s: 60
