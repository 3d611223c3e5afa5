"""What a tuned design asks for: the structure's stages, its tunable values and bounds, the sensor model.

Part of :mod:`robust_hsv.synthesis.tuned` (the package docstring says what the method does).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field


from robust_hsv.model.sensors import sensor_names
from robust_hsv.synthesis.common import SynthesisInputError, check_common_fields, is_positive_number


#: stage kind -> its parameter names, in order
STAGE_KINDS = {
    "lead_lag": ("zero", "pole"),
    "rolloff": ("freq", "damping"),
    "notch": ("freq", "width", "depth"),
    "biquad": ("zero_freq", "zero_damping", "pole_freq", "pole_damping"),
}
_LOG_STAGE = {"zero", "pole", "freq", "damping", "width", "zero_freq", "zero_damping", "pole_freq", "pole_damping"}
_GAINS = ("k", "k_theta", "k_q", "k_i", "b_theta", "b_q", "k_az", "k_wing")
TARGETS = (
    "rigid_gain_margin_db",
    "rigid_phase_margin_deg",
    "elastic_gain_stabilization_db",
    "elastic_phase_margin_deg",
    "elastic_band",
    "exact_gain_margin_db",
    "exact_phase_margin_deg",
    "min_damping",
    "delay_margin_s",
    "disk_gain_margin_db",
)
#: targets tuned to only when a spec names them (not taken from Requirements by default)
OPT_IN_TARGETS = ("delay_margin_s", "disk_gain_margin_db")
FLAGS = ("exact_up", "exact_down", "exact_lead", "exact_lag")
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
        raise SynthesisInputError(
            f"{where}: {name} = {list(v) if isinstance(v, (list, tuple)) else v!r} needs lower <= start <= upper"
        )
    if log and lo <= 0:
        raise SynthesisInputError(
            f"{where}: {name} is a frequency or damping (searched on a log scale); its lower "
            f"bound must be > 0, got {lo!r}"
        )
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
        ``k`` (an overall loop gain, default 1), ``k_theta`` (rad/rad), ``k_q`` (rad per rad/s), ``k_i`` (1/s; 0 or
        absent: no integral state),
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
        ``min_damping``, a fraction, ``delay_margin_s``: the smallest added loop delay that destabilizes,
        from every gain crossing, and ``disk_gain_margin_db``: the balanced disk margin as a gain margin,
        min over the grid of 2 |1 + L| / |1 - L|; the last two are tuned to only when given); validation
        still judges with its own requirements.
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
    weights : dict
        Requirement key (``poles``, ``rigid_gm``, ``mode3``, ``robust_poles`` ...) -> a factor on its positive
        shortfall in what the optimizer minimizes: a requirement whose target has little room above what the
        validation holds (the elastic damping against the open loop's) is then met first. Default 1.
    robust : dict
        Robust tuning against the structural set (:func:`~robust_hsv.synthesis.tuned.robust.robust_tune`);
        empty: none. ``k`` (required): the size of the set tuned against, in units of the validation's
        structural set (every elastic mode's frequency and damping by the Requirements' percentages, and the
        alpha0 spread); ``iterations`` (default 4): analysis and re-tuning rounds at most; ``min_damping``
        (default 0.002): the damping every closed-loop pole of an added plant must keep; ``max_evaluations``
        (default the spec's): per re-tuning; ``points``: plants to tune against from the start, each
        ``{mach = M, delta = {parameter = value, ...}}`` (normalized; parameters not named at 0), e.g. the
        worst cases an earlier run added.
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
    robust: dict = field(default_factory=dict)
    weights: dict = field(default_factory=dict)

    def __post_init__(self):
        check_common_fields(self)
        where = f"tuned spec {self.name!r}"
        st = self.stations
        if (
            not isinstance(st, (list, tuple))
            or len(st) not in (1, 2)
            or not all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in st)
        ):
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
        if not isinstance(self.targets, dict) or set(self.targets) - set(TARGETS):
            raise SynthesisInputError(f"{where}: targets takes {list(TARGETS)}, got {self.targets!r}")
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
            raise SynthesisInputError(
                f"{where}: schedule must be 'none' (one controller) or 'mach' (one per Mach "
                f"number, same structure), got {self.schedule!r}"
            )
        if self.optimizer not in _OPTIMIZERS:
            raise SynthesisInputError(f"{where}: optimizer must be one of {list(_OPTIMIZERS)}, got {self.optimizer!r}")
        if not isinstance(self.hinf, (list, tuple)):
            raise SynthesisInputError(f"{where}: hinf must be a list of tables {{to, max, weight, band_rad_s}}")
        goals = []
        for i, g in enumerate(self.hinf, 1):
            band = g.get("band_rad_s") if isinstance(g, dict) else None
            ok = (
                isinstance(g, dict)
                and set(g) <= {"to", "max", "weight", "band_rad_s"}
                and isinstance(g.get("to"), str)
                and g["to"]
                and is_positive_number(g.get("max"))
                and is_positive_number(g.get("weight", 1.0))
                and (
                    band is None
                    or (
                        isinstance(band, (list, tuple))
                        and len(band) == 2
                        and all(map(is_positive_number, band))
                        and band[0] < band[1]
                    )
                )
            )
            if not ok:
                raise SynthesisInputError(
                    f"{where}: hinf goal {i} must be {{to = signal, max = positive number, "
                    f"weight = positive number (optional), band_rad_s = [lo, hi] "
                    f"(optional)}}, got {g!r}"
                )
            goals.append(dict(g))
        object.__setattr__(self, "hinf", tuple(goals))
        object.__setattr__(self, "robust", _check_robust(self.robust, self.max_evaluations, where))
        if not isinstance(self.weights, dict) or not all(
            isinstance(k, str) and is_positive_number(v) for k, v in self.weights.items()
        ):
            raise SynthesisInputError(
                f"{where}: weights must be a table {{requirement = positive number}} (e.g. "
                f"poles = 10), got {self.weights!r}"
            )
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
                    raise SynthesisInputError(
                        f"{where}: mach_starts.{mach} names {k!r}, not a parameter ({sorted(ps)})"
                    )
                if isinstance(v, bool) or not isinstance(v, (int, float)) or not ps[k].lo <= v <= ps[k].hi:
                    raise SynthesisInputError(
                        f"{where}: mach_starts.{mach}.{k} = {v!r} must be a number within [{ps[k].lo:g}, {ps[k].hi:g}]"
                    )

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


SENSOR_KINDS = ("gyro", "accel", "wing")

_ROBUST_KEYS = ("k", "iterations", "min_damping", "max_evaluations", "points")


def _check_robust(robust, max_evaluations: int, where: str) -> dict:
    """The ``[robust]`` table, checked, with its defaults filled in (empty: no robust tuning)."""
    if not isinstance(robust, dict) or set(robust) - set(_ROBUST_KEYS):
        raise SynthesisInputError(f"{where}: robust takes {list(_ROBUST_KEYS)}, got {robust!r}")
    if not robust:
        return {}
    if not is_positive_number(robust.get("k")):
        raise SynthesisInputError(
            f"{where}: robust.k (the size of the structural set tuned against) must be a "
            f"positive number, got {robust.get('k')!r}"
        )
    out = {
        "k": float(robust["k"]),
        "iterations": robust.get("iterations", 4),
        "min_damping": robust.get("min_damping", 0.002),
        "max_evaluations": robust.get("max_evaluations", max_evaluations),
        "points": [],
    }
    for k, lo in (("iterations", 1), ("max_evaluations", 10)):
        v = out[k]
        if isinstance(v, bool) or not isinstance(v, int) or v < lo:
            raise SynthesisInputError(f"{where}: robust.{k} must be an integer >= {lo}, got {v!r}")
    z = out["min_damping"]
    if not is_positive_number(z) or not z < 1:
        raise SynthesisInputError(f"{where}: robust.min_damping must be a number in (0, 1), got {z!r}")
    out["min_damping"] = float(z)
    pts = robust.get("points", [])
    if not isinstance(pts, (list, tuple)):
        raise SynthesisInputError(f"{where}: robust.points must be a list of {{mach, delta}} tables")
    for i, pt in enumerate(pts, 1):
        ok = (
            isinstance(pt, dict)
            and set(pt) == {"mach", "delta"}
            and is_positive_number(pt["mach"])
            and isinstance(pt["delta"], dict)
            and all(
                isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)
                for v in pt["delta"].values()
            )
        )
        if not ok:
            raise SynthesisInputError(
                f"{where}: robust.points[{i}] must be {{mach = number, delta = {{parameter = "
                f"number, ...}}}}, got {pt!r}"
            )
        out["points"].append({"mach": float(pt["mach"]), "delta": {k: float(v) for k, v in pt["delta"].items()}})
    return out


def _check_sensor(sensor, where):
    """The sensor table: one model for every signal, or one per kind, and an optional delay."""
    if not isinstance(sensor, dict) or set(sensor) - {
        "bandwidth_hz",
        "damping",
        "delay_s",
        "pade_order",
        *SENSOR_KINDS,
    }:
        raise SynthesisInputError(
            f"{where}: sensor takes bandwidth_hz, damping (every signal) or gyro / accel / "
            f"wing tables of them, and delay_s, pade_order; got {sensor!r}"
        )
    tables = [("sensor", sensor)] + [(f"sensor.{k}", sensor[k]) for k in SENSOR_KINDS if k in sensor]
    if "bandwidth_hz" in sensor and len(tables) > 1:
        raise SynthesisInputError(
            f"{where}: sensor gives one model for every signal (bandwidth_hz) and per kind "
            f"({', '.join(k for k in SENSOR_KINDS if k in sensor)}): give one or the other"
        )
    for name, t in tables:
        if not isinstance(t, dict) or (name != "sensor" and set(t) - {"bandwidth_hz", "damping"}):
            raise SynthesisInputError(f"{where}: {name} must be a table {{bandwidth_hz, damping}}, got {t!r}")
        if ("bandwidth_hz" in t) != ("damping" in t):
            raise SynthesisInputError(f"{where}: {name} needs both bandwidth_hz and damping")
        for k in ("bandwidth_hz", "damping", "delay_s"):
            v = t.get(k) if (name == "sensor" or k != "delay_s") else None
            if v is not None and (
                isinstance(v, bool) or not isinstance(v, (int, float)) or not v > 0 or not math.isfinite(v)
            ):
                raise SynthesisInputError(f"{where}: {name}.{k} must be a positive number, got {v!r}")
    po = sensor.get("pade_order", 2)
    if isinstance(po, bool) or not isinstance(po, int) or not 1 <= po <= 6:
        raise SynthesisInputError(f"{where}: sensor.pade_order must be an integer 1..6, got {po!r}")
