"""Writing an inverse-dynamics result (:class:`lbmsk.dynamics.inverse.InverseDynamicsResult`) as a
generalized-force table: Storage v1 (``.sto``/``.mot``) or CSV + JSON sidecar."""

from __future__ import annotations

from pathlib import Path

from lbmsk.dynamics.inverse import InverseDynamicsResult
from lbmsk.io.storage_writer import write_storage
from lbmsk.signal.filtering import sample_rate


def write_inverse_dynamics(result: InverseDynamicsResult, path: str | Path, header: dict[str, object] | None = None) -> Path:
    """Write generalized forces as Storage v1 (.sto/.mot) or CSV (.csv) + JSON sidecar, atomically,
    with a provenance header (:func:`lbmsk.io.storage_writer.write_storage`); columns
    ``<coordinate>_force`` (N) / ``<coordinate>_moment`` (N*m), then ``lumbar_*_moment`` (N*m) when the
    lumbar joint moved, 15 significant digits; ``lumbar_angles`` in the header says where its angles
    came from (with the upper body)."""
    items = dict(header or {})
    items["lowpass_hz"] = float(result.lowpass_hz) if result.lowpass_hz else "none"
    if result.time.size > 1:
        items["sample_rate_hz"] = float(f"{sample_rate(result.time):.6g}")
    items["units"] = "forces in N, moments in N*m, time in s"
    if result.lumbar_moments is not None or result.lumbar_origin != "none":
        items["lumbar_angles"] = result.lumbar_origin
    if result.upper_body_origin:
        items["upper_body_inertia"] = result.upper_body_origin
    for i, note in enumerate(result.notes, 1):
        items[f"note_{i}"] = note
    write_storage(path, result.time, result.output_labels, result.output_values,
                  name="Inverse Dynamics Generalized Forces", in_degrees=False, header=items)
    return Path(path)
