import numpy as np
import pytest

from cpsnav.depth import Intrinsics, open_source
from cpsnav.depthconv import mm_to_m, tum_to_m
from cpsnav.errors import SourceError


def test_pgm_millimetres_match_documented_stats(real_dir):
    with open_source(str(real_dir / "slambook2_ch5_rgbd_depth_1.pgm")) as src:
        f = src.read()
        assert src.read() is None
    assert f.depth_m.dtype == np.float32 and f.depth_m.shape == (480, 640)
    valid = f.depth_m[np.isfinite(f.depth_m)]
    assert abs(1 - valid.size / f.depth_m.size - 0.319) < 0.001
    assert valid.min() == pytest.approx(0.946, abs=1e-4) and valid.max() == pytest.approx(9.823, abs=1e-4)
    assert f.intrinsics == Intrinsics.kinect_v1() and f.seq == 0 and f.stamp_s == 0.0


def test_tum_png_needs_tum_option_and_scale_is_equivalent(real_dir):
    import cv2

    path = real_dir / "tum_fr2_desk_slambook2_ch7_1_depth.png"
    raw = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    tum = open_source(f"{path}?tum=1").read().depth_m
    assert np.array_equal(tum, tum_to_m(raw), equal_nan=True)
    assert np.nanmedian(tum) == pytest.approx(1.502, abs=1e-3)
    assert np.array_equal(open_source(f"file:{path}?scale=0.2").read().depth_m, tum, equal_nan=True)
    assert np.array_equal(open_source(str(path)).read().depth_m, mm_to_m(raw), equal_nan=True)  # default mm


def test_glob_directory_fps_and_intrinsics_override(real_dir, tmp_path):
    frames = list(open_source(f"file:{real_dir}/*.pgm?fps=10&fx=600&cx=320"))
    assert [f.seq for f in frames] == [0, 1, 2]
    assert [f.stamp_s for f in frames] == [0.0, 0.1, 0.2]
    assert frames[0].intrinsics == Intrinsics(600.0, 600.0, 320.0, 249.7, 640, 480)
    # a directory: only .png/.pgm, sorted; looping restarts
    import shutil

    for p in sorted(real_dir.glob("*.pgm")):
        shutil.copy(p, tmp_path / p.name)
    (tmp_path / "notes.txt").write_text("x")
    with open_source(f"file:{tmp_path}?loop=1") as src:
        seqs = [src.read().seq for _ in range(5)]
    assert seqs == [0, 1, 2, 3, 4]


def test_smaller_image_gets_rescaled_intrinsics(tmp_path):
    import cv2

    img = np.full((240, 320), 1500, np.uint16)
    p = tmp_path / "half.png"
    cv2.imwrite(str(p), img)
    f = open_source(str(p)).read()
    assert (f.intrinsics.width, f.intrinsics.height) == (320, 240)
    assert f.intrinsics.fx == pytest.approx(520.9 / 2)
    assert np.array_equal(f.depth_m, mm_to_m(img))


@pytest.mark.parametrize("url_tail, needle", [
    ("?scale=abc", "scale"),
    ("?tum=yes", "tum"),
    ("?tum=1&scale=0.2", "either"),
    ("?fsp=30", "unknown option"),
    ("?fps=0", "fps"),
    ("?fps=nan", "finite"),
])
def test_bad_options_are_one_line_errors(real_dir, url_tail, needle):
    with pytest.raises(SourceError, match=needle) as ei:
        open_source(f"file:{real_dir / 'slambook2_ch5_rgbd_depth_1.pgm'}{url_tail}")
    assert "\n" not in str(ei.value)


def test_wrong_file_types_and_missing_paths(tmp_path):
    import cv2

    (tmp_path / "t.png").write_text("not an image")
    rgb = tmp_path / "rgb.png"
    cv2.imwrite(str(rgb), np.zeros((4, 4, 3), np.uint8))
    gray8 = tmp_path / "g8.png"
    cv2.imwrite(str(gray8), np.zeros((4, 4), np.uint8))
    cases = [(tmp_path / "t.png", "not a readable"), (rgb, "16-bit"), (gray8, "16-bit"),
             (tmp_path / "nope.png", "no such"), (tmp_path / "empty", "no such")]
    for path, needle in cases:
        with pytest.raises(SourceError, match=needle):
            open_source(str(path))
    (tmp_path / "emptydir").mkdir()
    with pytest.raises(SourceError, match="no .png/.pgm"):
        open_source(f"file:{tmp_path / 'emptydir'}")
    with pytest.raises(SourceError, match="matches no files"):
        open_source(f"file:{tmp_path}/*.pgm")


def test_read_after_close_is_an_error(real_dir):
    src = open_source(str(real_dir / "slambook2_ch5_rgbd_depth_2.pgm"))
    src.close()
    src.close()
    with pytest.raises(SourceError, match="after close"):
        src.read()
