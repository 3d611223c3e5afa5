"""Sensor outputs at a fuselage station: mode-shape interpolation, local slope and acceleration.

Conventions (the paper's, Eqs. (2)-(4) and Table 1):

- ``x`` is the fuselage station in inches from the nose, aft positive.
- ``phi_j(x)`` is the upward deflection (in) per unit generalized coordinate
  ``eta_j``; it is known at the 13 stations of Eq. (4) and interpolated
  between them by a not-a-knot cubic spline (C2-smooth, exact on cubics).
  The slope ``phi_j'(x)`` is the spline's derivative, in rad per unit eta_j.
  No extrapolation: a station outside [47, 1711] in raises.
- Total upward displacement of the centreline at ``x``:
  ``z(x) = h + (x_cg - x) * theta + sum_j phi_j(x) eta_j`` (in), with ``x_cg``
  the assumed station of the rigid-body reference point (``plants/plant.toml``).
- Nose-up local rotation seen by a sensor at ``x``: ``-dz/dx``, that is
  ``theta_x = theta - sum_j phi_j'(x) eta_j`` (rad), and its rate
  ``q_x = thetadot - sum_j phi_j'(x) etadot_j`` (rad/s).
- Normal acceleration at ``x``, up positive, in in/s^2:
  ``az_x = hddot + (x_cg - x) * thetaddot + sum_j phi_j(x) etaddot_j``,
  formed from the hddot, thetaddot and etaddot rows of A and B.
"""

from __future__ import annotations

import numpy as np
from scipy.interpolate import CubicSpline

from robust_hsv.model.layout import ETA, ETA_DOT, N_STATES, state_index
from robust_hsv.model.data import PlantData
from robust_hsv.errors import InputError

__all__ = ["mode_shape_at", "mode_slope_at", "sensor_rows", "sensor_names", "check_station", "acceleration_weights"]


def check_station(data: PlantData, station_in) -> float:
    """Return ``station_in`` as a float, or raise naming the allowed range."""
    try:
        if isinstance(station_in, (bool, np.bool_)):
            raise TypeError
        x = float(station_in)
    except (TypeError, ValueError):
        raise InputError(f"station must be a number of inches from the nose, got {station_in!r}") from None
    lo, hi = float(data.stations_in[0]), float(data.stations_in[-1])
    if not np.isfinite(x) or not lo <= x <= hi:
        raise InputError(
            f"station {station_in!r} in is outside the mode-shape data [{lo:g}, {hi:g}] in "
            "(Table 1 stations); the mode shapes are not extrapolated"
        )
    return x


def _spline(data: PlantData) -> CubicSpline:
    return CubicSpline(data.stations_in, data.mode_shapes.values, axis=0, bc_type="not-a-knot")


def mode_shape_at(data: PlantData, station_in) -> np.ndarray:
    """Upward deflection per unit eta_j at ``station_in``: shape (7,), inches per unit eta."""
    return _spline(data)(check_station(data, station_in))


def mode_slope_at(data: PlantData, station_in) -> np.ndarray:
    """Slope d(phi_j)/dx at ``station_in``: shape (7,), rad per unit eta (x in inches)."""
    return _spline(data).derivative()(check_station(data, station_in))


def sensor_names(station_in: float) -> tuple:
    """Output names of the three sensors at a station: attitude, rate, normal acceleration.

    The station is written in inches with 'p' for a decimal point (python-control
    reserves '.' in signal paths): 735 -> ``theta_x735``, 735.5 -> ``theta_x735p5``.
    The digits are the shortest that give the station back exactly, so two
    different stations never share a name (735.0004 -> ``theta_x735p0004``).
    """
    tag = "x" + np.format_float_positional(float(station_in), trim="-").replace(".", "p")
    return (f"theta_{tag}", f"q_{tag}", f"az_{tag}")


def acceleration_weights(data: PlantData, station_in) -> np.ndarray:
    """Weights ``w`` (21,) with ``az_x = w @ xdot``: hdot + (x_cg - x) thetadot + sum phi_j(x) etadot_j rows.

    The normal-acceleration output is ``w @ A`` (C row) and ``w @ B`` (D row),
    so any change of A or B changes it through the same ``w``.
    """
    x = check_station(data, station_in)
    w = np.zeros(N_STATES)
    w[state_index("hdot")] = 1.0
    w[state_index("thetadot")] = data.vehicle.cg_station_in - x
    w[ETA_DOT] = mode_shape_at(data, x)
    return w


def sensor_rows(data: PlantData, A: np.ndarray, B: np.ndarray, station_in):
    """C and D rows of the pitch sensors at ``station_in``.

    Parameters
    ----------
    data : PlantData
    A, B : ndarray
        The 21-state model (state order of Eq. (3)).
    station_in : float

    Returns
    -------
    C : ndarray, shape (3, 21)
        Rows for ``theta_x`` (rad), ``q_x`` (rad/s), ``az_x`` (in/s^2, up positive).
    D : ndarray, shape (3, nu)
    """
    x = check_station(data, station_in)
    dphi = mode_slope_at(data, x)
    n = A.shape[0]
    C = np.zeros((3, n))
    D = np.zeros((3, B.shape[1]))
    C[0, state_index("theta")] = 1.0
    C[0, ETA] = -dphi
    C[1, state_index("thetadot")] = 1.0
    C[1, ETA_DOT] = -dphi
    # az is a combination of the acceleration rows (the derivatives of hdot, thetadot, etadot)
    acc = acceleration_weights(data, x)
    C[2] = acc @ A
    D[2] = acc @ B
    return C, D
