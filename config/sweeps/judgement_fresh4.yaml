description: >-
  Issue 10, lead (session 8), a fourth fresh judgement (run once, at the end of session 8) on worlds nobody has run or tuned on:
  generated seeds 9100-9129 (kinds cycling clutter, maze, office), robust, law R, 320x240, sim
  seed 0, no loss (30 runs); the first six of them also under two lossy command-link settings
  (10%/b5, 30%/b20) (42 runs).
  Run: cpsnav sweep config/sweeps/judgement_fresh4.yaml --out DIR --workers 1 (a new DIR per commit)
expand: list
modes: [robust]
laws: [R]
tuning:   # nav's tuning set: labelled "tuning" in the summary; none of them runs here
  [close_wall_start, u_trap, low_step, thin_legs, box_row_gap, funnel, dead_end, doorway, narrow_passage,
   two_boxes, cluttered_room, zigzag_corridor, "gen_*_1[0-9][0-9]"]
runs:
  - {world: {generate: {kind: clutter, seeds: [9100]}}, loss: none, seed: 0, camera: [320, 240]}
  - {world: {generate: {kind: maze, seeds: [9101]}}, loss: none, seed: 0, camera: [320, 240]}
  - {world: {generate: {kind: office, seeds: [9102]}}, loss: none, seed: 0, camera: [320, 240]}
  - {world: {generate: {kind: clutter, seeds: [9103]}}, loss: none, seed: 0, camera: [320, 240]}
  - {world: {generate: {kind: maze, seeds: [9104]}}, loss: none, seed: 0, camera: [320, 240]}
  - {world: {generate: {kind: office, seeds: [9105]}}, loss: none, seed: 0, camera: [320, 240]}
  - {world: {generate: {kind: clutter, seeds: [9106]}}, loss: none, seed: 0, camera: [320, 240]}
  - {world: {generate: {kind: maze, seeds: [9107]}}, loss: none, seed: 0, camera: [320, 240]}
  - {world: {generate: {kind: office, seeds: [9108]}}, loss: none, seed: 0, camera: [320, 240]}
  - {world: {generate: {kind: clutter, seeds: [9109]}}, loss: none, seed: 0, camera: [320, 240]}
  - {world: {generate: {kind: maze, seeds: [9110]}}, loss: none, seed: 0, camera: [320, 240]}
  - {world: {generate: {kind: office, seeds: [9111]}}, loss: none, seed: 0, camera: [320, 240]}
  - {world: {generate: {kind: clutter, seeds: [9112]}}, loss: none, seed: 0, camera: [320, 240]}
  - {world: {generate: {kind: maze, seeds: [9113]}}, loss: none, seed: 0, camera: [320, 240]}
  - {world: {generate: {kind: office, seeds: [9114]}}, loss: none, seed: 0, camera: [320, 240]}
  - {world: {generate: {kind: clutter, seeds: [9115]}}, loss: none, seed: 0, camera: [320, 240]}
  - {world: {generate: {kind: maze, seeds: [9116]}}, loss: none, seed: 0, camera: [320, 240]}
  - {world: {generate: {kind: office, seeds: [9117]}}, loss: none, seed: 0, camera: [320, 240]}
  - {world: {generate: {kind: clutter, seeds: [9118]}}, loss: none, seed: 0, camera: [320, 240]}
  - {world: {generate: {kind: maze, seeds: [9119]}}, loss: none, seed: 0, camera: [320, 240]}
  - {world: {generate: {kind: office, seeds: [9120]}}, loss: none, seed: 0, camera: [320, 240]}
  - {world: {generate: {kind: clutter, seeds: [9121]}}, loss: none, seed: 0, camera: [320, 240]}
  - {world: {generate: {kind: maze, seeds: [9122]}}, loss: none, seed: 0, camera: [320, 240]}
  - {world: {generate: {kind: office, seeds: [9123]}}, loss: none, seed: 0, camera: [320, 240]}
  - {world: {generate: {kind: clutter, seeds: [9124]}}, loss: none, seed: 0, camera: [320, 240]}
  - {world: {generate: {kind: maze, seeds: [9125]}}, loss: none, seed: 0, camera: [320, 240]}
  - {world: {generate: {kind: office, seeds: [9126]}}, loss: none, seed: 0, camera: [320, 240]}
  - {world: {generate: {kind: clutter, seeds: [9127]}}, loss: none, seed: 0, camera: [320, 240]}
  - {world: {generate: {kind: maze, seeds: [9128]}}, loss: none, seed: 0, camera: [320, 240]}
  - {world: {generate: {kind: office, seeds: [9129]}}, loss: none, seed: 0, camera: [320, 240]}
  - {world: {generate: {kind: clutter, seeds: [9100]}}, loss: 10%/b5, seed: 0, camera: [320, 240]}
  - {world: {generate: {kind: clutter, seeds: [9100]}}, loss: 30%/b20, seed: 0, camera: [320, 240]}
  - {world: {generate: {kind: maze, seeds: [9101]}}, loss: 10%/b5, seed: 0, camera: [320, 240]}
  - {world: {generate: {kind: maze, seeds: [9101]}}, loss: 30%/b20, seed: 0, camera: [320, 240]}
  - {world: {generate: {kind: office, seeds: [9102]}}, loss: 10%/b5, seed: 0, camera: [320, 240]}
  - {world: {generate: {kind: office, seeds: [9102]}}, loss: 30%/b20, seed: 0, camera: [320, 240]}
  - {world: {generate: {kind: clutter, seeds: [9103]}}, loss: 10%/b5, seed: 0, camera: [320, 240]}
  - {world: {generate: {kind: clutter, seeds: [9103]}}, loss: 30%/b20, seed: 0, camera: [320, 240]}
  - {world: {generate: {kind: maze, seeds: [9104]}}, loss: 10%/b5, seed: 0, camera: [320, 240]}
  - {world: {generate: {kind: maze, seeds: [9104]}}, loss: 30%/b20, seed: 0, camera: [320, 240]}
  - {world: {generate: {kind: office, seeds: [9105]}}, loss: 10%/b5, seed: 0, camera: [320, 240]}
  - {world: {generate: {kind: office, seeds: [9105]}}, loss: 30%/b20, seed: 0, camera: [320, 240]}
