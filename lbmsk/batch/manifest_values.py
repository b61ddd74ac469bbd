"""The values of a batch manifest: the keys it knows (with the old names still read) and each
value converted to what a :class:`lbmsk.batch.manifest.Trial` field holds, with a one-line
:class:`~lbmsk.errors.ManifestError` naming the cell for a bad one."""

from __future__ import annotations

import math
import os
from pathlib import Path
from typing import Any

from lbmsk.conventions import SO_SOLVERS
from lbmsk.errors import ManifestError

PATH_KEYS = ("motion", "loads", "grf", "subject", "source_model", "weights", "mtg_params", "markers")
SUBJECT_KEYS = ("sex", "age", "height", "mass", "dominant", "workouts_per_week", "skin_temperature", "upper_body")
OPTION_KEYS = ("grf_map", "lowpass", "t0", "t1", "profile", "units", "missing", "filter_loads", "source_hip_offset",
                "solver", "cocontraction", "excitation_lowpass", "reserve_weight", "lab_axes")
RENAMED_KEYS = {"workouts": "workouts_per_week", "skin_temp": "skin_temperature", "rate_limits": "solver"}
MANIFEST_KEYS = ("trial", *PATH_KEYS, *SUBJECT_KEYS, *OPTION_KEYS, *RENAMED_KEYS)
_NUMBERS = ("lowpass", "t0", "t1", "cocontraction", "excitation_lowpass", "reserve_weight")
_CHOICES = {"profile": ("none", "opensim"), "units": ("deg", "rad"), "missing": ("error", "zero"), "solver": SO_SOLVERS}
_TRUE, _FALSE = ("yes", "true", "1", "y", "on"), ("no", "false", "0", "n", "off")


def absolute(value: str | os.PathLike[str], base: Path) -> Path:
    """``value`` against ``base``, normalised but not resolved (symlinked mounts keep their names)."""
    return Path(os.path.normpath(os.path.join(base, os.path.expanduser(os.fspath(value)))))


def convert(key: str, value: Any, base: Path, where: str) -> Any:
    """A manifest value as the Trial field wants it; ManifestError naming ``where`` on a bad value."""
    if key in PATH_KEYS:
        if not isinstance(value, (str, os.PathLike)):
            raise ManifestError(f"{where}: expected a file name, got {value!r}")
        return absolute(value, base)
    if key in _NUMBERS:
        if isinstance(value, bool):
            raise ManifestError(f"{where}: expected a number, got {value!r}")
        try:
            number = float(value)
        except (TypeError, ValueError):
            raise ManifestError(f"{where}: expected a number, got {value!r}") from None
        if not math.isfinite(number):
            raise ManifestError(f"{where}: expected a finite number, got {value!r}")
        if key in ("lowpass", "excitation_lowpass") and number < 0:
            raise ManifestError(f"{where}: the cutoff must be >= 0 Hz (0: off), got {value!r}")
        return number
    if key in ("filter_loads", "rate_limits"):
        if isinstance(value, bool):
            return value
        word = str(value).strip().lower()
        if word in _TRUE or word in _FALSE:
            return word in _TRUE
        raise ManifestError(f"{where}: expected yes or no, got {value!r}")
    if key in _CHOICES:
        word = str(value).strip().lower()
        if word not in _CHOICES[key]:
            raise ManifestError(f"{where}: expected {' or '.join(_CHOICES[key])}, got {value!r}")
        return word
    if key in ("grf_map", "lab_axes"):
        return str(value).strip()
    if key == "source_hip_offset":
        parts = value.replace(",", " ").split() if isinstance(value, str) else value
        try:
            numbers = tuple(float(x) for x in parts)
        except (TypeError, ValueError):
            numbers = ()
        if len(numbers) != 3 or not all(math.isfinite(x) for x in numbers):
            raise ManifestError(f"{where}: expected three numbers X Y Z (m), got {value!r}")
        return numbers
    return value  # subject fields: Subject checks them (in the worker, with the subject file)
