"""The fixed-structure tuner (method 'tuned'): known answers, bounds, determinism, impossible targets, and that
what it tunes is what validation judges."""

import math

import numpy as np
import pytest

import robust_hsv as rh
from robust_hsv.analysis.margins import exact_margins
from robust_hsv.analysis.robust_margin import MarginMethod
from robust_hsv.analysis.loops import broken_loop
from robust_hsv.model.modes import modal_basis
from robust_hsv.synthesis import Status, SynthesisInputError, methods
from robust_hsv.synthesis.specs import spec_from_dict
from robust_hsv.synthesis.tuned import TunedSpec, TuningProblem, controller_from_values, design_tuned

# one member, pitch gyros at 735 in, rigid gains through a 5 rad/s roll-off: stable, with small margins
BASE = dict(
    stations=(735.0,), gains={"k_theta": 6.0, "k_q": 2.0}, stages=({"kind": "rolloff", "freq": 5.0, "damping": 0.5},)
)


@pytest.fixture(scope="module")
def m10():
    return rh.family(machs=[10], alpha0s=[2], sensor_stations=[735.0])


def test_registered_in_one_module():
    assert methods()["tuned"].spec_class is TunedSpec
    spec = spec_from_dict(
        {
            "method": "tuned",
            "name": "x",
            "stations": [690, 1420],
            "gains": {"k_theta": [3, 0.3, 60], "b_theta": [0.5, 0, 1]},
            "stages": [{"kind": "lead_lag", "zero": [2, 0.3, 30], "pole": 8}],
        }
    )
    assert isinstance(spec, TunedSpec) and spec.sensor_stations() == (690.0, 1420.0)
    assert [p.name for p in spec.parameters()] == ["k_theta", "b_theta", "stage1.zero", "stage1.pole"]


def test_controller_state_space_matches_its_frequency_response():
    """The controller built for validation (state space) and the one the tuner evaluates (product of stages) agree."""
    from robust_hsv.synthesis.tuned import controller_response

    spec = TunedSpec(
        stations=(690.0, 1420.0),
        gains={"k": 1.3, "k_theta": 4.0, "k_q": 1.5, "k_i": 0.4, "b_theta": 0.3, "b_q": 0.7},
        stages=(
            {"kind": "lead_lag", "zero": 2.0, "pole": 9.0},
            {"kind": "rolloff", "freq": 30.0, "damping": 0.6},
            {"kind": "notch", "freq": 25.0, "width": 0.2, "depth": 0.1},
            {"kind": "biquad", "zero_freq": 40.0, "zero_damping": 0.2, "pole_freq": 60.0, "pole_damping": 0.5},
        ),
        sensor={"bandwidth_hz": 20.0, "damping": 0.7, "delay_s": 0.01},
    )
    vals = {p.name: p.start for p in spec.parameters()}
    K = controller_from_values(spec, vals)
    w = np.geomspace(0.01, 1000, 50)
    ref = K(1j * w)[0]  # python-control's evaluation of the state space, (n_inputs, n_w)
    assert np.allclose(controller_response(spec, vals, 1j * w), ref, rtol=1e-8, atol=1e-12)
    assert K.input_labels == list(spec.signals()) and K.output_labels == ["delta_cmd"]
    assert K.nstates == 1 + 2 + 2 + 1 + 2 + 2 + 2  # integral, sensor, delay (Pade 2), lead-lag, three biquads


def test_accelerometer_and_wing_position_inputs(m10):
    """k_az and k_wing add az at the last station and wing_pos to the inputs; the state space, the tuner's
    response and the judged margins agree with them in."""
    from robust_hsv.synthesis.tuned import controller_response

    blend = TunedSpec(stations=(690.0, 1420.0), gains={"k_theta": 6.0, "k_az": 0.001, "k_wing": -1.5})
    assert blend.signals() == ("theta_x690", "q_x690", "theta_x1420", "q_x1420", "az_x1420", "wing_pos")
    spec = TunedSpec(
        stations=(735.0,),
        gains={"k_theta": 6.0, "k_q": 2.0, "k_az": 0.0005, "k_wing": -0.5},
        stages=({"kind": "rolloff", "freq": 5.0, "damping": 0.5},),
        targets={"min_damping": 1e-6},
    )
    vals = {p.name: p.start for p in spec.parameters()}
    K = controller_from_values(spec, vals)
    w = np.geomspace(0.01, 1000, 30)
    assert np.allclose(controller_response(spec, vals, 1j * w), K(1j * w)[0], rtol=1e-8, atol=1e-12)
    # each extra input's DC gain is its own gain (through the unit-DC roll-off): the spec's k_az = 0.0005,
    # k_wing = -0.5 and k_theta = 6.0 above
    assert np.allclose(K(0)[0, 2:], [0.0005, -0.5]) and K(0)[0, 0] == pytest.approx(6.0)
    fam = m10
    prob = TuningProblem(list(fam), spec)
    assert prob.abscissae(vals)[fam[0].name] < 0
    s = prob.evaluate(vals)
    ex = exact_margins(broken_loop(fam[0].sys, K))
    # 6.0: Requirements.exact_gain_margin_db (default target; shortfall (6 - GM)/6, tuned/objective.py)
    assert 6.0 * (1 - s[(fam[0].name, "exact_gm")]) == pytest.approx(
        min(ex.gain_up.value, -ex.gain_down.value), abs=0.05
    )
    assert K.input_labels[-2:] == ["az_x735", "wing_pos"]


def test_tuned_margins_are_the_judged_margins(m10):
    """The tuner's grid margins equal the validation's crossings and exact margins on the same loop."""
    spec = TunedSpec(**BASE, targets={"min_damping": 1e-6})
    prob = TuningProblem(list(m10), spec)
    vals = prob.values()
    s = prob.evaluate(vals)
    ex = exact_margins(broken_loop(m10[0].sys, controller_from_values(spec, vals)))
    # 6.0 / 45.0: Requirements.exact_gain_margin_db / exact_phase_margin_deg, the tuner's default targets
    gm_tuner = 6.0 * (1 - s[(m10[0].name, "exact_gm")])  # shortfall (6 - GM)/6 -> GM
    assert gm_tuner == pytest.approx(min(ex.gain_up.value, -ex.gain_down.value), abs=0.05)
    pm_tuner = 45.0 * (1 - s[(m10[0].name, "exact_pm")])
    assert pm_tuner == pytest.approx(ex.phase.value, abs=0.3)
    assert prob.abscissae(vals)[m10[0].name] < 0


def test_one_gain_recovers_the_balanced_gain_margin(m10):
    """Tuning only the overall gain k against the gain margins must land on sqrt(k_lo k_hi): the gain that
    balances the exact gain rise and reduction (computed here from eigenvalues, independently of the tuner)."""
    ex = exact_margins(
        broken_loop(
            m10[0].sys,
            controller_from_values(
                TunedSpec(**BASE), {"k_theta": 6.0, "k_q": 2.0, "stage1.freq": 5.0, "stage1.damping": 0.5}
            ),
        )
    )
    k_hi, k_lo = 10 ** (ex.gain_up.value / 20), 10 ** (ex.gain_down.value / 20)
    k_star = math.sqrt(k_lo * k_hi)
    spec = TunedSpec(
        **{**BASE, "gains": {"k": [0.85, 0.5, 2.0], "k_theta": 6.0, "k_q": 2.0}},
        targets={
            "min_damping": 1e-6,
            "rigid_phase_margin_deg": 1.0,
            "exact_phase_margin_deg": 1.0,
            "exact_gain_margin_db": 1.0,
        },
        max_evaluations=200,
    )
    d = design_tuned(m10, spec)
    k = d.diagnostics["parameters"]["k"]
    assert k == pytest.approx(k_star, rel=0.01)
    ex2 = exact_margins(broken_loop(m10[0].sys, d.controller))
    assert ex2.gain_up.value == pytest.approx(-ex2.gain_down.value, abs=0.1)


def test_notch_lands_on_the_mode_it_must_gain_stabilize(m10):
    """With only mode gain stabilization left to improve, a one-parameter notch goes to elastic mode 1."""
    w1 = modal_basis(m10[0].sys).table().elastic_mode(1).freq_rad_s
    spec = TunedSpec(
        **{
            **BASE,
            "stages": BASE["stages"] + ({"kind": "notch", "freq": [14.0, 10.0, 30.0], "width": 0.05, "depth": 0.6},),
        },
        targets={
            "min_damping": 1e-6,
            "rigid_phase_margin_deg": 0.1,
            "rigid_gain_margin_db": 0.1,
            "exact_phase_margin_deg": 0.1,
            "exact_gain_margin_db": 0.1,
            "elastic_phase_margin_deg": 179.0,
        },
        max_evaluations=200,
    )
    d = design_tuned(m10, spec)
    assert d.diagnostics["parameters"]["stage2.freq"] == pytest.approx(w1, rel=0.03)
    assert d.diagnostics["binding_requirement"] == "mode1" and d.diagnostics["binding"].startswith("mode1 on ")


def test_bounds_seed_and_determinism(m10):
    spec = TunedSpec(
        stations=(735.0,),
        gains={"k_theta": [6.0, 4.0, 8.0], "k_q": [2.0, 1.0, 2.5]},
        stages=({"kind": "rolloff", "freq": [5.0, 3.0, 8.0], "damping": [0.5, 0.3, 0.9]},),
        starts=3,
        seed=7,
        max_evaluations=60,
    )
    d1, d2 = design_tuned(m10, spec), design_tuned(m10, spec)
    assert d1.diagnostics["parameters"] == d2.diagnostics["parameters"]
    assert np.array_equal(d1.controller.A, d2.controller.A) and np.array_equal(d1.controller.D, d2.controller.D)
    for p in spec.parameters():
        assert p.lo <= d1.diagnostics["parameters"][p.name] <= p.hi
    assert len(d1.diagnostics["starts"]) == 3
    d3 = design_tuned(m10, TunedSpec(**{**spec.__dict__, "seed": 8}))
    assert d3.diagnostics["starts"] != d1.diagnostics["starts"]


def test_impossible_targets_are_reported_not_raised(m10):
    # a margin no controller has: a controller comes back, the status says the targets are not met
    d = design_tuned(m10, TunedSpec(**BASE, targets={"rigid_phase_margin_deg": 179.0}))
    assert d.status is Status.INACCURATE and "not all met" in d.message
    assert d.diagnostics["objective"] > 0 and d.diagnostics["shortfalls"]["rigid_pm"] > 0
    # a structure that cannot stabilize (attitude feedback only, fixed): infeasible, no controller, names the members
    d = design_tuned(m10, TunedSpec(stations=(735.0,), gains={"k_theta": 1.0}))
    assert d.status is Status.INFEASIBLE and d.controller is None and "unstable on" in d.message


@pytest.mark.parametrize(
    "bad, words",
    [
        ({"stations": [1, 2, 3]}, "one or two"),
        ({"gains": {"k_theta": [5, 6, 4]}}, "lower <= start <= upper"),
        ({"gains": {"kp": 1.0}}, "unknown gain"),
        ({"gains": {"b_theta": 0.5}}, "two stations"),
        ({"stages": [{"kind": "pid"}]}, "kind must be one of"),
        ({"stages": [{"kind": "rolloff", "freq": 5.0}]}, "takes ['damping', 'freq']"),
        ({"stages": [{"kind": "rolloff", "freq": [5.0, 0.0, 9.0], "damping": 0.5}]}, "log scale"),
        ({"targets": {"gm": 6}}, "targets takes"),
        ({"sensor": {"delay_s": -1}}, "positive"),
        ({"optimizer": "bfgs"}, "optimizer"),
        ({"starts": 0}, "starts"),
        ({"schedule": "alpha"}, "schedule must be"),
        ({"mach_starts": {"6": {"k_theta": 7.0}}}, "needs schedule = 'mach'"),
        ({"schedule": "mach", "mach_starts": {"6": {"kp": 7.0}}}, "not a parameter"),
        ({"schedule": "mach", "gains": {"k_theta": [6, 2, 12]}, "mach_starts": {"6": {"k_theta": 20.0}}}, "within"),
        ({"schedule": "mach", "mach_starts": {"six": {}}}, "not a Mach number"),
        ({"robust": {"iterations": 2}}, "robust.k"),
        ({"robust": {"k": 1.2, "tries": 2}}, "robust takes"),
        ({"robust": {"k": 1.2, "min_damping": 1.5}}, "robust.min_damping"),
        ({"robust": {"k": 1.2, "iterations": 0}}, "robust.iterations"),
        ({"robust": {"k": 1.2, "points": [{"mach": 10}]}}, "robust.points[1]"),
        ({"weights": {"poles": -1}}, "weights must be a table"),
    ],
)
def test_bad_specs_are_refused_when_built(bad, words):
    with pytest.raises(SynthesisInputError, match="tuned spec") as e:
        TunedSpec(**{**BASE, **bad})
    assert words in str(e.value)


def test_reference_sensor_only_design_is_judged_as_tuned(ref_designs, ref_reports):
    """tuned_blend: sensor inputs only, stable on all ten, parameters inside their bounds, and the margins the
    validation finds are the ones the tuner reports (what is tuned is what is judged)."""
    d = ref_designs["tuned_blend"]
    assert d.implementable and d.feeds_back == "sensors" and d.ok
    assert set(d.measures) == {"theta_x690", "q_x690", "theta_x1420", "q_x1420"}
    spec = TunedSpec(**{k: v for k, v in d.spec.items() if k != "method"})
    for p in spec.parameters():
        assert p.lo <= d.diagnostics["parameters"][p.name] <= p.hi
    r = ref_reports["tuned_blend"]
    assert r.stable_all and len(r.members) == 10
    s = r.summary()
    t = d.diagnostics["targets"]
    # shortfall (required - achieved)/required, worst over members -> the worst achieved margin
    assert s["exact_phase_margin_deg"] == pytest.approx(
        t["exact_phase_margin_deg"] * (1 - d.diagnostics["shortfalls"]["exact_pm"]), abs=0.5
    )
    assert s["gain_margin_db"] == pytest.approx(
        t["rigid_gain_margin_db"] * (1 - d.diagnostics["shortfalls"]["rigid_gm"]), abs=0.1
    )
    for name, other in ref_designs.items():
        assert other.feeds_back == (
            "sensors"
            if name
            in (
                "tuned_blend",
                "tuned_scheduled",
                "tuned_notch",
                "tuned_robust",
                "tuned_robust_scheduled",
                "lqg_hinf_state_m6",
                "hinf_m10_x735",
            )
            else "states (ideal)"
        )


def test_the_sensor_only_reference_meets_issue_11s_target(ref_designs, ref_reports):
    """tuned_notch, one controller from gyros, an accelerometer and the wing position for all ten members:
    stable on all, elastic damping at least the open-loop minimum as first stated (1.50 %), rigid
    6 dB / 45 deg, exact gain change 6 dB both ways and phase rotation 30 deg on every member, every mode
    stabilized by the validation's rule, actuator within limits, robust margin over the alpha0 spread proven
    at least 3 (the design's own goal, above the validation's 1). Measured and kept in view: the unrounded
    open-loop minimum (1.50135 %, mode 3 at Mach 10) is missed by 0.0002 percentage points (1.50118 %); the last
    assertion holds that gap small."""
    d, r = ref_designs["tuned_notch"], ref_reports["tuned_notch"]
    assert d.implementable and set(d.measures) == {
        "theta_x690",
        "q_x690",
        "theta_x1420",
        "q_x1420",
        "az_x1420",
        "wing_pos",
    }
    s = r.summary()
    req, lim = r.requirements, r.limits  # the validation's thresholds: 6 dB / 45 deg rigid
    assert r.stable_all and len(r.members) == 10
    # the damping goal as first stated, 1.50 %, compared unrounded (the open-loop minimum is 1.50135 %)
    assert s["min_elastic_damping"] >= 1.50 and 1.50 <= s["ol_min_elastic_damping"] < 1.505
    assert s["gain_margin_db"] >= req.rigid_gain_margin_db and s["phase_margin_deg"] >= req.rigid_phase_margin_deg
    for m in r.members:
        ex = m.results["margins"].exact
        # 6 dB: Requirements.exact_gain_margin_db; 30 deg: the design's exact-rotation target (NOTES.md "Round 2,
        # session 2"; designs/tuned_notch.toml [targets] exact_phase_margin_deg = 30.0)
        assert ex.gain_up.value >= 6.0 and -ex.gain_down.value >= 6.0 and abs(ex.phase.value) >= 30.0, m.name
    assert s["modes_not_stabilized"] == "-"
    assert s["peak_deflection_deg"] <= lim.max_deflection_deg and s["peak_rate_deg_s"] <= lim.max_rate_deg_s
    # the design's goal is 3 over the alpha0 spread (the validation requires 1): one parameter, so the margin is exact
    # (one_parameter_margin, the Kronecker-sum pencil; tests/test_robustness.py checks it against a scan)
    assert s["robust_margin_lower"] >= 3.0 and r.results["robust"].alpha0[10.0].method is MarginMethod.ONE_PARAMETER
    # what it does not have: a structural margin of 1. Decided: a verified destabilizing point inside
    # the set at Mach 10 (through an elastic mode), above a proven lower end
    st = r.results["robust"].structural
    assert st[10.0].upper < 1.0 and st[10.0].decided(req.robust_margin) and st[10.0].certified
    assert 0 < st[10.0].lower <= st[10.0].upper
    assert "elastic" in r.results["robust"].limiting[10.0].label
    assert s["ol_min_elastic_damping"] - s["min_elastic_damping"] < 1e-3  # percentage points


@pytest.fixture(scope="module")
def two_machs():
    return rh.family(alpha0s=[2], sensor_stations=[735.0])


def test_mach_schedule_is_one_design_validated_with_each_machs_controller(two_machs, tmp_path):
    """schedule='mach': one controller per Mach number, tuned on that Mach's members; validation closes each
    member's loop with its own Mach's controller (the abscissae the tuner computed per Mach come back)."""
    from robust_hsv.synthesis import load_design, save_design
    from robust_hsv.synthesis.tuned import TuningProblem

    spec = TunedSpec(
        stations=(735.0,),
        gains={"k_theta": [6.0, 2.0, 12.0], "k_q": [2.0, 0.5, 4.0]},
        stages=({"kind": "rolloff", "freq": [5.0, 3.0, 20.0], "damping": 0.5},),
        schedule="mach",
        max_evaluations=150,
    )
    d = design_tuned(two_machs, spec)
    assert d.ok and [m for m, _ in d.schedule] == [6.0, 10.0]
    # per-Mach start values are where each Mach's search starts
    import dataclasses

    started = design_tuned(two_machs, dataclasses.replace(spec, max_evaluations=10, mach_starts={"10": {"k_q": 3.5}}))
    assert started.diagnostics["mach_10"]["parameters"]["k_q"] == pytest.approx(3.5, abs=0.3)  # mach_starts' k_q above
    K6, K10 = d.controller_for(6), d.controller_for(10)
    assert d.diagnostics["mach_6"]["parameters"] != d.diagnostics["mach_10"]["parameters"]  # tuned apart
    assert not np.allclose(K6.A, K10.A)
    with pytest.raises(rh.errors.InputError, match="not Mach 8"):
        d.controller_for(8)
    rep = rh.validate(d, two_machs, robust=False)
    for m in two_machs:
        vals = d.diagnostics[f"mach_{m.mach:g}"]["parameters"]
        want = TuningProblem([m], spec).abscissae(vals)[m.name]
        got = next(r for r in rep.members if r.name == m.name).spectral_abscissa
        assert got == pytest.approx(want, rel=1e-9, abs=1e-12)
    back = load_design(save_design(d, tmp_path / "s.json"))
    assert [m for m, _ in back.schedule] == [6.0, 10.0]
    assert np.array_equal(back.controller_for(10).D, K10.D) and np.array_equal(back.controller_for(6).A, K6.A)


def test_schedule_of_one_controller_judges_like_the_controller(two_machs):
    import dataclasses

    spec = TunedSpec(
        stations=(735.0,),
        gains={"k_theta": [6.0, 2.0, 12.0], "k_q": [2.0, 0.5, 4.0]},
        stages=({"kind": "rolloff", "freq": [5.0, 3.0, 20.0], "damping": 0.5},),
        max_evaluations=150,
    )
    d = design_tuned(two_machs, spec)
    assert d.ok and not d.schedule
    same = dataclasses.replace(d, schedule=((6.0, d.controller), (10.0, d.controller)))
    a, b = rh.validate(d, two_machs, robust=False), rh.validate(same, two_machs, robust=False)
    assert a.verdict == b.verdict and [m.spectral_abscissa for m in a.members] == [
        m.spectral_abscissa for m in b.members
    ]


def test_delay_margin_target_is_the_crossings_delay_margin(m10):
    from robust_hsv.analysis.margins import crossings, delay_margin

    spec = TunedSpec(**BASE, targets={"delay_margin_s": 0.05})
    prob = TuningProblem(list(m10), spec)
    s = prob.evaluate(prob.values())
    loop = broken_loop(m10[0].sys, controller_from_values(spec, prob.values()))
    dm, _ = delay_margin([c for c in crossings(loop) if c.kind == "gain"])
    # 0.05: the delay_margin_s target set above; shortfall (td - dm)/td (tuned/objective.py) -> dm
    assert 0.05 * (1 - s[(m10[0].name, "delay")]) == pytest.approx(dm, rel=0.02)


def test_station_sweep_retunes_at_each_station_and_reports_the_best(m10):
    import matplotlib

    matplotlib.use("Agg")
    from robust_hsv.reporting.plots import station_sweep_plot
    from robust_hsv.synthesis.tuned import station_sweep

    spec = TunedSpec(
        stations=(735.0,),
        gains={"k_theta": [6.0, 2.0, 12.0], "k_q": [2.0, 0.5, 4.0]},
        stages=({"kind": "rolloff", "freq": [5.0, 3.0, 20.0], "damping": 0.5},),
        max_evaluations=60,
    )
    sw = station_sweep(
        spec, [600.0, 735.0], members=lambda st: rh.family(machs=[10], alpha0s=[2], sensor_stations=list(st))
    )
    one = design_tuned(m10, spec)  # the sweep's 735 in point is this design
    assert sw.objective[1] == pytest.approx(one.diagnostics["objective"], rel=1e-12)
    assert sw.best == sw.stations[int(np.argmin(sw.objective))] and len(sw.binding) == 2
    assert sw.binding_requirement[1] == one.diagnostics["binding_requirement"]
    fig = station_sweep_plot(sw)
    assert fig.axes[0].get_xlabel().startswith("station")


def test_hinfstruct_style_channel_goal():
    """An M_s goal (d_cmd -> delta_cmd) joins the worst case: tuned against it, the input sensitivity peak drops
    below the goal-free design's; the grid peak the tuner sees is the exact H-infinity norm (ab13dd)."""
    import dataclasses

    from robust_hsv.synthesis.specs import default_designs_dir

    sp = dataclasses.replace(
        rh.load_spec(default_designs_dir() / "tuned_blend.toml"), members=((6.0, 2.0), (10.0, 2.0)), max_evaluations=300
    )
    fam = rh.family(sensor_stations=sp.sensor_stations())
    loose = design_tuned(fam, dataclasses.replace(sp, hinf=({"to": "delta_cmd", "max": 100.0},)))
    h0 = loose.diagnostics["hinf"][0]
    assert h0["grid_peak"] == pytest.approx(h0["norm"], rel=1e-3)
    assert loose.diagnostics["shortfalls"]["hinf1"] < 0  # met by far: the goal does not bind
    tight = design_tuned(fam, dataclasses.replace(sp, hinf=({"to": "delta_cmd", "max": 0.7 * h0["grid_peak"]},)))
    h1 = tight.diagnostics["hinf"][0]
    assert h1["norm"] < 0.95 * h0["norm"] and h1["grid_peak"] == pytest.approx(h1["norm"], rel=1e-3)
    # the independent check: python-control's closed loop from d_cmd, its peak on a fine grid
    K = controller_from_values(sp, tight.diagnostics["parameters"])
    cl = rh.closed_loop(next(m for m in fam if m.name == h1["member"]).sys, K)
    k = cl.output_labels.index("delta_cmd")
    w = np.geomspace(1e-2, 1e3, 20000)
    peak = np.abs(cl[k, 0](1j * w)).max()
    assert peak == pytest.approx(h1["norm"], rel=2e-3)
    # and the design file keeps the goal
    import tempfile
    from pathlib import Path

    from robust_hsv.synthesis import load_design, save_design

    with tempfile.TemporaryDirectory() as tmp:
        back = load_design(save_design(tight, Path(tmp) / "t.json"))
    assert list(back.spec["hinf"]) == list(tight.spec["hinf"]) == [{"to": "delta_cmd", "max": 0.7 * h0["grid_peak"]}]


@pytest.mark.parametrize(
    "goal, words",
    [
        ({"to": "delta_cmd"}, "hinf goal 1 must be"),
        ({"to": "delta_cmd", "max": -1.0}, "hinf goal 1 must be"),
        ({"to": "delta_cmd", "max": 2.0, "band_rad_s": [10.0, 1.0]}, "hinf goal 1 must be"),
        ({"to": "delta_cmd", "max": 2.0, "from": "w_g"}, "hinf goal 1 must be"),
    ],
)
def test_bad_hinf_goals_are_refused_when_built(goal, words):
    with pytest.raises(SynthesisInputError, match=words):
        TunedSpec(**BASE, hinf=(goal,))


def test_a_goal_on_a_signal_the_members_lack(m10):
    with pytest.raises(SynthesisInputError, match="hinf goal signal 'az_x1420' is not an output"):
        TuningProblem(list(m10), TunedSpec(**BASE, hinf=({"to": "az_x1420", "max": 1.0},)))
    sp = spec_from_dict(
        {
            "method": "tuned",
            "name": "x",
            "stations": [735.0],
            "gains": {"k_theta": 6.0},
            "hinf": [{"to": "delta_47", "max": 0.1, "band_rad_s": [10.0, 80.0]}],
        },
        "t.toml",
    )
    assert sp.hinf == ({"to": "delta_47", "max": 0.1, "band_rad_s": [10.0, 80.0]},)


def test_per_signal_sensor_models():
    """A model per kind of signal (gyros, accelerometer, wing position): the state space and the tuner's
    response agree, each input sees its own model, and a common model is still applied once."""
    from robust_hsv.synthesis.tuned import controller_response

    gains = {"k_theta": 4.0, "k_q": 1.5, "k_i": 0.3, "k_az": 0.001, "k_wing": -0.8}
    stages = ({"kind": "lead_lag", "zero": 2.0, "pole": 9.0},)
    per = TunedSpec(
        stations=(735.0,),
        gains=gains,
        stages=stages,
        sensor={
            "gyro": {"bandwidth_hz": 20.0, "damping": 0.7},
            "accel": {"bandwidth_hz": 8.0, "damping": 0.6},
            "delay_s": 0.01,
        },
    )
    vals = {p.name: p.start for p in per.parameters()}
    K = controller_from_values(per, vals)
    w = np.geomspace(0.01, 1000, 40)
    assert np.allclose(controller_response(per, vals, 1j * w), K(1j * w)[0], rtol=1e-8, atol=1e-12)
    assert K.nstates == 1 + 2 + 2 + 2 + 1  # integral, gyro model, accel model, delay, lead-lag
    assert {"sensor_gyro_x1", "sensor_accel_x2", "integral_theta"} <= set(K.state_labels)
    # at 8 Hz the accelerometer's model (8 Hz, zeta 0.6) is down to 1/(2 zeta); the wing channel is ideal
    s8 = 2j * np.pi * 8.0
    ratio_az = (
        controller_response(per, vals, np.array([s8]))[2]
        / controller_response(dataclasses_replace(per, sensor={"delay_s": 0.01}), vals, np.array([s8]))[2]
    )
    assert abs(ratio_az[0]) == pytest.approx(1 / (2 * 0.6), rel=1e-9)
    common = TunedSpec(stations=(735.0,), gains=gains, stages=stages, sensor={"bandwidth_hz": 20.0, "damping": 0.7})
    Kc = controller_from_values(common, {p.name: p.start for p in common.parameters()})
    assert Kc.nstates == 1 + 2 + 1 and "sensor_x1" in Kc.state_labels
    with pytest.raises(SynthesisInputError, match="give one or the other"):
        TunedSpec(
            stations=(735.0,),
            gains=gains,
            sensor={"bandwidth_hz": 20.0, "damping": 0.7, "gyro": {"bandwidth_hz": 5.0, "damping": 0.5}},
        )
    with pytest.raises(SynthesisInputError, match="sensor.accel needs both"):
        TunedSpec(stations=(735.0,), gains=gains, sensor={"accel": {"bandwidth_hz": 5.0}})


def dataclasses_replace(obj, **kw):
    import dataclasses

    return dataclasses.replace(obj, **kw)


def test_robust_point_is_held_to_stability_like_a_member(m10):
    """A plant added by robust tuning is judged on its closed-loop poles alone, by the members' rule: the
    member itself added as a point with the members' damping target gives the member's pole shortfall; a
    point of the structural set scaled far out, where the loop is unstable, a positive one."""
    from robust_hsv.analysis.closed_lft import lft_closed_loop
    from robust_hsv.analysis.destabilizing import destabilizing_delta
    from robust_hsv.uncertainty import structural_set

    fam = rh.family(machs=[10], sensor_stations=[735.0])
    spec = TunedSpec(**BASE)
    prob = TuningProblem(fam, spec)
    vals = prob.values()
    m = fam[2]
    prob.add_point("copy", m.sys, prob.targets["min_damping"])
    out = prob.evaluate(vals, exact=False)
    assert out[("copy", "robust_poles")] == pytest.approx(out[(m.name, "poles")], rel=1e-12)
    # the smallest destabilizing point of the structural set, at 1.5 times its size: unstable there
    model = structural_set(fam, 10.0, frequency_pct=10, damping_pct=50)
    K = controller_from_values(spec, vals)
    t, delta, _ = destabilizing_delta(lft_closed_loop(model.with_outputs(K.input_labels).lft(), K), k_max=10.0)
    assert delta is not None
    prob.add_point("far", model.at(1.5 * delta, extrapolate=True), 0.002)
    assert prob.evaluate(vals, exact=False)[("far", "robust_poles")] > 0
    with pytest.raises(SynthesisInputError, match="robust point bad"):
        prob.add_point("bad", model.with_outputs(["wing_pos"]).nominal(), 0.002)  # no gyro at 735 in


def test_robust_tuning_adds_worst_points_until_the_search_finds_none(m10):
    """Rounds on two members: the analysis of round 0 finds the structural set's worst plant in the k box,
    the tuner adds it (and the same point pushed out to the box); the design's shortfall for each added point is
    that of the point's own closed loop
    with the final controller, computed here from its eigenvalues (positive exactly where a pole has less
    than min_damping); the loop ends when a round finds nothing, or after its rounds."""
    from robust_hsv.analysis.loops import closed_loop
    from robust_hsv.uncertainty import structural_set

    fam = rh.family(machs=[10], sensor_stations=[735.0])
    spec = TunedSpec(
        **{**BASE, "gains": {"k_theta": [6.0, 1.0, 20.0], "k_q": [2.0, 0.3, 8.0]}},
        members=((10.0, 2.0), (10.0, -1.0)),
        max_evaluations=60,
        robust={"k": 2.0, "iterations": 2, "max_evaluations": 60},
    )
    d = design_tuned(fam, spec)
    r = d.diagnostics["robust"]
    assert r["k"] == 2.0 and [it["round"] for it in r["iterations"]] == list(range(len(r["iterations"])))
    assert r["iterations"][0]["found"] and r["points"]
    model = structural_set(fam, 10.0, frequency_pct=10, damping_pct=50)
    names = [p.name for p in model.params]
    zmin = spec.robust["min_damping"]
    worst = -np.inf
    found = [f for it in r["iterations"][:-1] for f in it["found"]]
    assert len(found) == len(r["points"])  # every point found was added (no spec points here)
    for pt, f in zip(r["points"], found):
        delta = np.array([pt["delta"].get(n, 0.0) for n in names])
        # the point where the search found the loop destabilized, or that point pushed out to the k box
        assert np.max(np.abs(delta)) == pytest.approx(2.0 if f["found_by"].endswith("pushed to k") else f["size"])
        lam = np.linalg.eigvals(closed_loop(model.at(delta, extrapolate=True), d.controller).A)
        worst = max(worst, np.max((-lam.real - zmin * np.abs(lam)) * -1 / (zmin * np.abs(lam))))
    assert d.diagnostics["shortfalls"]["robust_poles"] == pytest.approx(max(worst, -1.0), rel=1e-6)
    assert r["converged"] == (not r["iterations"][-1]["found"])
    assert r["converged"] or len(r["iterations"]) == 3


@pytest.mark.parametrize("name, schedule", [("tuned_robust", ()), ("tuned_robust_scheduled", (6.0, 10.0))])
def test_robust_tuned_references_against_their_goals(ref_designs, ref_reports, name, schedule):
    """The robust-tuned designs' goals, one controller for all ten members and a Mach-scheduled pair: sensor inputs
    only, stable on every member's full model, the structural robust margin proven (a certified mu bound) at
    least Requirements.structural_margin (1.2) at both Mach numbers, a delay margin of at least 50 ms, the
    exact 6 dB both ways and 45 deg, every mode stabilized by the rule. The scheduled pair passes every
    requirement; so does the single controller: its least closed-loop elastic damping is above the open loop's
    least (unrounded; by less than 1e-4 percentage points). Checked from the reports' numbers, not from the
    verdicts' text."""
    d, r = ref_designs[name], ref_reports[name]
    req = r.requirements
    assert d.implementable and d.feeds_back == "sensors" and tuple(m for m, _ in d.schedule) == schedule
    for mach in (6.0, 10.0):
        st = r.results["robust"].structural[mach]
        assert st.certified and st.lower >= req.structural_margin and st.lower <= st.upper, (mach, st)
    s = r.summary()
    assert s["delay_margin_s"] >= req.delay_margin_s
    for m in r.members:
        ex = m.results["margins"].exact
        assert ex.gain_up.value >= req.exact_gain_margin_db and -ex.gain_down.value >= req.exact_gain_margin_db
        assert abs(ex.phase.value) >= req.exact_phase_margin_deg, m.name
    assert s["modes_not_stabilized"] == "-"
    gap = s["ol_min_elastic_damping"] - s["min_elastic_damping"]  # percentage points, unrounded
    if schedule:
        assert r.judgement.passed and r.findings() == [] and gap <= 0
    else:
        assert r.judgement.passed and r.findings() == [] and -1e-4 < gap < 0


def test_a_weight_scales_what_the_optimizer_sees_not_what_is_reported(m10):
    """weights: a positive shortfall of the weighted requirement counts w times in the optimizer's vector; a met
    one (negative) and the reported shortfalls (evaluate) are unchanged."""
    spec = TunedSpec(**BASE, targets={"rigid_phase_margin_deg": 179.0})
    heavy = TunedSpec(**BASE, targets={"rigid_phase_margin_deg": 179.0}, weights={"rigid_pm": 5.0})
    p1, p2 = TuningProblem(m10, spec), TuningProblem(m10, heavy)
    x = p1.x_of(p1.values())
    keys = list(p1.evaluate(p1.values(), exact=False))
    s1, s2 = p1.shortfalls(x), p2.shortfalls(x)
    for k, a, b in zip(keys, s1, s2):
        assert b == (5.0 * a if k[1] == "rigid_pm" and a > 0 else a), k
    assert any(k[1] == "rigid_pm" and a > 0 for k, a in zip(keys, s1))  # the case the weight is for
    assert p2.evaluate(p2.values(), exact=False) == p1.evaluate(p1.values(), exact=False)
