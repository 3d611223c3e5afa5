"""Every reference design is the same however many BLAS threads run.

Each reference spec is synthesized twice in two processes: by the session's reference run (process-pool
workers with one BLAS thread) and by ``robust-hsv design`` in a child process with two, and the controllers'
frequency responses are compared: within 1e-6 (relative), 1e-3 for an LMI design (the issue's bounds). The two
robust-tuned designs are left to benchmarks/bench_reproducibility.py (which builds every design): their
synthesis is most of the child's minute, and it runs inside the same one-thread limit as every other method's
(robust_hsv.parallel.one_blas_thread around synthesize), which the other nine check end to end. Another BLAS
kernel (OPENBLAS_CORETYPE) is not tried here: the machines set it where older OpenBLAS
builds compute wrong results, and tests leave it alone; benchmarks/bench_reproducibility.py tries it.
"""

import os
import subprocess
import sys

import numpy as np
import pytest

import robust_hsv as rh
from robust_hsv.analysis import response_difference
from robust_hsv.synthesis.specs import reference_specs

from conftest import DESIGNS

OMEGA = np.logspace(-2, 3.5, 300)  # rad/s: below the pitch mode to above the actuator


def checked_specs() -> list:
    """The reference specs built in the child: all but the robust-tuned ones (module docstring)."""
    return [s for s in reference_specs() if not getattr(s, "robust", None)]


def build_in_child(out, **env):
    """Start ``robust-hsv design --out OUT SPEC...`` (:func:`checked_specs`) in a child process with these
    environment variables."""
    e = {k: v for k, v in os.environ.items() if k not in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS")}
    e.update({k: str(v) for k, v in env.items()})
    files = [str(DESIGNS / f"{s.name}.toml") for s in checked_specs()]
    return subprocess.Popen(
        [sys.executable, "-m", "robust_hsv.cli", "design", "--out", str(out), *files],
        env=e,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )


def differences(designs, dir_b) -> dict:
    """design name -> (method, largest relative frequency-response difference over its controllers)."""
    out = {}
    for spec in checked_specs():
        a = designs[spec.name]
        b = rh.load_design(dir_b / f"{spec.name}.json")
        assert a.ok and b.ok, spec.name
        out[spec.name] = (
            a.method,
            max(response_difference(Ka, Kb, OMEGA) for (_, Ka), (_, Kb) in zip(a.controllers, b.controllers)),
        )
    return out


def tolerance(method: str) -> float:
    return 1e-3 if method == "lmi" else 1e-6


def test_every_reference_design_is_the_same_with_one_or_two_blas_threads(tmp_path, ref_designs):
    p = build_in_child(tmp_path / "threads2", OPENBLAS_NUM_THREADS=2, OMP_NUM_THREADS=2)
    out, err = p.communicate(timeout=600)
    assert p.returncode == 0, f"two threads: {err[-2000:]}"
    assert all(d.ok for d in ref_designs.values())
    diff = differences(ref_designs, tmp_path / "threads2")
    assert set(diff) == {s.name for s in checked_specs()} and len(diff) >= 9
    bad = {k: v for k, (m, v) in diff.items() if not v <= tolerance(m)}
    assert not bad, bad


def test_response_difference_is_python_controls_frequency_response():
    """A hand case: K1 = 1 / (s + 1), K2 = 1.01 / (s + 1): the difference is 1 % of the peak at every frequency."""
    import control as ct

    K1 = ct.ss([[-1.0]], [[1.0]], [[1.0]], [[0.0]], inputs=["u"], outputs=["y"])
    K2 = ct.ss([[-1.0]], [[1.0]], [[1.01]], [[0.0]], inputs=["u"], outputs=["y"])
    assert response_difference(K1, K2, np.logspace(-2, 2, 50)) == pytest.approx(0.01, rel=1e-9)
    with pytest.raises(ValueError, match="differ in their signals"):
        response_difference(K1, ct.ss([[-1.0]], [[1.0]], [[1.0]], [[0.0]], inputs=["v"], outputs=["y"]), [1.0])
