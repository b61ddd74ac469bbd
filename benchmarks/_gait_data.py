"""What compare_opensim_so.py and bench_moco_inverse.py share: where the real OpenSim trials are, the
subject, and the Gait2392 trial's files and setup (read in place: the data have no licence, never copy
them into the repository)."""

from __future__ import annotations

import argparse
import os
import sys
import warnings
from pathlib import Path

# The shared data live beside the repository (<repo>/../shared/data) unless told otherwise.
DATA_ENV = "LBMSK_SHARED_DATA"
GAIT2392 = "opensim_gait2392_so"
GAIT2354 = "opensim_gait2354_walk1"

# Gait2392 tutorial (Estimating_Joint_Reaction_Loads): setup_static_optimization.xml.
SO_KINEMATICS = "subject01_walk1_Kinematics.sto"
SO_LOADS = "foot_floor_loads.xml"
SO_MODEL = "subject01_simbody_adjusted_StaticOp.osim"
SO_ACTIVATIONS = "opensim_so_activation.sto"
SO_FORCES = "opensim_so_force.sto"
SO_LOWPASS_HZ = None  # the setup's lowpass_cutoff_frequency_for_coordinates is -1: no filter
SO_TIME_RANGE = (0.5, 1.999)  # the setup's initial_time and final_time

# Gait2354 walk (Pipelines/Gait2354_Simbody): subject01_Setup_InverseDynamics.xml.
ID_KINEMATICS = "subject01_walk1_ik.mot"
ID_LOADS = "subject01_walk1_grf.xml"
ID_MODEL = "subject01_simbody.osim"
ID_RESULT = "opensim_id_output.sto"
ID_LOWPASS_HZ = 6.0
ID_TIME_RANGE = (0.4, 1.6)

# Both READMEs: subject01, male, 72.6 kg (the .osim's bodies sum to 72.6 kg); height not recorded,
# the tibia (0.425 m) suggests about 1.75 m. Age: 25 y (not recorded either; the brief's choice).
SUBJECT = {"sex": "male", "age": 25.0, "height": 1.75, "mass": 72.6}


def default_data_dir() -> Path:
    """$LBMSK_SHARED_DATA, else <repository>/../shared/data."""
    if os.environ.get(DATA_ENV):
        return Path(os.environ[DATA_ENV])
    return Path(__file__).resolve().parents[2] / "shared" / "data"


def add_data_argument(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--data-dir", type=Path, default=None,
                        help=f"folder holding {GAIT2392}/ and {GAIT2354}/ (default: ${DATA_ENV}, "
                             "else <repo>/../shared/data)")


def data_folder(args: argparse.Namespace, name: str) -> Path:
    folder = (args.data_dir or default_data_dir()) / name
    if not folder.is_dir():
        message = f"data folder {folder} not found: pass --data-dir or set ${DATA_ENV}"
        if getattr(args, "quick", False):  # tests/package/test_benchmarks.py: skipped, saying why
            from _quick import SKIPPED

            print(f"quick run skipped: {message}", file=sys.stderr)
            raise SystemExit(SKIPPED)
        raise SystemExit(message)
    return folder


def subject(upper_body: bool = False):
    from lbmsk import Subject

    with warnings.catch_warnings():  # 1.75 m is below the paper's male reference range: said once in the output
        warnings.simplefilter("ignore")
        return Subject(**SUBJECT, upper_body=upper_body)


def quiet_warnings() -> None:
    """The trial's known faults (the right foot's torque_identifier names the left foot, as OpenSim
    read it too) and the height's extrapolation are stated in the output, not warned per call."""
    warnings.filterwarnings("ignore", message=".*names the other side.*")
    warnings.filterwarnings("ignore", message=".*outside the paper's male reference subjects.*")
