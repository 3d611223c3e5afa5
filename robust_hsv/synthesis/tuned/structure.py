"""The tuned controller's structure: one stage table gives its state space and its frequency response.

Part of :mod:`robust_hsv.synthesis.tuned` (the package docstring says what the method does).
"""

from __future__ import annotations

import math

import control as ct
import numpy as np

from robust_hsv.synthesis.tuned.spec import SENSOR_KINDS, STAGE_KINDS, TunedSpec
import scipy.linalg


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
    return [
        (s["kind"], {k: values[f"stage{i}.{k}"] for k in STAGE_KINDS[s["kind"]]}) for i, s in enumerate(spec.stages, 1)
    ]


def _input_rows(spec: TunedSpec, v: dict):
    """(g, gi): proportional input row and the integral's input row over the measured signals."""
    if len(spec.stations) == 1:
        bt, bq = np.array([1.0, 0.0]), np.array([0.0, 1.0])
    else:
        b, c = v.get("b_theta", 0.0), v.get("b_q", 0.0)
        bt, bq = np.array([1 - b, 0.0, b, 0.0]), np.array([0.0, 1 - c, 0.0, c])
    extra = [name for name in ("k_az", "k_wing") if name in spec.gains]  # the inputs after the gyros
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
        a, b, c, d = (
            _second_order(*model)
            if model is not None
            else (np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((1, 0)), np.ones((1, 1)))
        )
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
    return ct.ss(A, B, C, D, inputs=list(spec.signals()), outputs=["delta_cmd"], name=spec.name.replace("-", "_"), **kw)


def controller_response(spec: TunedSpec, values: dict, s: np.ndarray) -> np.ndarray:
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
            f = f * (s * s / zf**2 + 2 * zd * s / zf + 1) / (s * s / pf**2 + 2 * pd * s / pf + 1)
    sens = np.array([_sensor_response(spec.sensor, _kind(x), s) for x in spec.signals()])
    rows = g[:, None] + (ki * gi[:, None] / s[None] if ki else 0.0)
    return rows * sens * f[None]
