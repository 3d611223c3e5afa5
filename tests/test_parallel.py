"""Sweeps through executors: in process, a process pool, a Dask LocalCluster -- the same answers;
the streaming Monte Carlo against the per-sample reference."""

import concurrent.futures as cf

import numpy as np
import pytest

import robust_hsv as rh
from robust_hsv.parallel import InProcessExecutor, check_executor, chunks, run_map
from robust_hsv.analysis.closed_lft import lft_closed_loop
from robust_hsv.analysis.montecarlo import monte_carlo


@pytest.fixture(scope="module")
def case():
    fam = rh.family(machs=[10])
    d = rh.design_lqr(
        rh.family(machs=[6], alpha0s=[2]), rh.LQRSpec(design_point=(6, 2), Q={"theta": 100, "thetadot": 1})
    )
    unc = rh.uncertain_plant(fam, elastic_frequency_pct=5, propulsive_gain_pct=20).lft()
    w = [abs(e.s) for e in rh.classify_poles(fam.select(alpha0s=[1])[0].sys).elastic]
    return unc, d.controller, w


def _square(x):
    return x * x


def test_run_map_in_order_and_errors():
    assert run_map(_square, range(5)) == [0, 1, 4, 9, 16]
    with cf.ThreadPoolExecutor(2) as ex:
        assert run_map(_square, range(7), executor=ex) == [i * i for i in range(7)]
    with pytest.raises(ZeroDivisionError):
        run_map(lambda x: 1 / x, [1, 0, 2])
    with pytest.raises(TypeError, match="executor must be a concurrent.futures.Executor"):
        check_executor("pool")
    assert isinstance(check_executor(None), InProcessExecutor)
    assert chunks(5, 2) == [(0, 2), (2, 4), (4, 5)] and chunks(0, 3) == []
    with pytest.raises(ValueError, match="chunks needs"):
        chunks(5, 0)


def test_streaming_monte_carlo_is_the_per_sample_reference(case):
    """The streamed statistics are those of the samples themselves: redraw the chunks' deltas from the same seed
    streams and evaluate them one by one."""
    unc, K, w = case
    n, chunk, seed = 600, 250, 7
    r = monte_carlo(unc, K, n, seed=seed, chunk=chunk, elastic_rad_s=w)
    cl = lft_closed_loop(unc, K)
    seeds = np.random.SeedSequence(seed).spawn(len(chunks(n, chunk)))
    deltas = np.vstack(
        [
            np.random.default_rng(s).uniform(-1, 1, size=(b - a, len(cl.reps)))
            for (a, b), s in zip(chunks(n, chunk), seeds)
        ]
    )
    ab = np.array([np.linalg.eigvals(cl.A_at(d[None])[0]).real.max() for d in deltas])
    i = int(np.argmax(ab))
    assert r.n == n and r.n_unstable == int(np.sum(ab >= 0))
    assert r.worst_abscissa == pytest.approx(ab[i], abs=1e-12) and np.array_equal(r.worst_abscissa_delta, deltas[i])
    assert r.mean_abscissa == pytest.approx(ab.mean(), rel=1e-9)
    lam = np.linalg.eigvals(cl.A_at(r.min_damping_delta[None])[0])
    # the band (1 -+ 0.15) omega_j: monte_carlo's default band = 0.15 (analysis/montecarlo.py),
    # the same as Requirements.elastic_band
    inband = [s for s in lam if s.imag > 0 and any(0.85 * x <= abs(s) <= 1.15 * x for x in w)]
    assert r.min_elastic_damping == pytest.approx(min(-s.real / abs(s) for s in inband), rel=1e-9)
    assert 0 < r.min_elastic_damping < 0.05 and r.params[0] == "alpha0"


def test_the_same_answer_on_every_executor(case):
    unc, K, w = case
    ref = monte_carlo(unc, K, 400, seed=3, chunk=100, elastic_rad_s=w)
    with cf.ThreadPoolExecutor(2) as ex:
        thr = monte_carlo(unc, K, 400, seed=3, chunk=100, elastic_rad_s=w, executor=ex)
    from robust_hsv.parallel import process_pool

    pool = process_pool(2) or cf.ProcessPoolExecutor(1)
    with pool:
        prc = monte_carlo(unc, K, 400, seed=3, chunk=100, elastic_rad_s=w, executor=pool)
    for r in (thr, prc):
        assert r.worst_abscissa == ref.worst_abscissa and r.n_unstable == ref.n_unstable
        assert np.array_equal(r.worst_abscissa_delta, ref.worst_abscissa_delta)
        assert r.min_elastic_damping == ref.min_elastic_damping and r.mean_abscissa == ref.mean_abscissa


def test_a_dask_local_cluster_is_an_executor_like_any_other(case):
    """dask.distributed's Client.get_executor() runs the sweep on a LocalCluster that this test starts."""
    distributed = pytest.importorskip(
        "distributed", reason="dask[distributed] is not installed (pip install 'robust_hsv[dask]')"
    )
    unc, K, w = case
    ref = monte_carlo(unc, K, 400, seed=3, chunk=100, elastic_rad_s=w)
    with (
        distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as lc,
        distributed.Client(lc) as client,
    ):
        r = monte_carlo(unc, K, 400, seed=3, chunk=100, elastic_rad_s=w, executor=client.get_executor())
    assert r.worst_abscissa == ref.worst_abscissa and r.n_unstable == ref.n_unstable
    assert np.array_equal(r.worst_abscissa_delta, ref.worst_abscissa_delta)
    assert r.min_elastic_damping == ref.min_elastic_damping


def test_monte_carlo_bad_input(case):
    unc, K, _ = case
    with pytest.raises(ValueError, match="n must be a positive integer"):
        monte_carlo(unc, K, 0)
    with pytest.raises(ValueError, match="chunk must be a positive integer"):
        monte_carlo(unc, K, 10, chunk=True)


def test_tuner_multistarts_and_station_sweep_on_an_executor():
    """The starts and the stations are independent: the same design on threads as in process."""
    import dataclasses

    from robust_hsv.synthesis.specs import default_designs_dir
    from robust_hsv.synthesis.tuned import design_tuned, station_sweep

    spec = dataclasses.replace(
        rh.load_spec(default_designs_dir() / "tuned_blend.toml"),
        starts=3,
        max_evaluations=40,
        members=((6.0, 2.0), (10.0, 2.0)),
    )
    fam = rh.family(sensor_stations=spec.sensor_stations())
    a = design_tuned(fam, spec)
    with cf.ThreadPoolExecutor(2) as ex:
        b = design_tuned(fam, spec, executor=ex)
    assert a.diagnostics["parameters"] == b.diagnostics["parameters"]
    assert a.diagnostics["starts"] == b.diagnostics["starts"] and len(a.diagnostics["starts"]) == 3
    assert a.diagnostics["evaluations"] == b.diagnostics["evaluations"]
    one = dataclasses.replace(spec, starts=1, max_evaluations=20)
    s1 = station_sweep(one, [1000.0, 1420.0])
    with cf.ThreadPoolExecutor(2) as ex:
        s2 = station_sweep(one, [1000.0, 1420.0], executor=ex)
    assert s1 == s2


def test_run_designs_in_order_on_any_executor():
    from robust_hsv.reporting.runs import run_designs

    fam = rh.family(machs=[6], alpha0s=[1, 2])
    specs = [rh.LQRSpec(name=f"lqr_q{q}", design_point=(6, 2), Q={"theta": q, "thetadot": 1}) for q in (30, 100, 300)]
    ref = run_designs(specs, fam, robust=False)
    seen = []
    with cf.ThreadPoolExecutor(2) as ex:
        got = run_designs(specs, fam, robust=False, executor=ex, progress=seen.append)
    assert [r.name for r in got] == ["lqr_q30", "lqr_q100", "lqr_q300"] == [r.name for r in ref]
    for a, b in zip(ref, got):
        assert np.array_equal(a.design.controller.D, b.design.controller.D)
        assert a.report.summary() == b.report.summary()
    assert len(seen) == 3 and all(s.startswith("[") for s in seen)
    with pytest.raises(ValueError, match="design names must be unique"):
        run_designs(specs + specs[:1], fam, robust=False)


def test_a_validation_with_a_pool_is_the_one_in_process(ref_designs, ref_reports, ref_family):
    """validate(executor=pool), as a one-design compare runs it: the first Mach number's structural margin here,
    the other's in a worker, side by side -- the same intervals, destabilizing points and limiting modes as the
    reference run's, where each design's Mach numbers ran one after another."""
    from robust_hsv.parallel import process_pool

    import pickle

    name = "lmi_all"  # the reference design whose structural margins are quickest
    with process_pool(1, min_workers=1) as pool:
        rep = rh.validate(ref_designs[name], ref_family, executor=pool)
    rep = pickle.loads(pickle.dumps(rep))  # the run cache stores it: the pool it ran on is not part of it
    ref = ref_reports[name]
    assert sorted(rep.structural) == sorted(ref.structural) == [6.0, 10.0]
    for mach, rm in rep.structural.items():
        r0 = ref.structural[mach]
        assert (rm.lower, rm.upper, rm.found_by, rm.certified) == (r0.lower, r0.upper, r0.found_by, r0.certified)
        assert np.array_equal(rm.delta, r0.delta)
    assert rep.results["robust"].limiting == ref.results["robust"].limiting
    assert rep.robust.keys() == ref.robust.keys()
    assert all(rep.robust[m].lower == ref.robust[m].lower for m in rep.robust)


def test_side_by_side_keeps_the_order_and_the_first_error():
    """side_by_side: the first item here, the rest through the executor; results in order; without an
    executor, one after another; an error in any call propagates."""
    from robust_hsv.parallel import side_by_side

    import threading

    here, where = [], {}

    def f(x):
        here.append(x)
        where[x] = threading.get_ident()
        if x == "bad":
            raise ValueError("bad item")
        return 2 * x

    assert side_by_side(f, [1, 2, 3]) == [2, 4, 6] and here == [1, 2, 3]
    with cf.ThreadPoolExecutor(2) as ex:
        assert side_by_side(f, [5, 6, 7], executor=ex) == [10, 12, 14]
        assert where[5] == threading.get_ident() and where[6] != threading.get_ident()  # the first here
        with pytest.raises(ValueError, match="bad item"):
            side_by_side(f, [1, "bad"], executor=ex)
        with pytest.raises(ValueError, match="bad item"):
            side_by_side(f, ["bad", 1], executor=ex)
    assert side_by_side(f, [], executor=None) == []


def test_a_scheduled_tuned_design_tunes_its_mach_numbers_side_by_side():
    """A Mach-scheduled tuned design with an executor: its Mach numbers tuned at once (the first here) -- the
    same parameters, evaluations and controllers as one after another."""
    import dataclasses

    from robust_hsv.synthesis.specs import default_designs_dir
    from robust_hsv.synthesis.tuned import design_tuned

    spec = rh.load_spec(default_designs_dir() / "tuned_scheduled.toml")
    spec = dataclasses.replace(spec, max_evaluations=30)
    fam = rh.family(sensor_stations=spec.sensor_stations())
    from robust_hsv.parallel import process_pool

    a = design_tuned(fam, spec)
    with process_pool(1, min_workers=1) as ex:  # a worker process: the second Mach number's group pickled
        b = design_tuned(fam, spec, executor=ex)
    machs = [k for k in a.diagnostics if k.startswith("mach_")]
    assert len(machs) == 2
    for k in machs:
        assert a.diagnostics[k]["parameters"] == b.diagnostics[k]["parameters"]
        assert a.diagnostics[k]["evaluations"] == b.diagnostics[k]["evaluations"]
    w = np.logspace(-1, 3, 50)
    for mach in (6.0, 10.0):
        assert np.array_equal(a.controller_for(mach)(1j * w), b.controller_for(mach)(1j * w))
