"""Pieces every synthesis method shares: picking design members, spec checks, PBH tests, timing."""

from __future__ import annotations

import time
from contextlib import contextmanager

import numpy as np

from ..errors import InputError

__all__ = ["SynthesisInputError", "pick_member", "pick_members", "pbh_uncontrollable", "pbh_unobservable", "pbh_sigmas", "timer",
           "state_weights", "check_state_feedback_pairs", "riccati_residual"]


class SynthesisInputError(InputError):
    """A specification or design set that synthesis cannot use; the message says what to change."""


def _members(members):
    ms = list(members) if not hasattr(members, "sys") else [members]
    for m in ms:
        if not hasattr(m, "sys") or not hasattr(m, "mach"):
            raise TypeError(f"expected family Members (robust_hsv.family(...)), got {type(m).__name__}")
    if not ms:
        raise SynthesisInputError("the design set is empty")
    return ms


def pick_member(members, point):
    """The member at ``point = (mach, alpha0)`` from a family or a list of members."""
    ms = _members(members)
    if point is None:
        if len(ms) == 1:
            return ms[0]
        raise SynthesisInputError(f"{len(ms)} members given; say which one to design on with design_point=(mach, alpha0)")
    mach, a0 = float(point[0]), float(point[1])
    for m in ms:
        if m.mach == mach and m.alpha0 == a0:
            return m
    raise SynthesisInputError(f"design_point (Mach {mach:g}, alpha0 {a0:g}) is not among the members {[m.name for m in ms]}")


def pick_members(members, points=None):
    """The members at the given (mach, alpha0) points, or all of them."""
    ms = _members(members)
    if points is None:
        return ms
    return [pick_member(ms, p) for p in points]


def pbh_sigmas(A, B) -> list:
    """(eigenvalue, PBH sigma) for every eigenvalue of A: the smallest singular value of [A - lambda I, B].

    Computed in balanced coordinates with the columns of B normalized (raw,
    |A| ~ 2e7 makes every rank test look singular); sigma near 0 means the
    mode cannot be reached from B. Not divided by |A|: the pitch mode, reached
    through the three actuator states, has sigma ~ 6e-4 and is controllable.
    """
    from ..scaling import balancing_scaling

    n = A.shape[0]
    S = balancing_scaling(A)
    Ab, Bb = A * (S.d[None, :] / S.d[:, None]), B / S.d[:, None]
    nrm = np.linalg.norm(Bb, axis=0, keepdims=True)
    if Bb.size == 0 or not np.any(nrm):
        return [(complex(lam), 0.0) for lam in np.linalg.eigvals(Ab)]
    Bb = Bb / np.maximum(nrm, 1e-300)
    return [(complex(lam), float(np.linalg.svd(np.hstack([Ab - lam * np.eye(n), Bb]), compute_uv=False)[-1]))
            for lam in np.linalg.eigvals(Ab)]


def pbh_uncontrollable(A, B, *, margin=0.0, rtol=1e-6):
    """Eigenvalues with Re >= -margin that (A, B) cannot move (PBH sigma below ``rtol``): [(eigenvalue, sigma)]."""
    return [(l, s) for l, s in pbh_sigmas(A, B) if l.real >= -margin and s < rtol]


def pbh_unobservable(A, C, *, margin=0.0, rtol=1e-6):
    """Eigenvalues with Re >= -margin that (C, A) cannot see: PBH on [A - lambda I; C]."""
    return pbh_uncontrollable(A.T, C.T, margin=margin, rtol=rtol)


@contextmanager
def timer(out: dict, key: str):
    t0 = time.perf_counter()
    try:
        yield
    finally:
        out[key] = time.perf_counter() - t0


def state_weights(Q: dict, R, dm, *, what: str = "Q") -> tuple:
    """Diagonal state weights given by state name and a control weight, checked against a design model.

    ``dm`` is a :class:`~robust_hsv.synthesis.models.DesignModel` or the
    tuple of its state names.

    Returns
    -------
    (Q, R) : (ndarray (n, n), ndarray (1, 1))
        States the dict does not name get weight 0.

    Raises
    ------
    SynthesisInputError
        A name the design model does not have (its states listed), a negative
        or non-finite weight, R <= 0.
    """
    states = tuple(getattr(dm, "states", dm))
    if not isinstance(Q, dict):
        raise SynthesisInputError(f"{what} must be a table of state weights {{state name: weight}}, got {Q!r}")
    unknown = [k for k in Q if k not in states]
    if unknown:
        how = f" (h={dm.h!r}, elastic_modes={list(dm.elastic_modes)})" if hasattr(dm, "h") else ""
        raise SynthesisInputError(
            f"{what} names state(s) {unknown} that the design model does not have; its states are {list(states)}{how}")
    try:
        q = np.array([float(Q.get(n, 0.0)) for n in states])
        r = float(R)
    except (TypeError, ValueError):
        raise SynthesisInputError(f"{what} and R must be numbers, got {dict(Q)} and {R!r}") from None
    if np.any(q < 0) or not np.all(np.isfinite(q)):
        raise SynthesisInputError(f"{what} weights must be finite and >= 0, got {dict(Q)}")
    if not np.isfinite(r) or r <= 0:
        raise SynthesisInputError(f"R must be a positive number, got {R!r}")
    return np.diag(q), np.atleast_2d(r)


def check_state_feedback_pairs(A, B, Q, *, what: str = "Q"):
    """(A, B) stabilizable and (sqrt(Q), A) detectable, or a SynthesisInputError naming the eigenvalues."""
    bad = pbh_uncontrollable(A, B)
    if bad:
        raise SynthesisInputError(f"(A, B) is not stabilizable: eigenvalue(s) {[round(l.real, 6) for l, _ in bad]} "
                                  "cannot be moved by delta_cmd")
    bad = pbh_unobservable(A, np.sqrt(Q))
    if bad:
        raise SynthesisInputError(
            f"({what}, A) is not detectable: unstable eigenvalue(s) "
            f"{[complex(round(l.real, 6), round(l.imag, 6)) for l, _ in bad]} are not weighted by {what}; "
            "weight a state that sees them")


def riccati_residual(A, G, Q, X) -> float:
    """Relative residual of A'X + XA - X G X + Q = 0 (G = B R^-1 B', indefinite for H-infinity)."""
    XGX = X @ G @ X
    res = A.T @ X + X @ A - XGX + Q
    scale = np.linalg.norm(A.T @ X, 1) * 2 + np.linalg.norm(XGX, 1) + np.linalg.norm(Q, 1)
    return float(np.linalg.norm(res, 1) / max(scale, 1e-300))
