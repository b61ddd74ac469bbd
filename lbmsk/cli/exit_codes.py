"""The ``lbmsk`` command's exit codes, and which library error maps to which.

The library raises :mod:`lbmsk.errors` classes that say what went wrong; only the command line
turns them into numbers, here.

====  ========================================================================================
0     success
1     the work ran but part of it failed (a batch with failed trials, a bug)
2     bad input: a file, field, option or argument that cannot be used (:class:`InputError`),
      including an output that would replace a user's data (:class:`OutputPathError`)
3     an optimisation solver failed or did not converge (:class:`SolverError`)
4     a simulation diverged or left the model's range (:class:`SimulationError`)
5     not enough memory, or a request that would need more than the documented limits
      (:class:`ResourceLimitError`, Python's MemoryError, and the allocation failures of C/C++
      libraries that surface as other exceptions: :func:`out_of_memory`), or a full disk
130   interrupted (Ctrl-C, SIGTERM)
====  ========================================================================================
"""

from __future__ import annotations

import errno

from lbmsk.errors import LbmskError, ResourceLimitError, SimulationError, SolverError, WorkerError

__all__ = [
    "EXIT_BAD_INPUT",
    "EXIT_INTERRUPTED",
    "EXIT_OK",
    "EXIT_PARTIAL_FAILURE",
    "EXIT_RESOURCES",
    "EXIT_SIMULATION_FAILED",
    "EXIT_SOLVER_FAILED",
    "exit_code_for",
    "out_of_memory",
]

EXIT_OK = 0
EXIT_PARTIAL_FAILURE = 1
EXIT_BAD_INPUT = 2
EXIT_SOLVER_FAILED = 3
EXIT_SIMULATION_FAILED = 4
EXIT_RESOURCES = 5
EXIT_INTERRUPTED = 130

# Most specific first: ResourceLimitError is also a MemoryError, WorkerError a RuntimeError.
_BY_CLASS: tuple[tuple[type[LbmskError], int], ...] = (
    (ResourceLimitError, EXIT_RESOURCES),
    (SolverError, EXIT_SOLVER_FAILED),
    (SimulationError, EXIT_SIMULATION_FAILED),
    (WorkerError, EXIT_PARTIAL_FAILURE),
)


def exit_code_for(error: LbmskError) -> int:
    """The exit code of a library error: its class's row above; any other lbmsk error is bad input (2)."""
    for cls, code in _BY_CLASS:
        if isinstance(error, cls):
            return code
    return EXIT_BAD_INPUT


# What an allocation failure says when a C or C++ library (CasADi, pinocchio, a thread pool) turns it
# into an exception other than MemoryError: std::bad_alloc in SWIG's RuntimeError, a failed thread
# creation (libgomp, std::thread, Python's threading), the C library's ENOMEM text.
_OUT_OF_MEMORY_TEXT = ("std::bad_alloc", "bad_alloc", "thread creation failed", "can't start new thread",
                       "cannot allocate memory", "out of memory", "resource temporarily unavailable")


def out_of_memory(error: BaseException) -> bool:
    """True if ``error`` (or an exception it was raised from) is the machine running out of memory
    or threads: MemoryError, an OSError with errno ENOMEM, or a RuntimeError/SystemError whose text
    is a known allocation failure (:data:`_OUT_OF_MEMORY_TEXT`)."""
    seen: set[int] = set()
    current: BaseException | None = error
    while current is not None and id(current) not in seen:
        seen.add(id(current))
        if isinstance(current, MemoryError):
            return True
        if isinstance(current, OSError) and current.errno in (errno.ENOMEM,):
            return True
        if isinstance(current, (RuntimeError, SystemError)) and not isinstance(current, LbmskError):
            text = str(current).lower()
            if any(needle in text for needle in _OUT_OF_MEMORY_TEXT):
                return True
        current = current.__cause__ or current.__context__
    return False
