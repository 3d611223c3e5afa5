"""H-infinity: assumption checker, sb10ad under a time limit, verified norms, the reference design."""

import time

import control as ct
import numpy as np
import pytest

import robust_hsv as rh
from robust_hsv.analysis.loops import closed_loop
from robust_hsv.synthesis import (
    HinfAssumptionError,
    HinfSpec,
    Status,
    check_hinf_assumptions,
    design_hinf,
    design_model,
    hinf_norm,
    mixed_sensitivity,
    performance_weight,
    rolloff_weight,
)
from robust_hsv.synthesis._slycot import SlycotTimeout, run_with_timeout
from robust_hsv.synthesis.specs import load_spec, default_designs_dir

FAM = rh.family(sensor_stations=(735.0,))


def _gp(mach=6, h="drop", noise=None, W2=None):
    dm = design_model(FAM.at(mach, 2), elastic_modes=range(1, 8), h=h, outputs=["theta_x735", "q_x735"])
    return mixed_sensitivity(
        dm.sys, station=735, W1=performance_weight(2, 1, 1e-3), W2=W2 or rolloff_weight(0.2, 1, 100, 2), noise=noise
    )


def test_generalized_plant_partitions_are_named():
    gp = _gp()
    assert gp.w == ("r", "n_theta", "n_q") and gp.u == ("delta_cmd",)
    assert gp.z == ("z_S", "z_KS") and gp.y == ("e_meas", "q_meas")
    assert check_hinf_assumptions(gp).ok


@pytest.mark.parametrize("mach", [6, 10])
def test_checker_flags_h_in_the_model(mach):
    r = check_hinf_assumptions(_gp(mach, h="keep"))
    assert not r.ok
    assert any(name.startswith("(A0)") for name, _ in r.violated)
    with pytest.raises(HinfAssumptionError, match=r"assumption\(s\) violated: \(A0\) the plunge state h") as e:
        design_hinf(FAM, HinfSpec(design_point=(mach, 2), h="keep"))
    assert "\n" not in str(e.value)  # one line, as the README promises


def test_checker_flags_missing_noise_and_unweighted_control():
    r = check_hinf_assumptions(_gp(noise={"theta": 0.0, "q": 0.0}))
    assert "(A2) D21 full row rank" in [n for n, _ in r.violated]
    # a strictly proper KS weight: D12 = 0
    strictly_proper = ct.tf([1.0], [1.0, 10.0])
    r = check_hinf_assumptions(_gp(W2=strictly_proper))
    assert "(A2) D12 full column rank" in [n for n, _ in r.violated]


def test_checker_flags_an_imaginary_axis_zero():
    """A toy plant with a zero at s = 0 in P12: z = s/(s+1) u."""
    P = ct.ss(
        [[-1.0]],
        [[1.0, 0.0, 1.0]],
        [[-1.0], [1.0]],
        [[0.0, 0.0, 1.0], [0.0, 1.0, 0.0]],
        inputs=["w", "n", "u"],
        outputs=["z", "y"],
    )
    from robust_hsv.synthesis import GeneralizedPlant

    r = check_hinf_assumptions(GeneralizedPlant(P, ("w", "n"), ("u",), ("z",), ("y",)))
    assert "(A3) P12 has no imaginary-axis zeros" in [n for n, _ in r.violated]


def test_reference_design_stabilizes_all_members():
    spec = load_spec(default_designs_dir() / "hinf_m10_x735.toml")
    d = design_hinf(FAM, spec)
    assert d.status is Status.OPTIMAL
    assert d.measures == ("theta_x735", "q_x735") and list(d.controller.output_labels) == ["delta_cmd"]
    assert d.diagnostics["gamma_verified"] == pytest.approx(d.diagnostics["gamma"], rel=0.02)
    for m in FAM:
        A = closed_loop(m.sys, d.controller).A
        assert np.linalg.eigvals(A).real.max() < 0, m.name
        # open loop 1.50 % (MODEL-NOTES: elastic damping 1.5-4 %); the 0.1-point slack below it has no stated source
        assert rh.classify_poles(A, reference=m.sys).min_elastic_damping > 0.014  # open loop 1.50 %


def test_first_order_rolloff_at_mach6_fails_on_mach10():
    """Why the reference design is what it is (measured): the Mach 6 design with a first-order KS
    roll-off inverts the elastic modes and drives mode 2 unstable at Mach 10."""
    d = design_hinf(
        FAM,
        HinfSpec(
            design_point=(6, 2),
            W1={"M": 2, "wb": 3, "A": 1e-3},
            W2={"k_lo": 0.05, "w_a": 2, "k_hf": 5},
            noise={"theta": 1e-2, "q": 1e-2},
        ),
    )
    assert d.ok
    m = FAM.at(10, 2)
    t = rh.classify_poles(closed_loop(m.sys, d.controller).A, reference=m.sys)
    assert t.spectral_abscissa > 0


def test_reduced_order_controller_is_checked():
    d = design_hinf(
        FAM,
        HinfSpec(
            design_point=(6, 2),
            W1={"M": 2, "wb": 3, "A": 1e-3},
            W2={"k_lo": 0.05, "w_a": 2, "k_hf": 5},
            noise={"theta": 1e-2, "q": 1e-2},
            reduce_order=5,
        ),
    )
    assert d.ok and d.controller.nstates == 5  # the spec's reduce_order=5 above
    assert d.diagnostics["closed_loop_abscissa_reduced"] < 0
    assert d.diagnostics["gamma_reduced"] >= d.diagnostics["gamma"] * 0.99


def test_hinf_norm_of_a_known_system():
    """||1/(s+1)||_inf = 1 and ||10/(s^2 + 0.2 s + 1)||_inf = 10/(2 zeta sqrt(1 - zeta^2)), zeta = 0.1."""
    assert hinf_norm(ct.ss(ct.tf([1], [1, 1]))) == pytest.approx(1.0, rel=1e-5)
    z = 0.1
    assert hinf_norm(ct.ss(ct.tf([10], [1, 0.2, 1]))) == pytest.approx(10 / (2 * z * np.sqrt(1 - z * z)), rel=1e-5)
    assert hinf_norm(ct.ss(ct.tf([1], [1, -1]))) == float("inf")


def _sleep(t):
    time.sleep(t)
    return t


def test_time_limit_stops_a_hung_call():
    with pytest.raises(SlycotTimeout, match="did not finish in 0.5 s"):
        run_with_timeout(_sleep, 30.0, timeout=0.5)
    assert run_with_timeout(_sleep, 0.01, timeout=10) == 0.01


def test_input_sensitivity_channel_bounds_si():
    """With z_Si = w_si (u + d_u), gamma bounds w_si |S_i|: check |S_i| <= gamma / w_si on the design model."""
    spec = HinfSpec(
        design_point=(10, 2),
        W2={"k_lo": 0.2, "w_a": 1, "k_hf": 100, "order": 2},
        noise={"theta": 1e-2, "q": 1e-2},
        input_sensitivity=0.5,
    )
    d = design_hinf(FAM, spec)
    assert d.ok
    dm = design_model(FAM.at(10, 2), elastic_modes=range(1, 8), outputs=["theta_x735", "q_x735"])
    from robust_hsv.analysis.loops import loop_transfer

    L = loop_transfer(dm.sys, d.controller)
    w = np.geomspace(1e-2, 1e3, 3000)
    Lw = np.squeeze(L(1j * w))
    Si = np.abs(1 / (1 + Lw))
    assert Si.max() <= d.diagnostics["gamma"] / 0.5 * 1.01


def test_wing_position_can_be_measured():
    """An actuator position transducer: the controller then also reads wing_pos (a2)."""
    d = design_hinf(
        FAM,
        HinfSpec(
            design_point=(10, 2),
            measure=("theta", "q", "wing_pos"),
            W2={"k_lo": 0.2, "w_a": 1, "k_hf": 100, "order": 2},
            noise={"theta": 1e-2, "q": 1e-2, "wing_pos": 1e-3},
        ),
    )
    assert d.ok and d.measures == ("theta_x735", "q_x735", "wing_pos")
    A = closed_loop(FAM.at(10, 2).sys, d.controller).A
    assert np.linalg.eigvals(A).real.max() < 0
    with pytest.raises(ValueError, match="measure must list distinct signals"):
        design_hinf(FAM, HinfSpec(measure=("q", "wing_pos")))


def _raise_value_error():
    raise ValueError("operands could not be broadcast together with shapes (3,3) (4,)")


def _raise_arithmetic():
    import slycot.exceptions

    raise slycot.exceptions.SlycotArithmeticError("the Riccati equation has no stabilizing solution", 3)


def test_a_bug_inside_a_solver_call_is_not_a_status():
    """Only the solver's own failures (slycot's arithmetic errors, a crash, a time-out) are statuses; a shape error
    in the child comes back as itself, with the child's traceback, and propagates."""
    from robust_hsv.synthesis._slycot import SlycotFailure

    with pytest.raises(ValueError, match="could not be broadcast") as e:
        run_with_timeout(_raise_value_error, timeout=30)
    assert "Traceback" in str(e.value.__cause__)
    with pytest.raises(SlycotFailure) as e:
        run_with_timeout(_raise_arithmetic, timeout=30)
    assert e.value.info == 3
