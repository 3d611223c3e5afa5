"""``robust.csv``: every robust stability margin interval of a run as data, one row per design, set and Mach.

The comparison table holds one number per margin column (the binding Mach number's); an engineer acting on a
margin needs the rest: both ends of the interval at each Mach number, how the lower end was proven, where the
mu bound peaks (rad/s and Hz), the mode that limits it, and the destabilizing perturbation found, with every
parameter's value (in units of its k = 1 range: |delta_i| <= k is the set scaled by k).
"""

from __future__ import annotations

import csv
import io
import math

from robust_hsv.analysis.branch_bound import ProofResult
from robust_hsv.errors import InputError
from robust_hsv.reporting.findings import _cell, _reports  # the same cells and input check as findings.csv

__all__ = ["INTERVAL_FIELDS", "interval_rows", "intervals_csv"]

#: The fixed columns of ``robust.csv``; one ``delta_<parameter>`` column per parameter of any set follows them.
INTERVAL_FIELDS = (
    "design",
    "set",
    "mach",
    "k_lower",
    "k_upper",
    "requirement",
    "decided",
    "lower_proven_by",
    "branch_and_bound",
    "certified",
    "critical_freq_rad_s",
    "critical_freq_hz",
    "limiting_mode",
    "found_by",
)


def interval_rows(reports) -> list:
    """One dict per (design, set, Mach): the fixed fields and ``delta_<name>`` for each parameter of the set.

    ``set`` is 'alpha0' (the alpha0 spread alone) or 'structural' (every elastic mode's frequency and damping
    with the alpha0 spread); ``requirement`` the k the Requirements ask of that set, ``lower_proven_by`` how the
    lower end was proven (the exact one-parameter margin, the mu bound certified over frequency, or
    branch-and-bound on the box), ``branch_and_bound`` what branch-and-bound came to where it ran, ``decided``
    whether the interval decides the requirement (:meth:`~robust_hsv.analysis.robust_margin.RobustMargin.decided`).
    The critical frequency is where the mu bound peaks above 1 / upper, else where the root crosses at the
    destabilizing delta (:class:`~robust_hsv.analysis.robust_margin.RobustMargin`; NaN for the exact
    one-parameter margin, which has no mu bound).
    """
    rows = []
    for r in _reports(reports):
        res = r.results.get("robust")
        if res is None:
            continue
        req = r.requirements
        for which, table, need in (
            ("alpha0", res.alpha0, req.robust_margin),
            ("structural", res.structural, req.structural_margin),
        ):
            for mach in sorted(table):
                rm = table[mach]
                w = float(rm.peak_freq_rad_s)
                lim = res.limiting.get(mach) if which == "structural" else None
                row = {
                    "design": r.design.name,
                    "set": which,
                    "mach": float(mach),
                    "k_lower": float(rm.lower),
                    "k_upper": float(rm.upper),
                    "requirement": float(need),
                    "decided": bool(rm.decided(need)),
                    "lower_proven_by": "branch-and-bound" if rm.proof is ProofResult.PROVEN else rm.method.value,
                    "branch_and_bound": None if rm.proof is None else rm.proof.value,
                    "certified": bool(rm.certified),
                    "critical_freq_rad_s": w,
                    "critical_freq_hz": w / (2 * math.pi),
                    "limiting_mode": None if lim is None else lim.label,
                    "found_by": rm.found_by or None,
                }
                if rm.delta is not None:
                    for name, v in zip(rm.params, rm.delta):
                        row[f"delta_{name}"] = float(v)
                rows.append(row)
    return rows


def intervals_csv(reports) -> str:
    """``robust.csv``: a header (:data:`INTERVAL_FIELDS`, then ``delta_<name>`` for every parameter met, in the
    order met) and one row per :func:`interval_rows` row; numbers unrounded (``repr``), an empty cell where a
    set has no such parameter or no destabilizing delta was found.

    Raises
    ------
    TypeError
        If an item of ``reports`` is not a ValidationReport.
    InputError
        If two reports carry the same design name.
    """
    rs = _reports(reports)
    names = [r.design.name for r in rs]
    twice = sorted({n for n in names if names.count(n) > 1})
    if twice:
        raise InputError(f"intervals_csv: design name(s) {twice} given more than once; give each design once")
    rows = interval_rows(rs)
    deltas = list(dict.fromkeys(k for row in rows for k in row if k.startswith("delta_")))
    fields = list(INTERVAL_FIELDS) + deltas
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(fields)
    for row in rows:
        w.writerow([_cell(row.get(k)) for k in fields])
    return buf.getvalue()
