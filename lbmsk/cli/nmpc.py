"""``lbmsk nmpc``: closed-loop nonlinear model predictive control (paper §6.2, Fig. 7).

``lbmsk nmpc REFERENCE SUBJECT --horizon T --period DT -o OUTDIR``

Every DT seconds the controller measures the plant (lbmsk's excitation-level forward simulation),
solves Eq. 15 under Eq. 16 over the next T seconds (``--nodes`` intervals, default T/DT) from that
state, warm-started from its previous solution, and applies the first excitations for one period.
The pelvis is fixed (a seated or suspended task: there is no contact model); the ``--coordinates``
move and track REFERENCE (an OpenSim .mot/.sto, angles in the unit its header states), every
other joint is held at the reference's first value.

The plant can differ from the controller's model: ``--plant-strength 0.8`` (peak torques x0.8),
``--push BODY,FX,FY,FZ,T0,T1`` (a force in N, ground axes, through the body's centre of mass
from T0 to T1 s; bodies are the model's links, e.g. leg_r), ``--noise SD[,SDV]`` (sensor
noise: SD degrees on the angles, SDV deg/s on the velocities, default SDV = 10 SD; ``--seed``).

Outputs in OUTDIR: trajectory.sto, controls.sto, reference.sto, steps.csv (solve time and
iterations per step) and summary.json (RMS error per tracked joint in degrees, real-time factor,
solver statuses). A step whose QP fails is counted and reported; by default the loop applies the
best iterate and goes on (``--on-failure continue``); ``--on-failure stop`` ends the run with
exit code 3 and writes nothing.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

from lbmsk.cli._common import (
    EXIT_OK,
    activation_time_constants_note,
    add_activation_time_constants_argument,
    add_examples,
    add_subject_arguments,
    check_output_folder,
    check_outputs,
    directory_outputs,
    mtg_parameters_from_args,
    progress_printer,
    subject_from_args,
    subject_inputs,
)
from lbmsk.errors import ArgumentError

DEFAULT_COORDINATES = "hip_flexion_r,knee_angle_r,ankle_angle_r"

EXAMPLES = (
    "# data/examples/swing.mot: lbmsk's own simulation of a right-leg swing (see data/examples/README.md)",
    "lbmsk nmpc data/examples/swing.mot --subject data/examples/subject.toml --horizon 0.1 --period 0.01 --duration 0.2 -o out/nmpc",
    "lbmsk nmpc data/examples/swing.mot --sex male --age 25 --height 1.8 --mass 80 --horizon 0.1 --period 0.01 --duration 0.2 "
    "--plant-strength 0.8 -o out/nmpc_weak",
    "lbmsk nmpc data/examples/swing.mot --subject data/examples/subject.toml --horizon 0.1 --period 0.01 --duration 0.2 "
    "--push leg_r,40,0,0,0.05,0.1 -o out/nmpc_pushed",
    "lbmsk nmpc data/examples/swing.mot --subject data/examples/subject.toml --coordinates knee_angle_r --horizon 0.2 "
    "--period 0.01 --nodes 10 --duration 0.2 -o out/nmpc_knee",
)


def register(subparsers) -> None:
    p = subparsers.add_parser("nmpc", help="closed-loop NMPC: track a reference with the MTG-driven model (pelvis fixed)",
                              description=_description())
    p.add_argument("reference", type=Path, metavar="REFERENCE", help="motion to track (.mot/.sto/.csv)")
    add_subject_arguments(p)
    p.add_argument("--horizon", type=float, required=True, metavar="T", help="s, prediction horizon")
    p.add_argument("--period", type=float, required=True, metavar="DT", help="s, control period")
    p.add_argument("--nodes", type=int, metavar="N", help="intervals over the horizon (default round(T/DT))")
    p.add_argument("--coordinates", default=DEFAULT_COORDINATES, metavar="COORDS",
                   help=f"comma-separated joint coordinates that move and are tracked (default {DEFAULT_COORDINATES})")
    p.add_argument("--duration", type=float, metavar="S", help="s, length of the run (default: the reference's span)")
    p.add_argument("--weights", type=Path, metavar="FILE.toml", help="Eq. 15 weights ([weights] table, as lbmsk track)")
    p.add_argument("--plant-strength", type=float, default=1.0, metavar="S", help="plant's peak torques times S (default 1)")
    p.add_argument("--push", metavar="BODY,FX,FY,FZ,T0,T1", help="force (N, ground axes) on BODY's centre of mass from T0 to T1 s")
    p.add_argument("--noise", metavar="SD[,SDV]", help="sensor noise: SD deg on angles, SDV deg/s on velocities (default 10 SD)")
    p.add_argument("--seed", type=int, default=0, help="noise seed (default 0)")
    p.add_argument("--max-iter", type=int, default=2, metavar="K", help="SQP iterations per step (default 2; 1: real-time iteration)")
    p.add_argument("--on-failure", choices=["continue", "stop"], default="continue",
                   help="a step whose QP fails: apply the best iterate and go on (default), or stop (exit 3)")
    p.add_argument("--compile", action="store_true", help="compile the constraint Jacobian to C first (needs a C compiler)")
    p.add_argument("--units", choices=["deg", "rad"], help="angle unit when the reference does not say")
    p.add_argument("--mtg-params", type=Path, metavar="FILE.toml", help="MTG parameter overrides (the controller's and the plant's)")
    add_activation_time_constants_argument(p)
    p.add_argument("-o", "--output", type=Path, required=True, metavar="OUTDIR",
                   help="folder of the five outputs (earlier lbmsk outputs there are replaced)")
    add_examples(p, *EXAMPLES)
    p.set_defaults(func=run)


def _description() -> str:
    doc = __doc__ or ""
    start = doc.find("``lbmsk nmpc REFERENCE")
    return doc[start:].strip() if start >= 0 else ""


def parse_push(spec: str):
    # deferred for start-up: lbmsk.control.plant 260 ms
    from lbmsk.control.plant import Push

    parts = [p.strip() for p in spec.split(",")]
    if len(parts) != 6:
        raise ArgumentError("--push", f"'{spec}': expected BODY,FX,FY,FZ,T0,T1")
    try:
        fx, fy, fz, t0, t1 = (float(v) for v in parts[1:])
    except ValueError:
        raise ArgumentError("--push", f"'{spec}': FX,FY,FZ,T0,T1 must be numbers") from None
    try:
        return Push(parts[0], (fx, fy, fz), t0, t1)
    except ArgumentError as exc:
        raise ArgumentError("--push", str(exc).removeprefix("push: ")) from None


def parse_noise(spec: str | None) -> tuple[float, float]:
    if spec is None:
        return (0.0, 0.0)
    parts = [p.strip() for p in spec.split(",")]
    try:
        values = [float(p) for p in parts]
    except ValueError:
        raise ArgumentError("--noise", f"'{spec}': expected SD or SD,SDV in degrees and deg/s") from None
    if len(values) not in (1, 2) or any(not (math.isfinite(v) and v >= 0.0) for v in values):
        raise ArgumentError("--noise", f"'{spec}': expected one or two numbers >= 0")
    sd, sdv = values[0], values[1] if len(values) == 2 else 10.0 * values[0]
    # deferred for start-up: lbmsk.control.nmpc 0 ms (run() loaded it already)
    from lbmsk.control.nmpc import MAX_NOISE_SD

    limits = [math.degrees(limit) for limit in MAX_NOISE_SD]
    if sd > limits[0] or sdv > limits[1]:
        raise ArgumentError("--noise", f"'{spec}': at most {limits[0]:g} deg on the angles and {limits[1]:g} deg/s on the "
                            f"velocities (got {sd:g} and {sdv:g}): beyond that it is not sensor noise")
    return (math.radians(sd), math.radians(sdv))


def _coordinates(spec: str) -> list[str]:
    # deferred for start-up: lbmsk.model.coordinates 16 ms
    from lbmsk.model.coordinates import JOINT_NAMES

    names = [c.strip() for c in spec.split(",") if c.strip()]
    unknown = [c for c in names if c not in JOINT_NAMES]
    if unknown or not names:
        raise ArgumentError("--coordinates", f"unknown joint coordinate(s) {', '.join(unknown) or '(none given)'} "
                            f"(joint coordinates: {', '.join(JOINT_NAMES)})")
    return list(dict.fromkeys(names))


def run(args: argparse.Namespace) -> int:
    import numpy as np

    # deferred for start-up: lbmsk.control.nmpc 299 ms, lbmsk.control.weights 146 ms, lbmsk.io.motion 134 ms
    # deferred for start-up: lbmsk.model.multibody 281 ms, lbmsk.outputs.nmpc 193 ms
    from lbmsk.control.nmpc import MAX_NODES, MAX_PLANT_STRENGTH, NMPCProblem, Reference, solve_nmpc
    from lbmsk.control.weights import weights_from_toml
    from lbmsk.io.motion import read_reference_motion
    from lbmsk.model.multibody import build_model
    from lbmsk.outputs.nmpc import OUTPUT_NAMES, write_nmpc

    for name in ("horizon", "period"):
        value = getattr(args, name)
        if not (math.isfinite(value) and value > 0.0):
            raise ArgumentError(f"--{name}", f"must be a positive number of seconds, got {value:g}")
    if args.horizon < args.period:
        raise ArgumentError("--horizon", f"{args.horizon:g} s is shorter than the control period --period {args.period:g} s")
    nodes = args.nodes if args.nodes is not None else max(1, int(round(args.horizon / args.period)))
    if not 1 <= nodes <= MAX_NODES:
        raise ArgumentError("--nodes" if args.nodes is not None else "--horizon/--period",
                            f"must give from 1 to {MAX_NODES} intervals over the horizon, got {nodes}")
    if args.seed < 0:
        raise ArgumentError("--seed", f"must be >= 0, got {args.seed}")
    if args.duration is not None and not (math.isfinite(args.duration) and args.duration > 0.0):
        raise ArgumentError("--duration", f"must be a positive number of seconds, got {args.duration:g}")
    if args.max_iter < 1:
        raise ArgumentError("--max-iter", f"must be >= 1, got {args.max_iter}")
    if not (math.isfinite(args.plant_strength) and 0.0 < args.plant_strength <= MAX_PLANT_STRENGTH):
        raise ArgumentError("--plant-strength", f"must be > 0 and at most {MAX_PLANT_STRENGTH:g}, got {args.plant_strength:g}")
    coordinates = _coordinates(args.coordinates)
    push = parse_push(args.push) if args.push else None
    noise = parse_noise(args.noise)
    check_output_folder(args.output)
    check_outputs(directory_outputs(args.output, OUTPUT_NAMES),
                  [("reference", args.reference), *subject_inputs(args), ("weights", args.weights), ("mtg-params", args.mtg_params)])
    weights = weights_from_toml(args.weights) if args.weights is not None else None
    subject = subject_from_args(args)
    model = build_model(subject)
    params = mtg_parameters_from_args(args, subject)
    if push is not None and push.body not in model.body_joint:
        raise ArgumentError("--push", f"unknown body '{push.body}' (bodies: {', '.join(model.body_joint)})")
    motion = read_reference_motion(args.reference, model, coordinates, args.units)
    reference = Reference(motion.time, motion.q)
    problem = NMPCProblem(model, params, reference, horizon=args.horizon, period=args.period, nodes=nodes,
                          coordinates=coordinates, duration=args.duration, weights=weights,
                          plant_strength=args.plant_strength, push=push, noise_sd=noise, seed=args.seed,
                          max_iter=args.max_iter, compile=args.compile,
                          on_failure="raise" if args.on_failure == "stop" else "continue")
    try:
        problem.check()
    except ArgumentError as exc:  # the library's argument, as the option that gave it
        if exc.argument != "push":
            raise
        raise ArgumentError("--push", str(exc).removeprefix("push: ")) from None
    result = solve_nmpc(problem, progress=progress_printer("nmpc", "steps"))
    inputs = {"reference": str(args.reference), "plant_strength": args.plant_strength, "push": args.push,
              "noise_deg": args.noise, "seed": args.seed, "max_iter": args.max_iter, "weights": str(args.weights) if args.weights else None,
              "activation_time_constants": activation_time_constants_note(args, params)}
    write_nmpc(result, args.output, {"reference": args.reference.name,
                                     "activation_time_constants": inputs["activation_time_constants"]}, inputs)
    rms = ", ".join(f"{c} {v:.3g}" for c, v in result.rms_error_deg().items())
    rtf = result.real_time_factor()
    print(f"wrote {len(OUTPUT_NAMES)} files to {args.output}: {result.u.shape[0]} steps of {args.period:g} s, "
          f"RMS error (deg) {rms}; solve {1e3 * float(np.median(result.solve_s)):.3g} ms median, "
          f"real-time factor {rtf['median']:.3g} median, {rtf['worst']:.3g} worst; {result.failures} failed steps")
    return EXIT_OK
