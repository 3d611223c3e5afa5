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

    def A_at(self, deltas: np.ndarray) -> np.ndarray:
        """Closed-loop A at each row of ``deltas`` (N, p): shape (N, n, n)."""
        deltas = np.atleast_2d(deltas)
        nw = self.Dzw.shape[0]
        D = np.zeros((deltas.shape[0], nw, nw))
        idx = np.arange(nw)
        D[:, idx, idx] = np.repeat(deltas, self.reps, axis=1)   # diag(delta_i repeated reps_i times), (N, nw, nw)
        E = np.linalg.solve(np.eye(nw)[None] - D @ self.Dzw[None], D)  # (N, nw, nw)
        return self.A[None] + self.Bw[None] @ E @ self.Cz[None]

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
