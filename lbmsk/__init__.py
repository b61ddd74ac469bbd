"""lbmsk: subject-scaled lower-body musculoskeletal dynamics (Nasr & McPhee's 7-segment, 20-DoF,
28-MTG model) on Pinocchio.

Frames are ISB (X anterior, Y superior, Z right), units SI and radians throughout.
"""

from ._version import __version__
from .errors import LbmskError, SubjectError, SubjectRangeWarning
from .subject import Subject

__all__ = ["__version__", "LbmskError", "Subject", "SubjectError", "SubjectRangeWarning"]
