"""One place for the names and defaults every module shares: output column labels, the default
filter, and the names of solvers, model levels and integration methods.

Column labels (all outputs, all formats):

* generalized forces: ``<coordinate>_force`` (N, pelvis translations) or ``<coordinate>_moment`` (N·m);
* per-MTG quantities: ``<coordinate>_pos`` (the "+" MTG, positive torque) and ``<coordinate>_neg``;
* speeds in motions lbmsk writes: ``<coordinate>_speed`` (m/s or rad/s).
"""

from __future__ import annotations

# -- column labels ------------------------------------------------------------------------------

FORCE_SUFFIX = "_force"
MOMENT_SUFFIX = "_moment"
SPEED_SUFFIX = "_speed"
MTG_SUFFIXES = ("_pos", "_neg")  # index 0: the "+" MTG, index 1: the "-" MTG
DIRECTIONS = ("+", "-")


def generalized_force_label(coordinate: str, translational: bool) -> str:
    """``pelvis_tx_force`` for a translation (N), ``knee_angle_r_moment`` for a rotation (N·m)."""
    return coordinate + (FORCE_SUFFIX if translational else MOMENT_SUFFIX)


def mtg_labels(coordinates: tuple[str, ...] | list[str]) -> list[str]:
    """``<c>_pos, <c>_neg`` for each coordinate in turn (the column order of every per-MTG table)."""
    return [c + suffix for c in coordinates for suffix in MTG_SUFFIXES]


# -- defaults -----------------------------------------------------------------------------------

DEFAULT_LOWPASS_HZ = 6.0  # zero-lag Butterworth cutoff for coordinates and loads (0/None: off)
DEFAULT_FILTER_ORDER = 4  # overall order of the zero-lag (forward-backward) filter
GAIT_EVENT_THRESHOLD_N = 20.0  # foot contact: vertical GRF at or above this (lbmsk.report.gait_events)
GAIT_EVENT_MIN_DURATION_S = 0.05  # a contact or flight phase shorter than this is noise

# -- help texts shared by commands (here so that building the parser imports no numpy) ----------

# The lab frame of a marker or force-plate file -> lbmsk's ground (Y up, X forward, Z right; decision 1).
LAB_AXES_HELP = (
    "which lab axis each of ground X, Y (up), Z is, e.g. 'x,y,z' (OpenSim/TRC, Y up) or 'y,z,x' "
    "(a Z-up lab walking along +y: ground X = lab y, ground Y = lab z, ground Z = lab x); a '-' flips an axis"
)

# -- names --------------------------------------------------------------------------------------

SO_SOLVERS = ("exact", "qp", "qp-batched", "dynamic")  # static optimisation (lbmsk.optimisation)
MODEL_LEVELS = ("torque", "active", "activation", "excitation")  # forward dynamics (Eqs. 10-14)
SOLVE_IVP_METHODS = ("RK45", "RK23", "DOP853", "Radau", "BDF", "LSODA")
INTEGRATION_METHODS = ("rk4",) + SOLVE_IVP_METHODS
KERNELS = ("auto", "numba", "numpy")  # MTG evaluation in forward simulation
OUTPUT_FORMATS = ("sto", "csv")

# How the rows of an excitation table are read between their times (issue 25): the header key every
# excitation file carries, and its values. "held_over_preceding_step": row k's excitation is applied
# over (t_(k-1), t_k], the first row repeating the second -- what the dynamic static optimisation's
# Eq. 9 transcription (lbmsk.optimisation.dynamic) and the NMPC's zero-order hold mean, and what
# track's and nmpc's outputs are written as. "linear_interpolation": instantaneous values at the row
# times, linearly interpolated (the frame-by-frame solvers' excitations, and the reading assumed for
# files without the key, except lbmsk so --solver dynamic's, which always were held).
EXCITATION_ROWS_KEY = "excitation_rows"
EXCITATION_ROWS_HELD = "held_over_preceding_step"
EXCITATION_ROWS_INTERPOLATED = "linear_interpolation"
EXCITATION_ROWS = (EXCITATION_ROWS_HELD, EXCITATION_ROWS_INTERPOLATED)
