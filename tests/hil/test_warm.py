"""hil.warm: after the warm-up, a different real run compiles no kernel (so `cpsnav run` and
`sim --realtime` never compile inside a control tick, where numba holds the GIL past the
driver's lost-link limit)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]

_PROBE = textwrap.dedent("""
    import dataclasses, json
    from cpsnav.config import ChannelSpec, load_config
    from hil.lockstep import simulate
    from hil.warm import kernel_signatures, warm_kernels

    cfg = load_config(None)
    warm_kernels(cfg)
    before = kernel_signatures()
    # other worlds, another resolution, loss on both links, both modes
    small = cfg.replace(camera=dataclasses.replace(cfg.camera, width=320, height=240))
    lossy = small.with_channels(sensor=ChannelSpec.burst_loss(0.1, 0.3, seed=1), command=ChannelSpec.burst_loss(0.0857, 0.2, seed=2))
    for c, world in ((lossy, "cylinder_forest"), (cfg, "start_in_corner")):
        for mode in ("robust", "paper"):
            simulate(c.with_guidance_mode(mode), world, seconds=4.0, keep_trace=False)
    after = kernel_signatures()
    print(json.dumps({"before": before, "after": after}))
""")


def _probe(env_extra: dict) -> dict:
    env = {**os.environ, **env_extra, "PYTHONPATH": str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", "")}
    out = subprocess.run([sys.executable, "-c", _PROBE], capture_output=True, text=True, env=env, timeout=600)
    assert out.returncode == 0, out.stderr[-2000:]
    return json.loads(out.stdout.strip().splitlines()[-1])


def test_a_run_after_the_warm_up_compiles_nothing_new():
    got = _probe({})
    if not got["before"]:
        pytest.skip("numba is not installed: the numpy fallback has nothing to compile")
    before, after = got["before"], got["after"]
    assert set(before) == set(after)
    grew = {k: (before[k], after[k]) for k in after if after[k] != before[k]}
    assert not grew, f"kernels compiled after the warm-up: {grew}"
    # the warm-up itself reached the per-tick kernels of every package
    for name in ("cpsnav._kernels.segment_roi", "cpsnav._kernels.guard_points", "cpsnav.nav._kernels.sweep_rounds",
                 "hil._kernels.noisy_depth"):
        assert before[name] >= 1, name


def test_warm_up_is_a_no_op_without_kernels():
    from cpsnav.config import load_config

    out = subprocess.run([sys.executable, "-c", "from cpsnav.config import load_config; from hil.warm import warm_kernels;"
                          " print(warm_kernels(load_config(None)))"], capture_output=True, text=True, timeout=120,
                         env={**os.environ, "CPSNAV_NUMBA": "0",
                              "PYTHONPATH": str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", "")})
    assert out.returncode == 0, out.stderr
    assert float(out.stdout.strip()) == 0.0
    assert load_config(None)  # the parent is untouched
