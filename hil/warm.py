"""Load (or, on a cold cache, compile) every numba kernel before a real-time run connects.

The camera's (:mod:`hil._kernels`), the guidance's and guard's (:mod:`cpsnav._kernels`) and the
navigator's (:mod:`cpsnav.nav._kernels`) kernels compile on their first call. From numba's disk
cache that costs about 2 s of CPU; on a cold cache (a fresh install, or the first run after a
kernel changed) it costs about 20 s, and numba holds the GIL while it compiles. Inside the first
control tick of ``cpsnav run`` or ``sim --realtime`` that starves the driver's reader thread past
its lost-link limit (0.5 s): the run ends "the link is lost" before the robot has moved. So those
commands call :func:`warm_kernels` first, before they open the robot's port.

It runs a 2 s lockstep simulation per guidance mode on two shipped worlds (obstacles in view
from the start, one within the governor's reach, a goal behind them) with the config's
parameters on a 160x120 image (numba compiles per argument type, not per size), so that every
kernel is called with the argument types of a real run. ``tests/hil/test_warm.py`` checks that a
different run afterwards compiles nothing new.
"""

from __future__ import annotations

import time

__all__ = ["warm_kernels", "kernel_signatures"]

#: shipped worlds: boxes and cylinders in view from the start with a goal behind them
#: (cluttered_room), and a wall within the governor's reach from the first tick (close_wall_start:
#: the guard's nearest-point and admissibility kernels run only with remembered points that near)
_WORLDS = ("cluttered_room", "close_wall_start")
_SECONDS = 2.0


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

    import dataclasses

    # a small image: kernels are compiled per argument type, not per size
    config = config.replace(camera=dataclasses.replace(config.camera, width=160, height=120))
    t0 = time.process_time()
    for name in _WORLDS:
        world = resolve_world(name)
        for mode in ("paper", "robust"):
            simulate(config.with_guidance_mode(mode), world, seconds=_SECONDS, keep_trace=False)
    return time.process_time() - t0
