"""Load (or, on a cold cache, compile) every numba kernel before a real-time run connects.

The camera's (:mod:`hil._kernels`), the guidance's and guard's (:mod:`cpsnav._kernels`) and the
navigator's (:mod:`cpsnav.nav._kernels`) kernels compile on their first call. From numba's disk
cache that costs about 2 s of CPU; on a cold cache (a fresh install, or the first run after a
kernel changed) it costs about 20 s, and numba holds the GIL while it compiles. Inside the first
control tick of ``cpsnav run`` or ``sim --realtime`` that starves the driver's reader thread past
its lost-link limit (0.5 s): the run ends "the link is lost" before the robot has moved. So those
commands call :func:`warm_kernels` first, before they open the robot's port.

It runs one short lockstep simulation per guidance mode on a shipped world (boxes and
cylinders in view from the start, a goal behind them), at the config's camera resolution and with its parameters, so every
kernel is called with the argument types of a real run. ``tests/hil/test_warm.py`` checks that a
different run afterwards compiles nothing new.
"""

from __future__ import annotations

import time

__all__ = ["warm_kernels", "kernel_signatures"]

_WORLD = "cluttered_room"   # shipped: boxes and cylinders in view from the start, a goal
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
    from hil.lockstep import resolve_world, simulate

    world = resolve_world(_WORLD)
    t0 = time.process_time()
    for mode in ("paper", "robust"):
        simulate(config.with_guidance_mode(mode), world, seconds=_SECONDS, keep_trace=False)
    return time.process_time() - t0
