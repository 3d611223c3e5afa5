"""Comparison tables of validated designs: rows of plain numbers, a fixed-width text table, CSV and Markdown."""

from __future__ import annotations

import csv
import io
import math

from ._io import atomic_write_text

__all__ = ["COLUMNS", "comparison_rows", "format_table", "to_csv", "to_markdown", "write_tables"]

#: (key, header for text/markdown, format). Units are in the headers.
COLUMNS = (
    ("design", "design", "{}"),
    ("method", "method", "{}"),
    ("status", "status", "{}"),
    ("stable_all", "stable all", "{}"),
    ("worst_abscissa", "worst Re (1/s)", "{:.3g}"),
    ("worst_pitch_real", "worst pitch Re (1/s)", "{:.3g}"),
    ("min_elastic_damping", "min elastic zeta (%)", "{:.2f}"),
    ("elastic_damping_change", "zeta change (%)", "{:+.2f}"),
    ("gain_margin_db", "GM (dB)", "{:.1f}"),
    ("phase_margin_deg", "PM (deg)", "{:.0f}"),
    ("disk_margin", "disk alpha", "{:.2f}"),
    ("delay_margin_s", "delay (ms)", "{:.0f}"),
    ("peak_deflection_deg", "peak a2 (deg)", "{:.1f}"),
    ("peak_rate_deg_s", "peak a3 (deg/s)", "{:.1f}"),
    ("robust_margin_lower", "k lower", "{:.2f}"),
    ("robust_margin_upper", "k upper", "{:.2f}"),
    ("synthesis_time_s", "synth (s)", "{:.2f}"),
)


def _synthesis_time(design) -> float:
    d = design.diagnostics
    return float(sum(v for k, v in d.items() if k in ("build_time_s", "solve_time_s") and isinstance(v, (int, float))))


def comparison_rows(reports) -> list:
    """One dict per design: the worst case over its members (see COLUMNS), plus the verdict."""
    rows = []
    for r in reports:
        d = r.design
        rows.append({
            "design": d.name,
            "method": d.method,
            "status": d.status.value,
            "stable_all": r.stable_all,
            "n_members": len(r.members),
            "worst_abscissa": r.worst_abscissa,
            "worst_pitch_real": r.worst_pitch_real,
            "min_elastic_damping": 100 * r.min_elastic_damping,
            "ol_min_elastic_damping": 100 * r.ol_min_elastic_damping,
            "elastic_damping_change": 100 * (r.min_elastic_damping - r.ol_min_elastic_damping),
            "gain_margin_db": r.gain_margin_db,
            "phase_margin_deg": r.phase_margin_deg,
            "disk_margin": r.disk_margin,
            "delay_margin_s": r.delay_margin_s,
            "peak_deflection_deg": r.peak_deflection_deg,
            "peak_rate_deg_s": r.peak_rate_deg_s,
            "robust_margin_lower": r.robust_lower,
            "robust_margin_upper": r.robust_upper,
            "synthesis_time_s": _synthesis_time(d),
            "verdict": r.verdict,
        })
    return rows


def _cell(key, fmt, v):
    if isinstance(v, float) and not math.isfinite(v):
        return "inf" if v > 0 else ("-inf" if v < 0 else "nan")
    if key == "delay_margin_s" and isinstance(v, float):
        return fmt.format(1000 * v)
    return fmt.format(v)


def format_table(rows) -> str:
    """A fixed-width table (one line per design) and the verdicts below it."""
    heads = [h for _, h, _ in COLUMNS]
    cells = [[_cell(k, f, r[k]) for k, _, f in COLUMNS] for r in rows]
    widths = [max(len(h), *(len(c[i]) for c in cells)) if cells else len(h) for i, h in enumerate(heads)]
    line = "  ".join(h.rjust(w) if i > 1 else h.ljust(w) for i, (h, w) in enumerate(zip(heads, widths)))
    out = [line, "-" * len(line)]
    for c in cells:
        out.append("  ".join(x.rjust(w) if i > 1 else x.ljust(w) for i, (x, w) in enumerate(zip(c, widths))))
    out.append("")
    for r in rows:
        out.append(f"{r['design']}: {r['verdict']}")
    return "\n".join(out)


def to_csv(rows) -> str:
    """CSV with a header row; numbers in SI-ish units as named (delay in s, angles in deg, damping in %)."""
    keys = [k for k, _, _ in COLUMNS] + ["n_members", "ol_min_elastic_damping", "verdict"]
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=keys, extrasaction="ignore", lineterminator="\n")
    w.writeheader()
    for r in rows:
        w.writerow({k: (repr(float(v)) if isinstance(v, float) else v) for k, v in r.items()})
    return buf.getvalue()


def to_markdown(rows, title="Design comparison") -> str:
    heads = [h for _, h, _ in COLUMNS]
    out = [f"# {title}", "", "| " + " | ".join(heads) + " |", "|" + "---|" * len(heads)]
    for r in rows:
        out.append("| " + " | ".join(_cell(k, f, r[k]) for k, _, f in COLUMNS) + " |")
    out.append("")
    for r in rows:
        out.append(f"- **{r['design']}**: {r['verdict']}")
    out.append("")
    out.append("Worst case over the members. GM/PM: every crossing outside the +-15 % bands of the elastic modes "
               "(rigid body, and between or above the modes), loop broken at the actuator command. k: robust stability "
               "margin interval over the alpha0 "
               "spread (k = 1 is the paper's -1..3 deg); lower = 1/mu bound, upper = smallest destabilizing delta found.")
    return "\n".join(out) + "\n"


def write_tables(rows, out_dir) -> list:
    """Write comparison.csv and comparison.md atomically; returns the paths."""
    from pathlib import Path

    out = Path(out_dir)
    return [atomic_write_text(out / "comparison.csv", to_csv(rows)),
            atomic_write_text(out / "comparison.md", to_markdown(rows))]
