"""Try lbmsk's readers on OpenSim example files: every .mot/.sto (and .trc when lbmsk has a TRC
reader) under the folders given, reporting for each: ok, ok with a warning, or the error a user
would see.

Run as ``python scripts/check_opensim_files.py FOLDER [FOLDER ...] [--json OUT]``, e.g. on a
checkout of https://github.com/opensim-org/opensim-models (Apache-2.0) and lbmsk's shared data
folder (``../shared/data``). Nothing is copied; the files are only read. Exit code 0 when every
file read or failed with a :class:`lbmsk.errors.LbmskError` (a worded reason), 1 when any reader
raised something else (a bug to fix).

What was tried (December 2026): every .mot/.sto/.trc of opensim-org/opensim-models at commit
20a888b (129 files; 11 of its largest were absent from the snapshot used: CMC/forward states,
Hamner muscle analyses) and the shared data folder (opensim_gait2354_walk1, opensim_gait2392_so):

* 103 read as they are;
* 14 read with a StorageFileWarning: CMC/RRA/forward results (Gait10dof18musc RRA, Gait2392
  CMC/RRA/forward controls, pseudo, states) record some instants twice (same printed time, values
  equal to ~1e-10); the repeated rows are dropped, the first of each time kept;
* 1 refused with a reason: Gait2392_Simbody/OutputReference/subject01_walk1_ik.mot holds two columns
  labelled ground_force_vx (and the other GRF labels twice): "duplicate column name";
* 10 .trc files: all read by lbmsk.io.trc.read_trc (branch ik) without a warning;
* none raised anything but an lbmsk error.
"""

from __future__ import annotations

import argparse
import json
import sys
import warnings
from pathlib import Path

try:
    import lbmsk  # noqa: F401
except ImportError:  # a source checkout that is not installed
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from lbmsk.errors import LbmskError
from lbmsk.io.storage_reader import read_storage

SUFFIXES = (".mot", ".sto", ".trc")


def _reader(suffix: str):
    if suffix != ".trc":
        return read_storage
    try:
        from lbmsk.io.trc import read_trc
    except ImportError:
        return None
    return read_trc


def check(path: Path) -> dict:
    """{"file", "status" (ok | warning | error | bug | skipped), "detail"} for one file."""
    reader = _reader(path.suffix.lower())
    if reader is None:
        return {"file": str(path), "status": "skipped", "detail": "no TRC reader in this lbmsk"}
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            table = reader(path)
        except LbmskError as exc:
            return {"file": str(path), "status": "error", "detail": str(exc)}
        except Exception as exc:  # noqa: BLE001 - the point is to find these
            return {"file": str(path), "status": "bug", "detail": f"{type(exc).__name__}: {exc}"}
    shape = getattr(getattr(table, "data", None), "shape", None)
    detail = f"shape {shape}" if shape is not None else type(table).__name__
    if caught:
        return {"file": str(path), "status": "warning", "detail": f"{detail}; " + " | ".join(str(w.message) for w in caught)}
    return {"file": str(path), "status": "ok", "detail": detail}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("folders", nargs="+", type=Path)
    parser.add_argument("--json", type=Path, help="also write the results as JSON")
    args = parser.parse_args(argv)
    files = sorted(p for folder in args.folders for p in folder.rglob("*") if p.suffix.lower() in SUFFIXES and p.is_file())
    results = [check(path) for path in files]
    counts: dict[str, int] = {}
    for result in results:
        counts[result["status"]] = counts.get(result["status"], 0) + 1
        if result["status"] != "ok":
            print(f"{result['status']:8s} {result['file']}: {result['detail']}")
    print(f"{len(results)} files: " + ", ".join(f"{n} {status}" for status, n in sorted(counts.items())))
    if args.json:
        args.json.write_text(json.dumps(results, indent=2) + "\n", encoding="utf-8")
    return 1 if counts.get("bug") else 0


if __name__ == "__main__":
    sys.exit(main())
