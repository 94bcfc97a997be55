"""hil: hardware-free operation — emulated ARCOS controller, worlds, synthetic depth, lockstep runs."""
