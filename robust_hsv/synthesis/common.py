"""Pieces every synthesis method shares: picking design members, spec checks, PBH tests, timing."""

from __future__ import annotations

import math
import time
from contextlib import contextmanager

import numpy as np

from robust_hsv.errors import InputError
from robust_hsv.model.plant import STATE_NAMES
from robust_hsv.scaling import balancing_scaling
from robust_hsv.synthesis._cvxpy import SOLVER_NAMES
from robust_hsv.synthesis.design import DesignModelInfo, Design
import control as ct
import re

__all__ = [
    "SynthesisInputError",
    "check_common_fields",
    "design_result",
    "model_info",
    "static_gain",
    "pick_member",
    "pick_members",
    "pbh_uncontrollable",
    "pbh_unobservable",
    "pbh_sigmas",
    "timer",
    "state_weights",
    "check_state_feedback_pairs",
    "riccati_residual",
    "geometric_bisection",
]


class SynthesisInputError(InputError):
    """A specification or design set that synthesis cannot use; the message says what to change."""


def _members(members):
    ms = list(members) if not hasattr(members, "sys") else [members]
    for m in ms:
        if not hasattr(m, "sys") or not hasattr(m, "mach"):
            raise TypeError(f"expected family Members (robust_hsv.family(...)), got {type(m).__name__}")
    if not ms:
        raise SynthesisInputError("the design set is empty")
    return ms


def pick_member(members, point):
    """The member at ``point = (mach, alpha0)`` from a family or a list of members."""
    ms = _members(members)
    if point is None:
        if len(ms) == 1:
            return ms[0]
        raise SynthesisInputError(
            f"{len(ms)} members given; say which one to design on with design_point=(mach, alpha0)"
        )
    mach, a0 = float(point[0]), float(point[1])
    for m in ms:
        if m.mach == mach and m.alpha0 == a0:
            return m
    raise SynthesisInputError(
        f"design_point (Mach {mach:g}, alpha0 {a0:g}) is not among the members {[m.name for m in ms]}"
    )


def pick_members(members, points=None):
    """The members at the given (mach, alpha0) points, or all of them."""
    ms = _members(members)
    if points is None:
        return ms
    return [pick_member(ms, p) for p in points]


def pbh_sigmas(A, B) -> list:
    """(eigenvalue, PBH sigma) for every eigenvalue of A: the smallest singular value of [A - lambda I, B].

    Computed in balanced coordinates with the columns of B normalized (raw,
    |A| ~ 2e7 makes every rank test look singular); sigma near 0 means the
    mode cannot be reached from B. Not divided by |A|: the pitch mode, reached
    through the three actuator states, has sigma ~ 6e-4 and is controllable.
    """
    n = A.shape[0]
    S = balancing_scaling(A)
    Ab, Bb = S.state_matrices(A, B)
    nrm = np.linalg.norm(Bb, axis=0, keepdims=True)
    if Bb.size == 0 or not np.any(nrm):
        return [(complex(lam), 0.0) for lam in np.linalg.eigvals(Ab)]
    Bb = Bb / np.maximum(nrm, 1e-300)
    return [
        (complex(lam), float(np.linalg.svd(np.hstack([Ab - lam * np.eye(n), Bb]), compute_uv=False)[-1]))
        for lam in np.linalg.eigvals(Ab)
    ]


def pbh_uncontrollable(A, B, *, margin=0.0, rtol=1e-6):
    """Eigenvalues with Re >= -margin that (A, B) cannot move (PBH sigma below ``rtol``): [(eigenvalue, sigma)]."""
    return [(l, s) for l, s in pbh_sigmas(A, B) if l.real >= -margin and s < rtol]


def pbh_unobservable(A, C, *, margin=0.0, rtol=1e-6):
    """Eigenvalues with Re >= -margin that (C, A) cannot see: PBH on [A - lambda I; C]."""
    return pbh_uncontrollable(A.T, C.T, margin=margin, rtol=rtol)


@contextmanager
def timer(out: dict, key: str):
    t0 = time.perf_counter()
    try:
        yield
    finally:
        out[key] = time.perf_counter() - t0


def state_weights(Q: dict, R, dm, *, what: str = "Q") -> tuple:
    """Diagonal state weights given by state name and a control weight, checked against a design model.

    ``dm`` is a :class:`~robust_hsv.synthesis.models.DesignModel` or the
    tuple of its state names.

    Returns
    -------
    (Q, R) : (ndarray (n, n), ndarray (1, 1))
        States the dict does not name get weight 0.

    Raises
    ------
    SynthesisInputError
        A name the design model does not have (its states listed), a negative
        or non-finite weight, R <= 0.
    """
    states = tuple(getattr(dm, "states", dm))
    if not isinstance(Q, dict):
        raise SynthesisInputError(f"{what} must be a table of state weights {{state name: weight}}, got {Q!r}")
    unknown = [k for k in Q if k not in states]
    if unknown:
        how = f" (h={dm.h!r}, elastic_modes={list(dm.elastic_modes)})" if hasattr(dm, "h") else ""
        raise SynthesisInputError(
            f"{what} names state(s) {unknown} that the design model does not have; its states are {list(states)}{how}"
        )
    not_numbers = {k: v for k, v in Q.items() if not _is_real(v)}
    if not_numbers or not _is_real(R):
        # a TOML `true` would pass float() as 1.0: a weight is a number, never a flag or a string
        raise SynthesisInputError(f"{what} and R must be numbers, got {dict(not_numbers) or dict(Q)} and {R!r}")
    try:
        q = np.array([float(Q.get(n, 0.0)) for n in states])
        r = float(R)
    except (TypeError, ValueError):
        raise SynthesisInputError(f"{what} and R must be numbers, got {dict(Q)} and {R!r}") from None
    if np.any(q < 0) or not np.all(np.isfinite(q)):
        raise SynthesisInputError(f"{what} weights must be finite and >= 0, got {dict(Q)}")
    if not np.isfinite(r) or r <= 0:
        raise SynthesisInputError(f"R must be a positive number, got {R!r}")
    return np.diag(q), np.atleast_2d(r)


def check_state_feedback_pairs(A, B, Q, *, what: str = "Q"):
    """(A, B) stabilizable and (sqrt(Q), A) detectable, or a SynthesisInputError naming the eigenvalues."""
    bad = pbh_uncontrollable(A, B)
    if bad:
        raise SynthesisInputError(
            f"(A, B) is not stabilizable: eigenvalue(s) {[round(l.real, 6) for l, _ in bad]} "
            "cannot be moved by delta_cmd"
        )
    bad = pbh_unobservable(A, np.sqrt(Q))
    if bad:
        raise SynthesisInputError(
            f"({what}, A) is not detectable: unstable eigenvalue(s) "
            f"{[complex(round(l.real, 6), round(l.imag, 6)) for l, _ in bad]} are not weighted by {what}; "
            "weight a state that sees them"
        )


def riccati_residual(A, G, Q, X) -> float:
    """Relative residual of A'X + XA - X G X + Q = 0 (G = B R^-1 B', indefinite for H-infinity)."""
    XGX = X @ G @ X
    res = A.T @ X + X @ A - XGX + Q
    scale = np.linalg.norm(A.T @ X, 1) * 2 + np.linalg.norm(XGX, 1) + np.linalg.norm(Q, 1)
    return float(np.linalg.norm(res, 1) / max(scale, 1e-300))


# ----------------------------------------------------------------------------- what every spec and designer shares


def _is_real(v) -> bool:
    """An int or float (numpy's too), not a bool: finite or not, the callers check that themselves."""
    return isinstance(v, (int, float, np.integer, np.floating)) and not isinstance(v, (bool, np.bool_))


def _is_number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def is_positive_number(v) -> bool:
    """A finite number > 0 (a bool is not a number here)."""
    return _is_number(v) and v > 0


def _point(v, what):
    if not isinstance(v, (tuple, list)) or len(v) != 2 or not all(_is_number(x) for x in v):
        raise SynthesisInputError(f"{what} must be [mach, alpha0] (two numbers), got {v!r}")


#: The signals an output-feedback spec may measure (and give a noise size): pitch attitude, rate, normal
#: acceleration at the station, the wing position transducer.
MEASURABLE = ("theta", "q", "az", "wing_pos")

_CHOICES = {"h": ("drop", "keep"), "unmodelled": ("truncate", "residualize"), "scaling": ("balance", "none")}
_POSITIVE = ("R", "timeout_s", "time_limit_s", "gtol", "gamma0", "gamma_max")


def check_common_fields(spec) -> None:
    """Check the fields specs share, whichever of them ``spec`` has, when the spec is built.

    ``name`` (letters, digits, '_' or '-'), ``design_point`` ([mach, alpha0]), ``members`` (a non-empty list
    of such pairs, or None), ``elastic_modes`` (distinct integers 1..7), ``h``, ``unmodelled``, ``scaling``
    (their allowed words), ``station`` (a number of inches), ``reduce_order`` (an integer >= 1 or None),
    ``R``, ``timeout_s``, ``time_limit_s``, ``gtol``, ``gamma0``, ``gamma_max`` (positive numbers). Raises
    SynthesisInputError naming the spec and the field, before any solver runs.
    """
    name = getattr(spec, "name", None)
    where = f"spec {name!r}"
    if not isinstance(name, str) or not re.fullmatch(r"[A-Za-z0-9][A-Za-z0-9_-]{0,63}", name):
        raise SynthesisInputError(f"{where}: name must be letters, digits, '_' or '-' (it names the output files)")
    fields = set(getattr(spec, "__dataclass_fields__", {}))
    if "design_point" in fields and spec.design_point is not None:
        _point(spec.design_point, f"{where}: design_point")
    if "members" in fields and spec.members is not None:
        if not isinstance(spec.members, (tuple, list)) or not spec.members:
            raise SynthesisInputError(
                f"{where}: members must be a non-empty list of [mach, alpha0] pairs or absent, got {spec.members!r}"
            )
        for p in spec.members:
            _point(p, f"{where}: each of members")
    if "elastic_modes" in fields:
        em = spec.elastic_modes
        if isinstance(em, range):
            em = tuple(em)
        if (
            not isinstance(em, (tuple, list))
            or not all(isinstance(j, int) and not isinstance(j, bool) for j in em)
            or any(not 1 <= j <= 7 for j in em)
            or len(set(em)) != len(em)
        ):
            raise SynthesisInputError(f"{where}: elastic_modes must be distinct integers 1..7, got {em!r}")
        object.__setattr__(spec, "elastic_modes", tuple(em))
    for k, allowed in _CHOICES.items():
        if k in fields and getattr(spec, k) not in allowed:
            raise SynthesisInputError(f"{where}: {k} must be one of {list(allowed)}, got {getattr(spec, k)!r}")
    if "station" in fields and not _is_number(spec.station):
        raise SynthesisInputError(f"{where}: station must be a number of inches from the nose, got {spec.station!r}")
    if "reduce_order" in fields and spec.reduce_order is not None:
        r = spec.reduce_order
        if not isinstance(r, int) or isinstance(r, bool) or r < 1:
            raise SynthesisInputError(f"{where}: reduce_order must be an integer >= 1 or absent, got {r!r}")
    if "noise" in fields and spec.noise is not None:
        nz = spec.noise
        if (
            not isinstance(nz, dict)
            or any(k not in MEASURABLE for k in nz)
            or any(not _is_number(v) or v < 0 for v in nz.values())
        ):
            raise SynthesisInputError(
                f"{where}: noise must be a table of sensor noise sizes >= 0 for "
                f"{', '.join(repr(k) for k in MEASURABLE)} (theta rad, q rad/s, az in/s^2, "
                f"wing_pos rad), got {nz!r}"
            )
    for k in ("Q", "W1", "W2", "W3"):  # tables of weights: a TOML 'Q = true' must not pass as one
        if k in fields and getattr(spec, k) is not None and not isinstance(getattr(spec, k), dict):
            what = "state weights {state name = weight, ...}" if k == "Q" else "weight parameters {name = number, ...}"
            raise SynthesisInputError(f"{where}: {k} must be a table of {what}, got {getattr(spec, k)!r}")
    if "Q" in fields and isinstance(spec.Q, dict):
        # when the spec is read, not after the run has started: a misspelled state, or a weight that is no number
        # (TOML's 'theta = true' would pass as 1.0)
        unknown = [k for k in spec.Q if k not in STATE_NAMES]
        if unknown:
            raise SynthesisInputError(
                f"{where}: Q names {', '.join(map(repr, unknown))}, not states of the 21-state model; they are "
                f"{', '.join(STATE_NAMES)}"
            )
        bad = {k: v for k, v in spec.Q.items() if not _is_number(v) or v < 0}
        if bad:
            raise SynthesisInputError(f"{where}: Q's weights must be numbers >= 0, got {bad!r}")
    if "solver" in fields:
        own = getattr(type(spec), "OWN_SOLVERS", ())  # solvers of the workbench's own, not cvxpy's
        if not isinstance(spec.solver, str) or (spec.solver.upper() not in SOLVER_NAMES and spec.solver not in own):
            raise SynthesisInputError(
                f"{where}: solver must name a cvxpy solver for SDPs, e.g. 'CLARABEL' or 'SCS'"
                f"{''.join(f', or {o!r}' for o in own)}, got {spec.solver!r}"
            )
    for k in _POSITIVE:
        if k in fields and getattr(spec, k) is not None:
            v = getattr(spec, k)
            if not _is_number(v) or v <= 0:
                raise SynthesisInputError(f"{where}: {k} must be a positive number, got {v!r}")


def model_info(members, dm=None, *, states=None, scaling="balance", sensor_stations=()):
    """The DesignModelInfo of a design made on ``members`` (Members) and design model ``dm`` (or ``states``
    with the modes and treatment of the first design model)."""
    ms = [members] if hasattr(members, "sys") else list(members)
    return DesignModelInfo(
        members=tuple((m.mach, m.alpha0) for m in ms),
        states=tuple(dm.states if states is None else states),
        h=dm.h,
        elastic_modes=dm.elastic_modes,
        unmodelled=dm.unmodelled,
        sensor_stations=tuple(float(x) for x in sensor_stations),
        scaling=scaling,
    )


def design_result(spec, method: str, info, diag: dict, data_identity: str):
    """The ``result(status, controller=None, message='')`` every designer returns through."""

    def result(status, ctrl=None, msg=""):
        return Design(spec.name, method, ctrl, info, spec.to_dict(), status, diag, msg, data_identity)

    return result


def geometric_bisection(admissible, lo: float, hi: float, rtol: float) -> tuple:
    """Bisect on a log scale between an inadmissible ``lo`` and an admissible ``hi`` until hi / lo <= 1 + rtol.

    The one gamma bisection of the H-infinity designs (state feedback, the LQG's H-infinity filter).

    Returns
    -------
    (hi, calls) : the smallest admissible value found and how many times ``admissible`` was called.
    """
    calls = 0
    while hi / lo > 1 + rtol:
        mid = math.sqrt(hi * lo)
        calls += 1
        if admissible(mid):
            hi = mid
        else:
            lo = mid
    return hi, calls


def static_gain(F, states, name: str):
    """The static state feedback ``delta_cmd = F x`` as a named system (no hidden minus sign)."""
    return ct.ss([], [], [], np.atleast_2d(F), inputs=list(states), outputs=["delta_cmd"], name=name.replace(".", "_"))
