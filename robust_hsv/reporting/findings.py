"""Findings as rows: every finding of every design, most binding first, and ``findings.csv``."""

from __future__ import annotations

import csv
import io
import math

from robust_hsv.errors import InputError
from robust_hsv.requirements import FAIL, Finding

__all__ = ["FINDING_FIELDS", "TIE", "binding_order", "findings_rows", "findings_csv"]

#: The columns of ``findings.csv``, in order (the fields of :class:`~robust_hsv.requirements.Finding`).
FINDING_FIELDS = (
    "design",
    "requirement",
    "severity",
    "member",
    "mode",
    "value",
    "limit",
    "units",
    "sense",
    "metric",
    "text",
)


#: Shortfalls that agree to this (a thousandth of the limit) are a tie, kept in the verdict's order: the crossing
#: margin and the exact margin of one edge are the same number by Nyquist, computed two ways, and agree to about
#: this; a tie is not decided by their last digits.
TIE = 1e-3


def binding_order(findings) -> list:
    """The findings, most binding first: FAIL before WARN, then the largest relative shortfall (``Finding.shortfall``)
    first, to :data:`TIE`; findings without a number last; ties keep their order (the verdict's).

    Parameters
    ----------
    findings : iterable of Finding

    Returns
    -------
    list of Finding

    Raises
    ------
    TypeError
        If an item is not a :class:`~robust_hsv.requirements.Finding`.
    """
    fs = list(findings)
    for f in fs:
        if not isinstance(f, Finding):
            raise TypeError(f"binding_order takes Finding records, got {type(f).__name__}: {f!r}")

    def key(f):
        s = f.shortfall
        rank = 0.0 if math.isnan(s) else -s if math.isinf(s) else -round(s / TIE)
        return (f.severity != FAIL, math.isnan(s), rank)

    return sorted(fs, key=key)


def _reports(reports) -> list:
    rs = list(reports)
    for r in rs:
        if not callable(getattr(r, "findings", None)) or not hasattr(r, "design"):
            raise TypeError(f"expected ValidationReports, got {type(r).__name__}")
    return rs


def findings_rows(reports) -> list:
    """One dict per finding of every report (keys :data:`FINDING_FIELDS`), in the reports' order, each report's
    most binding first.

    Parameters
    ----------
    reports : sequence of ValidationReport

    Returns
    -------
    list of dict
        Typed values: ``value`` and ``limit`` floats (nan: no number), ``member`` and ``mode`` str or None.
    """
    return [{k: getattr(f, k) for k in FINDING_FIELDS} for r in _reports(reports) for f in binding_order(r.findings())]


def _cell(v) -> str:
    if v is None:
        return ""
    if isinstance(v, float):
        return repr(v)
    return str(v)


def findings_csv(reports) -> str:
    """``findings.csv``: a header (:data:`FINDING_FIELDS`) and one row per finding of every report.

    Numbers are written unrounded (``repr``), in the row's ``units``; an empty cell is None.

    Raises
    ------
    TypeError
        If an item of ``reports`` is not a ValidationReport.
    InputError
        If two reports carry the same design name (their rows could not be told apart).
    """
    rs = _reports(reports)
    names = [r.design.name for r in rs]
    twice = sorted({n for n in names if names.count(n) > 1})
    if twice:
        raise InputError(f"findings_csv: design name(s) {twice} given more than once; give each design once")
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(FINDING_FIELDS)
    for row in findings_rows(rs):
        w.writerow([_cell(row[k]) for k in FINDING_FIELDS])
    return buf.getvalue()
