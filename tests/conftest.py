"""Shared fixtures: the repository's plant data, and a writable copy of it for bad-input tests."""

import shutil
from pathlib import Path

import pytest

import robust_hsv as rh

REPO = Path(__file__).resolve().parent.parent
PLANTS = REPO / "plants"
SEED = REPO.parent / "shared" / "seed" / "000_4a4bf09be904bb75.txt"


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
