"""H-infinity synthesis: sb10ad called directly (bracketed, job=1) against control.hinfsyn, in the same run.

Run on demand:  python benchmarks/bench_hinf.py [--repeat N]

Both solve the generalized plant of the reference spec designs/hinf_m10_x735.toml
(balanced). control.hinfsyn starts its gamma search at 1e100 and can hang
(python-control/python-control#152 on GitHub), so it runs under the same time limit.
"""

import argparse
import time

import control as ct

import robust_hsv as rh
from robust_hsv.scaling import balancing_scaling
from robust_hsv.synthesis import design_model, mixed_sensitivity
from robust_hsv.synthesis._slycot import SlycotTimeout, hinf_sb10ad, run_with_timeout
from robust_hsv.synthesis.specs import default_designs_dir, load_spec


def _hinfsyn(P, nmeas, ncon):
    K, CL, gam, rcond = ct.hinfsyn(P, nmeas, ncon)
    return float(gam)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args()
    spec = load_spec(default_designs_dir() / "hinf_m10_x735.toml")
    fam = rh.family(sensor_stations=(spec.station,))
    m = fam.at(*spec.design_point)
    W1, W2, W3 = spec.weights()
    dm = design_model(m, elastic_modes=spec.elastic_modes, h=spec.h, outputs=["theta_x735", "q_x735"])
    gp = mixed_sensitivity(dm.sys, station=spec.station, W1=W1, W2=W2, W3=W3, measure=spec.measure, noise=spec.noise)
    P = balancing_scaling(gp.P.A).system(gp.P)
    t_direct, t_lib = [], []
    g1 = g2 = None
    for _ in range(args.repeat):
        t0 = time.perf_counter()
        g1 = hinf_sb10ad(P.A, P.B, P.C, P.D, ncon=1, nmeas=len(gp.y))["gamma"]
        t_direct.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        try:
            g2 = run_with_timeout(_hinfsyn, P, len(gp.y), 1, timeout=60)
        except SlycotTimeout:
            g2 = None
        except Exception as exc:  # report, do not hide
            g2 = f"failed: {exc}"
        t_lib.append(time.perf_counter() - t0)
    b = min(t_lib)
    print(f"{P.nstates}-state generalized plant, best of {args.repeat}")
    print(f"{'method':<28}{'time s':>9}{'ratio':>8}  gamma")
    print(f"{'control.hinfsyn':<28}{b:9.4f}{1.0:8.3f}  {g2}")
    print(f"{'sb10ad bracketed (ours)':<28}{min(t_direct):9.4f}{min(t_direct) / b:8.3f}  {g1}")
    print("baseline: control.hinfsyn, measured in this run (both include a forked child's start-up)")


if __name__ == "__main__":
    main()
