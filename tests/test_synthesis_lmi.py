"""LMI multi-model state feedback: regions met on every vertex, infeasible specs, checks."""

import numpy as np
import pytest

import robust_hsv as rh
from robust_hsv.analysis.loops import closed_loop
from robust_hsv.synthesis import LMISpec, PoleRegion, Status, SynthesisInputError, design_lmi, design_model

FAM = rh.family()


def test_one_gain_for_all_members_in_the_region():
    region = PoleRegion(decay_rate=0.3)
    d = design_lmi(FAM, LMISpec(name="t", region=region))
    assert d.status in (Status.OPTIMAL, Status.INACCURATE)
    assert d.diagnostics["lmi_residual"] <= 0
    assert len(d.diagnostics["vertices_used"]) == 4  # the alpha0 = -1 and 3 corners of each Mach
    for m in FAM:
        dm = design_model(m, elastic_modes=(1, 2), outputs=[])
        eig = np.linalg.eigvals(dm.sys.A + dm.sys.B @ d.controller.D)
        assert region.contains(eig), m.name
        # and on the full 21-state model, stable (the h pole stays near the origin)
        assert np.linalg.eigvals(closed_loop(m.sys, d.controller).A).real.max() < 0


def test_extreme_vertices_give_the_same_guarantee_as_all():
    """Convexity: the gain from the 4 extreme vertices meets the region on all 10 (checked above);
    the all-vertex solve agrees on feasibility."""
    d = design_lmi(FAM, LMISpec(name="t", region=PoleRegion(decay_rate=0.2), vertices="all"))
    assert d.ok and len(d.diagnostics["vertices_used"]) == 10  # every member: 2 Mach x 5 alpha0 (Fig. 8 legend)


def test_damping_cone_and_disk():
    region = PoleRegion(decay_rate=0.1, min_damping=0.012, max_frequency=400.0)
    d = design_lmi(FAM.select(machs=[10]), LMISpec(name="t", region=region))
    assert d.ok
    for m in FAM.select(machs=[10]):
        dm = design_model(m, elastic_modes=(1, 2), outputs=[])
        assert region.contains(np.linalg.eigvals(dm.sys.A + dm.sys.B @ d.controller.D))


def test_infeasible_region_is_a_status_not_a_crash():
    """30 % damping on every pole, wing modes included, with one actuator: infeasible."""
    d = design_lmi(FAM, LMISpec(name="t", region=PoleRegion(decay_rate=0.1, min_damping=0.3, max_frequency=300)))
    assert d.status is Status.INFEASIBLE and d.controller is None
    assert "infeasible" in d.message


def test_gain_bound_too_tight_is_infeasible():
    d = design_lmi(FAM, LMISpec(name="t", region=PoleRegion(decay_rate=0.3), max_gain=0.5))
    assert d.status is Status.INFEASIBLE and d.controller is None


def test_hinf_channel():
    d = design_lmi(
        FAM.select(machs=[6]),
        LMISpec(
            name="t",
            region=PoleRegion(decay_rate=0.1),
            objective="min_gamma",
            hinf={"w": "thetadot", "z": ["theta"], "u_weight": 1.0, "gamma": None},
        ),
    )
    assert d.ok and d.diagnostics["gamma"] > 0
    # the achieved norm on each vertex is below the bound
    from robust_hsv.synthesis import hinf_norm
    import control as ct

    for m in FAM.select(machs=[6]):
        dm = design_model(m, elastic_modes=(1, 2), outputs=[])
        A = dm.sys.A + dm.sys.B @ d.controller.D
        n = A.shape[0]
        Bw = np.zeros((n, 1))
        Bw[dm.states.index("thetadot"), 0] = 1.0
        Cz = np.vstack([np.eye(n)[dm.states.index("theta")], d.controller.D])
        assert hinf_norm(ct.ss(A, Bw, Cz, np.zeros((2, 1)))) <= d.diagnostics["gamma"] * 1.06  # backoff 5 %


def test_times_are_reported_separately():
    """The phases' times add up to the solve time and, with the model building, to no more than the call took."""
    import time

    for spec in (LMISpec(name="t"), LMISpec(name="g", objective="guaranteed_cost", Q={"theta": 100.0})):
        t0 = time.perf_counter()
        d = design_lmi(FAM, spec)
        wall = time.perf_counter() - t0
        g = d.diagnostics
        assert g["solve_time_s"] == pytest.approx(g["compile_time_s"] + g["solver_time_s"], rel=1e-12)
        assert 0 < g["build_time_s"] + g["solve_time_s"] <= wall, (spec.objective, g["build_time_s"], wall)


def test_bad_specs():
    with pytest.raises(SynthesisInputError, match="min_damping must be in"):
        PoleRegion(min_damping=1.5)
    with pytest.raises(SynthesisInputError, match="objective must be one of"):
        LMISpec(objective="fastest")
    with pytest.raises(SynthesisInputError, match="needs an hinf channel"):
        LMISpec(objective="min_gamma")
    with pytest.raises(SynthesisInputError, match=r"cost_gap must be a number in \(0, 1\)"):
        LMISpec(objective="guaranteed_cost", Q={"theta": 1.0}, cost_gap=1.0)
    with pytest.raises(SynthesisInputError, match="solved by solver='central_path'"):
        LMISpec(objective="guaranteed_cost", Q={"theta": 1.0}, solver="CLARABEL")
    with pytest.raises(SynthesisInputError, match="does not have"):
        design_lmi(FAM, LMISpec(objective="min_gamma", hinf={"w": "h", "z": ["theta"]}))


def test_guaranteed_cost_bounds_the_lqr_cost():
    """On one vertex every feasible P = X^-1 of the cost LMIs satisfies P >= P_lqr (the Riccati solution is the
    smallest): check that certificate against scipy's Riccati solver, and that the bound is reported.
    (The optimum itself, P = P_lqr, is not reached here: see LMISpec.objective.)"""
    import scipy.linalg

    Q = {"theta": 100.0, "thetadot": 1.0}
    m = FAM.at(6, 2)
    lmi = design_lmi(
        [m], LMISpec(name="gc", objective="guaranteed_cost", Q=Q, R=1.0, backoff=0.0, region=PoleRegion(decay_rate=0.0))
    )
    assert lmi.ok
    dm = design_model(m, elastic_modes=(1, 2), outputs=[])
    d = np.array(lmi.diagnostics["scaling_d"])
    As = dm.sys.A * (d[None, :] / d[:, None])
    Bs = dm.sys.B / d[:, None]
    q = np.array([Q.get(s, 0.0) for s in dm.states]) * d**2
    P = scipy.linalg.solve_continuous_are(As, Bs, np.diag(q), np.eye(1))
    X = np.array(lmi.diagnostics["lyapunov_X_scaled"])
    gap = np.linalg.inv(X) - P
    assert np.min(np.linalg.eigvalsh((gap + gap.T) / 2)) >= -1e-6 * np.max(np.abs(P))
    assert lmi.diagnostics["cost_bound"] >= np.trace(P) * (1 - 1e-6)


def test_reference_lmi_meets_the_rigid_margins(ref_reports):
    r = ref_reports["lmi_all"]  # the session's compare run: designed on and judged on every member
    assert r.stable_all and len(r.members) == 10
    # the rigid-body crossings proper (below the first elastic band) meet 6 dB / 45 deg on every member; what the
    # verdict holds against this gain lies higher up (the actuator resonance near 330 rad/s, wing modes 3-4)
    for m in r.members:
        # 0.85 = 1 - Requirements.elastic_band;
        # 45 deg / 6 dB: Requirements.rigid_phase_margin_deg / rigid_gain_margin_db
        w_el = 0.85 * min(p.freq_rad_s for p in m.open_loop.elastic)
        assert all(abs(pm) >= 45.0 for wc, pm in m.margins.gain_crossings if wc < w_el)
        assert all(abs(g) >= 6.0 for wc, g in m.margins.phase_crossings if wc < w_el)


def test_a_failed_backoff_resolve_does_not_leave_its_iterate(monkeypatch):
    """cvxpy writes whatever the solver returned into the shared variables, even for a failed solve: when the
    backed-off re-solve fails, the design must keep the first solve's gain (it once returned the failed
    iterate's, with a status of 'inaccurate')."""
    import robust_hsv.synthesis.lmi as lmi_mod
    from robust_hsv.synthesis._cvxpy import SolveResult

    # the problem of test_one_gain_for_all_members_in_the_region, which Clarabel solves on every machine tried
    spec = dict(name="b", region=PoleRegion(decay_rate=0.3), objective="min_gain")
    ref = design_lmi(FAM, LMISpec(**spec, backoff=0.0))
    assert ref.ok, ref.message  # the first solve must give a gain for the test to mean anything
    real = lmi_mod.solve
    calls = []

    def failing_second(problem, **kw):
        calls.append(1)
        if len(calls) == 1:
            return real(problem, **kw)
        for v in problem.variables():  # what a failed solve leaves behind
            v.value = np.full(v.shape, 3.0) + (
                np.eye(v.shape[0]) if len(v.shape) == 2 and v.shape[0] == v.shape[1] else 0
            )
        return SolveResult(Status.FAILED, "user_limit", "CLARABEL", 0.0, 0.0, "iteration limit")

    monkeypatch.setattr(lmi_mod, "solve", failing_second)
    d = design_lmi(FAM, LMISpec(**spec, backoff=0.05))
    assert len(calls) == 2
    assert d.diagnostics["solver_status_backoff"] == "user_limit"
    np.testing.assert_allclose(d.controller.D, ref.controller.D, rtol=1e-9, atol=1e-12)
    assert d.status == ref.status


def test_solver_options_reach_the_solver_and_bad_ones_are_named():
    d = design_lmi(FAM, LMISpec(name="it1", members=((6.0, 2.0),), solver_options={"max_iter": 1}))
    assert d.status is Status.FAILED and d.controller is None
    assert d.diagnostics["solver_status"] == "user_limit"
    with pytest.raises(ValueError, match=r"refused the options \['bogus'\].*bogus"):
        design_lmi(FAM, LMISpec(members=((6.0, 2.0),), solver_options={"bogus": 1}))
    with pytest.raises(SynthesisInputError, match="solver_options must be a table"):
        LMISpec(solver_options={"tol_feas": [1e-7]})


def test_whole_model_reference_passes_validation_on_every_member(ref_designs, ref_reports):
    """designs/lmi_full.toml: one gain, all seven elastic modes in the design model, decay 0.2 -- it meets every
    check but the delay margin, the elastic damping (below the open loop's) and the structural robust margin
    (stability, actuator limits, every crossing
    judged, exact margins) on the full model of all ten members, with the decay rate met by the closed-loop
    eigenvalues of each; its loop crosses 0 dB above the modes, so every mode lies inside the loop bandwidth or
    is gain-stabilized -- and that high crossing (near 137 rad/s) is what leaves it a few ms of delay margin."""
    d = ref_designs["lmi_full"]
    assert d.ok and d.diagnostics["worst_margin"] >= 0.0
    assert len(d.diagnostics["member_margins"]) == len(FAM)
    r = ref_reports["lmi_full"]
    judged = [f for f in r.findings() if f.metric != "robust"]
    assert r.stable_all and sorted(f.requirement for f in judged) == ["delay_margin", "elastic_damping"], [
        f.text for f in judged
    ]
    delay = next(f for f in judged if f.requirement == "delay_margin")
    assert delay.value < 20.0  # ms: the 0 dB crossing above the modes (Requirements.delay_margin_s: 50 ms)
    # the one thing it misses: the structural-mode robust margin (README, "What the reference designs show")
    assert [f.text for f in r.findings() if f.metric == "robust"][0].startswith("structural robust margin < 1")
    assert r.verdict.startswith("WARN: stable on all members, but ") and "structural robust margin" in r.verdict
    # Requirements.rigid_gain_margin_db / rigid_phase_margin_deg and exact_gain_margin_db / exact_phase_margin_deg
    assert r.worst_abscissa < 0 and r.gain_margin_db >= 6.0 and r.phase_margin_deg >= 45.0
    assert r.exact_gain_margin_db >= 6.0 and r.exact_phase_margin_deg >= 45.0
    assert all(e.stabilization in ("gain", "phase", "bandwidth") for m in r.members for e in m.elastic)


def test_every_region_is_inside_the_left_half_plane():
    """PoleRegion() (no constraint) said an unstable pole 1+0j was inside it, so the LMI designer's own eigenvalue
    check could not fail there; a disk-only region admitted right-half-plane poles too."""
    assert PoleRegion().violations(1 + 0j) and not PoleRegion().contains([1 + 0j])
    assert not PoleRegion().contains([0j]) and PoleRegion().contains([-1e-3 + 5j])
    assert not PoleRegion(max_frequency=100.0).contains([1 + 0j])
    assert PoleRegion(min_damping=0.1).violations(0.5 + 1j)


# --- the guaranteed cost on the central path (well-posed, reproducible LMI designs) -------------------


def _design_model_scaled(m, elastic_modes, d):
    dm = design_model(m, elastic_modes=elastic_modes, outputs=[])
    return dm, dm.sys.A * (d[None, :] / d[:, None]), dm.sys.B / d[:, None]


def test_guaranteed_cost_on_one_vertex_is_the_lqr_cost_within_its_gap():
    """One vertex, every state weighted, no decay: the best guaranteed cost is the LQR's tr P (scipy's Riccati
    solver, in the same scaled coordinates). The central point's cost lies in [tr P, tr P / (1 - cost_gap)], its
    reported lower bound is below tr P, and its gain approaches the LQR gain as the gap shrinks."""
    import scipy.linalg

    m = FAM.at(6, 2)
    dm = design_model(m, elastic_modes=(1,), outputs=[])
    Q = {s: 1.0 for s in dm.states} | {"theta": 100.0}
    errs = []
    for gap in (0.05, 0.005):
        d = design_lmi(
            [m],
            LMISpec(
                name="gc",
                objective="guaranteed_cost",
                Q=Q,
                R=1.0,
                elastic_modes=(1,),
                region=PoleRegion(decay_rate=0.0),
                cost_gap=gap,
            ),
        )
        assert d.status is Status.OPTIMAL, d.message
        sd = np.array(d.diagnostics["scaling_d"])
        _, As, Bs = _design_model_scaled(m, (1,), sd)
        q = np.array([Q[s] for s in dm.states]) * sd**2
        P = scipy.linalg.solve_continuous_are(As, Bs, np.diag(q), np.eye(1))
        f = d.diagnostics["cost_bound"]
        assert np.trace(P) * (1 - 1e-9) <= f <= np.trace(P) / (1 - gap)
        assert d.diagnostics["cost_lower_bound"] <= np.trace(P) * (1 + 1e-9)
        K_lqr = -(Bs.T @ P) / sd[None, :]  # u = -R^-1 B' P x_s, in physical states
        errs.append(np.linalg.norm(d.controller.D - K_lqr) / np.linalg.norm(K_lqr))
    assert errs[1] < errs[0] / 2, errs  # slowly: the cost is flat along the weakly controllable directions


def test_central_cost_agrees_with_clarabel_on_the_same_problem():
    """The same restricted problem (cost and decay LMIs on the extreme vertices of Mach 6, X < lyapunov_bound I,
    minimize tr X^-1 through tr W, W >= X^-1), written here in cvxpy and solved by Clarabel: its optimal value
    lies between the central point's proven lower bound (1 - cost_gap) f and f itself."""
    import cvxpy as cp

    bound = 1e4  # Mach 6's two vertices: with both Mach numbers, or a bound of 100, Clarabel fails (SolverError)
    spec = LMISpec(
        name="x",
        objective="guaranteed_cost",
        Q={"theta": 100.0, "thetadot": 30.0},
        R=1.0,
        region=PoleRegion(decay_rate=0.1),
        lyapunov_bound=bound,
    )
    d = design_lmi(FAM.select(machs=[6]), spec)
    assert d.status is Status.OPTIMAL, d.message
    f, lb = d.diagnostics["cost_bound"], d.diagnostics["cost_lower_bound"]
    sd = np.array(d.diagnostics["scaling_d"])
    verts = [FAM.at(*p) for p in d.diagnostics["vertices_used"]]
    dm = design_model(verts[0], elastic_modes=(1, 2), outputs=[])
    n = len(dm.states)
    qh = np.zeros((2, n))
    qh[0, dm.states.index("theta")] = 10.0 * sd[dm.states.index("theta")]
    qh[1, dm.states.index("thetadot")] = np.sqrt(30.0) * sd[dm.states.index("thetadot")]
    X = cp.Variable((n, n), symmetric=True)
    Y = cp.Variable((1, n))
    W = cp.Variable((n, n), symmetric=True)
    cons = [X << bound * np.eye(n), cp.bmat([[W, np.eye(n)], [np.eye(n), X]]) >> 0]
    for v in verts:
        _, A, B = _design_model_scaled(v, (1, 2), sd)
        M = A @ X + B @ Y
        cons.append(M + M.T + 0.2 * X << 0)
        cost = cp.bmat(
            [[M + M.T, X @ qh.T, Y.T], [qh @ X, -np.eye(2), np.zeros((2, 1))], [Y, np.zeros((1, 2)), -np.eye(1)]]
        )
        cons.append((cost + cost.T) / 2 << 0)
    prob = cp.Problem(cp.Minimize(cp.trace(W)), cons)
    prob.solve(solver="CLARABEL")
    assert prob.status in ("optimal", "optimal_inaccurate"), prob.status
    assert lb * (1 - 1e-3) <= prob.value <= f * (1 + 1e-3), (lb, prob.value, f)


@pytest.mark.parametrize("name", ["lmi_all", "lmi_full"])
def test_reference_lmi_gain_does_not_move_with_the_newton_tolerance(name, ref_designs):
    """The LMI design does not move with its solver: the controller moves by less than 1e-3 (relative; a static
    gain's frequency response is the gain) when the solver's tolerance is loosened 10x. (One or two BLAS threads,
    for every reference design: tests/test_reproducibility.py; another BLAS kernel:
    benchmarks/bench_reproducibility.py, since
    OPENBLAS_CORETYPE is not changed in tests.)"""
    import dataclasses

    from robust_hsv.synthesis.specs import default_designs_dir, load_spec

    spec = load_spec(default_designs_dir() / f"{name}.toml")
    ref = ref_designs[name].controller.D  # the session's reference run: the default tolerance
    K = design_lmi(FAM, dataclasses.replace(spec, solver_options={"tol": 1e-9})).controller.D
    assert np.linalg.norm(K - ref) <= 1e-3 * np.linalg.norm(ref)
