"""Loop margins judged: every crossing against the rigid-body or structural-mode rule, and the exact margins.

The loop is broken at the actuator command (``L = -K G``, negative-feedback
convention). :mod:`robust_hsv.analysis.margins` finds every crossing and the
exact eigenvalue margins; this module judges them (MIL-F-9490D style, the
thresholds in :class:`~robust_hsv.validation.Requirements`):

- a crossing outside every structural band (the rigid-body crossings, the
  zero-frequency one, any between or above the modes): 6 dB / 45 deg;
- a structural mode j (band (1 +- 0.15) omega_j): gain-stabilized if |L|
  stays at or below -8 dB across the band; else phase-stabilized if |L|
  crosses 0 dB in the band and every such crossing has 60 deg, and every
  crossing of the negative real axis in the band has the rigid-body 6 dB;
  else, if |L| stays above 0 dB across the whole band (the mode is inside the
  loop's bandwidth, as for a full-state gain crossing over above the modes),
  every crossing of the negative real axis in the band must have the
  rigid-body 6 dB; anything else fails, with the number that failed (a
  mode whose |L| peaks between -8 and 0 dB is neither);
- the disk margin (balanced) against its requirement;
- the exact margins (loop gain rise and reduction, loop phase rotation, from
  closed-loop eigenvalues) against 6 dB / 45 deg, and against the crossings:
  the two computations must agree (else the verdict says so).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from robust_hsv.analysis.margins import (
    BrokenLoop,
    crossings,
    delay_margin,
    disk_margin,
    exact_margins,
    frequency_grid,
    peak_gain,
)
from robust_hsv.validation.metric import Column, Metric
from robust_hsv.model.modes import RootLabel
from robust_hsv.requirements import WARN, Finding, Requirements, elastic_mode_rule

__all__ = ["ModeStabilization", "MarginDisagreement", "LoopMargins", "judge_loop", "MarginsMetric", "loop_grid"]

_AGREE_DB, _AGREE_DEG = 0.05, 0.1  # how closely the crossings and the eigenvalues must agree


@dataclass(frozen=True)
class ModeStabilization:
    """How the loop treats one structural mode.

    Attributes
    ----------
    mode : int
    band : (float, float)
        rad/s.
    peak_db, peak_w : float
        Largest |L| in the band (dB) and where (rad/s).
    how : {'gain', 'phase', 'bandwidth', 'insufficient'}
        'bandwidth': |L| stays above 0 dB across the band (the mode is inside
        the loop's bandwidth, no gain crossing there), and every crossing of
        the negative real axis in the band has the rigid-body gain margin.
    min_phase_margin_deg : float
        Smallest |phase margin| of the gain crossings in the band (inf: none).
    min_gain_margin_db : float
        Smallest |gain margin| of the crossings of the negative real axis in the band (inf: none).
    why : str
        For 'insufficient', the number that failed, in words.
    failed_value, failed_limit : float
        For 'insufficient', that number and its threshold (nan otherwise), in ``failed_units``.
    failed_units : str
    failed_sense : {'>=', '<='}
        The rule is ``failed_value >= failed_limit`` (a margin) or ``<=`` (the band's peak gain).
    """

    mode: int
    band: tuple
    peak_db: float
    peak_w: float
    how: str
    min_phase_margin_deg: float
    min_gain_margin_db: float
    why: str = ""
    failed_value: float = math.nan
    failed_limit: float = math.nan
    failed_units: str = ""
    failed_sense: str = ">="


@dataclass(frozen=True)
class MarginDisagreement:
    """Where the crossings and the exact (eigenvalue) margins of one loop differ by more than ``tol``."""

    what: str  # 'gain rise', 'gain reduction' or 'phase rotation'
    exact: float
    crossings: float
    tol: float
    units: str

    @property
    def text(self) -> str:
        return (
            f"margin check disagrees: exact {self.what} {self.exact:.2f} {self.units}, crossings "
            f"{self.crossings:.2f} {self.units} (a crossing the frequency search missed; please report)"
        )


@dataclass(frozen=True)
class LoopMargins:
    """Every crossing of one member's loop, judged, with the disk, delay and exact margins.

    Attributes
    ----------
    crossings : tuple of Crossing
    rigid_gain_margin_db, rigid_gain_margin_w, rigid_phase_margin_deg, rigid_phase_margin_w : float
        Smallest |margin| over the crossings outside every structural band
        (inf and nan when there is none), and where.
    modes : tuple of ModeStabilization
    disk : DiskMargin
    delay_margin_s, delay_w : float
    exact : ExactMargins or None
        None when the closed loop is unstable (margins do not apply).
    exact_roots : dict
        'gain_up', 'gain_down', 'phase' -> label of the root that crosses at that edge.
    failures : tuple of str
    disagreements : tuple of MarginDisagreement
        Where the crossings and the exact margins differ (each is also one of ``failures``).
    """

    crossings: tuple
    rigid_gain_margin_db: float
    rigid_gain_margin_w: float
    rigid_phase_margin_deg: float
    rigid_phase_margin_w: float
    modes: tuple
    disk: object
    delay_margin_s: float
    delay_w: float
    exact: object
    exact_roots: dict = field(default_factory=dict)
    failures: tuple = ()
    disagreements: tuple = ()

    @property
    def meets(self) -> bool:
        return not self.failures

    @property
    def gain_crossings(self) -> tuple:
        """(w rad/s, phase margin deg) of every gain crossing."""
        return tuple((c.w, c.phase_margin_deg) for c in self.crossings if c.kind == "gain")

    @property
    def phase_crossings(self) -> tuple:
        """(w rad/s, gain margin dB) of every crossing of the negative real axis (w = 0 included)."""
        return tuple((c.w, c.gain_margin_db) for c in self.crossings if c.kind == "phase")

    @property
    def crossing_gain_up_db(self) -> float:
        """The nearest crossing of the negative real axis with |L| < 1 (what the exact gain rise must equal)."""
        return min((g for _, g in self.phase_crossings if g > 0), default=math.inf)

    @property
    def crossing_gain_down_db(self) -> float:
        return max((g for _, g in self.phase_crossings if g < 0), default=-math.inf)

    @property
    def crossing_phase_deg(self) -> float:
        return min((abs(p) for _, p in self.gain_crossings), default=math.inf)

    @property
    def disk_margin(self) -> float:
        return self.disk.alpha

    @property
    def disk_gain_margin_db(self) -> float:
        return self.disk.gain_margin_db

    @property
    def disk_phase_margin_deg(self) -> float:
        return self.disk.phase_margin_deg

    @property
    def exact_gain_margin_db(self) -> float:
        return self.exact.gain_margin_db if self.exact is not None else float("nan")

    @property
    def exact_phase_margin_deg(self) -> float:
        return self.exact.phase_margin_deg if self.exact is not None else float("nan")

    @property
    def exact_gain_rise_db(self) -> float:
        """The loop gain rise (dB, positive) that first drives the loop unstable (nan when unstable, inf: none)."""
        return abs(self.exact.gain_up.value) if self.exact is not None else float("nan")

    @property
    def exact_gain_reduction_db(self) -> float:
        """The loop gain reduction (dB, positive) that first drives the loop unstable (nan when unstable, inf: none)."""
        return abs(self.exact.gain_down.value) if self.exact is not None else float("nan")


def loop_grid(loop: BrokenLoop, ol_elastic=(), band: float = 0.15) -> np.ndarray:
    """The loop's frequency grid with every structural band sampled densely (161 points each)."""
    extra = [p.freq_rad_s * np.linspace(1 - band - 0.05, 1 + band + 0.05, 161) for p in ol_elastic]
    return frequency_grid(loop, extra=extra)


def _bands(ol_elastic, req):
    return [
        (p.mode, p.freq_rad_s, (1 - req.elastic_band) * p.freq_rad_s, (1 + req.elastic_band) * p.freq_rad_s)
        for p in ol_elastic
    ]


def _band_of(w, bands):
    """The mode whose band holds w (the nearest in log frequency when two bands overlap), or None."""
    inside = (
        [(abs(math.log(w / w0)), j) for j, w0, lo, hi in bands if lo <= w <= hi] if w > 0 and math.isfinite(w) else []
    )
    return min(inside)[1] if inside else None


def judge_loop(
    loop: BrokenLoop,
    *,
    ol_elastic=(),
    req: Requirements = Requirements(),
    stable: bool = True,
    grid=None,
    values=None,
    exact: bool = True,
    label_root=None,
) -> LoopMargins:
    """Find and judge every crossing of a loop; with ``exact``, the exact margins too.

    Parameters
    ----------
    loop : BrokenLoop
    ol_elastic : sequence of Pole
        The open-loop elastic poles (their ``mode`` and ``freq_rad_s`` set the bands).
    req : Requirements
    stable : bool
        Whether the closed loop is stable (margins of an unstable loop are reported but do not apply).
    grid, values : ndarray, optional
        The frequency grid and ``loop(grid)`` (default :func:`loop_grid`).
    exact : bool
        Compute the exact margins from eigenvalues (needs a stable loop).
    label_root : callable(c, root_index) -> str, optional
        Names the closed-loop root that crosses at an exact-margin edge (validation
        labels it by continuation); default: its frequency.

    Returns
    -------
    LoopMargins
    """
    w = loop_grid(loop, ol_elastic, req.elastic_band) if grid is None else np.asarray(grid)
    L = loop(w) if values is None else values
    cr = crossings(loop, w, values=L)
    bands = _bands(ol_elastic, req)
    where = [_band_of(c.w, bands) for c in cr]
    rigid = [c for c, b in zip(cr, where) if b is None]
    rgm = min(((abs(c.gain_margin_db), c.w) for c in rigid if c.kind == "phase"), default=(math.inf, math.nan))
    rpm = min(((abs(c.phase_margin_deg), c.w) for c in rigid if c.kind == "gain"), default=(math.inf, math.nan))
    failures = []
    if not stable:
        failures.append("closed loop unstable: margins do not apply")
    if rgm[0] < req.rigid_gain_margin_db:
        failures.append(f"rigid-body gain margin {rgm[0]:.1f} dB at {_w(rgm[1])} < {req.rigid_gain_margin_db:g} dB")
    if rpm[0] < req.rigid_phase_margin_deg:
        failures.append(
            f"rigid-body phase margin {rpm[0]:.0f} deg at {_w(rpm[1])} < {req.rigid_phase_margin_deg:g} deg"
        )
    modes = []
    for j, _w0, lo, hi in bands:
        mine = [c for c, b in zip(cr, where) if b == j]
        pk, pw = peak_gain(loop, lo, hi, w, L)
        pms = [abs(c.phase_margin_deg) for c in mine if c.kind == "gain"]
        gms = [(abs(c.gain_margin_db), c.w) for c in mine if c.kind == "phase"]
        min_pm = min(pms, default=math.inf)
        min_gm = min(gms, default=(math.inf, math.nan))
        why, failed = "", (math.nan, math.nan, "", ">=")
        how, _, short_of = elastic_mode_rule(
            pk,
            pms,
            [g for g, _ in gms],
            gain_stabilization_db=req.elastic_gain_stabilization_db,
            phase_margin_deg=req.elastic_phase_margin_deg,
            gain_margin_db=req.rigid_gain_margin_db,
        )
        if short_of == "bandwidth_gm":
            # |L| > 1 across the whole band (a continuous |L| that reached 0 dB would cross it): the mode lies
            # inside the loop's bandwidth, held to the rigid-body gain margin at its crossings of the real axis
            why = (
                f"inside the loop bandwidth (|L| > 0 dB across the band) but a {min_gm[0]:.1f} dB gain change "
                f"reaches -1 at {_w(min_gm[1])} (< {req.rigid_gain_margin_db:g} dB)"
            )
            failed = (min_gm[0], req.rigid_gain_margin_db, "dB", ">=")
        elif short_of == "gain_peak":
            gm_txt = f", a {min_gm[0]:.1f} dB gain rise reaches -1 at {_w(min_gm[1])}" if gms else ""
            why = (
                f"|L| peaks at {pk:.1f} dB at {_w(pw)} (gain stabilization needs <= "
                f"-{req.elastic_gain_stabilization_db:g} dB) with no 0 dB crossing to phase-stabilize it{gm_txt}"
            )
            failed = (pk, -req.elastic_gain_stabilization_db, "dB", "<=")
        elif short_of == "phase_pm":
            why = (
                f"phase-stabilized with {min_pm:.0f} deg < {req.elastic_phase_margin_deg:g} deg "
                f"(|L| peaks at {pk:.1f} dB)"
            )
            failed = (min_pm, req.elastic_phase_margin_deg, "deg", ">=")
        elif short_of == "phase_gm":
            why = (
                f"phase-stabilized ({min_pm:.0f} deg) but a {min_gm[0]:.1f} dB gain change reaches -1 at "
                f"{_w(min_gm[1])} (< {req.rigid_gain_margin_db:g} dB)"
            )
            failed = (min_gm[0], req.rigid_gain_margin_db, "dB", ">=")
        if why:
            failures.append(f"elastic mode {j}: {why}")
        modes.append(ModeStabilization(j, (lo, hi), pk, pw, how, min_pm, min_gm[0], why, *failed))
    dm = disk_margin(loop, w, L)
    if req.disk_gain_margin_db is not None and dm.gain_margin_db < req.disk_gain_margin_db:
        failures.append(
            f"disk margin {dm.gain_margin_db:.1f} dB / {dm.phase_margin_deg:.0f} deg (alpha {dm.alpha:.2f}) "
            f"at {_w(dm.w)} < {req.disk_gain_margin_db:g} dB"
        )
    delay, delay_w = delay_margin([c for c in cr if c.kind == "gain"])
    ex, roots, disagree = None, {}, ()
    if exact and stable:
        ex = exact_margins(loop)
        name = label_root or (lambda c, k, s: RootLabel(f"the root at {s.real:.3g}{s.imag:+.4g}j rad/s"))
        for key, e in (("gain_up", ex.gain_up), ("gain_down", ex.gain_down), ("phase", ex.phase)):
            if e.found:
                roots[key] = name(e.c, e.root_index, e.root)
        lm = LoopMargins(cr, rgm[0], rgm[1], rpm[0], rpm[1], tuple(modes), dm, delay, delay_w, ex, roots)
        for what, val, req_v, unit, key in (
            ("rise", ex.gain_up.value, req.exact_gain_margin_db, "dB", "gain_up"),
            ("reduction", -ex.gain_down.value, req.exact_gain_margin_db, "dB", "gain_down"),
            ("phase rotation", ex.phase.value, req.exact_phase_margin_deg, "deg", "phase"),
        ):
            if val < req_v:
                noun = "gain " + what if unit == "dB" else "loop " + what
                failures.append(
                    f"exact: a {noun} of {val:.1f} {unit} destabilizes {roots.get(key, '?')} (< {req_v:g} {unit})"
                )
        disagree = _disagreements(lm)
        failures += [d.text for d in disagree]
    return LoopMargins(
        cr, rgm[0], rgm[1], rpm[0], rpm[1], tuple(modes), dm, delay, delay_w, ex, roots, tuple(failures), disagree
    )


def _disagreements(m: LoopMargins) -> tuple:
    """The crossings and the eigenvalues must give the same margins (Nyquist): where they do not."""
    out = []
    ex = m.exact
    for what, a, b, tol, unit in (
        ("gain rise", ex.gain_up.value, m.crossing_gain_up_db, _AGREE_DB, "dB"),
        ("gain reduction", ex.gain_down.value, m.crossing_gain_down_db, _AGREE_DB, "dB"),
        ("phase rotation", ex.phase.value, m.crossing_phase_deg, _AGREE_DEG, "deg"),
    ):
        if (math.isinf(a) and math.isinf(b)) or abs(a - b) <= tol:
            continue
        out.append(MarginDisagreement(what, a, b, tol, unit))
    return tuple(out)


def _w(w) -> str:
    if w == 0:
        return "0 rad/s (zero frequency)"
    if not math.isfinite(w):
        return "infinite frequency" if w > 0 else "?"
    return f"{w:.3g} rad/s ({w / (2 * math.pi):.3g} Hz)"


class MarginsMetric(Metric):
    """Every crossing of the loop broken at the actuator command, judged; disk, delay and exact margins."""

    name = "margins"
    columns = (
        Column("gain_margin_db", "crossing GM (dB)", "{:.1f}"),
        Column("phase_margin_deg", "crossing PM (deg)", "{:.0f}"),
        Column("exact_gain_margin_db", "exact GM (dB)", "{:.1f}"),
        Column("exact_phase_margin_deg", "exact PM (deg)", "{:.0f}"),
        Column("exact_limited_by", "exact limited by", "{}"),
        Column("disk_margin", "disk alpha", "{:.2f}"),
        Column("delay_margin_s", "delay (ms)", "{:.0f}"),
        Column("modes_not_stabilized", "modes short", "{}"),
    )

    def __init__(self, exact: bool = True):
        self.exact = exact

    def member(self, ctx) -> LoopMargins:
        return judge_loop(
            ctx.loop,
            ol_elastic=ctx.open_loop.elastic,
            req=ctx.requirements or Requirements(),
            stable=ctx.stable,
            grid=ctx.w,
            values=ctx.L,
            exact=self.exact,
            label_root=ctx.label_root,
        )

    def _stable(self, report):
        return [m for m in report.members if m.stable]

    @staticmethod
    def _short(members, attr: str, lim: float):
        """The members whose margin ``attr`` is below ``lim``, and the worst of them (None if none)."""
        bad = [m for m in members if getattr(m.margins, attr) < lim]
        return bad, (min(bad, key=lambda m: getattr(m.margins, attr)) if bad else None)

    def findings(self, report) -> list:
        req, n = report.requirements, len(report.members)
        st = self._stable(report)
        out = []
        for attr, at_attr, lim, what, unit, rid in (
            (
                "rigid_gain_margin_db",
                "rigid_gain_margin_w",
                req.rigid_gain_margin_db,
                "rigid-body GM",
                "dB",
                "gain_margin",
            ),
            (
                "rigid_phase_margin_deg",
                "rigid_phase_margin_w",
                req.rigid_phase_margin_deg,
                "rigid-body PM",
                "deg",
                "phase_margin",
            ),
        ):
            bad, wst = self._short(st, attr, lim)
            if bad:
                v, at = getattr(wst.margins, attr), getattr(wst.margins, at_attr)
                out.append(
                    Finding(
                        self.name,
                        WARN,
                        f"{what} < {lim:g} {unit} on {len(bad)}/{n} (worst {v:.1f} {unit} at {_w(at)}, {wst.name})",
                        requirement=rid,
                        member=wst.name,
                        value=v,
                        limit=lim,
                        units=unit,
                    )
                )
        weak = {}
        for m in st:
            for s in m.margins.modes:
                if s.how == "insufficient":
                    weak.setdefault(s.mode, []).append((m, s))
        for j, lst in sorted(weak.items()):
            m, s = lst[0]
            out.append(
                Finding(
                    self.name,
                    WARN,
                    f"elastic mode {j} neither gain- nor phase-stabilized on {len(lst)}/{n} (e.g. {m.name}: {s.why})",
                    requirement="elastic_stabilization",
                    member=m.name,
                    mode=f"elastic {j}",
                    value=s.failed_value,
                    limit=s.failed_limit,
                    units=s.failed_units,
                    sense=s.failed_sense,
                )
            )
        if req.disk_gain_margin_db is not None:
            bad, wst = self._short(st, "disk_gain_margin_db", req.disk_gain_margin_db)
            if bad:
                d = wst.margins.disk
                out.append(
                    Finding(
                        self.name,
                        WARN,
                        f"disk margin < {req.disk_gain_margin_db:g} dB on {len(bad)}/{n} "
                        f"(worst {d.gain_margin_db:.1f} dB / {d.phase_margin_deg:.0f} deg at {_w(d.w)}, "
                        f"{wst.name})",
                        requirement="disk_margin",
                        member=wst.name,
                        value=d.gain_margin_db,
                        limit=req.disk_gain_margin_db,
                        units="dB",
                    )
                )
        if req.delay_margin_s is not None:
            bad, wst = self._short(st, "delay_margin_s", req.delay_margin_s)
            if bad:
                v = wst.margins.delay_margin_s
                out.append(
                    Finding(
                        self.name,
                        WARN,
                        f"delay margin < {1e3 * req.delay_margin_s:g} ms on {len(bad)}/{n} "
                        f"(worst {1e3 * v:.1f} ms at the gain crossing at {_w(wst.margins.delay_w)}, "
                        f"{wst.name})",
                        requirement="delay_margin",
                        member=wst.name,
                        value=1e3 * v,
                        limit=1e3 * req.delay_margin_s,
                        units="ms",
                    )
                )
        for key, what, lim, unit in (
            ("gain_up", "gain rise", req.exact_gain_margin_db, "dB"),
            ("gain_down", "gain reduction", req.exact_gain_margin_db, "dB"),
            ("phase", "loop phase rotation", req.exact_phase_margin_deg, "deg"),
        ):
            vals = [(abs(getattr(m.margins.exact, key).value), m) for m in st if m.margins.exact is not None]
            bad = [(v, m) for v, m in vals if v < lim]
            if bad:
                v, m = min(bad, key=lambda t: t[0])
                root = m.margins.exact_roots.get(key)
                out.append(
                    Finding(
                        self.name,
                        WARN,
                        f"exact: a {what} of {v:.1f} {unit} destabilizes "
                        f"{root if root is not None else '?'} on {m.name} (< {lim:g} {unit}; "
                        f"{len(bad)}/{n} short)",
                        requirement=f"exact_{key}",
                        member=m.name,
                        mode=root.label if root is not None else None,
                        value=v,
                        limit=lim,
                        units=unit,
                    )
                )
        dis = [(m, d) for m in st for d in m.margins.disagreements]
        if dis:
            m, d = dis[0]
            out.append(
                Finding(
                    self.name,
                    WARN,
                    f"{d.text} on {m.name}",
                    requirement="margin_agreement",
                    member=m.name,
                    value=abs(d.exact - d.crossings),
                    limit=d.tol,
                    units=d.units,
                    sense="<=",
                )
            )
        return out

    def summary(self, report) -> dict:
        st = self._stable(report)
        worst = report.worst_margin  # the smallest over the stable members (nan when none)
        short = sorted({s.mode for m in st for s in m.margins.modes if s.how == "insufficient"})
        # the edge that comes first, in units of its requirement: which root (mode) sets the exact margins
        edges = [
            (abs(getattr(m.margins.exact, k).value) / lim, m, k)
            for m in st
            if m.margins.exact is not None
            for k, lim in (
                ("gain_up", report.requirements.exact_gain_margin_db or 1.0),
                ("gain_down", report.requirements.exact_gain_margin_db or 1.0),
                ("phase", report.requirements.exact_phase_margin_deg or 1.0),
            )
            if k in m.margins.exact_roots
        ]
        first = min(edges, key=lambda t: t[0], default=None)
        limited = (
            "-" if first is None else f"{first[1].margins.exact_roots[first[2]].label} ({first[2].replace('_', ' ')})"
        )
        return {
            "gain_margin_db": worst("rigid_gain_margin_db"),
            "phase_margin_deg": worst("rigid_phase_margin_deg"),
            "exact_gain_margin_db": worst("exact_gain_margin_db"),
            "exact_phase_margin_deg": worst("exact_phase_margin_deg"),
            "disk_margin": worst("disk_margin"),
            "delay_margin_s": worst("delay_margin_s"),
            "modes_not_stabilized": " ".join(map(str, short)) if short else "-",
            "exact_limited_by": limited,
        }

    def passed(self, report) -> str:
        s = self.summary(report)
        gm = f"{s['gain_margin_db']:.1f} dB" if math.isfinite(s["gain_margin_db"]) else "none"
        pm = f"{s['phase_margin_deg']:.0f} deg" if math.isfinite(s["phase_margin_deg"]) else "none"
        note = " (no crossing outside the elastic-mode bands)" if "none" in (gm, pm) else ""
        return (
            f"rigid GM {gm} / PM {pm}{note}, exact {s['exact_gain_margin_db']:.2f} dB / "
            f"{s['exact_phase_margin_deg']:.1f} deg, delay {1e3 * s['delay_margin_s']:.0f} ms"
        )
