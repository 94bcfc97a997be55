"""Depth-source backends, one module per URL scheme (see cpsnav.depth.SCHEMES)."""
