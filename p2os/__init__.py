"""p2os: a native P2OS/ARCOS driver for the Pioneer 3-DX (usable on its own)."""
