# Guidance defaults (cpsnav.params.GuidanceParams; docs/paper.md §5.5, §6.5). Every key is optional;
# unknown keys are an error. Units are in the names.
mode: paper                # paper (as printed, normalised centroid) | robust (proximity, steer away, stop)
kappa1_radps: 0.09         # law (2), facing an obstacle (0.0876 reproduces Fig. 11)
kappa2_radps: 0.1          # law (3), open space
threshold_m: 0.1           # tau: obstacle if ground - depth > tau (paper gives none)
max_range_m: 4.5           # R_max: farther pixels are background (Kinect v2 range 0.5-4.5 m)
roi_top_frac: 0.5          # ROI rows [top, bottom) of the image height: the lower half
roi_bottom_frac: 1.0
roi_width_frac: 0.5        # centred band of W_roi columns; xc_n = xc_px / (W_roi/2)
center_region: roi         # centre test at the ROI centre (roi) or the image centre (image)
center_patch_px: 5         # odd side of the centre patch; facing if >= half of it is obstacle
robot_width_m: 0.425       # P3-DX
passage_margin_m: 0.15     # passage must be >= robot width + margin for law (3)
column_blocked_frac: 0.02  # an ROI column bounds the passage if this share of it is obstacle
latch: true                # turn-direction hysteresis in facing mode (docs/paper.md §5.2)
latch_deadband: 0.02       # delta: below |xc_n| < delta keep the last direction (or the default)
latch_release_frames: 5    # N frames outside facing mode release the latch
latch_default: 1           # +1 turn left, -1 turn right when head-on with no history
robust_weight: inverse     # robust mode weights: inverse (1/Z) | range (R_max - Z)
stop_depth_m: 0.6          # robust mode: v_d = 0 when an ROI obstacle is nearer
min_valid_frac: 0.01       # fewer valid ROI pixels -> safe output (v_d = omega_d = 0)
fuzzy:                     # Tables I/II, eq. (4), shape R of docs/paper.md §5.2
  shape: R                 # R (Far is a right shoulder) | triangles (comparison only)
  centers_m: [0.75, 1.5, 2.25]
  half_width_m: 0.75
  v_peaks_mps: [0.075, 0.15, 0.225]   # (0.1, 0.2, 0.3) for a 0.3 m/s top speed
  max_input_m: 3.0         # input clamped to [0, 3] m
  open_space_depth_m: 3.0  # fuzzy input when the centre has no valid depth
