"""Pieces every synthesis method shares: picking design members, spec checks, PBH tests, timing."""

from __future__ import annotations

import time
from contextlib import contextmanager

import numpy as np

from ..errors import InputError

__all__ = ["SynthesisInputError", "pick_member", "pick_members", "pbh_uncontrollable", "pbh_unobservable", "pbh_sigmas", "timer"]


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
