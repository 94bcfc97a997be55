description: >-
  A 1.4 m wide corridor zig-zagging with four bends of about 53 deg (straight 2.8 m, then three
  2.5 m legs alternating left and right, then straight to the goal). The next leg is only
  visible after each bend.
robot: {x_m: 0, y_m: 0, theta_deg: 0}
obstacles:
  - wall: {x1_m: -0.8, y1_m: 0.75, x2_m: 1.625, y2_m: 0.75, thickness_m: 0.1}
  - wall: {x1_m: 1.625, y1_m: 0.75, x2_m: 3.5, y2_m: 3.25, thickness_m: 0.1}
  - wall: {x1_m: 3.5, y1_m: 3.25, x2_m: 5, y2_m: 1.25, thickness_m: 0.1}
  - wall: {x1_m: 5, y1_m: 1.25, x2_m: 6.125, y2_m: 2.75, thickness_m: 0.1}
  - wall: {x1_m: 6.125, y1_m: 2.75, x2_m: 9, y2_m: 2.75, thickness_m: 0.1}
  - wall: {x1_m: -0.8, y1_m: -0.75, x2_m: 2.375, y2_m: -0.75, thickness_m: 0.1}
  - wall: {x1_m: 2.375, y1_m: -0.75, x2_m: 3.5, y2_m: 0.75, thickness_m: 0.1}
  - wall: {x1_m: 3.5, y1_m: 0.75, x2_m: 5, y2_m: -1.25, thickness_m: 0.1}
  - wall: {x1_m: 5, y1_m: -1.25, x2_m: 6.875, y2_m: 1.25, thickness_m: 0.1}
  - wall: {x1_m: 6.875, y1_m: 1.25, x2_m: 9, y2_m: 1.25, thickness_m: 0.1}
goal: {x_m: 8.3, y_m: 2, radius_m: 0.4}
bounds: {x_min_m: -1, x_max_m: 9.2, y_min_m: -1.2, y_max_m: 3.2, walled: false}
time_limit_s: 120
