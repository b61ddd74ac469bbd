"""The Dask engine: the same trials on a Dask distributed cluster, one Dask task per trial.

``pip install 'lbmsk[cluster]'`` everywhere; the manifest's files and OUTDIR on a file system that
the client and every worker see at the same paths::

    dask scheduler --port 8786                                    # on one machine
    dask worker tcp://HOST:8786 --nworkers N --nthreads 1         # on each compute machine
    lbmsk batch manifest.csv -o /shared/out --steps id,so --scheduler tcp://HOST:8786

One thread per worker process: the work holds the GIL, and the warnings of a trial are caught
per process. Interrupting the client cancels the queued trials; the ones already running on a
worker finish, and their folders appear complete or not at all.
"""

from __future__ import annotations

import contextlib
import uuid
from collections.abc import Callable, Sequence

from lbmsk.batch.local import WORKER_DIED
from lbmsk.batch.trial import TrialResult, TrialTask, failed
from lbmsk.errors import ArgumentError

DASK_MISSING = "needs dask.distributed: install lbmsk[cluster] (pip install 'lbmsk[cluster]')"


def import_dask():
    """``dask.distributed``, or an ArgumentError telling how to install it."""
    try:
        from dask import distributed
    except ImportError:
        raise ArgumentError("--scheduler", DASK_MISSING) from None
    return distributed


def run_dask(tasks: Sequence[TrialTask], scheduler: str, function, record: Callable[[TrialResult], None]) -> None:
    """Run ``function(task)`` for every task on the cluster at ``scheduler``; ``record`` each result."""
    distributed = import_dask()
    try:
        client = distributed.Client(scheduler, timeout="20s", set_as_default=False)
    except (OSError, TimeoutError, ValueError) as exc:
        raise ArgumentError("--scheduler", f"cannot connect to the Dask scheduler at {scheduler}: {exc}") from None
    futures = []
    try:
        token = uuid.uuid4().hex[:12]
        by_key = {}
        for task in tasks:
            future = client.submit(function, task, key=f"lbmsk-batch-{token}-{task.trial.name}", pure=False)
            futures.append(future)
            by_key[future.key] = task
        for future in distributed.as_completed(futures, loop=client.loop):
            task = by_key[future.key]
            try:
                record(future.result())
            except Exception as exc:  # noqa: BLE001 - KilledWorker, lost connection, ...
                name = type(exc).__name__
                message = WORKER_DIED if name == "KilledWorker" else f"{name}: {' '.join(str(exc).split())}"
                record(failed(task, message))
            future.release()
    except KeyboardInterrupt:
        with contextlib.suppress(Exception):
            client.cancel(futures)
        raise
    finally:
        with contextlib.suppress(Exception):
            client.close()
