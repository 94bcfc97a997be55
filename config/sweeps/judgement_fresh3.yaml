description: >-
  Issue 10, lead (session 8), a third fresh judgement on worlds nobody has run or tuned on:
  generated seeds 9000-9029 (kinds cycling clutter, maze, office), robust, law R, 320x240, sim
  seed 0, no loss (30 runs); the first six of them also under two lossy command-link settings
  (10%/b5, 30%/b20) (42 runs).
  Run: cpsnav sweep config/sweeps/judgement_fresh3.yaml --out DIR --workers 1 (a new DIR per commit)
expand: list
modes: [robust]
laws: [R]
tuning:   # nav's tuning set: labelled "tuning" in the summary; none of them runs here
  [close_wall_start, u_trap, low_step, thin_legs, box_row_gap, funnel, dead_end, doorway, narrow_passage,
   two_boxes, cluttered_room, zigzag_corridor, "gen_*_1[0-9][0-9]"]
runs:
  - {world: {generate: {kind: clutter, seeds: [9000]}}, loss: none, seed: 0, camera: [320, 240]}
  - {world: {generate: {kind: maze, seeds: [9001]}}, loss: none, seed: 0, camera: [320, 240]}
  - {world: {generate: {kind: office, seeds: [9002]}}, loss: none, seed: 0, camera: [320, 240]}
  - {world: {generate: {kind: clutter, seeds: [9003]}}, loss: none, seed: 0, camera: [320, 240]}
  - {world: {generate: {kind: maze, seeds: [9004]}}, loss: none, seed: 0, camera: [320, 240]}
  - {world: {generate: {kind: office, seeds: [9005]}}, loss: none, seed: 0, camera: [320, 240]}
  - {world: {generate: {kind: clutter, seeds: [9006]}}, loss: none, seed: 0, camera: [320, 240]}
  - {world: {generate: {kind: maze, seeds: [9007]}}, loss: none, seed: 0, camera: [320, 240]}
  - {world: {generate: {kind: office, seeds: [9008]}}, loss: none, seed: 0, camera: [320, 240]}
  - {world: {generate: {kind: clutter, seeds: [9009]}}, loss: none, seed: 0, camera: [320, 240]}
  - {world: {generate: {kind: maze, seeds: [9010]}}, loss: none, seed: 0, camera: [320, 240]}
  - {world: {generate: {kind: office, seeds: [9011]}}, loss: none, seed: 0, camera: [320, 240]}
  - {world: {generate: {kind: clutter, seeds: [9012]}}, loss: none, seed: 0, camera: [320, 240]}
  - {world: {generate: {kind: maze, seeds: [9013]}}, loss: none, seed: 0, camera: [320, 240]}
  - {world: {generate: {kind: office, seeds: [9014]}}, loss: none, seed: 0, camera: [320, 240]}
  - {world: {generate: {kind: clutter, seeds: [9015]}}, loss: none, seed: 0, camera: [320, 240]}
  - {world: {generate: {kind: maze, seeds: [9016]}}, loss: none, seed: 0, camera: [320, 240]}
  - {world: {generate: {kind: office, seeds: [9017]}}, loss: none, seed: 0, camera: [320, 240]}
  - {world: {generate: {kind: clutter, seeds: [9018]}}, loss: none, seed: 0, camera: [320, 240]}
  - {world: {generate: {kind: maze, seeds: [9019]}}, loss: none, seed: 0, camera: [320, 240]}
  - {world: {generate: {kind: office, seeds: [9020]}}, loss: none, seed: 0, camera: [320, 240]}
  - {world: {generate: {kind: clutter, seeds: [9021]}}, loss: none, seed: 0, camera: [320, 240]}
  - {world: {generate: {kind: maze, seeds: [9022]}}, loss: none, seed: 0, camera: [320, 240]}
  - {world: {generate: {kind: office, seeds: [9023]}}, loss: none, seed: 0, camera: [320, 240]}
  - {world: {generate: {kind: clutter, seeds: [9024]}}, loss: none, seed: 0, camera: [320, 240]}
  - {world: {generate: {kind: maze, seeds: [9025]}}, loss: none, seed: 0, camera: [320, 240]}
  - {world: {generate: {kind: office, seeds: [9026]}}, loss: none, seed: 0, camera: [320, 240]}
  - {world: {generate: {kind: clutter, seeds: [9027]}}, loss: none, seed: 0, camera: [320, 240]}
  - {world: {generate: {kind: maze, seeds: [9028]}}, loss: none, seed: 0, camera: [320, 240]}
  - {world: {generate: {kind: office, seeds: [9029]}}, loss: none, seed: 0, camera: [320, 240]}
  - {world: {generate: {kind: clutter, seeds: [9000]}}, loss: 10%/b5, seed: 0, camera: [320, 240]}
  - {world: {generate: {kind: clutter, seeds: [9000]}}, loss: 30%/b20, seed: 0, camera: [320, 240]}
  - {world: {generate: {kind: maze, seeds: [9001]}}, loss: 10%/b5, seed: 0, camera: [320, 240]}
  - {world: {generate: {kind: maze, seeds: [9001]}}, loss: 30%/b20, seed: 0, camera: [320, 240]}
  - {world: {generate: {kind: office, seeds: [9002]}}, loss: 10%/b5, seed: 0, camera: [320, 240]}
  - {world: {generate: {kind: office, seeds: [9002]}}, loss: 30%/b20, seed: 0, camera: [320, 240]}
  - {world: {generate: {kind: clutter, seeds: [9003]}}, loss: 10%/b5, seed: 0, camera: [320, 240]}
  - {world: {generate: {kind: clutter, seeds: [9003]}}, loss: 30%/b20, seed: 0, camera: [320, 240]}
  - {world: {generate: {kind: maze, seeds: [9004]}}, loss: 10%/b5, seed: 0, camera: [320, 240]}
  - {world: {generate: {kind: maze, seeds: [9004]}}, loss: 30%/b20, seed: 0, camera: [320, 240]}
  - {world: {generate: {kind: office, seeds: [9005]}}, loss: 10%/b5, seed: 0, camera: [320, 240]}
  - {world: {generate: {kind: office, seeds: [9005]}}, loss: 30%/b20, seed: 0, camera: [320, 240]}
