description: >-
  The goal is inside a ring of 17 posts (r 0.1 m, 1.3 m ring radius, 0.2 m gaps) with a single
  1.3 m gap on the far side from the start; the robot must go round the ring to the gap.
robot: {x_m: 0, y_m: 0, theta_deg: 0}
obstacles:
  - cylinder: {x_m: 5.052, y_m: 0.764, radius_m: 0.1}
  - cylinder: {x_m: 4.764, y_m: 1.052, radius_m: 0.1}
  - cylinder: {x_m: 4.402, y_m: 1.236, radius_m: 0.1}
  - cylinder: {x_m: 4, y_m: 1.3, radius_m: 0.1}
  - cylinder: {x_m: 3.598, y_m: 1.236, radius_m: 0.1}
  - cylinder: {x_m: 3.236, y_m: 1.052, radius_m: 0.1}
  - cylinder: {x_m: 2.948, y_m: 0.764, radius_m: 0.1}
  - cylinder: {x_m: 2.764, y_m: 0.402, radius_m: 0.1}
  - cylinder: {x_m: 2.7, y_m: 0, radius_m: 0.1}
  - cylinder: {x_m: 2.764, y_m: -0.402, radius_m: 0.1}
  - cylinder: {x_m: 2.948, y_m: -0.764, radius_m: 0.1}
  - cylinder: {x_m: 3.236, y_m: -1.052, radius_m: 0.1}
  - cylinder: {x_m: 3.598, y_m: -1.236, radius_m: 0.1}
  - cylinder: {x_m: 4, y_m: -1.3, radius_m: 0.1}
  - cylinder: {x_m: 4.402, y_m: -1.236, radius_m: 0.1}
  - cylinder: {x_m: 4.764, y_m: -1.052, radius_m: 0.1}
  - cylinder: {x_m: 5.052, y_m: -0.764, radius_m: 0.1}
goal: {x_m: 4, y_m: 0, radius_m: 0.4}
bounds: {x_min_m: -1, x_max_m: 7, y_min_m: -3, y_max_m: 3, walled: true}
time_limit_s: 120
