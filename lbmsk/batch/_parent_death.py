"""Worker processes end when the batch process dies, however it dies (SIGKILL included).

On Linux, ``prctl(PR_SET_PDEATHSIG)`` has the kernel send SIGKILL to a process when its parent
dies: the fork server asks for it (its parent is the batch process) and so does each worker (its
parent is the fork server), so killing the batch process takes the fork server and then the
workers with it, and the resource tracker ends with the last of them. Elsewhere, and as a second
line, each worker polls its parent's pid and exits when it changes (re-parenting means the parent
died).

The fork server imports this module through its preload list; it acts only in a process whose
parent is the batch process that set :data:`PARENT_ENV` (so importing it anywhere else is harmless).
"""

from __future__ import annotations

import os
import signal
import sys
import threading

PARENT_ENV = "LBMSK_BATCH_PARENT_PID"
_PR_SET_PDEATHSIG = 1
_POLL_S = 0.25


def die_with_parent() -> bool:
    """Ask the kernel to SIGKILL this process when its parent dies (Linux); True if it took."""
    if not sys.platform.startswith("linux"):
        return False
    try:
        import ctypes

        libc = ctypes.CDLL(None, use_errno=True)
        if libc.prctl(_PR_SET_PDEATHSIG, int(signal.SIGKILL), 0, 0, 0) != 0:
            return False
    except (OSError, AttributeError):
        return False
    return True


def watch_parent() -> None:
    """In a worker: end the process as soon as its parent is gone (a daemon thread polls getppid)."""
    parent = os.getppid()
    die_with_parent()
    if os.getppid() != parent:  # died before prctl took
        os._exit(1)

    def poll() -> None:
        import time

        while True:
            time.sleep(_POLL_S)
            if os.getppid() != parent:
                os._exit(1)

    threading.Thread(target=poll, name="lbmsk-parent-watch", daemon=True).start()


# The fork server: its parent is the batch process (single-threaded here: no watch thread, it forks).
if os.environ.get(PARENT_ENV) == str(os.getppid()):
    die_with_parent()
    if os.environ.get(PARENT_ENV) != str(os.getppid()):  # pragma: no cover - the parent died meanwhile
        os._exit(1)
