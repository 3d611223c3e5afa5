"""The converged D-G bound (robust_hsv/analysis/dg_sdp.py): against exact mu where mu is known (rank one, one
real parameter), against the Fan-Tits-Doyle LMI written from its definition and solved by cvxpy, and on a
structural loop's mu peak, where it must be at least as tight as the quasi-Newton bound and prove its gap."""

import numpy as np
import pytest
from _mu_reference import dg_feasibility, rank_one_mu

import robust_hsv as rh
from robust_hsv.analysis.dg_sdp import dg_converged
from robust_hsv.analysis.mu import mu_lower_margin
from robust_hsv.analysis.mu_bound import certificate_bound, dg_bound, scaled_norm_bound
from robust_hsv.errors import InputError

# the gap dg_converged is asked for, and the relative distance at which cvxpy's nu must have a definite sign
RTOL = 1e-5
PROBE = 1e-4


def _check_certificate(Z, sol):
    """The upper end is what its own scalings certify, and the gap proof is consistent."""
    assert float(certificate_bound(Z[None], sol.d, sol.ghat)[0]) == pytest.approx(sol.upper, rel=1e-12)
    assert sol.lower <= sol.upper * (1 + 1e-12)


def _rank_one_cases(n=5, seed=11):
    rng = np.random.default_rng(seed)
    for _ in range(n):
        m = 6
        a = rng.standard_normal(m) + 1j * rng.standard_normal(m)
        b = rng.standard_normal(m) + 1j * rng.standard_normal(m)
        real = rng.random(m) < 0.6
        yield np.outer(a, np.conj(b)), real, rank_one_mu(a, b, real)


def _check_unscaled(Z, sol):
    """The certificate in the form of the definition: with D = T^H T and G = T^H Ghat T,
    Z^H D Z + j (G Z - Z^H G) - beta^2 D <= 0 at beta = upper (1 + 1e-9)."""
    T = np.diag(sol.d) if np.ndim(sol.d) == 1 else sol.d
    Gh = np.diag(sol.ghat) if np.ndim(sol.ghat) == 1 else sol.ghat
    D, G = T.conj().T @ T, T.conj().T @ Gh @ T
    L = Z.conj().T @ D @ Z + 1j * (G @ Z - Z.conj().T @ G) - (sol.upper * (1 + 1e-9)) ** 2 * D
    assert np.linalg.eigvalsh(0.5 * (L + L.conj().T)).max() <= 1e-9 * np.abs(D).max()


def test_rank_one_matrices_give_mixed_mu_as_the_bound_on_g_grows():
    """On a b^H the D-G infimum is mu itself (Young 1994), approached where G grows without bound. With
    |Ghat| <= 1e5 ||Y|| the converged bound is within 1e-5 of the exact mu (measured: at most 2.2e-6 above), never
    below it, and proven to the gap asked for; the bounded optimum falls as the bound grows (1e3 to 1e5)."""
    for Z, real, mu in _rank_one_cases():
        ups = []
        for bound in (1e3, 1e4, 1e5):
            sol = dg_converged(Z, real, rtol=RTOL, ghat_bound=bound)
            _check_certificate(Z, sol)
            _check_unscaled(Z, sol)
            assert sol.converged, (bound, sol)
            assert mu * (1 - 1e-9) <= sol.upper
            ups.append(sol.upper)
        assert ups[-1] <= mu * (1 + 1e-5)
        # each a proven bound and each converged to RTOL: the optima decrease, to that tolerance
        assert ups[1] <= ups[0] * (1 + RTOL) and ups[2] <= ups[1] * (1 + RTOL)


def test_an_unbounded_g_leaves_the_bound_proven():
    """With G unbounded the programs drive |Ghat| to 1e12 on rank-one matrices, where forming Y^H Y + j (Ghat Y -
    Y^H Ghat) loses every digit: certificate_bound's rounding allowance is what keeps beta at or above mu (without
    it one of these cases read 4.285883 where mu is 4.285905)."""
    for Z, real, mu in _rank_one_cases():
        sol = dg_converged(Z, real, rtol=RTOL, ghat_bound=np.inf)
        _check_certificate(Z, sol)
        assert sol.upper >= mu * (1 - 1e-9)


def test_one_repeated_real_parameter_gives_its_exact_mu():
    """One real scalar repeated m times: det(I - delta Z) = 0 at delta = 1 / lambda for each real eigenvalue
    lambda of Z, so mu is the largest |lambda| among the real ones (0 where Z has none). The full-block D-G bound
    reaches it, real and complex Z alike, and proves it."""
    rng = np.random.default_rng(5)
    seen_zero = seen_real = 0
    for k in range(10):
        m = 3 + k % 2
        Z = rng.standard_normal((m, m)) + (1j * rng.standard_normal((m, m)) if k % 3 == 2 else 0)
        lam = np.linalg.eigvals(Z)
        if np.iscomplexobj(Z) and np.any(Z.imag):
            mu = 0.0  # a complex Z's eigenvalues are not real (with probability one)
        else:
            on_axis = np.abs(lam.imag) <= 1e-12 * np.abs(lam)
            mu = float(np.max(np.abs(lam[on_axis]), initial=0.0))
        seen_zero += mu == 0.0
        seen_real += mu > 0.0
        sol = dg_converged(Z, np.ones(m, bool), reps=[m], rtol=RTOL)
        _check_certificate(Z, sol)
        assert sol.converged, (k, sol)
        assert sol.upper == pytest.approx(mu, rel=1e-6, abs=1e-6 * np.linalg.norm(Z, 2))
    assert seen_zero and seen_real  # both kinds of case were met


# of seeds 7-26, those where the optimum's G is inside its bound (so the bounded optimum is the unbounded one,
# which the reference solves) and cvxpy reports 'optimal' below the bound under the default OpenBLAS kernel and
# under SandyBridge alike (elsewhere 'optimal_inaccurate' at times, and the reference then proves nothing there)
@pytest.mark.parametrize("seed", [8, 9, 11, 21, 24, 25])
def test_the_bound_is_the_lmi_optimum_written_from_its_definition(seed):
    """A 4 x 4 mixed problem with a real scalar repeated twice (full 2 x 2 D and G), a real scalar and a complex
    one: cvxpy's LMI, on Z unscaled, is feasible 1e-4 above the converged bound (the D, G it returns, evaluated,
    prove it) and infeasible 1e-4 below it (its optimum positive): the bound is the LMI optimum within 1e-4. The
    bound is never above the quasi-Newton one it starts from."""
    import cvxpy as cp

    rng = np.random.default_rng(seed)
    reps, real = (2, 1, 1), np.array([True, True, True, False])
    Z = rng.standard_normal((4, 4)) + 1j * rng.standard_normal((4, 4))
    sol = dg_converged(Z, real, reps, rtol=RTOL)
    _check_certificate(Z, sol)
    _check_unscaled(Z, sol)
    assert sol.converged, sol
    assert sol.upper <= dg_bound(Z, real, scaled_norm_bound(Z[None])[1][0], reps=reps)[0] * (1 + 1e-12)
    Gh = sol.ghat if np.ndim(sol.ghat) == 2 else np.diag(sol.ghat)
    assert np.abs(np.linalg.eigvalsh(Gh)).max() < 0.5 * sol.gamma  # G inside its bound: the unbounded optimum
    assert dg_feasibility(Z, real, reps, sol.upper * (1 + PROBE))[2] < 0
    status, nu, _ = dg_feasibility(Z, real, reps, sol.upper * (1 - PROBE))
    assert status == cp.OPTIMAL and nu > 0


def test_a_structural_peak_is_tightened_and_proven():
    """lqr_m6 at Mach 6 on the structural set (16 channels, the alpha0 scalar repeated twice; Z of rank 8, where
    Clarabel with its equilibration on stops at once, and G reaches its bound on some channels): at the certified
    mu peak the converged bound is at most the quasi-Newton one and converges to the gap asked for."""
    from robust_hsv.analysis.closed_lft import lft_closed_loop
    from robust_hsv.synthesis.specs import default_designs_dir, load_spec, synthesize
    from robust_hsv.validation.robust import structural_loop_set

    spec = load_spec(default_designs_dir() / "lqr_m6.toml")
    fam = rh.family()
    K = synthesize(spec, fam).controller_for(6)
    cl = lft_closed_loop(structural_loop_set(fam, 6, K, rh.Requirements(), data=fam.data), K)
    peak = mu_lower_margin(cl)
    assert peak.certified
    Z = cl.N_at(peak.peak_freq_rad_s)
    real = np.ones(Z.shape[0], bool)
    quasi_newton = dg_bound(Z, real, scaled_norm_bound(Z[None])[1][0], reps=cl.reps)[0]
    sol = dg_converged(Z, real, cl.reps, rtol=RTOL)
    _check_certificate(Z, sol)
    assert sol.converged, sol
    assert sol.upper <= quasi_newton * (1 + 1e-12)
    assert sol.upper <= peak.peak * (1 + 1e-12)  # the peak's bound is at least this frequency's


@pytest.mark.parametrize("seed", [8, 9, 11])
def test_a_target_stops_the_solve_only_below_it(seed):
    """``target``: asked 1 % above the converged bound, the solve stops with a certificate at or below it, within
    two programs (the program at the target itself proves it); asked 1 % below, the target changes nothing, and
    the bound converges to the gap asked for, equal to the one solved without a target (to the gap)."""
    rng = np.random.default_rng(seed)
    reps, real = (2, 1, 1), np.array([True, True, True, False])
    Z = rng.standard_normal((4, 4)) + 1j * rng.standard_normal((4, 4))
    full = dg_converged(Z, real, reps, rtol=RTOL)
    above = dg_converged(Z, real, reps, rtol=RTOL, target=1.01 * full.upper)
    _check_certificate(Z, above)
    assert above.upper <= 1.01 * full.upper and above.programs <= 2
    below = dg_converged(Z, real, reps, rtol=RTOL, target=0.99 * full.upper)
    _check_certificate(Z, below)
    assert below.converged and below.upper == pytest.approx(full.upper, rel=RTOL)


@pytest.mark.parametrize(
    ("Z", "kwargs", "needle"),
    [
        (np.ones((2, 3)), {}, "square"),
        (np.full((2, 2), np.nan), {}, "finite"),
        (np.eye(2), {"rtol": 0.0}, "rtol"),
        (np.eye(2), {"rtol": 1.5}, "rtol"),
        (np.eye(2), {"ghat_bound": 0.0}, "ghat_bound"),
        (np.eye(2), {"ghat_bound": np.nan}, "ghat_bound"),
    ],
)
def test_bad_input_is_refused_naming_it(Z, kwargs, needle):
    with pytest.raises(InputError, match=needle):
        dg_converged(Z, np.ones(Z.shape[0], bool), **kwargs)
