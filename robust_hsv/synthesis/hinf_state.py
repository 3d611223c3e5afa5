"""H-infinity state feedback (full information), through slycot: ``design_hinf_state(members, spec) -> Design``.

The problem, on the design model of one member (states x, h dropped)::

    x' = A x + B1 w + B2 u          w = [pitching-moment disturbance, disturbance at delta_cmd]
    z  = [Q^1/2 x ; R^1/2 u]        the LQR-style errors, weighted by state name
    u  = K x                        a static gain, zero on every state outside the design model

The pitching moment enters the thetadot row scaled so that w = 1 is the
aerodynamic moment of ``moment_deg`` degrees of angle of attack
(|M_alpha| x moment_deg; the disturbance the validation applies has
moment_deg = 1); the input disturbance is ``input_rad`` rad at the actuator
command. With D12' C1 = 0 the central controller is ``K = -R^-1 B2' X``
where X >= 0 is the stabilizing solution of

    A'X + XA - X (B2 R^-1 B2' - gamma^-2 B1 B1') X + Q = 0

and then ||T_zw||_inf < gamma. The smallest such gamma (gamma_min) is found
by bisection on that Riccati equation (slycot ``sb02md``, in balanced
coordinates, under a time limit); the gain is the central one at
``gamma_factor x gamma_min`` (at gamma_min itself the gain grows without
bound; as gamma grows it tends to the LQR gain of the same Q and R).

Nothing is taken on the solver's word: the gain comes with the Riccati
residual, the closed-loop eigenvalues of the design model and the
closed-loop H-infinity norm recomputed (slycot ``ab13dd``), which must lie
below gamma.

This is the H-infinity counterpart of :func:`~robust_hsv.synthesis.design_lqr`
(it measures the states of its design model, like the LQR and LMI designs);
:func:`~robust_hsv.synthesis.design_hinf` is the output-feedback design from
the pitch sensors.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field

import control as ct
import numpy as np

from robust_hsv.errors import require_slycot
from robust_hsv.parallel import one_blas_thread
from robust_hsv.synthesis.registry import register_method
from robust_hsv.scaling import balancing_scaling
from robust_hsv.synthesis._slycot import SlycotCrash, SlycotFailure, SlycotTimeout, run_with_timeout
from robust_hsv.synthesis.common import (
    SynthesisInputError,
    check_common_fields,
    check_state_feedback_pairs,
    design_result,
    geometric_bisection,
    model_info,
    pick_member,
    riccati_residual,
    state_weights,
    static_gain,
    timer,
)
from robust_hsv.synthesis.design import Design, Status
from robust_hsv.analysis.norms import hinf_norm
from robust_hsv.synthesis.models import design_model

__all__ = ["HinfStateSpec", "design_hinf_state", "disturbance_inputs"]

METHOD = "hinf_state"


@dataclass(frozen=True)
class HinfStateSpec:
    """What an H-infinity state-feedback design asks for.

    Attributes
    ----------
    name : str
    design_point : (mach, alpha0)
    Q : dict {state name: weight}
        Weights on the design model's states in z (states not named get 0).
    R : float
        Weight on delta_cmd (rad^-2) in z.
    moment_deg : float
        w_1 = 1 is the pitching moment of this many degrees of angle of
        attack (on the thetadot row); 0 leaves that channel out.
    input_rad : float
        w_2 = 1 is this many rad added to delta_cmd; 0 leaves it out.
    gamma_factor : float
        The gain is the central controller at gamma_factor x gamma_min (> 1).
    elastic_modes, h, unmodelled : design model (default: all seven modes, h dropped)
    gamma0, gamma_max, gtol, timeout_s : float
        Bisection start, the largest gamma tried, the relative bisection
        tolerance and the time limit of the slycot calls.
    """

    name: str = "hinf_state"
    design_point: tuple = (6.0, 2.0)
    Q: dict = field(default_factory=lambda: {"theta": 100.0, "thetadot": 1.0})
    R: float = 1.0
    moment_deg: float = 10.0
    input_rad: float = 1.0
    gamma_factor: float = 1.5
    elastic_modes: tuple = (1, 2, 3, 4, 5, 6, 7)
    h: str = "drop"
    unmodelled: str = "truncate"
    gamma0: float = 10.0
    gamma_max: float = 1e6
    gtol: float = 1e-3
    timeout_s: float = 30.0

    def __post_init__(self):
        check_common_fields(self)

        def number(k):
            v = getattr(self, k)
            if not isinstance(v, (int, float)) or isinstance(v, bool) or not math.isfinite(v):
                raise SynthesisInputError(f"{k} must be a finite number, got {v!r}")
            return v

        for k in ("moment_deg", "input_rad"):
            if number(k) < 0:
                raise SynthesisInputError(f"{k} must be a number >= 0, got {getattr(self, k)!r}")
        if self.moment_deg == 0 and self.input_rad == 0:
            raise SynthesisInputError(
                "moment_deg and input_rad are both 0: the design needs a disturbance w; "
                "give at least one of them a positive size"
            )
        if number("gamma_factor") <= 1 or self.gamma_factor > 1e12:
            raise SynthesisInputError(
                f"gamma_factor must be a number in (1, 1e12] (at gamma_min the gain is "
                f"unbounded; from about 1e8 on it is the LQR gain to double precision, and "
                f"gamma^2 overflows for factors like 1e300), "
                f"got {self.gamma_factor!r}"
            )
        for k in ("gamma0", "gamma_max", "gtol", "timeout_s"):
            if number(k) <= 0:
                raise SynthesisInputError(f"{k} must be a positive number, got {getattr(self, k)!r}")
        if self.gamma0 > self.gamma_max:
            raise SynthesisInputError(f"gamma0 ({self.gamma0:g}) must not exceed gamma_max ({self.gamma_max:g})")

    def to_dict(self) -> dict:
        d = asdict(self)
        d["method"] = METHOD
        return d


def disturbance_inputs(dm, spec: HinfStateSpec) -> tuple:
    """B1 of the design model and the names of its columns: ('moment', 'd_u') as the spec asks."""
    return disturbance_columns(dm, moment_deg=spec.moment_deg, input_rad=spec.input_rad)


def disturbance_columns(dm, *, moment_deg: float, input_rad: float) -> tuple:
    """Input columns on a design model: the pitching moment of ``moment_deg`` deg of angle of attack
    (|M_alpha| on the thetadot row) and ``input_rad`` rad at delta_cmd; zero sizes are left out.

    Returns (matrix n x k, names): names from ('moment', 'd_u')."""
    st = list(dm.states)
    A, B = dm.sys.A, dm.sys.B
    cols, names = [], []
    if moment_deg > 0:
        if "thetadot" not in st or "theta" not in st:
            raise SynthesisInputError("a pitching-moment disturbance needs theta and thetadot in the design model")
        e = np.zeros(len(st))
        m_alpha = abs(A[st.index("thetadot"), st.index("theta")])
        e[st.index("thetadot")] = m_alpha * math.radians(moment_deg)
        cols.append(e)
        names.append("moment")
    if input_rad > 0:
        cols.append(B[:, 0] * input_rad)
        names.append("d_u")
    return np.column_stack(cols), tuple(names)


def _solve(A, G2, G1, Q, gamma):
    """sb02md on A'X + XA - X (G2 - G1/gamma^2) X + Q = 0: the admissible X, or None when there is none."""
    import slycot  # through require_slycot's message when missing

    n = A.shape[0]
    G = G2 - G1 / gamma**2
    G = (G + G.T) / 2
    try:
        X, *_ = slycot.sb02md(n, A.copy(), G, Q.copy(), "C", sort="S")
    except (slycot.exceptions.SlycotArithmeticError, np.linalg.LinAlgError):  # not admissible at this gamma
        return None  # (a shape error or slycot's parameter error is a bug: it propagates)
    X = (np.asarray(X) + np.asarray(X).T) / 2
    if not np.all(np.isfinite(X)):
        return None
    lam = np.linalg.eigvalsh(X)
    if lam.min() < -1e-9 * max(1.0, abs(lam).max()):
        return None
    if np.linalg.eigvals(A - G @ X).real.max() >= 0 or riccati_residual(A, G, Q, X) > 1e-6:
        return None
    return X


def _central(A, G2, G1, Q, gamma0, gamma_max, gtol, factor):
    """gamma_min, the solves it took, and X at factor x gamma_min (None, solves, None when nothing is admissible)."""
    gmin, solves = _bisect(A, G2, G1, Q, gamma0, gamma_max, gtol)
    return gmin, solves, (None if gmin is None else _solve(A, G2, G1, Q, factor * gmin))


def _bisect(A, G2, G1, Q, gamma0, gamma_max, gtol):
    """gamma_min by bisection (geometric) on the admissibility of the Riccati solution; the solves it took."""
    hi, solves = float(gamma0), 0
    while True:
        solves += 1
        if _solve(A, G2, G1, Q, hi) is not None:
            break
        if hi * 10 > gamma_max:
            return None, solves
        hi *= 10
    lo = hi / 10
    while True:
        solves += 1
        if _solve(A, G2, G1, Q, lo) is None:
            break
        hi, lo = lo, lo / 10
        if lo < 1e-9:
            return hi, solves
    hi, calls = geometric_bisection(lambda g: _solve(A, G2, G1, Q, g) is not None, lo, hi, gtol)
    return hi, solves + calls


@one_blas_thread()  # small dense matrices: BLAS threads only cost (robust_hsv.parallel.one_blas_thread)
def design_hinf_state(members, spec: HinfStateSpec) -> Design:
    """H-infinity state feedback ``delta_cmd = K x`` on the design model of one member.

    Parameters
    ----------
    members : Family, Member or sequence of Members
        The member at ``spec.design_point`` is designed on.
    spec : HinfStateSpec

    Returns
    -------
    Design
        Method ``hinf_state``. Controller: a static system from the design
        model's states to ``delta_cmd`` (zero gain on every other state of
        the full model). Diagnostics: ``gamma_min``, ``gamma`` (the central
        controller's level), ``gamma_verified`` (||T_zw||_inf recomputed on
        the design model's closed loop), ``riccati_residual`` (balanced) and
        ``riccati_residual_unscaled``, ``closed_loop_abscissa``,
        ``riccati_solves``, ``build_time_s``, ``solve_time_s``. Status
        ``infeasible`` when no gamma up to ``gamma_max`` admits a solution,
        ``failed`` on a time-out or a result that does not check out. With
        h kept in the design model the message says so, and where its pole
        near the origin ends.

    Raises
    ------
    SynthesisInputError
        Unknown state in Q, bad weights, an unstabilizable pair or unstable
        modes Q does not see.
    """
    require_slycot("H-infinity state feedback (slycot sb02md)")  # before any work, and outside the child process
    if not isinstance(spec, HinfStateSpec):
        raise TypeError(f"design_hinf_state takes an HinfStateSpec, got {type(spec).__name__}")
    member = pick_member(members, spec.design_point)
    diag = {}
    with timer(diag, "build_time_s"):
        dm = design_model(member, elastic_modes=spec.elastic_modes, h=spec.h, unmodelled=spec.unmodelled)
        A, B2 = dm.sys.A, dm.sys.B
        Q, R = state_weights(spec.Q, spec.R, dm)
        check_state_feedback_pairs(A, B2, Q)
        B1, w_names = disturbance_inputs(dm, spec)
        S = balancing_scaling(A)
        As, Bs, _, _ = S.matrices(A, np.hstack([B2, B1]), np.zeros((0, A.shape[0])), np.zeros((0, 1 + B1.shape[1])))
        B2s, B1s = Bs[:, :1], Bs[:, 1:]
        Qs = Q * np.outer(S.d, S.d)
        G2s, G1s = B2s @ np.linalg.solve(R, B2s.T), B1s @ B1s.T
    diag.update(
        solver="slycot.sb02md (gamma bisection)",
        disturbances=list(w_names),
        scaling_d_range=[float(S.d.min()), float(S.d.max())],
    )
    result = design_result(spec, METHOD, model_info(member, dm), diag, member.data_identity)

    try:
        with timer(diag, "solve_time_s"):
            gmin, diag["riccati_solves"], Xs = run_with_timeout(
                _central,
                As,
                G2s,
                G1s,
                Qs,
                spec.gamma0,
                spec.gamma_max,
                spec.gtol,
                spec.gamma_factor,
                timeout=spec.timeout_s,
            )
    except SlycotTimeout as exc:
        return result(Status.FAILED, msg=f"{exc}; try a larger timeout_s")
    except (SlycotFailure, SlycotCrash) as exc:
        return result(Status.FAILED, msg=f"the Riccati solver failed: {exc}")
    if gmin is None:
        return result(
            Status.INFEASIBLE,
            msg=f"no gamma up to gamma_max = {spec.gamma_max:g} admits a stabilizing "
            "Riccati solution X >= 0; enlarge gamma_max or shrink the disturbances",
        )
    gamma = spec.gamma_factor * gmin
    diag.update(gamma_min=float(gmin), gamma=float(gamma))
    if Xs is None:
        return result(
            Status.FAILED,
            msg=f"no admissible Riccati solution at gamma = {gamma:g} although gamma_min = "
            f"{gmin:g} had one; raise gamma_factor",
        )
    Gs = G2s - G1s / gamma**2
    diag["riccati_residual"] = riccati_residual(As, Gs, Qs, Xs)
    X = Xs / np.outer(S.d, S.d)  # x' X x = xs' Xs xs
    G = B2 @ np.linalg.solve(R, B2.T) - B1 @ B1.T / gamma**2
    diag["riccati_residual_unscaled"] = riccati_residual(A, G, Q, X)
    K = S.gain_to_physical(-np.linalg.solve(R, B2s.T @ Xs))  # u = K x
    Acl = A + B2 @ K
    diag["closed_loop_abscissa"] = float(np.linalg.eigvals(Acl).real.max())
    if diag["closed_loop_abscissa"] >= 0:
        return result(
            Status.FAILED,
            msg="the closed loop of the design model is not stable; the Riccati solution does not check out",
        )
    Cz = np.vstack([np.sqrt(Q), np.sqrt(R[0, 0]) * K])  # z = [Q^1/2 x; R^1/2 u]
    try:
        diag["gamma_verified"] = hinf_norm(
            ct.ss(Acl, B1, Cz, np.zeros((Cz.shape[0], B1.shape[1]))), timeout=spec.timeout_s
        )
    except (SlycotTimeout, SlycotFailure, SlycotCrash) as exc:
        diag["gamma_verified"] = None
        diag["norm_check"] = str(exc)
    ctrl = static_gain(K, dm.states, spec.name)
    if diag["gamma_verified"] is not None and diag["gamma_verified"] > gamma * (1 + 1e-3):
        return result(
            Status.FAILED,
            msg=f"the closed-loop norm {diag['gamma_verified']:.4g} exceeds gamma = "
            f"{gamma:.4g}: the Riccati solution does not check out",
        )
    ok = diag["riccati_residual"] < 1e-8 and diag["gamma_verified"] is not None
    return result(Status.OPTIMAL if ok else Status.INACCURATE, ctrl, _h_note(dm, A, Acl, Q))


def _h_note(dm, A, Acl, Q) -> str:
    """What keeping h in the design model does, said in the Design's message ('' when h is dropped)."""
    if "h" not in dm.states:
        return ""
    p_ol = min(np.linalg.eigvals(A), key=abs)
    p_cl = min(np.linalg.eigvals(Acl), key=abs)
    weighted = Q[dm.states.index("h"), dm.states.index("h")] > 0
    return (
        f"h is in the design model (an outer-loop quantity; h='drop' leaves it out): its pole near the origin "
        f"moves from {p_ol.real:.2g} to {p_cl.real:.2g} 1/s" + ("" if weighted else ", Q does not weight h")
    )


register_method("hinf_state", HinfStateSpec, design_hinf_state)
