"""Turbulence responses by Lyapunov equations: RMS of the outputs of the open loop's stable part and of the
closed loop, driven by the Dryden gust of :mod:`robust_hsv.model.gust`.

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

import control as ct
import numpy as np
import scipy.linalg

from robust_hsv.errors import InputError
from robust_hsv.model.gust import NOISE_INPUT, Dryden, dryden, gust_plant
from robust_hsv.analysis.interconnection import lower_lft
from robust_hsv.analysis.loops import measurement_matrices
from robust_hsv.model.data import load_plant_data
from robust_hsv.model.plant import output_groups
from robust_hsv.model.sensors import sensor_rows
from robust_hsv.scaling import balancing_scaling

__all__ = [
    "lyapunov_covariance",
    "stable_part",
    "RMSResult",
    "rms_response",
    "rms_outputs",
    "gust_open_loop",
    "gust_closed_loop",
]


def lyapunov_covariance(A, B) -> tuple:
    """The steady state covariance P of ``x' = A x + B n`` (n unit-intensity white noise), and its residual.

    Solves ``A P + P A' + B B' = 0`` after a diagonal balancing of A (entries span many decades here);
    the residual is ``||A P + P A' + B B'|| / ||B B'||`` in the balanced coordinates.

    Raises
    ------
    InputError
        If A is not Hurwitz (no steady state: the RMS does not exist).
    """
    A = np.asarray(A, dtype=float)
    B = np.asarray(B, dtype=float)
    absc = float(np.linalg.eigvals(A).real.max())
    if not absc < 0:
        raise InputError(
            f"the system is not stable (spectral abscissa {absc:+.3g} 1/s): no steady-state RMS; "
            "close the loop first, or take the open loop's stable part (stable_part)"
        )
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
    X = scipy.linalg.solve_sylvester(T11, -T22, -T12)  # T11 X - X T22 = -T12
    Bt = U.T @ B
    Ct = C @ U
    return T11, Bt[:k] - X @ Bt[k:], Ct[:, :k]


# ----------------------------------------------------------------------------- RMS


def rms_outputs(sys: ct.StateSpace, *, data=None) -> list:
    """The outputs whose RMS is reported: the 13 deflections, wing position and rate, theta and az at every sensor
    station and at the cg station (``theta_cg``, ``az_cg``, local values there, elastic part included)."""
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
    pd = load_plant_data(data)
    names = list(outputs) if outputs is not None else rms_outputs(sys, data=pd)
    _, _, A, Bw, _, Cz, _ = _generalized(sys, turbulence, names, pd)
    return ct.ss(A, Bw, Cz, np.zeros((Cz.shape[0], 1)), inputs=[NOISE_INPUT], outputs=names)


def gust_closed_loop(
    sys: ct.StateSpace, controller: ct.StateSpace, turbulence: Dryden, *, outputs=None, data=None
) -> ct.StateSpace:
    """The closed loop driven by the Dryden filter's white noise: input ``n_w``, the named outputs.

    States: the plant's 21, the filter's 2, then the controller's. The measurements see the gust as the plant's
    outputs do (an accelerometer directly, through its D on ``w_g``). Simulate it with
    ``control.forced_response``, or take its covariance with :func:`lyapunov_covariance`.
    """
    pd = load_plant_data(data)
    names = list(outputs) if outputs is not None else rms_outputs(sys, data=pd)
    return _close(sys, controller, _generalized(sys, turbulence, names, pd), names)


def _close(sys, controller, gen, names) -> ct.StateSpace:
    """Close the generalized plant ``gen`` (from :func:`_generalized`) with the controller."""
    G, F, A, Bw, Bu, Cz, Dzu = gen
    Cy, Dy = measurement_matrices(sys, list(controller.input_labels))  # the measured signals on (x, delta_cmd)
    Jy = np.array([[G.D[G.output_index[s], 1] if s in G.output_index else 0.0] for s in controller.input_labels])
    Cy_ = np.hstack([Cy, Jy @ F.C])
    Acl, Bcl, Ccl, Dcl = lower_lft(
        A,
        Bw,
        Bu,
        Cz,
        Cy_,
        np.zeros((len(names), 1)),
        Dzu,
        np.zeros((Cy_.shape[0], 1)),
        Dy,
        controller.A,
        controller.B,
        controller.C,
        controller.D,
    )
    states = list(sys.state_labels) + list(F.state_labels) + [f"K_{k}" for k in controller.state_labels]
    return ct.ss(
        Acl,
        Bcl,
        Ccl,
        Dcl,
        states=states[: Acl.shape[0]],
        inputs=[NOISE_INPUT],
        outputs=names,
        name=f"{sys.name}_gust_cl",
    )


def _rms(C, P):
    return np.sqrt(np.maximum(np.diag(C @ P @ C.T), 0.0))


def rms_response(
    sys: ct.StateSpace,
    controller: ct.StateSpace | None = None,
    *,
    turbulence: Dryden | None = None,
    mach=None,
    outputs=None,
    data=None,
) -> RMSResult:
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
    pd = load_plant_data(data)
    if turbulence is None:
        if mach is None:
            raise InputError("rms_response needs turbulence=Dryden(...) or the flight condition's mach=")
        turbulence = dryden(mach, data=pd)
    names = list(outputs) if outputs is not None else rms_outputs(sys, data=pd)
    gen = _generalized(sys, turbulence, names, pd)  # built once, for the open and the closed loop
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
