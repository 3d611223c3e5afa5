"""Classify the poles of a model: pitch, plunge, elastic modes 1..7, actuator, controller.

Open loop, the 21 eigenvalues of the plant are labelled from their
eigenvectors:

- ``actuator``: the three whose eigenvectors live in a1..a3 (A is block upper
  triangular, A31 = A32 = 0, so these are exactly eig(A33));
- ``elastic`` 1..7: the complex pairs, each matched to a mode number by the
  eta_j displacement components of its eigenvector (a one-to-one assignment,
  so two close modes cannot take the same number);
- ``pitch``: the two remaining rigid roots of largest magnitude (the
  statically unstable pitch root, near +1.65 rad/s at Mach 6, and its stable
  partner);
- ``plunge``: the slow roots near the origin that come from h.

Closed loop (a system whose first 21 states are the plant's, followed by any
controller states), each pole is written in the open-loop modal coordinates
of its reference plant, ``c = V_ol^-1 v[:21]``; its share in each open-loop
group decides its label. The seven elastic modes are assigned one to one by
largest share (matching by eigenvector, not by frequency), the rest take
their largest group. This is what lets validation compare each closed-loop
elastic mode with its own open-loop mode even when the loop moves it.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import Enum

import numpy as np
from scipy.optimize import linear_sum_assignment

from .data import N_MODES

__all__ = ["PoleKind", "Pole", "ModeTable", "ModalBasis", "modal_basis", "classify_poles"]

N_PLANT = 21
_ETA = slice(2, 2 + N_MODES)
_ACT = slice(18, 21)
_IMAG_TOL = 1e-9


class PoleKind(str, Enum):
    """The closed set of pole labels."""

    PITCH = "pitch"
    PLUNGE = "plunge"
    ELASTIC = "elastic"
    ACTUATOR = "actuator"
    CONTROLLER = "controller"


@dataclass(frozen=True)
class Pole:
    """One pole with its label.

    Attributes
    ----------
    s : complex
        The eigenvalue, rad/s.
    kind : PoleKind
    mode : int or None
        Elastic mode number 1..7 (None for other kinds).
    share : float
        Fraction (0..1) of the eigenvector in the group that gave the label.
    """

    s: complex
    kind: PoleKind
    mode: int | None
    share: float

    @property
    def freq_rad_s(self) -> float:
        """Natural frequency |s|, rad/s."""
        return float(abs(self.s))

    @property
    def freq_hz(self) -> float:
        """Natural frequency |s| / 2 pi, Hz."""
        return float(abs(self.s) / (2 * np.pi))

    @property
    def damping(self) -> float:
        """Damping ratio -Re(s)/|s| (negative when unstable; nan at s = 0)."""
        w = abs(self.s)
        return float(-self.s.real / w) if w > 0 else float("nan")

    @property
    def label(self) -> str:
        return f"elastic {self.mode}" if self.kind is PoleKind.ELASTIC else self.kind.value


@dataclass(frozen=True)
class ModeTable:
    """The labelled poles of one model; conjugate pairs appear once (Im >= 0)."""

    poles: tuple

    def of_kind(self, kind) -> tuple:
        kind = PoleKind(kind)
        return tuple(p for p in self.poles if p.kind is kind)

    @property
    def elastic(self) -> tuple:
        """The elastic poles ordered by mode number (one per mode)."""
        return tuple(sorted(self.of_kind(PoleKind.ELASTIC), key=lambda p: p.mode))

    def elastic_mode(self, j: int) -> Pole:
        for p in self.elastic:
            if p.mode == j:
                return p
        raise KeyError(f"no elastic mode {j} in this table")

    @property
    def pitch(self) -> Pole:
        """The pitch pole of largest real part (the unstable root open loop)."""
        return max(self.of_kind(PoleKind.PITCH), key=lambda p: p.s.real)

    @property
    def spectral_abscissa(self) -> float:
        return max(p.s.real for p in self.poles)

    @property
    def min_elastic_damping(self) -> float:
        return min(p.damping for p in self.elastic)

    def rows(self) -> list:
        """Plain rows for tables: dicts with label, re, im, rad_s, hz, damping."""
        order = {k: i for i, k in enumerate(PoleKind)}
        ps = sorted(self.poles, key=lambda p: (order[p.kind], p.mode or 0, abs(p.s)))
        return [dict(label=p.label, re=p.s.real, im=p.s.imag, rad_s=p.freq_rad_s, hz=p.freq_hz,
                     damping=p.damping) for p in ps]

    def format(self, title: str = "") -> str:
        """A readable fixed-width table of the poles."""
        lines = [title] if title else []
        lines.append(f"  {'pole':<11}{'real':>10}{'imag':>10}{'rad/s':>9}{'Hz':>8}{'damping':>9}")
        for r in self.rows():
            z = "" if np.isnan(r["damping"]) else f"{100 * r['damping']:8.2f}%"
            lines.append(f"  {r['label']:<11}{r['re']:10.4f}{r['im']:10.4f}{r['rad_s']:9.3f}{r['hz']:8.3f}{z:>9}")
        return "\n".join(lines)


@dataclass(frozen=True)
class ModalBasis:
    """Open-loop eigen-decomposition of a 21-state plant with a label per eigenvalue.

    Attributes
    ----------
    eigenvalues : ndarray, shape (21,)
    vectors : ndarray, shape (21, 21)
        Unit-norm eigenvectors (columns).
    inverse : ndarray
        ``inv(vectors)``: rows give modal coordinates.
    kinds : tuple of PoleKind
    modes : tuple of int or None
    """

    eigenvalues: np.ndarray
    vectors: np.ndarray
    inverse: np.ndarray
    kinds: tuple
    modes: tuple

    def group_masks(self) -> dict:
        """Boolean masks over the 21 eigenvalues, one per (kind, mode) group."""
        kinds = np.array([k.value for k in self.kinds])
        modes = np.array([-1 if m is None else m for m in self.modes])
        g = {("elastic", j): (kinds == "elastic") & (modes == j) for j in range(1, N_MODES + 1)}
        for k in ("pitch", "plunge", "actuator"):
            g[(k, None)] = kinds == k
        return g


def _as_A(sys_or_A) -> np.ndarray:
    A = getattr(sys_or_A, "A", sys_or_A)
    A = np.asarray(A, dtype=float)
    if A.ndim != 2 or A.shape[0] != A.shape[1] or A.shape[0] < N_PLANT:
        from .errors import InputError

        raise InputError(f"expected a square A of at least {N_PLANT} states (the plant's first), got shape {A.shape}")
    return A


def _pair_partner(lam: np.ndarray, k: int, used) -> int | None:
    """Index of the complex conjugate of lam[k] among unused eigenvalues."""
    cand = [i for i in range(len(lam)) if i != k and i not in used]
    if not cand or abs(lam[k].imag) <= _IMAG_TOL * max(1.0, abs(lam[k])):
        return None
    d = [abs(lam[i] - np.conj(lam[k])) for i in cand]
    return cand[int(np.argmin(d))]


def modal_basis(sys_or_A) -> ModalBasis:
    """Eigen-decompose an open-loop 21-state plant and label every eigenvalue."""
    A = _as_A(sys_or_A)[:N_PLANT, :N_PLANT]
    lam, V = np.linalg.eig(A)
    V = V / np.linalg.norm(V, axis=0)
    kinds = [None] * N_PLANT
    modes = [None] * N_PLANT
    act_share = np.linalg.norm(V[_ACT], axis=0)
    for k in np.argsort(-act_share)[:3]:
        kinds[k] = PoleKind.ACTUATOR
    rest = [k for k in range(N_PLANT) if kinds[k] is None]
    upper = [k for k in rest if lam[k].imag > _IMAG_TOL * max(1.0, abs(lam[k]))]
    if upper:
        P = np.abs(V[_ETA][:, upper]).T  # (n_upper, 7)
        P = P / np.maximum(P.sum(axis=1, keepdims=True), 1e-300)
        rows, cols = linear_sum_assignment(-P)
        for r, c in zip(rows, cols):
            k = upper[r]
            kinds[k], modes[k] = PoleKind.ELASTIC, int(c + 1)
            partner = int(np.argmin(np.abs(lam - np.conj(lam[k]))))
            kinds[partner], modes[partner] = PoleKind.ELASTIC, int(c + 1)
    rigid = [k for k in range(N_PLANT) if kinds[k] is None]
    by_size = sorted(rigid, key=lambda k: -abs(lam[k]))
    for i, k in enumerate(by_size):
        kinds[k] = PoleKind.PITCH if i < 2 else PoleKind.PLUNGE
    return ModalBasis(lam, V, np.linalg.inv(V), tuple(kinds), tuple(modes))


def _table(lam, kinds, modes, shares) -> ModeTable:
    poles = []
    for k in range(len(lam)):
        if lam[k].imag < -_IMAG_TOL * max(1.0, abs(lam[k])):
            continue  # the conjugate stands for the pair
        s = complex(lam[k].real, max(lam[k].imag, 0.0) if abs(lam[k].imag) > _IMAG_TOL * max(1.0, abs(lam[k])) else 0.0)
        poles.append(Pole(s, kinds[k], modes[k], float(shares[k])))
    return ModeTable(tuple(poles))


def classify_poles(sys_or_A, reference=None) -> ModeTable:
    """Label every pole of a plant or closed-loop system.

    Parameters
    ----------
    sys_or_A : control.StateSpace or ndarray
        Open-loop plant (21 states) or a closed loop whose first 21 states are
        the plant's in the order of Eq. (3), followed by controller states.
    reference : StateSpace, ndarray or ModalBasis, optional
        The open-loop plant whose modes label the poles. Default: the first
        21 states of ``sys_or_A`` itself (right for an open-loop plant).

    Returns
    -------
    ModeTable
        One :class:`Pole` per eigenvalue with Im >= 0.

    Examples
    --------
    >>> import robust_hsv as rh
    >>> t = rh.classify_poles(rh.plant(6))          # doctest: +SKIP
    >>> round(t.pitch.s.real, 2)                    # doctest: +SKIP
    1.65
    """
    A = _as_A(sys_or_A)
    n = A.shape[0]
    if reference is None and n == N_PLANT:
        basis = modal_basis(A)
        shares = np.ones(N_PLANT)
        return _table(basis.eigenvalues, basis.kinds, basis.modes, shares)
    basis = reference if isinstance(reference, ModalBasis) else modal_basis(A if reference is None else reference)
    lam, V = np.linalg.eig(A)
    coords = basis.inverse @ V[:N_PLANT]  # open-loop modal coordinates of each closed-loop eigenvector
    groups = basis.group_masks()
    names = list(groups)
    S = np.stack([np.sum(np.abs(coords[m]) ** 2, axis=0) for m in groups.values()])  # (n_groups, n)
    if n > N_PLANT:
        AK = A[N_PLANT:, N_PLANT:]
        _, VK = np.linalg.eig(AK)
        VK = VK / np.linalg.norm(VK, axis=0)
        try:
            cK = np.linalg.solve(VK, V[N_PLANT:])
        except np.linalg.LinAlgError:
            cK = V[N_PLANT:]
        S = np.vstack([S, np.sum(np.abs(cK) ** 2, axis=0)])
        names.append(("controller", None))
    S = S / np.maximum(S.sum(axis=0, keepdims=True), 1e-300)
    kinds = [None] * n
    modes = [None] * n
    shares = np.zeros(n)
    upper = [k for k in range(n) if lam[k].imag > _IMAG_TOL * max(1.0, abs(lam[k]))]
    el_rows = [i for i, g in enumerate(names) if g[0] == "elastic"]
    if upper:
        P = S[np.ix_(el_rows, upper)].T  # (n_upper, 7)
        r_idx, c_idx = linear_sum_assignment(-P)
        for r, c in zip(r_idx, c_idx):
            k = upper[r]
            j = names[el_rows[c]][1]
            partner = int(np.argmin(np.abs(lam - np.conj(lam[k])) + (np.arange(n) == k) * 1e300))
            for kk in (k, partner):
                kinds[kk], modes[kk], shares[kk] = PoleKind.ELASTIC, j, S[el_rows[c], k]
    other_rows = [i for i, g in enumerate(names) if g[0] != "elastic"]
    for k in range(n):
        if kinds[k] is not None:
            continue
        i = other_rows[int(np.argmax(S[other_rows, k]))]
        kinds[k], shares[k] = PoleKind(names[i][0]), S[i, k]
    return _table(lam, kinds, modes, shares)
