"""The robust stability margin per Mach number: over the alpha0 spread, and with structural-mode uncertainty.

Two intervals [lower, upper] for k_max (:mod:`robust_hsv.analysis.robust_margin`), each
per Mach number:

- ``alpha0``: the affine alpha0 model of the Mach's members, k = 1 its
  spread (-1..3 deg), scaled about the middle of the range (1 deg): k > 1
  reaches outside the data (MATLAB's ``ureal`` scales about the nominal
  instead);
- ``structural``: the same alpha0 spread together with every elastic mode's
  frequency +-10 % and damping +-50 % (Requirements), all at once; the
  report says which mode limits it (the root that crosses at the smallest
  destabilizing delta found, else the mode nearest the mu peak).

Both are computed on the loop alone: the uncertain model keeps only the outputs the controller reads. The
lower end is proven (a mu bound certified over every frequency, or branch-and-bound on the parameter box where
that leaves the interval undecided), the upper end is a verified destabilizing point; an interval is **decided**
when it lies on one side of the requirement or is tight
(upper / lower <= 1.05), and **undecided** otherwise, with its gap in the finding.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from robust_hsv.validation.metric import Column, Metric
from robust_hsv.model.modes import RootLabel
from robust_hsv.requirements import WARN, Finding
from robust_hsv.analysis.closed_lft import lft_closed_loop
from robust_hsv.analysis.robust_margin import DECIDED_RATIO, robust_margin
from robust_hsv.errors import MissingDependencyError
from robust_hsv.model.modes import classify_poles
from robust_hsv.parallel import side_by_side
from robust_hsv.uncertainty import alpha0_set, structural_set

__all__ = ["RobustResult", "RobustMetric", "perturbation_text", "structural_loop_set"]


def structural_loop_set(members, mach: float, K, requirements, *, data=None):
    """The structural set the validation judges ``K`` on at ``mach``, as an LFT of the loop alone.

    Every elastic mode's frequency and damping by the Requirements' percentages and the alpha0 spread of the
    Mach number's members (:func:`~robust_hsv.uncertainty.structural_set`), keeping only the outputs ``K``
    reads. Close it with :func:`~robust_hsv.analysis.closed_lft.lft_closed_loop` (``robust-hsv prove`` does).
    """
    sub = [m for m in members if m.mach == mach]
    model = structural_set(
        sub,
        mach,
        frequency_pct=requirements.structural_frequency_pct,
        damping_pct=requirements.structural_damping_pct,
        data=data,
    )
    return model.with_outputs(K.input_labels).lft()


@dataclass(frozen=True)
class RobustResult:
    """Robust margins of a design per Mach: ``alpha0`` and ``structural`` map Mach -> RobustMargin; ``limiting``
    Mach -> RootLabel."""

    alpha0: dict
    structural: dict
    limiting: dict
    missing: str = ""  # why no margin was computed (a missing native dependency), else ""


def _limiting_mode(rm, unc, K, elastic_w) -> RootLabel:
    """Which mode limits the structural margin: the root that crosses at the destabilizing delta, else the mu peak.

    The root is labelled by continuation (:func:`robust_hsv.model.modes.classify_poles`) from the open-loop plant of
    the uncertain model's centre to its closed loop at that delta.
    """
    if rm.delta is not None:
        cl = lft_closed_loop(unc, K)
        A = cl.A_at(rm.delta[None])[0]
        n = unc.M.nstates
        table = classify_poles(A, reference=unc.M.A[:n, :n])
        p = max(table.poles, key=lambda q: q.s.real)
        # its real part there is the bisection's tolerance, not a number to read: the frequency is
        w = abs(p.s.imag)
        return RootLabel(
            p.label,
            (
                f"crossing at {w:.3g} rad/s ({w / (2 * np.pi):.3g} Hz) at the destabilizing "
                f"delta, {perturbation_text(rm.delta, rm.params)}",
            ),
        )
    if np.isfinite(rm.peak_freq_rad_s):
        near = _nearest_mode(rm.peak_freq_rad_s, elastic_w)
        return RootLabel(near.label, near.details + (f"mu peak at {rm.peak_freq_rad_s:.3g} rad/s",))
    return RootLabel("none found")


def perturbation_text(delta, params, rtol: float = 1e-9) -> str:
    """Where a destabilizing delta sits in its box, without ranking parameters that tie.

    At a corner every |delta_i| is the box's size, so no parameter is "the largest": the text says how many
    parameters are at the box's edge (within ``rtol`` of max |delta_i|), names them with their signed values
    when they are few (at most three), and says how many lie inside. The point itself is ``RobustMargin.delta``.
    """
    delta = np.asarray(delta, dtype=float)
    size = float(np.max(np.abs(delta)))
    edge = np.flatnonzero(np.abs(delta) >= size * (1.0 - rtol))
    inside = len(delta) - edge.size
    if edge.size == len(delta):
        return f"a corner of the box: every one of the {len(delta)} parameters at |delta| = {size:.3g}"
    named = (
        ", ".join(f"{params[i]} = {delta[i]:+.3g}" for i in edge)
        if edge.size <= 3
        else f"{edge.size} of {len(delta)} parameters"
    )
    return f"at the box's edge |delta| = {size:.3g}: {named}; {inside} inside"


def _interval_text(rm, mach, k, limiting=None, design=None) -> str:
    """One Mach's interval as a finding states it: decided (destabilized inside the set, or tight) or undecided
    (then, with the design's name, the command that tries a larger budget)."""
    prove = (
        f"; `robust-hsv prove {design} --mach {mach:g} --k {k:g}` tries a larger budget" if design is not None else ""
    )
    if rm.upper < k:
        what = f"destabilized inside the set at k = {rm.upper:.3g}"
    elif not rm.certified:
        what = f"undecided: the mu bound's certificates did not cover the frequency axis within their budget{prove}"
    elif rm.ratio <= DECIDED_RATIO:
        what = f"tight (upper/lower {rm.ratio:.3f}) but not proven to reach {k:g}{prove}"
    else:
        what = f"undecided: gap {100 * (rm.ratio - 1):.0f} %{prove}"
    lim = f"; limited by {limiting}" if limiting is not None else ""
    return f"Mach {mach:g} k in [{rm.lower:.3g}, {rm.upper:.3g}] ({what}{lim})"


def _nearest_mode(w, elastic_w) -> RootLabel:
    if not elastic_w:
        return RootLabel(f"{w:.3g} rad/s")
    j, w0 = min(elastic_w.items(), key=lambda t: abs(np.log(max(w, 1e-9) / t[1])))
    return (
        RootLabel(f"elastic mode {j}")
        if abs(np.log(max(w, 1e-9) / w0)) < 0.2
        else RootLabel("a rigid-body root", (f"{w:.3g} rad/s",))
    )


def _structural_margin(task):
    """One Mach number's structural margin (a module-level function: a process pool's worker runs it)."""
    su, K, mu_calls = task
    return robust_margin(su, K, max_mu_calls=mu_calls)


class RobustMetric(Metric):
    """The robust stability margin over the alpha0 spread and over the structural-mode uncertainty, per Mach."""

    name = "robust"
    columns = (
        Column("robust_margin_lower", "k lower", "{:.2f}"),
        Column("robust_margin_upper", "k upper", "{:.2f}"),
        Column("structural_margin_lower", "k struct lower", "{:.2f}"),
        Column("structural_margin_upper", "k struct upper", "{:.2f}"),
        Column("structural_limited_by", "struct limited by", "{}"),
    )

    def __init__(self, uncertainty=None, structural: bool = True, structural_mu_calls: int | None = 8, executor=None):
        self.uncertainty = uncertainty
        self.structural = structural
        self.structural_mu_calls = structural_mu_calls
        # where the Mach numbers' structural margins run, side by side (None: one after another, here)
        self.executor = executor

    def __getstate__(self):
        # where a run computed is not part of its result: a report holding this metric pickles without it (the
        # run cache, a user's own pickle; a pool holds locks and does not pickle)
        return {**self.__dict__, "executor": None}

    def design(self, report, members, progress=None) -> RobustResult:
        try:
            return self._design(report, members, progress)
        except MissingDependencyError as exc:  # the rest of the judgement stands; say what is missing
            return RobustResult({}, {}, {}, missing=str(exc))

    def _design(self, report, members, progress=None) -> RobustResult:
        note = progress or (lambda s: None)
        req = report.requirements
        a0, st, lim, tasks = {}, {}, {}, []
        data = getattr(members, "data", None)
        for mach in sorted({m.mach for m in report.members}):
            sub = [m for m in members if m.mach == mach]
            K = report.design.controller_for(mach)
            if callable(self.uncertainty):
                unc = self.uncertainty(mach, sub)
            elif isinstance(self.uncertainty, dict):
                unc = self.uncertainty.get(mach)
            elif len({m.alpha0 for m in sub}) >= 2:
                unc = alpha0_set(sub, mach, data=data).with_outputs(K.input_labels).lft()
            else:
                unc = None
            if unc is not None:
                note(f"{report.design.name}: robust margin at Mach {mach:g} (alpha0)")
                a0[mach] = robust_margin(unc, K)  # one parameter: exact (one_parameter_margin)
            want = (req.structural_frequency_pct, req.structural_damping_pct)
            if self.structural and any(v is not None for v in want) and len({m.alpha0 for m in sub}) >= 2:
                note(f"{report.design.name}: robust margin at Mach {mach:g} (structural modes)")
                tasks.append((mach, structural_loop_set(members, mach, K, req, data=data), K))
        # the largest cost of a validation, independent per Mach number: with an executor, every Mach number
        # but the first goes to it while this process computes the first (the same computation either way, one
        # BLAS thread each; a worker's start-up overlaps the first's work)
        margins = side_by_side(
            _structural_margin, [(su, K, self.structural_mu_calls) for _, su, K in tasks], executor=self.executor
        )
        for (mach, su, K), rm in zip(tasks, margins):
            st[mach] = rm
            elastic_w = {p.mode: p.freq_rad_s for p in report.members_at(mach)[0].open_loop.elastic}
            lim[mach] = _limiting_mode(rm, su, K, elastic_w)
        return RobustResult(a0, st, lim)

    def findings(self, report) -> list:
        r = report.results.get(self.name)
        if r is None:
            return []
        req = report.requirements
        if r.missing:
            return [Finding(self.name, WARN, f"robust margin not computed: {r.missing}", requirement="robust_margin")]
        out = []
        k = req.robust_margin
        low = [(rm, m) for m, rm in sorted(r.alpha0.items()) if rm.lower < k]
        if low:
            out.append(
                Finding(
                    self.name,
                    WARN,
                    f"robust margin over the alpha0 spread < {k:g}: "
                    + "; ".join(_interval_text(rm, m, k) for rm, m in low),
                    requirement="robust_alpha0",
                    value=min(rm.lower for rm, _ in low),
                    limit=k,
                )
            )
        k = req.structural_margin
        short = [(rm, m) for m, rm in sorted(r.structural.items()) if rm.lower < k]
        if short:
            worst, at = min(short, key=lambda t: t[0].lower)  # the Mach with the lowest proven bound names the mode
            lab = r.limiting.get(at)
            out.append(
                Finding(
                    self.name,
                    WARN,
                    f"structural robust margin < {k:g} with elastic "
                    f"frequency +-{req.structural_frequency_pct:g} % and damping "
                    f"+-{req.structural_damping_pct:g} % and the alpha0 spread: "
                    + "; ".join(_interval_text(rm, m, k, r.limiting.get(m), report.design.name) for rm, m in short),
                    requirement="robust_structural",
                    mode=lab.label if lab is not None else None,
                    value=worst.lower,
                    limit=k,
                )
            )
        return out

    def summary(self, report) -> dict:
        r = report.results.get(self.name)
        nan = float("nan")
        if r is None:
            return {
                "robust_margin_lower": nan,
                "robust_margin_upper": nan,
                "structural_margin_lower": nan,
                "structural_margin_upper": nan,
                "structural_limited_by": "-",
            }
        lo = lambda d, a: min((getattr(x, a) for x in d.values()), default=nan)  # noqa: E731
        worst = min(r.structural, key=lambda m: r.structural[m].lower, default=None)
        return {
            "robust_margin_lower": lo(r.alpha0, "lower"),
            "robust_margin_upper": lo(r.alpha0, "upper"),
            "structural_margin_lower": lo(r.structural, "lower"),
            "structural_margin_upper": lo(r.structural, "upper"),
            "structural_limited_by": (f"M{worst:g}: {r.limiting[worst].label}" if worst is not None else "-"),
        }

    def passed(self, report) -> str:
        s = self.summary(report)
        parts = []
        if np.isfinite(s["robust_margin_lower"]):
            parts.append(f"robust k in [{s['robust_margin_lower']:.3g}, {s['robust_margin_upper']:.3g}]")
        if np.isfinite(s["structural_margin_lower"]):
            parts.append(f"structural k in [{s['structural_margin_lower']:.3g}, {s['structural_margin_upper']:.3g}]")
        return ", ".join(parts)
