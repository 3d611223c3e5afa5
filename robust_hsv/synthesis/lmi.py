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
import functools
import math
import time
from dataclasses import asdict, dataclass, field

import numpy as np

from robust_hsv.parallel import one_blas_thread
from robust_hsv.synthesis.registry import register_method
from robust_hsv.scaling import balancing_scaling, identity_scaling
from robust_hsv.uncertainty.polytope import Polytope
from robust_hsv.synthesis._barrier import (
    BarrierError,
    NoInterior,
    TimeLimitReached,
    affine_lmis,
    central_point,
    strictly_feasible_point,
)
from robust_hsv.synthesis._cvxpy import solve
from robust_hsv.synthesis.common import (
    SynthesisInputError,
    check_common_fields,
    design_result,
    is_positive_number,
    model_info,
    pick_members,
    state_weights,
    static_gain,
)
from robust_hsv.synthesis.design import Design, Status
from robust_hsv.synthesis.models import design_model
from robust_hsv.synthesis.regions import PoleRegion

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
        'guaranteed_cost' bounds the LQR cost of x' Q x + R u^2 on every
        vertex by x0' X^-1 x0 (cost LMIs) and minimizes tr X^-1 in scaled
        coordinates. Its optimal set is not a point: with unweighted states
        the cost hardly sees X along their directions (the vertex LQR's P is
        nearly singular), so an SDP solver returns some point within its
        tolerances of a flat optimum, and the gain moved by 25-50 % with
        Clarabel's tolerances, its regularization or the BLAS kernel. It is
        therefore solved on the central path instead (``solver =
        'central_path'``, :mod:`robust_hsv.synthesis._barrier`): the unique
        minimizer of tr X^-1 + mu phi(X, Y), phi the log barrier of every
        LMI and of 0 < X < ``lyapunov_bound`` I, with mu nu = cost_gap tr X^-1
        at that point (nu: the LMIs' sizes summed), so that the best cost
        bound over the same set is at least (1 - cost_gap) times the one
        returned (``diagnostics['cost_lower_bound']``, the duality gap on the
        central path). That point lies strictly inside every LMI, and
        Newton's method reaches it to ~1e-8 (relative, in the gain) whatever
        the floating-point path. It is one point of a flat optimal region, chosen
        by ``cost_gap`` and ``lyapunov_bound`` (a near-optimal point found by
        Clarabel after rescaling differs by about 23 % in the gain), not "the"
        optimal gain.
    Q, R : dict {state: weight} and float
        Weights of 'guaranteed_cost'.
    lyapunov_bound : float
        'guaranteed_cost': X < lyapunov_bound I in the balanced coordinates
        (a floor 1 / lyapunov_bound on the cost matrix X^-1); it keeps the
        problem bounded (the barrier would otherwise run X to infinity along
        the unweighted, stable directions).
    cost_gap : float
        'guaranteed_cost': the returned cost bound is at most 1 / (1 - cost_gap)
        times the best one with the same lyapunov_bound (0 < cost_gap < 1; small
        values sit closer to the flat optimum and are less well conditioned;
        measured on lmi_all: 0.02 and 0.1 move the gain by 10-11 % from 0.05).


    elastic_modes, h, unmodelled : design model
    vertices : {'extreme', 'all'}
        'extreme' uses only the vertices of each Mach's polytope (exact for an affine family).
    scaling : {'balance', 'none'}
    solver : str or None
        cvxpy's solver for 'min_gain', 'feasibility' and 'min_gamma' (default
        CLARABEL); 'central_path' for 'guaranteed_cost' (the default there,
        and the only one).
    margin : float
        Strictness of the LMIs (in scaled units; cvxpy objectives).
    backoff : float
        After minimizing, re-solve for a point with the objective at most
        (1 + backoff) times the optimum, strictly inside the LMIs (0: off).
        If that re-solve fails, the first solution is kept (its status is in
        ``diagnostics['solver_status_backoff']``; for 'guaranteed_cost' it
        often ends 'user_limit' or with a solver error).
    time_limit_s : float
    solver_options : dict or None
        Passed to the solver as they are (Clarabel: e.g. ``tol_gap_abs``,
        ``tol_feas``, ``max_iter``; central_path: ``tol``, the Newton
        decrement at which it stops, default 1e-10, and ``max_steps``); the
        result is verified by eigenvalues and residuals whatever they are.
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
    lyapunov_bound: float = 1e8
    cost_gap: float = 0.05
    solver: str | None = None
    margin: float = 1e-6
    backoff: float = 0.05
    time_limit_s: float = 60.0
    solver_options: dict | None = None

    OWN_SOLVERS = ("central_path",)

    def __post_init__(self):
        central = self.objective == "guaranteed_cost"
        if self.solver is None:
            object.__setattr__(self, "solver", "central_path" if central else "CLARABEL")
        check_common_fields(self)
        if isinstance(self.region, dict):
            object.__setattr__(self, "region", PoleRegion(**self.region))
        if not isinstance(self.region, PoleRegion):
            raise SynthesisInputError(f"region must be a PoleRegion or dict, got {type(self.region).__name__}")
        choices = {
            "objective": ("min_gain", "feasibility", "min_gamma", "guaranteed_cost"),
            "vertices": ("extreme", "all"),
            "scaling": ("balance", "none"),
        }
        for k, allowed in choices.items():
            if getattr(self, k) not in allowed:
                raise SynthesisInputError(f"{k} must be one of {allowed}, got {getattr(self, k)!r}")
        if self.max_gain is not None and not (isinstance(self.max_gain, (int, float)) and self.max_gain > 0):
            raise SynthesisInputError(f"max_gain must be a positive number or None, got {self.max_gain!r}")
        if self.hinf is not None:
            h = self.hinf
            ok = (
                isinstance(h, dict)
                and set(h) <= {"w", "z", "u_weight", "gamma"}
                and isinstance(h.get("w"), str)
                and isinstance(h.get("z"), (list, tuple))
                and all(isinstance(z, str) for z in h["z"])
                and all(
                    k not in h or h[k] is None and k == "gamma" or is_positive_number(h[k])
                    for k in ("u_weight", "gamma")
                )
            )
            if not ok:
                raise SynthesisInputError(
                    f"spec {self.name!r}: hinf must be {{w = state, z = [states], u_weight = "
                    f"positive number, gamma = positive number (optional)}}, got {h!r}"
                )
        if self.objective == "min_gamma" and self.hinf is None:
            raise SynthesisInputError("objective 'min_gamma' needs an hinf channel")
        if self.solver_options is not None:
            ok = isinstance(self.solver_options, dict) and all(
                isinstance(k, str) and isinstance(v, (bool, int, float, str)) for k, v in self.solver_options.items()
            )
            if not ok:
                raise SynthesisInputError(
                    f"solver_options must be a table of option = number/bool/string, got {self.solver_options!r}"
                )
        if not is_positive_number(self.lyapunov_bound):
            raise SynthesisInputError(f"lyapunov_bound must be a positive number, got {self.lyapunov_bound!r}")
        if not (is_positive_number(self.cost_gap) and self.cost_gap < 1):
            raise SynthesisInputError(
                f"cost_gap must be a number in (0, 1) (the returned cost is within "
                f"1 / (1 - cost_gap) of the best), got {self.cost_gap!r}"
            )
        solver = self.solver
        if central != (solver == "central_path"):
            raise SynthesisInputError(
                f"spec {self.name!r}: objective {self.objective!r} with solver {solver!r}: 'guaranteed_cost' is "
                f"solved by solver='central_path' (its vertex optimum is not unique, see LMISpec), the other "
                f"objectives by a cvxpy solver such as 'CLARABEL'; leave solver out for the default"
            )
        if central and self.solver_options is not None and not set(self.solver_options) <= {"tol", "max_steps"}:
            raise SynthesisInputError(
                f"spec {self.name!r}: solver 'central_path' takes the options tol and "
                f"max_steps, got {sorted(self.solver_options)}"
            )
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


def _inequalities(As, Bs, X, Y, spec, bmat, *, gamma=None, channel=None, cost=None) -> list:
    """``(name, F)`` for every matrix inequality ``F < 0`` of the spec on every vertex.

    One set of formulas for both solvers: X, Y are cvxpy variables (``bmat =
    cp.bmat``) or numpy arrays (``bmat = np.block``).
    """
    region = spec.region
    out = []
    for k, (A, B) in enumerate(zip(As, Bs)):
        M = A @ X + B @ Y
        He = M + M.T
        if region.decay_rate is not None or region.min_damping is None:  # every region is inside Re s < 0
            out.append((f"shift[{k}]", He + 2 * (region.decay_rate or 0.0) * X))
        if region.max_frequency is not None:
            r = region.max_frequency
            out.append((f"disk[{k}]", bmat([[-r * X, M], [M.T, -r * X]])))
        if region.min_damping is not None:
            th = math.acos(region.min_damping)
            sn, c = math.sin(th), math.cos(th)
            out.append((f"cone[{k}]", bmat([[sn * He, c * (M - M.T)], [c * (M.T - M), sn * He]])))
        if channel is not None:
            Bw, Cz, Dzu = channel
            nz = Cz.shape[0]
            Z = Cz @ X + Dzu @ Y
            out.append(
                (
                    f"hinf[{k}]",
                    bmat(
                        [
                            [He, Bw, Z.T],
                            [Bw.T, -gamma * np.eye(1), np.zeros((1, nz))],
                            [Z, np.zeros((nz, 1)), -gamma * np.eye(nz)],
                        ]
                    ),
                )
            )
        if cost is not None:
            Qh, rh = cost
            nq = Qh.shape[0]
            out.append(
                (
                    f"cost[{k}]",
                    bmat(
                        [
                            [He, (Qh @ X).T, rh * Y.T],
                            [Qh @ X, -np.eye(nq), np.zeros((nq, 1))],
                            [rh * Y, np.zeros((1, nq)), -np.eye(1)],
                        ]
                    ),
                )
            )
    return out


@one_blas_thread()  # small dense matrices: BLAS threads only cost (robust_hsv.parallel.one_blas_thread)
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
        building), ``compile_time_s`` (cvxpy, or building the affine LMI data),
        ``solver_time_s``, ``lmi_residual`` (largest eigenvalue of any LMI at
        the solution, scaled units, <= 0 is satisfied), per-member
        ``worst_margin`` (distance of the worst closed-loop pole inside the
        region), the gain norm and the vertices used; for 'guaranteed_cost'
        also ``cost_bound``, ``cost_lower_bound`` and ``newton_steps``.
    """
    if not isinstance(spec, LMISpec):
        raise TypeError(f"design_lmi takes an LMISpec, got {type(spec).__name__}")
    diag = {}
    t0 = time.perf_counter()
    ms = pick_members(members, spec.members)
    dms = [
        design_model(m, elastic_modes=spec.elastic_modes, h=spec.h, unmodelled=spec.unmodelled, outputs=[]) for m in ms
    ]
    states = dms[0].states
    use = _extreme(dms) if spec.vertices == "extreme" else list(range(len(dms)))
    S = balancing_scaling([d.sys.A for d in dms]) if spec.scaling == "balance" else identity_scaling(len(states))
    d = S.d
    Asc, Bsc = zip(*(S.state_matrices(dms[i].sys.A, dms[i].sys.B) for i in use))
    channel = None
    if spec.hinf is not None:
        Bw, Cz, Dzu = _hinf_channel(spec, list(states))
        channel = (Bw / d[:, None], Cz * d[None, :], Dzu)
    cost = None
    if spec.objective == "guaranteed_cost":
        Qm, Rm = state_weights(spec.Q, spec.R, states)
        q = np.diag(Qm)
        keep = q > 0
        cost = ((np.diag(np.sqrt(q)) * d[None, :])[keep], math.sqrt(float(Rm[0, 0])))  # Q^1/2 D, R^1/2
    diag["build_time_s"] = time.perf_counter() - t0
    result = functools.partial(_finish, spec, ms, dms, use, S, diag)
    if spec.objective == "guaranteed_cost":
        return _central_cost(spec, Asc, Bsc, channel, cost, diag, result)
    return _cvxpy_lmi(members, spec, Asc, Bsc, channel, diag, result)


def _cvxpy_lmi(members, spec, Asc, Bsc, channel, diag, result):
    """The objectives solved by cvxpy (Clarabel by default): min_gain, feasibility, min_gamma."""
    import cvxpy as cp  # cvxpy takes ~1 s to import: only the cvxpy path loads it

    n = Asc[0].shape[0]
    X = cp.Variable((n, n), symmetric=True)
    Y = cp.Variable((1, n))
    gamma = None
    if channel is not None:
        g_fix = spec.hinf.get("gamma")
        gamma = cp.Variable(nonneg=True) if g_fix is None else float(g_fix)
    lmis = _inequalities(Asc, Bsc, X, Y, spec, cp.bmat, gamma=gamma, channel=channel)
    cons = [(E + E.T) / 2 << -spec.margin * np.eye(E.shape[0]) for _, E in lmis]  # symmetric; cvxpy wants it said
    cons.append(X >> np.eye(n))  # normalization: the LMIs are homogeneous in (X, Y)
    mu = None
    if spec.max_gain is not None or spec.objective == "min_gain":
        # ||K_s|| <= sqrt(mu) in the balanced coordinates: X >= I and [[mu, Y], [Y', X]] >= 0.
        # (The same bound on the physical K needs X >= D^-2, entries from 1e-7 to 1e6: Clarabel fails on it.)
        mu = cp.Variable(nonneg=True)
        G = cp.bmat([[mu * np.eye(1), Y], [Y.T, X]])
        cons.append((G + G.T) / 2 >> 0)
        if spec.max_gain is not None:
            cons.append(mu <= float(spec.max_gain) ** 2)
    objective = {"min_gain": mu, "min_gamma": gamma if isinstance(gamma, cp.Variable) else None}.get(spec.objective)
    prob = cp.Problem(cp.Minimize(objective if objective is not None else 0), cons)
    opts = dict(spec.solver_options or {})
    advice = [
        ("scaling='balance'" if spec.scaling != "balance" else ""),
        ("fewer elastic modes in the design model" if len(spec.elastic_modes) > 1 else ""),
    ]
    opts["advice"] = advice
    res = solve(prob, solver=spec.solver, time_limit_s=spec.time_limit_s, **opts)
    diag.update(
        compile_time_s=res.compile_time_s,
        solver_time_s=res.solver_time_s,
        solver=res.solver,
        solver_status=res.solver_status,
        n_lmis=len(lmis),
    )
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
        diag.update(
            compile_time_s=res.compile_time_s + res2.compile_time_s,
            solver_time_s=res.solver_time_s + res2.solver_time_s,
            solver_status_backoff=res2.solver_status,
        )
        if res2.status.has_controller:
            res = res2
        else:
            for v, val in first:
                v.value = val
    diag["solve_time_s"] = diag["compile_time_s"] + diag["solver_time_s"]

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
            return result(
                Status.INFEASIBLE,
                msg=f"the region cannot be met: a feasibility pass (objective 'feasibility', same region "
                f"and constraints) says {feas.message or 'infeasible'}; the {spec.objective} solve had "
                f"ended: {res.message}",
            )
        if feas.status.has_controller:
            res = dataclasses.replace(
                res,
                message=f"{res.message} (the region itself is feasible: objective 'feasibility' finds a controller)",
            )
    if not res.status.has_controller:
        return result(res.status, msg=res.message or f"{res.solver} returned '{res.solver_status}'")
    Xv, Yv = X.value, Y.value
    if Xv is None or Yv is None or not np.all(np.isfinite(Xv)) or not np.all(np.isfinite(Yv)):
        return result(Status.FAILED, msg=f"{res.solver} reported '{res.solver_status}' but returned no usable X, Y")
    if isinstance(gamma, cp.Variable):
        diag["gamma"] = float(gamma.value)
    elif gamma is not None:
        diag["gamma"] = gamma
    return result(
        res.status,
        X=(Xv + Xv.T) / 2,
        Y=Yv,
        msg=res.message,
        residuals=_residuals(Asc, Bsc, (Xv + Xv.T) / 2, Yv, spec, gamma=diag.get("gamma"), channel=channel),
    )


def _residuals(Asc, Bsc, X, Y, spec, **kw) -> float | None:
    """The largest eigenvalue of any LMI at (X, Y), recomputed in floating point (<= 0: satisfied)."""
    vals = [
        float(np.max(np.linalg.eigvalsh((F + F.T) / 2))) for _, F in _inequalities(Asc, Bsc, X, Y, spec, np.block, **kw)
    ]
    return max(vals) if vals else None


def _svec_basis(n: int) -> np.ndarray:
    """Basis of the symmetric n x n matrices: E[k] = e_i e_j' + e_j e_i' (i < j), e_i e_i' (i = j)."""
    iu = np.triu_indices(n)
    E = np.zeros((len(iu[0]), n, n))
    k = np.arange(len(iu[0]))
    E[k, iu[0], iu[1]] = 1.0
    E[k, iu[1], iu[0]] = 1.0
    return E


def _central_cost(spec, Asc, Bsc, channel, cost, diag, result):
    """'guaranteed_cost' on the central path: a unique, strictly feasible minimizer (see LMISpec.objective).

    minimize f = tr(X^-1) + mu phi(X, Y), phi the log barrier of every LMI and of 0 < X < lyapunov_bound I,
    with mu nu = cost_gap f at the solution (nu: the barrier's degree, the LMIs' sizes summed): the best
    guaranteed cost over the same set is at least f - mu nu = (1 - cost_gap) f.
    """
    t0 = time.perf_counter()
    n = Asc[0].shape[0]
    bound = float(spec.lyapunov_bound)
    gamma = spec.hinf.get("gamma") if spec.hinf is not None else None
    if channel is not None and gamma is None:
        raise SynthesisInputError("objective 'guaranteed_cost' with an hinf channel needs its gamma (a number)")
    frame = _CostFrames(Asc, Bsc, channel, cost, gamma, bound, spec)
    opts = dict(spec.solver_options or {})
    steps = int(opts.get("max_steps", 400))
    diag["compile_time_s"] = time.perf_counter() - t0
    t1 = time.perf_counter()
    try:
        # one BLAS thread: design_lmi, the only caller, runs within one_blas_thread (see _barrier)
        _, lmis, x0, _ = frame(np.concatenate([np.eye(n)[np.triu_indices(n)] * min(1.0, bound / 2), np.zeros(n)]))
        shifted = {L.name for L in lmis if not L.name.startswith("X ")}
        deadline = t1 + float(spec.time_limit_s)  # the spec's time limit, as the cvxpy solvers get it
        start = strictly_feasible_point(lmis, x0, shifted=shifted, max_steps=steps, deadline=deadline)
        r = central_point(
            frame, start, float(spec.cost_gap), max_steps=steps, tol=float(opts.get("tol", 1e-10)), deadline=deadline
        )
    except TimeLimitReached:
        took = time.perf_counter() - t1
        diag.update(solver="central_path", solver_status="time_limit", solver_time_s=took)
        return result(
            Status.FAILED,
            msg=f"the central-path solve reached its time limit (time_limit_s = "
            f"{float(spec.time_limit_s):g} s) after {took:.2f} s: give it more time",
        )
    except NoInterior as exc:
        diag.update(solver="central_path", solver_status="infeasible", solver_time_s=time.perf_counter() - t1)
        return result(
            Status.INFEASIBLE, msg=f"infeasible: no point lies strictly inside every LMI with X < {bound:g} I ({exc})"
        )
    except BarrierError as exc:
        diag.update(solver="central_path", solver_status="failed", solver_time_s=time.perf_counter() - t1)
        return result(
            Status.FAILED,
            msg=f"the central-path solve failed: {exc}. Try a smaller lyapunov_bound, a "
            f"larger cost_gap or fewer elastic modes in the design model",
        )
    X, Y = frame.unpack(r.x)
    f = float(np.trace(np.linalg.inv(X)))
    nu = sum(L.size for L in lmis)
    diag.update(
        solver="central_path",
        solver_status="optimal",
        solver_time_s=time.perf_counter() - t1,
        newton_steps=r.newton_steps,
        newton_decrement=r.decrement,
        n_lmis=len(lmis),
        barrier_mu=r.mu,
        cost_bound=f,
        cost_lower_bound=f - r.mu * nu,
    )
    diag["solve_time_s"] = diag["compile_time_s"] + diag["solver_time_s"]
    return result(
        Status.OPTIMAL, X=X, Y=Y, residuals=_residuals(Asc, Bsc, X, Y, spec, gamma=gamma, channel=channel, cost=cost)
    )


class _CostFrames:
    """The guaranteed-cost LMIs in the frame centred on a point (X, Y): X = L Xt L', Y = Yt L', L L' = X.

    Each LMI is congruent to itself in the new variables (A -> L^-1 A L, B -> L^-1 B, Q^1/2 -> Q^1/2 L,
    Bw -> L^-1 Bw, Cz -> Cz L; the bound X < b I -> Xt < b L^-1 L^-T), and the objective tr(X^-1) is
    tr(Xt^-1 M) with M = L^-1 L^-T: the central point is the same, and at Xt = I the barrier's Hessian
    in Xt is well scaled however far apart X's eigenvalues lie.
    """

    def __init__(self, As, Bs, channel, cost, gamma, bound, spec):
        self.As, self.Bs, self.channel, self.cost = As, Bs, channel, cost
        self.gamma, self.bound, self.spec = gamma, bound, spec
        self.n = As[0].shape[0]
        self.E = _svec_basis(self.n)
        self.nx = self.E.shape[0]

    def unpack(self, x):
        return np.tensordot(x[: self.nx], self.E, axes=(0, 0)), x[self.nx :].reshape(1, self.n)

    def __call__(self, x):
        n, nx, E = self.n, self.nx, self.E
        X, Y = self.unpack(x)
        L = np.linalg.cholesky(X)
        Li = np.linalg.inv(L)
        As = [Li @ A @ L for A in self.As]
        Bs = [Li @ B for B in self.Bs]
        channel = None if self.channel is None else (Li @ self.channel[0], self.channel[1] @ L, self.channel[2])
        cost = (self.cost[0] @ L, self.cost[1])
        M = Li @ Li.T
        Bt = self.bound * M
        m = nx + n
        spec, gamma = self.spec, self.gamma

        def all_lmis(xt):
            Xt, Yt = self.unpack(xt)
            ineq = _inequalities(As, Bs, Xt, Yt, spec, np.block, gamma=gamma, channel=channel, cost=cost)
            return [(name, -F) for name, F in ineq] + [("X > 0", Xt), ("X < lyapunov_bound I", Bt - Xt)]

        lmis = affine_lmis(all_lmis, m)

        def objective(xt, hess=True):  # tr(Xt^-1 M)
            Xt = np.tensordot(xt[:nx], E, axes=(0, 0))
            try:
                C = np.linalg.cholesky(Xt)
            except np.linalg.LinAlgError:
                return np.inf, None, None
            Ci = np.linalg.inv(C)
            Z = Ci.T @ Ci
            f = float(np.sum(Z * M))
            if not hess:
                return f, None, None
            ZMZ = Z @ M @ Z
            g = np.zeros(m)
            g[:nx] = -np.einsum("kij,ji->k", E, ZMZ)  # -tr(E_k Z M Z)
            A1 = (Z @ E @ Z).reshape(nx, -1)  # Z E_i Z
            A2 = (M @ Z @ E).reshape(nx, -1)  # M Z E_j
            Hx = A1 @ A2.T  # tr(Z E_i Z E_j Z M)
            H = np.zeros((m, m))
            H[:nx, :nx] = Hx + Hx.T
            return f, g, H

        xt = np.concatenate([np.eye(n)[np.triu_indices(n)], (Y @ Li.T).ravel()])

        def back(xt):
            Xt, Yt = self.unpack(xt)
            Xn = L @ Xt @ L.T
            return np.concatenate([((Xn + Xn.T) / 2)[np.triu_indices(n)], (Yt @ L.T).ravel()])

        return objective, lmis, xt, back


def _finish(spec, ms, dms, use, S, diag, status, *, X=None, Y=None, msg="", residuals=None):
    """The Design: from the solver's (X, Y), the gain, verified by the closed-loop eigenvalues of every member."""
    result = design_result(
        spec, "lmi", model_info(ms, dms[0], states=dms[0].states, scaling=spec.scaling), diag, ms[0].data_identity
    )
    diag["vertices_used"] = [[ms[i].mach, ms[i].alpha0] for i in use]
    diag["n_states"] = len(dms[0].states)
    if X is None:
        return result(status, msg=msg)
    region = spec.region
    diag["lmi_residual"] = residuals
    diag["x_min_eig"] = float(np.min(np.linalg.eigvalsh(X)))
    diag["lyapunov_X_scaled"] = X.tolist()  # the certificate: the common Lyapunov matrix (scaled states)
    Ks = np.linalg.solve(X.T, Y.T).T  # Y X^-1
    K = S.gain_to_physical(Ks)
    diag["gain_norm"] = float(np.linalg.norm(K, 2))
    diag["gain_norm_scaled"] = float(np.linalg.norm(Ks, 2))
    diag["scaling_d"] = [float(x) for x in S.d]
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
    ctrl = static_gain(K, dms[0].states, spec.name)
    if bad:
        return result(
            Status.FAILED,
            msg=f"{diag.get('solver')} said '{diag.get('solver_status')}' but the closed "
            f"loop leaves the region: {bad[0][0]} has {bad[0][1][1]} at "
            f"{bad[0][1][0]:.4g}",
        )
    if status is Status.OPTIMAL and residuals is not None and residuals > 0:
        status = Status.INACCURATE
    msg = "" if status is Status.OPTIMAL else (msg or "LMI residual slightly positive; eigenvalues verified")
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
