"""OpenSim body names -> the lbmsk model's 7 bodies: ``calcn_*``, ``talus_*``, ``toes_*`` and
``foot_*`` -> ``foot_*``; ``tibia_*`` -> ``leg_*``; ``femur_*`` -> ``thigh_*``; ``pelvis``. Shared by
the ExternalLoads and C3D readers.
"""

from __future__ import annotations

__all__ = ["BODY_STEMS", "model_body"]

# OpenSim body stem -> lbmsk body stem (the side suffix _r/_l is kept).
BODY_STEMS: dict[str, str] = {
    "calcn": "foot",
    "talus": "foot",
    "toes": "foot",
    "foot": "foot",
    "tibia": "leg",
    "leg": "leg",
    "femur": "thigh",
    "thigh": "thigh",
}


def model_body(name: str) -> str | None:
    """lbmsk body for an OpenSim (or lbmsk) body name, e.g. ``calcn_r`` -> ``foot_r``; None if none."""
    name = name.strip()
    if name == "pelvis":
        return "pelvis"
    stem, sep, side = name.rpartition("_")
    if sep and side in ("r", "l") and stem in BODY_STEMS:
        return f"{BODY_STEMS[stem]}_{side}"
    return None
