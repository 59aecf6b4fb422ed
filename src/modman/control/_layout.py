"""The layout of the joint controller's state and parameter arrays, shared by the compiled period
(:mod:`modman.control._kernels`) and the Python that builds and reads them (without numba, so
importing the controller does not import the compiler)."""

from __future__ import annotations

__all__ = [
    "BAD_COMMAND",
    "BAD_MEASUREMENT",
    "MODES",
    "PARAM_ROWS",
    "STATE_ROWS",
]

# rows of the controller's state, (STATE_ROWS, n)
TARGET, PREV_TARGET, REF, REF_V, Q_PREV, VEL, INTEGRAL, DUTY = range(8)
STATE_ROWS = 8
# rows of the controller's parameters, (PARAM_ROWS, n)
LOWER, UPPER, LOWER_MARGIN, UPPER_MARGIN, OVERSPEED, V_MAX, A_MAX, KP, KI, KD, I_LIMIT, BETA, SLEW = range(13)
PARAM_ROWS = 13

MODES = ("idle", "tracking", "hold", "estop", "fault")
"""The controller's modes by their code in the kernels."""
IDLE, TRACKING, HOLD, ESTOP, FAULT = range(5)

BAD_MEASUREMENT = -1
"""Status of a period whose measurement is not finite (nothing is computed)."""
BAD_COMMAND = -2
"""Status of a period whose command is not finite (nothing is computed)."""
