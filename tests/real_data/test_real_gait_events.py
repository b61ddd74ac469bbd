"""Real OpenSim data (tests/conftest.py's shared_data(): skipped with a reason when absent): the
tests of tests/unit/report/test_gait_events.py that need it; that file's docstring says what is checked and against what."""

from __future__ import annotations

from conftest import shared_data

from lbmsk.report.gait_events import gait_events_from_loads

RATE_HZ = 1000.0
PEAK_N = 800.0
THRESHOLD_N = 20.0
# (contact start, contact end) of each half-sine stance phase (s)
STANCES = [(0.2137, 0.9011), (1.3523, 2.0459), (2.4871, 3.1733)]


def test_real_gait2354_walk_events_make_sense():
    from lbmsk.io.external_loads import external_loads_from_files

    folder = shared_data("opensim_gait2354_walk1")
    events = gait_events_from_loads(external_loads_from_files(folder / "subject01_walk1_grf.xml"))
    assert sorted(events) == ["l", "r"]
    for side, e in events.items():
        cycles = e.cycles()
        assert len(cycles) == 1, (side, e)
        c = cycles[0]
        assert 0.9 < c.duration < 1.4  # a walking stride, s
        assert 58.0 < c.stance_percent < 68.0, (side, c.stance_percent)  # ~60 % stance
    right, left = events["r"].cycles()[0], events["l"].cycles()[0]
    # the left heel strikes during the right stance, near its end (double support ~ 10-15 % of the stride)
    assert right.start < left.start < right.toe_off
    assert 5.0 < 100 * (right.toe_off - left.start) / right.duration < 20.0
    # the same events from the force file alone (OpenSim's column names detected, as lbmsk id --grf does)
    alone = gait_events_from_loads(external_loads_from_files(None, folder / "subject01_walk1_grf.mot"))
    assert alone["r"].heel_strikes == events["r"].heel_strikes
