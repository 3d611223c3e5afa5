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

import control as ct
import numpy as np
import scipy.linalg
import scipy.optimize

from robust_hsv.analysis.branch_bound import ProofResult, prove_box
from robust_hsv.analysis.closed_lft import ClosedLFT, lft_closed_loop
from robust_hsv.analysis.destabilizing import destabilizing_delta, interior_search
from robust_hsv.analysis.mu import mu_lower_margin
from robust_hsv.parallel import one_blas_thread

__all__ = [
    "RobustMargin",
    "robust_margin",
    "one_parameter_margin",
    "DECIDED_RATIO",
    "EXACT_RTOL",
    "MarginMethod",
]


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
        The critical frequency, rad/s: where the mu bound peaks above 1 / upper (the converged peak,
        :class:`~robust_hsv.analysis.mu.MuBound`); where no frequency's bound is above it, the frequency of the
        root that crosses the imaginary axis at the destabilizing delta (mu reaches 1 / upper there). NaN for
        the exact one-parameter margin.
    found_by : str
        Which search found ``delta`` (``'ray'``, ``'worst vertex'``, ``'inside the box'``, ``'centre'``, or
        ``'gradient ascent'``: :func:`interior_search`, run where the interval is still wider than
        :data:`DECIDED_RATIO`; ``'branch-and-bound'``: a sub-box's unstable middle,
        :func:`~robust_hsv.analysis.branch_bound.prove_box`).
    certified : bool
        The mu bound's certificates cover [0, inf) (see :class:`robust_hsv.analysis.mu.MuBound`).
    mu_curve : tuple of two arrays
        (w in rad/s, a proven upper bound on mu at each w): the bound against frequency behind ``lower``
        (:meth:`robust_hsv.analysis.mu.MuBound.curve`); empty arrays where ``lower`` is the exact one-parameter
        margin.
    """

    lower: float
    upper: float
    delta: np.ndarray | None
    params: tuple
    peak_freq_rad_s: float = float("nan")
    notes: dict = field(default_factory=dict)
    found_by: str = ""
    certified: bool = True
    mu_curve: tuple = field(default_factory=lambda: (np.zeros(0), np.zeros(0)), repr=False)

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


@one_blas_thread()  # small dense matrices: BLAS threads only cost (parallel.one_blas_thread); a no-op when nested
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
    mu_converge: bool = True,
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
    mu_converge : bool
        Start the coverage from the grid's converged peak and raise beta only by converged bounds (``converge``
        of :func:`~robust_hsv.analysis.mu.mu_lower_margin`): a lower end that does not move with the BLAS
        kernel's rounding (False: the quasi-Newton bounds alone, faster, and looser by up to 0.65 %).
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
        converge=mu_converge,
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
        "mu_converge": mu_converge,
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
    w_crit = mb.peak_freq_rad_s
    if not np.isfinite(w_crit) and delta is not None:
        w_crit = _crossing_frequency(cl, delta)
    return RobustMargin(
        float(lower),
        float(upper),
        delta,
        tuple(p.name for p in unc.params),
        float(w_crit),
        notes,
        how,
        mb.certified,
        mb.curve(),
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


def _crossing_frequency(cl: ClosedLFT, delta) -> float:
    """|Im| of the rightmost closed-loop root at ``delta`` (a destabilizing point: the root on the axis), rad/s."""
    lam = np.linalg.eigvals(cl.A_at(np.asarray(delta, float)[None])[0])
    return float(abs(lam[np.argmax(lam.real)].imag))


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
