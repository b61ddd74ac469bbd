"""Real OpenSim data (tests/conftest.py's shared_data(): skipped with a reason when absent): the
tests of tests/unit/io/test_markers_trc.py that need it; that file's docstring says what is checked and against what."""

from __future__ import annotations

import numpy as np
from conftest import shared_data

from lbmsk.io.trc import read_trc

HEADER = ("PathFileType\t4\t(X/Y/Z)\tx.trc\n"
          "DataRate\tCameraRate\tNumFrames\tNumMarkers\tUnits\tOrigDataRate\tOrigDataStartFrame\tOrigNumFrames\n"
          "100\t100\t3\t2\t{units}\t100\t1\t3\n"
          "Frame#\tTime\tA\t\t\tB\t\t\n"
          "\t\tX1\tY1\tZ1\tX2\tY2\tZ2\n\n")


def test_real_opensim_trials():
    folder = shared_data("opensim_gait2354_walk1")
    static = read_trc(folder / "subject01_static.trc")
    walk = read_trc(folder / "subject01_walk1.trc")
    assert static.n_frames == 300 and len(static.labels) == 49
    assert walk.n_frames == 151 and len(walk.labels) == 41
    np.testing.assert_allclose(walk.time[[0, -1]], [0.0, 2.5], atol=0.01)
    # mm -> m, Y up: the ASIS about 1 m above the floor, the right one on +Z
    asis_r, asis_l = static.marker("R.ASIS"), static.marker("L.ASIS")
    assert 0.9 < asis_r[:, 1].mean() < 1.2 and asis_r[:, 2].mean() > asis_l[:, 2].mean()
    assert not np.isnan(walk.ground_p_markers).any()
