"""LQR: Riccati residual, stability on the full model, scaling independence, bad specs."""

import numpy as np
import pytest

import robust_hsv as rh
from robust_hsv.analysis.loops import closed_loop
from robust_hsv.synthesis import LQRSpec, Status, SynthesisInputError, design_lqr

FAM = rh.family()


def test_reduced_lqr_at_mach6_stabilizes_the_whole_family():
    d = design_lqr(FAM, LQRSpec(name="t", design_point=(6, -1), Q={"theta": 100, "thetadot": 1}))
    assert d.status is Status.OPTIMAL and d.diagnostics["riccati_residual"] < 1e-10
    F = d.full_state_gain()
    for s in ("h", "eta3", "eta7dot"):
        assert F[0, rh.STATE_NAMES.index(s)] == 0.0
    for m in FAM:
        assert np.linalg.eigvals(closed_loop(m.sys, d.controller).A).real.max() < 0, m.name


def test_rigid_only_design_destabilizes_wing_mode_2():
    """The brief's finding: without modes 1 and 2 in the design model, elastic mode 2 goes unstable."""
    d = design_lqr(FAM, LQRSpec(name="t", design_point=(6, 2), Q={"theta": 10, "thetadot": 1}, elastic_modes=()))
    m = FAM.at(6, 2)
    t = rh.classify_poles(closed_loop(m.sys, d.controller).A, reference=m.sys)
    unstable = [p for p in t.poles if p.s.real > 0]
    assert any(p.kind.value == "elastic" and p.mode == 2 for p in unstable)


def test_mach10_gain_destabilizes_mach6():
    d = design_lqr(
        FAM, LQRSpec(name="t", design_point=(10, 2), Q={"theta": 10, "thetadot": 1}, elastic_modes=range(1, 8))
    )
    worst6 = max(np.linalg.eigvals(closed_loop(m.sys, d.controller).A).real.max() for m in FAM.select(machs=[6]))
    assert worst6 > 0.5


def test_closed_loop_does_not_depend_on_scaling():
    spec = dict(design_point=(10, 0), Q={"theta": 50, "thetadot": 2, "eta2dot": 1.0})
    a = design_lqr(FAM, LQRSpec(name="a", scaling="balance", **spec))
    b = design_lqr(FAM, LQRSpec(name="b", scaling="none", **spec))
    m = FAM.at(10, 0)
    ea = np.sort_complex(np.linalg.eigvals(closed_loop(m.sys, a.controller).A))
    eb = np.sort_complex(np.linalg.eigvals(closed_loop(m.sys, b.controller).A))
    np.testing.assert_allclose(ea, eb, rtol=1e-6, atol=1e-6)
    assert a.diagnostics["riccati_residual"] <= b.diagnostics["riccati_residual"] * 10


def test_full_state_lqr():
    d = design_lqr(
        FAM,
        LQRSpec(
            name="f",
            design_point=(6, 2),
            elastic_modes=range(1, 8),
            h="keep",
            Q={"theta": 100, "thetadot": 1, "h": 1e-6},
        ),
    )
    assert d.ok and d.measures == rh.STATE_NAMES
    assert d.diagnostics["closed_loop_abscissa"] < 0


def test_bad_specs():
    with pytest.raises(SynthesisInputError, match=r"Q names state\(s\) \['h'\] that the design model does not have"):
        design_lqr(FAM, LQRSpec(Q={"h": 1.0}))
    with pytest.raises(SynthesisInputError, match="R must be a positive"):
        design_lqr(FAM, LQRSpec(R=0.0))
    with pytest.raises(SynthesisInputError, match="Q must be a table of state weights"):
        design_lqr(FAM, LQRSpec(Q=5.0))
    with pytest.raises(SynthesisInputError, match=r"Q's weights must be numbers >= 0, got \{'theta': 'ten'\}"):
        LQRSpec(Q={"theta": "ten"})  # refused when the spec is built, before any design
    with pytest.raises(SynthesisInputError, match="not detectable"):
        design_lqr(FAM, LQRSpec(Q={"a1": 1.0}, elastic_modes=()))
    with pytest.raises(SynthesisInputError, match="design_point .* is not among the members"):
        design_lqr(FAM, LQRSpec(design_point=(6, 2.5)))
