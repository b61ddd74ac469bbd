"""lbmsk's lumbar angles from torso markers against OpenSim's own IK on the Gait2354 walk (issue 25).

lbmsk: ``calibrate`` on subject01_static.trc with the shipped ``gait2354`` map (male 25 y, 1.75 m,
72.6 kg: the trunk's static posture from the acromion and head-vertex landmarks, the torso markers
registered in the upper body's frame), then ``inverse_kinematics`` on subject01_walk1.trc, 0.4-1.6 s
(73 frames at 60 Hz), torso markers Sternum, R/L.Acromium, Top.Head, R/L.Temple. Reference:
OpenSim's IK of the same trial (subject01_walk1_ik.mot: lumbar_extension, lumbar_bending,
lumbar_rotation). Per angle: the RMS difference, the correlation, the mean offset (lbmsk - OpenSim;
the pelvis and torso frames of the two models differ, so a constant offset is expected) and the RMS
after removing it. Timings (best of ``--repeats``): IK with and without the torso markers (the
difference is the trunk's cost), and the lumbar fit alone. The legs' coordinates are checked to be
identical with and without the torso markers. The data are read in place (no licence).

    python benchmarks/compare_opensim_lumbar.py [--repeats 5] [--json out.json] [--quick]
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import pathlib
import sys
import time
import warnings

import numpy as np
from _gait_data import GAIT2354, default_data_dir
from _quick import add_quick, apply_quick, exit_code, skip_all

COMPARED = ("lumbar_extension", "lumbar_bending", "lumbar_rotation")
TIME_RANGE = (0.4, 1.6)


def lumbar_comparison(ours_deg: np.ndarray, reference_deg: np.ndarray) -> dict[str, dict[str, float]]:
    """Per angle (columns of COMPARED, degrees): rms, r, offset (ours - reference), rms_after_offset."""
    out = {}
    for j, name in enumerate(COMPARED):
        d = ours_deg[:, j] - reference_deg[:, j]
        offset = float(np.mean(d))
        out[name] = {"rms_deg": float(np.sqrt(np.mean(d**2))), "r": float(np.corrcoef(ours_deg[:, j], reference_deg[:, j])[0, 1]),
                     "offset_deg": offset, "rms_after_offset_deg": float(np.sqrt(np.mean((d - offset) ** 2))),
                     "range_ours_deg": float(np.ptp(ours_deg[:, j])), "range_opensim_deg": float(np.ptp(reference_deg[:, j]))}
    return out


def run(folder, repeats: int = 5) -> dict:
    from lbmsk import Subject
    from lbmsk.io.markers import read_marker_file
    from lbmsk.io.storage_reader import read_storage
    from lbmsk.kinematics.calibrate import calibrate
    from lbmsk.kinematics.ik import inverse_kinematics, solve_trunk
    from lbmsk.kinematics.marker_map import read_marker_map
    from lbmsk.model.multibody import build_model

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        model = build_model(Subject("male", 25, 1.75, 72.6))
    prior = read_marker_map("gait2354", model.skeleton, model.subject.height, sex="male")
    calibrated = calibrate(model, read_marker_file(folder / "subject01_static.trc"), prior)
    walk = read_marker_file(folder / "subject01_walk1.trc").between(*TIME_RANGE)
    marker_map = calibrated.marker_map
    timings: dict[str, float] = {}

    def best(label, call):
        values = []
        for _ in range(repeats):
            start = time.perf_counter()
            out = call()
            values.append(time.perf_counter() - start)
        timings[label] = min(values)
        return out

    with_torso = best("ik_with_torso_s", lambda: inverse_kinematics(model, walk, marker_map))
    legs_only = best("ik_without_torso_s", lambda: inverse_kinematics(model, walk, marker_map.body()))
    torso = marker_map.torso()
    # the trunk alone, on a copy of the legs' result (solve_trunk fills it in place)
    best("lumbar_fit_s", lambda: solve_trunk(dataclasses.replace(legs_only, gaps=[], bound_contacts=[]), walk, torso, None))
    assert np.array_equal(with_torso.q, legs_only.q), "the legs changed with the torso markers"
    reference = read_storage(folder / "subject01_walk1_ik.mot")
    reference_deg = np.column_stack([reference.column(name) for name in COMPARED])
    ours_deg = np.degrees(with_torso.lumbar)
    return {"frames": int(walk.n_frames), "static_lumbar_deg": np.degrees(calibrated.lumbar_static).round(3).tolist(),
            "trunk_pose_rms_mm": 1000 * (calibrated.trunk_pose_rms or 0.0),
            "torso_marker_rms_mean_mm": 1000 * float(np.nanmean(with_torso.lumbar_marker_rms)),
            "torso_marker_rms_max_mm": 1000 * float(np.nanmax(with_torso.lumbar_marker_rms)),
            "torso_marker_error_mean_mm": dict(zip(with_torso.lumbar_marker_names,
                                                   (1000 * np.nanmean(with_torso.lumbar_marker_error, axis=0)).round(1).tolist())),
            "comparison": lumbar_comparison(ours_deg, reference_deg), "timings": timings}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", default=None, help="shared data folder (default $LBMSK_SHARED_DATA or ../shared/data)")
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--json", default=None, help="write the figures here")
    add_quick(parser, repeats=1)
    args = apply_quick(parser.parse_args())
    folder = (default_data_dir() if args.data is None else pathlib.Path(args.data)) / GAIT2354
    if not folder.exists():
        return skip_all(f"{folder} is absent (the shared OpenSim data)")
    report = run(folder, args.repeats)
    print(f"{report['frames']} frames; static lumbar angles {report['static_lumbar_deg']} deg "
          f"(torso pose RMS {report['trunk_pose_rms_mm']:.1f} mm); torso marker RMS mean "
          f"{report['torso_marker_rms_mean_mm']:.1f} mm, worst {report['torso_marker_rms_max_mm']:.1f} mm")
    print(f"  per marker (mm): {report['torso_marker_error_mean_mm']}")
    print(f"{'angle':<18} {'RMS':>6} {'r':>6} {'offset':>7} {'RMS-off':>8} {'range':>6} {'OpenSim':>8}  (deg)")
    for name, c in report["comparison"].items():
        print(f"{name:<18} {c['rms_deg']:6.2f} {c['r']:6.3f} {c['offset_deg']:7.2f} {c['rms_after_offset_deg']:8.2f} "
              f"{c['range_ours_deg']:6.1f} {c['range_opensim_deg']:8.1f}")
    t = report["timings"]
    print(f"IK with torso {1000 * t['ik_with_torso_s']:.1f} ms, without {1000 * t['ik_without_torso_s']:.1f} ms, "
          f"lumbar fit alone {1000 * t['lumbar_fit_s']:.2f} ms (best of {args.repeats})")
    if args.json:
        with open(args.json, "w", encoding="utf-8") as stream:
            json.dump(report, stream, indent=2)
    return exit_code(0)


if __name__ == "__main__":
    sys.exit(main())
