"""Old spellings of options, fields and manifest columns: still accepted, each warns once per process
with the spelling that replaces it (:class:`lbmsk.errors.DeprecatedNameWarning`), so user scripts keep
running while they learn the one current name."""

from __future__ import annotations

import warnings

from lbmsk.errors import DeprecatedNameWarning

_warned: set[tuple[str, str]] = set()


def warn_renamed(old: str, new: str, where: str = "") -> None:
    """Warn, once per (old, new) in this process, that ``old`` is now spelt ``new``."""
    if (old, new) in _warned:
        return
    _warned.add((old, new))
    prefix = f"{where}: " if where else ""
    warnings.warn(f"{prefix}'{old}' is deprecated, use '{new}' (the old spelling still works)",
                  DeprecatedNameWarning, stacklevel=3)
