"""Load (or, on a cold cache, compile) every numba kernel before a real-time run connects.

The camera's (:mod:`hil._kernels`), the guidance's and guard's (:mod:`cpsnav._kernels`) and the
navigator's (:mod:`cpsnav.nav._kernels`) kernels compile on their first call. From numba's disk
cache that costs about 2 s of CPU; on a cold cache (a fresh install, or the first run after a
kernel changed) it costs about 20 s, and numba holds the GIL while it compiles. Inside the first
control tick of ``cpsnav run`` or ``sim --realtime`` that starves the driver's reader thread past
its lost-link limit (0.5 s): the run ends "the link is lost" before the robot has moved. So those
commands call :func:`warm_kernels` first, before they open the robot's port.

It runs one short lockstep simulation per guidance mode on a small built-in world (an obstacle in
view, a goal behind it), at the config's camera resolution and with its parameters, so every
kernel is called with the argument types of a real run. ``tests/hil/test_warm.py`` checks that a
different run afterwards compiles nothing new.
"""

from __future__ import annotations

import time

__all__ = ["warm_kernels", "kernel_signatures"]

# a box and a cylinder in view within the first second, a goal behind them
_WORLD = {
    "name": "warm_up",
    "description": "kernel warm-up (hil/warm.py)",
    "robot": {"x_m": 0.0, "y_m": 0.0, "theta_rad": 0.0},
    "goal": {"x_m": 3.0, "y_m": 0.0, "radius_m": 0.4},
    "bounds": {"x_min_m": -1.0, "x_max_m": 4.0, "y_min_m": -2.0, "y_max_m": 2.0, "walled": True},
    "time_limit_s": 10.0,
    "obstacles": [
        {"box": {"x_m": 1.3, "y_m": 0.25, "length_m": 0.4, "width_m": 0.4, "height_m": 0.6}},
        {"cylinder": {"x_m": 1.6, "y_m": -0.5, "radius_m": 0.15, "height_m": 0.8}},
    ],
}
_SECONDS = 1.0


def _modules():
    from cpsnav import _kernels as core
    from cpsnav.nav import _kernels as nav
    from hil import _kernels as cam

    return (core, nav, cam)


def kernel_signatures() -> dict[str, int]:
    """Every compiled kernel (``module.name``) with its number of compiled signatures."""
    out: dict[str, int] = {}
    for mod in _modules():
        for name, obj in vars(mod).items():
            sigs = getattr(obj, "signatures", None)
            if sigs is not None and hasattr(obj, "py_func"):
                out[f"{mod.__name__}.{name}"] = len(sigs)
    return out


def warm_kernels(config) -> float:
    """Call every kernel once (see the module docstring); the CPU seconds it took. A no-op
    (0.0) when the kernels are off (``CPSNAV_NUMBA=0`` or no numba)."""
    if not any(m.ENABLED for m in _modules()):
        return 0.0
    from hil.lockstep import simulate
    from hil.world import World

    world = World.from_mapping(_WORLD, name=_WORLD["name"], source="<warm-up>")
    t0 = time.process_time()
    for mode in ("paper", "robust"):
        simulate(config.with_guidance_mode(mode), world, seconds=_SECONDS, keep_trace=False)
    return time.process_time() - t0
