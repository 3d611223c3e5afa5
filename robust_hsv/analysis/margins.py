"""Margins of a SISO loop: every crossing found by root finding, exact margins from eigenvalues, the disk margin.

A :class:`BrokenLoop` is the loop broken at one point (here the actuator
command), ``L(s) = C (sI - A)^-1 B + D``, in the negative-feedback convention:
with a loop gain ``c`` (1 nominal) the loop closes as ``1 + c L(s) = 0`` and
its closed-loop matrix is ``A - c B (1 + c D)^-1 C``.

Two independent computations of the same margins live here:

- :func:`crossings` -- the frequency domain: every gain crossing
  (``|L(jw)| = 1``) and every crossing of the negative real axis
  (``Im L(jw) = 0, Re L(jw) < 0``), including the one at zero frequency
  (``L(0)`` real and negative) and one at infinity (``D < 0``), each located
  by Brent's method between samples of a grid that is dense in a window
  around every lightly damped pole and zero of the loop and reaches two
  decades below the slowest and above the fastest of them;
- :func:`exact_margins` -- the time domain: the interval of real loop gain
  ``c = k`` about 1 and the loop phase rotation ``c = exp(-j phi)`` for which
  the closed loop stays stable, from the eigenvalues of the closed-loop
  matrix on a grid of ``c`` refined by bisection at the first instability
  (and at every near-miss of the spectral abscissa between grid points), with
  the root that crosses the imaginary axis at each edge.

For a loop that is stable at ``c = 1`` both give the same numbers (Nyquist:
the closed loop changes stability only where ``-1/c`` lies on ``L(jw)``):
the nearest phase crossings bound the gain interval and the smallest
``|phase margin|`` over the gain crossings is the phase rotation margin.
The tests hold the two against each other and against python-control's
``stability_margins`` and ``disk_margins``; the crossing search here does
better than ``stability_margins`` on a state-space loop because it does not
depend on a fixed grid (it found the 24.5 rad/s phase crossing inside wing
mode 2's band, and the zero-frequency crossing, that grid-only searches can
miss).

References
----------
Skogestad and Postlethwaite, *Multivariable Feedback Control*, 2nd ed.,
Wiley 2005, Sec. 2.4 (gain, phase and delay margins).
Seiler, Packard and Gahinet, "An introduction to disk margins", IEEE Control
Systems Magazine 40(5), 2020, pp. 78-95 (the balanced disk margin, sigma = 0).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import brentq, minimize_scalar
from robust_hsv.analysis.interconnection import lower_lft
from robust_hsv.errors import InputError
import scipy.linalg

__all__ = [
    "BrokenLoop",
    "Crossing",
    "DiskMargin",
    "ExactMargin",
    "ExactMargins",
    "crossings",
    "crossing_brackets",
    "frequency_grid",
    "peak_gain",
    "disk_margin",
    "delay_margin",
    "exact_margins",
]


@dataclass(frozen=True)
class BrokenLoop:
    """A SISO loop ``L(s) = C (sI - A)^-1 B + D`` (negative-feedback convention: ``1 + L = 0`` at instability).

    Attributes
    ----------
    A : ndarray, shape (n, n)
    B : ndarray, shape (n, 1)
    C : ndarray, shape (1, n)
    D : float
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: float = 0.0

    @classmethod
    def from_system(cls, sys, *, balance: bool = True) -> BrokenLoop:
        """From a SISO ``control.StateSpace`` (or anything with A, B, C, D); see :meth:`from_matrices`."""
        return cls.from_matrices(*(getattr(sys, k) for k in "ABCD"), balance=balance)

    @classmethod
    def from_matrices(cls, A, B, C, D, *, balance: bool = True) -> BrokenLoop:
        """From the matrices of a SISO realization.

        With ``balance`` (default) the realization is diagonally balanced
        (``scipy.linalg.matrix_balance``, no permutation): L and the
        closed-loop eigenvalues are unchanged, and A's condition number drops
        from about 1e17 to 1e10 on this plant (entries 1e-10 to 2e7), which is
        what makes L(0) computable.
        """
        A, B, C, D = (np.asarray(x, dtype=float) for x in (A, B, C, D))
        if B.ndim != 2 or C.ndim != 2 or B.shape[1] != 1 or C.shape[0] != 1:
            raise InputError(f"a broken loop is SISO; got B of shape {B.shape} and C of shape {C.shape}")
        if balance and A.shape[0]:
            A, (s, _) = scipy.linalg.matrix_balance(A, permute=False, separate=True)
            B, C = B / s[:, None], C * s[None, :]
        return cls(A, B, C, float(D.reshape(-1)[0]) if D.size else 0.0)

    @property
    def nstates(self) -> int:
        return self.A.shape[0]

    def __call__(self, w) -> np.ndarray:
        """L(jw) at frequencies ``w`` (rad/s, scalar or array; w = 0 allowed when A is nonsingular).

        From the modal form ``sum_i r_i / (jw - lambda_i) + D`` (one eigendecomposition of A, then O(n) a
        frequency) wherever its first-order error bound is below 1e-6 of |L(jw)| (1e-5 dB; measured
        errors are 1e-13 to 3e-8); elsewhere, and when A's eigenvectors are ill-conditioned, by solving
        ``(jw I - A) x = B`` at that frequency.
        """
        w = np.asarray(w, dtype=float)
        flat = np.atleast_1d(w)
        n = self.nstates
        if n == 0:
            out = np.full(flat.shape, complex(self.D))
            return out.reshape(w.shape) if w.ndim else complex(out[0])
        modal = self._modal()
        if modal is None:
            out = self._direct(flat)
        else:
            lam, r, e_res, e_pole = modal
            out = np.empty(flat.shape, dtype=complex)
            for k in range(0, flat.size, 2048):
                Rc = 1.0 / (1j * flat[k : k + 2048, None] - lam[None, :])
                out[k : k + 2048] = Rc @ r + self.D
                # first-order error of the modal sum: in each residue and each pole (eigenvalue condition numbers)
                R = np.abs(Rc)
                bound = R @ e_res + R**2 @ e_pole
                bad = np.nonzero(bound > 1e-6 * np.abs(out[k : k + 2048]))[0]
                if bad.size:
                    out[k + bad] = self._direct(flat[k + bad])
        return out.reshape(w.shape) if w.ndim else complex(out[0])

    def _direct(self, flat: np.ndarray) -> np.ndarray:
        n = self.nstates
        out = np.empty(flat.shape, dtype=complex)
        I = np.eye(n)
        b = self.B[:, 0]
        for k in range(0, flat.size, 512):
            ws = flat[k : k + 512]
            M = 1j * ws[:, None, None] * I[None] - self.A[None]
            x = np.linalg.solve(M, np.broadcast_to(b, (ws.size, n))[..., None])[..., 0]
            out[k : k + 512] = x @ self.C[0] + self.D
        return out

    def _modal(self):
        """(poles, residues, residue and pole error scales) of L, computed once; None when A's eigenvectors
        are too ill-conditioned (cond > 1e8) for the modal form to be worth checking."""
        cached = self.__dict__.get("_modal_form", False)
        if cached is not False:
            return cached
        form = None
        try:
            lam, V = np.linalg.eig(self.A)
            V = V / np.linalg.norm(V, axis=0)
            if np.linalg.cond(V) < 1e8:
                W = np.linalg.inv(V)
                kappa = np.linalg.norm(W, axis=1)  # each eigenvalue's condition number
                r = (self.C[0] @ V) * (W @ self.B[:, 0])
                eps = np.finfo(float).eps * self.nstates
                e_res = eps * kappa * np.abs(r)
                form = (lam, r, e_res, e_res * float(np.linalg.norm(self.A, 2)))
        except np.linalg.LinAlgError:
            form = None
        object.__setattr__(self, "_modal_form", form)
        return form

    def poles(self) -> np.ndarray:
        return np.linalg.eigvals(self.A) if self.nstates else np.zeros(0, complex)

    def zeros(self) -> np.ndarray:
        """The finite zeros of L (generalized eigenvalues of the Rosenbrock pencil)."""
        n = self.nstates
        if n == 0:
            return np.zeros(0, complex)
        P = np.block([[self.A, self.B], [self.C, np.array([[self.D]])]])
        Q = np.zeros_like(P)
        Q[:n, :n] = np.eye(n)
        z = scipy.linalg.eigvals(P, Q)
        return z[np.isfinite(z) & (np.abs(z) < 1e12)]

    def closed_loop_A(self, c=1.0) -> np.ndarray:
        """The closed-loop matrix ``A - c B (1 + c D)^-1 C`` for a loop gain c (real or complex): the loop
        closed with ``u = -c y`` (:func:`robust_hsv.analysis.interconnection.lower_lft`)."""
        return self.closed_loop_A_many(np.atleast_1d(c))[0]

    def closed_loop_A_many(self, cs) -> np.ndarray:
        """``closed_loop_A`` for every loop gain in ``cs``, stacked: shape (len(cs), n, n)."""
        cs = np.asarray(cs).reshape(-1)
        return lower_lft(
            self.A,
            None,
            self.B,
            None,
            self.C,
            None,
            None,
            None,
            np.array([[self.D]]),
            np.zeros((0, 0)),
            np.zeros((0, 1)),
            np.zeros((1, 0)),
            -cs[:, None, None],
            a_only=True,
        )


# ----------------------------------------------------------------------------- crossings


@dataclass(frozen=True)
class Crossing:
    """One crossing of the loop's frequency response.

    Attributes
    ----------
    kind : {'gain', 'phase'}
        'gain': |L(jw)| = 1. 'phase': L(jw) on the negative real axis.
    w : float
        rad/s (0 for the zero-frequency crossing, inf for one at infinity).
    L : complex
        The loop there.
    """

    kind: str
    w: float
    L: complex

    @property
    def phase_margin_deg(self) -> float:
        """Gain crossing: 180 + angle L, wrapped to (-180, 180] deg (its size is the phase rotation that reaches -1)."""
        return float((math.degrees(np.angle(self.L)) + 360.0) % 360.0 - 180.0)

    @property
    def gain_margin_db(self) -> float:
        """Phase crossing: -20 log10 |L|; positive: the gain may rise that much, negative: fall that much."""
        return float(-20.0 * math.log10(max(abs(self.L), 1e-300)))

    @property
    def margin(self) -> float:
        """The crossing's margin: phase margin (deg) of a gain crossing, gain margin (dB) of a phase crossing."""
        return self.phase_margin_deg if self.kind == "gain" else self.gain_margin_db

    @property
    def w_hz(self) -> float:
        return self.w / (2 * math.pi)


def _dynamics(loop: BrokenLoop):
    """Poles and zeros of the loop (the points the frequency grid must resolve)."""
    return np.concatenate([loop.poles(), loop.zeros()])


def frequency_grid(
    loop: BrokenLoop, *, per_decade: int = 80, window_points: int = 121, lightly_damped: float = 0.5, extra=()
) -> np.ndarray:
    """A frequency grid (rad/s) that resolves the loop: two decades past its slowest and fastest dynamics.

    Around every pole and zero with damping below ``lightly_damped`` it adds a
    window ``Im(p) +- 30 |Re(p)|`` (the resonance, where |L| and its phase
    move fastest), sampled at ``window_points`` points; ``extra`` adds
    frequencies of the caller's (for example elastic-mode bands).
    """
    r = _dynamics(loop)
    mags = np.abs(r[np.abs(r) > 1e-12])
    lo = min(1e-3, 0.01 * mags.min()) if mags.size else 1e-3
    hi = max(1e4, 100.0 * mags.max()) if mags.size else 1e4
    lo, hi = max(lo, 1e-9), min(hi, 1e9)
    parts = [np.geomspace(lo, hi, int(per_decade * math.log10(hi / lo)) + 2)]
    for p in r:
        wd, sig = abs(p.imag), abs(p.real)
        if wd <= 1e-9 or abs(p) == 0 or sig / abs(p) >= lightly_damped:
            continue
        half = max(30.0 * sig, 1e-4 * wd)
        win = np.linspace(max(wd - half, lo), wd + half, window_points)
        parts.append(win)
    for x in extra:
        parts.append(np.atleast_1d(np.asarray(x, dtype=float)))
    w = np.unique(np.concatenate(parts))
    return w[(w > 0) & np.isfinite(w)]


def crossing_brackets(L: np.ndarray) -> tuple:
    """The grid intervals (k, k + 1) of L(jw) on a frequency grid that hold a crossing: where log|L| changes
    sign (a gain crossing), and where Im L changes sign with Re L < 0 at one end at least (a candidate crossing
    of the negative real axis; the caller checks Re L < 0 at the crossing itself). Returns two index arrays.

    The one crossing detector: :func:`crossings` refines each bracket by Brent's method, the tuner by
    linear interpolation on its fixed grid."""
    lm = np.log(np.maximum(np.abs(L), 1e-300))
    gain = np.nonzero(np.signbit(lm[:-1]) != np.signbit(lm[1:]))[0]
    im = L.imag
    phase = np.nonzero((np.signbit(im[:-1]) != np.signbit(im[1:])) & ~((L.real[:-1] >= 0) & (L.real[1:] >= 0)))[0]
    return gain, phase


def crossings(loop: BrokenLoop, grid: np.ndarray | None = None, *, values: np.ndarray | None = None) -> tuple:
    """Every gain crossing and every crossing of the negative real axis of L(jw), sorted by frequency.

    Parameters
    ----------
    loop : BrokenLoop
    grid : ndarray, optional
        Frequencies (rad/s, positive, increasing); default :func:`frequency_grid`.
    values : ndarray, optional
        ``loop(grid)`` if the caller has it already.

    Returns
    -------
    tuple of Crossing
        Located by Brent's method to a relative 1e-10 in w between grid samples
        where log|L| or Im L changes sign; the zero-frequency crossing (L(0)
        real and negative) and one at infinity (D < 0) are included.
    """
    w = frequency_grid(loop) if grid is None else np.asarray(grid, dtype=float)
    L = loop(w) if values is None else values
    out = []
    # zero frequency: L(0) is real; negative means the Nyquist curve starts on the negative real axis
    if loop.nstates == 0 or np.linalg.cond(loop.A) < 1e14:
        L0 = complex(loop(0.0))
        if L0.real < 0 and abs(L0) > 0:
            out.append(Crossing("phase", 0.0, complex(L0.real, 0.0)))
    if loop.D < 0:
        out.append(Crossing("phase", math.inf, complex(loop.D, 0.0)))

    def refine(f, k):
        a, b = w[k], w[k + 1]
        try:
            return brentq(f, a, b, xtol=1e-14, rtol=1e-10, maxiter=200)
        except ValueError:  # no sign change after all (a sample exactly on the root)
            return a if abs(f(a)) <= abs(f(b)) else b

    gain, phase = crossing_brackets(L)
    for k in gain:
        wc = refine(lambda x: math.log(max(abs(loop(x)), 1e-300)), k)
        out.append(Crossing("gain", float(wc), complex(loop(wc))))
    for k in phase:
        wc = refine(lambda x: loop(x).imag, k)
        Lc = complex(loop(wc))
        if Lc.real < 0:
            out.append(Crossing("phase", float(wc), complex(Lc.real, 0.0)))
    return tuple(sorted(out, key=lambda c: (c.w, c.kind)))


def peak_gain(loop: BrokenLoop, lo: float, hi: float, grid: np.ndarray, values: np.ndarray | None = None):
    """(peak |L| in dB, its frequency) over [lo, hi] rad/s: the grid's maximum, refined by a bounded search."""
    w = np.asarray(grid)
    L = loop(w) if values is None else values
    band = np.nonzero((w >= lo) & (w <= hi))[0]
    if band.size == 0:
        mid = math.sqrt(lo * hi)
        return 20 * math.log10(max(abs(loop(mid)), 1e-300)), mid
    i = band[np.argmax(np.abs(L[band]))]
    a, b = max(lo, w[max(i - 1, 0)]), min(hi, w[min(i + 1, w.size - 1)])
    best_w, best = float(w[i]), float(abs(L[i]))
    if b > a:
        r = minimize_scalar(lambda x: -abs(loop(x)), bounds=(a, b), method="bounded", options={"xatol": 1e-9 * b})
        if -r.fun > best:
            best_w, best = float(r.x), float(-r.fun)
    return 20 * math.log10(max(best, 1e-300)), best_w


@dataclass(frozen=True)
class DiskMargin:
    """The balanced (sigma = 0) disk margin: gain and phase may change together within the disk.

    alpha = min_w 2 |1 + L| / |1 - L| = 1 / ||S - I/2||_inf; gain in
    [(1 - alpha/2)/(1 + alpha/2), (1 + alpha/2)/(1 - alpha/2)] and phase
    +-2 atan(alpha/2) together (Seiler, Packard and Gahinet 2020, Eq. 13).
    """

    alpha: float
    w: float

    @property
    def gain_margin_db(self) -> float:
        a = self.alpha
        return 20 * math.log10((1 + a / 2) / (1 - a / 2)) if a < 2 else math.inf

    @property
    def phase_margin_deg(self) -> float:
        return math.degrees(2 * math.atan(self.alpha / 2))


def disk_margin(loop: BrokenLoop, grid: np.ndarray, values: np.ndarray | None = None) -> DiskMargin:
    """The balanced disk margin over the grid, its minimum refined by a bounded search."""
    w = np.asarray(grid)
    L = loop(w) if values is None else values
    ratio = 2 * np.abs(1 + L) / np.maximum(np.abs(1 - L), 1e-300)
    i = int(np.argmin(ratio))
    best, best_w = float(ratio[i]), float(w[i])
    a, b = w[max(i - 1, 0)], w[min(i + 1, w.size - 1)]
    if b > a:
        f = lambda x: 2 * abs(1 + loop(x)) / max(abs(1 - loop(x)), 1e-300)  # noqa: E731
        r = minimize_scalar(f, bounds=(a, b), method="bounded", options={"xatol": 1e-9 * b})
        if r.fun < best:
            best, best_w = float(r.fun), float(r.x)
    if loop.nstates == 0 or np.linalg.cond(loop.A) < 1e14:  # w = 0 is not on a log grid
        L0 = complex(loop(0.0))
        r0 = 2 * abs(1 + L0) / max(abs(1 - L0), 1e-300)
        if r0 < best:
            best, best_w = r0, 0.0
    return DiskMargin(best, best_w)


def delay_margin(gain_crossings) -> tuple:
    """(smallest pure delay in s that takes a gain crossing to -1, its frequency): lag (mod 360 deg) / w."""
    best, at = math.inf, math.nan
    for c in gain_crossings:
        if not (c.w > 0 and math.isfinite(c.w)):
            continue
        lag = (math.degrees(np.angle(c.L)) + 180.0) % 360.0
        tau = math.radians(lag) / c.w
        if tau < best:
            best, at = tau, c.w
    return best, at


# ----------------------------------------------------------------------------- exact margins


@dataclass(frozen=True)
class ExactMargin:
    """One edge of a stability interval in a loop gain.

    Attributes
    ----------
    value : float
        The edge: a gain change in dB (positive: a rise, negative: a
        reduction) or a phase rotation in deg; inf / -inf when no edge was found
        up to the search limit.
    root : complex or None
        The closed-loop root that reaches the imaginary axis there (rad/s).
    root_index : int or None
        Its index in ``eigvals(loop.closed_loop_A(c))`` at the edge.
    c : complex or None
        The loop gain at the edge (just past it: the closed loop is unstable there).
    """

    value: float
    root: complex | None = None
    root_index: int | None = None
    c: complex | None = None

    @property
    def found(self) -> bool:
        return self.root is not None


@dataclass(frozen=True)
class ExactMargins:
    """Exact margins of a loop that is stable at c = 1: gain rise, gain reduction and phase rotation."""

    gain_up: ExactMargin
    gain_down: ExactMargin
    phase: ExactMargin

    @property
    def gain_margin_db(self) -> float:
        """The smaller of the rise and the reduction, dB (positive)."""
        return min(abs(self.gain_up.value), abs(self.gain_down.value))

    @property
    def phase_margin_deg(self) -> float:
        return abs(self.phase.value)


def _abscissa(loop: BrokenLoop, cs) -> np.ndarray:
    return np.max(np.linalg.eigvals(loop.closed_loop_A_many(cs)).real, axis=1)


def _edge(loop: BrokenLoop, c_of, ts, tol: float) -> tuple:
    """The first t in ts (t increasing away from the nominal c_of(0)) where the closed loop is unstable, refined.

    Between stable grid points, a local maximum of the spectral abscissa is
    searched for a narrow window of instability (a lightly damped root that
    touches the axis and returns between two samples).
    """
    # the grid in chunks, up to the first unstable sample (the samples beyond it are never looked at)
    parts, first = [], None
    for k in range(0, len(ts), 48):
        parts.append(_abscissa(loop, c_of(ts[k : k + 48])))
        bad = np.nonzero(parts[-1] >= 0)[0]
        if bad.size:
            first = k + int(bad[0])
            break
    ab = np.concatenate(parts)
    stop = first if first is not None else len(ts)
    # near misses: local maxima of the abscissa between stable samples, searched for a hidden instability
    for i in range(1, stop - 1):
        if ab[i] >= ab[i - 1] and ab[i] >= ab[i + 1]:
            f = lambda t: -float(_abscissa(loop, c_of(np.array([t])))[0])  # noqa: E731
            a, b = sorted((ts[i - 1], ts[i + 1]))
            r = minimize_scalar(f, bounds=(a, b), method="bounded", options={"xatol": 1e-6 * max(abs(b - a), 1e-12)})
            if -r.fun >= 0:
                # bisect from the stable sample below to this unstable point
                first = None
                lo, hi = ts[i - 1], float(r.x)
                break
    else:
        lo = hi = None
    if first is None and hi is None:
        return None
    if hi is None:
        lo, hi = ts[first - 1], ts[first]
    for _ in range(60):
        if abs(hi - lo) <= tol * max(abs(hi), 1e-12):
            break
        mid = 0.5 * (lo + hi)
        if _abscissa(loop, c_of(np.array([mid])))[0] >= 0:
            hi = mid
        else:
            lo = mid
    return lo, hi


def exact_margins(
    loop: BrokenLoop,
    *,
    max_gain_db: float = 40.0,
    gain_step_db: float = 0.2,
    phase_step_deg: float = 0.5,
    tol: float = 1e-7,
) -> ExactMargins:
    """Exact margins of a loop that is stable at c = 1, from the closed-loop eigenvalues.

    The loop gain ``c`` multiplies L: ``c = 10^(g/20)`` for g in (0,
    max_gain_db] (a rise) and [-max_gain_db, 0) (a reduction), ``c =
    exp(-j phi)`` for phi in (0, 180] deg (a phase lag; a lead gives the
    complex-conjugate matrix, so the same answer). On each path the spectral
    abscissa of ``A - c B (1 + c D)^-1 C`` is computed on a grid (stacked
    eigenvalues), the first unstable point is bisected to a relative ``tol``,
    and every local maximum of the abscissa between stable samples is searched
    for a narrow window of instability.

    Parameters
    ----------
    loop : BrokenLoop
    max_gain_db : float
        How far the gain is searched each way; no edge up to there gives +-inf.
    gain_step_db, phase_step_deg : float
        The grid before refinement.
    tol : float
        Relative tolerance of the bisection on the gain in dB or the phase in deg.

    Returns
    -------
    ExactMargins
        Each edge with the root that crosses the imaginary axis (just past the
        edge, the closed-loop root of largest real part).

    Raises
    ------
    InputError
        If the loop is not stable at c = 1 (the margins of an unstable loop are not defined).
    """
    if np.max(_abscissa(loop, np.array([1.0]))) >= 0:
        raise InputError("exact margins need a loop that is stable at its nominal gain; this closed loop is unstable")
    n_g = int(math.ceil(max_gain_db / gain_step_db)) + 1
    n_p = int(math.ceil(180.0 / phase_step_deg)) + 1

    def edge(c_of, ts):
        e = _edge(loop, c_of, ts, tol)
        if e is None:
            return ExactMargin(math.copysign(math.inf, ts[-1]))
        lo, hi = e
        c = complex(c_of(np.array([hi]))[0])
        lam = np.linalg.eigvals(loop.closed_loop_A(c))
        # the root that crosses: the largest real part; of a conjugate pair (a real loop gain) the one with
        # Im >= 0, so that which of the two LAPACK lists first (it moves with the BLAS kernel) does not matter
        top = lam.real.max()
        near = np.flatnonzero(lam.real >= top - 1e-12 * max(1.0, float(np.abs(lam).max())))
        k = int(near[np.argmax(lam[near].imag)])
        return ExactMargin(float(0.5 * (lo + hi)), complex(lam[k]), k, c)

    gains = lambda g: 10.0 ** (np.asarray(g) / 20.0)  # noqa: E731
    up = edge(gains, np.linspace(0.0, max_gain_db, n_g))
    down = edge(gains, np.linspace(0.0, -max_gain_db, n_g))
    ph = edge(lambda p: np.exp(-1j * np.radians(p)), np.linspace(0.0, 180.0, n_p))
    return ExactMargins(up, down, ph)
