"""State scaling commutes with the uncertainty objects, and a gain maps back exactly."""

import numpy as np

import robust_hsv as rh

FAM = rh.family()


def test_balancing_reduces_the_spread():
    S = rh.balancing_scaling([m.A for m in FAM])
    A = FAM[0].A
    As, *_ = S.matrices(A, FAM[0].B, FAM[0].C, FAM[0].D)
    assert np.all(S.d > 0) and np.all(np.log2(S.d) == np.round(np.log2(S.d)))  # powers of two
    assert np.linalg.norm(As, 1) < np.linalg.norm(A, 1) / 100
    np.testing.assert_allclose(np.sort_complex(np.linalg.eigvals(As)), np.sort_complex(np.linalg.eigvals(A)), rtol=1e-9)


def test_scaling_commutes_with_lft_affine_and_polytope():
    am = rh.uncertain_plant(FAM.select(machs=[6]), elastic_frequency_pct={2: 5}, actuator_bandwidth_pct=10)
    S = rh.balancing_scaling([m.A for m in FAM])
    d = np.array([0.3, -0.7, 0.9])
    a = S.system(am.lft().at(d))
    b = am.lft().scale_states(S).at(d)
    c = am.scale_states(S).at(d)
    for X in "ABCD":
        np.testing.assert_allclose(getattr(b, X), getattr(a, X), rtol=1e-12, atol=1e-12 * np.abs(getattr(a, X)).max())
        np.testing.assert_allclose(getattr(c, X), getattr(a, X), rtol=1e-12, atol=1e-12 * np.abs(getattr(a, X)).max())
    P = rh.polytope(FAM, mach=6)
    w = np.array([0.1, 0.2, 0.3, 0.4, 0.0])
    np.testing.assert_allclose(P.scale_states(S).at(w).A, S.system(P.at(w)).A, rtol=1e-12, atol=1e-9)


def test_gain_maps_back():
    """u = -K_s x_s with x = D x_s is u = -(K_s D^-1) x: the closed loop is the same, scaled or not."""
    G = FAM[3].sys
    S = rh.balancing_scaling(G.A)
    Gs = S.system(G)
    Ks = np.random.default_rng(1).normal(size=(1, 21))
    K = S.gain_to_physical(Ks)
    e1 = np.sort_complex(np.linalg.eigvals(Gs.A - Gs.B @ Ks))
    e2 = np.sort_complex(np.linalg.eigvals(G.A - G.B @ K))
    np.testing.assert_allclose(e1, e2, rtol=1e-8, atol=1e-8)
