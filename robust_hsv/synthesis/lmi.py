"""LMI multi-model state feedback: one gain for a set of vertices, ``design_lmi(members, spec) -> Design``.

Find X = X' > 0 and Y with K = Y X^-1 (``delta_cmd = K x``) such that, for
every vertex (A_i, B_i), the closed loop A_i + B_i K has its poles in a
:class:`PoleRegion` with the common Lyapunov matrix X (quadratic
D-stability, Chilali and Gahinet 1996). With M_i = A_i X + B_i Y:

- shift:  M_i + M_i' + 2 alpha X < 0
- disk:   [[-r X, M_i], [M_i', -r X]] < 0
- cone:   [[sin t (M_i + M_i'), cos t (M_i - M_i')], [cos t (M_i' - M_i), sin t (M_i + M_i')]] < 0,
          t = acos(zeta)
- gain:   [[mu I, Y], [Y', X]] >= 0 and X >= I give ||K|| <= sqrt(mu) (in scaled coordinates)
- H-inf:  [[M_i + M_i', Bw, (Cz X + Dzu Y)'], [Bw', -g I, 0], [Cz X + Dzu Y, 0, -g I]] < 0
          gives ||T_wz||_inf < g on every vertex (bounded real lemma)
- cost:   [[M_i + M_i', X Q^1/2, Y' R^1/2], [., -I, 0], [., 0, -I]] < 0 and [[W, I], [I, X]] >= 0:
          x0' X^-1 x0 bounds the LQR cost on every vertex (guaranteed cost), minimize trace W

Why it is fast here (measured, see benchmarks/bench_lmi.py): the design
model keeps 10 states (rigid without h, actuator, modes 1 and 2), not 21;
one balancing scaling common to all vertices conditions the LMIs (raw, the
entries span 1e-10 to 2e7 and Clarabel fails); and since the family is
affine in alpha0, the LMIs, affine in A, need only the extreme vertices
(alpha0 = -1 and 3 of each Mach: 4 instead of 10), which is exact by
convexity. Every member of the design set is still checked afterwards by
its closed-loop eigenvalues, and the LMI residuals are recomputed in
floating point; a result that fails its check is not called optimal.
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import asdict, dataclass, field

import numpy as np

from .registry import register_method
from ..scaling import balancing_scaling, identity_scaling
from ..uncertainty.polytope import Polytope
from ._cvxpy import solve
from .common import (
    SynthesisInputError, check_common_fields, design_result, is_positive_number, model_info, pick_members,
    state_weights, static_gain,
)
from .design import Design, Status
from .models import design_model
from .regions import PoleRegion

__all__ = ["LMISpec", "design_lmi"]


@dataclass(frozen=True)
class LMISpec:
    """What a multi-model LMI state-feedback design asks for.

    Attributes
    ----------
    name : str
    members : tuple of (mach, alpha0) or None
        The design set (None: every member given).
    region : PoleRegion or dict
    max_gain : float or None
        Bound on ||K D||_2, the gain in the balanced coordinates the LMIs are
        solved in (x = D x_s; ``diagnostics['scaling_d']`` holds D, and
        ``gain_norm`` / ``gain_norm_scaled`` the physical and scaled norms).
    hinf : dict or None
        ``{"w": state, "z": [states], "u_weight": float, "gamma": float or None}``:
        a disturbance entering the derivative of state ``w`` (e.g.
        "thetadot": a pitch acceleration), errors the named states and the
        weighted command; gamma None minimizes it.
    objective : {'min_gain', 'feasibility', 'min_gamma', 'guaranteed_cost'}
        'guaranteed_cost' minimizes a bound on the LQR cost of x' Q x + R u^2
        common to every vertex (trace W with W >= X^-1, in scaled coordinates).
        In exact arithmetic, for one vertex, the optimum is the LQR; here it is
        not reached: with the unweighted states the LQR's P is nearly singular
        (smallest eigenvalue 8e-11 in balanced coordinates), X = P^-1 would run
        to 1e10, and Clarabel stops at a feasible point well short of it
        (K_theta 2.0 against the LQR's 12.2 on the Mach 6 design model). What
        comes back is a gain that provably satisfies the cost LMIs on every
        vertex (its bound is in ``diagnostics['cost_bound']``), checked like
        every other; it has LQR-like loop margins, which the minimum-gain gain
        does not (that sits at the edge of what stabilizes Mach 10).
        Measured on the ten members (elastic modes 1-2, decay 0.1): the
        common X is stretched to about 8e6 along the actuator state a1 (whose
        balancing scale is 1e-3), so the cost hardly sees the actuator gains
        and the solution carries K_a1 ~ -K_a2 ~ 3-4 (a feedback of a1 - a2
        that speeds the actuator up); that lifts |L| near 35 rad/s and leaves
        elastic modes 3-4 neither gain- nor phase-stabilized on the full
        model. Rescaling the actuator states conditions X better, and the
        gain then grows (K_theta 20-36) until modes 3-5 lose their damping.
    Q, R : dict {state: weight} and float
        Weights of 'guaranteed_cost'.


    elastic_modes, h, unmodelled : design model
    vertices : {'extreme', 'all'}
        'extreme' uses only the vertices of each Mach's polytope (exact for an affine family).
    scaling : {'balance', 'none'}
    solver : str
    margin : float
        Strictness of the LMIs (in scaled units).
    backoff : float
        After minimizing, re-solve for a point with the objective at most
        (1 + backoff) times the optimum, strictly inside the LMIs (0: off).
        If that re-solve fails, the first solution is kept (its status is in
        ``diagnostics['solver_status_backoff']``; for 'guaranteed_cost' it
        often ends 'user_limit' or with a solver error).
    time_limit_s : float
    solver_options : dict or None
        Passed to the solver as they are (Clarabel: e.g. ``tol_gap_abs``,
        ``tol_feas``, ``max_iter``); the result is verified by eigenvalues
        and residuals whatever they are.
    """

    name: str = "lmi"
    members: tuple | None = None
    region: PoleRegion | dict = field(default_factory=lambda: PoleRegion(decay_rate=0.1))
    max_gain: float | None = None
    hinf: dict | None = None
    objective: str = "min_gain"
    Q: dict | None = None
    R: float = 1.0
    elastic_modes: tuple = (1, 2)
    h: str = "drop"
    unmodelled: str = "truncate"
    vertices: str = "extreme"
    scaling: str = "balance"
    solver: str = "CLARABEL"
    margin: float = 1e-6
    backoff: float = 0.05
    time_limit_s: float = 60.0
    solver_options: dict | None = None

    def __post_init__(self):
        check_common_fields(self)
        if isinstance(self.region, dict):
            object.__setattr__(self, "region", PoleRegion(**self.region))
        if not isinstance(self.region, PoleRegion):
            raise SynthesisInputError(f"region must be a PoleRegion or dict, got {type(self.region).__name__}")
        choices = {"objective": ("min_gain", "feasibility", "min_gamma", "guaranteed_cost"), "vertices": ("extreme", "all"),
                   "scaling": ("balance", "none")}
        for k, allowed in choices.items():
            if getattr(self, k) not in allowed:
                raise SynthesisInputError(f"{k} must be one of {allowed}, got {getattr(self, k)!r}")
        if self.max_gain is not None and not (isinstance(self.max_gain, (int, float)) and self.max_gain > 0):
            raise SynthesisInputError(f"max_gain must be a positive number or None, got {self.max_gain!r}")
        if self.hinf is not None:
            h = self.hinf
            ok = (isinstance(h, dict) and set(h) <= {"w", "z", "u_weight", "gamma"} and isinstance(h.get("w"), str)
                  and isinstance(h.get("z"), (list, tuple)) and all(isinstance(z, str) for z in h["z"])
                  and all(k not in h or h[k] is None and k == "gamma" or is_positive_number(h[k]) for k in ("u_weight", "gamma")))
            if not ok:
                raise SynthesisInputError(f"spec {self.name!r}: hinf must be {{w = state, z = [states], u_weight = "
                                          f"positive number, gamma = positive number (optional)}}, got {h!r}")
        if self.objective == "min_gamma" and self.hinf is None:
            raise SynthesisInputError("objective 'min_gamma' needs an hinf channel")
        if self.solver_options is not None:
            ok = isinstance(self.solver_options, dict) and all(
                isinstance(k, str) and isinstance(v, (bool, int, float, str)) for k, v in self.solver_options.items())
            if not ok:
                raise SynthesisInputError(f"solver_options must be a table of option = number/bool/string, "
                                          f"got {self.solver_options!r}")
        if self.objective == "guaranteed_cost":
            if not isinstance(self.Q, dict) or not self.Q:
                raise SynthesisInputError("objective 'guaranteed_cost' needs Q = {state: weight}")
            if not (isinstance(self.R, (int, float)) and self.R > 0):
                raise SynthesisInputError(f"R must be a positive number, got {self.R!r}")

    def to_dict(self) -> dict:
        d = asdict(self)
        d["region"] = self.region.to_dict()
        d["method"] = "lmi"
        return d


def _extreme(dms):
    """Indices of the design models that are vertices of their Mach's polytope."""
    keep = []
    for mach in sorted({d.mach for d in dms}):
        idx = [i for i, d in enumerate(dms) if d.mach == mach]
        P = Polytope.of_systems([dms[i].sys for i in idx], [str(i) for i in idx], mach)
        keep += [idx[k] for k in P.extreme()]
    return keep


def _hinf_channel(spec, states):
    h = spec.hinf
    try:
        w, zs = h["w"], list(h["z"])
    except (KeyError, TypeError):
        raise SynthesisInputError("hinf needs {'w': state, 'z': [states], ...}") from None
    for s in [w] + zs:
        if s not in states:
            raise SynthesisInputError(f"hinf names state {s!r} that the design model does not have ({list(states)})")
    n = len(states)
    Bw = np.zeros((n, 1))
    Bw[states.index(w), 0] = 1.0
    Cz = np.zeros((len(zs) + 1, n))
    for k, s in enumerate(zs):
        Cz[k, states.index(s)] = 1.0
    Dzu = np.zeros((len(zs) + 1, 1))
    Dzu[-1, 0] = float(h.get("u_weight", 1.0))
    return Bw, Cz, Dzu


def design_lmi(members, spec: LMISpec) -> Design:
    """One static state-feedback gain for all members of the design set.

    Parameters
    ----------
    members : Family or sequence of Members
    spec : LMISpec

    Returns
    -------
    Design
        Controller: static gain from the design-model states to delta_cmd.
        Status ``infeasible`` (with the solver's words, no controller) when
        the region cannot be met. Diagnostics: ``build_time_s`` (model
        building), ``compile_time_s`` (cvxpy), ``solver_time_s``,
        ``lmi_residual`` (largest eigenvalue of any LMI at the solution,
        scaled units, <= 0 is satisfied), per-member ``worst_margin``
        (distance of the worst closed-loop pole inside the region), the gain
        norm and the vertices used.
    """
    import cvxpy as cp

    if not isinstance(spec, LMISpec):
        raise TypeError(f"design_lmi takes an LMISpec, got {type(spec).__name__}")
    diag = {}
    t0 = time.perf_counter()
    ms = pick_members(members, spec.members)
    dms = [design_model(m, elastic_modes=spec.elastic_modes, h=spec.h, unmodelled=spec.unmodelled, outputs=[])
           for m in ms]
    states = dms[0].states
    use = _extreme(dms) if spec.vertices == "extreme" else list(range(len(dms)))
    As = [dms[i].sys.A for i in use]
    Bs = [dms[i].sys.B for i in use]
    S = balancing_scaling([d.sys.A for d in dms]) if spec.scaling == "balance" else identity_scaling(len(states))
    d = S.d
    Asc = [A * (d[None, :] / d[:, None]) for A in As]
    Bsc = [B / d[:, None] for B in Bs]
    n = len(states)
    X = cp.Variable((n, n), symmetric=True)
    Y = cp.Variable((1, n))
    eps = spec.margin
    cons = []
    lmis = []  # (name, expression) of the matrix inequalities expr << 0, kept for the residual check
    region = spec.region
    I = np.eye(n)
    for k, (A, B) in enumerate(zip(Asc, Bsc)):
        M = A @ X + B @ Y
        He = M + M.T
        if region.decay_rate is not None or region.min_damping is None:  # every region is inside Re s < 0
            a = region.decay_rate or 0.0
            lmis.append((f"shift[{k}]", He + 2 * a * X))
        if region.max_frequency is not None:
            r = region.max_frequency
            lmis.append((f"disk[{k}]", cp.bmat([[-r * X, M], [M.T, -r * X]])))
        if region.min_damping is not None:
            th = math.acos(region.min_damping)
            s, c = math.sin(th), math.cos(th)
            lmis.append((f"cone[{k}]", cp.bmat([[s * He, c * (M - M.T)], [c * (M.T - M), s * He]])))
    gamma = None
    if spec.hinf is not None:
        Bw, Cz, Dzu = _hinf_channel(spec, list(states))
        Bw_s, Cz_s = Bw / d[:, None], Cz * d[None, :]
        g_fix = spec.hinf.get("gamma")
        gamma = cp.Variable(nonneg=True) if g_fix is None else float(g_fix)
        nz = Cz.shape[0]
        for k, (A, B) in enumerate(zip(Asc, Bsc)):
            M = A @ X + B @ Y
            Z = Cz_s @ X + Dzu @ Y
            lmis.append((f"hinf[{k}]", cp.bmat([[M + M.T, Bw_s, Z.T],
                                                 [Bw_s.T, -gamma * np.eye(1), np.zeros((1, nz))],
                                                 [Z, np.zeros((nz, 1)), -gamma * np.eye(nz)]])))
    W = None
    if spec.objective == "guaranteed_cost":
        Qm, Rm = state_weights(spec.Q, spec.R, states)
        q = np.diag(Qm)
        keep = q > 0
        Qh = (np.diag(np.sqrt(q)) * d[None, :])[keep]  # Q^1/2 D on the weighted states
        rh_ = math.sqrt(float(Rm[0, 0]))
        nq = Qh.shape[0]
        for k, (A, B) in enumerate(zip(Asc, Bsc)):
            M = A @ X + B @ Y
            lmis.append((f"cost[{k}]", cp.bmat([[M + M.T, (Qh @ X).T, rh_ * Y.T],
                                                 [Qh @ X, -np.eye(nq), np.zeros((nq, 1))],
                                                 [rh_ * Y, np.zeros((1, nq)), -np.eye(1)]])))
        W = cp.Variable((n, n), symmetric=True)
        Gw = cp.bmat([[W, np.eye(n)], [np.eye(n), X]])
        cons.append((Gw + Gw.T) / 2 >> 0)
    for _, E in lmis:
        m = E.shape[0]
        Es = (E + E.T) / 2  # symmetric by construction; cvxpy wants it said
        cons.append(Es << -eps * np.eye(m))
    mu = None
    if spec.objective != "guaranteed_cost":
        cons.append(X >> I)  # normalization: the other LMIs are homogeneous in (X, Y)
    if spec.max_gain is not None or spec.objective == "min_gain":
        # ||K_s|| <= sqrt(mu) in the balanced coordinates: X >= I and [[mu, Y], [Y', X]] >= 0.
        # (The same bound on the physical K needs X >= D^-2, entries from 1e-7 to 1e6: Clarabel fails on it.)
        mu = cp.Variable(nonneg=True)
        G = cp.bmat([[mu * np.eye(1), Y], [Y.T, X]])
        cons.append((G + G.T) / 2 >> 0)
        if spec.max_gain is not None:
            cons.append(mu <= float(spec.max_gain) ** 2)
    if spec.objective == "min_gain" and mu is not None:
        obj = cp.Minimize(mu)
    elif spec.objective == "min_gamma" and isinstance(gamma, cp.Variable):
        obj = cp.Minimize(gamma)
    elif spec.objective == "guaranteed_cost":
        obj = cp.Minimize(cp.trace(W))
    else:
        obj = cp.Minimize(0)
    prob = cp.Problem(obj, cons)
    diag["build_time_s"] = time.perf_counter() - t0
    opts = dict(spec.solver_options or {})
    advice = [("scaling='balance'" if spec.scaling != "balance" else ""),
              ("fewer elastic modes in the design model" if len(spec.elastic_modes) > 1 else "")]
    opts["advice"] = advice
    res = solve(prob, solver=spec.solver, time_limit_s=spec.time_limit_s, **opts)
    diag.update(compile_time_s=res.compile_time_s, solver_time_s=res.solver_time_s, solver=res.solver,
                solver_status=res.solver_status, vertices_used=[[ms[i].mach, ms[i].alpha0] for i in use],
                n_states=n, n_lmis=len(lmis))
    objective = {"min_gain": mu, "guaranteed_cost": cp.trace(W) if W is not None else None,
                 "min_gamma": gamma if isinstance(gamma, cp.Variable) else None}.get(spec.objective)
    if res.status.has_controller and objective is not None and spec.backoff > 0:
        # The optimum sits on the boundary of the LMIs, where interior-point solvers end
        # 'optimal_inaccurate' with residuals of either sign; a second, feasibility solve with the
        # objective backed off by a few per cent returns a strictly feasible point.
        best = float(objective.value)
        diag["objective_optimum"] = best
        # cvxpy writes every solve's iterate into the shared variables, whatever its status:
        # keep the first solution, so that a failed re-solve cannot leave its iterate behind
        first = [(v, v.value) for v in prob.variables()]
        prob2 = cp.Problem(cp.Minimize(0), cons + [objective <= (1.0 + spec.backoff) * best])
        res2 = solve(prob2, solver=spec.solver, time_limit_s=spec.time_limit_s, **opts)
        diag.update(compile_time_s=res.compile_time_s + res2.compile_time_s,
                    solver_time_s=res.solver_time_s + res2.solver_time_s, solver_status_backoff=res2.solver_status)
        if res2.status.has_controller:
            res = res2
        else:
            for v, val in first:
                v.value = val
    diag["solve_time_s"] = diag["compile_time_s"] + diag["solver_time_s"]
    result = design_result(spec, "lmi", model_info(ms, dms[0], states=states, scaling=spec.scaling), diag,
                           ms[0].data_identity)

    if res.status is Status.FAILED and spec.objective != "feasibility" and res.solver_status == "solver_error":
        # The solver broke down on the objective; a feasibility pass (the same region and constraints,
        # no objective) tells an empty region from a numerical failure.
        feas = design_lmi(members, dataclasses.replace(spec, objective="feasibility"))
        if feas.status is Status.FAILED and feas.diagnostics.get("solver_status") == "solver_error":
            # Clarabel breaks down on some empty regions (measured: max_frequency = 1e-3 rad/s); SCS's
            # first-order method then returns its infeasibility certificate.
            other = "SCS" if spec.solver.upper() != "SCS" else "CLARABEL"
            feas = design_lmi(members, dataclasses.replace(spec, objective="feasibility", solver=other))
        diag["feasibility_pass"] = f"{feas.status.value} ({feas.diagnostics.get('solver', spec.solver)})"
        if feas.status is Status.INFEASIBLE:
            return result(Status.INFEASIBLE,
                          msg=f"the region cannot be met: a feasibility pass (objective 'feasibility', same region "
                              f"and constraints) says {feas.message or 'infeasible'}; the {spec.objective} solve had "
                              f"ended: {res.message}")
        if feas.status.has_controller:
            res = dataclasses.replace(res, message=f"{res.message} (the region itself is feasible: objective "
                                                   f"'feasibility' finds a controller)")
    if not res.status.has_controller:
        return result(res.status, msg=res.message or f"{res.solver} returned '{res.solver_status}'")
    Xv, Yv = X.value, Y.value
    if Xv is None or Yv is None or not np.all(np.isfinite(Xv)) or not np.all(np.isfinite(Yv)):
        return result(Status.FAILED, msg=f"{res.solver} reported '{res.solver_status}' but returned no usable X, Y")
    # verify in floating point: LMI residuals, then closed-loop eigenvalues of every member
    Xs = (Xv + Xv.T) / 2
    resid = []
    for name, E in lmis:
        Ev = np.asarray(E.value, dtype=float)
        resid.append(float(np.max(np.linalg.eigvalsh((Ev + Ev.T) / 2))))
    diag["lmi_residual"] = max(resid) if resid else None
    diag["x_min_eig"] = float(np.min(np.linalg.eigvalsh(Xs)))
    diag["lyapunov_X_scaled"] = Xs.tolist()  # the certificate: the common Lyapunov matrix (scaled states)
    if W is not None and W.value is not None:
        diag["cost_bound"] = float(np.trace(W.value))
    Ks = np.linalg.solve(Xs.T, Yv.T).T  # Y X^-1
    K = S.gain_to_physical(Ks)
    diag["gain_norm"] = float(np.linalg.norm(K, 2))
    diag["gain_norm_scaled"] = float(np.linalg.norm(Ks, 2))
    diag["scaling_d"] = [float(x) for x in d]
    if isinstance(gamma, cp.Variable):
        diag["gamma"] = float(gamma.value)
    elif gamma is not None:
        diag["gamma"] = gamma
    worst = []
    bad = []
    for m, dm in zip(ms, dms):
        eig = np.linalg.eigvals(dm.sys.A + dm.sys.B @ K)
        v = region.violations(eig, tol=1e-6)
        worst.append(_region_margin(region, eig))
        if v:
            bad.append((m.name, v[0]))
    diag["worst_margin"] = float(min(worst))
    diag["member_margins"] = [float(w) for w in worst]
    ctrl = static_gain(K, states, spec.name)
    if bad:
        return result(Status.FAILED, msg=f"{res.solver} said '{res.solver_status}' but the closed loop leaves the "
                                         f"region: {bad[0][0]} has {bad[0][1][1]} at {bad[0][1][0]:.4g}")
    status = res.status
    if status is Status.OPTIMAL and diag["lmi_residual"] is not None and diag["lmi_residual"] > 0:
        status = Status.INACCURATE
    msg = "" if status is Status.OPTIMAL else (res.message or "LMI residual slightly positive; eigenvalues verified")
    return result(status, ctrl, msg)


def _region_margin(region: PoleRegion, eig) -> float:
    """How far inside the region the worst pole is (negative: outside), in rad/s-like units."""
    m = []
    for s in np.atleast_1d(eig):
        s = complex(s)
        m.append(-s.real - (region.decay_rate or 0.0))  # every region is inside Re s < 0
        if region.max_frequency is not None:
            m.append(region.max_frequency - abs(s))
        if region.min_damping is not None and abs(s) > 0:
            th = math.acos(region.min_damping)
            # signed distance to the cone's edge
            m.append(-s.real * math.sin(th) - abs(s.imag) * math.cos(th))
    return min(m)


register_method("lmi", LMISpec, design_lmi)
