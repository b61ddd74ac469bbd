"""Export the symbolic equations: serialised CasADi functions, generated C code, a header naming
every input and output, a JSON manifest, and (optionally) a shared library built with the system
C compiler. :class:`CompiledEquations` calls such a library through ctypes.

Files written by :func:`export_equations` into the output folder::

    lbmsk_mass_matrix.casadi        CasADi Function.save of each function of lbmsk.codegen.symbolic
    lbmsk_bias_force.casadi         (load with casadi.Function.load(path))
    lbmsk_inverse_dynamics.casadi
    lbmsk_mtg_torque.casadi
    lbmsk_equations.c               CasADi code generation of the four functions (C89, libm only)
    lbmsk_equations.h               their declarations, sizes, input/output indices, names and units
    lbmsk_equations.json            the same description, machine-readable, with the subject
    liblbmsk_equations.so           only with compile=True (cc -O2 -shared -fPIC)

Each C function has CasADi's calling convention,
``int NAME(const double** arg, double** res, long long* iw, double* w, int mem)``: ``arg[i]`` points
to input i, ``res[i]`` to output i, every array dense and column-major (vectors plain, M symmetric),
``iw``/``w`` work arrays of ``NAME_SZ_IW``/``NAME_SZ_W`` entries; it returns 0 on success.
Everything is written atomically (temporary file, then rename); on any error nothing is written.
"""

from __future__ import annotations

import ctypes
import dataclasses
import hashlib
import json
import os
import shlex
import shutil
import subprocess
import tempfile
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from lbmsk._version import __version__
from lbmsk.codegen.symbolic import FUNCTION_SPECS, SPECS_BY_NAME, SymbolicModel, require_casadi, symbolic_model
from lbmsk.errors import InputError
from lbmsk.io.atomic import atomic_write_bytes, atomic_write_text, staged_outputs, staged_path
from lbmsk.io.output_paths import record_outputs
from lbmsk.model.coordinates import COORDINATES, JOINT_NAMES

C_BASENAME = "lbmsk_equations"
LIBRARY_NAME = f"lib{C_BASENAME}.so"
SIGN_CONVENTION = ("Eq. 10: M(q) qdd = F(q, qd) + Q with F = -(C(q, qd) qd + g(q)) = -pinocchio.nonLinearEffects(q, qd); "
                   "inverse_dynamics(q, qd, qdd) = M qdd - F = pinocchio.rnea(q, qd, qdd) = Q")


# --------------------------------------------------------------------------------------------
# Compiler
# --------------------------------------------------------------------------------------------


def find_compiler(compiler: str | None = None) -> list[str]:
    """The C compiler command: ``compiler`` if given, else $CC, else ``cc``, ``gcc`` or ``clang`` on
    PATH. Raises :class:`LbmskError` if none is found."""
    candidates = [compiler] if compiler else ([os.environ["CC"]] if os.environ.get("CC") else ["cc", "gcc", "clang"])
    for candidate in candidates:
        command = shlex.split(candidate)
        if command and shutil.which(command[0]):
            return command
    wanted = compiler or os.environ.get("CC") or "cc, gcc or clang"
    raise InputError(f"no C compiler found ({wanted} not on PATH): install one (e.g. apt-get install gcc) or pass --cc")


def compile_shared_library(sources: Sequence[str | os.PathLike[str]], output: str | os.PathLike[str], *,
                           compiler: str | None = None, flags: Sequence[str] = ("-O2",)) -> Path:
    """Compile C ``sources`` into the shared library ``output`` with the system compiler
    (``-shared -fPIC``, linked with libm). Raises :class:`LbmskError` with the compiler's first
    error line on failure. The library is written atomically."""
    command = find_compiler(compiler)
    output = Path(output)
    output.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix=".lbmsk-cc-", dir=output.parent) as tmp:
        target = Path(tmp) / output.name
        argv = [*command, "-shared", "-fPIC", *flags, *(str(s) for s in sources), "-o", str(target), "-lm"]
        try:
            done = subprocess.run(argv, capture_output=True, text=True, check=False)
        except OSError as exc:
            raise InputError(f"cannot run the C compiler {command[0]}: {exc.strerror or exc}") from None
        if done.returncode != 0:
            lines = [line for line in (done.stderr or done.stdout).splitlines() if line.strip()]
            first = next((line for line in lines if "error" in line), lines[0] if lines else f"exit code {done.returncode}")
            raise InputError(f"{command[0]} failed to compile {', '.join(Path(s).name for s in sources)}: {first.strip()}")
        os.replace(target, output)
    return output


def cache_dir(kind: str) -> Path:
    """Where compiled libraries of ``kind`` are kept: $LBMSK_CACHE_DIR, else $XDG_CACHE_HOME/lbmsk or
    ~/.cache/lbmsk, then ``kind``. Libraries are named by the hash of their code and flags, so a
    cached one is reused only for the same functions (same subject, same model)."""
    root = os.environ.get("LBMSK_CACHE_DIR") or os.path.join(os.environ.get("XDG_CACHE_HOME") or
                                                             os.path.join(Path.home(), ".cache"), "lbmsk")
    return Path(root) / kind


def cached_library(functions: Sequence[Any], stem: str, flags: Sequence[str], folder: str | os.PathLike[str],
                   on_compile: Callable[[Path], None] | None = None) -> Path:
    """Generate C for CasADi ``functions`` into one file and compile it into ``folder`` as
    ``<stem>_<hash of code and flags>.so``, or return that library if it is already there.
    ``on_compile(library)`` is called just before compiling (not when the library is cached)."""
    cs = require_casadi()
    with tempfile.TemporaryDirectory(prefix="lbmsk-cc-") as tmp:
        source = Path(tmp) / f"{stem}.c"
        generator = cs.CodeGenerator(source.name, {"with_header": False})
        for f in functions:
            generator.add(f)
        generator.generate(str(Path(tmp)) + os.sep)
        key = hashlib.sha256(source.read_bytes() + " ".join(flags).encode()).hexdigest()[:20]
        library = Path(folder) / f"{stem}_{key}.so"
        if not library.exists():
            if on_compile is not None:
                on_compile(library)
            compile_shared_library([source], library, flags=tuple(flags))
    return library


# --------------------------------------------------------------------------------------------
# Header and manifest
# --------------------------------------------------------------------------------------------


def _shape_text(rows: int, cols: int) -> str:
    return f"[{rows}]" if cols == 1 else f"[{rows}x{cols}]"


def _subject_text(subject: Any) -> str:
    return "(not recorded)" if subject is None else subject.describe()


def header_text(casadi_header: str, subject: Any = None) -> str:
    """The exported header: a description block naming every function's inputs and outputs (order,
    size, unit), size and index macros, the coordinate names, then CasADi's declarations."""
    lines = [
        f"/* {C_BASENAME}.h -- equations of motion of one subject-scaled lbmsk model (Nasr & McPhee, Eqs. 10-12).",
        f" * Generated by lbmsk {__version__} (`lbmsk export-equations`) with CasADi code generation.",
        f" * Subject: {_subject_text(subject)}",
        " *",
        " * Sign convention: M(q) qdd = F(q, qd) + Q  (Eq. 10), F = -(C(q, qd) qd + g(q)) = -pinocchio::nonLinearEffects;",
        " *   lbmsk_inverse_dynamics(q, qd, qdd) = M qdd - F = Q (= pinocchio::rnea). Gravity (0, -9.80665, 0) m/s^2, ISB axes.",
        " * Calling convention (CasADi): int NAME(const casadi_real** arg, casadi_real** res, casadi_int* iw, casadi_real* w, int mem);",
        " *   arg[i] -> input i, res[i] -> output i; dense, column-major; iw, w: NAME_SZ_IW, NAME_SZ_W entries; returns 0 on success.",
        " *",
        f" * Coordinates (q, qd, qdd, F, tau and the rows/columns of M, in this order; LBMSK_NQ = {len(COORDINATES)}):",
    ]
    for c in COORDINATES:
        lines.append(f" *   {c.index:2d} {c.name:<20s} [{c.unit}]")
    lines.append(f" * Joint coordinates (theta, omega, a_pos, a_neg and tau of lbmsk_mtg_torque; LBMSK_NJ = {len(JOINT_NAMES)}): q[6..19].")
    lines.append(" *")
    for spec in FUNCTION_SPECS:
        ins = ", ".join(i[0] for i in spec.inputs)
        outs = ", ".join(o[0] for o in spec.outputs)
        lines.append(f" * {spec.name}({ins}) -> {outs}: {spec.doc}")
        for k, (name, rows, cols, unit, text) in enumerate(spec.inputs):
            lines.append(f" *   in  {k} {name:<6s} {_shape_text(rows, cols):<8s} {unit}: {text}")
        for k, (name, rows, cols, unit, text) in enumerate(spec.outputs):
            lines.append(f" *   out {k} {name:<6s} {_shape_text(rows, cols):<8s} {unit}: {text}")
    lines.append(" */")
    lines += ["#ifndef LBMSK_EQUATIONS_H", "#define LBMSK_EQUATIONS_H", "",
              f"#define LBMSK_NQ {len(COORDINATES)}", f"#define LBMSK_NJ {len(JOINT_NAMES)}", ""]
    for spec in FUNCTION_SPECS:
        stem = spec.name.upper()
        for k, item in enumerate(spec.inputs):
            lines.append(f"#define {stem}_IN_{item[0].upper()} {k}")
        for k, item in enumerate(spec.outputs):
            lines.append(f"#define {stem}_OUT_{item[0].upper()} {k}")
    lines.append("")
    names = ", ".join(f'"{c.name}"' for c in COORDINATES)
    lines.append(f"static const char *const LBMSK_COORDINATE_NAMES[LBMSK_NQ] = {{{names}}};")
    lines.append("")
    body = casadi_header.strip("\n")
    return "\n".join(lines) + "\n" + body + "\n\n#endif /* LBMSK_EQUATIONS_H */\n"


def manifest(model: SymbolicModel, files: dict[str, bytes]) -> dict[str, Any]:
    """The JSON description of an export: functions, coordinates, conventions, subject, files."""
    cs = require_casadi()
    subject = getattr(model.params, "subject", None)
    return {
        "generator": f"lbmsk {__version__}",
        "casadi": cs.__version__,
        "subject": None if subject is None else subject.to_dict(),
        "sign_convention": SIGN_CONVENTION,
        "gravity_m_s2": [float(x) for x in model.skeleton.gravity],
        "coordinates": [{"index": c.index, "name": c.name, "unit": c.unit, "force_unit": c.generalized_force_unit} for c in COORDINATES],
        "joint_coordinates": list(JOINT_NAMES),
        "layout": "dense, column-major (CasADi), lbmsk coordinate order",
        "functions": [
            {"name": spec.name, "description": spec.doc, "file": f"{spec.name}.casadi",
             "inputs": [{"name": n, "shape": [r, c], "unit": u, "description": t} for n, r, c, u, t in spec.inputs],
             "outputs": [{"name": n, "shape": [r, c], "unit": u, "description": t} for n, r, c, u, t in spec.outputs]}
            for spec in FUNCTION_SPECS
        ],
        "files": {name: hashlib.sha256(data).hexdigest() for name, data in sorted(files.items())},
    }


# --------------------------------------------------------------------------------------------
# Export
# --------------------------------------------------------------------------------------------


@dataclasses.dataclass
class ExportResult:
    directory: Path
    files: list[Path]  # every file written, in writing order
    library: Path | None  # the shared library, when compiled


def _generate(model: SymbolicModel, tmp: Path) -> tuple[dict[str, bytes], str]:
    cs = require_casadi()
    files: dict[str, bytes] = {}
    for function in model.functions:
        path = tmp / f"{function.name()}.casadi"
        function.save(str(path))
        files[path.name] = path.read_bytes()
    generator = cs.CodeGenerator(f"{C_BASENAME}.c", {"with_header": True})
    for function in model.functions:
        generator.add(function)
    generator.generate(str(tmp) + os.sep)
    files[f"{C_BASENAME}.c"] = (tmp / f"{C_BASENAME}.c").read_bytes()
    return files, (tmp / f"{C_BASENAME}.h").read_text(encoding="utf-8")


def export_equations(source: Any, directory: str | os.PathLike[str], *, params: Any = None, c_code: bool = True,
                     compile: bool = False, compiler: str | None = None) -> ExportResult:
    """Write a subject's equations to ``directory`` (created if needed; files of the same names are
    replaced). ``source`` is a :class:`SymbolicModel`, or anything :func:`lbmsk.codegen.symbolic.symbolic_model`
    takes (with ``params``). ``c_code=False`` writes the serialised functions and the manifest only;
    ``compile=True`` also builds ``liblbmsk_equations.so`` with the system compiler."""
    require_casadi()
    directory = Path(directory)
    if directory.exists() and not directory.is_dir():
        raise InputError(f"{directory}: exists and is not a folder")
    if compile and not c_code:
        raise InputError("compiling needs the C code (c_code=True)")
    model = source if isinstance(source, SymbolicModel) else symbolic_model(source, params)
    subject = getattr(model.params, "subject", None)
    with tempfile.TemporaryDirectory(prefix="lbmsk-export-") as tmp_name:
        tmp = Path(tmp_name)
        files, casadi_header = _generate(model, tmp)
        if not c_code:
            del files[f"{C_BASENAME}.c"]
        else:
            files[f"{C_BASENAME}.h"] = header_text(casadi_header, subject).encode("utf-8")
        library_bytes = None
        if compile:  # before anything is written: a failed compile leaves no output
            library = compile_shared_library([tmp / f"{C_BASENAME}.c"], tmp / LIBRARY_NAME, compiler=compiler)
            library_bytes = library.read_bytes()
        description = manifest(model, files)
        if library_bytes is not None:
            description["library"] = LIBRARY_NAME
    written: list[Path] = []
    library_path = None
    with staged_outputs():  # every file (and the record) appears together, or none (a full disk, Ctrl-C)
        for name, data in files.items():
            path = directory / name
            atomic_write_bytes(path, data)
            written.append(path)
        if library_bytes is not None:
            library_path = directory / LIBRARY_NAME
            atomic_write_bytes(library_path, library_bytes)
            os.chmod(staged_path(library_path), 0o755)
            written.append(library_path)
        manifest_path = directory / f"{C_BASENAME}.json"
        atomic_write_text(manifest_path, json.dumps(description, indent=2) + "\n")
        written.append(manifest_path)
        record_outputs(written)  # C code and .casadi files carry no provenance of their own
    return ExportResult(directory, written, library_path)


def load_functions(directory: str | os.PathLike[str]) -> dict[str, Any]:
    """The exported CasADi functions of a folder, by name (``casadi.Function.load`` of each)."""
    cs = require_casadi()
    out = {}
    for spec in FUNCTION_SPECS:
        path = Path(directory) / f"{spec.name}.casadi"
        if not path.is_file():
            raise InputError(f"{path}: exported function not found")
        out[spec.name] = cs.Function.load(str(path))
    return out


# --------------------------------------------------------------------------------------------
# ctypes access to the compiled code
# --------------------------------------------------------------------------------------------

_CASADI_INT = ctypes.c_longlong
_REAL_P = ctypes.POINTER(ctypes.c_double)


class CompiledFunction:
    """One CasADi-generated C function in a loaded library. ``f(*inputs)`` returns its outputs as
    numpy arrays (vectors (n,), matrices (rows, cols)); a single output is returned alone.
    :meth:`bind` + :meth:`evaluate` evaluate on preallocated arrays without allocating (for
    benchmarks and loops). Not thread-safe: one work buffer per instance."""

    # the library's metadata functions, set in __init__ (ctypes function pointers)
    _c_n_in: Callable[[], int]
    _c_n_out: Callable[[], int]
    _c_sparsity_in: Callable[[int], Any]
    _c_sparsity_out: Callable[[int], Any]
    _c_work: Callable[..., int]

    def __init__(self, library: ctypes.CDLL, name: str):
        self.name = name
        try:
            self._eval = getattr(library, name)
        except AttributeError:
            raise InputError(f"the library has no function '{name}'") from None
        for suffix, restype, argtypes in (("_n_in", _CASADI_INT, []), ("_n_out", _CASADI_INT, []),
                                          ("_sparsity_in", ctypes.POINTER(_CASADI_INT), [_CASADI_INT]),
                                          ("_sparsity_out", ctypes.POINTER(_CASADI_INT), [_CASADI_INT]),
                                          ("_work", ctypes.c_int, [ctypes.POINTER(_CASADI_INT)] * 4)):
            fn = getattr(library, name + suffix)
            fn.restype, fn.argtypes = restype, argtypes
            setattr(self, "_c" + suffix, fn)
        self._eval.restype = ctypes.c_int
        self._eval.argtypes = [ctypes.POINTER(_REAL_P), ctypes.POINTER(_REAL_P), ctypes.POINTER(_CASADI_INT), _REAL_P, ctypes.c_int]
        self.input_shapes = [self._shape(self._c_sparsity_in(i), "input", i) for i in range(self._c_n_in())]
        self.output_shapes = [self._shape(self._c_sparsity_out(i), "output", i) for i in range(self._c_n_out())]
        sizes = [_CASADI_INT() for _ in range(4)]
        self._c_work(*(ctypes.byref(s) for s in sizes))
        sz_arg, sz_res, sz_iw, sz_w = (s.value for s in sizes)
        self._arg = (_REAL_P * max(sz_arg, 1))()
        self._res = (_REAL_P * max(sz_res, 1))()
        self._iw = (_CASADI_INT * max(sz_iw, 1))()
        self._w = np.zeros(max(sz_w, 1))
        self._w_p = self._w.ctypes.data_as(_REAL_P)

    def _shape(self, sp, kind: str, i: int) -> tuple[int, int]:
        # CasADi's compact sparsity: (rows, cols, 1) when dense, else (rows, cols, colind[0] = 0, ...)
        rows, cols = sp[0], sp[1]
        if sp[2] != 1 and sp[2 + cols] != rows * cols:
            raise InputError(f"{self.name}: {kind} {i} is sparse; only dense inputs and outputs are supported")
        return rows, cols

    def bind(self, inputs: Sequence[np.ndarray], outputs: Sequence[np.ndarray]) -> None:
        """Point the function at C-contiguous float64 ``inputs`` and ``outputs`` (column-major data:
        M is symmetric) for :meth:`evaluate`; keep the arrays alive and do not reallocate them."""
        for arrays, shapes, kind in ((inputs, self.input_shapes, "input"), (outputs, self.output_shapes, "output")):
            if len(arrays) != len(shapes):
                raise InputError(f"{self.name} has {len(shapes)} {kind}s, got {len(arrays)}")
            for k, (x, (rows, cols)) in enumerate(zip(arrays, shapes)):
                if x.dtype != np.float64 or not x.flags.c_contiguous or x.size != rows * cols:
                    raise InputError(f"{self.name}: {kind} {k} must be a contiguous float64 array of {rows * cols} entries")
        self._bound = (list(inputs), list(outputs))  # keeps them alive
        for k, x in enumerate(inputs):
            self._arg[k] = x.ctypes.data_as(_REAL_P)
        for k, y in enumerate(outputs):
            self._res[k] = y.ctypes.data_as(_REAL_P)

    def evaluate(self) -> None:
        """Evaluate on the arrays of the last :meth:`bind` (no allocation, no conversion)."""
        if self._eval(self._arg, self._res, self._iw, self._w_p, 0) != 0:
            raise InputError(f"{self.name}: evaluation failed")

    def call_into(self, inputs: Sequence[np.ndarray], outputs: Sequence[np.ndarray]) -> None:
        """:meth:`bind` then :meth:`evaluate`."""
        self.bind(inputs, outputs)
        self.evaluate()

    def __call__(self, *inputs: Any) -> Any:
        if len(inputs) != len(self.input_shapes):
            raise InputError(f"{self.name} takes {len(self.input_shapes)} inputs, got {len(inputs)}")
        xs = []
        for k, (x, (rows, cols)) in enumerate(zip(inputs, self.input_shapes)):
            array = np.asarray(x, dtype=float)
            if array.size != rows * cols:
                raise InputError(f"{self.name}: input {k} must have {rows * cols} entries, got shape {array.shape}")
            xs.append(np.ascontiguousarray(array.reshape((rows, cols), order="F").ravel(order="F")))
        ys = [np.empty(rows * cols) for rows, cols in self.output_shapes]
        self.call_into(xs, ys)
        out = [y if cols == 1 else y.reshape((rows, cols), order="F") for y, (rows, cols) in zip(ys, self.output_shapes)]
        return out[0] if len(out) == 1 else tuple(out)


class CompiledEquations:
    """The exported functions of a compiled library, as attributes without the ``lbmsk_`` prefix::

        eq = CompiledEquations("out/liblbmsk_equations.so")
        M = eq.mass_matrix(q); F = eq.bias_force(q, qd); tau = eq.mtg_torque(theta, omega, a_pos, a_neg)

    The dynamic loader caches libraries by path: after re-exporting into the same folder, a
    process that already loaded the old library keeps it (copy the new one to a new name)."""

    def __init__(self, library: str | os.PathLike[str]):
        path = Path(library)
        try:
            self.library = ctypes.CDLL(str(path.resolve()))
        except OSError as exc:
            raise InputError(f"{path}: cannot load the library ({exc})") from None
        self.path = path
        self.functions = {spec.name: CompiledFunction(self.library, spec.name) for spec in FUNCTION_SPECS}
        for name, function in self.functions.items():
            setattr(self, name.removeprefix("lbmsk_"), function)

    def __getitem__(self, name: str) -> CompiledFunction:
        return self.functions[name]


__all__ = ["C_BASENAME", "LIBRARY_NAME", "SIGN_CONVENTION", "SPECS_BY_NAME", "CompiledEquations", "CompiledFunction",
           "ExportResult", "compile_shared_library", "export_equations", "find_compiler", "header_text", "load_functions",
           "manifest"]
