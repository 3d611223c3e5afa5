"""H-infinity output feedback from pitch sensors, through slycot: ``design_hinf(members, spec) -> Design``.

The generalized plant and its assumption checks are in :mod:`.generalized`,
the weights in :mod:`.weights`, the H-infinity norm in
:mod:`robust_hsv.analysis.norms`; this module holds the spec and the designer.

The generalized plant (its block diagram and the mixed-sensitivity channels
e, y, z_S, z_KS, z_T) is drawn in :mod:`.generalized`.

W2 is a roll-off weight: small at low frequency (the pitch loop needs gain
near the 1.65-2.14 rad/s instability) and large above the actuator and
elastic band, so the controller is forced to gain-stabilize the elastic
modes instead of inverting them. The controller is returned with the
sensors as inputs (``theta_x<x>``, ``q_x<x>``): the e channel is -theta_x
with r = 0, so its column changes sign.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

import control as ct
import numpy as np

from robust_hsv.errors import require_slycot
from robust_hsv.analysis.norms import hinf_norm
from robust_hsv.scaling import balancing_scaling
from robust_hsv.synthesis._slycot import SlycotCrash, SlycotFailure, SlycotTimeout, hinf_sb10ad
from robust_hsv.synthesis.common import (
    SynthesisInputError,
    check_common_fields,
    design_result,
    model_info,
    pick_member,
    timer,
)

# the generalized plant, its checks and the weights live in their own modules; re-exported here for callers
from robust_hsv.synthesis.generalized import (
    AssumptionReport,
    GeneralizedPlant,
    HinfAssumptionError,  # noqa: F401
    _measured_names,
    check_hinf_assumptions,
    mixed_sensitivity,
)
from robust_hsv.parallel import one_blas_thread
from robust_hsv.synthesis.registry import register_method
from robust_hsv.synthesis.weights import complementary_weight, performance_weight, rolloff_weight  # noqa: F401
from robust_hsv.synthesis.design import Design, Status
from robust_hsv.synthesis.models import design_model

__all__ = [
    "GeneralizedPlant",
    "HinfSpec",
    "HinfAssumptionError",
    "AssumptionReport",
    "performance_weight",
    "rolloff_weight",
    "complementary_weight",
    "mixed_sensitivity",
    "check_hinf_assumptions",
    "design_hinf",
    "hinf_norm",
]


# ----------------------------------------------------------------------------- design


@dataclass(frozen=True)
class HinfSpec:
    """What an H-infinity mixed-sensitivity design asks for.

    Attributes
    ----------
    name : str
    design_point : (mach, alpha0)
    station : float
        Sensor station, inches from the nose.
    measure : tuple of str
        ('theta', 'q') or ('theta', 'q', 'az').
    W1, W2, W3 : dict or None
        Parameters of :func:`performance_weight`, :func:`rolloff_weight`,
        :func:`complementary_weight` (W3 None: no T weight).
    noise : dict
        Sensor noise sizes.
    input_sensitivity : float or None
        Weight on the input sensitivity S_i (see :func:`mixed_sensitivity`).
    elastic_modes, h, unmodelled : design model (default: all modes, h dropped)
    reduce_order : int or None
        Balanced truncation of the controller to this order (validated like any other).
    gamma0, gtol, timeout_s : sb10ad's starting gamma, tolerance and time limit.
    """

    name: str = "hinf"
    design_point: tuple = (6.0, 2.0)
    station: float = 735.0
    measure: tuple = ("theta", "q")
    W1: dict = field(default_factory=lambda: {"M": 2.0, "wb": 1.0, "A": 1e-3})
    W2: dict = field(default_factory=lambda: {"k_lo": 0.05, "w_a": 5.0, "k_hf": 5.0})
    W3: dict | None = None
    noise: dict = field(default_factory=lambda: {"theta": 1e-3, "q": 1e-3, "az": 1.0})
    input_sensitivity: float | None = None
    elastic_modes: tuple = (1, 2, 3, 4, 5, 6, 7)
    h: str = "drop"
    unmodelled: str = "truncate"
    reduce_order: int | None = None
    gamma0: float = 10.0
    gtol: float = 1e-4
    timeout_s: float = 30.0

    def __post_init__(self):
        check_common_fields(self)

    def sensor_stations(self) -> tuple:
        """The fuselage station (in) whose pitch sensors this design measures: the family must have it."""
        return (float(self.station),)

    def to_dict(self) -> dict:
        d = asdict(self)
        d["method"] = "hinf"
        return d

    def weights(self):
        try:
            W1 = performance_weight(**self.W1)
            W2 = rolloff_weight(**self.W2)
            W3 = complementary_weight(**self.W3) if self.W3 is not None else None
        except TypeError as exc:
            raise SynthesisInputError(f"spec {self.name!r}: bad weight parameters ({exc})") from None
        return W1, W2, W3


def _sensor_controller(gp: GeneralizedPlant, Ak, Bk, Ck, Dk, name) -> ct.StateSpace:
    signs = np.array([s for _, s in gp.sensor_signs])
    inputs = [n for n, _ in gp.sensor_signs]
    n = Ak.shape[0]
    kw = {"states": [f"xK[{i}]" for i in range(n)]} if n else {}
    return ct.ss(Ak, Bk * signs[None, :], Ck, Dk * signs[None, :], inputs=inputs, outputs=list(gp.u), name=name, **kw)


def _gp_controller(gp: GeneralizedPlant, K: ct.StateSpace) -> ct.StateSpace:
    """Back from sensor inputs to the generalized plant's y channels."""
    signs = np.array([s for _, s in gp.sensor_signs])
    return ct.ss(K.A, K.B * signs[None, :], K.C, K.D * signs[None, :])


@one_blas_thread()  # small dense matrices: BLAS threads only cost (robust_hsv.parallel.one_blas_thread)
def design_hinf(members, spec: HinfSpec) -> Design:
    """H-infinity output feedback from the pitch sensors at ``spec.station``.

    Parameters
    ----------
    members : Family, Member or sequence of Members
        Must carry the sensor outputs at ``spec.station``
        (``family(sensor_stations=(station,))``).
    spec : HinfSpec

    Returns
    -------
    Design
        Controller with inputs ``theta_x<x>``, ``q_x<x>`` (...) and output
        ``delta_cmd``. Diagnostics: ``gamma`` (sb10ad), ``gamma_verified``
        (the closed-loop norm recomputed with ab13dd), ``rcond``, times, and
        for a reduced controller ``gamma_reduced``. Status ``infeasible`` when
        sb10ad finds no admissible controller up to gamma 1e6, ``failed``
        on a time-out or when the closed loop does not check out.

    Raises
    ------
    HinfAssumptionError
        Listing every violated assumption (checked before slycot is called).
    """
    require_slycot("H-infinity output feedback (slycot sb10ad)")  # before any work, and outside the child process
    if not isinstance(spec, HinfSpec):
        raise TypeError(f"design_hinf takes an HinfSpec, got {type(spec).__name__}")
    member = pick_member(members, spec.design_point)
    diag = {}
    with timer(diag, "build_time_s"):
        W1, W2, W3 = spec.weights()
        names = _measured_names(spec.station)
        outs = [names[m] for m in spec.measure if m in names]
        missing = [o for o in outs if o not in member.sys.output_index]
        if missing:
            raise SynthesisInputError(
                f"the members have no output(s) {missing}: build the family with "
                f"sensor_stations=({float(spec.station):g},)"
            )
        dm = design_model(member, elastic_modes=spec.elastic_modes, h=spec.h, unmodelled=spec.unmodelled, outputs=outs)
        gp = mixed_sensitivity(
            dm.sys,
            station=spec.station,
            W1=W1,
            W2=W2,
            W3=W3,
            measure=spec.measure,
            noise=spec.noise,
            input_sensitivity=spec.input_sensitivity,
        )
        report = check_hinf_assumptions(gp)
    diag["assumptions"] = report.format()
    result = design_result(
        spec, "hinf", model_info(member, dm, sensor_stations=(spec.station,)), diag, member.data_identity
    )

    if not report.ok:
        raise HinfAssumptionError(
            f"spec {spec.name!r}: H-infinity assumption(s) violated: "
            + "; ".join(f"{n}: {m}" for n, m in report.violated)
        )
    S = balancing_scaling(gp.P.A)
    Ps = S.system(gp.P)
    try:
        out = hinf_sb10ad(
            Ps.A,
            Ps.B,
            Ps.C,
            Ps.D,
            ncon=len(gp.u),
            nmeas=len(gp.y),
            gamma0=spec.gamma0,
            gtol=spec.gtol,
            timeout=spec.timeout_s,
        )
    except SlycotTimeout as exc:
        return result(Status.FAILED, msg=f"{exc}; try a larger timeout_s or better-conditioned weights")
    except SlycotFailure as exc:
        status = Status.INFEASIBLE if exc.info in (6, 7, 8, 12) else Status.FAILED
        return result(status, msg=str(exc))
    diag.update(
        gamma=out["gamma"],
        rcond=out["rcond"],
        solve_time_s=out["time_s"],
        solver="slycot.sb10ad (job=1)",
        gamma_starts_failed=out["starts"],
    )
    K = _sensor_controller(gp, out["Ak"], out["Bk"], out["Ck"], out["Dk"], spec.name)
    cl = gp.close(_gp_controller(gp, K))
    diag["closed_loop_abscissa"] = float(np.linalg.eigvals(cl.A).real.max())
    try:
        diag["gamma_verified"] = hinf_norm(cl, timeout=spec.timeout_s)
    except (SlycotTimeout, SlycotFailure, SlycotCrash) as exc:
        diag["gamma_verified"] = None
        diag["norm_check"] = str(exc)
    diag["order_full"] = K.nstates
    if diag["closed_loop_abscissa"] >= 0:
        return result(
            Status.FAILED,
            msg="the closed loop of the generalized plant is not stable; sb10ad's controller does not check out",
        )
    status = Status.OPTIMAL
    if diag["gamma_verified"] is None or abs(diag["gamma_verified"] - out["gamma"]) > 0.02 * out["gamma"] + 1e-9:
        status = Status.INACCURATE
    if spec.reduce_order is not None:
        r = int(spec.reduce_order)
        if not 0 < r < K.nstates:
            raise SynthesisInputError(f"reduce_order must be between 1 and {K.nstates - 1}, got {spec.reduce_order!r}")
        try:
            Kr = ct.balred(ct.ss(K.A, K.B, K.C, K.D), r, method="truncate")
        except Exception as exc:  # balred raises several types; the message is what matters
            return result(Status.FAILED, msg=f"balanced truncation to order {r} failed: {exc}")
        K = ct.ss(
            Kr.A,
            Kr.B,
            Kr.C,
            Kr.D,
            inputs=list(K.input_labels),
            outputs=list(K.output_labels),
            name=spec.name,
            states=[f"xK[{i}]" for i in range(r)],
        )
        clr = gp.close(_gp_controller(gp, K))
        diag["closed_loop_abscissa_reduced"] = float(np.linalg.eigvals(clr.A).real.max())
        diag["order"] = r
        if diag["closed_loop_abscissa_reduced"] >= 0:
            return result(Status.FAILED, msg=f"the order-{r} controller does not stabilize the design model")
        try:
            diag["gamma_reduced"] = hinf_norm(clr, timeout=spec.timeout_s)
        except (SlycotTimeout, SlycotFailure, SlycotCrash) as exc:
            diag["gamma_reduced"] = None
            diag["norm_check"] = str(exc)
    else:
        diag["order"] = K.nstates
    return result(status, K)


register_method("hinf", HinfSpec, design_hinf)
