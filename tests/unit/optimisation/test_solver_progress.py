"""Progress of long solves (issue 27): IPOPT's iterations through its intermediate callback
(objective and constraint violation of the iterate), the dynamic solver's interior-point
iterations (objective and KKT error), on stderr only when it is a terminal (or forced); and
--compile's messages say truthfully whether the C was compiled or loaded from the cache."""

from __future__ import annotations

import io
import sys

import numpy as np
import pytest
from conftest import REPO

from lbmsk.optimisation.solver_progress import IterationProgress, active, ipopt_iteration_callback, reporting

EXAMPLES = REPO / "data" / "examples"


class _Terminal(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_off_unless_a_terminal_or_forced():
    assert not IterationProgress(io.StringIO()).enabled
    assert IterationProgress(_Terminal()).enabled and IterationProgress(io.StringIO(), enabled=True).enabled
    with reporting(IterationProgress(io.StringIO())):
        assert active() is None  # a pipe or a log: the solvers report nothing
    assert active() is None


def test_ipopt_callback_reports_each_iterations_objective_and_violation():
    cs = pytest.importorskip("casadi")
    x = cs.SX.sym("x", 2)
    # min (x0 - 1)^2 + (x1 - 2)^2 subject to x0 + x1 = 1 (closed form: x = (0, 1), f = 2) and x0 >= -5
    nlp = {"x": x, "f": (x[0] - 1) ** 2 + (x[1] - 2) ** 2, "g": cs.vertcat(x[0] + x[1], x[0])}
    lbg, ubg = np.array([1.0, -5.0]), np.array([1.0, np.inf])
    stream = io.StringIO()
    progress = IterationProgress(stream, enabled=True)
    callback = ipopt_iteration_callback(progress, 2, 2, 0, lbg, ubg, "toy")
    solver = cs.nlpsol("toy", "ipopt", nlp, {"print_time": False, "iteration_callback": callback,
                                            "ipopt": {"print_level": 0, "sb": "yes"}})
    solution = solver(x0=[3.0, 3.0], lbg=lbg, ubg=ubg)
    progress.close()
    iterations = int(solver.stats()["iter_count"])
    assert progress.updates == iterations + 1  # IPOPT's iteration 0 (the start) and each iteration
    last_iteration, objective, violation = progress.last
    assert last_iteration == iterations and objective == pytest.approx(float(solution["f"]), rel=1e-12)
    assert objective == pytest.approx(2.0, rel=1e-7) and violation < 1e-8
    assert "lbmsk: toy" in stream.getvalue() and "constraint violation" in stream.getvalue()


def test_the_start_is_reported_with_its_violation():
    cs = pytest.importorskip("casadi")
    x = cs.SX.sym("x")
    progress = IterationProgress(io.StringIO(), enabled=True)
    seen = []
    update = progress.update
    progress.update = lambda *args, **kw: (seen.append(args), update(*args, **kw))  # type: ignore[method-assign]
    callback = ipopt_iteration_callback(progress, 1, 1, 0, [2.0], [2.0], "start")
    solver = cs.nlpsol("s", "ipopt", {"x": x, "f": x ** 2, "g": x}, {"print_time": False, "iteration_callback": callback,
                                                                    "ipopt": {"print_level": 0, "sb": "yes"}})
    solver(x0=5.0, lbg=2.0, ubg=2.0)
    assert seen[0][0] == 0 and seen[0][2] == pytest.approx(3.0)  # g(x0) = 5 is 3 above its bound 2


@pytest.fixture(scope="module")
def squat_torques():
    import warnings

    from lbmsk.dynamics.inverse import inverse_dynamics
    from lbmsk.io.external_loads import read_external_loads
    from lbmsk.io.motion import read_motion
    from lbmsk.model.multibody import build_model
    from lbmsk.model.subject import Subject
    from lbmsk.muscle.parameters import mtg_parameters

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        model = build_model(Subject.from_toml(EXAMPLES / "subject.toml"))
        ident = inverse_dynamics(model, read_motion(EXAMPLES / "squat.mot", model),
                                 read_external_loads(EXAMPLES / "squat_loads.xml"), time_range=(0.5, 0.7))
    return mtg_parameters(model.subject), ident


@pytest.mark.parametrize("method, label, measure", [("ipm", "so dynamic, interior point, 14 DoFs", "KKT error"),
                                                    ("ipopt", "so dynamic, IPOPT, DoF 14 of 14", "constraint violation")])
def test_dynamic_so_reports_its_iterations(squat_torques, method, label, measure):
    if method == "ipopt":
        pytest.importorskip("casadi")
    from lbmsk.optimisation.static import static_optimization

    params, ident = squat_torques
    stream = io.StringIO()
    progress = IterationProgress(stream, enabled=True)
    with reporting(progress):
        result = static_optimization(params, ident.time, ident.q, ident.qd, ident.generalized_forces, solver="dynamic",
                                     method=method)
    text = stream.getvalue()
    assert f"lbmsk: {label}" in text and measure in text
    iterations = result.solution.settings["iterations"]
    if method == "ipm":
        assert progress.updates == max(iterations) + 1  # one report per iteration of the slowest DoF, and its last
    else:
        assert progress.updates == sum(iterations) + len(iterations)
    quiet = static_optimization(params, ident.time, ident.q, ident.qd, ident.generalized_forces, solver="dynamic", method=method)
    np.testing.assert_array_equal(quiet.activations, result.activations)  # reporting changes nothing


def test_so_cli_progress_only_on_a_terminal_stdout_untouched(tmp_path, capsys, monkeypatch):
    from lbmsk.cli.main import main

    argv = ["so", str(EXAMPLES / "squat.mot"), "--loads", str(EXAMPLES / "squat_loads.xml"), "--subject",
            str(EXAMPLES / "subject.toml"), "--solver", "dynamic", "--time-range", "0.5", "0.7"]
    assert main([*argv, "-o", str(tmp_path / "a")]) == 0
    captured = capsys.readouterr()
    assert "lbmsk: so dynamic" not in captured.err  # stderr is not a terminal here
    terminal = _Terminal()
    monkeypatch.setattr(sys, "stderr", terminal)
    assert main([*argv, "-o", str(tmp_path / "b")]) == 0
    out = capsys.readouterr().out
    assert "lbmsk: so dynamic, interior point" in terminal.getvalue() and "objective" in terminal.getvalue()
    assert out.startswith("wrote ") and "objective" not in out and "\r" not in out


def test_compile_says_compiled_then_loaded_from_the_cache(tmp_path):
    cs = pytest.importorskip("casadi")
    from lbmsk.codegen.export import find_compiler
    from lbmsk.control.node_nlp import node_nlp
    from lbmsk.errors import InputError

    try:
        find_compiler()
    except InputError as exc:
        pytest.skip(f"no C compiler: {exc}")
    z, p = cs.SX.sym("z", 2), cs.SX.sym("p", 1)
    cost = cs.Function("L", [z, p], [(z[0] - p[0]) ** 2 + z[1] ** 4])
    path = cs.Function("C", [z, p], [cs.vertcat(z[0] * z[1] - p[0])])

    def build():
        messages: list[str] = []
        node_nlp(cost, path, np.ones((1, 4)), np.ones(4), lambda Z: cs.vec(Z[0, 1:] - Z[0, :-1]), compile=True,
                 cache_dir=tmp_path, progress=messages.append)
        return messages

    first = build()
    assert sum(m.startswith("compiling ") for m in first) == 2 and first[-1].startswith("compiled the per-node derivatives")
    second = build()
    assert second == [f"per-node derivatives loaded from the cache ({tmp_path}): no compiling"]
    (tmp_path / sorted(p.name for p in tmp_path.glob("*.so"))[0]).unlink()  # one library gone: compiled again, said so
    third = build()
    assert sum(m.startswith("compiling ") for m in third) == 1 and "1 of 2" in third[-1]
