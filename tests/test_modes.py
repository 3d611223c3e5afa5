"""Pole classification, open loop and closed loop."""

import numpy as np
import pytest

import robust_hsv as rh
from robust_hsv.model.modes import PoleKind


def test_open_loop_counts():
    t = rh.classify_poles(rh.plant(6))
    kinds = [p.kind for p in t.poles]
    # MODEL-NOTES "Open-loop facts": an unstable pitch root and its stable partner, two slow roots from h,
    # seven elastic modes (Fig. 2), the actuator's -30.6 and -69.3 +- 264.0j (Table 6); 2 + 2 + 2*7 + 3 = 21 states
    assert kinds.count(PoleKind.PITCH) == 2 and kinds.count(PoleKind.PLUNGE) == 2
    assert kinds.count(PoleKind.ELASTIC) == 7 and kinds.count(PoleKind.ACTUATOR) == 2  # a real root + a pair
    assert sorted(p.mode for p in t.elastic) == list(range(1, 8))


def test_elastic_numbering_follows_the_eigenvector_not_the_order(data):
    """Swap the stiffness of modes 3 and 4 so that mode 4 becomes the lower one: the labels must follow."""
    A = rh.plant(6).A.copy()
    i3, i4 = 11 + 2, 11 + 3  # rows eta3ddot, eta4ddot; columns eta3 = 4, eta4 = 5
    A[i4, 5] = 0.7 * A[i3, 4]  # eta4 stiffness below eta3's: mode 4 now sits near 29 rad/s
    t = rh.classify_poles(A)
    m3, m4 = t.elastic_mode(3), t.elastic_mode(4)
    assert m4.freq_rad_s < m3.freq_rad_s


def test_closed_loop_small_gain_keeps_labels():
    G = rh.plant(10)
    K = np.zeros((1, 21))
    K[0, 1] = 1e-3  # a tiny theta feedback: every pole stays near its open-loop self
    Acl = G.A - G.B @ K
    ol, cl = rh.classify_poles(G), rh.classify_poles(Acl, reference=G)
    for j in range(1, 8):
        assert abs(cl.elastic_mode(j).s - ol.elastic_mode(j).s) < 1e-2
    assert cl.pitch.s.real == pytest.approx(ol.pitch.s.real, abs=1e-2)


def test_closed_loop_with_controller_states():
    G = rh.plant(6)
    n = 23
    A = np.zeros((n, n))
    A[:21, :21] = G.A
    A[21:, 21:] = np.array([[-5.0, 1.0], [-1.0, -5.0]])  # a decoupled controller pair
    t = rh.classify_poles(A, reference=G)
    ctrl = t.of_kind("controller")
    # by hand: [[-5, 1], [-1, -5]] has eigenvalues -5 +- 1j
    assert len(ctrl) == 1 and ctrl[0].s == pytest.approx(complex(-5, 1))
    assert len(t.elastic) == 7


def test_stabilizing_pitch_feedback_moves_pitch_root():
    """u = 3 theta + 0.9 q (wing trailing edge down as the nose rises) stabilizes the pitch root at Mach 6;
    the branches that start at the two open-loop pitch roots end in the left half plane."""
    G = rh.plant(6)
    K = np.zeros((1, 21))
    K[0, 1], K[0, 10] = -3.0, -0.9  # u = -K x
    ol = rh.classify_poles(G)
    t = rh.classify_poles(G.A - G.B @ K, reference=G)
    pitch = t.of_kind("pitch")
    assert all(p.s.real < 0 for p in pitch)
    assert {round(p.origin.real, 3) for p in pitch} <= {round(p.s.real, 3) for p in ol.of_kind("pitch")}
    assert len(t.elastic) == 7 and len(t.of_kind("actuator")) == 2
    # the same gain with the wrong sign leaves the pitch root unstable
    t_bad = rh.classify_poles(G.A + G.B @ K, reference=G)
    assert max(p.s.real for p in t_bad.of_kind("pitch")) > 1.0


def test_branch_tracking_follows_crossing_modes():
    """Two elastic modes whose frequencies cross as a parameter moves keep their numbers (continuation)."""
    G = rh.plant(6)
    A1 = G.A.copy()
    A1[14, 5] = 0.7 * A1[13, 4]  # eta4 stiffness falls below eta3's along the path
    t = rh.classify_poles(A1, reference=G)
    assert t.elastic_mode(4).freq_rad_s < t.elastic_mode(3).freq_rad_s
    assert t.elastic_mode(4).origin == pytest.approx(rh.classify_poles(G).elastic_mode(4).s)


def test_bad_A_shape():
    with pytest.raises(ValueError, match="at least 21"):
        rh.classify_poles(np.eye(4))


def _decoupled_crossing():
    """Modes 3 and 4 of the Mach 6 plant cut loose from everything, with equal damping entries; along the path
    their stiffnesses go to 1.2 k4 and 0.9 k3, so their eigenvalues meet exactly (at tau ~ 0.109) and cross."""
    from robust_hsv.model.layout import state_index as si

    A = rh.plant(6).A.copy()
    rows = [si("eta3dot"), si("eta4dot")]
    for r, pos, vel in zip(rows, ("eta3", "eta4"), ("eta3dot", "eta4dot")):
        kpos, kvel = A[r, si(pos)], A[r, si(vel)]
        A[r, :] = 0.0
        A[r, si(pos)], A[r, si(vel)] = kpos, kvel
    for c in (si("eta3"), si("eta4"), si("eta3dot"), si("eta4dot")):
        for r in range(21):
            if r not in rows and r not in (si("eta3"), si("eta4")):
                A[r, c] = 0.0
    c = 0.5 * (A[rows[0], si("eta3dot")] + A[rows[1], si("eta4dot")])
    A[rows[0], si("eta3dot")] = A[rows[1], si("eta4dot")] = c
    k3, k4 = A[rows[0], si("eta3")], A[rows[1], si("eta4")]
    A1 = A.copy()
    A1[rows[0], si("eta3")], A1[rows[1], si("eta4")] = 1.2 * k4, 0.9 * k3
    return A, A1, k3, k4


def test_branches_that_cross_exactly_pass_through_each_other():
    """Two decoupled modes whose eigenvalues coincide on the path: mode 3 must end at sqrt(-1.2 k4) (its own
    stiffness, hand computation of the 2x2 block with equal damping), not bounce back onto mode 4's branch
    (the distance-only tracker of round 1 swapped them here)."""
    A, A1, k3, k4 = _decoupled_crossing()
    t = rh.classify_poles(A1, reference=A)
    c = A[rh.state_index("eta3dot"), rh.state_index("eta3dot")]
    w3 = abs(np.sqrt(complex(c * c / 4 + 1.2 * k4)) + c / 2)  # |lambda| of [[0, 1], [1.2 k4, c]]
    w4 = abs(np.sqrt(complex(c * c / 4 + 0.9 * k3)) + c / 2)
    assert t.elastic_mode(3).freq_rad_s == pytest.approx(w3, rel=1e-9)
    assert t.elastic_mode(4).freq_rad_s == pytest.approx(w4, rel=1e-9)
    assert w3 > w4


def test_a_meeting_of_branches_is_reported_not_silent():
    """Where the pitch and plunge branches of the reference LQR meet on the real axis and leave as a pair, neither
    distance nor eigenvectors decide which is which: the table says so (round 1 forced a match silently), and no
    elastic label is among the undecided ones."""
    from robust_hsv.synthesis import LQRSpec, design_lqr

    fam = rh.family(machs=[6], alpha0s=[-1])
    d = design_lqr(fam, LQRSpec(design_point=(6, -1), Q={"theta": 100, "thetadot": 1}, elastic_modes=(1, 2)))
    m = fam.at(6, -1)
    t = rh.classify_poles(rh.closed_loop(m.sys, d.controller).A, reference=m.sys)
    assert t.ambiguous and not any(a.elastic for a in t.ambiguous)
    assert any(a.groups == ("pitch", "plunge") for a in t.ambiguous)
    assert any("pitch / plunge branches meet near" in str(a) for a in t.ambiguous)
    assert rh.classify_poles(m.sys).ambiguous == ()  # open loop: labels from eigenvectors, nothing to track
