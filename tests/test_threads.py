"""One BLAS thread within the heavy in-process work, the caller's own settings restored after it.

A design's synthesis and validation work on matrices of at most about 40 x 40, where BLAS threads only cost
(7x on a busy 2-core machine). :func:`robust_hsv.parallel.one_blas_thread` limits them within
``validate``, ``synthesize`` and the designers; these tests look at the BLAS libraries' thread counts from
inside those calls (through a cheap function each of them calls) and after them.
"""

import os
import subprocess
import sys
import threading
from types import SimpleNamespace

import pytest
from threadpoolctl import threadpool_info, threadpool_limits

import robust_hsv as rh
import robust_hsv.synthesis.lqr as lqr_module
import robust_hsv.validation as validation_module
from robust_hsv.errors import InputError
from robust_hsv.parallel import one_blas_thread

SPEC = rh.LQRSpec(design_point=(6, 2), Q={"theta": 100, "thetadot": 1})

#: set in the fresh interpreter that runs a test whose caller's setting is two BLAS threads
FRESH = "ROBUST_HSV_TEST_THREADS_FRESH"


def in_fresh_process(request) -> bool:
    """Run this test again in a fresh interpreter (plain pytest, no xdist) and check that it passed there; True
    when it did (the caller then returns), False when this *is* that interpreter.

    Under pytest-xdist a worker's BLAS libraries do not all take a second thread (threadpoolctl's one
    controlling thread per process, and what ran before in that worker), which would leave these tests
    skipped in the suite and never run. A fresh process has one library state: that of a new user's script."""
    if os.environ.get(FRESH) == "1":
        return False
    env = {k: v for k, v in os.environ.items() if not k.endswith("_NUM_THREADS")}
    env[FRESH] = "1"
    r = subprocess.run(
        [
            sys.executable,
            "-m",
            "pytest",
            "-q",
            "-p",
            "no:xdist",
            "-p",
            "no:cacheprovider",
            "-o",
            "addopts=-ra",
            f"{__file__}::{request.node.name}",
        ],
        env=env,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert r.returncode == 0 and "1 passed" in r.stdout and "skipped" not in r.stdout, r.stdout[-3000:]
    return True


def blas_threads() -> set:
    """The thread counts of every BLAS library loaded in this process (a set: one value when they agree)."""
    return {i["num_threads"] for i in threadpool_info() if i["user_api"] == "blas"}


@pytest.fixture(scope="module")
def member():
    return rh.family(machs=[6], alpha0s=[2])


@pytest.fixture
def two_threads():
    """The caller's own setting: two BLAS threads (restored after the test)."""
    with threadpool_limits(2, user_api="blas"):
        if blas_threads() != {2}:
            # only ever reached in the fresh interpreter of in_fresh_process, whose caller fails on a skip
            pytest.skip(f"this BLAS cannot run two threads here ({blas_threads()}): nothing to tell 1 apart from")
        yield 2


@pytest.fixture
def default_threads():
    """The process's own setting, left as it is: a ``with threadpool_limits`` here would make this thread the
    one that controls OpenBLAS (threadpoolctl >= 3.8), and the other threads' limits would do nothing."""
    n = blas_threads()
    if n == {1}:
        pytest.skip("BLAS runs one thread here already (OPENBLAS_NUM_THREADS=1?): nothing to tell 1 apart from")
    return n


def spy(monkeypatch, module, name, seen: list):
    """Replace ``module.name`` by a call that records the BLAS thread counts, then calls the original."""
    original = getattr(module, name)

    def recording(*args, **kwargs):
        seen.append(blas_threads())
        return original(*args, **kwargs)

    monkeypatch.setattr(module, name, recording)


def test_validate_runs_with_one_blas_thread_and_restores_the_callers(request, monkeypatch):
    if in_fresh_process(request):
        return
    member, two_threads = request.getfixturevalue("member"), request.getfixturevalue("two_threads")
    d = rh.design_lqr(member, SPEC)
    seen = []
    spy(monkeypatch, validation_module, "broken_loop", seen)  # called once per member, inside validate
    rep = rh.validate(d, member, robust=False)
    assert rep.stable_all
    assert seen == [{1}]
    assert blas_threads() == {two_threads}


def test_synthesis_runs_with_one_blas_thread_and_restores_the_callers(request, monkeypatch):
    if in_fresh_process(request):
        return
    member, two_threads = request.getfixturevalue("member"), request.getfixturevalue("two_threads")
    seen = []
    spy(monkeypatch, lqr_module, "design_model", seen)  # the designer builds its design model first
    assert rh.synthesize(SPEC, member).ok  # through the registry (spec files, the CLI)
    assert rh.design_lqr(member, SPEC).ok  # the designer called directly (notebooks, the API)
    assert seen == [{1}, {1}]
    assert blas_threads() == {two_threads}


def test_the_robust_analysis_runs_with_one_blas_thread_and_restores_the_callers(request, monkeypatch):
    """robust_margin, mu_lower_margin and prove_box, which notebooks call directly, outside validate."""
    if in_fresh_process(request):
        return
    import numpy as np

    import robust_hsv.analysis.branch_bound as bb_module
    import robust_hsv.analysis.mu as mu_module
    from robust_hsv.analysis.branch_bound import prove_box
    from robust_hsv.analysis.closed_lft import ClosedLFT
    from robust_hsv.analysis.mu import mu_lower_margin
    from robust_hsv.analysis.robust_margin import robust_margin

    two_threads = request.getfixturevalue("two_threads")
    member = request.getfixturevalue("member")
    seen = []
    spy(monkeypatch, mu_module, "dg_bound", seen)  # every bound goes through it
    spy(monkeypatch, bb_module, "cover_band", seen)
    cl = ClosedLFT(np.array([[-1.0, 2.0], [-2.0, -1.0]]), np.eye(2), 0.5 * np.eye(2), np.zeros((2, 2)), (1, 1))
    mu_lower_margin(cl, max_calls=1, max_steps=2)
    prove_box(cl, 0.5, max_steps=2)
    from robust_hsv.uncertainty import structural_set

    K = rh.design_lqr(member, SPEC).controller
    two = rh.family(machs=[6], alpha0s=[1, 2])  # the alpha0 spread needs two members
    robust_margin(
        structural_set(two, 6, frequency_pct=10, damping_pct=50).with_outputs(K.input_labels).lft(),
        K,
        max_mu_calls=1,
        max_cover_steps=2,
        bnb_steps=1,
    )
    assert seen and all(s == {1} for s in seen), seen
    assert blas_threads() == {two_threads}


def test_an_error_inside_restores_the_callers_threads(request):
    if in_fresh_process(request):
        return
    member, two_threads = request.getfixturevalue("member"), request.getfixturevalue("two_threads")
    with pytest.raises(InputError, match="no controller"):  # refused inside the limited call
        rh.validate(SimpleNamespace(name="none", ok=False, controller=None), member)
    with pytest.raises(RuntimeError):
        with one_blas_thread():
            raise RuntimeError("boom")
    assert blas_threads() == {two_threads}


def test_blocks_in_two_threads_leave_the_callers_threads(default_threads):
    """The limit is process-wide: a block opened in a second thread while the first one's is open must not
    save the first one's limit as the caller's setting (and leave it behind when it ends last)."""
    entered, release, seen = threading.Event(), threading.Event(), {}

    def first_block():
        with one_blas_thread():
            entered.set()
            release.wait(10)

    t = threading.Thread(target=first_block)
    t.start()
    assert entered.wait(10)
    with one_blas_thread():  # opened second, ends last
        with one_blas_thread():  # nested in the same thread
            seen["nested"] = blas_threads()
        release.set()
        t.join(10)
    assert seen == {"nested": {1}}
    assert blas_threads() == default_threads


def test_other_threads_can_still_set_limits_afterwards(default_threads):
    """threadpoolctl >= 3.8 lets one thread at a time control OpenBLAS: our block must give that up at its end."""
    with one_blas_thread():
        pass
    seen = []

    def elsewhere():
        with threadpool_limits(1, user_api="blas"):
            seen.append(blas_threads())

    t = threading.Thread(target=elsewhere)
    t.start()
    t.join(10)
    assert seen == [{1}]
    assert blas_threads() == default_threads
