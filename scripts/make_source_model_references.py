"""Make the source-model test excerpts and OpenSim's reference results under tests/data/<case>/.

Run as ``python scripts/make_source_model_references.py OPENSIM_MODELS_GIT_DIR [--out tests/data]``
with a Python that imports ``opensim`` (4.6 from PyPI) and ``lbmsk``. OPENSIM_MODELS_GIT_DIR is a
clone (or bare mirror) of https://github.com/opensim-org/opensim-models; files are read with
``git show COMMIT:PATH`` at ``COMMIT`` below, so the output depends only on that commit.

For each case (Gait2354 walk, Gait2392 walk, Rajagopal 2016 walk, Hamner 2010 full-body run):

1. the model, stripped of what inverse dynamics and posing do not use (ForceSet: muscles and
   actuators, which OpenSim's ID excludes anyway; MarkerSet, ContactGeometrySet, ProbeSet,
   ControllerSet, WrapObjectSets and attached geometry), written as ``model.osim``;
2. the IK motion ``ik.mot``: rows of the repository's IK result within the case's window, or, for
   Rajagopal (the repository has no IK result), OpenSim's InverseKinematicsTool run on the
   repository's marker file with the generic Rajagopal2016 model carrying the pipeline's
   pre-scale marker set and its IK setup's marker tasks;
3. ``grf.mot``: the rows of the ground reaction file from 0.05 s before to 0.05 s after the
   window, every ``decimate``-th row, and ``loads.xml`` (an ExternalLoads file pointing at it);
4. ``opensim_id.sto``: OpenSim's InverseDynamicsTool on those files (coordinates low-passed at
   6 Hz, lbmsk's default), computed once here;
5. ``opensim_poses.csv``: OpenSim's own posing of the model at every 4th IK frame (coordinates
   set from ``ik.mot`` unfiltered): each body's ground rotation (row-major) and origin (m);
6. ``PROVENANCE.md``.
"""

from __future__ import annotations

import argparse
import math
import shutil
import subprocess
import xml.etree.ElementTree as ET
from pathlib import Path

COMMIT = "20a888b"  # opensim-org/opensim-models, "Merge pull request #183"
REPOSITORY = "https://github.com/opensim-org/opensim-models"
BODIES = ("pelvis", "femur_r", "tibia_r", "talus_r", "calcn_r", "toes_r", "femur_l", "tibia_l", "talus_l", "calcn_l", "torso", "hand_r")
CASES = {
    "osim_gait2354": dict(
        title="Gait2354 walk (OpenSim 4 format, knee + in extension, subtalar held constant by IK)",
        model="Pipelines/Gait2354_Simbody/OutputReference/subject01_simbody.osim",
        ik="Pipelines/Gait2354_Simbody/subject01_walk1_ik.mot",
        grf="Pipelines/Gait2354_Simbody/subject01_walk1_grf.mot",
        loads="Pipelines/Gait2354_Simbody/subject01_walk1_grf.xml", window=(0.5, 1.4), decimate=2),
    "osim_gait2392": dict(
        title="Gait2392 walk (MultiplierFunction knee translations)",
        model="Pipelines/Gait2392_Simbody/OutputReference/subject01_simbody.osim",
        ik="Pipelines/Gait2392_Simbody/subject01_walk1_ik.mot",
        grf="Pipelines/Gait2392_Simbody/subject01_walk1_grf.mot",
        loads="Pipelines/Gait2392_Simbody/subject01_walk1_grf.xml", window=(0.5, 1.4), decimate=2),
    "osim_rajagopal": dict(
        title="Rajagopal 2016 walk (walker knee: knee_angle + in flexion, coupled rotations; PinJoint ankle)",
        model="Models/Rajagopal/Rajagopal2016.osim",
        trc="Pipelines/Rajagopal/ExpData/motion_capture_walk.trc",
        ik_setup="Pipelines/Rajagopal/IK/ik_setup_walk.xml",
        markers="Pipelines/Rajagopal/Scale/markerset_walk_preScale.xml",
        grf="Pipelines/Rajagopal/ExpData/grf_walk.mot",
        loads="Pipelines/Rajagopal/ID/grf_walk.xml", window=(0.45, 1.35), decimate=8),
    "osim_hamner": dict(
        title="Hamner 2010 full-body running model (arms, lumbar joint), a run",
        model="Pipelines/Hamner/outputReference/subject02_registered.osim",
        ik="Pipelines/Hamner/outputReference/ResultsIK/subject02_running_ik.mot",
        grf="Pipelines/Hamner/subject02_running_grf.mot",
        loads="Pipelines/Hamner/External_Loads.xml", window=(1.0, 1.8), decimate=1),
}
POSE_STRIDE = 4  # every 4th IK frame is posed
STRIP = ("ForceSet", "MarkerSet", "ContactGeometrySet", "ProbeSet", "ControllerSet", "WrapObjectSet",
         "attached_geometry", "VisibleObject", "ComponentSet")


def git_show(git_dir: Path, path: str) -> bytes:
    return subprocess.run(["git", f"--git-dir={git_dir}", "show", f"{COMMIT}:{path}"], check=True,
                          capture_output=True).stdout


def strip_model(text: bytes) -> bytes:
    root = ET.fromstring(text)
    for parent in root.iter():
        for child in list(parent):
            if child.tag in STRIP:
                parent.remove(child)
    ET.indent(root, "\t")
    return b'<?xml version="1.0" encoding="UTF-8" ?>\n' + ET.tostring(root)


def excerpt_table(text: bytes, t0: float, t1: float, every: int = 1) -> str:
    """Header kept (row counts updated), data rows with t0 <= time <= t1, every ``every``-th."""
    lines = text.decode().splitlines()
    end = next(i for i, line in enumerate(lines) if line.strip().lower() == "endheader")
    header, labels, rows = lines[:end + 1], lines[end + 1], lines[end + 2:]
    kept = [r for r in rows if r.strip() and t0 - 1e-9 <= float(r.split()[0]) <= t1 + 1e-9][::every]
    fixed = []
    for line in header:
        key = line.strip().split("=")[0].split()[0] if line.strip() else ""
        if key == "nRows":
            line = f"nRows={len(kept)}"
        elif key == "datarows":
            line = f"datarows {len(kept)}"
        elif key == "range":
            line = f"range {kept[0].split()[0]} {kept[-1].split()[0]}"
        fixed.append(line)
    return "\n".join(fixed + [labels] + kept) + "\n"


def loads_xml(template: bytes, datafile: str) -> str:
    root = ET.fromstring(template)
    for element in root.iter():
        if element.tag in ("datafile", "data_source_name"):
            element.text = datafile
        if element.tag == "external_loads_model_kinematics_file":
            element.text = ""
    return '<?xml version="1.0" encoding="UTF-8" ?>\n' + ET.tostring(root, encoding="unicode") + "\n"


def run_rajagopal_ik(osim, git_dir: Path, case: dict, folder: Path) -> None:
    """OpenSim's IK of the marker file with the generic model (its IK setup's marker weights)."""
    work = folder / "_ik"
    work.mkdir(exist_ok=True)
    model_root = ET.fromstring(git_show(git_dir, case["model"]))
    markers = ET.fromstring(git_show(git_dir, case["markers"])).find(".//MarkerSet")
    for marker in markers.iter("Marker"):  # OpenSim 3 <body> -> OpenSim 4 parent frame socket
        body = marker.find("body")
        if body is not None:
            marker.remove(body)
            ET.SubElement(marker, "socket_parent_frame").text = f"/bodyset/{(body.text or '').strip()}"
    holder = model_root.find("Model")
    holder.remove(holder.find("MarkerSet"))
    holder.append(markers)
    (work / "model.osim").write_bytes(ET.tostring(model_root))
    (work / "markers.trc").write_bytes(git_show(git_dir, case["trc"]))
    (work / "setup.xml").write_bytes(git_show(git_dir, case["ik_setup"]))
    tool = osim.InverseKinematicsTool(str(work / "setup.xml"))
    model = osim.Model(str(work / "model.osim"))
    tool.setModel(model)
    tool.set_marker_file(str(work / "markers.trc"))
    tool.setStartTime(case["window"][0])
    tool.setEndTime(case["window"][1])
    tool.setOutputMotionFileName(str(work / "ik.mot"))
    tool.set_report_marker_locations(False)
    tasks = tool.getIKTaskSet()
    names = {model.getMarkerSet().get(i).getName() for i in range(model.getMarkerSet().getSize())}
    for i in range(tasks.getSize()):
        if tasks.get(i).getName() not in names:
            tasks.get(i).setApply(False)
    tool.run()
    (folder / "ik.mot").write_text((work / "ik.mot").read_text())
    shutil.rmtree(work)


def run_id(osim, folder: Path) -> None:
    model = osim.Model(str(folder / "model.osim"))  # kept referenced: the tool does not own it
    tool = osim.InverseDynamicsTool()
    tool.setModel(model)
    tool.setCoordinatesFileName(str(folder / "ik.mot"))
    tool.setExternalLoadsFileName(str(folder / "loads.xml"))
    tool.setLowpassCutoffFrequency(6.0)
    table = osim.Storage(str(folder / "ik.mot"))
    tool.setStartTime(table.getFirstTime())
    tool.setEndTime(table.getLastTime())
    tool.setResultsDir(str(folder))
    tool.setOutputGenForceFileName("opensim_id.sto")
    excluded = osim.ArrayStr()
    excluded.append("Muscles")
    tool.setExcludedForces(excluded)
    if not tool.run():
        raise RuntimeError(f"InverseDynamicsTool failed in {folder}")


def write_poses(osim, folder: Path) -> None:
    model = osim.Model(str(folder / "model.osim"))
    state = model.initSystem()
    motion = osim.Storage(str(folder / "ik.mot"))
    labels = [motion.getColumnLabels().get(i) for i in range(motion.getColumnLabels().getSize())]
    degrees = motion.isInDegrees()
    coordinates = model.getCoordinateSet()
    bodies = [b for b in BODIES if model.getBodySet().contains(b)]
    rows = ["time,body," + ",".join(f"R{i}{j}" for i in range(3) for j in range(3)) + ",px,py,pz"]
    for k in range(0, motion.getSize(), POSE_STRIDE):
        vector = motion.getStateVector(k)
        values = vector.getData()
        for i, label in enumerate(labels[1:]):
            if not coordinates.contains(label):
                continue
            coordinate = coordinates.get(label)
            value = values.get(i)
            if degrees and coordinate.getMotionType() == osim.Coordinate.Rotational:
                value = math.radians(value)
            coordinate.setLocked(state, False)
            coordinate.setValue(state, value, False)
        model.realizePosition(state)
        for body in bodies:
            transform = model.getBodySet().get(body).getTransformInGround(state)
            R, p = transform.R(), transform.p()
            cells = [f"{R.get(i, j):.9g}" for i in range(3) for j in range(3)] + [f"{p.get(i):.9g}" for i in range(3)]
            rows.append(f"{vector.getTime():.8f},{body}," + ",".join(cells))
    (folder / "opensim_poses.csv").write_text("\n".join(rows) + "\n")


def provenance(name: str, case: dict, osim) -> str:
    t0, t1 = case["window"]
    caveat = ("\nThe generic model is not scaled to the subject (marker RMS about 8 cm): ik.mot is a walk in the\n"
              "model's conventions for testing the mapping, not an accurate reconstruction of the trial.\n"
              if "trc" in case else "")
    source = case.get("ik") or (f"OpenSim {osim.__version__} IK of {case['trc']} (setup {case['ik_setup']}, "
                                f"generic model with the marker set {case.get('markers')})")
    return f"""# {name}: {case['title']}

Excerpts of files from {REPOSITORY} at commit {COMMIT} (the repository states no licence: test
data only, never copied into the package). Made by `scripts/make_source_model_references.py`
(re-run it to regenerate; it needs `opensim` {osim.__version__} from PyPI).

| file | made from | what was cut |
|---|---|---|
| model.osim | {case['model']} | {', '.join(STRIP)} removed (inverse dynamics and posing do not use them) |
| ik.mot | {source} | rows {t0} to {t1} s |
| grf.mot | {case['grf']} | rows {t0 - 0.05:.2f} to {t1 + 0.05:.2f} s, every {case['decimate']} row(s) |
| loads.xml | {case['loads']} | data file renamed to grf.mot |
| opensim_id.sto | OpenSim {osim.__version__} InverseDynamicsTool on model.osim, ik.mot, loads.xml | coordinates low-passed at 6 Hz; muscles excluded |
| opensim_poses.csv | OpenSim {osim.__version__} posing of model.osim at every {POSE_STRIDE}th ik.mot frame (unfiltered) | bodies {', '.join(BODIES)} |
{caveat}"""


def make_case(osim, git_dir: Path, out: Path, name: str, case: dict) -> None:
    folder = out / name
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "model.osim").write_bytes(strip_model(git_show(git_dir, case["model"])))
    t0, t1 = case["window"]
    if "ik" in case:
        (folder / "ik.mot").write_text(excerpt_table(git_show(git_dir, case["ik"]), t0, t1))
    else:
        run_rajagopal_ik(osim, git_dir, case, folder)
    (folder / "grf.mot").write_text(excerpt_table(git_show(git_dir, case["grf"]), t0 - 0.05, t1 + 0.05, case["decimate"]))
    (folder / "loads.xml").write_text(loads_xml(git_show(git_dir, case["loads"]), "grf.mot"))
    run_id(osim, folder)
    write_poses(osim, folder)
    (folder / "PROVENANCE.md").write_text(provenance(name, case, osim))
    for extra in folder.glob("*.log"):
        extra.unlink()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("git_dir", type=Path, help="clone or mirror of opensim-org/opensim-models")
    parser.add_argument("--out", type=Path, default=Path(__file__).resolve().parents[1] / "tests" / "data")
    parser.add_argument("--case", action="append", choices=sorted(CASES), help="only these cases (default: all)")
    args = parser.parse_args()
    import opensim as osim

    for name in args.case or sorted(CASES):
        make_case(osim, args.git_dir.resolve(), args.out.resolve(), name, CASES[name])
        print(f"wrote {args.out / name}")


if __name__ == "__main__":
    main()
