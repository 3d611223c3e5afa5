"""Thin cvxpy backend: solve, map the solver's status into ours through one table, time the phases.

Only a real solver failure raises inside cvxpy; here it becomes a ``failed``
result carrying the solver's words, never a traceback from design code.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

from robust_hsv.errors import InputError
from robust_hsv.synthesis.design import Status
import warnings

__all__ = ["SolveResult", "solve", "STATUS_MAP", "SOLVER_NAMES"]

#: cvxpy's solvers that take semidefinite cones (whether installed is checked when solving).
SOLVER_NAMES = ("CLARABEL", "SCS", "MOSEK", "CVXOPT", "SDPA", "COPT")

#: cvxpy's statuses (cvxpy/settings.py) -> ours. A solution is present only
#: for the first two; the caller still verifies it before calling it optimal.
STATUS_MAP = {
    "optimal": Status.OPTIMAL,
    "optimal_inaccurate": Status.INACCURATE,
    "infeasible": Status.INFEASIBLE,
    "infeasible_inaccurate": Status.INFEASIBLE,
    "unbounded": Status.FAILED,
    "unbounded_inaccurate": Status.FAILED,
    "user_limit": Status.FAILED,
    "infeasible_or_unbounded": Status.INFEASIBLE,
}


@dataclass(frozen=True)
class SolveResult:
    status: Status
    solver_status: str
    solver: str
    compile_time_s: float
    solver_time_s: float
    message: str = ""


def _words(exc) -> str:
    """cvxpy's SolverError text without its own advice (ours follows it)."""
    return str(exc).split(". Try another solver")[0].rstrip(".")


def _solve(problem, name, opts):
    with warnings.catch_warnings():
        # "Solution may be inaccurate": the status says it, and the caller verifies the result
        warnings.simplefilter("ignore", UserWarning)
        problem.solve(solver=name, **opts)


def solve(problem, *, solver: str = "CLARABEL", time_limit_s: float = 60.0, advice=None, **options) -> SolveResult:
    """Solve a cvxpy problem and report our status, the solver's status and where the time went.

    ``advice`` : sequence of str, optional
        What the caller suggests trying when the solver fails (it knows which settings are already
        in use, so nothing already set is suggested); default: another solver.
    """
    import cvxpy as cp  # cvxpy takes ~1 s to import: only the LMI methods that solve with it load it

    name = solver.upper()
    other = "SCS" if name == "CLARABEL" else "CLARABEL"
    tips = [a for a in (advice if advice is not None else []) if a] + [f"solver='{other}'"]
    tip = "Try " + ", ".join(tips[:-1]) + (" or " if len(tips) > 1 else "") + tips[-1]
    if name not in cp.installed_solvers():
        return SolveResult(
            Status.FAILED,
            "not installed",
            name,
            0.0,
            0.0,
            f"solver {name} is not installed; installed: {cp.installed_solvers()}",
        )
    opts = dict(options)
    if name == "CLARABEL":
        opts.setdefault("time_limit", float(time_limit_s))
    elif name == "SCS":
        opts.setdefault("time_limit_secs", float(time_limit_s))
    t0 = time.perf_counter()
    retried = ""
    try:
        _solve(problem, name, opts)
    except TypeError as exc:  # an option the solver does not know (cvxpy passes them through)
        if not options:
            raise
        raise InputError(f"solver {name} refused the options {sorted(options)}: {exc}") from None
    except cp.error.SolverError as exc:
        if name != "CLARABEL" or "static_regularization_constant" in opts:  # nothing left to retry with
            total = time.perf_counter() - t0
            return SolveResult(Status.FAILED, "solver_error", name, total, 0.0, f"{name} failed: {_words(exc)}. {tip}")
        # Clarabel's numerical failures on these SDPs (measured: the borderline-infeasible 10-member
        # region with decay 0.3, cone 0.012, disk 400) go away with a little more static
        # regularization (default 1e-8); it then ends with a definite status
        retried = " (after a retry with static_regularization_constant=1e-7)"
        try:
            _solve(problem, name, dict(opts, static_regularization_constant=1e-7))
        except cp.error.SolverError as exc2:
            total = time.perf_counter() - t0
            return SolveResult(
                Status.FAILED, "solver_error", name, total, 0.0, f"{name} failed twice: {_words(exc2)}. {tip}"
            )
    total = time.perf_counter() - t0
    st = problem.status
    stats = problem.solver_stats
    solver_time = float(stats.solve_time) if stats is not None and stats.solve_time is not None else float("nan")
    compile_time = total - solver_time if solver_time == solver_time else total
    mapped = STATUS_MAP.get(st, Status.FAILED)
    msg = "" if mapped in (Status.OPTIMAL,) else f"{name} returned status '{st}'{retried}"
    return SolveResult(mapped, st, name, compile_time, solver_time, msg)
