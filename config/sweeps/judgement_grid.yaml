description: >-
  Issue 10, eval (session 4), the part of the issue's grid the CPU allowed beside
  judgement_final.yaml: the suite's four lossy command-link settings, seeds 1-2 and 640x480 on
  a subset of held-out worlds (robust, law R). Chosen for short runs with obstacles near the
  path: chair_cluster, thin_partitions, slalom, single_box (+ low_obstacles for seeds), plus
  cylinder_forest (thin posts) and the fresh generated gen_clutter_5009 for all three.
  Run: cpsnav sweep config/sweeps/judgement_grid.yaml --out DIR --workers 1 (a new DIR per commit)
expand: list
modes: [robust]
laws: [R]
tuning:   # nav's tuning set (session 4): labelled "tuning" in the summary; none of them runs here
  [close_wall_start, u_trap, low_step, thin_legs, box_row_gap, funnel, dead_end, doorway, narrow_passage,
   two_boxes, cluttered_room, zigzag_corridor, "gen_*_1[0-9][0-9]"]
runs:
  - {world: chair_cluster, loss: 10%/b5, seed: 0, camera: [320, 240]}
  - {world: chair_cluster, loss: 10%/b20, seed: 0, camera: [320, 240]}
  - {world: chair_cluster, loss: 30%/b5, seed: 0, camera: [320, 240]}
  - {world: chair_cluster, loss: 30%/b20, seed: 0, camera: [320, 240]}
  - {world: thin_partitions, loss: 10%/b5, seed: 0, camera: [320, 240]}
  - {world: thin_partitions, loss: 10%/b20, seed: 0, camera: [320, 240]}
  - {world: thin_partitions, loss: 30%/b5, seed: 0, camera: [320, 240]}
  - {world: thin_partitions, loss: 30%/b20, seed: 0, camera: [320, 240]}
  - {world: slalom, loss: 10%/b5, seed: 0, camera: [320, 240]}
  - {world: slalom, loss: 10%/b20, seed: 0, camera: [320, 240]}
  - {world: slalom, loss: 30%/b5, seed: 0, camera: [320, 240]}
  - {world: slalom, loss: 30%/b20, seed: 0, camera: [320, 240]}
  - {world: single_box, loss: 10%/b5, seed: 0, camera: [320, 240]}
  - {world: single_box, loss: 10%/b20, seed: 0, camera: [320, 240]}
  - {world: single_box, loss: 30%/b5, seed: 0, camera: [320, 240]}
  - {world: single_box, loss: 30%/b20, seed: 0, camera: [320, 240]}
  - {world: chair_cluster, loss: none, seed: 1, camera: [320, 240]}
  - {world: chair_cluster, loss: none, seed: 2, camera: [320, 240]}
  - {world: thin_partitions, loss: none, seed: 1, camera: [320, 240]}
  - {world: thin_partitions, loss: none, seed: 2, camera: [320, 240]}
  - {world: slalom, loss: none, seed: 1, camera: [320, 240]}
  - {world: slalom, loss: none, seed: 2, camera: [320, 240]}
  - {world: single_box, loss: none, seed: 1, camera: [320, 240]}
  - {world: single_box, loss: none, seed: 2, camera: [320, 240]}
  - {world: low_obstacles, loss: none, seed: 1, camera: [320, 240]}
  - {world: low_obstacles, loss: none, seed: 2, camera: [320, 240]}
  - {world: chair_cluster, loss: none, seed: 0, camera: [640, 480]}
  - {world: thin_partitions, loss: none, seed: 0, camera: [640, 480]}
  - {world: slalom, loss: none, seed: 0, camera: [640, 480]}
  - {world: single_box, loss: none, seed: 0, camera: [640, 480]}
  - {world: cylinder_forest, loss: 10%/b5, seed: 0, camera: [320, 240]}
  - {world: cylinder_forest, loss: 10%/b20, seed: 0, camera: [320, 240]}
  - {world: cylinder_forest, loss: 30%/b5, seed: 0, camera: [320, 240]}
  - {world: cylinder_forest, loss: 30%/b20, seed: 0, camera: [320, 240]}
  - {world: cylinder_forest, loss: none, seed: 1, camera: [320, 240]}
  - {world: cylinder_forest, loss: none, seed: 2, camera: [320, 240]}
  - {world: cylinder_forest, loss: none, seed: 0, camera: [640, 480]}
  - {world: {generate: {kind: clutter, seeds: [5009]}}, loss: 10%/b5, seed: 0, camera: [320, 240]}
  - {world: {generate: {kind: clutter, seeds: [5009]}}, loss: 10%/b20, seed: 0, camera: [320, 240]}
  - {world: {generate: {kind: clutter, seeds: [5009]}}, loss: 30%/b5, seed: 0, camera: [320, 240]}
  - {world: {generate: {kind: clutter, seeds: [5009]}}, loss: 30%/b20, seed: 0, camera: [320, 240]}
  - {world: {generate: {kind: clutter, seeds: [5009]}}, loss: none, seed: 1, camera: [320, 240]}
  - {world: {generate: {kind: clutter, seeds: [5009]}}, loss: none, seed: 2, camera: [320, 240]}
  - {world: {generate: {kind: clutter, seeds: [5009]}}, loss: none, seed: 0, camera: [640, 480]}
