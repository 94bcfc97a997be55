"""cpsnav's public surface: a small lazy ``__all__`` (for ``cpsnav`` and ``hil``), runtime errors
for bad frames, timeouts that are builtin TimeoutErrors."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

import cpsnav
import hil
from cpsnav.depth import DepthFrame, Intrinsics
from cpsnav.errors import ConfigError, CpsnavError, FrameError, SourceError, SourceTimeout
from cpsnav.guidance import Guidance, GroundModel
from cpsnav.params import GuidanceParams


@pytest.mark.parametrize("pkg", [cpsnav, hil], ids=["cpsnav", "hil"])
def test_all_names_resolve(pkg):
    assert 0 < len(pkg.__all__) <= 16
    for name in pkg.__all__:
        assert getattr(pkg, name) is not None, name
    assert set(pkg.__all__) <= set(dir(pkg))
    with pytest.raises(AttributeError, match="no attribute 'nope'"):
        pkg.nope  # noqa: B018


def test_package_imports_stay_light():
    """``import cpsnav`` loads none of the heavy modules its lazy names point at (not even numpy);
    ``import hil`` (which registers ``sim:`` through cpsnav.depth, hence numpy) loads no cv2 and
    none of the hil modules behind its lazy names."""
    probe = "import sys, {pkg}; print(sorted(m for m in {mods!r} if m in sys.modules))"
    for pkg, mods in (("cpsnav", ("numpy", "cv2", "cpsnav.guidance", "cpsnav.config", "cpsnav.channel")),
                      ("hil", ("cv2", "hil.emulator", "hil.depthcam", "hil.link", "hil.faults", "hil.world"))):
        out = subprocess.run([sys.executable, "-c", probe.format(pkg=pkg, mods=mods)],
                             capture_output=True, text=True, check=True).stdout
        assert out.strip() == "[]", (pkg, out)


def test_emulator_collision_protocol_is_not_called_world():
    from hil import emulator, world

    assert not hasattr(emulator, "World") and "Collider" in emulator.__all__
    assert hil.World is world.World
    assert world.World(name="empty").collides(0.0, 0.0, 0.2) is False  # what Collider asks for


def _frame(depth: np.ndarray) -> DepthFrame:
    h, w = depth.shape[:2]
    return DepthFrame(depth_m=depth, stamp_s=0.0, seq=0, intrinsics=Intrinsics(525.0, 525.0, w / 2, h / 2, w, h))


def test_bad_frames_are_runtime_errors_not_config_errors(tmp_path):
    with pytest.raises(FrameError, match="2-D depth image") as ei:
        Guidance(GuidanceParams()).step(_frame(np.ones((48, 64, 3), np.float32)))
    assert isinstance(ei.value, CpsnavError) and not isinstance(ei.value, ConfigError)
    with pytest.raises(FrameError, match="no frames"):
        GroundModel.from_frames([])
    with pytest.raises(FrameError, match="frame 1"):
        GroundModel.from_frames([np.ones((4, 4)), np.ones((4, 5))])
    # a stored ground model that is not a 2-D map is a bad file (config), not a bad frame
    from cpsnav import guidance

    bad = tmp_path / "g.npz"
    with open(bad, "wb") as fh:
        np.savez(fh, depth_m=np.ones((2, 2, 2), np.float32), n_frames=np.int64(1),
                 format=np.array(guidance._GROUND_FORMAT))
    with pytest.raises(ConfigError, match="not a cpsnav ground model"):
        GroundModel.load(bad)


def test_frame_error_exits_1_through_the_cli(tmp_path, capsys):
    import cv2

    from cpsnav.cli import main

    (tmp_path / "in").mkdir()
    cv2.imwrite(str(tmp_path / "in" / "a.png"), np.full((48, 64), 1500, np.uint16))
    cv2.imwrite(str(tmp_path / "in" / "b.png"), np.full((24, 32), 1500, np.uint16))
    rc = main(["calibrate-ground", str(tmp_path / "in"), "--frames", "2", "--out", str(tmp_path / "g.npz")])
    err = capsys.readouterr().err
    assert rc == 1, err
    assert "frame 1" in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "g.npz").exists()


def test_source_timeout_is_a_timeout_error():
    assert issubclass(SourceTimeout, SourceError) and issubclass(SourceTimeout, TimeoutError)
