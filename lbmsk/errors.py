"""Exceptions with one-line messages that name what was wrong (file, line, column or field)."""

from __future__ import annotations


class LbmskError(Exception):
    """Base class of every error lbmsk raises for bad input; its message is one line."""


class SubjectError(LbmskError, ValueError):
    """An impossible subject field, or a subject file that cannot be read."""


class SubjectRangeWarning(UserWarning):
    """A subject field outside the range of the paper's reference subjects (results extrapolate)."""


class DataFileError(LbmskError, ValueError):
    """A packaged or user-supplied parameter table that is malformed."""


class MotionFileError(LbmskError, ValueError):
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


class ExternalLoadsError(LbmskError, ValueError):
    """An ExternalLoads XML file or force mapping that is malformed."""


class CoordinateMappingError(LbmskError, ValueError):
    """Motion columns that do not map onto the model's coordinates."""


class FilterError(LbmskError, ValueError):
    """A signal that cannot be filtered or differentiated (too few samples, cutoff above Nyquist)."""


class SimulationError(LbmskError, RuntimeError):
    """A simulation or optimisation that could not proceed (non-finite state, solver failure)."""


class ColumnNotFoundError(MotionFileError, KeyError):
    """A column asked of a storage file that the file does not have (also a KeyError)."""

    # KeyError's own __str__ would wrap the message in quotes; keep the plain one-line message.
    __str__ = BaseException.__str__


class ExternalLoadsWarning(UserWarning):
    """An ExternalLoads file that is read as written but looks wrong (e.g. a left torque on a right foot)."""
