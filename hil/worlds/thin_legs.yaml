description: >-
  A table (four legs of 2 cm radius, 1.2 x 0.8 m apart) with a chair either side and two more
  chairs beyond it (legs of 1.5-1.75 cm radius, 0.4 m apart: impassable). Only the legs are
  modelled (prisms from the floor): the way to the goal is between the table legs or round the
  chairs. Thin legs return few depth pixels and are easily lost to noise and the guard's
  sampling.
robot: {x_m: 0, y_m: 0, theta_deg: 0}
obstacles:
  - cylinder: {x_m: 1.4, y_m: -0.4, radius_m: 0.02, height_m: 0.75}
  - cylinder: {x_m: 1.4, y_m: 0.4, radius_m: 0.02, height_m: 0.75}
  - cylinder: {x_m: 2.6, y_m: -0.4, radius_m: 0.02, height_m: 0.75}
  - cylinder: {x_m: 2.6, y_m: 0.4, radius_m: 0.02, height_m: 0.75}
  - cylinder: {x_m: 1.8, y_m: 0.85, radius_m: 0.015, height_m: 0.45}
  - cylinder: {x_m: 1.8, y_m: 1.25, radius_m: 0.015, height_m: 0.45}
  - cylinder: {x_m: 2.2, y_m: 0.85, radius_m: 0.015, height_m: 0.45}
  - cylinder: {x_m: 2.2, y_m: 1.25, radius_m: 0.015, height_m: 0.45}
  - cylinder: {x_m: 1.8, y_m: -1.25, radius_m: 0.015, height_m: 0.45}
  - cylinder: {x_m: 1.8, y_m: -0.85, radius_m: 0.015, height_m: 0.45}
  - cylinder: {x_m: 2.2, y_m: -1.25, radius_m: 0.015, height_m: 0.45}
  - cylinder: {x_m: 2.2, y_m: -0.85, radius_m: 0.015, height_m: 0.45}
  - cylinder: {x_m: 3.5, y_m: 0.15, radius_m: 0.015, height_m: 0.45}
  - cylinder: {x_m: 3.5, y_m: 0.55, radius_m: 0.015, height_m: 0.45}
  - cylinder: {x_m: 3.9, y_m: 0.15, radius_m: 0.015, height_m: 0.45}
  - cylinder: {x_m: 3.9, y_m: 0.55, radius_m: 0.015, height_m: 0.45}
  - cylinder: {x_m: 3.3, y_m: -1.4, radius_m: 0.018, height_m: 0.45}
  - cylinder: {x_m: 3.3, y_m: -1, radius_m: 0.018, height_m: 0.45}
  - cylinder: {x_m: 3.7, y_m: -1.4, radius_m: 0.018, height_m: 0.45}
  - cylinder: {x_m: 3.7, y_m: -1, radius_m: 0.018, height_m: 0.45}
goal: {x_m: 5, y_m: 0, radius_m: 0.4}
bounds: {x_min_m: -1, x_max_m: 6, y_min_m: -2, y_max_m: 2, walled: true}
time_limit_s: 90
