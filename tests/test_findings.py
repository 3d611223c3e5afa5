"""Findings as records: each names its requirement, design, member, mode, number and limit; findings.csv holds
them one a row; the verdict is made from them."""

import csv
import io
import math

import pytest

from robust_hsv.reporting.findings import FINDING_FIELDS, binding_order, findings_csv
from robust_hsv.reporting.summary import requirement_texts
from robust_hsv.requirements import FAIL, WARN, Finding, Verdict


@pytest.fixture(scope="module")
def reports(reference_run):
    return [reference_run["reports"][s.name] for s in reference_run["specs"]]


def test_every_reference_finding_is_a_miss_by_its_own_numbers(reports):
    """A finding's value is past its limit in its sense (the record says what the text says), its requirement is
    one the legend explains, and it names its design; member names are the family's."""
    for rep in reports:
        names = {m.name for m in rep.members}
        for f in rep.findings():
            assert f.design == rep.design.name
            assert f.requirement in requirement_texts(), f
            assert f.member is None or f.member in names, f
            assert math.isfinite(f.value) and math.isfinite(f.limit), f
            assert f.shortfall > 0, f  # value < limit for '>=', value > limit for '<='
            assert f.severity in (WARN, FAIL)


def test_the_verdict_is_made_from_the_records(reports):
    for rep in reports:
        fs = rep.findings()
        v = Verdict.of(fs, rep.judgement.passed_checks)  # what a PASS passed is listed, not found
        assert rep.judgement == v and rep.verdict == str(v)
        assert rep.verdict.endswith("; ".join(f.text for f in fs) if fs else ", ".join(v.passed_checks))


def test_findings_csv_holds_every_finding_of_every_design_once(reports):
    rows = list(csv.DictReader(io.StringIO(findings_csv(reports))))
    assert tuple(rows[0]) == FINDING_FIELDS
    want = [f for rep in reports for f in binding_order(rep.findings())]
    assert len(rows) == len(want)
    for row, f in zip(rows, want):
        assert row["design"] == f.design and row["requirement"] == f.requirement and row["text"] == f.text
        assert row["member"] == (f.member or "") and row["mode"] == (f.mode or "") and row["units"] == f.units
        assert float(row["value"]) == f.value and float(row["limit"]) == f.limit  # written unrounded
        assert row["severity"] == f.severity and row["sense"] == f.sense and row["metric"] == f.metric


def test_binding_order_and_shortfall():
    """Hand cases: FAIL first, then the larger relative shortfall; a finding without a number last."""
    gm = Finding("margins", WARN, "gm", requirement="gain_margin", value=3.0, limit=6.0, units="dB")
    peak = Finding(
        "margins", WARN, "peak", requirement="elastic_stabilization", value=-2.0, limit=-8.0, units="dB", sense="<="
    )
    bare = Finding("x", WARN, "no number")
    unstable = Finding("modes", FAIL, "unstable", requirement="stability", value=0.1, limit=0.0, sense="<=")
    assert gm.shortfall == 0.5 and peak.shortfall == 0.75 and math.isnan(bare.shortfall)
    assert unstable.shortfall == math.inf
    assert binding_order([bare, gm, peak, unstable]) == [unstable, peak, gm, bare]
    # one edge computed two ways (crossings and eigenvalues) agrees to its last digits: a tie, in the given order
    exact = Finding("margins", WARN, "exact", requirement="exact_phase", value=3.0 - 1e-6, limit=6.0, units="dB")
    assert exact.shortfall > gm.shortfall and binding_order([gm, exact]) == [gm, exact]
    assert bare.requirement == "x"  # a finding without its own id is named by its metric
