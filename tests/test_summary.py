"""The summary compare prints: one row per design read from its report, a table in 120 columns, the binding
findings under it; every finding with verbose."""

import math
import re

import pytest

from robust_hsv.reporting.findings import TIE
from robust_hsv.reporting.summary import (
    SUMMARY_KEYS,
    format_summary,
    legend,
    short_finding,
    rank_rows,
    short_legend,
    summary_rows,
)
from robust_hsv.requirements import Requirements


@pytest.fixture(scope="module")
def reports(reference_run):
    return [reference_run["reports"][s.name] for s in reference_run["specs"]]


@pytest.fixture(scope="module")
def rows(reports):
    return summary_rows(reports)


def test_a_row_holds_the_reports_own_worst_cases(reports, rows):
    """Each value is the worst over the members as the members' own results give it (the exact margins from the
    eigenvalue edges, the damping from the modes, k from the robust margins), unrounded."""
    assert [r["design"] for r in rows] == [rep.design.name for rep in reports]
    for rep, row in zip(reports, rows):
        assert tuple(row) == SUMMARY_KEYS
        stable = [m for m in rep.members if m.stable]
        assert row["exact_gain_rise_db"] == min(abs(m.margins.exact.gain_up.value) for m in stable)
        assert row["exact_gain_reduction_db"] == min(abs(m.margins.exact.gain_down.value) for m in stable)
        assert row["exact_phase_margin_deg"] == min(abs(m.margins.exact.phase.value) for m in stable)
        assert row["delay_margin_ms"] == pytest.approx(1000 * min(m.margins.delay_margin_s for m in stable), rel=1e-15)
        cl = [e.cl_damping for m in rep.members for e in m.results["modes"].elastic]
        ol = [e.ol_damping for m in rep.members for e in m.results["modes"].elastic]
        assert row["min_elastic_damping_pct"] == pytest.approx(100 * min(cl), rel=1e-15)
        assert row["ol_min_elastic_damping_pct"] == pytest.approx(100 * min(ol), rel=1e-15)
        assert row["k_alpha0_lower"] == min(r.lower for r in rep.robust.values())
        assert row["k_structural"] == (
            min(r.lower for r in rep.structural.values()),
            min(r.upper for r in rep.structural.values()),
        )
        assert row["verdict"] == rep.judgement.level.value
        assert sorted(row["findings"], key=repr) == sorted(rep.findings(), key=repr)
        assert row["binding"] == (row["findings"][0].requirement if row["findings"] else None)


def test_the_binding_finding_is_the_largest_shortfall(rows):
    """Most binding first: a FAIL before any WARN, then the largest relative shortfall past the limit (shortfalls
    equal to TIE in the verdict's order)."""
    for row in rows:
        fs = row["findings"]
        keys = [(f.severity != "fail", -round(f.shortfall / TIE)) for f in fs if not math.isnan(f.shortfall)]
        assert keys == sorted(keys), row["design"]
        assert all(f.shortfall <= fs[0].shortfall + TIE for f in fs), row["design"]


def test_the_summary_fits_in_120_columns_with_three_lines_a_design(rows):
    """The reference run's summary: one table within 120 columns, then per design its most binding findings,
    at most three short lines, in binding order, the last one saying how many more there are."""
    lines = format_summary(rows).splitlines()
    assert max(len(ln) for ln in lines) <= 120, max(lines, key=len)
    blank = lines.index("")
    table, under = lines[3:blank], lines[blank + 1 :]  # header, units and rule come first
    ranked = rank_rows(rows)  # the table shows the designs ranked
    assert [re.split(r"\s{2,}", ln.strip())[:3] for ln in table] == [
        [r["design"], r["feeds_back"], r["verdict"]] for r in ranked
    ]
    groups = {}
    for ln in under:
        if not ln.startswith(" "):
            name = ln.split(" ", 1)[0]
            groups[name] = []
        groups[name].append(ln)
    assert list(groups) == [r["design"] for r in ranked]
    for row in rows:
        got, fs = groups[row["design"]], row["findings"]
        assert len(got) == max(1, min(3, len(fs)))
        for ln, f in zip(got, fs):
            assert short_finding(f)[:50] in ln  # a line is clipped to the width: its start is the finding's
        if len(fs) > 3:
            assert got[-1].endswith(f"; {len(fs) - 3} more")


def test_verbose_prints_every_finding_in_full(rows):
    text = format_summary(rows, verbose=True)
    for row in rows:
        assert f"{row['design']}: {row['verdict']}, {len(row['findings'])} finding" in text
        for f in row["findings"]:
            assert f"[{f.requirement}] {f.text}" in text
    assert len(format_summary(rows, verbose=False)) < len(text)


def test_the_legend_follows_the_requirements():
    """The thresholds in the legend are the Requirements' fields: changing one changes the text."""
    base, other = legend(), legend(Requirements(exact_gain_margin_db=4.5, elastic_phase_margin_deg=55.0))
    assert "required >= 6 dB" in base and "required >= 4.5 dB" in other and "4.5" not in base
    assert ">= 60 deg" in base and ">= 55 deg" in other


def test_the_terminal_legend_is_three_lines_with_the_requirements_thresholds():
    """Under compare's table: k a0, k struct (what each end is, the set, the threshold) and the '*', in three
    lines of at most 120 characters; its numbers are the Requirements' fields."""
    base = short_legend()
    other = short_legend(Requirements(robust_margin=1.1, structural_margin=1.4, structural_frequency_pct=5.0))
    assert len(base.splitlines()) == 3 and all(len(ln) <= 120 for ln in base.splitlines())
    assert "needs >= 1)" in base and "lower end needs >= 1.2" in base and "+-10 %" in base
    assert "needs >= 1.1)" in other and "lower end needs >= 1.4" in other and "+-5 %" in other
    assert "proven lower, destabilizing upper" in base and "*" in base


def _row(name, verdict, k_struct=(float("nan"), float("nan")), k_a0=float("nan"), findings=(), feeds="sensors"):
    return {
        "design": name,
        "verdict": verdict,
        "feeds_back": feeds,
        "k_structural": k_struct,
        "k_alpha0_lower": k_a0,
        "findings": tuple(findings),
    }


def test_designs_are_ranked_pass_first_by_margin_then_by_shortfall():
    """PASS first by the proven structural margin (then alpha0), then WARN by the binding finding's relative
    shortfall (nearest to passing first), FAIL last; the recommendation is the first PASS on sensors."""
    from robust_hsv.reporting.summary import rank_rows, recommendation
    from robust_hsv.requirements import FAIL, WARN, Finding

    def miss(value, limit=1.2):
        return Finding("robust", WARN, "short", requirement="robust_structural", value=value, limit=limit)

    rows = [
        _row("a_warn_far", "WARN", findings=[miss(0.4)]),
        _row("b_pass_low", "PASS", (1.26, 1.28), 2.5),
        _row("c_fail", "FAIL", findings=[Finding("stability", FAIL, "unstable", requirement="stability")]),
        _row("d_warn_near", "WARN", findings=[miss(1.1)]),
        _row("e_pass_high_states", "PASS", (1.49, 1.60), 2.6, feeds="states (ideal)"),
        _row("f_pass_high", "PASS", (1.45, 1.50), 2.6),
    ]
    ranked = [r["design"] for r in rank_rows(rows)]
    assert ranked == ["e_pass_high_states", "f_pass_high", "b_pass_low", "d_warn_near", "a_warn_far", "c_fail"]
    line = recommendation(rows)
    assert line.startswith("Recommended: f_pass_high (PASS on sensors, k struct [1.45, 1.50]")
    assert "e_pass_high_states, ranked above it, feeds back states" in line
    nearest = recommendation([r for r in rows if r["verdict"] != "PASS"])
    assert nearest.startswith("No design passes. Nearest: d_warn_near (WARN; binding robust_structural: 1.1")


def test_the_reference_summary_recommends_a_passing_sensor_design(reference_run):
    """On the reference designs: rows ranked (every PASS above every WARN), and the recommended design passes
    and feeds back sensors."""
    from robust_hsv.reporting.summary import rank_rows, recommendation

    rows = summary_rows([reference_run["reports"][s.name] for s in reference_run["specs"]])
    levels = [r["verdict"] for r in rank_rows(rows)]
    assert levels == sorted(levels, key=["PASS", "WARN", "FAIL"].index)
    name = recommendation(rows).split("Recommended: ")[1].split(" ")[0]
    best = next(r for r in rows if r["design"] == name)
    assert best["verdict"] == "PASS" and best["feeds_back"] == "sensors"
