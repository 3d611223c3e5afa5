"""Real uncertain parameters, normalized to delta in [-1, 1] about the middle of their range."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from robust_hsv.errors import InputError

__all__ = ["RealParam", "check_unique"]


@dataclass(frozen=True)
class RealParam:
    """A real parameter ``value = center + delta * half_range``, ``|delta| <= 1``.

    Parameters
    ----------
    name : str
    nominal, low, high : float
        ``low < high`` and ``low <= nominal <= high``. The normalization is
        about the middle of the range, so ``delta = 0`` is the centre and the
        nominal sits at :attr:`delta_nominal` (0 for a symmetric range; 0.5 for
        alpha0 = 2 deg in [-1, 3] deg).
    unit, description : str

    Notes
    -----
    Centring the normalization keeps the LFT linear in delta and makes
    :meth:`scaled` a pure scaling of delta: a range k times as wide about its
    middle is ``|delta| <= k``. That is what a robust stability margin k
    measures (k = 1/mu).
    """

    name: str
    nominal: float
    low: float
    high: float
    unit: str = ""
    description: str = ""

    def __post_init__(self):
        if not isinstance(self.name, str) or not self.name.isidentifier():
            raise InputError(f"parameter name must be an identifier string, got {self.name!r}")
        for k in ("nominal", "low", "high"):
            v = getattr(self, k)
            if isinstance(v, bool) or not isinstance(v, (int, float, np.floating, np.integer)) or not math.isfinite(v):
                raise InputError(f"parameter {self.name!r}: {k} must be a finite number, got {v!r}")
            object.__setattr__(self, k, float(v))
        if not self.low < self.high:
            raise InputError(f"parameter {self.name!r}: need low < high, got low={self.low:g}, high={self.high:g}")
        if not self.low <= self.nominal <= self.high:
            raise InputError(
                f"parameter {self.name!r}: nominal {self.nominal:g} is outside its range [{self.low:g}, {self.high:g}]"
            )

    @property
    def center(self) -> float:
        return 0.5 * (self.low + self.high)

    @property
    def half_range(self) -> float:
        return 0.5 * (self.high - self.low)

    @property
    def delta_nominal(self) -> float:
        return (self.nominal - self.center) / self.half_range

    def delta(self, value) -> float:
        """Normalized delta of a physical value."""
        return (float(value) - self.center) / self.half_range

    def value(self, delta) -> float:
        """Physical value at a normalized delta."""
        return self.center + float(delta) * self.half_range

    def scaled(self, k: float) -> RealParam:
        """The range k times as wide about its middle (nominal clipped into it)."""
        c, h = self.center, self.half_range * k
        return RealParam(self.name, min(max(self.nominal, c - h), c + h), c - h, c + h, self.unit, self.description)

    def __str__(self) -> str:
        u = f" {self.unit}" if self.unit else ""
        return f"{self.name} in [{self.low:g}, {self.high:g}]{u} (nominal {self.nominal:g})"


def check_unique(params) -> tuple:
    params = tuple(params)
    for p in params:
        if not isinstance(p, RealParam):
            raise TypeError(f"expected RealParam, got {type(p).__name__}")
    names = [p.name for p in params]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise InputError(f"parameter name(s) used twice: {dup}")
    return params


def check_delta(delta, params, *, extrapolate=False) -> np.ndarray:
    """A delta vector as an array, checked against the parameters."""
    names = [p.name for p in params]
    if isinstance(delta, dict):
        unknown = sorted(set(delta) - set(names))
        if unknown:
            raise InputError(f"unknown parameter(s) {unknown}; the parameters are {names}")
        delta = [delta.get(n, 0.0) for n in names]
    d = np.atleast_1d(np.asarray(delta, dtype=float))
    if d.shape != (len(params),):
        raise InputError(f"delta must have {len(params)} entries ({names}), got shape {d.shape}")
    if not np.all(np.isfinite(d)):
        raise InputError(f"delta must be finite, got {d.tolist()}")
    if not extrapolate and np.any(np.abs(d) > 1.0 + 1e-12):
        bad = [f"{n}={v:g}" for n, v in zip(names, d) if abs(v) > 1.0 + 1e-12]
        raise InputError(f"delta outside [-1, 1]: {', '.join(bad)}; pass extrapolate=True to evaluate outside the set")
    return d


def sample_deltas(n, p: int, rng=None) -> np.ndarray:
    """``n`` deltas drawn uniformly from [-1, 1]^p, reproducible from ``rng`` (a seed or Generator)."""
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 0:
        raise InputError(f"n must be a non-negative integer, got {n!r}")
    return np.random.default_rng(rng).uniform(-1.0, 1.0, size=(int(n), p))


def check_k(k) -> float:
    try:
        k = float(k)
    except (TypeError, ValueError):
        raise InputError(f"k must be a positive number, got {k!r}") from None
    if not np.isfinite(k) or k <= 0:
        raise InputError(f"k must be a positive finite number, got {k!r}")
    return k
