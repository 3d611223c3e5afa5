"""The one closed-loop formula against python-control: feedback, StateSpace.lft, and every caller agreeing."""

import control as ct
import numpy as np
import pytest

from robust_hsv.analysis.interconnection import IllPosedLoopError, lower_lft


def _rand(rng, n, m, p, stable=True):
    A = rng.normal(size=(n, n))
    if stable:
        A -= (np.max(np.linalg.eigvals(A).real) + 1.0) * np.eye(n)
    return ct.ss(A, rng.normal(size=(n, m)), rng.normal(size=(p, n)), 0.3 * rng.normal(size=(p, m)))


def _tf_at(sys, s):
    return sys.C @ np.linalg.solve(s * np.eye(sys.nstates) - sys.A, sys.B) + sys.D


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_lower_lft_is_python_controls_lft(seed):
    """P with (w, u) -> (z, y), D22 != 0 and a dynamic K with Dk != 0: same transfer function as P.lft(K)."""
    rng = np.random.default_rng(seed)
    nw, nu, nz, ny = 2, 1, 2, 3
    P = _rand(rng, 5, nw + nu, nz + ny)
    K = _rand(rng, 3, ny, nu)
    A, B, C, D = P.A, P.B, P.C, P.D
    Acl, Bcl, Ccl, Dcl = lower_lft(
        A, B[:, :nw], B[:, nw:], C[:nz], C[nz:], D[:nz, :nw], D[:nz, nw:], D[nz:, :nw], D[nz:, nw:], K.A, K.B, K.C, K.D
    )
    ref = P.lft(K, nu=nu, ny=ny)  # python-control: lower LFT, u = K y
    for s in (0.3j, 2.0j, 1 + 5j):
        assert np.allclose(_tf_at(ct.ss(Acl, Bcl, Ccl, Dcl), s), _tf_at(ref, s), rtol=1e-9, atol=1e-11)
    assert np.allclose(
        np.sort_complex(np.linalg.eigvals(Acl)), np.sort_complex(np.linalg.eigvals(ref.A)), rtol=1e-8, atol=1e-10
    )


def test_positive_feedback_is_python_controls_feedback():
    rng = np.random.default_rng(5)
    G, K = _rand(rng, 4, 1, 2), _rand(rng, 2, 2, 1)
    Acl = lower_lft(
        G.A,
        np.zeros((4, 0)),
        G.B,
        np.zeros((0, 4)),
        G.C,
        np.zeros((0, 0)),
        np.zeros((0, 1)),
        np.zeros((2, 0)),
        G.D,
        K.A,
        K.B,
        K.C,
        K.D,
        a_only=True,
    )
    ref = ct.feedback(G, K, sign=+1)
    assert np.allclose(
        np.sort_complex(np.linalg.eigvals(Acl)), np.sort_complex(np.linalg.eigvals(ref.A)), rtol=1e-8, atol=1e-10
    )


def test_batched_and_complex_equal_one_at_a_time():
    rng = np.random.default_rng(7)
    G, K = _rand(rng, 4, 1, 2), _rand(rng, 2, 2, 1)
    cs = np.array([0.5, 2.0, np.exp(0.4j)])
    batch = lower_lft(
        G.A,
        np.zeros((4, 0)),
        G.B,
        np.zeros((0, 4)),
        G.C,
        np.zeros((0, 0)),
        np.zeros((0, 1)),
        np.zeros((2, 0)),
        G.D,
        K.A,
        K.B,
        cs[:, None, None] * K.C,
        cs[:, None, None] * K.D,
        a_only=True,
    )
    for c, Ab in zip(cs, batch):
        one = lower_lft(
            G.A,
            np.zeros((4, 0)),
            G.B,
            np.zeros((0, 4)),
            G.C,
            np.zeros((0, 0)),
            np.zeros((0, 1)),
            np.zeros((2, 0)),
            G.D,
            K.A,
            K.B,
            c * K.C,
            c * K.D,
            a_only=True,
        )
        assert np.allclose(Ab, one)


def test_ill_posed_loop_is_named():
    with pytest.raises(IllPosedLoopError, match="I - Dk D22 is singular"):
        lower_lft(
            np.eye(1),
            np.zeros((1, 0)),
            np.ones((1, 1)),
            np.zeros((0, 1)),
            np.ones((1, 1)),
            np.zeros((0, 0)),
            np.zeros((0, 1)),
            np.zeros((1, 0)),
            np.ones((1, 1)),
            np.zeros((0, 0)),
            np.zeros((0, 1)),
            np.zeros((1, 0)),
            np.ones((1, 1)),
        )


def test_every_caller_closes_the_same_loop():
    """loops.closed_loop, closed_loop_A_stack, BrokenLoop.closed_loop_A, GeneralizedPlant.close (against
    P.lft) and the LFT closed loop at delta = 0: one plant, one dynamic sensor controller, the same poles."""
    import robust_hsv as rh
    from robust_hsv.analysis.loops import broken_loop, closed_loop, closed_loop_A_stack, measurement_matrices
    from robust_hsv.analysis.closed_lft import lft_closed_loop
    from robust_hsv.synthesis.generalized import GeneralizedPlant
    from robust_hsv.uncertainty import affine_from_family

    fam = rh.family(machs=[6], sensor_stations=[735.0])
    m = fam.at(6, 2)
    K = ct.ss([[-5.0]], [[1.0, 0.5]], [[8.0]], [[6.0, 2.0]], inputs=["theta_x735", "q_x735"], outputs=["delta_cmd"])
    eig = lambda X: np.sort_complex(np.linalg.eigvals(X))  # noqa: E731
    ref = eig(ct.feedback(m.sys[["theta_x735", "q_x735"], :], K, sign=+1).A)
    assert np.allclose(eig(closed_loop(m.sys, K).A), ref, rtol=1e-6)
    Cy, Dy = measurement_matrices(m.sys, list(K.input_labels))
    assert np.allclose(eig(closed_loop_A_stack(m.A[None], m.B[None], Cy[None], Dy[None], K)[0]), ref, rtol=1e-6)
    assert np.allclose(eig(broken_loop(m.sys, K).closed_loop_A(1.0)), ref, rtol=1e-6)
    # generalized plant: w = input disturbance, z = theta; against python-control's lower LFT
    P = ct.ss(
        m.A,
        np.hstack([m.B, m.B]),
        np.vstack([Cy[:1], Cy]),
        np.vstack([np.hstack([Dy[:1], Dy[:1]]), np.hstack([Dy, Dy])]),
        inputs=["d", "delta_cmd"],
        outputs=["theta", "theta_x735", "q_x735"],
    )
    gp = GeneralizedPlant(P, w=("d",), u=("delta_cmd",), z=("theta",), y=("theta_x735", "q_x735"))
    cl = gp.close(K)
    lf = P.lft(K, nu=1, ny=2)
    assert np.allclose(_tf_at(cl, 1j), _tf_at(lf, 1j), rtol=1e-6)
    # the alpha0 LFT at delta = 0 is its nominal plant (the affine model's centre), closed with K
    unc = affine_from_family(fam, 6).lft()
    M, nw, sig = unc.M, unc.nw, unc.signals
    nominal = ct.ss(
        M.A,
        M.B[:, nw:],
        M.C[nw:],
        M.D[nw:, nw:],
        states=list(sig.states),
        inputs=list(sig.inputs),
        outputs=list(sig.outputs),
    )
    A0 = lft_closed_loop(unc, K).A_at(np.zeros((1, nw)))[0]
    assert np.allclose(eig(A0), eig(closed_loop(nominal, K).A), rtol=1e-6, atol=1e-8)
