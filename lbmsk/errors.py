"""lbmsk's errors and warnings: one-line messages that name what was wrong (file, line, column,
field or argument). The library raises these; the command line maps each class to its exit code
(:mod:`lbmsk.cli.exit_codes`).
"""

from __future__ import annotations

import os


class LbmskError(Exception):
    """Base class of every error lbmsk raises; its message is one line. Raise a subclass."""


# -- bad input ------------------------------------------------------------------------


class InputError(LbmskError, ValueError):
    """Input that cannot be used: a file, field, option or argument. Base of the bad-input errors."""


class ArgumentError(InputError, TypeError):
    """A library argument of the wrong type, shape or value; the message names the argument."""

    def __init__(self, argument: str, message: str):
        super().__init__(f"{argument}: {message}")
        self.argument = argument


class SubjectError(InputError):
    """An impossible subject field, or a subject file that cannot be read."""


class DataFileError(InputError):
    """A packaged or user-supplied parameter table (MTG overrides, weights, marker maps) that is malformed."""


class MotionFileError(InputError):
    """A motion, force or storage file that cannot be read; names the file, line and column."""

    def __init__(self, path: object, message: str, line: int | None = None, column: str | None = None):
        where = str(path)
        if line is not None:
            where += f", line {line}"
        if column is not None:
            where += f", column '{column}'"
        super().__init__(f"{where}: {message}")
        self.path = path
        self.line = line
        self.column = column


class ColumnNotFoundError(MotionFileError, KeyError):
    """A column asked of a storage file that the file does not have (also a KeyError)."""

    # KeyError's own __str__ would wrap the message in quotes; keep the plain one-line message.
    __str__ = BaseException.__str__


class MarkerFileError(MotionFileError):
    """A marker file (TRC, C3D) or marker map that cannot be read or lacks what was asked of it
    (a marker, force-plate parameters, enough markers in a frame); names the file and marker or frame."""


class ExternalLoadsError(InputError):
    """An ExternalLoads XML file or force mapping that is malformed."""


class ImplausibleLoadsError(ExternalLoadsError):
    """Ground reactions that cannot be this body's on this motion (a COP off the foot it loads, a
    vertical force down or not the body weight): the message names the option that overrules it."""


class CoordinateMappingError(InputError):
    """Motion columns that do not map onto the model's coordinates."""


class FilterError(InputError):
    """A signal that cannot be filtered or differentiated (too few samples, cutoff above Nyquist)."""


class ManifestError(InputError):
    """A batch manifest (or glob) that cannot be turned into trials; names the file, row and column."""


class OutputPathError(InputError):
    """An output that would replace or delete a user's data: an input, a file lbmsk did not write,
    or an earlier result that was not asked to be replaced."""


# -- failures of the work itself ---------------------------------------------------------------


class SolverError(LbmskError, RuntimeError):
    """An optimisation solver that failed or returned an inaccurate solution."""


class SimulationError(LbmskError, RuntimeError):
    """A simulation that could not proceed: a non-finite state, a step or time budget exhausted."""


class ResourceLimitError(LbmskError, MemoryError):
    """A request that would need more memory or time than lbmsk allows (the message says what to change)."""


# -- warnings ---------------------------------------------------------------------------------


class SubjectRangeWarning(UserWarning):
    """A subject field outside the range of the paper's reference subjects (results extrapolate)."""


class RangeOfMotionWarning(UserWarning):
    """A simulated coordinate that leaves its range of motion (Table 4); names coordinate, time and value."""


class DeprecatedNameWarning(FutureWarning):
    """An old spelling of an option, subject field or manifest column: accepted, the message names the new one."""


class ExternalLoadsWarning(UserWarning):
    """An ExternalLoads file that is read as written but looks wrong (e.g. a left torque on a right foot)."""


class StorageFileWarning(UserWarning):
    """A storage file read as it is although its header disagrees with it (a row count ``nRows`` /
    ``datarows`` other than the rows the file holds, as in several of OpenSim's own examples)."""


class ForeignInputWarning(UserWarning):
    """An input made for another subject or trial, used as given (a subject marker file calibrated
    for someone else); the message says whose and how well it fits."""


class TimeRangeWarning(UserWarning):
    """A time range that reaches beyond the data: the frames inside it are kept, and the message
    names the range actually kept."""


class PlausibilityWarning(UserWarning):
    """A value no human body produces (an angle far outside the range of motion, an excitation
    outside [0, 1]); the result is computed but should not be believed without a look."""


class WorkerError(LbmskError, RuntimeError):
    """Batch worker processes that die as soon as they start, so that the trials cannot run."""


def refuse_path(value: object, argument: str, function: str, reader: str) -> None:
    """ArgumentError when a computation is given a file path: computations take objects, and the
    files are read by :mod:`lbmsk.io` (``reader``: the function to read this one with)."""
    if isinstance(value, (str, bytes, os.PathLike)):
        raise ArgumentError(argument, f"{function}() takes objects, not a path ({os.fsdecode(value)}): "
                            f"read the file with {reader} and pass the result")
