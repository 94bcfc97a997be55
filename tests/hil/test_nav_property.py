"""Property over fresh generated worlds (issue 10): with the robust planner in the loop, no
collision and no stretch of more than 5 s without progress towards a reachable goal.

A seeded loop, not hypothesis: the worlds are fixed by (kind, seed) so CI is deterministic, but
the seeds were fixed before any run and no world was tuned for. Small arenas and 160x120 keep
it within its time budget (~15 s of CPU).
"""

from __future__ import annotations

import functools

import pytest

from cpsnav.config import CameraParams, load_config
from hil.lockstep import simulate
from hil.worldgen import GenOptions, generate_world

#: issue 10 target: no stretch of more than 5 s without progress while a reachable goal remains
MAX_STALL_S = 5.0

CASES = [
    ("clutter", 100, GenOptions(width_m=5.0, height_m=4.0, density=0.8)),
    ("clutter", 101, GenOptions(width_m=5.0, height_m=4.0, density=0.8)),
    ("maze", 100, GenOptions(width_m=5.2, height_m=3.9)),
]


#: cases that do not meet the stall target yet (measured; docs/scenarios.md). Strict: when the
#: navigator gets better and the case passes, this list must shrink.
#: (maze, 100) left it in session 8: 6.7 -> 4.3 s once the sonar's echoes keep the first plan out of
#: the start cell's unseen walls (its goal is still not reached in 40 s)
STALL_KNOWN_FAIL: dict = {}


@functools.lru_cache(maxsize=None)
def _run(kind, seed):
    opts = {(k, s): o for k, s, o in CASES}[(kind, seed)]
    cfg = load_config().replace(camera=CameraParams(width=160, height=120, noise=True))
    w = generate_world(kind, seed, opts)
    return w.name, simulate(cfg, w, seed=seed, seconds=40.0, keep_trace=False).summary


@pytest.mark.parametrize("kind, seed", [(k, s) for k, s, _ in CASES], ids=[f"{k}-{s}" for k, s, _ in CASES])
def test_generated_world_no_collision(kind, seed):
    name, s = _run(kind, seed)
    assert s.goal_reachable is True          # the generator guarantees it
    assert not s.collided, f"{name}: collision at {s.collision_time_s} s"


@pytest.mark.parametrize("kind, seed", [
    pytest.param(k, s, marks=pytest.mark.xfail(strict=True, reason=STALL_KNOWN_FAIL[(k, s)]))
    if (k, s) in STALL_KNOWN_FAIL else (k, s) for k, s, _ in CASES], ids=[f"{k}-{s}" for k, s, _ in CASES])
def test_generated_world_no_stall(kind, seed):
    name, s = _run(kind, seed)
    assert s.max_stall_s <= MAX_STALL_S, (f"{name}: {s.max_stall_s:.1f} s without progress "
                                          f"(stalled {s.stalled_s:.1f} s, goal reached: {s.reached_goal})")
