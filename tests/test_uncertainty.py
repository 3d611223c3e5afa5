"""The uncertainty layer: polytope, affine model and LFT reproduce the plant family exactly."""

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

import robust_hsv as rh

FAM = rh.family()
MODELS = {m: rh.affine_from_family(FAM, mach=m) for m in (6.0, 10.0)}
FULL = rh.uncertain_plant(
    FAM.select(machs=[10]),
    elastic_frequency_pct={1: 5, 2: 5},
    elastic_damping_pct={2: 20},
    actuator_bandwidth_pct=10,
    propulsive_gain_pct=25,
)
FULL_LFT = FULL.lft()


def rel(a, b):
    return np.max(np.abs(a - b)) / max(np.max(np.abs(b)), 1e-300)


def same_model(S, T, tol=1e-9):
    for X in "ABCD":
        assert rel(getattr(S, X), getattr(T, X)) <= tol, X


# ---------------------------------------------------------------- polytope


def test_polytope_vertices_are_the_family_members_exactly():
    P = rh.polytope(FAM)
    # 2 Mach numbers x 5 alpha0 (Fig. 8 legend: -1..3 deg in 1-deg steps); 5 vertices per Mach below
    assert isinstance(P, rh.MultiPolytope) and P.machs == (6.0, 10.0) and len(P) == 10
    for v, m in zip(P.vertices(), FAM):
        for X in "ABCD":
            assert np.array_equal(getattr(v, X), getattr(m.sys, X))
    p6 = rh.polytope(FAM, mach=6)
    assert isinstance(p6, rh.Polytope) and len(p6) == 5
    assert np.array_equal(p6.at([0, 0, 0, 1, 0]).A, rh.plant(6).A)


def test_polytope_hull_check():
    """dA is linear in alpha0: the inner members are convex combinations of alpha0 = -1 and 3."""
    p10 = rh.polytope(FAM, mach=10)
    assert p10.extreme() == (0, 4)
    red = p10.reduced()
    chk = red.check_hull(FAM.select(machs=[10]))
    assert chk.ok and np.all(chk.residuals < 1e-12)
    # alpha0 = 2 is 3/4 of the way from -1 to 3
    np.testing.assert_allclose(chk.weights[3], [0.25, 0.75], atol=1e-9)
    # a Mach 6 model is not in the Mach 10 polytope, but is in the union
    assert not red.check_hull([rh.plant(6)]).ok
    assert rh.polytope(FAM).check_hull([rh.plant(6), rh.plant(10, 0.5)]).ok
    # a model outside the alpha0 range (extrapolated) is outside the hull
    outside = MODELS[10.0].at_values(alpha0=4.0, extrapolate=True)
    assert not red.check_hull([outside]).ok


# ---------------------------------------------------------------- affine


@pytest.mark.parametrize("mach", [6.0, 10.0])
def test_affine_fit_is_exact(mach):
    am = MODELS[mach]
    assert am.fit_residual < 1e-14
    assert [p.name for p in am.params] == ["alpha0"]
    for m in FAM.select(machs=[mach]):
        same_model(am.at_values(alpha0=m.alpha0), m.sys, 1e-12)
    same_model(am.nominal(), rh.plant(mach), 1e-12)


def test_alpha0_direction_has_minimal_rank():
    """Mach 6 has kappa_Z = 0 (only the thetaddot row moves): r = 1; Mach 10 moves both rows: r = 2."""
    assert MODELS[6.0].lft().reps == (1,)
    assert MODELS[10.0].lft().reps == (2,)


def test_added_uncertainties_do_what_they_say():
    G = rh.plant(10)
    ol2 = rh.classify_poles(G).elastic_mode(2)
    hi = rh.classify_poles(FULL.at_values(stiffness_eta2=1.05**2)).elastic_mode(2)
    # by hand: stiffness x 1.05^2 -> frequency x sqrt(1.05^2) = 1.05 (to first order; the mode is coupled)
    assert hi.freq_rad_s / ol2.freq_rad_s == pytest.approx(1.05, abs=0.005)
    d = FULL.at_values(damping_eta2=1.2)
    assert d.A[12, 12] == pytest.approx(1.2 * G.A[12, 12], rel=1e-12)
    bw = FULL.at_values(actuator_bw=0.9)
    assert bw.A[18, 18] == pytest.approx(0.9 * G.A[18, 18], rel=1e-12)
    assert bw.B[18, 0] == pytest.approx(0.9 * 30.619, rel=1e-12)  # B19 = 30.619, the text after Eq. (5)
    pg = FULL.at_values(propulsive_gain=0.75)
    from robust_hsv.model.plant import propulsive_contribution

    # by hand: gain 0.75 on the propulsive part -> change (0.75 - 1) = -0.25 times it
    np.testing.assert_allclose(pg.A - G.A, -0.25 * propulsive_contribution(10), rtol=0, atol=1e-9)
    # the acceleration outputs follow A: az = w @ A for the perturbed model too
    from robust_hsv.model.plant import output_acceleration_map

    J = output_acceleration_map(d)
    i = d.output_index["az_x735"]
    np.testing.assert_allclose(d.C[i], J[i] @ d.A, rtol=1e-12, atol=1e-9)


def test_sample_is_reproducible():
    d1, s1 = FULL.sample(4, rng=7)
    d2, s2 = FULL.sample(4, rng=np.random.default_rng(7))
    assert np.array_equal(d1, d2) and all(np.array_equal(a.A, b.A) for a, b in zip(s1, s2))
    assert np.all(np.abs(d1) <= 1)
    d3, s3 = FULL_LFT.sample(4, rng=7)
    assert np.array_equal(d1, d3)
    for a, b in zip(s1, s3):
        same_model(b, a)


def test_scaled_widens_about_the_middle():
    am = MODELS[10.0]
    a3 = am.scaled(3.0)
    # by hand: -1..3 deg has middle 1, half-width 2; x3 -> 1 -+ 6 = -5..7 deg
    assert (a3.params[0].low, a3.params[0].high) == (-5.0, 7.0)
    # delta = 1 of the 3x set is alpha0 = 7 deg (by the linear reconstruction)
    same_model(a3.at([1.0]), am.at_values(alpha0=7.0, extrapolate=True), 1e-12)
    L3 = am.lft().scaled(3.0)
    same_model(L3.at([1.0]), a3.at([1.0]))
    same_model(L3.at([-0.2]), am.at([-0.6]))


# ---------------------------------------------------------------- LFT


def test_lft_structure_and_names():
    L = FULL_LFT
    assert L.nw == sum(L.reps) and L.M.ninputs == L.nw + 1 and L.M.noutputs == L.nw + 18
    assert L.M.input_labels[0] == "w_alpha0[0]" and L.M.input_labels[-1] == "delta_cmd"
    assert L.M.output_labels[0] == "z_alpha0[0]"
    assert np.all(L.M.D[: L.nw, : L.nw] == 0)
    Dl = L.Delta(np.linspace(-1, 1, len(L.params)))
    assert Dl.shape == (L.nw, L.nw) and np.allclose(Dl, np.diag(np.diag(Dl)))


@pytest.mark.parametrize("mach", [6.0, 10.0])
def test_lft_at_vertices_is_the_family(mach):
    am = MODELS[mach]
    L = am.lft()
    for m in FAM.select(machs=[mach]):
        same_model(L.at(am.delta_of(alpha0=m.alpha0)), m.sys)


@settings(max_examples=40, deadline=None, derandomize=True)
@given(st.lists(st.floats(-1, 1, allow_nan=False), min_size=FULL.nparams, max_size=FULL.nparams))
def test_lft_equals_affine_at_random_deltas(delta):
    same_model(FULL_LFT.at(delta), FULL.at(delta))


@settings(max_examples=25, deadline=None, derandomize=True)
@given(st.floats(-1, 3, allow_nan=False))
def test_lft_equals_plant_at_any_alpha0(alpha0):
    am = MODELS[10.0]
    same_model(am.lft().at(am.delta_of(alpha0=alpha0)), rh.plant(10, alpha0))


@settings(max_examples=25, deadline=None, derandomize=True)
@given(st.floats(-1, 3, allow_nan=False))
def test_polytope_interpolates_the_plant(alpha0):
    """Any alpha0 in range is the convex combination of the alpha0 = -1 and 3 members with weights (3-a)/4, (a+1)/4."""
    red = rh.polytope(FAM, mach=6).reduced()
    w = np.array([(3 - alpha0) / 4, (alpha0 + 1) / 4])
    same_model(red.at(w), rh.plant(6, alpha0))
