description: >-
  The start faces into a room corner at 45 deg with 0.35 m between the robot and each wall (the
  corner is inside the 0.5 m blind range); the goal is 3.6 m away behind the robot, across the
  room.
robot: {x_m: 0, y_m: 0, theta_deg: 45}
obstacles:
goal: {x_m: -3, y_m: -2, radius_m: 0.4}
bounds: {x_min_m: -4.5, x_max_m: 0.61, y_min_m: -3, y_max_m: 0.61, walled: true}
time_limit_s: 60
