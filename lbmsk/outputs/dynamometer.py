"""Writing a virtual-dynamometer report (:class:`lbmsk.experiments.dynamometer.DynamometerReport`):
per test run a long-format CSV (columns :data:`lbmsk.experiments.dynamometer.COLUMNS`) and its
figure as PNG, and ``summary.json``, every file atomically. The figures are drawn by
:mod:`lbmsk.report.dynamometer_figure` and handed in as PNG bytes (drawing is the report's)."""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from pathlib import Path

from lbmsk.experiments.dynamometer import COLUMNS, TESTS, DynamometerReport, Sweep
from lbmsk.io.atomic import atomic_output, atomic_write_text, staged_outputs
from lbmsk.io.output_paths import record_outputs
from lbmsk.model.coordinates import BY_NAME


def _table(sweeps: Sequence[Sweep]) -> str:
    lines = [",".join(COLUMNS)]
    for s in sweeps:
        c = BY_NAME[s.coordinate]
        for i in range(s.angle.size):
            assert c.side is not None  # swept coordinates are the joints' (hip, knee, ankle), never the pelvis'
            cells = [s.coordinate, c.dof, c.side, s.direction]
            cells += [format(float(v), ".10g") for v in (
                s.angle_ref[i], s.angle[i], math.degrees(s.angle[i]), s.velocity_ref[i], s.velocity[i], math.degrees(s.velocity[i]), s.measured[i],
                s.direct[i], s.direct_active[i], s.passive[i], s.error_pct[i])]
            lines.append(",".join(cells))
    return "\n".join(lines) + "\n"


def write_dynamometer_report(report: DynamometerReport, out_dir: str | Path,
                             figures: Mapping[str, bytes] | None = None) -> list[Path]:
    """Write the files of the tests that were run (``<test>.csv``, ``<test>.png``, of
    :data:`lbmsk.experiments.dynamometer.FILES`) and ``summary.json`` into ``out_dir`` (created if
    needed), staged and moved in together; returns the paths. ``figures``: PNG bytes per test (drawn by
    :func:`lbmsk.report.dynamometer_figure.dynamometer_pngs`; a test without one gets no PNG). A
    test that was not run gets no file (no header-only table)."""
    out = Path(out_dir)
    figures = dict(figures or {})
    paths = []
    run = [test for test in TESTS if any(s.test == test for s in report.sweeps)]
    with staged_outputs():  # all of them (and the record) appear together or not at all
        for test in run:
            path = out / f"{test}.csv"
            atomic_write_text(path, _table([s for s in report.sweeps if s.test == test]))
            paths.append(path)
        for test in (test for test in run if test in figures):
            path = out / f"{test}.png"
            with atomic_output(path, "wb") as stream:
                stream.write(figures[test])
            paths.append(path)
        path = out / "summary.json"
        atomic_write_text(path, json.dumps(report.summary(), indent=2) + "\n")
        paths.append(path)
        record_outputs(paths)  # plain CSV tables: recorded, so that only these bytes are ever replaced
    return paths
