"""The D-G bound of one matrix solved to a stated gap: semidefinite programs, with a dual proof of convergence.

:func:`~robust_hsv.analysis.mu_bound.dg_bound` minimizes the Fan-Tits-Doyle certificate by quasi-Newton steps and
stops on an iteration budget: what it returns is a proven bound on mu, but not the best the scalings give
(1-5 % above it near the structural loops' peaks, and moving with the BLAS kernel's rounding). Here the same
problem is solved as what it is, a generalized eigenvalue problem in (D, G):

    minimize beta^2  s.t.  Y^H D Y + j (G Y - Y^H G) <= beta^2 D,   D > 0 and G in Delta's commutant,

on Y = the Osborne balancing of Z (a diagonal similarity: the same mu, the same bound), with G bounded
relative to D on each real block, -gamma D <= G <= gamma D (|Ghat| <= gamma, gamma = ``ghat_bound`` ||Y||_2):
where a channel is invisible to mu the unbounded problem has no optimum, its G grows without end (to 1e11
measured) and its certificates are then decided by rounding. Each step is one semidefinite program at a fixed t
(Clarabel):

    minimize nu  s.t.  Y^H D Y + j (G Y - Y^H G) - t D <= nu N,   D >= 0,  tr D = 1,  |G| <= gamma D,

with t the best certified beta^2 so far and N the last D (normalized): the Dinkelbach-type method of
Crouzeix, Ferland and Schaible for generalized fractional programs, which converges superlinearly where the
plain normalization N = I creeps (measured on tuned_robust's Mach 10 peak: 7 programs against 17 to 1e-8).
Every (D, G) it returns is turned into the scaled certificate of :func:`~robust_hsv.analysis.mu.
certificate_bound` and its beta recomputed from it (with that function's rounding allowance): the upper end
is a proven bound on mu whatever the solver's accuracy.

The lower end is the dual's, from the program at t_lo = (upper (1 - rtol / 2))^2: for any W >= 0, every
certificate has beta^2 >= the smallest ratio of (Y W Y^H - gamma |R|)_b to W_b over Delta's blocks, with
R = j (Y W - W Y^H) (take the trace of the certificate's inequality against W; the gamma |R| term bounds the
G terms on the real blocks where G sits at its bound; on the others R is asked to vanish, to
:data:`DUAL_RESIDUAL`: see :func:`_dual_bound`). It is computed from W, never taken from the solver's status.
``converged`` says (upper - lower) / upper <= rtol: the bound is the optimum of the bounded problem within
rtol. That optimum is above the unbounded infimum by about 1 / gamma where G reaches its bound (measured on
rank-one matrices, where the unbounded infimum is mu: 9e-5, 1e-5 and 2e-6 above it at gamma = 1e3, 1e4 and
1e5 ||Y||).

Why Clarabel: the programs are small (2m x 2m real LMIs, m = 15-16 channels here) but badly scaled where the
structural loops' channels are rank-deficient (each mode's stiffness and damping channels enter through one
input direction: Z has rank 8 of 16); with its equilibration on, Clarabel stops at the first iteration with a
numerical error on them, with it off it solves them (measured; the option is set here).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import clarabel
import numpy as np
import scipy.sparse as sp

from robust_hsv.analysis.mu_bound import _Blocks, certificate_bound, dg_bound, scaled_norm_bound
from robust_hsv.errors import InputError

__all__ = ["DUAL_RESIDUAL", "GHAT_BOUND", "DGSolution", "dg_converged"]

#: The default bound on G relative to D: -gamma D <= G <= gamma D on each real block, gamma = GHAT_BOUND ||Y||_2
#: (|Ghat| <= gamma in the scaled form). Where a channel is invisible to mu the unbounded problem has no
#: optimum: G grows without end (|Ghat| = 1e11 measured at tuned_robust_scheduled's Mach 10 peak, where that
#: certificate's rounding is as large as beta), and no dual can prove a gap. Bounded, the problem has an
#: optimum and every W >= 0 proves a lower end of it (:func:`_dual_bound`). Measured at the reference designs'
#: peaks: the optimum moves by 1e-3 to 1e-4 between gamma = 1e2 and 1e4 ||Y|| where G reaches the bound, and
#: not at all where it does not.
GHAT_BOUND = 1e3

#: The largest residual of the dual's equality, on the real blocks whose G is inside its bound (relative to W's
#: largest entry), that a lower end is taken from (see :func:`_dual_bound`).
DUAL_RESIDUAL = 1e-6


@dataclass(frozen=True)
class DGSolution:
    """The D-G bound of one matrix with its proof of convergence.

    Attributes
    ----------
    upper : float
        mu(Z) <= upper: the bound the scalings ``(d, ghat)`` certify (recomputed from them).
    lower : float
        No D-G scaling with |Ghat| <= gamma proves less than ``lower`` (the dual's bound, computed from W; 0
        where none was found); mu itself may be below it.
    d, ghat : arrays
        The certificate in the scaled form of :func:`~robust_hsv.analysis.mu_bound.certificate_bound` (vectors where
        every block is a scalar, else block-diagonal matrices, as :func:`~robust_hsv.analysis.mu_bound.dg_bound`
        returns them).
    programs : int
        Semidefinite programs solved.
    dual_residual : float
        The largest entry of the dual's equality (the blocks of j (Y W - W Y^H) whose G is inside its bound)
        relative to W's largest entry: the accuracy of ``lower``'s proof (at most :data:`DUAL_RESIDUAL`).
    rtol : float
        The gap asked for.
    gamma : float
        The bound on G used: -gamma D <= G <= gamma D on each real block (a congruence-invariant form: the same
        on Z's scalings as on its balancing's).
    """

    upper: float
    lower: float
    d: np.ndarray = field(repr=False)
    ghat: np.ndarray = field(repr=False)
    programs: int = 0
    dual_residual: float = float("nan")
    rtol: float = 1e-5
    gamma: float = float("inf")

    @property
    def gap(self) -> float:
        """(upper - lower) / upper."""
        return (self.upper - self.lower) / self.upper if self.upper > 0 else 0.0

    @property
    def converged(self) -> bool:
        """The gap is within ``rtol``."""
        return self.gap <= self.rtol


@dataclass(frozen=True)
class _Program:
    """The fixed-t program's data on Y, t-independent parts precomputed: variables (D's basis, G's basis, nu)."""

    m: int
    E: np.ndarray  # (nD, m, m) Hermitian basis of D's (and, on the real blocks, G's) structure
    g_of: np.ndarray  # indices into E of G's basis
    full: tuple  # (start, size) of the blocks of size > 1
    scalar_d: np.ndarray  # indices into E of D's scalar-block entries
    P: np.ndarray  # svec(re(Y^H E_k Y)) columns, (L, nD)
    Q: np.ndarray  # svec(re(E_k)) columns, (L, nD)
    Gc: np.ndarray  # svec(re(j (E_k Y - Y^H E_k))) columns, (L, nG)
    sv: tuple  # the svec index (rows, cols, weights) of the 2m x 2m LMI
    real_blocks: tuple  # (start, size) of the real blocks

    @classmethod
    def of(cls, Y, blocks: _Blocks, reps) -> _Program:
        m = Y.shape[0]
        E, real_of, full = [], [], []
        start = 0
        for r in reps:
            if r > 1:
                full.append((start, r))
            for i in range(start, start + r):
                X = np.zeros((m, m), complex)
                X[i, i] = 1.0
                E.append(X)
                real_of.append(bool(blocks.real[i]))
                for j in range(i + 1, start + r):
                    for v in (1.0, 1j):
                        X = np.zeros((m, m), complex)
                        X[i, j], X[j, i] = v, np.conj(v)
                        E.append(X)
                        real_of.append(bool(blocks.real[i] and blocks.real[j]))
            start += r
        E = np.array(E)
        sizes = np.repeat(np.asarray(reps), np.asarray(reps))
        scalar_d = np.array([k for k, X in enumerate(E) if sizes[np.flatnonzero(np.abs(X).sum(0))[0]] == 1], int)
        g_of = np.flatnonzero(real_of)
        Yh = Y.conj().T
        sv = _svec_index(2 * m)
        P = _svec(_realify(Yh[None] @ E @ Y[None]), sv).T
        Q = _svec(_realify(E), sv).T
        Gc = _svec(_realify(1j * (E[g_of] @ Y[None] - Yh[None] @ E[g_of])), sv).T
        starts = np.concatenate([[0], np.cumsum(reps)[:-1]]).astype(int)
        real_blocks = tuple((int(a), int(r)) for a, r in zip(starts, reps) if blocks.real[a])
        return cls(m, E, g_of, tuple(full), scalar_d, P, Q, Gc, sv, real_blocks)

    def solve(self, t: float, N: np.ndarray, dead=(), gamma: float | None = None):
        """(status, D, G, nu, W) of the program at t with normalization N (Clarabel); tr D = 1 over the channels
        not in ``dead``; -gamma D <= G <= gamma D on each real block where ``gamma`` is given."""
        m, nD, nG = self.m, len(self.E), len(self.g_of)
        n = nD + nG + 1
        rows, rhs, cones = [], [], []
        a = np.zeros((1, n))
        live = np.ones(m)
        live[list(dead)] = 0.0
        a[0, :nD] = np.real(np.einsum("kii,i->k", self.E, live))
        rows.append(a)
        rhs.append(np.ones(1))
        cones.append(clarabel.ZeroConeT(1))
        if self.scalar_d.size:
            a = np.zeros((self.scalar_d.size, n))
            a[np.arange(self.scalar_d.size), self.scalar_d] = -1.0
            rows.append(a)
            rhs.append(np.zeros(self.scalar_d.size))
            cones.append(clarabel.NonnegativeConeT(self.scalar_d.size))
        for s, r in self.full:
            ii = np.arange(s, s + r)
            sub = self.E[:, ii[:, None], ii[None, :]]
            a = np.zeros((r * (2 * r + 1), n))
            a[:, :nD] = -_svec(_realify(sub), _svec_index(2 * r)).T
            rows.append(a)
            rhs.append(np.zeros(a.shape[0]))
            cones.append(clarabel.PSDTriangleConeT(2 * r))
        if gamma is not None and np.isfinite(gamma) and nG:
            # -gamma D <= G <= gamma D on each real block (|Ghat| <= gamma in the scaled form)
            for sign in (1.0, -1.0):
                for s0, r in self.real_blocks:
                    ii = np.arange(s0, s0 + r)
                    sub = self.E[:, ii[:, None], ii[None, :]]
                    cols = _svec(_realify(sub), _svec_index(2 * r)).T if r > 1 else np.real(sub[:, 0, 0])[None]
                    a = np.zeros((cols.shape[0], n))
                    a[:, :nD] = -gamma * cols
                    a[:, nD : nD + nG] = sign * cols[:, self.g_of]
                    rows.append(a)
                    rhs.append(np.zeros(a.shape[0]))
                    cones.append(clarabel.PSDTriangleConeT(2 * r) if r > 1 else clarabel.NonnegativeConeT(1))
        big = np.hstack([self.P - t * self.Q, self.Gc, -_svec(_realify(N[None]), self.sv).T])
        rows.append(big)
        rhs.append(np.zeros(big.shape[0]))
        cones.append(clarabel.PSDTriangleConeT(2 * m))
        q = np.zeros(n)
        q[-1] = 1.0
        settings = clarabel.DefaultSettings()
        settings.verbose = False
        settings.equilibrate_enable = False  # see the module's docstring
        settings.max_threads = 1
        settings.tol_gap_abs = settings.tol_gap_rel = settings.tol_feas = 1e-11
        solver = clarabel.DefaultSolver(
            sp.csc_matrix((n, n)), q, sp.csc_matrix(np.vstack(rows)), np.concatenate(rhs), cones, settings
        )
        sol = solver.solve()
        x, z = np.asarray(sol.x), np.asarray(sol.z)
        D = np.tensordot(x[:nD], self.E, axes=(0, 0))
        G = np.tensordot(x[nD : nD + nG], self.E[self.g_of], axes=(0, 0))
        Wr = _unsvec(z[-big.shape[0] :], 2 * m, self.sv)
        W = 0.5 * (Wr[:m, :m] + Wr[m:, m:]) + 0.5j * (Wr[m:, :m] - Wr[:m, m:])
        return str(sol.status), D, G, float(x[-1]), W


def _realify(H):
    """[[Re H, -Im H], [Im H, Re H]] of a stack of Hermitian matrices (positive semidefinite iff H is)."""
    return np.concatenate(
        [np.concatenate([H.real, -H.imag], axis=-1), np.concatenate([H.imag, H.real], axis=-1)], axis=-2
    )


def _svec_index(n: int):
    """Clarabel's packing of a symmetric n x n matrix: the upper triangle by columns, off-diagonals x sqrt(2)."""
    c, r = np.tril_indices(n)  # (c, r) with c >= r, in row order = the upper triangle (r, c) by columns
    return r, c, np.where(r == c, 1.0, np.sqrt(2.0))


def _svec(X, index):
    r, c, w = index
    return X[..., r, c] * w


def _unsvec(v, n: int, index):
    r, c, w = index
    X = np.zeros((n, n))
    X[r, c] = v / w
    X[c, r] = v / w
    return X


def _scaled_certificate(D, G, s, blocks: _Blocks):
    """(d, ghat) of :func:`certificate_bound` on Z from (D, G) on Y = S Z S^-1: T = T_Y S with D = T_Y^H T_Y,
    T_Y lower triangular in each block (as :class:`~robust_hsv.analysis.mu_bound._Blocks` packs it)."""
    m = D.shape[0]
    D = 0.5 * (D + D.conj().T)
    lam = np.linalg.eigvalsh(D)
    # the program allows D >= 0; a certificate needs D > 0 (the solver also returns -1e-11 where 0 is meant)
    D = D + (max(0.0, -lam[0]) + 1e-12 * max(lam[-1], 1e-300)) * np.eye(m)
    J = np.eye(m)[::-1]
    L = np.linalg.cholesky(J @ D @ J)  # J D J = L L^H, so D = (J L J)(J L^H J) = T^H T with T = J L^H J
    T = J @ L.conj().T @ J
    Ti = np.linalg.inv(T)
    Gh = Ti.conj().T @ (0.5 * (G + G.conj().T)) @ Ti
    Tz = T * s[None, :]
    if blocks.scalar:
        return np.real(np.diag(Tz)).copy(), np.real(np.diag(Gh)).copy()
    return Tz, 0.5 * (Gh + Gh.conj().T)


def _dual_bound(Y, W, reps, real, gamma: float, at_bound):
    """(bound, residual): every certificate with -gamma D <= G <= gamma D has beta >= bound, shown by this W.

    Take the trace of the certificate's inequality Y^H D Y + j (G Y - Y^H G) <= beta^2 D against a W >= 0:
    sum_b tr(D_b (Y W Y^H)_b) + sum_b tr(G_b R_b) <= beta^2 sum_b tr(D_b W_b), with R = j (Y W - W Y^H) and
    G zero on the complex blocks. So beta^2 >= min over the blocks of the largest tau with A_b - tau W_b >= 0,
    where A_b = (Y W Y^H)_b, less gamma |R_b| (the matrix absolute value) on the real blocks ``at_bound``
    (there |tr(G_b R_b)| <= gamma tr(D_b |R_b|): the dual's multipliers of the G bound). On the other real
    blocks the dual asks R_b = 0 and the G term is dropped: the bound is then as accurate as R_b is small, and
    only a W whose residual there (the largest entry of those R_b over W's largest) is within
    :data:`DUAL_RESIDUAL` counts. (Bounding those G terms by gamma |R_b| too would make the proof exact, but at
    a W from the solver, gamma = 1e3 ||Y|| times R_b's rounding is larger than the margin the dual has near the
    optimum, measured on one-parameter problems: it proves nothing there.) Nothing is taken from the solver's
    status: the ratios are computed. Of the W derived from the solver's, the best is returned:

    - W's negative eigenvalues (the solver's rounding) dropped, and W truncated to its dominant eigenvectors
      (levels 0 and 1e-9 to 1e-3 of its largest eigenvalue): an interior-point solver returns the analytic
      centre of the optimal face, whose components at its tolerance would otherwise decide the ratios;
    - each block's eigen-directions with W_b below a level (1e-12 to 1e-4 of W's largest) projected out of W,
      rows and columns (W -> Pi W Pi^H, a congruence: W stays >= 0). Where W_b is then singular,
      A_b - tau W_b >= 0 asks A_b >= 0 on W_b's null space and tau below the ratio of A_b's Schur complement
      there (eigenvalues of A_b's part on the null space within 1e-12 of |A_b| taken as zero: A_b's rounding).
    """
    lam, V = np.linalg.eigh(0.5 * (W + W.conj().T))
    top = max(float(lam[-1]), 1e-300)
    best = (0.0, float("nan"))
    for level in (0.0, 1e-9, 1e-7, 1e-5, 1e-3):
        Wk = (V * np.where(lam > level * top, lam, 0.0)) @ V.conj().T
        for prune in (1e-12, 1e-10, 1e-8, 1e-6, 1e-4):
            cand = _dual_bound_of(Y, Wk, reps, real, gamma, at_bound, top, prune)
            if cand[1] <= DUAL_RESIDUAL and cand[0] > best[0]:
                best = cand
    return best


def _dual_bound_of(Y, W, reps, real, gamma: float, at_bound, top: float, prune: float):
    """(bound, residual) of one W >= 0 with its parts below ``prune`` x ``top`` removed (see :func:`_dual_bound`)."""
    m = W.shape[0]
    Pi = np.zeros((m, m), complex)  # W -> Pi W Pi^H: a congruence, W stays >= 0
    s = 0
    for r in reps:
        w, U = np.linalg.eigh(0.5 * (W[s : s + r, s : s + r] + W[s : s + r, s : s + r].conj().T))
        on = w > prune * top
        Pi[s : s + r, s : s + r] = U[:, on] @ U[:, on].conj().T
        s += r
    W = Pi @ W @ Pi.conj().T
    P = Y @ W @ Y.conj().T
    R = 1j * (Y @ W - W @ Y.conj().T)
    tau, res, s = np.inf, 0.0, 0
    for k, r in enumerate(reps):
        ii = slice(s, s + r)
        s += r
        A = 0.5 * (P[ii, ii] + P[ii, ii].conj().T)
        if real[ii.start]:
            Rb = 0.5 * (R[ii, ii] + R[ii, ii].conj().T)
            if at_bound[k]:
                ev, U = np.linalg.eigh(Rb)
                A = A - gamma * (U * np.abs(ev)) @ U.conj().T
            else:
                res = max(res, float(np.max(np.abs(Rb))) / top)
        w, U = np.linalg.eigh(0.5 * (W[ii, ii] + W[ii, ii].conj().T))
        on = w > 0.5 * prune * top
        if not on.any():
            # W_b = 0: the block asks tr(D_b A_b) >= 0; A_b = (Y W Y^H)_b - gamma |R_b| with R_b = 0 here
            if np.linalg.eigvalsh(A)[0] < 0:
                return 0.0, res
            continue
        At = U.conj().T @ A @ U
        a11, a10, a00 = At[np.ix_(on, on)], At[np.ix_(on, ~on)], At[np.ix_(~on, ~on)]
        if (~on).any():
            # A_b - tau W_b >= 0 with W_b zero on U0: A_00 >= 0 and tau below the Schur complement's ratio
            # (to A_b's rounding: eigenvalues of A_00 within 1e-12 of |A_b| count as zero)
            e0, V0 = np.linalg.eigh(a00)
            tol = 1e-12 * max(float(np.max(np.abs(A))), 1e-300)
            if e0[0] < -tol:
                return 0.0, res
            inv = (V0[:, e0 > tol] / e0[e0 > tol]) @ V0[:, e0 > tol].conj().T
            a11 = a11 - a10 @ inv @ a10.conj().T
        C = a11 / np.sqrt(w[on])[:, None] / np.sqrt(w[on])[None, :]
        tau = min(tau, float(np.linalg.eigvalsh(0.5 * (C + C.conj().T))[0]))
    return (float(np.sqrt(max(tau, 0.0))) if np.isfinite(tau) else 0.0), res


def _at_bound(ghat, reps, real, gamma: float) -> np.ndarray:
    """Which real blocks' Ghat reaches half the bound gamma (the rest are inside it), per block."""
    if not np.isfinite(gamma):
        return np.zeros(len(reps), bool)
    G = np.diag(ghat) if np.ndim(ghat) == 1 else np.asarray(ghat)
    out, s = [], 0
    for r in reps:
        b = G[s : s + r, s : s + r]
        out.append(bool(real[s]) and float(np.max(np.abs(np.linalg.eigvalsh(0.5 * (b + b.conj().T))))) >= 0.5 * gamma)
        s += r
    return np.array(out)


def _dead_channels(W, reps, rel: float = 1e-6) -> np.ndarray:
    """The channels of the blocks where W is negligible (largest eigenvalue below ``rel`` of W's)."""
    top = max(float(np.linalg.eigvalsh(0.5 * (W + W.conj().T))[-1]), 1e-300)
    out, s = [], 0
    for r in reps:
        if np.linalg.eigvalsh(0.5 * (W[s : s + r, s : s + r] + W[s : s + r, s : s + r].conj().T))[-1] <= rel * top:
            out.extend(range(s, s + r))
        s += r
    return np.array(out, dtype=int)


def dg_converged(
    Z,
    real,
    reps=None,
    *,
    rtol: float = 1e-5,
    start=None,
    max_programs: int = 25,
    ghat_bound: float = GHAT_BOUND,
    target: float | None = None,
) -> DGSolution:
    """The D-G bound of one matrix, minimized until a dual certificate proves it within ``rtol``.

    Parameters
    ----------
    Z : (m, m) complex array
    real : (m,) bool array
        Which channels are real.
    reps : sequence of int, optional
        Delta's block sizes (a real block of size r is one real scalar repeated r times, with full r x r D and G
        blocks), as :func:`~robust_hsv.analysis.mu_bound.dg_bound` takes them. Default: every channel a scalar.
    rtol : float
        The relative gap (upper - lower) / upper to reach.
    start : (beta, d, ghat), optional
        A certificate to start from (default: :func:`~robust_hsv.analysis.mu_bound.dg_bound`'s from the Osborne
        balancing).
    max_programs : int
        The budget of semidefinite programs; where it runs out, ``converged`` is False and the gap says how far
        the bound is from proven convergence.
    ghat_bound : float
        gamma / ||Y||_2 (see the module's docstring); ``np.inf`` leaves G unbounded (the problem
        :func:`~robust_hsv.analysis.mu_bound.dg_bound` minimizes, which has no optimum where a channel is invisible
        to mu).
    target : float, optional
        Stop as soon as the bound is at or below it (all that is asked is a proof that the bound is not above
        ``target``); ``converged`` then says how far the solve got.

    Returns
    -------
    DGSolution
    """
    Z = np.asarray(Z, dtype=complex)
    if Z.ndim != 2 or Z.shape[0] != Z.shape[1] or not np.all(np.isfinite(Z)):
        raise InputError(f"Z must be a finite square matrix, got shape {Z.shape}")
    if not (0 < rtol < 1):
        raise InputError(f"rtol={rtol!r}: expected a relative gap in (0, 1)")
    if not ghat_bound > 0:
        raise InputError(f"ghat_bound={ghat_bound!r}: expected a positive bound on |Ghat| / ||Y|| (or np.inf)")
    m = Z.shape[0]
    blocks = _Blocks.of(real, reps)
    reps = (1,) * m if reps is None else tuple(int(r) for r in reps)
    s = scaled_norm_bound(Z[None])[1][0]
    Y = s[:, None] * Z / s[None, :]
    if start is None:
        start = dg_bound(Z, blocks.real, s, reps=reps)
    best, d, gh = start
    prog = _Program.of(Y, blocks, reps)
    gamma = ghat_bound * float(np.linalg.norm(Y, 2))
    N, lower, res, programs = np.eye(m), 0.0, float("nan"), 0

    def primal(t):
        """The program at t: the bound its (D, G) certify (inf where LAPACK cannot form it), that certificate,
        and the normalization for the next program (the last D, scaled to trace m and made PSD)."""
        _, D, G, _, _ = prog.solve(t, N, gamma=gamma)
        try:
            d1, g1 = _scaled_certificate(D, G, s, blocks)
            b1 = float(certificate_bound(Z[None], d1, g1)[0])
        except np.linalg.LinAlgError:
            return float("inf"), None, None, None
        if not np.isfinite(b1):
            return float("inf"), None, None, None
        N1 = 0.5 * (D + D.conj().T) * (m / max(np.real(np.trace(D)), 1e-300))
        return b1, d1, g1, N1 + max(0.0, -np.linalg.eigvalsh(N1)[0]) * np.eye(m)

    if target is not None and best > target and max_programs > 0:
        # the program at the target itself: where the bound is below it, one program proves it
        programs += 1
        b1, d1, g1, N1 = primal(float(target) ** 2)
        if b1 < best:
            best, d, gh, N = b1, d1, g1, N1
    while programs < max_programs and not (target is not None and best <= target):
        programs += 1
        b1, d1, g1, N1 = primal(best**2)
        improved = b1 < best
        if improved:
            step = (best - b1) / best
            best, d, gh, N = b1, d1, g1, N1
        if target is not None and best <= target:
            break
        if improved and step > rtol / 4:
            continue
        # the primal has settled (or stopped improving): try to prove it, from below
        if programs >= max_programs:
            break
        programs += 1
        t_lo = (best * (1.0 - rtol / 2.0)) ** 2
        _, _, _, _, W = prog.solve(t_lo, N, gamma=gamma)
        b_w, res = _dual_bound(Y, W, reps, blocks.real, gamma, _at_bound(gh, reps, blocks.real, gamma))
        dead = _dead_channels(W, reps)
        if best - b_w > rtol * best and dead.size and programs < max_programs:
            # the channels this W leaves at zero force the program's optimum to 0 (their blocks of
            # Y W Y^H - t W vanish): normalized over the others only, it has room to prove t_lo
            programs += 1
            W2 = prog.solve(t_lo, N, dead, gamma=gamma)[4]
            b2, res2 = _dual_bound(Y, W2, reps, blocks.real, gamma, _at_bound(gh, reps, blocks.real, gamma))
            if b2 > b_w:
                b_w, res = b2, res2
        lower = max(lower, min(b_w, best))
        if best - lower <= rtol * best:
            break
        # the primal has settled (its last step was under rtol / 4, or none) and the dual cannot prove it: more
        # programs creep by rounding (measured: 1e-10 a program over 15 programs at a peak of
        # tuned_robust_scheduled, whose dual stays at 0.42 of the bound); ``converged`` says so
        break
    return DGSolution(float(best), lower, d, gh, programs, res, rtol, gamma)
