"""Validation metrics, each against an independent computation on a case whose answer is known."""

import math

import control as ct
import numpy as np
import pytest

import robust_hsv as rh
from robust_hsv.loops import closed_loop, loop_transfer
from robust_hsv.synthesis import LQRSpec, design_lqr
from robust_hsv.validation import Limits, loop_margins, stability_sweep, validate

FAM = rh.family()


def _grid():
    return np.geomspace(1e-3, 1e3, 20000)


def test_margins_of_a_hand_made_loop():
    """L = 2 / (s (s + 1) (s + 2)): phase crossover at sqrt(2) rad/s, |L| = 2/6 there, GM = 20 log10 3 = 9.54 dB.
    Gain crossover where |L| = 1: w^2 (w^2 + 1)(w^2 + 4) = 4 -> w_c = 0.7494 rad/s; PM = 180 - 90 - atan(w_c) - atan(w_c/2)."""
    w = _grid()
    s = 1j * w
    L = 2 / (s * (s + 1) * (s + 2))
    m, _ = loop_margins(L, w)
    gms = [g for wc, g in m.phase_crossings]
    assert len(m.phase_crossings) == 1
    assert m.phase_crossings[0][0] == pytest.approx(math.sqrt(2), rel=1e-4)
    assert gms[0] == pytest.approx(20 * math.log10(3), abs=1e-3)
    wc = 0.7494
    pm = 180 - 90 - math.degrees(math.atan(wc)) - math.degrees(math.atan(wc / 2))
    assert m.gain_crossings[0][0] == pytest.approx(wc, rel=1e-3)
    assert m.gain_crossings[0][1] == pytest.approx(pm, abs=0.05)
    assert m.delay_margin_s == pytest.approx(math.radians(pm) / wc, rel=2e-3)
    # the disk margin is the more conservative: its gain and phase margins are inside the classical ones
    assert m.disk_gain_margin_db <= gms[0] + 1e-9 and m.disk_phase_margin_deg <= pm + 1e-9


def test_a_crossing_between_or_above_the_elastic_modes_is_held_to_the_rigid_body_requirement():
    """L = 2/(s(s/2+1)) - 0.6 * band-pass(300 rad/s): the rigid crossover has PM = 90 - atan(w_c/2) deg with
    w_c^2 = 2(sqrt(5) - 1), and at 300 rad/s L = -0.6 exactly, a phase crossing with GM = 20 log10(1/0.6) = 4.44 dB
    (an actuator-like resonance). Outside every elastic band it must fail the 6 dB requirement (it once escaped:
    only crossings below 0.65 of the lowest elastic frequency were checked); inside a mode's band it is that
    mode's business, not the rigid loop's."""
    from collections import namedtuple

    Mode = namedtuple("Mode", "mode freq_rad_s")
    w = np.geomspace(1e-2, 2e3, 100000)
    s = 1j * w
    wr, z = 300.0, 0.05
    L = 2 / (s * (s / 2 + 1)) - 0.6 * (2 * z * wr * s) / (s ** 2 + 2 * z * wr * s + wr ** 2)
    wc = math.sqrt(2 * (math.sqrt(5) - 1))
    m, _ = loop_margins(L, w, ol_elastic=[Mode(1, 30.0)])
    assert m.rigid_phase_margin_deg == pytest.approx(90 - math.degrees(math.atan(wc / 2)), abs=0.05)
    assert m.rigid_gain_margin_db == pytest.approx(20 * math.log10(1 / 0.6), abs=0.01)
    assert m.rigid_gain_margin_w == pytest.approx(wr, rel=1e-4)
    assert any("rigid-body gain margin 4.4 dB at 300 rad/s" in f for f in m.failures)
    m_in, el = loop_margins(L, w, ol_elastic=[Mode(1, wr)])
    assert m_in.rigid_gain_margin_db == float("inf") and not m_in.failures
    assert el[0][0] == 1 and el[0][2] == "phase"


def test_disk_margin_of_a_known_loop():
    """L = k/s has |1+L|/|1-L| = 1 everywhere (alpha = 2): the disk margin is the whole right half of the gain axis."""
    w = _grid()
    m, _ = loop_margins(3.0 / (1j * w), w)
    assert m.disk_margin == pytest.approx(2.0, rel=1e-9)
    assert m.disk_phase_margin_deg == pytest.approx(90.0, rel=1e-9)


def test_conditionally_stable_loop_has_a_gain_reduction_margin():
    """The pitch loop of an open-loop unstable plant: a low-frequency phase crossing where |L| > 1 (negative GM)."""
    d = design_lqr(FAM, LQRSpec(design_point=(6, -1), Q={"theta": 100, "thetadot": 1}))
    r = validate(d, [FAM.at(6, 2)], robust=False)
    m = r.members[0].margins
    assert any(g < 0 and wc < 2 for wc, g in m.phase_crossings)
    # the same margins from python-control's own margin computation on the broken loop
    L = loop_transfer(FAM.at(6, 2).sys, d.controller)
    gm, pm, wg, wp = ct.margin(L)
    assert min(x for _, x in m.gain_crossings) == pytest.approx(pm, abs=0.5)


def test_an_elastic_mode_that_a_known_gain_destabilizes():
    """The rigid-only LQR (no elastic modes in the design model) drives wing mode 2 unstable: validation says so."""
    d = design_lqr(FAM, LQRSpec(design_point=(6, 2), Q={"theta": 10, "thetadot": 1}, elastic_modes=()))
    r = validate(d, [FAM.at(6, 2)], robust=False)
    m = r.members[0]
    assert not r.stable_all and not m.stable
    e2 = [e for e in m.elastic if e.mode == 2][0]
    assert e2.cl_damping < 0 and e2.stabilization == "unstable"
    assert e2.ol_hz == pytest.approx(4.015, abs=0.01)
    assert r.verdict.startswith("FAIL: unstable on 1/1")


def test_disturbance_response_against_forced_response():
    d = design_lqr(FAM, LQRSpec(design_point=(10, 0), Q={"theta": 100, "thetadot": 1}))
    m = FAM.at(10, 0)
    lim = Limits(t_final_s=4.0, dt_s=1e-3)
    r = validate(d, [m], robust=False, limits=lim)
    res = r.members[0].response
    cl = closed_loop(m.sys, d.controller)
    b = np.zeros((cl.nstates, 1))
    b[10, 0] = m.A[10, 1] * math.radians(1.0)
    sys = ct.ss(cl.A, b, np.eye(cl.nstates)[[1, 19, 20]], np.zeros((3, 1)))
    t = res["t"]
    out = ct.forced_response(sys, T=t, U=np.ones_like(t)).outputs
    np.testing.assert_allclose(res["a2_deg"], np.degrees(out[1]), rtol=1e-5, atol=1e-7)
    assert r.members[0].peak_rate_deg_s == pytest.approx(np.max(np.abs(np.degrees(out[2]))), rel=1e-5)


def test_attitude_disturbance_is_harsher_for_static_gains():
    d = design_lqr(FAM, LQRSpec(design_point=(6, -1), Q={"theta": 100, "thetadot": 1}))
    a = validate(d, [FAM.at(6, 2)], robust=False, limits=Limits(disturbance="attitude"))
    m = validate(d, [FAM.at(6, 2)], robust=False)
    assert a.peak_rate_deg_s > 3 * m.peak_rate_deg_s
    assert not a.members[0].within_limits and m.members[0].within_limits


def test_stacked_sweep_matches_one_at_a_time():
    d = design_lqr(FAM, LQRSpec(design_point=(6, -1)))
    from robust_hsv.loops import measurement_matrices
    Cy, Dy = zip(*(measurement_matrices(m.sys, list(d.controller.input_labels)) for m in FAM))
    ab = stability_sweep(d.controller, FAM.stack("A"), FAM.stack("B"), np.stack(Cy), np.stack(Dy))
    one = [np.linalg.eigvals(closed_loop(m.sys, d.controller).A).real.max() for m in FAM]
    np.testing.assert_allclose(ab, one, rtol=1e-9, atol=1e-12)


def test_elastic_modes_are_matched_to_their_open_loop_modes():
    d = design_lqr(FAM, LQRSpec(design_point=(6, -1)))
    r = validate(d, FAM.select(machs=[10], alpha0s=[3]), robust=False)
    m = r.members[0]
    assert [e.mode for e in m.elastic] == list(range(1, 8))
    for e in m.elastic:
        assert abs(e.cl_hz - e.ol_hz) / e.ol_hz < 0.05


def test_bad_input():
    with pytest.raises(ValueError, match="disturbance must be"):
        Limits(disturbance="gust")
    with pytest.raises(ValueError, match="positive number"):
        Limits(max_rate_deg_s=-1)
    from robust_hsv.synthesis import LMISpec, design_lmi, PoleRegion
    bad = design_lmi(FAM, LMISpec(region=PoleRegion(decay_rate=0.1, min_damping=0.3, max_frequency=300)))
    with pytest.raises(ValueError, match="has no controller"):
        validate(bad, FAM)
    with pytest.raises(TypeError, match="Family, a Member or a list"):
        validate(design_lqr(FAM, LQRSpec()), [1, 2])
