description: >-
  A quick look: the shipped worlds x both modes, no loss and 30% loss with bursts of 20, 20 s each.
worlds: ["*"]
modes: [paper, robust]
losses: [none, 30%/b20]
seconds: 20
camera: [320, 240]
