"""System norms: the H-infinity norm of a stable system (slycot ab13dd, balanced, under a time limit)."""

from __future__ import annotations

import control as ct
import numpy as np

from .._subprocess import run_with_timeout
from ..scaling import balancing_scaling

__all__ = ["hinf_norm"]


def _hinfnorm(A, B, C, D):
    sys = ct.ss(A, B, C, D)
    return float(ct.norm(sys, p="inf", tol=1e-6, print_warning=False))


def hinf_norm(sys: ct.StateSpace, *, timeout: float = 30.0) -> float:
    """The H-infinity norm of a stable system (slycot ab13dd under a time limit); inf when unstable."""
    from ..errors import require_slycot

    require_slycot("the H-infinity norm (slycot ab13dd)")
    if np.max(np.linalg.eigvals(sys.A).real, initial=-np.inf) >= 0:
        return float("inf")
    S = balancing_scaling(sys.A) if sys.nstates else None
    A, B, C, D = S.matrices(sys.A, sys.B, sys.C, sys.D) if S is not None else (sys.A, sys.B, sys.C, sys.D)
    return run_with_timeout(_hinfnorm, A, B, C, D, timeout=timeout)
