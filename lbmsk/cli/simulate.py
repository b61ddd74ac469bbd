"""``lbmsk simulate`` and ``lbmsk dynamometer``: forward dynamics and the virtual dynamometer.

``lbmsk simulate --level LEVEL --inputs FILE SUBJECT --t-end T -o OUT.sto``

The inputs file is a Storage (``.sto``/``.mot``) or CSV table of time (s) plus the level's columns
(:func:`lbmsk.dynamics.simulation_io.input_columns`), linearly interpolated between rows:

=============  ==========================================================================
level          columns
=============  ==========================================================================
torque         ``<coordinate>_moment`` (N·m) for the 14 joint coordinates; optional pelvis
               ``pelvis_t{x,y,z}_force`` (N) and ``pelvis_{tilt,list,rotation}_moment``
               (N·m), default 0 -- the columns ``lbmsk id`` writes, so its output drives a
               simulation directly
active         the same columns, holding the active torques τa (the passive torques are added)
activation     ``<coordinate>_pos`` and ``<coordinate>_neg`` (0-1) for the 14 joint
               coordinates -- as ``lbmsk so`` writes activations.sto
excitation     the same 28 columns holding excitations u (0-1) -- as ``lbmsk so``'s
               excitations.sto (values outside [0, 1] are an error unless ``--clip``)
=============  ==========================================================================

Other columns are ignored (reported in the output header). The simulation runs from the inputs'
first time (or ``--t-start``) to ``--t-end``, from the neutral posture at rest or from
``--initial FILE`` (a motion or an earlier simulation output: q, and ``_speed`` / ``_pos`` /
``_neg`` columns where present). The output lists q, qd and the activations in radians
(``inDegrees=no``; ``--degrees`` for degrees) and reads back with ``lbmsk id``. There is no
contact model: without ``--loads`` or ``--lock pelvis`` the body falls freely.

``lbmsk dynamometer SUBJECT [--dof KFE ...] -o DIR`` runs the isometric and isokinetic sweeps of
:mod:`lbmsk.dynamics.dynamometer` and writes its CSV, PNG and summary files.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path


def register(subparsers) -> None:
    """Add the ``simulate`` and ``dynamometer`` sub-commands (imports stay lazy: fast CLI start)."""
    from lbmsk.cli.main import add_subject_arguments

    p = subparsers.add_parser("simulate", help="forward dynamics of one model level (torque, active, activation, excitation)",
                              description=_simulate_description(), formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--level", required=True, choices=["torque", "active", "activation", "excitation"],
                   help="model level: which quantity the inputs file gives")
    p.add_argument("--inputs", required=True, type=Path, metavar="FILE", help="time + the level's columns (.sto/.mot/.csv)")
    add_subject_arguments(p)
    p.add_argument("--t-end", required=True, type=float, metavar="T", help="s, end time of the simulation")
    p.add_argument("--t-start", type=float, metavar="T0", help="s, start time (default: the inputs' first time)")
    p.add_argument("--initial", type=Path, metavar="FILE", help="initial state from a motion or simulation file (default: neutral, at rest)")
    p.add_argument("--initial-time", type=float, metavar="T", help="s, time of the initial state in --initial (default: its first row)")
    p.add_argument("--lock", metavar="COORDS", help="comma-separated coordinates held fixed at their initial values ('pelvis' for all six)")
    p.add_argument("--loads", type=Path, metavar="XML", help="prescribed external loads: OpenSim ExternalLoads file (no contact model)")
    p.add_argument("--method", default="RK45", choices=["rk4", "RK45", "RK23", "DOP853", "Radau", "BDF", "LSODA"],
                   help="rk4 (fixed step) or a scipy solve_ivp method (default RK45)")
    p.add_argument("--rtol", type=float, default=1e-6, help="solve_ivp relative tolerance (default 1e-6)")
    p.add_argument("--atol", type=float, default=1e-8, help="solve_ivp absolute tolerance (default 1e-8)")
    p.add_argument("--dt", type=float, default=1e-3, metavar="S", help="rk4 step, and the default output interval (default 0.001 s)")
    p.add_argument("--output-dt", type=float, metavar="S", help="s, output sample interval (default --dt)")
    p.add_argument("--no-passive", action="store_true", help="leave out the passive joint torques (Eq. 5)")
    p.add_argument("--clip", action="store_true", help="clip activations/excitations outside [0, 1] instead of stopping")
    p.add_argument("--mtg-params", type=Path, metavar="FILE.toml", help="MTG parameter overrides (see lbmsk.muscle.overrides.load_overrides)")
    p.add_argument("--degrees", action="store_true", help="write rotations in degrees (inDegrees=yes) instead of radians")
    p.add_argument("-o", "--output", required=True, type=Path, metavar="OUT.sto", help=".sto/.mot (Storage v1) or .csv")
    p.set_defaults(func=_cmd_simulate)

    p = subparsers.add_parser("dynamometer", help="virtual dynamometer: isometric and isokinetic strength by forward simulation")
    add_subject_arguments(p)
    p.add_argument("--dof", action="append", metavar="DOF", help="DoF code (HFE HAA HIER KFE ADPF AEI AAA) or joint coordinate; "
                   "repeat or comma-separate (default all 7)")
    p.add_argument("--side", choices=["r", "l", "both"], default="r", help="limb(s) for DoF codes (default r)")
    p.add_argument("--direction", choices=["pos", "neg", "both"], default="both", help="MTG direction(s): pos (+), neg (-) or both")
    p.add_argument("--test", choices=["isometric", "isokinetic", "both"], default="both", help="which sweeps (default both)")
    p.add_argument("--angles", type=int, default=13, metavar="N", help="isometric angles over the ROM (default 13)")
    p.add_argument("--velocities", type=int, default=11, metavar="N", help="isokinetic velocities over ±|ωmax| (default 11)")
    p.add_argument("--stiffness", type=float, metavar="NM_PER_RAD", help="minimum servo stiffness (default 5e4 N·m/rad)")
    p.add_argument("--mtg-params", type=Path, metavar="FILE.toml", help="MTG parameter overrides")
    p.add_argument("-o", "--output", required=True, type=Path, metavar="DIR")
    p.set_defaults(func=_cmd_dynamometer)


def _simulate_description() -> str:
    """The module doc's part on ``lbmsk simulate`` (usage line to the dynamometer paragraph)."""
    doc = __doc__ or ""
    start = doc.find("``lbmsk simulate --level")
    end = doc.find("``lbmsk dynamometer SUBJECT")
    return doc[start:end].strip() if start >= 0 and end > start else ""


def _lock_list(text: str | None) -> list[str]:
    from lbmsk.model.coordinates import PELVIS_NAMES
    from lbmsk.errors import LbmskError

    if not text:
        return []
    names: list[str] = []
    for item in (part.strip() for part in text.split(",")):
        if not item:
            continue
        if item == "pelvis":
            names += [n for n in PELVIS_NAMES if n not in names]
            continue
        from lbmsk.model.coordinates import BY_NAME

        if item not in BY_NAME:
            raise LbmskError(f"--lock: unknown coordinate '{item}'")
        if item not in names:
            names.append(item)
    return names


def _cmd_simulate(args: argparse.Namespace) -> int:
    from lbmsk.cli.main import EXIT_OK, subject_from_args
    from lbmsk.errors import LbmskError
    from lbmsk.dynamics.inverse import provenance_header
    from lbmsk.model.multibody import build_model
    from lbmsk.io.storage import read_storage
    from lbmsk.muscle.overrides import load_overrides
    from lbmsk.muscle.parameters import mtg_parameters
    from lbmsk.dynamics.forward import simulate
    from lbmsk.dynamics.integrators import Integrator
    from lbmsk.dynamics.prescribed_loads import PrescribedLoads
    from lbmsk.dynamics.simulation_io import initial_state_from_storage, inputs_from_storage, write_simulation

    if args.output.suffix.lower() not in (".sto", ".mot", ".csv"):
        raise LbmskError(f"{args.output}: output must end in .sto, .mot or .csv")
    if args.initial_time is not None and args.initial is None:
        raise LbmskError("--initial-time needs --initial FILE")
    integrator = Integrator(method=args.method, rtol=args.rtol, atol=args.atol, dt=args.dt, output_dt=args.output_dt)
    locked = _lock_list(args.lock)
    subject = subject_from_args(args)
    model = build_model(subject)
    params = mtg_parameters(subject, load_overrides(args.mtg_params) if args.mtg_params else None)
    storage = read_storage(args.inputs)
    signal, notes = inputs_from_storage(storage, args.level, clip=args.clip)
    q0 = qd0 = a0 = None
    inputs = [("inputs", args.inputs)]
    if args.initial is not None:
        q0, qd0, a0 = initial_state_from_storage(read_storage(args.initial), model, args.initial_time)
        for name in locked:
            qd0[model.q_index[name]] = 0.0  # a held coordinate starts at rest
        inputs.append(("initial", args.initial))
    loads = None
    if args.loads is not None:
        loads = PrescribedLoads.from_file(args.loads)
        inputs.append(("loads", args.loads))
    result = simulate(model, args.level, signal, args.t_end, params=params, t0=args.t_start, q0=q0, qd0=qd0,
                      a0=a0 if args.level == "excitation" else None, passive=not args.no_passive, loads=loads,
                      locked=locked, integrator=integrator)
    result.notes.extend(notes)
    header = provenance_header(model, inputs)
    write_simulation(result, args.output, header, in_degrees=args.degrees)
    print(f"wrote {args.output}: {args.level} level, {result.n_frames} frames, {result.time[0]:g} to {result.time[-1]:g} s; "
          f"{integrator.describe()}, {result.nfev} evaluations, {result.wall_time_s:.3g} s "
          f"({result.real_time_factor:.3g}x real time)")
    for note in result.notes:
        print(f"  note: {note}")
    return EXIT_OK


def _progress(total_label: str):
    if not sys.stderr.isatty():
        return None

    def report(done: int, total: int) -> None:
        end = "\n" if done >= total else ""
        print(f"\rlbmsk: {total_label} {done}/{total} sweeps", end=end, file=sys.stderr, flush=True)

    return report


def _cmd_dynamometer(args: argparse.Namespace) -> int:
    from lbmsk.cli.main import EXIT_OK, subject_from_args
    from lbmsk.dynamics.dynamometer import (
        TESTS,
        Servo,
        resolve_coordinates,
        run_dynamometer,
        write_dynamometer_report,
    )
    from lbmsk.errors import LbmskError
    from lbmsk.model.multibody import build_model
    from lbmsk.muscle.overrides import load_overrides
    from lbmsk.muscle.parameters import mtg_parameters

    if args.angles < 1 or args.velocities < 1:
        raise LbmskError("--angles and --velocities must be >= 1")
    dofs = [item for value in (args.dof or []) for item in value.split(",") if item.strip()] or None
    sides = ("r", "l") if args.side == "both" else (args.side,)
    coordinates = resolve_coordinates(dofs, sides)
    directions = {"pos": ("+",), "neg": ("-",), "both": ("+", "-")}[args.direction]
    tests = TESTS if args.test == "both" else (args.test,)
    servo = Servo() if args.stiffness is None else Servo(min_stiffness=args.stiffness)
    if not servo.min_stiffness > 0:
        raise LbmskError("--stiffness must be > 0")
    subject = subject_from_args(args)
    model = build_model(subject)
    params = mtg_parameters(subject, load_overrides(args.mtg_params) if args.mtg_params else None)
    report = run_dynamometer(model, params, coordinates, directions=directions, tests=tests, n_angles=args.angles,
                             n_velocities=args.velocities, servo=servo, progress=_progress("dynamometer"))
    paths = write_dynamometer_report(report, args.output, subject.describe())
    summary = report.summary()
    print(f"wrote {len(paths)} files to {args.output}: {len(report.sweeps)} sweeps of {', '.join(coordinates)}; "
          f"max deviation from the direct MTG evaluation {summary['worst_error_pct']:.3g} % of the sweep's peak")
    return EXIT_OK
