"""LQR state feedback on a member or a design model: ``design_lqr(members, spec) -> Design``.

The Riccati equation is solved in balanced coordinates (``scipy.linalg.
solve_continuous_are``) and the gain mapped back; raw, this model's entries
span 1e-10 to 2e7 and slycot's solver (``control.lqr``) leaves a residual
near 1e-7 and poles 1e-5 off eig(A - BK). The result carries the relative
Riccati residual in the original coordinates and the recomputed closed-loop
eigenvalues.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

import numpy as np
import scipy.linalg

from robust_hsv.parallel import one_blas_thread
from robust_hsv.synthesis.registry import register_method
from robust_hsv.scaling import balancing_scaling, identity_scaling
from robust_hsv.synthesis.common import (
    check_common_fields,
    check_state_feedback_pairs,
    design_result,
    model_info,
    pick_member,
    riccati_residual,
    state_weights,
    static_gain,
    timer,
)
from robust_hsv.synthesis.design import Design, Status
from robust_hsv.synthesis.models import design_model

__all__ = ["LQRSpec", "design_lqr"]


@dataclass(frozen=True)
class LQRSpec:
    """What an LQR design asks for.

    Attributes
    ----------
    name : str
    design_point : (mach, alpha0)
    Q : dict {state name: weight}
        Diagonal state weights, by state name (states of the design model);
        states not named get 0.
    R : float
        Weight on delta_cmd (rad^-2).
    elastic_modes : tuple of int
        Modes in the design model; (1, ..., 7) with h='keep' is full-state LQR.
    h, unmodelled : str
        See :func:`robust_hsv.synthesis.design_model`.
    scaling : {'balance', 'none'}
    """

    name: str = "lqr"
    design_point: tuple = (6.0, 2.0)
    Q: dict = field(default_factory=lambda: {"theta": 100.0, "thetadot": 1.0})
    R: float = 1.0
    elastic_modes: tuple = (1, 2)
    h: str = "drop"
    unmodelled: str = "truncate"
    scaling: str = "balance"

    def __post_init__(self):
        check_common_fields(self)

    def to_dict(self) -> dict:
        d = asdict(self)
        d["method"] = "lqr"
        return d


def _riccati_residual(A, B, Q, R, P) -> float:
    return riccati_residual(A, B @ np.linalg.solve(R, B.T), Q, P)


@one_blas_thread()  # small dense matrices: BLAS threads only cost (robust_hsv.parallel.one_blas_thread)
def design_lqr(members, spec: LQRSpec) -> Design:
    """LQR state feedback ``delta_cmd = -K x`` on the design model of one member.

    Parameters
    ----------
    members : Family, Member or sequence of Members
        The member at ``spec.design_point`` is designed on.
    spec : LQRSpec

    Returns
    -------
    Design
        Controller: a static system from the design model's states to
        ``delta_cmd`` (D = -K); every other state of the full model gets zero
        gain. Diagnostics: ``riccati_residual`` (relative, original
        coordinates), ``closed_loop_abscissa`` (design model), ``solve_time_s``.

    Raises
    ------
    SynthesisInputError
        Unknown or dropped state in Q, R <= 0, negative weights, or an
        unstabilizable / undetectable pair (naming the eigenvalue).
    """
    if not isinstance(spec, LQRSpec):
        raise TypeError(f"design_lqr takes an LQRSpec, got {type(spec).__name__}")
    member = pick_member(members, spec.design_point)
    diag = {}
    with timer(diag, "build_time_s"):
        dm = design_model(member, elastic_modes=spec.elastic_modes, h=spec.h, unmodelled=spec.unmodelled)
        A, B = dm.sys.A, dm.sys.B
        Q, R = state_weights(spec.Q, spec.R, dm)
        check_state_feedback_pairs(A, B, Q)
        S = balancing_scaling(A) if spec.scaling == "balance" else identity_scaling(A.shape[0])
        As, Bs, _, _ = S.matrices(A, B, np.zeros((0, A.shape[0])), np.zeros((0, 1)))
        Qs = Q * np.outer(S.d, S.d)
    result = design_result(spec, "lqr", model_info(member, dm, scaling=spec.scaling), diag, member.data_identity)
    try:
        with timer(diag, "solve_time_s"):
            Ps = scipy.linalg.solve_continuous_are(As, Bs, Qs, R)
    except (np.linalg.LinAlgError, ValueError) as exc:
        return result(Status.FAILED, msg=f"Riccati solver failed: {exc}")
    Ks = np.linalg.solve(R, Bs.T @ Ps)
    K = S.gain_to_physical(Ks)
    P = Ps / np.outer(S.d, S.d)  # x' P x = xs' Ps xs
    diag["riccati_residual"] = _riccati_residual(As, Bs, Qs, R, Ps)
    diag["riccati_residual_unscaled"] = _riccati_residual(A, B, Q, R, P)
    eig = np.linalg.eigvals(A - B @ K)
    diag["closed_loop_abscissa"] = float(eig.real.max())
    diag["solver"] = "scipy.solve_continuous_are"
    diag["scaling_d_range"] = [float(S.d.min()), float(S.d.max())]
    if not np.all(eig.real < 0):
        return result(Status.FAILED, msg="closed loop of the design model is not stable")
    status = Status.OPTIMAL if diag["riccati_residual"] < 1e-8 else Status.INACCURATE
    return result(status, static_gain(-K, dm.states, spec.name))


register_method("lqr", LQRSpec, design_lqr)
