"""A Ctrl-C that lands inside a bag write is held until the write is complete, so the bag
keeps every record handed to it and can still be closed with its index."""

import os
import signal

import numpy as np
import pytest

from cpsnav.depth import DepthFrame, Intrinsics
from cpsnav.record import Recorder, read_recording


@pytest.mark.parametrize("name", ["run.bag", "run.mcap"])
def test_sigint_inside_write_is_deferred(tmp_path, name):
    rec = Recorder(tmp_path / name)
    real_write = rec._writer.write
    calls = []

    def write_and_interrupt(*a, **kw):
        if not calls:
            os.kill(os.getpid(), signal.SIGINT)  # arrives while the record is being written
        calls.append(1)
        return real_write(*a, **kw)

    rec._writer.write = write_and_interrupt
    frame = DepthFrame(1.0, np.full((4, 6), 1.5, np.float32), Intrinsics(5, 5, 3, 2, 6, 4), 0)
    with pytest.raises(KeyboardInterrupt):
        rec.write_depth(frame, camera_info=False)
    assert len(calls) == 1 and rec.counts[rec.topics["depth"]] == 1
    rec.write_command(1.1, 0.2, 0.1)
    rec.close()
    got = read_recording(rec.path, strict=True)
    assert len(got.depth) == 1 and np.array_equal(got.depth[0].depth_m, frame.depth_m)
