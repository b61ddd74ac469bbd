"""lbmsk.model.anthropometry against Eqs. 1-3 and Tables 2-3 evaluated by hand.

Every expected number below is typed from a named row of data/anthropometry.csv (Table 3) or
data/landmarks.csv (Table 2) and scaled here: mass = mass% x body mass, L = length% x height,
I = M L^2 [signed r^2] about the COM in the segment axes (Eq. 2, decision 5), positions = % x
height; the left limb mirrored by R_R2L = diag(1, 1, -1) (Eqs. 1, 3; decision 4).
"""

from __future__ import annotations

import csv
import warnings

import numpy as np
import pytest
from conftest import REPO

from lbmsk import Subject
from lbmsk.model.anthropometry import anthropometry, inertia_factor_matrix

MIRROR = np.diag([1.0, 1.0, -1.0])  # R_R2L of Eq. 1


def _subject(*args, **kwargs) -> Subject:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return Subject(*args, **kwargs)


def _r2(printed: str) -> float:
    """Signed r^2 from a printed Table 3 factor in %: '34i' (imaginary) -> -(0.34)^2 (decision 5)."""
    text = printed.strip()
    return -(float(text[:-1]) / 100.0) ** 2 if text.endswith("i") else (float(text) / 100.0) ** 2


def _r2_matrix(xx, yy, zz, xy, xz, yz) -> np.ndarray:
    return np.array([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]], dtype=float)


def test_male_thigh_by_hand():
    # anthropometry.csv row "thigh,male": mass 12.30 %, length 24.41 %, r = [29, 15, 30, 7, 2i, 7i]
    # landmarks.csv row "thigh,HJC,COM": M = (-1.02, -10.43, 0.79) %
    anthro = anthropometry(_subject("male", 25, 1.80, 80.0))
    mass, length = 0.1230 * 80.0, 0.2441 * 1.80  # 9.84 kg, 0.43938 m
    r2 = _r2_matrix(0.29**2, 0.15**2, 0.30**2, 0.07**2, -(0.02**2), -(0.07**2))
    right, left = anthro.segments["thigh_r"], anthro.segments["thigh_l"]
    assert right.mass == pytest.approx(9.84, rel=1e-14) and right.mass == pytest.approx(mass, rel=1e-14)
    assert right.length == pytest.approx(0.43938, rel=1e-14)
    np.testing.assert_allclose(right.inertia, mass * length**2 * r2, rtol=1e-12, atol=0)
    assert right.inertia[0, 0] == pytest.approx(9.84 * 0.43938**2 * 0.0841, rel=1e-12)  # 0.159755... kg m^2
    np.testing.assert_allclose(right.com, [-0.0102 * 1.80, -0.1043 * 1.80, 0.0079 * 1.80], rtol=1e-12)
    # decision 3: KJC on the thigh's -Y axis at the Table 3 length
    np.testing.assert_allclose(right.landmarks["KJC"], [0.0, -length, 0.0], rtol=1e-14)
    # Eqs. 1 and 3: Z of positions flips, I_xz and I_yz flip, everything else equal
    assert left.mass == right.mass and left.length == right.length
    np.testing.assert_allclose(left.com, [right.com[0], right.com[1], -right.com[2]], rtol=1e-14)
    flipped = right.inertia * np.array([[1, 1, -1], [1, 1, -1], [-1, -1, 1]])
    np.testing.assert_allclose(left.inertia, flipped, rtol=1e-14)
    assert left.inertia[0, 2] > 0 > right.inertia[0, 2]  # r_xz printed 2i: negative on the right


def test_male_pelvis_by_hand():
    # anthropometry.csv row "pelvis,male": 14.20 %, 5.31 %, r = [101, 106, 95, 25i, 12i, 8i]
    # landmarks.csv rows "pelvis,LJC,HJC": M = (3.16, -4.24, 4.58) %; "pelvis,LJC,COM": M = (0.17, -1.47, 0.00) %
    anthro = anthropometry(_subject("male", 30, 1.75, 70.0))
    pelvis = anthro.segments["pelvis"]
    mass, length = 0.1420 * 70.0, 0.0531 * 1.75
    r2 = _r2_matrix(1.01**2, 1.06**2, 0.95**2, -(0.25**2), -(0.12**2), -(0.08**2))
    assert pelvis.mass == pytest.approx(9.94, rel=1e-14)
    assert pelvis.length == pytest.approx(0.092925, rel=1e-14)
    np.testing.assert_allclose(pelvis.inertia, mass * length**2 * r2, rtol=1e-12)
    np.testing.assert_allclose(pelvis.com, [0.0017 * 1.75, -0.0147 * 1.75, 0.0], rtol=1e-12, atol=1e-15)
    hjc = np.array([0.0316, -0.0424, 0.0458]) * 1.75
    np.testing.assert_allclose(anthro.hip_joint_centre("r"), hjc, rtol=1e-12)
    np.testing.assert_allclose(anthro.hip_joint_centre("l"), MIRROR @ hjc, rtol=1e-12)  # Eq. 1


def test_female_leg_and_foot_by_hand():
    # anthropometry.csv row "leg,female": 4.50 %, 24.10 %, r = [28, 10, 28, 2, 1, 6]
    # landmarks.csv row "leg,KJC,COM": F = (-1.18, -9.75, 0.75) %
    # anthropometry.csv row "foot,female": 1.00 %, 10.25 %, r = [17, 36, 35, 10i, 6, 4i]
    # landmarks.csv row "foot,AJC,COM": F = (2.80, -2.24, 0.37) %
    anthro = anthropometry(_subject("female", 22, 1.65, 60.0))
    leg, foot = anthro.segments["leg_r"], anthro.segments["foot_l"]
    assert leg.mass == pytest.approx(2.7, rel=1e-14) and leg.length == pytest.approx(0.39765, rel=1e-14)
    np.testing.assert_allclose(leg.inertia, 2.7 * 0.39765**2 * _r2_matrix(0.0784, 0.0100, 0.0784, 0.0004, 0.0001, 0.0036),
                               rtol=1e-12)
    np.testing.assert_allclose(leg.com, np.array([-0.0118, -0.0975, 0.0075]) * 1.65, rtol=1e-12)
    np.testing.assert_allclose(leg.landmarks["AJC"], [0.0, -0.39765, 0.0], rtol=1e-14)  # decision 3
    assert foot.mass == pytest.approx(0.6, rel=1e-14) and foot.length == pytest.approx(0.169125, rel=1e-14)
    right_inertia = 0.6 * 0.169125**2 * _r2_matrix(0.0289, 0.1296, 0.1225, -0.0100, 0.0036, -0.0016)
    np.testing.assert_allclose(foot.inertia, MIRROR @ right_inertia @ MIRROR, rtol=1e-12)  # Eq. 3
    np.testing.assert_allclose(foot.com, MIRROR @ (np.array([0.0280, -0.0224, 0.0037]) * 1.65), rtol=1e-12)


def test_male_foot_com_uses_the_dumas_row():
    # decision 6: landmarks.csv row "foot,AJC,COM_Dumas2007_recommended", M = (3.95, -1.58, 0.28) %,
    # not the printed male COM (2.54, -2.03, 0.34) %, which repeats the female millimetres
    anthro = anthropometry(_subject("male", 25, 1.80, 80.0))
    np.testing.assert_allclose(anthro.segments["foot_r"].com, np.array([0.0395, -0.0158, 0.0028]) * 1.80, rtol=1e-12)
    assert "COM" not in anthro.segments["foot_r"].landmarks and "COM_Dumas2007_recommended" not in anthro.segments["foot_r"].landmarks


@pytest.mark.parametrize("sex, fraction", [("male", 0.508), ("female", 0.548)])
def test_total_mass_is_the_table3_sum(sex, fraction):
    # Table 3 mass %: male 14.20 + 2 (12.30 + 4.80 + 1.20) = 50.8; female 14.60 + 2 (14.60 + 4.50 + 1.00) = 54.8
    anthro = anthropometry(_subject(sex, 30, 1.70, 65.0))
    assert anthro.total_mass == pytest.approx(fraction * 65.0, rel=1e-13)
    assert set(anthro.segments) == {"pelvis", "thigh_r", "leg_r", "foot_r", "thigh_l", "leg_l", "foot_l"}


def test_signed_r2_columns_match_the_printed_factors():
    """The r2_* columns of anthropometry.csv are the printed r_* (%) squared, negative for an
    imaginary factor (decision 5); every tensor built from them is positive definite."""
    with open(REPO / "data" / "anthropometry.csv", newline="", encoding="utf-8") as handle:
        rows = list(csv.DictReader(handle))
    assert len(rows) == 8
    for row in rows:
        for key in ("xx", "yy", "zz", "xy", "xz", "yz"):
            assert float(row[f"r2_{key}"]) == pytest.approx(_r2(row[f"r_{key}_pct"]), abs=5e-5), (row["segment"], row["sex"], key)
        factors = inertia_factor_matrix(row)
        assert np.all(np.linalg.eigvalsh(factors) > 0), (row["segment"], row["sex"])
    # decision 5's example: pelvis female r_xy printed 34i -> -0.1156
    pelvis_female = next(r for r in rows if (r["segment"], r["sex"]) == ("pelvis", "female"))
    assert inertia_factor_matrix(pelvis_female)[0, 1] == -0.1156


def test_scaling_is_linear_in_mass_and_height():
    """M scales with body mass, L and positions with height, I with M L^2 (Eq. 2)."""
    base = anthropometry(_subject("female", 30, 1.60, 55.0))
    scaled = anthropometry(_subject("female", 30, 1.60 * 1.1, 55.0 * 1.3))
    for name, segment in base.segments.items():
        other = scaled.segments[name]
        assert other.mass == pytest.approx(1.3 * segment.mass, rel=1e-13)
        assert other.length == pytest.approx(1.1 * segment.length, rel=1e-13)
        np.testing.assert_allclose(other.com, 1.1 * segment.com, rtol=1e-13, atol=1e-16)
        np.testing.assert_allclose(other.inertia, 1.3 * 1.1**2 * segment.inertia, rtol=1e-12, atol=1e-18)


def test_segment_scale_multiplies_lengths_keeps_masses_and_scales_inertia_with_length_squared():
    """Issue 23's rule: a segment with factor s has its Table 3 length, Table 2 landmarks and COM
    times s, the paper's mass, and I = M (s L)^2 [r^2] (Eq. 2 with the new length)."""
    plain = anthropometry(_subject("male", 30, 1.75, 75.0))
    scaled_subject = _subject("male", 30, 1.75, 75.0, segment_scale={"thigh": 1.1, "thigh_l": 0.9, "pelvis": 1.05})
    scaled = anthropometry(scaled_subject)
    for name, s in (("thigh_r", 1.1), ("thigh_l", 0.9), ("pelvis", 1.05), ("leg_r", 1.0), ("foot_l", 1.0)):
        a, b = plain.segments[name], scaled.segments[name]
        assert b.mass == a.mass
        assert b.length == pytest.approx(s * a.length)
        np.testing.assert_allclose(b.com, s * a.com)
        np.testing.assert_allclose(b.inertia, s**2 * a.inertia)
        for label, p in a.landmarks.items():
            np.testing.assert_allclose(b.landmarks[label], s * p)
    # by hand, Table 3 male thigh: L = 24.41 % of height, M = 12.30 % of mass, r_xx = 29 %
    thigh = scaled.segments["thigh_r"]
    assert thigh.length == pytest.approx(1.1 * 0.2441 * 1.75)
    assert thigh.inertia[0, 0] == pytest.approx(0.123 * 75.0 * (1.1 * 0.2441 * 1.75) ** 2 * 0.29**2)
    assert scaled.hip_joint_centre("r") == pytest.approx(1.05 * plain.hip_joint_centre("r"))
    assert scaled.segments_mass == pytest.approx(plain.segments_mass)
