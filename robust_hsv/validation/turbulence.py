"""Turbulence: RMS responses to Dryden vertical gusts on every member (Lyapunov, exact), against the open loop.

Informational: no requirement is set on them (MIL-F-9490D leaves ride and loads to the vehicle's
specification), so the metric adds columns and a figure but no verdict clause -- except when a
Lyapunov solve is not to be trusted (relative residual above 1e-8), which is a WARN.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from robust_hsv.validation.metric import Column, Metric
from robust_hsv.requirements import WARN, Finding
from robust_hsv.analysis.turbulence import dryden, rms_response

__all__ = ["TurbulenceMetric", "TurbulenceResult"]

_RESIDUAL_LIMIT = 1e-8


@dataclass(frozen=True)
class TurbulenceResult:
    """Per member (in the report's order): the :class:`~robust_hsv.analysis.turbulence.RMSResult`."""

    members: tuple

    def worst(self, key):
        """(value, member index) of the largest ``key(RMSResult)``."""
        vals = [key(r) for r in self.members]
        i = max(range(len(vals)), key=lambda k: vals[k])
        return vals[i], i


class TurbulenceMetric(Metric):
    """Worst RMS wing rate, worst RMS fuselage deflection and its station, and its ratio to the open loop.

    Parameters
    ----------
    sigma_ft_s, scale_length_ft, probability : optional
        Passed to :func:`robust_hsv.analysis.turbulence.dryden` (default: ``plants/turbulence.toml``).
    """

    name = "turbulence"
    columns = (
        Column("rms_wing_rate_deg_s", "rms a3 (deg/s)", "{:.2f}"),
        Column("rms_deflection_in", "rms defl (in)", "{:.4f}"),
        Column("rms_deflection_station_in", "at x (in)", "{:.0f}"),
        Column("rms_deflection_ratio", "defl / OL", "{:.2f}"),
    )

    def __init__(self, *, sigma_ft_s=None, scale_length_ft=None, probability=None):
        self.kw = dict(sigma_ft_s=sigma_ft_s, scale_length_ft=scale_length_ft, probability=probability)

    def design(self, report, members, progress=None):
        data = getattr(members, "data", None)
        ms = list(members)
        by_name = {m.name: m for m in ms}
        gusts = {}
        out = []
        for mr in report.members:
            m = by_name[mr.name]
            if m.mach not in gusts:
                gusts[m.mach] = dryden(m.mach, data=data, **self.kw)
            out.append(rms_response(m.sys, report.design.controller_for(m.mach), turbulence=gusts[m.mach], data=data))
        return TurbulenceResult(tuple(out))

    def _res(self, report):
        return report.results.get(self.name)

    def summary(self, report) -> dict:
        r = self._res(report)
        if r is None:
            return {c.key: float("nan") for c in self.columns}
        rate, _ = r.worst(lambda x: x.rms["wing_rate"])
        (defl, i) = r.worst(lambda x: x.worst_deflection[0])
        station = r.members[i].worst_deflection[1]
        ol = (
            max(x.open_loop_deflections.max() for x in r.members if x.stable)
            if any(x.stable for x in r.members)
            else float("nan")
        )
        return {
            "rms_wing_rate_deg_s": math.degrees(rate),
            "rms_deflection_in": defl,
            "rms_deflection_station_in": station,
            "rms_deflection_ratio": defl / ol if ol and math.isfinite(defl) else float("inf"),
        }

    def findings(self, report) -> list:
        r = self._res(report)
        if r is None:
            return []
        bad = [
            (mr.name, x.residual)
            for mr, x in zip(report.members, r.members)
            if x.stable and not x.residual <= _RESIDUAL_LIMIT
        ]
        if not bad:
            return []
        name, res = max(bad, key=lambda t: t[1])
        return [
            Finding(
                self.name,
                WARN,
                f"turbulence RMS inaccurate on {len(bad)}/{len(report.members)} "
                f"(Lyapunov residual {res:.1e} on {name})",
                requirement="lyapunov_residual",
                member=name,
                value=res,
                limit=_RESIDUAL_LIMIT,
                sense="<=",
            )
        ]
