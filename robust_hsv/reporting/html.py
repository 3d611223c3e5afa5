"""The run's report as one self-contained HTML page (``report/index.html``): figures inline, no network.

:func:`render_html` gives the page as text, :func:`write_html_report` writes it atomically. The page is made
from the Jinja2 templates in ``robust_hsv/reporting/templates`` (autoescaped: a design name or a finding's
text cannot break the markup), with its CSS and the few lines of script that sort the summary table inline,
and every figure embedded as a base64 ``data:`` URI (re-encoded with a palette of :data:`PALETTE_COLOURS`
colours, about a third of the PNG's size), so that the one file can be opened from the folder or sent by mail.
It holds the summary table, one section per design (its spec, verdict, findings, robust-margin bars and
figures), the family's figures and the run manifest.
"""

from __future__ import annotations

import base64
import dataclasses
import io
import json
import math
import re
from collections.abc import Mapping
from pathlib import Path

import jinja2
import markupsafe
from PIL import Image

from robust_hsv._io import atomic_write_text
from robust_hsv.errors import InputError
from robust_hsv.reporting.summary import SUMMARY_COLUMNS, legend, summary_rows
from robust_hsv.validation import ValidationReport

__all__ = ["render_html", "write_html_report", "FIGURE_CAPTIONS"]

#: File-name prefix of a figure -> its caption (the figures :mod:`robust_hsv.reporting.runs` and compare draw);
#: a figure with another name is captioned by its file name.
FIGURE_CAPTIONS = {
    "poles": "Closed-loop poles on every member",
    "loop": "The loop broken at the actuator command: Bode and Nichols",
    "response": "Response to a pitch disturbance",
    "mu": "The mu upper bound against frequency behind the robust margins, with the requirements as 1/k",
    "pole_map_open_loop": "Open-loop poles of the family",
    "turbulence_deflection": "RMS fuselage deflection in Dryden turbulence",
    "robust_margins": "Robust stability margins of every design",
}

#: Image types the page embeds: file suffix -> MIME type, and the bytes such a file starts with.
_IMAGE_TYPES = {
    ".png": ("image/png", b"\x89PNG\r\n\x1a\n"),
    ".jpg": ("image/jpeg", b"\xff\xd8\xff"),
    ".jpeg": ("image/jpeg", b"\xff\xd8\xff"),
    ".svg": ("image/svg+xml", b""),
}

#: Colours of the figures the page embeds (:func:`_palette_png`): 96 keeps the reference run's page under 3 MB,
#: with every design's colour and its anti-aliasing distinct; the PNG files keep all of theirs.
PALETTE_COLOURS = 96

#: The spec panel's longest line (characters) and most lines a key: longer values are summarised
#: (tuned_robust_scheduled's robust.points was 12,275 characters, about 6,000 px of page).
SPEC_LINE_MAX = 240
SPEC_LINES_MAX = 12

#: The k axis of the robust-margin bars (log scale), around the requirement k = 1.
_K_AXIS = (0.1, 10.0)
_K_TICKS = (0.1, 0.3, 1.0, 3.0, 10.0)


def _markdown_inline(text: str) -> markupsafe.Markup:
    """Text with Markdown's inline ``**bold**`` and ```code``` as HTML, the rest escaped (the legend of
    :func:`robust_hsv.reporting.summary.legend` is Markdown; its lines stay lines)."""
    out = markupsafe.escape(text)
    out = re.sub(r"\*\*(.+?)\*\*", r"<b>\1</b>", str(out))
    return markupsafe.Markup(re.sub(r"`(.+?)`", r"<code>\1</code>", out))


def _environment() -> jinja2.Environment:
    env = jinja2.Environment(
        loader=jinja2.PackageLoader("robust_hsv.reporting", "templates"),
        autoescape=True,
        undefined=jinja2.StrictUndefined,
        trim_blocks=True,
        lstrip_blocks=True,
        keep_trailing_newline=True,
    )
    env.filters["markdown_inline"] = _markdown_inline
    return env


# ---------------------------------------------------------------------------------------------- inputs
def _check_reports(reports) -> list:
    if isinstance(reports, (str, bytes, Mapping)) or not hasattr(reports, "__iter__"):
        raise TypeError(f"reports must be a sequence of ValidationReport, got {type(reports).__name__}")
    out = list(reports)
    for i, r in enumerate(out):
        if not isinstance(r, ValidationReport):
            raise TypeError(f"reports[{i}] must be a ValidationReport, got {type(r).__name__}")
    names = [r.design.name for r in out]
    twice = sorted({n for n in names if names.count(n) > 1})
    if twice:
        raise InputError(f"reports: design name(s) {twice} appear more than once; give each design once")
    return out


def _check_rows(rows, names) -> list:
    rows = list(rows)
    bad = [i for i, r in enumerate(rows) if not isinstance(r, Mapping) or "design" not in r]
    if bad:
        raise TypeError(
            f"rows[{bad[0]}] must be a dict with a 'design' key (one row per report), got {type(rows[bad[0]]).__name__}"
        )
    got = [r["design"] for r in rows]
    if got != names:
        raise InputError(
            f"rows are for designs {got}, the reports for {names}; give one row per report, in the reports' order"
        )
    return rows


def _paths(what: str, paths) -> list:
    if isinstance(paths, (str, bytes, Path)) or not hasattr(paths, "__iter__"):
        raise TypeError(f"{what} must be a sequence of file paths, got {type(paths).__name__}: {paths!r}")
    return [Path(p) for p in paths]


def _data_uri(path: Path) -> str:
    """The file as a ``data:`` URI; InputError naming the file when it is missing or not an image it claims."""
    kind = _IMAGE_TYPES.get(path.suffix.lower())
    if kind is None:
        raise InputError(f"figure {path}: the page embeds {sorted(_IMAGE_TYPES)} files, got {path.suffix!r}")
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise InputError(f"figure {path}: cannot be read ({exc.strerror or exc})") from None
    mime, magic = kind
    if not data or not data.startswith(magic):
        raise InputError(f"figure {path}: not a valid {mime} file ({len(data)} bytes, starting {data[:8]!r})")
    if mime == "image/png":
        data = _palette_png(data)
    return f"data:{mime};base64,{base64.b64encode(data).decode('ascii')}"


def _palette_png(data: bytes) -> bytes:
    """A PNG re-encoded with at most :data:`PALETTE_COLOURS` colours (median cut, no dithering), where that is
    smaller: the figures are line plots on white, whose anti-aliasing is most of their colours. The file on disk
    keeps its own; the page embeds this one (3.3 times smaller on the reference run's 47 figures)."""
    try:
        with Image.open(io.BytesIO(data)) as im:
            small = im.convert("RGB").quantize(
                colors=PALETTE_COLOURS, method=Image.Quantize.MEDIANCUT, dither=Image.Dither.NONE
            )
            buf = io.BytesIO()
            small.save(buf, "PNG", optimize=True)
    except (OSError, ValueError):  # a PNG Pillow cannot read is embedded as it is (the browser may still)
        return data
    out = buf.getvalue()
    return out if len(out) < len(data) else data


def _figure(path: Path) -> dict:
    stem = path.stem
    caption = next((c for p, c in FIGURE_CAPTIONS.items() if stem == p or stem.startswith(p + "_")), path.name)
    return {"name": path.name, "caption": caption, "src": _data_uri(path)}


# ---------------------------------------------------------------------------------------------- content
def _number(v, digits: int = 6) -> str:
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        return str(v)
    if isinstance(v, float) and not math.isfinite(v):
        return "inf" if v > 0 else "-inf" if v < 0 else "nan"
    return f"{v:.{digits}g}"


def _spec_text(v) -> str:
    """A spec value as one short line: numbers to 6 digits, tables as ``key = value`` pairs."""
    if isinstance(v, Mapping):
        return ", ".join(f"{k} = {_spec_text(x)}" for k, x in v.items())
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_spec_text(x) for x in v) + "]"
    if v is None:
        return "none"
    return _number(v)


def _spec_line(v) -> str:
    """:func:`_spec_text`, summarised where longer than :data:`SPEC_LINE_MAX` characters: a list by its count and
    first entry, anything else cut (the design's spec file holds it whole)."""
    text = _spec_text(v)
    if len(text) <= SPEC_LINE_MAX:
        return text
    if isinstance(v, (list, tuple)) and v:
        first = _spec_text(v[0])
        first = first if len(first) <= SPEC_LINE_MAX // 2 else first[: SPEC_LINE_MAX // 2] + " ..."
        return f"{len(v)} entries (the spec file has them all), the first: {first}"
    return text[:SPEC_LINE_MAX] + " ... (the spec file has it all)"


def _spec_items(design) -> list:
    """(key, lines) pairs of a design's spec, its name and method left out (the section shows them), and empty
    entries; a list of tables (a tuned design's stages) gives one line per table, a table of lists (its gains as
    [start, lower, upper]) one line per key; each line summarised where long (:func:`_spec_line`)."""
    out = []
    for k, v in (design.spec or {}).items():
        if k in ("name", "method") or (isinstance(v, (str, list, tuple, Mapping)) and len(v) == 0):
            continue
        if isinstance(v, (list, tuple)) and all(isinstance(x, Mapping) for x in v):
            lines = [_spec_line(x) for x in v]
            out.append((k, lines if len(lines) <= SPEC_LINES_MAX else [_spec_line(list(v))]))
        elif isinstance(v, Mapping) and any(isinstance(x, (list, tuple, Mapping)) for x in v.values()):
            out.append((k, [f"{kk} = {_spec_line(x)}" for kk, x in v.items()]))
        else:
            out.append((k, [_spec_line(v)]))
    return out


def _finding(f, design: str) -> dict:
    """A finding record for the page: its severity and text, and every other field that holds something (read
    from the record's fields, so a field added to the record shows up without a template change); the design's
    own name, which its section already shows, left out."""
    if not dataclasses.is_dataclass(f):
        raise TypeError(f"a verdict's findings must be records (dataclasses), got {type(f).__name__}: {f!r}")
    rest = []
    for fld in dataclasses.fields(f):
        if fld.name in ("severity", "text"):
            continue
        v = getattr(f, fld.name)
        if v is None or v == "" or (isinstance(v, float) and math.isnan(v)) or (fld.name == "design" and v == design):
            continue
        rest.append((fld.name, _number(v)))
    return {"severity": str(getattr(f, "severity", "")), "text": str(getattr(f, "text", "")), "fields": rest}


def _k_position(k: float) -> float:
    """Where ``k`` sits on the bars' log axis, in percent of its width (clamped to the axis)."""
    lo, hi = _K_AXIS
    if not k > 0:
        return 0.0
    if not math.isfinite(k):
        return 100.0
    return 100.0 * min(1.0, max(0.0, math.log(k / lo) / math.log(hi / lo)))


def _margin_bars(report) -> list:
    """One bar per Mach and uncertainty set: the proven part [0, lower] and the gap up to the smallest
    destabilizing delta found (``upper``), with the verdict's reading of it against the requirement."""
    req = report.requirements
    out = []
    for which, margins, need in (
        ("alpha0", report.robust, req.robust_margin),
        ("structural", report.structural, req.structural_margin),
    ):
        for mach in sorted(margins):
            rm = margins[mach]
            state = "met" if rm.lower >= need else "missed" if rm.upper < need else "undecided"
            lo, up = _k_position(rm.lower), _k_position(rm.upper)
            out.append(
                {
                    "mach": f"{mach:g}",
                    "which": which,
                    "lower": _number(rm.lower, 3),
                    "upper": _number(rm.upper, 3),
                    "state": state,
                    "proven_pct": f"{lo:.2f}",
                    "need": _number(need),
                    "need_pct": f"{_k_position(need):.2f}",
                    "gap_left_pct": f"{lo:.2f}",
                    "gap_pct": f"{max(0.0, up - lo):.2f}",
                    "open": not math.isfinite(rm.upper),
                }
            )
    return out


def _summary_table(rows) -> dict:
    """Headers (with units) and cells of the summary table: the columns and cells compare prints
    (:mod:`robust_hsv.reporting.summary`); the verdict cell carries its level's rank for sorting."""
    heads = [{"text": h, "units": u} for h, u, _ in SUMMARY_COLUMNS]
    body = []
    for row in rows:
        cells = [{"text": cell(row), "head": h} for h, _, cell in SUMMARY_COLUMNS]
        body.append({"design": row["design"], "level": row["verdict"], "cells": cells})
    return {"heads": heads, "rows": body}


def _structural_set(req) -> str:
    """The structural uncertainty of the robust margin in words, from the requirements."""
    parts = [
        f"{what} +-{pct:g} %"
        for what, pct in (
            ("every elastic frequency", req.structural_frequency_pct),
            ("damping", req.structural_damping_pct),
        )
        if pct is not None
    ]
    return ", ".join(parts) or "no structural-mode uncertainty"


def _design_section(report, row, figures) -> dict:
    d = report.design
    j = report.judgement
    return {
        "name": d.name,
        "anchor": f"design-{d.name}",
        "method": d.method,
        "feeds_back": d.feeds_back,
        "measures": list(d.measures),
        "controller_states": d.controller.nstates if d.controller is not None else 0,
        "status": d.status.value,
        "status_message": d.message,
        "n_members": len(report.members),
        "level": j.level.value,
        "findings": [_finding(f, d.name) for f in row.get("findings", j.findings)],
        "passed": list(j.passed_checks),
        "notes": list(report.notes),
        "spec": _spec_items(d),
        "bars": _margin_bars(report),
        "k_required": _number(report.requirements.robust_margin),
        "k_struct_required": _number(report.requirements.structural_margin),
        "structural_set": _structural_set(report.requirements),
        "figures": [_figure(p) for p in figures],
    }


def _manifest_items(manifest) -> list:
    """(key, text) of the manifest's entries that read in one line (the command as typed); the lists of
    records (designs, timings) are left to the JSON below them."""
    out = []
    for k, v in manifest.items():
        if isinstance(v, (list, tuple)) and any(isinstance(x, Mapping) for x in v):
            continue
        if k == "command" and isinstance(v, (list, tuple)):
            out.append((k, " ".join(str(x) for x in v)))
        else:
            out.append((k, _spec_text(v)))
    return out


def render_html(
    reports,
    rows=None,
    *,
    design_figures=None,
    family_figures=(),
    manifest=None,
    not_validated=(),
    not_synthesized=(),
    title="robust-hsv: design comparison",
) -> str:
    """The report page as HTML text: one self-contained document (CSS, script and figures inline).

    Parameters
    ----------
    reports : sequence of ValidationReport
        The designs judged, in the order the page lists them.
    rows : list of dict, optional
        One summary row per report, in the same order (default:
        :func:`robust_hsv.reporting.summary.summary_rows` of ``reports``); the table shows the columns compare
        prints, and each design's findings are listed in the row's order (most binding first).
    design_figures : mapping of str to sequence of path, optional
        Design name -> its figure files (PNG, JPEG or SVG), embedded in its section in this order.
    family_figures : sequence of path
        The family's and the comparison's figures (open-loop pole map, turbulence, robust margins).
    manifest : dict, optional
        The run manifest (:func:`robust_hsv.reporting.tables.run_manifest`), shown as JSON at the end.
    not_validated : sequence of Design
        Designs whose synthesis returned no controller (named with their status and message).
    not_synthesized : sequence of (str, str)
        (name, why) of designs that could not be made here (a missing optional dependency).
    title : str

    Returns
    -------
    str
        The page, UTF-8 text.

    Raises
    ------
    TypeError
        If ``reports`` holds something other than ValidationReports, a row is not a dict, a figure list is a
        single path, or the manifest is not plain JSON data.
    InputError
        (a ValueError) If the rows are not one per report in the reports' order, a design name appears twice,
        ``design_figures`` names a design that is not among the reports, or a figure file is missing or not the
        image type its suffix says.

    Examples
    --------
    >>> from robust_hsv.reporting.html import render_html
    >>> page = render_html([])
    >>> page.startswith("<!DOCTYPE html>") and "no design was validated" in page
    True
    """
    reports = _check_reports(reports)
    names = [r.design.name for r in reports]
    rows = _check_rows(summary_rows(reports) if rows is None else rows, names)
    design_figures = {} if design_figures is None else design_figures
    if not isinstance(design_figures, Mapping):
        raise TypeError(f"design_figures must map design names to figure files, got {type(design_figures).__name__}")
    unknown = sorted(set(design_figures) - set(names))
    if unknown:
        raise InputError(f"design_figures names design(s) {unknown} that are not among the reports {names}")
    figs = {n: _paths(f"design_figures[{n!r}]", design_figures.get(n, ())) for n in names}
    if manifest is not None and not isinstance(manifest, Mapping):
        raise TypeError(f"manifest must be a dict (the run manifest), got {type(manifest).__name__}")
    try:
        manifest_json = json.dumps(manifest, indent=2, allow_nan=True) if manifest is not None else ""
    except (TypeError, ValueError) as exc:
        raise TypeError(f"manifest must hold plain JSON data (as manifest.json does): {exc}") from None
    levels = [row["verdict"] for row in rows]
    page = (
        _environment()
        .get_template("report.html.j2")
        .render(
            title=title,
            counts={lv: levels.count(lv) for lv in ("PASS", "WARN", "FAIL")},
            table=_summary_table(rows),
            designs=[_design_section(r, row, figs[r.design.name]) for r, row in zip(reports, rows)],
            family_figures=[_figure(p) for p in _paths("family_figures", family_figures)],
            not_validated=[{"name": d.name, "status": d.status.value, "message": d.message} for d in not_validated],
            not_synthesized=[{"name": n, "why": why} for n, why in not_synthesized],
            manifest=manifest,
            manifest_items=_manifest_items(manifest) if manifest is not None else [],
            manifest_json=manifest_json,
            legend=legend(*((reports[0].requirements, reports[0].limits) if reports else ())),
            k_ticks=[{"text": f"{k:g}", "pct": f"{_k_position(k):.2f}"} for k in _K_TICKS],
        )
    )
    return page


def write_html_report(path, reports, rows=None, **kw) -> Path:
    """Write :func:`render_html`'s page to ``path`` atomically (a reader never sees half a page); returns the path.

    Parameters
    ----------
    path : str or Path
        Where to write, e.g. ``report/index.html``.
    reports, rows, **kw
        As :func:`render_html`.

    Returns
    -------
    Path

    Raises
    ------
    TypeError, InputError
        As :func:`render_html`; nothing is written then.
    """
    return atomic_write_text(Path(path), render_html(reports, rows, **kw))
