description: >-
  Issue 10, eval (session 4), the early look: robust mode, law R, 320x240, seed 0, no loss, on
  the shipped worlds nav does not tune on (every world except the 12 of the tuning set) and six
  generated worlds with seeds nobody tuned for (2000-2005, kinds cycling clutter, maze, office).
  Run: cpsnav sweep config/sweeps/heldout_early.yaml --out DIR --workers 1
worlds:
  - bottleneck
  - chair_cluster
  - clutter_field
  - corridor
  - cylinder_forest
  - cylinder_ring
  - empty
  - goal_behind
  - l_turn
  - long_wall_detour
  - low_obstacles
  - maze_small
  - office_floor
  - pillared_hall
  - serpentine
  - single_box
  - slalom
  - start_in_corner
  - t_junction
  - thin_partitions
  - unreachable_goal
  - wall
  - wall_oblique
  - warehouse_aisles
  - wide_passage
  - generate: {kinds: [clutter, maze, office], seeds: {from: 2000, count: 6}}
tuning:   # nav's tuning set (session 4): labelled "tuning" in the summary; none of them runs here
  [close_wall_start, u_trap, low_step, thin_legs, box_row_gap, funnel, dead_end, doorway, narrow_passage,
   two_boxes, cluttered_room, zigzag_corridor, "gen_*_1[0-9][0-9]"]
modes: [robust]
laws: [R]
losses: [none]
seeds: [0]
camera: [320, 240]
