"""Shared fixtures: the repository's plant data, and a writable copy of it for bad-input tests."""

import shutil
from pathlib import Path

import pytest

import robust_hsv as rh

REPO = Path(__file__).resolve().parent.parent
PLANTS = REPO / "plants"
DESIGNS = REPO / "designs"
SEED = REPO.parent / "shared" / "seed" / "000_4a4bf09be904bb75.txt"


def pytest_collection_modifyitems(config, items):
    """With pytest-xdist (``-n``, ``--dist loadgroup``), every test that stands on the session's compare run goes
    to one worker, so that the run is made once; the other tests are shared out. Those tests come first, so
    the longest fixture starts at once while the other workers take the rest."""
    for item in items:
        if "compare_run" in getattr(item, "fixturenames", ()):
            item.add_marker(pytest.mark.xdist_group("compare_run"))
    items.sort(key=lambda item: "compare_run" not in getattr(item, "fixturenames", ()))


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
def ref_family(compare_run):
    """The whole family with every sensor station the reference specs measure (the one compare used)."""
    return compare_run["kept"]["family"]


@pytest.fixture(scope="session")
def ref_designs(compare_run):
    """Every reference design in designs/, synthesized once per test session by the compare run (name -> Design)."""
    return compare_run["kept"]["designs"]


@pytest.fixture(scope="session")
def ref_reports(compare_run):
    """Each reference design validated on the whole family by the compare run (name -> report)."""
    return compare_run["kept"]["reports"]


@pytest.fixture(scope="session")
def compare_run(tmp_path_factory):
    """The main job as the README runs it, once per session, with --update-readme on a copy of the README."""
    import contextlib
    import io

    from robust_hsv.cli import main

    tmp = tmp_path_factory.mktemp("compare")
    readme = tmp / "README.md"
    shutil.copy(REPO / "README.md", readme)
    out, err = io.StringIO(), io.StringIO()
    kept = {}
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        rc = main(["compare", "--out", str(tmp / "report"), "--update-readme", str(readme)], keep=kept)
    return {"rc": rc, "out": out.getvalue(), "err": err.getvalue(), "dir": tmp / "report", "readme": readme,
            "kept": kept}
