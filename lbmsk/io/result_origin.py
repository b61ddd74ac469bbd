"""Where a stored lbmsk result came from: the motion and subject its provenance header records
(``motion_sha256``, ``subject_fields_sha256``; older outputs only the ``subject`` line), compared
with the motion and subject at hand, so that a result of another trial or person is not used as if
it were this one's (``lbmsk so --torques``, ``lbmsk plot`` pairing an ID table with an SO folder).
"""

from __future__ import annotations

import hashlib
from collections.abc import Mapping

from lbmsk.model.subject import Subject

MOTION_KEY = "motion_sha256"
SUBJECT_KEY = "subject_fields_sha256"


def subject_sha256(subject: Subject) -> str:
    """Hex SHA-256 of the subject's fields (its TOML text, :meth:`Subject.to_toml`): equal for equal
    subjects whether they came from a file or from command-line options."""
    return hashlib.sha256(subject.to_toml().encode("utf-8")).hexdigest()


def origin_conflicts(header: Mapping[str, str], *, motion_sha256: str | None = None,
                     subject: Subject | None = None) -> list[str]:
    """What ``header`` (a result's provenance items) records that differs from ``motion_sha256`` (the
    hex SHA-256 of the motion file at hand) and ``subject``: one phrase each, empty when nothing
    differs or the header does not say (an OpenSim or hand-made table)."""
    conflicts = []
    recorded = header.get(MOTION_KEY)
    if motion_sha256 is not None and recorded and recorded != motion_sha256:
        conflicts.append(f"it was computed from another motion ({header.get('motion_file', 'a file')}, SHA-256 "
                         f"{recorded[:12]}..., not {motion_sha256[:12]}...)")
    if subject is not None:
        recorded = header.get(SUBJECT_KEY)
        if recorded and recorded != subject_sha256(subject):
            conflicts.append(f"it was computed for another subject ('{header.get('subject', 'SHA-256 ' + recorded[:12] + '...')}', "
                             f"not '{subject.describe()}')")
        elif not recorded and header.get("subject") and header["subject"] != subject.describe():
            conflicts.append(f"it was computed for another subject ('{header['subject']}', not '{subject.describe()}')")
    return conflicts


def origin_differences(first: Mapping[str, str], second: Mapping[str, str]) -> list[str]:
    """What two results' headers record differently (motion, subject): one phrase each; empty when
    they agree or either does not say."""
    out = []
    a, b = first.get(MOTION_KEY), second.get(MOTION_KEY)
    if a and b and a != b:
        out.append(f"motion {first.get('motion_file', a[:12])} (SHA-256 {a[:12]}...) vs "
                   f"{second.get('motion_file', b[:12])} (SHA-256 {b[:12]}...)")
    a, b = first.get(SUBJECT_KEY), second.get(SUBJECT_KEY)
    if a and b and a != b:
        out.append(f"subject '{first.get('subject', a[:12])}' vs '{second.get('subject', b[:12])}'")
    elif not (a and b) and first.get("subject") and second.get("subject") and first["subject"] != second["subject"]:
        out.append(f"subject '{first['subject']}' vs '{second['subject']}'")
    return out
