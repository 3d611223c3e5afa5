"""The mu upper bound over every frequency, and the stability margin it proves.

``1 / sup_w mu_ub(N(jw))``, N the closed loop seen by Delta, is a lower bound on the robust stability margin
k_max; mu_ub is the D-G scaled bound of one matrix (:mod:`robust_hsv.analysis.mu_bound`).

The supremum is over every frequency, not a grid: :func:`mu_lower_margin` chains D-G certificates from w = 0
to infinity, each proving a whole frequency interval through the Hamiltonian of its frequency-domain
inequality (:func:`certificate_crossings`). That is what lets the bound work on the real set as it is: real
mu is discontinuous in frequency, and a gridded real bound can miss its peak, which is why a small complex
companion per real channel (``complex_eps``, still available) used to be needed -- at the price of a set 5 %
larger and a margin about 20 % low on the reference designs' structural loops (NOTES.md).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field

import numpy as np
import scipy.linalg

from robust_hsv.analysis.closed_lft import ClosedLFT
from robust_hsv.analysis.dg_sdp import dg_converged
from robust_hsv.analysis.mu_bound import (
    _scaling_matrices,
    ab13md_bound,
    certificate_bound,
    complex_companion,
    dg_bound,
    mu_structure,
    scaled_norm_bound,
)
from robust_hsv.analysis.mu_peak import (
    CONVERGE_PROGRAMS,
    _converged_peak,
    _local_peak,
    _N_at,
    _valid_scaling,
)
from robust_hsv.errors import InputError
from robust_hsv.parallel import one_blas_thread

__all__ = [
    "COVER_MIN_ROOM",
    "COVER_ROOM",
    "MuBound",
    "Coverage",
    "certificate_crossings",
    "cover_band",
    "mu_lower_margin",
    "mu_grid",
]


#: A coverage point's D-G minimization stops once its bound is below beta / (1 + slack)^COVER_ROOM: the certificate
#: needs mu (1 + slack) <= beta at its own point, and a second slack of room lets its interval reach beyond it
#: (measured on the reference designs' structural loops: the coverage takes about as many steps as minimizing
#: to the end, at about half the time; 3 instead of 2 is slower).
COVER_ROOM = 2

#: With ``converge``: the least room a coverage certificate is taken with before its bound is converged (a
#: certificate at w with bound mu holds at beta around w wherever mu (1 + COVER_MIN_ROOM) < beta; the interval
#: is narrower the less room it has), and above which a converged bound raises beta.
COVER_MIN_ROOM = 1e-3


def mu_grid(cl: ClosedLFT, extra=()) -> np.ndarray:
    eig = np.linalg.eigvals(cl.A)
    base = np.concatenate([[0.0], np.geomspace(1e-3, 2e3, 400)])
    dense = []
    for w0 in list(np.abs(eig.imag[eig.imag > 1e-6])) + list(extra):
        dense.append(w0 * np.linspace(0.9, 1.1, 41))
    return np.unique(np.concatenate([base] + dense)) if dense else base


@dataclass(frozen=True)
class Coverage:
    """One D-G certificate and the frequency interval it proves: mu(N(jw)) < beta for every w in (low, high).

    ``d, ghat`` are the scalings in the scaled form of :func:`certificate_bound` (vectors for scalar blocks,
    block-diagonal matrices T and Ghat where a real scalar is repeated); ``at_rad_s`` is where they were
    minimized (the interval holds it), and ``bound`` the mu upper bound they prove there.
    """

    low: float
    high: float
    at_rad_s: float
    d: np.ndarray = field(repr=False)
    ghat: np.ndarray = field(repr=False)
    bound: float = float("nan")


@dataclass(frozen=True)
class MuBound:
    """A mu upper bound over frequency and the stability margin it proves.

    Attributes
    ----------
    peak : float
        beta: mu(N(jw)) < beta at every frequency the certificates cover (all w >= 0 when ``certified``).
    peak_freq_rad_s : float
        Where the peak was met: with ``converge``, the grid point of the converged peak, or the coverage point
        where beta was raised to a peak the grid missed; NaN where no frequency's converged bound is above
        ``floor`` (the floor is then the peak). Without, where the largest minimized bound was met.
    certified : bool
        The certificates' intervals cover [0, inf): nothing between grid points is assumed.
    intervals : tuple of Coverage
    grid_points, refinements : int
        The frequency grid of the first pass, and the D-G minimizations in all (grid pass and coverage).
    grid_rad_s, grid_bound : arrays
        The grid pass's frequencies and a proven upper bound on mu at each (the D-G bound where it could be
        the peak, minimized until it is below the peak so far and ``floor``; elsewhere the best certificate of
        another point or the Osborne bound):
        :meth:`curve` merges them with the coverage's points.
    programs : int
        The semidefinite programs that converged the grid's peak (``converge`` of :func:`mu_lower_margin`).
    """

    peak: float
    peak_freq_rad_s: float
    certified: bool
    intervals: tuple = ()
    grid_points: int = 0
    refinements: int = 0
    grid_rad_s: np.ndarray = field(default_factory=lambda: np.zeros(0), repr=False)
    grid_bound: np.ndarray = field(default_factory=lambda: np.zeros(0), repr=False)
    programs: int = 0

    def curve(self) -> tuple:
        """(w in rad/s, a proven upper bound on mu at each w), sorted by w: the grid pass's points and the
        coverage certificates' own points, each the smaller of its own bound and, where the coverage is
        certified, ``peak`` (which the coverage proves at every frequency; a grid point left at its cheap bound
        by a budget of refinements can be above it). Between the points the coverage proves mu < ``peak``,
        nothing finer."""
        w = np.concatenate([self.grid_rad_s, [c.at_rad_s for c in self.intervals]])
        b = np.concatenate([self.grid_bound, [c.bound for c in self.intervals]])
        if self.certified:
            b = np.minimum(b, self.peak)
        order = np.argsort(w, kind="stable")
        return w[order], b[order]

    @property
    def margin(self) -> float:
        """1 / peak where the whole frequency axis is certified (a proven lower bound on k_max), else 0."""
        if not self.certified:
            return 0.0
        return 1.0 / self.peak if self.peak > 0 else float("inf")


def _state_space_of_Z(cl: ClosedLFT, complex_eps: float):
    """(A, B, C, D) of Z(s) = complex_companion(N(s)), A balanced (a diagonal similarity: Z is unchanged)."""
    A, Bw, Cz, Dzw = cl.A, cl.Bw, cl.Cz, cl.Dzw
    if complex_eps > 0:
        Bw = np.hstack([Bw, Bw])
        Cz = np.vstack([Cz, complex_eps * Cz])
        Dzw = np.block([[Dzw, Dzw], [complex_eps * Dzw, complex_eps * Dzw]])
    _, (s, _) = scipy.linalg.matrix_balance(A, permute=False, separate=True)
    return A * (1.0 / s)[:, None] * s[None, :], Bw / s[:, None], Cz * s[None, :], Dzw


def certificate_crossings(sys_z, d, ghat, beta, *, rtol: float = 1e-5, max_ratio: float | None = None) -> np.ndarray:
    """The frequencies w where the D-G certificate (d, ghat) at level beta stops or starts to hold.

    The certificate holds at w where Phi(w) = Y^H Y + j (Ghat Y - Y^H Ghat) - beta^2 I < 0, Y = D Z(jw) D^-1
    (:func:`certificate_bound`). With Z(s) = C (sI - A)^-1 B + D from ``sys_z``, Phi is a Popov function, and
    Phi(w) is singular exactly where jw is an eigenvalue of the Hamiltonian built from it (the KYP lemma's
    frequency test, as in the H-infinity norm's bisection): between two consecutive such w, Phi keeps its
    inertia. Eigenvalues within ``rtol`` (relative) of the imaginary axis count as crossings, so that one lost
    to rounding shortens an interval instead of lengthening it. Returns the sorted w (both signs), or None
    where the scalings overflow, or where the Hamiltonian's largest entry is above ``max_ratio`` times (1 + A's
    largest), if given (its eigenvalues near the axis are then only as good as that scale allows).
    """
    A, B, C, D = sys_z
    m = len(d)
    T, G = _scaling_matrices(d, ghat)
    Ti = np.linalg.inv(T)
    Cy = T @ C
    By = B @ Ti
    Dy = T @ D @ Ti
    P = Cy.conj().T @ Cy
    S = Cy.conj().T @ (Dy - 1j * G)
    R = Dy.conj().T @ Dy - 1j * Dy.conj().T @ G + 1j * G @ Dy - beta**2 * np.eye(m)
    with np.errstate(over="ignore", invalid="ignore"):  # out-of-range scalings are refused just below
        Ri = np.linalg.inv(R)
        F = A - By @ Ri @ S.conj().T
        H = np.block([[F, -By @ Ri @ By.conj().T], [-(P - S @ Ri @ S.conj().T), -F.conj().T]])
    if not np.all(np.isfinite(H)) or (
        max_ratio is not None and np.max(np.abs(H)) > max_ratio * (1.0 + np.max(np.abs(A)))
    ):
        # scalings out of floating-point range, or (with max_ratio) so far out that the Hamiltonian's
        # eigenvalues can lose crossings to rounding (a real channel that mu does not see drives G towards
        # infinity): no answer (the caller takes another certificate)
        return None
    lam = np.linalg.eigvals(H)
    on = np.abs(lam.real) <= rtol * np.maximum(1.0, np.abs(lam))
    return np.sort(lam.imag[on])


def _certify_at(
    cl, sys_z, w, beta, real, complex_eps, slack, warm, reps=None, room=None, converge=False, peak_near=None
):
    """A certificate at frequency w: (mu it proves at w, d, ghat, beta, crossings), or None where none could be
    built. From the last certificate (``warm``, a few iterations) when that already proves w with room, else
    minimized from w's own Osborne balancing. With ``room``, the minimization stops once its bound is below
    beta / (1 + slack)^room (:data:`COVER_ROOM`); without, it runs to the end (:func:`cover_band`, whose beta is
    fixed, needs each interval as wide as it can be). Without ``converge``, beta rises to mu (1 + slack) wherever
    the certificate's bound mu has less room than ``slack``. With it, beta is raised only by a converged bound: a
    certificate with less room than ``slack`` is taken as it is where it has :data:`COVER_MIN_ROOM`; where it has
    not, its bound is converged (:func:`~robust_hsv.analysis.dg_sdp.dg_converged`) and raises beta only if that
    too is within COVER_MIN_ROOM of beta, so that whether beta moves does not depend on where a quasi-Newton
    minimization stopped; it then rises to (1 + slack) times the larger of that bound and ``peak_near(w)`` (the
    local maximum of the converged bound, :func:`~robust_hsv.analysis.mu_peak._local_peak`), which does not
    depend on where w fell."""
    Z = complex_companion(_N_at(cl, w), complex_eps)
    d_osb, no_g = scaled_norm_bound(Z[None])[1][0], np.zeros(len(real))
    once = functools.cache  # each attempt is computed at most once, whichever pass asks for it
    goal = None if room is None else beta / (1.0 + slack) ** room  # no more is asked of it (COVER_ROOM)
    dg = once(lambda: dg_bound(Z, real, d_osb, reps=reps, target=goal))
    tries = []  # (attempt, is the warm start)
    if warm is not None:
        tries.append((once(lambda: dg_bound(Z, real, warm[0], warm[1], maxiter=15, reps=reps)), True))
    tries.append((dg, False))
    # a plain D scaling (Osborne's) still certifies where a channel mu does not see drives G out of range
    tries.append((once(lambda: (float(certificate_bound(Z[None], d_osb, no_g)[0]), d_osb, no_g)), False))

    @functools.cache
    def converged(k):  # the k-th attempt's bound, converged from its own certificate (at most once)
        mu, d, gh = tries[k][0]()
        sol = dg_converged(Z, real, reps, start=(mu, d, gh), max_programs=CONVERGE_PROGRAMS)
        return (sol.upper, sol.d, sol.ghat) if sol.upper < mu and _valid_scaling(sol.d, sol.ghat) else (mu, d, gh)

    # well-scaled certificates first (a Hamiltonian within 1e13 of A's scale); only where none is, the others
    for max_ratio in (1e13, None):
        for k, (attempt, is_warm) in enumerate(tries):
            try:
                mu, d, gh = attempt()
                if not _valid_scaling(d, gh):
                    continue
                if is_warm and mu * (1.0 + (COVER_MIN_ROOM if converge else slack)) > beta:
                    continue  # the warm start does not prove w with room: minimize properly
                if not converge:
                    b = max(beta, mu * (1.0 + slack))
                else:
                    if mu * (1.0 + COVER_MIN_ROOM) >= beta:
                        mu, d, gh = converged(k)
                    if mu * (1.0 + COVER_MIN_ROOM) < beta:
                        b = beta
                    else:  # a peak the grid missed: beta rises to its local maximum (not to where w fell)
                        b = max(mu, peak_near(w) if peak_near is not None else mu) * (1.0 + slack)
                x = certificate_crossings(sys_z, d, gh, b, max_ratio=max_ratio)
            except np.linalg.LinAlgError:  # scalings too far out for LAPACK: the next attempt
                continue
            if x is not None:
                return mu, d, gh, b, x
    return None


def _cover(
    cl: ClosedLFT,
    beta: float,
    real,
    complex_eps: float,
    slack: float,
    max_steps: int,
    reps=None,
    converge=False,
    grid=None,
):
    """Certificates from w = 0 upwards until one holds to infinity, each interval overlapping the last.

    A certificate at w_i proves mu < beta on the interval (low, high) around w_i between the frequencies
    where it stops holding (:func:`certificate_crossings`). The next one is tried a step beyond ``high`` (half
    the last interval's width, relative), so that it covers new ground on both sides; where its interval does
    not reach back to ``high``, the next is taken at ``high`` itself, which it then holds inside. beta rises to
    mu_i (1 + slack) wherever mu_i (1 + slack) is above it (the grid missed a higher point), so that every
    certificate holds at its own w_i strictly; a certificate that holds at beta holds at every larger beta, so
    raising beta keeps the earlier intervals. With ``converge`` (see :func:`_certify_at`), beta rises to the
    local maximum of the converged bound between the ``grid`` points around w_i. Returns (beta, intervals,
    complete, steps, the largest mu_i and its w).
    """
    sys_z = _state_space_of_Z(cl, complex_eps)
    peak_near = None
    if converge and grid is not None and len(grid) > 1:
        # at most once a frequency (each attempt at w asks again)
        peak_near = functools.cache(
            functools.partial(_local_peak, cl, grid=np.asarray(grid), real=real, reps=reps, complex_eps=complex_eps)
        )
    reach, out, steps, top, w_top, warm, jump = 0.0, [], 0, 0.0, float("nan"), None, 0.0
    while steps < max_steps:
        w = reach * (1.0 + jump) if reach > 0 else 0.0
        got = _certify_at(cl, sys_z, w, beta, real, complex_eps, slack, warm, reps, COVER_ROOM, converge, peak_near)
        steps += 1
        if got is None:
            return beta, tuple(out), False, steps, top, w_top
        mu, d, gh, beta, x = got
        eps_w = 1e-9 * (1.0 + w)  # Phi(w) < 0 here, with room (slack): no crossing can sit at w itself
        above, below = x[x > w + eps_w], x[(x < w - eps_w) & (x >= 0)]
        high = float(above.min()) if above.size else float("inf")
        low = float(below.max()) if below.size else 0.0
        if w > reach and low >= reach:
            jump = 0.0  # a gap between reach and this interval: certify at reach itself next
            continue
        if mu > top:
            top, w_top = mu, w
        out.append(Coverage(low, high, w, d, gh, float(mu)))
        warm = (d, gh)
        if not np.isfinite(high):
            return beta, tuple(out), True, steps, top, w_top
        jump = 0.5 * (high - max(low, reach)) / max(high, 1e-12)
        reach = high
    return beta, tuple(out), False, steps, top, w_top


def cover_band(cl: ClosedLFT, lo: float, hi: float, *, beta: float = 1.0, slack: float = 0.005, max_steps: int = 40):
    """Certificates of mu < ``beta`` chained over the band [lo, hi] at a fixed beta, and what they leave open.

    As in :func:`mu_lower_margin`'s coverage, each D-G certificate proves the whole frequency interval around
    its own point (:func:`certificate_crossings`), but beta is not raised: where the minimized bound is at or
    above beta / (1 + ``slack``), the point cannot be certified, the chain steps on (by a fraction of w: 1 % or
    an eighth of the band relative to its top, whichever is less, at least 1e-3 rad/s, growing by half a step
    while it keeps failing, up to half of w) until a certificate holds again, and the stretch between is a gap. What
    :mod:`robust_hsv.analysis.branch_bound` hands to the sub-boxes. Returns (gaps as a list of (a, b), the
    D-G minimizations used, the largest bound met and its w); where ``max_steps`` runs out, the rest of the
    band is a gap.
    """
    sys_z = _state_space_of_Z(cl, 0.0)
    real = np.ones(cl.Bw.shape[1], dtype=bool)
    reps = tuple(cl.reps)
    gaps, steps, top, w_top = [], 0, 0.0, float("nan")
    first = 0.01 if not np.isfinite(hi) else min(0.01, (hi - lo) / (8.0 * max(hi, 1e-12)))
    reach, w, jump, warm, gap_from, fail_step, w_fail = lo, lo, 0.0, None, None, first, lo
    while steps < max_steps:
        try:
            got = _certify_at(cl, sys_z, w, beta, real, 0.0, slack, warm, reps)
        except np.linalg.LinAlgError:  # N(jw) out of LAPACK's reach (w at a pole of a sub-box's middle)
            got = None
        steps += 1
        if got is not None and got[0] > top:
            top, w_top = got[0], w
        if got is None or got[3] > beta:  # no certificate of mu < beta at w
            gap_from = reach if gap_from is None else gap_from
            w_fail = w
            w, warm, fail_step = max(w * (1.0 + fail_step), w + 1e-3), None, min(1.5 * fail_step, 0.5)
            if w >= hi or not np.isfinite(w):
                gaps.append((gap_from, hi))
                return gaps, steps, top, w_top
            continue
        mu, d, gh, _, x = got
        eps_w = 1e-9 * (1.0 + w)
        # the interval is open, (low, high); low over every crossing below w (a crossing that rounds below 0
        # must not make w = 0 look held); the ends are compared with room for the rounding of a crossing
        above, below = x[x > w + eps_w], x[x < w - eps_w]
        high = float(above.min()) if above.size else float("inf")
        low = float(below.max()) if below.size else -float("inf")
        if gap_from is not None:
            # the stretch from the gap's start to the last point that failed stays open, whatever this
            # certificate's interval claims below w (it was not minimized there)
            gaps.append((gap_from, max(low, w_fail)))
            gap_from, fail_step = None, first
        elif w > reach and low >= reach - 1e-9 * (1.0 + reach):
            w, jump = reach, 0.0  # a stretch between reach and this interval: certify at reach next
            continue
        warm = (d, gh)
        if high > hi or high == float("inf"):  # past the band's end (open intervals), or to infinity
            return gaps, steps, top, w_top
        jump = 0.5 * (high - max(low, reach)) / max(high, 1e-12)
        reach = high
        w = min(reach * (1.0 + jump), hi)
    gaps.append((gap_from if gap_from is not None else reach, hi))
    return gaps, steps, top, w_top


@one_blas_thread()  # small dense matrices: BLAS threads only cost (parallel.one_blas_thread); a no-op when nested
def mu_lower_margin(
    cl: ClosedLFT,
    *,
    complex_eps: float = 0.0,
    extra_freqs=(),
    floor: float = 0.0,
    max_calls: int | None = None,
    solver: str = "dg",
    slack: float = 0.005,
    max_steps: int = 200,
    beta_min: float = 1e-3,
    converge: bool = True,
) -> MuBound:
    """A certified mu upper bound over every frequency w >= 0: its peak, and the margin 1 / peak it proves.

    Two passes.

    1. **Grid**: every grid point gets a certified upper bound on mu; the maximum over the grid is a first
       peak. Every point starts with the cheap D-scaled complex bound (:func:`scaled_norm_bound`); the point
       whose bound is highest is then refined to the D-G scaled mixed bound (:func:`dg_bound`, from its
       Osborne balancing, or slycot's ab13md with ``solver='ab13md'``), and that point's (D, G) certificate
       bounds every other point too (:func:`certificate_bound`), until no point's bound is above both the
       largest refined value and ``floor`` (with ``floor = 1/upper``, the destabilizing delta found, mu peaks
       at least there anyway), or after ``max_calls`` refinements. A minimization stops as soon as its bound
       is at or below both (``target`` of :func:`dg_bound`): the point is then proven not to matter, and its
       bound is proven, not minimized.
    2. **Coverage**: at beta = max(that peak, ``floor``) (1 + ``slack``), certificates are chained from w = 0
       to infinity, each proving its whole frequency interval (:func:`certificate_crossings`), raising beta
       wherever the grid missed a higher point (each minimized until it holds with :data:`COVER_ROOM` room).
       Nothing between grid points is assumed: ``certified`` says the chain reached infinity within
       ``max_steps`` D-G minimizations, and only then is ``margin`` = 1/beta a proven lower bound on k_max
       (else 0).

    Real-only mu is discontinuous in frequency, which is why a gridded real bound can miss its peak; the
    coverage is what makes ``complex_eps = 0`` (no complex companion: the set as it is) safe. The price of the
    proof is ``slack``: the margin is at most (1 + slack) below the bound at the peak. ``beta_min`` caps the
    margin that is worth proving (1 / beta_min; a loop that mu barely sees would otherwise ask for a
    certificate at beta near 0).

    With ``converge`` (the default), the peak the coverage starts from is the grid's highest *converged* D-G
    bound (:mod:`robust_hsv.analysis.mu_peak`: semidefinite programs with a dual proof of a 1e-5 gap,
    :func:`~robust_hsv.analysis.dg_sdp.dg_converged`), and the coverage raises beta only by a converged bound
    above it by more than :data:`COVER_MIN_ROOM` (a peak the grid missed). The quasi-Newton bound stops before
    it converges, 0.2-3 % above the converged one at the reference designs' peaks, at a point that moves with
    the BLAS kernel's rounding; so did the margin, by up to 6e-3 between kernels. Converged, it is the same on
    the reference designs' structural loops to 3e-8 (the default kernel against ``OPENBLAS_CORETYPE=SandyBridge``),
    and up to 0.65 % higher (a tighter bound), at about 1.4x the time. What it cannot make reproducible: a peak
    the grid misses by less than ``slack`` and more than COVER_MIN_ROOM, which a coverage point may or may not
    land on (none on the reference loops).
    """
    if solver not in ("dg", "ab13md"):
        raise InputError(f"solver={solver!r}: expected 'dg' (the D-G bound minimized here) or 'ab13md' (slycot)")
    if not (0 < slack < 1):
        raise InputError(f"slack={slack!r}: expected a number in (0, 1), the relative room a certificate needs")
    if np.max(np.linalg.eigvals(cl.A).real) >= 0:
        return MuBound(float("inf"), float("nan"), True)  # unstable at the centre: k_max = 0
    grid = mu_grid(cl, extra_freqs)
    n = cl.A.shape[0]
    I = np.eye(n)
    N = (
        cl.Cz[None]
        @ np.linalg.solve(
            1j * grid[:, None, None] * I[None] - cl.A[None], np.broadcast_to(cl.Bw, (grid.size,) + cl.Bw.shape)
        )
        + cl.Dzw[None]
    )
    Z = complex_companion(N, complex_eps)
    nblock, itype = mu_structure(N.shape[1], complex_eps)
    real = itype == 1
    # a repeated real scalar gets full-block D and G scalings (the complex companions stay scalars)
    reps = tuple(cl.reps) if complex_eps <= 0 else None
    bound, d_osb = scaled_norm_bound(Z)
    done = np.zeros(grid.size, dtype=bool)
    certs = {}
    peak, w_peak, calls = 0.0, float("nan"), 0
    while True:
        cand = np.where(done, -np.inf, bound)
        i = int(np.argmax(cand))
        if not np.isfinite(cand[i]) or cand[i] <= max(peak, floor) or (max_calls is not None and calls >= max_calls):
            break
        if solver == "ab13md":
            mu, d, gh = ab13md_bound(Z[i], nblock, itype)
            if _valid_scaling(d, gh):
                mu = max(mu, float(certificate_bound(Z[i : i + 1], d, gh)[0]))  # never below what it proves
        else:
            # from this point's own Osborne balancing: measured tighter at the peak than a start from the
            # certificate of another frequency (which can sit where the largest eigenvalue is multiple)
            # a point matters only where its bound is above both the peak so far and the floor (the coverage
            # starts at the larger of the two anyway): its minimization stops once it proves that it is not
            goal = max(peak, floor) if max(peak, floor) > 0 else None
            mu, d, gh = dg_bound(Z[i], real, d_osb[i], reps=reps, target=goal)
        calls += 1
        mu = min(mu, bound[i])  # both are proven bounds
        done[i] = True
        bound[i] = mu
        if mu > peak:
            peak, w_peak = mu, float(grid[i])
        if _valid_scaling(d, gh):
            certs[i] = (mu, d, gh)
            # the certificate bounds every other point; only those still above the peak can matter again
            live = np.flatnonzero(~done & (bound > peak))
            if live.size:
                bound[live] = np.minimum(bound[live], certificate_bound(Z[live], d, gh))
    programs, i_peak = 0, None
    if converge and np.max(bound) > max(floor, beta_min):  # points left above the floor (a budget of calls too)
        peak, i_peak, programs = _converged_peak(Z, d_osb, bound, certs, real, reps, max(floor, beta_min))
    if converge:  # where no point's converged bound is above the floor, no frequency is the peak's
        w_peak = float(grid[i_peak]) if i_peak is not None else float("nan")
    beta0 = max(peak, floor, beta_min) * (1.0 + slack)
    beta, intervals, complete, steps, top, w_top = _cover(
        cl, beta0, real, complex_eps, slack, max_steps, reps, converge, grid
    )
    if top > peak and (not converge or beta > beta0):
        w_peak = w_top
    return MuBound(
        float(beta), w_peak, complete, intervals, int(grid.size), calls + steps, grid, bound.copy(), programs
    )
