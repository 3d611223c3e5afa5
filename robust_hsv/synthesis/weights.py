"""Frequency weights for mixed-sensitivity H-infinity design: performance (S), roll-off (KS), complementary (T)."""

from __future__ import annotations

import control as ct
import numpy as np

from robust_hsv.synthesis.common import SynthesisInputError

__all__ = ["performance_weight", "rolloff_weight", "complementary_weight"]


def positive_parameter(x, name):
    x = float(x)
    if not np.isfinite(x) or x <= 0:
        raise SynthesisInputError(f"weight parameter {name} must be a positive number, got {x!r}")
    return x


def performance_weight(M=2.0, wb=1.0, A=1e-3) -> ct.TransferFunction:
    """W1(s) = (s/M + wb) / (s + wb A): |S| below A at low frequency, bandwidth about wb rad/s, peak below M."""
    M, wb, A = positive_parameter(M, "M"), positive_parameter(wb, "wb"), positive_parameter(A, "A")
    return ct.tf([1.0 / M, wb], [1.0, wb * A])


def rolloff_weight(k_lo=0.05, w_a=5.0, k_hf=5.0, order=1) -> ct.TransferFunction:
    """W2(s) = k_lo ((s/w_a + 1) / (s/w_b + 1))^order, w_b = w_a (k_hf / k_lo)^(1/order).

    Gain k_lo at low frequency, k_hf at high frequency, rising 20*order dB
    per decade from w_a: the controller gain is then bounded by gamma/|W2|
    across the elastic band (gain stabilization of the elastic modes).
    """
    k_lo, w_a, k_hf = positive_parameter(k_lo, "k_lo"), positive_parameter(w_a, "w_a"), positive_parameter(k_hf, "k_hf")
    if order not in (1, 2, 3):
        raise SynthesisInputError(f"rolloff order must be 1, 2 or 3, got {order!r}")
    w_b = w_a * (k_hf / k_lo) ** (1.0 / order)
    W = ct.tf([k_lo], [1.0])
    for _ in range(order):
        W = W * ct.tf([1.0 / w_a, 1.0], [1.0 / w_b, 1.0])
    return W


def complementary_weight(M=2.0, wbt=20.0, A=1e-2) -> ct.TransferFunction:
    """W3(s) = (s + wbt/M) / (A s + wbt): |T| rolled off above about wbt rad/s (biproper, so D is finite)."""
    M, wbt, A = positive_parameter(M, "M"), positive_parameter(wbt, "wbt"), positive_parameter(A, "A")
    return ct.tf([1.0, wbt / M], [A, wbt])
