"""The scaled skeleton against Tables 2-3 and Eqs. 1-3, and the Pinocchio model's invariants."""

import csv

import numpy as np
import pinocchio as pin
import pytest
from conftest import REPO

from lbmsk.model.coordinates import COORDINATE_NAMES, R_R2L
from lbmsk.model.multibody import build_model


def _table(name):
    with open(REPO / "data" / name, newline="") as handle:
        return list(csv.DictReader(handle))


def _row(table, **match):
    rows = [r for r in _table(table) if all(r[k] == v for k, v in match.items())]
    assert len(rows) == 1, match
    return rows[0]


@pytest.fixture(scope="module")
def models(male, female):
    return {"male": build_model(male), "female": build_model(female)}


def test_segment_masses_and_total(models):
    expected_total = {"male": 0.508, "female": 0.548}
    for sex, model in models.items():
        body = model.subject.mass
        for name, seg in model.anthropometry.segments.items():
            pct = float(_row("anthropometry.csv", segment=seg.kind, sex=sex)["mass_pct_body_mass"])
            assert seg.mass == pytest.approx(pct / 100 * body, rel=1e-12)
            # the Pinocchio body carries the same mass
            assert model.pin_model.inertias[model.body_joint[name]].mass == pytest.approx(seg.mass, rel=1e-12)
        assert model.total_mass == pytest.approx(expected_total[sex] * body, rel=1e-12)


def test_lengths_and_joint_centres(models):
    for sex, model in models.items():
        h = model.subject.height
        length = {k: float(_row("anthropometry.csv", segment=k, sex=sex)["length_pct_height"]) / 100 * h
                  for k in ("pelvis", "thigh", "leg", "foot")}
        col = "M" if sex == "male" else "F"
        hjc = _row("landmarks.csv", segment="pelvis", landmark="HJC")
        hjc_right = np.array([float(hjc[f"{col}_{a}"]) for a in "XYZ"]) / 100 * h
        q = model.neutral()
        for side, mirror in (("r", np.eye(3)), ("l", R_R2L)):
            # HJC: Table 2 in the pelvis frame (pelvis at the origin in the neutral pose)
            np.testing.assert_allclose(model.frame_position(f"thigh_{side}", q), mirror @ hjc_right, atol=1e-15)
            np.testing.assert_allclose(model.frame_position(f"{side}_HJC", q), mirror @ hjc_right, atol=1e-15)
            # KJC and AJC at the Table 3 lengths below the proximal joint centre
            knee = model.frame_position(f"leg_{side}", q)
            ankle = model.frame_position(f"foot_{side}", q)
            np.testing.assert_allclose(knee - mirror @ hjc_right, [0, -length["thigh"], 0], atol=1e-15)
            np.testing.assert_allclose(ankle - knee, [0, -length["leg"], 0], atol=1e-15)
            np.testing.assert_allclose(model.frame_position(f"{side}_KJC", q), knee, atol=1e-15)
        for seg in model.anthropometry.segments.values():
            assert seg.length == pytest.approx(length[seg.kind], rel=1e-12)


def test_coms_at_table_positions(models):
    for sex, model in models.items():
        h = model.subject.height
        col = "M" if sex == "male" else "F"
        for name, seg in model.anthropometry.segments.items():
            landmark = "COM_Dumas2007_recommended" if (seg.kind == "foot" and sex == "male") else "COM"
            row = _row("landmarks.csv", segment=seg.kind, landmark=landmark)
            com_right = np.array([float(row[f"{col}_{a}"]) for a in "XYZ"]) / 100 * h
            expected = R_R2L @ com_right if seg.side == "l" else com_right
            lever = model.pin_model.inertias[model.body_joint[name]].lever
            np.testing.assert_allclose(lever, expected, atol=1e-15)


def test_male_foot_com_uses_dumas_not_the_misprint(male):
    model = build_model(male)
    # decision 6: (3.95, -1.58, 0.28) % of height, not the printed (2.54, -2.03, 0.34)
    np.testing.assert_allclose(model.anthropometry.segments["foot_r"].com, np.array([3.95, -1.58, 0.28]) / 100 * 1.80)


def test_inertia_equation_2_signed_r2(models):
    for sex, model in models.items():
        h, body = model.subject.height, model.subject.mass
        for name, seg in model.anthropometry.segments.items():
            row = _row("anthropometry.csv", segment=seg.kind, sex=sex)

            def signed(key):  # from the printed factors: "34i" -> -(0.34)^2
                text = row[f"r_{key}_pct"]
                value = float(text.rstrip("i")) / 100
                return -(value**2) if text.endswith("i") else value**2

            r2 = np.array([[signed("xx"), signed("xy"), signed("xz")],
                           [signed("xy"), signed("yy"), signed("yz")],
                           [signed("xz"), signed("yz"), signed("zz")]])
            m = float(row["mass_pct_body_mass"]) / 100 * body
            length = float(row["length_pct_height"]) / 100 * h
            right = m * length**2 * r2
            expected = R_R2L @ right @ R_R2L if seg.side == "l" else right
            np.testing.assert_allclose(seg.inertia, expected, rtol=1e-12, atol=1e-15)
            np.testing.assert_allclose(model.pin_model.inertias[model.body_joint[name]].inertia, expected, atol=1e-14)
            assert np.allclose(seg.inertia, seg.inertia.T)
            assert np.all(np.linalg.eigvalsh(seg.inertia) > 0)
    # the left tensor flips exactly I_xz and I_yz
    seg_r, seg_l = (models["male"].anthropometry.segments[n] for n in ("thigh_r", "thigh_l"))
    assert seg_l.inertia[0, 2] == -seg_r.inertia[0, 2] != 0 and seg_l.inertia[0, 1] == seg_r.inertia[0, 1]


def _random_symmetric_q(rng):
    q = np.zeros(20)
    right = rng.uniform(-0.8, 0.8, 7)
    q[6:13] = right
    q[13:20] = right
    return q


def test_mirror_symmetry_forward_kinematics(models):
    rng = np.random.default_rng(3)
    for model in models.values():
        names = [f.name for f in model.pin_model.frames]
        pairs = [(n, n.replace("_r", "_l")) for n in names if n.endswith("_r")]
        pairs += [(n, "l_" + n[2:]) for n in names if n.startswith("r_")]
        pairs += [(n, n.replace("_r_link", "_l_link")) for n in names if n.endswith("_r_link")]
        assert len(pairs) == 3 + 1 + 10 + 4  # segments, HJC, limb landmarks, massless links
        for _ in range(20):
            q = _random_symmetric_q(rng)
            pin.forwardKinematics(model.pin_model, model.pin_data, q)
            pin.updateFramePlacements(model.pin_model, model.pin_data)
            for right, left in pairs:
                p_r = model.pin_data.oMf[model.pin_model.getFrameId(right)]
                p_l = model.pin_data.oMf[model.pin_model.getFrameId(left)]
                np.testing.assert_allclose(p_l.translation, R_R2L @ p_r.translation, atol=1e-12)
                np.testing.assert_allclose(p_l.rotation, R_R2L @ p_r.rotation @ R_R2L, atol=1e-12)


# (coordinate stem, moving frame, component of ground position, direction: +1 up/anterior/right)
# "medial" is -Z on the right and +Z on the left, encoded as side-dependent below.
SIGN_CHECKS = [
    ("hip_flexion", "{s}_KJC", 0, "+"),  # flexion: knee moves anterior
    ("hip_adduction", "{s}_KJC", 2, "medial"),  # adduction: knee moves medially
    ("hip_rotation", "{s}_LFE", 0, "+"),  # internal rotation: lateral epicondyle turns anterior
    ("knee_angle", "{s}_AJC", 0, "+"),  # extension: ankle moves anterior
    ("ankle_angle", "{s}_TTII", 1, "+"),  # dorsiflexion: toes move up
    ("ankle_eversion", "{s}_MHV", 1, "+"),  # eversion: lateral border rises, sole turns outward
    ("ankle_eversion", "{s}_MHI", 1, "-"),
    ("ankle_adduction", "{s}_TTII", 2, "medial"),  # adduction: toes move medially
]


@pytest.mark.parametrize("stem, frame, component, direction", SIGN_CHECKS)
@pytest.mark.parametrize("side", ["r", "l"])
def test_anatomical_signs(models, stem, frame, component, direction, side):
    model = models["female"]
    q0 = model.neutral()
    q1 = q0.copy()
    q1[COORDINATE_NAMES.index(f"{stem}_{side}")] = 0.2
    name = frame.format(s=side)
    delta = model.frame_position(name, q1) - model.frame_position(name, q0)
    if direction == "medial":
        sign = -1.0 if side == "r" else 1.0
    else:
        sign = 1.0 if direction == "+" else -1.0
    assert sign * delta[component] > 1e-3, (name, delta)


def test_sole_turns_outward_on_eversion(models):
    model = models["male"]
    for side, lateral in (("r", 1.0), ("l", -1.0)):
        q = model.neutral()
        q[COORDINATE_NAMES.index(f"ankle_eversion_{side}")] = 0.3
        sole_normal_down = model.frame_placement(f"foot_{side}", q).rotation @ np.array([0, -1.0, 0])
        assert lateral * sole_normal_down[2] > 0.2  # the sole faces laterally


def test_mass_matrix_spd_random_configurations(models):
    rng = np.random.default_rng(0)
    for model in models.values():
        for _ in range(100):
            q = rng.uniform(-1.5, 1.5, 20)
            q[:3] = rng.uniform(-2, 2, 3)
            M = model.mass_matrix(q)
            np.testing.assert_allclose(M, M.T, atol=0)
            assert np.linalg.eigvalsh(M).min() > 0
            # translational block: total mass times identity
            np.testing.assert_allclose(M[:3, :3], model.total_mass * np.eye(3), rtol=1e-12)


def test_rnea_static_neutral_weight(models):
    for model in models.values():
        q = model.neutral()
        tau = model.rnea(q, q, q)
        assert tau[1] == pytest.approx(model.total_mass * 9.80665, rel=1e-12)
        assert abs(tau[0]) < 1e-9 and abs(tau[2]) < 1e-9


def test_aba_inverts_rnea(models):
    rng = np.random.default_rng(1)
    for model in models.values():
        for _ in range(50):
            q, v, a = rng.uniform(-1, 1, (3, 20))
            tau = model.rnea(q, v, a)
            np.testing.assert_allclose(model.aba(q, v, tau), a, atol=1e-9)


def test_gravity_is_minus_y(models):
    np.testing.assert_allclose(models["male"].pin_model.gravity.linear, [0, -9.80665, 0])


def test_coordinate_maps(models):
    model = models["male"]
    assert model.coordinate_names == COORDINATE_NAMES
    assert tuple(model.pin_model.names)[1:] == COORDINATE_NAMES
    assert model.q_index["knee_angle_l"] == 16
    c = model.coordinate("ankle_eversion_l")
    assert (c.side, c.dof, c.joint, c.axis) == ("l", "AEI", "ankle", (1.0, 0.0, 0.0))
