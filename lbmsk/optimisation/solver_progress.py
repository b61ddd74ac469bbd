"""Progress of long solves: iterations, objective and constraint violation (or KKT error) as the
solver goes, for a person watching a terminal.

A command turns it on around its work with :func:`reporting` (``lbmsk so --solver dynamic``,
``lbmsk track``); the solvers then report each iteration to the active :class:`IterationProgress`
(:func:`active`), and report nothing when none is active (library use, pipes, logs). IPOPT, through
CasADi, reports through :func:`ipopt_iteration_callback`, its intermediate callback (nlpsol's
``iteration_callback`` option): the values IPOPT iterates on, not a parse of its log, whatever its
``print_level``. The constraint violation is the largest distance of g(x) outside [lbg, ubg]
(the variables' bounds hold at every interior-point iterate).

The bar (tqdm) goes to the stream given, by default stderr, and only when that stream is a
terminal unless forced: stdout's machine-readable lines never hold it."""

from __future__ import annotations

import contextlib
import contextvars
import sys
from collections.abc import Iterator
from typing import Any, TextIO

import numpy as np

__all__ = ["IterationProgress", "active", "ipopt_iteration_callback", "reporting"]

_ACTIVE: contextvars.ContextVar[IterationProgress | None] = contextvars.ContextVar("lbmsk_solver_progress", default=None)


class IterationProgress:
    """A tqdm bar per solve: ``lbmsk: <label>: N it [elapsed, rate, objective ..., <measure> ...]``.
    ``enabled``: None draws only when ``stream`` is a terminal; True forces it (tests)."""

    def __init__(self, stream: TextIO | None = None, enabled: bool | None = None) -> None:
        self.stream = stream if stream is not None else sys.stderr
        self.enabled = bool(self.stream.isatty()) if enabled is None else bool(enabled)
        self.bar: Any = None
        self.measure = "constraint violation"
        self.updates = 0  # iterations reported, over every solve
        self.last: tuple[int, float, float] | None = None  # (iteration, objective, violation) of the last report

    def start(self, label: str, measure: str = "constraint violation") -> None:
        """A new solve (closes the previous bar): ``measure`` names the third number."""
        self.close()
        if not self.enabled:
            return
        from tqdm import tqdm

        self.measure = measure
        self.bar = tqdm(desc=f"lbmsk: {label}", unit="it", file=self.stream, dynamic_ncols=True, leave=False,
                        mininterval=0.2)

    def update(self, iteration: int, objective: float, violation: float, extra: str = "") -> None:
        if self.bar is None:
            return
        self.updates += 1
        self.last = (iteration, objective, violation)
        first = self.bar.n == 0 and iteration == 0  # drawn at once: a fast solve shows its start, not "0it"
        self.bar.set_postfix_str(f"objective {objective:.6g}, {self.measure} {violation:.2e}{extra}", refresh=first)
        self.bar.update(max(iteration - self.bar.n, 0))

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()
            self.bar = None


def active() -> IterationProgress | None:
    """The progress the running command asked for (:func:`reporting`), or None."""
    reporter = _ACTIVE.get()
    return reporter if reporter is not None and reporter.enabled else None


@contextlib.contextmanager
def reporting(progress: IterationProgress | None) -> Iterator[IterationProgress | None]:
    """Solves inside the block report to ``progress`` (None: to nothing); its bar is closed after."""
    token = _ACTIVE.set(progress)
    try:
        yield progress
    finally:
        _ACTIVE.reset(token)
        if progress is not None:
            progress.close()


def ipopt_iteration_callback(progress: IterationProgress, n_x: int, n_g: int, n_p: int,
                             lbg: Any, ubg: Any, label: str) -> Any:
    """A CasADi Callback for nlpsol's ``iteration_callback`` option that reports IPOPT's iterations
    to ``progress`` (keep a reference to it while the solver lives: CasADi holds it weakly).
    ``lbg``/``ubg``: the bounds the solver is called with, for the violation. Its ``begin(label)``
    starts a new bar for the next call of the same solver."""
    # deferred for start-up: lbmsk.codegen.symbolic 33 ms
    from lbmsk.codegen.symbolic import require_casadi

    cs = require_casadi()
    lower = np.broadcast_to(np.asarray(lbg, dtype=float).ravel(), (n_g,))
    upper = np.broadcast_to(np.asarray(ubg, dtype=float).ravel(), (n_g,))

    class _Iterations(cs.Callback):  # type: ignore[name-defined]
        def __init__(self) -> None:
            cs.Callback.__init__(self)
            self.calls, self.label = 0, label
            self.construct("lbmsk_solver_progress", {})

        def begin(self, label: str) -> None:
            """The next solve with the same solver (another DoF): a new bar named ``label``."""
            self.calls, self.label = 0, label

        def get_n_in(self) -> int:
            return cs.nlpsol_n_out()

        def get_n_out(self) -> int:
            return 1

        def get_name_in(self, i: int) -> str:
            return cs.nlpsol_out(i)

        def get_name_out(self, i: int) -> str:
            return "ret"

        def get_sparsity_in(self, i: int) -> Any:
            name = cs.nlpsol_out(i)
            sizes = {"f": 1, "x": n_x, "lam_x": n_x, "g": n_g, "lam_g": n_g, "lam_p": n_p}
            size = sizes.get(name, 0)
            return cs.Sparsity.dense(size) if size else cs.Sparsity(0, 0)

        def eval(self, arg: list[Any]) -> list[Any]:
            if self.calls == 0:
                progress.start(self.label)
            names = [cs.nlpsol_out(i) for i in range(cs.nlpsol_n_out())]
            values = dict(zip(names, arg))
            g = np.asarray(values["g"], dtype=float).ravel() if n_g else np.zeros(0)
            violation = float(np.max(np.maximum(lower - g, g - upper), initial=0.0)) if n_g else 0.0
            progress.update(self.calls, float(values["f"]), max(violation, 0.0))  # call 0 is IPOPT's iteration 0
            self.calls += 1
            return [0]

    return _Iterations()
