"""Robust stability margin: scalar and two-parameter examples whose exact value is known, and the family."""

import control as ct
import numpy as np
import pytest

import robust_hsv as rh
from robust_hsv.analysis.closed_lft import lft_closed_loop
from robust_hsv.analysis.robust_margin import robust_margin
from robust_hsv.uncertainty import AffineModel, RealParam
from robust_hsv.uncertainty._systems import Signals


def _toy(w):
    """xdot = (1 + w1 d1 + w2 d2) x + u, u = -2 x: A_cl = -1 + w1 d1 + w2 d2, unstable once w.d >= 1."""
    p = len(w)
    params = tuple(RealParam(f"p{i}", 0.0, -1.0, 1.0) for i in range(p))
    M0 = np.array([[1.0, 1.0], [1.0, 0.0]])
    Mi = tuple(np.array([[wi, 0.0], [0.0, 0.0]]) for wi in w)
    return AffineModel(params, M0, Mi, Signals(("x",), ("delta_cmd",), ("y",)))


K = ct.ss([], [], [], [[-2.0]], inputs=["x"], outputs=["delta_cmd"])


def test_scalar_example_exact_margin():
    """w = 0.5: destabilized at delta = 2 exactly, so k_max = 2."""
    r = robust_margin(_toy([0.5]).lft(), K)
    assert r.upper == pytest.approx(2.0, rel=2e-4) and r.upper >= 2.0
    assert r.delta[0] == pytest.approx(2.0, rel=2e-4)
    assert 1.85 <= r.lower <= 2.0  # 1/mu with the 5 % complex companion: conservative by at most ~5 %


def test_two_parameter_example_exact_margin():
    """w = (0.3, 0.2): the worst corner delta = k (1, 1) gives 0.5 k = 1, so k_max = 2 (inf-norm)."""
    r = robust_margin(_toy([0.3, 0.2]).lft(), K)
    assert r.upper == pytest.approx(2.0, rel=2e-4)
    np.testing.assert_allclose(r.delta, [2.0, 2.0], rtol=2e-4)
    assert 1.7 <= r.lower <= 2.0


def test_closed_lft_reproduces_closed_loops_of_the_family():
    """A(delta) of the closed LFT equals the closed loop of the member built directly."""
    from robust_hsv.analysis.loops import closed_loop
    from robust_hsv.synthesis import LQRSpec, design_lqr

    fam = rh.family(machs=[10])
    d = design_lqr(fam, LQRSpec(design_point=(10, 2)))
    am = rh.affine_from_family(fam)
    cl = lft_closed_loop(am.lft(), d.controller)
    for m in fam:
        A = cl.A_at(am.delta_of(alpha0=m.alpha0)[None])[0]
        np.testing.assert_allclose(A, closed_loop(m.sys, d.controller).A, rtol=1e-9, atol=1e-9 * np.abs(A).max())


def test_reference_lqr_covers_the_alpha0_spread():
    from robust_hsv.synthesis.specs import default_designs_dir, load_spec, synthesize

    fam = rh.family()
    d = synthesize(load_spec(default_designs_dir() / "lqr_m6.toml"), fam)
    for mach in (6.0, 10.0):
        r = robust_margin(rh.affine_from_family(fam, mach=mach).lft(), d.controller)
        assert 1.0 < r.lower <= r.upper
        # the destabilizing delta really destabilizes
        am = rh.affine_from_family(fam, mach=mach)
        from robust_hsv.analysis.loops import closed_loop
        G = am.at(r.delta * 1.001, extrapolate=True)
        assert np.linalg.eigvals(closed_loop(G, d.controller).A).real.max() >= 0


def test_monte_carlo_on_stacked_arrays_matches_one_at_a_time():
    from robust_hsv.analysis.loops import closed_loop
    from robust_hsv.analysis.montecarlo import sampled_abscissa
    from robust_hsv.synthesis import LQRSpec, design_lqr

    fam = rh.family(machs=[10])
    d = design_lqr(fam, LQRSpec(design_point=(10, 2)))
    am = rh.uncertain_plant(fam, elastic_frequency_pct={2: 5}, propulsive_gain_pct=20)
    deltas, ab = sampled_abscissa(am.lft(), d.controller, 25, rng=3)
    assert deltas.shape == (25, 3) and np.all(np.abs(deltas) <= 1)
    for dl, a in zip(deltas[:5], ab[:5]):
        ref = np.linalg.eigvals(closed_loop(am.at(dl), d.controller).A).real.max()
        assert a == pytest.approx(ref, abs=1e-9)
    d2, ab2 = sampled_abscissa(am.lft(), d.controller, 25, rng=3)
    assert np.array_equal(d2, deltas) and np.array_equal(ab2, ab)


def _rank_one_mu(a, b, real):
    """Mixed mu of a b^H exactly: det(I - Delta a b^H) = 1 - sum delta_i conj(b_i) a_i, so 1/mu is the smallest
    max |delta_i| (real on the real blocks) with sum delta_i c_i = 1 -- a second-order cone program."""
    import cvxpy as cp

    c = np.conj(b) * a
    t = cp.Variable()
    dr = cp.Variable(int(real.sum()))
    dc = cp.Variable(int((~real).sum()), complex=True)
    s = c[real] @ dr + c[~real] @ dc
    cp.Problem(cp.Minimize(t), [cp.real(s) == 1, cp.imag(s) == 0, cp.abs(dr) <= t, cp.abs(dc) <= t]).solve(
        solver="CLARABEL")
    return 1.0 / t.value


def test_dg_bound_is_exact_on_rank_one_matrices():
    """On rank-one matrices the D-G bound equals mixed mu (Young 1994); mu itself from a convex program here."""
    from robust_hsv.analysis.mu import dg_bound

    rng = np.random.default_rng(3)
    for _ in range(6):
        m = 6
        a = rng.standard_normal(m) + 1j * rng.standard_normal(m)
        b = rng.standard_normal(m) + 1j * rng.standard_normal(m)
        real = rng.random(m) < 0.6
        mu = _rank_one_mu(a, b, real)
        beta = dg_bound(np.outer(a, np.conj(b)), real, maxiter=300)[0]
        assert mu * (1 - 1e-6) <= beta <= mu * (1 + 1e-3)   # never below mu (it is a bound), and tight


def test_dg_bound_certificate_and_ab13md_on_the_structural_loop():
    """On the structural LFT of a reference design: every certificate checks in the unscaled form
    Z^H D^2 Z + j (G Z - Z^H G) <= beta^2 D^2, and the bound is as tight as slycot's ab13md (within 1.5 %)."""
    from robust_hsv.analysis.mu import ab13md_bound, complex_companion, mu_grid, scaled_norm_bound, mu_structure, dg_bound
    from robust_hsv.synthesis.specs import default_designs_dir, load_spec, synthesize
    from robust_hsv.uncertainty import uncertain_plant

    d = synthesize(load_spec(default_designs_dir() / "lqr_m6.toml"), rh.family())
    fam = rh.family(machs=[10])
    su = uncertain_plant(fam, 10, elastic_frequency_pct=10, elastic_damping_pct=50).lft()
    cl = lft_closed_loop(su, d.controller_for(10))
    grid = mu_grid(cl)
    N = np.stack([cl.N_at(w) for w in grid])
    Z = complex_companion(N, 0.05)
    nblock, itype = mu_structure(N.shape[1], 0.05)
    real = itype == 1
    cheap, d_osb = scaled_norm_bound(Z)
    for i in np.argsort(-cheap)[[0, 5]]:   # the highest cheap bound, and one a little way down
        beta, dd, gh = dg_bound(Z[i], real, d_osb[i])
        D2, G = np.diag(dd ** 2), np.diag(gh * dd ** 2)
        Zh = Z[i].conj().T
        L = Zh @ D2 @ Z[i] + 1j * (G @ Z[i] - Zh @ G) - (beta * (1 + 1e-9)) ** 2 * D2
        assert np.linalg.eigvalsh(0.5 * (L + L.conj().T)).max() <= 1e-9 * np.abs(D2).max()
        assert beta <= cheap[i] + 1e-12
        assert beta <= ab13md_bound(Z[i], nblock, itype)[0] * 1.015   # measured: within 1.1 %, often below
