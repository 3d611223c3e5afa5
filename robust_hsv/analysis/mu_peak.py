"""The peak of the converged D-G bound over frequency: what the certified coverage of
:mod:`robust_hsv.analysis.mu` starts from and rises to, so that its margin does not depend on where a
quasi-Newton minimization stopped.

:func:`_converged_peak` is the grid's highest converged bound (every bound is above its converged value, so the
points are taken highest first until none is above the highest converged value so far); :func:`_local_peak` is
the local maximum of the converged bound over frequency around a point the grid missed. Both converge the bound
of one matrix by :func:`~robust_hsv.analysis.dg_sdp.dg_converged` (semidefinite programs with a dual proof of
the gap).
"""

from __future__ import annotations

import functools

import numpy as np
from scipy.optimize import minimize_scalar

from robust_hsv.analysis.closed_lft import ClosedLFT
from robust_hsv.analysis.dg_sdp import dg_converged
from robust_hsv.analysis.mu_bound import certificate_bound, complex_companion, dg_bound

__all__ = ["CONVERGE_POINTS", "CONVERGE_PROGRAMS"]

#: With ``converge``: the semidefinite programs each converged bound may take, and the points whose bound is
#: converged at most in the grid pass (the highest first).
CONVERGE_PROGRAMS = 25
CONVERGE_POINTS = 400


def _N_at(cl: ClosedLFT, w: float) -> np.ndarray:
    n = cl.A.shape[0]
    return cl.Cz @ np.linalg.solve(1j * w * np.eye(n) - cl.A, cl.Bw) + cl.Dzw


def _valid_scaling(d, gh) -> bool:
    """Finite, with a positive diagonal (T's, or d itself)."""
    diag = np.diag(d) if np.ndim(d) == 2 else d
    return bool(np.all(np.isfinite(d)) and np.all(np.isfinite(gh)) and np.all(np.real(diag) > 0))


def _local_peak(cl: ClosedLFT, w: float, *, grid, real, reps, complex_eps: float) -> float:
    """The local maximum of the converged D-G bound over frequency around w: bounded Brent (to 1e-7 relative in
    frequency) over the three grid intervals around w, each value converged by semidefinite programs
    (:func:`~robust_hsv.analysis.dg_sdp.dg_converged`). Its search points depend on the grid only, so two
    coverage points that fall anywhere near the same missed peak find the same maximum. Returns the larger of
    that maximum and the converged bound at w itself (where the bracket holds more than one peak)."""
    last = {}  # the last converged scaling: a start close to the next point's optimum (the result is converged)

    @functools.cache
    def value(x):
        Z = complex_companion(_N_at(cl, x), complex_eps)
        start = None
        if last:
            b = float(certificate_bound(Z[None], last["d"], last["ghat"])[0])
            start = (b, last["d"], last["ghat"]) if np.isfinite(b) else None
        sol = dg_converged(Z, real, reps, start=start, max_programs=CONVERGE_PROGRAMS)
        if _valid_scaling(sol.d, sol.ghat):
            last.update(d=sol.d, ghat=sol.ghat)
        return float(sol.upper)

    k = int(np.searchsorted(grid, w))
    lo = float(grid[max(k - 2, 0)])
    hi = float(grid[k + 1]) if k + 1 < len(grid) else 2.0 * max(w, float(grid[-1]))
    res = minimize_scalar(lambda x: -value(float(x)), bounds=(lo, hi), method="bounded", options={"xatol": 1e-7 * hi})
    return max(-float(res.fun), value(float(w)))


def _converged_peak(Z, d_osb, bound, certs, real, reps, floor):
    """The grid's peak of the converged D-G bound, where it is above ``floor``: (peak, its index, programs).

    The grid pass's bounds are quasi-Newton ones, above the converged bound by an amount that moves with
    rounding. Here the points are taken highest first (at most :data:`CONVERGE_POINTS`); each is minimized a
    little from the converged scaling of the peak so far (a neighbour's scaling is close), and where it is still
    above that peak, converged by semidefinite programs (:func:`~robust_hsv.analysis.dg_sdp.dg_converged`, which
    stops early once it is below the peak). Every bound is above its converged value, so once no point's bound is
    above the highest converged value, none of the rest can be higher: that value is the grid's converged peak,
    whatever path the quasi-Newton minimizations took. ``bound`` is lowered in place."""
    peak, i_peak, points, programs, top = floor, None, 0, 0, None
    while points < CONVERGE_POINTS:
        i = int(np.argmax(np.where(np.isfinite(bound), bound, -np.inf)))
        if not bound[i] > peak or i in certs and certs[i] is None:
            break
        points += 1
        start = certs.get(i)
        if top is not None and abs(i - i_peak) <= 2:  # from the peak's converged scaling (a neighbour's is close)
            near = dg_bound(Z[i], real, top[1], top[2], reps=reps, maxiter=30, target=peak)
            if _valid_scaling(near[1], near[2]) and (start is None or near[0] < start[0]):
                start = near
        # on from its certificate, or from its Osborne balancing where the grid pass never minimized it, until it
        # is below the peak (then it cannot be the peak, whatever its converged value)
        more = dg_bound(Z[i], real, *((start[1], start[2]) if start else (d_osb[i],)), reps=reps, target=peak)
        if _valid_scaling(more[1], more[2]) and (start is None or more[0] < start[0]):
            start = more
        if start is None or start[0] > peak:
            sol = dg_converged(Z[i], real, reps, start=start, max_programs=CONVERGE_PROGRAMS, target=peak)
            programs += sol.programs
            start = (sol.upper, sol.d, sol.ghat) if start is None or sol.upper < start[0] else start
        bound[i] = min(bound[i], start[0])
        certs[i] = None  # converged: not taken again
        if start is not None:  # its scaling bounds every other point too: those it proves below the peak drop out
            live = np.flatnonzero(bound > max(peak, bound[i]))
            if live.size:
                bound[live] = np.minimum(bound[live], certificate_bound(Z[live], start[1], start[2]))
        if bound[i] > peak:
            peak, i_peak, top = float(bound[i]), i, start
    if points >= CONVERGE_POINTS:  # not every point above the peak was converged: the highest bound stands
        j = int(np.argmax(bound))
        if bound[j] > peak:
            peak, i_peak = float(bound[j]), j
    return peak, i_peak, programs
