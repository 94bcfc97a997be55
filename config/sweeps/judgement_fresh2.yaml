description: >-
  Issue 10, lead (session 7), a second fresh judgement on worlds nobody has run or tuned on:
  generated seeds 8000-8019 (kinds cycling clutter, maze, office), robust, law R, 320x240, seed
  0, no loss; the first six of them also at 640x480, under two lossy command-link settings
  (10%/b5, 30%/b20) and with sim seeds 1 and 2 (50 runs).
  Run: cpsnav sweep config/sweeps/judgement_fresh2.yaml --out DIR --workers 1 (a new DIR per commit)
expand: list
modes: [robust]
laws: [R]
tuning:   # nav's tuning set: labelled "tuning" in the summary; none of them runs here
  [close_wall_start, u_trap, low_step, thin_legs, box_row_gap, funnel, dead_end, doorway, narrow_passage,
   two_boxes, cluttered_room, zigzag_corridor, "gen_*_1[0-9][0-9]"]
runs:
  - {world: {generate: {kind: clutter, seeds: [8000]}}, loss: none, seed: 0, camera: [320, 240]}
  - {world: {generate: {kind: maze, seeds: [8001]}}, loss: none, seed: 0, camera: [320, 240]}
  - {world: {generate: {kind: office, seeds: [8002]}}, loss: none, seed: 0, camera: [320, 240]}
  - {world: {generate: {kind: clutter, seeds: [8003]}}, loss: none, seed: 0, camera: [320, 240]}
  - {world: {generate: {kind: maze, seeds: [8004]}}, loss: none, seed: 0, camera: [320, 240]}
  - {world: {generate: {kind: office, seeds: [8005]}}, loss: none, seed: 0, camera: [320, 240]}
  - {world: {generate: {kind: clutter, seeds: [8006]}}, loss: none, seed: 0, camera: [320, 240]}
  - {world: {generate: {kind: maze, seeds: [8007]}}, loss: none, seed: 0, camera: [320, 240]}
  - {world: {generate: {kind: office, seeds: [8008]}}, loss: none, seed: 0, camera: [320, 240]}
  - {world: {generate: {kind: clutter, seeds: [8009]}}, loss: none, seed: 0, camera: [320, 240]}
  - {world: {generate: {kind: maze, seeds: [8010]}}, loss: none, seed: 0, camera: [320, 240]}
  - {world: {generate: {kind: office, seeds: [8011]}}, loss: none, seed: 0, camera: [320, 240]}
  - {world: {generate: {kind: clutter, seeds: [8012]}}, loss: none, seed: 0, camera: [320, 240]}
  - {world: {generate: {kind: maze, seeds: [8013]}}, loss: none, seed: 0, camera: [320, 240]}
  - {world: {generate: {kind: office, seeds: [8014]}}, loss: none, seed: 0, camera: [320, 240]}
  - {world: {generate: {kind: clutter, seeds: [8015]}}, loss: none, seed: 0, camera: [320, 240]}
  - {world: {generate: {kind: maze, seeds: [8016]}}, loss: none, seed: 0, camera: [320, 240]}
  - {world: {generate: {kind: office, seeds: [8017]}}, loss: none, seed: 0, camera: [320, 240]}
  - {world: {generate: {kind: clutter, seeds: [8018]}}, loss: none, seed: 0, camera: [320, 240]}
  - {world: {generate: {kind: maze, seeds: [8019]}}, loss: none, seed: 0, camera: [320, 240]}
  - {world: {generate: {kind: clutter, seeds: [8000]}}, loss: none, seed: 0, camera: [640, 480]}
  - {world: {generate: {kind: maze, seeds: [8001]}}, loss: none, seed: 0, camera: [640, 480]}
  - {world: {generate: {kind: office, seeds: [8002]}}, loss: none, seed: 0, camera: [640, 480]}
  - {world: {generate: {kind: clutter, seeds: [8003]}}, loss: none, seed: 0, camera: [640, 480]}
  - {world: {generate: {kind: maze, seeds: [8004]}}, loss: none, seed: 0, camera: [640, 480]}
  - {world: {generate: {kind: office, seeds: [8005]}}, loss: none, seed: 0, camera: [640, 480]}
  - {world: {generate: {kind: clutter, seeds: [8000]}}, loss: 10%/b5, seed: 0, camera: [320, 240]}
  - {world: {generate: {kind: clutter, seeds: [8000]}}, loss: 30%/b20, seed: 0, camera: [320, 240]}
  - {world: {generate: {kind: maze, seeds: [8001]}}, loss: 10%/b5, seed: 0, camera: [320, 240]}
  - {world: {generate: {kind: maze, seeds: [8001]}}, loss: 30%/b20, seed: 0, camera: [320, 240]}
  - {world: {generate: {kind: office, seeds: [8002]}}, loss: 10%/b5, seed: 0, camera: [320, 240]}
  - {world: {generate: {kind: office, seeds: [8002]}}, loss: 30%/b20, seed: 0, camera: [320, 240]}
  - {world: {generate: {kind: clutter, seeds: [8003]}}, loss: 10%/b5, seed: 0, camera: [320, 240]}
  - {world: {generate: {kind: clutter, seeds: [8003]}}, loss: 30%/b20, seed: 0, camera: [320, 240]}
  - {world: {generate: {kind: maze, seeds: [8004]}}, loss: 10%/b5, seed: 0, camera: [320, 240]}
  - {world: {generate: {kind: maze, seeds: [8004]}}, loss: 30%/b20, seed: 0, camera: [320, 240]}
  - {world: {generate: {kind: office, seeds: [8005]}}, loss: 10%/b5, seed: 0, camera: [320, 240]}
  - {world: {generate: {kind: office, seeds: [8005]}}, loss: 30%/b20, seed: 0, camera: [320, 240]}
  - {world: {generate: {kind: clutter, seeds: [8000]}}, loss: none, seed: 1, camera: [320, 240]}
  - {world: {generate: {kind: clutter, seeds: [8000]}}, loss: none, seed: 2, camera: [320, 240]}
  - {world: {generate: {kind: maze, seeds: [8001]}}, loss: none, seed: 1, camera: [320, 240]}
  - {world: {generate: {kind: maze, seeds: [8001]}}, loss: none, seed: 2, camera: [320, 240]}
  - {world: {generate: {kind: office, seeds: [8002]}}, loss: none, seed: 1, camera: [320, 240]}
  - {world: {generate: {kind: office, seeds: [8002]}}, loss: none, seed: 2, camera: [320, 240]}
  - {world: {generate: {kind: clutter, seeds: [8003]}}, loss: none, seed: 1, camera: [320, 240]}
  - {world: {generate: {kind: clutter, seeds: [8003]}}, loss: none, seed: 2, camera: [320, 240]}
  - {world: {generate: {kind: maze, seeds: [8004]}}, loss: none, seed: 1, camera: [320, 240]}
  - {world: {generate: {kind: maze, seeds: [8004]}}, loss: none, seed: 2, camera: [320, 240]}
  - {world: {generate: {kind: office, seeds: [8005]}}, loss: none, seed: 1, camera: [320, 240]}
  - {world: {generate: {kind: office, seeds: [8005]}}, loss: none, seed: 2, camera: [320, 240]}
