description: >-
  The infinite wall met at 30 deg: a 60 m wall 2 m ahead, robot heading 30 deg off the wall
  normal (the regime where the finite-range centroid has its sliding equilibrium, docs/paper.md §5.3).
robot: {x_m: 0.0, y_m: 0.0, theta_deg: 30.0}
obstacles:
  - wall: {x1_m: 2.05, y1_m: -30.0, x2_m: 2.05, y2_m: 30.0, thickness_m: 0.1, height_m: 2.0}
bounds: {x_min_m: -3.0, x_max_m: 2.0, y_min_m: -30.0, y_max_m: 30.0}
time_limit_s: 60
