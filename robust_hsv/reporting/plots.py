"""Figures: the pole map of the paper's Fig. 8 and, later, closed-loop views.

Every function returns a matplotlib Figure and writes nothing; callers save
with :func:`robust_hsv._io.atomic_savefig`. The backend is the caller's
choice (the CLI selects Agg; notebooks keep their inline backend).
"""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np

from robust_hsv.errors import InputError
from robust_hsv.model.modes import PoleKind, classify_poles
from robust_hsv.reporting._style import _finish, _mach_colors

# the robust figures live in robust_plots (one topic); named here too, so that ``rh.plots`` holds every figure
from robust_hsv.reporting.robust_plots import (  # noqa: F401
    mu_bound_plot,
    robust_margin_bars,
    robust_rounds_plot,
    robust_tradeoff_plot,
)

__all__ = [
    "pole_map",
    "closed_loop_pole_map",
    "loop_bode_nichols",
    "disturbance_responses",
    "robust_margin_bars",
    "mu_bound_plot",
    "station_sweep_plot",
    "rms_deflection_plot",
    "robust_rounds_plot",
    "robust_tradeoff_plot",
]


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
    fig, axes = plt.subplots(
        2, len(machs), figsize=(6.2 * len(machs), 8.4), gridspec_kw={"height_ratios": [2.2, 1.0]}, squeeze=False
    )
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
                for s in {p.s, p.s.conjugate()} if p.s.imag else {p.s}:
                    kw = (
                        dict(marker="s", ms=7, mfc="none", mec="k", mew=1.4, zorder=3)
                        if is_nom
                        else dict(marker="+", ms=9, color=colors[a], mew=1.3, zorder=2)
                    )
                    if p.kind is PoleKind.ELASTIC and not is_nom:
                        continue  # the elastic poles do not move with alpha0 (see the plant docs)
                    top.plot(s.real, s.imag, ls="none", **kw)
        if nom is not None:
            prev = None
            for p in nom.elastic:
                dy = 6 if prev is not None and abs(p.s.imag - prev) < 3.0 else -3
                dy = -12 if prev is not None and abs(p.s.imag - prev) < 3.0 and p.s.imag < prev else dy
                prev = p.s.imag
                top.annotate(
                    f"{p.mode}: {p.freq_hz:.2f} Hz, ζ={100 * p.damping:.1f}%",
                    (p.s.real, p.s.imag),
                    xytext=(8, dy),
                    textcoords="offset points",
                    fontsize=8,
                )
            act = nom.of_kind(PoleKind.ACTUATOR)
            txt = "actuator (off scale):\n" + "\n".join(
                f"  {p.s.real:.1f}" + (f" ± {p.s.imag:.1f}j" if p.s.imag else "") + " rad/s" for p in act
            )
            top.text(
                0.02,
                0.98,
                txt,
                transform=top.transAxes,
                va="top",
                fontsize=8,
                bbox=dict(boxstyle="round", fc="white", ec="0.7"),
            )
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
            kw = (
                dict(marker="s", ms=8, mfc="none", mec="k", mew=1.4)
                if a == nominal
                else dict(marker="+", ms=11, color=colors[a], mew=1.6)
            )
            bot.plot(x, a, ls="none", **kw)
        bot.plot(pitch, al, color="0.5", lw=0.8, zorder=1)
        ybar = al.min() - 0.6
        bot.plot([lo, hi], [ybar, ybar], color="k", lw=5, solid_capstyle="butt")
        bot.annotate(
            f"range {hi - lo:.3f} rad/s ({lo:.3f} to {hi:.3f})",
            ((lo + hi) / 2, ybar),
            xytext=(0, 7),
            textcoords="offset points",
            ha="center",
            fontsize=9,
        )
        bot.text(
            0.02,
            0.96,
            f"stable partner: {partner.min():.3f} to {partner.max():.3f} rad/s",
            transform=bot.transAxes,
            va="top",
            fontsize=8,
        )
        bot.set_xlim(lo - pad, hi + pad)
        bot.set_ylim(ybar - 0.5, al.max() + 0.5)
        bot.set_title(f"Mach {mach:g}: unstable pitch root vs alpha0 (zoom)")
        bot.set_xlabel("real part (rad/s)")
        bot.set_ylabel("alpha0 (deg)")
        bot.grid(alpha=0.3)
    handles = [
        plt.Line2D(
            [],
            [],
            ls="none",
            marker="s",
            mfc="none",
            mec="k",
            mew=1.4,
            ms=7,
            label=f"alpha0 = {nominal:g} deg (paper's tables)",
        )
    ]
    handles += [
        plt.Line2D([], [], ls="none", marker="+", color=colors[a], ms=9, mew=1.3, label=f"alpha0 = {a:g} deg")
        for a in alphas
        if a != nominal
    ]
    fig.legend(handles=handles, loc="lower center", ncol=min(6, len(handles)), fontsize=9, frameon=False)
    fig.suptitle(title, fontsize=13)
    fig.tight_layout(rect=(0, 0.05, 1, 0.96))
    return fig


# ----------------------------------------------------------------------------- closed-loop views


def closed_loop_pole_map(report):
    """Closed-loop poles of every member (one colour per Mach), elastic modes labelled, open loop faint."""
    machs = sorted({m.mach for m in report.members})
    col = _mach_colors(machs)
    fig, (ax, az) = plt.subplots(1, 2, figsize=(13, 6.2), gridspec_kw={"width_ratios": [1.6, 1.0]})
    # one artist per marker kind and Mach (thousands of single-point lines made the figure slow to lay out)
    ol = np.array([p.s for m in report.members for p in m.open_loop.poles if p.kind is not PoleKind.ACTUATOR])
    if ol.size:
        ax.plot(ol.real, np.abs(ol.imag), "o", ls="none", mfc="none", mec="0.75", ms=6, zorder=1)
    marks = {"elastic": "s", "pitch": "x", "plunge": "^", "controller": "d"}
    groups = {}
    for m in report.members:
        for p in m.poles.poles:
            if p.kind is PoleKind.ACTUATOR or abs(p.s) > 150:
                continue
            groups.setdefault((marks.get(p.kind.value, "."), m.mach), []).append(p.s)
    for (mk, mach), ss in groups.items():
        ss = np.array(ss)
        for a in (ax, az):
            a.plot(ss.real, np.abs(ss.imag), mk, ls="none", color=col[mach], ms=6, mew=1.4, zorder=3, alpha=0.8)
    first = {m.mach: m for m in report.members}
    for mach, m in first.items():
        for e in m.poles.elastic:
            ax.annotate(
                f"{e.mode}",
                (e.s.real, e.s.imag),
                xytext=(6, 2),
                textcoords="offset points",
                fontsize=8,
                color=col[mach],
            )
    for a in (ax, az):
        a.axvline(0, color="0.5", lw=0.8)
        a.axhline(0, color="0.5", lw=0.8)
        a.grid(alpha=0.3)
        a.set_xlabel("real part (rad/s)")
    ax.set_ylabel("imaginary part (rad/s)")
    ax.set_xlim(-8, 1)
    ax.set_ylim(-2, 80)
    ax.set_title("closed loop, all members (open loop faint); elastic modes numbered")
    az.set_xlim(-6, 0.5)
    az.set_ylim(-0.3, 6)
    az.set_title("zoom: pitch and plunge poles")
    sec = ax.secondary_yaxis("right", functions=(lambda w: w / (2 * np.pi), lambda f: f * 2 * np.pi))
    sec.set_ylabel("Hz")
    handles = [plt.Line2D([], [], ls="none", marker="s", color=col[mm], label=f"Mach {mm:g}") for mm in machs]
    handles += [
        plt.Line2D([], [], ls="none", marker=k, color="k", label=l)
        for k, l in (("s", "elastic"), ("x", "pitch"), ("^", "plunge"), ("d", "controller"))
    ]
    handles.append(plt.Line2D([], [], ls="none", marker="o", mfc="none", mec="0.6", label="open loop"))
    return _finish(fig, handles, f"{report.design.name}: closed-loop poles on the full 21-state model", bottom=0.06)


def loop_bode_nichols(report):
    """Bode (magnitude, phase) and Nichols chart of the loop broken at the actuator command, every member."""
    machs = sorted({m.mach for m in report.members})
    col = _mach_colors(machs)
    fig = plt.figure(figsize=(13, 7))
    gs = fig.add_gridspec(2, 2, width_ratios=[1.5, 1.0])
    am, ap, an = fig.add_subplot(gs[0, 0]), fig.add_subplot(gs[1, 0]), fig.add_subplot(gs[:, 1])
    for m in report.members:
        w, L = m.loop["w"], m.loop["L"]
        db = 20 * np.log10(np.maximum(np.abs(L), 1e-12))
        # phase wrapped into (-360, 0]: unwrapping across lightly damped resonances sampled on a grid
        # drifts by whole turns; a wrapped phase with the jumps left open reads the same everywhere
        ph = np.degrees(np.angle(L)) % 360.0 - 360.0
        jump = np.abs(np.diff(ph)) > 180
        ph = ph.copy()
        ph[1:][jump] = np.nan
        am.semilogx(w, db, color=col[m.mach], lw=0.8, alpha=0.8)
        ap.semilogx(w, ph, color=col[m.mach], lw=0.8, alpha=0.8)
        an.plot(ph, db, color=col[m.mach], lw=0.8, alpha=0.8)
    for p in report.members[0].open_loop.elastic:
        for a in (am, ap):
            a.axvline(p.freq_rad_s, color="0.8", lw=0.8, zorder=0)
        am.text(p.freq_rad_s, am.get_ylim()[1] if False else 38, f"{p.mode}", fontsize=7, ha="center", color="0.5")
    am.axhline(0, color="k", lw=0.8)
    am.axhline(-report.requirements.elastic_gain_stabilization_db, color="tab:green", lw=0.8, ls="--")
    am.set_ylim(-60, 40)
    am.set_ylabel("|L| (dB)")
    am.set_title("loop broken at the actuator command, L = -K G (elastic modes: grey lines, -8 dB: green)")
    ap.set_ylabel("phase of L (deg, wrapped)")
    ap.set_ylim(-360, 0)
    ap.set_yticks(range(-360, 1, 90))
    ap.set_xlabel("frequency (rad/s)")
    for a in (am, ap):
        a.grid(alpha=0.3, which="both")
        a.set_xlim(1e-2, 2e3)
    an.axvline(-180, color="0.7", lw=0.8)
    an.plot([-180], [0], "k+", ms=14, mew=2)
    an.axhline(0, color="0.7", lw=0.8)
    an.set_xlim(-360, 0)
    an.set_xticks(range(-360, 1, 90))
    an.set_ylim(-40, 40)
    an.set_xlabel("phase (deg)")
    an.set_ylabel("gain (dB)")
    an.set_title("Nichols (critical point +)")
    an.grid(alpha=0.3)
    handles = [plt.Line2D([], [], color=col[mm], label=f"Mach {mm:g}") for mm in machs]
    return _finish(fig, handles, f"{report.design.name}: loop transfer across the family", bottom=0.04)


def disturbance_responses(report):
    """theta, wing deflection a2 and rate a3 of every member for the validation disturbance, with the limits."""
    machs = sorted({m.mach for m in report.members})
    col = _mach_colors(machs)
    lim = report.limits
    fig, axs = plt.subplots(3, 1, figsize=(10, 8), sharex=True)
    for m in report.members:
        r = m.response
        if not r:
            continue
        axs[0].plot(r["t"], r["theta_deg"], color=col[m.mach], lw=0.9, alpha=0.8)
        axs[1].plot(r["t"], r["a2_deg"], color=col[m.mach], lw=0.9, alpha=0.8)
        axs[2].plot(r["t"], r["a3_deg_s"], color=col[m.mach], lw=0.9, alpha=0.8)
    for a, v in ((axs[1], lim.max_deflection_deg), (axs[2], lim.max_rate_deg_s)):
        a.axhline(v, color="tab:red", ls="--", lw=0.9)
        a.axhline(-v, color="tab:red", ls="--", lw=0.9)
    axs[0].set_ylabel("theta (deg)")
    axs[1].set_ylabel("wing a2 (deg)")
    axs[2].set_ylabel("wing rate a3 (deg/s)")
    axs[2].set_xlabel("time (s)")
    for a in axs:
        a.grid(alpha=0.3)
    what = (
        f"step pitching moment = M_alpha x {lim.disturbance_deg:g} deg"
        if lim.disturbance == "moment"
        else f"initial attitude {lim.disturbance_deg:g} deg"
    )
    handles = [plt.Line2D([], [], color=col[mm], label=f"Mach {mm:g}") for mm in machs]
    handles.append(plt.Line2D([], [], color="tab:red", ls="--", label="limits"))
    return _finish(
        fig, handles, f"{report.design.name}: response to a pitch disturbance ({what})", fontsize=12, bottom=0.04
    )


def station_sweep_plot(sweep, *, title=None):
    """Worst normalized shortfall of the tuned structure against the sensor station (a StationSweep).

    Below 0 every tuning target is met; the best station is marked and the binding requirement of each
    point is written beside it.
    """
    x = np.array(sweep.stations)
    y = np.array(sweep.objective, dtype=float)
    fig, ax = plt.subplots(figsize=(9, 4.6))
    ok = np.isfinite(y)
    ax.plot(x[ok], 100 * y[ok], "o-", color="C0", label="after tuning at that station")
    if (~ok).any():
        ax.plot(x[~ok], np.zeros((~ok).sum()), "x", color="C3", ms=10, label="no stabilizing point found")
    ax.axhline(0, color="0.4", lw=0.8)
    b = int(np.argmin(np.where(ok, y, np.inf)))
    ax.plot(x[b], 100 * y[b], "*", ms=16, color="C1", label=f"best: {x[b]:g} in")
    for xi, yi, t in zip(x[ok], y[ok], np.array(sweep.binding_requirement, dtype=object)[ok]):
        ax.annotate(str(t), (xi, 100 * yi), textcoords="offset points", xytext=(4, 6), fontsize=8)
    what = "station" if sweep.fixed is None else f"second station (first at {sweep.fixed:g} in)"
    ax.set_xlabel(f"{what}, in from the nose")
    ax.set_ylabel("worst shortfall (%)  (< 0: all targets met)")
    ax.set_title(title or "Tuned structure against the sensor station")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=9)
    fig.tight_layout()
    return fig


def rms_deflection_plot(reports, *, title=None):
    """RMS fuselage deflection in Dryden turbulence along the body, one line per design, one panel per Mach.

    Each line is the worst over the Mach number's members at every station (Eq. (4)'s 13 stations, inches from
    the nose), its legend entry the largest value and where; the dashed black line and grey band are the open
    loop's stable part (worst and range over the same members; the open loop itself is unstable and has no
    RMS). Needs the ``turbulence`` metric's results (``validate`` runs it by default).
    """
    reps = [r for r in reports if r.results.get("turbulence") is not None]
    if not reps:
        raise InputError(
            "no report holds turbulence results; validate with the default metrics "
            "(or add robust_hsv.validation.TurbulenceMetric())"
        )
    machs = sorted({m.mach for r in reps for m in r.members})
    fig, axes = plt.subplots(1, len(machs), figsize=(6.4 * len(machs), 4.8), sharey=True, squeeze=False)
    cmap = plt.get_cmap("tab10")
    for ax, mach in zip(axes[0], machs):
        ols, dr = [], None
        for k, r in enumerate(reps):
            res = [x for mr, x in zip(r.members, r.results["turbulence"].members) if mr.mach == mach]
            if not res:
                continue
            x = np.array(res[0].stations_in)
            dr = res[0].dryden
            cl = np.max([q.deflections for q in res], axis=0)
            ols += [q.open_loop_deflections for q in res]
            i = int(np.argmax(cl))
            ax.plot(
                x,
                cl,
                "o-",
                ms=3.5,
                lw=1.6,
                color=cmap(k % 10),
                label=f"{r.design.name}: {cl[i]:.4f} in at {x[i]:.0f} in",
            )
        if ols:
            ol = np.array(ols)
            ax.fill_between(x, ol.min(axis=0), ol.max(axis=0), color="0.6", alpha=0.3, lw=0)
            ax.plot(x, ol.max(axis=0), "k--", lw=1.2, label=f"open loop, stable part: {ol.max():.4f} in")
        sub = (
            f": sigma_w {dr.sigma_ft_s:g} ft/s, L_w {dr.scale_length_ft:g} ft, V {dr.velocity_ft_s:g} ft/s"
            if dr is not None
            else ""
        )
        ax.set_title(f"Mach {mach:g}{sub}", fontsize=10)
        ax.set_xlabel("station x (in from the nose)")
        ax.legend(fontsize=8, loc="upper right", frameon=False)
        ax.grid(alpha=0.3)
    axes[0][0].set_ylabel("RMS deflection (in, up), worst over members")
    axes[0][0].set_ylim(bottom=0)
    fig.suptitle(title or "Fuselage deflection in Dryden vertical turbulence (exact RMS, Lyapunov)", fontsize=12)
    fig.tight_layout(rect=(0, 0, 1, 0.95))
    return fig
