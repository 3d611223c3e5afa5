"""Branch-and-bound on the parameter box and the interior search: checked from the definition on a
problem small enough to grid, where one D-G bound over the whole box is 1.7 times below a verified
destabilizing point."""

import numpy as np
import pytest

from robust_hsv.analysis.branch_bound import ProofResult, prove_box, sub_box
from robust_hsv.analysis.closed_lft import ClosedLFT
from robust_hsv.analysis.mu import cover_band, mu_lower_margin
from robust_hsv.analysis.destabilizing import destabilizing_delta, interior_search
from robust_hsv.errors import InputError


def _coupled_pair(seed=14):
    """Two lightly damped oscillators (w = 1 and about 1.86 rad/s, 5 % damping), cross-coupled, under three
    real parameters entering through random rank-one directions (A(delta) = A + Bw diag(delta) Cz). The seed
    was picked, from 40 of the same form, as the one whose whole-box D-G bound is furthest from the truth."""
    r = np.random.default_rng(seed)
    w2 = r.uniform(1.2, 2.0)
    A = np.zeros((4, 4))
    A[0, 1] = A[2, 3] = 1.0
    A[1, 0], A[1, 1], A[3, 2], A[3, 3] = -1.0, -0.1, -(w2**2), -0.1 * w2
    A[1, 2], A[3, 0] = 0.3 * r.normal(), 0.3 * r.normal()
    Bw, Cz = 0.5 * r.normal(size=(4, 3)), 0.5 * r.normal(size=(3, 4))
    return ClosedLFT(A, Bw, Cz, np.zeros((3, 3)), (1, 1, 1))


@pytest.fixture(scope="module")
def pair():
    """The loop, a 61^3 grid of the unit box (the vertices among them), and k_ref: the size of a destabilizing
    point found by the vertex search and verified unstable, so k_max <= k_ref."""
    cl = _coupled_pair()
    g = np.linspace(-1.0, 1.0, 61)
    grid = np.array(np.meshgrid(g, g, g)).reshape(3, -1).T
    k_ref, d, _ = destabilizing_delta(cl)
    assert cl.abscissa(d[None])[0] >= 0
    return cl, grid, k_ref


def test_the_whole_box_bound_is_loose_here(pair):
    """The premise: 1 / (the certified bound over the whole box) is below k_ref by more than 1.5 times (so a
    bound on the whole box cannot decide this interval), and the box of 0.97 k_ref is stable on the grid."""
    cl, grid, k_ref = pair
    mb = mu_lower_margin(cl)
    assert mb.certified and k_ref / mb.margin > 1.5, (mb.margin, k_ref)
    assert np.max(cl.abscissa(0.97 * k_ref * grid)) < 0


def test_branch_and_bound_proves_what_the_whole_box_cannot_and_the_proof_holds(pair):
    """At 0.97 k_ref, branch-and-bound proves the box (with splits: the whole box alone does not), and from the
    definition every point of the grid and 20 000 random points at that size are stable (the proof stays
    proven)."""
    cl, grid, k_ref = pair
    k = 0.97 * k_ref
    proof = prove_box(cl, k, max_steps=300)
    assert proof.result is ProofResult.PROVEN and proof.leaves > 1, proof
    pts = np.concatenate([grid, np.random.default_rng(5).uniform(-1, 1, (20000, 3))])
    assert np.max(cl.abscissa(k * pts)) < 0
    # the trace ends with nothing left open, and the whole box alone left a band open
    assert proof.trace[0][2] > 0 and proof.trace[-1][1:] == (0, 0)


def test_branch_and_bound_never_proves_an_unstable_box(pair):
    """Past k_ref (a verified unstable point inside), the answer is 'destabilized' or 'undecided', never
    'proven'."""
    cl, _, k_ref = pair
    assert prove_box(cl, 1.02 * k_ref, max_steps=60).result in (ProofResult.DESTABILIZED, ProofResult.UNDECIDED)


def test_branch_and_bound_returns_an_unstable_middle_as_a_verified_point():
    """One real pole, A(delta) = -1 + delta / 2, unstable for delta > 2: in the box of size 5, halving reaches a
    sub-box whose middle (2.5) is unstable, and that is the answer, inside the box and verified. (The box of
    size 3 needs a second halving, to 2.25, and each D-G minimization here takes about a second: at w > 0
    real mu of this scalar is 0, and the bound only tends to it as G grows without limit.)"""
    cl = ClosedLFT(np.array([[-1.0]]), np.array([[1.0]]), np.array([[0.5]]), np.zeros((1, 1)), (1,))
    proof = prove_box(cl, 5.0, max_steps=60)
    assert proof.result is ProofResult.DESTABILIZED and proof.leaves > 1
    assert np.max(np.abs(proof.delta)) <= 3.0 and cl.abscissa(proof.delta[None])[0] >= 0


def test_a_sub_box_is_the_loop_recentred():
    """sub_box(c, r) at its own delta d is the loop at c + r d (Dzw = 0; also with a repeated scalar), and it
    refuses a loop with Dzw != 0."""
    c, r, d = np.array([0.1, -0.2, 0.05]), np.array([0.3, 0.1, 0.2]), np.array([[0.5, -1.0, 0.25]])
    cl = _coupled_pair()
    np.testing.assert_allclose(sub_box(cl, c, r).A_at(d), cl.A_at(c + r * d), rtol=0, atol=1e-12)
    fl = _flutter()  # reps (1, 2): the damping scalar enters twice
    np.testing.assert_allclose(
        sub_box(fl, c[:2], r[:2]).A_at(d[:, :2]), fl.A_at(c[:2] + r[:2] * d[:, :2]), rtol=0, atol=1e-12
    )
    bad = ClosedLFT(cl.A, cl.Bw, cl.Cz, 0.1 * np.eye(3), cl.reps)
    with pytest.raises(InputError, match="Dzw"):
        sub_box(bad, c, r)


def test_cover_band_leaves_open_only_where_the_bound_is_above_one(pair):
    """A band's gaps hold every frequency where mu reaches 1: at 1.02 k_ref the whole box has open bands, the
    frequency where the verified unstable point's eigenvalue crosses the axis lies inside one of them (the
    soundness the proof rests on), and a frequency well outside every gap is certified (its D-G bound is
    below 1)."""
    from robust_hsv.analysis.mu_bound import dg_bound

    cl, _, k_ref = pair
    _, d, _ = destabilizing_delta(cl)
    box = sub_box(cl, np.zeros(3), np.full(3, 1.02 * k_ref))
    gaps, steps, top, _ = cover_band(box, 0.0, np.inf)
    assert gaps and top >= 1.0 / 1.005 and steps > 0
    lam = np.linalg.eigvals(cl.A_at(d[None]))[0]
    w_cross = abs(lam[np.argmax(lam.real)].imag)
    assert any(a <= w_cross <= b for a, b in gaps), (w_cross, gaps)
    w_out = 3.0 * max([b for _, b in gaps if np.isfinite(b)] + [w_cross])
    assert not any(a <= w_out <= b for a, b in gaps)
    assert dg_bound(box.N_at(w_out), np.ones(3, bool), reps=box.reps)[0] < 1.0


def test_interior_search_returns_only_verified_points_at_or_above_the_proof(pair):
    """The interior search from the proven size up: what it returns is unstable, no smaller than what
    branch-and-bound proves (0.97 k_ref: a search can never undercut a proof), and within 1 % of the vertex
    search's point (the bisection's tolerance), which is a vertex here."""
    cl, _, k_ref = pair
    t, d = interior_search(cl, 0.97 * k_ref, 2.0 * k_ref, 1.0)
    assert np.isfinite(t) and cl.abscissa(d[None])[0] >= 0 and t >= 0.97 * k_ref
    assert t <= k_ref * 1.01


def _flutter(c=0.01, zeta=0.007, w2sq=1.06):
    """Coupled-mode flutter: two oscillators (w = 1 and 1.03 rad/s, 0.7 % damping) with a skew coupling c.
    delta_1 moves the first one's stiffness by 30 %, delta_2 both dampings by 90 % (a repeated scalar). The
    pair flutters only where the two frequencies line up (delta_1 near 0.2) and the damping is low: the worst
    case lies inside the box in delta_1, where no vertex is."""
    w2 = np.sqrt(w2sq)
    A = np.array([[0, 1, 0, 0], [-1.0, -2 * zeta, c, 0], [0, 0, 0, 1], [-c, 0, -w2sq, -2 * zeta * w2]])
    Bw, Cz = np.zeros((4, 3)), np.zeros((3, 4))
    Bw[1, 0], Cz[0, 0] = 1.0, -0.3
    Bw[1, 1], Cz[1, 1] = 1.0, -0.9 * 2 * zeta
    Bw[3, 2], Cz[2, 3] = 1.0, -0.9 * 2 * zeta * w2
    return ClosedLFT(A, Bw, Cz, np.zeros((3, 3)), (1, 2))


def test_interior_search_finds_the_worst_case_inside_the_box():
    """From the definition, on a 201 x 201 grid of the box scanned in 0.3 % steps from the proven lower end up:
    the interior search's point is as small as the grid's first unstable size (within its step), lies inside
    the box in delta_1, and is unstable; the vertex and coordinate searches stop 1.5 times further out. The
    certified bound holds below it (and its D-G minimization survives trial steps where eigh fails)."""
    cl = _flutter()
    mb = mu_lower_margin(cl)
    assert mb.certified
    g = np.linspace(-1.0, 1.0, 201)
    pts = np.array(np.meshgrid(g, g)).reshape(2, -1).T
    k_grid = next(k for k in mb.margin * 1.003 ** np.arange(1000) if np.max(cl.abscissa(k * pts)) >= 0)
    assert mb.margin <= k_grid
    t, d = interior_search(cl, mb.margin, 3.0 * k_grid, mb.peak_freq_rad_s)
    assert mb.margin <= t <= k_grid * 1.003 and cl.abscissa(d[None])[0] >= 0
    assert abs(d[0]) < 0.8 * t  # inside the box in delta_1: a frequency line-up
    t_v, _, _ = destabilizing_delta(cl)
    assert t_v > 1.5 * t
