"""lbmsk view on the shared OpenSim walk (Gait2354 subject01_walk1): OpenSim's IK motion mapped through
its model, the markers and the ground reactions; the page in headless Chromium."""

from __future__ import annotations

import json
import re

import numpy as np
from _browser import browser_check
from conftest import shared_data

from lbmsk.cli.main import main
from lbmsk.report.gait_events import gait_events_from_loads

SUBJECT = '[subject]\nsex = "male"\nage = 25\nheight = 1.75\nmass = 72.6\nupper_body = true\n'  # tests/_real_trials.py's


def test_walk_page(tmp_path, capsys):
    folder = shared_data("opensim_gait2354_walk1")
    subject = tmp_path / "subject.toml"
    subject.write_text(SUBJECT, encoding="utf-8")
    out = tmp_path / "walk.html"
    assert main(["view", str(folder / "subject01_walk1_ik.mot"), str(subject), "--profile", "opensim",
                 "--source-model", str(folder / "subject01_simbody.osim"), "--loads", str(folder / "subject01_walk1_grf.xml"),
                 "--markers", str(folder / "subject01_walk1.trc"), "-o", str(out)]) == 0
    assert "73 frames, 0.4 to 1.6 s" in capsys.readouterr().out
    document = json.loads(re.search(r'<script type="application/json" id="lbmsk-scene">(.*?)</script>',
                                    out.read_text(encoding="utf-8"), re.S)[1])
    nodes = {n["path"]: n for n in document["nodes"]}
    # the measured pelvis markers sit within 3 cm of the model's (the pelvis re-referenced through the source model)
    labels = {n["label"]: n for n in document["nodes"] if "label" in n}
    assert len([p for p in nodes if "/markers/" in p]) == 41
    model_asis = next(n for p, n in nodes.items() if "/model_markers/" in p and n["label"] == "R.ASIS")
    measured_asis = next(n for p, n in nodes.items() if "/markers/" in p and n["label"] == "R.ASIS")
    gap = np.linalg.norm(np.reshape(model_asis["position"], (-1, 3)) - np.reshape(measured_asis["position"], (-1, 3)), axis=1)
    assert gap.mean() < 0.03, gap.mean()
    assert labels
    # the % gait cycle: the right foot strikes inside the motion, and the page's percent rises 0 -> 100 across its cycle
    right = np.array([np.nan if v is None else v for v in document["cycle"]["r"]])
    assert np.isfinite(right).sum() > 10 and np.all(np.diff(right[np.isfinite(right)][:10]) > 0)
    # deferred for start-up: lbmsk.io.external_loads 169 ms
    from lbmsk.io.external_loads import read_external_loads

    cycles = gait_events_from_loads(read_external_loads(folder / "subject01_walk1_grf.xml"))["r"].cycles()
    times = document["t0"] + np.array(document["times"])
    first = times[np.isfinite(right)][0]
    assert any(abs(first - c.start) < 1 / 60 + 1e-6 for c in cycles)

    report = browser_check(out, tmp_path / "walk.png")
    assert report["page_errors"] == [] and report["console_errors"] == [] and report["outside_requests"] == [], report
    assert report["pixels"]["non_background_fraction"] > 0.03
