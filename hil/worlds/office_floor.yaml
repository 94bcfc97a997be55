name: office_floor
description: An office floor (from cpsnav worlds generate --kind office --seed 21 (attempt 0). 12.1
  x 8.2 m office, 8 rooms off a 1.83 m corridor, 0.9-1.1 m doors, desks and chairs (1.5 cm legs);
  start and goal in different rooms. Goal reachable, shortest collision-free path about 10.8 m for
  a 0.26 m disc.) Shipped as a fixed world.
robot: {x_m: 8.297, y_m: 6.584, theta_deg: 141.503}
goal: {x_m: 1.17, y_m: 1.7, radius_m: 0.4}
bounds: {x_min_m: 0.0, x_max_m: 12.124, y_min_m: 0.0, y_max_m: 8.212, walled: true}
time_limit_s: 110.0
obstacles:
  - {wall: {x1_m: 0.0, y1_m: 3.193, x2_m: 1.365, y2_m: 3.193, thickness_m: 0.1, height_m: 1.0}}
  - {wall: {x1_m: 2.287, y1_m: 3.193, x2_m: 2.634, y2_m: 3.193, thickness_m: 0.1, height_m: 1.0}}
  - {wall: {x1_m: 2.634, y1_m: 0.0, x2_m: 2.634, y2_m: 3.193, thickness_m: 0.1, height_m: 1.0}}
  - {box: {x_m: 0.94, y_m: 0.399, length_m: 1.138, width_m: 0.698, height_m: 1.8}}
  - {wall: {x1_m: 2.634, y1_m: 3.193, x2_m: 3.285, y2_m: 3.193, thickness_m: 0.1, height_m: 1.0}}
  - {wall: {x1_m: 4.229, y1_m: 3.193, x2_m: 6.08, y2_m: 3.193, thickness_m: 0.1, height_m: 1.0}}
  - {wall: {x1_m: 6.08, y1_m: 0.0, x2_m: 6.08, y2_m: 3.193, thickness_m: 0.1, height_m: 1.0}}
  - {box: {x_m: 3.297, y_m: 0.316, length_m: 1.125, width_m: 0.532, height_m: 1.8}}
  - {box: {x_m: 4.994, y_m: 0.321, length_m: 0.808, width_m: 0.542, height_m: 1.8}}
  - {cylinder: {x_m: 3.401, y_m: 1.964, radius_m: 0.015, height_m: 0.45}}
  - {cylinder: {x_m: 3.401, y_m: 2.364, radius_m: 0.015, height_m: 0.45}}
  - {cylinder: {x_m: 3.801, y_m: 1.964, radius_m: 0.015, height_m: 0.45}}
  - {cylinder: {x_m: 3.801, y_m: 2.364, radius_m: 0.015, height_m: 0.45}}
  - {wall: {x1_m: 6.08, y1_m: 3.193, x2_m: 8.141, y2_m: 3.193, thickness_m: 0.1, height_m: 1.0}}
  - {wall: {x1_m: 9.079, y1_m: 3.193, x2_m: 10.051, y2_m: 3.193, thickness_m: 0.1, height_m: 1.0}}
  - {wall: {x1_m: 10.051, y1_m: 0.0, x2_m: 10.051, y2_m: 3.193, thickness_m: 0.1, height_m: 1.0}}
  - {box: {x_m: 7.119, y_m: 0.28, length_m: 0.907, width_m: 0.461, height_m: 0.75}}
  - {wall: {x1_m: 10.051, y1_m: 3.193, x2_m: 10.358, y2_m: 3.193, thickness_m: 0.1, height_m: 1.0}}
  - {wall: {x1_m: 11.314, y1_m: 3.193, x2_m: 12.124, y2_m: 3.193, thickness_m: 0.1, height_m: 1.0}}
  - {wall: {x1_m: 0.0, y1_m: 5.019, x2_m: 1.576, y2_m: 5.019, thickness_m: 0.1, height_m: 1.0}}
  - {wall: {x1_m: 2.528, y1_m: 5.019, x2_m: 3.568, y2_m: 5.019, thickness_m: 0.1, height_m: 1.0}}
  - {wall: {x1_m: 3.568, y1_m: 5.019, x2_m: 3.568, y2_m: 8.212, thickness_m: 0.1, height_m: 1.0}}
  - {wall: {x1_m: 3.568, y1_m: 5.019, x2_m: 5.055, y2_m: 5.019, thickness_m: 0.1, height_m: 1.0}}
  - {wall: {x1_m: 6.149, y1_m: 5.019, x2_m: 6.938, y2_m: 5.019, thickness_m: 0.1, height_m: 1.0}}
  - {wall: {x1_m: 6.938, y1_m: 5.019, x2_m: 6.938, y2_m: 8.212, thickness_m: 0.1, height_m: 1.0}}
  - {wall: {x1_m: 6.938, y1_m: 5.019, x2_m: 8.653, y2_m: 5.019, thickness_m: 0.1, height_m: 1.0}}
  - {wall: {x1_m: 9.617, y1_m: 5.019, x2_m: 10.04, y2_m: 5.019, thickness_m: 0.1, height_m: 1.0}}
  - {wall: {x1_m: 10.04, y1_m: 5.019, x2_m: 10.04, y2_m: 8.212, thickness_m: 0.1, height_m: 1.0}}
  - {cylinder: {x_m: 7.44, y_m: 6.095, radius_m: 0.015, height_m: 0.45}}
  - {cylinder: {x_m: 7.44, y_m: 6.495, radius_m: 0.015, height_m: 0.45}}
  - {cylinder: {x_m: 7.84, y_m: 6.095, radius_m: 0.015, height_m: 0.45}}
  - {cylinder: {x_m: 7.84, y_m: 6.495, radius_m: 0.015, height_m: 0.45}}
  - {wall: {x1_m: 10.04, y1_m: 5.019, x2_m: 10.571, y2_m: 5.019, thickness_m: 0.1, height_m: 1.0}}
  - {wall: {x1_m: 11.647, y1_m: 5.019, x2_m: 12.124, y2_m: 5.019, thickness_m: 0.1, height_m: 1.0}}
  - {box: {x_m: 11.229, y_m: 7.905, length_m: 0.74, width_m: 0.514, height_m: 1.8}}
