"""The batch summary: :class:`BatchSummary` and ``OUTDIR/summary.csv``, one row per trial in
manifest order (status ok, failed, not_run or skipped; error: why it failed or was skipped;
frames, seconds, residuals, reserves, reuse, warnings). The SHA-256 of each summary written is
recorded in ``OUTDIR/.lbmsk-batch.json`` (see :mod:`lbmsk.batch.outputs`): that is how a later
batch knows the file is lbmsk's to replace."""

from __future__ import annotations

import csv
import dataclasses
import hashlib
import io
from pathlib import Path
from typing import Any

from lbmsk.batch.manifest import SUMMARY_NAME
from lbmsk.batch.outputs import record_summary
from lbmsk.batch.trial import TrialResult

SUMMARY_COLUMNS = ("trial", "status", "error", "frames", "seconds", "max_pelvis_residual_N",
                   "max_pelvis_residual_Nm", "max_reserve_Nm", "reused", "warnings")

__all__ = ["SUMMARY_COLUMNS", "SUMMARY_NAME", "BatchSummary", "write_summary"]


@dataclasses.dataclass
class BatchSummary:
    results: list[TrialResult]
    path: Path  # OUTDIR/summary.csv
    seconds: float
    interrupted: bool = False
    kept: list[Path] = dataclasses.field(default_factory=list)  # the user's files in replaced trial folders, kept

    def count(self, status: str) -> int:
        return sum(1 for r in self.results if r.status == status)

    @property
    def n_ok(self) -> int:
        return self.count("ok")

    @property
    def n_failed(self) -> int:
        return self.count("failed")

    @property
    def n_skipped(self) -> int:
        return self.count("skipped")

    @property
    def skipped(self) -> list[TrialResult]:
        """Files of a glob that were not run (force files), the reason in ``error``."""
        return [r for r in self.results if r.status == "skipped"]

    @property
    def n_reused(self) -> int:
        return sum(1 for r in self.results if r.reused)

    @property
    def failed(self) -> list[TrialResult]:
        return [r for r in self.results if r.status == "failed"]

    @property
    def all_ok(self) -> bool:
        return all(r.ok or r.status == "skipped" for r in self.results)



def _format(value: Any, digits: str = ".6g") -> str:
    if value is None:
        return ""
    if isinstance(value, bool):
        return "yes" if value else ""
    if isinstance(value, float):
        return format(value, digits)
    return str(value)


def write_summary(summary: BatchSummary) -> Path:
    """OUTDIR/summary.csv, atomically (its SHA-256 recorded first in the sidecar)."""
    # deferred for start-up: lbmsk.io.atomic 4 ms
    from lbmsk.io.atomic import atomic_write_text

    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(SUMMARY_COLUMNS)
    for r in summary.results:
        writer.writerow([r.trial, r.status, r.error, _format(r.frames), _format(r.seconds, ".3f"),
                         _format(r.max_pelvis_residual_N), _format(r.max_pelvis_residual_Nm), _format(r.max_reserve_Nm),
                         _format(r.reused), " | ".join(r.warnings)])
    text = buffer.getvalue()
    record_summary(summary.path.parent, hashlib.sha256(text.encode("utf-8")).hexdigest())
    atomic_write_text(summary.path, text)
    return summary.path
