description: >-
  One 0.5 m box straight ahead at 2 m, centred on the path (the facing-obstacle case with
  xc close to 0: the turn direction is decided by noise or the latch), in a walled room.
robot: {x_m: 0.0, y_m: 0.0, theta_rad: 0.0}
obstacles:
  - box: {x_m: 2.0, y_m: 0.0, length_m: 0.5, width_m: 0.5, height_m: 0.5}
goal: {x_m: 4.5, y_m: 0.0, radius_m: 0.4}
bounds: {x_min_m: -1.0, x_max_m: 5.5, y_min_m: -2.0, y_max_m: 2.0, walled: true}
time_limit_s: 60
