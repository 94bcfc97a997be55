description: >-
  Three thin (3 cm) partitions, 2.2-2.6 m long, at 30 deg to the start heading, staggered left
  and right across the path: seen almost edge-on at first, they show few pixels and the free way
  winds between them.
robot: {x_m: 0, y_m: 0, theta_deg: 0}
obstacles:
  - wall: {x1_m: 0.674, y1_m: -1.35, x2_m: 2.926, y2_m: -0.05, thickness_m: 0.03, height_m: 1.5}
  - wall: {x1_m: 2.561, y1_m: 0.3, x2_m: 4.639, y2_m: 1.5, thickness_m: 0.03, height_m: 1.5}
  - wall: {x1_m: 4.047, y1_m: -1.35, x2_m: 5.953, y2_m: -0.25, thickness_m: 0.03, height_m: 1.5}
goal: {x_m: 6.5, y_m: 0, radius_m: 0.4}
bounds: {x_min_m: -1, x_max_m: 7.5, y_min_m: -2.5, y_max_m: 2.5, walled: true}
time_limit_s: 120
