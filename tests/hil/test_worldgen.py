"""The seeded world generator (hil.worldgen): deterministic, always valid, loadable."""

from __future__ import annotations

import pytest

from hil.reach import goal_field, goal_reachable
from hil.world import P3DX_RADIUS_M, World
from hil.worldgen import KINDS, GenerationError, GenOptions, generate, generate_world, to_yaml


@pytest.mark.parametrize("kind", KINDS)
def test_same_seed_same_world_other_seed_other_world(kind):
    a, b, c = generate(kind, 3), generate(kind, 3), generate(kind, 4)
    assert a == b
    assert to_yaml(a) == to_yaml(b)
    assert a["obstacles"] != c["obstacles"]


@pytest.mark.parametrize("kind, seed", [("clutter", 0), ("clutter", 1), ("maze", 0), ("maze", 1), ("office", 0)])
def test_generated_world_is_valid_and_round_trips_through_yaml(kind, seed, tmp_path):
    m = generate(kind, seed)
    p = tmp_path / "w.yaml"
    p.write_text(to_yaml(m))
    w = World.load(p)
    g = generate_world(kind, seed)
    assert (w.boxes, w.walls, w.cylinders, w.robot, w.goal, w.bounds) == \
        (g.boxes, g.walls, g.cylinders, g.robot, g.goal, g.bounds)
    assert w.name == f"gen_{kind}_{seed}" and w.description.startswith("Generated: cpsnav worlds generate")
    assert w.robot is not None and w.goal is not None and w.bounds is not None and w.time_limit_s >= 60
    # start and goal free with the margin, goal reachable on the true geometry
    assert w.clearance(w.robot.x_m, w.robot.y_m) >= P3DX_RADIUS_M + 0.15
    assert w.clearance(w.goal.x_m, w.goal.y_m) >= P3DX_RADIUS_M + 0.15
    f = goal_field(w, radius_m=P3DX_RADIUS_M)
    sp = f.shortest_path_m(w.robot.x_m, w.robot.y_m)
    assert 1.0 < sp < 60.0
    stated = float(w.description.split("shortest collision-free path about ")[1].split(" m")[0])
    assert stated == pytest.approx(sp, rel=0.05, abs=0.1)   # from a 0.1 m grid
    assert w.bounds.contains(w.goal.x_m, w.goal.y_m)


def test_redraws_until_valid_and_fails_clearly_when_impossible():
    # a very dense clutter field needs redraws for some seeds, and stays valid
    opts = GenOptions(density=2.5, width_m=6.0, height_m=4.0)
    seen_redraw = False
    for seed in range(6):
        m = generate("clutter", seed, opts)
        seen_redraw |= "(attempt 0)" not in m["description"]
        w = World.from_mapping(m)
        assert goal_reachable(w)
    assert seen_redraw
    with pytest.raises(GenerationError, match="no valid clutter world for seed 0 in 1 attempts"):
        generate("clutter", 0, GenOptions(density=4.0, width_m=5.0, height_m=3.0, max_attempts=1,
                                          radius_m=0.6))


@pytest.mark.parametrize("bad, match", [
    (dict(kind="forest"), "unknown kind 'forest'"),
    (dict(seed=-1), "seed: must be an integer"),
    (dict(seed=1.5), "seed: must be an integer"),
    (dict(options=GenOptions(width_m=1.0)), "width_m: must be between 3 and 40"),
    (dict(options=GenOptions(density=9)), "density: must be between 0 and 4"),
    (dict(options=GenOptions(cell_m=0.5)), "cell_m: must be between"),
])
def test_bad_options_raise_generation_error(bad, match):
    args = {"kind": "clutter", "seed": 0, "options": None, **bad}
    with pytest.raises(GenerationError, match=match):
        generate(args["kind"], args["seed"], args["options"])
