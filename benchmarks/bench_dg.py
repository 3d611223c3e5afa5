"""The converged D-G bound against the quasi-Newton one, at every reference design's structural mu peaks.

Run on demand:

    python benchmarks/bench_dg.py                 # every reference design, both Mach numbers, about 2 minutes
    python benchmarks/bench_dg.py --designs lqr_m6 tuned_robust_scheduled
    python benchmarks/bench_dg.py --no-kernels    # skip the second run under OPENBLAS_CORETYPE=SandyBridge

For each design and Mach number: the structural loop's certified mu peak (:func:`~robust_hsv.analysis.mu.
mu_lower_margin`), and at that frequency the quasi-Newton bound :func:`~robust_hsv.analysis.mu_bound.dg_bound` (from the
Osborne balancing, as the engine's grid pass runs it: the baseline) and :func:`~robust_hsv.analysis.dg_sdp.
dg_converged` (upper end, lower end, gap, programs), with both times and their ratio. The same numbers are then
computed in a child process under OPENBLAS_CORETYPE=SandyBridge (another kernel: other summation order), at the
same frequencies, and each bound's relative movement printed.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time

import numpy as np

import robust_hsv as rh
from robust_hsv.analysis.closed_lft import lft_closed_loop
from robust_hsv.analysis.dg_sdp import dg_converged
from robust_hsv.analysis.mu import mu_lower_margin
from robust_hsv.analysis.mu_bound import dg_bound, scaled_norm_bound
from robust_hsv.synthesis.specs import reference_specs, spec_stations, synthesize
from robust_hsv.validation.robust import structural_loop_set


def _loops(names):
    specs = {s.name: s for s in reference_specs()}
    for name in names:
        spec = specs[name]
        fam = rh.family(sensor_stations=spec_stations(spec) or None)
        d = synthesize(spec, fam)
        if not d.ok:
            continue
        for mach in fam.machs:
            K = d.controller_for(mach)
            yield name, mach, lft_closed_loop(structural_loop_set(fam, mach, K, rh.Requirements(), data=fam.data), K)


def measure(names, freqs=None) -> list:
    """One row per (design, Mach): the numbers above, at ``freqs[(design, mach)]`` or at the certified peak."""
    rows = []
    for name, mach, cl in _loops(names):
        key = f"{name}@{mach:g}"
        w = (freqs or {}).get(key)
        if w is None:
            w = float(mu_lower_margin(cl).peak_freq_rad_s)
        if not np.isfinite(w):
            continue
        Z = cl.N_at(w)
        real = np.ones(Z.shape[0], bool)
        t0 = time.perf_counter()
        beta = dg_bound(Z, real, scaled_norm_bound(Z[None])[1][0], reps=cl.reps)[0]
        t1 = time.perf_counter()
        sol = dg_converged(Z, real, cl.reps)
        t2 = time.perf_counter()
        rows.append(
            dict(
                key=key,
                w=w,
                dg=beta,
                upper=sol.upper,
                lower=sol.lower,
                gap=sol.gap,
                converged=sol.converged,
                programs=sol.programs,
                t_dg=t1 - t0,
                t_sdp=t2 - t1,
            )
        )
    return rows


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--designs", nargs="*", default=None)
    ap.add_argument("--no-kernels", action="store_true")
    ap.add_argument("--child", default=None, help=argparse.SUPPRESS)  # JSON of frequencies: measure, print JSON
    args = ap.parse_args(argv)
    names = args.designs or [s.name for s in reference_specs()]
    if args.child is not None:
        print("ROWS " + json.dumps(measure(names, json.loads(args.child))))
        return 0
    rows = measure(names)
    print(
        f"{'design @ Mach':<30}{'w rad/s':>9}{'dg_bound':>11}{'upper':>11}{'lower':>11}{'gap':>9}"
        f"{'conv':>6}{'SDPs':>5}{'t_dg s':>8}{'t_sdp s':>8}{'ratio':>7}"
    )
    for r in rows:
        print(
            f"{r['key']:<30}{r['w']:>9.3f}{r['dg']:>11.6f}{r['upper']:>11.6f}{r['lower']:>11.6f}{r['gap']:>9.1e}"
            f"{'yes' if r['converged'] else 'NO':>6}{r['programs']:>5}{r['t_dg']:>8.2f}{r['t_sdp']:>8.2f}"
            f"{r['t_sdp'] / r['t_dg']:>7.1f}"
        )
    dg_t, sdp_t = sum(r["t_dg"] for r in rows), sum(r["t_sdp"] for r in rows)
    print(
        f"total: dg_bound {dg_t:.1f} s, dg_converged {sdp_t:.1f} s (ratio {sdp_t / max(dg_t, 1e-12):.1f}); "
        f"converged {sum(r['converged'] for r in rows)} of {len(rows)}; dg_bound above the converged upper end by "
        f"median {np.median([r['dg'] / r['upper'] - 1 for r in rows]):.1e}, "
        f"max {max(r['dg'] / r['upper'] - 1 for r in rows):.1e}"
    )
    if args.no_kernels:
        return 0
    env = dict(os.environ, OPENBLAS_CORETYPE="SandyBridge", OPENBLAS_NUM_THREADS="1")
    freqs = json.dumps({r["key"]: r["w"] for r in rows})
    out = subprocess.run(
        [sys.executable, __file__, "--designs", *names, "--child", freqs], env=env, capture_output=True, text=True
    )
    got = [line for line in out.stdout.splitlines() if line.startswith("ROWS ")]
    if out.returncode or not got:
        print(f"the SandyBridge run failed (exit {out.returncode}):\n{out.stderr[-2000:]}")
        return 1
    other = {r["key"]: r for r in json.loads(got[0][5:])}
    print("\nOPENBLAS_CORETYPE=SandyBridge, one BLAS thread, at the same frequencies: relative movement")
    print(f"{'design @ Mach':<30}{'dg_bound':>12}{'upper':>12}{'lower':>12}")
    for r in rows:
        o = other.get(r["key"])
        if o is None:
            continue
        mv = [abs(o[k] - r[k]) / max(abs(r[k]), 1e-300) for k in ("dg", "upper", "lower")]
        print(f"{r['key']:<30}{mv[0]:>12.1e}{mv[1]:>12.1e}{mv[2]:>12.1e}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
