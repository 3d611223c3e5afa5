"""Robust stability margin: scalar and two-parameter examples whose exact value is known, and the family."""

import control as ct
import numpy as np
import pytest
from _mu_reference import rank_one_mu

import robust_hsv as rh
from robust_hsv.analysis.closed_lft import lft_closed_loop
from robust_hsv.analysis.robust_margin import MarginMethod, robust_margin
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
    # one parameter: the exact margin (one_parameter_margin), by hand 1 / 0.5
    assert r.lower == pytest.approx(2.0, rel=1e-8) and r.lower < 2.0 and r.method is MarginMethod.ONE_PARAMETER


def test_two_parameter_example_exact_margin():
    """w = (0.3, 0.2): the worst corner delta = k (1, 1) gives 0.5 k = 1, so k_max = 2 (inf-norm)."""
    r = robust_margin(_toy([0.3, 0.2]).lft(), K)
    assert r.upper == pytest.approx(2.0, rel=2e-4)
    np.testing.assert_allclose(r.delta, [2.0, 2.0], rtol=2e-4)
    assert r.certified and 2.0 / (1 + r.notes["slack"]) * (1 - 1e-6) <= r.lower <= 2.0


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
    # 25 samples asked for; 3 parameters (alpha0, stiffness_eta2, propulsive_gain); |delta| <= 1 is the set
    assert deltas.shape == (25, 3) and np.all(np.abs(deltas) <= 1)
    for dl, a in zip(deltas[:5], ab[:5]):
        ref = np.linalg.eigvals(closed_loop(am.at(dl), d.controller).A).real.max()
        assert a == pytest.approx(ref, abs=1e-9)
    d2, ab2 = sampled_abscissa(am.lft(), d.controller, 25, rng=3)
    assert np.array_equal(d2, deltas) and np.array_equal(ab2, ab)


def test_dg_bound_is_exact_on_rank_one_matrices():
    """On rank-one matrices the D-G bound equals mixed mu (Young 1994); mu itself from a convex program here."""
    from robust_hsv.analysis.mu_bound import dg_bound

    rng = np.random.default_rng(3)
    for _ in range(6):
        m = 6
        a = rng.standard_normal(m) + 1j * rng.standard_normal(m)
        b = rng.standard_normal(m) + 1j * rng.standard_normal(m)
        real = rng.random(m) < 0.6
        mu = rank_one_mu(a, b, real)
        beta = dg_bound(np.outer(a, np.conj(b)), real, maxiter=300)[0]
        assert mu * (1 - 1e-6) <= beta <= mu * (1 + 1e-3)  # never below mu (it is a bound), and tight


def test_dg_bound_with_a_target_stops_there_and_its_bound_is_still_proven(monkeypatch):
    """target: the minimization stops at the first point at or below it (fewer evaluations, a bound between the
    full minimization's and the target), the bound returned is what its scaling certifies, and a target above
    the start returns the start itself."""
    from robust_hsv.analysis import mu_bound
    from robust_hsv.analysis.mu_bound import certificate_bound, dg_bound, scaled_norm_bound

    rng = np.random.default_rng(5)
    m, reps = 6, (2, 1, 1, 1, 1)
    Z = rng.standard_normal((m, m)) + 1j * rng.standard_normal((m, m))
    real = np.array([1, 1, 1, 1, 1, 0], bool)
    d0 = scaled_norm_bound(Z[None])[1][0]
    calls = []
    value_grad = mu_bound._dg_value_grad
    monkeypatch.setattr(mu_bound, "_dg_value_grad", lambda *a: calls.append(1) or value_grad(*a))
    full = dg_bound(Z, real, d0, reps=reps)
    n_full = len(calls)
    start = float(certificate_bound(Z[None], d0, np.zeros(m))[0])
    assert full[0] < start * 0.99  # the minimization has room to stop early in
    target = 0.5 * (full[0] + start)
    calls.clear()
    beta, T, G = dg_bound(Z, real, d0, reps=reps, target=target)
    assert full[0] <= beta <= target * (1 + 1e-9)
    assert len(calls) < n_full / 4
    assert beta == pytest.approx(float(certificate_bound(Z[None], T, G)[0]), rel=1e-12)
    beta_start = dg_bound(Z, real, d0, reps=reps, target=start * 1.01)[0]
    assert beta_start == pytest.approx(start, rel=1e-12)


def test_dg_bound_certificate_and_ab13md_on_the_structural_loop():
    """On the structural LFT of a reference design: every certificate checks in the unscaled form
    Z^H D^2 Z + j (G Z - Z^H G) <= beta^2 D^2, and the bound is as tight as slycot's ab13md (within 1.5 %)."""
    from robust_hsv.analysis.mu import mu_grid
    from robust_hsv.analysis.mu_bound import ab13md_bound, complex_companion, scaled_norm_bound, mu_structure, dg_bound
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
    for i in np.argsort(-cheap)[[0, 5]]:  # the highest cheap bound, and one a little way down
        beta, dd, gh = dg_bound(Z[i], real, d_osb[i])
        D2, G = np.diag(dd**2), np.diag(gh * dd**2)
        Zh = Z[i].conj().T
        L = Zh @ D2 @ Z[i] + 1j * (G @ Z[i] - Zh @ G) - (beta * (1 + 1e-9)) ** 2 * D2
        assert np.linalg.eigvalsh(0.5 * (L + L.conj().T)).max() <= 1e-9 * np.abs(D2).max()
        assert beta <= cheap[i] + 1e-12
        assert beta <= ab13md_bound(Z[i], nblock, itype)[0] * 1.015  # measured: within 1.1 %, often below


def _random_closed_lft(seed=3, n=8, reps=(1, 2, 1)):
    """A stable random loop with a feedthrough Dzw seen by Delta (so (I - Dzw Delta)^-1 is not the identity)."""
    from robust_hsv.analysis.closed_lft import ClosedLFT

    g = np.random.default_rng(seed)
    nw = sum(reps)
    A = g.normal(size=(n, n))
    A -= (np.max(np.linalg.eigvals(A).real) + 0.5) * np.eye(n)
    return ClosedLFT(A, g.normal(size=(n, nw)), g.normal(size=(nw, n)), 0.2 * g.normal(size=(nw, nw)), reps)


def _followed_fd(cl, delta, near, h=1e-6):
    """Central finite differences of the eigenvalue of A(delta) nearest ``near``, in every delta_i."""
    out = []
    for i in range(len(cl.reps)):
        e = np.zeros(len(cl.reps))
        e[i] = h
        lp, lm = (np.linalg.eigvals(cl.A_at((delta + s * e)[None]))[0] for s in (1, -1))
        out.append((lp[np.argmin(np.abs(lp - near))] - lm[np.argmin(np.abs(lm - near))]) / (2 * h))
    return np.array(out)


@pytest.mark.parametrize("which", ["random, with feedthrough", "structural loop of lqr_m6"])
def test_eigenvalue_gradients_agree_with_finite_differences(which, fam, monkeypatch):
    """ClosedLFT.eig_gradients (every eigenvalue, from the eigendecomposition) and followed_gradients (one
    eigenvalue per row, by inverse iteration: what the searches' ascents use) against central differences, on
    a random loop with Dzw != 0 and repeated blocks, and on a reference design's structural loop."""
    from robust_hsv.validation.robust import structural_loop_set
    from robust_hsv.synthesis.specs import default_designs_dir, load_spec, synthesize

    if which.startswith("random"):
        cl = _random_closed_lft()
        X = np.random.default_rng(0).uniform(-0.3, 0.3, (5, len(cl.reps)))
    else:
        K = synthesize(load_spec(default_designs_dir() / "lqr_m6.toml"), fam).controller_for(10.0)
        cl = lft_closed_loop(structural_loop_set(fam, 10.0, K, rh.Requirements(), data=fam.data), K)
        X = np.random.default_rng(0).uniform(-0.5, 0.5, (5, len(cl.reps)))
    lam, G = cl.eig_gradients(X)
    osc = np.where(np.abs(lam.imag) > 1e-3, lam.real, -np.inf)
    j = np.argmax(osc, axis=1)  # the least damped oscillatory mode of each row (simple, away from others)
    rows = np.arange(len(X))
    near = lam[rows, j] + 1e-9
    with monkeypatch.context() as m:  # inverse iteration on every row here: no row may fall back
        m.setattr(type(cl), "eig_gradients", lambda *a, **k: pytest.fail("a row fell back to eig_gradients"))
        lam2, j2, g2 = cl.followed_gradients(X, near)
    tol = 1e-9 * np.abs(lam).max()
    assert np.abs(lam2[rows, j2] - lam[rows, j]).max() <= tol  # the same eigenvalue followed (by value:
    # the balanced and unbalanced eigenvalue problems need not list them in the same order)
    assert np.abs(lam2[:, :, None] - lam[:, None, :]).min(axis=2).max() <= tol  # the same spectra
    for r in rows:
        fd = _followed_fd(cl, X[r], lam[r, j[r]])
        scale = np.abs(fd).max()
        assert np.abs(G[r, j[r]] - fd).max() <= 1e-4 * scale, (G[r, j[r]], fd)
        assert np.abs(g2[r] - G[r, j[r]]).max() <= 1e-7 * scale, (g2[r], G[r, j[r]])


def test_followed_gradient_of_a_near_repeated_eigenvalue_comes_from_the_eigendecomposition():
    """Two eigenvalues 1e-10 apart: any mix of their eigenvectors passes a residual test, so inverse iteration
    cannot tell them apart (a reviewer measured its gradient off by 1.7 there); the row falls back to
    eig_gradients, and only that row."""
    from robust_hsv.analysis.closed_lft import ClosedLFT

    g = np.random.default_rng(5)
    Q = np.linalg.qr(g.normal(size=(6, 6)))[0]
    A = Q @ np.diag([-1.0, -1.0 + 1e-10, -2.0, -3.0, -4.0, -5.0]) @ Q.T
    cl = ClosedLFT(A, g.normal(size=(6, 2)), g.normal(size=(2, 6)), np.zeros((2, 2)), (1, 1))
    X = np.zeros((2, 2))  # the centre twice: the first row follows -4, the second the near pair at -1
    calls = []
    real = ClosedLFT.eig_gradients

    def spy(self, deltas):
        calls.append(np.array(deltas))
        return real(self, deltas)

    import unittest.mock as um

    with um.patch.object(ClosedLFT, "eig_gradients", spy):
        lam, j, grad = cl.followed_gradients(X, np.array([-4.0 + 0j, -1.0 + 0j]))
    assert len(calls) == 1 and np.array_equal(calls[0], X[1:]), calls  # the near pair's row only
    lam_ref, g_ref = real(cl, X[1:])
    jr = np.argmin(np.abs(lam_ref[0] + 1.0))
    assert np.allclose(grad[1], g_ref[0, jr]) and abs(lam[1, j[1]] - lam_ref[0, jr]) < 1e-12
    # the first row follows -4, far from the others: inverse iteration, against central differences
    fd = _followed_fd(cl, X[0], -4.0)
    assert np.abs(grad[0] - fd).max() <= 1e-5 * np.abs(fd).max()


# ----------------------------------------------------------------------------- decisive margins


def _oscillators(w, zeta=0.02, wn=(3.0, 7.0), coupling=0.4):
    """Two coupled, lightly damped oscillators (4 states) under real parameters: delta_i scales mode i's
    stiffness by 1 + 0.2 delta_i and its damping by 1 + 0.5 delta_{i+2}, and a fifth moves the coupling; the
    output feedback u = -K y closes the loop. Frequency-dependent, with crossings near both modes: small enough
    to grid the parameter box finely, which a test then does from the definition."""
    w1, w2 = wn
    A0 = np.array(
        [[0, 1, 0, 0], [-(w1**2), -2 * zeta * w1, coupling, 0], [0, 0, 0, 1], [-coupling, 0, -(w2**2), -2 * zeta * w2]],
        dtype=float,
    )
    B = np.array([[0.0], [1.0], [0.0], [0.5]])
    C = np.array([[0.0, 1.0, 0.0, 0.8]])
    dirs = []
    for i, wi in enumerate((w1, w2)):
        M = np.zeros((5, 5))
        M[2 * i + 1, 2 * i] = -0.2 * wi**2 * w[0]
        dirs.append(M)
    for i, wi in enumerate((w1, w2)):
        M = np.zeros((5, 5))
        M[2 * i + 1, 2 * i + 1] = -0.5 * 2 * zeta * wi * w[1]
        dirs.append(M)
    M = np.zeros((5, 5))
    M[1, 2] = 0.5 * coupling * w[2]
    dirs.append(M)
    M0 = np.block([[A0, B], [C, np.zeros((1, 1))]])
    params = tuple(RealParam(n, 0.0, -1.0, 1.0) for n in ("w1", "w2", "z1", "z2", "c"))
    return AffineModel(params, M0, tuple(dirs), Signals(("x1", "v1", "x2", "v2"), ("u",), ("y",)))


def _box_grid(p, n_per_axis=5):
    """Every combination of ``n_per_axis`` values in [-1, 1] per parameter (the vertices among them)."""
    return np.array(np.meshgrid(*[np.linspace(-1, 1, n_per_axis)] * p)).reshape(p, -1).T


@pytest.mark.parametrize(("gain", "converge"), [(0.6, True), (1.5, True), (3.0, True), (1.5, False)])
def test_small_problem_interval_is_decided_and_brackets_k_max_from_the_definition(gain, converge):
    """A 5-parameter, 4-state loop small enough to grid. From the definition: every point of the box of size
    0.999 lower is stable (3125 grid points and 20 000 random ones: the proven bound stays proven); the
    smallest size whose grid holds an unstable point is at least the search's upper end, within the scan's
    1 % steps (the search does as well as the grid); the upper end's delta is unstable; upper / lower <= 1.05.
    Also with the quasi-Newton D-G bound alone (``mu_converge=False``)."""
    unc = _oscillators((1.0, 1.0, 1.0)).lft()
    Kg = ct.ss([], [], [], [[-gain]], inputs=["y"], outputs=["u"])
    r = robust_margin(unc, Kg, k_search=20.0, mu_converge=converge)
    cl = lft_closed_loop(unc, Kg)
    # 1.05: the "decided" criterion (robust_hsv/analysis/robust_margin.py, DECIDED_RATIO)
    assert r.certified and r.ratio <= 1.05, (r.lower, r.upper)
    pts = np.concatenate([_box_grid(5), np.random.default_rng(7).uniform(-1, 1, (20000, 5))])
    assert np.max(np.linalg.eigvals(cl.A_at(0.999 * r.lower * pts)).real) < 0
    grid = _box_grid(5)
    k_grid = next(
        (k for k in r.lower * 1.01 ** np.arange(1, 40) if np.max(np.linalg.eigvals(cl.A_at(k * grid)).real) >= 0),
        np.inf,
    )
    assert r.upper <= k_grid * 1.01
    assert np.max(np.linalg.eigvals(cl.A_at(r.delta[None])[0]).real) >= 0


@pytest.mark.parametrize("converge", [False, True])
def test_each_certificate_holds_over_its_whole_interval(converge):
    """The coverage of the mu bound, checked densely: at 4000 frequencies inside each certified interval, the
    interval's (D, G) certificate gives a bound below beta (certificate_bound, the scaled form), and the
    intervals chain from 0 to infinity; with the quasi-Newton bound alone and with the converged one
    (``converge``), whose certificates are taken with less room."""
    from robust_hsv.analysis.mu import mu_lower_margin
    from robust_hsv.analysis.mu_bound import certificate_bound

    unc = _oscillators((1.0, 1.0, 1.0)).lft()
    cl = lft_closed_loop(unc, ct.ss([], [], [], [[-1.5]], inputs=["y"], outputs=["u"]))
    mb = mu_lower_margin(cl, converge=converge)
    assert mb.certified and mb.intervals[0].low == 0.0 and mb.intervals[-1].high == np.inf
    for a, b in zip(mb.intervals, mb.intervals[1:]):
        assert b.low < a.high < b.high and b.low <= b.at_rad_s < b.high  # each holds the last one's end inside
    for c in mb.intervals:
        hi = min(c.high, 1e3)
        ws = np.linspace(c.low, hi, 4000)[1:-1]
        Z = np.stack([cl.N_at(w) for w in ws])
        assert np.max(certificate_bound(Z, c.d, c.ghat)) < mb.peak


@pytest.mark.parametrize("gain", [0.6, 1.5])
def test_the_converged_margin_does_not_depend_on_where_the_quasi_newton_minimizations_stop(gain, monkeypatch):
    """What a BLAS kernel's rounding does to the quasi-Newton D-G minimizations (they stop elsewhere), done on
    purpose: every minimization of the bound over frequency capped at 100 (the default), 20 and 8 iterations.
    Converged (the default), the proven margin is the same within 1e-6 (measured: 5e-9); the quasi-Newton bound
    alone moves by more than 1e-4 under the same caps, so the check can tell. At gain 0.6 the grid misses the
    peak and the coverage raises beta to the local maximum of the converged bound; at 1.5 the grid's converged
    peak holds."""
    import functools

    import robust_hsv.analysis.mu as mu
    import robust_hsv.analysis.mu_peak as mu_peak

    unc = _oscillators((1.0, 1.0, 1.0)).lft()
    cl = lft_closed_loop(unc, ct.ss([], [], [], [[-gain]], inputs=["y"], outputs=["u"]))
    original = mu.dg_bound
    margins = {True: [], False: []}
    for maxiter in (100, 20, 8):
        for module in (mu, mu_peak):  # the grid pass and coverage, and the converged peak's own minimizations
            monkeypatch.setattr(module, "dg_bound", functools.partial(original, maxiter=maxiter))
        for converge in (True, False):
            mb = mu.mu_lower_margin(cl, converge=converge)
            assert mb.certified
            margins[converge].append(mb.margin)
    assert np.ptp(margins[True]) <= 1e-6 * np.min(margins[True]), margins
    assert np.ptp(margins[False]) > 1e-4 * np.min(margins[False]), margins


def test_where_the_floor_is_the_peak_the_critical_frequency_is_the_crossing_roots():
    """The oscillator loop at gain 1.5: no frequency's converged bound is above 1 / upper (the lower end is
    upper / (1 + slack)), so the critical frequency robust.csv reports is that of the root on the imaginary
    axis at the destabilizing delta, recomputed here from the closed loop's eigenvalues (within 1e-9), not the
    argmax of bounds minimized only until they were below the floor."""
    unc = _oscillators((1.0, 1.0, 1.0)).lft()
    Kg = ct.ss([], [], [], [[-1.5]], inputs=["y"], outputs=["u"])
    r = robust_margin(unc, Kg, k_search=20.0)
    assert r.upper / r.lower == pytest.approx(1.005, rel=1e-9)  # slack 0.005: the floor set the lower end
    lam = np.linalg.eigvals(lft_closed_loop(unc, Kg).A_at(r.delta[None])[0])
    on_axis = lam[np.argmax(lam.real)]  # verified unstable just past the crossing (the search's bisection)
    assert 0 <= on_axis.real < 1e-4 * abs(on_axis)
    assert r.peak_freq_rad_s == pytest.approx(abs(on_axis.imag), rel=1e-9)


def test_the_local_peak_is_the_maximum_of_the_converged_bound_against_dense_sampling():
    """_local_peak, what beta rises to where the grid missed a peak: no one of 31 frequencies evenly spread over
    its bracket (the three grid intervals around w) has a converged bound above it by more than the gap each
    converged bound is solved to (1e-5), and the densest sample comes within 1e-3 of it (it is a maximum there,
    not a bound far above)."""
    from robust_hsv.analysis.dg_sdp import dg_converged
    from robust_hsv.analysis.mu import mu_grid, mu_lower_margin
    from robust_hsv.analysis.mu_peak import _local_peak

    unc = _oscillators((1.0, 1.0, 1.0)).lft()
    cl = lft_closed_loop(unc, ct.ss([], [], [], [[-0.6]], inputs=["y"], outputs=["u"]))
    grid = mu_grid(cl)
    w = mu_lower_margin(cl).peak_freq_rad_s
    real = np.ones(cl.Bw.shape[1], bool)
    top = _local_peak(cl, w, grid=grid, real=real, reps=tuple(cl.reps), complex_eps=0.0)
    k = int(np.searchsorted(grid, w))
    ws = np.linspace(grid[max(k - 2, 0)], grid[min(k + 1, grid.size - 1)], 31)
    dense = [dg_converged(cl.N_at(x), real, tuple(cl.reps)).upper for x in ws]
    assert max(dense) <= top * (1 + 1e-5)
    assert max(dense) >= top * (1 - 1e-3)


def test_the_bound_against_frequency_is_the_engines_own_bounds():
    """MuBound.curve / RobustMargin.mu_curve, the bound against frequency a report plots: sorted in w, never above
    the certified peak, at each coverage point the bound its own certificate proves there, at every grid point no
    more than the Osborne bound (both proven: the curve keeps the smaller); and empty where the margin is the
    exact one-parameter one."""
    from robust_hsv.analysis.mu import mu_lower_margin
    from robust_hsv.analysis.mu_bound import certificate_bound, scaled_norm_bound

    unc = _oscillators((1.0, 1.0, 1.0)).lft()
    Kg = ct.ss([], [], [], [[-1.5]], inputs=["y"], outputs=["u"])
    cl = lft_closed_loop(unc, Kg)
    mb = mu_lower_margin(cl)
    w, b = mb.curve()
    assert w.size == mb.grid_points + len(mb.intervals) and np.all(np.diff(w) >= 0)
    assert np.all(np.isfinite(b)) and np.max(b) <= mb.peak
    for c in mb.intervals:
        assert c.bound == pytest.approx(float(certificate_bound(cl.N_at(c.at_rad_s)[None], c.d, c.ghat)[0]), rel=1e-12)
    osb = scaled_norm_bound(np.stack([cl.N_at(x) for x in mb.grid_rad_s]))[0]
    assert np.all(mb.grid_bound <= osb * (1 + 1e-12))
    # a budget of two refinements, not converged, leaves grid points at their cheap bound, above the certified
    # peak: the curve takes the smaller of the two, both proven
    few = mu_lower_margin(cl, max_calls=2, converge=False)
    assert few.certified and np.max(few.grid_bound) > few.peak and np.max(few.curve()[1]) <= few.peak
    r = robust_margin(unc, Kg, k_search=20.0)
    rw, rb = r.mu_curve  # robust_margin's own run (with its destabilizing point's floor): the same properties
    assert rw.size > mb.grid_points and np.all(np.diff(rw) >= 0) and np.max(rb) <= 1.0 / r.lower * (1 + 1e-12)
    one = robust_margin(_toy([2.0]).lft(), K)
    assert one.method is MarginMethod.ONE_PARAMETER and one.mu_curve[0].size == 0


def test_worst_vertex_found_where_rays_miss_it():
    """Ten parameters, each moving one real pole by +-w_i: the worst case is the vertex k sign(w), at
    k_max = 1 / sum |w_i|, which no axis and no random ray reaches; the vertex search finds it."""
    from robust_hsv.analysis.destabilizing import destabilizing_delta

    w = np.array([0.3, -0.2, 0.25, -0.1, 0.15, 0.05, -0.3, 0.2, -0.15, 0.1])
    p = len(w)
    params = tuple(RealParam(f"p{i}", 0.0, -1.0, 1.0) for i in range(p))
    M0 = np.array([[1.0, 1.0], [1.0, 0.0]])
    Mi = tuple(np.array([[wi, 0.0], [0.0, 0.0]]) for wi in w)
    unc = AffineModel(params, M0, Mi, Signals(("x",), ("delta_cmd",), ("y",))).lft()
    cl = lft_closed_loop(unc, K)
    t, d, how = destabilizing_delta(cl, n_random=16)
    assert how == "worst vertex"
    assert t == pytest.approx(1.0 / np.abs(w).sum(), rel=2e-4) and t >= 1.0 / np.abs(w).sum()
    np.testing.assert_array_equal(np.sign(d), np.sign(w))


def test_one_parameter_margin_is_exact_against_a_dense_scan(fam):
    """One parameter (the alpha0 spread, a real scalar, repeated at Mach 10): the margin from the Kronecker-sum
    pencil agrees with a scan of 20 001 values of delta on both sides (the first unstable one, from the
    definition) within the scan's step, and the loop is stable at every scanned |delta| below it."""
    from robust_hsv.analysis.robust_margin import one_parameter_margin
    from robust_hsv.synthesis.specs import default_designs_dir, load_spec, synthesize

    d = synthesize(load_spec(default_designs_dir() / "lqr_m6.toml"), fam)
    for mach in (6.0, 10.0):
        unc = rh.affine_from_family(fam, mach=mach).lft()
        cl = lft_closed_loop(unc, d.controller_for(mach))
        assert len(cl.reps) == 1  # rank 1 at Mach 6, 2 at Mach 10
        k, _ = one_parameter_margin(cl)
        ds = np.linspace(-2 * k, 2 * k, 20001)
        ab = cl.abscissa(ds[:, None])
        first = np.min(np.abs(ds[ab >= 0]))
        # the scan's own first point past the crossing (linspace rounds its points: k + step is not one of them);
        # a scan point within 1e-9 of k may fall either way (the abscissa's slope there is about 0.3, its rounding
        # near the axis about 1e-10)
        side = np.sign(ds[(ab >= 0) & (np.abs(ds) == first)][0])  # the side that crosses first
        beyond = np.min(side * ds[side * ds > k * (1 + 1e-9)])
        assert k * (1 - 1e-9) <= first <= beyond
        # and k is the crossing itself: bisected from the definition (the sign of the abscissa) on the scan's
        # bracket, they agree to 1e-10 (the unrefined pencil candidate was off by 3e-6 on tuned_robust, Mach 10)
        lo_, hi_ = first - (ds[1] - ds[0]), first
        for _ in range(60):
            mid = 0.5 * (lo_ + hi_)
            lo_, hi_ = (lo_, mid) if cl.abscissa(np.array([[side * mid]]))[0] >= 0 else (mid, hi_)
        assert k == pytest.approx(hi_, rel=1e-10)
        r = robust_margin(unc, d.controller_for(mach))
        assert r.lower == pytest.approx(k, rel=1e-8) and r.lower < first
        assert r.lower <= r.upper <= k * (1 + 1e-3) and r.method is MarginMethod.ONE_PARAMETER


def _shared_stiffness(wn=(1.0, 1.6), zeta=0.05, coupling=0.3):
    """Two coupled oscillators whose stiffnesses move together: delta_1 scales both by 1 + 0.2 delta_1 (one
    real scalar entering twice: a rank-two direction, a repeated block delta_1 I_2 of the LFT), delta_2 the
    coupling by 1 + 0.5 delta_2. Two parameters: the box can be gridded finely from the definition."""
    w1, w2 = wn
    A0 = np.array(
        [[0, 1, 0, 0], [-(w1**2), -2 * zeta * w1, coupling, 0], [0, 0, 0, 1], [-coupling, 0, -(w2**2), -2 * zeta * w2]],
        dtype=float,
    )
    M0 = np.block([[A0, np.array([[0.0], [1.0], [0.0], [0.5]])], [np.array([[0.0, 1.0, 0.0, 0.8]]), np.zeros((1, 1))]])
    M1 = np.zeros((5, 5))
    M1[1, 0] = -0.2 * w1**2
    M1[3, 2] = -0.2 * w2**2
    M2 = np.zeros((5, 5))
    M2[1, 2] = 0.5 * coupling
    M2[3, 0] = -0.5 * coupling
    params = (RealParam("stiffness", 0.0, -1.0, 1.0), RealParam("coupling", 0.0, -1.0, 1.0))
    return AffineModel(params, M0, (M1, M2), Signals(("x1", "v1", "x2", "v2"), ("u",), ("y",)))


def test_repeated_scalar_margin_brackets_the_gridded_k_max():
    """A repeated real scalar (rank two) with full-block D-G scalings: the interval brackets k_max found from
    the definition on a 161 x 161 grid of the box scanned at 0.5 % steps, is decided (upper / lower <= 1.05),
    and every grid point of the box at 0.999 lower is stable. (Bounding each repeated block as two
    independent scalars gives [1.64, 2.13] here: undecided.)"""
    unc = _shared_stiffness().lft()
    assert unc.reps == (2, 2)  # each direction has rank two: both are repeated scalars
    Kg = ct.ss([], [], [], [[-0.8]], inputs=["y"], outputs=["u"])
    r = robust_margin(unc, Kg, k_search=20.0)
    cl = lft_closed_loop(unc, Kg)
    g = np.linspace(-1, 1, 161)
    pts = np.array(np.meshgrid(g, g)).reshape(2, -1).T
    assert np.max(np.linalg.eigvals(cl.A_at(0.999 * r.lower * pts)).real) < 0
    k_grid = next(
        k for k in r.lower * 1.005 ** np.arange(1, 200) if np.max(np.linalg.eigvals(cl.A_at(k * pts)).real) >= 0
    )
    assert r.lower <= k_grid and r.upper <= k_grid * 1.005
    # 1.05: the "decided" criterion (robust_hsv/analysis/robust_margin.py, DECIDED_RATIO)
    assert r.certified and r.ratio <= 1.05, (r.lower, r.upper)


def test_full_block_scalings_do_not_depend_on_the_basis_of_a_repeated_block():
    """delta I_2 commutes with any rotation Q of its two channels, so Z and Q Z Q^T have the same mu: the
    full-block bound is the same for both (to the minimizer's tolerance) and at most the bound that treats
    the two channels as independent scalars, which does depend on the basis."""
    from robust_hsv.analysis.mu_bound import dg_bound

    rng = np.random.default_rng(3)
    Z = rng.normal(size=(5, 5)) + 1j * rng.normal(size=(5, 5))
    real = np.array([True, True, True, False, True])
    reps = (2, 1, 1, 1)
    Q = np.eye(5)
    Q[:2, :2] = [[np.cos(0.7), -np.sin(0.7)], [np.sin(0.7), np.cos(0.7)]]
    Zq = Q @ Z @ Q.T
    full, full_q = dg_bound(Z, real, reps=reps)[0], dg_bound(Zq, real, reps=reps)[0]
    assert full == pytest.approx(full_q, rel=1e-4)
    assert full <= dg_bound(Z, real)[0] * (1 + 1e-6)
    assert full <= dg_bound(Zq, real)[0] * (1 + 1e-6)
