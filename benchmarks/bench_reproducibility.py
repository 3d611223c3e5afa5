"""Reproducibility of every reference design across BLAS kernels and thread counts.

Run on demand:

    python benchmarks/bench_reproducibility.py

Builds every reference design (``robust-hsv design``) in child processes with this machine's default OpenBLAS
kernel and one BLAS thread (the baseline), with two threads, and with OPENBLAS_CORETYPE=SandyBridge (an older
x86-64 kernel: other vectorization, other summation order) where the CPU runs it, and prints each design's
largest relative difference of its controllers' frequency responses against the baseline, with the bound it
must meet (1e-6; 1e-3 for an LMI design) and the kernel each run used (threadpoolctl). Then the same three
environments judge every design (``robust-hsv compare --no-cache --no-figures``), and it prints, per design,
the largest relative move of any robust-margin interval end (``robust.csv``: both sets, both Mach numbers)
against the baseline, with the target of 1e-5 (``--no-intervals`` skips this half, about 5 minutes on 2 cores).
The tests leave OPENBLAS_CORETYPE alone: the machines set it where older OpenBLAS builds compute wrong results.
Exits 1 if a controller moved beyond its bound or an interval end beyond 1e-5.
"""

from __future__ import annotations

import csv
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

import robust_hsv as rh
from robust_hsv.analysis import response_difference
from robust_hsv.synthesis.specs import reference_specs

DESIGN = (
    "import sys, json; from threadpoolctl import threadpool_info; from robust_hsv.cli import main; "
    "rc = main(sys.argv[1:]); print('KERNEL', json.dumps([i.get('architecture') for i in threadpool_info()])); "
    "sys.exit(rc)"
)
OMEGA = np.logspace(-2, 3.5, 300)


#: The target for an interval end of a robust margin: its largest relative move between environments.
INTERVAL_RTOL = 1e-5


def _run(args, env) -> tuple:
    """``robust-hsv ARGS`` in a child process with ``env`` over this one's (its BLAS settings only from env):
    (seconds, the OpenBLAS kernel it ran)."""
    e = {
        k: v
        for k, v in os.environ.items()
        if k not in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "OPENBLAS_CORETYPE", "OPENBLAS_L2_SIZE")
    }
    e.update({k: str(v) for k, v in env.items()})
    t = time.perf_counter()
    r = subprocess.run([sys.executable, "-c", DESIGN, *args], env=e, capture_output=True, text=True, timeout=3600)
    if r.returncode not in (0, 1) or (args[0] == "design" and r.returncode != 0):  # compare: 1 is a WARN verdict
        raise SystemExit(f"robust-hsv {' '.join(args)} with {env} failed:\n{r.stderr[-2000:]}")
    kernel = next((ln.split(" ", 1)[1] for ln in r.stdout.splitlines() if ln.startswith("KERNEL")), "?")
    return time.perf_counter() - t, kernel


def _build(out: Path, **env) -> tuple:
    return _run(["design", "--out", str(out)], env)


def _intervals(path: Path) -> dict:
    """robust.csv as {(design, set, Mach): (k_lower, k_upper)}."""
    with open(path, newline="") as f:
        return {
            (r["design"], r["set"], float(r["mach"])): (float(r["k_lower"]), float(r["k_upper"]))
            for r in csv.DictReader(f)
        }


def _rel(a: float, b: float) -> float:
    if a == b:  # both inf (no destabilizing delta found) included
        return 0.0
    if not (np.isfinite(a) and np.isfinite(b)):
        return float("inf")
    return abs(a - b) / max(abs(a), abs(b))


def interval_moves(runs: dict, tmp: Path) -> bool:
    """Every design judged under each environment of ``runs``; per design the largest relative move of an
    interval end against the first run, printed. True where every end is within INTERVAL_RTOL."""
    print("\n== robust-margin intervals (robust-hsv compare --no-cache --no-figures) ==")
    got = {}
    for i, (label, env) in enumerate(runs.items()):
        out = tmp / f"compare{i}"
        secs, kernel = _run(["compare", "--no-cache", "--no-figures", "--out", str(out)], env)
        got[label] = _intervals(out / "robust.csv")
        print(f"{label}: {secs:.1f} s, OpenBLAS kernel {kernel}")
    base = next(iter(runs))
    others = list(runs)[1:]
    print(f"\n{'design':24s} {'target':>8s} " + " ".join(f"{k[:30]:>32s}" for k in others))
    ok = True
    for design in sorted({k[0] for k in got[base]}):
        cells = []
        for label in others:
            worst, where = 0.0, ""
            for key, (lo, up) in got[base].items():
                if key[0] != design:
                    continue
                lo2, up2 = got[label].get(key, (float("nan"), float("nan")))
                for end, a, b in (("lower", lo, lo2), ("upper", up, up2)):
                    r = _rel(a, b)  # a row missing from the other run: nan, so inf
                    if r > worst or not where:
                        worst, where = r, f"{key[1]} M{key[2]:g} {end}"
            ok &= worst <= INTERVAL_RTOL
            cells.append((f"{worst:10.1e} ({where})" if worst > 0 else "identical").rjust(32))
        print(f"{design:24s} {INTERVAL_RTOL:8.0e} " + " ".join(cells))
    return ok


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    runs = {
        "baseline (default kernel, 1 thread)": dict(OPENBLAS_NUM_THREADS=1),
        "2 threads": dict(OPENBLAS_NUM_THREADS=2),
    }
    if platform.machine() in ("x86_64", "AMD64"):
        runs["OPENBLAS_CORETYPE=SandyBridge, 1 thread"] = dict(OPENBLAS_NUM_THREADS=1, OPENBLAS_CORETYPE="SandyBridge")
    with tempfile.TemporaryDirectory() as tmp:
        dirs, info = {}, {}
        for i, (label, env) in enumerate(runs.items()):
            dirs[label] = Path(tmp) / f"run{i}"
            info[label] = _build(dirs[label], **env)
            print(f"{label}: {info[label][0]:.1f} s, OpenBLAS kernel {info[label][1]}")
        base = next(iter(runs))
        specs = reference_specs()
        print(f"\n{'design':20s} {'method':10s} {'bound':>8s} " + " ".join(f"{k[:24]:>26s}" for k in list(runs)[1:]))
        out = {}
        ok = True
        for spec in specs:
            ref = rh.load_design(dirs[base] / f"{spec.name}.json")
            bound = 1e-3 if ref.method == "lmi" else 1e-6
            cells = []
            for label in list(runs)[1:]:
                other = rh.load_design(dirs[label] / f"{spec.name}.json")
                dv = max(response_difference(a, b, OMEGA) for (_, a), (_, b) in zip(ref.controllers, other.controllers))
                ok &= dv <= bound
                cells.append(f"{dv:26.2e}")
                out.setdefault(spec.name, {})[label] = dv
            print(f"{spec.name:20s} {ref.method:10s} {bound:8.0e} " + " ".join(cells))
        print(json.dumps({"kernels": {k: v[1] for k, v in info.items()}}, indent=None))
        print("\nevery design within its bound" if ok else "\nSOME DESIGN MOVED BEYOND ITS BOUND")
        if "--no-intervals" not in argv:
            moved = not interval_moves(runs, Path(tmp))
            print(
                f"\nevery interval end within {INTERVAL_RTOL:g}"
                if not moved
                else f"\nSOME INTERVAL END MOVED BEYOND {INTERVAL_RTOL:g} (the margin engine's reproducibility target)"
            )
            ok &= not moved
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
