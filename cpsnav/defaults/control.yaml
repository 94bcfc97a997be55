# Sliding-mode controller defaults (cpsnav.params.ControlParams; docs/paper.md §5.1, §6.4, §6.5).
law: R                     # R (converges) | paper (law (30) as printed, for reproduction)
k1_mps: 0.6                # P3-DX tuning; the paper's simulations use k1 = 5, k2 = 2, lambda = 1
k2_radps: 1.0
lambda_per_m: 2.0          # R's surface gain; keep lambda * vd_max <= k2
omega_in_v: command        # omega in v_c: command (omega_c of the same cycle) | measured
v_max_mps: 1.2             # P3-DX CONFIG TransVelMax (lower it for safety)
omega_max_radps: 5.235987755982989   # 300 deg/s, P3-DX RotVelMax
