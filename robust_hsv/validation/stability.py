"""Stability and modes: the spectral abscissa, the pitch poles, and each elastic mode open and closed loop."""

from __future__ import annotations

from dataclasses import dataclass

from robust_hsv.validation.metric import Column, Metric
from robust_hsv.requirements import FAIL, WARN, Finding

__all__ = ["ElasticMode", "ModesResult", "StabilityMetric"]


@dataclass(frozen=True)
class ElasticMode:
    """One elastic mode of one member: open loop, and closed loop (its own branch, by continuation)."""

    mode: int
    ol_hz: float
    ol_damping: float
    cl_hz: float
    cl_damping: float
    cl_s: complex


@dataclass(frozen=True)
class ModesResult:
    """Stability of one member's closed loop and its labelled modes.

    ``ambiguous``: where branches of different labels met in the continuation
    and nothing told them apart (see :class:`robust_hsv.model.modes.ModeTable`);
    ``elastic_decided`` is False when an elastic label is among them.
    """

    stable: bool
    abscissa: float
    worst_pitch_real: float
    elastic: tuple
    ambiguous: tuple

    @property
    def elastic_decided(self) -> bool:
        return not any(a.elastic for a in self.ambiguous)


class StabilityMetric(Metric):
    """Closed-loop stability on the full model of every member, and the elastic modes' frequency and damping."""

    name = "modes"
    columns = (
        Column("stable_all", "stable all", "{}"),
        Column("worst_abscissa", "worst Re (1/s)", "{:.3g}"),
        Column("worst_pitch_real", "worst pitch Re (1/s)", "{:.3g}"),
        Column("min_elastic_damping", "min elastic zeta (%)", "{:.2f}"),
        Column("elastic_damping_change", "zeta change (%)", "{:+.2f}"),
    )

    def member(self, ctx) -> ModesResult:
        cl, ol = ctx.closed_loop, ctx.open_loop
        elastic = []
        for po in ol.elastic:
            pc = cl.elastic_mode(po.mode)
            elastic.append(ElasticMode(po.mode, po.freq_hz, po.damping, pc.freq_hz, pc.damping, pc.s))
        pitch = cl.of_kind("pitch")
        worst_pitch = max((p.s.real for p in pitch), default=float("nan"))
        return ModesResult(ctx.stable, ctx.abscissa, worst_pitch, tuple(elastic), tuple(cl.ambiguous))

    def findings(self, report) -> list:
        ms = report.members
        unstable = [m.name for m in ms if not m.stable]
        out = []
        if unstable:
            worst = max((m for m in ms if not m.stable), key=lambda m: m.spectral_abscissa)
            out.append(
                Finding(
                    self.name,
                    FAIL,
                    f"unstable on {len(unstable)}/{len(ms)} ({', '.join(unstable[:3])}"
                    f"{', ...' if len(unstable) > 3 else ''})",
                    requirement="stability",
                    member=worst.name,
                    value=worst.spectral_abscissa,
                    limit=0.0,
                    units="1/s",
                    sense="<=",
                )
            )
        ratio = report.requirements.elastic_damping_ratio
        if ratio is not None and not unstable:
            cl = min(((e.cl_damping, m, e) for m in ms for e in m.results[self.name].elastic), key=lambda t: t[0])
            ol = min(e.ol_damping for m in ms for e in m.results[self.name].elastic)
            if cl[0] < ratio * ol:
                lim = ratio * ol
                out.append(
                    Finding(
                        self.name,
                        WARN,
                        f"least elastic damping {100 * cl[0]:.4f} % < "
                        f"{100 * lim:.4f} % ({ratio:g} x the open loop's least; elastic "
                        f"mode {cl[2].mode} on {cl[1].name})",
                        requirement="elastic_damping",
                        member=cl[1].name,
                        mode=f"elastic {cl[2].mode}",
                        value=100 * cl[0],
                        limit=100 * lim,
                        units="%",
                    )
                )
        return out

    def summary(self, report) -> dict:
        ms = report.members
        cl = min(e.cl_damping for m in ms for e in m.results[self.name].elastic)
        ol = min(e.ol_damping for m in ms for e in m.results[self.name].elastic)
        return {
            "stable_all": all(m.stable for m in ms),
            "worst_abscissa": max(m.spectral_abscissa for m in ms),
            "worst_pitch_real": max(m.results[self.name].worst_pitch_real for m in ms),
            "min_elastic_damping": 100 * cl,
            "ol_min_elastic_damping": 100 * ol,
            "elastic_damping_change": 100 * (cl - ol),
        }

    def passed(self, report) -> str:
        s = self.summary(report)
        return (
            f"stable on all {len(report.members)}, least elastic damping {s['min_elastic_damping']:.4f} % "
            f"(open loop {s['ol_min_elastic_damping']:.4f} %)"
        )
