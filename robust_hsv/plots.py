"""Figures: the pole map of the paper's Fig. 8 and, later, closed-loop views.

Every function returns a matplotlib Figure and writes nothing; callers save
with :func:`robust_hsv._io.atomic_savefig`. The Agg backend is used unless
the caller already chose one, so this works on a machine with no screen.
"""

from __future__ import annotations

import matplotlib

if matplotlib.get_backend().lower() not in ("agg", "module://matplotlib_inline.backend_inline"):
    try:
        matplotlib.use("Agg")
    except Exception:  # a backend already in use elsewhere; keep it
        pass
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from .modes import PoleKind, classify_poles  # noqa: E402

__all__ = ["pole_map"]


def pole_map(fam, *, nominal_alpha0=None, title="Open-loop poles (paper Fig. 8)"):
    """The family's open-loop pole map, one column per Mach, with a zoom on the pitch poles.

    Parameters
    ----------
    fam : Family
    nominal_alpha0 : float, optional
        The member drawn as the paper's squares; default the schedule nominal (2 deg).

    Returns
    -------
    matplotlib.figure.Figure
        Top row: elastic and rigid poles (elastic modes labelled with Hz and
        damping; actuator poles off scale, listed in the corner). Bottom row:
        the real axis near the origin, every alpha0 member, and the range of
        the unstable pitch root in rad/s (the paper's bars).
    """
    nominal = fam.data.schedule.nominal_deg if nominal_alpha0 is None else float(nominal_alpha0)
    machs = fam.machs
    fig, axes = plt.subplots(2, len(machs), figsize=(6.2 * len(machs), 8.4),
                             gridspec_kw={"height_ratios": [2.2, 1.0]}, squeeze=False)
    alphas = fam.alpha0s
    cmap = plt.get_cmap("viridis")
    colors = {a: cmap(i / max(1, len(alphas) - 1)) for i, a in enumerate(alphas)}
    for col, mach in enumerate(machs):
        top, bot = axes[0, col], axes[1, col]
        members = [m for m in fam if m.mach == mach]
        tables = {m.alpha0: classify_poles(m.sys) for m in members}
        nom = tables.get(nominal)
        for a, t in tables.items():
            is_nom = a == nominal
            for p in t.poles:
                if p.kind is PoleKind.ACTUATOR:
                    continue
                for s in ({p.s, p.s.conjugate()} if p.s.imag else {p.s}):
                    kw = dict(marker="s", ms=7, mfc="none", mec="k", mew=1.4, zorder=3) if is_nom else \
                        dict(marker="+", ms=9, color=colors[a], mew=1.3, zorder=2)
                    if p.kind is PoleKind.ELASTIC and not is_nom:
                        continue  # the elastic poles do not move with alpha0 (see the plant docs)
                    top.plot(s.real, s.imag, ls="none", **kw)
        if nom is not None:
            prev = None
            for p in nom.elastic:
                dy = 6 if prev is not None and abs(p.s.imag - prev) < 3.0 else -3
                dy = -12 if prev is not None and abs(p.s.imag - prev) < 3.0 and p.s.imag < prev else dy
                prev = p.s.imag
                top.annotate(f"{p.mode}: {p.freq_hz:.2f} Hz, ζ={100 * p.damping:.1f}%",
                             (p.s.real, p.s.imag), xytext=(8, dy), textcoords="offset points", fontsize=8)
            act = nom.of_kind(PoleKind.ACTUATOR)
            txt = "actuator (off scale):\n" + "\n".join(
                f"  {p.s.real:.1f}" + (f" ± {p.s.imag:.1f}j" if p.s.imag else "") + " rad/s" for p in act)
            top.text(0.02, 0.98, txt, transform=top.transAxes, va="top", fontsize=8,
                     bbox=dict(boxstyle="round", fc="white", ec="0.7"))
        top.axhline(0, color="0.6", lw=0.8)
        top.axvline(0, color="0.6", lw=0.8)
        elastic_im = [p.s.imag for t in tables.values() for p in t.elastic]
        top.set_ylim(-0.08 * max(elastic_im), 1.1 * max(elastic_im))
        top.set_xlim(-3.0, 2.8)
        top.set_title(f"Mach {mach:g}: rigid and elastic poles")
        top.set_xlabel("real part (rad/s)")
        top.set_ylabel("imaginary part (rad/s)")
        top.grid(alpha=0.3)
        sec = top.secondary_yaxis("right", functions=(lambda w: w / (2 * np.pi), lambda f: f * 2 * np.pi))
        sec.set_ylabel("frequency (Hz)")

        # zoom: the unstable pitch root against alpha0 (the paper's bars, resolved)
        pitch = np.array([tables[a].pitch.s.real for a in alphas if a in tables])
        al = np.array([a for a in alphas if a in tables])
        partner = np.array([min(p.s.real for p in tables[a].of_kind(PoleKind.PITCH)) for a in al])
        lo, hi = pitch.min(), pitch.max()
        pad = max(0.25 * (hi - lo), 0.01)
        for a, x in zip(al, pitch):
            kw = dict(marker="s", ms=8, mfc="none", mec="k", mew=1.4) if a == nominal else \
                dict(marker="+", ms=11, color=colors[a], mew=1.6)
            bot.plot(x, a, ls="none", **kw)
        bot.plot(pitch, al, color="0.5", lw=0.8, zorder=1)
        ybar = al.min() - 0.6
        bot.plot([lo, hi], [ybar, ybar], color="k", lw=5, solid_capstyle="butt")
        bot.annotate(f"range {hi - lo:.3f} rad/s ({lo:.3f} to {hi:.3f})", ((lo + hi) / 2, ybar),
                     xytext=(0, 7), textcoords="offset points", ha="center", fontsize=9)
        bot.text(0.02, 0.96, f"stable partner: {partner.min():.3f} to {partner.max():.3f} rad/s",
                 transform=bot.transAxes, va="top", fontsize=8)
        bot.set_xlim(lo - pad, hi + pad)
        bot.set_ylim(ybar - 0.5, al.max() + 0.5)
        bot.set_title(f"Mach {mach:g}: unstable pitch root vs alpha0 (zoom)")
        bot.set_xlabel("real part (rad/s)")
        bot.set_ylabel("alpha0 (deg)")
        bot.grid(alpha=0.3)
    handles = [plt.Line2D([], [], ls="none", marker="s", mfc="none", mec="k", mew=1.4, ms=7,
                          label=f"alpha0 = {nominal:g} deg (paper's tables)")]
    handles += [plt.Line2D([], [], ls="none", marker="+", color=colors[a], ms=9, mew=1.3,
                           label=f"alpha0 = {a:g} deg") for a in alphas if a != nominal]
    fig.legend(handles=handles, loc="lower center", ncol=min(6, len(handles)), fontsize=9, frameon=False)
    fig.suptitle(title, fontsize=13)
    fig.tight_layout(rect=(0, 0.05, 1, 0.96))
    return fig
