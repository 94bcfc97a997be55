# cpsnav closed-loop configuration (loaded by `cpsnav run`, `cpsnav sim`, `cpsnav replay`).
# Every key is optional; unknown keys are errors. Units are in the names. See docs/loop.md.

robot:
  model: p3dx-sh              # config/robots/<model>.yaml (the SYNC2 subclass of a P3-DX SH)

loop:
  rate_hz: 30                 # tick = depth rate (Kinect 30 Hz)
  stale_s: 0.3                # depth or odometry older than this ramps the command to zero ...
  ramp_s: 0.3                 # ... over this long
  depth_gap_s: 1.0            # no depth for this long: STOP
  lease_s: 0.5                # every command is a lease; dead loop / dead link -> robot stops
  v_max_mps: 0.5              # final safety clamp (below the P3-DX 1.2 m/s)
  omega_max_radps: 1.5
  predict_odometry: true      # SIPs at 10 Hz: propagate the pose to the tick time
  reanchor_on_resume: true
  allow_reverse: false        # the camera cannot see behind: never reverse
  goal_gain_radps: 0.3        # robust: open-space turn bias towards a goal (sim: the world's goal)

guidance:                     # cpsnav.params.GuidanceParams (docs/paper.md §5.2, §5.3, §5.5, §6.5)
  mode: robust                # robust on the robot; `paper` reproduces the paper's centroid law
  kappa1_radps: 0.8           # facing-mode turn rate: radius v/kappa1 <= 0.375 m at 0.3 m/s, well
                              # inside the reaction range below, so the turn clears the obstacle
  react_range_m: 0.0          # robust: only obstacles nearer than this make it "facing"/"narrow";
                              # 0 = stop_depth + sqrt(h^2 + 2 r h) (r = v_top/kappa1, h = half
                              # width + margin) = 1.33 m here; side walls 2 m away no longer count
  kappa2_radps: 0.3           # open-space steering gain
  threshold_m: 0.05           # low obstacles (0.12 m kerbs) need a small tau
  max_range_m: 4.5            # Kinect v2 range
  roi_top_frac: 0.25
  roi_bottom_frac: 0.75
  roi_width_frac: 0.8
  center_region: roi
  center_patch_px: 5
  robot_width_m: 0.425
  passage_margin_m: 0.15
  latch: true
  latch_deadband: 0.02
  latch_release_frames: 5
  latch_default: 1
  robust_weight: inverse
  stop_depth_m: 0.7           # stop (keep turning); the safety guard below covers the 0.5 m blind zone
  fuzzy:
    shape: R
    v_peaks_mps: [0.1, 0.2, 0.3]   # 0.3 m/s top speed (docs/paper.md §5.2)

control:                      # cpsnav.params.ControlParams (docs/paper.md §5.1, §6.4)
  law: R
  k1_mps: 0.6
  k2_radps: 1.0
  lambda_per_m: 2.0           # lambda * vd_max <= k2
  omega_in_v: command
  v_max_mps: 0.5
  omega_max_radps: 1.5

channels:                     # docs/paper.md §5.4, §6.3
  sensor: {kind: ideal}
  command: {kind: ideal}
  on_command_loss: hold       # hold the last command; the driver lease stops a dead link

camera:                       # synthetic camera of `cpsnav sim` (Kinect v1 intrinsics, scaled)
  width: 640
  height: 480
  height_m: 0.5
  tilt_deg: 15.0
  forward_m: 0.1
  min_range_m: 0.5
  max_range_m: 4.5
  noise: true

nav:                          # robust mode: local map + planner + escape (cpsnav.nav, docs/scenarios.md)
  enabled: true               # false = the reactive robust mode (centroid laws + goal bias + guard)
  cell_m: 0.1                 # map cell; the window is size_m square, re-centred on the robot
  size_m: 12.8
  lethal_margin_m: 0.05       # never plan nearer than safety.radius_m + this to an obstacle
  soft_range_m: 0.75          # extra cost below this clearance: paths keep to mid-passage
  soft_cost: 4.0
  unknown_cost: 1.3           # unexplored cells cost more than known free ones (1)
  unseen_extent_m: 0.25       # never-seen cells this near an obstacle are planned as occupied (0 = off)
  free_range_m: 3.5           # free space carved along each image column up to here
  replan_s: 0.3
  lookahead_m: 1.0            # heading rays scored against the cost-to-go
  v_max_mps: 0.3
  turn_in_place_deg: 50.0     # larger heading error: turn in place (direction held) ...
  aligned_deg: 12.0           # ... until the error is below this
  omega_max_radps: 1.2        # turn in place at up to this (the P3-DX rotates at up to 300 deg/s)
  omega_accel_radps2: 1.7     # omega_d changes no faster (P3-DX rotational acceleration 100 deg/s^2)
  k_heading: 1.5
  stall_s: 4.0                # no progress by stall_progress_m for stall_s: escape
  stall_progress_m: 0.2
  escape_m: 0.8
  blind_wait_s: 0.3           # stopped this long before never-seen cells beside the way ahead: ...
  look_max_deg: 45.0          # ... turn up to this to look at them, then accept the rest ...
  creep_mps: 0.12             # ... and drive past them no faster than this
  wander: true                # no goal: explore frontiers, keep moving

sim:
  world: two_boxes            # config/worlds/<name>.yaml or a path
  seconds: 40
  seed: 0
  robot_radius_m: 0.26
  link_latency_s: 0.0
  stop_at_goal: true
  stop_on_collision: true
