"""The closed loop seen by Delta: an uncertain plant (an UncertainLFT) closed with a controller, as arrays.

``A(delta) = A + Bw Delta (I - Dzw Delta)^-1 Cz`` evaluated on stacks of deltas (no python-control object per
sample): what the destabilizing search, the mu bound and the Monte Carlo sweeps all start from.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import control as ct
import numpy as np
import scipy.linalg

from robust_hsv.analysis.interconnection import lower_lft
from robust_hsv.analysis.loops import measurement_matrices

__all__ = ["ClosedLFT", "lft_closed_loop"]


@dataclass(frozen=True)
class ClosedLFT:
    """The closed loop seen by Delta: states x (plant, controller), w -> z.

    A(delta) = A + Bw Delta (I - Dzw Delta)^-1 Cz.
    """

    A: np.ndarray
    Bw: np.ndarray
    Cz: np.ndarray
    Dzw: np.ndarray
    reps: tuple

    def _Delta(self, deltas: np.ndarray) -> np.ndarray:
        """diag(delta_i repeated reps_i times) for each row of ``deltas`` (N, p): shape (N, nw, nw)."""
        deltas = np.atleast_2d(deltas)
        nw = self.Dzw.shape[0]
        D = np.zeros((deltas.shape[0], nw, nw))
        idx = np.arange(nw)
        D[:, idx, idx] = np.repeat(deltas, self.reps, axis=1)
        return D

    def A_at(self, deltas: np.ndarray) -> np.ndarray:
        """Closed-loop A at each row of ``deltas`` (N, p): shape (N, n, n)."""
        D = self._Delta(deltas)
        nw = self.Dzw.shape[0]
        E = np.linalg.solve(np.eye(nw)[None] - D @ self.Dzw[None], D)  # (N, nw, nw)
        return self.A[None] + self.Bw[None] @ E @ self.Cz[None]

    def eig_gradients(self, deltas: np.ndarray):
        """Eigenvalues of A(delta) at each row of ``deltas`` (N, p), and their derivatives in every delta_i.

        With X = (I - Delta Dzw)^-1, dA = Bw X dDelta (I - Dzw Delta)^-1 Cz; an eigenvalue's derivative is
        w^H dA v / w^H v with v, w^H its right and left eigenvectors (rows of V^-1, so w^H v = 1). Returns
        ``lam`` (N, n) and ``grad`` (N, n, p), complex. Valid where the eigenvalues are simple.
        """
        D = self._Delta(deltas)
        L, R = self._loop_factors(D)  # (N, n, nw), (N, nw, n)
        A = self.A[None] + L @ D @ self.Cz[None]
        lam, V = np.linalg.eig(A)
        per_channel = (np.linalg.inv(V) @ L) * np.swapaxes(R @ V, -1, -2)  # (N, n, nw): w_j^H L_c * R_c v_j
        owner = np.repeat(np.arange(len(self.reps)), self.reps)
        grad = np.zeros(per_channel.shape[:2] + (len(self.reps),), dtype=complex)
        np.add.at(grad, (slice(None), slice(None), owner), per_channel)
        return lam, grad

    def _loop_factors(self, D):
        """(L, R) with A(delta) = A + L Delta Cz and dA = L dDelta R: L = Bw (I - Delta Dzw)^-1 and
        R = (I - Dzw Delta)^-1 Cz, stacked over ``D`` (N, nw, nw); Bw and Cz themselves where Dzw = 0."""
        if not np.any(self.Dzw):
            return self.Bw[None], self.Cz[None]
        I = np.eye(self.Dzw.shape[0])[None]
        L = self.Bw[None] @ np.linalg.inv(I - D @ self.Dzw[None])
        R = np.linalg.solve(I - self.Dzw[None] @ D, np.broadcast_to(self.Cz, (len(D),) + self.Cz.shape))
        return L, R

    @cached_property
    def _balance(self) -> np.ndarray:
        """The diagonal similarity that balances the centre's A (scipy's matrix_balance, no permutation)."""
        _, (s, _) = scipy.linalg.matrix_balance(self.A, permute=False, separate=True)
        return s

    def followed_gradients(self, deltas: np.ndarray, near: np.ndarray):
        """Per row of ``deltas`` (N, p): the eigenvalues of A(delta), which one is followed (the one nearest
        ``near``, one value per row), and that eigenvalue's derivatives in every delta_i.

        What :meth:`eig_gradients` gives for one eigenvalue per row, at the price of the eigenvalues alone:
        the followed eigenvalue's right and left eigenvectors come from two steps of inverse iteration on
        A(delta) - lambda I (in the coordinates that balance the centre's A), not from a full
        eigendecomposition and the inverse of its eigenvector matrix. A row falls back to
        :meth:`eig_gradients` where inverse iteration cannot be trusted: the followed eigenvalue within
        1e-6 (relative to the matrix's largest entry) of another one, whose eigenvector a mix of the two would
        pass any residual test; an eigenvector residual above 1e-12 of that scale (measured at most 2e-14 on
        the structural loops); or a pivot exactly zero. Returns ``lam`` (N, n), ``j`` (N,) and ``grad``
        (N, p), complex; valid where the followed eigenvalue is simple.
        """
        D = self._Delta(deltas)
        N = len(D)
        s = self._balance
        L, R = self._loop_factors(D)
        Lb, Rb = L / s[:, None], R * s[None, :]
        Ab = (self.A / s[:, None]) * s[None, :]
        A = Ab[None] + Lb @ D @ (self.Cz * s[None, :])[None]
        lam = np.linalg.eigvals(A).astype(complex)
        rows = np.arange(N)
        j = nearest(lam, np.asarray(near))
        mu = lam[rows, j]
        n = A.shape[-1]
        scale = np.max(np.abs(A), axis=(1, 2))
        gap = np.abs(lam - mu[:, None])
        gap[rows, j] = np.inf
        ok = np.min(gap, axis=1, initial=np.inf) > 1e-6 * scale
        I = np.eye(n)
        # the shift a hair off the eigenvalue: A - mu I is singular to rounding, and a pivot exactly zero
        # would stop the solve; the other eigenvectors' share shrinks by (that hair / their distance) a step
        M = A - (mu * (1.0 + 1e-11) + 1e-13)[:, None, None] * I[None]
        Mh = np.conj(np.swapaxes(M, -1, -2))
        v = np.ones((N, n), dtype=complex)
        w = v.copy()
        for _ in range(2):
            v, okv = _solve_rows(M, v)
            w, okw = _solve_rows(Mh, w)
            ok &= okv & okw
            v = v / np.linalg.norm(v, axis=1, keepdims=True)
            w = w / np.linalg.norm(w, axis=1, keepdims=True)
        with np.errstate(invalid="ignore", over="ignore"):
            res_r = np.linalg.norm(np.einsum("nij,nj->ni", A, v) - mu[:, None] * v, axis=1)
            res_l = np.linalg.norm(np.einsum("nji,nj->ni", A.conj(), w) - mu.conj()[:, None] * w, axis=1)
            ok &= (res_r <= 1e-12 * scale) & (res_l <= 1e-12 * scale)
            wl = np.einsum("ni,nic->nc", w.conj(), np.broadcast_to(Lb, (N,) + Lb.shape[1:]))
            rv = np.einsum("nci,ni->nc", np.broadcast_to(Rb, (N,) + Rb.shape[1:]), v)
            per_channel = wl * rv / np.sum(w.conj() * v, axis=1)[:, None]
        owner = np.repeat(np.arange(len(self.reps)), self.reps)
        grad = np.zeros((N, len(self.reps)), dtype=complex)
        np.add.at(grad, (slice(None), owner), per_channel)
        bad = np.flatnonzero(~ok)
        if bad.size:
            lam_b, g_b = self.eig_gradients(np.atleast_2d(deltas)[bad])
            jb = nearest(lam_b, np.asarray(near)[bad])
            lam[bad], j[bad], grad[bad] = lam_b, jb, g_b[np.arange(bad.size), jb]
        return lam, j, grad

    def abscissa(self, deltas: np.ndarray) -> np.ndarray:
        return np.max(np.linalg.eigvals(self.A_at(deltas)).real, axis=1)

    def N_at(self, w: float) -> np.ndarray:
        n = self.A.shape[0]
        return self.Cz @ np.linalg.solve(1j * w * np.eye(n) - self.A, self.Bw) + self.Dzw


def nearest(lam: np.ndarray, near: np.ndarray) -> np.ndarray:
    """Per row of ``lam`` (N, n), the index of the eigenvalue nearest ``near`` (N,): the mode followed."""
    return np.argmin(np.abs(lam - near[:, None]), axis=1)


def _solve_rows(M: np.ndarray, b: np.ndarray):
    """x with M[i] x[i] = b[i] for every row, and which rows were solved: one stacked solve, or row by row where
    a pivot exactly zero stops it (those rows are left as they were and marked)."""
    try:
        return np.linalg.solve(M, b[..., None])[..., 0], np.ones(len(M), dtype=bool)
    except np.linalg.LinAlgError:
        x, ok = b.copy(), np.ones(len(M), dtype=bool)
        for i in range(len(M)):
            try:
                x[i] = np.linalg.solve(M[i], b[i])
            except np.linalg.LinAlgError:
                ok[i] = False
        return x, ok


def lft_closed_loop(unc, K: ct.StateSpace) -> ClosedLFT:
    """Close an :class:`~robust_hsv.uncertainty.UncertainLFT` with a controller (u = K y)."""
    M = unc.M
    nw = unc.nw
    sig = unc.signals
    plant_like = ct.ss(
        M.A,
        M.B[:, nw:],
        M.C[nw:],
        M.D[nw:, nw:],
        states=list(sig.states),
        inputs=list(sig.inputs),
        outputs=list(sig.outputs),
    )
    Cm, Dmu = measurement_matrices(plant_like, list(K.input_labels))
    # rows of the measured signals in the w columns (an output that depends on an uncertain parameter)
    Dmw = np.zeros((len(K.input_labels), nw))
    for i, name in enumerate(K.input_labels):
        if name in plant_like.output_index:
            Dmw[i] = M.D[nw + plant_like.output_index[name], :nw]
    Acl, Bcl, Ccl, Dcl = lower_lft(
        M.A, M.B[:, :nw], M.B[:, nw:], M.C[:nw], Cm, M.D[:nw, :nw], M.D[:nw, nw:], Dmw, Dmu, K.A, K.B, K.C, K.D
    )
    return ClosedLFT(Acl, Bcl, Ccl, Dcl, tuple(unc.reps))
