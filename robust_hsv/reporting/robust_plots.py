"""The robust figures: margin intervals per design, the mu bound against frequency, the tuner's rounds and trade-off.

The mu upper bound against frequency behind a design's robust margins is a proven upper bound on mu at each
frequency of the bound's grid pass and of its certified coverage (:meth:`robust_hsv.analysis.mu.MuBound.curve`):
mu < 1/k at every frequency proves the set scaled by k, so the lines mu = 1/k for the requirements show how far
each Mach number's loop is from them, and where (the mu peak, near an elastic mode's frequency). Every function
returns a Figure and writes nothing, as :mod:`robust_hsv.reporting.plots` (which names them too).
"""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np

from robust_hsv.reporting._style import _finish, _mach_colors

__all__ = ["mu_bound_plot", "robust_margin_bars", "robust_rounds_plot", "robust_tradeoff_plot"]


def robust_margin_bars(reports):
    """The robust stability margin intervals [lower, upper] per design and Mach, against k = 1.

    Two bars per Mach: the alpha0 spread alone, and the structural-mode
    uncertainty (every elastic frequency and damping) with the alpha0 spread.
    """
    machs = sorted({m for r in reports for m in list(r.robust) + list(r.structural)})
    col = _mach_colors(machs)
    rows = [
        (r, mach, which)
        for r in reports
        for mach in machs
        for which in ("alpha0", "structural")
        if (r.robust if which == "alpha0" else r.structural).get(mach) is not None
    ]
    fig, ax = plt.subplots(figsize=(10, 1.2 + 0.32 * max(1, len(rows))))
    labels, ticks, y = [], [], 0.0
    for r in reports:
        start = y
        for mach in machs:
            for which in ("alpha0", "structural"):
                rm = (r.robust if which == "alpha0" else r.structural).get(mach)
                if rm is None:
                    continue
                up = rm.upper if np.isfinite(rm.upper) else max(rm.lower * 1.5, 10)
                hatch = "xx" if which == "structural" else None
                ax.barh(y, rm.lower, height=0.26, color=col[mach], alpha=0.85, hatch=hatch, edgecolor="white")
                ax.barh(
                    y,
                    up - rm.lower,
                    left=rm.lower,
                    height=0.26,
                    color=col[mach],
                    alpha=0.3,
                    hatch="//" if not np.isfinite(rm.upper) else None,
                )
                ax.text(up, y, f"  [{rm.lower:.2g}, {rm.upper:.2g}] {which}", va="center", fontsize=7)
                y += 0.3
        if y > start:
            labels.append(r.design.name)
            ticks.append(0.5 * (start + y - 0.3))
            y += 0.4
    ax.axvline(1.0, color="k", ls="--", lw=1)
    ax.text(1.0, -0.35, " k = 1: alpha0 -1..3 deg (and the structural ranges)", fontsize=8)
    # the requirements the verdicts use, each a line of its own (k a0's is the k = 1 line where it is 1)
    reqs = {}
    for r in reports:
        reqs.setdefault(("k struct", float(r.requirements.structural_margin)), "tab:green")
        if r.requirements.robust_margin != 1.0:
            reqs.setdefault(("k a0", float(r.requirements.robust_margin)), "tab:olive")
    for (name, k), c in reqs.items():
        ax.axvline(k, color=c, ls="-.", lw=1.2)
        ax.text(k, y - 0.1, f" required {name} >= {k:g}", color=c, fontsize=8, va="top")
    # every bar on the axis: from below the smallest proven end (or requirement) to beyond the largest end,
    # with room on the right for the interval's label
    ends = [
        v
        for r in reports
        for m in (*r.robust.values(), *r.structural.values())
        for v in (m.lower, m.upper if np.isfinite(m.upper) else max(m.lower * 1.5, 10))
    ]
    ends = [v for v in ends if v > 0] + [k for _, k in reqs] + [1.0]
    ax.set_yticks(ticks, labels)
    ax.set_xscale("log")
    ax.set_xlim(min(ends) / 2.0, max(ends) * 6.0)
    ax.invert_yaxis()
    ax.set_xlabel("robust stability margin k (every range about its middle, times k)")
    handles = [
        plt.Rectangle((0, 0), 1, 1, color=col[m], alpha=0.85, label=f"Mach {m:g}: proven (mu bound)") for m in machs
    ]
    handles += [
        plt.Rectangle((0, 0), 1, 1, color="0.5", alpha=0.3, label="up to the destabilizing delta found"),
        plt.Rectangle(
            (0, 0),
            1,
            1,
            facecolor="0.5",
            hatch="xx",
            edgecolor="white",
            label="structural: elastic freq. +-10 %, damping +-50 %, with alpha0",
        ),
    ]
    ax.legend(handles=handles, fontsize=8, loc="upper center", bbox_to_anchor=(0.5, -0.09), ncol=2, frameon=False)
    ax.set_title("robust stability margin: solid = guaranteed, light = up to the smallest destabilizing delta")
    ax.grid(alpha=0.3, axis="x", which="both")
    fig.tight_layout()
    return fig


def robust_rounds_plot(robust: dict, *, title=None):
    """Robust tuning's rounds (a tuned design's ``diagnostics['robust']``, or a scheduled design's per Mach).

    Left: the worst shortfall the tuner reached in each round, and how many worst-case points its analysis
    found. Right: every plant added, one row per point, one column per parameter of the structural set: its
    normalized value (+-k at the box's faces; 0 where the point sits at the parameter's middle).
    """
    rounds = robust["iterations"]
    pts = robust["points"]
    names = sorted({n for p in pts for n in p["delta"]}, key=lambda n: (n != "alpha0", n.split("_")[-1], n))
    fig, (ax, hx) = plt.subplots(
        1, 2, figsize=(12, 1.8 + 0.35 * max(4, len(pts))), gridspec_kw={"width_ratios": [1, 2.2]}
    )
    r = [it["round"] for it in rounds]
    ax.plot(r, [100 * it["worst_shortfall"] for it in rounds], "o-", color="C0", label="worst shortfall (%)")
    ax.bar(r, [len(it["found"]) for it in rounds], color="C3", alpha=0.35, label="destabilizing points found")
    ax.axhline(0, color="0.4", lw=0.8)
    ax.set_xlabel("round (0: after tuning on the members and the spec's points)")
    ax.set_xticks(r)
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    k = robust["k"]
    if pts:
        M = np.array([[p["delta"].get(n, 0.0) for n in names] for p in pts])
        im = hx.imshow(M, cmap="coolwarm", vmin=-k, vmax=k, aspect="auto")
        hx.set_xticks(
            range(len(names)),
            [n.replace("stiffness_", "freq ").replace("damping_", "damp ") for n in names],
            rotation=60,
            ha="right",
            fontsize=7,
        )
        hx.set_yticks(range(len(pts)), [f"{p['name']} ({p['origin']})" for p in pts], fontsize=8)
        fig.colorbar(im, ax=hx, label=f"normalized delta (+-{k:g}: the k box's faces)")
    else:
        hx.text(0.5, 0.5, "no point added", ha="center", va="center", transform=hx.transAxes)
        hx.set_axis_off()
    hx.set_title("worst-case plants added (freq: elastic mode stiffness, damp: its damping)", fontsize=10)
    fig.suptitle(title or f"Robust tuning against the structural set at k = {k:g}")
    fig.tight_layout()
    return fig


def robust_tradeoff_plot(points, *, requirement=None, title=None):
    """Proven structural margin against the rigid-body margins, one point per robust-tuning target.

    ``points``: dicts with ``k_target``, ``k_struct`` (the proven lower end, worst Mach), ``gm_db`` (the worst
    exact gain margin, rise or reduction) and ``pm_deg`` (the worst exact phase margin), as measured by the
    validation. ``requirement``: a Requirements, whose structural and exact thresholds are drawn.
    """
    pts = sorted(points, key=lambda p: p["k_target"])
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(11, 4.2), sharex=True)
    x = [p["k_struct"] for p in pts]
    for ax, key, unit, lim in (
        (a1, "gm_db", "dB", None if requirement is None else requirement.exact_gain_margin_db),
        (a2, "pm_deg", "deg", None if requirement is None else requirement.exact_phase_margin_deg),
    ):
        ax.plot(x, [p[key] for p in pts], "o-", color="C0")
        for p in pts:
            ax.annotate(
                f"k = {p['k_target']:g}", (p["k_struct"], p[key]), textcoords="offset points", xytext=(4, 5), fontsize=8
            )
        if lim is not None:
            ax.axhline(lim, color="C3", ls="--", lw=1, label=f"required {lim:g} {unit}")
        if requirement is not None:
            ax.axvline(
                requirement.structural_margin,
                color="0.3",
                ls=":",
                lw=1,
                label=f"required k struct {requirement.structural_margin:g}",
            )
        ax.set_xlabel("proven structural margin k (lower end, worst Mach)")
        ax.set_ylabel(f"worst exact {'gain' if unit == 'dB' else 'phase'} margin ({unit})")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    fig.suptitle(title or "What robustness to the structural set costs in rigid-body margins")
    fig.tight_layout()
    return fig


def mu_bound_plot(report):
    """The structural set's mu upper bound against frequency per Mach number (the alpha0 spread's dashed where it
    has one; its margin is exact where alpha0 is the only parameter), the certified peak of each (dotted), the
    requirements (mu = 1 / k) and the elastic modes' frequencies; w in rad/s below, Hz above."""
    res = report.results.get("robust")
    sets = {} if res is None else {"structural": res.structural, "alpha0": res.alpha0}
    machs = sorted({m for t in sets.values() for m in t})
    col = _mach_colors(machs)
    fig, ax = plt.subplots(figsize=(11, 5.5))
    top = 0.0
    for which, style in (("structural", "-"), ("alpha0", "--")):
        for mach in machs:
            rm = sets.get(which, {}).get(mach)
            if rm is None or not len(rm.mu_curve[0]):
                continue
            w, b = rm.mu_curve
            keep = (w > 0) & np.isfinite(b)
            ax.semilogx(w[keep], b[keep], style, color=col[mach], lw=1.0, alpha=0.9)
            if rm.lower > 0:
                ax.axhline(1.0 / rm.lower, color=col[mach], ls=":", lw=1.0)
                ax.plot([rm.peak_freq_rad_s], [1.0 / rm.lower], "v", color=col[mach], ms=6)
            top = max(top, float(np.max(b[keep], initial=0.0)))
    req = report.requirements
    lines = [
        (1.0, "k = 1: the set itself", "k"),
        (1.0 / req.structural_margin, f"requirement k struct >= {req.structural_margin:g}", "tab:green"),
    ]
    if req.robust_margin not in (1.0, req.structural_margin):
        lines.append((1.0 / req.robust_margin, f"requirement k alpha0 >= {req.robust_margin:g}", "tab:olive"))
    for y, _, c in lines:
        ax.axhline(y, color=c, lw=1.0, ls="-.")
    for p in report.members[0].open_loop.elastic if report.members else ():
        ax.axvline(p.freq_rad_s, color="0.85", lw=0.8, zorder=0)
    ax.set_xlim(1e-1, 2e3)
    ax.set_ylim(0.0, 1.1 * max([top] + [y for y, _, _ in lines]))
    ax.set_xlabel("frequency (rad/s)")
    ax.set_ylabel("mu upper bound (proven at each point)")
    sec = ax.secondary_xaxis("top", functions=(lambda x: x / (2 * np.pi), lambda f: f * 2 * np.pi))
    sec.set_xlabel("frequency (Hz)")
    ax.grid(alpha=0.3, which="both")
    handles = [plt.Line2D([], [], color=col[m], label=f"Mach {m:g}") for m in machs]
    handles += [
        plt.Line2D([], [], color="0.3", ls="-", label="structural set"),
        plt.Line2D([], [], color="0.3", ls="--", label="alpha0 spread"),
        plt.Line2D([], [], color="0.3", ls=":", marker="v", label="certified peak = 1 / (proven k)"),
    ]
    handles += [plt.Line2D([], [], color=c, ls="-.", label=t) for _, t, c in lines]
    handles.append(plt.Line2D([], [], color="0.85", label="elastic modes"))
    return _finish(
        fig,
        handles,
        f"{report.design.name}: mu upper bound against frequency (below a line mu = 1/k: stable for the set x k)",
        bottom=0.12,
        ncol=4,
    )
