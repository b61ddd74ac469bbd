"""The local engine: trials on a pool of worker processes on this machine.

One trial in flight per worker. A worker that dies (killed, out of memory) takes only the trials
it had: they are retried one at a time in a fresh pool, and one that kills its worker alone is
reported as failed. Workers ignore Ctrl-C (the parent stops them) and end when the parent dies,
however it dies (:mod:`lbmsk.batch._parent_death`).
"""

from __future__ import annotations

import contextlib
import os
import signal
from collections import deque
from collections.abc import Callable, Iterator, Sequence
from typing import Any

from lbmsk.batch._parent_death import PARENT_ENV, watch_parent
from lbmsk.batch.trial import TrialResult, TrialTask, error_message, failed, shorten
from lbmsk.errors import WorkerError

WORKER_DIED = "the worker process died while running this trial (killed, or crashed e.g. out of memory)"
_SINGLE_THREAD_ENV = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")


def default_workers() -> int:
    """The cores this process may use."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - macOS, Windows
        return max(1, os.cpu_count() or 1)


def _worker_init() -> None:
    """Worker processes leave Ctrl-C to the parent, which stops them, and end when it dies; they
    import the pipeline before the first trial (so that its seconds are its own)."""
    watch_parent()
    with contextlib.suppress(ValueError, OSError):
        signal.signal(signal.SIGINT, signal.SIG_IGN)
    with contextlib.suppress(Exception):
        # imported for their side effect, the warm-up (so a worker's first trial is not slowed by start-up: 775 ms)
        import lbmsk.dynamics.inverse  # noqa: F401
        import lbmsk.io.external_loads  # noqa: F401
        import lbmsk.io.motion  # noqa: F401
        import lbmsk.optimisation.static  # noqa: F401


@contextlib.contextmanager
def _spawning() -> Iterator[None]:
    """Around calls that may start worker processes: the children are born with SIGINT blocked (a
    Ctrl-C on the terminal reaches the whole process group; the parent handles it, and a signal
    arriving meanwhile is delivered to the parent when unblocked), single-threaded BLAS (the
    workers are the parallelism; Dask's nanny does the same) and this process's pid in
    :data:`PARENT_ENV` (the fork server then dies with it)."""
    names = (*_SINGLE_THREAD_ENV, PARENT_ENV)
    saved = {name: os.environ.get(name) for name in names}
    for name in _SINGLE_THREAD_ENV:
        os.environ.setdefault(name, "1")
    os.environ[PARENT_ENV] = str(os.getpid())
    blocked = False
    if hasattr(signal, "pthread_sigmask"):
        with contextlib.suppress(ValueError, OSError):
            signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
            blocked = True
    try:
        yield
    finally:
        for name, value in saved.items():
            if value is None:
                os.environ.pop(name, None)
            else:
                os.environ[name] = value
        if blocked:
            signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})


def _stop(executor, terminate: bool) -> None:
    if not terminate:
        executor.shutdown(wait=True)
        return
    processes = list((getattr(executor, "_processes", None) or {}).values())
    if hasattr(executor, "terminate_workers"):  # Python >= 3.14
        with contextlib.suppress(Exception):
            executor.terminate_workers()
    for process in processes:
        with contextlib.suppress(Exception):
            process.terminate()
    executor.shutdown(wait=False, cancel_futures=True)
    for process in processes:
        with contextlib.suppress(Exception):
            process.join(5.0)
            if process.is_alive():
                process.kill()
                process.join(1.0)


# Imported once by the fork server; its workers start with them loaded (and share their pages).
# Workers still import the caller's __main__ (as with spawn), so a script calling run_batch needs
# the usual ``if __name__ == "__main__":`` guard.
_PRELOAD = ("lbmsk.batch._parent_death", "lbmsk.batch.trial", "lbmsk.dynamics.inverse", "lbmsk.optimisation.static",
            "lbmsk.io.external_loads", "lbmsk.io.motion", "lbmsk.muscle.parameters", "lbmsk.muscle.torques")


def _mp_context():
    """forkserver where there is one (a clean single-threaded server process, started without
    Pinocchio's or BLAS's threads, forks the workers: cheap to restart after a crash), else spawn."""
    import multiprocessing

    if "forkserver" in multiprocessing.get_all_start_methods():
        context = multiprocessing.get_context("forkserver")
        context.set_forkserver_preload(list(_PRELOAD))
        return context
    return multiprocessing.get_context("spawn")  # pragma: no cover - Windows


def run_local(tasks: Sequence[TrialTask], workers: int, function, record: Callable[[TrialResult], None]) -> None:
    """A process pool (:func:`_mp_context`) with one trial in flight per worker. If a worker dies, the
    trials that were in flight are retried one at a time in a fresh pool; one that kills its worker
    alone is reported as failed. Pools that keep dying before any trial returns stop the batch."""
    from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
    from concurrent.futures.process import BrokenProcessPool

    context = _mp_context()
    queue: deque[TrialTask] = deque(tasks)
    suspects: deque[TrialTask] = deque()
    healthy = False  # a worker of this batch has returned a trial
    dead_pools = 0  # pools in a row that broke before returning anything
    while queue or suspects:
        alone = bool(suspects)
        source = suspects if alone else queue
        size = 1 if alone else min(workers, len(queue))
        with _spawning():
            executor = ProcessPoolExecutor(size, mp_context=context, initializer=_worker_init)
        in_flight: dict[Any, TrialTask] = {}
        crashed: list[TrialTask] = []
        broken = finished = False
        returned = 0
        try:
            while (source or in_flight) and not broken:
                while source and len(in_flight) < size:
                    task = source.popleft()
                    try:
                        with _spawning():
                            future = executor.submit(function, task)
                    except BrokenProcessPool:  # a worker died since the last wait
                        source.appendleft(task)
                        broken = True
                        break
                    in_flight[future] = task
                if broken or not in_flight:
                    break
                done, _ = wait(in_flight, return_when=FIRST_COMPLETED)
                for future in done:
                    task = in_flight.pop(future)
                    try:
                        result = future.result()
                    except BrokenProcessPool:
                        crashed.append(task)
                        broken = True
                        continue
                    except Exception as exc:  # noqa: BLE001 - e.g. a result that cannot be pickled
                        result = failed(task, shorten(error_message(exc), task.trial.base_dir))
                    returned += 1
                    record(result)
            crashed += in_flight.values()  # in flight when the pool broke: each may be the culprit
            in_flight.clear()
            finished = True
        finally:
            _stop(executor, terminate=broken or not finished)
        healthy = healthy or returned > 0
        dead_pools = dead_pools + 1 if broken and not returned else 0
        if dead_pools >= (10 if healthy else 3):
            raise WorkerError("worker processes die as soon as they start (see the messages above; a script that "
                              "calls lbmsk.batch.run_batch needs 'if __name__ == \"__main__\":'); "
                              f"{len(crashed) + len(suspects) + len(queue)} trials were not run")
        if alone:
            for task in crashed:
                record(failed(task, WORKER_DIED))
        else:
            suspects.extend(crashed)


