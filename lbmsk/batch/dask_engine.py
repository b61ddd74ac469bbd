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
import socket
import uuid
from collections.abc import Callable, Sequence
from urllib.parse import urlsplit

from lbmsk.batch.local import WORKER_DIED
from lbmsk.batch.trial import TrialResult, TrialTask, failed
from lbmsk.errors import ArgumentError

DASK_MISSING = "needs dask.distributed: install lbmsk[cluster] (pip install 'lbmsk[cluster]')"
# Seconds to reach the scheduler's port (a refused connection answers at once; a host that drops
# packets takes this long), then for the Dask handshake with a scheduler that listens.
CONNECT_TIMEOUT_S = 4.0
HANDSHAKE_TIMEOUT_S = 10.0


def import_dask():
    """``dask.distributed``, or an ArgumentError telling how to install it."""
    try:
        from dask import distributed
    except ImportError:
        raise ArgumentError("--scheduler", DASK_MISSING) from None
    return distributed


def check_scheduler(scheduler: str) -> None:
    """Before any work: ArgumentError (--scheduler, one line) unless a Dask scheduler answers at
    ``scheduler``: for ``tcp://`` and ``tls://`` first a plain TCP connection (refused at once, or
    no answer in :data:`CONNECT_TIMEOUT_S`), then Dask's handshake. A peer that is not Dask (its
    bytes read as Dask's frame lengths ask for exabytes: numpy's MemoryError) is named as such, not
    as this machine's memory."""
    parts = urlsplit(scheduler if "://" in scheduler else f"tcp://{scheduler}")
    if parts.scheme in ("tcp", "tls"):
        try:
            host, port = parts.hostname, parts.port
        except ValueError:
            host, port = None, None
        if not host or port is None:
            raise ArgumentError("--scheduler", f"{scheduler}: not an address tcp://HOST:PORT")
        try:
            with socket.create_connection((host, port), timeout=CONNECT_TIMEOUT_S):
                pass
        except socket.gaierror as exc:
            raise ArgumentError("--scheduler", f"cannot reach the Dask scheduler at {scheduler}: unknown host {host} "
                                f"({exc.strerror or exc})") from None
        except TimeoutError:
            raise ArgumentError("--scheduler", f"cannot reach the Dask scheduler at {scheduler}: no answer in "
                                f"{CONNECT_TIMEOUT_S:g} s (is it running, and is the port open?)") from None
        except OSError as exc:
            raise ArgumentError("--scheduler", f"cannot reach the Dask scheduler at {scheduler}: {exc.strerror or exc} "
                                "(start it with 'dask scheduler --port PORT')") from None
    _handshake(scheduler)


def _handshake(scheduler: str) -> None:
    """Dask's comm handshake with ``scheduler`` (HANDSHAKE_TIMEOUT_S at most), or ArgumentError."""
    import asyncio

    # deferred for start-up: distributed.comm 300 ms (imported with dask.distributed by import_dask)
    from distributed.comm import connect

    async def probe() -> None:
        comm = await connect(scheduler, timeout=HANDSHAKE_TIMEOUT_S)
        await comm.close()

    try:
        asyncio.run(asyncio.wait_for(probe(), HANDSHAKE_TIMEOUT_S + 1.0))
    except KeyboardInterrupt:
        raise
    except (MemoryError, ValueError, TypeError, EOFError) as exc:  # garbage read as Dask's frames
        raise ArgumentError("--scheduler", f"{scheduler} answers, but not as a Dask scheduler "
                            f"({type(exc).__name__} reading its handshake): check the address and port") from None
    except (TimeoutError, asyncio.TimeoutError):
        raise ArgumentError("--scheduler", f"the Dask scheduler at {scheduler} did not complete the handshake in "
                            f"{HANDSHAKE_TIMEOUT_S:g} s") from None
    except Exception as exc:  # noqa: BLE001 - OSError, CommClosedError, a TLS error: one line
        message = " ".join(str(exc).split()) or type(exc).__name__
        raise ArgumentError("--scheduler", f"cannot connect to the Dask scheduler at {scheduler}: {message}") from None


def run_dask(tasks: Sequence[TrialTask], scheduler: str, function, record: Callable[[TrialResult], None]) -> None:
    """Run ``function(task)`` for every task on the cluster at ``scheduler``; ``record`` each result."""
    distributed = import_dask()
    check_scheduler(scheduler)
    try:
        client = distributed.Client(scheduler, timeout=f"{HANDSHAKE_TIMEOUT_S:g}s", set_as_default=False)
    except Exception as exc:  # noqa: BLE001 - OSError, TimeoutError, a Dask or protocol error: one line, no traceback
        message = " ".join(str(exc).split()) or type(exc).__name__
        raise ArgumentError("--scheduler", f"cannot connect to the Dask scheduler at {scheduler}: {message}") from None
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
