"""The actuator: peak wing deflection (a2) and rate (a3) in the response to a pitch disturbance, against limits."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import scipy.linalg

from robust_hsv.model.layout import state_index
from robust_hsv.validation.metric import Column, Metric
from robust_hsv.requirements import WARN, Finding, Limits

__all__ = ["ActuatorResult", "ActuatorMetric", "disturbance_response"]


def disturbance_response(A: np.ndarray, limits: Limits, *, m_alpha: float = 0.0) -> dict:
    """Response of a closed loop (plant states first) to the pitch disturbance of ``limits``.

    ``m_alpha`` is the plant's A[thetaddot, theta] (rad/s^2 per rad), used by
    the 'moment' disturbance. Returns time (s), theta (deg), a2 (deg), a3 (deg/s).
    The response is computed exactly on the time grid (matrix exponential of
    the closed loop augmented with the constant disturbance).
    """
    i_theta, i_thetadot, i_a2, i_a3 = (state_index(s) for s in ("theta", "thetadot", "a2", "a3"))
    n = A.shape[0]
    nt = int(round(limits.t_final_s / limits.dt_s)) + 1
    M = np.zeros((n + 1, n + 1))
    M[:n, :n] = A
    x = np.zeros(n + 1)
    if limits.disturbance == "moment":
        M[i_thetadot, n] = m_alpha * math.radians(limits.disturbance_deg)
        x[n] = 1.0
    else:
        x[i_theta] = math.radians(limits.disturbance_deg)
    Phi = scipy.linalg.expm(M * limits.dt_s)
    X = np.empty((nt, n + 1))
    for k in range(nt):
        X[k] = x
        x = Phi @ x
    t = np.arange(nt) * limits.dt_s
    deg = math.degrees(1.0)
    return {"t": t, "theta_deg": X[:, i_theta] * deg, "a2_deg": X[:, i_a2] * deg, "a3_deg_s": X[:, i_a3] * deg}


@dataclass(frozen=True)
class ActuatorResult:
    """Peak wing deflection (deg) and rate (deg/s) of one member, inf when its closed loop is unstable."""

    peak_deflection_deg: float
    peak_rate_deg_s: float
    within_limits: bool
    response: dict = field(default_factory=dict, repr=False)


class ActuatorMetric(Metric):
    """Peak wing deflection and rate for the validation disturbance (:class:`Limits`)."""

    name = "actuator"
    columns = (
        Column("peak_deflection_deg", "peak a2 (deg)", "{:.1f}"),
        Column("peak_rate_deg_s", "peak a3 (deg/s)", "{:.1f}"),
    )

    def __init__(self, limits: Limits = Limits()):
        self.limits = limits

    def member(self, ctx) -> ActuatorResult:
        lim = self.limits
        if not ctx.stable:
            return ActuatorResult(math.inf, math.inf, False)
        m_alpha = float(ctx.member.A[state_index("thetadot"), state_index("theta")])
        resp = disturbance_response(ctx.A_cl, lim, m_alpha=m_alpha)
        d = float(np.max(np.abs(resp["a2_deg"])))
        r = float(np.max(np.abs(resp["a3_deg_s"])))
        return ActuatorResult(d, r, d <= lim.max_deflection_deg and r <= lim.max_rate_deg_s, resp)

    def findings(self, report) -> list:
        """One finding per limit exceeded on a stable member (deflection, rate), naming the worst member."""
        lim, n = self.limits, len(report.members)
        out = []
        for attr, limit, what, unit, rid in (
            ("peak_deflection_deg", lim.max_deflection_deg, "deflection", "deg", "actuator_position"),
            ("peak_rate_deg_s", lim.max_rate_deg_s, "rate", "deg/s", "actuator_rate"),
        ):
            over = [m for m in report.members if m.stable and getattr(m, attr) > limit]
            if over:
                w = max(over, key=lambda m: getattr(m, attr))
                v = getattr(w, attr)
                out.append(
                    Finding(
                        self.name,
                        WARN,
                        f"peak wing {what} above {limit:g} {unit} on {len(over)}/{n} (worst {v:.1f} {unit}, {w.name})",
                        requirement=rid,
                        member=w.name,
                        value=v,
                        limit=limit,
                        units=unit,
                        sense="<=",
                    )
                )
        return out

    def summary(self, report) -> dict:
        return {
            "peak_deflection_deg": max(m.peak_deflection_deg for m in report.members),
            "peak_rate_deg_s": max(m.peak_rate_deg_s for m in report.members),
        }
