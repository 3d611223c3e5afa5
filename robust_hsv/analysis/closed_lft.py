"""The closed loop seen by Delta: an uncertain plant (an UncertainLFT) closed with a controller, as arrays.

``A(delta) = A + Bw Delta (I - Dzw Delta)^-1 Cz`` evaluated on stacks of deltas (no python-control object per
sample): what the destabilizing search, the mu bound and the Monte Carlo sweeps all start from.
"""

from __future__ import annotations

from dataclasses import dataclass

import control as ct
import numpy as np

from robust_hsv.analysis.interconnection import lower_lft
from robust_hsv.analysis.loops import measurement_matrices

__all__ = ["ClosedLFT", "lft_closed_loop"]


@dataclass(frozen=True)
class ClosedLFT:
    """The closed loop seen by Delta: states x (plant, controller), w -> z; A(delta) = A + Bw Delta (I - Dzw Delta)^-1 Cz."""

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
        I = np.eye(self.Dzw.shape[0])[None]
        L = self.Bw[None] @ np.linalg.inv(I - D @ self.Dzw[None])              # (N, n, nw)
        R = np.linalg.solve(I - self.Dzw[None] @ D, np.broadcast_to(self.Cz, (len(D),) + self.Cz.shape))
        A = self.A[None] + L @ D @ self.Cz[None]
        lam, V = np.linalg.eig(A)
        per_channel = (np.linalg.inv(V) @ L) * np.swapaxes(R @ V, -1, -2)      # (N, n, nw): w_j^H L_c * R_c v_j
        owner = np.repeat(np.arange(len(self.reps)), self.reps)
        grad = np.zeros(per_channel.shape[:2] + (len(self.reps),), dtype=complex)
        np.add.at(grad, (slice(None), slice(None), owner), per_channel)
        return lam, grad

    def abscissa(self, deltas: np.ndarray) -> np.ndarray:
        return np.max(np.linalg.eigvals(self.A_at(deltas)).real, axis=1)

    def N_at(self, w: float) -> np.ndarray:
        n = self.A.shape[0]
        return self.Cz @ np.linalg.solve(1j * w * np.eye(n) - self.A, self.Bw) + self.Dzw


def lft_closed_loop(unc, K: ct.StateSpace) -> ClosedLFT:
    """Close an :class:`~robust_hsv.uncertainty.UncertainLFT` with a controller (u = K y)."""
    M = unc.M
    nw = unc.nw
    sig = unc.signals
    plant_like = ct.ss(M.A, M.B[:, nw:], M.C[nw:], M.D[nw:, nw:], states=list(sig.states), inputs=list(sig.inputs),
                       outputs=list(sig.outputs))
    Cm, Dmu = measurement_matrices(plant_like, list(K.input_labels))
    # rows of the measured signals in the w columns (an output that depends on an uncertain parameter)
    Dmw = np.zeros((len(K.input_labels), nw))
    for i, name in enumerate(K.input_labels):
        if name in plant_like.output_index:
            Dmw[i] = M.D[nw + plant_like.output_index[name], :nw]
    Acl, Bcl, Ccl, Dcl = lower_lft(M.A, M.B[:, :nw], M.B[:, nw:], M.C[:nw], Cm, M.D[:nw, :nw], M.D[:nw, nw:], Dmw,
                                   Dmu, K.A, K.B, K.C, K.D)
    return ClosedLFT(Acl, Bcl, Ccl, Dcl, tuple(unc.reps))
