# Pioneer 3-DX with the SH2 ARCOS controller (SYNC2 subclass "p3dx-sh").
# Sources: docs/protocol.md §6.2 (AriaCoda params/p3dx-sh.p facts), §5.3 CONFIG.
subtype: p3dx-sh
robot_class: Pioneer
dist_conv_mm_per_unit: 1.0        # XPOS/YPOS units -> mm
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
