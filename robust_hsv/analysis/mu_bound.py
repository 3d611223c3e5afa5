"""Upper bounds on the mixed real/complex structured singular value of one matrix, and the certificates behind them.

mu_ub(Z) is the D-G scaled upper bound (Fan, Tits and Doyle): every D > 0 and G in Delta's commutant that make
Z^H D Z + j (G Z - Z^H G) <= beta^2 D prove mu(Z) <= beta (:func:`certificate_bound` computes the beta a
scaling proves, with a rounding allowance). :func:`dg_bound` minimizes it by quasi-Newton steps (the engine's
bound; slycot's ab13md, :func:`ab13md_bound`, is the cross-check), :func:`scaled_norm_bound` is the cheap
Osborne-balanced complex bound that screens frequencies, and :mod:`robust_hsv.analysis.dg_sdp` solves the same
problem to a proven gap. A repeated real scalar delta_i I_r gets full r x r D and G scaling blocks (the
commutant of delta_i I_r), not the diagonal ones of r independent scalars: the bound of r independent scalars
is valid too, but looser, and depends on the basis its r channels are written in.

Why not ab13md by default: on the structural matrices it takes 0.4-1 s a call; :func:`dg_bound` is faster and
as tight within about 1 % (exact on rank-one matrices, where ab13md was seen 0.3 % loose; see
tests/test_robustness.py). The bound over frequency, and the margin it proves: :mod:`robust_hsv.analysis.mu`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import minimize

from robust_hsv.errors import InputError, require_slycot

__all__ = [
    "CERTIFICATE_ROUNDING",
    "ab13md_bound",
    "certificate_bound",
    "complex_companion",
    "dg_bound",
    "mu_structure",
    "scaled_norm_bound",
]


def complex_companion(N: np.ndarray, complex_eps: float) -> np.ndarray:
    """Each real channel with a small complex companion: Z = [[N, N], [eps N, eps N]] (stacked over the first axis)."""
    if complex_eps <= 0:
        return N
    return np.concatenate(
        [np.concatenate([N, N], axis=-1), np.concatenate([complex_eps * N, complex_eps * N], axis=-1)], axis=-2
    )


def mu_structure(nw: int, complex_eps: float):
    if complex_eps > 0:
        return np.ones(2 * nw, dtype=int), np.array([1] * nw + [2] * nw, dtype=int)
    return np.ones(nw, dtype=int), np.ones(nw, dtype=int)


def ab13md_bound(Z, nblock, itype):
    """slycot's ab13md on one matrix: (mu, d, ghat), its certificate in the scaled form of
    :func:`certificate_bound`."""
    slycot = require_slycot("the ab13md cross-check of the mu bound")
    mu, d, g, _ = slycot.ab13md(np.asarray(Z, dtype=complex), nblock, itype)
    d = np.asarray(d, dtype=float)
    g = np.asarray(g, dtype=float)
    return float(mu), d, (g / d**2 if np.all(d > 0) else np.zeros_like(g))


def scaled_norm_bound(Z: np.ndarray, iters: int = 30):
    """A cheap upper bound on mu for a stack of matrices: sigma_max(D Z D^-1), D from Osborne's balancing of |Z|.

    Any positive diagonal D gives a valid upper bound on complex mu, which is
    itself above mixed real/complex mu; Osborne's iteration makes it a good one.
    Returns (bounds, d) with d the balancing per matrix (a start for :func:`dg_bound`).
    """
    A = np.abs(Z)
    n = A.shape[-1]
    A = A * (1.0 - np.eye(n))[None]
    d = np.ones(A.shape[:-1])
    for _ in range(iters):
        S = A * (d[..., :, None] / d[..., None, :])
        r, c = S.sum(-1), S.sum(-2)
        ok = (r > 0) & (c > 0)
        f = np.where(ok, np.sqrt(np.where(ok, c, 1.0) / np.where(ok, r, 1.0)), 1.0)
        d = d * f
        d = d / np.exp(np.mean(np.log(d), axis=-1, keepdims=True))
    Zs = d[..., :, None] * Z / d[..., None, :]
    return np.linalg.norm(Zs, ord=2, axis=(-2, -1)), d


def _scaling_matrices(d, ghat):
    """(T, Ghat) as matrices: a vector d is diag(d) and a vector ghat diag(ghat) (scalar blocks)."""
    d, ghat = np.asarray(d), np.asarray(ghat)
    T = np.diag(d).astype(complex) if d.ndim == 1 else d.astype(complex)
    G = np.diag(ghat).astype(complex) if ghat.ndim == 1 else ghat.astype(complex)
    return T, G


#: The rounding allowance of :func:`certificate_bound`, in units of m eps (|Y|^2 + 2 |Ghat| |Y|): a bound on the
#: error of forming Y^H Y + j (Ghat Y - Y^H Ghat) in floating point and of eigvalsh's largest eigenvalue
#: (backward stable: an error of a small multiple of m eps |M|), with a factor of 8 to spare. On the workbench's
#: certificates it moves beta by about 1e-13 (relative); on a certificate whose Ghat has reached 1e11 it is what
#: keeps beta above mu (measured: without it a rank-one case read 4.285883 where mu is 4.285905).
CERTIFICATE_ROUNDING = 8.0


def certificate_bound(Z: np.ndarray, d: np.ndarray, ghat: np.ndarray) -> np.ndarray:
    """The mu upper bound that one (D, G) scaling certifies for each matrix of a stack (Fan, Tits and Doyle 1991).

    mu(Z) <= beta whenever Z^H D Z + j (G Z - Z^H G) - beta^2 D <= 0 for a
    positive definite D and a Hermitian G that commute with Delta (G zero on
    the complex blocks). In the scaled form Y = T Z T^-1 with D = T^H T and
    Ghat = T^-H G T^-1 this is beta^2 = lambda_max(Y^H Y + j (Ghat Y - Y^H Ghat)),
    which is how it is computed (no D that could span 30 orders of magnitude).

    ``d`` and ``ghat`` are vectors where every block is a scalar (T = diag(d), Ghat = diag(ghat)), or m x m
    matrices, block diagonal over Delta's blocks (a repeated scalar delta_i I_r has a full r x r block of
    each: :func:`dg_bound` with ``reps``).
    """
    Z = np.asarray(Z)
    m = Z.shape[-1]
    if np.ndim(d) == 1 and np.ndim(ghat) == 1:
        Y = d[:, None] * Z / d[None, :]
        Yh = np.conj(np.swapaxes(Y, -1, -2))
        M = Yh @ Y + 1j * (ghat[:, None] * Y - Yh * ghat[None, :])
        y_size = np.linalg.norm(Y, axis=(-2, -1))  # a diagonal similarity is exact to each entry's rounding
        g_size = float(np.max(np.abs(ghat), initial=0.0))
    else:
        T, G = _scaling_matrices(d, ghat)
        Ti = np.linalg.inv(T)
        Y = T @ Z @ Ti
        Yh = np.conj(np.swapaxes(Y, -1, -2))
        M = Yh @ Y + 1j * (G @ Y - Yh @ G)
        # Y's rounding is componentwise |T| |Z| |T^-1| (T is block diagonal: within a block's conditioning of |Y|)
        y_size = np.linalg.norm(np.abs(T) @ np.abs(Z) @ np.abs(Ti), axis=(-2, -1))
        g_size = float(np.linalg.norm(G, 2))
    M = 0.5 * (M + np.conj(np.swapaxes(M, -1, -2)))
    lam = np.linalg.eigvalsh(M)[..., -1]
    # the rounding of forming M and of its eigenvalues, added so that beta stays an upper bound where Ghat is
    # large (G grows without bound on a channel mu does not see: Ghat Y is then a difference of 1e12-size terms)
    slack = CERTIFICATE_ROUNDING * m * np.finfo(float).eps * (y_size**2 + 2.0 * g_size * y_size)
    return np.sqrt(np.maximum(lam + slack, 0.0))


@dataclass(frozen=True)
class _Blocks:
    """Where the free entries of (T, Ghat) sit for Delta's block structure, and the parameter vector's layout.

    p = (log of T's diagonal (m), Re and Im of T's strictly lower entries inside each block, Ghat's diagonal on
    the real channels, Re and Im of Ghat's strictly upper entries inside each real block). T is lower
    triangular inside each block with a positive diagonal (D = T^H T is any positive definite matrix of the
    block's commutant); Ghat is Hermitian. With every block a scalar, p = (log d, ghat on the real channels).
    """

    m: int
    real: np.ndarray
    lo: tuple  # (rows, cols) of T's free strictly lower entries
    up: tuple  # (rows, cols) of Ghat's free strictly upper entries (real blocks)

    @classmethod
    def of(cls, real, reps=None) -> _Blocks:
        real = np.asarray(real, dtype=bool)
        m = real.size
        reps = (1,) * m if reps is None else tuple(int(r) for r in reps)
        if sum(reps) != m:
            raise InputError(f"reps={reps!r}: the block sizes must add up to the {m} channels of Z")
        lo_r, lo_c, up_r, up_c = [], [], [], []
        start = 0
        for r in reps:
            for i in range(start, start + r):
                for j in range(start, i):
                    lo_r.append(i)
                    lo_c.append(j)
                    if real[i] and real[j]:
                        up_r.append(j)
                        up_c.append(i)
            start += r
        return cls(m, real, (np.array(lo_r, int), np.array(lo_c, int)), (np.array(up_r, int), np.array(up_c, int)))

    @property
    def scalar(self) -> bool:
        return self.lo[0].size == 0

    def unpack(self, p):
        m, nl, nr, nu = self.m, self.lo[0].size, int(self.real.sum()), self.up[0].size
        logd = p[:m]
        T = np.diag(np.exp(logd)).astype(complex)
        T[self.lo] = p[m : m + nl] + 1j * p[m + nl : m + 2 * nl]
        G = np.zeros((m, m), dtype=complex)
        o = m + 2 * nl
        G[np.flatnonzero(self.real), np.flatnonzero(self.real)] = p[o : o + nr]
        g = p[o + nr : o + nr + nu] + 1j * p[o + nr + nu : o + nr + 2 * nu]
        G[self.up] = g
        G[self.up[1], self.up[0]] = np.conj(g)
        return T, G

    def pack(self, d, ghat):
        T, G = _scaling_matrices(d, ghat)
        dd = np.real(np.diag(T))
        return np.concatenate(
            [
                np.log(dd),
                T[self.lo].real,
                T[self.lo].imag,
                np.real(np.diag(G))[self.real],
                G[self.up].real,
                G[self.up].imag,
            ]
        )

    def grad(self, T, Y, G, V, w):
        """The gradient in p of sum_i w_i lambda_i (eigenvectors V of M, weights w): see :func:`_dg_value_grad`."""
        a = Y @ V
        q = a - 1j * (G @ V)
        s = Y.conj().T @ q
        W = (a * w) @ q.conj().T - (V * w) @ s.conj().T
        P = np.linalg.solve(T, W)  # d f = 2 Re tr(dT P)
        Hm = (np.conj(V) * w) @ a.T  # Hm_kl = sum_i w_i conj(v_ki) a_li
        gd = 2.0 * np.real(np.diag(T) * np.diag(P))
        pl = P[self.lo[1], self.lo[0]]
        gl_re, gl_im = 2.0 * pl.real, -2.0 * pl.imag
        gg = -2.0 * np.imag(np.diag(Hm))[self.real]
        hu, hl = Hm[self.up], Hm[self.up[1], self.up[0]]
        return np.concatenate([gd, gl_re, gl_im, gg, -2.0 * np.imag(hu + hl), -2.0 * np.real(hu - hl)])


class _Reached(Exception):
    """A point where the certificate is at or below the target: the minimization stops there."""

    def __init__(self, p):
        super().__init__()
        self.p = p


def _dg_value_grad(p: np.ndarray, Z: np.ndarray, blocks: _Blocks, smooth: float = 0.0, stop: float = -np.inf):
    """beta^2 of :func:`certificate_bound` at p (the layout of :class:`_Blocks`), and its gradient.

    With ``smooth`` > 0, the log-sum-exp ``smooth * log sum exp(lambda_i / smooth)`` of all eigenvalues
    instead of the largest (a smooth function above it, within ``smooth * log m``). Raises :class:`_Reached` at
    a point where the largest eigenvalue is at or below ``stop``. The gradient of an
    eigenvalue at its eigenvector v: with Y = T Z T^-1, a = Y v, q = a - j Ghat v, s = Y^H q, a change dT
    moves it by 2 Re tr(dT T^-1 (a q^H - v s^H)), and a change dGhat by -2 Im(v^H dGhat a) (for diagonal T
    = diag(d): d/d(log d_i) = 2 Re(conj(q_i) a_i - conj(s_i) v_i), d/d(ghat_i) = -2 Im(conj(v_i) a_i)).
    """
    T, G = blocks.unpack(p)
    if blocks.scalar:  # diagonal T and Ghat: elementwise
        d, gh = np.real(np.diag(T)), np.real(np.diag(G))
        Y = d[:, None] * Z / d[None, :]
        Yh = Y.conj().T
        M = Yh @ Y + 1j * (gh[:, None] * Y - Yh * gh[None, :])
    else:
        Y = T @ Z @ np.linalg.inv(T)
        Yh = Y.conj().T
        M = Yh @ Y + 1j * (G @ Y - Yh @ G)
    lam, V = np.linalg.eigh(0.5 * (M + M.conj().T))
    if lam[-1] <= stop:  # the largest eigenvalue (below any smoothing of it) has reached the target
        raise _Reached(p.copy())
    if smooth > 0:
        e = np.exp((lam - lam[-1]) / smooth)
        w = e / e.sum()
        f = lam[-1] + smooth * np.log(e.sum())
    else:
        V, w, f = V[:, -1:], np.ones(1), lam[-1]
    return float(f), blocks.grad(T, Y, G, V, w)


def dg_bound(Z: np.ndarray, real, d0=None, ghat0=None, *, maxiter: int = 100, reps=None, target=None):
    """The mixed real/complex mu upper bound of one matrix: (beta, d, ghat).

    Minimizes the Fan-Tits-Doyle certificate (:func:`certificate_bound`) over
    D > 0 and G from (d0, ghat0) (default: no scaling): BFGS with exact
    gradients on a log-sum-exp smoothing of the eigenvalues at three levels
    (1e-2, 1e-3, 1e-4 of the value; the largest eigenvalue is not smooth where
    it is multiple, and BFGS on it alone stalls there), then on the largest
    eigenvalue itself, ``maxiter`` iterations each. Every (d, ghat) is a
    certificate, so beta is a proven bound wherever the minimization stops;
    it is only as tight as the minimization got. Here about 0.2 s a matrix
    against 0.4-1 s for slycot's ab13md on the workbench's 30 x 30 structural
    matrices, and as tight within about 1 % (tighter at some frequencies);
    exact on rank-one matrices (tests/test_robustness.py).

    Parameters
    ----------
    Z : (m, m) complex array
    real : (m,) bool array
        Which channels are real (the others are complex).
    d0, ghat0 : arrays, optional
        A start (a certificate of a nearby frequency, or an Osborne balancing): vectors (diagonal scalings) or
        m x m matrices as :func:`certificate_bound` takes them.
    reps : sequence of int, optional
        Delta's block sizes over the channels: a real block of size r is one real scalar repeated r times
        (delta_i I_r), whose D and G scalings are full r x r blocks -- tighter than bounding it as r
        independent scalars, and independent of the basis the r channels are written in. Default: every
        channel its own scalar.
    target : float, optional
        Stop at the first point where the bound is at or below it: where all that is asked is a proof of
        mu <= target (a frequency that cannot be the peak). The bound returned is still the one the scaling
        certifies.

    Returns
    -------
    beta : float
        The bound the returned scaling certifies.
    d, ghat : arrays
        Vectors where every block is a scalar; else T and Ghat, m x m block diagonal (the scaled form of
        :func:`certificate_bound`).
    """
    Z = np.asarray(Z, dtype=complex)
    blocks = _Blocks.of(real, reps)
    m = Z.shape[0]
    d0 = np.ones(m) if d0 is None else np.asarray(d0)
    ghat0 = np.zeros(m) if ghat0 is None else np.asarray(ghat0)
    opts = {"maxiter": maxiter, "gtol": 1e-10}
    stop = -np.inf if target is None else float(target) ** 2 * (1.0 - 1e-12)  # f is beta^2
    # a start balanced out of range, or a line search's trial step, may overflow (or leave eigh without
    # convergence): such points are not kept
    with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
        p = blocks.pack(d0, ghat0)
        best_f, best_p = _dg_value_grad(p, Z, blocks)[0], p
        for level in (1e-2, 1e-3, 1e-4, 0.0):
            if best_f <= stop:
                break
            try:
                r = minimize(
                    _dg_value_grad,
                    best_p,
                    args=(Z, blocks, level * best_f, stop),
                    jac=True,
                    method="BFGS",
                    options=opts,
                )
                x = r.x
                f = _dg_value_grad(x, Z, blocks)[0] if level else r.fun
            except _Reached as hit:  # at the target: that point is the certificate
                x = hit.p
                f = _dg_value_grad(x, Z, blocks)[0]
            except np.linalg.LinAlgError:  # a trial step so far out that eigh fails: keep the best so far
                continue
            if np.isfinite(f) and f < best_f:
                best_f, best_p = f, x
    T, G = blocks.unpack(best_p)
    T = T / np.exp(np.mean(best_p[:m]))  # a common factor in T changes nothing (nor Ghat)
    if blocks.scalar:
        d, gh = np.real(np.diag(T)), np.real(np.diag(G))
        return float(certificate_bound(Z[None], d, gh)[0]), d, gh
    return float(certificate_bound(Z[None], T, G)[0]), T, G
