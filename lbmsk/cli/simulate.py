"""``lbmsk simulate``: forward dynamics of one model level (its --help text is :data:`DESCRIPTION`)."""

from __future__ import annotations

import argparse
import math
from pathlib import Path

from lbmsk.cli._common import (
    EXIT_OK,
    activation_time_constants_note,
    add_activation_time_constants_argument,
    add_examples,
    add_loads_arguments,
    add_renamed_option,
    add_subject_arguments,
    check_lock_option,
    check_output_suffix,
    check_outputs,
    external_loads_from_args,
    mtg_parameters_from_args,
    subject_from_args,
    subject_inputs,
)
from lbmsk.conventions import EXCITATION_ROWS, EXCITATION_ROWS_HELD, EXCITATION_ROWS_INTERPOLATED, INTEGRATION_METHODS, MODEL_LEVELS
from lbmsk.errors import ArgumentError

OUTPUT_SUFFIXES = (".sto", ".mot", ".csv")

# Plain text: argparse shows it as written (no reST markup in --help).
DESCRIPTION = """\
Forward dynamics of one model level. The inputs file is a Storage (.sto/.mot) or CSV table of
time (s) plus the level's columns, linearly interpolated between rows (excitations: as the file's
excitation_rows header says, see --excitation-rows):

  level       columns of --inputs
  torque      <coordinate>_moment (N*m) for the 14 joint coordinates; optional pelvis
              pelvis_t{x,y,z}_force (N) and pelvis_{tilt,list,rotation}_moment (N*m), default 0:
              the columns 'lbmsk id' writes, so its output drives a simulation directly
  active      the same columns holding the active torques (the passive torques are added),
              or 'lbmsk so''s OUTDIR/mtg_torques.sto (<coordinate>_pos + _neg, summed)
  activation  <coordinate>_pos and <coordinate>_neg (0-1) for the 14 joint coordinates:
              'lbmsk so' writes them as OUTDIR/activations.sto
  excitation  the same 28 columns holding excitations (0-1): 'lbmsk so' writes
              OUTDIR/excitations.sto (values outside [0, 1] are an error unless --clip)

Other columns are ignored (reported in the output header). The simulation runs from the inputs'
first time (or --t-start) to --t-end, from the neutral posture at rest or from --initial FILE (a
motion or an earlier simulation output: q, and _speed / _pos / _neg columns where present). The
output lists q, qd and the activations in radians (--units deg for degrees) and reads back with
'lbmsk id'. --contact puts the feet on a floor (y = 0 in ground; smooth sphere-floor contact,
4 spheres per foot, data/contact.csv): the model stands or falls on it, starting standing (feet on
the floor) unless --initial gives the state, and the contact forces are written beside the output
as <stem>_grf.mot (OpenSim's GRF columns). Without --contact, --loads/--grf or --lock pelvis the
body falls freely. A coordinate that leaves its range of motion is reported (first time, value) on stderr
and in the output header; a simulation that diverges stops with exit code 4."""


def register(subparsers) -> None:
    p = subparsers.add_parser("simulate", help="forward dynamics of one model level (torque, active, activation, excitation)",
                              description=DESCRIPTION)
    p.add_argument("--level", required=True, choices=list(MODEL_LEVELS),
                   help="model level: which quantity the inputs file gives")
    p.add_argument("--inputs", required=True, type=Path, metavar="FILE", help="time + the level's columns (.sto/.mot/.csv)")
    add_subject_arguments(p)
    p.add_argument("--t-end", required=True, type=float, metavar="T", help="s, end time of the simulation")
    p.add_argument("--t-start", type=float, metavar="T0", help="s, start time (default: the inputs' first time)")
    p.add_argument("--initial", type=Path, metavar="FILE", help="initial state from a motion or simulation file (default: neutral, at rest)")
    p.add_argument("--initial-time", type=float, metavar="T", help="s, time of the initial state in --initial (default: its first row)")
    p.add_argument("--lock", metavar="COORDS", help="comma-separated coordinates held fixed at their initial values ('pelvis' for all six)")
    add_loads_arguments(p, "prescribed external loads (added to --contact's): ")
    p.add_argument("--contact", action="store_true",
                   help="foot-floor contact (floor y = 0): spheres on the feet; writes <stem>_grf.mot beside the output")
    p.add_argument("--method", default="RK45", choices=list(INTEGRATION_METHODS),
                   help="rk4 (fixed step) or a scipy solve_ivp method (default RK45)")
    p.add_argument("--rtol", type=float, default=1e-6, help="solve_ivp relative tolerance (default 1e-6)")
    p.add_argument("--atol", type=float, default=1e-8, help="solve_ivp absolute tolerance (default 1e-8)")
    p.add_argument("--dt", type=float, default=1e-3, metavar="S", help="rk4 step, and the default output interval (default 0.001 s)")
    p.add_argument("--output-dt", type=float, metavar="S", help="s, output sample interval (default --dt)")
    p.add_argument("--max-angle", type=float, default=360.0, metavar="DEG",
                   help="a rotation beyond +-DEG stops the run as diverged, exit code 4 (default 360; 0: no limit)")
    p.add_argument("--no-passive", action="store_true", help="leave out the passive joint torques (Eq. 5)")
    p.add_argument("--clip", action="store_true", help="clip activations/excitations outside [0, 1] instead of stopping")
    p.add_argument("--excitation-rows", choices=list(EXCITATION_ROWS), metavar="READING",
                   help="how excitation rows apply between their times, overruling the file's excitation_rows header: "
                   f"{EXCITATION_ROWS_HELD} (row k over (t_k-1, t_k], as lbmsk so --solver dynamic, track and nmpc write "
                   f"them) or {EXCITATION_ROWS_INTERPOLATED}. Default: the header's; without one, "
                   f"{EXCITATION_ROWS_INTERPOLATED} (lbmsk so --solver dynamic's older files: held); recorded in the output")
    p.add_argument("--mtg-params", type=Path, metavar="FILE.toml", help="MTG parameter overrides (see lbmsk.muscle.overrides.load_overrides)")
    add_activation_time_constants_argument(p)
    p.add_argument("--units", choices=["deg", "rad"], default=None,
                   help="angle unit of the output (default rad, inDegrees=no; deg: inDegrees=yes)")
    add_renamed_option(p, "--degrees", "--units", "units", const="deg")
    p.add_argument("-o", "--output", required=True, type=Path, metavar="OUT.sto",
                   help=".sto/.mot (Storage v1) or .csv; an existing file is replaced only if lbmsk wrote it")
    p.set_defaults(func=run)
    add_examples(p, "lbmsk so data/examples/squat.mot --loads data/examples/squat_loads.xml --subject data/examples/subject.toml -o out/squat_so",
                 "lbmsk simulate --level active --inputs out/squat_so/mtg_torques.sto --initial data/examples/squat.mot "
                 "--loads data/examples/squat_loads.xml --subject data/examples/subject.toml --t-end 0.5 -o out/squat_sim.sto")


def run(args: argparse.Namespace) -> int:
    # deferred for start-up: lbmsk.dynamics.forward 409 ms, lbmsk.dynamics.integrators 214 ms
    # deferred for start-up: lbmsk.dynamics.prescribed_loads 153 ms, lbmsk.dynamics.range_of_motion 149 ms
    # deferred for start-up: lbmsk.dynamics.simulation_inputs 260 ms, lbmsk.io.output_paths 2 ms, lbmsk.io.storage_reader 95 ms
    # deferred for start-up: lbmsk.model.coordinates 27 ms, lbmsk.model.multibody 321 ms, lbmsk.outputs.provenance 314 ms
    # deferred for start-up: lbmsk.outputs.simulation 374 ms
    from lbmsk.dynamics.forward import simulate
    from lbmsk.dynamics.integrators import Integrator
    from lbmsk.dynamics.prescribed_loads import PrescribedLoads
    from lbmsk.dynamics.range_of_motion import range_of_motion_exits, warn_range_exits
    from lbmsk.dynamics.simulation_inputs import initial_state_from_storage, inputs_from_storage
    from lbmsk.io.output_paths import loads_inputs
    from lbmsk.io.storage_reader import read_storage
    from lbmsk.model.coordinates import locked_coordinates
    from lbmsk.model.multibody import build_model
    from lbmsk.outputs.provenance import provenance_header
    from lbmsk.outputs.simulation import write_simulation

    check_output_suffix(args.output, OUTPUT_SUFFIXES)
    grf_path = args.output.with_name(args.output.stem + "_grf.mot") if args.contact else None
    if args.initial_time is not None and args.initial is None:
        raise ArgumentError("--initial-time", "needs --initial FILE")
    check_outputs([args.output, *([grf_path] if grf_path else [])], [("inputs", args.inputs), ("initial", args.initial), *loads_inputs(args.loads),
                                  ("grf", args.grf), *subject_inputs(args), ("mtg-params", args.mtg_params)])
    if args.max_angle < 0:
        raise ArgumentError("--max-angle", f"must be >= 0 deg (0: no limit), got {args.max_angle:g}")
    integrator = Integrator(method=args.method, rtol=args.rtol, atol=args.atol, dt=args.dt, output_dt=args.output_dt,
                            max_angle_rad=math.radians(args.max_angle) if args.max_angle else None)
    check_lock_option(args.lock, ", or leave --lock out to lock nothing")
    locked = locked_coordinates(args.lock, "--lock")
    subject = subject_from_args(args, uses_strength=args.level in ("activation", "excitation"))
    model = build_model(subject)
    params = mtg_parameters_from_args(args, subject)
    contact = None
    if args.contact:
        # deferred for start-up: lbmsk.dynamics.foot_contact 5 ms
        from lbmsk.dynamics.foot_contact import model_contact, standing_pelvis_height

        contact = model_contact(model)
    storage = read_storage(args.inputs)
    if args.excitation_rows is not None and args.level != "excitation":
        raise ArgumentError("--excitation-rows", f"applies with --level excitation, not {args.level}")
    signal, notes = inputs_from_storage(storage, args.level, clip=args.clip, rows=args.excitation_rows)
    q0 = qd0 = a0 = None
    inputs = [("inputs", args.inputs)]
    if args.initial is not None:
        q0, qd0, a0 = initial_state_from_storage(read_storage(args.initial), model, args.initial_time)
        for name in locked:
            qd0[model.q_index[name]] = 0.0  # a held coordinate starts at rest
        inputs.append(("initial", args.initial))
    elif contact is not None:  # standing: the lowest spheres touch the floor
        q0 = model.neutral()
        q0[model.q_index["pelvis_ty"]] = standing_pelvis_height(model, contact)
    loads = None
    forces = external_loads_from_args(args)
    if forces is not None:
        loads = PrescribedLoads.from_external_forces(forces)
        inputs.append(("loads", args.loads) if args.loads is not None else ("grf", args.grf))
    result = simulate(model, args.level, signal, args.t_end, params=params, t0=args.t_start, q0=q0, qd0=qd0,
                      a0=a0 if args.level == "excitation" else None, passive=not args.no_passive, loads=loads,
                      locked=locked, integrator=integrator, contact=contact)
    result.notes.extend(notes)
    exits = range_of_motion_exits(model, result.time, result.q, skip=locked)
    result.notes.extend(exit.describe() for exit in exits)
    warn_range_exits(exits, str(args.output))
    header = provenance_header(model, inputs, activation_time_constants=activation_time_constants_note(args, params)
                               if args.level == "excitation" else None)
    write_simulation(result, args.output, header, in_degrees=args.units == "deg")
    if grf_path is not None and result.contact_wrenches is not None:
        # deferred for start-up: lbmsk.outputs.grf 3 ms
        from lbmsk.outputs.grf import write_grf

        write_grf(result.time, result.contact_wrenches, grf_path, header)
    within = (f"{len(exits)} coordinate(s) left the range of motion, first {exits[0].coordinate} at t = {exits[0].time:.6g} s"
              if exits else "every coordinate within its range of motion")
    also = f" and {grf_path}" if grf_path else ""
    print(f"wrote {args.output}{also}: {args.level} level, {result.n_frames} frames, {result.time[0]:g} to {result.time[-1]:g} s; "
          f"{integrator.describe()}, {result.nfev} evaluations, {result.wall_time_s:.3g} s "
          f"({result.real_time_factor:.3g}x real time); {within}")
    for note in result.notes:
        print(f"  note: {note}")
    return EXIT_OK
