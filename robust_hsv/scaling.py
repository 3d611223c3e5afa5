"""State scaling shared by the uncertainty layer and synthesis: x_phys = diag(d) x_scaled.

Ill-conditioning is real in this model (entries from 1e-10 to 2e7): every
Riccati and LMI solve works in scaled coordinates, and every uncertainty
object scales the same way (``obj.scale_states(S)``), so scaling once before
synthesis and undoing it on the controller commutes with the LFT, the affine
model and the polytope.
"""

from __future__ import annotations

from dataclasses import dataclass

import control as ct
import numpy as np
import scipy.linalg

from robust_hsv.errors import InputError

__all__ = ["StateScaling", "balancing_scaling", "identity_scaling"]


@dataclass(frozen=True)
class StateScaling:
    """A diagonal state scaling ``x = diag(d) x_s``, d > 0.

    Scaled matrices: ``A_s = D^-1 A D``, ``B_s = D^-1 B``, ``C_s = C D``,
    ``D_s = D``; a state-feedback gain designed in scaled coordinates maps
    back as ``K = K_s D^-1``.
    """

    d: np.ndarray

    def __post_init__(self):
        d = np.asarray(self.d, dtype=float)
        if d.ndim != 1 or not np.all(np.isfinite(d)) or np.any(d <= 0):
            raise InputError(f"a state scaling needs a 1-D array of positive finite numbers, got {self.d!r}")
        object.__setattr__(self, "d", d)

    @property
    def n(self) -> int:
        return len(self.d)

    def _check(self, nx: int):
        if nx != self.n:
            raise InputError(f"scaling has {self.n} states, the model {nx}")

    def matrices(self, A, B, C, D):
        """Scaled (A, B, C, D)."""
        As, Bs = self.state_matrices(A, B)
        return As, Bs, C * self.d[None, :], D

    def packed(self, M: np.ndarray, nx: int) -> np.ndarray:
        """Scale a packed ``[[A, B], [C, D]]`` matrix whose first ``nx`` rows/columns are states."""
        self._check(nx)
        out = np.array(M, dtype=float, copy=True)
        out[:nx, :] /= self.d[:, None]
        out[:, :nx] *= self.d[None, :]
        return out

    def system(self, sys: ct.StateSpace) -> ct.StateSpace:
        """A scaled copy of a StateSpace, signal names kept."""
        A, B, C, D = self.matrices(sys.A, sys.B, sys.C, sys.D)
        return ct.ss(
            A, B, C, D, states=list(sys.state_labels), inputs=list(sys.input_labels), outputs=list(sys.output_labels)
        )

    def gain_to_physical(self, K_scaled: np.ndarray) -> np.ndarray:
        """State-feedback gain in physical states from one designed on scaled states."""
        return np.asarray(K_scaled) / self.d[None, :]

    def state_matrices(self, A, B):
        """Scaled (A, B): ``D^-1 A D``, ``D^-1 B``."""
        self._check(np.shape(A)[0])
        d = self.d
        return np.asarray(A) * (d[None, :] / d[:, None]), np.asarray(B) / d[:, None]


def identity_scaling(n: int) -> StateScaling:
    return StateScaling(np.ones(n))


def balancing_scaling(As) -> StateScaling:
    """One diagonal scaling that balances a whole set of A matrices.

    ``scipy.linalg.matrix_balance`` (no permutation) applied to the sum of
    |A_i|, with the scale factors rounded to powers of 2 by LAPACK, so the
    scaling itself adds no rounding error.
    """
    As = [np.asarray(A, dtype=float) for A in (As if isinstance(As, (list, tuple)) else [As])]
    S = sum(np.abs(A) for A in As)
    _, (d, _) = scipy.linalg.matrix_balance(S, permute=False, separate=True)
    return StateScaling(d)
