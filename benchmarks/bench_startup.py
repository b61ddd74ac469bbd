#!/usr/bin/env python3
"""Whole-process time of ``lbmsk id`` on the real 73-frame Gait2354 walk against OpenSim 4.6's
InverseDynamicsTool running the trial's own setup file, and of ``lbmsk --help`` / ``lbmsk info``.

    python benchmarks/bench_startup.py [--opensim-python PATH] [--repeats 9] [--json OUT.json]

Each sample is one fresh process timed from outside (``time.perf_counter`` around
``subprocess.run``): what a user waits for. The runs alternate (lbmsk id, OpenSim, lbmsk --help,
lbmsk info, repeat) so that both sides see the same machine load; medians are reported, and the
ratio lbmsk / OpenSim of the medians measured in this run; also the CPU time (user + system) of
each process, which other jobs on a shared machine inflate much less than the wall time. The load
average is printed before and after (other jobs slow both sides, not necessarily alike).

- lbmsk: ``<this interpreter> -m lbmsk id walk_ik.mot --loads walk_grf.xml --profile opensim
  --source-model subject01_simbody.osim --sex male --age 25 --height 1.75 --mass 72.6 -o OUT``
  with this repository first on PYTHONPATH (the source model maps the coordinates; the same command
  without ``--source-model``, mapping by name, is timed alongside), byte-compiled first (``compileall``, as an installed
  package is), or ``--lbmsk CMD`` to time an installed executable.
- OpenSim: ``<opensim python> -c "import opensim; opensim.InverseDynamicsTool(SETUP).run()"`` on
  a copy of ``subject01_Setup_InverseDynamics.xml`` (and of its ExternalLoads XML) whose file
  names are made absolute and whose results go to a temporary folder (the shared data folder is
  only read). Same trial, 6 Hz low-pass, 0.4-1.6 s, muscles excluded. The interpreter comes from
  ``--opensim-python`` or ``$LBMSK_OPENSIM_PYTHON``; without one, only lbmsk is timed.

Data: ``--data-dir`` or ``$LBMSK_SHARED_DATA``, else ``<repo>/../shared/data``. Asserts nothing.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
import xml.etree.ElementTree as ET
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _gait_data import GAIT2354, SUBJECT, add_data_argument, data_folder  # noqa: E402
from _opensim import opensim_interpreter  # noqa: E402
from _quick import add_quick, apply_quick, exit_code, skipped  # noqa: E402

REPO = Path(__file__).resolve().parent.parent
SETUP = "subject01_Setup_InverseDynamics.xml"
OPENSIM_SCRIPT = "import sys, opensim; opensim.InverseDynamicsTool(sys.argv[1]).run()"


def opensim_setup(trial: Path, folder: Path) -> Path:
    """A copy of the trial's setup (and ExternalLoads) XML in ``folder`` with absolute input names
    and ``folder`` as results directory."""
    tree = ET.parse(trial / SETUP)
    tool = tree.getroot().find("InverseDynamicsTool")
    loads_name = tool.findtext("external_loads_file").strip()
    loads = ET.parse(trial / loads_name)
    for datafile in loads.getroot().iter("datafile"):
        datafile.text = str(trial / datafile.text.strip())
    loads.write(folder / loads_name)
    for tag in ("model_file", "coordinates_file"):
        tool.find(tag).text = str(trial / tool.findtext(tag).strip())
    tool.find("external_loads_file").text = str(folder / loads_name)
    tool.find("results_directory").text = str(folder)
    tool.find("input_directory").text = str(folder)
    setup = folder / SETUP
    tree.write(setup)
    return setup


def _children_cpu() -> float:
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def timed(command: list[str], cwd: Path, env: dict) -> tuple[float, float]:
    """(wall s, CPU s = user + system of the process and its children)."""
    cpu = _children_cpu()
    start = time.perf_counter()
    done = subprocess.run(command, cwd=cwd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    elapsed = time.perf_counter() - start
    if done.returncode != 0:
        raise SystemExit(f"{' '.join(command[:4])} ... failed (exit {done.returncode}):\n{done.stderr[-2000:]}")
    return elapsed, _children_cpu() - cpu


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeats", type=int, default=9)
    parser.add_argument("--opensim-python", help="interpreter that can import opensim (default: $LBMSK_OPENSIM_PYTHON)")
    parser.add_argument("--lbmsk", help="lbmsk executable to time (default: this interpreter -m lbmsk on this repository)")
    parser.add_argument("--json", type=Path)
    add_data_argument(parser)
    add_quick(parser, repeats=1)
    args = apply_quick(parser.parse_args())
    trial = data_folder(args, GAIT2354)
    python, why = opensim_interpreter(args.opensim_python)
    if python is None:
        print(f"OpenSim skipped: {why}")
        skipped("OpenSim's InverseDynamicsTool", why)
    lbmsk = args.lbmsk.split() if args.lbmsk else [sys.executable, "-m", "lbmsk"]
    env = {**os.environ}
    if not args.lbmsk:
        env["PYTHONPATH"] = os.pathsep.join([str(REPO), env.get("PYTHONPATH", "")])
        # byte-compile once, as an installed package is: otherwise (PYTHONDONTWRITEBYTECODE, a
        # fresh checkout) every run recompiles lbmsk's sources, ~0.2 s
        subprocess.run([sys.executable, "-m", "compileall", "-q", str(REPO / "lbmsk")], check=True)
    subject = ["--sex", SUBJECT["sex"], "--age", f"{SUBJECT['age']:g}", "--height", f"{SUBJECT['height']:g}",
               "--mass", f"{SUBJECT['mass']:g}"]
    times: dict[str, list[float]] = {"lbmsk id": [], "lbmsk id (name mapping)": [], "opensim InverseDynamicsTool": [],
                                     "lbmsk --help": [], "lbmsk info": []}
    cpu: dict[str, list[float]] = {name: [] for name in times}
    load_before = os.getloadavg()
    with tempfile.TemporaryDirectory(prefix="bench_startup_") as tmp:
        folder = Path(tmp)
        id_command = [*lbmsk, "id", str(trial / "subject01_walk1_ik.mot"), "--loads", str(trial / "subject01_walk1_grf.xml"),
                      "--profile", "opensim", "--source-model", str(trial / "subject01_simbody.osim"), *subject,
                      "-o", str(folder / "lbmsk_id.sto")]
        osim_command = [python, "-c", OPENSIM_SCRIPT, str(opensim_setup(trial, folder))] if python else None
        # the same without --source-model: the coordinates mapped by name (issue 23's cost of the mapping)
        names_command = [c for c in id_command if c not in ("--source-model", str(trial / "subject01_simbody.osim"))]
        commands = {"lbmsk id": id_command, "lbmsk id (name mapping)": names_command, "opensim InverseDynamicsTool": osim_command,
                    "lbmsk --help": [*lbmsk, "--help"], "lbmsk info": [*lbmsk, "info", *subject]}
        for name, command in commands.items():  # warm the page cache once, untimed
            if command:
                timed(command, folder, env)
        for _ in range(args.repeats):
            for name, command in commands.items():
                if command:
                    wall, used = timed(command, folder, env)
                    times[name].append(wall)
                    cpu[name].append(used)
    load_after = os.getloadavg()
    medians = {name: statistics.median(v) for name, v in times.items() if v}
    cpu_medians = {name: statistics.median(v) for name, v in cpu.items() if v}
    print(f"load average before {load_before[0]:.2f} {load_before[1]:.2f} {load_before[2]:.2f}, "
          f"after {load_after[0]:.2f} {load_after[1]:.2f} {load_after[2]:.2f} (1, 5, 15 min; {os.cpu_count()} CPUs)")
    print(f"{args.repeats} alternating runs each, medians (min - max) [s]; CPU = user + system time of the process "
          "(less sensitive to other jobs than the wall time):")
    for name, values in times.items():
        if values:
            print(f"  {name:30s} wall {medians[name]:.3f}  ({min(values):.3f} - {max(values):.3f})   "
                  f"CPU {cpu_medians[name]:.3f}  ({min(cpu[name]):.3f} - {max(cpu[name]):.3f})")
    result = {"repeats": args.repeats, "load_before": load_before, "load_after": load_after, "times_s": times,
              "cpu_s": cpu, "medians_s": medians, "cpu_medians_s": cpu_medians, "opensim_python": python}
    if "opensim InverseDynamicsTool" in medians:
        ratio = medians["lbmsk id"] / medians["opensim InverseDynamicsTool"]
        cpu_ratio = cpu_medians["lbmsk id"] / cpu_medians["opensim InverseDynamicsTool"]
        result["ratio_lbmsk_over_opensim"] = ratio
        result["cpu_ratio_lbmsk_over_opensim"] = cpu_ratio
        print(f"lbmsk id / OpenSim whole process: wall {ratio:.2f}x, CPU {cpu_ratio:.2f}x (target <= 1.0, aim 0.75)")
        names_ratio = medians["lbmsk id (name mapping)"] / medians["opensim InverseDynamicsTool"]
        result["ratio_name_mapping_over_opensim"] = names_ratio
        print(f"lbmsk id without --source-model / OpenSim: wall {names_ratio:.2f}x")
    if args.json:
        args.json.write_text(json.dumps(result, indent=1), encoding="utf-8")
    return 0


if __name__ == "__main__":
    sys.exit(exit_code(main()))
