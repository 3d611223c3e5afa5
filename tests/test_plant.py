"""The plant model and family: the paper's tables exactly, its eigenvalues, and the alpha0 reconstruction."""

import control as ct
import numpy as np
import pytest

import robust_hsv as rh


def test_state_order_eq3():
    assert rh.STATE_NAMES[:2] == ("h", "theta")
    assert rh.STATE_NAMES[2:9] == tuple(f"eta{j}" for j in range(1, 8))
    assert rh.STATE_NAMES[9:11] == ("hdot", "thetadot")
    assert rh.STATE_NAMES[18:] == ("a1", "a2", "a3")
    assert len(rh.STATE_NAMES) == 21  # Eq. (3): 2 rigid + 7 elastic coordinates, their 9 rates, 3 actuator states


@pytest.mark.parametrize("mach", [6, 10])
def test_nominal_equals_tables_bit_for_bit(data, mach):
    G = rh.plant(mach)
    fc = data.conditions[float(mach)]
    assert isinstance(G, ct.StateSpace)
    assert G.nstates == 21 and G.ninputs == 1
    assert list(G.state_labels) == list(rh.STATE_NAMES) and G.input_labels == ["delta_cmd"]
    A, B = G.A, G.B
    assert np.array_equal(A[:9, :9], np.zeros((9, 9)))
    assert np.array_equal(A[:9, 9:18], np.eye(9))
    assert np.array_equal(A[:9, 18:], np.zeros((9, 3)))
    assert np.array_equal(A[9:18, :9], fc.a21.values)
    assert np.array_equal(A[9:18, 9:18], fc.a22.values)
    assert np.array_equal(A[9:18, 18:], fc.a23.values)
    assert np.array_equal(A[18:, :18], np.zeros((3, 18)))
    assert np.array_equal(A[18:, 18:], data.a33.values)
    expected_B = np.zeros((21, 1))
    expected_B[18, 0] = 30.619  # B19, the text after Eq. (5)
    assert np.array_equal(B, expected_B)


def test_output_groups():
    G = rh.plant(6, sensor_stations=(646, 824))
    g = rh.output_groups(G)
    assert g["deflections"][0] == "delta_47" and g["deflections"][-1] == "delta_1711" and len(g["deflections"]) == 13
    assert g["surface"] == ["wing_pos", "wing_rate"]
    assert g["sensors"] == ["theta_x646", "q_x646", "az_x646", "theta_x824", "q_x824", "az_x824"]
    # deflection outputs are Table 1 times eta (Eq. (2))
    C = G.C[[G.output_index[n] for n in g["deflections"]]]
    assert np.array_equal(C[:, 2:9], rh.load_plant_data().mode_shapes.values)
    assert not np.any(C[:, :2]) and not np.any(C[:, 9:])


@pytest.mark.parametrize("mach,pitch,partner", [(6, 1.65, -2.0), (10, 2.14, -2.2)])
def test_open_loop_eigenvalues(mach, pitch, partner):
    """MODEL-NOTES / Fig. 8: one unstable real pitch root, a stable partner, elastic modes 2.9-11 Hz.

    The expected roots are MODEL-NOTES' (+1.65 / +2.14 rad/s, partner near -2.0 / -2.2); the labelled
    pitch roots must also be exactly numpy's real eigenvalues of A in that range (an independent
    eigensolver, no labelling)."""
    G = rh.plant(mach)
    t = rh.classify_poles(G)
    p = t.of_kind("pitch")
    unstable = [x for x in p if x.s.real > 0]
    assert len(unstable) == 1 and unstable[0].s.imag == 0
    assert unstable[0].s.real == pytest.approx(pitch, abs=0.01)
    assert min(x.s.real for x in p) == pytest.approx(partner, abs=0.05)
    lam = np.linalg.eigvals(G.A)
    real = np.sort(lam[(np.abs(lam.imag) < 1e-9) & (np.abs(lam.real) > 1.0) & (np.abs(lam.real) < 3.0)].real)
    assert np.allclose(sorted(x.s.real for x in p), real, rtol=1e-9)
    # MODEL-NOTES "slow roots near the origin from h": +0.025 rad/s at Mach 6, +0.0003..0.0004 rad/s at Mach 10
    assert all(abs(x.s) < 0.05 for x in t.of_kind("plunge"))
    el = t.elastic
    assert [x.mode for x in el] == list(range(1, 8))
    assert el[0].freq_hz == pytest.approx(2.9, abs=0.05)  # MODEL-NOTES: elastic modes "from about 2.9 Hz"
    assert 10.9 <= el[-1].freq_hz <= 11.0  # "about 10.9 Hz" (section Propulsion Model)
    assert all(0.015 <= x.damping <= 0.04 for x in el)  # MODEL-NOTES: elastic damping 1.5-4 %
    act = sorted((x.s for x in t.of_kind("actuator")), key=lambda s: s.real)
    # by hand from Table 6 (A33): row 3 gives s^2 + 138.50 s + 74474 -> -138.50/2 = -69.25,
    # sqrt(74474 - 69.25^2) = 263.97; row 1 gives the real root A33(1,1) = -30.619
    assert act[0].real == pytest.approx(-69.25, abs=0.01) and abs(act[0].imag) == pytest.approx(264.0, abs=0.1)
    assert act[1].real == pytest.approx(-30.619, abs=1e-9)


@pytest.mark.parametrize("mach,z_pct,m_pct", [(6.0, 0.99, 3.89), (10.0, 2.62, 2.91)])
def test_units_of_the_propulsive_share(data, mach, z_pct, m_pct):
    """Table 2's propulsive Z_alpha, M_alpha as a share of the whole-vehicle A21 theta column.

    MODEL-NOTES: about 1 % (Z) and 4 % (M) at Mach 6 (by hand from Tables 2 and 3: 12*81008/9813/9915.2
    = 0.999 % and 1.0748e6/8.5861e6/3.2156 = 3.893 %); the Mach 10 shares (hand-computed from
    Tables 2 and 7: 12*68059/9813/3182.1 and 1.1756e6/8.5861e6/4.7025) are 2.6 % and 2.9 %.
    A units slip (ft vs in, lbm vs slug) would be off by 12, 144 or 32.174."""
    v, fc = data.vehicle, data.conditions[mach]
    z_share = 12 * fc.sensitivities["Z_alpha"] / v.mass_slug / fc.a21.values[0, 1]
    m_share = fc.sensitivities["M_alpha"] / v.iyy_slug_ft2 / fc.a21.values[1, 1]
    assert 100 * z_share == pytest.approx(z_pct, abs=0.01)
    assert 100 * m_share == pytest.approx(m_pct, abs=0.01)


def test_increment_structure_and_linearity():
    for mach in (6, 10):
        d3 = rh.propulsive_increment(mach, 3.0)
        assert not np.any(np.delete(d3, [9, 10], axis=0)), "dA touches only the hddot and thetaddot rows"
        assert not np.any(rh.propulsive_increment(mach, 2.0))
        for a in (-1.0, 0.0, 0.5, 1.0):
            np.testing.assert_allclose(rh.propulsive_increment(mach, a), (a - 2.0) * d3, rtol=1e-12, atol=0)
    # Mach 6 has kappa_Z = 0: no change in the hddot row
    assert not np.any(rh.propulsive_increment(6, -1.0)[9])


def test_increment_units_by_hand(data):
    """Mach 10, alpha0 = 3: dM_alpha = 0.4 * M_alpha, entering theta and hdot columns through alpha = theta - hdot/V."""
    dA = rh.propulsive_increment(10, 3.0)
    dMa = 0.4 * 1.1756e06  # Table 2, kappa_M = 0.4/deg
    dZa = 0.4 * 6.8059e04  # Table 2 Mach 10 Z_alpha; kappa_Z = 0.4/deg (plants/alpha0_schedule.toml, an assumption)
    iyy = 3.978e10 / 32.174 / 144  # section "Configuration": 3.978e10 lbm-in^2, g0 = 32.174 ft/s^2 (MODEL-NOTES)
    m = 315722 / 32.174  # section "Configuration": 315,722 lb; V = 9860 ft/s at Mach 10 (same section)
    assert dA[10, 1] == pytest.approx(dMa / iyy, rel=1e-12)
    assert dA[10, 9] == pytest.approx(-dMa / iyy / (12 * 9860.0), rel=1e-12)
    assert dA[9, 1] == pytest.approx(12 * dZa / m, rel=1e-12)
    assert dA[9, 9] == pytest.approx(-dZa / m / 9860.0, rel=1e-12)
    assert dA[10, 2] == pytest.approx(0.4 * 2.1637e04 / iyy, rel=1e-12)  # M_eta1, Table 2 Mach 10
    assert dA[9, 7] == pytest.approx(12 * 0.4 * 6.3761e02 / m, rel=1e-12)  # Z_eta6, Table 2 Mach 10


def test_family_members_and_order(fam):
    # 2 Mach numbers x 5 alpha0: Fig. 8 legend, alpha0 = -1..3 deg in 1-deg steps (plants/alpha0_schedule.toml)
    assert len(fam) == 10
    assert fam.machs == (6.0, 10.0) and fam.alpha0s == (-1.0, 0.0, 1.0, 2.0, 3.0)
    assert [(m.mach, m.alpha0) for m in fam][:2] == [(6.0, -1.0), (6.0, 0.0)]
    assert np.array_equal(fam.at(10, 2).A, rh.plant(10).A)
    assert fam.stack("A").shape == (10, 21, 21)
    assert len(fam.select(machs=[10])) == 5


def test_family_elastic_fixed_pitch_moves(fam):
    """Fig. 8: across alpha0 the elastic eigenvalues do not move (< 0.1 %); the pitch root moves monotonically,
    Mach 10 more than Mach 6."""
    spread = {}
    for mach in fam.machs:
        tabs = [rh.classify_poles(m.sys) for m in fam if m.mach == mach]
        ref = tabs[[m.alpha0 for m in fam if m.mach == mach].index(2.0)]
        for t in tabs:
            for p, q in zip(t.elastic, ref.elastic):
                assert abs(p.s - q.s) / abs(q.s) < 1e-3
        pitch = [t.pitch.s.real for t in tabs]
        assert np.all(np.diff(pitch) > 0), pitch
        spread[mach] = pitch[-1] - pitch[0]
    assert spread[10.0] > spread[6.0] > 0
