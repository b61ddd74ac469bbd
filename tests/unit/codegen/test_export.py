"""lbmsk.codegen.export and ``lbmsk export-equations``: serialised functions, generated C code that
compiles with the system compiler and, called through ctypes, returns the same values; the header
names every input and output; bad input writes nothing."""

from __future__ import annotations

import hashlib
import json
import subprocess
import sys

import numpy as np
import pinocchio as pin
import pytest

cs = pytest.importorskip("casadi")

import _paper_reference as paper

from lbmsk.cli.main import main
from lbmsk.codegen.export import (
    C_BASENAME,
    LIBRARY_NAME,
    CompiledEquations,
    compile_shared_library,
    export_equations,
    find_compiler,
    load_functions,
)
from lbmsk.codegen.symbolic import FUNCTION_SPECS, symbolic_model
from lbmsk.errors import LbmskError
from lbmsk.io.output_paths import OUTPUTS_RECORD
from lbmsk.model.multibody import build_model
from lbmsk.muscle.parameters import mtg_parameters
from lbmsk.muscle.torques import joint_torque

SUBJECT_FLAGS = ["--sex", "female", "--age", "30", "--height", "1.68", "--mass", "62"]
# The paper's Eq. 12 for the exported model's subject (the male fixture: 25 y, 1.80 m, 80 kg,
# right-dominant), written out from the tables in tests/_paper_reference.py: nothing from lbmsk.
PAPER_SUBJECT = paper.SubjectReference(True, 25, 1.80, 80.0, "right")


def _paper_states(seed: int, n: int = 8):
    """n states (theta, omega, a+, a-), each (14,), spread over and past Table 4's ranges (both signs of
    omega up to past omega_max) with random activations."""
    rng = np.random.default_rng(seed)
    lo = np.array([paper.theta_limits(paper.DOFS[j % 7], True)[0] for j in range(14)])
    hi = np.array([paper.theta_limits(paper.DOFS[j % 7], True)[1] for j in range(14)])
    wmax = np.array([paper.omega_max(paper.DOFS[j % 7], "+") for j in range(14)])
    for _ in range(n):
        theta = lo - 0.1 * (hi - lo) + 1.2 * (hi - lo) * rng.random(14)
        yield theta, rng.uniform(-1.2, 1.2, 14) * wmax, rng.random(14), rng.random(14)
CASADI_FILES = [f"{spec.name}.casadi" for spec in FUNCTION_SPECS]


def _compiler_or_skip():
    try:
        return find_compiler()
    except LbmskError as exc:
        pytest.skip(str(exc))


@pytest.fixture(scope="module")
def exported(tmp_path_factory, male):
    _compiler_or_skip()
    model = build_model(male)
    sym = symbolic_model(model)
    directory = tmp_path_factory.mktemp("export") / "equations"
    result = export_equations(sym, directory, compile=True)
    return model, sym, result


def test_export_writes_every_file_with_a_manifest(exported):
    _, sym, result = exported
    names = sorted(p.name for p in result.directory.iterdir())
    # and the record of what lbmsk wrote (C code and .casadi files carry no provenance of their own)
    assert names == sorted(CASADI_FILES + [f"{C_BASENAME}.c", f"{C_BASENAME}.h", f"{C_BASENAME}.json", LIBRARY_NAME, OUTPUTS_RECORD])
    assert [p.name for p in result.files][-1] == f"{C_BASENAME}.json"
    manifest = json.loads((result.directory / f"{C_BASENAME}.json").read_text())
    assert [f["name"] for f in manifest["functions"]] == [f.name() for f in sym.functions]
    assert manifest["functions"][1]["inputs"][1] == {"name": "qd", "shape": [20, 1], "unit": "m/s (pelvis_t*), rad/s",
                                                    "description": "generalized velocities"}
    assert manifest["coordinates"][9]["name"] == "knee_angle_r"
    assert manifest["subject"]["sex"] == "male" and "nonLinearEffects" in manifest["sign_convention"]
    for name, digest in manifest["files"].items():
        assert hashlib.sha256((result.directory / name).read_bytes()).hexdigest() == digest
    assert not list(result.directory.parent.glob(".*.tmp"))


def test_header_names_inputs_and_outputs(exported):
    _, sym, result = exported
    header = (result.directory / f"{C_BASENAME}.h").read_text()
    for function in sym.functions:
        assert f"int {function.name()}(const casadi_real** arg" in header
        for i, name in enumerate(function.name_in()):
            assert f"#define {function.name().upper()}_IN_{name.upper()} {i}" in header
        for i, name in enumerate(function.name_out()):
            assert f"#define {function.name().upper()}_OUT_{name.upper()} {i}" in header
    assert "lbmsk_mtg_torque(theta, omega, a_pos, a_neg) -> tau" in header
    assert "F = -(C(q, qd) qd + g(q))" in header and '"ankle_adduction_l"' in header


def test_serialised_functions_load_and_agree(exported):
    _, sym, result = exported
    loaded = load_functions(result.directory)
    rng = np.random.default_rng(31)
    q, v, a = rng.uniform(-1, 1, 20), rng.uniform(-3, 3, 20), rng.uniform(-9, 9, 20)
    np.testing.assert_array_equal(loaded["lbmsk_mass_matrix"](q).full(), sym.mass_matrix(q).full())
    np.testing.assert_array_equal(loaded["lbmsk_bias_force"](q, v).full(), sym.bias_force(q, v).full())
    np.testing.assert_array_equal(loaded["lbmsk_inverse_dynamics"](q, v, a).full(), sym.inverse_dynamics(q, v, a).full())
    th, om, ap, an = q[6:], v[6:], rng.random(14), rng.random(14)
    np.testing.assert_array_equal(loaded["lbmsk_mtg_torque"](th, om, ap, an).full(), sym.mtg_torque(th, om, ap, an).full())
    # the loaded function is the paper's Eq. 12 (not only the same as the in-memory one)
    for th, om, ap, an in _paper_states(33):
        np.testing.assert_allclose(loaded["lbmsk_mtg_torque"](th, om, ap, an).full().ravel(),
                                   PAPER_SUBJECT.joint_torque(ap, an, th, om), rtol=1e-10, atol=1e-9)


def test_compiled_c_code_returns_the_same_values(exported):
    model, sym, result = exported
    eq = CompiledEquations(result.library)
    params = mtg_parameters(model.subject)
    rng = np.random.default_rng(32)
    pm, pd = model.pin_model, model.pin_data
    worst = 0.0
    for _ in range(200):
        q = np.concatenate([rng.uniform(-1, 1, 3), rng.uniform(-np.pi, np.pi, 17)])
        v, a = rng.uniform(-5, 5, 20), rng.uniform(-30, 30, 20)
        M = eq.mass_matrix(q)
        assert M.shape == (20, 20)
        np.testing.assert_allclose(M, sym.mass_matrix(q).full(), rtol=1e-13, atol=1e-13)
        np.testing.assert_allclose(eq.bias_force(q, v), sym.bias_force(q, v).full().ravel(), rtol=1e-13, atol=1e-11)
        np.testing.assert_allclose(eq.inverse_dynamics(q, v, a), pin.rnea(pm, pd, q, v, a), rtol=1e-10, atol=1e-9)
        worst = max(worst, np.abs(M - model.mass_matrix(q)).max(), np.abs(eq.bias_force(q, v) + pin.nonLinearEffects(pm, pd, q, v)).max())
        th, om, ap, an = q[6:] / 3, v[6:] * 2, rng.random(14), rng.random(14)
        np.testing.assert_allclose(eq.mtg_torque(th, om, ap, an), joint_torque(params, ap, an, th, om), rtol=1e-12, atol=1e-10)
    assert worst <= 1e-9
    # the compiled C function is the paper's Eq. 12 (tests/_paper_reference.py), not only lbmsk's
    for th, om, ap, an in _paper_states(34):
        np.testing.assert_allclose(eq.mtg_torque(th, om, ap, an), PAPER_SUBJECT.joint_torque(ap, an, th, om),
                                   rtol=1e-10, atol=1e-9)
    with pytest.raises(ValueError, match="20 entries"):
        eq.mass_matrix(np.zeros(3))


def test_header_compiles_into_a_c_program(exported, tmp_path):
    """A C program that includes the header and links the library gets M(q) and F(q, qd)."""
    model, _, result = exported
    compiler = find_compiler()
    source = tmp_path / "probe.c"
    source.write_text(f"""
#include <stdio.h>
#include "{C_BASENAME}.h"
int main(void) {{
    casadi_real q[LBMSK_NQ], qd[LBMSK_NQ], M[LBMSK_NQ * LBMSK_NQ], F[LBMSK_NQ];
    casadi_real w[lbmsk_mass_matrix_SZ_W > lbmsk_bias_force_SZ_W ? lbmsk_mass_matrix_SZ_W : lbmsk_bias_force_SZ_W];
    casadi_int iw[1];
    const casadi_real *arg[3]; casadi_real *res[1]; int i;
    for (i = 0; i < LBMSK_NQ; ++i) {{ q[i] = 0.05 * i - 0.4; qd[i] = 0.1 * i; }}
    arg[LBMSK_MASS_MATRIX_IN_Q] = q; res[LBMSK_MASS_MATRIX_OUT_M] = M;
    if (lbmsk_mass_matrix(arg, res, iw, w, 0)) return 1;
    arg[LBMSK_BIAS_FORCE_IN_Q] = q; arg[LBMSK_BIAS_FORCE_IN_QD] = qd; res[LBMSK_BIAS_FORCE_OUT_F] = F;
    if (lbmsk_bias_force(arg, res, iw, w, 0)) return 1;
    printf("%s %.17g %.17g %.17g\\n", LBMSK_COORDINATE_NAMES[9], M[9 * LBMSK_NQ + 9], M[6 * LBMSK_NQ + 9], F[9]);
    return 0;
}}
""")
    exe = tmp_path / "probe"
    subprocess.run([*compiler, "-std=c99", "-Wall", "-Werror", "-I", str(result.directory), str(source), "-o", str(exe),
                    "-L", str(result.directory), "-llbmsk_equations", f"-Wl,-rpath,{result.directory}", "-lm"], check=True)
    name, m99, m69, f9 = subprocess.run([str(exe)], capture_output=True, text=True, check=True).stdout.split()
    q = 0.05 * np.arange(20) - 0.4
    M = model.mass_matrix(q)
    F = -pin.nonLinearEffects(model.pin_model, model.pin_data, q, 0.1 * np.arange(20))
    assert name == "knee_angle_r"
    np.testing.assert_allclose([float(m99), float(m69), float(f9)], [M[9, 9], M[6, 9], F[9]], rtol=1e-12)


def test_compile_errors_are_one_line(tmp_path):
    _compiler_or_skip()
    bad = tmp_path / "bad.c"
    bad.write_text("int f(void) { return }\n")
    with pytest.raises(LbmskError, match="failed to compile bad.c") as info:
        compile_shared_library([bad], tmp_path / "libbad.so")
    assert "\n" not in str(info.value)
    assert not (tmp_path / "libbad.so").exists()
    with pytest.raises(LbmskError, match="no C compiler found"):
        find_compiler("/nonexistent/cc")


# -- the command ---------------------------------------------------------------------------------


def test_cli_export_equations(tmp_path, capsys):
    out = tmp_path / "eq"
    assert main(["export-equations", *SUBJECT_FLAGS, "-o", str(out)]) == 0
    assert "wrote 7 files" in capsys.readouterr().out
    assert sorted(p.name for p in out.iterdir()) == sorted(CASADI_FILES + [f"{C_BASENAME}.c", f"{C_BASENAME}.h", f"{C_BASENAME}.json", OUTPUTS_RECORD])
    manifest = json.loads((out / f"{C_BASENAME}.json").read_text())
    assert manifest["subject"]["height"] == 1.68
    f = cs.Function.load(str(out / "lbmsk_bias_force.casadi"))
    assert f.name_in() == ["q", "qd"]
    out2 = tmp_path / "eq2"
    assert main(["export-equations", *SUBJECT_FLAGS, "--no-c", "-o", str(out2)]) == 0
    assert sorted(p.name for p in out2.iterdir()) == sorted(CASADI_FILES + [f"{C_BASENAME}.json", OUTPUTS_RECORD])


def test_cli_mtg_overrides_reach_the_export(tmp_path):
    overrides = tmp_path / "mtg.toml"
    overrides.write_text('[mtg]\ndamping = 0.5\n')
    out = tmp_path / "eq"
    assert main(["export-equations", *SUBJECT_FLAGS, "--mtg-params", str(overrides), "--no-c", "-o", str(out)]) == 0
    f = cs.Function.load(str(out / "lbmsk_mtg_torque.casadi"))
    zero = np.zeros(14)
    np.testing.assert_allclose(f(zero, np.ones(14), zero, zero).full().ravel()
                               - f(zero, zero, zero, zero).full().ravel(), -0.5 * np.ones(14), rtol=1e-12)


def _assert_bad_input(argv, capsys, match):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith("lbmsk: error: ") and err.count("\n") == 1 and match in err, err


def test_cli_bad_input_writes_nothing(tmp_path, capsys, monkeypatch):
    target = tmp_path / "a_file"
    target.write_text("x")
    _assert_bad_input(["export-equations", *SUBJECT_FLAGS, "-o", str(target)], capsys, "not a folder")
    out = tmp_path / "eq"
    _assert_bad_input(["export-equations", "--sex", "male", "--age", "10", "--height", "1.8", "--mass", "80", "-o", str(out)],
                      capsys, "age")
    _assert_bad_input(["export-equations", *SUBJECT_FLAGS, "--compile", "--cc", "/nonexistent/cc", "-o", str(out)],
                      capsys, "no C compiler")
    _assert_bad_input(["export-equations", *SUBJECT_FLAGS, "--mtg-params", str(tmp_path / "none.toml"), "-o", str(out)],
                      capsys, "none.toml")
    monkeypatch.setitem(sys.modules, "casadi", None)
    _assert_bad_input(["export-equations", *SUBJECT_FLAGS, "-o", str(out)], capsys, "install lbmsk[symbolic]")
    assert not out.exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a_file"]
