"""The station sweep: the same structure tuned at several sensor stations.

Part of :mod:`robust_hsv.synthesis.tuned` (the package docstring says what the method does).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from robust_hsv.synthesis.common import SynthesisInputError
from robust_hsv.synthesis.tuned.spec import TunedSpec
from robust_hsv.synthesis.tuned.designer import design_tuned
from robust_hsv.model.plant import family
from robust_hsv.parallel import run_map
import dataclasses as dc


@dataclass(frozen=True)
class StationSweep:
    """The tuned structure's worst normalized shortfall against the sensor station.

    Attributes
    ----------
    stations : tuple of float
        The swept station (in): the only one, or the second of a blend (the first stays ``fixed``).
    fixed : float or None
    objective : tuple of float
        Worst shortfall after tuning at each station (<= 0: every target met); ``inf`` where no
        stabilizing point was found.
    binding : tuple of str
        The requirement and member that bind there (or why nothing was tuned), as the reports print it.
    parameters : tuple of dict
    binding_requirement : tuple of str or None
        The binding requirement's name at each station (None where nothing was tuned).
    """

    stations: tuple
    fixed: float | None
    objective: tuple
    binding: tuple
    parameters: tuple
    binding_requirement: tuple = ()

    @property
    def best(self) -> float:
        """The station with the smallest worst shortfall."""
        return self.stations[int(np.argmin(self.objective))]


def _station_point(args):
    """One point of a station sweep (top-level: an executor may run it elsewhere): the tuned design there."""
    fam, sp = args
    return design_tuned(fam, sp)


def station_sweep(spec: TunedSpec, stations, *, members=None, data=None, progress=None, executor=None) -> StationSweep:
    """Re-tune ``spec``'s structure with its (last) sensor station moved through ``stations``.

    Parameters
    ----------
    spec : TunedSpec
        One station: that one is swept. Two (a blend): the second is swept, the first kept.
    stations : sequence of float
        Stations in inches (inside the mode-shape data, 47..1711 in).
    members : callable(stations) -> Family, optional
        Builds the members for given sensor stations; default every member of
        ``family(sensor_stations=..., data=data)``.
    progress : callable(str), optional
    executor : concurrent.futures.Executor, optional
        Tunes the stations at once (:mod:`robust_hsv.parallel`); default one after the other, here.

    Returns
    -------
    StationSweep
        Each point is a full ``design_tuned`` run (the spec's starts and budget): a sweep of n stations
        costs n designs.
    """
    if not isinstance(spec, TunedSpec):
        raise TypeError(f"station_sweep takes a TunedSpec, got {type(spec).__name__}")
    xs = [float(x) for x in stations]
    if not xs:
        raise SynthesisInputError("station_sweep needs at least one station")
    fixed = spec.stations[0] if len(spec.stations) == 2 else None
    build = members or (lambda st: family(sensor_stations=list(st), data=data))
    jobs = []
    for x in xs:
        st = (x,) if fixed is None else (fixed, x)
        if fixed is not None and x == fixed:
            jobs.append(None)
            continue
        jobs.append((build(st), dc.replace(spec, stations=st, name=f"{spec.name}-x{x:g}".replace(".", "p"))))
    done = iter(run_map(_station_point, [j for j in jobs if j is not None], executor=executor))
    obj, bind, pars, req = [], [], [], []
    for x, j in zip(xs, jobs):
        if j is None:
            obj.append(math.inf), bind.append("same station twice"), pars.append({}), req.append(None)
            continue
        d = next(done)
        if progress:
            progress(f"station {x:g} in: worst shortfall {d.diagnostics['objective']:.3g} ({d.status.value})")
        obj.append(d.diagnostics["objective"] if d.ok else math.inf)
        bind.append(d.diagnostics["binding"] if d.ok else d.message)
        req.append(d.diagnostics.get("binding_requirement") if d.ok else None)
        pars.append(dict(d.diagnostics.get("parameters", {})))
    return StationSweep(tuple(xs), fixed, tuple(obj), tuple(bind), tuple(pars), tuple(req))
