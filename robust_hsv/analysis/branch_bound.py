"""Branch-and-bound on the parameter box: a stability proof where one D-G bound over the whole box falls short.

The mu upper bound of :mod:`robust_hsv.analysis.mu` is a bound over the whole box |delta_i| <= k at once; with
many real parameters it can stay above the truth. Split the box, and each half has a bound of its own, valid
for that half; the box is stable when, at every frequency, every part of it is certified. Only the frequencies
the whole box's certificates leave open (:func:`~robust_hsv.analysis.mu.cover_band`) are handed down, so a
split costs a few D-G minimizations on a narrow band, not a new bound over all frequencies.

A sub-box ``c +- r`` (normalized units) is the loop re-centred at its middle: A(c) = A + Bw diag(c) Cz, with
the parameters entering through Bw diag(r). That is exact where Dzw = 0 (every parameter entering A
affinely, as in the structural set); the nominal loop must be stable, and every sub-box's middle is checked:
a middle that is unstable is a destabilizing point inside the box.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import Enum

import numpy as np

from robust_hsv.analysis.closed_lft import ClosedLFT
from robust_hsv.analysis.mu import cover_band
from robust_hsv.analysis.mu_bound import dg_bound, scaled_norm_bound
from robust_hsv.errors import InputError
from robust_hsv.parallel import one_blas_thread

__all__ = ["BoxProof", "ProofResult", "prove_box", "sub_box"]


def sub_box(cl: ClosedLFT, centre: np.ndarray, radius: np.ndarray) -> ClosedLFT:
    """The loop seen by the sub-box ``centre +- radius`` (per parameter, in the units of ``cl``'s deltas),
    as a loop whose own deltas range over [-1, 1]. Needs Dzw = 0."""
    if np.any(cl.Dzw):
        raise InputError("sub_box: the parameters must enter A affinely (Dzw = 0) to re-centre the box")
    reps = np.asarray(cl.reps)
    c = np.repeat(np.asarray(centre, dtype=float), reps)
    r = np.repeat(np.asarray(radius, dtype=float), reps)
    return ClosedLFT(cl.A + (cl.Bw * c[None, :]) @ cl.Cz, cl.Bw * r[None, :], cl.Cz, cl.Dzw, cl.reps)


class ProofResult(str, Enum):
    """What a branch-and-bound proof of a box came to (a closed set: decisions compare members, not text)."""

    PROVEN = "proven"  # stable on the whole box: every frequency certified on every leaf
    DESTABILIZED = "destabilized"  # a sub-box's middle (or the centre) is unstable
    UNDECIDED = "undecided"  # the budget ran out


@dataclass(frozen=True)
class BoxProof:
    """What :func:`prove_box` found for the box |delta_i| <= k.

    Attributes
    ----------
    k : float
    result : ProofResult
        ``proven``: stable on the whole box (every frequency certified on every leaf). ``destabilized``:
        ``delta`` (a sub-box's middle) is unstable. ``undecided``: the budget ran out.
    delta : ndarray or None
    steps : int
        D-G minimizations used.
    leaves : int
        Sub-boxes made.
    trace : tuple of (steps, open leaves, uncovered bandwidth in rad/s)
        After the whole box and after each split: how much was left to prove.
    """

    k: float
    result: ProofResult
    delta: np.ndarray | None = None
    steps: int = 0
    leaves: int = 1
    trace: tuple = field(default=(), repr=False)


def _split_parameter(cl: ClosedLFT, w: float, candidates: int = 2):
    """Which parameter to halve, for a box whose band near ``w`` is open: of the parameters that move the two
    closed-loop eigenvalues nearest j w most (``candidates`` each), the one whose halves have the lowest D-G
    bound at w (the worse half's). Returns (parameter, D-G minimizations used)."""
    lam, grad = cl.eig_gradients(np.zeros((1, len(cl.reps))))
    near = np.argsort(np.abs(lam[0] - 1j * w))[:2]
    cand = list(dict.fromkeys(int(i) for j in near for i in np.argsort(-np.abs(grad[0, j]))[:candidates]))
    if len(cand) == 1:
        return cand[0], 0
    p = len(cl.reps)
    real = np.ones(cl.Bw.shape[1], dtype=bool)
    best, pick = np.inf, cand[0]
    for i in cand:
        worst = 0.0
        for sign in (-1.0, 1.0):
            c, r = np.zeros(p), np.ones(p)
            r[i], c[i] = 0.5, 0.5 * sign
            half = sub_box(cl, c, r)
            try:
                Z = half.N_at(w)
                v = dg_bound(Z, real, scaled_norm_bound(Z[None])[1][0], maxiter=40, reps=cl.reps)[0]
            except np.linalg.LinAlgError:  # a half's middle with an eigenvalue at j w: no bound there
                v = np.inf
            worst = max(worst, v if np.isfinite(v) else np.inf)
        if worst < best:
            best, pick = worst, i
    return pick, 2 * len(cand)


def _width(gaps) -> float:
    return float(sum(min(b, 1e6) - a for a, b in gaps))


@one_blas_thread()  # small dense matrices: BLAS threads only cost (parallel.one_blas_thread); a no-op when nested
def prove_box(cl: ClosedLFT, k: float, *, max_steps: int = 60, slack: float = 0.005) -> BoxProof:
    """Prove the loop stable on the whole box |delta_i| <= k by branch-and-bound, or find it unstable there.

    The whole box first: certificates of mu < 1 chained over [0, inf) (:func:`cover_band`). Then, as long as
    a leaf leaves a frequency band uncertified, it is halved along the parameter that moves the closed-loop
    modes nearest that band most and whose halves bound lowest there (:func:`_split_parameter`), and each half
    covers only its parent's open bands. Leaves with the most bandwidth left open go first. ``max_steps`` is a
    budget of certificate
    attempts (each one or two D-G minimizations), checked before each split: the last split's bands finish,
    so it can be passed by a few.
    """
    if any(np.iscomplexobj(m) for m in (cl.A, cl.Bw, cl.Cz)):
        raise InputError(
            "prove_box: the loop's matrices must be real (the frequencies w < 0 are then those of "
            "w > 0, conjugated); got complex ones"
        )
    if np.max(np.linalg.eigvals(cl.A).real) >= 0:
        return BoxProof(k, ProofResult.DESTABILIZED, np.zeros(len(cl.reps)))
    p = len(cl.reps)
    root = sub_box(cl, np.zeros(p), np.full(p, float(k)))
    gaps, steps, _, _ = cover_band(root, 0.0, np.inf, slack=slack, max_steps=max_steps)
    leaves = [(np.zeros(p), np.ones(p), gaps)] if gaps else []
    trace = [(steps, len(leaves), _width(gaps))]
    made = 1
    while leaves:
        if steps >= max_steps:
            return BoxProof(k, ProofResult.UNDECIDED, None, steps, made, tuple(trace))
        leaves.sort(key=lambda lf: _width(lf[2]))
        c, r, gaps = leaves.pop()
        a, b = max(gaps, key=lambda g: min(g[1], 1e6) - g[0])
        i, used = _split_parameter(sub_box(cl, k * c, k * r), 0.5 * (a + min(b, 2.0 * a + 1.0)))
        steps += used
        for sign in (-1.0, 1.0):
            c2, r2 = c.copy(), r.copy()
            r2[i] = 0.5 * r[i]
            c2[i] = c[i] + sign * r2[i]
            child = sub_box(cl, k * c2, k * r2)
            made += 1
            if np.max(np.linalg.eigvals(child.A).real) >= 0:
                return BoxProof(k, ProofResult.DESTABILIZED, k * c2, steps, made, tuple(trace))
            open_ = []
            for lo, hi in gaps:
                g, s, _, _ = cover_band(child, lo, hi, slack=slack, max_steps=max(1, max_steps - steps))
                steps += s
                open_ += g
            if open_:
                leaves.append((c2, r2, open_))
        trace.append((steps, len(leaves), sum(_width(lf[2]) for lf in leaves)))
    return BoxProof(k, ProofResult.PROVEN, None, steps, made, tuple(trace))
