"""Random depth frames for the guard's and the kernels' bit-identity tests (a helper module, not a
test file: the tests put this directory on sys.path)."""

from __future__ import annotations

import numpy as np

from cpsnav.depth import DepthFrame


def random_frame(rng, K, *, horizon: float = 0.55, n_boxes: tuple[int, int] = (0, 5),
                 box_px: tuple[int, int] = (60, 60), max_depth: float | None = 4.5,
                 bad_frac: float = 0.0) -> DepthFrame:
    """Floor-like depth in the rows below ``horizon`` (a fraction of the height), random nearer
    boxes (their number drawn from ``n_boxes``, up to ``box_px`` rows x columns), 1 cm noise, 5 %
    NaN holes, NaN beyond ``max_depth``, and a ``bad_frac`` of +inf and of negative pixels."""
    v = np.arange(K.height)[:, None]
    d = np.where(v > K.height * horizon, 0.5 / np.maximum((v - K.cy) / K.fy * 0.97 + 0.26, 1e-3), np.nan)
    d = np.broadcast_to(d, (K.height, K.width)).astype(np.float32).copy()
    for _ in range(rng.integers(*n_boxes)):
        r0, c0 = rng.integers(0, K.height - 5), rng.integers(0, K.width - 5)
        d[r0:r0 + rng.integers(3, box_px[0]), c0:c0 + rng.integers(3, box_px[1])] = rng.uniform(0.4, 5.0)
    d += rng.normal(0, 0.01, d.shape).astype(np.float32)
    d[rng.random(d.shape) < 0.05] = np.nan
    if max_depth is not None:
        d[d > max_depth] = np.nan
    if bad_frac:
        d[rng.random(d.shape) < bad_frac] = np.inf
        d[rng.random(d.shape) < bad_frac] = -1.0
    return DepthFrame(0.0, d, K, 0)
