# Pioneer 3-DX with the H8 AROS/P2OS controller, and MobileSim/AMRISim (subclass "p3dx").
# Sources: docs/protocol.md §6.2 (AriaCoda params/p3dx-sh.p facts), §5.3 CONFIG.
subtype: p3dx
robot_class: Pioneer
dist_conv_mm_per_unit: 0.485      # H8 AROS/P2OS and MobileSim
angle_units_per_turn: 4096         # THPOS: 2*pi/4096 rad per unit (exact, not ARIA's 0.00153)
vel_conv: 1.0                      # LVEL/RVEL -> mm/s
range_conv: 1.0                    # sonar -> mm
diff_conv: 0.0056                  # (R-L)/2 * diff_conv = rad/s when ROTVEL is absent
vel2_divisor_mmps: 20
position_bits: 15                  # XPOS/YPOS wrap at 32768 units
robot_radius_m: 0.25
width_m: 0.425
length_m: 0.511
max_trans_vel_mps: 1.2             # CONFIG TransVelMax of a P3DX-SH; replaced by CONFIG when read
max_rot_vel_dps: 300
max_trans_accel_mps2: 0.3
max_rot_accel_dps2: 100
sip_cycle_ms: 100
watchdog_ms: 2000
has_move_command: true
sonar_count: 16
sonar_beam_deg: 30                 # full beam width (p2os2 models a ~30 deg beam)
sonar_max_range_mm: 5000
sonar_layout:                      # x mm forward, y mm left, heading deg (AriaCoda, docs/protocol.md §6.3)
  - [69, 136, 90]
  - [114, 119, 50]
  - [148, 78, 30]
  - [166, 27, 10]
  - [166, -27, -10]
  - [148, -78, -30]
  - [114, -119, -50]
  - [69, -136, -90]
  - [-157, -136, -90]
  - [-203, -119, -130]
  - [-237, -78, -150]
  - [-255, -27, -170]
  - [-255, 27, 170]
  - [-237, 78, 150]
  - [-203, 119, 130]
  - [-157, 136, 90]
