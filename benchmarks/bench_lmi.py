"""LMI multi-model design: time of the workbench formulation against the naive one, measured in the same run.

Run on demand (not part of the tests):  python benchmarks/bench_lmi.py [--quick]

Formulations, all on the 10 members with decay rate 0.1 and minimum gain:
  naive     21 states (h kept, all elastic modes), all 10 vertices, raw coordinates
  balanced  21 states, all 10 vertices, balanced
  reduced   10 states (modes 1-2, h dropped), all 10 vertices, balanced
  workbench 10 states, the 4 extreme vertices, balanced  (the default LMISpec)
Each row prints wall time (building included), solver status, whether the
gain passed its eigenvalue check, and the ratio to the naive baseline.
"""

import argparse
import time

import robust_hsv as rh
from robust_hsv.synthesis import LMISpec, PoleRegion, design_lmi


def run(name, fam, **kw):
    t0 = time.perf_counter()
    d = design_lmi(fam, LMISpec(name=name, region=PoleRegion(decay_rate=0.1), **kw))
    dt = time.perf_counter() - t0
    return name, dt, d


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true", help="skip the two 21-state formulations (they take minutes)")
    args = ap.parse_args()
    fam = rh.family()
    rows = []
    full = dict(elastic_modes=range(1, 8), h="keep", vertices="all", time_limit_s=300.0)
    if not args.quick:
        rows.append(run("naive", fam, scaling="none", **full))
        rows.append(run("balanced", fam, scaling="balance", **full))
    rows.append(run("reduced", fam, vertices="all"))
    rows.append(run("workbench", fam))
    ok = [r for r in rows if r[2].ok]
    base_row = ok[0] if ok else rows[0]  # the naive raw solve fails outright (Clarabel SolverError)
    base = base_row[1]
    print(f"{'formulation':<11}{'time s':>9}{'ratio':>8}  {'status':<11}{'solver said':<22}{'verified':<9}")
    for name, dt, d in rows:
        print(
            f"{name:<11}{dt:9.3f}{dt / base:8.3f}  {d.status.value:<11}{d.diagnostics.get('solver_status', ''):<22}"
            f"{'yes' if d.ok else 'no':<9}"
        )
    print(f"baseline: {base_row[0]} ({base:.3f} s), the first formulation that solved, measured in this run")


if __name__ == "__main__":
    main()
