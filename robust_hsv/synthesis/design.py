"""The Design record every synthesis method returns, its status set, and JSON save/load.

Controller convention: the controller's output is the wing command itself,
``delta_cmd = K(s) y`` with y its named inputs (state names for state
feedback, sensor output names such as ``theta_x735`` for output feedback).
There is no hidden minus sign: an LQR gain ``u = -K x`` is stored as the
static system with ``D = -K``.
"""

from __future__ import annotations

import json
import math
import re
from dataclasses import asdict, dataclass, field
from enum import Enum
from pathlib import Path

import control as ct
import numpy as np

from robust_hsv._io import atomic_write_text
from robust_hsv.errors import InputError, WorkbenchError
from robust_hsv._io import read_text
from robust_hsv.analysis.loops import closed_loop_A_stack, measurement_matrices
from robust_hsv.model.data import load_plant_data
from robust_hsv.model.plant import STATE_NAMES, SURFACE_OUTPUTS, family
from robust_hsv.synthesis.models import design_model
from robust_hsv.synthesis.registry import methods
import hashlib

__all__ = ["Status", "Design", "DesignModelInfo", "DesignFileError", "save_design", "load_design", "SCHEMA_VERSION"]

SCHEMA_VERSION = 2  # 2: the digest covers the whole record, not the controller alone


class DesignFileError(WorkbenchError, ValueError):
    """A design file is malformed, of another schema, or made for other plant data."""


class Status(str, Enum):
    """The closed set of synthesis outcomes.

    - ``optimal``: solved, and the result passed its own checks;
    - ``inaccurate``: a controller came back and passed the closed-loop checks,
      but the solver reported reduced accuracy (or a residual is large);
    - ``infeasible``: the specification cannot be met (no controller);
    - ``failed``: the solver failed or the result did not pass its checks (no controller).
    """

    OPTIMAL = "optimal"
    INACCURATE = "inaccurate"
    INFEASIBLE = "infeasible"
    FAILED = "failed"

    @property
    def has_controller(self) -> bool:
        return self in (Status.OPTIMAL, Status.INACCURATE)


@dataclass(frozen=True)
class DesignModelInfo:
    """What a design was made on.

    Attributes
    ----------
    members : tuple of (mach, alpha0)
        The family members of the design set.
    states : tuple of str
        The plant states kept in the design model (Eq. (3) names).
    h : str
        How the plunge state h was treated: 'drop' or 'keep'.
    elastic_modes : tuple of int
        Elastic modes in the design model.
    unmodelled : str
        What was done with the other elastic modes: 'truncate' or 'residualize'.
    sensor_stations : tuple of float
    scaling : str
        The state scaling used for the solve ('balance', 'none').
    """

    members: tuple
    states: tuple
    h: str
    elastic_modes: tuple
    unmodelled: str = "truncate"
    sensor_stations: tuple = ()
    scaling: str = "balance"


@dataclass(frozen=True)
class Design:
    """A controller with everything needed to trust it, or a status saying why there is none.

    Attributes
    ----------
    name : str
    method : str
        The registered synthesis method that made it (``robust_hsv.synthesis.methods()``: 'lqr', 'hinf'
        (output feedback), 'hinf_state' (H-infinity state feedback), 'lmi', ...).
    controller : control.StateSpace or None
        Inputs: the measured signals; output ``delta_cmd``. ``None`` unless
        ``status.has_controller``.
    model : DesignModelInfo
    spec : dict
        The specification, as plain data (weights, regions, design model).
    status : Status
    diagnostics : dict
        Plain numbers and strings: solver, solve/build times (s), residuals,
        gamma, closed-loop norms or eigenvalue checks recomputed after design.
    message : str
        The solver's or checker's words when something went wrong.
    data_identity : str
        The identity hash of the plant data the design was made on.
    schedule : tuple of (mach, control.StateSpace)
        A gain-scheduled design: one controller per Mach number (same inputs and output), chosen by the
        flight condition; ``controller`` is then the first of them. Empty for a single controller.
    """

    name: str
    method: str
    controller: ct.StateSpace | None
    model: DesignModelInfo
    spec: dict
    status: Status
    diagnostics: dict = field(default_factory=dict)
    message: str = ""
    data_identity: str = ""
    schedule: tuple = ()

    def __post_init__(self):
        if self.schedule:
            sch = tuple((float(m), K) for m, K in self.schedule)
            machs = [m for m, _ in sch]
            if len(set(machs)) != len(machs):
                raise InputError(f"design {self.name!r}: a Mach number appears twice in the schedule {machs}")
            names = {(tuple(K.input_labels), tuple(K.output_labels)) for _, K in sch}
            if len(names) != 1:
                raise InputError(f"design {self.name!r}: scheduled controllers must measure the same signals")
            object.__setattr__(self, "schedule", sch)
        if self.status.has_controller and self.controller is None:
            raise InputError(f"design {self.name!r}: status {self.status.value} needs a controller")
        if not self.status.has_controller and self.controller is not None:
            raise InputError(f"design {self.name!r}: status {self.status.value} must not carry a controller")

    def controller_for(self, mach) -> ct.StateSpace:
        """The controller that flies at Mach ``mach``: the scheduled one, else ``controller``.

        A scheduled design (``schedule``: ((mach, controller), ...), one controller per Mach number, chosen
        by the flight condition) has no controller for a Mach number it does not schedule.
        """
        if not self.schedule:
            return self.controller
        for m, K in self.schedule:
            if m == float(mach):
                return K
        raise InputError(f"design {self.name!r} schedules Mach {[m for m, _ in self.schedule]}, not Mach {mach:g}")

    @property
    def controllers(self) -> tuple:
        """``(mach, controller)`` for each controller the design flies: the schedule's, or ``((None, controller),)``."""
        return self.schedule if self.schedule else ((None, self.controller),)

    @property
    def ok(self) -> bool:
        return self.status.has_controller

    @property
    def measures(self) -> tuple:
        """The signals the controller measures."""
        return tuple(self.controller.input_labels) if self.controller is not None else ()

    @property
    def is_state_feedback(self) -> bool:
        return self.controller is not None and self.controller.nstates == 0 and set(self.measures) <= set(STATE_NAMES)

    @property
    def implementable(self) -> bool:
        """True when the controller measures only what sensors measure (plant outputs such as ``theta_x735``,
        ``q_x1420``, ``az_x735``, ``wing_pos``), no plant state: a controller a vehicle could fly. A design
        that feeds back states (modal coordinates eta_j, actuator states, theta at the reference point) is
        idealized: useful as a bound on what feedback can do, not flyable as it stands."""
        return self.controller is not None and not set(self.measures) & set(STATE_NAMES)

    @property
    def feeds_back(self) -> str:
        """'sensors' (implementable), 'states (ideal)' or '' (no controller): the comparison table's column."""
        if self.controller is None:
            return ""
        return "sensors" if self.implementable else "states (ideal)"

    def full_state_gain(self) -> np.ndarray:
        """For a static state feedback: ``F`` (1 x 21) with ``delta_cmd = F x`` on the full model (zeros on
        unmeasured states)."""
        if not self.is_state_feedback:
            raise InputError(f"design {self.name!r} is not a static state feedback")
        F = np.zeros((1, len(STATE_NAMES)))
        for j, n in enumerate(self.measures):
            F[0, STATE_NAMES.index(n)] = self.controller.D[0, j]
        return F

    def summary(self) -> str:
        d = self.diagnostics
        parts = [f"{self.name} [{self.method}] {self.status.value}"]
        if self.controller is not None:
            parts.append(f"order {self.controller.nstates}, measures {', '.join(self.measures)}")
        for k in ("gamma", "gamma_verified", "decay_rate", "solve_time_s", "build_time_s"):
            if k in d and d[k] is not None:
                parts.append(f"{k}={d[k]:.4g}" if isinstance(d[k], float) else f"{k}={d[k]}")
        if self.message:
            parts.append(self.message)
        return "; ".join(parts)


# ----------------------------------------------------------------------------- JSON


def _plain(x):
    """JSON-safe plain data: arrays to lists, non-finite floats to strings."""
    if isinstance(x, dict):
        return {str(k): _plain(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_plain(v) for v in x]
    if isinstance(x, np.ndarray):
        return _plain(x.tolist())
    if isinstance(x, (np.floating, float)):
        x = float(x)
        return x if math.isfinite(x) else repr(x)
    if isinstance(x, (np.integer,)):
        return int(x)
    if isinstance(x, (np.bool_,)):
        return bool(x)
    if isinstance(x, complex):
        return {"re": _plain(x.real), "im": _plain(x.imag)}
    if isinstance(x, Enum):
        return x.value
    return x


def _controller_dict(K) -> dict:
    return {
        "A": _plain(K.A),
        "B": _plain(K.B),
        "C": _plain(K.C),
        "D": _plain(K.D),
        "states": list(K.state_labels),
        "inputs": list(K.input_labels),
        "outputs": list(K.output_labels),
    }


#: the record's fields the status and diagnostics vouch for, besides the controllers: what was designed, how,
#: on which data and members, and what came of it
_VOUCHED = ("name", "method", "status", "plant_data_identity", "model", "spec", "diagnostics", "message")


def _digests(obj: dict) -> dict:
    """SHA-256 of each field as written in the file (plain JSON): every controller field (the schedule's
    included) and the record's own (:data:`_VOUCHED`).

    What the file's status and diagnostics vouch for; a field edited afterwards no longer matches.
    """

    def h(v):
        return hashlib.sha256(json.dumps(v, sort_keys=True, separators=(",", ":")).encode()).hexdigest()

    ctrls = [("controller", obj.get("controller"))]
    parts = {k: h(obj.get(k)) for k in _VOUCHED}
    for i, e in enumerate(obj.get("schedule") or []):
        if isinstance(e, dict):
            ctrls.append((f"schedule[{i}].controller", e.get("controller")))
            parts[f"schedule[{i}].mach"] = h(e.get("mach"))
    for where, c in ctrls:
        if isinstance(c, dict):
            parts.update({f"{where}.{k}": h(c.get(k)) for k in ("A", "B", "C", "D", "states", "inputs", "outputs")})
    return parts


def design_to_dict(d: Design) -> dict:
    ctrl = _controller_dict(d.controller) if d.controller is not None else None
    out = {
        "schema": SCHEMA_VERSION,
        "name": d.name,
        "method": d.method,
        "status": d.status.value,
        "plant_data_identity": d.data_identity,
        "model": _plain(asdict(d.model)),
        "spec": _plain(d.spec),
        "diagnostics": _plain(d.diagnostics),
        "message": d.message,
        "controller": ctrl,
    }
    if d.schedule:
        out["schedule"] = [{"mach": m, "controller": _controller_dict(K)} for m, K in d.schedule]
    if ctrl is not None:
        out["digest"] = _digests(out)  # out is plain JSON data already
    return out


def save_design(design: Design, path) -> Path:
    """Write a design as JSON (plain numbers, schema version, plant data identity), atomically."""
    text = json.dumps(design_to_dict(design), indent=1)
    return atomic_write_text(path, text + "\n")


def _matrix(obj, key, shape, path, where="controller"):
    try:
        M = np.array(obj[key], dtype=float)
    except (KeyError, TypeError, ValueError):
        raise DesignFileError(f"{path}: {where}.{key} is missing or not a matrix of numbers") from None
    if M.size == 0 and 0 in shape:  # a static controller's empty A, B, C: [] for any zero-sized shape
        M = M.reshape(shape)
    if M.shape != shape or not np.all(np.isfinite(M)):
        raise DesignFileError(
            f"{path}: {where}.{key} must be a finite {shape[0]}x{shape[1]} matrix, got shape {M.shape}"
        )
    return M


def _controller_from(ctrl, path, where):
    if not isinstance(ctrl, dict):
        raise DesignFileError(f"{path}: field '{where}' must be an object")
    for k in ("states", "inputs", "outputs"):
        if not isinstance(ctrl.get(k), list) or not all(isinstance(s, str) for s in ctrl[k]):
            raise DesignFileError(f"{path}: {where}.{k} must be a list of names")
    for k in ("inputs", "outputs", "states"):
        dup = sorted({x for x in ctrl[k] if ctrl[k].count(x) > 1})
        if dup:  # python-control would not keep both
            raise DesignFileError(f"{path}: {where} names {k} {dup} twice")
    n, m, p = len(ctrl["states"]), len(ctrl["inputs"]), len(ctrl["outputs"])
    A = _matrix(ctrl, "A", (n, n), path, where)
    B = _matrix(ctrl, "B", (n, m), path, where)
    C = _matrix(ctrl, "C", (p, n), path, where)
    D = _matrix(ctrl, "D", (p, m), path, where)
    return ct.ss(
        A, B, C, D, inputs=ctrl["inputs"], outputs=ctrl["outputs"], **({"states": ctrl["states"]} if n else {})
    )


def load_design(path, *, data=None, check_identity: bool = True) -> Design:
    """Read a design saved by :func:`save_design`.

    Parameters
    ----------
    path : str or Path
    data : folder or PlantData, optional
        The plant data the design must belong to (default: the default data).
    check_identity : bool
        Refuse a design made on other plant data (default True); with it, the loop the status vouches for
        is closed again on the design model rebuilt from the recorded model info (every member for a
        design without one) and must be stable.

    Raises
    ------
    DesignFileError
        Naming the file and the field that is wrong: malformed fields, a method or model setting this version
        does not make, a controller whose output is not ``delta_cmd`` or whose inputs repeat or are neither
        plant states nor sensor outputs, or a controller that does not stabilize what it was made on.
    """
    path = Path(path)
    text = read_text(path, lambda problem: DesignFileError(f"{path}: {problem} (a design file is expected)"))
    try:
        obj = json.loads(text)
    except json.JSONDecodeError as exc:
        raise DesignFileError(f"{path}: not valid JSON ({exc})") from None
    if not isinstance(obj, dict):
        raise DesignFileError(f"{path}: expected a JSON object")
    if obj.get("schema") != SCHEMA_VERSION:
        raise DesignFileError(f"{path}: schema {obj.get('schema')!r}, this version reads schema {SCHEMA_VERSION}")
    for key, typ in (
        ("name", str),
        ("method", str),
        ("status", str),
        ("plant_data_identity", str),
        ("model", dict),
        ("spec", dict),
        ("diagnostics", dict),
    ):
        if not isinstance(obj.get(key), typ):
            raise DesignFileError(f"{path}: field '{key}' missing or not a {typ.__name__}")
    try:
        status = Status(obj["status"])
    except ValueError:
        raise DesignFileError(f"{path}: status {obj['status']!r} is not one of {[s.value for s in Status]}") from None
    if check_identity:
        ident = load_plant_data(data).identity
        if obj["plant_data_identity"] != ident:
            raise DesignFileError(
                f"{path}: made for other plant data (identity {obj['plant_data_identity'][:12]}, "
                f"this data {ident[:12]}); re-run the design on this data"
            )
    ctrl = obj.get("controller")
    controller = _controller_from(ctrl, path, "controller") if ctrl is not None else None
    schedule = ()
    if obj.get("schedule") is not None:
        sch = obj["schedule"]
        if not isinstance(sch, list) or not all(
            isinstance(e, dict) and isinstance(e.get("mach"), (int, float)) and not isinstance(e.get("mach"), bool)
            for e in sch
        ):
            raise DesignFileError(f"{path}: field 'schedule' must be a list of {{mach, controller}} objects")
        schedule = tuple(
            (float(e["mach"]), _controller_from(e.get("controller"), path, f"schedule[{i}].controller"))
            for i, e in enumerate(sch)
        )
    if ctrl is not None:  # the controller must be the one the status and diagnostics vouch for
        saved = obj.get("digest")
        if not isinstance(saved, dict):
            raise DesignFileError(
                f"{path}: no 'digest': nothing says that the controller and its record are the ones "
                f"its status ({obj['status']}) and diagnostics were computed for; re-run the design"
            )
        now = _digests(obj)
        changed = sorted(k for k in set(saved) | set(now) if saved.get(k) != now.get(k))
        if changed:
            what = (
                "the controller was"
                if any(k.startswith(("controller", "schedule")) for k in changed)
                else "its record was"
            )
            raise DesignFileError(
                f"{path}: {what} edited after the design was made ({', '.join(changed)} no longer "
                f"match the file's digest); its status and diagnostics do not vouch for what it "
                f"holds now: re-run the design"
            )
    m = obj["model"]
    try:
        model = DesignModelInfo(
            members=tuple(tuple(float(v) for v in x) for x in m["members"]),
            states=tuple(m["states"]),
            h=str(m["h"]),
            elastic_modes=tuple(int(j) for j in m["elastic_modes"]),
            unmodelled=str(m.get("unmodelled", "truncate")),
            sensor_stations=tuple(float(x) for x in m.get("sensor_stations", ())),
            scaling=str(m.get("scaling", "balance")),
        )
    except (KeyError, TypeError, ValueError) as exc:
        raise DesignFileError(f"{path}: field 'model' is malformed ({exc})") from None
    _check_metadata(obj["method"], model, path)
    try:
        design = Design(
            obj["name"],
            obj["method"],
            controller,
            model,
            obj["spec"],
            status,
            obj["diagnostics"],
            str(obj.get("message", "")),
            obj["plant_data_identity"],
            schedule,
        )
    except InputError as exc:
        raise DesignFileError(f"{path}: {exc}") from None
    if design.controller is not None:
        for where, K in (
            [("controller", design.controller)] if not schedule else [(f"schedule Mach {m:g}", K) for m, K in schedule]
        ):
            _check_signals(K, path, where)
        if check_identity:
            _recheck(design, path, data)
    return design


_SENSOR = re.compile(r"(theta|q|az)_x[0-9]+(p[0-9]+)?")


def _check_metadata(method, model: DesignModelInfo, path):
    """What the file says it was made on must be something this version can make."""
    if method not in methods():
        raise DesignFileError(f"{path}: method {method!r} is not a synthesis method ({sorted(methods())})")
    if not model.members or any(len(p) != 2 for p in model.members):
        raise DesignFileError(
            f"{path}: model.members must be a non-empty list of [mach, alpha0] pairs, "
            f"got {[list(p) for p in model.members]}"
        )
    bad = [j for j in model.elastic_modes if not 1 <= j <= 7]
    if bad or len(set(model.elastic_modes)) != len(model.elastic_modes):
        raise DesignFileError(
            f"{path}: model.elastic_modes must be distinct modes 1..7, got {list(model.elastic_modes)}"
        )
    for key, allowed in (
        ("h", ("drop", "keep")),
        ("unmodelled", ("truncate", "residualize", "none")),
        ("scaling", ("balance", "none")),
    ):
        if getattr(model, key) not in allowed:
            raise DesignFileError(f"{path}: model.{key} must be one of {list(allowed)}, got {getattr(model, key)!r}")


def _check_signals(K, path, where):
    """One output, delta_cmd; distinct inputs, each a plant state or a sensor output."""
    if list(K.output_labels) != ["delta_cmd"]:
        raise DesignFileError(f"{path}: {where} must have the one output 'delta_cmd', got {list(K.output_labels)}")
    ins = list(K.input_labels)
    dup = sorted({n for n in ins if ins.count(n) > 1})
    if dup:
        raise DesignFileError(f"{path}: {where} measures {dup} twice")
    unknown = [n for n in ins if n not in STATE_NAMES and n not in SURFACE_OUTPUTS and not _SENSOR.fullmatch(n)]
    if unknown:
        raise DesignFileError(
            f"{path}: {where} measures {unknown}, which are neither plant states nor sensor "
            "outputs (theta_x<station>, q_x<station>, az_x<station>, wing_pos, wing_rate)"
        )


def _recheck(design: Design, path, data):
    """Re-run the check a status with a controller claims: the loop closed on what the design was made on
    (its design model, rebuilt from the recorded model info, at its first member; or every member's full model
    when it has no design model, as the tuner's) is stable."""
    info = design.model
    stations = sorted({float(x) for x in info.sensor_stations}) or None
    points = info.members if not info.states else info.members[:1]
    try:
        fam = family(
            sorted({m for m, _ in points}), sorted({a for _, a in points}), sensor_stations=stations, data=data
        )
    except InputError as exc:
        raise DesignFileError(f"{path}: the design's members or stations cannot be rebuilt ({exc})") from None
    for mach, a0 in points:
        member = fam.at(mach, a0)
        try:
            K = design.controller_for(mach)
        except InputError as exc:
            raise DesignFileError(f"{path}: {exc}") from None
        sys = member.sys
        if info.states:
            outs = [n for n in K.input_labels if n in sys.output_index]
            sys = design_model(
                member,
                elastic_modes=info.elastic_modes,
                h=info.h,
                unmodelled=info.unmodelled if info.unmodelled != "none" else "truncate",
                outputs=outs or None,
            ).sys
        try:
            Cy, Dy = measurement_matrices(sys, list(K.input_labels))
        except InputError as exc:
            raise DesignFileError(f"{path}: {exc}") from None
        absc = float(
            np.linalg.eigvals(closed_loop_A_stack(sys.A[None], sys.B[None], Cy[None], Dy[None], K)[0]).real.max()
        )
        if not absc < 0:
            raise DesignFileError(
                f"{path}: status {design.status.value} claims a checked controller, but its loop closed on "
                f"{'the design model at' if info.states else 'the member'} Mach {mach:g}, alpha0 {a0:g} is unstable "
                f"(spectral abscissa {absc:+.3g} 1/s); the file was edited or is not this design's"
            )
