"""MTG parameters and torques against the paper's numbers (Tables 4-5) and closed forms (Eqs. 5-9)."""

from __future__ import annotations

import csv
import itertools
import math
import warnings

import _paper_reference as paper
import numpy as np
import pytest

from lbmsk import Subject
from lbmsk.errors import DataFileError, LbmskError, SubjectRangeWarning
from lbmsk.model.coordinates import JOINT_NAMES
from lbmsk.muscle.activation import activation_rate, excitation_from_activation
from lbmsk.muscle.overrides import load_overrides
from lbmsk.muscle.parameters import DIRECTIONS, DOF_CODES, mtg_parameters, peak_torque_regression
from lbmsk.muscle.torques import (
    MTGBuffers,
    capacities,
    joint_torque,
    mtg_terms,
    optimum_angle,
    passive_torque,
    torque_angle,
    torque_velocity,
)
from lbmsk.resources import data_dir

KFE_R = JOINT_NAMES.index("knee_angle_r")
ADPF_R = JOINT_NAMES.index("ankle_angle_r")


def subject(*args, **kwargs) -> Subject:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", SubjectRangeWarning)
        return Subject(*args, **kwargs)


def strength_rows() -> list[dict[str, str]]:
    with open(data_dir() / "strength.csv", newline="", encoding="utf-8") as handle:
        return list(csv.DictReader(handle))


def joints_rows() -> dict[tuple[str, str], dict[str, str]]:
    with open(data_dir() / "joints.csv", newline="", encoding="utf-8") as handle:
        return {(r["dof"], r["direction_sign"]): r for r in csv.DictReader(handle) if r["dof"] in DOF_CODES}


def table5_tolerance(resid: str) -> float:
    return min(1.3, max(0.2, abs(float(resid)) + 0.05))


# --------------------------------------------------------------------------------------------
# Table 5 and Eq. 6
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize("sex", ["F", "M"])
def test_table5_torques_at_reference_subjects(sex):
    """Eq. 6 (w = 0, unknown dominance, no temperature) reproduces each Table 5 torque within its
    documented residual, and the residual is the documented one (model - table)."""
    rows = strength_rows()
    assert len(rows) == 14
    shape = (2, 7)
    age, height, mass, torque, resid = (np.zeros(shape) for _ in range(5))
    for r in rows:
        i, k = DIRECTIONS.index(r["direction"]), DOF_CODES.index(r["dof"])
        age[i, k], height[i, k], mass[i, k] = (float(r[f"{sex}_{c}"]) for c in ("age_yr", "height_m", "mass_kg"))
        torque[i, k], resid[i, k] = float(r[f"{sex}_torque_Nm"]), float(r[f"resid_{sex}_Nm"])
    model = peak_torque_regression(1.0 if sex == "M" else 0.0, age, height, mass)
    tolerance = np.vectorize(lambda x: table5_tolerance(str(x)))(resid)
    assert np.all(np.abs(model - torque) <= tolerance), (model - torque)
    np.testing.assert_allclose(model - torque, resid, atol=0.006)
    assert np.max(np.abs(model - torque)) <= 1.3


def test_table5_through_mtg_parameters():
    """The same through mtg_parameters for every adult reference subject, both sides, both signs."""
    checked = 0
    for r in strength_rows():
        i, k = DIRECTIONS.index(r["direction"]), DOF_CODES.index(r["dof"])
        for sex, name in (("F", "female"), ("M", "male")):
            age = float(r[f"{sex}_age_yr"])
            if age < 18:  # Subject is for adults; the regression itself is tested above
                continue
            p = mtg_parameters(subject(name, age, float(r[f"{sex}_height_m"]), float(r[f"{sex}_mass_kg"])))
            tol = table5_tolerance(r[f"resid_{sex}_Nm"])
            sign = 1.0 if r["direction"] == "+" else -1.0
            for j in (k, k + 7):
                assert p.tau0[i, j] * sign > 0
                assert abs(abs(p.tau0[i, j]) - float(r[f"{sex}_torque_Nm"])) <= tol
                assert p.side_factor[i, j] == pytest.approx(1.0)
                assert p.activity_factor[i, j] == 1.0 and p.temperature_factor[i, j] == 1.0
            checked += 1
    assert checked == 26  # AAA's female subjects are 16.9 yr


def test_side_factor():
    for dominant, right, left in (("right", 1.045, 0.955), ("left", 0.955, 1.045), ("unknown", 1.0, 1.0)):
        p = mtg_parameters(subject("male", 30, 1.8, 80, dominant=dominant))
        np.testing.assert_allclose(p.side_factor[:, :7], right, rtol=0, atol=1e-12)
        np.testing.assert_allclose(p.side_factor[:, 7:], left, rtol=0, atol=1e-12)
    base = mtg_parameters(subject("male", 30, 1.8, 80))
    dom = mtg_parameters(subject("male", 30, 1.8, 80, dominant="left"))
    np.testing.assert_allclose(dom.tau0[:, 7:], base.tau0[:, 7:] * 1.045)
    np.testing.assert_allclose(dom.tau0[:, :7], base.tau0[:, :7] * 0.955)


@pytest.mark.parametrize("w", [0, 1, 3, 7.5])
def test_activity_factor(w):
    p = mtg_parameters(subject("female", 30, 1.65, 60, workouts_per_week=w))
    np.testing.assert_allclose(p.activity_factor, 1 + 0.065 * w)
    base = mtg_parameters(subject("female", 30, 1.65, 60))
    np.testing.assert_allclose(p.tau0, base.tau0 * (1 + 0.065 * w))


@pytest.mark.parametrize("temperature, factor", [(20, 1.108), (30, 1.300), (40, 1.492), (None, 1.0)])
def test_temperature_factor(temperature, factor):
    p = mtg_parameters(subject("male", 30, 1.8, 80, skin_temperature=temperature))
    np.testing.assert_allclose(p.temperature_factor, factor, atol=5e-4)
    if temperature is not None:  # the verbatim formula, not just the three rounded values
        g = 10 + 20 / math.pi * math.atan((temperature - 30) * math.pi / 20)
        np.testing.assert_allclose(p.temperature_factor, 1 + 0.03 * g, rtol=1e-12)


def test_tau0_is_regression_times_factors_and_signed():
    p = mtg_parameters(subject("female", 40, 1.7, 70, dominant="right", workouts_per_week=2, skin_temperature=33))
    expected = np.array([[1.0], [-1.0]]) * p.tau0_regression * p.side_factor * p.activity_factor * p.temperature_factor
    np.testing.assert_allclose(p.tau0, expected, rtol=1e-14)
    assert np.all(p.tau0[0] > 0) and np.all(p.tau0[1] < 0)
    # Decision 4: identical rows on both sides apart from the side factor.
    np.testing.assert_array_equal(p.tau0_regression[:, :7], p.tau0_regression[:, 7:])
    np.testing.assert_array_equal(p.poly[:, :7], p.poly[:, 7:])
    np.testing.assert_array_equal(p.theta_min[:7], p.theta_min[7:])


def test_table4_rows_for_each_sex():
    rows = joints_rows()
    for sex, col in (("male", "theta_max_M_rad"), ("female", "theta_max_F_rad")):
        p = mtg_parameters(subject(sex, 30, 1.75, 70))
        for k, dof in enumerate(DOF_CODES):
            assert p.theta_max[k] == float(rows[(dof, "+")][col])
            assert p.theta_min[k] == float(rows[(dof, "-")][col])
            for i, d in enumerate(DIRECTIONS):
                assert p.omega_max[i, k] == float(rows[(dof, d)]["omega_max_abs_rad_s"])
                assert list(p.poly[i, k]) == [float(rows[(dof, d)][c]) for c in ("p1", "p2", "p3")]
        assert np.all(p.theta_min < 0) and np.all(p.theta_max > 0)


def test_activation_time_constants():
    p = mtg_parameters(subject("male", 25, 1.8, 80))
    assert p.t_act == pytest.approx(0.04625)  # 40 + 0.25 * 25 ms
    assert p.t_deact == pytest.approx(4 * 0.04625)


def test_provenance():
    p = mtg_parameters(subject("male", 25, 1.8, 80))
    assert p.provenance_of("tau0", "knee_angle_r", "+") == "paper"
    assert p.provenance_of("poly", "ankle_adduction_l", "-") == "estimate"  # AAA- polynomial (E)
    assert p.provenance_of("poly", "ankle_adduction_l", "+") == "paper"
    assert p.provenance_of("omega_max", "hip_flexion_r", "+") == "estimate"  # decision 7
    assert p.provenance_of("theta_max", "hip_flexion_r") == "estimate"  # male HFE+ θmax (E)
    assert p.provenance_of("k1", "hip_flexion_r") == "estimate"  # decision 10
    assert p.provenance_of("gamma", "hip_flexion_r", "+") == "paper"
    assert p.provenance["t_act"] == "paper" and p.source["poly:ankle_adduction_l:-"] == "E"
    f = mtg_parameters(subject("female", 25, 1.65, 60))
    assert f.provenance_of("theta_min", "knee_angle_r") == "estimate"  # female KFE- θmax (E)
    assert f.provenance_of("theta_max", "hip_flexion_r") == "paper"
    assert set(p.provenance.values()) <= {"paper", "estimate"}
    assert len([k for k in p.provenance if k.startswith("tau0:")]) == 28


# --------------------------------------------------------------------------------------------
# Overrides
# --------------------------------------------------------------------------------------------


def test_overrides_values_and_provenance(tmp_path):
    s = subject("male", 25, 1.8, 80)
    base = mtg_parameters(s)
    p = mtg_parameters(s, {"tau0": {"knee_angle_r:+": 250.0, "knee_angle_r:-": 180.0}, "gamma": 3.5,
                           "k1": {"hip_flexion_r": 3.0}, "t_act": 0.05, "omega_max": {"KFE": 20.0, "KFE:-": 15.0},
                           "p1": {"hip_flexion_l:+": 0.9}, "c": {"*": 0.2}})
    assert p.tau0[0, KFE_R] == 250.0 and p.tau0[1, KFE_R] == -180.0
    assert p.tau0[0, KFE_R + 7] == base.tau0[0, KFE_R + 7]
    assert p.provenance_of("tau0", "knee_angle_r", "+") == "user"
    assert p.provenance_of("tau0", "knee_angle_l", "+") == "paper"
    assert np.all(p.gamma == 3.5) and p.provenance_of("gamma", "ankle_angle_l", "-") == "user"
    assert p.k1[0] == 3.0 and p.k1[7] == base.k1[7] and p.provenance_of("k1", "hip_flexion_r") == "user"
    assert p.t_act == 0.05 and p.t_deact == pytest.approx(0.2)  # t_deact follows t_act
    assert p.provenance["t_act"] == "user" and p.provenance["t_deact"] == "user"
    # The more specific selector wins, whatever the order.
    assert p.omega_max[0, KFE_R] == 20.0 and p.omega_max[1, KFE_R] == 15.0 and p.omega_max[1, KFE_R + 7] == 15.0
    assert p.poly[0, 7, 0] == 0.9 and p.poly[0, 7, 1] == base.poly[0, 7, 1]
    assert np.all(p.damping == 0.2)
    # A factor override propagates to τ0.
    q = mtg_parameters(s, {"activity_factor": {"ADPF:-": 2.0}})
    assert q.tau0[1, ADPF_R] == pytest.approx(2.0 * base.tau0[1, ADPF_R])
    assert q.provenance_of("tau0", "ankle_angle_r", "-") == "user"
    # The same from TOML.
    path = tmp_path / "mtg.toml"
    path.write_text('[mtg]\ngamma = 3.5\nt_act = 0.05\n[mtg.tau0]\n"knee_angle_r:+" = 250.0\n[mtg.k1]\nhip_flexion_r = 3.0\n'
                    '[mtg.poly]\n"AAA:-" = [0.7, 0.5, -0.1]\n')
    t = mtg_parameters(s, load_overrides(path))
    assert t.tau0[0, KFE_R] == 250.0 and np.all(t.gamma == 3.5) and t.k1[0] == 3.0
    np.testing.assert_array_equal(t.poly[1, [6, 13]], [[0.7, 0.5, -0.1]] * 2)


@pytest.mark.parametrize(
    "overrides, word",
    [
        ({"tau_zero": 3.0}, "tau_zero"),
        ({"tau0": {"knee_angle_x:+": 3.0}}, "knee_angle_x"),
        ({"tau0": {"knee_angle_r:*": 3.0}}, "knee_angle_r:*"),
        ({"k1": {"hip_flexion_r:+": 3.0}}, "hip_flexion_r:+"),
        ({"gamma": "big"}, "gamma"),
        ({"poly": {"KFE:+": [1, 2]}}, "KFE:+"),
        ({"asymptote_r": 0.9}, "asymptote_r"),
        ({"omega_max": {"HFE": -1.0}}, "omega_max"),
        ({"tau0": {"KFE:+": -5.0}}, "KFE:+"),
        ({"theta_min": {"knee_angle_r": 1.0}}, "theta_min:knee_angle_r"),
        ({"t_act": {"knee_angle_r": 1.0}}, "t_act"),
        ({"tau0_regression": {"HFE:+": -1.0}}, "tau0_regression:hip_flexion_r:+"),
    ],
)
def test_bad_overrides_fail_with_one_line(overrides, word):
    with pytest.raises(DataFileError) as info:
        mtg_parameters(subject("male", 25, 1.8, 80), overrides)
    message = str(info.value)
    assert isinstance(info.value, LbmskError) and "\n" not in message and word in message


def test_bad_override_file(tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text("[mtg]\nnot_a_param = 1\n")
    with pytest.raises(DataFileError, match="not_a_param"):
        load_overrides(path)
    with pytest.raises(DataFileError, match="not found"):
        load_overrides(tmp_path / "missing.toml")


def test_negative_regression_is_clipped_with_a_warning():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", SubjectRangeWarning)
        s = Subject("female", 90, 1.45, 38)
    with pytest.warns(SubjectRangeWarning, match="negative peak torque"):
        p = mtg_parameters(s)
    assert np.all(p.tau0[0] >= 0) and np.all(p.tau0[1] <= 0)


# --------------------------------------------------------------------------------------------
# τθ (Eq. 7)
# --------------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def params():
    return mtg_parameters(subject("male", 25, 1.8, 80, dominant="right"))


# The vertex -p2 / (2 p3) of Eq. 7's parabola, by hand from data/joints.csv (columns p2, p3; each
# inside the male ROM theta_max_M_rad): Knee KFE "+" 1.066 / (2 x -0.4294) = -1.241267 rad,
# KFE "-" 0.8421 / (2 x -0.3828) = -1.099922 rad, Ankle ADPF "+" 0.535 / (2 x -1.1989) = -0.223121 rad,
# ADPF "-" 0.5544 / (2 x -1.7042) = -0.162657 rad.
@pytest.mark.parametrize("j, direction, peak_rad", [(KFE_R, 0, -1.241267), (KFE_R, 1, -1.099922), (ADPF_R, 0, -0.223121),
                                                     (ADPF_R, 1, -0.162657)])
def test_tau_theta_peaks(params, j, direction, peak_rad):
    grid = np.arange(-3.2, 1.0, 1e-4)
    theta = np.zeros((grid.size, 14))
    theta[:, j] = grid
    curve = torque_angle(params, theta)[direction, :, j]
    assert grid[np.argmax(curve)] == pytest.approx(peak_rad, abs=1e-4)
    assert optimum_angle(params)[direction, j] == pytest.approx(peak_rad, abs=1e-6)


# Rows whose vertex lies inside the ROM and that Table 4 normalises to 1 (RECONSTRUCTION.md §3).
NORMALISED = [("HFE", 0), ("HFE", 1), ("HAA", 0), ("HIER", 0), ("HIER", 1), ("KFE", 0), ("KFE", 1), ("ADPF", 0),
              ("ADPF", 1), ("AEI", 1)]


@pytest.mark.parametrize("dof, direction", NORMALISED)
def test_tau_theta_is_one_at_the_optimum(params, dof, direction):
    k = DOF_CODES.index(dof)
    theta = np.linspace(params.theta_min[k], params.theta_max[k], 20001)
    full = np.zeros((theta.size, 14))
    full[:, k] = theta
    assert torque_angle(params, full)[direction, :, k].max() == pytest.approx(1.0, abs=1e-3)


def test_tau_theta_known_unnormalised_rows(params):
    """HAA- peaks at 0.963 (printed coefficients, flagged in RECONSTRUCTION.md): data read verbatim."""
    k = DOF_CODES.index("HAA")
    theta = np.zeros((1, 14))
    theta[0, k] = optimum_angle(params)[1, k]
    assert torque_angle(params, theta)[1, 0, k] == pytest.approx(0.963, abs=1e-3)


def test_tau_theta_never_negative_and_ramped():
    f = mtg_parameters(subject("female", 25, 1.65, 60))
    rng = np.random.default_rng(1)
    theta = rng.uniform(-6, 6, (5000, 14))
    tt = torque_angle(f, theta)
    assert np.all(tt >= 0)
    raw = f.poly[..., 0][:, None] + f.poly[..., 1][:, None] * theta + f.poly[..., 2][:, None] * theta**2
    np.testing.assert_allclose(tt, np.maximum(raw, 0), rtol=1e-13, atol=1e-13)
    # ADPF- goes slightly negative (-0.040) at the female plantar-flexion limit: the ramp gives 0.
    theta = np.zeros(14)
    theta[ADPF_R] = f.theta_min[ADPF_R]
    p = f.poly[1, ADPF_R]
    assert p[0] + p[1] * theta[ADPF_R] + p[2] * theta[ADPF_R] ** 2 == pytest.approx(-0.040, abs=2e-3)
    assert torque_angle(f, theta)[1, ADPF_R] == 0.0


# --------------------------------------------------------------------------------------------
# τω (Eq. 8)
# --------------------------------------------------------------------------------------------


def eq8(v: float, wmax: float, gamma: float, s: float, r: float) -> float:
    """Eq. 8, intended form (equations.md), one scalar, written independently of lbmsk."""
    if v >= wmax:
        return 0.0
    if v >= 0:
        return (wmax - v) / (wmax + gamma * v)
    return ((1 - r) * wmax + s * v * r * (gamma + 1)) / ((1 - r) * wmax + s * v * (gamma + 1))


def omega_column(values, j) -> np.ndarray:
    omega = np.zeros((len(values), 14))
    omega[:, j] = values
    return omega


def test_tau_omega_matches_eq8_both_directions(params):
    rng = np.random.default_rng(2)
    omega = rng.uniform(-40, 40, (300, 14))
    tw = torque_velocity(params, omega)
    for i, sign in ((0, 1.0), (1, -1.0)):
        for j in range(14):
            ref = [eq8(sign * w, params.omega_max[i, j], 3.0, 2.0, 1.5) for w in omega[:, j]]
            np.testing.assert_allclose(tw[i, :, j], ref, rtol=1e-12, atol=1e-14)


def test_tau_omega_properties(params):
    j = KFE_R
    for i, sign in ((0, 1.0), (1, -1.0)):
        wmax = params.omega_max[i, j]

        def tw(w, i=i):
            return torque_velocity(params, omega_column(np.atleast_1d(w), j))[i, :, j]

        assert tw(0.0)[0] == 1.0
        np.testing.assert_array_equal(tw(sign * np.array([wmax, 1.001 * wmax, 2 * wmax, 1e6])), 0.0)
        assert tw(-sign * 1e7)[0] == pytest.approx(1.5, abs=1e-5)  # fast eccentric -> R
        assert np.all(np.diff(tw(-sign * np.linspace(0, 1e3, 1000))) >= 0)  # rises toward R
        h = 1e-7
        assert abs(tw(h)[0] - 1) < 1e-5 and abs(tw(-h)[0] - 1) < 1e-5  # continuous at 0
        # Slopes at 0 in the shortening velocity v: concentric -(1+Γ)/|ωmax|, eccentric S times that.
        concentric = (tw(sign * h)[0] - 1.0) / h
        eccentric = (1.0 - tw(-sign * h)[0]) / h
        assert concentric == pytest.approx(-(1 + 3.0) / wmax, rel=1e-5)
        assert eccentric == pytest.approx(2.0 * concentric, rel=1e-5)


def test_tau_omega_minus_mirrors_plus():
    s = subject("male", 25, 1.8, 80)
    p = mtg_parameters(s, {"omega_max": {"*": 9.0}, "slope_s": {"*": 2.5}, "asymptote_r": {"*": 1.4}})
    omega = np.random.default_rng(3).uniform(-20, 20, (500, 14))
    np.testing.assert_array_equal(torque_velocity(p, omega)[1], torque_velocity(p, -omega)[0])


def test_tau_omega_override_shape_parameters():
    p = mtg_parameters(subject("male", 25, 1.8, 80), {"gamma": 4.0, "S": 3.0, "R": 1.4})
    omega = np.linspace(-30, 30, 61)[:, None] * np.ones(14)
    tw = torque_velocity(p, omega)
    ref = [[eq8(s * w, p.omega_max[i, 0], 4.0, 3.0, 1.4) for w in omega[:, 0]] for i, s in ((0, 1), (1, -1))]
    np.testing.assert_allclose(tw[:, :, 0], ref, rtol=1e-12, atol=1e-14)


# --------------------------------------------------------------------------------------------
# τp (Eq. 5)
# --------------------------------------------------------------------------------------------


def test_passive_torque_terms(params):
    s = subject("male", 25, 1.8, 80)
    first = mtg_parameters(s, {"k3": 0.0})  # only k1 exp(-k2 (θ - θmax-))
    second = mtg_parameters(s, {"k1": 0.0})  # only -k3 exp(k4 (θ - θmax+))
    zero = np.zeros(14)
    np.testing.assert_allclose(passive_torque(first, first.theta_min, zero), first.k1, rtol=1e-14)
    np.testing.assert_allclose(passive_torque(second, second.theta_max, zero), -second.k3, rtol=1e-14)
    # Exponential growth outside the ROM, at the rates k2 and k4.
    d = np.array([0.0, 0.1, 0.2, 0.3])[:, None]
    below = passive_torque(first, first.theta_min - d, np.zeros((4, 14)))
    above = passive_torque(second, second.theta_max + d, np.zeros((4, 14)))
    np.testing.assert_allclose(below, first.k1 * np.exp(first.k2 * d), rtol=1e-13)
    np.testing.assert_allclose(above, -second.k3 * np.exp(second.k4 * d), rtol=1e-13)
    # The full expression, and damping -c ω.
    theta = np.random.default_rng(4).uniform(-3, 3, (100, 14))
    omega = np.random.default_rng(5).uniform(-10, 10, (100, 14))
    expected = (params.k1 * np.exp(-params.k2 * (theta - params.theta_min))
                - params.k3 * np.exp(params.k4 * (theta - params.theta_max)) - params.damping * omega)
    np.testing.assert_allclose(passive_torque(params, theta, omega), expected, rtol=1e-12, atol=1e-12)
    inside = params.theta_min + (params.theta_max - params.theta_min) * np.random.default_rng(6).random((100, 14))
    np.testing.assert_allclose(passive_torque(params, inside, omega) - passive_torque(params, inside, 0 * omega),
                               -0.1 * omega, rtol=1e-9, atol=1e-12)


# --------------------------------------------------------------------------------------------
# Capacities and joint torque (Eqs. 4 / 12)
# --------------------------------------------------------------------------------------------


def test_capacities_and_joint_torque(params):
    rng = np.random.default_rng(6)
    theta = params.theta_min + (params.theta_max - params.theta_min) * rng.random((50, 14))
    omega = rng.uniform(-15, 15, (50, 14))
    a = rng.random((2, 50, 14))
    cap = capacities(params, theta, omega)
    expected = torque_velocity(params, omega) * torque_angle(params, theta) * params.tau0[:, None, :]
    np.testing.assert_allclose(cap, expected, rtol=1e-14)
    assert np.all(cap[0] >= 0) and np.all(cap[1] <= 0)
    tau = joint_torque(params, a[0], a[1], theta, omega)
    np.testing.assert_allclose(tau, a[0] * cap[0] + a[1] * cap[1] + passive_torque(params, theta, omega), rtol=1e-13)
    terms = mtg_terms(params, theta, omega, a)
    np.testing.assert_allclose(terms.capacity, cap, rtol=1e-14)
    np.testing.assert_allclose(terms.mtg_torque, a * cap, rtol=1e-14)
    np.testing.assert_allclose(terms.joint_torque, tau, rtol=1e-13, atol=1e-12)
    # Preallocated buffers give the same numbers without new arrays.
    buffers = MTGBuffers((50,))
    again = mtg_terms(params, theta, omega, a, out=buffers)
    assert again.joint_torque is buffers.joint_torque
    np.testing.assert_array_equal(again.joint_torque, terms.joint_torque)
    # Isometric at the optimum angle and full activation: C = τ0 exactly on a normalised row.
    theta_opt = np.broadcast_to(optimum_angle(params)[0], (1, 14))
    assert capacities(params, theta_opt, np.zeros((1, 14)))[0, 0, KFE_R] == pytest.approx(params.tau0[0, KFE_R], rel=2e-4)
    # Against the paper's Eqs. 6-8 and 12 written out from the tables (tests/_paper_reference.py),
    # for this subject (male, 25 y, 1.80 m, 80 kg, right-dominant): an independent reference.
    reference = paper.SubjectReference(True, 25, 1.8, 80, "right")
    np.testing.assert_allclose(cap, reference.capacities(theta, omega), rtol=1e-12, atol=1e-10)
    np.testing.assert_allclose(tau, reference.joint_torque(a[0], a[1], theta, omega), rtol=1e-12, atol=1e-10)


def test_shapes_broadcast_over_frames(params):
    theta = np.zeros((3, 4, 14))
    assert torque_angle(params, theta).shape == (2, 3, 4, 14)
    assert torque_velocity(params, theta).shape == (2, 3, 4, 14)
    assert capacities(params, theta, theta).shape == (2, 3, 4, 14)
    assert passive_torque(params, theta, theta).shape == (3, 4, 14)
    assert capacities(params, np.zeros(14), np.zeros(14)).shape == (2, 14)
    np.testing.assert_allclose(capacities(params, np.zeros(14), np.zeros(14)),
                               capacities(params, np.zeros((5, 14)), np.zeros((5, 14)))[:, 2])
    with pytest.raises(ValueError):
        torque_angle(params, np.zeros((3, 13)))


# --------------------------------------------------------------------------------------------
# Activation dynamics (Eq. 9) and its inverse (decision 11)
# --------------------------------------------------------------------------------------------


def eq9(u: float, a: float, t_act: float, t_deact: float) -> float:
    """Eq. 9, one scalar, written independently of lbmsk."""
    if u >= a:
        return (u - a) / (t_act * (0.5 + 1.5 * a))
    return (u - a) * (0.5 + 1.5 * a) / t_deact


def rk4(f, a0: float, t: np.ndarray, substeps: int) -> np.ndarray:
    out = [a0]
    a = a0
    for t0, t1 in itertools.pairwise(t):
        h = (t1 - t0) / substeps
        for _ in range(substeps):
            k1 = f(a)
            k2 = f(a + h / 2 * k1)
            k3 = f(a + h / 2 * k2)
            k4 = f(a + h * k3)
            a += h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        out.append(a)
    return np.array(out)


@pytest.mark.parametrize("u, a0", [(1.0, 0.0), (0.0, 1.0), (0.6, 0.1), (0.05, 0.8)])
def test_activation_step_response(u, a0):
    from scipy.integrate import solve_ivp

    t_act, t_deact = 0.04625, 0.185
    t = np.linspace(0.0, 0.6, 61)
    sol = solve_ivp(lambda _t, y: activation_rate(u, y, t_act, t_deact), (0, t[-1]), [a0], t_eval=t,
                    method="DOP853", rtol=1e-10, atol=1e-12)
    reference = rk4(lambda a: eq9(u, a, t_act, t_deact), a0, t, substeps=100)  # h = 0.1 ms
    np.testing.assert_allclose(sol.y[0], reference, atol=1e-8)
    # Closed forms for a full step: the rise satisfies t = t_act (-2 ln((1-a)/(1-a0)) - 1.5 (a - a0)),
    # the fall a/(0.5+1.5a) = K exp(-t / (2 t_deact)).
    a = sol.y[0]
    if (u, a0) == (1.0, 0.0):
        mask = a < 1 - 1e-6
        np.testing.assert_allclose(t_act * (-2 * np.log(1 - a[mask]) - 1.5 * a[mask]), t[mask], atol=1e-7)
    if (u, a0) == (0.0, 1.0):
        e = a0 / (0.5 + 1.5 * a0) * np.exp(-t / (2 * t_deact))
        np.testing.assert_allclose(a, 0.5 * e / (1 - 1.5 * e), atol=1e-9)
    assert np.all(np.diff(a) * np.sign(u - a0) >= -1e-12)  # monotone toward u


def test_activation_rate_vectorised_and_branches():
    rng = np.random.default_rng(7)
    u, a = rng.random((2, 1000, 28))
    rate = activation_rate(u, a, 0.05, 0.2)
    ref = np.vectorize(eq9)(u, a, 0.05, 0.2)
    np.testing.assert_allclose(rate, ref, rtol=1e-14)
    assert rate.shape == (1000, 28)
    np.testing.assert_array_equal(activation_rate(a, a, 0.05, 0.2), 0.0)


def test_inverse_then_forward_reproduces_activation():
    t_act, t_deact = 0.04625, 0.185
    rng = np.random.default_rng(8)
    a = rng.random((500, 28))
    u_true = rng.random((500, 28))
    a_dot = activation_rate(u_true, a, t_act, t_deact)
    u = excitation_from_activation(a, a_dot, t_act, t_deact)
    np.testing.assert_allclose(u, u_true, rtol=1e-12, atol=1e-14)  # exact inverse
    np.testing.assert_allclose(activation_rate(u, a, t_act, t_deact), a_dot, rtol=1e-12, atol=1e-9)
    # A smooth activation history: back-solve the excitation, integrate forward, recover a(t).
    from scipy.integrate import solve_ivp
    from scipy.interpolate import CubicSpline

    t = np.linspace(0, 1, 2001)
    a_t = 0.4 + 0.3 * np.sin(2 * np.pi * 1.5 * t)
    spline = CubicSpline(t, a_t)
    u_t = excitation_from_activation(a_t, spline(t, 1), t_act, t_deact)
    u_of = CubicSpline(t, u_t)
    sol = solve_ivp(lambda tt, y: activation_rate(u_of(tt), y, t_act, t_deact), (0, 1), [a_t[0]], t_eval=t,
                    rtol=1e-10, atol=1e-12, max_step=1e-3)
    np.testing.assert_allclose(sol.y[0], a_t, atol=1e-5)
    # Not clipped: an infeasibly fast rise asks for u > 1.
    assert excitation_from_activation(0.5, 100.0, t_act, t_deact) > 1.0


@pytest.mark.parametrize("overrides, needle", [
    ({"t_act": 15.0, "t_deact": 50.0}, "t_act = 15 s must be from 0.001 to 1 s"),  # ms given as s
    ({"t_act": 0.015, "t_deact": 5e-5}, "t_deact = 5e-05 s must be from 0.001"),
    ({"t_act": 0.05, "t_deact": 0.01}, "shorter than t_act = 0.05 s: swapped"),
])
def test_activation_time_constants_outside_a_muscles_are_refused(overrides, needle):
    subject = Subject("male", 25, 1.8, 75)
    with pytest.raises(DataFileError, match=needle):
        mtg_parameters(subject, overrides)
    # the literature's values pass (OpenSim's 10 / 40 ms; t_act alone gives the paper's 4 t_act)
    assert mtg_parameters(subject, {"t_act": 0.010, "t_deact": 0.040}).t_deact == pytest.approx(0.040)
    assert mtg_parameters(subject, {"t_act": 0.010}).t_deact == pytest.approx(0.040)
