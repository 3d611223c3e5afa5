"""Robust stability margin over an uncertainty set: an interval [lower, upper] for k_max.

k_max is the largest k for which the closed loop is stable for every delta in ``scaled(k)`` (every parameter
range k times as wide about its middle, i.e. ``|delta_i| <= k``).

- **upper bound** (``upper``): the size ``max_i |delta_i|`` of the smallest destabilizing delta found by a
  search. The loop is unstable at that delta, so k_max <= upper. The delta is reported.
- **lower bound** (``lower``): 1 / the peak of a mu upper bound over frequency (:mod:`robust_hsv.analysis.mu`).

"Lower" and "upper" here are bounds on the stability margin k_max, the quantity compare ranks by; on mu they
are the other way round (mu_peak is between 1/upper and 1/lower).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from itertools import product

import control as ct
import numpy as np

from robust_hsv.analysis.closed_lft import ClosedLFT, lft_closed_loop
from robust_hsv.analysis.mu import mu_lower_margin

__all__ = ["RobustMargin", "robust_margin", "destabilizing_delta"]


def _directions(p: int, n_random: int, rng) -> np.ndarray:
    dirs = [np.eye(p)[i] * s for i in range(p) for s in (1.0, -1.0)]
    if p <= 8:
        dirs += [np.array(c) for c in product((-1.0, 1.0), repeat=p)]
    g = np.random.default_rng(rng)
    for _ in range(n_random):
        v = g.uniform(-1, 1, p)
        dirs.append(v / np.max(np.abs(v)))
    return np.unique(np.round(np.array(dirs), 12), axis=0)


def destabilizing_delta(cl: ClosedLFT, *, k_max: float = 10.0, n_random: int = 64, rng=0, tol: float = 1e-4):
    """The smallest destabilizing delta found (inf-norm), or (inf, None) if none up to ``k_max``.

    Along each direction v (||v||_inf = 1) the spectral abscissa of A(t v) is
    scanned on a geometric grid of t in (0, k_max] and the first crossing
    refined by bisection to ``tol`` relative.
    """
    p = len(cl.reps)
    dirs = _directions(p, n_random, rng)
    ts = np.concatenate([[0.0], np.geomspace(1e-3, k_max, 48)])
    best_t, best_d = np.inf, None
    for v in dirs:
        ab = cl.abscissa(ts[:, None] * v[None, :])
        if ab[0] >= 0:
            return 0.0, np.zeros(p)  # unstable at the centre already
        idx = np.nonzero(ab >= 0)[0]
        if idx.size == 0:
            continue
        hi = ts[idx[0]]
        lo = ts[idx[0] - 1]
        if lo >= best_t:
            continue
        while hi - lo > tol * hi:
            mid = 0.5 * (lo + hi)
            if cl.abscissa((mid * v)[None])[0] >= 0:
                hi = mid
            else:
                lo = mid
        if hi < best_t:
            best_t, best_d = hi, hi * v
    return best_t, best_d


@dataclass(frozen=True)
class RobustMargin:
    """k_max lies in [lower, upper].

    Attributes
    ----------
    lower : float
        1/mu upper bound (structured singular value, D-G scaled bound): stable for every
        delta in scaled(k) with k < lower (up to the frequency grid).
    upper : float
        Size of the smallest destabilizing delta found (inf if none up to k_search).
    delta : ndarray or None
        That delta (normalized, in units of the k = 1 ranges).
    params : tuple of str
    peak_freq_rad_s : float
        Where mu peaks.
    """

    lower: float
    upper: float
    delta: np.ndarray | None
    params: tuple
    peak_freq_rad_s: float = float("nan")
    notes: dict = field(default_factory=dict)

    def format(self) -> str:
        d = "none found" if self.delta is None else ", ".join(f"{n}={v:+.3g}" for n, v in zip(self.params, self.delta))
        return f"k in [{self.lower:.3g}, {self.upper:.3g}] (lower: 1/mu bound; upper: destabilizing delta {d})"


def robust_margin(unc, K: ct.StateSpace, *, k_search: float = 10.0, complex_eps: float = 0.05, n_random: int = 64,
                  rng=0, extra_freqs=(), max_mu_calls: int | None = None, decided_below: float | None = None,
                  decided_mu_calls: int = 2, mu_solver: str = "dg") -> RobustMargin:
    """The robust stability margin interval of controller K over the uncertain system ``unc`` (an UncertainLFT).

    Parameters
    ----------
    unc : UncertainLFT
        Its k = 1 set is the reference (the paper's alpha0 spread for the
        family's alpha0 model).
    K : control.StateSpace
        A design's controller.
    k_search : float
        How far the destabilizing search looks.
    complex_eps : float
        Relative size of the complex companion of each real channel in the mu bound.
    n_random, rng : the random directions of the search (seeded: reproducible).
    mu_solver : {'dg', 'ab13md'}
        Who minimizes the D-G bound at each refined frequency: :func:`dg_bound` or slycot's ab13md.
    max_mu_calls : int, optional
        A budget of bound refinements for the mu bound (see :func:`mu_lower_margin`): the bound stays valid,
        only less tight; ``notes['mu_budget_reached']`` says when it was spent.
    decided_below, decided_mu_calls : float, int
        When the destabilizing delta found is smaller than ``decided_below`` (a requirement on k, already
        missed whatever the mu bound says), the mu bound gets only ``decided_mu_calls`` refinements.
    """
    cl = lft_closed_loop(unc, K)
    upper, delta = destabilizing_delta(cl, k_max=k_search, n_random=n_random, rng=rng)
    floor = 1.0 / upper if np.isfinite(upper) and upper > 0 else 0.0
    budget = max_mu_calls
    if decided_below is not None and upper < decided_below:
        budget = decided_mu_calls if budget is None else min(budget, decided_mu_calls)
    lower, wpk, grid, calls = mu_lower_margin(cl, complex_eps=complex_eps, extra_freqs=extra_freqs, floor=floor,
                                              max_calls=budget, solver=mu_solver)
    notes = {"grid_points": int(grid.size), "mu_refinements": int(calls), "mu_solver": mu_solver,
             "complex_eps": complex_eps,
             "k_search": k_search, "mu_budget_reached": bool(budget is not None and calls >= budget)}
    if lower > upper:
        # mu's peak fell between grid points: the found delta proves instability, so the bound must give way
        notes["grid_missed_mu_peak"] = float(lower)
        lower = upper
    return RobustMargin(float(lower), float(upper), delta, tuple(p.name for p in unc.params), wpk, notes)
