"""The mu upper bound against frequency behind a design's robust margins, with the requirements as 1/k lines.

A proven upper bound on mu at each frequency of the bound's grid pass and of its certified coverage
(:meth:`robust_hsv.analysis.mu.MuBound.curve`): mu < 1/k at every frequency proves the set scaled by k, so the
lines mu = 1/k for the requirements show how far each Mach number's loop is from them, and where (the mu peak,
near an elastic mode's frequency). Returns a Figure and writes nothing, as :mod:`robust_hsv.reporting.plots`.
"""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np

from robust_hsv.reporting.plots import _finish, _mach_colors

__all__ = ["mu_bound_plot"]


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
