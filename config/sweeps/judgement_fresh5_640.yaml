description: >-
  Issue 10, lead (session 9), the fifth fresh judgement at 640x480 (run at the start and at the end of session 9) on worlds nobody has run or tuned on:
  generated seeds 9200-9229 (kinds cycling clutter, maze, office), the first 15 of them (9200-9214),
  robust, law R, 640x480, sim seed 0, no loss (15 runs).
  Run: cpsnav sweep config/sweeps/judgement_fresh5_640.yaml --out DIR --workers 1 (a new DIR per commit)
expand: list
modes: [robust]
laws: [R]
tuning:   # nav's tuning set: labelled "tuning" in the summary; none of them runs here
  [close_wall_start, u_trap, low_step, thin_legs, box_row_gap, funnel, dead_end, doorway, narrow_passage,
   two_boxes, cluttered_room, zigzag_corridor, "gen_*_1[0-9][0-9]"]
runs:
  - {world: {generate: {kind: clutter, seeds: [9200]}}, loss: none, seed: 0, camera: [640, 480]}
  - {world: {generate: {kind: maze, seeds: [9201]}}, loss: none, seed: 0, camera: [640, 480]}
  - {world: {generate: {kind: office, seeds: [9202]}}, loss: none, seed: 0, camera: [640, 480]}
  - {world: {generate: {kind: clutter, seeds: [9203]}}, loss: none, seed: 0, camera: [640, 480]}
  - {world: {generate: {kind: maze, seeds: [9204]}}, loss: none, seed: 0, camera: [640, 480]}
  - {world: {generate: {kind: office, seeds: [9205]}}, loss: none, seed: 0, camera: [640, 480]}
  - {world: {generate: {kind: clutter, seeds: [9206]}}, loss: none, seed: 0, camera: [640, 480]}
  - {world: {generate: {kind: maze, seeds: [9207]}}, loss: none, seed: 0, camera: [640, 480]}
  - {world: {generate: {kind: office, seeds: [9208]}}, loss: none, seed: 0, camera: [640, 480]}
  - {world: {generate: {kind: clutter, seeds: [9209]}}, loss: none, seed: 0, camera: [640, 480]}
  - {world: {generate: {kind: maze, seeds: [9210]}}, loss: none, seed: 0, camera: [640, 480]}
  - {world: {generate: {kind: office, seeds: [9211]}}, loss: none, seed: 0, camera: [640, 480]}
  - {world: {generate: {kind: clutter, seeds: [9212]}}, loss: none, seed: 0, camera: [640, 480]}
  - {world: {generate: {kind: maze, seeds: [9213]}}, loss: none, seed: 0, camera: [640, 480]}
  - {world: {generate: {kind: office, seeds: [9214]}}, loss: none, seed: 0, camera: [640, 480]}
