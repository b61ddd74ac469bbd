#!/usr/bin/env python3
"""Prove that every CLI output of one lbmsk equals another's (a redesign against lbmsk 0.1).

    python benchmarks/compare_versions.py --baseline /path/to/venvA/bin/lbmsk \\
        --candidate /path/to/venvB/bin/lbmsk [--shared ../shared] -o WORKDIR

Runs the same list of ``lbmsk`` invocations (below, :func:`command_list`) with each executable,
from the repository root (the folder above this script), each command into its own folder
``WORKDIR/baseline/<command>/`` and ``WORKDIR/candidate/<command>/`` (its stdout and stderr are
captured there as ``stdout.txt`` / ``stderr.txt``), the baseline first, then compares every pair of
files. The ``simulate`` commands read the baseline's ``id``/``so`` outputs on both sides by default
(identical input bytes; forward dynamics amplify input differences far beyond 1e-12), each side's own
with ``--simulate-inputs own``; ``so --torques`` of the squat always reads the side's own ``id`` output.
The invocations are listed in ``WORKDIR/commands.txt``. Comparisons:

- ``.sto`` / ``.mot`` / ``.csv``: header lines as text, labels exactly, every number to
  ``|a - b| <= 1e-12 max(|a|, |b|)`` (or both ``|a|, |b| <= 1e-300``); non-numeric cells as text;
- ``.json``: structurally, numbers with the same tolerance, timing keys (``timing_s``, ...) ignored;
- ``.png``: reported as present in both (not compared);
- ``.c``: byte for byte (a unified diff excerpt when not); ``.h``: line by line, no numeric tolerance;
- other text (URDF, stdout, stderr): line by line with the numeric tolerance; other binary
  (``.casadi``): byte for byte.

A line (or JSON string) that differs is accepted only when it becomes equal after replacing what
legitimately differs between two runs, and every such acceptance is printed, never hidden:
the run's own output folder (``WORKDIR/baseline`` vs ``WORKDIR/candidate``), the lbmsk version
string of each executable, ISO timestamps, wall-clock figures in stdout ("... s (...x real time)",
"... s, ... trials/s"), and SHA-256 hashes of output files of the run whose pair itself compares
EQUAL (they differ because the hashed files differ only in such lines). The batch fingerprint in
``.complete.json`` (a hash over the marker's own fields, lbmsk version included) is recomputed from
the marker on both sides and accepted when both recomputations match. The ``seconds`` column of
``batch``'s ``summary.csv`` and JSON keys named ``timing_s`` are wall-clock and ignored (listed).

The commands run with PYTHONSAFEPATH=1: lbmsk batch's worker processes (Python 3.11's forkserver)
otherwise put the current folder, this repository with its own lbmsk/, first on sys.path, and an
installed lbmsk's workers would run the working tree's code instead of their own.

Exit code 0 when every command ran alike (same exit code, 0) and every file pair is EQUAL,
1 otherwise, 2 for bad arguments. Standard library and numpy only.
"""

from __future__ import annotations

import argparse
import atexit
import csv
import dataclasses
import difflib
import hashlib
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from _quick import add_quick, apply_quick, exit_code

REPO = Path(__file__).resolve().parent.parent
RTOL = 1e-12
TINY = 1e-300
SIDES = ("baseline", "candidate")

# Wall-clock values: JSON keys whose whole value is ignored, CSV columns ignored, stdout patterns masked.
TIMING_KEYS = frozenset({"timing_s", "wall_time_s", "cpu_seconds", "elapsed_s", "setup_s",
                         # lbmsk nmpc: solve times and what follows from them
                         "solve_time_s", "cpu_time_s", "real_time_factor"})
TIMING_COLUMNS = frozenset({"seconds", "solve_s", "eval_s", "qp_s"})  # batch summary; nmpc steps.csv
WALL_CLOCK_PATTERNS = (
    # lbmsk simulate: "..., 8186 evaluations, 0.79 s (0.253x real time)"
    re.compile(r"\d[\d.]*(?:e[-+]?\d+)? s \(\d[\d.]*(?:e[-+]?\d+)?x real time\)"),
    # lbmsk batch: "...; 0 failed; 1.8 s, 1.66 trials/s; ..."
    re.compile(r"\d[\d.]*(?:e[-+]?\d+)? s, \d[\d.]*(?:e[-+]?\d+)? trials/s"),
    # lbmsk track: "...: Solve_Succeeded after 35 iterations, 1.9 s; ..."
    re.compile(r"after \d+ iterations, \d[\d.]*(?:e[-+]?\d+)? s;"),
    # lbmsk nmpc: "...; solve 1.11 ms median, real-time factor 18 median, 2.93 worst; ..."
    re.compile(r"solve \d[\d.]*(?:e[-+]?\d+)? ms median, real-time factor \d[\d.]*(?:e[-+]?\d+)? median, \d[\d.]*(?:e[-+]?\d+)? worst"),
)
# Embedded PNG figures (plot's report.html): PNGs are not compared (their metadata names the version)
EMBEDDED_PNG = re.compile(r"data:image/png;base64,[A-Za-z0-9+/=]+")
# Where each install keeps lbmsk's packaged data (site-packages/lbmsk/_data or an editable checkout's data/)
PACKAGED_DATA = re.compile(r"\S*?(?:/lbmsk/_data|/data)(?=/markers/|/examples/)")
TIMESTAMP = re.compile(r"\d{4}-\d{2}-\d{2}[T ]\d{2}:\d{2}(?::\d{2}(?:\.\d+)?)?(?:Z|[+-]\d{2}:?\d{2})?")
HEX64 = re.compile(r"(?<![0-9a-fA-F])[0-9a-f]{64}(?![0-9a-fA-F])")
NUMBER = re.compile(r"[-+]?(?:\d+\.\d*|\.\d+|\d+)(?:[eE][-+]?\d+)?|[-+]?\b(?:inf|nan)\b")


# ------------------------------------------------------------------------------------------------
# The invocations
# ------------------------------------------------------------------------------------------------


@dataclasses.dataclass
class Command:
    name: str
    # "@OUT@" = this command's folder, "@RUN@" = the side's own folder (outputs of its earlier commands),
    # "@IN@" = the folder whose earlier outputs feed this command (--simulate-inputs: the baseline's or the side's own)
    argv: list[str]
    what: str = ""


def command_list(data: Path | None, inputs_dir: Path) -> tuple[list[Command], list[str]]:
    """The invocations, and notes on those left out. ``data`` is the shared data folder (or None);
    ``inputs_dir`` a folder both sides read (the batch manifest is written there)."""
    ex = "data/examples"
    squat = [f"{ex}/squat.mot"]
    loads = ["--loads", f"{ex}/squat_loads.xml"]
    subj = ["--subject", f"{ex}/subject.toml"]
    # subject01 of OpenSim's gait examples: male, 72.6 kg; height not recorded (the tibia suggests
    # about 1.75 m, README of opensim_gait2354_walk1); age not recorded (25 as in lbmsk's README).
    subject01 = ["--sex", "male", "--age", "25", "--height", "1.75", "--mass", "72.6"]
    notes: list[str] = []
    cmds: list[Command] = []
    add = lambda name, argv, what="": cmds.append(Command(name, argv, what))  # noqa: E731

    # -- inverse dynamics
    add("id_squat", ["id", *squat, *loads, *subj, "-o", "@OUT@/squat_id.sto"], "ID, bundled squat, ExternalLoads XML")
    add("id_squat_grf_csv", ["id", *squat, "--grf", f"{ex}/squat_grf.mot", *subj, "-o", "@OUT@/squat_id.csv"],
        "ID, bundled squat, --grf (mapping detected), CSV output")
    walk = data / "opensim_gait2354_walk1" if data else None
    if walk and (walk / "subject01_walk1_ik.mot").is_file():
        walk_args = [str(walk / "subject01_walk1_ik.mot"), "--loads", str(walk / "subject01_walk1_grf.xml"),
                     "--profile", "opensim", "--source-model", str(walk / "subject01_simbody.osim"), *subject01]
        add("id_walk1", ["id", *walk_args, "-o", "@OUT@/walk1_id.sto"], "ID, OpenSim gait2354 walk1, --profile opensim")
        add("id_walk1_csv", ["id", *walk_args, "-o", "@OUT@/walk1_id.csv"], "the same, CSV output")
    else:
        walk = None
        notes.append("opensim_gait2354_walk1 absent: id_walk1, id_walk1_csv, so_walk1_torques and the walk1 batch trial left out")

    # -- static optimisation
    for solver, extra in (("exact", []), ("qp", []), ("qp-batched", []), ("qp-batched", ["--rate-limits"])):
        name = "so_squat_" + solver.replace("-", "_") + ("_rate_limits" if extra else "")
        add(name, ["so", *squat, *loads, *subj, "--solver", solver, *extra, "-o", "@OUT@/so"],
            f"SO, bundled squat, --solver {solver} {' '.join(extra)}".rstrip())
    gait_so = data / "opensim_gait2392_so" if data else None
    if gait_so and (gait_so / "subject01_walk1_Kinematics.sto").is_file():
        so_args = [str(gait_so / "subject01_walk1_Kinematics.sto"), "--loads", str(gait_so / "foot_floor_loads.xml"),
                   "--profile", "opensim", "--source-model", str(gait_so / "subject01_simbody_adjusted_StaticOp.osim"),
                   *subject01]
        # exact as OpenSim's setup (no coordinate filter); the rate limits with the default 6 Hz filter
        add("so_gait2392_exact", ["so", *so_args, "--lowpass", "0", "-o", "@OUT@/so"],
            "SO, OpenSim gait2392 SO trial (1500 frames), exact, --lowpass 0")
        add("so_gait2392_qp_batched_rate_limits", ["so", *so_args, "--solver", "qp-batched", "--rate-limits", "-o", "@OUT@/so"],
            "SO, the same, qp-batched --rate-limits, 6 Hz")
    else:
        notes.append("opensim_gait2392_so absent: so_gait2392_* left out")
    if walk:
        add("so_walk1_torques", ["so", str(walk / "subject01_walk1_ik.mot"), "--torques", str(walk / "opensim_id_output.sto"),
                                 "--profile", "opensim", "--source-model", str(walk / "subject01_simbody.osim"), *subject01,
                                 "--format", "csv", "-o", "@OUT@/so"],
            "SO from OpenSim's stored ID result (--torques), CSV")
    add("so_squat_torques", ["so", *squat, "--torques", "@RUN@/id_squat/squat_id.sto", *subj, "-o", "@OUT@/so"],
        "SO from lbmsk's own stored ID result (id_squat)")

    # -- model description and strength
    add("strength", ["strength", *subj, "-o", "@OUT@/strength"], "peak torques and curves (CSV, PNG)")
    add("urdf", ["urdf", *subj, "-o", "@OUT@/subject.urdf"], "scaled skeleton as URDF")
    add("info", ["info", *subj], "segments and coordinates (stdout.txt)")

    # -- forward simulation: each level on the outputs above, from the squat's first posture with its
    # loads prescribed (without them the body falls freely and rk4 at 1 ms diverges at the torque level)
    start = ["--initial", f"{ex}/squat.mot", "--loads", f"{ex}/squat_loads.xml", "--t-end", "0.2"]
    levels = (
        ("torque", "@IN@/id_squat/squat_id.sto", [], "ID moments"),
        ("active", "@IN@/id_squat/squat_id.sto", [], "ID moments as active torques"),
        ("activation", "@IN@/so_squat_exact/so/activations.sto", [], "SO activations"),
        # 0.1 refuses excitations outside [0, 1] (the SO writes them unclipped): --clip
        ("excitation", "@IN@/so_squat_qp_batched_rate_limits/so/excitations.sto", ["--clip"], "SO excitations"),
    )
    for level, source, extra, what in levels:
        for method in ("rk4", "RK45"):
            out = "@OUT@/sim.sto"
            more: list[str] = []
            if level == "excitation" and method == "RK45":
                out, more = "@OUT@/sim.csv", ["--degrees"]  # CSV writer and degrees, once
            add(f"simulate_{level}_{method.lower()}", ["simulate", "--level", level, "--inputs", source, *subj, *start,
                                                       "--method", method, *extra, *more, "-o", out],
                f"forward dynamics 0.2 s, {what}, {method}{' ' + ' '.join(extra + more) if extra or more else ''}")

    add("dynamometer", ["dynamometer", *subj, "--dof", "KFE,ADPF", "-o", "@OUT@/dyn"], "virtual dynamometer, right knee and ankle")

    # -- batches
    add("batch_glob", ["batch", f"{ex}/squat.mot", "--loads-pattern", "{stem}_loads.xml", *subj, "--steps", "id,so",
                       "--workers", "0", "-o", "@OUT@/batch"], "batch of a glob (the squat), id,so, in-process")
    manifest = inputs_dir / "manifest.csv"
    rel = lambda p: Path(os.path.relpath(Path(p).resolve(), inputs_dir.resolve())).as_posix()  # noqa: E731
    rows = [["trial", "motion", "loads", "grf", "subject", "sex", "age", "height", "mass", "profile", "source_model"],
            ["squat_loads", rel(REPO / ex / "squat.mot"), rel(REPO / ex / "squat_loads.xml"), "", rel(REPO / ex / "subject.toml"),
             "", "", "", "", "", ""],
            ["squat_grf", rel(REPO / ex / "squat.mot"), "", rel(REPO / ex / "squat_grf.mot"), rel(REPO / ex / "subject.toml"),
             "", "", "", "", "", ""]]
    if walk:
        rows.append(["walk1", rel(walk / "subject01_walk1_ik.mot"), rel(walk / "subject01_walk1_grf.xml"), "", "",
                     "male", "25", "1.75", "72.6", "opensim", rel(walk / "subject01_simbody.osim")])
    inputs_dir.mkdir(parents=True, exist_ok=True)
    with open(manifest, "w", newline="", encoding="utf-8") as stream:
        csv.writer(stream, lineterminator="\n").writerows(rows)
    add("batch_manifest", ["batch", str(manifest), "--steps", "id,so", "--workers", "2", "-o", "@OUT@/batch"],
        f"batch of a {len(rows) - 1}-trial CSV manifest, id,so, 2 worker processes")

    # -- the time-coupled SO, tracking, NMPC and the report
    add("so_squat_dynamic", ["so", *squat, *loads, *subj, "--solver", "dynamic", "-o", "@OUT@/so"],
        "SO, bundled squat, --solver dynamic (Eq. 9 coupled)")
    add("track_squat", ["track", *squat, *loads, *subj, "--start", "0.5", "--stop", "0.7", "--nodes", "10",
                        "-o", "@OUT@/track"], "tracking dynamic optimisation, squat 0.5-0.7 s, 10 intervals")
    add("nmpc_squat", ["nmpc", *squat, *subj, "--coordinates", "knee_angle_r", "--horizon", "0.1", "--period", "0.02",
                       "--duration", "0.2", "-o", "@OUT@/nmpc"], "closed-loop NMPC, right knee of the squat, 0.2 s")
    add("plot_squat", ["plot", "@IN@/id_squat/squat_id.sto", "--so", "@IN@/so_squat_exact/so", "-o", "@OUT@/plots"],
        "joint moments and activations (PNG and report.html present; the HTML compared as text)")
    if walk and (walk / "subject01_static.trc").is_file():
        add("calibrate_walk1", ["calibrate", str(walk / "subject01_static.trc"), *subject01, "--markers", "gait2354",
                                "-o", "@OUT@/subject_markers.toml"], "static calibration of the gait2354 markers")
        add("ik_walk1", ["ik", str(walk / "subject01_walk1.trc"), *subject01, "--markers",
                         "@RUN@/calibrate_walk1/subject_markers.toml", "--time-range", "0.6", "0.9", "-o", "@OUT@/walk_ik.mot"],
            "inverse kinematics of the walk's markers, 0.6-0.9 s, with the side's own calibration")
    else:
        notes.append("opensim_gait2354_walk1 absent: calibrate_walk1 and ik_walk1 left out")

    # -- code generation
    add("export_equations", ["export-equations", *subj, "-o", "@OUT@/equations"], "CasADi functions, C code and header")
    add("export_equations_no_c", ["export-equations", *subj, "--no-c", "-o", "@OUT@/equations"], "CasADi functions only")
    return cmds, notes


# ------------------------------------------------------------------------------------------------
# Running
# ------------------------------------------------------------------------------------------------


@dataclasses.dataclass
class Run:
    rc: int
    seconds: float


def child_env() -> dict[str, str]:
    env = dict(os.environ)
    # The commands run from the repository root, which holds a package named lbmsk. Python 3.11's
    # forkserver (lbmsk batch's worker pool) starts with '' (the current folder) first on sys.path
    # and does not apply the parent's sys.path, so without this the workers of *any* installed
    # lbmsk import the repository's working tree instead of their own installation.
    env["PYTHONSAFEPATH"] = "1"
    env.setdefault("MPLBACKEND", "Agg")
    return env


def interpreter_of(exe: Path) -> str | None:
    try:
        with open(exe, "rb") as stream:
            first = stream.readline(512).decode("utf-8", "replace").strip()
    except OSError:
        return None
    if first.startswith("#!"):
        parts = first[2:].split()
        if parts and Path(parts[0]).name != "env" and Path(parts[0]).is_file():
            return parts[0]
    return None


def describe_executable(exe: Path, env: dict[str, str]) -> tuple[str, str]:
    """(version string, description line) of an lbmsk executable."""
    out = subprocess.run([str(exe), "--version"], cwd=REPO, env=env, capture_output=True, text=True, timeout=120)
    version_text = (out.stdout or out.stderr).strip()
    match = re.search(r"(\d+(?:\.\d+)+\S*)", version_text)
    version = match.group(1) if match else ""
    line = f"{exe}: '{version_text}'"
    interp = interpreter_of(exe)
    if interp:
        probe = subprocess.run([interp, "-c", "import sys, lbmsk; print(lbmsk.__file__); print(sys.version.split()[0])"],
                               cwd=REPO, env=env, capture_output=True, text=True, timeout=120)
        if probe.returncode == 0:
            where, pyver = probe.stdout.split()[:2]
            line += f", Python {pyver}, lbmsk imported from {Path(where).parent}"
            if Path(where).resolve().is_relative_to(REPO):
                line += " (this repository's working tree: an editable install)"
            if tuple(int(x) for x in pyver.split(".")[:2]) < (3, 11):
                line += ("\n    WARNING: Python < 3.11 ignores PYTHONSAFEPATH: batch worker processes may import the "
                         "repository's lbmsk/ instead of this installation")
    return version, line


def run_side(side: str, exe: Path, root: Path, inputs_root: Path, commands: list[Command], env: dict[str, str],
             timeout: float) -> dict[str, Run]:
    runs: dict[str, Run] = {}
    for cmd in commands:
        out = root / cmd.name
        out.mkdir(parents=True)
        argv = [str(exe)] + [a.replace("@OUT@", str(out)).replace("@RUN@", str(root)).replace("@IN@", str(inputs_root))
                             for a in cmd.argv]
        start = time.perf_counter()
        with open(out / "stdout.txt", "wb") as so, open(out / "stderr.txt", "wb") as se:
            try:
                rc = subprocess.run(argv, cwd=REPO, env=env, stdin=subprocess.DEVNULL, stdout=so, stderr=se,
                                    timeout=timeout).returncode
            except subprocess.TimeoutExpired:
                se.write(f"\ncompare_versions: timed out after {timeout:g} s\n".encode())
                rc = -999
        runs[cmd.name] = Run(rc, time.perf_counter() - start)
        print(f"  [{side}] {cmd.name:<40s} exit {rc:<3d} {runs[cmd.name].seconds:6.1f} s", flush=True)
    return runs


# ------------------------------------------------------------------------------------------------
# Comparing
# ------------------------------------------------------------------------------------------------


@dataclasses.dataclass
class FileResult:
    rel: str
    status: str = "EQUAL"  # EQUAL, DIFF, PRESENT (PNG), MISSING
    max_rel: float | None = None  # over the numbers compared (None: no numbers)
    where: str = ""  # location of max_rel
    problems: list[str] = dataclasses.field(default_factory=list)
    ignored: list[str] = dataclasses.field(default_factory=list)
    detail: str = ""

    def number(self, rel: float, where: str) -> None:
        if self.max_rel is None or rel > self.max_rel:
            self.max_rel, self.where = rel, where

    def diff(self, text: str) -> None:
        self.status = "DIFF"
        self.problems.append(text)


def rel_diff(a, b) -> np.ndarray:
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    with np.errstate(all="ignore"):
        scale = np.maximum(np.abs(a), np.abs(b))
        rel = np.abs(a - b) / scale
    same = (a == b) | (np.isnan(a) & np.isnan(b)) | (scale <= TINY)
    rel = np.where(same, 0.0, rel)
    return np.where(np.isnan(rel), np.inf, rel)


def _float(text: str) -> float | None:
    try:
        return float(text)
    except ValueError:
        return None


def _clip(text: str, n: int = 400) -> str:
    text = repr(text)
    return text if len(text) <= n else text[: n - 3] + "..."


def _fmt(x: float | None) -> str:
    if x is None:
        return "-"
    return "0" if x == 0 else f"{x:.2g}"


def _is_text(data: bytes) -> bool:
    if b"\0" in data:
        return False
    try:
        data.decode("utf-8")
    except UnicodeDecodeError:
        return False
    return True


def _sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


class Comparer:
    def __init__(self, roots: dict[str, Path], versions: dict[str, str]):
        self.roots = roots
        self.results: dict[str, FileResult] = {}
        self.busy: set[str] = set()
        self.files = {side: sorted(p.relative_to(root).as_posix() for p in root.rglob("*") if p.is_file() or p.is_symlink())
                      for side, root in roots.items()}
        self.hashes: dict[str, dict[str, set[str]]] = {}
        for side, root in roots.items():
            table: dict[str, set[str]] = {}
            for rel in self.files[side]:
                path = root / rel
                if path.is_file():
                    table.setdefault(_sha256(path), set()).add(rel)
            self.hashes[side] = table
        self.path_forms = {}
        for side, root in roots.items():
            forms = {str(root), str(root.resolve()), os.path.relpath(root, REPO)}
            self.path_forms[side] = sorted(forms, key=len, reverse=True)
        self.version_re = {side: re.compile(rf"(?<![\w.]){re.escape(v)}(?![\w.])") if v else None
                           for side, v in versions.items()}

    # -- text rules ------------------------------------------------------------------------------

    def _normalize(self, text: str, side: str) -> tuple[str, set[str]]:
        fired: set[str] = set()
        for form in self.path_forms[side]:
            if form and form in text:
                text = text.replace(form, "<RUN>")
                fired.add("output path")
        pattern = self.version_re[side]
        if pattern is not None and pattern.search(text):
            text = pattern.sub("<VERSION>", text)
            fired.add("lbmsk version")
        if TIMESTAMP.search(text):
            text = TIMESTAMP.sub("<TIMESTAMP>", text)
            fired.add("timestamp")
        for wall in WALL_CLOCK_PATTERNS:
            if wall.search(text):
                text = wall.sub("<WALL-CLOCK>", text)
                fired.add("wall-clock")
        if EMBEDDED_PNG.search(text):
            text = EMBEDDED_PNG.sub("<PNG>", text)
            fired.add("embedded PNG (not compared, as PNG files)")
        if PACKAGED_DATA.search(text):
            text = PACKAGED_DATA.sub("<PACKAGED-DATA>", text)
            fired.add("install location of lbmsk's packaged data")
        return text, fired

    def same_text(self, b: str, c: str, strict: bool = False) -> tuple[bool, set[str], float | None, str]:
        """(accepted, reasons for ignoring, max rel diff of numbers compared, why not accepted)."""
        if b == c:
            return True, set(), None, ""
        nb, fb = self._normalize(b, "baseline")
        nc, fc = self._normalize(c, "candidate")
        reasons = fb | fc
        hb, hc = HEX64.findall(nb), HEX64.findall(nc)
        if len(hb) != len(hc):
            return False, reasons, None, "different number of hashes"
        for x, y in zip(hb, hc):
            if x == y:
                continue
            common = self.hashes["baseline"].get(x, set()) & self.hashes["candidate"].get(y, set())
            if not common:
                return False, reasons, None, f"hash {x[:12]}... vs {y[:12]}... (not of an output pair at one path)"
            verdicts = {r: self.compare(r).status for r in sorted(common)}
            good = [r for r, status in verdicts.items() if status == "EQUAL"]
            if not good:
                return False, reasons, None, f"hash of {', '.join(verdicts)}, which differs"
            nb, nc = nb.replace(x, f"<sha256 {good[0]}>"), nc.replace(y, f"<sha256 {good[0]}>")
            reasons.add(f"sha256 of {good[0]} (its pair is EQUAL)")
        if nb == nc:
            return True, reasons, None, ""
        if strict:
            return False, reasons, None, "text differs"
        sb, sc = NUMBER.split(nb), NUMBER.split(nc)
        xb, xc = NUMBER.findall(nb), NUMBER.findall(nc)
        if sb != sc or len(xb) != len(xc):
            return False, reasons, None, "text differs"
        rel = rel_diff([float(v) for v in xb], [float(v) for v in xc])
        worst = float(rel.max(initial=0.0))
        if worst > RTOL:
            return False, reasons, worst, f"numbers differ (max rel {worst:.3g})"
        return True, reasons, worst, ""

    def _lines(self, res: FileResult, lb: list[str], lc: list[str], where: str, strict: bool = False) -> None:
        if len(lb) != len(lc):
            res.diff(f"{where}: {len(lb)} vs {len(lc)} lines")
            res.detail = _unified(lb, lc, res.rel)
            return
        for i, (b, c) in enumerate(zip(lb, lc), 1):
            ok, reasons, rel, why = self.same_text(b, c, strict)
            at = f"{where} line {i}".strip()
            if rel is not None:
                res.number(rel, at)
            if not ok:
                res.diff(f"{at}: {why}: {_clip(b)} vs {_clip(c)}")
            elif reasons:
                res.ignored.append(f"[{' + '.join(sorted(reasons))}] {at}: {_clip(b)} | {_clip(c)}")

    # -- files -----------------------------------------------------------------------------------

    def compare(self, rel: str) -> FileResult:
        if rel in self.results:
            return self.results[rel]
        if rel in self.busy:  # a hash cycle: cannot vouch for it
            return FileResult(rel, "DIFF", problems=["hash cycle"])
        self.busy.add(rel)
        try:
            res = self._compare(rel)
        finally:
            self.busy.discard(rel)
        self.results[rel] = res
        return res

    def _compare(self, rel: str) -> FileResult:
        res = FileResult(rel)
        pb, pc = self.roots["baseline"] / rel, self.roots["candidate"] / rel
        if not pb.is_file() or not pc.is_file():
            res.status = "MISSING"
            res.problems.append(f"only in {'baseline' if pb.is_file() else 'candidate'}")
            return res
        db, dc = pb.read_bytes(), pc.read_bytes()
        suffix = pb.suffix.lower()
        if suffix == ".png":
            res.status = "PRESENT"
            if not (db.startswith(b"\x89PNG") and dc.startswith(b"\x89PNG")):
                res.diff("not a PNG file on both sides")
            res.detail = f"{len(db)} / {len(dc)} bytes" + (", identical" if db == dc else "")
            return res
        if db == dc:
            if suffix in (".sto", ".mot", ".csv", ".json"):
                res.max_rel = 0.0
            return res
        text = _is_text(db) and _is_text(dc)
        if suffix == ".c" or not text:
            res.diff(f"bytes differ ({len(db)} vs {len(dc)} bytes)")
            if text:
                res.detail = _unified(db.decode().splitlines(), dc.decode().splitlines(), rel)
            else:
                first = next((i for i, (x, y) in enumerate(zip(db, dc)) if x != y), min(len(db), len(dc)))
                res.problems[-1] += f", first at byte {first}"
            return res
        tb, tc = db.decode("utf-8"), dc.decode("utf-8")
        try:
            if suffix in (".sto", ".mot"):
                self._table(res, *_parse_sto(tb), *_parse_sto(tc))
            elif suffix == ".csv":
                self._table(res, *_parse_csv(tb), *_parse_csv(tc))
            elif suffix == ".json":
                self._json(res, json.loads(tb), json.loads(tc), "")
            else:
                self._lines(res, tb.splitlines(), tc.splitlines(), "", strict=suffix == ".h")
        except (ValueError, IndexError) as exc:  # unparsable: fall back to text
            res.problems.append(f"(not parsed as {suffix}: {exc}; compared as text)")
            res.status = "EQUAL"
            self._lines(res, tb.splitlines(), tc.splitlines(), "")
        return res

    def _table(self, res: FileResult, hb, lab_b, rows_b, hc, lab_c, rows_c) -> None:
        self._lines(res, hb, hc, "header")
        if lab_b != lab_c:
            only_b = [x for x in lab_b if x not in lab_c]
            only_c = [x for x in lab_c if x not in lab_b]
            res.diff(f"column labels differ (only baseline: {only_b[:5]}, only candidate: {only_c[:5]}, order or count otherwise)")
            return
        if len(rows_b) != len(rows_c):
            res.diff(f"{len(rows_b)} vs {len(rows_c)} rows")
            return
        if any(len(x) != len(y) for x, y in zip(rows_b, rows_c)):
            res.diff("row lengths differ")
            return
        if not rows_b:
            res.max_rel = res.max_rel or 0.0
            return
        timing = [j for j, name in enumerate(lab_b) if name in TIMING_COLUMNS]
        numeric = [j for j in range(len(lab_b)) if j not in timing]

        def row_name(i: int) -> str:
            first = rows_b[i][0] if rows_b[i] else ""
            return f"row {i + 1} ({lab_b[0]}={first})" if lab_b else f"row {i + 1}"

        try:
            a = np.array([[float(r[j]) for j in numeric] for r in rows_b])
            b = np.array([[float(r[j]) for j in numeric] for r in rows_c])
            vectorised = True
        except ValueError:
            vectorised = False
        if vectorised:
            rel = rel_diff(a, b)
            worst = float(rel.max(initial=0.0))
            i, k = np.unravel_index(int(np.argmax(rel)), rel.shape) if rel.size else (0, 0)
            j = numeric[k] if numeric else 0
            res.number(worst, f"{row_name(i)}, column {lab_b[j]}: {rows_b[i][j]} vs {rows_c[i][j]}")
            if worst > RTOL:
                bad = int((rel > RTOL).sum())
                res.diff(f"{bad} number(s) beyond 1e-12 relative; worst {worst:.3g} at {res.where}")
        else:
            for i, (rb, rc) in enumerate(zip(rows_b, rows_c)):
                for j in numeric:
                    x, y = _float(rb[j]), _float(rc[j])
                    where = f"{row_name(i)}, column {lab_b[j]}"
                    if x is not None and y is not None:
                        r = float(rel_diff(x, y))
                        res.number(r, f"{where}: {rb[j]} vs {rc[j]}")
                        if r > RTOL:
                            res.diff(f"{where}: {rb[j]} vs {rc[j]} (rel {r:.3g})")
                        continue
                    ok, reasons, r, why = self.same_text(rb[j], rc[j])
                    if r is not None:
                        res.number(r, where)
                    if not ok:
                        res.diff(f"{where}: {why}: {_clip(rb[j])} vs {_clip(rc[j])}")
                    elif reasons:
                        res.ignored.append(f"[{' + '.join(sorted(reasons))}] {where}: {_clip(rb[j])} | {_clip(rc[j])}")
        for j in timing:
            pairs = ", ".join(f"{rb[j]}|{rc[j]}" for rb, rc in zip(rows_b, rows_c))
            res.ignored.append(f"[wall-clock] column {lab_b[j]} (baseline|candidate per row): {pairs[:300]}")

    def _json(self, res: FileResult, b, c, path: str) -> None:
        here = path or "(top)"
        if isinstance(b, dict) and isinstance(c, dict):
            for key in list(b) + [k for k in c if k not in b]:
                sub = f"{path}.{key}" if path else str(key)
                if key not in b or key not in c:
                    res.diff(f"{sub}: key only in {'baseline' if key in b else 'candidate'}")
                    continue
                if key in TIMING_KEYS:
                    res.ignored.append(f"[wall-clock] {sub}: {_clip(json.dumps(b[key]), 200)} | {_clip(json.dumps(c[key]), 200)}")
                    continue
                if key == "fingerprint" and b[key] != c[key] and _verify_fingerprint(b) and _verify_fingerprint(c):
                    res.ignored.append(f"[batch fingerprint (sha256 over the marker's own fields incl. lbmsk_version; "
                                       f"recomputed and verified on both sides)] {sub}: {_clip(b[key])} | {_clip(c[key])}")
                    continue
                self._json(res, b[key], c[key], sub)
            if list(b) != list(c) and set(b) == set(c):
                res.diff(f"{here}: key order differs")
        elif isinstance(b, list) and isinstance(c, list):
            if len(b) != len(c):
                res.diff(f"{here}: {len(b)} vs {len(c)} items")
                return
            for i, (x, y) in enumerate(zip(b, c)):
                self._json(res, x, y, f"{path}[{i}]")
        elif isinstance(b, bool) or isinstance(c, bool) or b is None or c is None:
            if type(b) is not type(c) or b != c:
                res.diff(f"{here}: {b!r} vs {c!r}")
        elif isinstance(b, (int, float)) and isinstance(c, (int, float)):
            r = float(rel_diff(b, c))
            res.number(r, f"{here}: {b!r} vs {c!r}")
            if r > RTOL:
                res.diff(f"{here}: {b!r} vs {c!r} (rel {r:.3g})")
            elif type(b) is not type(c):
                res.diff(f"{here}: {type(b).__name__} {b!r} vs {type(c).__name__} {c!r}")
        elif isinstance(b, str) and isinstance(c, str):
            ok, reasons, r, why = self.same_text(b, c)
            if r is not None:
                res.number(r, here)
            if not ok:
                res.diff(f"{here}: {why}: {_clip(b)} vs {_clip(c)}")
            elif reasons:
                res.ignored.append(f"[{' + '.join(sorted(reasons))}] {here}: {_clip(b)} | {_clip(c)}")
        else:
            res.diff(f"{here}: {type(b).__name__} vs {type(c).__name__}")


def _verify_fingerprint(marker: dict) -> bool:
    """Recompute lbmsk batch's trial fingerprint from its .complete.json (lbmsk 0.1's recipe)."""
    try:
        options = dict(marker["options"])
        document = {"lbmsk_version": marker["lbmsk_version"], "trial": marker["trial"], "steps": options.pop("steps"),
                    "solver": options.pop("solver"), "format": options.pop("format"), "subject": marker["subject"],
                    "options": options, "inputs": marker["inputs"]}
        return hashlib.sha256(json.dumps(document, sort_keys=True).encode()).hexdigest() == marker["fingerprint"]
    except (KeyError, TypeError, AttributeError):
        return False


def _parse_sto(text: str):
    lines = text.splitlines()
    end = next(i for i, line in enumerate(lines) if line.strip().lower() == "endheader")
    split = (lambda s: s.split("\t")) if "\t" in lines[end + 1] else str.split
    labels = [x.strip() for x in split(lines[end + 1])]
    rows = [line.split() for line in lines[end + 2:] if line.strip()]
    return lines[: end + 1], labels, rows


def _parse_csv(text: str):
    lines = text.splitlines()
    n = 0
    while n < len(lines) and lines[n].startswith("#"):
        n += 1
    rows = list(csv.reader(lines[n:]))
    return lines[:n], (rows[0] if rows else []), rows[1:]


def _unified(lb: list[str], lc: list[str], name: str, limit: int = 24) -> str:
    out = list(difflib.unified_diff(lb, lc, f"baseline/{name}", f"candidate/{name}", n=0, lineterm=""))
    extra = len(out) - limit
    out = [line if len(line) <= 200 else line[:197] + "..." for line in out[:limit]]
    return "\n".join(out) + (f"\n... {extra} more diff lines" if extra > 0 else "")


# ------------------------------------------------------------------------------------------------
# Main
# ------------------------------------------------------------------------------------------------


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--baseline", type=Path, help="the reference lbmsk executable (e.g. lbmsk 0.1's); required")
    parser.add_argument("--candidate", type=Path, help="the lbmsk executable to check; required")
    parser.add_argument("--shared", type=Path, help="shared folder with data/ (default: <repo>/../shared)")
    parser.add_argument("-o", "--workdir", type=Path, help="WORKDIR: baseline/, candidate/ and inputs/ are (re)made there; required")
    parser.add_argument("--only", metavar="REGEX", help="run only the commands whose name matches (dependencies are not added)")
    parser.add_argument("--simulate-inputs", choices=["baseline", "own"], default="baseline",
                        help="the id/so outputs the simulate commands read: the baseline's on both sides (default: the "
                             "same input bytes, so simulate is compared alone; forward dynamics amplify differences of the "
                             "inputs far beyond 1e-12) or each side's own (the whole chain)")
    parser.add_argument("--timeout", type=float, default=600.0, metavar="S", help="per command (default 600 s)")
    add_quick(parser, only="^(id_squat|so_squat_exact|info|urdf)$")
    args = apply_quick(parser.parse_args(argv))
    if args.quick:  # this environment's lbmsk against itself, into a temporary folder: must be EQUAL
        own = Path(sys.executable).with_name("lbmsk")
        args.baseline, args.candidate = args.baseline or own, args.candidate or own
        if args.workdir is None:
            args.workdir = Path(tempfile.mkdtemp(prefix="lbmsk_compare_quick_"))
            atexit.register(shutil.rmtree, args.workdir, True)
    for name in ("baseline", "candidate", "workdir"):
        if getattr(args, name) is None:
            parser.error(f"--{name} is required")

    exes = {"baseline": args.baseline, "candidate": args.candidate}
    for side, exe in exes.items():
        if not (exe.is_file() and os.access(exe, os.X_OK)):
            parser.error(f"--{side} {exe}: not an executable file")
        exes[side] = Path(os.path.abspath(exe))
    shared = (args.shared if args.shared is not None else REPO.parent / "shared").resolve()
    data = shared / "data" if (shared / "data").is_dir() else None
    workdir = args.workdir.resolve()
    roots = {side: workdir / side for side in SIDES}
    inputs_dir = workdir / "inputs"
    for folder in (*roots.values(), inputs_dir):
        if folder.exists():
            shutil.rmtree(folder)
    for folder in roots.values():
        folder.mkdir(parents=True)

    commands, notes = command_list(data, inputs_dir)
    if data is None:
        notes.insert(0, f"{shared}/data not found: the real-data commands are left out")
    if args.only:
        commands = [c for c in commands if re.search(args.only, c.name)]
    with open(workdir / "commands.txt", "w", encoding="utf-8") as stream:
        stream.write(f"# cwd: {REPO}; @OUT@ = WORKDIR/<side>/<command>, @RUN@ = WORKDIR/<side>, "
                     f"@IN@ = WORKDIR/{'baseline' if args.simulate_inputs == 'baseline' else '<side>'}\n")
        for c in commands:
            stream.write(f"{c.name}: lbmsk {' '.join(c.argv)}\n")

    env = child_env()
    versions = {}
    print(f"repository {REPO}, shared data {data}, workdir {workdir}")
    for side in SIDES:
        versions[side], line = describe_executable(exes[side], env)
        print(f"{side}: {line}")
    for note in notes:
        print(f"note: {note}")
    print(f"running {len(commands)} commands per executable, baseline first; simulate reads the "
          f"{'baseline' if args.simulate_inputs == 'baseline' else 'own'} id/so outputs")

    runs: dict[str, dict[str, Run]] = {}
    totals: dict[str, float] = {}
    start_all = time.perf_counter()

    for side in SIDES:
        t0 = time.perf_counter()
        feed = roots["baseline"] if args.simulate_inputs == "baseline" else roots[side]
        runs[side] = run_side(side, exes[side], roots[side], feed, commands, env, args.timeout)
        totals[side] = time.perf_counter() - t0

    t0 = time.perf_counter()
    comparer = Comparer(roots, versions)
    all_files = sorted(set(comparer.files["baseline"]) | set(comparer.files["candidate"]))
    by_command: dict[str, list[str]] = {c.name: [] for c in commands}
    for rel in all_files:
        by_command.setdefault(rel.split("/", 1)[0], []).append(rel)

    print("\nfiles (baseline vs candidate):")
    ok_all = True
    table = []
    ignored_kinds: dict[str, int] = {}
    for cmd in commands:
        rb, rc = runs["baseline"][cmd.name].rc, runs["candidate"][cmd.name].rc
        problems = []
        if rb != 0:
            problems.append(f"baseline exit code {rb}")
        if rc != rb:
            problems.append(f"exit codes {rb} vs {rc}")
        worst: float | None = None
        n_diff = 0
        n_ignored = 0
        for rel in by_command.get(cmd.name, []):
            res = comparer.compare(rel)
            if res.max_rel is not None:
                worst = res.max_rel if worst is None else max(worst, res.max_rel)
            good = res.status in ("EQUAL", "PRESENT")
            n_diff += not good
            n_ignored += len(res.ignored)
            label = {"EQUAL": "EQUAL", "PRESENT": "PRESENT", "DIFF": "DIFF", "MISSING": "MISSING"}[res.status]
            extra = ""
            if res.max_rel is not None:
                extra = f"  max rel {_fmt(res.max_rel)}" + (f" at {res.where}" if res.max_rel > 0 else "")
            if res.status == "PRESENT":
                extra = f"  (PNG in both, not compared: {res.detail})"
            if res.ignored:
                extra += f"  ({len(res.ignored)} ignored difference{'s' if len(res.ignored) > 1 else ''})"
            print(f"{label:<8s}{rel}{extra}")
            for p in res.problems:
                print(f"          ! {p}")
            if res.detail and res.status != "PRESENT":
                print("\n".join("          | " + line for line in res.detail.splitlines()))
            for item in res.ignored:
                print(f"          ignored {item}")
                kind = item[1:item.index("]")] if item.startswith("[") else "?"
                for k in kind.split(" + "):
                    k = re.sub(r"^sha256 of .*", "sha256 of an output whose pair is EQUAL", k)
                    ignored_kinds[k] = ignored_kinds.get(k, 0) + 1
        for p in problems:
            print(f"DIFF    {cmd.name}: {p}")
        if not by_command.get(cmd.name):
            print(f"DIFF    {cmd.name}: no output files")
        status = "EQUAL" if not problems and not n_diff and by_command.get(cmd.name) else "DIFF"
        ok_all &= status == "EQUAL"
        table.append((cmd.name, f"{rb}/{rc}", len(by_command.get(cmd.name, [])), worst, n_ignored, status,
                      runs["baseline"][cmd.name].seconds, runs["candidate"][cmd.name].seconds))
    compare_s = time.perf_counter() - t0

    print("\nsummary (max rel diff: over all numbers of the command's files; ignored: accepted differences listed above)\n")
    print("| command | exit b/c | files | max rel diff | ignored | result | s (baseline / candidate) |")
    print("|---|---|---|---|---|---|---|")
    for name, codes, n, worst, n_ign, status, tb, tc in table:
        print(f"| {name} | {codes} | {n} | {_fmt(worst)} | {n_ign} | {status} | {tb:.1f} / {tc:.1f} |")
    n_equal = sum(row[5] == "EQUAL" for row in table)
    print(f"\n{n_equal} of {len(table)} commands EQUAL, {sum(r[2] for r in table)} file pairs; tolerance 1e-12 relative "
          f"(1e-300 absolute); baseline {versions['baseline']}, candidate {versions['candidate']}")
    if ignored_kinds:
        print("ignored differences by kind: " + "; ".join(f"{k}: {v}" for k, v in sorted(ignored_kinds.items())))
    print(f"runtime: baseline {totals.get('baseline', 0):.0f} s, candidate {totals.get('candidate', 0):.0f} s, "
          f"comparison {compare_s:.1f} s, total {time.perf_counter() - start_all:.0f} s")
    print("ALL EQUAL" if ok_all else "DIFFERENCES FOUND")
    return 0 if ok_all else 1


if __name__ == "__main__":
    sys.exit(exit_code(main()))
