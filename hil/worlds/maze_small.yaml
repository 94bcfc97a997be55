name: maze_small
description: A small maze (from cpsnav worlds generate --kind maze --seed 5 (attempt 0). 6 x 4 cell
  maze (1.30 m pitch, 1.20 m corridors), start and goal in opposite corners. Goal reachable, shortest
  collision-free path about 13.0 m for a 0.26 m disc.) Shipped as a fixed world.
robot: {x_m: 0.65, y_m: 0.65, theta_deg: 0.0}
goal: {x_m: 7.15, y_m: 4.55, radius_m: 0.4}
bounds: {x_min_m: 0.0, x_max_m: 7.8, y_min_m: 0.0, y_max_m: 5.2, walled: true}
time_limit_s: 130.0
obstacles:
  - {wall: {x1_m: 0.0, y1_m: 1.3, x2_m: 1.3, y2_m: 1.3, thickness_m: 0.1, height_m: 1.0}}
  - {wall: {x1_m: 2.6, y1_m: 0.0, x2_m: 2.6, y2_m: 1.3, thickness_m: 0.1, height_m: 1.0}}
  - {wall: {x1_m: 3.9, y1_m: 1.3, x2_m: 5.2, y2_m: 1.3, thickness_m: 0.1, height_m: 1.0}}
  - {wall: {x1_m: 5.2, y1_m: 1.3, x2_m: 6.5, y2_m: 1.3, thickness_m: 0.1, height_m: 1.0}}
  - {wall: {x1_m: 2.6, y1_m: 1.3, x2_m: 2.6, y2_m: 2.6, thickness_m: 0.1, height_m: 1.0}}
  - {wall: {x1_m: 1.3, y1_m: 2.6, x2_m: 2.6, y2_m: 2.6, thickness_m: 0.1, height_m: 1.0}}
  - {wall: {x1_m: 3.9, y1_m: 1.3, x2_m: 3.9, y2_m: 2.6, thickness_m: 0.1, height_m: 1.0}}
  - {wall: {x1_m: 2.6, y1_m: 2.6, x2_m: 3.9, y2_m: 2.6, thickness_m: 0.1, height_m: 1.0}}
  - {wall: {x1_m: 5.2, y1_m: 2.6, x2_m: 6.5, y2_m: 2.6, thickness_m: 0.1, height_m: 1.0}}
  - {wall: {x1_m: 1.3, y1_m: 2.6, x2_m: 1.3, y2_m: 3.9, thickness_m: 0.1, height_m: 1.0}}
  - {wall: {x1_m: 2.6, y1_m: 3.9, x2_m: 3.9, y2_m: 3.9, thickness_m: 0.1, height_m: 1.0}}
  - {wall: {x1_m: 5.2, y1_m: 2.6, x2_m: 5.2, y2_m: 3.9, thickness_m: 0.1, height_m: 1.0}}
  - {wall: {x1_m: 3.9, y1_m: 3.9, x2_m: 5.2, y2_m: 3.9, thickness_m: 0.1, height_m: 1.0}}
  - {wall: {x1_m: 6.5, y1_m: 2.6, x2_m: 6.5, y2_m: 3.9, thickness_m: 0.1, height_m: 1.0}}
  - {wall: {x1_m: 2.6, y1_m: 3.9, x2_m: 2.6, y2_m: 5.2, thickness_m: 0.1, height_m: 1.0}}
