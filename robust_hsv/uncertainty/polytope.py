"""Polytopic model sets: the family members as vertices of a convex set of (A, B, C, D).

Mach is not a continuous parameter here (the paper gives two flight
conditions, not a schedule between them), so the family is one polytope per
Mach number and the union of those as a multi-model set
(:class:`MultiPolytope`): a convex combination never mixes Mach numbers.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
from scipy.optimize import nnls

from robust_hsv.errors import InputError
from robust_hsv.uncertainty._systems import Signals, as_systems, pack, signals_of, to_ss

__all__ = ["Polytope", "MultiPolytope", "polytope", "HullCheck"]


@dataclass(frozen=True)
class HullCheck:
    """Result of checking that models lie in a polytope.

    Attributes
    ----------
    ok : bool
    weights : list of ndarray or None
        Convex weights of each model on the vertices (None where it lies outside).
    residuals : ndarray
        Relative residual of the best convex combination, per model.
    """

    ok: bool
    weights: list
    residuals: np.ndarray


@dataclass(frozen=True)
class Polytope:
    """Convex hull of packed models ``[[A, B], [C, D]]`` (vertices exactly as given).

    Attributes
    ----------
    packed : tuple of ndarray
    labels : tuple of str
    signals : Signals
    mach : float or None
    """

    packed: tuple
    labels: tuple
    signals: Signals
    mach: float | None = None

    @classmethod
    def of_systems(cls, systems, labels=None, mach=None) -> Polytope:
        """The hull of state-space models with the same signals (``control.StateSpace``, e.g. design models)."""
        systems = list(systems)
        if not systems:
            raise InputError("a polytope needs at least one system")
        labels = tuple(labels) if labels is not None else tuple(str(i) for i in range(len(systems)))
        return cls(tuple(pack(s) for s in systems), labels, signals_of(systems[0]), mach)

    def __len__(self) -> int:
        return len(self.packed)

    def vertices(self) -> list:
        """The vertices as ``control.StateSpace`` (bit-identical to the members they came from)."""
        return [to_ss(M, self.signals) for M in self.packed]

    def at(self, weights, *, tol: float = 1e-12):
        """The convex combination ``sum w_i V_i``; weights must be >= 0 and sum to 1."""
        w = np.asarray(weights, dtype=float)
        if w.shape != (len(self),):
            raise InputError(
                f"weights must have {len(self)} entries (one per vertex {list(self.labels)}), got shape {w.shape}"
            )
        if not np.all(np.isfinite(w)) or np.any(w < -tol) or abs(w.sum() - 1.0) > 1e-9:
            raise InputError(f"weights must be >= 0 and sum to 1, got {w.tolist()} (sum {w.sum():g})")
        M = sum(wi * Mi for wi, Mi in zip(w, self.packed))
        return to_ss(M, self.signals)

    def hull_weights(self, sys):
        """Best convex weights of a model on the vertices and the relative residual.

        Solved as non-negative least squares with the sum-to-one row weighted
        heavily, each matrix entry normalized by its largest magnitude over the
        vertices and the model (an exact convex combination has residual at
        rounding level; the residual is the largest entry-wise relative error).
        """
        M = pack(getattr(sys, "sys", sys)).ravel()
        V = np.stack([P.ravel() for P in self.packed], axis=1)
        # entry by entry: the entries span 1e-10 to 2e7, and an alpha0 change of 1e-2 in
        # a theta column must not vanish against the 2e7 of A23
        scale = np.max(np.abs(np.column_stack([V, M])), axis=1)
        scale[scale == 0] = 1.0
        Vn, Mn = V / scale[:, None], M / scale
        rho = 1e3
        Aug = np.vstack([Vn, rho * np.ones((1, V.shape[1]))])
        rhs = np.concatenate([Mn, [rho]])
        w, _ = nnls(Aug, rhs, maxiter=50 * V.shape[1])
        resid = np.max(np.abs(Vn @ w - Mn))
        return w, float(resid)

    def check_hull(self, models, *, tol: float = 1e-9) -> HullCheck:
        """Check that every model is a convex combination of the vertices (to ``tol`` relative)."""
        ws, rs = [], []
        for m in as_systems(models):
            if signals_of(m) != self.signals:
                raise InputError("a model to check does not have the polytope's states, inputs and outputs")
            w, r = self.hull_weights(m)
            ws.append(w if r <= tol else None)
            rs.append(r)
        rs = np.array(rs)
        return HullCheck(bool(np.all(rs <= tol)), ws, rs)

    def extreme(self, *, tol: float = 1e-9) -> tuple:
        """Indices of the vertices that are not convex combinations of the others."""
        keep = []
        for i in range(len(self)):
            others = [j for j in range(len(self)) if j != i]
            if not others:
                keep.append(i)
                continue
            sub = Polytope(
                tuple(self.packed[j] for j in others), tuple(self.labels[j] for j in others), self.signals, self.mach
            )
            _, r = sub.hull_weights(to_ss(self.packed[i], self.signals))
            if r > tol:
                keep.append(i)
        return tuple(keep)

    def reduced(self, *, tol: float = 1e-9) -> Polytope:
        """The same convex set on its extreme vertices only."""
        idx = self.extreme(tol=tol)
        return replace(self, packed=tuple(self.packed[i] for i in idx), labels=tuple(self.labels[i] for i in idx))

    def scale_states(self, scaling) -> Polytope:
        n = self.signals.nx
        return replace(self, packed=tuple(scaling.packed(M, n) for M in self.packed))


@dataclass(frozen=True)
class MultiPolytope:
    """A union of polytopes, one per Mach number: a multi-model set."""

    parts: dict  # mach -> Polytope

    @property
    def machs(self) -> tuple:
        return tuple(sorted(self.parts))

    def __len__(self) -> int:
        return sum(len(p) for p in self.parts.values())

    def vertices(self) -> list:
        return [v for m in self.machs for v in self.parts[m].vertices()]

    @property
    def labels(self) -> tuple:
        return tuple(l for m in self.machs for l in self.parts[m].labels)

    def at(self, weights, *, mach):
        """A convex combination inside the polytope of one Mach number."""
        if float(mach) not in self.parts:
            raise InputError(f"no polytope at Mach {mach}; the set holds Mach {list(self.machs)}")
        return self.parts[float(mach)].at(weights)

    def check_hull(self, models, *, tol: float = 1e-9) -> HullCheck:
        """Each model must lie in the polytope of some Mach number."""
        ws, rs = [], []
        for m in as_systems(models):
            best = min((p.hull_weights(m) for p in self.parts.values()), key=lambda t: t[1])
            ws.append(best[0] if best[1] <= tol else None)
            rs.append(best[1])
        rs = np.array(rs)
        return HullCheck(bool(np.all(rs <= tol)), ws, rs)

    def scale_states(self, scaling) -> MultiPolytope:
        return MultiPolytope({m: p.scale_states(scaling) for m, p in self.parts.items()})


def polytope(fam, mach=None):
    """The family as a polytopic set.

    Parameters
    ----------
    fam : Family (or a sequence of Members)
    mach : float, optional
        Only that Mach number's members.

    Returns
    -------
    Polytope
        When the members (or ``mach``) are a single Mach number.
    MultiPolytope
        Otherwise: one polytope per Mach number.
    """
    members = list(fam)
    if not members:
        raise InputError("the family is empty")
    as_systems(members)  # one layout for all
    machs = sorted({m.mach for m in members})
    if mach is not None:
        if float(mach) not in machs:
            raise InputError(f"no member at Mach {mach}; the family holds Mach {machs}")
        machs = [float(mach)]

    def part(m):
        ms = [x for x in members if x.mach == m]
        return Polytope(tuple(pack(x.sys) for x in ms), tuple(x.name for x in ms), signals_of(ms[0].sys), m)

    if len(machs) == 1:
        return part(machs[0])
    return MultiPolytope({m: part(m) for m in machs})
