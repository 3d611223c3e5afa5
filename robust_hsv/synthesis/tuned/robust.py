"""Robust tuning against the structural set: tune, search the set for the worst plant, add it, tune again.

Part of :mod:`robust_hsv.synthesis.tuned` (the package docstring says what the method does). What MATLAB's
``systune`` does for models with real uncertain parameters: the tuning sees a finite set of plants (the
members, then the worst cases found so far); an analysis step searches the whole parameter box for the point
that violates the goals most and adds it; this repeats until the analysis finds nothing. Here the analysis is
the validation's own destabilizing searches (:func:`~robust_hsv.analysis.destabilizing.destabilizing_delta`:
worst vertices of every closed-loop mode and an ascent inside the box; then
:func:`~robust_hsv.analysis.destabilizing.interior_search`, gradient ascent inside the box) on the loop closed with the
uncertainty set (:func:`~robust_hsv.uncertainty.structural_set`) scaled by ``k``; the plants it adds are held
to closed-loop stability with a little damping (``min_damping``). Nothing here proves the margin: the
validation's certified mu bound does, afterwards.
"""

from __future__ import annotations

import numpy as np

from robust_hsv.analysis.closed_lft import lft_closed_loop
from robust_hsv.analysis.mu import mu_lower_margin
from robust_hsv.analysis.destabilizing import destabilizing_delta, interior_search
from robust_hsv.parallel import side_by_side
from robust_hsv.requirements import Requirements
from robust_hsv.synthesis.common import SynthesisInputError
from robust_hsv.synthesis.tuned.objective import TuningProblem
from robust_hsv.synthesis.tuned.spec import TunedSpec
from robust_hsv.synthesis.tuned.structure import controller_from_values
from robust_hsv.uncertainty import structural_set

__all__ = ["robust_tune", "worst_points", "structural_sets", "add_spec_points"]


def worst_points(sets: dict, K, k: float, *, executor=None) -> list:
    """Per Mach number, the smallest destabilizing point of the set scaled by ``k``, and that point pushed out
    to the k box.

    ``sets`` maps Mach -> the structural AffineModel (all outputs); K the controller. Returns a list of dicts
    ``{mach, size, found_by, delta}``, two per Mach number where a point was found: the point itself
    (``size`` its max |delta_i|, where it destabilizes) and the point scaled to size ``k`` and clipped to the
    box (a worse plant in the same direction, when stability is monotone along it; it need not be: a vertex
    of the 1.6 box can be stable where the same vertex of the 1.2 box is not, so the point itself is kept
    too). Empty where no point of the k box destabilizes the loop (the search's answer, not a proof).
    ``executor`` (optional): the Mach numbers side by side, the first here
    (:func:`~robust_hsv.parallel.side_by_side`; the same result).
    """
    found = side_by_side(_worst_at, [(mach, model, K, k) for mach, model in sorted(sets.items())], executor=executor)
    return [pt for pts in found for pt in pts]


def _worst_at(task) -> list:
    """:func:`worst_points` at one Mach number (a module-level function: a process pool's worker runs it)."""
    mach, model, K, k = task
    cl = lft_closed_loop(model.with_outputs(K.input_labels).lft(), K)
    t, delta, how = destabilizing_delta(cl)  # as the validation searches (its levels reach past k)
    # and inside the box, where modes line up (the validation's interior search, here from half the box
    # up, following the mode where the mu bound peaks on its grid: _peak_frequency)
    t_in, d_in = interior_search(cl, 0.5 * min(t, k), min(t, k), _peak_frequency(cl))
    if t_in < t:
        t, delta, how = t_in, d_in, "gradient ascent"
    if delta is None or not t <= k:
        return []
    out = [{"mach": float(mach), "size": float(t), "found_by": how, "delta": np.asarray(delta, float)}]
    if 0 < t < k:
        out.append(
            {
                "mach": float(mach),
                "size": float(t),
                "found_by": f"{how}, pushed to k",
                "delta": np.clip(delta * (k / t), -k, k),
            }
        )
    return out


def _peak_frequency(cl) -> float:
    """Where the mu bound peaks (rad/s): the grid pass of :func:`mu_lower_margin` (8 D-G minimizations, each
    certificate bounding the rest of the grid, not converged) and one step of its coverage, not the whole
    certified coverage, which would take several seconds more and prove nothing the tuner uses. 0 where there
    is no peak (a loop unstable at the centre)."""
    w = mu_lower_margin(cl, max_calls=8, max_steps=1, converge=False).peak_freq_rad_s
    return float(w) if np.isfinite(w) else 0.0


def _named(model, delta) -> dict:
    return {p.name: float(v) for p, v in zip(model.params, delta) if v != 0.0}


def structural_sets(members, *, data=None, requirements: Requirements | None = None) -> dict:
    """Mach -> the structural set (:func:`~robust_hsv.uncertainty.structural_set`, all outputs) of every Mach
    number among ``members``, by the Requirements' percentages (default: the validation's)."""
    req = requirements or Requirements()
    return {
        mach: structural_set(
            members, mach, frequency_pct=req.structural_frequency_pct, damping_pct=req.structural_damping_pct, data=data
        )
        for mach in sorted({m.mach for m in members})
    }


def _add(prob, sets, added, mach, delta, origin, min_damping):
    name = f"M{mach:g} point {len(added) + 1}"
    prob.add_point(name, sets[mach].at(delta, extrapolate=True), min_damping)
    added.append({"name": name, "mach": mach, "origin": origin, "delta": _named(sets[mach], delta)})


def add_spec_points(prob: TuningProblem, spec: TunedSpec, sets: dict) -> list:
    """Add the spec's ``robust.points`` of the Mach numbers in ``sets`` to ``prob`` (before the first search);
    returns their records (name, Mach, origin 'spec', delta by parameter)."""
    added = []
    for pt in spec.robust["points"]:
        if pt["mach"] in sets:  # a point of a Mach number this group does not fly (a scheduled design) is skipped
            _add(
                prob,
                sets,
                added,
                pt["mach"],
                _delta_vector(sets[pt["mach"]], pt["delta"], spec),
                "spec",
                spec.robust["min_damping"],
            )
    return added


def robust_tune(prob: TuningProblem, spec: TunedSpec, sets: dict, x, search, *, added=(), executor=None):
    """The robust-tuning rounds from the tuned point ``x``: (x, diagnostics).

    Parameters
    ----------
    prob : TuningProblem
        Over the members (and the points added so far); the worst cases found are added to it
        (:meth:`TuningProblem.add_point`).
    spec : TunedSpec
        With its ``robust`` table.
    sets : dict
        Mach -> structural set (:func:`structural_sets`).
    x : ndarray
        The start (free parameters scaled to [0, 1]), tuned already.
    search : callable
        ``search(prob, x0, budget) -> (x, worst shortfall)``: one local search.
    added : sequence of dict
        The points added before (:func:`add_spec_points`).
    executor : concurrent.futures.Executor, optional
        Each round's analysis with its Mach numbers side by side (:func:`worst_points`).

    Returns
    -------
    x : ndarray
    diag : dict
        ``k``, ``iterations`` (per round: the worst shortfall tuned to, and the points its analysis found:
        Mach, size, which search, the point's nonzero parameters), ``points`` (every plant added, in order),
        ``converged`` (the last round's analysis found nothing).
    """
    rob = spec.robust
    k = rob["k"]
    added = list(added)
    rounds = []
    for it in range(rob["iterations"] + 1):
        K = controller_from_values(spec, prob.values(x))
        found = worst_points(sets, K, k, executor=executor)
        rounds.append(
            {
                "round": it,
                "worst_shortfall": float(prob.shortfalls(x).max()),
                "found": [
                    {
                        "mach": f["mach"],
                        "size": f["size"],
                        "found_by": f["found_by"],
                        "delta": _named(sets[f["mach"]], f["delta"]),
                    }
                    for f in found
                ],
            }
        )
        if not found or it == rob["iterations"]:
            break
        for f in found:
            _add(prob, sets, added, f["mach"], f["delta"], f"round {it}", rob["min_damping"])
        x, _ = search(prob, x, rob["max_evaluations"])
    return x, {"k": k, "iterations": rounds, "points": added, "converged": not rounds[-1]["found"]}


def _delta_vector(model, named: dict, spec: TunedSpec) -> np.ndarray:
    names = [p.name for p in model.params]
    unknown = sorted(set(named) - set(names))
    if unknown:
        raise SynthesisInputError(
            f"tuned spec {spec.name!r}: robust.points names {unknown}, not parameters of the structural set ({names})"
        )
    return np.array([named.get(n, 0.0) for n in names])
