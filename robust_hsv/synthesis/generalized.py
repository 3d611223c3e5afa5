"""The H-infinity generalized plant (named partitions), the mixed-sensitivity helper and the assumption checks.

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

Why W2 is a roll-off weight, and how the controller's inputs are signed:
:mod:`.hinf`.
"""

from __future__ import annotations

from dataclasses import dataclass

import control as ct
import numpy as np

from robust_hsv.errors import InputError
from robust_hsv.model.sensors import sensor_names
from robust_hsv.synthesis.common import (
    MEASURABLE,
    SynthesisInputError,
    pbh_sigmas,
    pbh_uncontrollable,
    pbh_unobservable,
)
from robust_hsv.synthesis.weights import positive_parameter
from robust_hsv.analysis.interconnection import lower_lft

__all__ = [
    "GeneralizedPlant",
    "HinfAssumptionError",
    "AssumptionReport",
    "MEASURABLE",
    "mixed_sensitivity",
    "check_hinf_assumptions",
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
        return dict(
            A=P.A,
            B1=P.B[:, :nw],
            B2=P.B[:, nw:],
            C1=P.C[:nz],
            C2=P.C[nz:],
            D11=P.D[:nz, :nw],
            D12=P.D[:nz, nw:],
            D21=P.D[nz:, :nw],
            D22=P.D[nz:, nw:],
        )

    def close(self, K: ct.StateSpace) -> ct.StateSpace:
        """The closed loop w -> z with the controller K (inputs y, outputs u), u = K y (positive feedback
        convention)."""
        p = self.parts()
        if K.ninputs != len(self.y) or K.noutputs != len(self.u):
            raise InputError(
                f"K must map {len(self.y)} measurements to {len(self.u)} controls, got {K.ninputs}->{K.noutputs}"
            )
        Acl, Bcl, Ccl, Dcl = lower_lft(
            *(p[k] for k in ("A", "B1", "B2", "C1", "C2", "D11", "D12", "D21", "D22")), K.A, K.B, K.C, K.D
        )
        return ct.ss(Acl, Bcl, Ccl, Dcl, inputs=list(self.w), outputs=list(self.z))


# ----------------------------------------------------------------------------- weights


def _measured_names(station) -> dict:
    """Plant output names of what an output-feedback design may measure (pitch sensors at a station, wing position)."""
    th, q, az = sensor_names(float(station))
    return {"theta": th, "q": q, "az": az, "wing_pos": "wing_pos"}


def mixed_sensitivity(
    G: ct.StateSpace, *, station, W1, W2, W3=None, measure=("theta", "q"), noise=None, input_sensitivity=None
) -> GeneralizedPlant:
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
        raise SynthesisInputError(
            f"measure must list distinct signals from {MEASURABLE} including 'theta', got {measure}"
        )
    names = _measured_names(station)
    th = names["theta"]
    missing = [names[m] for m in measure if names[m] not in G.output_index]
    if missing:
        raise SynthesisInputError(
            f"the model has no output(s) {missing}: build the family with sensor_stations=({station:g},)"
        )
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
        wsi = positive_parameter(input_sensitivity, "input_sensitivity")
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


def check_hinf_assumptions(
    gp: GeneralizedPlant, *, detect_rtol: float = 1e-6, axis_margin: float = 0.0, axis_tol: float = 1e-6
) -> AssumptionReport:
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
    items.append(
        (
            "(A0) the plunge state h is not in the design model (a modelling rule)",
            not has_h,
            "h has a pole next to the origin that pitch sensors barely see: no controller can move it and the "
            "Riccati equations lose conditioning; drop it (h='drop'), it is an outer-loop quantity",
        )
    )
    unst = pbh_uncontrollable(A, p["B2"], margin=axis_margin, rtol=detect_rtol)
    items.append(
        (
            "(A1) (A, B2) stabilizable",
            not unst,
            f"mode(s) at {[_c(l) for l, _ in unst]} rad/s (unstable or on the axis) cannot be moved by {list(gp.u)}",
        )
    )
    undet = pbh_unobservable(A, p["C2"], margin=axis_margin, rtol=detect_rtol)
    items.append(
        (
            "(A1) (C2, A) detectable",
            not undet,
            f"mode(s) at {[_c(l) for l, _ in undet]} rad/s (unstable or on the axis) are (nearly) invisible to "
            f"{list(gp.y)} (PBH sigma {[f'{s:.1e}' for _, s in undet]})",
        )
    )
    s12 = np.linalg.svd(p["D12"], compute_uv=False)
    ok12 = p["D12"].shape[0] >= p["D12"].shape[1] and s12.size and s12[-1] > 1e-8 * max(1.0, s12[0])
    items.append(
        (
            "(A2) D12 full column rank",
            bool(ok12),
            "the control is not weighted at high frequency: give the KS weight W2 a nonzero high-frequency gain",
        )
    )
    s21 = np.linalg.svd(p["D21"], compute_uv=False)
    ok21 = p["D21"].shape[1] >= p["D21"].shape[0] and s21.size and s21[-1] > 1e-8 * max(1.0, s21[0])
    items.append(
        ("(A2) D21 full row rank", bool(ok21), "a measurement has no noise: give every measured signal a noise weight")
    )
    z12 = _axis_zeros(A, p["B2"], p["C1"], p["D12"], tol=axis_tol) if ok12 else []
    items.append(
        (
            "(A3) P12 has no imaginary-axis zeros",
            not z12,
            f"zero(s) at {[_c(z) for z in z12]}: a weight or plant mode on the axis (move weight poles off it)",
        )
    )
    z21 = _axis_zeros(A.T, p["C2"].T, p["B1"].T, p["D21"].T, tol=axis_tol) if ok21 else []
    items.append(
        (
            "(A4) P21 has no imaginary-axis zeros",
            not z21,
            f"zero(s) at {[_c(z) for z in z21]}: an exogenous input does not reach the measurements near that "
            "frequency",
        )
    )
    return AssumptionReport(tuple(items))


def _c(z):
    z = complex(z)
    return round(z.real, 6) if abs(z.imag) < 1e-12 else complex(round(z.real, 6), round(z.imag, 6))


# ----------------------------------------------------------------------------- norm
