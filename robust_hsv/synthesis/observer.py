"""Observer-based output feedback (``method = "lqg"``): a state-feedback design made flyable by an estimator.

Any registered state-feedback design (``lqr``, ``lmi``, ``hinf_state``) is designed as its own spec says
(the ``regulator`` table), then a steady-state Kalman filter on the same design model estimates its states
from the chosen pitch sensors::

    xhat' = A xhat + B u + L (y - C xhat - D u),    u = delta_cmd = F xhat

with ``F`` the regulator's gain on the design model's states. Noise model (intensities, white):

- process noise ``input_noise`` (rad) at the actuator command and ``moment_noise`` (deg of angle of attack
  worth of pitching moment, as in ``hinf_state``) on the thetadot row;
- ``ltr``: loop transfer recovery, a fictitious ``ltr^2 B B'`` added to the process noise (Doyle-Stein;
  as ``ltr`` grows the loop broken at the plant input tends to the state-feedback loop, when the plant from
  ``delta_cmd`` to the sensors is minimum phase -- it is not here: right-half-plane zeros at 25-37 rad/s,
  so recovery is partial, and that is worth seeing);
- sensor noise ``sensor_noise`` per measured signal (rad, rad/s).

``filter = "hinf"`` replaces the Kalman filter by the central H-infinity filter of the control signal
``u = F x``: with ``P`` the stabilizing solution of ``A P + P A' + W - P (C' V^-1 C - F' F / gamma^2) P = 0``,
``L = P C' V^-1``, and the estimation error ``F (x - xhat)`` has an H-infinity norm below ``gamma`` from the
normalized process and sensor noises -- a worst-case bound where the Kalman filter minimizes a variance.
``gamma`` is ``hinf_gamma_factor`` times the smallest for which that solution exists (bisection); as it grows
the filter becomes the Kalman filter.

The Riccati equation is solved in balanced coordinates (as the LQR is) and checked: its residual, and the
estimator poles ``eig(A - L C)``. The design model drops what the regulator's does (h, unmodelled modes);
validation then puts the controller on the full model, where the sensors see every elastic mode and the
estimator does not know them -- which is the point of the check.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field

import control as ct
import numpy as np
import scipy.linalg

from robust_hsv.scaling import balancing_scaling
from robust_hsv.model.sensors import sensor_names
from robust_hsv.synthesis.common import (
    SynthesisInputError,
    check_common_fields,
    geometric_bisection,
    pick_member,
    riccati_residual,
    timer,
)
from robust_hsv.synthesis.design import Design, DesignModelInfo, Status
from robust_hsv.synthesis.hinf_state import disturbance_columns
from robust_hsv.synthesis.models import design_model
from robust_hsv.parallel import one_blas_thread
from robust_hsv.synthesis.registry import register_method, spec_from_dict, synthesize

__all__ = ["LQGSpec", "design_lqg"]

_SIGNALS = ("theta", "q", "az")


@dataclass(frozen=True)
class LQGSpec:
    """An observer-based version of a state-feedback design.

    Attributes
    ----------
    name : str
    regulator : dict
        A state-feedback spec table (``method`` one of lqr, lmi, hinf_state, and its keys), as in a spec file.
    station : float
        The sensor station (in).
    measure : tuple of str
        Signals at the station: 'theta' (rad), 'q' (rad/s), 'az' (in/s^2).
    sensor_noise : dict
        Noise intensity per measured signal (same keys as ``measure``; > 0).
    input_noise, moment_noise : float
        Process noise at delta_cmd (rad) and on the pitch moment (deg of angle of attack); >= 0, not both 0.
    ltr : float
        Loop transfer recovery weight (0: none).
    filter : {'kalman', 'hinf'}
        The steady-state Kalman filter, or the central H-infinity filter of the control signal.
    hinf_gamma_factor : float
        With 'hinf': gamma = factor x the smallest admissible gamma (> 1).
    """

    name: str = "lqg"
    regulator: dict = field(default_factory=lambda: {"method": "lqr", "name": "regulator"})
    station: float = 735.0
    measure: tuple = ("theta", "q")
    sensor_noise: dict = field(default_factory=lambda: {"theta": 1e-3, "q": 1e-3})
    input_noise: float = 1e-2
    moment_noise: float = 1.0
    ltr: float = 0.0
    filter: str = "kalman"
    hinf_gamma_factor: float = 1.5

    def __post_init__(self):
        check_common_fields(self)
        where = f"lqg spec {self.name!r}"
        if not isinstance(self.regulator, dict) or not isinstance(self.regulator.get("method"), str):
            raise SynthesisInputError(
                f"{where}: regulator must be a spec table with a 'method' (lqr, lmi or hinf_state)"
            )
        if self.regulator["method"] not in ("lqr", "lmi", "hinf_state"):
            raise SynthesisInputError(
                f"{where}: regulator.method must be a state-feedback method (lqr, lmi, "
                f"hinf_state), got {self.regulator['method']!r}"
            )
        if isinstance(self.station, bool) or not isinstance(self.station, (int, float)):
            raise SynthesisInputError(f"{where}: station must be a number of inches, got {self.station!r}")
        m = tuple(self.measure)
        if not m or len(set(m)) != len(m) or any(s not in _SIGNALS for s in m):
            raise SynthesisInputError(f"{where}: measure must be distinct signals from {list(_SIGNALS)}, got {m!r}")
        object.__setattr__(self, "measure", m)
        if not isinstance(self.sensor_noise, dict) or set(self.sensor_noise) != set(m):
            raise SynthesisInputError(
                f"{where}: sensor_noise must give one intensity per measured signal {list(m)}, "
                f"got {self.sensor_noise!r}"
            )
        for k, v in list(self.sensor_noise.items()) + [
            ("input_noise", self.input_noise),
            ("moment_noise", self.moment_noise),
            ("ltr", self.ltr),
        ]:
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v < 0:
                raise SynthesisInputError(f"{where}: {k} must be a non-negative number, got {v!r}")
        if any(v == 0 for v in self.sensor_noise.values()):
            raise SynthesisInputError(f"{where}: every sensor noise must be > 0 (the filter divides by it)")
        if self.input_noise == 0 and self.moment_noise == 0 and self.ltr == 0:
            raise SynthesisInputError(f"{where}: input_noise, moment_noise and ltr are all 0: no process noise")
        if self.filter not in ("kalman", "hinf"):
            raise SynthesisInputError(f"{where}: filter must be 'kalman' or 'hinf', got {self.filter!r}")
        g = self.hinf_gamma_factor
        if isinstance(g, bool) or not isinstance(g, (int, float)) or not math.isfinite(g) or not 1 < g <= 1e6:
            raise SynthesisInputError(f"{where}: hinf_gamma_factor must be a number in (1, 1e6], got {g!r}")
        self.regulator_spec()  # a bad regulator table is refused now, naming this spec

    def regulator_spec(self):
        return spec_from_dict({"name": f"{self.name}-regulator", **self.regulator}, f"lqg spec {self.name!r} regulator")

    def signals(self) -> tuple:
        th, q, az = sensor_names(float(self.station))
        return tuple({"theta": th, "q": q, "az": az}[s] for s in self.measure)

    def sensor_stations(self) -> tuple:
        return (float(self.station),)

    def to_dict(self) -> dict:
        d = asdict(self)
        d["method"] = "lqg"
        return d


@one_blas_thread()  # small dense matrices: BLAS threads only cost (robust_hsv.parallel.one_blas_thread)
def design_lqg(members, spec: LQGSpec) -> Design:
    """The regulator of ``spec.regulator`` with a steady-state Kalman filter from the pitch sensors.

    Returns
    -------
    Design
        Controller from the sensor signals to ``delta_cmd``, states ``xhat_<state>`` (the design model's);
        diagnostics: the regulator's status and diagnostics, ``kalman_residual``, ``estimator_abscissa``,
        ``closed_loop_abscissa`` (design model, separation: regulator and estimator poles), times.
        Status ``failed`` (no controller) when the regulator has none or the filter does not stabilize.
    """
    if not isinstance(spec, LQGSpec):
        raise TypeError(f"design_lqg takes an LQGSpec, got {type(spec).__name__}")
    diag = {}
    with timer(diag, "regulator_time_s"):
        reg = synthesize(spec.regulator_spec(), members)
    diag["regulator"] = {
        "name": reg.name,
        "method": reg.method,
        "status": reg.status.value,
        "diagnostics": dict(reg.diagnostics),
    }
    info0 = reg.model
    member = pick_member(members, info0.members[0])
    signals = spec.signals()
    info = DesignModelInfo(
        members=info0.members,
        states=info0.states,
        h=info0.h,
        elastic_modes=info0.elastic_modes,
        unmodelled=info0.unmodelled,
        sensor_stations=spec.sensor_stations(),
        scaling="balance",
    )
    if not reg.ok:
        return Design(
            spec.name,
            "lqg",
            None,
            info,
            spec.to_dict(),
            Status.FAILED,
            diag,
            f"the regulator has no controller ({reg.status.value}: {reg.message})",
            data_identity=member.data_identity,
        )
    with timer(diag, "build_time_s"):
        try:
            dm = design_model(
                member, elastic_modes=info0.elastic_modes, h=info0.h, unmodelled=info0.unmodelled, outputs=list(signals)
            )
        except Exception as exc:  # an output the family lacks: name the station
            raise SynthesisInputError(
                f"lqg spec {spec.name!r}: {exc} (build the family with sensor_stations=[{spec.station:g}])"
            ) from None
        A, B, C, D = dm.sys.A, dm.sys.B, dm.sys.C, dm.sys.D
        n = A.shape[0]
        F = np.zeros((1, n))
        for j, name in enumerate(reg.measures):
            F[0, dm.states.index(name)] = reg.controller.D[0, j]
        W = spec.ltr**2 * (B @ B.T)
        if spec.input_noise or spec.moment_noise:  # the hinf_state disturbance channels, as noise inputs
            G, _ = disturbance_columns(dm, moment_deg=spec.moment_noise, input_rad=spec.input_noise)
            W = W + G @ G.T
        V = np.diag([spec.sensor_noise[s] ** 2 for s in spec.measure])
        S = balancing_scaling(A)
        As, Bs, Cs, _ = S.matrices(A, B, C, D)
        Ws = W / np.outer(S.d, S.d)
    Fs = F * S.d[None, :]
    try:
        with timer(diag, "solve_time_s"):
            if spec.filter == "kalman":
                Ps = scipy.linalg.solve_continuous_are(As.T, Cs.T, Ws, V)
                quad = Cs.T @ np.linalg.solve(V, Cs)
            else:
                gmin = _hinf_filter_gamma_min(As, Cs, Fs, Ws, V)
                gamma = min(spec.hinf_gamma_factor * gmin, _GAMMA_CAP * float(np.linalg.norm(Fs)))
                Ps = _hinf_filter(As, Cs, Fs, Ws, V, gamma)
                if Ps is None:
                    raise np.linalg.LinAlgError(f"no admissible H-infinity filter at gamma = {gamma:g}")
                quad = Cs.T @ np.linalg.solve(V, Cs) - (Fs.T @ Fs) / gamma**2
                diag.update(hinf_gamma_min=gmin, hinf_gamma=gamma)
    except (np.linalg.LinAlgError, ValueError) as exc:
        return Design(
            spec.name,
            "lqg",
            None,
            info,
            spec.to_dict(),
            Status.FAILED,
            diag,
            f"{spec.filter} filter Riccati solver failed: {exc}",
            data_identity=member.data_identity,
        )
    Ls = Ps @ Cs.T @ np.linalg.inv(V)
    L = Ls * S.d[:, None]
    diag["kalman_residual"] = riccati_residual(As.T, quad, Ws, Ps)
    diag["filter"] = spec.filter
    est = np.linalg.eigvals(A - L @ C)
    diag["estimator_abscissa"] = float(est.real.max())
    Ak = A + B @ F - L @ C - L @ D @ F
    cl = np.block([[A, B @ F], [L @ C, Ak + L @ D @ F]])
    diag["closed_loop_abscissa"] = float(np.linalg.eigvals(cl).real.max())
    if diag["estimator_abscissa"] >= 0 or diag["closed_loop_abscissa"] >= 0:
        return Design(
            spec.name,
            "lqg",
            None,
            info,
            spec.to_dict(),
            Status.FAILED,
            diag,
            "the estimator or the closed loop of the design model is not stable",
            data_identity=member.data_identity,
        )
    K = ct.ss(
        Ak,
        L,
        F,
        np.zeros((1, len(signals))),
        states=[f"xhat_{s}" for s in dm.states],
        inputs=list(signals),
        outputs=["delta_cmd"],
        name=spec.name.replace("-", "_"),
    )
    status = Status.OPTIMAL if diag["kalman_residual"] < 1e-8 and reg.status is Status.OPTIMAL else Status.INACCURATE
    return Design(spec.name, "lqg", K, info, spec.to_dict(), status, diag, data_identity=member.data_identity)


_GAMMA_CAP = 1e4  # times ||F||: the largest gamma tried (the Kalman filter to rounding there)


def _hinf_filter(A, C, F, W, V, gamma):
    """The stabilizing, positive semidefinite P of the H-infinity filter Riccati equation at ``gamma``, or None.

    ``A P + P A' + W - P (C' V^-1 C - F' F / gamma^2) P = 0`` as scipy's CARE with the indefinite weight
    ``diag(V, -gamma^2 I)`` on ``[C; F]``; admissible when P >= 0 and ``A - P (C'V^-1 C - F'F/gamma^2)`` is
    Hurwitz (scipy returns the stabilizing solution when one exists)."""
    nf = F.shape[0]
    R = scipy.linalg.block_diag(V, -(gamma**2) * np.eye(nf))
    try:
        P = scipy.linalg.solve_continuous_are(A.T, np.vstack([C, F]).T, W, R)
    except (np.linalg.LinAlgError, ValueError):
        return None
    P = (P + P.T) / 2
    if not np.all(np.isfinite(P)) or np.linalg.eigvalsh(P).min() < -1e-9 * max(1.0, np.abs(P).max()):
        return None
    quad = C.T @ np.linalg.solve(V, C) - (F.T @ F) / gamma**2
    if np.linalg.eigvals(A - P @ quad).real.max() >= 0:
        return None
    return P


def _hinf_filter_gamma_min(A, C, F, W, V, *, rtol=1e-3):
    """The smallest admissible gamma (bisection on a log scale between 1e-6 and 1e4 times ||F||; at 1e4 the
    filter is the Kalman filter to about 1e-11 here, and much above it scipy finds the weight singular)."""
    scale = max(float(np.linalg.norm(F)), 1e-12)
    hi, lo = _GAMMA_CAP * scale, 1e-6 * scale
    if _hinf_filter(A, C, F, W, V, hi) is None:
        raise np.linalg.LinAlgError("no admissible H-infinity filter even at a very large gamma")
    return geometric_bisection(lambda g: _hinf_filter(A, C, F, W, V, g) is not None, lo, hi, rtol)[0]


register_method(
    "lqg",
    LQGSpec,
    design_lqg,
    summary="a state-feedback design (lqr, lmi, hinf_state) with a Kalman filter from pitch sensors",
)
