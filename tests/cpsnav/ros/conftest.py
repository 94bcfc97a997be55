"""A real ROS 1 master (``roscore`` on a free port, torn down at the end) and an emulated robot
for the ROS tests. They skip, saying why, only when Debian's ROS 1 is absent; CI installs it
(tools/bootstrap.sh)."""

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent))
import _rosutil  # noqa: E402


@pytest.fixture(scope="session")
def roscore(tmp_path_factory):
    yield from _rosutil._roscore(tmp_path_factory)


@pytest.fixture(autouse=True)
def _no_dead_nodes_on_the_master(request):
    """Every test on the shared master starts and ends without the registrations of nodes that
    are gone (see :func:`_rosutil.forget_dead_nodes`)."""
    if "roscore" not in request.fixturenames:
        yield
        return
    request.getfixturevalue("roscore")
    _rosutil.forget_dead_nodes()
    yield
    _rosutil.forget_dead_nodes()


@pytest.fixture
def emulator(tmp_path):
    yield from _rosutil._emulator(tmp_path)


@pytest.fixture(scope="session")
def ros_node(roscore):
    """rospy in the test process (one node per process: session scope)."""
    import rospy

    rospy.init_node("cpsnav_test_probe", anonymous=True, disable_signals=True)
    return rospy


@pytest.fixture(scope="session")
def camera_kernels():
    """Compile (or load) the numba kernels of the loop and the synthetic camera once, before any
    process of a timed comparison starts: one short lockstep ``cpsnav sim`` renders frames and
    runs the guard and the navigator. numba caches the kernels on disk (``__pycache__``), so the
    nodes and ``sim --realtime`` started later load them. On a cold cache (a fresh clone) this
    compiles for ~20 s of CPU (2 s warm); the camera's first render alone takes ~5 s, and
    ``sim --realtime`` starts its run clock before its first frame: its goal time came out late
    by the compile, past the split test's tolerance (the split's controller waits for the
    sensor's first frame, so the sensor's compile does not count there)."""
    import subprocess

    r = subprocess.run([sys.executable, "-m", "cpsnav", "sim", "two_boxes", "--seconds", "1", "--json"],
                       cwd=_rosutil.ROOT, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr[-1000:]
