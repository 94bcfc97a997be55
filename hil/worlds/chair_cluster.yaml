description: >-
  Seven chairs, each only four 1.5-2 cm legs 0.4 m apart, scattered between the start and the
  goal at different angles: a chair is impassable but shows as four thin lines.
robot: {x_m: 0, y_m: 0, theta_deg: 0}
obstacles:
  - cylinder: {x_m: 1.668, y_m: -0.05, radius_m: 0.015, height_m: 0.45}
  - cylinder: {x_m: 2.05, y_m: 0.068, radius_m: 0.015, height_m: 0.45}
  - cylinder: {x_m: 1.932, y_m: 0.45, radius_m: 0.015, height_m: 0.45}
  - cylinder: {x_m: 1.55, y_m: 0.332, radius_m: 0.015, height_m: 0.45}
  - cylinder: {x_m: 2.204, y_m: -1.383, radius_m: 0.02, height_m: 0.45}
  - cylinder: {x_m: 2.483, y_m: -1.096, radius_m: 0.02, height_m: 0.45}
  - cylinder: {x_m: 2.196, y_m: -0.817, radius_m: 0.02, height_m: 0.45}
  - cylinder: {x_m: 1.917, y_m: -1.104, radius_m: 0.02, height_m: 0.45}
  - cylinder: {x_m: 2.938, y_m: 0.794, radius_m: 0.015, height_m: 0.45}
  - cylinder: {x_m: 3.306, y_m: 0.638, radius_m: 0.015, height_m: 0.45}
  - cylinder: {x_m: 3.462, y_m: 1.006, radius_m: 0.015, height_m: 0.45}
  - cylinder: {x_m: 3.094, y_m: 1.162, radius_m: 0.015, height_m: 0.45}
  - cylinder: {x_m: 3.421, y_m: -0.619, radius_m: 0.018, height_m: 0.45}
  - cylinder: {x_m: 3.819, y_m: -0.579, radius_m: 0.018, height_m: 0.45}
  - cylinder: {x_m: 3.779, y_m: -0.181, radius_m: 0.018, height_m: 0.45}
  - cylinder: {x_m: 3.381, y_m: -0.221, radius_m: 0.018, height_m: 0.45}
  - cylinder: {x_m: 4.86, y_m: 0.024, radius_m: 0.015, height_m: 0.45}
  - cylinder: {x_m: 5.076, y_m: 0.36, radius_m: 0.015, height_m: 0.45}
  - cylinder: {x_m: 4.74, y_m: 0.576, radius_m: 0.015, height_m: 0.45}
  - cylinder: {x_m: 4.524, y_m: 0.24, radius_m: 0.015, height_m: 0.45}
  - cylinder: {x_m: 2.82, y_m: 1.729, radius_m: 0.015, height_m: 0.45}
  - cylinder: {x_m: 3.171, y_m: 1.92, radius_m: 0.015, height_m: 0.45}
  - cylinder: {x_m: 2.98, y_m: 2.271, radius_m: 0.015, height_m: 0.45}
  - cylinder: {x_m: 2.629, y_m: 2.08, radius_m: 0.015, height_m: 0.45}
  - cylinder: {x_m: 4.8, y_m: -1.7, radius_m: 0.015, height_m: 0.45}
  - cylinder: {x_m: 5.2, y_m: -1.7, radius_m: 0.015, height_m: 0.45}
  - cylinder: {x_m: 5.2, y_m: -1.3, radius_m: 0.015, height_m: 0.45}
  - cylinder: {x_m: 4.8, y_m: -1.3, radius_m: 0.015, height_m: 0.45}
goal: {x_m: 6.2, y_m: 0, radius_m: 0.4}
bounds: {x_min_m: -1, x_max_m: 7, y_min_m: -2.5, y_max_m: 2.5, walled: true}
time_limit_s: 90
