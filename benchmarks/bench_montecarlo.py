"""Monte Carlo stability sweep: stacked arrays against one python-control closed loop per sample, same run.

Run on demand:  python benchmarks/bench_montecarlo.py [--n N]
"""

import argparse
import time

import numpy as np

import robust_hsv as rh
from robust_hsv.analysis.loops import closed_loop
from robust_hsv.analysis.montecarlo import sampled_abscissa


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--n", type=int, default=2000)
    args = ap.parse_args()
    fam = rh.family(machs=[10])
    d = rh.synthesize(rh.load_spec(rh.synthesis.specs.default_designs_dir() / "lqr_m6.toml"), rh.family())
    am = rh.uncertain_plant(fam, elastic_frequency_pct=5, propulsive_gain_pct=20)
    unc = am.lft()
    n_loop = min(args.n, 200)
    t0 = time.perf_counter()
    deltas, ab = sampled_abscissa(unc, d.controller, args.n, rng=0)
    t_stack = (time.perf_counter() - t0) / args.n
    t0 = time.perf_counter()
    ref = [np.linalg.eigvals(closed_loop(am.at(x), d.controller).A).real.max() for x in deltas[:n_loop]]
    t_loop = (time.perf_counter() - t0) / n_loop
    assert np.allclose(ref, ab[:n_loop], atol=1e-9)
    print(f"{args.n} samples of Mach 10 with {len(am.params)} parameters, design lqr_m6")
    print(f"{'method':<34}{'ms/sample':>10}{'ratio':>8}")
    print(f"{'python-control object per sample':<34}{1e3 * t_loop:10.3f}{1.0:8.3f}")
    print(f"{'stacked closed LFT (ours)':<34}{1e3 * t_stack:10.3f}{t_stack / t_loop:8.3f}")
    print(f"unstable samples: {int(np.sum(ab >= 0))} of {args.n}; baseline measured in this run")


if __name__ == "__main__":
    main()
