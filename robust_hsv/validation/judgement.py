"""A design's judgement: the ValidationReport (every member's results by metric, design-level results),
its findings and its verdict."""

from __future__ import annotations

from dataclasses import dataclass, field, replace

from robust_hsv.requirements import FAIL, Limits, Requirements, Verdict

__all__ = ["ElasticModeResult", "MemberResult", "ValidationReport", "BASE_COLUMNS"]


@dataclass(frozen=True)
class ElasticModeResult:
    """One elastic mode, open and closed loop, and how the loop treats it ('gain', 'phase', 'insufficient',
    'unstable')."""

    mode: int
    ol_hz: float
    ol_damping: float
    cl_hz: float
    cl_damping: float
    peak_loop_gain_db: float
    stabilization: str

    @property
    def damping_change(self) -> float:
        return self.cl_damping - self.ol_damping


@dataclass(frozen=True)
class MemberResult:
    """A design on one member's full model: ``results`` maps each metric's name to what it found there."""

    name: str
    mach: float
    alpha0: float
    stable: bool
    spectral_abscissa: float
    poles: object  # ModeTable of the closed loop
    open_loop: object  # ModeTable of the plant
    results: dict = field(default_factory=dict, repr=False)
    loop: dict = field(default_factory=dict, repr=False)  # w (rad/s), L (complex): the broken loop

    def _get(self, metric, attr, default=float("nan")):
        r = self.results.get(metric)
        return getattr(r, attr) if r is not None else default

    # the default metrics' results, by their usual names
    @property
    def margins(self):
        return self.results.get("margins")

    @property
    def peak_deflection_deg(self) -> float:
        return self._get("actuator", "peak_deflection_deg")

    @property
    def peak_rate_deg_s(self) -> float:
        return self._get("actuator", "peak_rate_deg_s")

    @property
    def within_limits(self) -> bool:
        return self._get("actuator", "within_limits", True)

    @property
    def response(self) -> dict:
        return self._get("actuator", "response", {})

    @property
    def elastic(self) -> tuple:
        """Each elastic mode open and closed loop, with its stabilization (from the modes and margins metrics)."""
        modes = self.results.get("modes")
        if modes is None:
            return ()
        stab = {s.mode: s for s in self.margins.modes} if self.margins is not None else {}
        out = []
        for e in modes.elastic:
            s = stab.get(e.mode)
            how = "unstable" if e.cl_s.real >= 0 else (s.how if s is not None else "n/a")
            out.append(
                ElasticModeResult(
                    e.mode,
                    e.ol_hz,
                    e.ol_damping,
                    e.cl_hz,
                    e.cl_damping,
                    s.peak_db if s is not None else float("nan"),
                    how,
                )
            )
        return tuple(out)

    @property
    def min_elastic_damping(self) -> float:
        return min(e.cl_damping for e in self.elastic)

    @property
    def ol_min_elastic_damping(self) -> float:
        return min(e.ol_damping for e in self.elastic)

    @property
    def pitch_poles(self) -> tuple:
        return self.poles.of_kind("pitch")

    @property
    def worst_pitch_real(self) -> float:
        return max(p.s.real for p in self.pitch_poles)


#: Columns every comparison has, before the metrics' own.
BASE_COLUMNS = (
    ("design", "design", "{}"),
    ("method", "method", "{}"),
    ("feeds_back", "feeds back", "{}"),
    ("status", "status", "{}"),
)


@dataclass(frozen=True)
class ValidationReport:
    """Every member's results, the design-level results (``results``: metric name -> result) and the verdict."""

    design: object
    members: tuple
    limits: Limits
    requirements: Requirements
    metrics: tuple = ()
    results: dict = field(default_factory=dict)

    def members_at(self, mach) -> list:
        return [m for m in self.members if m.mach == mach]

    # ---------------------------------------------------------------- the default metrics, by their usual names
    @property
    def robust(self) -> dict:
        """Mach -> RobustMargin over the alpha0 spread ({} when not computed)."""
        r = self.results.get("robust")
        return r.alpha0 if r is not None else {}

    @property
    def structural(self) -> dict:
        """Mach -> RobustMargin over the structural-mode uncertainty with the alpha0 spread ({} when not computed)."""
        r = self.results.get("robust")
        return r.structural if r is not None else {}

    @property
    def stable_all(self) -> bool:
        return all(m.stable for m in self.members)

    @property
    def worst_abscissa(self) -> float:
        return max(m.spectral_abscissa for m in self.members)

    @property
    def worst_pitch_real(self) -> float:
        return max(m.worst_pitch_real for m in self.members)

    @property
    def min_elastic_damping(self) -> float:
        return min(m.min_elastic_damping for m in self.members)

    @property
    def ol_min_elastic_damping(self) -> float:
        return min(m.ol_min_elastic_damping for m in self.members)

    def worst_margin(self, attr: str) -> float:
        """The smallest ``LoopMargins.<attr>`` over the stable members (nan when none is stable)."""
        vals = [getattr(m.margins, attr) for m in self.members if m.margins is not None and m.stable]
        return min(vals) if vals else float("nan")

    @property
    def gain_margin_db(self) -> float:
        return self.worst_margin("rigid_gain_margin_db")

    @property
    def phase_margin_deg(self) -> float:
        return self.worst_margin("rigid_phase_margin_deg")

    @property
    def exact_gain_margin_db(self) -> float:
        return self.worst_margin("exact_gain_margin_db")

    @property
    def exact_phase_margin_deg(self) -> float:
        return self.worst_margin("exact_phase_margin_deg")

    @property
    def disk_margin(self) -> float:
        return self.worst_margin("disk_margin")

    @property
    def delay_margin_s(self) -> float:
        return self.worst_margin("delay_margin_s")

    @property
    def peak_deflection_deg(self) -> float:
        return max(m.peak_deflection_deg for m in self.members)

    @property
    def peak_rate_deg_s(self) -> float:
        return max(m.peak_rate_deg_s for m in self.members)

    @property
    def robust_lower(self) -> float:
        return min((r.lower for r in self.robust.values()), default=float("nan"))

    @property
    def robust_upper(self) -> float:
        return min((r.upper for r in self.robust.values()), default=float("nan"))

    # ---------------------------------------------------------------- judgement
    def findings(self) -> list:
        """Every metric's findings (:class:`~robust_hsv.requirements.Finding`), FAIL first, each naming this design."""
        name = getattr(self.design, "name", None)
        out = [f if f.design is not None else replace(f, design=name) for mt in self.metrics for f in mt.findings(self)]
        return sorted(out, key=lambda f: f.severity != FAIL)

    def failures(self) -> list:
        """The findings' texts, worst first."""
        return [f.text for f in self.findings()]

    @property
    def notes(self) -> list:
        """What the verdict does not judge but a reader should know (labels that are a convention somewhere)."""
        amb = [m for m in self.members if m.results.get("modes") is not None and m.results["modes"].ambiguous]
        if not amb:
            return []
        elastic = [m.name for m in amb if not m.results["modes"].elastic_decided]
        kinds = sorted({" / ".join(a.groups) for m in amb for a in m.results["modes"].ambiguous})
        txt = (
            f"pole labels by continuation are a convention where {', '.join(kinds)} branches meet "
            f"({len(amb)}/{len(self.members)} members); "
        )
        txt += f"elastic labels undecided on {', '.join(elastic)}" if elastic else "every elastic label is decided"
        return [txt]

    def summary(self) -> dict:
        """Every metric's column values (worst case over the members)."""
        out = {}
        for mt in self.metrics:
            out.update(mt.summary(self))
        return out

    @property
    def judgement(self) -> Verdict:
        """The verdict as data (:class:`~robust_hsv.requirements.Verdict`): level, findings, checks passed."""
        fs = self.findings()
        return Verdict.of(fs, [] if fs else [mt.passed(self) for mt in self.metrics])

    @property
    def verdict(self) -> str:
        """'PASS: ...', 'WARN: stable on all members, but ...' or 'FAIL: ...' in one line (``str(judgement)``)."""
        return str(self.judgement)

    @property
    def passed(self) -> bool:
        return self.judgement.passed

    def columns(self) -> tuple:
        """(key, header, fmt) of the comparison table: the base columns, then each metric's."""
        return BASE_COLUMNS + tuple((c.key, c.header, c.fmt) for mt in self.metrics for c in mt.columns)
