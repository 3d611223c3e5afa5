"""Reproducibility of every reference design across BLAS kernels and thread counts.

Run on demand:

    python benchmarks/bench_reproducibility.py

Builds every reference design (``robust-hsv design``) in child processes with this machine's default OpenBLAS
kernel and one BLAS thread (the baseline), with two threads, and with OPENBLAS_CORETYPE=SandyBridge (an older
x86-64 kernel: other vectorization, other summation order) where the CPU runs it, and prints each design's
largest relative difference of its controllers' frequency responses against the baseline, with the bound it
must meet (1e-6; 1e-3 for an LMI design) and the kernel each run used (threadpoolctl). The tests leave
OPENBLAS_CORETYPE alone: the machines set it where older OpenBLAS builds compute wrong results.
"""

from __future__ import annotations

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


def _build(out: Path, **env) -> tuple:
    e = {
        k: v
        for k, v in os.environ.items()
        if k not in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "OPENBLAS_CORETYPE", "OPENBLAS_L2_SIZE")
    }
    e.update({k: str(v) for k, v in env.items()})
    t = time.perf_counter()
    r = subprocess.run(
        [sys.executable, "-c", DESIGN, "design", "--out", str(out)], env=e, capture_output=True, text=True, timeout=1200
    )
    if r.returncode != 0:
        raise SystemExit(f"design with {env} failed:\n{r.stderr[-2000:]}")
    kernel = next((ln.split(" ", 1)[1] for ln in r.stdout.splitlines() if ln.startswith("KERNEL")), "?")
    return time.perf_counter() - t, kernel


def main() -> int:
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
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
