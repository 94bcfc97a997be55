"""CLI: cpsnav guide / calibrate-ground / analyze, in-process, on generated and real frames."""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np
import pytest

from cpsnav.cli import main

REAL = Path(__file__).resolve().parents[2] / ".." / "shared" / "data" / "real-depth"


def _run(capsys, *argv) -> tuple[int, str, str]:
    rc = main(list(argv))
    out = capsys.readouterr()
    return rc, out.out, out.err


def _write_mm(path: Path, depth_m: np.ndarray) -> Path:
    raw = np.nan_to_num(depth_m * 1000.0, nan=0.0).astype(np.uint16)
    assert cv2.imwrite(str(path), raw)
    return path


KEYS = {"xc_n", "facing", "omega_d", "v_d", "center_depth_m", "obstacle_fraction", "mode"}


def test_guide_generated_and_mirrored(tmp_path, capsys):
    d = np.full((480, 640), 6.0)
    d[240:, 170:300] = 1.2
    a = _write_mm(tmp_path / "a.png", d)
    b = _write_mm(tmp_path / "b.png", d[:, ::-1])
    rc, out, _ = _run(capsys, "guide", str(a))
    ja = json.loads(out)
    assert rc == 0 and KEYS <= set(ja) and ja["mode"] == "paper" and ja["omega_d"] > 0
    rc, out, _ = _run(capsys, "guide", str(b))
    assert json.loads(out)["omega_d"] == pytest.approx(-ja["omega_d"], abs=1e-9)
    rc, out, _ = _run(capsys, "guide", str(a), "--mode", "robust")
    assert json.loads(out)["omega_d"] < 0


def test_calibrate_then_guide_with_ground(tmp_path, capsys):
    floor = np.linspace(4.0, 1.0, 480)[:, None].repeat(640, axis=1)
    fdir = tmp_path / "floor"
    fdir.mkdir()
    for i in range(4):
        _write_mm(fdir / f"{i:03d}.png", floor)
    gfile = tmp_path / "ground.npz"
    rc, _, err = _run(capsys, "calibrate-ground", str(fdir), "--frames", "4", "--out", str(gfile))
    assert rc == 0 and gfile.exists() and "4 frames" in err
    rc, _, err = _run(capsys, "calibrate-ground", str(fdir), "--frames", "4", "--out", str(gfile))
    assert rc == 2 and "exists" in err
    scene = floor.copy()
    scene[300:420, 200:280] -= 0.5
    s = _write_mm(tmp_path / "scene.png", scene)
    dbg = tmp_path / "dbg.png"
    rc, out, _ = _run(capsys, "guide", str(s), "--ground", str(gfile), "--debug", str(dbg))
    j = json.loads(out)
    assert rc == 0 and j["xc_n"] > 0 and 0 < j["obstacle_fraction"] < 0.3
    img = cv2.imread(str(dbg))
    assert img is not None and img.shape == (480, 640, 3)
    # without the ground model the whole floor is an obstacle
    rc, out, _ = _run(capsys, "guide", str(s))
    assert json.loads(out)["obstacle_fraction"] > 0.9


def test_guide_errors(tmp_path, capsys):
    rc, _, err = _run(capsys, "guide", str(tmp_path / "missing.png"))
    assert rc == 1 and "no such file" in err and "Traceback" not in err
    txt = tmp_path / "x.png"
    txt.write_text("hello")
    rc, _, err = _run(capsys, "guide", str(txt))
    assert rc == 1 and len(err.strip().splitlines()) == 1
    img = _write_mm(tmp_path / "ok.png", np.full((48, 64), 2.0))
    rc, _, err = _run(capsys, "guide", str(img), "--ground", str(txt))
    assert rc == 2 and "ground model" in err
    rc, _, err = _run(capsys, "guide", str(img), "--scale", "-1")
    assert rc == 2
    bad = tmp_path / "bad.yaml"
    bad.write_text("kappa9: 1\n")
    rc, _, err = _run(capsys, "guide", str(img), "--config", str(bad))
    assert rc == 2 and "kappa9" in err


def test_guide_all_zero_image_is_safe(tmp_path, capsys):
    img = _write_mm(tmp_path / "z.png", np.zeros((480, 640)))
    rc, out, _ = _run(capsys, "guide", str(img))
    j = json.loads(out)
    assert rc == 0 and j["v_d"] == 0.0 and j["omega_d"] == 0.0 and j["regime"] == "invalid"


@pytest.mark.parametrize("name,opts", [("tum_fr2_desk_slambook2_ch7_1_depth.png", ["--tum"]),
                                       ("slambook2_ch5_rgbd_depth_1.pgm", []),
                                       ("slambook2_ch5_rgbd_depth_2.pgm", []),
                                       ("slambook2_ch5_rgbd_depth_3.pgm", [])])
def test_guide_real_frames(capsys, tmp_path, name, opts):
    path = REAL / name
    if not path.is_file():
        pytest.skip(f"real depth fixture {path} not present (the real frames named in the README are not next to the repo)")
    for mode in ("paper", "robust"):
        rc, out, _ = _run(capsys, "guide", str(path), *opts, "--mode", mode, "--debug", str(tmp_path / "d.png"))
        j = json.loads(out)
        assert rc == 0 and j["mode"] == mode
        assert -1 <= j["xc_n"] <= 1 and 0 <= j["v_d"] <= 0.225 and abs(j["omega_d"]) <= 0.09 * 2
        assert 0.5 < j["obstacle_fraction"] <= 1.0  # no ground model: the whole scene within 4.5 m
        assert 0.9 < j["center_depth_m"] <= 3.0
    # scale matters: the TUM frame read as millimetres is 5x too far (beyond R_max, fuzzy input clamps)
    if opts:
        _, out, _ = _run(capsys, "guide", str(path))
        j = json.loads(out)
        assert j["center_depth_m"] == 3.0 and j["obstacle_fraction"] < 0.1


def test_analyze_wall_json_and_plot(tmp_path, capsys):
    png = tmp_path / "wall.png"
    rc, out, _ = _run(capsys, "analyze", "wall", "--json", "--plot", str(png))
    j = json.loads(out)
    assert rc == 0 and png.stat().st_size > 1000
    assert {"collided", "theta_end_deg", "min_x_rel_m", "t_s"} <= set(j)
    assert not j["collided"] and j["t_s"] == pytest.approx(19.56, abs=0.05)
    assert j["runs"]["eq16_pixel"]["collided"]


def test_analyze_smc_json(tmp_path, capsys):
    png = tmp_path / "smc.png"
    rc, out, _ = _run(capsys, "analyze", "smc", "--case", "line", "--law", "R", "--gains", "p3dx", "--json",
                      "--plot", str(png))
    j = json.loads(out)
    assert rc == 0 and png.stat().st_size > 1000
    assert {"final_error", "t_converge_s", "max_abs_v", "max_abs_omega"} <= set(j)
    assert j["t_converge_s"] == pytest.approx(9.9, abs=1.0) and j["max_abs_v"] <= 1.2
    rc, _, err = _run(capsys, "analyze", "smc", "--case", "line", "--t-end", "-3")
    assert rc == 2


def test_missing_matplotlib_is_one_line(monkeypatch, tmp_path, capsys):
    import builtins

    real_import = builtins.__import__

    def fake(name, *a, **k):
        if name == "matplotlib" or name.startswith("matplotlib."):
            raise ImportError("no matplotlib")
        return real_import(name, *a, **k)

    monkeypatch.setattr(builtins, "__import__", fake)
    rc, _, err = _run(capsys, "analyze", "smc", "--case", "line", "--gains", "p3dx", "--t-end", "1",
                      "--plot", str(tmp_path / "x.png"))
    assert rc == 1 and "matplotlib" in err and len(err.strip().splitlines()) == 1
