"""The 3D viewer of ``lbmsk plot``'s report.html: the trial's motion on the subject its ID (or SO)
header records, with the trial's ground reactions and gait events, as ``lbmsk view`` draws it
(:mod:`lbmsk.report.viewer_html`), embedded as an ``<iframe srcdoc>``.

Optional: without the motion, a subject the header describes, or the ``view`` extra, the report is
written without it and a note says why."""

from __future__ import annotations

import warnings

from lbmsk.errors import InputError
from lbmsk.report.trial_data import TrialData, metadata


def trial_viewer(trial: TrialData) -> tuple[str | None, str | None]:
    """(iframe HTML, None) of a trial's 3D view, or (None, a note saying why there is none)."""
    # deferred for start-up: lbmsk.io.external_loads 20 ms, lbmsk.io.motion 13 ms, lbmsk.io.storage_reader 12 ms
    # deferred for start-up: lbmsk.io.result_origin 1 ms
    # deferred for start-up: lbmsk.model.multibody 106 ms, lbmsk.report.scene 30 ms, lbmsk.report.view_inputs 5 ms
    # deferred for start-up: lbmsk.report.viewer_html 3 ms
    from lbmsk.io.external_loads import external_loads_from_files
    from lbmsk.io.motion import read_motion
    from lbmsk.io.result_origin import SUBJECT_KEY
    from lbmsk.io.storage_reader import read_storage
    from lbmsk.model.multibody import build_model
    from lbmsk.report.scene import build_scene
    from lbmsk.report.view_inputs import subject_from_description
    from lbmsk.report.viewer_html import require_viewer, viewer_iframe, viewer_page

    files = dict(trial.inputs)
    motion_path = files.get("motion")
    table = files.get("moments") or files.get("activations")
    if motion_path is None or table is None:
        return None, "no 3D view: the motion is not known (give --motion, or keep the file the header records)"
    try:
        bundle = require_viewer()
        items = metadata(table, read_storage(table))
        subject = subject_from_description(items.get("subject", ""), items.get(SUBJECT_KEY), str(table))
        model = build_model(subject)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # read_joint_angles warned already, for the powers
            motion = read_motion(motion_path, model, profile=items.get("profile", "none"), missing="zero")
        loads, grf = files.get("loads"), files.get("grf")
        forces = external_loads_from_files(loads, grf) if (loads or grf) else None
        scene = build_scene(model, motion, title=f"{trial.name}: {motion_path.name}", subtitle=subject.describe(),
                            forces=forces, events=trial.events or None)
        scene.notes = [*motion.notes, *scene.notes]
    except InputError as exc:
        return None, f"no 3D view: {exc}"
    return viewer_iframe(viewer_page(scene, bundle)), None


__all__ = ["trial_viewer"]
