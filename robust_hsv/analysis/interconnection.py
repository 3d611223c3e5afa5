"""The one closed-loop formula: a partitioned plant closed by a controller (the lower LFT), stacked or not.

Plant ``P``: ``x' = A x + B1 w + B2 u``, ``z = C1 x + D11 w + D12 u``, ``y = C2 x + D21 w + D22 u``;
controller ``K``: ``xk' = Ak xk + Bk y``, ``u = Ck xk + Dk y`` (positive feedback: u = K y, as every design
here stores its controller). With direct feedthrough on both sides the loop is well posed when
``I - Dk D22`` is invertible, and then

    u = E (Dk C2 x + Ck xk + Dk D21 w),   E = (I - Dk D22)^-1

gives the closed loop with states ``[x; xk]``. Every array may carry leading batch dimensions (many plants
or many loop gains at once: numpy broadcasting), and complex entries (a loop rotated in phase).

Everything that closes a loop goes through :func:`lower_lft`: :func:`robust_hsv.analysis.loops.closed_loop` and
``closed_loop_A_stack``, ``GeneralizedPlant.close``, :func:`robust_hsv.analysis.closed_lft.lft_closed_loop` and
:meth:`robust_hsv.analysis.BrokenLoop.closed_loop_A` (tested against python-control's ``feedback`` and
``StateSpace.lft`` in ``tests/test_interconnection.py``). Imports numpy only.
"""

from __future__ import annotations

import numpy as np

__all__ = ["lower_lft", "IllPosedLoopError"]


class IllPosedLoopError(ValueError):
    """``I - Dk D22`` is singular: the loop has no solution for u (an algebraic loop)."""


def lower_lft(A, B1, B2, C1, C2, D11, D12, D21, D22, Ak, Bk, Ck, Dk, *, a_only: bool = False):
    """Close ``P`` with ``u = K y``; returns ``(Acl, Bcl, Ccl, Dcl)`` (or ``Acl`` alone with ``a_only``).

    Parameters
    ----------
    A, B1, B2, C1, C2, D11, D12, D21, D22 : array_like
        The plant's partitions, each (..., rows, cols); empty partitions as zero-size arrays
        (``C1``, ``D11``, ``D12`` with 0 rows when only the state matrix is wanted).
    Ak, Bk, Ck, Dk : array_like
        The controller, (..., nk, nk), (..., nk, ny), (..., nu, nk), (..., nu, ny).
    a_only : bool
        Compute only the closed-loop state matrix (the hot path of sweeps).

    Raises
    ------
    IllPosedLoopError
        When ``I - Dk D22`` is singular.
    """
    A, B2, C2, D22 = (np.asarray(x) for x in (A, B2, C2, D22))
    Ak, Bk, Ck, Dk = (np.asarray(x) for x in (Ak, Bk, Ck, Dk))
    nu = Dk.shape[-2]
    try:
        E = np.linalg.inv(np.eye(nu) - Dk @ D22)
    except np.linalg.LinAlgError:
        raise IllPosedLoopError(
            "the loop is ill-posed: I - Dk D22 is singular (an algebraic loop through "
            "the direct feedthroughs of the plant and the controller)"
        ) from None
    Fx = E @ Dk @ C2  # u = Fx x + Fk xk + Fw w
    Fk = E @ Ck
    Cy = C2 + D22 @ Fx  # y = Cy x + Dyk xk + Dyw w
    Dyk = D22 @ Fk
    Acl = _block([[A + B2 @ Fx, B2 @ Fk], [Bk @ Cy, Ak + Bk @ Dyk]])
    if a_only:
        return Acl
    B1, C1, D11, D12, D21 = (np.asarray(x) for x in (B1, C1, D11, D12, D21))
    Fw = E @ Dk @ D21
    Dyw = D21 + D22 @ Fw
    Bcl = _block([[B1 + B2 @ Fw], [Bk @ Dyw]])
    Ccl = _block([[C1 + D12 @ Fx, D12 @ Fk]])
    Dcl = D11 + D12 @ Fw
    return Acl, Bcl, Ccl, Dcl


def _block(rows):
    """np.block over the last two axes, the leading (batch) axes broadcast."""
    lead = np.broadcast_shapes(*(b.shape[:-2] for r in rows for b in r))
    return np.concatenate(
        [np.concatenate([np.broadcast_to(b, lead + b.shape[-2:]) for b in r], axis=-1) for r in rows], axis=-2
    )
