"""Validation metrics, each against an independent computation on a case whose answer is known."""

import math

import control as ct
import numpy as np
import pytest

import robust_hsv as rh
from robust_hsv.analysis.loops import closed_loop, loop_transfer
from robust_hsv.synthesis import LQRSpec, design_lqr
from robust_hsv.analysis import BrokenLoop
from robust_hsv.analysis.branch_bound import ProofResult
from robust_hsv.validation import Limits, judge_loop, stability_sweep, validate

FAM = rh.family()


S = ct.tf("s")


def _loop(tf):
    return BrokenLoop.from_system(ct.ss(tf))


def test_a_crossing_between_or_above_the_elastic_modes_is_held_to_the_rigid_body_requirement():
    """L = 2/(s(s/2+1)) - 0.6 * band-pass(300 rad/s): the rigid crossover has PM = 90 - atan(w_c/2) deg with
    w_c^2 = 2(sqrt(5) - 1), and at 300 rad/s the band-pass is -0.6 exactly (the rigid part adds about -2e-5 there),
    a phase crossing with GM close to 20 log10(1/0.6) = 4.44 dB (an actuator-like resonance). Outside every elastic
    band it must fail the 6 dB requirement; inside a mode's band it is that mode's business, and a phase-stabilized
    mode's crossing of the negative real axis is held to the rigid-body 6 dB too."""
    from collections import namedtuple

    Mode = namedtuple("Mode", "mode freq_rad_s")
    wr, z = 300.0, 0.05
    tf = 2 / (S * (S / 2 + 1)) - 0.6 * (2 * z * wr * S) / (S**2 + 2 * z * wr * S + wr**2)
    lp = _loop(tf)
    wc = math.sqrt(2 * (math.sqrt(5) - 1))
    m = judge_loop(lp, ol_elastic=[Mode(1, 30.0)])
    assert m.rigid_phase_margin_deg == pytest.approx(90 - math.degrees(math.atan(wc / 2)), abs=0.05)
    assert m.rigid_gain_margin_db == pytest.approx(20 * math.log10(1 / 0.6), abs=0.01)
    assert m.rigid_gain_margin_w == pytest.approx(wr, rel=1e-3)
    assert any("rigid-body gain margin 4.4 dB at 300 rad/s" in f for f in m.failures)
    m_in = judge_loop(lp, ol_elastic=[Mode(1, wr)])
    assert m_in.rigid_gain_margin_db == float("inf")
    assert m_in.modes[0].how == "insufficient" and "4.4 dB gain" in m_in.modes[0].why
    # the exact gain rise agrees with the crossing, wherever the band is
    assert m.exact.gain_up.value == pytest.approx(m.rigid_gain_margin_db, abs=1e-4)


def test_a_gain_margin_inside_an_elastic_band_is_judged():
    """The case round 1 missed: a mode whose loop peaks at about -3.4 dB with no 0 dB crossing in its band is neither
    gain-stabilized (needs <= -8 dB) nor phase-stabilized (no gain crossing), and a gain rise of a few dB
    destabilizes it. L = 4/(s(s/2+1)(s/300+1)) (1 + 52 band-pass(25 rad/s, 1 %)): the base loop's phase is
    -180.2 deg at 25 rad/s and |L| = 0.0127 x 53 = -3.4 dB there; python-control's stability_margins on the
    transfer function gives the same crossing (24.999 rad/s, GM 1.484 = 3.43 dB)."""
    from collections import namedtuple

    Mode = namedtuple("Mode", "mode freq_rad_s")
    wr, z = 25.0, 0.01
    tf = 4 / (S * (S / 2 + 1) * (S / 300 + 1)) * (1 + 52 * 2 * z * wr * S / (S**2 + 2 * z * wr * S + wr**2))
    m = judge_loop(_loop(tf), ol_elastic=[Mode(2, wr)])
    gm, _, _, wpc, _, _ = ct.stability_margins(tf)
    st = m.modes[0]
    # -8 dB: Requirements.elastic_gain_stabilization_db; 0 dB: a phase-stabilized mode needs a gain crossing
    # (Requirements.elastic_phase_margin_deg docstring); the band (1 -+ 0.15) wr: Requirements.elastic_band
    assert -8 < st.peak_db < 0 and st.how == "insufficient" and "no 0 dB crossing" in st.why
    inband = [c for c in m.crossings if c.kind == "phase" and 0.85 * wr <= c.w <= 1.15 * wr]
    assert inband and m.exact.gain_up.value == pytest.approx(min(c.gain_margin_db for c in inband), abs=1e-4)
    assert inband[0].w == pytest.approx(wpc, rel=1e-6) and inband[0].gain_margin_db == pytest.approx(
        20 * math.log10(gm), abs=1e-6
    )
    assert any(f.startswith("exact: a gain rise of 3.4 dB") for f in m.failures)


def test_zero_frequency_crossing_is_judged_as_a_rigid_body_crossing():
    """L(0) = -1.2 (slow unstable root, as at Mach 6): a gain reduction of 1.58 dB destabilizes, < 6 dB."""
    p = 1e-3
    m = judge_loop(_loop(1.2 * p / (S - p) * 100 / (S + 100)))
    assert m.rigid_gain_margin_w == 0.0
    assert m.rigid_gain_margin_db == pytest.approx(20 * math.log10(1.2), abs=1e-9)
    assert any("zero frequency" in f for f in m.failures)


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
    # mode 2's open-loop frequency: numpy's eigenvalue of A nearest 4 Hz, not the labelling code's
    lam = np.linalg.eigvals(FAM.at(6, 2).A)
    ref = lam[np.argmin(np.abs(np.abs(lam) - 2 * np.pi * 4.0))]
    assert e2.ol_hz == pytest.approx(abs(ref) / (2 * np.pi), rel=1e-9)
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
    from robust_hsv.analysis.loops import measurement_matrices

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


def test_exact_margins_agree_with_the_crossings_on_every_reference_design(ref_reports):
    """The two independent margin computations (every crossing by root finding; eigenvalues under a scaled or
    rotated loop) give the same numbers on every member of every reference design."""
    n = 0
    for name, r in ref_reports.items():
        for m in r.members:
            if not m.stable:
                continue
            lm = m.margins
            assert not [f for f in lm.failures if "disagrees" in f], (name, m.name)
            for ex, cr, tol in (
                (lm.exact.gain_up.value, lm.crossing_gain_up_db, 0.05),
                (lm.exact.gain_down.value, lm.crossing_gain_down_db, 0.05),
                (lm.exact.phase.value, lm.crossing_phase_deg, 0.1),
            ):
                assert (math.isinf(ex) and math.isinf(cr)) or ex == pytest.approx(cr, abs=tol), (name, m.name)
            n += 1
    assert n >= 40


def test_lqr_m6_gain_margin_inside_the_mode2_band(ref_reports, ref_family):
    """Round 1 called lqr_m6 PASS, yet a 3.4 dB gain rise makes wing mode 2 unstable at Mach 6, alpha0 = -1.
    python-control's stability_margins (returnall) and disk_margins on the same loop find the same crossing
    and the same disk margin (alpha 0.39)."""
    r = ref_reports["lqr_m6"]
    m = next(x for x in r.members if x.name == "M6 a0=-1")
    lm = m.margins
    assert lm.exact.gain_up.value == pytest.approx(3.44, abs=0.01)  # pin: python-control agrees (below)
    assert lm.exact_roots["gain_up"].label == "elastic 2" and abs(lm.exact.gain_up.root.imag) == pytest.approx(
        24.53, abs=0.01
    )
    assert next(s for s in lm.modes if s.mode == 2).how == "insufficient"
    L = loop_transfer(ref_family.at(6, -1).sys, ref_designs_controller(r))
    gms, _, _, wpcs, _, _ = ct.stability_margins(L, returnall=True)
    k = int(np.argmin(np.abs(np.asarray(wpcs) - 24.53)))
    assert wpcs[k] == pytest.approx(24.53, abs=0.02) and 20 * np.log10(gms[k]) == pytest.approx(3.44, abs=0.02)
    w = np.geomspace(1e-2, 2e3, 20000)
    alpha = ct.disk_margins(L, w)[0]
    assert lm.disk_margin == pytest.approx(alpha, abs=0.005) and lm.disk_margin <= alpha + 1e-9
    assert not r.passed and "exact: a gain rise of 3.4 dB destabilizes elastic 2" in r.verdict


def ref_designs_controller(report):
    return report.design.controller


def test_zero_frequency_crossing_of_the_sensor_design_at_mach6(ref_reports):
    """hinf_m10_x735 at Mach 6: L(0) is about -1.2 to -1.3 (the slow plunge root), so a gain reduction of
    1.6-2.1 dB destabilizes it; the round-1 grid started at 0.01 rad/s and missed it. (The -2.2..-1.5 dB window
    was read off this code's output; the independent check is the next line: the eigenvalue-based exact
    gain reduction equals the zero-frequency crossing.)"""
    r = ref_reports["hinf_m10_x735"]
    for m in r.members_at(6.0):
        zero = [g for w, g in m.margins.phase_crossings if w == 0.0]
        assert len(zero) == 1 and -2.2 < zero[0] < -1.5, m.name
        assert m.margins.exact.gain_down.value == pytest.approx(zero[0], abs=0.01)


def test_a_new_metric_is_one_class_and_no_other_edit():
    """Adding a metric is one class: a metric written here, passed to validate, reaches the verdict, the
    comparison row and the tables without an edit anywhere in the package (its numbers from the closed-loop
    eigenvalues: the largest closed-loop frequency, held to a deliberately tight limit so that it finds
    something)."""
    import robust_hsv as rh
    from robust_hsv.reporting.tables import comparison_rows, to_csv, to_markdown
    from robust_hsv.synthesis.specs import default_designs_dir, load_spec
    from robust_hsv.validation import WARN, Column, Finding, Metric, default_metrics, validate

    class FastestPole(Metric):
        name = "fastest"
        columns = (Column("fastest_pole_rad_s", "fastest pole (rad/s)", "{:.4g}"),)

        def member(self, ctx):
            return float(np.abs(np.linalg.eigvals(ctx.A_cl)).max())

        def summary(self, report):
            return {"fastest_pole_rad_s": max(m.results[self.name] for m in report.members)}

        def findings(self, report):
            v = self.summary(report)["fastest_pole_rad_s"]
            return [Finding(self.name, WARN, f"a pole at {v:.4g} rad/s (> 1 rad/s)")] if v > 1.0 else []

    design = rh.synthesize(load_spec(default_designs_dir() / "lqr_m6.toml"), rh.family(machs=[6], alpha0s=[-1]))
    fam = rh.family(machs=[6], alpha0s=[2])
    r = validate(design, fam, metrics=default_metrics(robust=False) + (FastestPole(),))
    expected = float(np.abs(np.linalg.eigvals(rh.closed_loop(fam.at(6, 2).sys, design.controller).A)).max())
    assert r.summary()["fastest_pole_rad_s"] == pytest.approx(expected, rel=1e-9)
    assert f"a pole at {expected:.4g} rad/s (> 1 rad/s)" in r.verdict and not r.passed
    row = comparison_rows([r])[0]
    assert row["fastest_pole_rad_s"] == pytest.approx(expected, rel=1e-9)
    assert "fastest pole (rad/s)" in to_markdown([row]) and "fastest_pole_rad_s" in to_csv([row]).splitlines()[0]


@pytest.mark.parametrize(
    "peak, pms, gms, how, short, short_of",
    [
        # thresholds 8 dB / 60 deg / 6 dB (MIL-F-9490D's, Requirements' defaults); shortfalls by hand
        (-9.0, [], [], "gain", (-9 + 8) / 8, ""),
        (-6.0, [], [], "insufficient", (-6 + 8) / 8, "gain_peak"),
        (3.0, [], [7.0], "bandwidth", min((3 + 8) / 8, (6 - 7) / 6), ""),
        (3.0, [], [4.5], "insufficient", (6 - 4.5) / 6, "bandwidth_gm"),
        (2.0, [70.0, 65.0], [9.0], "phase", max((60 - 65) / 60, (6 - 9) / 6), ""),
        (2.0, [70.0, 50.0], [9.0], "insufficient", (60 - 50) / 60, "phase_pm"),
        (2.0, [70.0], [5.0], "insufficient", (6 - 5) / 6, "phase_gm"),
        (-8.5, [40.0], [], "gain", (-8.5 + 8) / 8, ""),  # gain-stabilized whatever its crossings
    ],
)
def test_elastic_mode_rule_by_hand(peak, pms, gms, how, short, short_of):
    from robust_hsv.requirements import elastic_mode_rule

    got = elastic_mode_rule(peak, pms, gms, gain_stabilization_db=8.0, phase_margin_deg=60.0, gain_margin_db=6.0)
    assert got[0] == how and got[1] == pytest.approx(short, rel=1e-12) and got[2] == short_of
    assert (got[1] <= 0) == (how != "insufficient")


def test_elastic_damping_is_judged_against_the_open_loop_unrounded(ref_reports):
    """Requirements.elastic_damping_ratio = 1: the least closed-loop elastic damping over every member and
    mode must not be below the open loop's least, compared unrounded (tuned_notch misses it by about 2e-4
    percentage points, which two decimals would hide). The finding holds both numbers, computed here from the
    members' own elastic modes."""
    for name, r in ref_reports.items():
        if not r.stable_all:
            continue
        cl = min(e.cl_damping for m in r.members for e in m.results["modes"].elastic)
        ol = min(e.ol_damping for m in r.members for e in m.results["modes"].elastic)
        fs = [f for f in r.findings() if f.requirement == "elastic_damping"]
        assert bool(fs) == (cl < r.requirements.elastic_damping_ratio * ol), name
        if fs:
            assert fs[0].value == pytest.approx(100 * cl, rel=1e-12) and fs[0].limit == pytest.approx(100 * ol)
    assert [f for f in ref_reports["tuned_notch"].findings() if f.requirement == "elastic_damping"]


def test_every_reference_structural_interval_is_decided_but_two(ref_reports):
    """For every reference design and Mach the structural interval is decided --
    upper / lower <= DECIDED_RATIO, or a destabilizing point inside the set (upper < 1) -- every lower end
    certified and below its upper end. The two cases the budget leaves undecided are named here (and in the
    closing note): tuned_robust_scheduled at both Mach numbers, where the bound and the point found leave
    about 7 % and 8 %; at Mach 6 its proven end is still at least the scheduled pair's goal of 1.5. Branch-and-bound
    decides hinf_state_m6 at Mach 10 (the bound over the whole box alone left 9 %): its lower end is the box
    it proved."""
    from robust_hsv.analysis.robust_margin import DECIDED_RATIO

    undecided = []
    for name, rep in ref_reports.items():
        for mach, st in rep.results["robust"].structural.items():
            assert st.certified and 0 < st.lower <= st.upper, (name, mach, st)
            if not (st.upper < 1.0 or st.ratio <= DECIDED_RATIO):
                undecided.append((name, mach))
    assert sorted(undecided) == [("tuned_robust_scheduled", 6.0), ("tuned_robust_scheduled", 10.0)], undecided
    st = ref_reports["hinf_state_m6"].results["robust"].structural[10.0]
    bnb = st.notes["branch_and_bound"]
    assert st.proof is ProofResult.PROVEN and st.lower == bnb["k"] and st.ratio <= DECIDED_RATIO
    # 1.5: the scheduled pair's structural goal, met at Mach 6 (not at Mach 10: NOTES.md, the D-G bound)
    assert ref_reports["tuned_robust_scheduled"].results["robust"].structural[6.0].lower >= 1.5


def test_an_undecided_structural_finding_names_the_command_that_decides_it():
    """Below the requirement and undecided (or tight but unproven): the finding gives the `robust-hsv prove`
    line for that design, Mach and requirement; destabilized inside the set, it does not (nothing to prove)."""
    from types import SimpleNamespace

    from robust_hsv.validation.robust import _interval_text

    undecided = SimpleNamespace(lower=0.9, upper=1.4, ratio=1.4 / 0.9, certified=True)
    tight = SimpleNamespace(lower=1.18, upper=1.21, ratio=1.21 / 1.18, certified=True)
    bad = SimpleNamespace(lower=0.5, upper=0.8, ratio=1.6, certified=True)
    cmd = "`robust-hsv prove my_design --mach 10 --k 1.2` tries a larger budget"
    assert cmd in _interval_text(undecided, 10.0, 1.2, design="my_design")
    assert cmd in _interval_text(tight, 10.0, 1.2, design="my_design")
    assert "prove" not in _interval_text(bad, 10.0, 1.2, design="my_design")


def test_a_destabilizing_corner_ranks_no_parameter_above_another():
    """At a corner of the box every |delta_i| ties, so the finding names no 'largest' parameter (the old text
    read 'largest: stiffness_eta7' for every corner, the last name winning the tie); at an edge it names the
    parameters there, with their signed values, and counts the rest."""
    from robust_hsv.validation.robust import perturbation_text

    names = ("alpha0", "stiffness_eta1", "damping_eta1", "stiffness_eta7")
    corner = perturbation_text(np.array([1.26, -1.26, 1.26, -1.26]), names)
    assert "corner" in corner and "4 parameters" in corner and "stiffness_eta7" not in corner
    edge = perturbation_text(np.array([0.3, -1.5, 1.5 * (1 - 1e-12), 0.0]), names)
    assert "stiffness_eta1 = -1.5" in edge and "damping_eta1 = +1.5" in edge and "2 inside" in edge
    assert "alpha0" not in edge
    many = perturbation_text(np.array([1.0, -1.0, 1.0, -1.0, 0.5]), names + ("damping_eta7",))
    assert "4 of 5 parameters" in many and "1 inside" in many and "stiffness_eta7" not in many
