"""Fuzzy linear-velocity guidance (paper Sec. III-D, Tables I/II, eq. 4; docs/paper.md §5.2).

Input: the depth of the image centre [m], clamped to [0, max_input_m]. Three rules, Near -> Slow,
Closer -> Medium, Far -> Fast, and eq. (4) v_d = Σ µ_i·v_i with v_i the peak of output set i (an
unnormalised weighted sum; the paper calls it averaging). Shape "R" (default) makes Far a right
shoulder, which gives v_d = 0.1·d on [0, 2.25] m and 0.225 m/s beyond with the default sets;
shape "triangles" keeps three pure triangles (v_d falls back to 0 at 3 m - for comparison only).
"""

from __future__ import annotations

import math

from cpsnav.params import FuzzyParams

__all__ = ["memberships", "fuzzy_speed"]


def _tri(x: float, c: float, h: float) -> float:
    return max(0.0, 1.0 - abs(x - c) / h)


def memberships(depth_m: float, params: FuzzyParams | None = None) -> tuple[float, float, float]:
    """(µ_near, µ_closer, µ_far) of the clamped input. NaN input counts as ``open_space_depth_m``."""
    p = params or FuzzyParams()
    d = float(depth_m)
    if not math.isfinite(d):
        d = p.open_space_depth_m if math.isnan(d) else p.max_input_m
    d = min(max(d, 0.0), p.max_input_m)
    c0, c1, c2 = p.centers_m
    h = p.half_width_m
    mu_far = _tri(d, c2, h)
    if p.shape == "R" and d >= c2:
        mu_far = 1.0
    return (_tri(d, c0, h), _tri(d, c1, h), mu_far)


def fuzzy_speed(depth_m: float, params: FuzzyParams | None = None) -> float:
    """Eq. (4): v_d = Σ µ_i(depth)·v_i [m/s]; always finite and >= 0."""
    p = params or FuzzyParams()
    mu = memberships(depth_m, p)
    return float(sum(m * v for m, v in zip(mu, p.v_peaks_mps)))
