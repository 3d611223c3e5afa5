"""Pole regions: what a region means (here) apart from how it becomes an LMI (lmi.py).

A :class:`PoleRegion` is the open left half-plane (every region asks for a
stable closed loop, ``PoleRegion()`` included) intersected with up to three
LMI regions (Chilali and Gahinet, IEEE TAC 41(3), 1996):

- a shift: Re(s) < -decay_rate;
- a cone: damping ratio >= min_damping (|Im s| <= -Re s tan(acos(zeta)));
- a disk centred at 0: |s| < max_frequency (rad/s).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from robust_hsv.synthesis.common import SynthesisInputError

__all__ = ["PoleRegion"]


@dataclass(frozen=True)
class PoleRegion:
    """Where closed-loop poles must lie.

    Attributes
    ----------
    decay_rate : float or None
        alpha >= 0, 1/s: Re(s) < -alpha.
    min_damping : float or None
        zeta in (0, 1): poles inside the damping cone.
    max_frequency : float or None
        r > 0, rad/s: |s| < r.
    """

    decay_rate: float | None = None
    min_damping: float | None = None
    max_frequency: float | None = None

    def __post_init__(self):
        for k, lo, hi in (("decay_rate", 0.0, math.inf), ("min_damping", 0.0, 1.0), ("max_frequency", 0.0, math.inf)):
            v = getattr(self, k)
            if v is None:
                continue
            if isinstance(v, bool) or not isinstance(v, (int, float, np.floating, np.integer)) or not math.isfinite(v):
                raise SynthesisInputError(f"pole region {k} must be a finite number or None, got {v!r}")
            ok = (lo <= v) if k == "decay_rate" else (lo < v < hi if k == "min_damping" else lo < v)
            if not ok:
                allowed = {"decay_rate": ">= 0", "min_damping": "in (0, 1)", "max_frequency": "> 0"}[k]
                raise SynthesisInputError(f"pole region {k} must be {allowed}, got {v!r}")
            object.__setattr__(self, k, float(v))

    def to_dict(self) -> dict:
        return asdict(self)

    def violations(self, eigs, *, tol: float = 1e-7) -> list:
        """The eigenvalues outside the region, each with what it violates.

        Stability (Re s < 0) is checked strictly, in every region; the
        region's own boundaries with a small tolerance ``tol``.
        """
        out = []
        for s in np.atleast_1d(eigs):
            s = complex(s)
            why = []
            if s.real >= 0:
                why.append(f"unstable: Re {s.real:.4g} >= 0")
            elif self.decay_rate is not None and s.real >= -self.decay_rate + tol:
                why.append(f"Re {s.real:.4g} >= -{self.decay_rate:g}")
            if self.min_damping is not None and abs(s) > 0:
                z = -s.real / abs(s)
                if z < self.min_damping - tol:
                    why.append(f"damping {z:.4g} < {self.min_damping:g}")
            if self.max_frequency is not None and abs(s) >= self.max_frequency + tol:
                why.append(f"|s| {abs(s):.4g} >= {self.max_frequency:g}")
            if why:
                out.append((s, "; ".join(why)))
        return out

    def contains(self, eigs, *, tol: float = 1e-7) -> bool:
        return not self.violations(eigs, tol=tol)

    def boundary(self, n: int = 200):
        """Points (complex) on the region's boundary in the upper half plane, for drawing."""
        pts = []
        r = self.max_frequency
        top = r if r is not None else 100.0
        if self.min_damping is not None:
            th = math.acos(self.min_damping)
            rr = np.linspace(0, top, n)
            pts.append(-rr * math.cos(th) + 1j * rr * math.sin(th))
        if r is not None:
            ang = np.linspace(math.pi / 2, math.pi, n)
            pts.append(r * np.exp(1j * ang))
        if self.decay_rate is not None:
            pts.append(-self.decay_rate + 1j * np.linspace(0, top, n))
        return pts
