"""Turbulence: the gust input from A, the Dryden filter, Lyapunov RMS against hand cases, python-control
and a long simulated time series; the metric and its figure."""

import math

import control as ct
import numpy as np
import pytest
import scipy.integrate
import scipy.linalg

import robust_hsv as rh
from robust_hsv.model.layout import RATES, state_index
from robust_hsv.analysis.turbulence import gust_closed_loop, lyapunov_covariance, rms_response, stable_part
from robust_hsv.model.gust import Dryden, dryden, gust_column, gust_plant, load_turbulence_data

FAM = rh.family(alpha0s=[2])


@pytest.fixture(scope="module")
def lqr():
    """A state-feedback design that stabilizes the Mach 6 nominal member (made here, in a second)."""
    fam = rh.family(machs=[6], alpha0s=[2])
    d = rh.design_lqr(fam, rh.LQRSpec(design_point=(6, 2), Q={"theta": 100, "thetadot": 1}))
    assert d.ok
    return d


# ---------------------------------------------------------------- the gust column


@pytest.mark.parametrize("mach", [6, 10])
def test_the_gust_enters_as_the_relative_plunge_rate_does(mach):
    """Finite difference on the model's alpha dependence through hdot: the acceleration rows with the vehicle sinking
    at 1 ft/s (hdot = -12 in/s, alpha up by 1 ft/s / V) are the rows with a 1 ft/s upward gust."""
    A = rh.plant(mach).A
    bg = gust_column(A)
    for eps in (1e-3, 1.0):
        x = np.zeros(21)
        x[state_index("hdot")] = -12.0 * eps
        assert np.allclose((A @ x)[RATES], eps * bg[RATES], rtol=1e-13, atol=0)
    assert np.all(bg[: RATES.start] == 0) and np.all(bg[RATES.stop :] == 0)  # kinematic and actuator rows
    # an upward gust raises alpha: up force and (statically unstable) nose-up moment
    assert bg[state_index("hdot")] > 0 and bg[state_index("thetadot")] > 0


def test_the_gust_against_the_alpha_derivative_of_the_theta_column():
    """alpha = theta - (hdot - w_g)/V: the theta column / V is the alpha derivative too. At Mach 10 the rigid rows
    agree within 1 %; at Mach 6 the paper's hdot column is 20-40 % larger (the module docstring says so)."""
    for mach, lo, hi in ((10, 0.99, 1.01), (6, 1.15, 1.45)):
        fc = rh.load_plant_data().condition(mach)
        A = rh.plant(mach).A
        bg = gust_column(A)
        via_theta = A[RATES, state_index("theta")] / fc.velocity_ft_s  # per ft/s of w_g
        r = bg[RATES][:2] / via_theta[:2]
        assert np.all((lo < r) & (r < hi)), (mach, r)


def test_gust_plant_outputs():
    """The accelerometer sees the gust directly: az = w . (A x + B u + b_g w_g)."""
    from robust_hsv.model.sensors import acceleration_weights

    G = rh.plant(10)
    Gg = gust_plant(G)
    assert list(Gg.input_labels) == ["delta_cmd", "w_g"] and list(Gg.output_labels) == list(G.output_labels)
    rng = np.random.default_rng(0)
    x, u, wg = rng.normal(size=21), 0.01, 3.0
    y = Gg.C @ x + Gg.D @ np.array([u, wg])
    w = acceleration_weights(rh.load_plant_data(), 735.0)
    xdot = G.A @ x + G.B[:, 0] * u + gust_column(G.A) * wg
    assert y[Gg.output_index["az_x735"]] == pytest.approx(w @ xdot, rel=1e-12)
    assert y[Gg.output_index["theta_x735"]] == pytest.approx((G.C @ x)[G.output_index["theta_x735"]], rel=1e-14)
    with pytest.raises(ValueError, match="21-state plants"):
        gust_plant(ct.ss([[-1.0]], [[1.0]], [[1.0]], [[0.0]]))


# ---------------------------------------------------------------- Dryden


def test_dryden_filter_variance_and_spectrum():
    # sigma_w 6.2 ft/s: MIL-F-8785C Fig. 7, 1e-5 curve at 75,000 ft (plants/turbulence.toml, JSBSim's POE_Table);
    # L_w 1750 ft: MIL-F-8785C above 2000 ft; V 5845 ft/s: the paper's Mach 6 condition (section "Configuration").
    # The expected variance sigma^2 = 6.2^2 is the filter's defining property (robust_hsv/model/gust.py docstring)
    d = Dryden(6.2, 1750.0, 5845.0)
    F = d.filter()
    P, res = lyapunov_covariance(F.A, F.B)
    assert (F.C @ P @ F.C.T).item() == pytest.approx(6.2**2, rel=1e-12) and res < 1e-12
    # the filter's |H|^2 is pi times the one-sided MIL-F-8785C spectrum, whose integral is sigma^2
    w = np.array([0.1, 1.0, 3.34, 10.0, 100.0])
    H = np.array([complex(np.squeeze(F(1j * wk))) for wk in w])
    assert np.allclose(np.abs(H) ** 2, math.pi * d.psd(w), rtol=1e-12)
    total, _ = scipy.integrate.quad(lambda om: float(d.psd(om)), 0, np.inf, limit=200)
    assert total == pytest.approx(6.2**2, rel=1e-6)


def test_dryden_defaults_from_the_data():
    d6, d10 = dryden(6), dryden(10)
    # MIL-F-8785C Fig. 7 as tabulated in JSBSim's POE_Table (plants/turbulence.toml): 1e-5 curve 6.2 ft/s at
    # 75,000 ft and 5.1 ft/s at its last altitude 80,000 ft; 1e-4 curve 3.2 ft/s at 75,000 ft. L_w = 1750 ft:
    # MIL-F-8785C above 2000 ft. V = 5845 ft/s: paper, section "Configuration"
    assert (d6.sigma_ft_s, d6.scale_length_ft, d6.velocity_ft_s) == (6.2, 1750.0, 5845.0)  # 1e-5 at 75,000 ft
    assert d10.sigma_ft_s == 5.1 and "held at its last altitude" in d10.description  # 95,000 ft > 80,000 ft
    assert dryden(6, probability=1e-4).sigma_ft_s == 3.2
    assert dryden(6, sigma_ft_s=1.0).sigma_ft_s == 1.0
    with pytest.raises(ValueError, match="probability of exceedance 0.5 is not a curve"):
        dryden(6, probability=0.5)
    with pytest.raises(ValueError, match="Dryden scale_length_ft must be a positive number"):
        Dryden(1.0, 0.0, 100.0)


def test_turbulence_data_errors(data_copy):
    (data_copy / "turbulence.toml").unlink()
    with pytest.raises(rh.PlantDataError, match=r"turbulence.toml \[turbulence\]: file not found"):
        load_turbulence_data(data_copy)


# ---------------------------------------------------------------- Lyapunov RMS


def test_first_order_hand_case_and_python_control():
    """x' = -x/T + n: variance 1/(2T); and the closed loop's covariance is python-control's lyap's."""
    for T in (0.01, 1.0, 300.0):
        P, _ = lyapunov_covariance(np.array([[-1.0 / T]]), np.array([[1.0]]))
        assert P[0, 0] == pytest.approx(T / 2, rel=1e-13)
    with pytest.raises(ValueError, match="not stable"):
        lyapunov_covariance(np.array([[1.0]]), np.array([[1.0]]))


def test_agrees_with_control_lyap_in_balanced_coordinates(lqr):
    """python-control's lyap (slycot sb03md) on the balanced closed loop gives our covariance. On the raw matrices
    (condition number ~1e17) its residual is ~6e-2 and the wing-rate variance 20 % off (NOTES.md): that is why
    lyapunov_covariance balances first."""
    from robust_hsv.scaling import balancing_scaling

    m = rh.family(machs=[6], alpha0s=[2])[0]
    cl = gust_closed_loop(m.sys, lqr.controller, dryden(6))
    P, res = lyapunov_covariance(cl.A, cl.B)
    d = balancing_scaling([cl.A]).d
    As, Bs = cl.A * (d[None, :] / d[:, None]), cl.B / d[:, None]
    Pc = ct.lyap(As, Bs @ Bs.T) * np.outer(d, d)
    var, var_c = np.diag(cl.C @ P @ cl.C.T), np.diag(cl.C @ Pc @ cl.C.T)
    assert res < 1e-10
    assert np.allclose(var, var_c, rtol=1e-6)


def test_stable_part():
    """A = [[1, 0.3], [0, -2]], B = C' = [1, 1]: G = 1.1/(s - 1) + 0.9/(s + 2) by partial fractions, so the stable
    part is 0.9/(s + 2) and its output variance 0.9^2 / (2 * 2) = 0.2025."""
    A = np.array([[1.0, 0.3], [0.0, -2.0]])
    B = np.array([[1.0], [1.0]])
    C = np.array([[1.0, 1.0]])
    As, Bs, Cs = stable_part(A, B, C)
    assert np.allclose(np.linalg.eigvals(As), [-2.0])
    for s in (0.5j, 2.0, 3.0 + 1j):
        Gs = (Cs @ np.linalg.solve(s * np.eye(1) - As, Bs)).item()
        assert Gs == pytest.approx(0.9 / (s + 2), rel=1e-12)
    P, _ = lyapunov_covariance(As, Bs)
    assert (Cs @ P @ Cs.T).item() == pytest.approx(0.2025, rel=1e-12)
    with pytest.raises(ValueError, match="no stable part"):
        stable_part(np.array([[1.0]]), B[:1], C[:, :1])


def test_rms_against_a_long_simulated_time_series(lqr):
    """64 independent 60 s records (exact discretization by Van Loan's method, 2 ms; 30 s burn-in): the sample
    variance of each output is the Lyapunov one within four of its standard errors (and 15 %)."""
    m = rh.family(machs=[6], alpha0s=[2])[0]
    names = ["delta_47", "delta_1711", "wing_rate", "theta_x735", "az_x735", "az_cg"]
    cl = gust_closed_loop(m.sys, lqr.controller, dryden(6), outputs=names)
    r = rms_response(m.sys, lqr.controller, turbulence=dryden(6), outputs=names)
    A, B, C = cl.A, cl.B, cl.C
    n, dt = A.shape[0], 0.002
    M = scipy.linalg.expm(np.block([[-A, B @ B.T], [np.zeros((n, n)), A.T]]) * dt)  # Van Loan
    Phi = M[n:, n:].T
    Qd = Phi @ M[:n, n:]
    Qd = (Qd + Qd.T) / 2
    w, V = np.linalg.eigh(Qd)
    L = V * np.sqrt(np.clip(w, 0, None))
    rng = np.random.default_rng(15)
    chains, burn, keep = 64, int(30 / dt), int(60 / dt)
    x = np.zeros((chains, n))
    acc = np.zeros((chains, len(names)))
    acc2 = np.zeros((chains, len(names)))
    PhiT, LT, CT = Phi.T, L.T, C.T
    for k in range(burn + keep):
        x = x @ PhiT + rng.standard_normal((chains, n)) @ LT
        if k >= burn:
            y = x @ CT
            acc += y
            acc2 += y * y
    var_c = acc2 / keep - (acc / keep) ** 2  # per chain
    est, se = var_c.mean(axis=0), var_c.std(axis=0, ddof=1) / np.sqrt(chains)
    lyap = np.array([r.rms[k] ** 2 for k in names])
    assert np.all(np.abs(est - lyap) < 4 * se), (est / lyap, se / lyap)
    assert np.all(np.abs(est / lyap - 1) < 0.15)


def test_rms_response_open_and_closed(lqr):
    m = rh.family(machs=[6], alpha0s=[2])[0]
    ol = rms_response(m.sys, mach=6)
    cl = rms_response(m.sys, lqr.controller, mach=6)
    assert cl.stable and cl.residual < 1e-10
    # 13 deflection outputs: the stations of Eq. (4) / the rows of Table 1
    assert len(cl.deflections) == 13 and cl.worst_deflection[1] in set(cl.stations_in)
    assert ol.rms["wing_rate"] < 1e-12 < cl.rms["wing_rate"]  # no command, no wing motion open loop
    assert cl.open_loop == ol.rms
    # linear in sigma: by hand, 6.2 / 3.1 = 2 (dryden(6) has sigma_w 6.2 ft/s, see above)
    half = rms_response(m.sys, lqr.controller, turbulence=Dryden(3.1, 1750.0, 5845.0))
    assert np.allclose(2 * half.deflections, cl.deflections, rtol=1e-10)
    # an unstable closed loop has no RMS
    K = lqr.controller
    bad = ct.ss(K.A, K.B, K.C, -K.D, inputs=K.input_labels, outputs=K.output_labels)
    assert rms_response(m.sys, bad, mach=6).stable is False


# ---------------------------------------------------------------- the metric and its figure


def test_the_metric_in_validation_and_the_figure(lqr):
    from robust_hsv.reporting.plots import rms_deflection_plot

    fam = rh.family(alpha0s=[1, 2])
    rep = rh.validate(lqr, fam.select(machs=[6]), robust=False)
    s = rep.summary()
    res = rep.results["turbulence"]
    assert len(res.members) == 2
    worst = max(x.worst_deflection[0] for x in res.members)
    assert s["rms_deflection_in"] == worst
    assert s["rms_wing_rate_deg_s"] == pytest.approx(math.degrees(max(x.rms["wing_rate"] for x in res.members)))
    assert s["rms_deflection_station_in"] in set(res.members[0].stations_in)
    ol = max(x.open_loop_deflections.max() for x in res.members)
    assert s["rms_deflection_ratio"] == pytest.approx(worst / ol)
    fig = rms_deflection_plot([rep])
    assert len(fig.axes) == 1 and "Mach 6" in fig.axes[0].get_title()
    import matplotlib.pyplot as plt

    plt.close(fig)


def test_gust_open_loop_is_what_the_open_loop_rms_is_taken_of():
    """gust_open_loop (public, for notebook 06's spectrum): its stable part's Lyapunov covariance gives
    rms_response's open-loop RMS."""
    import robust_hsv as rh
    from robust_hsv.analysis.turbulence import dryden, gust_open_loop, lyapunov_covariance, rms_response, stable_part

    m = rh.family(machs=[6], alpha0s=[2]).at(6, 2)
    d6 = dryden(6)
    G = gust_open_loop(m.sys, d6, outputs=["delta_47"])
    # 23 = 21 plant states (Eq. (3)) + 2 of the Dryden filter, whose denominator is (1 + T s)^2 (model/gust.py)
    assert list(G.input_labels) == ["n_w"] and list(G.output_labels) == ["delta_47"] and G.nstates == 23
    As, Bs, Cs = stable_part(G.A, G.B, G.C)
    P, _ = lyapunov_covariance(As, Bs)
    rms = float(np.sqrt((Cs @ P @ Cs.T)[0, 0]))
    assert rms == pytest.approx(rms_response(m.sys, turbulence=d6, outputs=["delta_47"]).rms["delta_47"], rel=1e-9)
