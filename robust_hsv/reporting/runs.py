"""One design's job in a comparison -- synthesize, validate, draw its figures -- as a function an executor can run.

``robust-hsv compare`` maps :func:`design_job` over the specs through an executor
(:mod:`robust_hsv.parallel`): a process pool when more than one core is free, else in process. Designs are
independent, so the results are the same either way (the tests compare them); only the wall time differs.
The job gets everything it needs as arguments (spec, families, flags, the folder for its figures) and returns
picklable results, so it runs in another process or on a Dask worker as well.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path
from robust_hsv._io import atomic_savefig, atomic_write_bytes
from robust_hsv.errors import MissingDependencyError, InputError
from robust_hsv.parallel import InProcessExecutor, check_executor
from robust_hsv.reporting.cache import figure_fingerprint, job_key, storable
from robust_hsv.synthesis.registry import synthesize
from robust_hsv.validation import validate
import concurrent.futures as cf
import os

__all__ = ["JobResult", "design_job", "run_designs", "write_figures", "single_threaded_blas"]


@dataclass
class JobResult:
    """What one design's job made: the design, its report (None when not validated), why not, and timings."""

    name: str
    design: object = None
    report: object = None
    skipped: str = ""  # a missing dependency (the design could not be made here)
    timings: list = field(default_factory=list)
    figures: list = field(default_factory=list)  # file names written into the job's figure folder
    cached: bool = False  # design and report came from the run cache (robust_hsv.reporting.cache)


def design_job(spec, full, fam, *, robust: bool = True, figures_dir=None, cache=None, executor=None) -> JobResult:
    """Synthesize ``spec`` on ``full`` (the whole family), validate on ``fam``, write its figures into
    ``figures_dir`` (None: no figures). A solver's failure is a status in the design; a missing optional
    dependency is ``skipped``; anything else propagates (it is a bug).

    ``cache`` (a :class:`~robust_hsv.reporting.cache.RunCache`, or None) returns the design, report and figures
    of a job whose every input is the same as a stored one's (its key:
    :func:`~robust_hsv.reporting.cache.job_key`; the figures' code is part of the code it names), and stores
    what it computes. ``executor`` (optional) runs the Mach numbers side by side where a job has them to run:
    the validation's structural margins (:func:`~robust_hsv.validation.validate`) and a tuned design's rounds
    (:func:`~robust_hsv.synthesis.registry.synthesize`), with the same result."""
    t = time.perf_counter()
    key = job_key(spec, full, fam, robust=robust) if cache is not None else None
    hit = cache.load(key) if key is not None else None
    if hit is not None:
        out = JobResult(
            spec.name,
            design=hit["design"],
            report=hit["report"],
            cached=True,
            timings=[{"design": spec.name, "stage": "cache", "seconds": time.perf_counter() - t}],
        )
        if figures_dir is None:
            return out
        fkey = figure_fingerprint()
        if hit.get("figures") and hit.get("figure_key") == fkey:  # the PNG files it drew, with these settings
            t = time.perf_counter()
            out.figures = [atomic_write_bytes(Path(figures_dir) / n, b).name for n, b in hit["figures"].items()]
            out.timings.append({"design": out.name, "stage": "figures", "seconds": time.perf_counter() - t})
        else:  # stored without figures (a run with none), or drawn with other settings: drawn, and stored
            _figures(out, figures_dir)
            cache.store(key, {**hit, "figures": _figure_bytes(out, figures_dir), "figure_key": fkey})
        return out
    out = _compute(spec, full, fam, robust, executor)
    _figures(out, figures_dir)
    # only what succeeded, untouched by a time limit (cache.storable): another run need not hit it
    if key is not None and storable(out.design) and out.report is not None:
        cache.store(
            key,
            {
                "design": out.design,
                "report": out.report,
                "figures": _figure_bytes(out, figures_dir) if figures_dir is not None else None,
                "figure_key": figure_fingerprint() if figures_dir is not None else None,
            },
        )
    return out


def _figure_bytes(out: JobResult, figures_dir) -> dict:
    return {n: (Path(figures_dir) / n).read_bytes() for n in out.figures}


def _figures(out: JobResult, figures_dir):
    if figures_dir is not None and out.report is not None:
        t = time.perf_counter()
        out.figures = design_figures(out.report, Path(figures_dir))
        out.timings.append({"design": out.name, "stage": "figures", "seconds": time.perf_counter() - t})


def _compute(spec, full, fam, robust, executor=None) -> JobResult:
    out = JobResult(spec.name)
    t = time.perf_counter()
    try:
        d = synthesize(spec, full, executor=executor)
    except MissingDependencyError as exc:
        out.skipped = str(exc)
        return out
    out.timings.append({"design": spec.name, "stage": "synthesis", "seconds": time.perf_counter() - t})
    out.design = d
    if not d.ok:
        return out
    t = time.perf_counter()
    out.report = validate(d, fam, robust=robust, progress=None, executor=executor)
    out.timings.append({"design": spec.name, "stage": "validation", "seconds": time.perf_counter() - t})
    return out


def run_designs(
    specs, full, fam=None, *, robust: bool = True, figures_dir=None, executor=None, progress=None, cache=None
) -> list:
    """Every spec's :func:`design_job` through ``executor``; the results in the specs' order.

    The way to run a sweep of designs (weights, stations, structures written as specs): independent jobs, so
    any ``concurrent.futures.Executor`` runs them at once -- a process pool (:func:`robust_hsv.parallel.process_pool`),
    a Dask client's ``get_executor()``. ``fam`` (default ``full``) is what the designs are judged on.

    With one spec and a pool for ``executor``, the job runs here and the pool's workers take the Mach numbers
    its synthesis and validation can run side by side (:func:`design_job`; the same result: one design uses
    more than one core).

    Parameters
    ----------
    specs : sequence of specs
    full : Family
        What the designs are made on.
    progress : callable(str), optional
        Called once per design as it finishes (in the order they finish).
    cache : RunCache, optional
        Jobs whose inputs match a stored job's come from it (:func:`design_job`); None (the default): every
        job is computed. ``robust-hsv compare`` passes :func:`~robust_hsv.reporting.cache.default_cache`.
    """
    ex = check_executor(executor)
    fam = full if fam is None else fam
    names = [s.name for s in specs]
    if len(set(names)) != len(names):
        raise InputError(f"run_designs: design names must be unique, got {names}")
    inner = None
    if len(specs) == 1 and executor is not None and not isinstance(ex, InProcessExecutor):
        inner, ex = ex, InProcessExecutor()
    with single_threaded_blas():  # a process pool starts its workers at the first submit: one BLAS thread each
        futs = {
            ex.submit(
                design_job, s, full, fam, robust=robust, figures_dir=figures_dir, cache=cache, executor=inner
            ): s.name
            for s in specs
        }
    done = {}
    try:
        for f in cf.as_completed(futs):
            r = f.result()
            done[r.name] = r
            if progress is not None:
                d = r.design
                what = (
                    "not synthesized" if r.skipped else d.status.value if not d.ok else r.report.judgement.level.value
                )
                took = sum(t["seconds"] for t in r.timings)
                progress(
                    f"[{len(done)}/{len(specs)}] {r.name}: {what} "
                    f"({'from the run cache, ' if r.cached else ''}{took:.1f} s)"
                )
    except BaseException:
        for f in futs:
            f.cancel()
        raise
    return [done[n] for n in names]


def design_figures(report, folder: Path) -> list:
    """A design's figures (closed-loop poles, the broken loop, the disturbance responses, and the mu bound against
    frequency where its robust margins were computed), written one at a time (drawn, saved atomically, closed);
    returns the file names."""
    # matplotlib only when figures are drawn (start-up time of the workers; --no-figures never loads it)
    from robust_hsv.reporting.plots import closed_loop_pole_map, disturbance_responses, loop_bode_nichols

    name = report.design.name
    figs = [
        (f"poles_{name}.png", lambda: closed_loop_pole_map(report)),
        (f"loop_{name}.png", lambda: loop_bode_nichols(report)),
        (f"response_{name}.png", lambda: disturbance_responses(report)),
    ]
    if any(len(rm.mu_curve[0]) for rm in report.structural.values()):
        from robust_hsv.reporting.robust_plots import mu_bound_plot

        figs.append((f"mu_{name}.png", lambda: mu_bound_plot(report)))
    return [p.name for p in write_figures(figs, folder)]


def write_figures(figs, folder: Path, *, dpi: int = 110) -> list:
    """Each ``(file name, draw)`` pair: drawn, saved atomically into ``folder``, closed -- one figure open at a
    time. Returns the paths."""
    import matplotlib  # matplotlib only when figures are drawn (start-up time of the workers)

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # after the backend is chosen

    paths = []
    for fname, draw in figs:
        fig = draw()
        try:
            paths.append(atomic_savefig(fig, Path(folder) / fname, dpi=dpi))
        finally:
            plt.close(fig)
    return paths


class single_threaded_blas:
    """Within the block, processes started from here use one BLAS/OpenMP thread each.

    Measured here (2 cores): one validation takes the same time with one thread as with two, and two at once in
    two such processes finish in the time of one -- with the default threads they fight over the cores instead.
    Only child processes see it (this process's BLAS is already set up).
    """

    _VARS = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")

    def __enter__(self):
        self._old = {k: os.environ.get(k) for k in self._VARS}
        for k in self._VARS:
            os.environ[k] = "1"
        return self

    def __exit__(self, *exc):
        for k, v in self._old.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v
        return False
