"""One design's validation in this process: OpenBLAS's default threads against one thread.

    python benchmarks/bench_threads.py                     # tuned_notch, the full judgment
    python benchmarks/bench_threads.py --design lqr_m6 --no-robust

``robust_hsv.validate`` runs within :func:`robust_hsv.parallel.one_blas_thread`; the baseline is the same
validation without it (``validate.__wrapped__``, the undecorated function) with this process's default BLAS
threads, timed in the same run on the same design and members. Also a section of ``benchmarks/run.py``. Its
matrices are at most about 40 x 40: the issue measured 112.6 s against 9.9 s on a busy 2-core machine.
"""

from __future__ import annotations

import argparse
import time

from threadpoolctl import threadpool_info

import robust_hsv as rh
from robust_hsv.synthesis.specs import default_designs_dir, reference_specs, spec_stations, synthesize
from robust_hsv.validation import validate


def _blas_threads() -> list:
    return sorted({i["num_threads"] for i in threadpool_info() if i["user_api"] == "blas"})


def _timed_validation(fn, d, fam, robust: bool):
    """Seconds of one ``fn(d, fam)`` and the BLAS thread counts seen inside it (through a progress callback)."""
    seen = []
    t0 = time.perf_counter()
    fn(d, fam, robust=robust, progress=lambda _msg: seen.append(tuple(_blas_threads())))
    return time.perf_counter() - t0, sorted(set(seen))


def blas_threads_section(name: str = "tuned_notch", *, robust: bool = True, out: dict | None = None) -> dict:
    """Time design ``name``'s validation with the default BLAS threads, then with one; print the ratio.

    Parameters
    ----------
    name : str
        A reference design (designs/*.toml).
    robust : bool
        The full judgment (robust and structural margins), as ``robust-hsv compare`` runs it.
    out : dict, optional
        Where to store the numbers (key ``"blas_threads"``), e.g. benchmarks/run.py's table.

    Returns
    -------
    dict
        ``default_s``, ``one_thread_s``, ``ratio`` (default / one thread) and the thread counts seen.
    """
    print(
        f"\n== BLAS threads: {name}'s validation in this process ({'full judgment' if robust else 'no robust margins'})"
        f", the default threads against one_blas_thread =="
    )
    specs = {s.name: s for s in reference_specs(default_designs_dir())}
    if name not in specs:
        raise SystemExit(f"unknown design {name!r}; the designs are {sorted(specs)}")
    spec = specs[name]
    fam = rh.family(sensor_stations=sorted(spec_stations(spec)) or None)
    d = synthesize(spec, fam)
    if not d.ok:
        raise SystemExit(f"{name} was not synthesized: {d.status.value}")
    validate(d, fam.select(machs=[fam.machs[0]], alpha0s=[fam.alpha0s[0]]), robust=False)  # warm the imports
    default = _blas_threads()
    t_def, seen_def = _timed_validation(validate.__wrapped__, d, fam, robust)  # undecorated: default threads
    t_one, seen_one = _timed_validation(validate, d, fam, robust)
    res = {
        "design": name,
        "robust": robust,
        "default_threads": default,
        "seen_default": seen_def,
        "seen_limited": seen_one,
        "default_s": t_def,
        "one_thread_s": t_one,
        "ratio": t_def / t_one,
    }
    print(
        f"default BLAS threads {default} (seen inside: {seen_def}): {t_def:.2f} s; one thread (seen inside: "
        f"{seen_one}): {t_one:.2f} s; ratio default / one thread {t_def / t_one:.2f}x"
    )
    if out is not None:
        out["blas_threads"] = res
    return res


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--design", default="tuned_notch", help="a reference design (default: tuned_notch)")
    ap.add_argument("--no-robust", action="store_true", help="leave out the robust margins (a quicker run)")
    args = ap.parse_args(argv)
    blas_threads_section(args.design, robust=not args.no_robust)


if __name__ == "__main__":
    main()
