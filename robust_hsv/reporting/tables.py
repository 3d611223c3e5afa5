"""Comparison tables of validated designs: rows of plain numbers, a fixed-width text table, CSV and Markdown."""

from __future__ import annotations

import csv
import io
import math

from robust_hsv._io import atomic_write_text
from pathlib import Path
from robust_hsv._io import read_text
from robust_hsv.errors import InputError
from robust_hsv.reporting.summary import legend, recommendation, summary_markdown
from robust_hsv.requirements import Limits, Requirements
from robust_hsv.validation import ValidationReport, default_metrics
import datetime
import platform

__all__ = [
    "columns",
    "comparison_rows",
    "format_table",
    "to_csv",
    "to_markdown",
    "write_tables",
    "timings_csv",
    "run_manifest",
]

#: Columns that hold wall-clock times: in the printed table only. comparison.csv, comparison.md and the
#: README table leave them out, so that two runs give the same files byte for byte; the times go to
#: timings.csv and the manifest.
TIMING_KEYS = ("synthesis_time_s",)


_TIME_COLUMN = ("synthesis_time_s", "synth (s)", "{:.2f}")


def columns(reports=()) -> tuple:
    """The comparison columns (key, header with its unit, format): the reports' metrics' own, or the defaults'.

    A new metric brings its columns with it (``Metric.columns``), so nothing here changes when one is added.
    """
    if reports:
        return reports[0].columns() + (_TIME_COLUMN,)
    return ValidationReport(None, (), None, None, default_metrics()).columns() + (_TIME_COLUMN,)


def _synthesis_time(design) -> float:
    d = design.diagnostics
    return float(sum(v for k, v in d.items() if k in ("build_time_s", "solve_time_s") and isinstance(v, (int, float))))


def comparison_rows(reports) -> list:
    """One dict per design: the worst case over its members (every metric's columns), the verdict and notes."""
    rows = []
    for r in reports:
        d = r.design
        row = {
            "design": d.name,
            "method": d.method,
            "feeds_back": d.feeds_back,
            "status": d.status.value,
            "n_members": len(r.members),
        }
        row.update(r.summary())
        row["synthesis_time_s"] = _synthesis_time(d)
        row["verdict"] = r.verdict
        row["notes"] = "; ".join(r.notes)
        row["_columns"] = columns([r])
        rows.append(row)
    return rows


def _cols(rows, timing=True):
    cols = rows[0]["_columns"] if rows else columns()
    return tuple(c for c in cols if timing or c[0] not in TIMING_KEYS)


def _cell(key, fmt, v):
    if isinstance(v, float) and not math.isfinite(v):
        return "inf" if v > 0 else ("-inf" if v < 0 else "nan")
    if key == "delay_margin_s" and isinstance(v, float):
        return fmt.format(1000 * v)
    return fmt.format(v)


def format_table(rows) -> str:
    """A fixed-width table (one line per design) and the verdicts below it."""
    cols = _cols(rows)
    heads = [h for _, h, _ in cols]
    cells = [[_cell(k, f, r[k]) for k, _, f in cols] for r in rows]
    widths = [max(len(h), *(len(c[i]) for c in cells)) if cells else len(h) for i, h in enumerate(heads)]
    line = "  ".join(h.rjust(w) if i > 2 else h.ljust(w) for i, (h, w) in enumerate(zip(heads, widths)))
    out = [line, "-" * len(line)]
    for c in cells:
        out.append("  ".join(x.rjust(w) if i > 2 else x.ljust(w) for i, (x, w) in enumerate(zip(c, widths))))
    out.append("")
    for r in rows:
        out.append(f"{r['design']}: {r['verdict']}")
        if r.get("notes"):
            out.append(f"  note: {r['notes']}")
    return "\n".join(out)


def to_csv(rows) -> str:
    """CSV with a header row; numbers in SI-ish units as named (delay in s, angles in deg, damping in %).

    No wall-clock column (see :data:`TIMING_KEYS`): the same designs on the same data give the same bytes.
    """
    keys = [k for k, _, _ in _cols(rows, timing=False)] + ["n_members", "ol_min_elastic_damping", "verdict", "notes"]
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=keys, extrasaction="ignore", lineterminator="\n")
    w.writeheader()
    for r in rows:
        w.writerow({k: (repr(float(v)) if isinstance(v, float) else v) for k, v in r.items() if not k.startswith("_")})
    return buf.getvalue()


def to_markdown(rows, title="Design comparison", *, timing: bool = False, heading: bool = True) -> str:
    """The comparison as Markdown; without wall-clock columns unless ``timing=True`` (reproducible byte for byte)."""
    cols = _cols(rows, timing)
    heads = [h for _, h, _ in cols]
    out = ([f"# {title}", ""] if heading else []) + ["| " + " | ".join(heads) + " |", "|" + "---|" * len(heads)]
    for r in rows:
        out.append("| " + " | ".join(_cell(k, f, r[k]) for k, _, f in cols) + " |")
    out.append("")
    for r in rows:
        out.append(f"- **{r['design']}**: {r['verdict']}")
    out.append("")
    out.append(LEGEND)
    return "\n".join(out) + "\n"


LEGEND = (
    "feeds back: 'sensors' -- the controller measures only gyros, accelerometers or the wing position "
    "(implementable); 'states (ideal)' -- it feeds back plant states (modal coordinates, actuator states), "
    "which no sensor measures. Worst case over the members, loop broken at the actuator command. "
    "crossing GM/PM: the margins at every crossing outside the "
    "+-15 % bands of the elastic modes (rigid body, zero frequency, and between or above the modes). exact GM/PM "
    "(the margins of the terminal summary and the README): "
    "the smallest loop gain change (either way) and loop phase rotation that drive a member unstable, from "
    "closed-loop eigenvalues. modes short: elastic modes neither gain-stabilized (|L| <= -8 dB) nor "
    "phase-stabilized (60 deg) on some member. k: robust stability margin interval over the alpha0 spread, "
    "scaled about the middle of the range (k = 1 is the paper's -1..3 deg; k > 1 reaches outside the data); "
    "k struct: the same with every elastic frequency +-10 % and damping +-50 % at once; lower: proven (k exact, "
    "one parameter; k struct 1/mu bound certified at every frequency, or branch-and-bound on the "
    "parameter box), upper: smallest destabilizing delta "
    "found. rms a3, rms defl (at x), defl / OL: exact (Lyapunov) RMS wing "
    "rate and largest RMS fuselage deflection (and its station) in Dryden vertical turbulence (MIL-F-8785C, "
    "sigma_w and L_w from plants/turbulence.toml), worst over the members, and that deflection over the open "
    "loop's stable part (the open loop itself is unstable)."
)


def write_tables(rows, out_dir) -> list:
    """Write comparison.csv and comparison.md atomically; returns the paths."""
    out = Path(out_dir)
    return [
        atomic_write_text(out / "comparison.csv", to_csv(rows)),
        atomic_write_text(out / "comparison.md", to_markdown(rows)),
    ]


def timings_csv(timings) -> str:
    """``design, stage, seconds`` rows: where one run's wall-clock time went (not reproducible, kept apart)."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(["design", "stage", "seconds"])
    for t in timings:
        w.writerow([t["design"], t["stage"], f"{t['seconds']:.3f}"])
    return buf.getvalue()


def _versions() -> dict:
    from importlib import metadata  # only for the run manifest

    out = {"python": platform.python_version()}
    for pkg in ("robust_hsv", "control", "slycot", "cvxpy", "clarabel", "numpy", "scipy", "matplotlib"):
        try:
            out[pkg] = metadata.version(pkg)
        except metadata.PackageNotFoundError:
            out[pkg] = None
    return out


def run_manifest(*, argv, family, rows, failed=(), skipped=(), timings=(), files=(), started=None) -> dict:
    """What one ``robust-hsv compare`` run was: command, family, designs and verdicts, versions, time, files.

    Written as ``manifest.json`` beside the tables, so that a report folder says which run made it.
    """
    now = datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds")
    return {
        "schema": 1,
        "command": ["robust-hsv", *argv],
        "started_utc": started or now,
        "finished_utc": now,
        "versions": _versions(),
        "family": {
            "machs": list(family.machs),
            "alpha0s_deg": list(family.alpha0s),
            "sensor_stations_in": list(family.sensor_stations),
            "data_folder": str(family.data.folder),
            "data_identity": family.data.identity,
        },
        "designs": [
            {"name": r["design"], "method": r["method"], "status": r["status"], "verdict": r["verdict"]} for r in rows
        ],
        "not_validated": [{"name": d.name, "status": d.status.value, "message": d.message} for d in failed],
        "not_synthesized": [{"name": n, "reason": why} for n, why in skipped],
        "timings": list(timings),
        "files": sorted(files),
    }


README_BEGIN, README_END = "<!-- results:begin -->", "<!-- results:end -->"


def readme_table(rows, requirements: Requirements = Requirements(), limits: Limits = Limits()) -> str:
    """The README's results block: the summary table of these :func:`~robust_hsv.reporting.summary.summary_rows`
    ranked, the recommendation, and its legend (thresholds from ``requirements`` and ``limits``)."""
    body = f"{summary_markdown(rows)}\n{recommendation(rows)}\n\n{legend(requirements, limits)}"
    return f"{README_BEGIN}\n{body}{README_END}"


def check_readme(path) -> str:
    """The text of a Markdown file that holds the results markers; InputError naming the file otherwise."""
    text = read_text(Path(path), lambda problem: InputError(f"--update-readme {path}: {problem}"))
    i, j = text.find(README_BEGIN), text.find(README_END)
    if i < 0 or j < i:
        raise InputError(f"--update-readme {path}: no '{README_BEGIN}' ... '{README_END}' block to rewrite")
    return text


def update_readme(path, rows, requirements: Requirements = Requirements(), limits: Limits = Limits()):
    """Rewrite the block between the results markers of a Markdown file from these summary rows
    (:func:`readme_table`); returns the path."""
    text = check_readme(path)
    i, j = text.find(README_BEGIN), text.find(README_END)
    return atomic_write_text(path, text[:i] + readme_table(rows, requirements, limits) + text[j + len(README_END) :])
