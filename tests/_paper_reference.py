"""An independent reference for the MTG torques: the paper's equations written out here, branch by
branch as printed in docs/EQUATIONS.md (the parameter reconstruction's equations.md, intended form
of Eq. 8), with every parameter read straight from the data tables (data/*.csv, each value with its
provenance code there) -- nothing from lbmsk.

    Eq. 6   τ0 = (β1 + β2 s + β3 age + β4 h + β5 m) (1 - μ/2 + μ d)   (w = 0, no temperature given)
    Eq. 7   τθ = max(0, p1 + p2 θ + p3 θ²)
    Eq. 8   v = +ω ("+" MTG) or -ω ("-" MTG); Γ = 3, S = 2, R = 1.5 (constants.csv, V)
            τω = 0 (v >= |ωmax|); (|ωmax| - v)/(|ωmax| + Γ v) (0 <= v < |ωmax|);
                 ((1-R)|ωmax| + S v R (Γ+1)) / ((1-R)|ωmax| + S v (Γ+1)) (v < 0)
    Eq. 5   τp = k1 exp(-k2 (θ - θmax-)) - k3 exp(k4 (θ - θmax+)) - c ω
    Eq. 12  τ = a+ τω+ τθ+ τ0+ + a- τω- τθ- τ0- + τp,  τ0+ > 0, τ0- < 0 (decision 8)

Rows: decision 4, the Table 4 and 5 rows apply to both limbs in lbmsk's coordinates. The joint
order is lbmsk's (right hip flexion, adduction, rotation, knee, ankle angle, eversion, adduction,
then the same on the left)."""

from __future__ import annotations

import csv
import functools
import math
from pathlib import Path

import numpy as np

DATA = Path(__file__).resolve().parents[1] / "data"
DOFS = ("HFE", "HAA", "HIER", "KFE", "ADPF", "AEI", "AAA")
JOINTS = tuple(f"{stem}_{side}" for side in "rl" for stem in
               ("hip_flexion", "hip_adduction", "hip_rotation", "knee_angle", "ankle_angle", "ankle_eversion", "ankle_adduction"))

# Eq. 8 and Eq. 6 constants, the paper's values (data/constants.csv, provenance V).
GAMMA, SLOPE_S, ASYMPTOTE_R = 3.0, 2.0, 1.5
MU = 0.09


@functools.cache
def _rows(name: str) -> list[dict[str, str]]:
    with open(DATA / name, newline="", encoding="utf-8") as f:
        return list(csv.DictReader(f))


@functools.cache
def _joint_row(dof: str, direction: str) -> dict[str, str]:
    return next(r for r in _rows("joints.csv") if r["dof"] == dof and r["direction_sign"] == direction)


@functools.cache
def _strength_row(dof: str, direction: str) -> dict[str, str]:
    return next(r for r in _rows("strength.csv") if r["dof"] == dof and r["direction"] == direction)


def table5_subject(dof: str, direction: str, sex: str) -> tuple[float, float, float, float]:
    """Table 5's reference group (torque N·m, age, height m, mass kg) of one row, sex 'M' or 'F'."""
    r = _strength_row(dof, direction)
    return tuple(float(r[f"{sex}_{k}"]) for k in ("torque_Nm", "age_yr", "height_m", "mass_kg"))


def tau0(dof: str, direction: str, male: bool, age: float, height: float, mass: float, d: float = 0.5) -> float:
    """Eq. 6, signed (decision 8), with the best-estimate β of strength.csv; w = 0, no temperature."""
    r = _strength_row(dof, direction)
    linear = (float(r["beta1_Nm"]) + float(r["beta2_Nm"]) * (1.0 if male else 0.0) + float(r["beta3_mean_Nm_per_yr"]) * age
              + float(r["beta4_mean_N"]) * height + float(r["beta5_mean_Nm_per_kg"]) * mass)
    magnitude = max(linear, 0.0) * (1.0 - MU / 2.0 + MU * d)
    return magnitude if direction == "+" else -magnitude


def tau_theta(dof: str, direction: str, theta: float) -> float:
    r = _joint_row(dof, direction)
    p1, p2, p3 = float(r["p1"]), float(r["p2"]), float(r["p3"])
    return max(0.0, p1 + p2 * theta + p3 * theta * theta)


def omega_max(dof: str, direction: str) -> float:
    return float(_joint_row(dof, direction)["omega_max_abs_rad_s"])


def tau_omega(dof: str, direction: str, omega: float, gamma: float = GAMMA, s: float = SLOPE_S, r: float = ASYMPTOTE_R) -> float:
    """Eq. 8, intended form, branch by branch in the MTG's own shortening velocity."""
    wm = omega_max(dof, direction)
    v = omega if direction == "+" else -omega
    if v >= wm:
        return 0.0
    if v >= 0.0:
        return (wm - v) / (wm + gamma * v)
    return ((1.0 - r) * wm + s * v * r * (gamma + 1.0)) / ((1.0 - r) * wm + s * v * (gamma + 1.0))


def theta_limits(dof: str, male: bool) -> tuple[float, float]:
    """(θmax-, θmax+) of Table 4 for the sex, rad."""
    col = "theta_max_M_rad" if male else "theta_max_F_rad"
    return float(_joint_row(dof, "-")[col]), float(_joint_row(dof, "+")[col])


def passive(dof: str, male: bool, theta: float, omega: float) -> float:
    """Eq. 5 with passive.csv's k1..k4 and c."""
    r = next(x for x in _rows("passive.csv") if x["dof"] == dof)
    k1, k2, k3, k4, c = (float(r[k]) for k in ("k1_Nm", "k2_per_rad", "k3_Nm", "k4_per_rad", "c_Nms_per_rad"))
    lo, hi = theta_limits(dof, male)
    return k1 * math.exp(-k2 * (theta - lo)) - k3 * math.exp(k4 * (theta - hi)) - c * omega


def capacity(dof: str, direction: str, t0: float, theta: float, omega: float) -> float:
    """C = τω τθ τ0 (N·m, signed as τ0)."""
    return tau_omega(dof, direction, omega) * tau_theta(dof, direction, theta) * t0


class SubjectReference:
    """Eq. 12 for one subject: sex, age, height, mass, dominant 'right'/'left'/None (d = 0.5)."""

    def __init__(self, male: bool, age: float, height: float, mass: float, dominant: str | None = None):
        self.male = male
        self.tau0 = np.empty((2, 14))
        for j, name in enumerate(JOINTS):
            side = "right" if name.endswith("_r") else "left"
            d = 0.5 if dominant is None else (1.0 if dominant == side else 0.0)
            for i, direction in enumerate("+-"):
                self.tau0[i, j] = tau0(DOFS[j % 7], direction, male, age, height, mass, d)

    def capacities(self, theta: np.ndarray, omega: np.ndarray) -> np.ndarray:
        """(2, ..., 14) like lbmsk.muscle.torques.capacities, frames (..., 14)."""
        theta, omega = np.broadcast_arrays(np.asarray(theta, float), np.asarray(omega, float))
        out = np.empty((2, *theta.shape))
        for idx in np.ndindex(theta.shape):
            j = idx[-1]
            for i, direction in enumerate("+-"):
                out[(i, *idx)] = capacity(DOFS[j % 7], direction, self.tau0[i, j], theta[idx], omega[idx])
        return out

    def passive(self, theta: np.ndarray, omega: np.ndarray) -> np.ndarray:
        theta, omega = np.broadcast_arrays(np.asarray(theta, float), np.asarray(omega, float))
        out = np.empty(theta.shape)
        for idx in np.ndindex(theta.shape):
            out[idx] = passive(DOFS[idx[-1] % 7], self.male, theta[idx], omega[idx])
        return out

    def joint_torque(self, a_pos, a_neg, theta, omega) -> np.ndarray:
        c = self.capacities(theta, omega)
        return np.asarray(a_pos) * c[0] + np.asarray(a_neg) * c[1] + self.passive(theta, omega)
