"""Batch processing (``lbmsk batch``): manifests (:mod:`lbmsk.batch.manifest`), one trial
(:mod:`lbmsk.batch.trial`), completion markers and resume (:mod:`lbmsk.batch.markers`), what a
batch may replace (:mod:`lbmsk.batch.outputs`), the local and Dask engines
(:mod:`lbmsk.batch.local`, :mod:`lbmsk.batch.dask_engine`), the summary (:mod:`lbmsk.batch.summary`)
and :func:`run_batch` tying them together (:mod:`lbmsk.batch.run`)."""

from lbmsk.batch.manifest import Trial, read_manifest, trials_from_glob
from lbmsk.batch.run import BatchInterrupted, run_batch
from lbmsk.batch.summary import BatchSummary

__all__ = ["BatchInterrupted", "BatchSummary", "Trial", "read_manifest", "run_batch", "trials_from_glob"]
