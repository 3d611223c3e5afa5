"""The workbench's benchmark table: every target, its measured value, and where the time goes.

Run on demand (never in the tests; these machines are shared and noisy):

    python benchmarks/run.py            # everything, about 10 minutes on 2 cores
    python benchmarks/run.py --quick    # smaller sizes, no second compare run, about 3 minutes
    python benchmarks/run.py --json out.json

Each section measures its baseline in the same run and prints ratios against it; growth is fitted as a power
law (time ~ N^p) over the sizes run. The JSON holds every number printed and the machine it ran on.
"""

from __future__ import annotations

import argparse
import csv
import os
import json
import platform
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

import robust_hsv as rh
from robust_hsv.analysis.loops import closed_loop
from robust_hsv.parallel import free_cores
from robust_hsv.analysis.closed_lft import lft_closed_loop
from robust_hsv.analysis.montecarlo import monte_carlo
from robust_hsv.synthesis.specs import default_designs_dir, load_spec, synthesize

from bench_threads import blas_threads_section  # benchmarks/ is on the path (this script's folder)

OUT: dict = {}


def _t(fn, *a, **k):
    t0 = time.perf_counter()
    r = fn(*a, **k)
    return time.perf_counter() - t0, r


def _slope(xs, ts) -> float:
    """Exponent p of t ~ x^p, least squares in log-log."""
    x, t = np.log(np.asarray(xs, float)), np.log(np.asarray(ts, float))
    return float(np.polyfit(x, t, 1)[0]) if len(xs) > 1 else float("nan")


def _row(*cols, widths=(34, 12, 12, 10, 30)):
    print("".join(f"{str(c):<{w}}" if i == 0 else f"{str(c):>{w}}" for i, (c, w) in enumerate(zip(cols, widths))))


def _lqr():
    return rh.design_lqr(
        rh.family(machs=[6], alpha0s=[2]), rh.LQRSpec(design_point=(6, 2), Q={"theta": 100, "thetadot": 1})
    )


# ----------------------------------------------------------------------------- sections


def validation_throughput(Ns):
    print("\n== validation throughput: closed-loop stability of N sampled members (Mach 10, 9 parameters) ==")
    fam = rh.family(machs=[10])
    K = _lqr().controller
    am = rh.uncertain_plant(fam, elastic_frequency_pct=5, propulsive_gain_pct=20)
    unc = am.lft()
    cl = lft_closed_loop(unc, K)
    rng = np.random.default_rng(0)
    d200 = rng.uniform(-1, 1, size=(200, len(unc.params)))
    t_loop, _ = _t(lambda: [np.linalg.eigvals(closed_loop(am.at(x), K).A).real.max() for x in d200])
    t_loop /= 200
    A = cl.A_at(rng.uniform(-1, 1, size=(2000, len(unc.params))))
    t_eig, _ = _t(np.linalg.eigvals, A)
    t_eig /= 2000
    _row("N", "total s", "ms/sample", "x floor", "x python-control loop")
    rows = []
    for n in Ns:
        t, r = _t(monte_carlo, unc, K, n, seed=1)
        rows.append(
            {
                "N": n,
                "seconds": t,
                "ms_per_sample": 1e3 * t / n,
                "vs_eigvals": t / n / t_eig,
                "vs_loop": t / n / t_loop,
                "unstable": r.n_unstable,
            }
        )
        _row(n, f"{t:.3f}", f"{1e3 * t / n:.4f}", f"{t / n / t_eig:.2f}", f"{t / n / t_loop:.3f}")
    p = _slope([r["N"] for r in rows], [r["seconds"] for r in rows])
    print(
        f"baselines (this run): python-control loop {1e3 * t_loop:.3f} ms/sample, bare batched eigvals "
        f"{1e3 * t_eig:.4f} ms/sample; growth t ~ N^{p:.2f}"
    )
    OUT["validation"] = {"rows": rows, "loop_ms": 1e3 * t_loop, "eigvals_ms": 1e3 * t_eig, "exponent": p}


def lmi_scaling(counts, full: bool):
    print("\n== LMI multi-model state feedback: vertices (alpha0 grid per Mach, all vertices), 10-state model ==")
    base = load_spec(default_designs_dir() / "lmi_all.toml")
    import dataclasses

    rows = []
    _row("vertices", "build s", "solve s", "total s", "status")
    for v in counts:
        a0 = np.linspace(-1, 3, v // 2)
        t_b, fam = _t(rh.family, alpha0s=list(a0))
        spec = dataclasses.replace(base, vertices="all", name=f"lmi_v{v}")
        t, d = _t(synthesize, spec, fam)
        dg = d.diagnostics
        rows.append(
            {
                "vertices": v,
                "build_s": t_b + dg.get("build_time_s", 0.0),
                "compile_s": dg.get("compile_time_s"),
                "solver_s": dg.get("solver_time_s"),
                "total_s": t + t_b,
                "status": d.status.value,
            }
        )
        _row(
            v,
            f"{rows[-1]['build_s']:.2f}",
            f"{dg.get('solve_time_s', float('nan')):.2f}",
            f"{t + t_b:.2f}",
            d.status.value,
        )
    p = _slope([r["vertices"] for r in rows], [r["total_s"] for r in rows])
    print(f"growth t ~ V^{p:.2f}")
    OUT["lmi"] = {"rows": rows, "exponent": p}
    if full:
        print("\n-- lmi_full (20 states, 4 vertices, guaranteed cost on the central path): where the time goes --")
        spec = load_spec(default_designs_dir() / "lmi_full.toml")
        fam = rh.family()
        t, d = _t(synthesize, spec, fam)
        dg = d.diagnostics
        res = {
            "central_path": {
                "total_s": t,
                "lmi_data_s": dg.get("compile_time_s"),
                "newton_s": dg.get("solver_time_s"),
                "newton_steps": dg.get("newton_steps"),
                "status": d.status.value,
            }
        }
        print(
            f"central path total {t:6.2f} s: affine LMI data {dg.get('compile_time_s', 0):.2f} s, Newton "
            f"{dg.get('solver_time_s', 0):.2f} s ({dg.get('newton_steps')} steps) -> {d.status.value}"
        )
        OUT["lmi_full"] = res
        tgt = res["central_path"]["total_s"]
        print(f"target <= 3 s: {'met' if tgt <= 3 else f'missed by {tgt - 3:.1f} s'}")


def hinf_cost():
    print("\n== H-infinity: sb10ad direct against control.hinfsyn (same balanced plant); the gamma searches ==")
    import control as ct

    from robust_hsv.scaling import balancing_scaling
    from robust_hsv.synthesis import design_model, mixed_sensitivity
    from robust_hsv.synthesis._slycot import SlycotTimeout, hinf_sb10ad, run_with_timeout

    spec = load_spec(default_designs_dir() / "hinf_m10_x735.toml")
    fam = rh.family(sensor_stations=(spec.station,))
    m = fam.at(*spec.design_point)
    W1, W2, W3 = spec.weights()
    dm = design_model(m, elastic_modes=spec.elastic_modes, h=spec.h, outputs=["theta_x735", "q_x735"])
    gp = mixed_sensitivity(dm.sys, station=spec.station, W1=W1, W2=W2, W3=W3, measure=spec.measure, noise=spec.noise)
    P = balancing_scaling(gp.P.A).system(gp.P)
    t_d = min(_t(hinf_sb10ad, P.A, P.B, P.C, P.D, ncon=1, nmeas=len(gp.y))[0] for _ in range(3))

    def lib():
        return float(ct.hinfsyn(P, len(gp.y), 1)[2])

    try:
        t_l, g = _t(run_with_timeout, lib, timeout=60)
    except SlycotTimeout:
        t_l, g = float("nan"), "timeout"
    t_hinf, _ = _t(synthesize, spec, fam)
    t_state, ds = _t(synthesize, load_spec(default_designs_dir() / "hinf_state_m6.toml"), rh.family())
    print(f"sb10ad bracketed (ours) {t_d:.4f} s; control.hinfsyn {t_l:.4f} s (gamma {g}); ratio {t_d / t_l:.3f}")
    print(
        f"design_hinf hinf_m10_x735 whole (plant, weights, checks, sb10ad, norm check) {t_hinf:.3f} s; "
        f"hinf_state_m6 (Riccati bisection, {ds.diagnostics.get('riccati_solves', '?')} solves) {t_state:.3f} s"
    )
    OUT["hinf"] = {"sb10ad_s": t_d, "hinfsyn_s": t_l, "design_hinf_s": t_hinf, "design_hinf_state_s": t_state}


def tuner_cost():
    print("\n== the fixed-structure tuner: cost per evaluation (10 members) and per design ==")
    from robust_hsv.synthesis.tuned import TuningProblem

    spec = load_spec(default_designs_dir() / "tuned_blend.toml")
    fam = rh.family(sensor_stations=spec.sensor_stations())
    t_p, prob = _t(TuningProblem, fam, spec)
    vals = {p.name: p.start for p in prob.params}
    n = 30
    t_fast = _t(lambda: [prob.evaluate(vals, exact=False) for _ in range(n)])[0] / n
    t_exact = _t(lambda: [prob.evaluate(vals, exact=True) for _ in range(n)])[0] / n
    t_d, d = _t(synthesize, spec, fam)
    ev = d.diagnostics.get("evaluations", float("nan"))
    print(
        f"setup (plant responses on the grids) {t_p:.2f} s; one evaluation {1e3 * t_fast:.1f} ms grid only, "
        f"{1e3 * t_exact:.1f} ms with the eigenvalue cross-check; tuned_blend {t_d:.2f} s ({ev} evaluations)"
    )
    OUT["tuner"] = {
        "setup_s": t_p,
        "eval_ms": 1e3 * t_fast,
        "eval_exact_ms": 1e3 * t_exact,
        "design_s": t_d,
        "evaluations": ev,
    }


def compare_stages(also_serial: bool, cache_dir):
    """``cache_dir``: an empty run cache of this benchmark's own. The cold run fills it, the warm run (nothing
    changed: the engineer's loop after a look at the report) reads it; the serial run reads and writes none."""
    print("\n== robust-hsv compare (default run, figures included): wall time and where it goes ==")
    res = {}
    runs = [("cold", []), ("warm", [])] + ([("serial", ["--jobs", "1", "--no-cache"])] if also_serial else [])
    env = {**os.environ, "ROBUST_HSV_CACHE_DIR": str(cache_dir)}
    for key, args in runs:
        wall, rows, page_mb = _compare_wall(args, env)
        by = {}
        for row in rows:
            if row["design"]:
                d = by.setdefault(row["design"], {})
                d[row["stage"]] = d.get(row["stage"], 0.0) + float(row["seconds"])
        per = {name: sum(st.values()) for name, st in by.items()}
        res[key] = {
            "wall_s": wall,
            "stages_s": _stages(rows),
            "per_design_s": per,
            "per_design_stages_s": by,
            "page_mb": page_mb,
        }
        what = {
            "cold": "default (worker processes), empty run cache",
            "warm": "default again, every design from the run cache",
            "serial": "--jobs 1 --no-cache (in process)",
        }[key]
        print(
            f"{what}: {wall:.1f} s wall; "
            + ", ".join(f"{k} {v:.1f} s" for k, v in res[key]["stages_s"].items())
            + " (summed over designs)"
        )
        print("  per design: " + ", ".join(f"{k} {v:.1f}" for k, v in sorted(per.items(), key=lambda t: -t[1])))
    if "serial" in res:
        print(f"speed-up of the worker pool: {res['serial']['wall_s'] / res['cold']['wall_s']:.2f}x")
    print(f"speed-up of the run cache (warm against cold): {res['cold']['wall_s'] / res['warm']['wall_s']:.1f}x")
    OUT["compare"] = res


def dask_speedup(n: int):
    print(f"\n== Dask: a {n:,}-sample Monte Carlo on a LocalCluster, 2 workers against 1 ==")
    try:
        import distributed
    except ImportError:
        print("dask[distributed] not installed (pip install 'robust_hsv[dask]'): skipped")
        return
    fam = rh.family(machs=[10])
    K = _lqr().controller
    unc = rh.uncertain_plant(fam, elastic_frequency_pct=5, propulsive_gain_pct=20).lft()
    times = {}
    for w in (1, 2):
        with (
            distributed.LocalCluster(
                n_workers=w,
                threads_per_worker=1,
                processes=True,
                dashboard_address=None,
                env={"OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1"},
            ) as lc,
            distributed.Client(lc) as c,
        ):
            monte_carlo(unc, K, 2000, seed=0, executor=c.get_executor())  # warm the workers
            times[w], r = _t(monte_carlo, unc, K, n, seed=2, chunk=5000, executor=c.get_executor())
        print(f"{w} worker(s): {times[w]:.2f} s ({r.n_unstable} unstable)")
    print(f"speed-up 2 workers / 1: {times[1] / times[2]:.2f}x (in-process baseline is the validation table above)")
    OUT["dask"] = {"n": n, "one_worker_s": times[1], "two_workers_s": times[2], "speedup": times[1] / times[2]}


_MEM_CHILD = """
import resource, sys, time
import robust_hsv as rh
from robust_hsv.analysis.montecarlo import monte_carlo
n = int(sys.argv[1])
fam = rh.family(machs=[10])
spec = rh.LQRSpec(design_point=(6, 2), Q={'theta': 100, 'thetadot': 1})
K = rh.design_lqr(rh.family(machs=[6], alpha0s=[2]), spec).controller
unc = rh.uncertain_plant(fam, elastic_frequency_pct=5, propulsive_gain_pct=20).lft()
t0 = time.perf_counter()
r = monte_carlo(unc, K, n, seed=4)
print(time.perf_counter() - t0, resource.getrusage(resource.RUSAGE_SELF).ru_maxrss, r.n_unstable, r.worst_abscissa)
"""


def memory(n: int):
    print(f"\n== memory: {n:,} Monte Carlo samples streamed in one process (peak resident set) ==")
    r = subprocess.run([sys.executable, "-c", _MEM_CHILD, str(n)], capture_output=True, text=True)
    if r.returncode != 0:
        raise SystemExit(r.stderr[-2000:])
    t, kb, unst, worst = r.stdout.split()
    mb = int(kb) / 1024
    print(
        f"{float(t):.1f} s, peak RSS {mb:.0f} MiB ({unst} unstable, worst abscissa {float(worst):.3g} 1/s); "
        f"target <= 1024 MiB: {'met' if mb <= 1024 else 'missed'}"
    )
    OUT["memory"] = {"n": n, "seconds": float(t), "peak_rss_mib": mb}


def structural_margin_stages(names):
    """Where a structural margin's time goes, per design and Mach: the destabilizing search,
    the mu bound (grid pass and certificate chain), against a baseline measured on the same loop in the same
    run (1000 closed-loop eigenvalue problems, stacked)."""
    from robust_hsv.analysis.mu import mu_lower_margin
    from robust_hsv.analysis.destabilizing import destabilizing_delta
    from robust_hsv.synthesis.specs import reference_specs, spec_stations
    from robust_hsv.uncertainty import uncertain_plant

    print("\n== structural margin: time per stage (search, mu bound) against 1000 stacked eigenvalue problems ==")
    _row(
        "design, Mach",
        "search s",
        "mu bound s",
        "certs",
        "interval, ratio to baseline (search, mu)",
        widths=(26, 10, 12, 7, 50),
    )
    specs = {s.name: s for s in reference_specs()}
    fam = rh.family(sensor_stations=sorted({x for s in specs.values() for x in spec_stations(s)}))
    rows = []
    for name in names:
        d = synthesize(specs[name], fam)
        for mach in (6.0, 10.0):
            K = d.controller_for(mach)
            model = uncertain_plant(fam, mach, elastic_frequency_pct=10, elastic_damping_pct=50)
            cl = lft_closed_loop(model.with_outputs(K.input_labels).lft(), K)
            rng = np.random.default_rng(0).uniform(-1, 1, (1000, len(cl.reps)))
            t_base, _ = _t(cl.abscissa, rng)
            t_s, (up, _, how) = _t(destabilizing_delta, cl)
            t_m, mb = _t(mu_lower_margin, cl, floor=1 / up if np.isfinite(up) else 0.0, max_calls=8, beta_min=0.1)
            rows.append(
                {
                    "design": name,
                    "mach": mach,
                    "search_s": t_s,
                    "mu_s": t_m,
                    "certificates": len(mb.intervals),
                    "lower": mb.margin,
                    "upper": up,
                    "baseline_s": t_base,
                }
            )
            _row(
                f"{name} M{mach:g}",
                f"{t_s:.2f}",
                f"{t_m:.2f}",
                len(mb.intervals),
                f"[{mb.margin:.3f}, {up:.3f}], {t_s / t_base:.0f}x, {t_m / t_base:.0f}x",
                widths=(26, 10, 12, 7, 50),
            )
    OUT["structural_margin_stages"] = rows


def structural_margin_times() -> dict:
    """Every reference design's structural margin per Mach number, timed as the validation computes it
    (``robust_margin`` on the structural loop set, ``RobustMetric``'s budget of mu refinements, one BLAS
    thread), against a baseline on the same loop in the same run (1000 closed-loop eigenvalue problems,
    stacked). Returns the targets' (value, where) entries for the median and the slowest."""
    from robust_hsv.analysis.robust_margin import robust_margin
    from robust_hsv.parallel import one_blas_thread
    from robust_hsv.synthesis.specs import reference_specs, spec_stations
    from robust_hsv.validation.robust import RobustMetric, structural_loop_set

    print("\n== structural margin per design and Mach (as the validation computes it) ==")
    _row("design, Mach", "seconds", "baseline", "ratio", "interval", widths=(30, 10, 10, 8, 30))
    specs = reference_specs()
    fam = rh.family(sensor_stations=sorted({x for s in specs for x in spec_stations(s)}))
    req, calls, rows = rh.Requirements(), RobustMetric().structural_mu_calls, []
    for spec in specs:
        d = synthesize(spec, fam)
        if not d.ok:
            continue
        for mach in fam.machs:
            K = d.controller_for(mach)
            su = structural_loop_set(fam, mach, K, req, data=fam.data)
            cl = lft_closed_loop(su, K)
            pts = np.random.default_rng(0).uniform(-1, 1, (1000, len(cl.reps)))
            with one_blas_thread():
                t_base, _ = _t(cl.abscissa, pts)
                t, rm = _t(robust_margin, su, K, max_mu_calls=calls)
            rows.append({"design": spec.name, "mach": mach, "seconds": t, "baseline_s": t_base})
            _row(
                f"{spec.name} M{mach:g}",
                f"{t:.2f}",
                f"{t_base:.3f}",
                f"{t / t_base:.0f}x",
                f"[{rm.lower:.3f}, {rm.upper:.3f}]",
                widths=(30, 10, 10, 8, 30),
            )
    OUT["structural_margin_times"] = rows
    ts = np.array([r["seconds"] for r in rows])
    slow = rows[int(np.argmax(ts))]
    med = float(np.median(ts))
    base = float(np.median([r["baseline_s"] for r in rows]))
    return {
        "structural_median": (
            med,
            f"{len(rows)} margins, {ts.min():.1f} to {ts.max():.1f} s; baseline (1000 stacked eigenvalue problems "
            f"of the same loop) median {base:.3f} s: {med / base:.0f}x",
        ),
        "structural_max": (float(ts.max()), f"{slow['design']} at Mach {slow['mach']:g}"),
    }


def _compare_wall(args, env=None) -> tuple:
    """One ``robust-hsv compare`` in a child process: (wall s, its timings.csv rows, the size of its
    report/index.html in MB, NaN where it wrote none)."""
    with tempfile.TemporaryDirectory() as tmp:
        cmd = [sys.executable, "-m", "robust_hsv.cli", "compare", "--out", str(Path(tmp) / "rep"), *args]
        t0 = time.perf_counter()
        r = subprocess.run(cmd, capture_output=True, text=True, env=env)
        wall = time.perf_counter() - t0
        if r.returncode != 0:
            raise SystemExit(f"compare {' '.join(args)} failed: {r.stderr[-2000:]}")
        page = Path(tmp) / "rep" / "index.html"
        mb = page.stat().st_size / 1e6 if page.exists() else float("nan")
        return wall, list(csv.DictReader(open(Path(tmp) / "rep" / "timings.csv"))), mb


def _stages(rows, design=None) -> dict:
    out = {}
    for row in rows:
        if design is None or row["design"] == design:
            out[row["stage"]] = out.get(row["stage"], 0.0) + float(row["seconds"])
    return out


#: The speed targets: (key, what, limit in s, the next step where it is missed)
TARGETS = (
    (
        "structural_median",
        "the structural margin, median over the reference designs and Mach numbers (as the validation computes it, "
        "one process)",
        1.0,
        "summed over the 22 margins (NOTES.md, the D-G bound): the grid pass with its converged peak 31 % (the "
        "semidefinite programs that make the lower end the same on every machine, 0.2-0.3 s each), the certified "
        "coverage's D-G minimizations 30 %, the destabilizing search's stacked eigenvalue problems 19 %, "
        "branch-and-bound and the interior search 21 % (both only on the three margins the bound and the search "
        "leave apart). Each coverage certificate is a sequential quasi-Newton minimization (0.15-0.3 ms an "
        "evaluation, mostly numpy's per-call cost on 16 x 16 matrices). Tried and slower: a lockstep batch of "
        "coverage points at once, a local maximum of the converged bound at every grid peak (13-23 programs a "
        "peak). Next: a converged D-G solve cheaper than Clarabel's 0.2 s a program (a method of centres on the "
        "generalized eigenvalue form, 35 variables), the search's eigenvalue problems shared between its stages",
    ),
    ("structural_max", "the structural margin, slowest reference design and Mach number", 2.0, "as above"),
    (
        "single",
        "`compare --designs X`, any single reference design, full judgment and figures",
        5.0,
        "the structural margin, one Mach number here and the other in a worker beside it (as above: the coverage's "
        "minimizations, the destabilizing search, and on the scheduled pair branch-and-bound and the interior "
        "search); a robust-tuned design's synthesis rounds run the same engine. Not the plant side: everything but "
        "the robust margins is 1.4 s of a validation (NOTES.md)",
    ),
    ("single_validation", "its validation alone", 3.0, "as above: the structural margin is most of every validation"),
    (
        "compare",
        "the default compare over all designs",
        15.0,
        "validation is three quarters of the summed work, nearly all of it structural margins (as above); then the "
        "robust-tuned syntheses' analysis rounds",
    ),
    ("lmi_full", "`lmi_full` synthesis", 3.0, "the LMI data build and Newton steps (the LMI section)"),
    (
        "tuned",
        "any tuned design's synthesis from its committed start",
        3.0,
        "a robust-tuned design's analysis round on every rebuild, per Mach number: the destabilizing search, the "
        "interior search's gradient ascent and the mu peak's grid pass (a one-design compare runs the Mach numbers "
        "side by side; in the full compare every worker has a design of its own)",
    ),
    (
        "suite",
        "the test suite (`pytest`, after compare as .ci/run runs it)",
        120.0,
        "the slowest tests are named where it was measured, the robust-tuning notebook (08: its tuning rounds, a "
        "rebuild of tuned_robust, a trade-off point) first, on the margin engine above; next: the analysis "
        "round's speed, and notebook 08 reading compare's judged design from the run cache",
    ),
)


def targets(suite: bool, cache_dir):
    """The speed targets against what this run measured (every reference design's structural margin per Mach
    number, the cold compare's stages, two single-design compares, and the suite when asked), with the same
    run's baselines: 1000 stacked eigenvalue problems of each loop, the warm compare (every design from the run
    cache) and, where run, the in-process compare. ``cache_dir``: the run cache compare_stages filled."""
    print("\n== the targets ==")
    got = structural_margin_times()
    cold = OUT["compare"]["cold"]
    per = cold["per_design_s"]
    env = {**os.environ, "ROBUST_HSV_CACHE_DIR": str(cache_dir)}
    slowest = max((d for d in per if d), key=lambda d: per[d])
    single = {}
    for name in ("lqr_m6", slowest):
        wall, rows, _ = _compare_wall(["--designs", name, "--no-cache"], env)
        single[name] = {"wall_s": wall, "stages_s": _stages(rows, name)}
    got |= {
        "single": (
            max(v["wall_s"] for v in single.values()),
            "; ".join(
                f"{n} {v['wall_s']:.1f} s (" + ", ".join(f"{k} {t:.1f}" for k, t in v["stages_s"].items()) + ")"
                for n, v in single.items()
            ),
        )
    }
    # the single-design compares' own validation stage (a design alone, its Mach numbers side by side), not
    # the full compare's, where each worker shares the cores with another design
    val = {n: v["stages_s"].get("validation", float("nan")) for n, v in single.items()}
    worst_v = max(val, key=val.get)
    got["single_validation"] = (
        val[worst_v],
        "; ".join(f"{n} {v:.1f} s" for n, v in val.items())
        + "; in the full compare, each beside another design: "
        + ", ".join(f"{n} {_stages_of(cold, n).get('validation', float('nan')):.1f} s" for n in val),
    )
    got["compare"] = (
        cold["wall_s"],
        "stages summed over designs: "
        + ", ".join(f"{k} {v:.0f} s" for k, v in cold["stages_s"].items())
        + f"; baseline, every design from the run cache: "
        f"{OUT['compare']['warm']['wall_s']:.1f} s; its report/index.html {cold['page_mb']:.2f} MB "
        "(asked: at most 3 MB)",
    )
    got["lmi_full"] = (_stages_of(cold, "lmi_full").get("synthesis", float("nan")), "in the cold compare")
    syn = {d: _stages_of(cold, d).get("synthesis", 0.0) for d in per if d.startswith("tuned")}
    worst_t = max(syn, key=syn.get)
    got["tuned"] = (
        syn[worst_t],
        f"slowest {worst_t}; " + ", ".join(f"{d} {v:.1f}" for d, v in sorted(syn.items()) if d != worst_t),
    )
    if suite:
        # the suite as .ci/run runs it: after the compare that filled the run cache its reference run reads
        t0 = time.perf_counter()
        r = subprocess.run(
            [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", "--durations=3"],
            cwd=Path(__file__).resolve().parent.parent,
            capture_output=True,
            text=True,
            env=env,
        )
        lines = r.stdout.strip().splitlines() or ["no output"]
        at = next((i for i, ln in enumerate(lines) if "slowest 3 durations" in ln), None)
        slow = [ln.split() for ln in lines[at + 1 : at + 4]] if at is not None else []
        slow = [f"{s[2].split('::')[-1]} {s[0]}" for s in slow if len(s) >= 3]
        got["suite"] = (time.perf_counter() - t0, lines[-1] + ("; slowest: " + ", ".join(slow) if slow else ""))
    rows = []
    for key, what, limit, step in TARGETS:
        if key not in got:
            continue
        v, where = got[key]
        met = v <= limit
        rows.append(
            {"target": what, "limit_s": limit, "measured_s": v, "met": met, "where": where, "next": "" if met else step}
        )
        print(f"{what}: {v:.1f} s against {limit:g} s: {'met' if met else 'MISSED'} ({where})")
    OUT["targets"] = rows
    return rows


def _stages_of(run: dict, design: str) -> dict:
    return run.get("per_design_stages_s", {}).get(design, {})


def targets_markdown(rows) -> str:
    m = OUT["machine"]
    head = (
        f"Measured by `python benchmarks/run.py --update-docs docs/benchmarks.md` on {m['cores_free']} free "
        f"cores ({m['platform']}, Python {m['python']}), {m['time_utc']}. A target is met only with the "
        "number unrounded.\n\n"
    )
    lines = ["| target | limit | measured | | where the time goes | next step |", "|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(
            f"| {r['target']} | {r['limit_s']:g} s | {r['measured_s']:.1f} s | "
            f"{'met' if r['met'] else '**missed**'} | {r['where']} | {r['next'] or '-'} |"
        )
    return head + "\n".join(lines) + "\n"


BEGIN, END = "<!-- targets:begin (benchmarks/run.py --update-docs) -->", "<!-- targets:end -->"


def update_docs(path, text: str):
    """Replace the block between BEGIN and END in ``path`` (written atomically)."""
    from robust_hsv._io import atomic_write_text

    doc = Path(path).read_text()
    if BEGIN not in doc or END not in doc:
        raise SystemExit(f"{path}: no block {BEGIN} ... {END} to replace")
    a, b = doc.index(BEGIN) + len(BEGIN), doc.index(END)
    atomic_write_text(path, doc[:a] + "\n" + text + doc[b:])
    print(f"updated {path}")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="smaller sizes, no second compare run")
    ap.add_argument("--json", default="benchmark_results.json", help="where to write every number (JSON)")
    ap.add_argument("--suite", action="store_true", help="also time the test suite (after a compare, as .ci/run)")
    ap.add_argument(
        "--update-docs", metavar="FILE", help="write the targets table into FILE's targets block (docs/benchmarks.md)"
    )
    ap.add_argument("--targets-only", action="store_true", help="only the compare runs and the targets")
    args = ap.parse_args(argv)
    if args.update_docs:  # checked before any work, not after it
        doc = Path(args.update_docs).read_text()
        if BEGIN not in doc or END not in doc:
            raise SystemExit(f"{args.update_docs}: no block {BEGIN} ... {END} to replace")
    OUT["machine"] = {
        "python": platform.python_version(),
        "cores_free": free_cores(),
        "platform": platform.platform(),
        "time_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
    }
    print(f"robust_hsv benchmarks on {free_cores()} free cores, {platform.platform()}")
    if not args.targets_only:
        validation_throughput([10, 1000, 10000] if args.quick else [10, 1000, 10000, 100000])
        lmi_scaling([2, 4, 10] if args.quick else [2, 4, 10, 20, 40], full=not args.quick)
        hinf_cost()
        tuner_cost()
        dask_speedup(20000 if args.quick else 100000)
        memory(100000 if args.quick else 1000000)
        structural_margin_stages(
            ["lqr_m6", "tuned_notch"]
            if args.quick
            else ["lqr_m6", "lmi_full", "hinf_m10_x735", "tuned_notch", "tuned_scheduled"]
        )
        blas_threads_section("tuned_notch", out=OUT)  # the issue's case: its validation, default threads against one
    cache_dir = tempfile.mkdtemp(prefix="robust-hsv-bench-cache.")
    try:
        compare_stages(not (args.quick or args.targets_only), cache_dir)
        rows = targets(args.suite, cache_dir)
    finally:
        shutil.rmtree(cache_dir, ignore_errors=True)
    if args.update_docs:
        update_docs(args.update_docs, targets_markdown(rows))
    Path(args.json).write_text(json.dumps(OUT, indent=2, default=float) + "\n")
    print(f"\nwrote {args.json}")


if __name__ == "__main__":
    main()
