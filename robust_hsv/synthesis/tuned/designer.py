"""design_tuned: the search (SLSQP, Nelder-Mead, differential evolution) and the tuned Design.

Part of :mod:`robust_hsv.synthesis.tuned` (the package docstring says what the method does).
"""

from __future__ import annotations

import copy
import time

import control as ct
import numpy as np
import scipy.optimize

from robust_hsv.synthesis.common import pick_members
from robust_hsv.synthesis.design import Design, DesignModelInfo, Status
from robust_hsv.synthesis.tuned.spec import FLAGS, TunedSpec
from robust_hsv.synthesis.tuned.structure import controller_from_values
from robust_hsv.synthesis.tuned.objective import TuningProblem
from robust_hsv.synthesis.tuned.robust import add_spec_points, robust_tune, structural_sets
from robust_hsv.analysis.loops import closed_loop
from robust_hsv.analysis.norms import hinf_norm
from robust_hsv.errors import MissingDependencyError
from robust_hsv.parallel import one_blas_thread, side_by_side


# ----------------------------------------------------------------------------- the designer


def _slsqp(prob: TuningProblem, x0, max_evaluations: int):
    """min t subject to s_i(x) <= t for every shortfall (the epigraph of the worst case), x in [0, 1]^n.

    Gradients by forward differences (step 1e-4 in the scaled parameters: the grid terms are piecewise smooth,
    a smaller step only sees interpolation noise).
    """
    n = x0.size
    h = 1e-4
    start = prob.evaluations

    def jac_s(z):
        x = z[:n]
        s0 = prob.shortfalls(x)
        J = np.empty((s0.size, n))
        for i in range(n):
            xp = x.copy()
            step = h if x[i] + h <= 1 else -h
            xp[i] += step
            J[:, i] = (prob.shortfalls(xp) - s0) / step
        prob.shortfalls(x)  # leave the cache at x
        return np.hstack([-J, np.ones((s0.size, 1))])

    z0 = np.append(x0, prob.shortfalls(x0).max())
    cons = {"type": "ineq", "fun": lambda z: z[n] - prob.shortfalls(z[:n]), "jac": jac_s}
    iters = max(1, max_evaluations // (n + 2))
    best = [z0[:n].copy(), float(prob.shortfalls(x0).max())]

    def track(z):
        v = float(prob.shortfalls(z[:n]).max())
        if v < best[1]:
            best[0], best[1] = z[:n].copy(), v
        if prob.evaluations - start > max_evaluations:
            raise _Budget

    try:
        scipy.optimize.minimize(
            lambda z: z[n],
            z0,
            jac=lambda z: np.r_[np.zeros(n), 1.0],
            method="SLSQP",
            bounds=[(0.0, 1.0)] * n + [(None, None)],
            constraints=[cons],
            callback=track,
            options={"maxiter": iters, "ftol": 1e-6},
        )
    except _Budget:
        pass
    return best[0], best[1]


class _Budget(Exception):
    """The evaluation budget of one start is spent."""


def _local_search(args):
    """One local search from ``x0`` (a top-level function: an executor may run it in another process, on its
    own copy of ``prob``). Returns (worst shortfall, x, label, evaluations it used)."""
    prob, x0, optimizer, budget, label = args
    n = x0.size
    start = prob.evaluations
    if optimizer == "nelder-mead":
        r = scipy.optimize.minimize(
            prob.objective,
            x0,
            method="Nelder-Mead",
            bounds=[(0.0, 1.0)] * n,
            options={"maxfev": budget, "xatol": 1e-5, "fatol": 1e-6, "adaptive": n > 4},
        )
        x = np.clip(r.x, 0, 1)
    else:
        x, _ = _slsqp(prob, x0, budget)
    return float(prob.shortfalls(x).max()), x, label, prob.evaluations - start


def _search(prob: TuningProblem, spec: TunedSpec, diag: dict, executor=None):
    """Local searches from the start values and seeded random starts; the best by worst shortfall.

    The starts are independent: ``executor`` (any ``concurrent.futures.Executor``) runs them at once; the
    starts are drawn before any runs, so the result is the same on every executor.
    """
    n = len(prob.free)
    if n == 0:
        x = prob.x_of(prob.values())
        return x, float(prob.shortfalls(x).max()), []
    rng = np.random.default_rng(spec.seed)
    starts = [prob.x_of(prob.values())] + [rng.uniform(0, 1, n) for _ in range(spec.starts - 1)]
    if spec.optimizer == "differential_evolution":
        r = scipy.optimize.differential_evolution(
            prob.objective,
            [(0.0, 1.0)] * n,
            seed=spec.seed,
            maxiter=max(1, spec.max_evaluations // (15 * n)),
            polish=False,
            x0=starts[0],
            tol=1e-8,
        )
        starts = [np.clip(r.x, 0, 1)]
    # each search on its own (shallow) copy: its cache and counter are its own, the arrays are shared read-only
    # -- threads may run them at once; processes get copies anyway
    # the first start here, the others through the executor (one start alone: here, not sent to a worker)
    out = side_by_side(
        _local_search,
        [(copy.copy(prob), x0, spec.optimizer, spec.max_evaluations, f"start {k}") for k, x0 in enumerate(starts)],
        executor=executor,
    )
    prob.evaluations += sum(r[3] for r in out)
    runs = sorted(((f, x, lab) for f, x, lab, _ in out), key=lambda r: r[0])
    diag["starts"] = [{"start": s, "worst_shortfall": f} for f, _, s in runs]
    return runs[0][1], runs[0][0], runs


@one_blas_thread()  # small dense matrices: BLAS threads only cost (robust_hsv.parallel.one_blas_thread)
def design_tuned(members, spec: TunedSpec, *, executor=None) -> Design:
    """Tune a fixed-structure controller over every member of the design set.

    Parameters
    ----------
    members : Family or sequence of Members
        With the sensor stations of ``spec.stations`` (``family(sensor_stations=spec.sensor_stations())``).
    spec : TunedSpec
    executor : concurrent.futures.Executor, optional
        Runs the multi-starts at once (:mod:`robust_hsv.parallel`), and the robust rounds' analysis of each
        Mach number; a Mach-scheduled design's Mach numbers are tuned side by side instead (the first here:
        :func:`~robust_hsv.parallel.side_by_side`). Default one after the other, here. The result is the same
        either way.

    Returns
    -------
    Design
        Controller from the gyro signals to ``delta_cmd`` (stages, sensor model and delay included).
        Diagnostics: ``parameters`` (name -> value), ``at_bound`` (parameters within 0.1 % of a bound),
        ``objective`` (worst normalized shortfall: <= 0 means every tuning target is met),
        ``exact_check_unstable`` (the scaled/rotated loops the eigenvalue check found unstable),
        ``binding`` (the member and requirement of the worst shortfall; also as data in
        ``binding_requirement`` and ``binding_member``), ``shortfalls`` (per requirement,
        worst over members), per-start objectives, ``evaluations``, ``solve_time_s``. Status ``optimal``
        when every target is met and every closed loop is stable, ``infeasible`` (with no controller)
        when the best point leaves a member unstable, ``inaccurate`` when stable but a target is short
        (the shortfall is in the diagnostics and the message).
    """
    if not isinstance(spec, TunedSpec):
        raise TypeError(f"design_tuned takes a TunedSpec, got {type(spec).__name__}")
    ms = pick_members(members, spec.members)
    info = DesignModelInfo(
        members=tuple((m.mach, m.alpha0) for m in ms),
        states=(),
        h="keep",
        elastic_modes=tuple(range(1, 8)),
        unmodelled="none",
        sensor_stations=spec.stations,
        scaling="none",
    )
    ident = ms[0].data_identity
    groups = (
        [[m for m in ms if m.mach == mach] for mach in sorted({m.mach for m in ms})]
        if spec.schedule == "mach"
        else [ms]
    )
    if executor is not None and len(groups) > 1:  # a Mach-scheduled design: its Mach numbers side by side
        runs = side_by_side(_tune_group, [(g, spec, members) for g in groups], executor=executor)
    else:
        runs = [_tune(g, spec, executor, members) for g in groups]
    if spec.schedule == "mach":
        diag = {f"mach_{g[0].mach:g}": d for g, (_, d) in zip(groups, runs)}
        for k in ("build_time_s", "solve_time_s"):
            diag[k] = sum(d[k] for _, d in runs)
        worst = max(runs, key=lambda r: r[1]["objective"])[1]
        for k in ("objective", "binding", "closed_loop_abscissa"):
            diag[k] = worst[k]
        diag["exact_check_unstable"] = [x for _, d in runs for x in d["exact_check_unstable"]]
    else:
        diag = runs[0][1]
    unstable = [n for _, d in runs for n in d["unstable"]]
    if unstable:
        return Design(
            spec.name,
            "tuned",
            None,
            info,
            spec.to_dict(),
            Status.INFEASIBLE,
            diag,
            f"no stabilizing controller of this structure found: unstable on {unstable} "
            f"(worst shortfall {diag['objective']:.3g}, binding {diag['binding']})",
            data_identity=ident,
        )
    Ks = [controller_from_values(spec, vals) for vals, _ in runs]
    schedule = tuple((g[0].mach, K) for g, K in zip(groups, Ks)) if spec.schedule == "mach" else ()
    if diag["objective"] <= 0 and not diag["exact_check_unstable"]:
        status, msg = Status.OPTIMAL, ""
    elif diag["objective"] <= 0:
        status, msg = (
            Status.INACCURATE,
            (
                "grid margins met, but the eigenvalue check of the exact margins is "
                "unstable: " + ", ".join(diag["exact_check_unstable"][:3])
            ),
        )
    else:
        status, msg = (
            Status.INACCURATE,
            (f"tuning targets not all met: worst shortfall {100 * diag['objective']:.0f} % ({diag['binding']})"),
        )
    return Design(
        spec.name, "tuned", Ks[0], info, spec.to_dict(), status, diag, msg, data_identity=ident, schedule=schedule
    )


def _tune_group(task):
    """One Mach number's group of a scheduled design, tuned (a module-level function: a worker runs it)."""
    ms, spec, family = task
    return _tune(ms, spec, None, family)


def _tune(ms, spec: TunedSpec, executor=None, family=None):
    """Tune the spec's structure over the members ``ms``: (parameter values, diagnostics). ``family``: every
    member given (robust tuning's structural set is the alpha0 spread of all of them at ``ms``' Mach numbers,
    as the validation's is, not only of those tuned over)."""
    diag = {}
    t0 = time.perf_counter()
    starts = {}
    if spec.schedule == "mach":
        starts = next((v for k, v in spec.mach_starts.items() if float(k) == ms[0].mach), {})
    prob = TuningProblem(ms, spec, starts=starts)
    diag["build_time_s"] = time.perf_counter() - t0
    diag["targets"] = dict(prob.targets)
    t1 = time.perf_counter()
    if spec.robust:  # the spec's worst cases join the members before the first search
        machs = {m.mach for m in ms}
        sets = structural_sets([m for m in family if m.mach in machs], data=getattr(family, "data", None))
        added = add_spec_points(prob, spec, sets)
    x, f, _ = _search(prob, spec, diag, executor)
    if spec.robust:
        x, diag["robust"] = robust_tune(prob, spec, sets, x, _slsqp, added=added, executor=executor)
    diag["solve_time_s"] = time.perf_counter() - t1
    vals = prob.values(x)
    short = prob.evaluate(vals)
    diag["evaluations"] = prob.evaluations
    flags = {k: v for k, v in short.items() if k[1] in FLAGS}
    graded = {k: v for k, v in short.items() if k[1] not in FLAGS}
    diag["objective"] = float(max(graded.values()))
    worst = max(graded, key=graded.get)
    diag["binding"] = f"{worst[1]} on {worst[0]}"
    diag["binding_requirement"], diag["binding_member"] = worst[1], worst[0]
    per_req = {}
    for (_mname, req), v in graded.items():
        per_req[req] = max(per_req.get(req, -np.inf), v)
    diag["shortfalls"] = per_req
    diag["exact_check_unstable"] = sorted({f"{r} on {m}" for (m, r), v in flags.items() if v > 0})
    diag["parameters"] = vals
    diag["at_bound"] = [
        p.name for p in prob.free if min(abs(vals[p.name] - p.lo), abs(vals[p.name] - p.hi)) <= 1e-3 * (p.hi - p.lo)
    ]
    if spec.hinf:
        diag["hinf"] = _hinf_check(ms, spec, prob, vals)
    absc = prob.abscissae(vals)
    diag["closed_loop_abscissa"] = max(absc.values())
    diag["unstable"] = sorted(n for n, a in absc.items() if a >= 0)
    return vals, diag


def _hinf_check(ms, spec: TunedSpec, prob: TuningProblem, vals: dict) -> list:
    """Each hinf goal after tuning: the grid peak on the worst member, and (no band) the exact norm there."""
    K = controller_from_values(spec, vals)
    by_name = {m.name: m for m in ms}
    out = []
    for g, (pk, name) in zip(spec.hinf, prob.hinf_peaks(vals)):
        row = {"to": g["to"], "max": g["max"], "grid_peak": pk, "member": name, "norm": None}
        if g.get("band_rad_s") is None:
            cl = closed_loop(by_name[name].sys, K)
            k = list(cl.output_labels).index(g["to"])
            try:
                row["norm"] = g.get("weight", 1.0) * hinf_norm(ct.ss(cl.A, cl.B, cl.C[k : k + 1], cl.D[k : k + 1]))
            except MissingDependencyError as exc:
                row["norm_check"] = str(exc)
        out.append(row)
    return out
