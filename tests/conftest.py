"""Shared fixtures: the repository's plant data, a writable copy of it for bad-input tests, the session's run cache
and the reference run."""

import os
import shutil
from pathlib import Path

import pytest

import robust_hsv as rh
from robust_hsv.reporting.cache import default_cache

REPO = Path(__file__).resolve().parent.parent
PLANTS = REPO / "plants"
DESIGNS = REPO / "designs"
SEED = REPO.parent / "shared" / "seed" / "000_4a4bf09be904bb75.txt"


def pytest_collection_modifyitems(config, items):
    """With pytest-xdist (``-n``, ``--dist loadgroup``), every test that stands on the session's reference run goes
    to one worker, so that the run is made once; the other tests are shared out. Those tests come first, so
    the longest fixture starts at once while the other workers take the rest."""

    def uses(item):
        return "reference_run" in getattr(item, "fixturenames", ())

    for item in items:
        if uses(item):
            item.add_marker(pytest.mark.xdist_group("reference_run"))
    items.sort(key=lambda item: not uses(item))


#: the run cache a user's ``robust-hsv compare`` reads and writes (robust_hsv.reporting.cache), taken before
#: the session points every other test at a cache of its own; None where ROBUST_HSV_CACHE=off
USER_CACHE = default_cache()


def _load_every_blas():
    """Every BLAS the workbench uses, loaded now (threadpoolctl limits only the libraries already loaded): each
    wheel brings an OpenBLAS of its own (numpy, scipy, slycot; SCS's with cvxpy)."""
    import scipy.linalg  # noqa: F401

    for name in ("slycot", "cvxpy"):
        try:
            __import__(name)
        except ImportError:
            pass


if not os.environ.get("ROBUST_HSV_TEST_THREADS_FRESH"):  # that interpreter holds what a new user's script loads
    _load_every_blas()


@pytest.fixture(autouse=True)
def one_blas_thread_per_worker(request):
    """Each test in the suite's own processes (pytest, or each xdist worker: one per core) runs with one BLAS
    thread, as the workbench's heavy calls do (robust_hsv.parallel.one_blas_thread); the tests that call lower
    layers directly (dg_bound, slycot's ab13md, the searches) would otherwise run two threads per worker on
    two cores, each worker's threads fighting the other's (measured: 52 s for a test that takes 5 s alone).
    A child process a test starts keeps its own settings; tests/test_threads.py, which looks at the thread
    counts themselves, is left alone (and so is the fresh interpreter it starts)."""
    from threadpoolctl import threadpool_limits

    if request.module.__name__.endswith("test_threads") or os.environ.get("ROBUST_HSV_TEST_THREADS_FRESH"):
        yield
        return
    with threadpool_limits(1, user_api="blas"):
        yield


@pytest.fixture(scope="session", autouse=True)
def own_run_cache(tmp_path_factory):
    """Every test's compare (in process or in a child) reads and writes a run cache of this session's own, so a
    test sees what its own session computed, never what the user's runs left; the reference run alone reads
    the user's (:func:`reference_run`)."""
    mp = pytest.MonkeyPatch()
    mp.setenv("ROBUST_HSV_CACHE_DIR", str(tmp_path_factory.mktemp("run-cache")))
    yield
    mp.undo()


@pytest.fixture(scope="session")
def data():
    return rh.load_plant_data(PLANTS)


@pytest.fixture(scope="session")
def fam():
    return rh.family()


@pytest.fixture
def data_copy(tmp_path):
    """A writable copy of plants/ to break on purpose."""
    dst = tmp_path / "plants"
    shutil.copytree(PLANTS, dst)
    return dst


@pytest.fixture(scope="session")
def reference_run():
    """Every reference design in designs/, synthesized and judged on the whole family once per test session, in
    process through the API (robust_hsv.reporting.runs.run_designs, a process pool: the work compare does, without the
    command line or figures). ``{"family", "specs", "designs", "reports"}``; the CLI's own tests run the CLI.

    Through the user's run cache (``USER_CACHE``): where ``robust-hsv compare`` has run on this machine with
    this very code, plant data, specs and libraries (the README's first command; .ci/run runs it first), its
    designs and reports are read back instead of computed again -- the same computation's result, found by a
    key over all of its inputs (tests/test_cache.py shows a stored result is the computed one). Anything else
    is computed here and stored. ``ROBUST_HSV_CACHE=off pytest`` computes it all."""
    from robust_hsv.parallel import process_pool
    from robust_hsv.reporting.runs import run_designs
    from robust_hsv.synthesis.specs import reference_specs, spec_stations

    specs = reference_specs()
    stations = sorted({x for s in specs for x in spec_stations(s)}) or None
    full = rh.family(sensor_stations=stations)
    pool = process_pool()
    try:
        results = run_designs(specs, full, full, robust=True, executor=pool, cache=USER_CACHE)
    finally:
        if pool is not None:
            pool.shutdown()
    return {
        "family": full,
        "specs": specs,
        "designs": {r.name: r.design for r in results if r.design is not None},
        "reports": {r.name: r.report for r in results if r.report is not None},
    }


@pytest.fixture(scope="session")
def ref_family(reference_run):
    """The whole family with every sensor station the reference specs measure."""
    return reference_run["family"]


@pytest.fixture(scope="session")
def ref_designs(reference_run):
    """Every reference design in designs/, synthesized once per test session (name -> Design)."""
    return reference_run["designs"]


@pytest.fixture(scope="session")
def ref_reports(reference_run):
    """Each reference design validated on the whole family (name -> report)."""
    return reference_run["reports"]
