"""File formats (stage 3): readers and writers of OpenSim Storage (``.sto``/``.mot``) and CSV
(:mod:`.storage`, :mod:`.storage_reader`, :mod:`.storage_writer`), motions (:mod:`.motion`: degrees
converted once, columns mapped onto the model's coordinates), ExternalLoads and GRF files
(:mod:`.external_loads`), markers (:mod:`.trc`, :mod:`.c3d`, :mod:`.markers`) and force plates
(:mod:`.force_plates`), OpenSim models' kinematic trees (:mod:`.osim_model`), atomic writes
(:mod:`.atomic`) and the rules that protect a user's files (:mod:`.output_paths`) or are used for
another trial (:mod:`.result_origin`). Readers return the :mod:`lbmsk.model` data types."""

from lbmsk._lazy import lazy_exports

_EXPORTS = {
    "Storage": "lbmsk.io.storage",
    "external_loads_from_files": "lbmsk.io.external_loads",
    "generalized_forces_from_storage": "lbmsk.io.generalized_forces",
    "read_c3d_force_plates": "lbmsk.io.c3d",
    "read_c3d_markers": "lbmsk.io.c3d",
    "read_external_loads": "lbmsk.io.external_loads",
    "read_marker_file": "lbmsk.io.markers",
    "read_motion": "lbmsk.io.motion",
    "read_osim_model": "lbmsk.io.osim_model",
    "read_storage": "lbmsk.io.storage_reader",
    "read_trc": "lbmsk.io.trc",
    "write_storage": "lbmsk.io.storage_writer",
    "write_trc": "lbmsk.io.trc",
}
__all__ = sorted(_EXPORTS)
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
