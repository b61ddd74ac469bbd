"""Writing an inverse-kinematics result (:class:`lbmsk.kinematics.ik.InverseKinematicsResult`): the
coordinates as an OpenSim motion file and, optionally, the per-frame marker errors."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import numpy as np

from lbmsk.io.atomic import staged_outputs
from lbmsk.io.storage_writer import write_storage
from lbmsk.kinematics.ik import InverseKinematicsResult
from lbmsk.outputs.motion_table import motion_table


def write_inverse_kinematics(result: InverseKinematicsResult, path: str | Path, errors_path: str | Path | None,
                             header: Mapping[str, object] | None = None) -> None:
    """The coordinates as an OpenSim motion file (angles in degrees, translations in m, lbmsk's
    coordinate names, then the lumbar angles when the result has them: what ``lbmsk id`` reads) and, at
    ``errors_path``, the per-frame marker RMS and max error and each marker's distance (m), then the
    torso markers' RMS and distances when the trunk was solved. Both appear together or neither (a full
    disk, Ctrl-C)."""
    # the trunk's fields are optional here: results made before the trunk (and tests' stand-ins) lack them
    lumbar, trunk_note = getattr(result, "lumbar", None), getattr(result, "trunk_note", "")
    torso_rms, torso_error = getattr(result, "lumbar_marker_rms", None), getattr(result, "lumbar_marker_error", None)
    labels, values = motion_table(result.q, lumbar)
    items = dict(header or {})
    items["marker_rms_mean_m"] = f"{float(np.mean(result.marker_rms)):.6g}"
    items["marker_rms_max_m"] = f"{float(np.max(result.marker_rms)):.6g}"
    if trunk_note:
        items["ik_trunk"] = trunk_note
    for contact in result.bound_contacts:
        items[f"ik_bound_{contact.coordinate}_{contact.side}"] = contact.describe()
    with staged_outputs():
        write_storage(path, result.time, labels, values, name="lbmsk_ik", in_degrees=True, header=items)
        if errors_path is not None:
            columns = ("marker_rms", "marker_max", *(f"{name}_error" for name in result.marker_names))
            table = np.column_stack([result.marker_rms, result.marker_max, np.nan_to_num(result.marker_error, nan=-1.0)])
            if torso_rms is not None and torso_error is not None:
                columns += ("torso_marker_rms", *(f"{name}_error" for name in result.lumbar_marker_names))
                table = np.column_stack([table, torso_rms, np.nan_to_num(torso_error, nan=-1.0)])
            # the same provenance as the coordinates: lbmsk recognises the file as its own (a re-run replaces it)
            write_storage(errors_path, result.time, columns, table, name="lbmsk_ik_marker_errors", in_degrees=False,
                          header=items, comments=("marker distances in m; -1 where the marker was missing",))
