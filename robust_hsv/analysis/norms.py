"""System norms: the H-infinity norm of a stable system (slycot ab13dd, balanced, under a time limit)."""

from __future__ import annotations

import control as ct
import numpy as np

from robust_hsv._subprocess import run_with_timeout
from robust_hsv.scaling import balancing_scaling
from robust_hsv.errors import require_slycot, InputError

__all__ = ["hinf_norm", "response_difference"]


def _hinfnorm(A, B, C, D):
    sys = ct.ss(A, B, C, D)
    return float(ct.norm(sys, p="inf", tol=1e-6, print_warning=False))


def hinf_norm(sys: ct.StateSpace, *, timeout: float = 30.0) -> float:
    """The H-infinity norm of a stable system (slycot ab13dd under a time limit); inf when unstable."""
    require_slycot("the H-infinity norm (slycot ab13dd)")
    if np.max(np.linalg.eigvals(sys.A).real, initial=-np.inf) >= 0:
        return float("inf")
    S = balancing_scaling(sys.A) if sys.nstates else None
    A, B, C, D = S.matrices(sys.A, sys.B, sys.C, sys.D) if S is not None else (sys.A, sys.B, sys.C, sys.D)
    return run_with_timeout(_hinfnorm, A, B, C, D, timeout=timeout)


def response_difference(K1: ct.StateSpace, K2: ct.StateSpace, omega) -> float:
    """How far apart two systems' frequency responses are, relative to the first's largest gain.

    max over omega of sigma_max(K1(jw) - K2(jw)), divided by the max over omega
    of sigma_max(K1(jw)) (python-control's frequency response). For a static
    gain this is ||K1 - K2|| / ||K1||.

    Raises
    ------
    InputError
        The two systems have other input or output signals.
    """
    if (list(K1.input_labels), list(K1.output_labels)) != (list(K2.input_labels), list(K2.output_labels)):
        raise InputError(
            f"the systems differ in their signals: {K1.input_labels} -> {K1.output_labels} against "
            f"{K2.input_labels} -> {K2.output_labels}"
        )
    w = np.atleast_1d(np.asarray(omega, dtype=float))
    R1 = np.moveaxis(np.asarray(K1.frequency_response(w).complex).reshape(K1.noutputs, K1.ninputs, -1), -1, 0)
    R2 = np.moveaxis(np.asarray(K2.frequency_response(w).complex).reshape(K2.noutputs, K2.ninputs, -1), -1, 0)
    diff = np.linalg.norm(R1 - R2, ord=2, axis=(1, 2)).max()
    ref = np.linalg.norm(R1, ord=2, axis=(1, 2)).max()
    return float(diff / ref) if ref > 0 else float(diff)
