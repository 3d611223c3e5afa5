"""H-infinity state feedback: gamma_min by bisection, the achieved norm, the LQR limit, the reference design,
bad specs."""

import dataclasses
import math

import numpy as np
import pytest

import robust_hsv as rh
from robust_hsv.analysis.loops import closed_loop
from robust_hsv.synthesis import HinfStateSpec, LQRSpec, Status, SynthesisInputError, design_hinf_state, design_lqr
from robust_hsv.synthesis.hinf_state import _solve, disturbance_inputs
from robust_hsv.synthesis.specs import SpecFileError, default_designs_dir, load_spec
from robust_hsv.validation import MarginsMetric

FAM = rh.family()
REF = default_designs_dir() / "hinf_state_m6.toml"


@pytest.fixture(scope="module")
def ref():
    return design_hinf_state(FAM, load_spec(REF))


def _Tzw(design, spec):
    """The design model's closed loop w -> z = [Q^1/2 x; R^1/2 u], built here from the spec (not from the designer)."""
    m = FAM.at(*spec.design_point)
    dm = rh.design_model(m, elastic_modes=spec.elastic_modes, h=spec.h)
    K = design.controller.D
    assert list(design.controller.input_labels) == list(dm.states)
    B1, _ = disturbance_inputs(dm, spec)
    q = np.array([spec.Q.get(s, 0.0) for s in dm.states])
    C = np.vstack([np.diag(np.sqrt(q)), np.sqrt(spec.R) * K])
    return dm.sys.A + dm.sys.B @ K, B1, C


def _peak_gain(A, B, C, w):
    n = A.shape[0]
    return max(np.linalg.svd(C @ np.linalg.solve(1j * x * np.eye(n) - A, B), compute_uv=False)[0] for x in w)


def test_reference_on_the_whole_family(ref, ref_reports):
    """Stable on all ten with the rigid-body margins and the exact margins met, alpha0 spread covered with proof;
    but several elastic modes peak between -8 and 0 dB (neither gain- nor phase-stabilized), so the verdict is
    WARN: measured when every crossing came to be judged (round 1 called it PASS). The judgement is the
    session's compare run's, of the same spec; its gain is this module's design's."""
    assert ref.status is Status.OPTIMAL and ref.method == "hinf_state"
    for m in FAM:
        A = closed_loop(m.sys, ref.controller).A
        assert np.linalg.eigvals(A).real.max() < 0, m.name
    rep = ref_reports["hinf_state_m6"]
    np.testing.assert_allclose(rep.design.controller.D, ref.controller.D, rtol=1e-9)
    # Requirements.rigid_gain_margin_db / rigid_phase_margin_deg (6 dB / 45 deg), robust_margin (1),
    # exact_gain_margin_db / exact_phase_margin_deg (6 dB / 45 deg)
    assert rep.gain_margin_db >= 6 and rep.phase_margin_deg >= 45 and rep.robust_lower > 1
    assert rep.exact_gain_margin_db >= 6 and rep.exact_phase_margin_deg >= 45
    assert rep.verdict.startswith("WARN") and "neither gain- nor phase-stabilized" in rep.verdict


def test_achieved_norm_is_below_gamma(ref):
    dg = ref.diagnostics
    assert dg["gamma_min"] < dg["gamma_verified"] < dg["gamma"]
    assert dg["gamma"] == pytest.approx(1.5 * dg["gamma_min"])  # designs/hinf_state_m6.toml: gamma_factor = 1.5
    assert dg["riccati_residual"] < 1e-8
    # an independent frequency sweep of the closed loop agrees with ab13dd's norm
    A, B, C = _Tzw(ref, load_spec(REF))
    peak = _peak_gain(A, B, C, np.logspace(-3, 3, 3000))
    assert peak <= dg["gamma_verified"] * (1 + 1e-6)
    assert peak >= dg["gamma_verified"] * 0.98


def test_gamma_min_is_the_edge_of_admissibility(ref):
    """Just above gamma_min the Riccati equation has an admissible solution, clearly below it none."""
    spec = load_spec(REF)
    m = FAM.at(*spec.design_point)
    dm = rh.design_model(m, elastic_modes=spec.elastic_modes, h=spec.h)
    S = rh.balancing_scaling(dm.sys.A)
    B1, _ = disturbance_inputs(dm, spec)
    As, Bs, _, _ = S.matrices(dm.sys.A, np.hstack([dm.sys.B, B1]), np.zeros((0, S.n)), np.zeros((0, 2)))
    q = np.array([spec.Q.get(s, 0.0) for s in dm.states])
    Qs = np.diag(q) * np.outer(S.d, S.d)
    G2, G1 = Bs[:, :1] @ Bs[:, :1].T / spec.R, Bs[:, 1:] @ Bs[:, 1:].T
    g = ref.diagnostics["gamma_min"]
    assert _solve(As, G2, G1, Qs, g * 1.01) is not None
    assert _solve(As, G2, G1, Qs, g * 0.95) is None


def test_large_gamma_gives_the_lqr_gain():
    """As gamma grows the H-infinity Riccati equation becomes the LQR one (solved here by scipy, there by slycot)."""
    kw = dict(design_point=(10.0, 0.0), Q={"theta": 50.0, "thetadot": 2.0}, R=3.0, elastic_modes=(1, 2))
    h = design_hinf_state(FAM, HinfStateSpec(name="h", gamma_factor=1e5, **kw))
    lq = design_lqr(FAM, LQRSpec(name="l", **kw))
    assert h.ok and lq.ok
    np.testing.assert_allclose(h.controller.D, lq.controller.D, rtol=1e-4)


def test_design_model_and_zero_gain_elsewhere():
    d = design_hinf_state(FAM, HinfStateSpec(name="t", design_point=(6.0, 2.0), elastic_modes=(1, 2)))
    assert d.ok and "eta3" not in d.measures and "h" not in d.measures
    F = d.full_state_gain()
    for s in ("h", "eta3", "eta7dot"):
        assert F[0, rh.STATE_NAMES.index(s)] == 0.0


def test_truncated_modes_matter():
    """Measured, and why the reference keeps all seven modes: with modes 1-4 only, Mach 6 members go unstable."""
    spec = dataclasses.replace(load_spec(REF), elastic_modes=(1, 2, 3, 4))
    d = design_hinf_state(FAM, spec)
    assert d.ok
    worst = max(np.linalg.eigvals(closed_loop(m.sys, d.controller).A).real.max() for m in FAM.select(machs=[6]))
    assert worst > 0


def test_infeasible_gamma_range_is_a_status_not_an_exception():
    d = design_hinf_state(FAM, HinfStateSpec(name="t", gamma0=1e-3, gamma_max=1e-2, moment_deg=10, input_rad=0))
    assert d.status is Status.INFEASIBLE and d.controller is None
    assert "no gamma up to gamma_max = 0.01" in d.message


@pytest.mark.parametrize(
    "kw,needle",
    [
        (dict(gamma_factor=1.0), "gamma_factor must be a number in \\(1, 1e12\\]"),
        (dict(moment_deg=0.0, input_rad=0.0), "both 0"),
        (dict(moment_deg=-1.0), "moment_deg must be a number >= 0"),
        (dict(gamma0=10.0, gamma_max=1.0), "must not exceed gamma_max"),
        (dict(timeout_s=0), "timeout_s must be a positive number"),
    ],
)
def test_bad_spec_values(kw, needle):
    with pytest.raises(SynthesisInputError, match=needle):
        HinfStateSpec(**kw)


def test_bad_weights_and_spec_files(tmp_path):
    with pytest.raises(SynthesisInputError, match=r"Q names state\(s\) \['eta5'\]"):
        design_hinf_state(FAM, HinfStateSpec(elastic_modes=(1, 2), Q={"theta": 1.0, "eta5": 1.0}))
    with pytest.raises(SynthesisInputError, match="not detectable"):
        design_hinf_state(FAM, HinfStateSpec(Q={"a2": 1.0}))
    p = tmp_path / "x.toml"
    p.write_text('name = "x"\nmethod = "hinf_state"\nstation = 735.0\n')
    with pytest.raises(SpecFileError, match=r"x.toml: unknown key 'station' for method 'hinf_state'"):
        load_spec(p)
    p.write_text('name = "x"\nmethod = "hinf_state"\ngamma_factor = 0.5\n')
    with pytest.raises(SpecFileError, match="x.toml: gamma_factor must be"):
        load_spec(p)
    with pytest.raises(TypeError, match="takes an HinfStateSpec"):
        design_hinf_state(FAM, LQRSpec())


def test_time_limit_gives_failed_status():
    d = design_hinf_state(FAM, HinfStateSpec(name="t", timeout_s=1e-4))
    assert d.status is Status.FAILED and d.controller is None
    assert "did not finish" in d.message and "timeout_s" in d.message


def test_gain_near_gamma_min_crosses_in_the_mode1_band():
    """Measured: at 1.1 gamma_min every gain crossing of the loop lies in an elastic-mode band; the verdict says so
    instead of printing an infinite rigid-body phase margin."""
    d = design_hinf_state(FAM, dataclasses.replace(load_spec(REF), name="near", gamma_factor=1.1))
    rep = rh.validate(d, FAM, robust=False)
    assert rep.phase_margin_deg == float("inf")
    assert rep.summary()["phase_margin_deg"] == float("inf") and math.isfinite(rep.exact_phase_margin_deg)
    # what the PASS clause would say (the verdict is WARN: modes 6-7 peak just below 0 dB, measured)
    assert "PM none (no crossing outside the elastic-mode bands)" in MarginsMetric().passed(rep)


def test_keeping_h_is_said():
    d = design_hinf_state(FAM, HinfStateSpec(name="t", h="keep", input_rad=0.0))
    assert d.ok and "h" in d.measures
    assert "h is in the design model" in d.message and "Q does not weight h" in d.message
    assert "h is in the design model" in d.summary()
    w = design_hinf_state(
        FAM, HinfStateSpec(name="t", h="keep", input_rad=0.0, Q={"theta": 100.0, "thetadot": 1.0, "h": 1e-6})
    )
    assert "Q does not weight h" not in w.message
    assert design_hinf_state(FAM, HinfStateSpec(name="t", input_rad=0.0)).message == ""
