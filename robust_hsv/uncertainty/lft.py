"""Uncertain systems as an upper LFT with a real diagonal Delta.

::

                 +-----------------------------+
                 |  Delta = diag(delta_i I_ri)  |   |delta_i| <= 1, real
                 +-----------------------------+
                    ^ z                   | w
                    |                     v
                 +-----------------------------+
        u  ----->|                             |-----> y
                 |              M              |
                 +-----------------------------+

    [xdot]   [A0   Bw   Bu ] [x]
    [ z  ] = [Cz   Dzw  Dzu] [w]        w = Delta z
    [ y  ]   [Cy   Dyw  Dyu] [u]

    F_u(M, Delta) = M_yu + M_yw Delta (I - M_zw Delta)^-1 M_zu

M is a ``control.StateSpace`` whose inputs are the w channels followed by the
plant's inputs and whose outputs are the z channels followed by the plant's
outputs (RobustAndOptimalControl.jl's ``UncertainSS`` and MATLAB's ``lft``
use the same upper convention). Built from an affine model, each direction
``M_i = [[A_i, B_i], [C_i, D_i]]`` is factored by a rank-revealing SVD,
``M_i = L_i R_i`` with r_i = rank(M_i) columns, so Delta repeats delta_i
exactly r_i times (the minimal repetition) and Dzw = 0.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import control as ct
import numpy as np

from robust_hsv.uncertainty.params import check_k, check_delta, check_unique, sample_deltas
from robust_hsv.uncertainty._systems import Signals

__all__ = ["UncertainLFT", "lft"]


@dataclass(frozen=True)
class UncertainLFT:
    """An upper LFT ``F_u(M, Delta)``.

    Attributes
    ----------
    M : control.StateSpace
        Inputs ``w_<param>[k]`` then the plant inputs; outputs ``z_<param>[k]``
        then the plant outputs.
    params : tuple of RealParam
    reps : tuple of int
        r_i, how often delta_i repeats in Delta.
    signals : Signals
        The plant's states, inputs and outputs (what F_u(M, Delta) has).
    """

    M: ct.StateSpace
    params: tuple
    reps: tuple
    signals: Signals

    def __post_init__(self):
        check_unique(self.params)

    @property
    def nw(self) -> int:
        return int(sum(self.reps))

    @property
    def delta_nominal(self) -> np.ndarray:
        return np.array([p.delta_nominal for p in self.params])

    def Delta(self, delta, *, extrapolate=False) -> np.ndarray:
        """The matrix diag(delta_i I_ri)."""
        d = check_delta(delta, self.params, extrapolate=extrapolate)
        return np.diag(np.repeat(d, self.reps))

    def blocks(self) -> list:
        """(start, stop) slices of the w/z channels of each parameter."""
        edges = np.concatenate([[0], np.cumsum(self.reps)]).astype(int)
        return [slice(a, b) for a, b in zip(edges[:-1], edges[1:])]

    def at(self, delta, *, extrapolate=False) -> ct.StateSpace:
        """Close the LFT at ``delta``: the plant model ``F_u(M, Delta)``."""
        Dl = self.Delta(delta, extrapolate=extrapolate)
        nw = self.nw
        A, B, C, D = self.M.A, self.M.B, self.M.C, self.M.D
        Bw, Bu = B[:, :nw], B[:, nw:]
        Cz, Cy = C[:nw], C[nw:]
        Dzw, Dzu, Dyw, Dyu = D[:nw, :nw], D[:nw, nw:], D[nw:, :nw], D[nw:, nw:]
        E = np.linalg.solve(np.eye(nw) - Dl @ Dzw, Dl) if nw else np.zeros((0, 0))
        A_ = A + Bw @ E @ Cz
        B_ = Bu + Bw @ E @ Dzu
        C_ = Cy + Dyw @ E @ Cz
        D_ = Dyu + Dyw @ E @ Dzu
        s = self.signals
        return ct.ss(A_, B_, C_, D_, states=list(s.states), inputs=list(s.inputs), outputs=list(s.outputs))

    def nominal(self) -> ct.StateSpace:
        return self.at(self.delta_nominal)

    def sample(self, n: int, rng=None):
        """``n`` closed models at uniform deltas; returns (deltas, models), reproducible from the seed."""
        deltas = sample_deltas(n, len(self.params), rng)
        return deltas, [self.at(d) for d in deltas]

    def scaled(self, k: float) -> UncertainLFT:
        """Every range k times as wide: the w columns of M times k (Delta -> k Delta)."""
        k = check_k(k)
        nw = self.nw
        B, D = self.M.B.copy(), self.M.D.copy()
        B[:, :nw] *= k
        D[:, :nw] *= k
        M = ct.ss(
            self.M.A,
            B,
            self.M.C,
            D,
            states=list(self.M.state_labels),
            inputs=list(self.M.input_labels),
            outputs=list(self.M.output_labels),
        )
        return replace(self, M=M, params=tuple(p.scaled(k) for p in self.params))

    def scale_states(self, scaling) -> UncertainLFT:
        """The same LFT in scaled states (x = diag(d) x_s)."""
        M = scaling.system(self.M)
        return replace(self, M=M)


def _factor(Mi: np.ndarray, rtol: float):
    """Rank-revealing factorization Mi = L R (SVD, singular values split evenly)."""
    U, s, Vt = np.linalg.svd(Mi, full_matrices=False)
    if s.size == 0 or s[0] == 0:
        return np.zeros((Mi.shape[0], 0)), np.zeros((0, Mi.shape[1]))
    r = int(np.sum(s > rtol * s[0]))
    root = np.sqrt(s[:r])
    return U[:, :r] * root, root[:, None] * Vt[:r]


def lft(model, *, rtol: float = 1e-12) -> UncertainLFT:
    """Build the upper LFT of an affine model (see the module docstring for the convention).

    Parameters
    ----------
    model : AffineModel
    rtol : float
        Singular values below ``rtol`` times the largest count as zero when
        taking the rank of each direction.

    Returns
    -------
    UncertainLFT
        Closing it at any delta reproduces ``model.at(delta)`` to rounding.
    """
    if not all(hasattr(model, a) for a in ("M0", "Mi", "params", "signals")):  # an AffineModel (no import: no cycle)
        raise TypeError(f"lft() takes an AffineModel, got {type(model).__name__}")
    sig = model.signals
    n, nu = sig.nx, sig.nu
    Ls, Rs, reps = [], [], []
    for Mi in model.Mi:
        L, R = _factor(Mi, rtol)
        Ls.append(L)
        Rs.append(R)
        reps.append(L.shape[1])
    L = np.hstack(Ls) if Ls else np.zeros((n + sig.ny, 0))
    R = np.vstack(Rs) if Rs else np.zeros((0, n + nu))
    nw = L.shape[1]
    A0, B0 = model.M0[:n, :n], model.M0[:n, n:]
    C0, D0 = model.M0[n:, :n], model.M0[n:, n:]
    Bw, Dyw = L[:n], L[n:]
    Cz, Dzu = R[:, :n], R[:, n:]
    A = A0
    B = np.hstack([Bw, B0])
    C = np.vstack([Cz, C0])
    D = np.block([[np.zeros((nw, nw)), Dzu], [Dyw, D0]])
    wn, zn = [], []
    for p, r in zip(model.params, reps):
        wn += [f"w_{p.name}[{k}]" for k in range(r)]
        zn += [f"z_{p.name}[{k}]" for k in range(r)]
    M = ct.ss(A, B, C, D, states=list(sig.states), inputs=wn + list(sig.inputs), outputs=zn + list(sig.outputs))
    return UncertainLFT(M, tuple(model.params), tuple(reps), sig)
