description: >-
  Issue 10, eval (session 4), the final judgement at 320x240: robust mode, law R, seed 0, no loss,
  on the 25 shipped worlds nav does not tune on and 20 generated worlds with seeds drawn for this
  judgement (5000-5019, kinds cycling clutter, maze, office), never run before it.
  Run: cpsnav sweep config/sweeps/judgement_final.yaml --out DIR --workers 1 (a new DIR per commit)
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
  - generate: {kinds: [clutter, maze, office], seeds: {from: 5000, count: 20}}
tuning:   # nav's tuning set (session 4): labelled "tuning" in the summary; none of them runs here
  [close_wall_start, u_trap, low_step, thin_legs, box_row_gap, funnel, dead_end, doorway, narrow_passage,
   two_boxes, cluttered_room, zigzag_corridor, "gen_*_1[0-9][0-9]"]
modes: [robust]
laws: [R]
losses: [none]
seeds: [0]
camera: [320, 240]
