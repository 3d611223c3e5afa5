"""Comparison tables: columns other tools rely on, and a readable text table."""

import csv
import io

import pytest

import robust_hsv as rh
from robust_hsv.report import comparison_rows, format_table, to_csv, to_markdown
from robust_hsv.synthesis import LQRSpec, design_lqr
from robust_hsv.validation import validate

REQUIRED = ["design", "method", "stable_all", "min_elastic_damping", "robust_margin_lower", "robust_margin_upper",
            "gain_margin_db", "phase_margin_deg", "peak_rate_deg_s"]


@pytest.fixture(scope="module")
def rows():
    fam = rh.family(machs=[6], alpha0s=[-1, 3])
    d = design_lqr(fam, LQRSpec(name="lqr_t", design_point=(6, -1)))
    return comparison_rows([validate(d, fam)])


def test_csv_has_the_required_columns(rows):
    data = list(csv.DictReader(io.StringIO(to_csv(rows))))
    assert len(data) == 1
    for c in REQUIRED:
        assert c in data[0]
    assert data[0]["design"] == "lqr_t" and data[0]["stable_all"] == "True"
    assert float(data[0]["min_elastic_damping"]) == pytest.approx(rows[0]["min_elastic_damping"])
    assert float(data[0]["robust_margin_lower"]) <= float(data[0]["robust_margin_upper"])


def test_text_and_markdown(rows):
    t = format_table(rows)
    assert t.splitlines()[0].startswith("design") and "GM (dB)" in t and "lqr_t: PASS" in t
    md = to_markdown(rows)
    assert md.startswith("# Design comparison") and "| lqr_t |" in md
