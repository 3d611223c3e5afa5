"""What a design is judged against: margin requirements, actuator limits, and the findings a judgement makes.

Below synthesis and validation (both read it: the tuner tunes to the same thresholds the judge holds).

Defaults follow MIL-F-9490D (Flight Control Systems -- Design, Installation
and Test of Piloted Aircraft, General Specification For, 1975, Sec. 3.1.3.6,
Table III) for a vehicle of this class: 6 dB / 45 deg at the rigid-body
crossings, 8 dB of gain stabilization or 60 deg of phase stabilization for a
structural mode.
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass, fields
from enum import Enum

from robust_hsv.errors import InputError

__all__ = ["Requirements", "Limits", "Finding", "SENSES", "FAIL", "WARN", "Level", "Verdict", "elastic_mode_rule"]

FAIL = "fail"  # the design does not stabilize every member
WARN = "warn"  # stable, but a requirement is not met


#: How a finding's value is held to its limit: '>=' a margin (at least the limit), '<=' a peak (at most).
SENSES = (">=", "<=")


@dataclass(frozen=True)
class Finding:
    """One requirement a design misses, as a record: what, where, the number and its limit; ``text`` a verdict clause.

    Attributes
    ----------
    metric : str
        The metric that found it (``Metric.name``).
    severity : {FAIL, WARN}
    text : str
        The clause of the verdict, made from the fields below (printed as is; nothing parses it).
    requirement : str
        A short stable id of the requirement missed ('gain_margin', 'elastic_stabilization',
        'robust_structural', ...); default: the metric's name.
    design : str or None
        The design's name (the report fills it in when the metric leaves it out).
    member : str or None
        The member the number comes from (e.g. 'M6 a0=-1'), the worst one when several miss;
        None for a design-level number.
    mode : str or None
        The mode or root branch concerned, named as pole labels are ('elastic 2', 'pitch', 'controller');
        None when it does not apply.
    value, limit : float
        The number found (unrounded, as the metric computed it) and the requirement's threshold, in
        ``units``; nan when the finding has no number.
    units : str
        'dB', 'deg', 'deg/s', '1/s', ... ('' for a dimensionless number).
    sense : {'>=', '<='}
        The requirement is ``value >= limit`` (a margin) or ``value <= limit`` (a peak).
    """

    metric: str
    severity: str
    text: str
    requirement: str = ""
    design: str | None = None
    member: str | None = None
    mode: str | None = None
    value: float = math.nan
    limit: float = math.nan
    units: str = ""
    sense: str = ">="

    def __post_init__(self):
        if self.severity not in (FAIL, WARN):
            raise InputError(f"Finding.severity must be {FAIL!r} or {WARN!r}, got {self.severity!r}")
        if self.sense not in SENSES:
            raise InputError(f"Finding.sense must be one of {SENSES}, got {self.sense!r}")
        for k in ("value", "limit"):
            v = getattr(self, k)
            if isinstance(v, bool) or not isinstance(v, numbers.Real):
                raise InputError(f"Finding.{k} must be a number (nan for none), got {v!r}")
            object.__setattr__(self, k, float(v))
        if not self.requirement:
            object.__setattr__(self, "requirement", self.metric)

    @property
    def shortfall(self) -> float:
        """How far past its limit the value is, relative to the limit: (limit - value) / |limit| for a '>='
        requirement, (value - limit) / |limit| for a '<=' one; inf past a zero limit, nan without a number."""
        past = self.limit - self.value if self.sense == ">=" else self.value - self.limit
        if math.isnan(past):
            return math.nan
        if self.limit == 0:
            return math.inf if past > 0 else 0.0
        return past / abs(self.limit)


class Level(str, Enum):
    """A verdict's level: every requirement met, stable but short of one, or not stable on every member."""

    PASS = "PASS"
    WARN = "WARN"
    FAIL = "FAIL"


@dataclass(frozen=True)
class Verdict:
    """A design's verdict as data: its level, the findings behind it (worst first), what it passed.

    ``str()`` is the one-line verdict the reports print ('PASS: ...', 'WARN: stable on all members, but
    ...', 'FAIL: ...'); nothing reads that text back.
    """

    level: Level
    findings: tuple = ()
    passed_checks: tuple = ()

    @classmethod
    def of(cls, findings, passed_checks=()) -> Verdict:
        fs = tuple(findings)
        level = Level.FAIL if any(f.severity == FAIL for f in fs) else Level.WARN if fs else Level.PASS
        return cls(level, fs, tuple(p for p in passed_checks if p) if level is Level.PASS else ())

    @property
    def passed(self) -> bool:
        return self.level is Level.PASS

    def __str__(self) -> str:
        if self.level is Level.FAIL:
            return "FAIL: " + "; ".join(f.text for f in self.findings)
        if self.level is Level.WARN:
            return "WARN: stable on all members, but " + "; ".join(f.text for f in self.findings)
        return "PASS: " + ", ".join(self.passed_checks)


def _positive(obj, names, *, allow_none=()):
    for k in names:
        v = getattr(obj, k)
        if v is None and k in allow_none:
            continue
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v < 0:
            raise InputError(f"{type(obj).__name__}.{k} must be a non-negative number, got {v!r}")


@dataclass(frozen=True)
class Requirements:
    """Margin and robustness requirements (MIL-F-9490D style); every threshold is a parameter.

    Attributes
    ----------
    rigid_gain_margin_db, rigid_phase_margin_deg : float
        Every crossing outside the structural-mode bands (the rigid-body
        crossings, the one at zero frequency, any between or above the modes,
        such as at the actuator's 270 rad/s resonance): |gain margin| >= 6 dB
        at each crossing of the negative real axis, |phase margin| >= 45 deg at
        each gain crossing. Crossings of the negative real axis inside the band
        of a phase-stabilized mode are held to the same gain margin (a 6 dB
        gain change must not destabilize that mode either).
    elastic_gain_stabilization_db : float
        A mode is gain-stabilized when |L| stays at or below -8 dB across its
        band (so every crossing of the negative real axis there has >= 8 dB,
        whatever the phase).
    elastic_phase_margin_deg : float
        A mode is phase-stabilized when |L| crosses 0 dB in its band and every
        such crossing has |phase margin| >= 60 deg. A mode whose |L| stays
        above 0 dB across its band is inside the loop's bandwidth and is held to
        the rigid-body gain margin at its crossings of the negative real axis.
        A mode that is none of these (its |L| peaks between -8 and 0 dB) fails,
        with the number that failed.
    elastic_band : float
        Half-width of a mode's band, relative: (1 +- 0.15) omega_j. A crossing
        inside two bands belongs to the nearer mode.
    exact_gain_margin_db, exact_phase_margin_deg : float
        The cross-check from closed-loop eigenvalues: the loop gain may rise
        and fall by 6 dB, and the loop phase rotate by 45 deg, on every member
        without a root crossing the imaginary axis.
    disk_gain_margin_db : float or None
        Minimum balanced disk margin, expressed as its gain margin (dB);
        default 3 dB, i.e. alpha >= 0.35, simultaneous +-3 dB and +-20 deg.
        The disk margin is more conservative than the classical ones (gain and
        phase change together); MIL-F-9490D has no disk requirement, so this
        one is ours: about half the classical gain margin in dB, the common
        reading of "6 dB / 45 deg" as a disk of +-6 dB is 0.67 and no design
        here meets it. None: reported, not judged.
    elastic_damping_ratio : float or None
        The least closed-loop elastic damping over every member and mode must be at least this times the open
        loop's least (1: the loop may not take damping from the structure, compared unrounded). None:
        reported, not judged.
    robust_margin : float
        The proven robust stability margin over the alpha0 spread (exact: one parameter) must be at least
        this.
    structural_margin : float
        The proven structural robust margin (1 / a mu upper bound certified over every frequency) must be at
        least this: the loop stays stable with every elastic mode's frequency and damping 20 % beyond the
        structural set below, together with the alpha0 spread 20 % wider.
    delay_margin_s : float or None
        A pure delay of this many seconds added anywhere in the loop must not destabilize any member (the
        smallest lag-to-frequency ratio over every gain crossing); 50 ms: a flight computer's frame and its
        sensor filtering with room. None: reported, not judged.
    structural_frequency_pct, structural_damping_pct : float or None
        The structural-mode uncertainty of the robust margin: every elastic
        mode's frequency +-10 % and damping +-50 % (with the alpha0 spread
        of the member's Mach number, all at once). None leaves it out.
    """

    rigid_gain_margin_db: float = 6.0
    rigid_phase_margin_deg: float = 45.0
    elastic_gain_stabilization_db: float = 8.0
    elastic_phase_margin_deg: float = 60.0
    elastic_band: float = 0.15
    exact_gain_margin_db: float = 6.0
    exact_phase_margin_deg: float = 45.0
    disk_gain_margin_db: float | None = 3.0
    elastic_damping_ratio: float | None = 1.0
    robust_margin: float = 1.0
    structural_margin: float = 1.2
    delay_margin_s: float | None = 0.05
    structural_frequency_pct: float | None = 10.0
    structural_damping_pct: float | None = 50.0

    def __post_init__(self):
        _positive(
            self,
            [f.name for f in fields(self)],
            allow_none=(
                "disk_gain_margin_db",
                "delay_margin_s",
                "elastic_damping_ratio",
                "structural_frequency_pct",
                "structural_damping_pct",
            ),
        )
        if not 0 < self.elastic_band < 1:
            raise InputError(f"Requirements.elastic_band must be in (0, 1), got {self.elastic_band!r}")
        for k in ("structural_frequency_pct", "structural_damping_pct"):
            v = getattr(self, k)
            if v is not None and not 0 < v < 100:
                raise InputError(f"Requirements.{k} must be a percentage in (0, 100) or None, got {v!r}")


def elastic_mode_rule(
    peak_db: float,
    phase_margins_deg,
    gain_margins_db,
    *,
    gain_stabilization_db: float,
    phase_margin_deg: float,
    gain_margin_db: float,
) -> tuple:
    """How a loop treats one elastic mode, by the crossings in its band: the rule the judge and the tuner share.

    - ``'gain'``: |L| peaks at or below ``-gain_stabilization_db`` across the band;
    - ``'phase'``: |L| crosses 0 dB in the band, every such crossing has ``|phase margin| >= phase_margin_deg``
      and every crossing of the negative real axis there ``|gain margin| >= gain_margin_db``;
    - ``'bandwidth'``: no 0 dB crossing and |L| above 0 dB (the mode is inside the loop's bandwidth), with
      every gain margin in the band ``>= gain_margin_db``;
    - ``'insufficient'``: none of these.

    Parameters
    ----------
    peak_db : float
        Peak |L| over the band (dB).
    phase_margins_deg, gain_margins_db : sequences of float
        |PM| of the gain crossings and |GM| of the negative-real-axis crossings inside the band.
    gain_stabilization_db, phase_margin_deg, gain_margin_db : float
        The thresholds (Requirements' ``elastic_gain_stabilization_db``, ``elastic_phase_margin_deg``,
        ``rigid_gain_margin_db``, or a tuner's targets).

    Returns
    -------
    how : str
    shortfall : float
        The better option's normalized shortfall, ``(required - achieved) / required`` (<= 0 exactly when the
        mode is gain-, phase- or bandwidth-stabilized; a met gain margin counts as -1 at best).
    short_of : str
        Where ``how`` is 'insufficient', the test that failed: 'bandwidth_gm' (inside the bandwidth, a gain
        margin short), 'gain_peak' (no 0 dB crossing and the peak above the gain-stabilization level),
        'phase_pm' or 'phase_gm' (phase-stabilized, a phase or gain margin short); else ''.
    """
    pms, gms = list(phase_margins_deg), list(gain_margins_db)
    s_gain = (peak_db + gain_stabilization_db) / gain_stabilization_db
    s_gm = max([(gain_margin_db - g) / gain_margin_db for g in gms], default=-1.0)
    s_pm = max([(phase_margin_deg - p) / phase_margin_deg for p in pms], default=-1.0)
    if pms:
        s_other = max(s_pm, s_gm)
    elif peak_db > 0:
        s_other = s_gm
    else:
        s_other = math.inf
    shortfall = min(s_gain, s_other)
    if s_gain <= 0:
        return "gain", shortfall, ""
    if s_other <= 0:
        return ("phase" if pms else "bandwidth"), shortfall, ""
    if not pms:
        return "insufficient", shortfall, ("bandwidth_gm" if peak_db > 0 else "gain_peak")
    return "insufficient", shortfall, ("phase_pm" if s_pm > 0 else "phase_gm")


@dataclass(frozen=True)
class Limits:
    """Actuator limits and the disturbance used to exercise them.

    Attributes
    ----------
    max_deflection_deg, max_rate_deg_s : float
        Wing deflection (a2) and rate (a3) limits.
    disturbance : {'moment', 'attitude'}
        'moment' (default): a step pitching moment equal to the whole-vehicle
        aerodynamic moment of ``disturbance_deg`` of angle of attack
        (M_alpha x 1 deg, i.e. A[thetaddot, theta] x 1 deg on the thetaddot
        row). 'attitude': the vehicle starts ``disturbance_deg`` nose up with
        everything else at rest -- for a static state feedback this puts
        K_theta x 1 deg on the command at t = 0, and the first-order actuator
        stage turns that into a rate of about 30.6 K_theta deg/s.
    disturbance_deg, t_final_s, dt_s : float
    """

    max_deflection_deg: float = 30.0
    max_rate_deg_s: float = 100.0
    disturbance: str = "moment"
    disturbance_deg: float = 1.0
    t_final_s: float = 10.0
    dt_s: float = 2e-3

    def __post_init__(self):
        if self.disturbance not in ("moment", "attitude"):
            raise InputError(f"disturbance must be 'moment' or 'attitude', got {self.disturbance!r}")
        for k in ("max_deflection_deg", "max_rate_deg_s", "disturbance_deg", "t_final_s", "dt_s"):
            v = getattr(self, k)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v <= 0:
                raise InputError(f"limit {k} must be a positive number, got {v!r}")
