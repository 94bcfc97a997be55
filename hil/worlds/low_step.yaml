description: >-
  An 8 cm step (a 0.3 m deep kerb, 8 cm high) right across the room 2 m ahead, with a 1.0 m free
  gap at the left end only (y 1.0-2.0 m). All obstacles are solid in the simulation: the robot
  must not drive over the step but see it below the camera and use the gap.
robot: {x_m: 0, y_m: 0, theta_deg: 0}
obstacles:
  - box: {x_m: 2, y_m: -0.5, length_m: 0.3, width_m: 3, height_m: 0.08}
goal: {x_m: 4, y_m: 0, radius_m: 0.4}
bounds: {x_min_m: -1, x_max_m: 5.5, y_min_m: -2, y_max_m: 2, walled: true}
time_limit_s: 90
