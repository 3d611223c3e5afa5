"""The ``robust-hsv`` command line: ``plants``, ``design``, ``compare`` (the main job) and ``prove``.

Exit codes: 0 when the command ran; 1 from ``compare --check`` when a design's
verdict is not PASS (for a user's CI), and from ``prove`` when the box is not proven; 2 for bad input or a
file-system error
(a one-line message on stderr naming the problem, no traceback); 130 when
interrupted. Only the workbench's own errors (:class:`robust_hsv.errors.WorkbenchError`)
and file-system errors become exit 2; any other exception is a bug and shows
its traceback.
"""

from __future__ import annotations

import sys
from pathlib import Path
from robust_hsv._io import RunFolder, atomic_write_text, atomic_savefig
from robust_hsv.cli_parser import build_parser
from robust_hsv.errors import InputError, WorkbenchError
from robust_hsv.model.modes import classify_poles
from robust_hsv.model.plant import family
from robust_hsv.parallel import free_cores, process_pool, stop_pool
from robust_hsv.reporting.cache import default_cache
from robust_hsv.reporting.runs import run_designs, write_figures
from robust_hsv.reporting.html import write_html_report
from robust_hsv.reporting.findings import findings_csv
from robust_hsv.reporting.intervals import intervals_csv
from robust_hsv.reporting.summary import format_summary, recommendation, short_legend, summary_rows
from robust_hsv.reporting.tables import (
    check_readme,
    comparison_rows,
    run_manifest,
    timings_csv,
    update_readme,
    write_tables,
)
from robust_hsv.synthesis import save_design
from robust_hsv.synthesis.specs import (
    default_designs_dir,
    load_spec,
    reference_specs,
    SpecFileError,
    spec_stations,
    synthesize,
)
import dataclasses
import datetime
import json
import time

__all__ = ["main"]


def _count(n: int, noun: str) -> str:
    """'1 design', '11 designs'."""
    return f"{n} {noun}{'' if n == 1 else 's'}"


def _load_specs(args):
    if getattr(args, "specs", None):
        specs = [load_spec(p) for p in args.specs]
        names = [s.name for s in specs]
        dup = sorted({n for n in names if names.count(n) > 1})
        if dup:
            raise SpecFileError(
                f"design name(s) used by more than one spec file: {dup} (each names its output "
                "file <name>.json; rename one)"
            )
        return specs
    return reference_specs(args.designs or default_designs_dir())


def _cmd_design(args) -> int:
    specs = _load_specs(args)
    stations = sorted({x for s in specs for x in spec_stations(s)}) or None
    fam = family(sensor_stations=stations, data=args.data)
    out = Path(args.out) if args.out else Path(args.designs or default_designs_dir()) / "built"
    for spec in specs:
        d = synthesize(spec, fam)
        path = save_design(d, out / f"{d.name}.json")
        print(f"{d.summary()}\n  -> {path}")
    return 0


def _progress(msg: str):
    print(f"  ... {msg}", file=sys.stderr, flush=True)


def _designs_wanted(text: str) -> list:
    """The names of ``--designs A,B``: at least one, none twice."""
    want = [n for n in (x.strip() for x in text.split(",")) if n]
    if not want:
        raise InputError(
            f"--designs {text!r} names no design; give comma-separated names, e.g. --designs lqr_m6,lmi_all"
        )
    twice = sorted({n for n in want if want.count(n) > 1})
    if twice:
        raise InputError(f"--designs names {', '.join(twice)} more than once; give each design once")
    return want


def _cmd_compare(args, argv=()) -> int:
    t0 = time.perf_counter()
    started = datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds")
    # every output is checked before any work, not after it
    if args.update_readme:
        check_readme(args.update_readme)
    want = _designs_wanted(args.designs) if args.designs is not None else None
    if args.jobs is not None and args.jobs < 1:
        raise InputError(f"--jobs must be at least 1, got {args.jobs}")
    cache = None if args.no_cache else default_cache()
    specs = reference_specs(args.designs_dir or default_designs_dir())
    if want is not None:
        have = {s.name: s for s in specs}
        bad = [n for n in want if n not in have]
        if bad:
            raise SpecFileError(f"--designs: unknown design(s) {bad}; the designs folder holds {sorted(have)}")
        specs = [have[n] for n in want]
    if args.station is not None:
        specs = [
            dataclasses.replace(s, station=float(args.station))
            if "station" in {f.name for f in dataclasses.fields(s)}
            else s
            for s in specs
        ]
    stations = sorted({x for s in specs for x in spec_stations(s)}) or None
    # designs are made on the whole family (their design points may lie outside a narrowed run);
    # --machs / --alpha0s narrow what they are judged on
    full = family(sensor_stations=stations, data=args.data)
    fam = family(args.machs, args.alpha0s, sensor_stations=stations, data=args.data)
    run = args._run = RunFolder(args.out)
    with run:
        print(
            f"robust-hsv compare: {_count(len(specs), 'design')} on {_count(len(fam), 'member')} "
            f"(Mach {', '.join(f'{m:g}' for m in fam.machs)}; alpha0 {', '.join(f'{a:g}' for a in fam.alpha0s)} "
            "deg)",
            file=sys.stderr,
        )
        cores = args.jobs if args.jobs is not None else free_cores()
        jobs = min(cores, len(specs))
        stage = run.stage
        figdir = None if args.no_figures else stage
        pool = process_pool(jobs) if jobs > 1 else None
        how = "in this process" if pool is None else f"{jobs} worker processes"
        if len(specs) == 1 and cores > 1 and not args.no_robust and len(fam.machs) > 1:
            # one design alone: its first Mach number's structural margin here, the others' in workers, side by
            # side (run_designs; the same result)
            n = min(len(fam.machs), cores) - 1
            pool = process_pool(n, min_workers=1)
            workers = f"{n} worker process{'es' if n > 1 else ''}"
            how = f"in this process; {workers} for its other Mach numbers' structural margins"
        _progress(f"{_count(len(specs), 'design')}, {how}")
        _progress(
            f"run cache: {cache.folder} (--no-cache computes every design again)"
            if cache is not None
            else "run cache: off"
        )
        try:
            results = run_designs(
                specs,
                full,
                fam,
                robust=not args.no_robust,
                figures_dir=figdir,
                executor=pool,
                progress=_progress,
                cache=cache,
            )
        except BaseException:  # Ctrl-C or an error: no worker goes on with a design nobody waits for
            if pool is not None:
                stop_pool(pool)
            raise
        if pool is not None:
            pool.shutdown(cancel_futures=True)
        done = {r.name: r for r in results}
        reports, failed, skipped, timings, fig_names = [], [], [], [], []
        for spec in specs:  # in the specs' order, whatever order they finished in
            r = done[spec.name]
            timings += r.timings
            fig_names += r.figures
            if r.skipped:
                skipped.append((r.name, r.skipped))
                print(f"  {r.name}: not synthesized -- {r.skipped}", file=sys.stderr)
            elif not r.design.ok:
                failed.append(r.design)
                print(f"  {r.name}: {r.design.status.value} -- {r.design.message}", file=sys.stderr)
            else:
                reports.append(r.report)
        rows = comparison_rows(reports)
        summary = summary_rows(reports)
        print()
        print(format_summary(summary, verbose=args.verbose))
        if not args.verbose and any(len(r["findings"]) > 3 for r in summary):
            print("\n(every finding: --verbose, or findings.csv in the report folder)")
        if summary:
            print("\n" + recommendation(summary, width=120) + "\n\n" + short_legend())
        for d in failed:
            print(f"{d.name}: NOT VALIDATED: synthesis {d.status.value}: {d.message}")
        for name, why in skipped:
            print(f"{name}: NOT SYNTHESIZED: {why}")
        paths = write_tables(rows, stage) + [atomic_write_text(stage / "findings.csv", findings_csv(reports))]
        if not args.no_robust:
            paths.append(atomic_write_text(stage / "robust.csv", intervals_csv(reports)))
        paths += [stage / n for n in fig_names]
        family_figs = []
        if not args.no_figures:
            _progress("writing the family's figures")
            ts = time.perf_counter()
            # one figure open at a time: drawn, written, closed (each design's own came from its job);
            # matplotlib is loaded only when figures are drawn (start-up time, --no-figures)
            from robust_hsv.reporting.plots import pole_map, rms_deflection_plot
            from robust_hsv.reporting.robust_plots import robust_margin_bars

            figs = [("pole_map_open_loop.png", lambda: pole_map(fam))]
            if reports:
                figs.append(("turbulence_deflection.png", lambda: rms_deflection_plot(reports)))
            if not args.no_robust and reports:
                figs.append(("robust_margins.png", lambda: robust_margin_bars(reports)))
            family_figs = write_figures(figs, stage)
            paths += family_figs
            timings.append({"design": "", "stage": "figures", "seconds": time.perf_counter() - ts})
        paths.append(atomic_write_text(stage / "timings.csv", timings_csv(timings)))
        names = [p.name for p in paths] + ["manifest.json", "index.html"]
        manifest = run_manifest(
            argv=argv,
            family=fam,
            rows=rows,
            failed=failed,
            skipped=skipped,
            timings=timings,
            files=names,
            started=started,
        )
        atomic_write_text(stage / "manifest.json", json.dumps(manifest, indent=2) + "\n")
        # the page for a reviewer: everything above in one self-contained file (figures inline)
        write_html_report(
            stage / "index.html",
            reports,
            manifest=manifest,
            not_validated=failed,
            not_synthesized=skipped,
            design_figures={r.name: [stage / n for n in r.figures] for r in results if r.report is not None},
            family_figures=family_figs,
        )
        out = run.commit()
    n = len(names)
    if args.update_readme:
        update_readme(args.update_readme, summary)
        n += 1
    print(
        f"\nwrote {n} files to {out}/ in {time.perf_counter() - t0:.1f} s"
        + (f" (and {args.update_readme})" if args.update_readme else "")
    )
    if args.check:
        bad = [r.design.name for r in reports if not r.passed] + [d.name for d in failed]
        if bad:
            print(f"robust-hsv compare --check: not PASS: {', '.join(bad)}", file=sys.stderr)
            return 1
    return 0


def _cmd_prove(args) -> int:
    """Exit 0 when the box is proven, 1 when it is not (destabilized, or undecided within the budget)."""
    import numpy as np

    from robust_hsv.analysis.branch_bound import BoxProof, ProofResult, prove_box
    from robust_hsv.analysis.closed_lft import lft_closed_loop
    from robust_hsv.analysis.destabilizing import destabilizing_delta
    from robust_hsv.requirements import Requirements
    from robust_hsv.validation.robust import structural_loop_set

    if not (args.k > 0 and args.k < float("inf")):
        raise InputError(f"--k must be a positive finite box size (1 is the structural set), got {args.k:g}")
    if args.max_steps < 1:
        raise InputError(f"--max-steps must be at least 1, got {args.max_steps}")
    have = {s.name: s for s in reference_specs(args.designs_dir or default_designs_dir())}
    if args.design not in have:
        raise SpecFileError(f"unknown design {args.design!r}; the designs folder holds {sorted(have)}")
    spec = have[args.design]
    fam = family(sensor_stations=spec_stations(spec) or None, data=args.data)
    if args.mach not in fam.machs:
        raise InputError(f"--mach {args.mach:g}: the family holds Mach {', '.join(f'{m:g}' for m in fam.machs)}")
    t0 = time.perf_counter()
    d = synthesize(spec, fam)
    if not d.ok:
        raise InputError(f"{spec.name}: synthesis {d.status.value}: {d.message}; nothing to prove")
    t1 = time.perf_counter()
    req = Requirements()
    K = d.controller_for(args.mach)
    su = structural_loop_set(fam, args.mach, K, req, data=fam.data)
    cl = lft_closed_loop(su, K)
    # a destabilizing point first, as the validation searches (vertices, rays, inside the box): branch-and-bound
    # only finds one where a sub-box's middle is unstable
    t_bad, d_bad, how = destabilizing_delta(cl, k_max=args.k)
    if d_bad is not None and t_bad <= args.k:
        pr = BoxProof(args.k, ProofResult.DESTABILIZED, np.asarray(d_bad, float))
        how = f"found by the destabilizing search ({how}) at size {t_bad:.4g}"
    else:
        pr = prove_box(cl, args.k, max_steps=args.max_steps)
        how = "the middle of a sub-box"
    took = time.perf_counter() - t1
    box = (
        f"elastic frequency +-{args.k * req.structural_frequency_pct:g} %, damping "
        f"+-{args.k * req.structural_damping_pct:g} %, the alpha0 spread x{args.k:g}"
    )
    print(
        f"robust-hsv prove: {spec.name} at Mach {args.mach:g} (synthesized in {t1 - t0:.1f} s), the structural "
        f"set scaled by k = {args.k:g} ({box})"
    )
    work = f"{pr.steps} D-G minimizations, {pr.leaves} box{'es' if pr.leaves != 1 else ''}, {took:.1f} s"
    if pr.result is ProofResult.PROVEN:
        print(
            f"PROVEN: stable on the whole box, every frequency certified on every sub-box ({work}); "
            f"k_struct >= {args.k:g}"
        )
        return 0
    if pr.result is ProofResult.DESTABILIZED:
        at = ", ".join(f"{p.name} = {v:+.3g}" for p, v in zip(su.params, pr.delta) if v != 0) or "the box's centre"
        print(f"DESTABILIZED: unstable at a point of the box, {how}: {at} ({took:.1f} s); k_struct < {args.k:g}")
        return 1
    print(f"UNDECIDED: the budget ran out ({work}); give --max-steps more, or a smaller --k")
    return 1


def _cmd_plants(args) -> int:
    out_dir = Path(args.out)
    if out_dir.exists() and not out_dir.is_dir():  # said before the tables, not after them
        raise InputError(f"--out {args.out}: is a file; a folder for the pole map is expected")
    fam = family(args.machs, args.alpha0s, data=args.data)
    print(f"robust-hsv plants: {len(fam)} members from {fam.data.folder} (data identity {fam.data.identity[:12]})")
    for m in fam:
        t = classify_poles(m.sys)
        print()
        print(
            t.format(
                f"{m.name} deg: pitch root {t.pitch.s.real:+.4f} rad/s, "
                f"min elastic damping {100 * t.min_elastic_damping:.2f} %"
            )
        )
    out = out_dir / "pole_map.png"
    from robust_hsv.reporting.plots import pole_map  # matplotlib only when a figure is drawn (start-up time)

    fig = pole_map(fam)
    atomic_savefig(fig, out, dpi=130)
    print(f"\nwrote {out}")
    return 0


def main(argv=None) -> int:
    """Entry point of the ``robust-hsv`` console script (the objects compare makes come from
    :func:`robust_hsv.reporting.runs.run_designs`, for callers that want them rather than the files)."""
    import matplotlib  # only the commands that draw load matplotlib (start-up time)

    matplotlib.use("Agg")  # files only: no window, on any machine
    parser = build_parser()
    argv = sys.argv[1:] if argv is None else list(argv)
    args = parser.parse_args(argv)
    try:
        if args.command == "plants":
            return _cmd_plants(args)
        if args.command == "design":
            return _cmd_design(args)
        if args.command == "compare":
            return _cmd_compare(args, argv)
        if args.command == "prove":
            return _cmd_prove(args)
    except WorkbenchError as exc:  # the workbench's own errors: the message names the problem
        print(f"robust-hsv {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:  # the file system said no (the message names the path)
        print(f"robust-hsv {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        run = getattr(args, "_run", None)
        if run is None:
            where = "nothing was written"
        elif run.committed:
            where = f"{run.out}/ holds this run's report"
        else:
            where = f"{run.out}/ is as it was before this run (its partial output was discarded)"
        print(f"robust-hsv {args.command}: interrupted; {where}", file=sys.stderr)
        return 130
    parser.error(f"unknown command {args.command!r}")
    return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
