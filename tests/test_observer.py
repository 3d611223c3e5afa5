"""Observer-based output feedback (method 'lqg'): the Kalman gain, the separation principle, bad specs."""

import control as ct
import numpy as np
import pytest

import robust_hsv as rh
from robust_hsv.synthesis import Status, SynthesisInputError
from robust_hsv.synthesis.models import design_model
from robust_hsv.synthesis.observer import LQGSpec, design_lqg

REG = {
    "method": "lqr",
    "design_point": [6.0, 2.0],
    "R": 1.0,
    "elastic_modes": [1, 2],
    "h": "drop",
    "Q": {"theta": 100.0, "thetadot": 1.0},
}


@pytest.fixture(scope="module")
def lqg():
    fam = rh.family(machs=[6], alpha0s=[2], sensor_stations=[735.0])
    spec = LQGSpec(name="t", regulator=REG, station=735.0, sensor_noise={"theta": 1e-2, "q": 1e-2})
    return fam, spec, design_lqg(fam, spec)


def test_separation_principle_on_the_design_model(lqg):
    """Closed on its design model, the LQG's poles are the regulator's and the estimator's (separation)."""
    fam, spec, d = lqg
    assert (
        d.status is Status.OPTIMAL
        and d.implementable
        and not rh.design_lqr(fam, rh.LQRSpec(design_point=(6, 2), elastic_modes=(1, 2))).implementable
    )
    dm = design_model(fam[0], elastic_modes=(1, 2), h="drop", outputs=list(spec.signals()))
    K = d.controller
    F = K.C  # delta_cmd = F xhat
    L = K.B
    A, B, C = dm.sys.A, dm.sys.B, dm.sys.C
    cl = np.block([[A, B @ F], [L @ C, K.A]])
    got = np.sort_complex(np.linalg.eigvals(cl))
    want = np.sort_complex(np.concatenate([np.linalg.eigvals(A + B @ F), np.linalg.eigvals(A - L @ C)]))
    assert np.allclose(got, want, rtol=1e-6, atol=1e-6)
    assert d.diagnostics["estimator_abscissa"] < 0 and d.diagnostics["kalman_residual"] < 1e-8


def test_kalman_gain_agrees_with_python_control(lqg):
    """Our balanced-coordinate filter Riccati solution against control.lqe on the same noise model."""
    fam, spec, d = lqg
    dm = design_model(fam[0], elastic_modes=(1, 2), h="drop", outputs=list(spec.signals()))
    A, B, C = dm.sys.A, dm.sys.B, dm.sys.C
    n = A.shape[0]
    e = np.zeros(n)
    e[dm.states.index("thetadot")] = abs(fam[0].A[rh.state_index("thetadot"), rh.state_index("theta")]) * np.radians(
        spec.moment_noise
    )
    G = np.column_stack([B[:, 0] * spec.input_noise, e])
    L_ref, _, _ = ct.lqe(A, G, C, np.eye(2), np.diag([1e-4, 1e-4]))  # python-control; 1e-4 = (1e-2)^2, the sensor_noise
    assert np.allclose(d.controller.B, L_ref, rtol=1e-5, atol=1e-8 * np.abs(L_ref).max())


@pytest.mark.parametrize(
    "bad, words",
    [
        ({"regulator": {"method": "hinf"}}, "state-feedback method"),
        ({"regulator": 5}, "spec table"),
        ({"measure": ("theta", "theta")}, "distinct"),
        ({"sensor_noise": {"theta": 1e-2}}, "one intensity per measured signal"),
        ({"sensor_noise": {"theta": 0.0, "q": 1e-2}}, "> 0"),
        ({"input_noise": 0.0, "moment_noise": 0.0}, "no process noise"),
        ({"station": "735"}, "number of inches"),
    ],
)
def test_bad_lqg_specs(bad, words):
    with pytest.raises(SynthesisInputError, match=words):
        LQGSpec(**{"regulator": REG, **bad})


def test_regulator_errors_name_the_lqg_spec():
    from robust_hsv.errors import InputError

    with pytest.raises(InputError, match="lqg spec 'x' regulator: unknown key 'bogus'"):
        LQGSpec(name="x", regulator={**REG, "bogus": 1})


def test_hinf_filter_hand_case():
    """x' = a x + w, y = x + v, z = f x (unit intensities): the filter Riccati equation
    2 a P + 1 - P^2 (1 - f^2/gamma^2) = 0 has a stabilizing P >= 0 exactly when gamma^2 >= f^2 / (1 + a^2), and
    the error system's H-infinity norm f sqrt(1 + L^2) / |a - L| (its peak is at zero frequency) is below gamma."""
    import math

    from robust_hsv.synthesis.observer import _hinf_filter, _hinf_filter_gamma_min

    a, f = -1.0, 1.0
    A, C, F, W, V = (np.array([[x]]) for x in (a, 1.0, f, 1.0, 1.0))
    gmin = _hinf_filter_gamma_min(A, C, F, W, V)
    assert gmin == pytest.approx(f / math.sqrt(1 + a * a), rel=2e-3)
    assert _hinf_filter(A, C, F, W, V, 0.99 * f / math.sqrt(1 + a * a)) is None
    for g in (1.05 * gmin, 1.5 * gmin, 10 * gmin):
        P = _hinf_filter(A, C, F, W, V, g)[0, 0]
        assert 2 * a * P + 1 - P * P * (1 - f * f / g**2) == pytest.approx(0, abs=1e-9)
        L = P  # L = P C' V^-1
        assert f * math.sqrt(1 + L * L) / abs(a - L) <= g * (1 + 1e-9)


def test_hinf_filter_design_becomes_the_kalman_filter_as_gamma_grows():
    import dataclasses

    from conftest import DESIGNS

    sp = rh.load_spec(DESIGNS / "lqg_hinf_state_m6.toml")
    fam = rh.family(sensor_stations=sp.sensor_stations())
    dk = rh.synthesize(sp, fam)
    dh = rh.synthesize(dataclasses.replace(sp, filter="hinf", hinf_gamma_factor=1e6, name="h"), fam)
    assert dh.ok and dh.diagnostics["filter"] == "hinf" and dh.diagnostics["kalman_residual"] < 1e-10
    assert np.allclose(dh.controller.B, dk.controller.B, rtol=1e-8, atol=1e-10 * np.abs(dk.controller.B).max())
    d15 = rh.synthesize(dataclasses.replace(sp, filter="hinf", hinf_gamma_factor=1.5, name="h15"), fam)
    assert d15.ok and d15.diagnostics["hinf_gamma"] == pytest.approx(1.5 * d15.diagnostics["hinf_gamma_min"])
    assert not np.allclose(d15.controller.B, dk.controller.B, rtol=1e-3)
    with pytest.raises(ValueError, match="filter must be 'kalman' or 'hinf'"):
        dataclasses.replace(sp, filter="luenberger")
    with pytest.raises(ValueError, match=r"hinf_gamma_factor must be a number in \(1, 1e6\]"):
        dataclasses.replace(sp, filter="hinf", hinf_gamma_factor=1.0)
