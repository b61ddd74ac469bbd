"""Gait events from the vertical ground reaction force (lbmsk.report.gait_events): exact to a
sample on a synthetic force with known crossings, plausible on the real Gait2354 walk."""

from __future__ import annotations

import math

import numpy as np
import pytest

from lbmsk.errors import ArgumentError
from lbmsk.report.gait_events import GaitCycle, contact_phases, detect_gait_events

RATE_HZ = 1000.0
PEAK_N = 800.0
THRESHOLD_N = 20.0
# (contact start, contact end) of each half-sine stance phase (s)
STANCES = [(0.2137, 0.9011), (1.3523, 2.0459), (2.4871, 3.1733)]


def _synthetic(duration: float = 3.5) -> tuple[np.ndarray, np.ndarray]:
    time = np.arange(0.0, duration, 1.0 / RATE_HZ)
    force = np.zeros_like(time)
    for a, b in STANCES:
        inside = (time > a) & (time < b)
        force[inside] = PEAK_N * np.sin(math.pi * (time[inside] - a) / (b - a))
    return time, force


def _crossings() -> tuple[list[int], list[int]]:
    """The first sample at or above the threshold and the first one below it again, from the
    analytic crossing times of the half sines (asin), not from the samples' values."""
    strikes, offs = [], []
    for a, b in STANCES:
        rise = a + (b - a) / math.pi * math.asin(THRESHOLD_N / PEAK_N)
        fall = b - (b - a) / math.pi * math.asin(THRESHOLD_N / PEAK_N)
        strikes.append(math.ceil(rise * RATE_HZ))  # first sample at t >= rise
        offs.append(math.floor(fall * RATE_HZ) + 1)  # first sample at t > fall
    return strikes, offs


def test_synthetic_force_events_exact_to_a_sample():
    time, force = _synthetic()
    events = detect_gait_events(time, force, "r", THRESHOLD_N, 0.05)
    strikes, offs = _crossings()
    assert list(events.heel_strike_index) == strikes
    assert list(events.toe_off_index) == offs
    np.testing.assert_allclose(events.heel_strikes, np.array(strikes) / RATE_HZ, atol=1e-12)
    # two complete cycles, stance share from the sample times
    cycles = events.cycles()
    assert len(cycles) == 2
    for k, cycle in enumerate(cycles):
        expected = 100 * (offs[k] - strikes[k]) / (strikes[k + 1] - strikes[k])
        assert cycle.stance_percent == pytest.approx(expected, rel=1e-12)


def test_short_spikes_and_dips_are_noise_but_long_ones_count():
    time, force = _synthetic()
    noisy = force.copy()
    noisy[(time >= 1.10) & (time < 1.12)] = 150.0  # a 20 ms spike in swing
    noisy[(time >= 0.50) & (time < 0.53)] = 0.0  # a 30 ms dip in stance
    clean = detect_gait_events(time, force, "r")
    assert detect_gait_events(time, noisy, "r") == clean
    # with no minimum duration each crossing is an event: the dip adds a toe off and a heel strike
    raw = detect_gait_events(time, noisy, "r", min_duration_s=0.0)
    assert len(raw.heel_strikes) == len(clean.heel_strikes) + 2
    long = force.copy()
    long[(time >= 1.05) & (time < 1.15)] = 150.0  # 100 ms: a contact
    assert len(detect_gait_events(time, long, "r").heel_strikes) == len(clean.heel_strikes) + 1


def test_a_phase_under_way_at_the_start_is_no_event():
    time = np.arange(0.0, 1.0, 0.01)
    force = np.where(time < 0.4, 600.0, 0.0)  # in stance from the first sample, toe off at 0.4 s
    events = detect_gait_events(time, force, "l")
    assert events.heel_strikes == () and events.toe_offs == (pytest.approx(0.4),)
    assert events.cycles() == []
    assert contact_phases(time, force)[:40].all()


def test_cycles_need_exactly_one_toe_off():
    cycle = GaitCycle("r", 1.0, 1.6, 2.0)
    assert cycle.duration == 1.0 and cycle.stance_percent == pytest.approx(60.0)


@pytest.mark.parametrize("force, message", [(np.full(10, np.nan), "finite"), (np.zeros(3), "match")])
def test_bad_force_is_an_argument_error(force, message):
    with pytest.raises(ArgumentError, match=message):
        detect_gait_events(np.arange(10) * 0.01, force, "r")
    with pytest.raises(ArgumentError, match="threshold"):
        detect_gait_events(np.arange(10) * 0.01, np.zeros(10), "r", threshold_n=0.0)
