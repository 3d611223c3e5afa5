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
controller states), each pole is labelled by the root-locus branch it ends:
the loop gain is raised from 0 (plant and controller apart, labels known) to
1 and the eigenvalues are followed step by step. A first try that wrote each
closed-loop eigenvector in open-loop modal coordinates failed here: feedback
puts actuator motion into every rigid-body eigenvector, and the oblique modal
basis turns that into a dominant "actuator" share. Continuation has no such
bias and tells each closed-loop elastic mode which open-loop mode it is.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import Enum

import numpy as np
import scipy.linalg
from scipy.optimize import linear_sum_assignment

from robust_hsv.model.layout import ACTUATOR, ETA, N_STATES
from robust_hsv.errors import InputError

__all__ = ["BranchMeeting", "RootLabel", "PoleKind", "Pole", "ModeTable", "ModalBasis", "modal_basis", "classify_poles"]

N_PLANT = N_STATES
_ETA, _ACT = ETA, ACTUATOR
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
    origin : complex
        The open-loop pole (plant or controller) this pole's root-locus
        branch starts from; equal to ``s`` open loop.
    """

    s: complex
    kind: PoleKind
    mode: int | None
    origin: complex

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
class RootLabel:
    """What a root is, as data: ``label`` (a pole label such as 'elastic 2', or a description such as 'a
    rigid-body root') and the details a report prints after it in parentheses.

    ``str()`` is ``label (detail) (detail) ...``; code that needs the mode reads ``label``, not the text.
    """

    label: str
    details: tuple = ()

    def __str__(self) -> str:
        return self.label + "".join(f" ({d})" for d in self.details)


@dataclass(frozen=True)
class BranchMeeting:
    """Where root-locus branches of different labels met and nothing told them apart.

    ``groups``: the labels of the branches that met ('pitch', 'plunge',
    'actuator', 'controller' or 'elastic <j>'), sorted; ``s``: where
    (rad/s); ``fraction``: the loop-gain fraction tau of the continuation.
    ``str()`` is the sentence the reports print.
    """

    groups: tuple
    s: complex
    fraction: float

    @property
    def elastic(self) -> bool:
        """An elastic label is among the branches that met."""
        return any(g.startswith("elastic ") for g in self.groups)

    def __str__(self) -> str:
        return (
            f"{' / '.join(self.groups)} branches meet near {self.s.real:.4g}{self.s.imag:+.4g}j "
            f"(loop gain fraction {self.fraction:.3g})"
        )


@dataclass(frozen=True)
class ModeTable:
    """The labelled poles of one model; conjugate pairs appear once (Im >= 0).

    ``ambiguous`` lists, for a closed loop labelled by continuation, every
    place where branches of different labels met and neither distance nor
    eigenvector continuity told them apart (:class:`BranchMeeting`): the
    labels of those branches are a convention there, not a fact (empty when
    every label is decided).
    """

    poles: tuple
    ambiguous: tuple = ()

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
        return [
            dict(label=p.label, re=p.s.real, im=p.s.imag, rad_s=p.freq_rad_s, hz=p.freq_hz, damping=p.damping)
            for p in ps
        ]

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
        Rows give modal coordinates of a plant-state vector ``x``:
        ``inverse @ (x / scale)``. The decomposition is done in balanced
        coordinates (``scipy.linalg.matrix_balance``): in raw units h (in)
        dominates the rigid eigenvectors and the pitch and plunge vectors are
        nearly parallel (eigenvector condition number about 4e5, 18 balanced).
    scale : ndarray, shape (21,)
        The balancing: ``A_balanced = diag(1/scale) A diag(scale)``.
    kinds : tuple of PoleKind
    modes : tuple of int or None
    A : ndarray, shape (21, 21)
        The open-loop plant matrix (where closed-loop branches start).
    """

    eigenvalues: np.ndarray
    vectors: np.ndarray
    inverse: np.ndarray
    scale: np.ndarray
    kinds: tuple
    modes: tuple
    A: np.ndarray = None

    def table(self) -> ModeTable:
        """The open-loop poles of this plant, labelled."""
        return _table(self.eigenvalues, self.kinds, self.modes, self.eigenvalues)

    def coordinates(self, x: np.ndarray) -> np.ndarray:
        """Open-loop modal coordinates of plant-state vectors (columns of ``x``, 21 rows)."""
        return self.inverse @ (x / self.scale[:, None] if x.ndim == 2 else x / self.scale)


def _as_A(sys_or_A) -> np.ndarray:
    A = getattr(sys_or_A, "A", sys_or_A)
    try:
        A = np.asarray(A, dtype=float)
    except (TypeError, ValueError):
        raise InputError(
            f"expected a StateSpace or a square matrix of numbers, got {type(sys_or_A).__name__}"
        ) from None
    if A.ndim != 2 or A.shape[0] != A.shape[1] or A.shape[0] < N_PLANT:
        raise InputError(f"expected a square A of at least {N_PLANT} states (the plant's first), got shape {A.shape}")
    if not np.all(np.isfinite(A)):
        bad = np.argwhere(~np.isfinite(A))[0]
        raise InputError(
            f"A holds a non-finite entry ({A[tuple(bad)]} at row {bad[0]}, column {bad[1]}); poles need a finite matrix"
        )
    return A


def modal_basis(sys_or_A) -> ModalBasis:
    """Eigen-decompose an open-loop 21-state plant and label every eigenvalue."""
    A = _as_A(sys_or_A)[:N_PLANT, :N_PLANT]
    Ab, scale = _balance(A)
    lam, Vb = np.linalg.eig(Ab)
    Vb = Vb / np.linalg.norm(Vb, axis=0)
    V = Vb * scale[:, None]  # raw-unit eigenvectors: eta_j components are comparable across modes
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
    return ModalBasis(lam, Vb, np.linalg.inv(Vb), scale, tuple(kinds), tuple(modes), A)


def _balance(A: np.ndarray):
    """Diagonal similarity balancing (no permutation): returns (D^-1 A D, diag of D)."""
    Ab, (scale, _) = scipy.linalg.matrix_balance(A, permute=False, separate=True)
    return Ab, scale


def _table(lam, kinds, modes, origin, ambiguous=()) -> ModeTable:
    poles = []
    for k in range(len(lam)):
        if lam[k].imag < -_IMAG_TOL * max(1.0, abs(lam[k])):
            continue  # the conjugate stands for the pair
        s = complex(lam[k].real, lam[k].imag if abs(lam[k].imag) > _IMAG_TOL * max(1.0, abs(lam[k])) else 0.0)
        o = complex(origin[k])
        poles.append(Pole(s, kinds[k], modes[k], complex(o.real, abs(o.imag))))
    return ModeTable(tuple(poles), tuple(ambiguous))


def _eig_matched(M: np.ndarray, ref: np.ndarray):
    """Eigenvalues and unit right eigenvectors of M, ordered to match the eigenvalues ``ref`` (nearest, one-to-one)."""
    lam, V = np.linalg.eig(M)
    _, c = linear_sum_assignment(np.abs(ref[:, None] - lam[None, :]))
    V = V[:, c]
    return lam[c], V / np.linalg.norm(V, axis=0)


def track_branches(A0: np.ndarray, A1: np.ndarray, lam0: np.ndarray, max_depth: int = 12, groups=None):
    """Follow the eigenvalues of A0 + tau (A1 - A0) from tau = 0 to 1.

    Returns ``(perm, eig(A1), ambiguous)``: ``eig(A1)[perm[k]]`` is the end of
    the branch that starts at ``lam0[k]``. Each branch is predicted along its
    last step's direction and matched to the nearest new eigenvalue (so two
    branches that cross exactly pass through each other instead of bouncing
    off); steps are bisected wherever a match is ambiguous (a pole landed more
    than a third of the way to its nearest neighbour from where it was
    predicted). Where ``max_depth``
    halvings do not resolve it (two branches meet, as pitch, plunge and
    controller roots do at a breakaway point), the ambiguous poles are matched
    by eigenvector continuity (largest ``|v_i^H w_j|``) instead of distance.
    ``groups`` (one label per branch) says which swaps would matter; every
    such step whose eigenvectors do not decide it either (best overlap less
    than 0.1 above the second) is returned in ``ambiguous`` as
    ``(tau, eigenvalue, tuple of the groups involved)``.
    """
    dA = A1 - A0
    n = len(lam0)
    cur = lam0.copy()
    vel = np.zeros(n, dtype=complex)  # d lambda / d tau of each branch, from its last step (the predictor)
    tau, step, depth = 0.0, 1.0 / 32, 0
    ambiguous = []
    while tau < 1.0:
        t1 = min(1.0, tau + step)
        nxt = np.linalg.eigvals(A0 + t1 * dA)
        pred = cur + vel * (t1 - tau)
        D = np.abs(pred[:, None] - nxt[None, :])
        r, c = linear_sum_assignment(D)
        moved = D[r, c]
        gap = np.sort(np.abs(nxt[:, None] - nxt[None, :]) + np.diag(np.full(n, np.inf)), axis=1)[:, 0]
        scale = np.maximum(1e-9, 1e-6 * np.abs(nxt[c]))
        bad = moved > gap[c] / 3 + scale
        ok = not np.any(bad)
        if not ok and depth < max_depth:
            step /= 2
            depth += 1
            continue
        if not ok:
            c = _match_by_vectors(A0 + tau * dA, A0 + t1 * dA, cur, nxt, c, np.nonzero(bad)[0], groups, tau, ambiguous)
        vel = (nxt[c] - cur) / (t1 - tau)
        cur = nxt[c]
        tau = t1
        if ok and depth > 0:
            step *= 2
            depth -= 1
    lam1 = np.linalg.eigvals(A1)
    D = np.abs(cur[:, None] - lam1[None, :])
    _, c = linear_sum_assignment(D)
    return c, lam1, ambiguous


def _match_by_vectors(M0, M1, cur, nxt, c, bad_rows, groups, tau, ambiguous):
    """Re-match the ambiguous branches ``bad_rows`` (and the poles they compete for) by eigenvector overlap."""
    gap_rows = set(int(k) for k in bad_rows)
    # the competitors: every branch whose match lies near an ambiguous pole
    near = np.abs(nxt[c][:, None] - nxt[c][None, list(gap_rows)]).min(axis=1)
    span = max(float(np.abs(cur[list(gap_rows)] - nxt[c][list(gap_rows)]).max()), 1e-12)
    rows = sorted(gap_rows | set(np.nonzero(near <= 3 * span)[0].tolist()))
    cols = [int(c[k]) for k in rows]
    _, V = _eig_matched(M0, cur)
    _, W = _eig_matched(M1, nxt)
    O = np.abs(V[:, rows].conj().T @ W[:, cols])  # (rows, cols) overlaps in [0, 1]
    rr, cc = linear_sum_assignment(-O)
    c = c.copy()
    for i, j in zip(rr, cc):
        c[rows[i]] = cols[j]
    if groups is not None and len({groups[k] for k in rows}) > 1:
        srt = np.sort(O, axis=1)
        decisive = srt[:, -1] - (srt[:, -2] if O.shape[1] > 1 else 0.0)
        if np.any(decisive < 0.1):
            ambiguous.append((float(tau), complex(cur[rows[0]]), tuple(sorted({str(groups[k]) for k in rows}))))
    return c


def classify_poles(sys_or_A, reference=None) -> ModeTable:
    """Label every pole of a plant or closed-loop system.

    Parameters
    ----------
    sys_or_A : control.StateSpace or ndarray
        Open-loop plant (21 states) or a closed loop whose first 21 states are
        the plant's in the order of Eq. (3), followed by controller states.
    reference : StateSpace, ndarray or ModalBasis, optional
        The open-loop plant whose modes label the poles. Default: the first
        21 states of ``sys_or_A`` itself (right for an open-loop plant, and
        for a closed loop through a strictly proper controller).

    Returns
    -------
    ModeTable
        One :class:`Pole` per eigenvalue with Im >= 0. Each pole's ``origin``
        is the open-loop pole (plant or controller) its branch starts from.

    Notes
    -----
    A closed-loop pole is labelled by the root-locus branch it ends: the
    eigenvalues of ``A0 + tau (Acl - A0)``, with ``A0`` the loop broken
    (plant and controller side by side), are followed from tau = 0 to 1 and
    matched step to step; each branch keeps the label of its open-loop start.
    Elastic modes are thereby matched to their own open-loop mode even where
    the loop moves them past a neighbour. Open-loop labels come from the
    eigenvectors (:func:`modal_basis`).

    Examples
    --------
    >>> import robust_hsv as rh
    >>> t = rh.classify_poles(rh.plant(6))          # doctest: +SKIP
    >>> round(t.pitch.s.real, 2)                    # doctest: +SKIP
    1.65
    """
    A = _as_A(sys_or_A)
    n = A.shape[0]
    if isinstance(reference, ModalBasis):
        basis = reference
    else:
        basis = modal_basis(A if reference is None else reference)
    if reference is None and n == N_PLANT:
        return basis.table()
    A_ol = A[:N_PLANT, :N_PLANT] if reference is None else _plant_A(reference, basis)
    A0 = np.zeros_like(A)
    A0[:N_PLANT, :N_PLANT] = A_ol
    A0[N_PLANT:, N_PLANT:] = A[N_PLANT:, N_PLANT:]
    lamK = np.linalg.eigvals(A[N_PLANT:, N_PLANT:]) if n > N_PLANT else np.zeros(0, complex)
    lam0 = np.concatenate([basis.eigenvalues, lamK])
    kinds0 = list(basis.kinds) + [PoleKind.CONTROLLER] * len(lamK)
    modes0 = list(basis.modes) + [None] * len(lamK)
    groups = [f"elastic {m}" if k is PoleKind.ELASTIC else k.value for k, m in zip(kinds0, modes0)]
    perm, lam1, amb = track_branches(A0, A, lam0, groups=groups)
    kinds, modes, origin = [None] * n, [None] * n, np.zeros(n, complex)
    for k in range(n):
        kinds[perm[k]], modes[perm[k]], origin[perm[k]] = kinds0[k], modes0[k], lam0[k]
    seen, notes = set(), []
    for t, s, g in amb:  # one note per meeting (the two poles of a breakaway report it twice)
        if (round(t, 3), g) not in seen:
            seen.add((round(t, 3), g))
            notes.append(BranchMeeting(tuple(g), complex(s), float(t)))
    return _table(lam1, kinds, modes, origin, ambiguous=notes)


def _plant_A(reference, basis: ModalBasis) -> np.ndarray:
    if isinstance(reference, ModalBasis):
        return reference.A
    A = getattr(reference, "A", reference)
    return np.asarray(A, dtype=float)[:N_PLANT, :N_PLANT]
