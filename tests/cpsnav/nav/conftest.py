"""Shared fixtures of the navigator tests."""

from __future__ import annotations

import pytest


@pytest.fixture(scope="session")
def office_117_run():
    """(world, result) of one lockstep run of gen_office_117 at 320x240 with the suite's robust
    config (law R, no loss, seed 0): the run two traces of session 9 were made on (the squeeze
    in the goal room's door, the far echoes of the start room). Run once for every test using it."""
    from cpsnav.config import load_config
    from hil.lockstep import Lockstep
    from hil.suite import LOSS_SETTINGS, suite_config
    from hil.worldgen import generate_world

    cfg = load_config(None)
    d = cfg.to_dict()
    d["camera"]["width"], d["camera"]["height"] = 320, 240
    d["control"]["law"] = "R"
    cfg = cfg.__class__.from_mapping(d, source="test")
    c = suite_config(cfg, "robust", [loss for loss in LOSS_SETTINGS if loss[0] == "none"][0], 0)
    world = generate_world("office", 117)
    return world, Lockstep(c, world, seed=0).run()
