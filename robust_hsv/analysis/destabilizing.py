"""Searches for a destabilizing delta in the box |delta_i| <= k: the upper end of a robust margin.

Every point returned is verified unstable (the closed loop's spectral abscissa at it is >= 0), so its size
max_i |delta_i| is an upper bound on k_max. :func:`destabilizing_delta` keeps the smallest of the ray search
(bisection along fixed directions), the worst-vertex sign iteration and its climb; :func:`interior_search`
looks inside the box by gradient ascent on the abscissa of the mode where the mu bound peaks. The lower end,
and the interval as a record: :mod:`robust_hsv.analysis.robust_margin`.
"""

from __future__ import annotations

from itertools import product

import numpy as np

from robust_hsv.analysis.closed_lft import ClosedLFT, nearest

__all__ = ["destabilizing_delta", "interior_search"]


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
        # only the sizes up to the first at or past the best so far: a crossing beyond it is not kept anyway
        tv = ts[: int(np.searchsorted(ts, best_t)) + 1]
        ab = cl.abscissa(tv[:, None] * v[None, :])
        if ab[0] >= 0:
            return 0.0, np.zeros(p)  # unstable at the centre already
        idx = np.nonzero(ab >= 0)[0]
        if idx.size == 0:
            continue
        hi, lo = tv[idx[0]], tv[idx[0] - 1]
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
       largest real part of a complex eigenvalue, on ``levels`` sizes t up to the rays' result (at most
       ``k_max``), from the top down to the first size where none is unstable; the lowest unstable size is
       bisected;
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
    # 2. worst vertices of every mode on a coarse geometric scan of sizes, the lowest unstable one bisected. The
    # scan runs down from the top (the rays' size, where a vertex is unstable on every reference loop) to the
    # first size where no vertex is: on the 22 reference loops the crossing sat in the top one or two of the
    # twelve sizes, which an upward scan reached after ten or eleven stable ones
    top = min(k_max, best_t)
    ts = np.geomspace(0.02, top, levels)
    hit, found = None, None
    for i in range(levels - 1, -1, -1):
        deltas, ab = _worst_vertices(cl, ts[i], modes, start)
        if not np.any(ab >= 0):
            break
        hit, found = i, (deltas, ab)
    if hit is not None:
        lo, hi = (ts[hit - 1] if hit else 0.0), ts[hit]
        deltas, ab = found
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
        # first just below the vertex's size (by the bisection's own resolution, 2^-9): where nothing is unstable
        # there, nothing is looked for lower (on the 22 reference loops, the bisection below found a point only
        # where this one is unstable, and it costs one ascent instead of nine)
        s = hi * (1.0 - 2.0**-9)
        inside = _coordinate_ascent(cl, d_hi * s / hi, s, near)[1] >= 0
        dm, abm = _coordinate_ascent(cl, d_hi * lo2 / hi, lo2, near) if inside else (None, -1.0)
        if abm >= 0:
            hi2, d2 = lo2, dm
            lo2 = 0.0
        for _ in range(8 if inside else 0):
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
