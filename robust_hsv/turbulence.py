"""Vertical turbulence through the model: the gust input, the Dryden filter, and RMS responses by Lyapunov equations.

The gust input
--------------
The aerodynamic and propulsive forces see the vehicle's velocity relative
to the air. A vertical gust ``w_g`` (up positive) changes the relative
plunge rate from ``hdot`` to ``hdot - w_g`` and so the angle of attack
``alpha = theta - (hdot - w_g) / V`` by ``+w_g / V``; it therefore enters every
acceleration row (hddot, thetaddot, eta_j ddot) through the coefficient that
``hdot`` has there, with the opposite sign::

    b_g = -A[rows hddot..eta7ddot, hdot] * 12      (per ft/s of w_g)

The factor 12 is the unit: ``h`` is in inches, so ``hdot`` in in/s, and
``w_g`` is given **in ft/s** (the unit of the turbulence standards). The
kinematic and actuator rows get nothing. The hdot column already holds the
1/V (it is ``-(alpha derivative) / V`` for the part that comes from alpha),
so no separate V appears.

Cross-check (measured, see NOTES.md): ``b_g`` against ``A[:, theta] / V``
(the alpha derivative read from the theta column): at Mach 10 the rigid rows
agree within 1 % (0.996 hddot, 0.993 thetaddot); at Mach 6 the hdot column is
about 20 % larger than the theta column implies (ratio 1.20 hddot, 1.39
thetaddot, 1.13-1.24 on the elastic rows). The paper does not say why; the
gust uses the hdot column, which is what the relative velocity enters through.

Dryden turbulence
-----------------
MIL-F-8785C's vertical spectrum, ``Phi_w(omega) = sigma^2 L/(pi V) (1 + 3 (L omega/V)^2) / (1 + (L omega/V)^2)^2``
(one-sided, so that its integral over ``omega >= 0`` is ``sigma^2``), is made by the filter ::

    H_w(s) = sigma sqrt(T) (1 + sqrt(3) T s) / (1 + T s)^2,     T = L / V,

driven by white noise of unit intensity (``E[n(t) n(t + tau)] = delta(tau)``): the
filter output's variance is exactly ``sigma^2``. Intensity and scale length
default to ``plants/turbulence.toml`` (MIL-F-8785C Fig. 7 at each flight
condition's altitude, L = 1750 ft).

RMS responses
-------------
With the closed loop ``x' = A x + B n``, ``z = C x`` (strictly proper, since the
Dryden filter is) the steady covariance solves ``A P + P A' + B B' = 0`` and
``rms(z_i) = sqrt((C P C')_ii)``: exact, no simulation. The Lyapunov equation is
solved in balanced coordinates (the entries span 1e-10 to 2e7) and its
residual is reported. The open loop is unstable (the pitch mode, the slow
roots): its RMS does not exist. :func:`rms_response` also gives the RMS of
the open loop's **stable part** (its stable invariant subspace, split off by an
ordered Schur form), which holds the elastic modes: the ratio closed / open
says what the controller does to the structure's response.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import control as ct
import numpy as np
import scipy.linalg

from .errors import InputError
from .layout import N_STATES, RATES, state_index

__all__ = ["GUST_INPUT", "NOISE_INPUT", "gust_column", "gust_plant", "Dryden", "dryden", "TurbulenceData",
           "load_turbulence_data", "lyapunov_covariance", "stable_part", "RMSResult", "rms_response",
           "rms_outputs", "gust_open_loop", "gust_closed_loop"]

GUST_INPUT = "w_g"        # vertical gust velocity, ft/s, up positive
NOISE_INPUT = "n_w"       # unit-intensity white noise driving the Dryden filter
FT_TO_IN = 12.0


def gust_column(A) -> np.ndarray:
    """The 21-vector ``b_g`` with ``x' = A x + B u + b_g w_g``, ``w_g`` in ft/s (up positive).

    ``b_g = -12 A[:, hdot]`` on the acceleration rows (hddot, thetaddot, eta_j ddot), zero elsewhere: the forces
    depend on ``hdot - w_g``. See the module docstring.
    """
    A = np.asarray(A, dtype=float)
    if A.shape != (N_STATES, N_STATES):
        raise InputError(f"gust_column needs the 21x21 A of the paper's model, got shape {A.shape}")
    b = np.zeros(N_STATES)
    b[RATES] = -FT_TO_IN * A[RATES, state_index("hdot")]
    return b


def gust_plant(sys: ct.StateSpace, *, data=None) -> ct.StateSpace:
    """The plant with a second input ``w_g`` (ft/s): inputs ``[delta_cmd, w_g]``, the same states and outputs.

    The normal-acceleration outputs ``az_x<x>`` see the gust directly (their D on ``w_g`` is the acceleration
    weights times ``b_g``); every other output only through the states.
    """
    from .plant import output_acceleration_map

    if not isinstance(sys, ct.StateSpace) or sys.nstates != N_STATES or sys.ninputs != 1:
        raise InputError("gust_plant needs one of the workbench's 21-state plants (robust_hsv.plant(...)), "
                         f"got {type(sys).__name__} with {getattr(sys, 'nstates', '?')} states")
    bg = gust_column(sys.A)
    J = output_acceleration_map(sys, data=data)
    return ct.ss(sys.A, np.column_stack([sys.B, bg]), sys.C, np.column_stack([sys.D, J @ bg]),
                 states=list(sys.state_labels), inputs=list(sys.input_labels) + [GUST_INPUT],
                 outputs=list(sys.output_labels), name=f"{sys.name}_gust")


@dataclass(frozen=True)
class Dryden:
    """Dryden vertical turbulence at one flight condition.

    Attributes
    ----------
    sigma_ft_s : float
        RMS vertical gust velocity (ft/s).
    scale_length_ft : float
        L_w (ft).
    velocity_ft_s : float
        Airspeed V (ft/s), relative to the air mass.
    description : str
        Where the numbers came from.
    """

    sigma_ft_s: float
    scale_length_ft: float
    velocity_ft_s: float
    description: str = ""

    def __post_init__(self):
        for k in ("sigma_ft_s", "scale_length_ft", "velocity_ft_s"):
            v = getattr(self, k)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v < 0 \
                    or (v == 0 and k != "sigma_ft_s"):
                raise InputError(f"Dryden {k} must be a {'non-negative' if k == 'sigma_ft_s' else 'positive'} "
                                 f"number, got {v!r}")

    @property
    def time_constant_s(self) -> float:
        """T = L / V (s)."""
        return self.scale_length_ft / self.velocity_ft_s

    def filter(self) -> ct.StateSpace:
        """The shaping filter from unit-intensity white noise ``n_w`` to ``w_g`` (ft/s): strictly proper, 2 states."""
        T = self.time_constant_s
        k = self.sigma_ft_s * math.sqrt(T)
        # (1 + sqrt3 T s) / (1 + T s)^2 = (sqrt3/T s + 1/T^2) / (s^2 + 2/T s + 1/T^2), controllable form
        A = np.array([[0.0, 1.0], [-1.0 / T ** 2, -2.0 / T]])
        B = np.array([[0.0], [1.0]])
        C = k * np.array([[1.0 / T ** 2, math.sqrt(3.0) / T]])
        return ct.ss(A, B, C, np.zeros((1, 1)), states=["dryden_1", "dryden_2"], inputs=[NOISE_INPUT],
                     outputs=[GUST_INPUT], name="dryden_w")

    def psd(self, omega) -> np.ndarray:
        """MIL-F-8785C's one-sided vertical PSD (ft^2/s^2 per rad/s) at ``omega`` (rad/s)."""
        om = np.asarray(omega, dtype=float)
        L, V = self.scale_length_ft, self.velocity_ft_s
        x = (L * om / V) ** 2
        return self.sigma_ft_s ** 2 * L / (math.pi * V) * (1 + 3 * x) / (1 + x) ** 2


@dataclass(frozen=True)
class TurbulenceData:
    """The turbulence defaults: scale length, default probability of exceedance, MIL-F-8785C Fig. 7."""

    path: Path
    scale_length_ft: float
    probability: float
    altitude_ft: tuple
    curves: dict            # probability -> tuple of sigma (ft/s) at altitude_ft

    def sigma(self, altitude_ft: float, probability: float | None = None) -> tuple:
        """(sigma_w in ft/s, how it was read) at ``altitude_ft`` for a probability of exceedance."""
        p = self.probability if probability is None else probability
        match = [q for q in self.curves if math.isclose(q, p, rel_tol=1e-9)]
        if not match:
            raise InputError(f"probability of exceedance {p!r} is not a curve of {self.path}; it has "
                             f"{sorted(self.curves)}")
        s = self.curves[match[0]]
        alt = np.array(self.altitude_ft)
        if altitude_ft > alt[-1]:
            return float(s[-1]), (f"{self.path.name}: {p:g} curve held at its last altitude "
                                  f"{alt[-1]:,.0f} ft (asked {altitude_ft:,.0f} ft)")
        return float(np.interp(altitude_ft, alt, s)), f"{self.path.name}: {p:g} curve at {altitude_ft:,.0f} ft"


def load_turbulence_data(data=None) -> TurbulenceData:
    """Read ``turbulence.toml`` beside the plant data's ``plant.toml``; PlantDataError naming the file otherwise."""
    from .data import table_number, read_toml, load_plant_data
    from .errors import PlantDataError

    pd = load_plant_data(data)
    path = Path(pd.folder) / "turbulence.toml"
    t = read_toml(path, "turbulence")
    if t.get("schema") != 1:
        raise PlantDataError(path, "turbulence", f"schema = 1 expected, got {t.get('schema')!r}")
    dr = t.get("dryden")
    if not isinstance(dr, dict):
        raise PlantDataError(path, "dryden", "section [dryden] is missing")
    L = table_number(dr, "scale_length_ft", path, "dryden")
    p = table_number(dr, "probability_of_exceedance", path, "dryden")
    it = t.get("intensity")
    if not isinstance(it, dict):
        raise PlantDataError(path, "intensity", "section [intensity] is missing")
    alt = it.get("altitude_ft")
    if (not isinstance(alt, list) or len(alt) < 2 or not all(isinstance(a, (int, float)) for a in alt)
            or any(b <= a for a, b in zip(alt, alt[1:]))):
        raise PlantDataError(path, "intensity", f"altitude_ft must be increasing numbers, got {alt!r}")
    curves = {}
    for c in it.get("curve", []):
        q = table_number(c, "probability", path, "intensity.curve")
        s = c.get("sigma_ft_s")
        if (not isinstance(s, list) or len(s) != len(alt) or not all(isinstance(v, (int, float)) for v in s)
                or any(v < 0 for v in s)):
            raise PlantDataError(path, "intensity.curve", f"probability {q:g}: sigma_ft_s must be {len(alt)} numbers "
                                                          f">= 0, got {s!r}")
        if q in curves:
            raise PlantDataError(path, "intensity.curve", f"probability {q:g} is given twice")
        curves[q] = tuple(float(v) for v in s)
    if L <= 0 or not any(math.isclose(q, p) for q in curves):
        raise PlantDataError(path, "dryden", f"scale_length_ft must be positive and probability_of_exceedance one of "
                                             f"the curves {sorted(curves)}, got {L}, {p}")
    return TurbulenceData(path, L, p, tuple(float(a) for a in alt), curves)


def dryden(mach, *, sigma_ft_s=None, scale_length_ft=None, probability=None, data=None) -> Dryden:
    """The Dryden model at a flight condition: its altitude and airspeed from the plant data, the rest defaulted.

    ``sigma_ft_s`` and ``scale_length_ft`` override the defaults of ``turbulence.toml``; ``probability`` picks
    another curve of MIL-F-8785C Fig. 7.
    """
    from .data import load_plant_data

    pd = load_plant_data(data)
    fc = pd.condition(mach)
    why = []
    if sigma_ft_s is None or scale_length_ft is None:
        td = load_turbulence_data(pd)
        if sigma_ft_s is None:
            sigma_ft_s, how = td.sigma(fc.altitude_ft, probability)
            why.append(f"sigma_w {sigma_ft_s:g} ft/s ({how})")
        if scale_length_ft is None:
            scale_length_ft = td.scale_length_ft
            why.append(f"L_w {scale_length_ft:g} ft (MIL-F-8785C, above 2000 ft)")
    return Dryden(float(sigma_ft_s), float(scale_length_ft), float(fc.velocity_ft_s),
                  f"Mach {fc.mach:g}, {fc.altitude_ft:,.0f} ft, V {fc.velocity_ft_s:g} ft/s; " + "; ".join(why))


# ----------------------------------------------------------------------------- Lyapunov

def lyapunov_covariance(A, B) -> tuple:
    """The steady state covariance P of ``x' = A x + B n`` (n unit-intensity white noise), and its residual.

    Solves ``A P + P A' + B B' = 0`` after a diagonal balancing of A (entries span many decades here);
    the residual is ``||A P + P A' + B B'|| / ||B B'||`` in the balanced coordinates.

    Raises
    ------
    InputError
        If A is not Hurwitz (no steady state: the RMS does not exist).
    """
    from .scaling import balancing_scaling

    A = np.asarray(A, dtype=float)
    B = np.asarray(B, dtype=float)
    absc = float(np.linalg.eigvals(A).real.max())
    if not absc < 0:
        raise InputError(f"the system is not stable (spectral abscissa {absc:+.3g} 1/s): no steady-state RMS; "
                         "close the loop first, or take the open loop's stable part (stable_part)")
    S = balancing_scaling([A])
    d = S.d
    As, Bs = S.state_matrices(A, B)
    Q = Bs @ Bs.T
    Ps = scipy.linalg.solve_continuous_lyapunov(As, -Q)
    Ps = (Ps + Ps.T) / 2
    resid = float(np.linalg.norm(As @ Ps + Ps @ As.T + Q) / max(np.linalg.norm(Q), 1e-300))
    return Ps * np.outer(d, d), resid


def stable_part(A, B, C) -> tuple:
    """(A_s, B_s, C_s): the system restricted to the stable invariant subspace of A (ordered real Schur form).

    With ``A = U [[T11, T12], [0, T22]] U'`` (T11 holding the stable eigenvalues) and X solving
    ``T11 X - X T22 = -T12``, the coordinates ``U' x = [[I, X], [0, I]] v`` decouple the two parts; the stable
    one is ``v1' = T11 v1 + (B1 - X B2) n``, seen through ``C U_1`` (``B1, B2`` the rows of ``U' B``). This is the
    additive stable/antistable split ``G = G_s + G_u``; returned is ``G_s``.
    """
    A = np.asarray(A, dtype=float)
    T, U, k = scipy.linalg.schur(A, output="real", sort="lhp")
    if k == 0:
        raise InputError("the system has no stable part (every eigenvalue in the right half-plane)")
    if k == A.shape[0]:
        return A, np.asarray(B, dtype=float), np.asarray(C, dtype=float)
    T11, T12, T22 = T[:k, :k], T[:k, k:], T[k:, k:]
    X = scipy.linalg.solve_sylvester(T11, -T22, -T12)   # T11 X - X T22 = -T12
    Bt = U.T @ B
    Ct = C @ U
    return T11, Bt[:k] - X @ Bt[k:], Ct[:, :k]


# ----------------------------------------------------------------------------- RMS

def rms_outputs(sys: ct.StateSpace, *, data=None) -> list:
    """The outputs whose RMS is reported: the 13 deflections, wing position and rate, theta and az at every sensor
    station and at the cg station (``theta_cg``, ``az_cg``, local values there, elastic part included)."""
    from .plant import output_groups

    g = output_groups(sys)
    sens = [n for n in g["sensors"] if n.startswith(("theta_", "az_"))]
    return g["deflections"] + g["surface"] + sens + ["theta_cg", "az_cg"]


@dataclass(frozen=True)
class RMSResult:
    """RMS responses of one member to Dryden turbulence.

    Attributes
    ----------
    rms : dict
        Output name -> RMS, in the output's unit: deflections ``delta_<x>`` in inches, ``wing_pos`` rad,
        ``wing_rate`` rad/s, ``theta_*`` rad, ``az_*`` in/s^2.
    open_loop : dict
        The same for the open loop's stable part (None for a name where that is not defined).
    dryden : Dryden
    residual : float
        Relative residual of the closed loop's Lyapunov equation.
    stable : bool
        False when the closed loop is unstable (then every RMS is inf).
    """

    rms: dict
    open_loop: dict
    dryden: Dryden
    residual: float
    stable: bool = True
    stations_in: tuple = field(default=(), repr=False)

    def ratio(self, name: str) -> float:
        """Closed-loop RMS over the open loop's stable part for one output."""
        o = self.open_loop.get(name)
        return self.rms[name] / o if o else float("nan")

    @property
    def deflections(self) -> np.ndarray:
        """RMS deflection (in) at the 13 stations of Eq. (4), in station order."""
        return np.array([self.rms[f"delta_{s:g}"] for s in self.stations_in])

    @property
    def open_loop_deflections(self) -> np.ndarray:
        return np.array([self.open_loop[f"delta_{s:g}"] for s in self.stations_in])

    @property
    def worst_deflection(self) -> tuple:
        """(RMS deflection in inches, station in inches) of the largest."""
        d = self.deflections
        i = int(np.argmax(d))
        return float(d[i]), float(self.stations_in[i])


def _output_rows(sys, names, data):
    """C (and D on delta_cmd, w_g) rows of ``names`` for the gust plant, with theta_cg / az_cg built here."""
    from .data import load_plant_data
    from .sensors import sensor_rows

    pd = load_plant_data(data)
    G = gust_plant(sys, data=pd)
    rows_C, rows_D = [], []
    for n in names:
        if n in ("theta_cg", "az_cg"):
            c, d = sensor_rows(pd, G.A, G.B, pd.vehicle.cg_station_in)
            k = 0 if n == "theta_cg" else 2
            rows_C.append(c[k])
            rows_D.append(d[k])
        elif n in G.output_index:
            k = G.output_index[n]
            rows_C.append(G.C[k])
            rows_D.append(G.D[k])
        else:
            raise InputError(f"no output {n!r} in {sys.name}; it has {list(sys.output_labels)}")
    return G, np.array(rows_C), np.array(rows_D)


def _generalized(sys, turbulence, names, pd):
    """States [plant, dryden]; w = n_w, u = delta_cmd; z = the named outputs.

    Returns (G, F, A, Bw, Bu, Cz, Dzu): the gust plant, the Dryden filter and the generalized plant's matrices."""
    G, Cz, Dz = _output_rows(sys, names, pd)
    F = turbulence.filter()
    n, nf = G.nstates, F.nstates
    A = np.block([[G.A, G.B[:, 1:2] @ F.C], [np.zeros((nf, n)), F.A]])
    Bw = np.vstack([np.zeros((n, 1)), F.B])
    Bu = np.vstack([G.B[:, 0:1], np.zeros((nf, 1))])
    return G, F, A, Bw, Bu, np.hstack([Cz, Dz[:, 1:2] @ F.C]), Dz[:, 0:1]


def gust_open_loop(sys: ct.StateSpace, turbulence: Dryden, *, outputs=None, data=None) -> ct.StateSpace:
    """The open loop driven by the Dryden filter's white noise: input ``n_w``, the named outputs.

    States: the plant's 21, then the filter's 2. Unstable (the pitch mode): take :func:`stable_part` of it
    for a spectrum or an RMS (the Dryden filter is strictly proper, so D = 0).
    """
    from .data import load_plant_data

    pd = load_plant_data(data)
    names = list(outputs) if outputs is not None else rms_outputs(sys, data=pd)
    _, _, A, Bw, _, Cz, _ = _generalized(sys, turbulence, names, pd)
    return ct.ss(A, Bw, Cz, np.zeros((Cz.shape[0], 1)), inputs=[NOISE_INPUT], outputs=names)


def gust_closed_loop(sys: ct.StateSpace, controller: ct.StateSpace, turbulence: Dryden, *, outputs=None,
                     data=None) -> ct.StateSpace:
    """The closed loop driven by the Dryden filter's white noise: input ``n_w``, the named outputs.

    States: the plant's 21, the filter's 2, then the controller's. The measurements see the gust as the plant's
    outputs do (an accelerometer directly, through its D on ``w_g``). Simulate it with
    ``control.forced_response``, or take its covariance with :func:`lyapunov_covariance`.
    """
    from .data import load_plant_data

    pd = load_plant_data(data)
    names = list(outputs) if outputs is not None else rms_outputs(sys, data=pd)
    return _close(sys, controller, _generalized(sys, turbulence, names, pd), names)


def _close(sys, controller, gen, names) -> ct.StateSpace:
    """Close the generalized plant ``gen`` (from :func:`_generalized`) with the controller."""
    from .interconnection import lower_lft
    from .loops import measurement_matrices

    G, F, A, Bw, Bu, Cz, Dzu = gen
    Cy, Dy = measurement_matrices(sys, list(controller.input_labels))   # the measured signals on (x, delta_cmd)
    Jy = np.array([[G.D[G.output_index[s], 1] if s in G.output_index else 0.0] for s in controller.input_labels])
    Cy_ = np.hstack([Cy, Jy @ F.C])
    Acl, Bcl, Ccl, Dcl = lower_lft(A, Bw, Bu, Cz, Cy_, np.zeros((len(names), 1)), Dzu,
                                   np.zeros((Cy_.shape[0], 1)), Dy, controller.A, controller.B, controller.C,
                                   controller.D)
    states = list(sys.state_labels) + list(F.state_labels) + [f"K_{k}" for k in controller.state_labels]
    return ct.ss(Acl, Bcl, Ccl, Dcl, states=states[:Acl.shape[0]], inputs=[NOISE_INPUT], outputs=names,
                 name=f"{sys.name}_gust_cl")


def _rms(C, P):
    return np.sqrt(np.maximum(np.diag(C @ P @ C.T), 0.0))


def rms_response(sys: ct.StateSpace, controller: ct.StateSpace | None = None, *, turbulence: Dryden | None = None,
                 mach=None, outputs=None, data=None) -> RMSResult:
    """RMS responses of a plant (open loop: its stable part) or its closed loop to Dryden vertical turbulence.

    Parameters
    ----------
    sys : control.StateSpace
        A family member's plant (``member.sys``), with the sensor outputs the controller measures.
    controller : control.StateSpace, optional
        The design's controller (inputs: plant states or outputs by name; output ``delta_cmd``). None: open loop.
    turbulence : Dryden, optional
        Default :func:`dryden` at ``mach``.
    outputs : list of str, optional
        Default :func:`rms_outputs`.

    Returns
    -------
    RMSResult
        Closed loop unstable: every RMS inf and ``stable`` False.
    """
    from .data import load_plant_data

    pd = load_plant_data(data)
    if turbulence is None:
        if mach is None:
            raise InputError("rms_response needs turbulence=Dryden(...) or the flight condition's mach=")
        turbulence = dryden(mach, data=pd)
    names = list(outputs) if outputs is not None else rms_outputs(sys, data=pd)
    gen = _generalized(sys, turbulence, names, pd)   # built once, for the open and the closed loop
    _, _, A, Bw, _, Cz, _ = gen
    As, Bs, Cs = stable_part(A, Bw, Cz)
    P, _ = lyapunov_covariance(As, Bs)
    ol = dict(zip(names, _rms(Cs, P)))
    stations = tuple(pd.stations_in)
    if controller is None:
        return RMSResult(ol, ol, turbulence, 0.0, True, stations)
    cl = _close(sys, controller, gen, names)
    if np.linalg.eigvals(cl.A).real.max() >= 0:
        return RMSResult({k: math.inf for k in names}, ol, turbulence, float("nan"), False, stations)
    P, resid = lyapunov_covariance(cl.A, cl.B)
    return RMSResult(dict(zip(names, _rms(cl.C, P))), ol, turbulence, resid, True, stations)
