"""lbmsk.control.node_nlp: the per-node exact derivatives equal CasADi's own derivatives of the
same NLP (computed on the whole MX graph, the independent route), on a toy problem and on
lbmsk track's transcription."""

from __future__ import annotations

import numpy as np
import pytest

cs = pytest.importorskip("casadi")

from lbmsk.control.node_nlp import node_nlp  # noqa: E402
from lbmsk.errors import ArgumentError  # noqa: E402


def _reference_derivatives(nlp, x, lam_f, lam_g):
    """CasADi's Jacobian of g and Hessian of lam_f f + lam_g' g over the whole NLP (dense)."""
    X, f, g = nlp["x"], nlp["f"], nlp["g"]
    lf, lg = cs.MX.sym("lf"), cs.MX.sym("lg", g.numel())
    jac = cs.Function("j", [X], [cs.jacobian(g, X)])
    hess = cs.Function("h", [X, lf, lg], [cs.hessian(lf * f + cs.dot(lg, g), X)[0]])
    return np.asarray(cs.densify(jac(x))), np.asarray(cs.densify(hess(x, lam_f, lam_g)))


def _compare(problem, x, lam_f, lam_g):
    J_ref, H_ref = _reference_derivatives(problem.nlp, x, lam_f, lam_g)
    g, J = problem.options["jac_g"](x, np.zeros(0))
    H = np.asarray(cs.densify(problem.options["hess_lag"](x, np.zeros(0), lam_f, lam_g)))
    g_ref = np.asarray(cs.Function("g", [problem.nlp["x"]], [problem.nlp["g"]])(x)).ravel()
    np.testing.assert_allclose(np.asarray(g).ravel(), g_ref, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(np.asarray(cs.densify(J)), J_ref, rtol=1e-10, atol=1e-10)
    # hess_lag is the upper triangle (IPOPT's convention)
    np.testing.assert_allclose(H, np.triu(H_ref), rtol=1e-10, atol=1e-10)
    assert np.abs(np.tril(H_ref, -1)).max() > 0  # the lower triangle exists: the triangle test can fail


def _toy(n: int = 5, **options):
    z, p = cs.SX.sym("z", 3), cs.SX.sym("p", 2)
    cost = cs.Function("L", [z, p], [(z[0] - p[0]) ** 2 + cs.sin(z[1]) * z[2] + p[1] * z[2] ** 4])
    path = cs.Function("C", [z, p], [cs.vertcat(cs.exp(z[0] * z[1]) - p[1], z[2] ** 3 * z[0] + cs.cos(z[1]))])
    rng = np.random.default_rng(3)
    data = rng.normal(size=(2, n))

    def linear(Z):
        return cs.vec(Z[0, 1:] - Z[0, :-1] - 0.1 * (Z[1, 1:] + Z[1, :-1]))

    return node_nlp(cost, path, data, rng.uniform(0.5, 1.5, n), linear, **options), rng


def test_toy_problem_derivatives_equal_casadis_whole_graph_derivatives():
    problem, rng = _toy()
    n_g = problem.n_path * 5 + problem.n_linear
    for _ in range(3):
        _compare(problem, rng.normal(size=15) * 0.5, float(rng.uniform(0.5, 2.0)), rng.normal(size=n_g))


def test_toy_problem_solves_like_casadis_default_derivatives():
    problem, rng = _toy()
    opts = {"print_time": False, "ipopt": {"print_level": 0, "sb": "yes", "tol": 1e-10}}
    bounds = {"x0": np.full(15, 0.3), "lbg": np.concatenate([np.full(10, -np.inf), np.zeros(4)]),
              "ubg": np.concatenate([np.full(10, 2.0), np.zeros(4)]), "lbx": -2.0, "ubx": 2.0}
    ours = cs.nlpsol("ours", "ipopt", problem.nlp, {**opts, **problem.options})(**bounds)
    default = cs.nlpsol("default", "ipopt", problem.nlp, opts)(**bounds)
    np.testing.assert_allclose(np.asarray(ours["x"]), np.asarray(default["x"]), atol=1e-7)


def test_track_transcription_derivatives_equal_casadis(tmp_path):
    """The real transcription of lbmsk track (RNEA, Eq. 12, Eq. 9's rates) at 3 nodes."""
    from lbmsk.control import track as tr
    from lbmsk.control import transcription as T
    from lbmsk.model.motion import Motion
    from lbmsk.model.multibody import build_model
    from lbmsk.model.subject import Subject

    model = build_model(Subject(sex="male", age=30, height=1.8, mass=75))
    t = np.linspace(0.0, 0.2, 21)
    q = np.zeros((t.size, 20))
    q[:, 1] = 0.95
    q[:, 6] = 0.3 * np.sin(6 * t)
    q[:, 9] = -0.4 * t
    problem = tr.tracking_problem(model, Motion(t, q), None, nodes=3, lowpass=None, free_floating=True)
    nlp, lbx, ubx, _, _, x_guess = tr._nlp(problem)
    rng = np.random.default_rng(5)
    x0 = np.clip(x_guess + 0.01 * rng.normal(size=lbx.size), lbx, ubx)
    lam_g = rng.normal(size=nlp.n_path * 4 + nlp.n_linear)
    _compare(nlp, x0, 0.7, lam_g)
    assert nlp.n_path == 20 + 2 * T.N_MTG  # dynamics, then Eq. 9's two rate rows per MTG


def test_bad_arguments_name_the_argument():
    z, p = cs.SX.sym("z", 2), cs.SX.sym("p", 1)
    cost = cs.Function("L", [z, p], [cs.sumsqr(z)])
    path = cs.Function("C", [z, p], [z[0] * z[1]])
    with pytest.raises(ArgumentError, match="node_data"):
        node_nlp(cost, path, np.zeros((2, 4)), np.ones(4), lambda Z: Z[0, 1:] - Z[0, :-1])
    with pytest.raises(ArgumentError, match="cost_weights"):
        node_nlp(cost, path, np.zeros((1, 4)), np.ones(3), lambda Z: Z[0, 1:] - Z[0, :-1])


def test_compiled_derivatives_equal_the_virtual_machines_and_are_cached(tmp_path):
    from lbmsk.codegen.export import find_compiler
    from lbmsk.errors import InputError

    try:
        find_compiler()
    except InputError as exc:
        pytest.skip(f"no C compiler: {exc}")
    reference, rng = _toy()
    compiled, _ = _toy(compile=True, cache_dir=tmp_path)
    libraries = sorted(tmp_path.glob("*.so"))
    assert [lib.name.split("_")[1] for lib in libraries] == ["node", "node"] and len(libraries) == 2
    x, lam_g = rng.normal(size=15), rng.normal(size=14)
    for key, args in (("jac_g", (x, np.zeros(0))), ("hess_lag", (x, np.zeros(0), 0.8, lam_g))):
        ours, theirs = compiled.options[key](*args), reference.options[key](*args)
        ours, theirs = (list(v) if isinstance(v, (tuple, list)) else [v] for v in (ours, theirs))
        for a, b in zip(ours, theirs):
            np.testing.assert_allclose(np.asarray(cs.densify(a)), np.asarray(cs.densify(b)), rtol=1e-13, atol=1e-13)
    stamps = [lib.stat().st_mtime_ns for lib in libraries]
    _toy(compile=True, cache_dir=tmp_path)
    assert [lib.stat().st_mtime_ns for lib in sorted(tmp_path.glob("*.so"))] == stamps  # reused, not rebuilt
