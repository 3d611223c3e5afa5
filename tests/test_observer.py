"""Observer-based output feedback (method 'lqg'): the Kalman gain, the separation principle, bad specs."""

import control as ct
import numpy as np
import pytest

import robust_hsv as rh
from robust_hsv.synthesis import Status, SynthesisInputError
from robust_hsv.synthesis.models import design_model
from robust_hsv.synthesis.observer import LQGSpec, design_lqg

REG = {"method": "lqr", "design_point": [6.0, 2.0], "R": 1.0, "elastic_modes": [1, 2], "h": "drop",
       "Q": {"theta": 100.0, "thetadot": 1.0}}


@pytest.fixture(scope="module")
def lqg():
    fam = rh.family(machs=[6], alpha0s=[2], sensor_stations=[735.0])
    spec = LQGSpec(name="t", regulator=REG, station=735.0, sensor_noise={"theta": 1e-2, "q": 1e-2})
    return fam, spec, design_lqg(fam, spec)


def test_separation_principle_on_the_design_model(lqg):
    """Closed on its design model, the LQG's poles are the regulator's and the estimator's (separation)."""
    fam, spec, d = lqg
    assert d.status is Status.OPTIMAL and d.implementable and not rh.design_lqr(fam, rh.LQRSpec(
        design_point=(6, 2), elastic_modes=(1, 2))).implementable
    dm = design_model(fam[0], elastic_modes=(1, 2), h="drop", outputs=list(spec.signals()))
    K = d.controller
    F = K.C                       # delta_cmd = F xhat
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
    e[dm.states.index("thetadot")] = abs(fam[0].A[rh.layout.state_index("thetadot"), rh.layout.state_index("theta")]) \
        * np.radians(spec.moment_noise)
    G = np.column_stack([B[:, 0] * spec.input_noise, e])
    L_ref, _, _ = ct.lqe(A, G, C, np.eye(2), np.diag([1e-4, 1e-4]))
    assert np.allclose(d.controller.B, L_ref, rtol=1e-5, atol=1e-8 * np.abs(L_ref).max())


@pytest.mark.parametrize("bad, words", [
    ({"regulator": {"method": "hinf"}}, "state-feedback method"),
    ({"regulator": 5}, "spec table"),
    ({"measure": ("theta", "theta")}, "distinct"),
    ({"sensor_noise": {"theta": 1e-2}}, "one intensity per measured signal"),
    ({"sensor_noise": {"theta": 0.0, "q": 1e-2}}, "> 0"),
    ({"input_noise": 0.0, "moment_noise": 0.0}, "no process noise"),
    ({"station": "735"}, "number of inches"),
])
def test_bad_lqg_specs(bad, words):
    with pytest.raises(SynthesisInputError, match=words):
        LQGSpec(**{"regulator": REG, **bad})


def test_regulator_errors_name_the_lqg_spec():
    from robust_hsv.errors import InputError

    with pytest.raises(InputError, match="lqg spec 'x' regulator: unknown key 'bogus'"):
        LQGSpec(name="x", regulator={**REG, "bogus": 1})
