"""The run cache (robust_hsv.reporting.cache): a stored job is the computed one, and every input is in its key.

What is cached is a design job's design and report (synthesis and validation); a hit must give the same
tables, findings and controller as computing it, and any change to the spec, the families, the robust flag,
the code or the environment must miss.
"""

import dataclasses
import os
import subprocess
import sys

import numpy as np
import pytest

import robust_hsv as rh
import robust_hsv.reporting.cache as cache_mod
from robust_hsv.reporting.cache import RunCache, default_cache, job_key, tree_fingerprint
from robust_hsv.reporting.runs import design_job, run_designs
from robust_hsv.reporting.findings import findings_csv
from robust_hsv.reporting.tables import comparison_rows, to_csv


@pytest.fixture(scope="module")
def small():
    return rh.family(machs=[10], alpha0s=[-1, 2])


def spec(q=100.0):
    return rh.LQRSpec(name="lqr_cache", design_point=(10, 2), Q={"theta": q, "thetadot": 1})


def test_a_stored_job_is_the_computed_one(small, tmp_path):
    c = RunCache(tmp_path / "c")
    a = design_job(spec(), small, small, robust=True, cache=c)
    assert not a.cached and len(list((tmp_path / "c").glob("*.pkl"))) == 1
    b = design_job(spec(), small, small, robust=True, cache=c)
    fresh = design_job(spec(), small, small, robust=True)  # no cache: computed again
    assert b.cached and not fresh.cached
    assert [t["stage"] for t in b.timings] == ["cache"]
    for x in (b, fresh):
        assert to_csv(comparison_rows([x.report])) == to_csv(comparison_rows([a.report]))  # NaN != NaN
        assert findings_csv([x.report]) == findings_csv([a.report])
        assert x.report.verdict == a.report.verdict
        assert np.array_equal(x.design.controller.D, a.design.controller.D)
        assert x.report.structural.keys() == a.report.structural.keys()
        for mach, rm in a.report.structural.items():
            assert (x.report.structural[mach].lower, x.report.structural[mach].upper) == (rm.lower, rm.upper)


def test_every_input_is_in_the_key(small, monkeypatch):
    k = job_key(spec(), small, small, robust=True)
    # the same inputs built again: the same key
    assert job_key(spec(), rh.family(machs=[10], alpha0s=[-1, 2]), small, robust=True) == k
    others = {
        "spec": job_key(spec(q=100.0 + 1e-9), small, small, robust=True),
        "spec name": job_key(dataclasses.replace(spec(), name="other"), small, small, robust=True),
        "robust flag": job_key(spec(), small, small, robust=False),
        "judged on": job_key(spec(), small, rh.family(machs=[10], alpha0s=[2]), robust=True),
        "stations": job_key(
            spec(), small, rh.family(machs=[10], alpha0s=[-1, 2], sensor_stations=[690.0]), robust=True
        ),
    }
    monkeypatch.setattr(cache_mod, "code_fingerprint", lambda: "another version of the code")
    others["code"] = job_key(spec(), small, small, robust=True)
    assert k not in others.values() and len(set(others.values())) == len(others), others


def test_the_key_does_not_follow_the_hash_seed_or_what_else_is_loaded(small):
    """Dictionaries and sets are put in a canonical order: another process with another hash seed gives the
    same key (a key that moved with PYTHONHASHSEED would miss on every run). So does a process that has loaded
    cvxpy first, whose SCS brings an OpenBLAS of its own (the key names the BLAS numpy, scipy and slycot use,
    not every one loaded: a compare worker and a test process load different sets)."""
    code = (
        "import sys; sys.argv[1] == 'cvxpy' and __import__('cvxpy'); "
        "import robust_hsv as rh; from robust_hsv.reporting.cache import job_key; "
        "f = rh.family(machs=[10], alpha0s=[-1, 2]); "
        "s = rh.LQRSpec(name='lqr_cache', design_point=(10, 2), Q={'theta': 100.0, 'thetadot': 1}); "
        "print(job_key(s, f, f, robust=True))"
    )
    keys = set()
    for seed, first in (("1", "nothing"), ("2", "cvxpy")):
        r = subprocess.run(
            [sys.executable, "-c", code, first],
            capture_output=True,
            text=True,
            env={**os.environ, "PYTHONHASHSEED": seed},
            check=True,
        )
        keys.add(r.stdout.strip())
    assert keys == {job_key(spec(), small, small, robust=True)}


def test_the_code_fingerprint_follows_every_file(tmp_path):
    pkg = tmp_path / "pkg"
    (pkg / "sub").mkdir(parents=True)
    (pkg / "a.py").write_text("x = 1\n")
    (pkg / "sub" / "t.html").write_text("<p>")
    h = tree_fingerprint(pkg)
    (pkg / "__pycache__").mkdir()
    (pkg / "__pycache__" / "a.cpython-312.pyc").write_bytes(b"\0")
    assert tree_fingerprint(pkg) == h  # compiled bytecode is not code that changed
    (pkg / "sub" / "t.html").write_text("<p> ")
    assert tree_fingerprint(pkg) != h
    assert tree_fingerprint(pkg, extra="numpy 2") != tree_fingerprint(pkg, extra="numpy 3")


def test_a_damaged_entry_is_computed_again_and_replaced(small, tmp_path):
    c = RunCache(tmp_path)
    key = job_key(spec(), small, small, robust=False)
    path = tmp_path / f"{key}.pkl"
    path.write_bytes(b"\x80\x05 not a whole pickle")
    r = design_job(spec(), small, small, robust=False, cache=c)
    assert not r.cached and r.report is not None
    assert c.load(key)["report"].verdict == r.report.verdict  # replaced by a whole entry
    path.write_bytes(path.read_bytes()[:100])  # truncated
    assert c.load(key) is None


def test_a_failed_design_is_not_stored(small, tmp_path):
    """A failure may be a time limit that another run would not hit: it is computed every time."""
    c = RunCache(tmp_path)
    bad = rh.LMISpec(name="lmi_nothing", region=rh.PoleRegion(decay_rate=0.3), max_gain=0.5)  # infeasible
    r = design_job(bad, small, small, robust=False, cache=c)
    assert not r.design.ok and not list(tmp_path.glob("*.pkl"))


def test_the_folder_keeps_its_newest_entries(small, tmp_path, monkeypatch):
    monkeypatch.setattr(cache_mod, "MAX_ENTRIES", 2)
    c = RunCache(tmp_path)
    for q in (10.0, 20.0, 30.0):
        c.store(job_key(spec(q), small, small, robust=False), {"q": q})
        os.utime(max(tmp_path.glob("*.pkl"), key=lambda p: p.stat().st_mtime_ns))
    assert len(list(tmp_path.glob("*.pkl"))) == 2
    assert c.load(job_key(spec(30.0), small, small, robust=False)) == {"q": 30.0}


def test_the_environment_chooses_the_folder_or_turns_it_off(tmp_path, monkeypatch):
    monkeypatch.setenv("ROBUST_HSV_CACHE_DIR", str(tmp_path / "here"))
    assert default_cache().folder == tmp_path / "here"
    for off in ("off", "0", "FALSE", "no"):
        monkeypatch.setenv("ROBUST_HSV_CACHE", off)
        assert default_cache() is None
    monkeypatch.delenv("ROBUST_HSV_CACHE")
    monkeypatch.delenv("ROBUST_HSV_CACHE_DIR")
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert default_cache().folder == tmp_path / "xdg" / "robust-hsv" / "runs"
    f = tmp_path / "file"
    f.write_text("x")
    monkeypatch.setenv("ROBUST_HSV_CACHE_DIR", str(f))
    with pytest.raises(ValueError, match=f"run cache {f}: is a file, not a folder"):
        default_cache()


def test_run_designs_reads_the_cache_on_any_executor(small, tmp_path):
    import concurrent.futures as cf

    c = RunCache(tmp_path)
    specs = [spec(q) for q in (30.0, 300.0)]
    specs = [dataclasses.replace(s, name=f"lqr_q{int(s.Q['theta'])}") for s in specs]
    first = run_designs(specs, small, robust=False, cache=c)
    seen = []
    with cf.ThreadPoolExecutor(2) as ex:
        again = run_designs(specs, small, robust=False, executor=ex, cache=c, progress=seen.append)
    assert [r.cached for r in first] == [False, False] and [r.cached for r in again] == [True, True]
    assert all("from the run cache" in s for s in seen)
    assert [r.report.summary() for r in first] == [r.report.summary() for r in again]


def test_a_hit_writes_the_figures_the_job_drew(small, tmp_path, monkeypatch):
    """A job stored without figures (a --no-figures run) gains them the first time they are asked for; after
    that a hit writes the very bytes the job drew, without drawing."""
    import robust_hsv.reporting.runs as runs_mod

    c = RunCache(tmp_path / "c")
    design_job(spec(), small, small, robust=False, cache=c)  # no figures
    drawn = design_job(spec(), small, small, robust=False, cache=c, figures_dir=tmp_path / "a")
    assert drawn.cached and sorted(drawn.figures) == [
        "loop_lqr_cache.png",
        "poles_lqr_cache.png",
        "response_lqr_cache.png",
    ]
    calls = []
    original = runs_mod.design_figures
    monkeypatch.setattr(runs_mod, "design_figures", lambda *a, **k: calls.append(a) or original(*a, **k))
    again = design_job(spec(), small, small, robust=False, cache=c, figures_dir=tmp_path / "b")
    assert again.cached and not calls and again.figures == drawn.figures
    for n in drawn.figures:
        assert (tmp_path / "a" / n).read_bytes() == (tmp_path / "b" / n).read_bytes()


def test_every_file_of_the_plant_data_is_in_the_key(data_copy):
    """The turbulence data (turbulence.toml) is read by the validation but is not part of the plant tables'
    data identity: changing it must miss too."""
    before = rh.family(machs=[10], alpha0s=[-1, 2], data=data_copy)
    k = job_key(spec(), before, before, robust=False)
    t = data_copy / "turbulence.toml"
    t.write_text(t.read_text() + "\n# edited\n")
    after = rh.family(machs=[10], alpha0s=[-1, 2], data=data_copy)
    assert job_key(spec(), after, after, robust=False) != k


def test_figures_drawn_with_other_matplotlib_settings_are_drawn_again(small, tmp_path, monkeypatch):
    import matplotlib

    import robust_hsv.reporting.runs as runs_mod

    c = RunCache(tmp_path / "c")
    design_job(spec(), small, small, robust=False, cache=c, figures_dir=tmp_path / "a")
    calls = []
    original = runs_mod.design_figures
    monkeypatch.setattr(runs_mod, "design_figures", lambda *a, **k: calls.append(a) or original(*a, **k))
    with matplotlib.rc_context({"lines.linewidth": 3.0}):  # a matplotlibrc or a style would do the same
        r = design_job(spec(), small, small, robust=False, cache=c, figures_dir=tmp_path / "b")
    assert r.cached and len(calls) == 1


def test_what_the_key_cannot_name_is_not_cached(small, monkeypatch):
    """Insertion order is part of a spec's tables; a plain list of members (no data folder), a designer from
    outside the package and package files changed since import give no key."""
    from robust_hsv.synthesis.registry import register_method, unregister_method

    k = job_key(spec(), small, small, robust=False)
    swapped = rh.LQRSpec(name="lqr_cache", design_point=(10, 2), Q={"thetadot": 1, "theta": 100.0})
    assert job_key(swapped, small, small, robust=False) not in (None, k)
    assert job_key(spec(), list(small), small, robust=False) is None

    @dataclasses.dataclass(frozen=True)
    class OwnSpec:
        name: str = "own"

    register_method("own_cache_test", OwnSpec, lambda members, s: None)
    try:
        assert job_key(OwnSpec(), small, small, robust=False) is None
    finally:
        unregister_method("own_cache_test")
    monkeypatch.setattr(cache_mod, "_STAT_AT_IMPORT", ())  # as if a package file changed since import
    assert job_key(spec(), small, small, robust=False) is None


def test_a_result_a_time_limit_shaped_is_not_stored():
    from types import SimpleNamespace

    from robust_hsv.reporting.cache import storable

    ok = lambda diag: SimpleNamespace(ok=True, diagnostics=diag)  # noqa: E731
    assert storable(ok({"gamma": 1.2, "gamma_verified": 1.2, "solver_status": "optimal"}))
    assert not storable(ok({"gamma_verified": None, "norm_check": "timed out after 30 s"}))
    assert not storable(ok({"mach_10": {"hinf": [{"norm_check": "crashed"}]}}))
    assert not storable(ok({"solver_status_backoff": "user_limit"}))
    assert not storable(SimpleNamespace(ok=False, diagnostics={}))


def test_no_home_folder_is_no_cache(monkeypatch):
    """A container's arbitrary uid may have no HOME and no passwd entry: Path.home() raises; compare runs
    without a cache rather than stopping."""
    from pathlib import Path

    for var in ("ROBUST_HSV_CACHE", "ROBUST_HSV_CACHE_DIR", "XDG_CACHE_HOME"):
        monkeypatch.delenv(var, raising=False)

    def no_home():
        raise RuntimeError("Could not determine home directory.")

    monkeypatch.setattr(Path, "home", staticmethod(no_home))
    assert default_cache() is None
