"""Validation of a design on the full 21-state model of every member: ``validate(design, members) -> ValidationReport``.

Whatever model a design was made on, it is judged here on the full plant,
through the signals it really measures (state feedback: the states it names,
zero gain on the rest; output feedback: the sensor outputs):

- stability and the spectral abscissa (on stacked arrays of all members);
- the closed-loop pitch/plunge poles, and each of the seven elastic modes
  matched to its own open-loop mode by root-locus continuation
  (:func:`robust_hsv.modes.classify_poles`), with frequency and damping open
  and closed loop;
- the actuator: peak wing deflection a2 and rate a3 in the response to a
  pitch disturbance, by default a step pitching moment equal to the
  aerodynamic moment of 1 deg of angle of attack (or, on request, a 1 deg
  initial attitude offset), against limits (defaults 30 deg and 100 deg/s);
- loop margins with the loop broken at the actuator command (L = -K G): every
  gain and phase crossing, the disk margin, the delay margin; each elastic mode
  gain-stabilized (|L| below -8 dB in a +-15 % band around it) or
  phase-stabilized (every crossing in the band with at least 60 deg of phase
  margin), and every crossing outside those bands -- the rigid-body crossings,
  and any between or above the modes, such as one at the actuator's 270 rad/s
  resonance -- against the rigid-body 6 dB / 45 deg, MIL-F-9490D style,
  thresholds as parameters;
- the robust stability margin over the uncertainty layer (per Mach,
  :mod:`robust_hsv.robustness`).

The worst case over the members is what a design is ranked by.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import scipy.linalg

from .errors import InputError
from .loops import closed_loop_A_stack, measurement_matrices
from .modes import classify_poles, modal_basis

__all__ = ["Limits", "Requirements", "Margins", "ElasticModeResult", "MemberResult", "ValidationReport",
           "validate", "loop_margins", "disturbance_response", "stability_sweep"]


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
        stage turns that into a rate of about 30.6 K_theta deg/s (300-400
        deg/s for the reference LQR and LMI gains).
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
            if not isinstance(v, (int, float)) or not math.isfinite(v) or v <= 0:
                raise InputError(f"limit {k} must be a positive number, got {v!r}")


@dataclass(frozen=True)
class Requirements:
    """Margin requirements (MIL-F-9490D style)."""

    rigid_gain_margin_db: float = 6.0
    rigid_phase_margin_deg: float = 45.0
    elastic_gain_stabilization_db: float = 8.0
    elastic_phase_margin_deg: float = 60.0
    elastic_band: float = 0.15  # +- relative band around each elastic mode; crossings outside every band are
    #                             held to the rigid-body margins


@dataclass(frozen=True)
class ElasticModeResult:
    """One elastic mode, open and closed loop, and how the loop treats it."""

    mode: int
    ol_hz: float
    ol_damping: float
    cl_hz: float
    cl_damping: float
    peak_loop_gain_db: float
    stabilization: str  # 'gain', 'phase', 'insufficient', 'unstable'

    @property
    def damping_change(self) -> float:
        return self.cl_damping - self.ol_damping


@dataclass(frozen=True)
class Margins:
    """Margins of the loop broken at the actuator command.

    gain_crossings: (w rad/s, phase margin deg); phase_crossings: (w rad/s,
    gain margin dB, positive: gain may rise by that much, negative: fall).
    rigid_gain_margin_db / rigid_phase_margin_deg: the smallest over every
    crossing outside the elastic-mode bands (the rigid-body crossings and any
    between or above the modes); inf when there is none.
    """

    gain_crossings: tuple
    phase_crossings: tuple
    rigid_gain_margin_db: float
    rigid_phase_margin_deg: float
    disk_margin: float
    disk_gain_margin_db: float
    disk_phase_margin_deg: float
    delay_margin_s: float
    failures: tuple
    rigid_gain_margin_w: float = float("nan")   # rad/s of the crossing that sets rigid_gain_margin_db
    rigid_phase_margin_w: float = float("nan")  # rad/s of the crossing that sets rigid_phase_margin_deg

    @property
    def meets(self) -> bool:
        return not self.failures


@dataclass(frozen=True)
class MemberResult:
    """A design on one member's full model."""

    name: str
    mach: float
    alpha0: float
    stable: bool
    spectral_abscissa: float
    poles: object           # ModeTable of the closed loop
    open_loop: object       # ModeTable of the plant
    elastic: tuple
    peak_deflection_deg: float
    peak_rate_deg_s: float
    within_limits: bool
    margins: Margins | None
    response: dict = field(default_factory=dict, repr=False)  # t, theta_deg, a2_deg, a3_deg_s
    loop: dict = field(default_factory=dict, repr=False)      # w (rad/s), L (complex): the broken loop

    @property
    def min_elastic_damping(self) -> float:
        return min(e.cl_damping for e in self.elastic)

    @property
    def ol_min_elastic_damping(self) -> float:
        return min(e.ol_damping for e in self.elastic)

    @property
    def pitch_poles(self) -> tuple:
        return self.poles.of_kind("pitch")

    @property
    def worst_pitch_real(self) -> float:
        return max(p.s.real for p in self.pitch_poles)


@dataclass(frozen=True)
class ValidationReport:
    """Every member's result, the robust margins per Mach, and the worst cases."""

    design: object
    members: tuple
    robust: dict
    limits: Limits
    requirements: Requirements

    @property
    def stable_all(self) -> bool:
        return all(m.stable for m in self.members)

    @property
    def worst_abscissa(self) -> float:
        return max(m.spectral_abscissa for m in self.members)

    @property
    def worst_pitch_real(self) -> float:
        return max(m.worst_pitch_real for m in self.members)

    @property
    def min_elastic_damping(self) -> float:
        return min(m.min_elastic_damping for m in self.members)

    @property
    def ol_min_elastic_damping(self) -> float:
        return min(m.ol_min_elastic_damping for m in self.members)

    def _margin(self, attr, fn=min):
        vals = [getattr(m.margins, attr) for m in self.members if m.margins is not None]
        return fn(vals) if vals else float("nan")

    @property
    def gain_margin_db(self) -> float:
        return self._margin("rigid_gain_margin_db")

    @property
    def phase_margin_deg(self) -> float:
        return self._margin("rigid_phase_margin_deg")

    @property
    def disk_margin(self) -> float:
        return self._margin("disk_margin")

    @property
    def delay_margin_s(self) -> float:
        return self._margin("delay_margin_s")

    @property
    def peak_deflection_deg(self) -> float:
        return max(m.peak_deflection_deg for m in self.members)

    @property
    def peak_rate_deg_s(self) -> float:
        return max(m.peak_rate_deg_s for m in self.members)

    @property
    def robust_lower(self) -> float:
        return min((r.lower for r in self.robust.values()), default=float("nan"))

    @property
    def robust_upper(self) -> float:
        return min((r.upper for r in self.robust.values()), default=float("nan"))

    def failures(self) -> list:
        """What fails, worst first: instability, then limits and margin requirements."""
        out = []
        unstable = [m.name for m in self.members if not m.stable]
        if unstable:
            out.append(f"unstable on {len(unstable)}/{len(self.members)} ({', '.join(unstable[:3])}"
                       f"{', ...' if len(unstable) > 3 else ''})")
        over = [m.name for m in self.members if m.stable and not m.within_limits]
        if over:
            out.append(f"actuator limits exceeded on {len(over)} ({over[0]})")
        req, n = self.requirements, len(self.members)
        st = [m for m in self.members if m.stable and m.margins is not None]
        for attr, lim, what, unit in (("rigid_gain_margin_db", req.rigid_gain_margin_db, "rigid-body GM", "dB"),
                                      ("rigid_phase_margin_deg", req.rigid_phase_margin_deg, "rigid-body PM", "deg")):
            bad = [m for m in st if getattr(m.margins, attr) < lim]
            if bad:
                w = min(bad, key=lambda m: getattr(m.margins, attr))
                at = getattr(w.margins, attr.replace("_db", "_w").replace("_deg", "_w"))
                out.append(f"{what} < {lim:g} {unit} on {len(bad)}/{n} (worst {getattr(w.margins, attr):.1f} {unit} "
                           f"at {at:.3g} rad/s, {w.name})")
        weak = sorted({e.mode for m in st for e in m.elastic if e.stabilization == "insufficient"})
        if weak:
            k = sum(any(e.stabilization == "insufficient" for e in m.elastic) for m in st)
            out.append(f"elastic mode(s) {weak} neither gain-stabilized by {req.elastic_gain_stabilization_db:g} dB nor "
                       f"phase-stabilized with {req.elastic_phase_margin_deg:g} deg on {k}/{n}")
        if self.robust and self.robust_lower < 1.0:
            out.append(f"robust margin lower bound {self.robust_lower:.3g} < 1 (the alpha0 spread is not covered with proof)")
        return out

    @property
    def verdict(self) -> str:
        f = self.failures()
        if not self.stable_all:
            return "FAIL: " + "; ".join(f)
        if f:
            return "WARN: stable on all members, but " + "; ".join(f)
        rob = f", robust k in [{self.robust_lower:.2g}, {self.robust_upper:.2g}]" if self.robust else ""
        gm = f"{self.gain_margin_db:.1f} dB" if math.isfinite(self.gain_margin_db) else "none"
        pm = f"{self.phase_margin_deg:.0f} deg" if math.isfinite(self.phase_margin_deg) else "none"
        note = " (no crossing outside the elastic-mode bands)" if "none" in (gm, pm) else ""
        return (f"PASS: stable on all {len(self.members)}, elastic damping >= {100 * self.min_elastic_damping:.2f} % "
                f"(open loop {100 * self.ol_min_elastic_damping:.2f} %), rigid GM {gm} / PM {pm}{note}{rob}")


# ----------------------------------------------------------------------------- pieces

def _freq_grid(ol_table) -> np.ndarray:
    base = np.geomspace(1e-2, 2e3, 1500)
    dense = [p.freq_rad_s * np.linspace(0.8, 1.2, 161) for p in ol_table.elastic]
    return np.unique(np.concatenate([base] + dense))


def _freqresp(A, B, C, D, w, chunk=400) -> np.ndarray:
    """C (jw - A)^-1 B + D on a grid: shape (len(w), ny, nu)."""
    n = A.shape[0]
    if n == 0:
        return np.broadcast_to(D, (len(w),) + D.shape).astype(complex)
    out = []
    I = np.eye(n)
    for k in range(0, len(w), chunk):
        ws = w[k:k + chunk]
        M = 1j * ws[:, None, None] * I[None] - A[None]
        X = np.linalg.solve(M, np.broadcast_to(B, (len(ws),) + B.shape))
        out.append(C[None] @ X + D[None])
    return np.concatenate(out)


def loop_frequency_response(G, K, w) -> np.ndarray:
    """L(jw) = -K(jw) G_y(jw) for the loop broken at the actuator command (SISO)."""
    Cy, Dy = measurement_matrices(G, list(K.input_labels))
    Gy = _freqresp(G.A, G.B, Cy, Dy, w)  # (F, m, 1)
    Kw = _freqresp(K.A, K.B, K.C, K.D, w)  # (F, 1, m)
    return -(Kw @ Gy)[:, 0, 0]


def _interp(w, y, k):
    """Linear interpolation in log w of the zero of y between samples k and k+1."""
    y0, y1 = y[k], y[k + 1]
    f = y0 / (y0 - y1) if y1 != y0 else 0.5
    return float(np.exp(np.log(w[k]) + f * (np.log(w[k + 1]) - np.log(w[k])))), f


def loop_margins(L: np.ndarray, w: np.ndarray, *, ol_elastic=(), req: Requirements = Requirements(),
                 stable: bool = True):
    """Margins of a SISO loop L(jw) on a grid (negative-feedback convention, 1 + L = 0 at instability).

    Returns
    -------
    Margins, list of (mode, peak dB, stabilization)
    """
    mag = np.abs(L)
    ph = np.unwrap(np.angle(L))
    gcs, pcs = [], []
    lm = np.log(np.maximum(mag, 1e-300))
    for k in np.nonzero(np.sign(lm[:-1]) != np.sign(lm[1:]))[0]:
        wc, f = _interp(w, lm, k)
        phase = ph[k] + f * (ph[k + 1] - ph[k])
        pm = (math.degrees(phase) + 180.0 + 180.0) % 360.0 - 180.0  # wrapped to (-180, 180]
        gcs.append((wc, pm, phase))
    # phase crossings: unwrapped phase through -180 + 360 k
    levels = np.arange(math.floor((ph.min() - math.pi) / (2 * math.pi)) - 1,
                       math.ceil((ph.max() + math.pi) / (2 * math.pi)) + 2) * 2 * math.pi - math.pi
    for lev in levels:
        y = ph - lev
        for k in np.nonzero(np.sign(y[:-1]) != np.sign(y[1:]))[0]:
            wc, f = _interp(w, y, k)
            m = math.exp(lm[k] + f * (lm[k + 1] - lm[k]))
            pcs.append((wc, -20.0 * math.log10(m)))
    pcs.sort()
    bands = [((1 - req.elastic_band) * p.freq_rad_s, (1 + req.elastic_band) * p.freq_rad_s) for p in ol_elastic]

    def rigid(wc):  # not an elastic-mode crossing: held to the rigid-body requirement
        return not any(lo <= wc <= hi for lo, hi in bands)

    rgm = [(abs(g), wc) for wc, g in pcs if rigid(wc)]
    rpm = [(abs(pm), wc) for wc, pm, _ in gcs if rigid(wc)]
    rigid_gm, rigid_gm_w = min(rgm) if rgm else (float("inf"), float("nan"))
    rigid_pm, rigid_pm_w = min(rpm) if rpm else (float("inf"), float("nan"))
    # disk margin (balanced, sigma = 0): alpha = 2 min |1 + L| / |1 - L|
    ratio = np.abs(1 + L) / np.maximum(np.abs(1 - L), 1e-300)
    alpha = float(2 * np.min(ratio))
    if alpha < 2:
        dgm = 20 * math.log10((1 + alpha / 2) / (1 - alpha / 2))
    else:
        dgm = float("inf")
    dpm = math.degrees(2 * math.atan(alpha / 2))
    # delay margin: the smallest extra lag w tau that takes a gain crossing to -180 (mod 360)
    taus = []
    for wc, _, phase in gcs:
        lag = (math.degrees(phase) + 180.0) % 360.0
        taus.append(math.radians(lag) / wc)
    delay = min(taus) if taus else float("inf")
    failures = []
    if not stable:
        failures.append("closed loop unstable: margins do not apply")
    if rigid_gm < req.rigid_gain_margin_db:
        failures.append(f"rigid-body gain margin {rigid_gm:.1f} dB at {rigid_gm_w:.3g} rad/s < {req.rigid_gain_margin_db:g} dB")
    if rigid_pm < req.rigid_phase_margin_deg:
        failures.append(f"rigid-body phase margin {rigid_pm:.0f} deg at {rigid_pm_w:.3g} rad/s < {req.rigid_phase_margin_deg:g} deg")
    elastic = []
    for p, (lo, hi) in zip(ol_elastic, bands):
        band = (w >= lo) & (w <= hi)
        peak = 20 * math.log10(max(np.max(mag[band]), 1e-300)) if np.any(band) else -np.inf
        if peak <= -req.elastic_gain_stabilization_db:
            how = "gain"
        else:
            in_band = [abs(pm) for wc, pm, _ in gcs if lo <= wc <= hi]
            how = "phase" if stable and all(x >= req.elastic_phase_margin_deg for x in in_band) else "insufficient"
            if how == "insufficient":
                failures.append(f"elastic mode {p.mode}: |L| peaks at {peak:.1f} dB (> -{req.elastic_gain_stabilization_db:g})"
                                f" without {req.elastic_phase_margin_deg:g} deg of phase margin")
        elastic.append((p.mode, peak, how))
    margins = Margins(tuple((wc, pm) for wc, pm, _ in gcs), tuple(pcs), rigid_gm, rigid_pm, alpha, dgm, dpm, delay,
                      tuple(failures), rigid_gm_w, rigid_pm_w)
    return margins, elastic


def disturbance_response(A: np.ndarray, limits: Limits, *, m_alpha: float = 0.0, i_theta=1, i_thetadot=10,
                         i_a2=19, i_a3=20) -> dict:
    """Response of a closed loop (plant states first) to the pitch disturbance of ``limits``.

    ``m_alpha`` is the plant's A[thetaddot, theta] (rad/s^2 per rad), used by
    the 'moment' disturbance. Returns time (s), theta (deg), a2 (deg), a3 (deg/s).
    The response is computed exactly on the time grid (matrix exponential of
    the closed loop augmented with the constant disturbance).
    """
    n = A.shape[0]
    nt = int(round(limits.t_final_s / limits.dt_s)) + 1
    M = np.zeros((n + 1, n + 1))
    M[:n, :n] = A
    x = np.zeros(n + 1)
    if limits.disturbance == "moment":
        M[i_thetadot, n] = m_alpha * math.radians(limits.disturbance_deg)
        x[n] = 1.0
    else:
        x[i_theta] = math.radians(limits.disturbance_deg)
    Phi = scipy.linalg.expm(M * limits.dt_s)
    X = np.empty((nt, n + 1))
    for k in range(nt):
        X[k] = x
        x = Phi @ x
    t = np.arange(nt) * limits.dt_s
    deg = math.degrees(1.0)
    return {"t": t, "theta_deg": X[:, i_theta] * deg, "a2_deg": X[:, i_a2] * deg, "a3_deg_s": X[:, i_a3] * deg}


def stability_sweep(K, As, Bs, Cy, Dy) -> np.ndarray:
    """Spectral abscissa of the closed loop for many plants at once (stacked arrays); for Monte Carlo sweeps."""
    Acl = closed_loop_A_stack(As, Bs, Cy, Dy, K)
    return np.max(np.linalg.eigvals(Acl).real, axis=1)


# ----------------------------------------------------------------------------- validate

def _members(members):
    ms = [members] if hasattr(members, "sys") else list(members)
    if not ms or not all(hasattr(m, "sys") and hasattr(m, "mach") for m in ms):
        raise TypeError("validate() takes a Family, a Member or a list of Members")
    return ms


def validate(design, members, *, limits: Limits = Limits(), requirements: Requirements = Requirements(),
             robust: bool = True, uncertainty=None, progress=None) -> ValidationReport:
    """Judge a design on the full model of every member.

    Parameters
    ----------
    design : Design
        Must carry a controller (``design.ok``).
    members : Family, Member or list of Members
        With the sensor outputs the controller measures.
    limits, requirements : Limits, Requirements
    robust : bool
        Compute the robust stability margin (per Mach).
    uncertainty : dict {mach: UncertainLFT} or callable(mach, members) -> UncertainLFT, optional
        Default: the alpha0 model of each Mach's members (k = 1 is their spread).
    progress : callable(str), optional
        Called with a short message per step.

    Returns
    -------
    ValidationReport
    """
    if not getattr(design, "ok", False) or design.controller is None:
        raise InputError(f"design {getattr(design, 'name', design)!r} has no controller "
                         f"(status {getattr(getattr(design, 'status', None), 'value', None)}); nothing to validate")
    K = design.controller
    ms = _members(members)
    note = progress or (lambda s: None)
    # stacked eigen-analysis of every member's closed loop
    Cys, Dys = zip(*(measurement_matrices(m.sys, list(K.input_labels)) for m in ms))
    Acl = closed_loop_A_stack(np.stack([m.A for m in ms]), np.stack([m.B for m in ms]), np.stack(Cys), np.stack(Dys), K)
    absc = np.max(np.linalg.eigvals(Acl).real, axis=1)
    results = []
    for i, m in enumerate(ms):
        note(f"{design.name}: {m.name}")
        basis = modal_basis(m.sys)
        ol = basis.table()
        cl = classify_poles(Acl[i], reference=basis)
        stable = bool(absc[i] < 0)
        w = _freq_grid(ol)
        L = loop_frequency_response(m.sys, K, w)
        margins, el_stab = loop_margins(L, w, ol_elastic=ol.elastic, req=requirements, stable=stable)
        elastic = []
        for (mode, peak, how), po in zip(el_stab, ol.elastic):
            pc = cl.elastic_mode(mode)
            elastic.append(ElasticModeResult(mode, po.freq_hz, po.damping, pc.freq_hz, pc.damping, peak,
                                             how if pc.s.real < 0 else "unstable"))
        if stable:
            resp = disturbance_response(Acl[i], limits, m_alpha=float(m.A[10, 1]))
            pk_d = float(np.max(np.abs(resp["a2_deg"])))
            pk_r = float(np.max(np.abs(resp["a3_deg_s"])))
        else:
            resp, pk_d, pk_r = {}, float("inf"), float("inf")
        within = pk_d <= limits.max_deflection_deg and pk_r <= limits.max_rate_deg_s
        results.append(MemberResult(m.name, m.mach, m.alpha0, stable, float(absc[i]), cl, ol, tuple(elastic),
                                    pk_d, pk_r, within, margins, resp, {"w": w, "L": L}))
    rob = {}
    if robust:
        from .robustness import robust_margin
        from .uncertainty import affine_from_family

        for mach in sorted({m.mach for m in ms}):
            sub = [m for m in ms if m.mach == mach]
            if callable(uncertainty):
                unc = uncertainty(mach, sub)
            elif isinstance(uncertainty, dict):
                unc = uncertainty.get(mach)
            else:
                if len({m.alpha0 for m in sub}) < 2:
                    continue
                unc = affine_from_family(_FamilyView(sub, getattr(members, "data", None)), mach).lft()
            if unc is None:
                continue
            note(f"{design.name}: robust margin at Mach {mach:g}")
            rob[mach] = robust_margin(unc, K)
    return ValidationReport(design, tuple(results), rob, limits, requirements)


class _FamilyView(list):
    """Members of one Mach that answer like a Family for affine_from_family (which needs the plant data)."""

    def __init__(self, members, data=None):
        super().__init__(members)
        if data is None:
            from .data import load_plant_data

            data = load_plant_data()
            if data.identity != self[0].data_identity:
                raise InputError("the members come from other plant data than the default: pass the Family itself, "
                                 "or uncertainty= explicitly")
        self.data = data
