"""The summary of a comparison: one row per design with the numbers read first, and its most binding findings.

``robust-hsv compare`` prints :func:`format_summary` of :func:`summary_rows`; the README's results block is
:func:`summary_markdown` with its :func:`legend` (the thresholds read from :class:`Requirements` and
:class:`Limits`). The full comparison (every column) stays in ``comparison.csv`` and ``comparison.md``.
"""

from __future__ import annotations

import math
import textwrap

from robust_hsv.errors import InputError
from robust_hsv.reporting.findings import binding_order
from robust_hsv.requirements import Limits, Requirements

__all__ = [
    "SUMMARY_KEYS",
    "SUMMARY_COLUMNS",
    "summary_rows",
    "format_summary",
    "short_finding",
    "summary_markdown",
    "requirement_texts",
    "legend",
    "short_legend",
    "rank_rows",
    "recommendation",
]

_NAN = float("nan")

#: The keys of a summary row, in order (see :func:`summary_rows`).
SUMMARY_KEYS = (
    "design",
    "feeds_back",
    "verdict",
    "exact_gain_rise_db",
    "exact_gain_reduction_db",
    "exact_phase_margin_deg",
    "min_elastic_damping_pct",
    "ol_min_elastic_damping_pct",
    "delay_margin_ms",
    "k_alpha0_lower",
    "k_structural",
    "binding",
    "findings",
    "notes",
)


def summary_rows(reports) -> list:
    """One dict per design (keys :data:`SUMMARY_KEYS`), worst case over its members, read from its report.

    Parameters
    ----------
    reports : sequence of ValidationReport

    Returns
    -------
    list of dict
        In the reports' order (:func:`rank_rows` ranks them). ``design`` (str), ``feeds_back`` (str: 'sensors' or
        'states (ideal)'), ``verdict`` (str: the
        :class:`~robust_hsv.requirements.Level` value, 'PASS', 'WARN' or 'FAIL'); the exact margins
        ``exact_gain_rise_db``, ``exact_gain_reduction_db`` (dB, both positive) and ``exact_phase_margin_deg``;
        ``min_elastic_damping_pct`` against ``ol_min_elastic_damping_pct`` (the open loop's least, %);
        ``delay_margin_ms``; ``k_alpha0_lower`` (the proven lower end of the robust margin over the alpha0
        spread); ``k_structural`` ((lower, upper) of the structural-mode robust margin); ``binding`` (the
        requirement id of the most binding finding, None when there is none); ``findings`` (every
        :class:`~robust_hsv.requirements.Finding`, most binding first) and ``notes`` (list of str).
        Floats are unrounded; nan where a metric was not run.

    Raises
    ------
    TypeError
        If an item is not a ValidationReport.

    Examples
    --------
    >>> import robust_hsv as rh
    >>> from robust_hsv.reporting.summary import summary_rows
    >>> fam = rh.family(machs=[6], alpha0s=[2])
    >>> d = rh.design_lqr(fam, rh.LQRSpec(design_point=(6, 2), Q={"theta": 100, "thetadot": 1}))
    >>> row = summary_rows([rh.validate(d, fam, robust=False)])[0]
    >>> row["verdict"]
    'WARN'
    """
    rows = []
    for r in reports:
        if not callable(getattr(r, "summary", None)) or not hasattr(r, "judgement"):
            raise TypeError(f"summary_rows takes ValidationReports, got {type(r).__name__}")
        s = r.summary()
        ranked = tuple(binding_order(r.judgement.findings))
        rows.append(
            {
                "design": r.design.name,
                "feeds_back": r.design.feeds_back,
                "verdict": r.judgement.level.value,
                "exact_gain_rise_db": r.worst_margin("exact_gain_rise_db"),
                "exact_gain_reduction_db": r.worst_margin("exact_gain_reduction_db"),
                "exact_phase_margin_deg": s.get("exact_phase_margin_deg", _NAN),
                "min_elastic_damping_pct": s.get("min_elastic_damping", _NAN),
                "ol_min_elastic_damping_pct": s.get("ol_min_elastic_damping", _NAN),
                "delay_margin_ms": 1000.0 * s.get("delay_margin_s", _NAN),
                "k_alpha0_lower": s.get("robust_margin_lower", _NAN),
                "k_structural": (s.get("structural_margin_lower", _NAN), s.get("structural_margin_upper", _NAN)),
                "binding": ranked[0].requirement if ranked else None,
                "findings": ranked,
                "notes": list(r.notes),
            }
        )
    return rows


def rank_rows(rows) -> list:
    """``rows`` (:func:`summary_rows`) ranked: PASS first by the proven structural margin (then the alpha0 one,
    largest first, not computed last), then WARN and FAIL, each by its binding finding's relative shortfall
    (the nearest to passing first); ties by name. :func:`format_summary`, :func:`summary_markdown` and
    :func:`recommendation` show rows in this order."""
    return sorted(rows, key=_rank_key)


_LEVEL_ORDER = {"PASS": 0, "WARN": 1, "FAIL": 2}


def _rank_key(row):
    """PASS first, by the proven structural margin then the alpha0 one (largest first, not computed last); then
    WARN and FAIL, each by its binding finding's relative shortfall (the nearest to passing first); ties by name."""
    level = _LEVEL_ORDER.get(row["verdict"], 3)
    if level == 0:
        neg = [-x if not math.isnan(x) else math.inf for x in (row["k_structural"][0], row["k_alpha0_lower"])]
        return (level, *neg, row["design"])
    f = row["findings"][0] if row["findings"] else None
    short = f.shortfall if f is not None and not math.isnan(f.shortfall) else math.inf
    return (level, short, 0.0, row["design"])


def recommendation(rows, width: int | None = None) -> str:
    """One sentence naming the design to take from ranked ``rows`` (:func:`summary_rows`) and why: the first PASS
    that feeds back sensors (implementable), saying so where an idealized (states) design ranks above it; with
    no PASS, the nearest to passing and what binds it. With ``width``, wrapped to lines of at most that many
    characters (the terminal's); else one line (Markdown's)."""
    text = _recommendation(rank_rows(rows))
    return text if width is None else textwrap.fill(text, width, subsequent_indent="  ", break_on_hyphens=False)


def _recommendation(rows) -> str:
    if not rows:
        return "No design to recommend: none was judged."
    passing = [r for r in rows if r["verdict"] == "PASS"]
    if passing:
        flown = [r for r in passing if r["feeds_back"] == "sensors"]
        if not flown:
            return (
                f"Recommended: none implementable. {passing[0]['design']} passes but feeds back plant states no "
                "sensor measures (idealized)."
            )
        best = flown[0]
        lo, up = best["k_structural"]
        if best is not passing[0]:
            why = f"the first passing design on sensors: {passing[0]['design']}, ranked above it, feeds back states"
        elif math.isnan(lo):
            why = "the first passing design; no robust margin was computed to rank them by"
        else:
            why = "the largest proven structural margin of the passing designs"
        k = f"k struct [{_num(lo, '{:.2f}')}, {_num(up, '{:.2f}')}]" if not math.isnan(lo) else "no k struct"
        return f"Recommended: {best['design']} (PASS on sensors, {k}: {why})."
    best = rows[0]
    f = best["findings"][0] if best["findings"] else None
    what = short_finding(f) if f is not None else "no finding recorded"
    return f"No design passes. Nearest: {best['design']} ({best['verdict']}; binding {what})."


def _num(v, fmt) -> str:
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return "-"
    if isinstance(v, float) and math.isinf(v):
        return "inf" if v > 0 else "-inf"
    return fmt.format(v)


#: (header, units, cell) of the summary table; cell(row) -> str
SUMMARY_COLUMNS = (
    ("design", "", lambda r: r["design"]),
    ("feeds back", "", lambda r: r["feeds_back"]),
    ("verdict", "", lambda r: r["verdict"]),
    ("GM+", "dB", lambda r: _num(r["exact_gain_rise_db"], "{:.1f}")),
    ("GM-", "dB", lambda r: _num(r["exact_gain_reduction_db"], "{:.1f}")),
    ("PM", "deg", lambda r: _num(r["exact_phase_margin_deg"], "{:.0f}")),
    (
        "zeta CL/OL",
        "%",
        lambda r: (
            f"{_num(r['min_elastic_damping_pct'], '{:.2f}')}/"
            f"{_num(r['ol_min_elastic_damping_pct'], '{:.2f}')}"
            + ("*" if r["min_elastic_damping_pct"] < r["ol_min_elastic_damping_pct"] else "")
        ),
    ),
    ("delay", "ms", lambda r: _num(r["delay_margin_ms"], "{:.0f}")),
    ("k a0", "", lambda r: _num(r["k_alpha0_lower"], "{:.2f}")),
    (
        "k struct",
        "",
        lambda r: (
            "-"
            if all(math.isnan(x) for x in r["k_structural"])
            else "[" + ", ".join(_num(x, "{:.2f}") for x in r["k_structural"]) + "]"
        ),
    ),
    ("binding", "", lambda r: r["binding"] or "-"),
)
_LEFT = (0, 1, 2, len(SUMMARY_COLUMNS) - 1)  # the text columns, left-aligned; the numbers right-aligned


def _g(v) -> str:
    return _num(v, "{:.3g}")


def short_finding(f) -> str:
    """A finding in a few words from its fields: 'requirement (mode): value units, needs >= limit units, on member'.

    A finding without a number is its text.
    """
    if math.isnan(f.value):
        return f"{f.requirement}: {f.text}"
    u = f" {f.units}" if f.units else ""
    what = f"{f.requirement} ({f.mode})" if f.mode else f.requirement
    where = f", on {f.member}" if f.member else ""
    digits = 3  # as many as it takes to tell the value from its limit (a miss must not print as met)
    while digits < 9 and _num(f.value, f"{{:.{digits}g}}") == _num(f.limit, f"{{:.{digits}g}}"):
        digits += 1
    v, lim = (_num(x, f"{{:.{digits}g}}") for x in (f.value, f.limit))
    return f"{what}: {v}{u}, needs {f.sense} {lim}{u}{where}"


def _clip(text: str, width: int) -> str:
    return text if len(text) <= width else text[: max(width - 3, 0)] + "..."


def _table(rows) -> list:
    cells = [[cell(r) for _, _, cell in SUMMARY_COLUMNS] for r in rows]
    heads = [(h, u) for h, u, _ in SUMMARY_COLUMNS]
    widths = [
        max(len(h), len(u), *(len(c[i]) for c in cells)) if cells else max(len(h), len(u))
        for i, (h, u) in enumerate(heads)
    ]

    def line(items):
        out = ""
        for i, (x, w) in enumerate(zip(items, widths)):
            # two spaces after a text column, one between right-aligned numbers (they stay apart by alignment)
            gap = "" if i == 0 else ("  " if (i - 1) in _LEFT or i in _LEFT else " ")
            out += gap + (x.ljust(w) if i in _LEFT else x.rjust(w))
        return out.rstrip()

    out = [line([h for h, _ in heads]), line([u for _, u in heads])]
    out.append("-" * max(len(x) for x in out))
    out += [line(c) for c in cells]
    return out


def format_summary(rows, findings_per_design: int = 3, verbose: bool = False, width: int = 120) -> str:
    """The summary table and, under it, each design's most binding findings.

    Parameters
    ----------
    rows : list of dict
        From :func:`summary_rows`.
    findings_per_design : int
        How many findings per design, one short line each (:func:`short_finding`), the most binding first;
        the last line says how many more there are.
    verbose : bool
        Every finding of every design, each with its full text (the verdict's clause), and the notes.
    width : int
        The findings' short lines are clipped to this many characters (the table's width is set by its cells).

    Returns
    -------
    str

    Raises
    ------
    InputError
        If ``findings_per_design`` is not a non-negative int or ``width`` is under 40.
    """
    if isinstance(findings_per_design, bool) or not isinstance(findings_per_design, int) or findings_per_design < 0:
        raise InputError(f"findings_per_design must be a non-negative int, got {findings_per_design!r}")
    if isinstance(width, bool) or not isinstance(width, int) or width < 40:
        raise InputError(f"width must be an int of at least 40 columns, got {width!r}")
    rows = rank_rows(rows)
    out = _table(rows)
    if not rows:
        return "\n".join(out)
    out.append("")
    name_w = max(len(r["design"]) for r in rows)
    for r in rows:
        fs = r["findings"]
        if verbose:
            out.append(f"{r['design']}: {r['verdict']}, {len(fs)} finding{'s' if len(fs) != 1 else ''}")
            out += [f"  {f.severity.upper()} [{f.requirement}] {f.text}" for f in fs]
            out += [f"  note: {n}" for n in r["notes"]]
            continue
        shown = fs[:findings_per_design]
        if not shown:
            out.append(f"{r['design'].ljust(name_w)}  {'every requirement met' if r['verdict'] == 'PASS' else '-'}")
            continue
        more = len(fs) - len(shown)
        for i, f in enumerate(shown):
            head = r["design"].ljust(name_w) if i == 0 else " " * name_w
            tail = f"; {more} more" if more and i == len(shown) - 1 else ""
            text = short_finding(f)
            out.append(f"{head}  {_clip(text, width - name_w - 2 - len(tail))}{tail}")
    return "\n".join(out)


def summary_markdown(rows) -> str:
    """The summary table as Markdown (the same columns and cells as :func:`format_summary`, units in the headers)."""
    rows = rank_rows(rows)
    heads = [f"{h} ({u})" if u else h for h, u, _ in SUMMARY_COLUMNS]
    out = ["| " + " | ".join(heads) + " |", "|" + "---|" * len(heads)]
    out += ["| " + " | ".join(cell(r) for _, _, cell in SUMMARY_COLUMNS) + " |" for r in rows]
    return "\n".join(out) + "\n"


def requirement_texts(req: Requirements = Requirements(), limits: Limits = Limits()) -> dict:
    """Requirement id -> what it holds, with its threshold from ``req`` and ``limits``."""
    band = f"+-{100 * req.elastic_band:g} %"
    step = (
        f"a pitching-moment step of {limits.disturbance_deg:g} deg of angle of attack"
        if limits.disturbance == "moment"
        else f"an initial attitude of {limits.disturbance_deg:g} deg"
    )
    disk = (
        "not judged"
        if req.disk_gain_margin_db is None
        else f"the balanced disk margin >= {req.disk_gain_margin_db:g} dB"
    )
    return {
        "stability": "every member's closed loop stable (a FAIL)",
        "elastic_damping": (
            "the least closed-loop elastic damping at least "
            + (f"{req.elastic_damping_ratio:g} x " if req.elastic_damping_ratio not in (None, 1) else "")
            + "the open loop's least, unrounded"
            if req.elastic_damping_ratio is not None
            else "the elastic damping (not judged)"
        ),
        "gain_margin": f"|gain margin| >= {req.rigid_gain_margin_db:g} dB at every crossing of the negative real "
        f"axis outside the elastic-mode bands ({band})",
        "phase_margin": f"|phase margin| >= {req.rigid_phase_margin_deg:g} deg at every gain crossing outside them",
        "elastic_stabilization": f"each elastic mode gain-stabilized (|L| <= -{req.elastic_gain_stabilization_db:g} dB "
        f"across its band) or phase-stabilized (every 0 dB crossing there >= "
        f"{req.elastic_phase_margin_deg:g} deg, gain changes >= {req.rigid_gain_margin_db:g} dB),"
        f" or inside the loop bandwidth with gain changes >= {req.rigid_gain_margin_db:g} dB",
        "disk_margin": disk,
        "exact_gain_up": f"no loop gain rise under {req.exact_gain_margin_db:g} dB destabilizes a member "
        "(closed-loop eigenvalues)",
        "exact_gain_down": f"nor a gain reduction under {req.exact_gain_margin_db:g} dB",
        "exact_phase": f"nor a loop phase rotation under {req.exact_phase_margin_deg:g} deg",
        "margin_agreement": "the crossings and the eigenvalues give the same margins",
        "delay_margin": (
            f"no loop delay under {1e3 * req.delay_margin_s:g} ms destabilizes a member"
            if req.delay_margin_s is not None
            else "the delay margin (not judged)"
        ),
        "actuator_position": f"peak wing deflection <= {limits.max_deflection_deg:g} deg in the response to {step}",
        "actuator_rate": f"peak wing rate <= {limits.max_rate_deg_s:g} deg/s in it",
        "robust_alpha0": f"k a0 >= {req.robust_margin:g}",
        "robust_structural": f"k struct lower >= {req.structural_margin:g}",
        "robust_margin": "the robust margins computed",
        "lyapunov_residual": "the turbulence covariance solved accurately",
    }


def legend(req: Requirements = Requirements(), limits: Limits = Limits()) -> str:
    """What the summary's columns and requirement ids mean, as a Markdown list; thresholds from ``req`` and
    ``limits``."""
    struct = (
        f"every elastic frequency +-{req.structural_frequency_pct:g} % and damping +-{req.structural_damping_pct:g} %"
        if req.structural_frequency_pct is not None or req.structural_damping_pct is not None
        else "no structural-mode uncertainty"
    )
    lines = [
        "Worst case over the members, loop broken at the actuator command.",
        "",
        "- **feeds back**: `sensors` (gyros, accelerometers, the wing position: implementable) or "
        "`states (ideal)` (plant states no sensor measures).",
        "- **verdict**: PASS every requirement met on every member; WARN stable on every member, a requirement "
        "missed; FAIL a member unstable.",
        f"- **GM+ / GM-**: the smallest loop gain rise / reduction that destabilizes a member (exact, from "
        f"closed-loop eigenvalues; inf: none); required >= {req.exact_gain_margin_db:g} dB. **PM**: the smallest loop "
        f"phase rotation that does; required >= {req.exact_phase_margin_deg:g} deg.",
        "- **zeta CL/OL**: the least closed-loop elastic damping against the open loop's least; `*`: the closed "
        "loop's is below, compared unrounded.",
        "- **delay**: the smallest loop delay that destabilizes a member"
        + (f"; required >= {1e3 * req.delay_margin_s:g} ms." if req.delay_margin_s is not None else "."),
        f"- **k a0**: proven lower end of the robust stability margin over the alpha0 spread (k = 1 is the "
        f"data's spread, scaled about its middle); required >= {req.robust_margin:g}. **k struct**: the margin "
        f"[proven lower, destabilizing upper] with {struct} as well; its proven lower end required >= "
        f"{req.structural_margin:g}.",
        "- **binding**: the requirement missed by the largest relative shortfall (a FAIL first):",
    ]
    lines += [f"  - `{k}`: {v}" for k, v in requirement_texts(req, limits).items()]
    return "\n".join(lines) + "\n"


def short_legend(req: Requirements = Requirements()) -> str:
    """Three lines for under the terminal's table: what k a0, k struct and the ``*`` mean, thresholds from
    ``req`` (every column: :func:`legend`, in the README), each line at most 120 characters."""
    struct = (
        f"elastic frequency +-{req.structural_frequency_pct:g} % and damping +-{req.structural_damping_pct:g} % too"
        if req.structural_frequency_pct is not None or req.structural_damping_pct is not None
        else "no structural-mode uncertainty"
    )
    return "\n".join(
        [
            f"k a0: proven lower end of the robust margin over the alpha0 spread (k = 1: the data's spread; "
            f"needs >= {req.robust_margin:g}).",
            f"k struct: [proven lower, destabilizing upper], {struct} (lower end needs >= {req.structural_margin:g}).",
            "Both the smaller over the Mach numbers. zeta CL/OL *: closed-loop elastic damping below the open loop's.",
        ]
    )
