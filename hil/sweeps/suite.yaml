description: >-
  The scenario suite of `cpsnav sim --suite` as a sweep: every shipped world x both guidance
  modes x the five command-link loss settings, at 320x240 (rendering dominates the cost and the
  guidance works on image fractions), plus 20 generated worlds (kinds cycle clutter, maze, office).
worlds:
  - "*"
  - generate: {kinds: [clutter, maze, office], seeds: {from: 1000, count: 20}}
modes: [paper, robust]
losses: [none, 10%/b5, 30%/b5, 10%/b20, 30%/b20]
seeds: [0]
camera: [320, 240]
