"""Fixed-structure multi-model tuning (``method = "tuned"``): one controller of named structure for every member.

The controller (SISO output ``delta_cmd``) is fed by pitch attitude and rate
gyros at one fuselage station, or at two stations blended, and optionally by
the normal accelerometer at the (last) station and the wing position
transducer (``k_az``, ``k_wing``)::

    theta_b = (1 - b_theta) theta_x1 + b_theta theta_x2        (same for q with b_q)
    e       = k (k_theta theta_b + k_q q_b + k_i integral(theta_b) + k_az az_x + k_wing wing_pos)
    delta_cmd = F_1(s) F_2(s) ... F_n(s) S(s) e

with stages ``F_i`` of four kinds (every one unit gain at zero frequency):

- ``lead_lag``: ``(s/zero + 1) / (s/pole + 1)`` (lead if zero < pole; a lag or a
  low-frequency boost if zero > pole);
- ``rolloff``: ``freq^2 / (s^2 + 2 damping freq s + freq^2)``;
- ``notch``: ``(s^2 + 2 depth width freq s + freq^2) / (s^2 + 2 width freq s + freq^2)``
  (depth 0: a full notch, 1: no notch);
- ``biquad``: ``(s^2/zf^2 + 2 zd s/zf + 1) / (s^2/pf^2 + 2 pd s/pf + 1)``;

and ``S(s)`` the declared sensor and computation model, fixed during tuning:
a second-order sensor ``(2 pi f)^2 / (s^2 + 2 zeta (2 pi f) s + (2 pi f)^2)``
common to every measured signal (an LTI filter common to all channels
commutes with the blend, so applying it once after the blend is exact), and
a pure delay as a Pade approximation. They are part of the controller the
design returns (states named ``sensor_*`` and ``delay_*``), so validation
sees them.

Every tunable value is named (``k_theta``, ``b_q``, ``stage2.freq`` ...) and
declared ``[start, lower, upper]``; a single number fixes it. Frequencies
(rad/s) and dampings are searched on a log scale, gains and blend weights on a
linear one.

What is minimized is the worst case, over every member and every requirement
of :class:`~robust_hsv.validation.Requirements` (the same thresholds the
validation applies; the spec's ``targets`` may override them for tuning), of
the normalized shortfall ``(required - achieved) / required`` (negative
when met, so the optimizer then widens the smallest margin):

- closed-loop poles (eigenvalues of the stacked closed loops): every pole
  stable with damping at least ``min_damping`` (default: the open-loop
  minimum elastic damping of the members);
- every crossing outside the elastic bands: ``rigid_gain_margin_db`` /
  ``rigid_phase_margin_deg``;
- every elastic mode: gain-stabilized (peak ``|L|`` in its band), or
  phase-stabilized (phase margin of its gain crossings and gain margin of its
  real-axis crossings), or inside the bandwidth -- the better of the options,
  the rule of :func:`robust_hsv.validation.margins.judge_loop`;
- the exact margins: every crossing at least ``exact_gain_margin_db`` /
  ``exact_phase_margin_deg``, and (eigenvalues again) the loop scaled by
  +-exact_gain_margin_db and rotated by +-exact_phase_margin_deg still stable --
  so a margin the frequency grid might miss still counts.

The loop ``L = -K G`` is evaluated from each member's plant frequency response,
computed once on a grid that reaches two decades below the slowest plant pole
and is dense across every elastic band; the controller's own response is a
product of its stages. The optimizer (``optimizer``): by default SLSQP on the
epigraph of the worst case (minimize t subject to every shortfall <= t;
forward-difference gradients), from the spec's start and ``starts - 1`` seeded
random starts; or Nelder-Mead on the worst shortfall; or differential
evolution then SLSQP. Measured on the 14-parameter reference structure
(``designs/tuned_blend.toml``, NOTES.md): 10 SLSQP starts reached a worst
shortfall of 0.28 in 132 s, differential evolution with 20,000 evaluations
0.33 in 175 s, Nelder-Mead 1.3 after 12,000. The result is then validated
like any other design. Deterministic for a given seed.

This is what MATLAB's ``systune`` does with soft goals (worst case over a
model array, nonsmooth local optimization from several starts); the
differences: the goals here are the validation's own margin rule rather than
loop-shape or sigma goals, and the gradients are finite differences (systune
uses nonsmooth gradient-based bundle steps). A hinfstruct-style goal on a
closed-loop channel (``hinf``: the peak of ``w |T(jw)|`` from a disturbance at
the actuator command to any plant output, or the input sensitivity) joins
the worst case; it is evaluated on the same grid and checked after tuning
against the exact H-infinity norm (measured: the grid peak within 0.01 % of
ab13dd's norm on the tests' cases).
"""

from __future__ import annotations

import copy
import dataclasses
import math
import time
from dataclasses import dataclass, field

import control as ct
import numpy as np
import scipy.optimize

from ..errors import InputError
from ..sensors import sensor_names
from .common import SynthesisInputError, check_common_fields, is_positive_number, pick_members
from .design import Design, DesignModelInfo, Status
from .registry import register_method

__all__ = ["TunedSpec", "TuningProblem", "Parameter", "design_tuned", "STAGE_KINDS", "controller_from_values",
           "StationSweep", "station_sweep"]

#: stage kind -> its parameter names, in order
STAGE_KINDS = {
    "lead_lag": ("zero", "pole"),
    "rolloff": ("freq", "damping"),
    "notch": ("freq", "width", "depth"),
    "biquad": ("zero_freq", "zero_damping", "pole_freq", "pole_damping"),
}
_LOG_STAGE = {"zero", "pole", "freq", "damping", "width", "zero_freq", "zero_damping", "pole_freq", "pole_damping"}
_GAINS = ("k", "k_theta", "k_q", "k_i", "b_theta", "b_q", "k_az", "k_wing")
_TARGETS = ("rigid_gain_margin_db", "rigid_phase_margin_deg", "elastic_gain_stabilization_db",
            "elastic_phase_margin_deg", "elastic_band", "exact_gain_margin_db", "exact_phase_margin_deg",
            "min_damping", "delay_margin_s")
_FLAGS = ("exact_up", "exact_down", "exact_lead", "exact_lag")
_OPTIMIZERS = ("slsqp", "nelder-mead", "differential_evolution")


@dataclass(frozen=True)
class Parameter:
    """One named controller parameter: its start value and bounds (fixed when ``lo == hi``)."""

    name: str
    start: float
    lo: float
    hi: float
    log: bool = False

    @property
    def fixed(self) -> bool:
        return self.lo == self.hi


def _parameter(name, v, *, log: bool, where: str) -> Parameter:
    def num(x):
        if isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(x):
            raise SynthesisInputError(f"{where}: {name} must be a number or [start, lower, upper], got {v!r}")
        return float(x)

    if isinstance(v, (list, tuple)):
        if len(v) != 3:
            raise SynthesisInputError(f"{where}: {name} must be a number or [start, lower, upper], got {v!r}")
        s, lo, hi = (num(x) for x in v)
    else:
        s = lo = hi = num(v)
    if not lo <= s <= hi:
        raise SynthesisInputError(f"{where}: {name} = {list(v) if isinstance(v, (list, tuple)) else v!r} needs "
                                  "lower <= start <= upper")
    if log and lo <= 0:
        raise SynthesisInputError(f"{where}: {name} is a frequency or damping (searched on a log scale); its lower "
                                  f"bound must be > 0, got {lo!r}")
    return Parameter(name, s, lo, hi, log)


@dataclass(frozen=True)
class TunedSpec:
    """What a fixed-structure multi-model tuning asks for.

    Attributes
    ----------
    name : str
    stations : tuple of float
        One station, or two to blend (in from the nose).
    gains : dict
        ``k`` (an overall loop gain, default 1), ``k_theta`` (rad/rad), ``k_q`` (rad per rad/s), ``k_i`` (1/s; 0 or absent: no integral state),
        ``b_theta``, ``b_q`` (blend weights of the second station, 0..1; two stations only), ``k_az``
        (rad per in/s^2: the normal accelerometer at the last station, ``az_x<station>``) and ``k_wing``
        (rad/rad: the wing position transducer, ``wing_pos``) -- each of the last two adds its signal to the
        controller's inputs. Each a number (fixed) or ``[start, lower, upper]``.
    stages : tuple of dict
        Each ``{"kind": <one of STAGE_KINDS>, <parameter>: number or [start, lower, upper], ...}``; rad/s.
    sensor : dict
        Fixed models in the controller: ``bandwidth_hz`` and ``damping`` (a second-order sensor on every
        signal), or per kind of signal ``gyro`` (theta, q), ``accel`` (az) and ``wing`` (wing_pos), each a
        table ``{bandwidth_hz, damping}`` (a kind not named is ideal); ``delay_s`` and ``pade_order``
        (default 2), a computation delay on the command. Empty: ideal sensors, no delay.
    members : tuple of (mach, alpha0), optional
        The design set; default every member given.
    targets : dict
        Overrides of the requirement thresholds for tuning (keys: the ``Requirements`` margin fields,
        ``min_damping``, a fraction, and ``delay_margin_s``: the smallest added loop delay that destabilizes,
        from every gain crossing, not judged unless given); validation still judges with its own requirements.
    starts, seed : int
        Local searches: the start values plus ``starts - 1`` random starts drawn with ``seed``.
    max_evaluations : int
        Objective evaluations per start.
    schedule : {'none', 'mach'}
        'mach': the structure is tuned separately on each Mach number's members, and the design flies the
        controller of its flight condition's Mach number (``Design.schedule``); validated as one design.
    mach_starts : dict
        With ``schedule = 'mach'``: start values per Mach number, ``{"10": {"k_theta": 9.4, ...}}``
        (parameters not named start from their declared start); each must lie within its bounds.
    hinf : tuple of dict
        hinfstruct-style channel goals, each ``{"to": signal, "max": gamma, "weight": w (default 1),
        "band_rad_s": [lo, hi] (optional)}``: the peak over frequency (in the band) of ``w |T(jw)|``, with T
        the closed-loop transfer from a disturbance added at the actuator command (``d_cmd``, rad; the loop's
        break point) to ``signal`` -- a plant output (``delta_47`` in, ``theta_x735`` rad, ``wing_rate``...)
        or ``delta_cmd`` itself (then T is the input sensitivity, and ``max`` bounds M_s) -- must be at most
        ``gamma`` on every member. Tuned on the grid (shortfall ``(peak - gamma)/gamma``, keyed ``hinf1``,
        ``hinf2`` ...); the design's diagnostics give the grid peak and, without a band, the exact H-infinity
        norm of the worst member (slycot ab13dd) as the check.
    optimizer : {'slsqp', 'nelder-mead', 'differential_evolution'}
        'slsqp' (default): the worst case as an epigraph (minimize t with every shortfall <= t), SQP steps
        with finite-difference gradients; 'nelder-mead': derivative-free on the worst shortfall; with
        'differential_evolution' a global search (seeded), then one SLSQP polish.
    """

    name: str = "tuned"
    stations: tuple = (735.0,)
    gains: dict = field(default_factory=lambda: {"k_theta": [-10.0, -60.0, 0.0], "k_q": [-3.0, -20.0, 0.0]})
    stages: tuple = ()
    sensor: dict = field(default_factory=dict)
    members: tuple | None = None
    targets: dict = field(default_factory=dict)
    starts: int = 1
    seed: int = 0
    max_evaluations: int = 2000
    optimizer: str = "slsqp"
    schedule: str = "none"
    mach_starts: dict = field(default_factory=dict)
    hinf: tuple = ()

    def __post_init__(self):
        check_common_fields(self)
        where = f"tuned spec {self.name!r}"
        st = self.stations
        if not isinstance(st, (list, tuple)) or len(st) not in (1, 2) or not all(
                isinstance(x, (int, float)) and not isinstance(x, bool) for x in st):
            raise SynthesisInputError(f"{where}: stations must be one or two numbers (in), got {st!r}")
        if len(st) == 2 and st[0] == st[1]:
            raise SynthesisInputError(f"{where}: the two stations are the same ({st[0]!r})")
        object.__setattr__(self, "stations", tuple(float(x) for x in st))
        if not isinstance(self.gains, dict):
            raise SynthesisInputError(f"{where}: gains must be a table, got {self.gains!r}")
        bad = [k for k in self.gains if k not in _GAINS]
        if bad:
            raise SynthesisInputError(f"{where}: unknown gain(s) {bad}; allowed: {list(_GAINS)}")
        if len(self.stations) == 1 and any(k in self.gains for k in ("b_theta", "b_q")):
            raise SynthesisInputError(f"{where}: blend weights b_theta/b_q need two stations")
        if not isinstance(self.stages, (list, tuple)) or not all(isinstance(s, dict) for s in self.stages):
            raise SynthesisInputError(f"{where}: stages must be a list of tables, got {self.stages!r}")
        for i, s in enumerate(self.stages, 1):
            kind = s.get("kind")
            if kind not in STAGE_KINDS:
                raise SynthesisInputError(f"{where}: stage {i} kind must be one of {list(STAGE_KINDS)}, got {kind!r}")
            want = set(STAGE_KINDS[kind])
            got = set(s) - {"kind"}
            if got != want:
                raise SynthesisInputError(f"{where}: stage {i} ({kind}) takes {sorted(want)}, got {sorted(got)}")
        object.__setattr__(self, "stages", tuple(dict(s) for s in self.stages))
        _check_sensor(self.sensor, where)
        if not isinstance(self.targets, dict) or set(self.targets) - set(_TARGETS):
            raise SynthesisInputError(f"{where}: targets takes {list(_TARGETS)}, got {self.targets!r}")
        for k, v in self.targets.items():
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not v > 0 or not math.isfinite(v):
                raise SynthesisInputError(f"{where}: targets.{k} must be a positive number, got {v!r}")
        for k, lo in (("starts", 1), ("max_evaluations", 10)):
            v = getattr(self, k)
            if isinstance(v, bool) or not isinstance(v, int) or v < lo:
                raise SynthesisInputError(f"{where}: {k} must be an integer >= {lo}, got {v!r}")
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            raise SynthesisInputError(f"{where}: seed must be a non-negative integer, got {self.seed!r}")
        if self.schedule not in ("none", "mach"):
            raise SynthesisInputError(f"{where}: schedule must be 'none' (one controller) or 'mach' (one per Mach "
                                      f"number, same structure), got {self.schedule!r}")
        if self.optimizer not in _OPTIMIZERS:
            raise SynthesisInputError(f"{where}: optimizer must be one of {list(_OPTIMIZERS)}, got {self.optimizer!r}")
        if not isinstance(self.hinf, (list, tuple)):
            raise SynthesisInputError(f"{where}: hinf must be a list of tables {{to, max, weight, band_rad_s}}")
        goals = []
        for i, g in enumerate(self.hinf, 1):
            band = g.get("band_rad_s") if isinstance(g, dict) else None
            ok = (isinstance(g, dict) and set(g) <= {"to", "max", "weight", "band_rad_s"}
                  and isinstance(g.get("to"), str) and g["to"] and is_positive_number(g.get("max"))
                  and is_positive_number(g.get("weight", 1.0))
                  and (band is None or (isinstance(band, (list, tuple)) and len(band) == 2
                                        and all(map(is_positive_number, band))
                                        and band[0] < band[1])))
            if not ok:
                raise SynthesisInputError(f"{where}: hinf goal {i} must be {{to = signal, max = positive number, "
                                          f"weight = positive number (optional), band_rad_s = [lo, hi] "
                                          f"(optional)}}, got {g!r}")
            goals.append(dict(g))
        object.__setattr__(self, "hinf", tuple(goals))
        ps = {p.name: p for p in self.parameters()}  # every value checked now, before any solver runs
        if not isinstance(self.mach_starts, dict):
            raise SynthesisInputError(f"{where}: mach_starts must be a table {{mach: {{parameter: start}}}}")
        if self.mach_starts and self.schedule != "mach":
            raise SynthesisInputError(f"{where}: mach_starts needs schedule = 'mach'")
        for mach, table in self.mach_starts.items():
            try:
                float(mach)
            except (TypeError, ValueError):
                raise SynthesisInputError(f"{where}: mach_starts key {mach!r} is not a Mach number") from None
            if not isinstance(table, dict):
                raise SynthesisInputError(f"{where}: mach_starts.{mach} must be a table {{parameter: start}}")
            for k, v in table.items():
                if k not in ps:
                    raise SynthesisInputError(f"{where}: mach_starts.{mach} names {k!r}, not a parameter "
                                              f"({sorted(ps)})")
                if isinstance(v, bool) or not isinstance(v, (int, float)) or not ps[k].lo <= v <= ps[k].hi:
                    raise SynthesisInputError(f"{where}: mach_starts.{mach}.{k} = {v!r} must be a number within "
                                              f"[{ps[k].lo:g}, {ps[k].hi:g}]")

    def parameters(self) -> tuple:
        """Every named parameter, tunable or fixed, in a fixed order."""
        where = f"tuned spec {self.name!r}"
        ps = [_parameter(k, self.gains[k], log=False, where=where) for k in _GAINS if k in self.gains]
        for p in ps:
            if p.name.startswith("b_") and not (0 <= p.lo and p.hi <= 1):
                raise SynthesisInputError(f"{where}: blend weight {p.name} must lie in [0, 1]")
        for i, s in enumerate(self.stages, 1):
            for k in STAGE_KINDS[s["kind"]]:
                p = _parameter(f"stage{i}.{k}", s[k], log=k in _LOG_STAGE, where=where)
                if k == "depth" and p.hi > 1:
                    raise SynthesisInputError(f"{where}: {p.name} (notch depth) must be <= 1")
                ps.append(p)
        return tuple(ps)

    def signals(self) -> tuple:
        """The measured signal names, in the controller's input order: theta and q per station, then the
        accelerometer at the last station (with ``k_az``) and the wing position (with ``k_wing``)."""
        out = []
        for x in self.stations:
            th, q, _ = sensor_names(x)
            out += [th, q]
        if "k_az" in self.gains:
            out.append(sensor_names(self.stations[-1])[2])
        if "k_wing" in self.gains:
            out.append("wing_pos")
        return tuple(out)

    def sensor_stations(self) -> tuple:
        return self.stations

    def to_dict(self) -> dict:
        d = dataclasses.asdict(self)
        d["method"] = "tuned"
        return d


# ----------------------------------------------------------------------------- the controller

def _ss_stage(kind, v):
    """(A, B, C, D) of one unit-DC-gain stage."""
    if kind == "lead_lag":
        z, p = v["zero"], v["pole"]
        # (s/z + 1)/(s/p + 1) = p/z + (1 - p/z) p/(s + p)
        return np.array([[-p]]), np.array([[p]]), np.array([[1 - p / z]]), np.array([[p / z]])
    if kind == "rolloff":
        w, zt = v["freq"], v["damping"]
        num, den = (0.0, w * w), (2 * zt * w, w * w)
    elif kind == "notch":
        w, zp, dep = v["freq"], v["width"], v["depth"]
        num, den = (2 * dep * zp * w, w * w), (2 * zp * w, w * w)
        return _biquad(num, den, direct=1.0)
    else:
        zf, zd, pf, pd = v["zero_freq"], v["zero_damping"], v["pole_freq"], v["pole_damping"]
        g = (pf / zf) ** 2
        return _biquad((2 * zd * zf * g, pf * pf), (2 * pd * pf, pf * pf), direct=g)
    return _biquad(num, den, direct=0.0)


def _biquad(num, den, direct):
    """(direct s^2 + n1 s + n0)/(s^2 + d1 s + d0) in controllable canonical form."""
    n1, n0 = num
    d1, d0 = den
    A = np.array([[0.0, 1.0], [-d0, -d1]])
    B = np.array([[0.0], [1.0]])
    C = np.array([[n0 - direct * d0, n1 - direct * d1]])
    return A, B, C, np.array([[direct]])


def _series(blocks):
    """Series connection of SISO (A, B, C, D) blocks, first block first."""
    A = np.zeros((0, 0))
    B = np.zeros((0, 1))
    C = np.zeros((1, 0))
    D = np.ones((1, 1))
    for a, b, c, d in blocks:
        n, m = A.shape[0], a.shape[0]
        A = np.block([[A, np.zeros((n, m))], [b @ C, a]])
        B = np.vstack([B, b @ D])
        C = np.hstack([d @ C, c])
        D = d @ D
    return A, B, C, D


SENSOR_KINDS = ("gyro", "accel", "wing")


def _check_sensor(sensor, where):
    """The sensor table: one model for every signal, or one per kind, and an optional delay."""
    if not isinstance(sensor, dict) or set(sensor) - {"bandwidth_hz", "damping", "delay_s", "pade_order",
                                                      *SENSOR_KINDS}:
        raise SynthesisInputError(f"{where}: sensor takes bandwidth_hz, damping (every signal) or gyro / accel / "
                                  f"wing tables of them, and delay_s, pade_order; got {sensor!r}")
    tables = [("sensor", sensor)] + [(f"sensor.{k}", sensor[k]) for k in SENSOR_KINDS if k in sensor]
    if "bandwidth_hz" in sensor and len(tables) > 1:
        raise SynthesisInputError(f"{where}: sensor gives one model for every signal (bandwidth_hz) and per kind "
                                  f"({', '.join(k for k in SENSOR_KINDS if k in sensor)}): give one or the other")
    for name, t in tables:
        if not isinstance(t, dict) or (name != "sensor" and set(t) - {"bandwidth_hz", "damping"}):
            raise SynthesisInputError(f"{where}: {name} must be a table {{bandwidth_hz, damping}}, got {t!r}")
        if ("bandwidth_hz" in t) != ("damping" in t):
            raise SynthesisInputError(f"{where}: {name} needs both bandwidth_hz and damping")
        for k in ("bandwidth_hz", "damping", "delay_s"):
            v = t.get(k) if (name == "sensor" or k != "delay_s") else None
            if v is not None and (isinstance(v, bool) or not isinstance(v, (int, float)) or not v > 0
                                  or not math.isfinite(v)):
                raise SynthesisInputError(f"{where}: {name}.{k} must be a positive number, got {v!r}")
    po = sensor.get("pade_order", 2)
    if isinstance(po, bool) or not isinstance(po, int) or not 1 <= po <= 6:
        raise SynthesisInputError(f"{where}: sensor.pade_order must be an integer 1..6, got {po!r}")


def _kind(signal: str) -> str:
    return "wing" if signal == "wing_pos" else "accel" if signal.startswith("az_") else "gyro"


def _sensor_model(sensor: dict, kind: str):
    """(bandwidth_hz, damping) of one kind's second-order model, or None (ideal)."""
    t = sensor if "bandwidth_hz" in sensor else sensor.get(kind, {})
    return (t["bandwidth_hz"], t["damping"]) if "bandwidth_hz" in t else None


def _second_order(f_hz, zeta):
    w = 2 * math.pi * f_hz
    return _biquad((0.0, w * w), (2 * zeta * w, w * w), 0.0)


def _delay_blocks(sensor: dict):
    if not sensor.get("delay_s"):
        return [], []
    num, den = ct.pade(sensor["delay_s"], sensor.get("pade_order", 2))
    d = ct.ss(ct.tf(num, den))
    return [(d.A, d.B, d.C, d.D)], [f"delay_x{i + 1}" for i in range(d.nstates)]


def _sensor_response(sensor: dict, kind: str, s: np.ndarray) -> np.ndarray:
    r = np.ones_like(s)
    m = _sensor_model(sensor, kind)
    if m is not None:
        w = 2 * math.pi * m[0]
        r = r * w * w / (s * s + 2 * m[1] * w * s + w * w)
    return r


def _delay_response(sensor: dict, s: np.ndarray) -> np.ndarray:
    if not sensor.get("delay_s"):
        return np.ones_like(s)
    num, den = ct.pade(sensor["delay_s"], sensor.get("pade_order", 2))
    return np.polyval(num, s) / np.polyval(den, s)


def _stage_values(spec: TunedSpec, values: dict):
    return [(s["kind"], {k: values[f"stage{i}.{k}"] for k in STAGE_KINDS[s["kind"]]})
            for i, s in enumerate(spec.stages, 1)]


def _input_rows(spec: TunedSpec, v: dict):
    """(g, gi): proportional input row and the integral's input row over the measured signals."""
    if len(spec.stations) == 1:
        bt, bq = np.array([1.0, 0.0]), np.array([0.0, 1.0])
    else:
        b, c = v.get("b_theta", 0.0), v.get("b_q", 0.0)
        bt, bq = np.array([1 - b, 0.0, b, 0.0]), np.array([0.0, 1 - c, 0.0, c])
    extra = [name for name in ("k_az", "k_wing") if name in spec.gains]   # the inputs after the gyros
    bt, bq = np.append(bt, np.zeros(len(extra))), np.append(bq, np.zeros(len(extra)))
    g = v.get("k_theta", 0.0) * bt + v.get("k_q", 0.0) * bq
    for i, name in enumerate(extra):
        g[2 * len(spec.stations) + i] = v.get(name, 0.0)
    k = v.get("k", 1.0)
    return k * g, k * bt


def controller_matrices(spec: TunedSpec, values: dict):
    """(A, B, C, D, state names) of the controller from the measured signals to delta_cmd.

    Each kind of signal (gyros, accelerometer, wing position) goes through its own sensor model after its gains
    (the blend and the gains are static, so they commute with a model common to the kind); the integral acts on
    the gyro path; the paths are summed, then the computation delay and the stages."""
    g, gi = _input_rows(spec, values)
    ki = values.get("k_i", 0.0)
    sig = spec.signals()
    m = g.size
    kinds = [k for k in SENSOR_KINDS if any(_kind(x) == k for x in sig)]
    common = "bandwidth_hz" in spec.sensor
    blocks_A, blocks_B, blocks_C, blocks_D, names = [], [], [], [], []
    for kind in kinds:
        mask = np.array([_kind(x) == kind for x in sig], dtype=float)
        row = g * mask
        # a model common to every signal commutes with the sum: it is applied once, after it (below)
        model = None if common else _sensor_model(spec.sensor, kind)
        a, b, c, d = _second_order(*model) if model is not None else (np.zeros((0, 0)), np.zeros((0, 1)),
                                                                     np.zeros((1, 0)), np.ones((1, 1)))
        nm = [f"sensor_{kind}_x{j + 1}" for j in range(a.shape[0])]
        if kind == "gyro" and ki:
            # path input e_g = row y + ki xi, xi' = gi y (the integral of the blended attitude)
            a = np.block([[np.zeros((1, 1)), np.zeros((1, a.shape[0]))], [b * ki, a]])
            bb = np.vstack([gi[None], b @ row[None]])
            c = np.hstack([d * ki, c])
            dd = d @ row[None]
            nm = ["integral_theta"] + nm
        else:
            bb, dd = b @ row[None], d @ row[None]
        blocks_A.append(a), blocks_B.append(bb), blocks_C.append(c), blocks_D.append(dd)
        names += nm
    import scipy.linalg

    As = scipy.linalg.block_diag(*blocks_A) if blocks_A else np.zeros((0, 0))
    Bs = np.vstack(blocks_B) if blocks_B else np.zeros((0, m))
    Cs = np.hstack(blocks_C) if blocks_C else np.zeros((1, 0))
    Ds = np.sum(blocks_D, axis=0) if blocks_D else np.zeros((1, m))
    delay, delay_names = _delay_blocks(spec.sensor)
    if common:
        delay = [_second_order(spec.sensor["bandwidth_hz"], spec.sensor["damping"])] + delay
        delay_names = ["sensor_x1", "sensor_x2"] + delay_names
    stages = [_ss_stage(k, v) for k, v in _stage_values(spec, values)]
    Af, Bf, Cf, Df = _series(delay + stages)
    for i, (k, _) in enumerate(_stage_values(spec, values), 1):
        delay_names += [f"stage{i}_{k}_x{j + 1}" for j in range(2 if k != "lead_lag" else 1)]
    # series: sensor paths (m inputs -> 1) then the filter chain (1 -> 1)
    n1 = As.shape[0]
    A = np.block([[As, np.zeros((n1, Af.shape[0]))], [Bf @ Cs, Af]])
    B = np.vstack([Bs, Bf @ Ds])
    C = np.hstack([Df @ Cs, Cf])
    D = Df @ Ds
    return A, B.reshape(-1, m), C, D.reshape(1, m), names + delay_names


def controller_from_values(spec: TunedSpec, values: dict) -> ct.StateSpace:
    """The controller as a named ``control.StateSpace`` (inputs: the sensor signals; output ``delta_cmd``)."""
    A, B, C, D, names = controller_matrices(spec, values)
    kw = {"states": names} if A.shape[0] else {}
    return ct.ss(A, B, C, D, inputs=list(spec.signals()), outputs=["delta_cmd"], name=spec.name.replace("-", "_"),
                 **kw)


def _controller_response(spec: TunedSpec, values: dict, s: np.ndarray) -> np.ndarray:
    """K(s) for every s: shape (n_signals, len(s))."""
    g, gi = _input_rows(spec, values)
    ki = values.get("k_i", 0.0)
    f = _delay_response(spec.sensor, s)
    for kind, v in _stage_values(spec, values):
        if kind == "lead_lag":
            f = f * (s / v["zero"] + 1) / (s / v["pole"] + 1)
        elif kind == "rolloff":
            w, zt = v["freq"], v["damping"]
            f = f * w * w / (s * s + 2 * zt * w * s + w * w)
        elif kind == "notch":
            w, zp, dep = v["freq"], v["width"], v["depth"]
            f = f * (s * s + 2 * dep * zp * w * s + w * w) / (s * s + 2 * zp * w * s + w * w)
        else:
            zf, zd, pf, pd = v["zero_freq"], v["zero_damping"], v["pole_freq"], v["pole_damping"]
            f = f * (s * s / zf ** 2 + 2 * zd * s / zf + 1) / (s * s / pf ** 2 + 2 * pd * s / pf + 1)
    sens = np.array([_sensor_response(spec.sensor, _kind(x), s) for x in spec.signals()])
    rows = g[:, None] + (ki * gi[:, None] / s[None] if ki else 0.0)
    return rows * sens * f[None]


# ----------------------------------------------------------------------------- the problem

@dataclass
class _Member:
    name: str
    A: np.ndarray
    B: np.ndarray
    Cy: np.ndarray
    Dy: np.ndarray
    w: np.ndarray
    P: np.ndarray        # (n_signals, n_w): the measured signals' response to delta_cmd
    bands: list          # (mode, w0, lo, hi)
    band_of: np.ndarray  # per grid interval: the band index or -1
    H: list = field(default_factory=list)   # per hinf goal: the goal signal's response to delta_cmd on w


def _crossings(w, L):
    """Gain crossings (index, w, |PM| deg, lag to -1 deg) and negative-real-axis crossings (index, w, |GM| dB),
    by interpolation on the grid."""
    mag = np.abs(L)
    lm = np.log(np.maximum(mag, 1e-300))
    i = np.nonzero(np.sign(lm[:-1]) * np.sign(lm[1:]) < 0)[0]
    t = lm[i] / (lm[i] - lm[i + 1])
    Lc = L[i] + t * (L[i + 1] - L[i])
    pm = 180.0 - np.degrees(np.abs(np.angle(Lc)))
    lag = np.mod(np.degrees(np.angle(Lc)) + 180.0, 360.0)  # the phase lag a delay must add to reach -1
    gw = w[i] + t * (w[i + 1] - w[i])
    im = L.imag
    j = np.nonzero((np.sign(im[:-1]) * np.sign(im[1:]) < 0))[0]
    u = im[j] / (im[j] - im[j + 1])
    re = L.real[j] + u * (L.real[j + 1] - L.real[j])
    keep = re < 0
    j, u, re = j[keep], u[keep], re[keep]
    gm = np.abs(20 * np.log10(np.maximum(-re, 1e-300)))
    pw = w[j] + u * (w[j + 1] - w[j])
    # zero frequency: L(w_min) on the negative real axis
    if L.real[0] < 0 and abs(L.imag[0]) < 1e-3 * abs(L[0]):
        j = np.concatenate([[0], j])
        gm = np.concatenate([[abs(20 * math.log10(abs(L.real[0])))], gm])
        pw = np.concatenate([[0.0], pw])
    return (i, gw, pm, lag), (j, pw, gm)


class TuningProblem:
    """The tuning objective of a :class:`TunedSpec` over a set of members.

    ``evaluate(values)`` returns every normalized shortfall by member and requirement;
    ``objective(x)`` is the scalar the optimizer sees (x: the free parameters, scaled to [0, 1]).
    """

    def __init__(self, members, spec: TunedSpec, requirements=None, *, starts=None):
        from ..loops import measurement_matrices
        from ..modes import modal_basis
        from ..analysis.margins import BrokenLoop, frequency_grid
        from ..requirements import Requirements

        self.spec = spec
        self.params = tuple(dataclasses.replace(p, start=float(starts[p.name])) if starts and p.name in starts else p
                            for p in spec.parameters())
        self.free = [p for p in self.params if not p.fixed]
        req = requirements or Requirements()
        t = {f.name: getattr(req, f.name) for f in dataclasses.fields(req) if f.name in _TARGETS}
        t.update(spec.targets)
        self.targets = t
        self.members = []
        signals = list(spec.signals())
        ol_min = math.inf
        for m in members:
            try:
                Cy, Dy = measurement_matrices(m.sys, signals)
            except InputError as exc:
                raise SynthesisInputError(f"tuned spec {spec.name!r}: {exc}") from None
            ol = modal_basis(m.sys).table().elastic
            ol_min = min([ol_min] + [p.damping for p in ol])
            band = t["elastic_band"]
            bands = [(p.mode, p.freq_rad_s, (1 - band) * p.freq_rad_s, (1 + band) * p.freq_rad_s) for p in ol]
            loops = [BrokenLoop.from_matrices(m.A, m.B, Cy[k:k + 1], Dy[k:k + 1]) for k in range(len(signals))]
            extra = [np.linspace(lo * 0.95, hi * 1.05, 241) for _, _, lo, hi in bands]
            w = frequency_grid(loops[0], extra=extra, per_decade=60)
            w = w[w >= 1e-4 * min(1.0, w[0] * 1e4)]
            P = np.array([lp(w) for lp in loops])
            mid = np.sqrt(w[:-1] * w[1:])
            bo = np.full(mid.size, -1)
            best = np.full(mid.size, np.inf)
            for b, (_, w0, lo, hi) in enumerate(bands):
                inside = (mid >= lo) & (mid <= hi)
                d = np.abs(np.log(mid / w0))
                take = inside & (d < best)
                bo[take], best[take] = b, d[take]
            H = []
            for g in spec.hinf:
                if g["to"] == "delta_cmd":
                    H.append(np.ones(w.size, dtype=complex))
                    continue
                if g["to"] not in m.sys.output_index:
                    raise SynthesisInputError(f"tuned spec {spec.name!r}: hinf goal signal {g['to']!r} is not an "
                                              f"output of {m.name}; outputs: {list(m.sys.output_labels)}")
                k = m.sys.output_index[g["to"]]
                H.append(BrokenLoop.from_matrices(m.A, m.B, m.sys.C[k:k + 1], m.sys.D[k:k + 1])(w))
            self.members.append(_Member(m.name, m.A, m.B, Cy, Dy, w, P, bands, bo, H))
        if not self.members:
            raise SynthesisInputError(f"tuned spec {spec.name!r}: the design set is empty")
        self.targets.setdefault("min_damping", ol_min)  # default: the open-loop minimum elastic damping
        self._stacks = tuple(np.stack([getattr(m, k) for m in self.members]) for k in ("A", "B", "Cy", "Dy"))
        self.evaluations = 0
        self._cache = None

    # ------------------------------------------------------------------ parameters
    def values(self, x=None) -> dict:
        """Parameter name -> value; ``x`` the free parameters scaled to [0, 1] (default: the start)."""
        out = {p.name: p.start for p in self.params}
        if x is not None:
            for p, xi in zip(self.free, np.clip(np.asarray(x, dtype=float), 0.0, 1.0)):
                out[p.name] = (math.exp(math.log(p.lo) + xi * math.log(p.hi / p.lo)) if p.log
                               else p.lo + xi * (p.hi - p.lo))
        return out

    def x_of(self, values: dict) -> np.ndarray:
        out = []
        for p in self.free:
            v = values[p.name]
            out.append(math.log(v / p.lo) / math.log(p.hi / p.lo) if p.log else (v - p.lo) / (p.hi - p.lo))
        return np.array(out)

    # ------------------------------------------------------------------ evaluation
    def evaluate(self, values: dict, *, exact: bool = True) -> dict:
        """Every normalized shortfall ``(required - achieved)/required``, keyed ``(member, requirement)``.

        With ``exact`` (default), also the eigenvalue cross-check of the exact margins: the loop scaled by
        +-``exact_gain_margin_db`` and rotated by +-``exact_phase_margin_deg`` must stay stable
        (``exact_up``, ``exact_down``, ``exact_lead``, ``exact_lag``: -1 when stable, 0.01 plus the spectral
        abscissa when not -- a flag that keeps a design whose grid margins look met from counting as met;
        the grid terms are what the optimizer follows).
        """
        t = self.targets
        out = {}
        zmin = t["min_damping"]
        K = controller_matrices(self.spec, values)[:4]
        lam = np.linalg.eigvals(self.closed_loops(values, K=K))
        for k, m in enumerate(self.members):
            s = lam[k]
            mag = np.abs(s)
            dist = -s.real - zmin * mag
            # > 0: a pole short of the damping (> 1/zmin for an unstable real pole, however slow)
            out[(m.name, "poles")] = float(max(np.max(-dist / (zmin * mag + 1e-12)), -1.0))
        if exact:
            gu = 10 ** (t["exact_gain_margin_db"] / 20)
            rot = np.exp(1j * np.radians(t["exact_phase_margin_deg"]))
            for key, c in (("exact_up", gu), ("exact_down", 1 / gu), ("exact_lead", rot), ("exact_lag", np.conj(rot))):
                a = np.linalg.eigvals(self.closed_loops(values, c, K=K)).real.max(axis=1)
                for k, m in enumerate(self.members):
                    out[(m.name, key)] = 0.01 + float(a[k]) if a[k] >= 0 else -1.0
        for m in self.members:
            self._margins(m, values, out)
        self.evaluations += 1
        return out

    def _margins(self, m: _Member, values, out):
        t = self.targets
        L = -np.sum(_controller_response(self.spec, values, 1j * m.w) * m.P, axis=0)
        (gi, gw, pm, lag), (pj, pw, gm) = _crossings(m.w, L)
        gband = m.band_of[gi]                            # crossing indices are grid intervals
        pband = np.where(pw == 0, -1, m.band_of[pj])     # the zero-frequency crossing is rigid
        rg, rp = t["rigid_gain_margin_db"], t["rigid_phase_margin_deg"]
        eg, ep = t["exact_gain_margin_db"], t["exact_phase_margin_deg"]
        cap = lambda v: float(max(v, -1.0))  # noqa: E731  (a met margin counts up to 100 % surplus)
        r_gm = gm[pband < 0]
        r_pm = pm[gband < 0]
        out[(m.name, "rigid_gm")] = cap(np.max((rg - r_gm) / rg, initial=-1.0))
        out[(m.name, "rigid_pm")] = cap(np.max((rp - r_pm) / rp, initial=-1.0))
        out[(m.name, "exact_gm")] = cap(np.max((eg - gm) / eg, initial=-1.0))
        out[(m.name, "exact_pm")] = cap(np.max((ep - pm) / ep, initial=-1.0))
        if "delay_margin_s" in t:   # every gain crossing: the delay whose phase lag takes it to -1
            td = t["delay_margin_s"]
            dm = np.radians(lag[gw > 0]) / gw[gw > 0]
            out[(m.name, "delay")] = cap(np.max((td - dm) / td, initial=-1.0))
        G8, P60 = t["elastic_gain_stabilization_db"], t["elastic_phase_margin_deg"]
        mag_db = 20 * np.log10(np.maximum(np.abs(L), 1e-300))
        for b, (j, w0, lo, hi) in enumerate(m.bands):
            inb = (m.w >= lo) & (m.w <= hi)
            pk = float(mag_db[inb].max()) if inb.any() else -np.inf
            s_gain = (pk + G8) / G8
            pms = pm[gband == b]
            gms = gm[pband == b]
            s_gm = float(np.max((rg - gms) / rg, initial=-1.0))
            if pms.size:
                s_other = max(float(np.max((P60 - pms) / P60)), s_gm)
            elif pk > 0:
                s_other = s_gm
            else:
                s_other = np.inf
            out[(m.name, f"mode{j}")] = cap(min(s_gain, s_other))
        for i, (g, H) in enumerate(zip(self.spec.hinf, m.H), 1):
            out[(m.name, f"hinf{i}")] = cap((self.hinf_peak(g, m.w, H, L) - g["max"]) / g["max"])

    @staticmethod
    def hinf_peak(goal, w, H, L) -> float:
        """``weight * max |H / (1 + L)|`` over the grid (in the goal's band): the closed loop from d_cmd."""
        T = np.abs(H / (1.0 + L))
        band = goal.get("band_rad_s")
        if band is not None:
            T = T[(w >= band[0]) & (w <= band[1])]
        return float(goal.get("weight", 1.0) * (T.max() if T.size else 0.0))

    def hinf_peaks(self, values: dict) -> list:
        """Per goal: (worst grid peak over the members, that member's name)."""
        out = []
        for i, g in enumerate(self.spec.hinf):
            best = (-np.inf, "")
            for m in self.members:
                L = -np.sum(_controller_response(self.spec, values, 1j * m.w) * m.P, axis=0)
                pk = self.hinf_peak(g, m.w, m.H[i], L)
                if pk > best[0]:
                    best = (pk, m.name)
            out.append(best)
        return out

    def closed_loops(self, values: dict, c=1.0, *, K=None) -> np.ndarray:
        """The closed-loop matrices of every member with the loop gain scaled by ``c`` (real or complex).

        ``K``: the controller's ``(A, B, C, D)`` if already built from ``values``."""
        from ..loops import closed_loop_A_stack

        A, B, C, D = K if K is not None else controller_matrices(self.spec, values)[:4]
        st = self._stacks
        return closed_loop_A_stack(st[0], st[1], st[2], st[3], _Matrices(A, B, c * C, c * D))

    def abscissae(self, values: dict) -> dict:
        """Member name -> spectral abscissa of its closed loop (eigenvalues; 1/s)."""
        lam = np.linalg.eigvals(self.closed_loops(values))
        return {m.name: float(lam[k].real.max()) for k, m in enumerate(self.members)}

    def shortfalls(self, x) -> np.ndarray:
        """The shortfalls at ``x`` (free parameters scaled to [0, 1]) as a vector, grid terms and poles only."""
        x = np.asarray(x, dtype=float)
        key = x.tobytes()
        if self._cache is None or self._cache[0] != key:
            self._cache = (key, np.array(list(self.evaluate(self.values(x), exact=False).values())))
        return self._cache[1]

    def objective(self, x) -> float:
        """The worst shortfall plus a tenth of the mean positive shortfall (what Nelder-Mead and DE minimize)."""
        s = self.shortfalls(x)
        return float(s.max() + 0.1 * np.mean(np.maximum(s, 0.0)))


@dataclass
class _Matrices:
    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray


# ----------------------------------------------------------------------------- the designer

def _slsqp(prob: TuningProblem, x0, max_evaluations: int):
    """min t subject to s_i(x) <= t for every shortfall (the epigraph of the worst case), x in [0, 1]^n.

    Gradients by forward differences (step 1e-4 in the scaled parameters: the grid terms are piecewise smooth,
    a smaller step only sees interpolation noise).
    """
    n = x0.size
    h = 1e-4
    start = prob.evaluations

    def jac_s(z):
        x = z[:n]
        s0 = prob.shortfalls(x)
        J = np.empty((s0.size, n))
        for i in range(n):
            xp = x.copy()
            step = h if x[i] + h <= 1 else -h
            xp[i] += step
            J[:, i] = (prob.shortfalls(xp) - s0) / step
        prob.shortfalls(x)  # leave the cache at x
        return np.hstack([-J, np.ones((s0.size, 1))])

    z0 = np.append(x0, prob.shortfalls(x0).max())
    cons = {"type": "ineq", "fun": lambda z: z[n] - prob.shortfalls(z[:n]), "jac": jac_s}
    iters = max(1, max_evaluations // (n + 2))
    best = [z0[:n].copy(), float(prob.shortfalls(x0).max())]

    def track(z):
        v = float(prob.shortfalls(z[:n]).max())
        if v < best[1]:
            best[0], best[1] = z[:n].copy(), v
        if prob.evaluations - start > max_evaluations:
            raise _Budget

    try:
        scipy.optimize.minimize(lambda z: z[n], z0, jac=lambda z: np.r_[np.zeros(n), 1.0], method="SLSQP",
                                bounds=[(0.0, 1.0)] * n + [(None, None)], constraints=[cons], callback=track,
                                options={"maxiter": iters, "ftol": 1e-6})
    except _Budget:
        pass
    return best[0], best[1]


class _Budget(Exception):
    """The evaluation budget of one start is spent."""


def _local_search(args):
    """One local search from ``x0`` (a top-level function: an executor may run it in another process, on its
    own copy of ``prob``). Returns (worst shortfall, x, label, evaluations it used)."""
    prob, x0, optimizer, budget, label = args
    n = x0.size
    start = prob.evaluations
    if optimizer == "nelder-mead":
        r = scipy.optimize.minimize(prob.objective, x0, method="Nelder-Mead", bounds=[(0.0, 1.0)] * n,
                                    options={"maxfev": budget, "xatol": 1e-5, "fatol": 1e-6, "adaptive": n > 4})
        x = np.clip(r.x, 0, 1)
    else:
        x, _ = _slsqp(prob, x0, budget)
    return float(prob.shortfalls(x).max()), x, label, prob.evaluations - start


def _search(prob: TuningProblem, spec: TunedSpec, diag: dict, executor=None):
    """Local searches from the start values and seeded random starts; the best by worst shortfall.

    The starts are independent: ``executor`` (any ``concurrent.futures.Executor``) runs them at once; the
    starts are drawn before any runs, so the result is the same on every executor.
    """
    from ..parallel import run_map

    n = len(prob.free)
    if n == 0:
        x = prob.x_of(prob.values())
        return x, float(prob.shortfalls(x).max()), []
    rng = np.random.default_rng(spec.seed)
    starts = [prob.x_of(prob.values())] + [rng.uniform(0, 1, n) for _ in range(spec.starts - 1)]
    if spec.optimizer == "differential_evolution":
        r = scipy.optimize.differential_evolution(prob.objective, [(0.0, 1.0)] * n, seed=spec.seed,
                                                  maxiter=max(1, spec.max_evaluations // (15 * n)), polish=False,
                                                  x0=starts[0], tol=1e-8)
        starts = [np.clip(r.x, 0, 1)]
    # each search on its own (shallow) copy: its cache and counter are its own, the arrays are shared read-only
    # -- threads may run them at once; processes get copies anyway
    out = run_map(_local_search, [(copy.copy(prob), x0, spec.optimizer, spec.max_evaluations, f"start {k}")
                                  for k, x0 in enumerate(starts)], executor=executor)
    prob.evaluations += sum(r[3] for r in out)
    runs = sorted(((f, x, lab) for f, x, lab, _ in out), key=lambda r: r[0])
    diag["starts"] = [{"start": s, "worst_shortfall": f} for f, _, s in runs]
    return runs[0][1], runs[0][0], runs


def design_tuned(members, spec: TunedSpec, *, executor=None) -> Design:
    """Tune a fixed-structure controller over every member of the design set.

    Parameters
    ----------
    members : Family or sequence of Members
        With the sensor stations of ``spec.stations`` (``family(sensor_stations=spec.sensor_stations())``).
    spec : TunedSpec
    executor : concurrent.futures.Executor, optional
        Runs the multi-starts at once (:mod:`robust_hsv.parallel`); default one after the other, here.
        The result is the same either way.

    Returns
    -------
    Design
        Controller from the gyro signals to ``delta_cmd`` (stages, sensor model and delay included).
        Diagnostics: ``parameters`` (name -> value), ``at_bound`` (parameters within 0.1 % of a bound),
        ``objective`` (worst normalized shortfall: <= 0 means every tuning target is met),
        ``exact_check_unstable`` (the scaled/rotated loops the eigenvalue check found unstable),
        ``binding`` (the member and requirement of the worst shortfall), ``shortfalls`` (per requirement,
        worst over members), per-start objectives, ``evaluations``, ``solve_time_s``. Status ``optimal``
        when every target is met and every closed loop is stable, ``infeasible`` (with no controller)
        when the best point leaves a member unstable, ``inaccurate`` when stable but a target is short
        (the shortfall is in the diagnostics and the message).
    """
    if not isinstance(spec, TunedSpec):
        raise TypeError(f"design_tuned takes a TunedSpec, got {type(spec).__name__}")
    ms = pick_members(members, spec.members)
    info = DesignModelInfo(members=tuple((m.mach, m.alpha0) for m in ms), states=(), h="keep",
                           elastic_modes=tuple(range(1, 8)), unmodelled="none", sensor_stations=spec.stations,
                           scaling="none")
    ident = ms[0].data_identity
    groups = ([[m for m in ms if m.mach == mach] for mach in sorted({m.mach for m in ms})]
              if spec.schedule == "mach" else [ms])
    runs = [_tune(g, spec, executor) for g in groups]
    if spec.schedule == "mach":
        diag = {f"mach_{g[0].mach:g}": d for g, (_, d) in zip(groups, runs)}
        for k in ("build_time_s", "solve_time_s"):
            diag[k] = sum(d[k] for _, d in runs)
        worst = max(runs, key=lambda r: r[1]["objective"])[1]
        for k in ("objective", "binding", "closed_loop_abscissa"):
            diag[k] = worst[k]
        diag["exact_check_unstable"] = [x for _, d in runs for x in d["exact_check_unstable"]]
    else:
        diag = runs[0][1]
    unstable = [n for _, d in runs for n in d["unstable"]]
    if unstable:
        return Design(spec.name, "tuned", None, info, spec.to_dict(), Status.INFEASIBLE, diag,
                      f"no stabilizing controller of this structure found: unstable on {unstable} "
                      f"(worst shortfall {diag['objective']:.3g}, binding {diag['binding']})", data_identity=ident)
    Ks = [controller_from_values(spec, vals) for vals, _ in runs]
    schedule = tuple((g[0].mach, K) for g, K in zip(groups, Ks)) if spec.schedule == "mach" else ()
    if diag["objective"] <= 0 and not diag["exact_check_unstable"]:
        status, msg = Status.OPTIMAL, ""
    elif diag["objective"] <= 0:
        status, msg = Status.INACCURATE, ("grid margins met, but the eigenvalue check of the exact margins is "
                                          "unstable: " + ", ".join(diag["exact_check_unstable"][:3]))
    else:
        status, msg = Status.INACCURATE, (f"tuning targets not all met: worst shortfall "
                                          f"{100 * diag['objective']:.0f} % ({diag['binding']})")
    return Design(spec.name, "tuned", Ks[0], info, spec.to_dict(), status, diag, msg, data_identity=ident,
                  schedule=schedule)


def _tune(ms, spec: TunedSpec, executor=None):
    """Tune the spec's structure over the members ``ms``: (parameter values, diagnostics)."""
    diag = {}
    t0 = time.perf_counter()
    starts = {}
    if spec.schedule == "mach":
        starts = next((v for k, v in spec.mach_starts.items() if float(k) == ms[0].mach), {})
    prob = TuningProblem(ms, spec, starts=starts)
    diag["build_time_s"] = time.perf_counter() - t0
    diag["targets"] = dict(prob.targets)
    t1 = time.perf_counter()
    x, f, _ = _search(prob, spec, diag, executor)
    diag["solve_time_s"] = time.perf_counter() - t1
    vals = prob.values(x)
    short = prob.evaluate(vals)
    diag["evaluations"] = prob.evaluations
    flags = {k: v for k, v in short.items() if k[1] in _FLAGS}
    graded = {k: v for k, v in short.items() if k[1] not in _FLAGS}
    diag["objective"] = float(max(graded.values()))
    worst = max(graded, key=graded.get)
    diag["binding"] = f"{worst[1]} on {worst[0]}"
    per_req = {}
    for (mname, req), v in graded.items():
        per_req[req] = max(per_req.get(req, -np.inf), v)
    diag["shortfalls"] = per_req
    diag["exact_check_unstable"] = sorted({f"{r} on {m}" for (m, r), v in flags.items() if v > 0})
    diag["parameters"] = vals
    diag["at_bound"] = [p.name for p in prob.free
                        if min(abs(vals[p.name] - p.lo), abs(vals[p.name] - p.hi)) <= 1e-3 * (p.hi - p.lo)]
    if spec.hinf:
        diag["hinf"] = _hinf_check(ms, spec, prob, vals)
    absc = prob.abscissae(vals)
    diag["closed_loop_abscissa"] = max(absc.values())
    diag["unstable"] = sorted(n for n, a in absc.items() if a >= 0)
    return vals, diag


def _hinf_check(ms, spec: TunedSpec, prob: TuningProblem, vals: dict) -> list:
    """Each hinf goal after tuning: the grid peak on the worst member, and (no band) the exact norm there."""
    from ..errors import MissingDependencyError
    from ..loops import closed_loop
    from ..analysis.norms import hinf_norm

    K = controller_from_values(spec, vals)
    by_name = {m.name: m for m in ms}
    out = []
    for g, (pk, name) in zip(spec.hinf, prob.hinf_peaks(vals)):
        row = {"to": g["to"], "max": g["max"], "grid_peak": pk, "member": name, "norm": None}
        if g.get("band_rad_s") is None:
            cl = closed_loop(by_name[name].sys, K)
            k = list(cl.output_labels).index(g["to"])
            try:
                row["norm"] = g.get("weight", 1.0) * hinf_norm(ct.ss(cl.A, cl.B, cl.C[k:k + 1], cl.D[k:k + 1]))
            except MissingDependencyError as exc:
                row["norm_check"] = str(exc)
        out.append(row)
    return out


@dataclass(frozen=True)
class StationSweep:
    """The tuned structure's worst normalized shortfall against the sensor station.

    Attributes
    ----------
    stations : tuple of float
        The swept station (in): the only one, or the second of a blend (the first stays ``fixed``).
    fixed : float or None
    objective : tuple of float
        Worst shortfall after tuning at each station (<= 0: every target met); ``inf`` where no
        stabilizing point was found.
    binding : tuple of str
        The requirement and member that bind there.
    parameters : tuple of dict
    """

    stations: tuple
    fixed: float | None
    objective: tuple
    binding: tuple
    parameters: tuple

    @property
    def best(self) -> float:
        """The station with the smallest worst shortfall."""
        return self.stations[int(np.argmin(self.objective))]


def _station_point(args):
    """One point of a station sweep (top-level: an executor may run it elsewhere): the tuned design there."""
    fam, sp = args
    return design_tuned(fam, sp)


def station_sweep(spec: TunedSpec, stations, *, members=None, data=None, progress=None,
                  executor=None) -> StationSweep:
    """Re-tune ``spec``'s structure with its (last) sensor station moved through ``stations``.

    Parameters
    ----------
    spec : TunedSpec
        One station: that one is swept. Two (a blend): the second is swept, the first kept.
    stations : sequence of float
        Stations in inches (inside the mode-shape data, 47..1711 in).
    members : callable(stations) -> Family, optional
        Builds the members for given sensor stations; default every member of
        ``family(sensor_stations=..., data=data)``.
    progress : callable(str), optional
    executor : concurrent.futures.Executor, optional
        Tunes the stations at once (:mod:`robust_hsv.parallel`); default one after the other, here.

    Returns
    -------
    StationSweep
        Each point is a full ``design_tuned`` run (the spec's starts and budget): a sweep of n stations
        costs n designs.
    """
    import dataclasses as dc

    from ..plant import family

    if not isinstance(spec, TunedSpec):
        raise TypeError(f"station_sweep takes a TunedSpec, got {type(spec).__name__}")
    xs = [float(x) for x in stations]
    if not xs:
        raise SynthesisInputError("station_sweep needs at least one station")
    fixed = spec.stations[0] if len(spec.stations) == 2 else None
    build = members or (lambda st: family(sensor_stations=list(st), data=data))
    from ..parallel import run_map

    jobs = []
    for x in xs:
        st = (x,) if fixed is None else (fixed, x)
        if fixed is not None and x == fixed:
            jobs.append(None)
            continue
        jobs.append((build(st), dc.replace(spec, stations=st, name=f"{spec.name}-x{x:g}".replace(".", "p"))))
    done = iter(run_map(_station_point, [j for j in jobs if j is not None], executor=executor))
    obj, bind, pars = [], [], []
    for x, j in zip(xs, jobs):
        if j is None:
            obj.append(math.inf), bind.append("same station twice"), pars.append({})
            continue
        d = next(done)
        if progress:
            progress(f"station {x:g} in: worst shortfall {d.diagnostics['objective']:.3g} ({d.status.value})")
        obj.append(d.diagnostics["objective"] if d.ok else math.inf)
        bind.append(d.diagnostics["binding"] if d.ok else d.message)
        pars.append(dict(d.diagnostics.get("parameters", {})))
    return StationSweep(tuple(xs), fixed, tuple(obj), tuple(bind), tuple(pars))


register_method("tuned", TunedSpec, design_tuned,
                summary="fixed-structure controller from gyros, tuned over every member (multi-model)")
