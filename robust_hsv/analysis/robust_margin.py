"""Robust stability margin over an uncertainty set: an interval [lower, upper] for k_max.

k_max is the largest k for which the closed loop is stable for every delta in ``scaled(k)`` (every parameter
range k times as wide about its middle, i.e. ``|delta_i| <= k``).

- **upper bound** (``upper``): the size ``max_i |delta_i|`` of the smallest destabilizing delta found by a
  search. The loop is unstable at that delta, so k_max <= upper. The delta is reported.
- **lower bound** (``lower``): 1 / the peak of a mu upper bound over frequency (:mod:`robust_hsv.analysis.mu`),
  or, where that leaves the interval undecided, the size of a box proven by branch-and-bound
  (:mod:`robust_hsv.analysis.branch_bound`).

"Lower" and "upper" here are bounds on the stability margin k_max, the quantity compare ranks by; on mu they
are the other way round (mu_peak is between 1/upper and 1/lower).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import Enum
from itertools import product

import control as ct
import numpy as np
import scipy.linalg
import scipy.optimize

from robust_hsv.analysis.branch_bound import ProofResult, prove_box
from robust_hsv.analysis.closed_lft import ClosedLFT, lft_closed_loop, nearest
from robust_hsv.analysis.mu import mu_lower_margin
from robust_hsv.parallel import one_blas_thread

__all__ = [
    "RobustMargin",
    "robust_margin",
    "destabilizing_delta",
    "interior_search",
    "one_parameter_margin",
    "DECIDED_RATIO",
    "EXACT_RTOL",
    "MarginMethod",
]


def _directions(p: int, n_random: int, rng) -> np.ndarray:
    dirs = [np.eye(p)[i] * s for i in range(p) for s in (1.0, -1.0)]
    if p <= 8:
        dirs += [np.array(c) for c in product((-1.0, 1.0), repeat=p)]
    g = np.random.default_rng(rng)
    for _ in range(n_random):
        v = g.uniform(-1, 1, p)
        dirs.append(v / np.max(np.abs(v)))
    return np.unique(np.round(np.array(dirs), 12), axis=0)


def _ray_search(cl: ClosedLFT, dirs: np.ndarray, k_max: float, tol: float):
    """Along each direction v (||v||_inf = 1): the spectral abscissa of A(t v) scanned on a geometric grid of
    t in (0, k_max], the first crossing refined by bisection to ``tol`` relative. (best t, its delta)."""
    p = dirs.shape[1]
    ts = np.concatenate([[0.0], np.geomspace(1e-3, k_max, 48)])
    best_t, best_d = np.inf, None
    for v in dirs:
        ab = cl.abscissa(ts[:, None] * v[None, :])
        if ab[0] >= 0:
            return 0.0, np.zeros(p)  # unstable at the centre already
        idx = np.nonzero(ab >= 0)[0]
        if idx.size == 0:
            continue
        hi, lo = ts[idx[0]], ts[idx[0] - 1]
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


def _worst_vertices(cl: ClosedLFT, t: float, modes: np.ndarray, start: np.ndarray, iters: int = 6, climbers: int = 4):
    """For each mode followed (its eigenvalue ``start`` at delta = 0): the vertex of the box |delta_i| <= t where
    the first-order gain of Re(lambda) is largest, by sign iteration (delta = t sign(dRe lambda / d delta) at
    the current vertex, until the signs stop changing). Returns (deltas (m, p), the spectral abscissa there)."""
    lam, grad = cl.eig_gradients(np.zeros((1, len(cl.reps))))
    g = grad[0][modes].real
    deltas = t * np.where(g >= 0, 1.0, -1.0)
    near = start.copy()
    rows = np.arange(len(modes))
    for _ in range(iters):
        lam, j, g = cl.followed_gradients(deltas, near)
        near = lam[rows, j]
        new = t * np.where(g.real >= 0, 1.0, -1.0)
        if np.array_equal(new, deltas):
            break
        deltas = new
    deltas = _climb(cl, deltas, climbers)
    return deltas, np.max(np.linalg.eigvals(cl.A_at(deltas)).real, axis=1)


def _oscillatory_abscissa(lam: np.ndarray) -> np.ndarray:
    """Per row, the largest real part among the complex eigenvalues (-inf where none): the slow real root of this
    plant (about -1e-4) would otherwise hold the spectral abscissa flat over most of the box."""
    osc = np.abs(lam.imag) > 1e-3 * np.maximum(np.abs(lam), 1e-300)
    return np.max(np.where(osc, lam.real, -np.inf), axis=-1)


def _climb(cl: ClosedLFT, deltas: np.ndarray, climbers: int = 4, iters: int = 10) -> np.ndarray:
    """From the ``climbers`` distinct vertices among the rows of ``deltas`` whose largest real part of a complex
    eigenvalue is highest, flip the one sign that raises it most, until no flip does: vertices the first-order
    sign iteration cannot reach, where the modes' sensitivities change sign across the box or another mode takes
    over. One stacked eigenvalue call of (climbers x parameters) matrices per step; the other rows unchanged."""
    deltas = deltas.copy()
    p = deltas.shape[1]
    cur = _oscillatory_abscissa(np.linalg.eigvals(cl.A_at(deltas)))
    _, first = np.unique(deltas, axis=0, return_index=True)  # modes often share their vertex
    active = first[np.argsort(-cur[first], kind="stable")[:climbers]]
    flip = np.ones((p, p)) - 2.0 * np.eye(p)
    for _ in range(iters):
        F = (deltas[active][:, None, :] * flip[None]).reshape(-1, p)
        val = _oscillatory_abscissa(np.linalg.eigvals(cl.A_at(F))).reshape(len(active), p)
        k = np.argmax(val, axis=1)
        best = val[np.arange(len(active)), k]
        up = best > cur[active]
        rows = active[up]
        deltas[rows] = F.reshape(len(active), p, p)[np.flatnonzero(up), k[up]]
        cur[rows] = best[up]
        active = rows
        if active.size == 0:
            break
    return deltas


def _coordinate_ascent(cl: ClosedLFT, delta: np.ndarray, t: float, near: complex, sweeps: int = 2, points: int = 9):
    """Inside the box |delta_i| <= t: raise the followed mode's Re(lambda) one coordinate at a time, each over
    ``points`` values in [-t, t] (one stacked eigenvalue call per coordinate). Reaches maxima inside the box,
    which a vertex search cannot (a mode frequency moving through a notch). Returns (delta, abscissa)."""
    delta = np.clip(delta, -t, t)
    grid = np.linspace(-t, t, points)
    for _ in range(sweeps):
        for i in range(len(delta)):
            trial = np.repeat(delta[None], points + 1, axis=0)
            trial[:points, i] = grid
            lam = np.linalg.eigvals(cl.A_at(trial))
            re = lam[np.arange(len(trial)), nearest(lam, np.full(len(trial), near))].real
            k = int(np.argmax(re))
            delta = trial[k]
            near = lam[k, nearest(lam[k : k + 1], np.array([near]))[0]]
    return delta, float(np.max(np.linalg.eigvals(cl.A_at(delta[None]))[0].real))


def _ascend(cl: ClosedLFT, X: np.ndarray, t: float, near: np.ndarray, iters: int = 60, step: float = 0.04):
    """Projected gradient ascent of one followed eigenvalue's real part per row of ``X`` inside the box
    |delta_i| <= t (the eigenvalue nearest ``near``, followed from step to step; the step in the inf-norm is
    ``step`` t, shrinking linearly to a tenth). Returns (deltas, the followed eigenvalues there)."""
    X = np.clip(X, -t, t)
    rows = np.arange(len(X))
    for it in range(iters):
        lam, j, G = cl.followed_gradients(X, near)
        near = lam[rows, j]
        g = np.nan_to_num(G.real, nan=0.0, posinf=0.0, neginf=0.0)  # a defective pair: no step
        s = step * t * (1.0 - 0.9 * it / iters)
        X = np.clip(X + s * g / (np.max(np.abs(g), axis=1, keepdims=True) + 1e-300), -t, t)
    lam = np.linalg.eigvals(cl.A_at(X))
    return X, lam[rows, nearest(lam, near)]


def interior_search(
    cl: ClosedLFT, lo: float, hi: float, w_peak, *, starts: int = 48, levels: int = 6, rng=0, tol: float = 2e-3
):
    """The smallest size t in [lo, hi] at which a destabilizing delta was found by gradient ascent inside the
    box, and that delta: (inf, None) if none.

    Worst cases inside the box, where two elastic modes' frequencies line up (found at stiffness parameters
    of 0.96 and -0.72 of their ranges on a reference design, the others at a vertex), lie where neither the
    vertex search nor a coordinate-wise ascent looks. From ``starts`` seeded random points of the box and its
    sign vertices, half following the closed-loop mode nearest j ``w_peak`` (where the mu bound peaks; several
    frequencies share those starts in turn) and half the least damped oscillatory mode, the followed mode's
    Re(lambda) is raised by projected gradient ascent
    (:meth:`ClosedLFT.followed_gradients`) on ``levels`` sizes from ``lo`` to ``hi``; the first size where a point
    is unstable is bisected (to ``tol`` relative) from the best points of the level. Every delta returned is
    verified unstable.
    """
    if not (np.isfinite(hi) and hi > lo > 0):
        return float("inf"), None
    p = len(cl.reps)
    g = np.random.default_rng(rng)
    U = np.vstack([g.uniform(-1.0, 1.0, (starts - starts // 4, p)), np.sign(g.uniform(-1.0, 1.0, (starts // 4, p)))])
    lam0 = np.linalg.eigvals(cl.A_at(U * lo))
    ws = np.atleast_1d(np.asarray(w_peak, dtype=float))
    peak = lam0[np.arange(len(U)), nearest(lam0, 1j * ws[(np.arange(len(U)) // 2) % ws.size])]
    osc = np.where(np.abs(lam0.imag) > 1e-3 * np.abs(lam0), lam0.real, -np.inf)
    least = lam0[np.arange(len(U)), np.argmax(osc, axis=1)]
    near = np.where(np.arange(len(U)) % 2 == 0, peak, least)
    prev = lo
    for t in np.geomspace(lo, hi, levels)[1:]:
        X, lam = _ascend(cl, U * t, t, near)
        hit = np.flatnonzero(lam.real >= 0)
        ab = cl.abscissa(X[hit]) if hit.size else np.empty(0)
        if np.any(ab >= 0):
            break
        U, near, prev = X / t, lam, t
    else:
        return float("inf"), None
    order = np.argsort(-lam.real)[:4]
    best_d = X[hit[np.argmax(ab)]]
    lo_t, hi_t, U, near = prev, t, X[order] / t, lam[order]
    while hi_t - lo_t > tol * hi_t:
        mid = 0.5 * (lo_t + hi_t)
        Xm, lm = _ascend(cl, U * mid, mid, near, iters=40)
        ab = cl.abscissa(Xm)
        if np.any(ab >= 0):
            hi_t, best_d = mid, Xm[int(np.argmax(ab))]
            U, near = Xm / mid, lm
        else:
            lo_t = mid
    return float(np.max(np.abs(best_d))), best_d


def destabilizing_delta(
    cl: ClosedLFT, *, k_max: float = 10.0, n_random: int = 8, rng=0, tol: float = 1e-4, levels: int = 12
):
    """The smallest destabilizing delta found (inf-norm) and how it was found, or (inf, None, '') if none up to
    ``k_max``.

    Worst cases of real parameters lie at vertices of the box, or inside it where a mode moves through a
    resonance; a search along a few rays misses both. Three searches, the smallest result kept:

    1. **rays**: the coordinate axes, every vertex when there are at most 8 parameters, and ``n_random``
       seeded random directions, each scanned and bisected (``tol`` relative);
    2. **worst vertices**: for every closed-loop mode, the vertex of the box of size t that raises its
       Re(lambda) most to first order (sign iteration on the eigenvalue gradients,
       :meth:`ClosedLFT.followed_gradients`), then improved one sign flip at a time while a flip raises the
       largest real part of a complex
       eigenvalue, on
       ``levels`` sizes t up to ``k_max``; the first size where one is unstable is bisected;
    3. **inside the box**: from that vertex, coordinate-wise ascent of the mode's Re(lambda) at sizes below it
       (bisected again), for points inside the box that destabilize at a smaller size.

    Every point returned is verified unstable (spectral abscissa >= 0), so ``upper`` >= k_max always holds.
    """
    p = len(cl.reps)
    best_t, best_d = _ray_search(cl, _directions(p, n_random, rng), k_max, tol)
    how = "ray" if best_d is not None else ""
    if best_t == 0.0:
        return 0.0, best_d, "centre"
    lam0 = np.linalg.eigvals(cl.A)
    modes = np.flatnonzero(lam0.imag >= 0)
    start = lam0[modes]
    # 2. worst vertices of every mode on a coarse geometric scan of sizes, the first unstable one bisected
    top = min(k_max, best_t)
    ts = np.geomspace(0.02, top, levels)
    hit = None
    for i, t in enumerate(ts):
        deltas, ab = _worst_vertices(cl, t, modes, start)
        if np.any(ab >= 0):
            hit = i
            break
    if hit is not None:
        lo, hi = (ts[hit - 1] if hit else 0.0), ts[hit]
        deltas, ab = _worst_vertices(cl, hi, modes, start)
        m = int(np.argmax(ab))
        d_hi = deltas[m]
        while hi - lo > tol * hi:
            mid = 0.5 * (lo + hi)
            dm, abm = _worst_vertices(cl, mid, modes[m : m + 1], start[m : m + 1])
            if abm[0] >= 0:
                hi, d_hi = mid, dm[0]
            else:
                lo = mid
        if hi < best_t:
            best_t, best_d, how = hi, d_hi, "worst vertex"
        # 3. inside the box, below the vertex's size
        lam = np.linalg.eigvals(cl.A_at(d_hi[None]))[0]
        near = lam[np.argmax(lam.real)]
        lo2, hi2, d2 = 0.5 * hi, hi, d_hi
        dm, abm = _coordinate_ascent(cl, d_hi * lo2 / hi, lo2, near)
        if abm >= 0:
            hi2, d2 = lo2, dm
            lo2 = 0.0
        for _ in range(8):
            mid = 0.5 * (lo2 + hi2)
            dm, abm = _coordinate_ascent(cl, d2 * mid / hi2, mid, near)
            if abm >= 0:
                hi2, d2 = mid, dm
            else:
                lo2 = mid
        size = float(np.max(np.abs(d2)))
        if size < best_t and cl.abscissa(d2[None])[0] >= 0:
            best_t, best_d, how = size, d2, "inside the box"
    if best_d is not None and cl.abscissa(best_d[None])[0] < 0:  # the bisection keeps the unstable end
        raise RuntimeError("destabilizing_delta: the point found is stable (a bug)")
    return best_t, best_d, how


#: an interval [lower, upper] with upper / lower at most this is decided: tight within 5 %
DECIDED_RATIO = 1.05

#: a one-parameter loop's exact margin and the destabilizing search's verified point agree when the point is
#: at least (1 - EXACT_RTOL) of it: the search bisects to 1e-4 and the abscissa it tests is only as exact as
#: the eigenvalues' rounding near the axis
EXACT_RTOL = 1e-6


class MarginMethod(str, Enum):
    """How a margin's lower end was proven (a closed set: decisions compare members, not text)."""

    ONE_PARAMETER = "one parameter, exact"  # :func:`one_parameter_margin`
    MU_BOUND = "mu bound, certified over frequency"  # :func:`~robust_hsv.analysis.mu.mu_lower_margin`, and
    #                                                   branch-and-bound where that left the interval undecided


@dataclass(frozen=True)
class RobustMargin:
    """k_max lies in [lower, upper].

    Attributes
    ----------
    lower : float
        1 / (a mu upper bound certified over every frequency): stable for every delta in scaled(k) with
        k < lower. 0 where the certificates did not cover the frequency axis within their budget.
    upper : float
        Size of the smallest destabilizing delta found (inf if none up to k_search); the loop is unstable there.
        With one parameter, ``lower`` is exact instead (:func:`one_parameter_margin`; it may lie past
        k_search, where the search does not look).
    delta : ndarray or None
        That delta (normalized, in units of the k = 1 ranges).
    params : tuple of str
    peak_freq_rad_s : float
        Where the mu bound peaks.
    found_by : str
        Which search found ``delta`` (``'ray'``, ``'worst vertex'``, ``'inside the box'``, ``'centre'``, or
        ``'gradient ascent'``: :func:`interior_search`, run where the interval is still wider than
        :data:`DECIDED_RATIO`; ``'branch-and-bound'``: a sub-box's unstable middle,
        :func:`~robust_hsv.analysis.branch_bound.prove_box`).
    certified : bool
        The mu bound's certificates cover [0, inf) (see :class:`robust_hsv.analysis.mu.MuBound`).
    """

    lower: float
    upper: float
    delta: np.ndarray | None
    params: tuple
    peak_freq_rad_s: float = float("nan")
    notes: dict = field(default_factory=dict)
    found_by: str = ""
    certified: bool = True

    @property
    def method(self) -> MarginMethod:
        """How ``lower`` was proven."""
        return MarginMethod(self.notes["method"])

    @property
    def proof(self) -> ProofResult | None:
        """What branch-and-bound came to, where it ran (None where it did not)."""
        bnb = self.notes.get("branch_and_bound")
        return None if bnb is None else ProofResult(bnb["result"])

    @property
    def ratio(self) -> float:
        """upper / lower (inf where nothing is proven or nothing destabilizing was found)."""
        return self.upper / self.lower if self.lower > 0 else float("inf")

    def decided(self, requirement: float = 1.0) -> bool:
        """The interval decides ``k_max >= requirement``: proven above it, or destabilized below it, or tight
        (upper / lower <= :data:`DECIDED_RATIO`)."""
        return self.lower >= requirement or self.upper < requirement or self.ratio <= DECIDED_RATIO

    def format(self) -> str:
        d = "none found" if self.delta is None else ", ".join(f"{n}={v:+.3g}" for n, v in zip(self.params, self.delta))
        how = "branch-and-bound" if self.proof is ProofResult.PROVEN else "1/mu bound"
        return f"k in [{self.lower:.3g}, {self.upper:.3g}] (lower: {how}; upper: destabilizing delta {d})"


@one_blas_thread()  # small dense matrices: BLAS threads only cost (issue 25); a no-op when nested
def robust_margin(
    unc,
    K: ct.StateSpace,
    *,
    k_search: float = 10.0,
    complex_eps: float = 0.0,
    n_random: int = 8,
    rng=0,
    extra_freqs=(),
    max_mu_calls: int | None = None,
    mu_solver: str = "dg",
    slack: float = 0.005,
    max_cover_steps: int = 200,
    bnb_steps: int = 40,
    mu_refine: bool = False,
) -> RobustMargin:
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
        Relative size of a complex companion of each real channel in the mu bound (0: the real set as it is;
        the certified frequency coverage makes a companion unnecessary).
    n_random, rng : the random directions of the ray search (seeded: reproducible).
    mu_solver : {'dg', 'ab13md'}
        Who minimizes the D-G bound in the grid pass: :func:`dg_bound` or slycot's ab13md.
    max_mu_calls : int, optional
        A budget of refinements for the grid pass of the mu bound (:func:`~robust_hsv.analysis.mu.mu_lower_margin`).
    slack, max_cover_steps : float, int
        The certified coverage's room and budget (:func:`~robust_hsv.analysis.mu.mu_lower_margin`).
    mu_refine : bool
        Converge the D-G bound by semidefinite programs at the grid's highest points and wherever the coverage
        would raise beta (``refine`` of :func:`~robust_hsv.analysis.mu.mu_lower_margin`): a lower end that
        does not move with the BLAS kernel's rounding where the peak is met on the grid, at 2-3x the time.
    bnb_steps : int
        Where the interval is still wider than :data:`DECIDED_RATIO` after the bound and the searches (the
        interior one included, :func:`interior_search`): the D-G minimizations branch-and-bound may spend
        proving the box of size upper / DECIDED_RATIO (:func:`~robust_hsv.analysis.branch_bound.prove_box`),
        which decides the interval when it succeeds. 0: no branch-and-bound. Needs Dzw = 0.
    """
    cl = lft_closed_loop(unc, K)
    upper, delta, how = destabilizing_delta(cl, k_max=k_search, n_random=n_random, rng=rng)
    if len(cl.reps) == 1 and not np.any(cl.Dzw) and upper > 0:
        exact, _ = one_parameter_margin(cl)
        # the search's point is verified unstable and the exact crossing is refined to 1e-13: they agree within
        # EXACT_RTOL or a crossing was missed (never seen), and then the mu bound below answers instead
        if exact <= upper * (1.0 + EXACT_RTOL):
            # the crossing itself, to rounding: stable strictly below it (and below the verified point)
            return RobustMargin(
                min(float(exact), float(upper)) * (1 - 1e-9),
                float(upper),
                delta,
                tuple(p.name for p in unc.params),
                float("nan"),
                {"method": MarginMethod.ONE_PARAMETER, "k_search": k_search},
                how,
                True,
            )
    floor = 1.0 / upper if np.isfinite(upper) and upper > 0 else 0.0
    mb = mu_lower_margin(
        cl,
        complex_eps=complex_eps,
        extra_freqs=extra_freqs,
        floor=floor,
        max_calls=max_mu_calls,
        solver=mu_solver,
        slack=slack,
        max_steps=max_cover_steps,
        beta_min=1.0 / k_search,
        refine=mu_refine,
    )
    lower = mb.margin
    if mb.certified and lower > 0 and upper > DECIDED_RATIO * lower and np.isfinite(mb.peak_freq_rad_s):
        # undecided: look inside the box, following the mode where the bound peaks (interior_search)
        t_in, d_in = interior_search(cl, lower, min(upper, k_search), mb.peak_freq_rad_s, rng=rng)
        if t_in < upper:
            upper, delta, how = t_in, d_in, "gradient ascent"
    proof = None
    for _ in range(2):  # still undecided: prove the box upper / DECIDED_RATIO by branch-and-bound
        if not (
            mb.certified
            and bnb_steps > 0
            and np.isfinite(upper)
            and upper > DECIDED_RATIO * lower > 0
            and not np.any(cl.Dzw)
        ):
            break
        proof = prove_box(cl, upper / DECIDED_RATIO * (1.0 + 1e-9), max_steps=bnb_steps, slack=slack)
        if proof.result is ProofResult.PROVEN:
            lower = proof.k
        elif proof.result is ProofResult.DESTABILIZED and np.max(np.abs(proof.delta)) < upper:
            upper, delta, how = float(np.max(np.abs(proof.delta))), proof.delta, "branch-and-bound"
            continue
        break
    notes = {
        "method": MarginMethod.MU_BOUND,
        "grid_points": mb.grid_points,
        "mu_refinements": mb.refinements,
        "mu_solver": mu_solver,
        "complex_eps": complex_eps,
        "k_search": k_search,
        "certified_intervals": len(mb.intervals),
        "slack": slack,
        "mu_refine": mu_refine,
    }
    if proof is not None:
        notes["branch_and_bound"] = {
            "k": proof.k,
            "result": proof.result,
            "steps": proof.steps,
            "leaves": proof.leaves,
            "trace": proof.trace,
        }
    if lower > upper:  # cannot happen with a certified bound and a verified unstable point: say so loudly
        raise RuntimeError(
            f"robust_margin: proven lower bound {lower:.6g} above a destabilizing delta of size "
            f"{upper:.6g} (a bug in the certificate or the search)"
        )
    return RobustMargin(
        float(lower),
        float(upper),
        delta,
        tuple(p.name for p in unc.params),
        mb.peak_freq_rad_s,
        notes,
        how,
        mb.certified,
    )


def _is_crossing(cl: ClosedLFT, delta: float, h: float = 1e-2) -> bool:
    """Does an eigenvalue of A(delta) sit on the imaginary axis, or does one cross it within delta (1 +- h)?"""
    lam = np.linalg.eigvals(cl.A_at(np.array([[delta]]))[0])
    if np.any(np.abs(lam.real) <= 1e-3 * np.maximum(np.abs(lam), 1e-300)):
        return True
    lo, hi = (
        np.linalg.eigvals(cl.A_at(np.array([[delta * (1 - h)]]))[0]),
        np.linalg.eigvals(cl.A_at(np.array([[delta * (1 + h)]]))[0]),
    )
    match = hi[np.argmin(np.abs(hi[None, :] - lo[:, None]), axis=1)]
    return bool(np.any(np.sign(lo.real) != np.sign(match.real)))


def one_parameter_margin(cl: ClosedLFT, *, real_rtol: float = 1e-2):
    """The exact stability margin of a loop with one real parameter (repeated or not) entering affinely.

    With Dzw = 0, A(delta) = A + delta E, E = Bw Cz. A stable A(delta) has no two eigenvalues that sum to
    zero, so stability can first be lost only where

    - a real eigenvalue reaches 0: A + delta E singular, delta a real eigenvalue of the pencil (A, -E); or
    - a pair reaches +-jw: the Kronecker sum A(delta) (+) A(delta) = K0 + delta K1 singular, with
      K1 = E (+) E = U V^T of rank at most 2 r n; those delta are -1/mu for the real eigenvalues mu of
      V^T K0^-1 U (2 r n square), K0^-1 U from Sylvester equations A X + X A^T = U_k (no n^2 x n^2 matrix).

    A crossing pair makes mu a double eigenvalue, which rounding splits into a near-real pair: eigenvalues with
    |Im mu| <= ``real_rtol`` |mu| count as real (their mean as delta). The Kronecker sum also holds 2 lambda_i,
    which is nearly singular wherever A has an eigenvalue near 0 (the slow real root of this plant, about
    -1e-5, which leaves A itself nearly singular too), so every candidate of both tests is checked
    (:func:`_is_crossing`: an eigenvalue on the axis, or one that crosses within 1 %). The loop is stable for every
    |delta| below the smallest candidate kept, on either side: returns that size (inf if none) and the
    candidates.
    """
    if len(cl.reps) != 1 or np.any(cl.Dzw != 0):
        raise ValueError("one_parameter_margin: needs one parameter entering A affinely (Dzw = 0)")
    A, B, C = cl.A, cl.Bw, cl.Cz
    n = A.shape[0]
    I = np.eye(n)
    E = B @ C
    zero = scipy.linalg.eigvals(A, -E)
    zero = zero[np.isfinite(zero)]
    zero = zero[np.abs(zero.imag) <= 1e-9 * np.maximum(np.abs(zero), 1e-300)].real
    # A is itself nearly singular here (the slow real root): the pencil's roots are checked like the others
    cands = [float(d) for d in zero if _is_crossing(cl, float(d))]
    # E (+) E = E x I + I x E = [B x I, I x B] [C x I; I x C] (row-major vec: vec(A X B^T) = (A x B) vec(X))
    U = np.hstack([np.kron(B, I), np.kron(I, B)])
    Vt = np.vstack([np.kron(C, I), np.kron(I, C)])
    W = np.column_stack(
        [scipy.linalg.solve_sylvester(A, A.T, U[:, k].reshape(n, n)).reshape(-1) for k in range(U.shape[1])]
    )
    mu = np.linalg.eigvals(Vt @ W)
    mu = mu[(np.abs(mu.imag) <= real_rtol * np.abs(mu)) & (np.abs(mu) > 0)]
    for d in np.unique(np.round(-1.0 / mu.real, 12)):
        if _is_crossing(cl, float(d)):
            cands.append(float(d))
    cands = np.array(sorted(cands, key=abs))
    if not cands.size:
        return float("inf"), cands
    # the candidates are exact only to about sqrt(eps) (a crossing pair is a double eigenvalue of V^T K0^-1 U,
    # which rounding splits): the nearest one on each side is refined on the spectral abscissa itself, which
    # is negative from delta = 0 up to the crossing
    refined = [
        _refine_crossing(cl, float(d))
        for d in [next((c for c in cands if c > 0), None), next((c for c in cands if c < 0), None)]
        if d is not None
    ]
    return float(min(abs(r) for r in refined)), cands


def _refine_crossing(cl: ClosedLFT, d: float, rtol: float = 1e-13) -> float:
    """The first zero of the spectral abscissa along sign(d) near the candidate ``d``, to ``rtol`` (relative).

    Brackets it by widening d (1 -+ h) from h = 1e-5 until the abscissa is negative below and non-negative
    above (the loop is stable from delta = 0 up to the crossing), then brentq. Where no bracket is found by
    h = 1e-2, the candidate itself is returned."""

    def ab(x):
        return float(cl.abscissa(np.array([[x]]))[0])

    h = 1e-5
    while h <= 1e-2:
        lo, hi = d * (1.0 - h), d * (1.0 + h)
        if ab(lo) < 0 <= ab(hi):
            return float(scipy.optimize.brentq(ab, lo, hi, xtol=rtol * abs(d), rtol=4 * np.finfo(float).eps))
        h *= 10.0
    return d
