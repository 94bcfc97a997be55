"""A whole lockstep run gives the same summary and trace with every numba kernel off (the
CPSNAV_NUMBA=0 fallback: the camera's, the core's and the navigator's numpy code) as with them on."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

import cpsnav._kernels as core_kernels
import cpsnav.nav._kernels as nav_kernels
import hil._kernels as cam_kernels
from cpsnav.cli.sim import parse_loss
from cpsnav.config import load_config
from hil.lockstep import _TRACE_FIELDS, Lockstep

MODULES = (cam_kernels, core_kernels, nav_kernels)

pytestmark = pytest.mark.skipif(not all(m.ENABLED for m in MODULES),
                                reason="numba not importable (or CPSNAV_NUMBA=0): only the numpy path exists here")


@pytest.mark.parametrize("world,mode,loss", [("two_boxes", "robust", "30%/5"), ("cylinder_forest", "robust", None),
                                             ("doorway", "paper", None)])
def test_lockstep_run_is_the_same_with_every_kernel_off(monkeypatch, world, mode, loss):
    cfg = load_config()
    cfg = cfg.replace(camera=replace(cfg.camera, width=160, height=120)).with_guidance_mode(mode)
    if loss:
        spec = parse_loss(loss, "--loss")
        cfg = cfg.with_channels(command=spec, sensor=spec, on_command_loss="hold")
    on = Lockstep(cfg, world, seconds=3.0).run()
    for m in MODULES:
        monkeypatch.setattr(m, "ENABLED", False)
    off = Lockstep(cfg, world, seconds=3.0).run()
    a, b = on.summary.to_dict(), off.summary.to_dict()
    a.pop("wall_time_s"), b.pop("wall_time_s")
    assert a == b
    for k in _TRACE_FIELDS:
        assert np.array_equal(getattr(on.trace, k), getattr(off.trace, k), equal_nan=k not in (
            "reason", "command_lost", "frame_lost")), k
    assert on.summary.distance_m > 0.05      # the robot moved: the kernels had work to do
