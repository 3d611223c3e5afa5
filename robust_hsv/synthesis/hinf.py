"""H-infinity output feedback from pitch sensors, through slycot: ``design_hinf(members, spec) -> Design``.

The generalized plant is a type with named partitions (never bare
nmeas/ncon integers)::

             w  (exogenous: reference, sensor noise)    z  (weighted errors)
            ---------------------+         +--------------------->
                                 v         |
                              +---------------+
                              |       P       |
                              +---------------+
                                 ^         |
            u = delta_cmd        |         |  y (what the controller measures)
                              +---------------+
                              |       K       |
                              +---------------+

and the mixed-sensitivity helper builds P from a design model, the pitch
sensors at one fuselage station and three weights::

    e   = r - (theta_x + n_theta)           the tracked attitude error
    y   = [e, q_x + n_q (, az_x + n_az)]     what K sees
    z_S = W1 e,   z_KS = W2 u,   (z_T = W3 theta_x)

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

from .registry import register_method
from ..errors import InputError
from ..scaling import balancing_scaling
from ..sensors import sensor_names
from ._slycot import SlycotCrash, SlycotFailure, SlycotTimeout, hinf_sb10ad, run_with_timeout
from .common import SynthesisInputError, pbh_sigmas, pbh_uncontrollable, pbh_unobservable, pick_member, timer
from .design import Design, DesignModelInfo, Status
from .models import design_model

__all__ = [
    "GeneralizedPlant", "HinfSpec", "HinfAssumptionError", "AssumptionReport",
    "performance_weight", "rolloff_weight", "complementary_weight",
    "mixed_sensitivity", "check_hinf_assumptions", "design_hinf", "hinf_norm",
]


class HinfAssumptionError(SynthesisInputError):
    """The generalized plant violates H-infinity assumptions; the message names each and what it means."""


@dataclass(frozen=True)
class GeneralizedPlant:
    """A plant with named exogenous inputs w, controls u, errors z and measurements y.

    ``P`` has inputs ``w + u`` and outputs ``z + y`` in that order.
    ``sensor_signs`` maps each measurement in y to (plant output, sign) for
    turning a controller of this P into one fed by the plant's sensors.
    """

    P: ct.StateSpace
    w: tuple
    u: tuple
    z: tuple
    y: tuple
    sensor_signs: tuple = ()
    plant_states: tuple = ()

    def __post_init__(self):
        if tuple(self.P.input_labels) != tuple(self.w) + tuple(self.u):
            raise InputError(f"P's inputs {list(self.P.input_labels)} must be w + u = {list(self.w) + list(self.u)}")
        if tuple(self.P.output_labels) != tuple(self.z) + tuple(self.y):
            raise InputError(f"P's outputs {list(self.P.output_labels)} must be z + y = {list(self.z) + list(self.y)}")
        if not self.u or not self.y:
            raise InputError("a generalized plant needs at least one control u and one measurement y")

    @property
    def nw(self) -> int:
        return len(self.w)

    @property
    def nz(self) -> int:
        return len(self.z)

    def parts(self) -> dict:
        """A, B1, B2, C1, C2, D11, D12, D21, D22."""
        P, nw, nz = self.P, self.nw, self.nz
        return dict(A=P.A, B1=P.B[:, :nw], B2=P.B[:, nw:], C1=P.C[:nz], C2=P.C[nz:],
                    D11=P.D[:nz, :nw], D12=P.D[:nz, nw:], D21=P.D[nz:, :nw], D22=P.D[nz:, nw:])

    def close(self, K: ct.StateSpace) -> ct.StateSpace:
        """The closed loop w -> z with the controller K (inputs y, outputs u), u = K y (positive feedback convention)."""
        p = self.parts()
        if K.ninputs != len(self.y) or K.noutputs != len(self.u):
            raise InputError(f"K must map {len(self.y)} measurements to {len(self.u)} controls, got {K.ninputs}->{K.noutputs}")
        if np.any(p["D22"]):
            raise InputError("D22 != 0 is not supported here")
        A, B1, B2, C1, C2, D11, D12, D21 = (p[k] for k in ("A", "B1", "B2", "C1", "C2", "D11", "D12", "D21"))
        Ak, Bk, Ck, Dk = K.A, K.B, K.C, K.D
        Acl = np.block([[A + B2 @ Dk @ C2, B2 @ Ck], [Bk @ C2, Ak]])
        Bcl = np.vstack([B1 + B2 @ Dk @ D21, Bk @ D21])
        Ccl = np.hstack([C1 + D12 @ Dk @ C2, D12 @ Ck])
        Dcl = D11 + D12 @ Dk @ D21
        return ct.ss(Acl, Bcl, Ccl, Dcl, inputs=list(self.w), outputs=list(self.z))


# ----------------------------------------------------------------------------- weights

def _pos(x, name):
    x = float(x)
    if not np.isfinite(x) or x <= 0:
        raise SynthesisInputError(f"weight parameter {name} must be a positive number, got {x!r}")
    return x


def performance_weight(M=2.0, wb=1.0, A=1e-3) -> ct.TransferFunction:
    """W1(s) = (s/M + wb) / (s + wb A): |S| below A at low frequency, bandwidth about wb rad/s, peak below M."""
    M, wb, A = _pos(M, "M"), _pos(wb, "wb"), _pos(A, "A")
    return ct.tf([1.0 / M, wb], [1.0, wb * A])


def rolloff_weight(k_lo=0.05, w_a=5.0, k_hf=5.0, order=1) -> ct.TransferFunction:
    """W2(s) = k_lo ((s/w_a + 1) / (s/w_b + 1))^order, w_b = w_a (k_hf / k_lo)^(1/order).

    Gain k_lo at low frequency, k_hf at high frequency, rising 20*order dB
    per decade from w_a: the controller gain is then bounded by gamma/|W2|
    across the elastic band (gain stabilization of the elastic modes).
    """
    k_lo, w_a, k_hf = _pos(k_lo, "k_lo"), _pos(w_a, "w_a"), _pos(k_hf, "k_hf")
    if order not in (1, 2, 3):
        raise SynthesisInputError(f"rolloff order must be 1, 2 or 3, got {order!r}")
    w_b = w_a * (k_hf / k_lo) ** (1.0 / order)
    W = ct.tf([k_lo], [1.0])
    for _ in range(order):
        W = W * ct.tf([1.0 / w_a, 1.0], [1.0 / w_b, 1.0])
    return W


def complementary_weight(M=2.0, wbt=20.0, A=1e-2) -> ct.TransferFunction:
    """W3(s) = (s + wbt/M) / (A s + wbt): |T| rolled off above about wbt rad/s (biproper, so D is finite)."""
    M, wbt, A = _pos(M, "M"), _pos(wbt, "wbt"), _pos(A, "A")
    return ct.tf([1.0, wbt / M], [A, wbt])


MEASURABLE = ("theta", "q", "az", "wing_pos")


def _measured_names(station) -> dict:
    """Plant output names of what an output-feedback design may measure (pitch sensors at a station, wing position)."""
    th, q, az = sensor_names(float(station))
    return {"theta": th, "q": q, "az": az, "wing_pos": "wing_pos"}


def mixed_sensitivity(G: ct.StateSpace, *, station, W1, W2, W3=None, measure=("theta", "q"),
                      noise=None, input_sensitivity=None) -> GeneralizedPlant:
    """The S / KS (/ T) generalized plant of a design model measured at a fuselage station.

    Parameters
    ----------
    G : control.StateSpace
        A design model (or full plant) with outputs ``theta_x<station>``,
        ``q_x<station>`` (and ``az_x<station>`` if measured); input ``delta_cmd``.
    station : float
        Sensor station, inches from the nose.
    W1, W2, W3 : TransferFunction
        Weights on e (S), u (KS) and theta_x (T); W3 optional.
    measure : tuple of {'theta', 'q', 'az', 'wing_pos'}
        What the controller measures; 'theta' must be among them (it is tracked).
        'wing_pos' is the surface position a2 (an actuator position transducer).
    noise : dict, optional
        Sensor noise sizes {'theta': rad, 'q': rad/s, 'az': in/s^2}; default 1e-3, 1e-3, 1.0.
    input_sensitivity : float, optional
        w_si > 0 adds a disturbance d_u at the plant input and the error
        z_Si = w_si (u + d_u), so that gamma bounds w_si |S_i|, the sensitivity
        of the loop broken at the actuator command: |S_i| <= gamma / w_si is a
        disk margin there (the margins validation checks). Off by default.

    Returns
    -------
    GeneralizedPlant
        w = [r, n_theta, n_q(, n_az)], u = [delta_cmd], z = [z_S, z_KS(, z_T)],
        y = [e, q_x(, az_x)].
    """
    measure = tuple(measure)
    if "theta" not in measure or len(set(measure)) != len(measure) or not set(measure) <= set(MEASURABLE):
        raise SynthesisInputError(f"measure must list distinct signals from {MEASURABLE} including 'theta', got {measure}")
    names = _measured_names(station)
    th = names["theta"]
    missing = [names[m] for m in measure if names[m] not in G.output_index]
    if missing:
        raise SynthesisInputError(f"the model has no output(s) {missing}: build the family with sensor_stations=({station:g},)")
    sizes = {"theta": 1e-3, "q": 1e-3, "az": 1.0, "wing_pos": 1e-3}
    sizes.update(noise or {})
    rows = [G.output_index[names[m]] for m in measure]
    u_in = "u_plant" if input_sensitivity is not None else "delta_cmd"
    Gs = ct.ss(G.A, G.B, G.C[rows], G.D[rows], inputs=[u_in], outputs=[names[m] for m in measure], name="G")
    blocks = [Gs]
    blocks.append(ct.ss(W1, inputs=["e"], outputs=["z_S"], name="W1"))
    blocks.append(ct.ss(W2, inputs=["delta_cmd"], outputs=["z_KS"], name="W2"))
    z = ["z_S", "z_KS"]
    if W3 is not None:
        blocks.append(ct.ss(W3, inputs=[th], outputs=["z_T"], name="W3"))
        z.append("z_T")
    w = ["r"] + [f"n_{m}" for m in measure]
    if input_sensitivity is not None:
        wsi = _pos(input_sensitivity, "input_sensitivity")
        blocks.append(ct.summing_junction(inputs=["delta_cmd", "d_u"], outputs="u_plant", name="sum_u"))
        blocks.append(ct.ss([], [], [], [[wsi]], inputs=["u_plant"], outputs=["z_Si"], name="W_Si"))
        z.append("z_Si")
        w.append("d_u")
    for m in measure:
        blocks.append(ct.ss([], [], [], [[float(sizes[m])]], inputs=[f"n_{m}"], outputs=[f"nn_{m}"], name=f"N_{m}"))
    blocks.append(ct.summing_junction(inputs=["r", f"-{th}", "-nn_theta"], outputs="e", name="sum_e"))
    y = ["e_meas"]
    blocks.append(ct.summing_junction(inputs=["r", f"-{th}", "-nn_theta"], outputs="e_meas", name="sum_em"))
    signs = [(th, -1.0)]
    for m in measure:
        if m == "theta":
            continue
        blocks.append(ct.summing_junction(inputs=[names[m], f"nn_{m}"], outputs=f"{m}_meas", name=f"sum_{m}"))
        y.append(f"{m}_meas")
        signs.append((names[m], 1.0))
    P = ct.interconnect(blocks, inplist=w + ["delta_cmd"], outlist=z + y, check_unused=False)
    P = ct.ss(P.A, P.B, P.C, P.D, inputs=w + ["delta_cmd"], outputs=z + y)
    return GeneralizedPlant(P, tuple(w), ("delta_cmd",), tuple(z), tuple(y), tuple(signs), tuple(G.state_labels))


# ----------------------------------------------------------------------------- assumptions

@dataclass(frozen=True)
class AssumptionReport:
    """Each H-infinity assumption with whether it holds and what a violation means."""

    items: tuple  # (name, ok, message)

    @property
    def ok(self) -> bool:
        return all(ok for _, ok, _ in self.items)

    @property
    def violated(self) -> list:
        return [(n, m) for n, ok, m in self.items if not ok]

    def format(self) -> str:
        return "\n".join(f"  [{'ok' if ok else 'VIOLATED'}] {n}" + ("" if ok else f": {m}") for n, ok, m in self.items)


def _axis_zeros(A, B, C, D, *, tol):
    """Invariant zeros of a tall (A, B, C, D) (D full column rank) with |Re| <= tol (1 + |z|).

    With D^+ the left inverse, the zeros are the unobservable modes of
    (C - D D^+ C, A - B D^+ C); each candidate eigenvalue near the axis is
    PBH-tested.
    """
    Dp = np.linalg.pinv(D)
    Az = A - B @ Dp @ C
    Cz = C - D @ Dp @ C
    return [lam for lam, s in pbh_sigmas(Az.T, Cz.T) if abs(lam.real) <= tol * (1 + abs(lam)) and s < 1e-7]


def check_hinf_assumptions(gp: GeneralizedPlant, *, detect_rtol: float = 1e-6, axis_margin: float = 0.0,
                           axis_tol: float = 1e-6) -> AssumptionReport:
    """Check the assumptions of sb10ad (Glover-Doyle) and say what each violation means.

    (A0) the plunge state h is not in the design model. This is a modelling
    rule on a state's name, not a test of the physics: with h kept the PBH
    detectability test (A1) does not fail (h's pole is seen by the pitch
    sensors, only barely: PBH sigma ~2e-4 against ~1e-2 for the flight-path
    mode, above any threshold that would not also flag the flight-path mode),
    yet sb10ad returns a controller that cannot move that pole (closed loop
    at about -5e-6 rad/s) with a Y-Riccati rcond of 1.6e-10 (1.9e-2 with h
    dropped, measured at Mach 10). The rule says what the numbers cannot;
    (A1) (A, B2) stabilizable and (C2, A) detectable: a PBH test (balanced
    coordinates) on every mode with Re >= -``axis_margin``, with the near-miss
    threshold ``detect_rtol``;
    (A2) D12 full column rank, D21 full row rank;
    (A3) P12 = (A, B2, C1, D12) has no zero on the imaginary axis;
    (A4) P21 = (A, B1, C2, D21) has no zero on the imaginary axis.
    """
    p = gp.parts()
    A = p["A"]
    items = []
    has_h = "h" in gp.plant_states
    items.append(("(A0) the plunge state h is not in the design model (a modelling rule)", not has_h,
                  "h has a pole next to the origin that pitch sensors barely see: no controller can move it and the "
                  "Riccati equations lose conditioning; drop it (h='drop'), it is an outer-loop quantity"))
    unst = pbh_uncontrollable(A, p["B2"], margin=axis_margin, rtol=detect_rtol)
    items.append(("(A1) (A, B2) stabilizable", not unst,
                  f"mode(s) at {[_c(l) for l, _ in unst]} rad/s (unstable or on the axis) cannot be moved by {list(gp.u)}"))
    undet = pbh_unobservable(A, p["C2"], margin=axis_margin, rtol=detect_rtol)
    items.append(("(A1) (C2, A) detectable", not undet,
                  f"mode(s) at {[_c(l) for l, _ in undet]} rad/s (unstable or on the axis) are (nearly) invisible to "
                  f"{list(gp.y)} (PBH sigma {[f'{s:.1e}' for _, s in undet]})"))
    s12 = np.linalg.svd(p["D12"], compute_uv=False)
    ok12 = p["D12"].shape[0] >= p["D12"].shape[1] and s12.size and s12[-1] > 1e-8 * max(1.0, s12[0])
    items.append(("(A2) D12 full column rank", bool(ok12),
                  "the control is not weighted at high frequency: give the KS weight W2 a nonzero high-frequency gain"))
    s21 = np.linalg.svd(p["D21"], compute_uv=False)
    ok21 = p["D21"].shape[1] >= p["D21"].shape[0] and s21.size and s21[-1] > 1e-8 * max(1.0, s21[0])
    items.append(("(A2) D21 full row rank", bool(ok21),
                  "a measurement has no noise: give every measured signal a noise weight"))
    z12 = _axis_zeros(A, p["B2"], p["C1"], p["D12"], tol=axis_tol) if ok12 else []
    items.append(("(A3) P12 has no imaginary-axis zeros", not z12,
                  f"zero(s) at {[_c(z) for z in z12]}: a weight or plant mode on the axis (move weight poles off it)"))
    z21 = _axis_zeros(A.T, p["C2"].T, p["B1"].T, p["D21"].T, tol=axis_tol) if ok21 else []
    items.append(("(A4) P21 has no imaginary-axis zeros", not z21,
                  f"zero(s) at {[_c(z) for z in z21]}: an exogenous input does not reach the measurements near that frequency"))
    return AssumptionReport(tuple(items))


def _c(z):
    z = complex(z)
    return round(z.real, 6) if abs(z.imag) < 1e-12 else complex(round(z.real, 6), round(z.imag, 6))


# ----------------------------------------------------------------------------- norm

def _hinfnorm(A, B, C, D):
    sys = ct.ss(A, B, C, D)
    return float(ct.norm(sys, p="inf", tol=1e-6, print_warning=False))


def hinf_norm(sys: ct.StateSpace, *, timeout: float = 30.0) -> float:
    """The H-infinity norm of a stable system (slycot ab13dd under a time limit); inf when unstable."""
    if np.max(np.linalg.eigvals(sys.A).real, initial=-np.inf) >= 0:
        return float("inf")
    S = balancing_scaling(sys.A) if sys.nstates else None
    A, B, C, D = S.matrices(sys.A, sys.B, sys.C, sys.D) if S is not None else (sys.A, sys.B, sys.C, sys.D)
    return run_with_timeout(_hinfnorm, A, B, C, D, timeout=timeout)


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
            raise SynthesisInputError(f"the members have no output(s) {missing}: build the family with "
                                      f"sensor_stations=({float(spec.station):g},)")
        dm = design_model(member, elastic_modes=spec.elastic_modes, h=spec.h, unmodelled=spec.unmodelled, outputs=outs)
        gp = mixed_sensitivity(dm.sys, station=spec.station, W1=W1, W2=W2, W3=W3, measure=spec.measure, noise=spec.noise,
                               input_sensitivity=spec.input_sensitivity)
        report = check_hinf_assumptions(gp)
    diag["assumptions"] = report.format()
    info = DesignModelInfo(members=((member.mach, member.alpha0),), states=dm.states, h=dm.h,
                           elastic_modes=dm.elastic_modes, unmodelled=dm.unmodelled,
                           sensor_stations=(float(spec.station),), scaling="balance")

    def result(status, ctrl=None, msg=""):
        return Design(spec.name, "hinf", ctrl, info, spec.to_dict(), status, diag, msg, member.data_identity)

    if not report.ok:
        raise HinfAssumptionError(f"spec {spec.name!r}: H-infinity assumptions violated:\n{report.format()}")
    S = balancing_scaling(gp.P.A)
    Ps = S.system(gp.P)
    try:
        out = hinf_sb10ad(Ps.A, Ps.B, Ps.C, Ps.D, ncon=len(gp.u), nmeas=len(gp.y), gamma0=spec.gamma0,
                          gtol=spec.gtol, timeout=spec.timeout_s)
    except SlycotTimeout as exc:
        return result(Status.FAILED, msg=f"{exc}; try a larger timeout_s or better-conditioned weights")
    except SlycotFailure as exc:
        status = Status.INFEASIBLE if exc.info in (6, 7, 8, 12) else Status.FAILED
        return result(status, msg=str(exc))
    diag.update(gamma=out["gamma"], rcond=out["rcond"], solve_time_s=out["time_s"], solver="slycot.sb10ad (job=1)",
                gamma_starts_failed=out["starts"])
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
        return result(Status.FAILED, msg="the closed loop of the generalized plant is not stable; sb10ad's controller "
                                         "does not check out")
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
        K = ct.ss(Kr.A, Kr.B, Kr.C, Kr.D, inputs=list(K.input_labels), outputs=list(K.output_labels), name=spec.name,
                  states=[f"xK[{i}]" for i in range(r)])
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
