"""The plant family: one python-control model per (Mach, alpha0), with named states and outputs.

The model is the paper's Eqs. (1)-(6): 21 states in the order of Eq. (3),

    x = [h, theta, eta1..eta7, hdot, thetadot, eta1dot..eta7dot, a1, a2, a3]

    A = [[0,   I,   0  ],        A21, A22, A23 per Mach (Tables 3-5, 7-9)
         [A21, A22, A23],        A33 common (Table 6)
         [0,   0,   A33]]        B = 30.619 on a1dot (state 19), one input

with h in inches (up positive), theta in rad (nose up positive), eta_j the
generalized elastic coordinates, a2 the wing deflection (rad, trailing edge
down positive) and a3 its rate. The single input ``delta_cmd`` is the wing
command in rad.

The alpha0 dependence is a documented reconstruction (the paper prints the
model only at alpha0 = 2 deg): ``A(mach, alpha0) = A_paper(mach) + dA`` where
``dA`` touches only the hddot and thetaddot rows. It is the change of the
propulsive derivatives ``D`` in {Z_alpha, M_alpha, Z_eta_j, M_eta_j} given by
the schedule in ``plants/alpha0_schedule.toml``,
``D(alpha0) = D_Table2 * (1 + kappa * (alpha0 - 2 deg))``, entering through
``alpha = theta - hdot / V`` (V in in/s since h is in inches):

    dA[hddot, theta]     = 12 dZ_alpha / m          (in/s^2 per rad; lb -> in/s^2)
    dA[hddot, hdot]      = -12 dZ_alpha / (m V_in)
    dA[hddot, eta_j]     = 12 dZ_eta_j / m
    dA[thetaddot, theta] = dM_alpha / Iyy           (rad/s^2 per rad; ft-lb / slug ft^2)
    dA[thetaddot, hdot]  = -dM_alpha / (Iyy V_in)
    dA[thetaddot, eta_j] = dM_eta_j / Iyy

with m = W / g0 (slug) and Iyy = 3.978e10 lbm in^2 / g0 / 144 (slug ft^2).
The elastic rows are untouched, as in the paper (SRGULL gave no elastic-row
sensitivities), so the elastic eigenvalues barely move.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from collections.abc import Iterator, Sequence

import control as ct
import numpy as np

from robust_hsv.model.data import N_MODES, PlantData, load_plant_data
from robust_hsv.errors import InputError, ScheduleError
from robust_hsv.model.layout import (
    ACTUATOR,
    I_HDDOT,
    I_THETADDOT,
    INPUT_NAME,
    N_STATES,
    POSITIONS,
    RATES,
    STATE_NAMES,
    state_index,
)
from robust_hsv.model.sensors import acceleration_weights, check_station, sensor_names, sensor_rows

__all__ = [
    "STATE_NAMES",
    "INPUT_NAME",
    "plant",
    "plant_matrices",
    "propulsive_increment",
    "propulsive_contribution",
    "output_acceleration_map",
    "family",
    "Family",
    "Member",
    "output_groups",
    "state_index",
]

SURFACE_OUTPUTS = ("wing_pos", "wing_rate")


def _check_alpha0(data: PlantData, alpha0) -> float:
    s = data.schedule
    try:
        if isinstance(alpha0, (bool, np.bool_)):
            raise TypeError  # float(True) is 1.0: a flag where a number of degrees belongs
        a = float(alpha0)
    except (TypeError, ValueError):
        raise ScheduleError(f"alpha0 must be a number of degrees, got {alpha0!r}") from None
    if not np.isfinite(a) or not s.min_deg <= a <= s.max_deg:
        raise ScheduleError(
            f"alpha0={alpha0!r} deg is outside the propulsion schedule [{s.min_deg:g}, {s.max_deg:g}] deg "
            f"({s.path}); the schedule is not extrapolated"
        )
    return a


def propulsive_increment(mach, alpha0, *, data=None) -> np.ndarray:
    """The 21x21 change of A when the propulsion derivatives are relinearized at ``alpha0``.

    Parameters
    ----------
    mach : float
        A Mach number the plant data holds (6 or 10 for the paper).
    alpha0 : float
        Linearization angle of attack, deg, inside the schedule's range.
    data : folder or PlantData, optional

    Returns
    -------
    dA : ndarray, shape (21, 21)
        Nonzero only in the hddot and thetaddot rows; exactly zero at the
        schedule's nominal alpha0 (2 deg).
    """
    pd = load_plant_data(data)
    fc = pd.condition(mach)
    a = _check_alpha0(pd, alpha0)
    if a == pd.schedule.nominal_deg:
        return np.zeros((N_STATES, N_STATES))
    # dD = D_Table2 * (factor - 1): the change of each derivative from its Table 2 value
    return _propulsive_rows(
        pd, fc, pd.schedule.factor(fc.mach, a, "Z") - 1.0, pd.schedule.factor(fc.mach, a, "M") - 1.0
    )


def propulsive_contribution(mach, *, data=None) -> np.ndarray:
    """The 21x21 part of A that Table 2's propulsive derivatives make at the nominal alpha0.

    The same map as :func:`propulsive_increment`, applied to the whole of
    Table 2 (Z_alpha, M_alpha, Z_eta_j, M_eta_j) instead of its change; a
    gain on the propulsive derivatives scales this matrix.
    """
    pd = load_plant_data(data)
    return _propulsive_rows(pd, pd.condition(mach), 1.0, 1.0)


def _propulsive_rows(pd: PlantData, fc, z_fraction: float, m_fraction: float) -> np.ndarray:
    """A-matrix rows hddot and thetaddot of the derivatives D_Table2 times the given fractions."""
    veh = pd.vehicle
    m, iyy = veh.mass_slug, veh.iyy_slug_ft2
    v_in = 12.0 * fc.velocity_ft_s
    sens = fc.sensitivities
    dA = np.zeros((N_STATES, N_STATES))
    dZa, dMa = sens["Z_alpha"] * z_fraction, sens["M_alpha"] * m_fraction
    i_theta, i_hdot = state_index("theta"), state_index("hdot")
    dA[I_HDDOT, i_theta] = 12.0 * dZa / m
    dA[I_HDDOT, i_hdot] = -12.0 * dZa / (m * v_in)
    dA[I_THETADDOT, i_theta] = dMa / iyy
    dA[I_THETADDOT, i_hdot] = -dMa / (iyy * v_in)
    for j in range(1, N_MODES + 1):
        dA[I_HDDOT, state_index(f"eta{j}")] = 12.0 * sens[f"Z_eta{j}"] * z_fraction / m
        dA[I_THETADDOT, state_index(f"eta{j}")] = sens[f"M_eta{j}"] * m_fraction / iyy
    return dA


def plant_matrices(mach, alpha0=2.0, *, data=None):
    """A (21x21) and B (21x1) of the model at (mach, alpha0), as plain arrays.

    At the nominal alpha0 they are the paper's tables exactly.
    """
    pd = load_plant_data(data)
    fc = pd.condition(mach)
    A = np.zeros((N_STATES, N_STATES))
    P, V, U = POSITIONS, RATES, ACTUATOR  # the blocks of Eq. (3) (layout.py)
    A[P, V] = np.eye(V.stop - V.start)
    A[V, P] = fc.a21.values
    A[V, V] = fc.a22.values
    A[V, U] = fc.a23.values
    A[U, U] = pd.a33.values
    dA = propulsive_increment(mach, alpha0, data=pd)
    if np.any(dA):
        A = A + dA
    B = np.zeros((N_STATES, 1))
    B[state_index("a1"), 0] = pd.b19
    return A, B


def _values(name: str, v, *, numbers: bool = True) -> tuple:
    """A sequence (of real numbers) as a tuple; InputError naming the argument otherwise."""
    if isinstance(v, (str, bytes)) or not hasattr(v, "__iter__") or (isinstance(v, np.ndarray) and v.ndim != 1):
        raise InputError(f"{name} must be a sequence of numbers, e.g. [6, 10], got {v!r}")
    out = tuple(v)
    if not numbers:
        return out
    bad = [
        x
        for x in out
        if isinstance(x, bool) or not isinstance(x, (int, float, np.integer, np.floating)) or not np.isfinite(x)
    ]
    if bad:
        raise InputError(f"{name} must hold finite numbers, got {list(out)!r}")
    return out


def _normalize_stations(pd: PlantData, sensor_stations):
    if isinstance(sensor_stations, np.ndarray) and sensor_stations.ndim == 0:
        sensor_stations = sensor_stations.item()
    if sensor_stations is None:
        sensor_stations = (pd.vehicle.default_sensor_station_in,)
    elif np.isscalar(sensor_stations):
        sensor_stations = (sensor_stations,)
    else:
        sensor_stations = _values("sensor_stations", sensor_stations, numbers=False)  # check_station: each
    out = []
    for x in sensor_stations:
        x = check_station(pd, x)
        if x in out:
            raise InputError(f"sensor station {x:g} in is given twice")
        out.append(x)
    return tuple(out)


def plant(mach, alpha0=2.0, *, sensor_stations=None, data=None) -> ct.StateSpace:
    """The 21-state model at (mach, alpha0) as a named ``control.StateSpace``.

    Parameters
    ----------
    mach : float
        Mach number held by the plant data (6 or 10).
    alpha0 : float, default 2.0
        Propulsion linearization angle of attack in deg, within the
        schedule's range (-1..3 deg). At 2 deg A and B are the paper's tables.
    sensor_stations : float or sequence of float, optional
        Fuselage stations (in from the nose) of pitch sensors; default the
        data's ``default_sensor_station_in`` (735 in).
    data : folder or PlantData, optional
        Another data folder with the layout of ``plants/``.

    Returns
    -------
    control.StateSpace
        States ``STATE_NAMES``; input ``delta_cmd`` (rad); outputs, by group
        (see :func:`output_groups`):

        - ``deflections``: ``delta_47`` .. ``delta_1711``, the elastic
          deflections of Eq. (4), in (Table 1 times eta);
        - ``surface``: ``wing_pos`` = a2 (rad) and ``wing_rate`` = a3 (rad/s);
        - ``sensors``: for each station x, ``theta_x<x>`` (rad), ``q_x<x>``
          (rad/s) and ``az_x<x>`` (in/s^2, up positive); see
          :mod:`robust_hsv.model.sensors` for the conventions.

    Raises
    ------
    ScheduleError
        Unknown Mach, or alpha0 outside the schedule.
    PlantDataError
        A malformed data folder.

    Examples
    --------
    >>> import robust_hsv as rh
    >>> G = rh.plant(6)                     # doctest: +SKIP
    >>> G.nstates, G.input_labels           # doctest: +SKIP
    (21, ['delta_cmd'])
    """
    pd = load_plant_data(data)
    A, B = plant_matrices(mach, alpha0, data=pd)
    stations = _normalize_stations(pd, sensor_stations)
    n_defl = len(pd.stations_in)
    C_defl = np.zeros((n_defl, N_STATES))
    C_defl[:, 2 : 2 + N_MODES] = pd.mode_shapes.values
    C_surf = np.zeros((2, N_STATES))
    C_surf[0, state_index("a2")] = 1.0
    C_surf[1, state_index("a3")] = 1.0
    Cs, Ds, names = [C_defl, C_surf], [np.zeros((n_defl, 1)), np.zeros((2, 1))], []
    names += [f"delta_{s:g}" for s in pd.stations_in] + list(SURFACE_OUTPUTS)
    for x in stations:
        c, d = sensor_rows(pd, A, B, x)
        Cs.append(c)
        Ds.append(d)
        names += list(sensor_names(x))
    fc = pd.condition(mach)
    return ct.ss(
        A,
        B,
        np.vstack(Cs),
        np.vstack(Ds),
        states=list(STATE_NAMES),
        inputs=[INPUT_NAME],
        outputs=names,
        name=f"hsv_M{fc.mach:g}_a{float(alpha0):g}".replace(".", "p").replace("-", "m"),
    )


def output_acceleration_map(sys, *, data=None) -> np.ndarray:
    """The matrix ``J`` (ny x 21) with ``C = C_const + J A`` and ``D = D_const + J B`` for a plant's outputs.

    Only the normal-acceleration outputs ``az_x<x>`` depend on A and B; their
    rows of J are :func:`robust_hsv.model.sensors.acceleration_weights`. Anything that
    perturbs A or B (the uncertainty layer) perturbs C and D through J.
    """
    pd = load_plant_data(data)
    J = np.zeros((sys.noutputs, N_STATES))
    for i, name in enumerate(sys.output_labels):
        m = re.match(r"^az_x(\d+(?:p\d+)?)$", name)
        if m:
            J[i] = acceleration_weights(pd, float(m.group(1).replace("p", ".")))
    return J


_GROUP_PATTERNS = {
    "deflections": re.compile(r"^delta_\d+(\.\d+)?$"),
    "surface": re.compile(r"^wing_(pos|rate)$"),
    "sensors": re.compile(r"^(theta|q|az)_x\d+(p\d+)?$"),
}


def output_groups(sys) -> dict:
    """The named output groups of a plant model: ``{'deflections': [...], 'surface': [...], 'sensors': [...]}``.

    Groups are recognized by output name, so they survive python-control's
    interconnections and indexing.
    """
    labels = list(sys.output_labels)
    return {g: [n for n in labels if p.match(n)] for g, p in _GROUP_PATTERNS.items()}


@dataclass(frozen=True)
class Member:
    """One family member: the model at (mach, alpha0_deg), and the identity of the plant data it came from."""

    mach: float
    alpha0: float
    sys: ct.StateSpace
    data_identity: str = ""

    @property
    def name(self) -> str:
        return f"M{self.mach:g} a0={self.alpha0:+g}"

    @property
    def A(self) -> np.ndarray:
        return self.sys.A

    @property
    def B(self) -> np.ndarray:
        return self.sys.B

    @property
    def C(self) -> np.ndarray:
        return self.sys.C

    @property
    def D(self) -> np.ndarray:
        return self.sys.D


class Family(Sequence):
    """An ordered set of plant models, one per (mach, alpha0); iterable and indexable.

    Attributes
    ----------
    members : tuple of Member
    data : PlantData
    sensor_stations : tuple of float
    """

    def __init__(self, members, data: PlantData, sensor_stations):
        self.members = tuple(members)
        self.data = data
        self.sensor_stations = tuple(sensor_stations)

    def __len__(self) -> int:
        return len(self.members)

    def __getitem__(self, i):
        return self.members[i]

    def __iter__(self) -> Iterator[Member]:
        return iter(self.members)

    def __repr__(self) -> str:
        return f"Family({len(self)} members: Mach {self.machs}, alpha0 {self.alpha0s} deg)"

    @property
    def machs(self) -> tuple:
        return tuple(sorted({m.mach for m in self.members}))

    @property
    def alpha0s(self) -> tuple:
        return tuple(sorted({m.alpha0 for m in self.members}))

    def at(self, mach, alpha0=None) -> Member:
        """The member at (mach, alpha0); a ValueError lists the members held."""
        ok = all(
            isinstance(v, (int, float, np.integer, np.floating)) and not isinstance(v, bool) for v in (mach, alpha0)
        )
        if not ok:
            raise InputError(
                f"Family.at(mach, alpha0) takes a Mach number and an alpha0 in deg, got "
                f"at({mach!r}, {alpha0!r}); the family holds {[x.name for x in self.members]}"
            )
        for m in self.members:
            if m.mach == float(mach) and m.alpha0 == float(alpha0):
                return m
        raise InputError(
            f"no member at Mach {mach}, alpha0 {alpha0}; the family holds {[x.name for x in self.members]}"
        )

    def select(self, machs=None, alpha0s=None) -> Family:
        """The sub-family at the given Mach numbers and/or alpha0 values."""
        keep = [
            m
            for m in self.members
            if (machs is None or m.mach in {float(x) for x in machs})
            and (alpha0s is None or m.alpha0 in {float(x) for x in alpha0s})
        ]
        if not keep:
            raise InputError(f"no member matches machs={machs}, alpha0s={alpha0s}; the family is {self!r}")
        return Family(keep, self.data, self.sensor_stations)

    def stack(self, which: str = "A") -> np.ndarray:
        """The members' ``A``, ``B``, ``C`` or ``D`` matrices stacked: shape (len, ...)."""
        if which not in ("A", "B", "C", "D"):
            raise InputError(f"which must be 'A', 'B', 'C' or 'D', got {which!r}")
        return np.stack([getattr(m, which) for m in self.members])


def family(machs=None, alpha0s=None, *, sensor_stations=None, data=None) -> Family:
    """The plant family: one model per (mach, alpha0).

    Parameters
    ----------
    machs : sequence of float, optional
        Default: every Mach in the data (6, 10).
    alpha0s : sequence of float, optional
        Default: the schedule's grid (-1, 0, 1, 2, 3 deg).
    sensor_stations, data
        As for :func:`plant`.

    Returns
    -------
    Family
        Members ordered by Mach, then alpha0.
    """
    pd = load_plant_data(data)
    machs = pd.machs if machs is None else _values("machs", machs)
    alpha0s = pd.schedule.grid_deg if alpha0s is None else _values("alpha0s", alpha0s)
    if not machs or not alpha0s:
        raise InputError("machs and alpha0s must each hold at least one value")
    for m in machs:
        pd.condition(m)
    for a in alpha0s:
        _check_alpha0(pd, a)
    if len(set(map(float, machs))) != len(machs) or len(set(map(float, alpha0s))) != len(alpha0s):
        raise InputError(f"machs {list(machs)} and alpha0s {list(alpha0s)} must not repeat a value")
    stations = _normalize_stations(pd, sensor_stations)
    members = [
        Member(float(m), float(a), plant(m, a, sensor_stations=stations, data=pd), pd.identity)
        for m in sorted(map(float, machs))
        for a in sorted(map(float, alpha0s))
    ]
    return Family(members, pd, stations)
