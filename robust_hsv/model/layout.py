"""The state layout of the paper's Eq. (3): names, blocks and slices of the 21-state model, in one place.

    x = [h, theta, eta1..eta7, hdot, thetadot, eta1dot..eta7dot, a1, a2, a3]
         \\ positions (9) ------/ \\ rates (9) --------------------/ \\ actuator /

Everything that needs a state's index asks here (``state_index('a2')``,
``ETA``, ``ACTUATOR``), so the layout is written down once.
"""

from __future__ import annotations

from robust_hsv.model.data import N_MODES
from robust_hsv.errors import InputError

__all__ = [
    "STATE_NAMES",
    "N_STATES",
    "INPUT_NAME",
    "state_index",
    "POSITIONS",
    "RATES",
    "ETA",
    "ETA_DOT",
    "ACTUATOR",
    "I_HDDOT",
    "I_THETADDOT",
]

STATE_NAMES = tuple(
    ["h", "theta"]
    + [f"eta{j}" for j in range(1, N_MODES + 1)]
    + ["hdot", "thetadot"]
    + [f"eta{j}dot" for j in range(1, N_MODES + 1)]
    + ["a1", "a2", "a3"]
)
N_STATES = len(STATE_NAMES)
INPUT_NAME = "delta_cmd"

POSITIONS = slice(0, 2 + N_MODES)  # h, theta, eta1..eta7
RATES = slice(2 + N_MODES, 4 + 2 * N_MODES)  # hdot, thetadot, eta1dot..eta7dot
ETA = slice(2, 2 + N_MODES)  # eta1..eta7
ETA_DOT = slice(4 + N_MODES, 4 + 2 * N_MODES)  # eta1dot..eta7dot
ACTUATOR = slice(4 + 2 * N_MODES, 7 + 2 * N_MODES)  # a1, a2, a3
I_HDDOT, I_THETADDOT = RATES.start, RATES.start + 1  # rows of A holding the rigid-body accelerations


def state_index(name: str) -> int:
    """Index of a state of the 21-state model by name (Eq. (3) order)."""
    try:
        return STATE_NAMES.index(name)
    except ValueError:
        raise InputError(f"unknown state {name!r}; the states are {', '.join(STATE_NAMES)}") from None
