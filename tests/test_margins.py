"""analysis.margins: crossings by root finding against hand computations, python-control, and closed-loop eigenvalues.

Reference values: hand computations in the docstrings, python-control's
``stability_margins`` on exact transfer functions (polynomial roots) and
``disk_margins``, and the exact eigenvalue margins (an independent time-domain
computation).
"""

import math

import control as ct
import numpy as np
import pytest

from robust_hsv.analysis import BrokenLoop, crossings, disk_margin, exact_margins, frequency_grid, peak_gain


def _loop(tf) -> BrokenLoop:
    return BrokenLoop.from_system(ct.ss(tf))


S = ct.tf("s")


def test_classic_loop_against_hand_and_python_control():
    """L = 2 / (s (s + 1) (s + 2)): phase crossover at sqrt(2) rad/s with |L| = 1/3 (GM 20 log10 3 = 9.54 dB); the gain
    crossover solves w^2 (w^2 + 1)(w^2 + 4) = 4, PM = 90 - atan(w_c) - atan(w_c / 2)."""
    tf = 2 / (S * (S + 1) * (S + 2))
    lp = _loop(tf)
    cr = crossings(lp)
    ph = [c for c in cr if c.kind == "phase"]
    gc = [c for c in cr if c.kind == "gain"]
    assert len(ph) == 1 and len(gc) == 1
    assert ph[0].w == pytest.approx(math.sqrt(2), rel=1e-9)
    assert ph[0].gain_margin_db == pytest.approx(20 * math.log10(3), abs=1e-8)
    wc = math.sqrt(np.roots([1, 5, 4, -4]).real.max())  # w^2 from the cubic in w^2
    assert gc[0].w == pytest.approx(wc, rel=1e-9)
    assert gc[0].phase_margin_deg == pytest.approx(90 - math.degrees(math.atan(wc) + math.atan(wc / 2)), abs=1e-7)
    gm, pm, _, wpc, wgc, _ = ct.stability_margins(tf)
    assert 20 * math.log10(gm) == pytest.approx(ph[0].gain_margin_db, abs=1e-6) and wpc == pytest.approx(ph[0].w)
    assert pm == pytest.approx(gc[0].phase_margin_deg, abs=1e-6) and wgc == pytest.approx(gc[0].w)
    ex = exact_margins(lp)
    assert ex.gain_up.value == pytest.approx(20 * math.log10(3), abs=1e-5)
    assert abs(ex.gain_up.root.imag) == pytest.approx(math.sqrt(2), rel=1e-4)  # the root crosses at the crossover
    assert ex.phase.value == pytest.approx(gc[0].phase_margin_deg, abs=1e-4)
    assert ex.gain_down.value == -math.inf  # no reduction destabilizes it (within the 40 dB searched)


def test_a_phase_crossing_between_grid_points_is_located_exactly():
    """On a 12-point grid, the crossing at sqrt(2) rad/s lies between samples: Brent's method still finds it."""
    lp = _loop(2 / (S * (S + 1) * (S + 2)))
    w = np.geomspace(0.05, 50, 12)
    assert not np.any(np.isclose(w, math.sqrt(2), rtol=1e-3))
    ph = [c for c in crossings(lp, w) if c.kind == "phase"]
    assert ph[0].w == pytest.approx(math.sqrt(2), rel=1e-9)
    assert exact_margins(lp).gain_up.value == pytest.approx(ph[0].gain_margin_db, abs=1e-5)  # and the eigenvalues agree


def test_zero_frequency_crossing():
    """L = K / (s - p) with p = 1e-3 (a slow unstable root, like the plunge root) and K = 1.2 p: the closed loop
    s = p - K is stable, L(0) = -K/p = -1.2 lies on the negative real axis at w = 0, so a gain reduction of
    20 log10(1.2) = 1.58 dB destabilizes it. A grid starting at 0.01 rad/s (the old one) cannot see it."""
    p = 1e-3
    tf = 1.2 * p / (S - p) * 100 / (S + 100)
    lp = _loop(tf)
    cr = crossings(lp)
    zero = [c for c in cr if c.kind == "phase" and c.w == 0.0]
    assert len(zero) == 1
    assert zero[0].gain_margin_db == pytest.approx(-20 * math.log10(1.2), abs=1e-9)
    ex = exact_margins(lp)
    assert ex.gain_down.value == pytest.approx(-20 * math.log10(1.2), abs=1e-5)
    assert abs(ex.gain_down.root) < 1e-4  # a real root through the origin
    assert frequency_grid(lp)[0] <= 1e-5  # two decades below the slowest pole


def test_gain_margin_inside_a_resonance_and_windows_around_lightly_damped_poles():
    """A rigid loop 4/(s (s/2 + 1)) plus a 1 %-damped mode at 25 rad/s whose peak reaches about -3 dB: the phase
    crossing inside the resonance is found (it fixes the exact gain rise), and the peak is refined by the search."""
    wr, z = 25.0, 0.01
    res = 0.02 * wr**2 / (S**2 + 2 * z * wr * S + wr**2)
    tf = 4 / (S * (S / 2 + 1)) * (1 + res * 35)
    lp = _loop(tf)
    cr = crossings(lp)
    ex = exact_margins(lp)
    up = min(c.gain_margin_db for c in cr if c.kind == "phase" and c.gain_margin_db > 0)
    assert ex.gain_up.value == pytest.approx(up, abs=1e-4)
    w_up = [c.w for c in cr if c.kind == "phase" and c.gain_margin_db == up][0]
    assert 0.85 * wr < w_up < 1.15 * wr  # inside the mode's band
    assert abs(ex.gain_up.root.imag) == pytest.approx(w_up, rel=1e-4)  # the root crosses where the curve does
    pk, wpk = peak_gain(lp, 0.85 * wr, 1.15 * wr, frequency_grid(lp))
    fine = np.linspace(0.85 * wr, 1.15 * wr, 200001)
    assert pk == pytest.approx(20 * np.log10(np.abs(lp(fine)).max()), abs=1e-6)
    # python-control on the exact transfer function agrees on every crossing of the negative real axis
    gms = ct.stability_margins(tf, returnall=True)[0]
    ours = sorted(10 ** (-c.gain_margin_db / 20) for c in cr if c.kind == "phase" and c.w > 0)
    np.testing.assert_allclose(sorted(1 / np.asarray(gms)), ours, rtol=1e-6)


def test_disk_margin_against_python_control():
    """Our refined minimum is at most python-control's gridded one and agrees to the grid's resolution."""
    tf = 2 / (S * (S + 1) * (S + 2))
    lp = _loop(tf)
    w = np.geomspace(1e-2, 1e2, 4000)
    dm = disk_margin(lp, w)
    alpha, dgm, dpm = ct.disk_margins(ct.ss(tf), w)
    assert dm.alpha <= alpha + 1e-12 and dm.alpha == pytest.approx(alpha, rel=1e-4)
    assert dm.gain_margin_db == pytest.approx(dgm, rel=1e-3) and dm.phase_margin_deg == pytest.approx(dpm, rel=1e-3)
    # the disk margin is the more conservative one: 20 log10 3 = 9.54 dB is the classical gain margin (hand
    # calculation in the first test's docstring); the 53.5 deg bound has no stated source (the classical PM is 32.6 deg)
    assert dm.gain_margin_db <= 20 * math.log10(3) and dm.phase_margin_deg <= 53.5


def test_k_over_s_has_the_whole_half_plane_disk():
    """L = k/s: |1 + L| / |1 - L| = 1 at every w, alpha = 2 (gain margin infinite, phase margin 90 deg)."""
    dm = disk_margin(_loop(3 / S), np.geomspace(1e-3, 1e3, 500))
    assert dm.alpha == pytest.approx(2.0, rel=1e-9) and dm.phase_margin_deg == pytest.approx(90.0)


def test_exact_margins_refuse_an_unstable_loop():
    with pytest.raises(ValueError, match="stable at its nominal gain"):
        exact_margins(_loop(-2 / (S + 1)))


def test_the_broken_loop_closes_to_the_closed_loop_and_to_python_control():
    """broken_loop(G, K) closed with gain 1 has the closed loop's eigenvalues (loops.closed_loop) and python-control's
    feedback of the same loop (an independent interconnection)."""
    import robust_hsv as rh
    from robust_hsv.analysis.loops import broken_loop, closed_loop, loop_transfer

    fam = rh.family(machs=[6], alpha0s=[2], sensor_stations=(735,))
    m = fam.at(6, 2)
    K = ct.ss([[-5.0]], [[1.0, 0.0]], [[2.0]], [[3.0, 0.4]], inputs=["theta_x735", "q_x735"], outputs=["delta_cmd"])
    lp = broken_loop(m.sys, K)
    ours = np.sort_complex(np.linalg.eigvals(lp.closed_loop_A(1.0)))
    ref = np.sort_complex(np.linalg.eigvals(closed_loop(m.sys, K).A))
    pc = np.sort_complex(ct.feedback(loop_transfer(m.sys, K), 1).poles())
    np.testing.assert_allclose(ours, ref, rtol=1e-7, atol=1e-7)
    np.testing.assert_allclose(ours, pc, rtol=1e-6, atol=1e-6)
    w = np.geomspace(0.1, 300, 50)
    Lpc = np.asarray(loop_transfer(m.sys, K)(1j * w)).reshape(-1)
    # to 1e-6 of the loop's scale: near an antiresonance (|L| ~ 0.01) the two realizations (ours balanced,
    # python-control's raw, cond(A) ~ 1e17) differ in the 7th digit
    np.testing.assert_allclose(lp(w), Lpc, rtol=1e-6, atol=1e-6 * np.abs(Lpc).max())


def test_the_modal_frequency_response_against_the_direct_solve_and_python_control(ref_designs, ref_family):
    """L(jw) from the modal form agrees with (jw I - A)^-1 B solved at each frequency and with python-control
    on every reference loop (1e-6 relative where |L| > 1e-6); a defective A (a Jordan block) is solved directly."""
    from robust_hsv.analysis.loops import broken_loop

    w = np.concatenate([[0.0], np.geomspace(1e-4, 1e4, 600)])
    for name, d in ref_designs.items():
        for m in list(ref_family)[::3]:
            lp = broken_loop(m.sys, d.controller_for(m.mach))
            fast, direct = lp(w), lp._direct(w)
            keep = np.abs(direct) > 1e-6
            np.testing.assert_allclose(fast[keep], direct[keep], rtol=1e-6, err_msg=f"{name} {m.name}")
            pc = np.squeeze(ct.ss(lp.A, lp.B, lp.C, lp.D).frequency_response(w[1::50]).complex)
            np.testing.assert_allclose(fast[1::50], pc, rtol=1e-6, err_msg=f"{name} {m.name} python-control")
    jordan = BrokenLoop(np.array([[-1.0, 1.0], [0.0, -1.0]]), np.array([[0.0], [1.0]]), np.array([[1.0, 0.0]]))
    assert jordan._modal() is None
    # by hand: (sI - A)^-1 = [[1/(s+1), 1/(s+1)^2], [0, 1/(s+1)]], so C (sI - A)^-1 B = 1/(s+1)^2
    np.testing.assert_allclose(jordan(np.array([0.0, 2.0])), 1 / (1j * np.array([0.0, 2.0]) + 1) ** 2, rtol=1e-12)
