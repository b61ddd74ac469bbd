"""Pelvis residuals as biomechanists read them: forces in N and % body weight, moments in N·m and
% body weight × height (the scale of a moment about the pelvis; % body weight alone is a force's
unit). Used by every report of residuals (``id`` stdout, ``so`` and ``track`` summaries).

Residuals are (n, 6): forces along ground X, Y, Z (N), then moments about the pelvis axes (N·m), in
:data:`lbmsk.model.coordinates.PELVIS_NAMES` order. Body weight is the subject's whole mass × g,
whether or not the model carries the upper body."""

from __future__ import annotations

from typing import Any

import numpy as np

from lbmsk.errors import ArgumentError
from lbmsk.model.coordinates import PELVIS_NAMES


def residual_figures(residuals: np.ndarray, model: Any) -> dict[str, Any]:
    """Per pelvis coordinate of ``residuals`` (n, 6): RMS and peak |value| in N or N·m and in % of
    body weight (forces) or of body weight × height (moments), body weight being the subject's mass
    times the model's |g|; plus the references used."""
    values = np.asarray(residuals, dtype=float)
    if values.ndim != 2 or values.shape[1] != len(PELVIS_NAMES):
        raise ArgumentError("residuals", f"must be (n, {len(PELVIS_NAMES)}), got {values.shape}")
    weight = float(model.subject.mass) * float(np.linalg.norm(model.skeleton.gravity))
    height_m = float(model.subject.height)
    rms = np.sqrt(np.mean(values ** 2, axis=0)) if values.size else np.zeros(len(PELVIS_NAMES))
    peak = np.abs(values).max(axis=0, initial=0.0)
    figures: dict[str, Any] = {}
    for i, name in enumerate(PELVIS_NAMES):
        force = i < 3
        scale, key = (weight, "body_weight") if force else (weight * float(height_m), "body_weight_height")
        figures[name] = {"unit": "N" if force else "N*m", "rms": float(rms[i]), "peak": float(peak[i]),
                         f"rms_percent_{key}": float(100.0 * rms[i] / scale),
                         f"peak_percent_{key}": float(100.0 * peak[i] / scale)}
    figures["reference"] = {"body_weight_N": weight, "height_m": height_m}
    return figures


def residual_line(figures: dict[str, Any]) -> str:
    """One line for stdout: the largest force and moment residual, RMS and peak, with their percentages."""
    forces = [figures[name] for name in PELVIS_NAMES[:3]]
    moments = [figures[name] for name in PELVIS_NAMES[3:]]
    f = max(forces, key=lambda item: item["rms"])
    m = max(moments, key=lambda item: item["rms"])
    f_name, m_name = (PELVIS_NAMES[forces.index(f)], PELVIS_NAMES[3 + moments.index(m)])
    return (f"pelvis residuals: largest force {f_name} RMS {f['rms']:.1f} N ({f['rms_percent_body_weight']:.1f} % BW), "
            f"peak {f['peak']:.1f} N; largest moment {m_name} RMS {m['rms']:.1f} N*m "
            f"({m['rms_percent_body_weight_height']:.2f} % BW*height), peak {m['peak']:.1f} N*m")
