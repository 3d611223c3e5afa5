"""Comparison tables: columns other tools rely on, and a readable text table."""

import csv
import io

import numpy as np
import pytest

import robust_hsv as rh
from robust_hsv.reporting.tables import comparison_rows, format_table, to_csv, to_markdown
from robust_hsv.synthesis import LQRSpec, design_lqr
from robust_hsv.validation import validate

REQUIRED = [
    "design",
    "method",
    "stable_all",
    "min_elastic_damping",
    "robust_margin_lower",
    "robust_margin_upper",
    "gain_margin_db",
    "phase_margin_deg",
    "peak_rate_deg_s",
    "exact_gain_margin_db",
    "exact_phase_margin_deg",
    "structural_margin_lower",
    "structural_margin_upper",
    "structural_limited_by",
]


@pytest.fixture(scope="module")
def rows():
    fam = rh.family(machs=[6], alpha0s=[-1, 3])
    d = design_lqr(fam, LQRSpec(name="lqr_t", design_point=(6, -1)))
    return comparison_rows([validate(d, fam, structural=False)])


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
    assert t.splitlines()[0].startswith("design") and "GM (dB)" in t and "exact GM (dB)" in t
    assert f"lqr_t: {rows[0]['verdict']}" in t
    md = to_markdown(rows)
    assert md.startswith("# Design comparison") and "| lqr_t |" in md


def test_a_new_metric_brings_its_own_column_and_verdict_clause():
    """The metric protocol: one class, no edits elsewhere -- its column reaches the CSV and its finding the verdict."""
    from robust_hsv.validation import Column, Finding, Metric, WARN, default_metrics

    class PeakThetaMetric(Metric):
        name = "peak_theta"
        columns = (Column("peak_theta_deg", "peak theta (deg)", "{:.2f}"),)

        def member(self, ctx):
            return float(np.max(np.abs(ctx.member.sys.A[1])))  # any per-member number

        def summary(self, report):
            return {"peak_theta_deg": max(m.results[self.name] for m in report.members)}

        def findings(self, report):
            return [Finding(self.name, WARN, "a test finding")]

    fam = rh.family(machs=[6], alpha0s=[2])
    d = design_lqr(fam, LQRSpec(name="lqr_p", design_point=(6, 2)))
    r = validate(d, fam, metrics=default_metrics(robust=False) + (PeakThetaMetric(),))
    rows = comparison_rows([r])
    data = list(csv.DictReader(io.StringIO(to_csv(rows))))
    assert "peak_theta_deg" in data[0] and "peak theta (deg)" in format_table(rows)
    assert "a test finding" in r.verdict and r.verdict.startswith("WARN")
