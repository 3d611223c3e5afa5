"""Monte Carlo stability over an uncertainty set: sampled spectral abscissae, and a streamed sweep of any size.

The closed loop is formed once as an LFT (:mod:`robust_hsv.analysis.closed_lft`) and evaluated on stacked
arrays, chunk by chunk; the chunks can run on any executor (:mod:`robust_hsv.parallel`).
"""

from __future__ import annotations

from dataclasses import dataclass

import control as ct
import numpy as np

from robust_hsv.analysis.closed_lft import ClosedLFT, lft_closed_loop
from robust_hsv.errors import InputError
from robust_hsv.parallel import chunks, run_map

__all__ = ["sampled_abscissa", "monte_carlo", "MonteCarloResult"]


def sampled_abscissa(unc, K: ct.StateSpace, n: int, *, k: float = 1.0, rng=None, chunk: int = 2000):
    """Monte Carlo: closed-loop spectral abscissa at ``n`` deltas drawn uniformly from scaled(k).

    The closed loop is formed once as an LFT and evaluated on stacked arrays
    (no python-control object per sample), ``chunk`` samples at a time.

    Returns
    -------
    deltas : ndarray, shape (n, p)
        In units of the k = 1 ranges (so |delta_i| <= k).
    abscissa : ndarray, shape (n,)
    """
    if not isinstance(n, (int, np.integer)) or n < 1:
        raise InputError(f"n must be a positive integer, got {n!r}")
    cl = lft_closed_loop(unc, K)
    g = np.random.default_rng(rng)
    deltas = g.uniform(-k, k, size=(int(n), len(cl.reps)))
    out = np.concatenate([cl.abscissa(deltas[i : i + chunk]) for i in range(0, len(deltas), chunk)])
    return deltas, out


@dataclass(frozen=True)
class MonteCarloResult:
    """Statistics of a Monte Carlo stability sweep, streamed chunk by chunk (no sample kept but the worst).

    Attributes
    ----------
    n, n_unstable : int
    worst_abscissa : float
        Largest closed-loop spectral abscissa over the samples (1/s); ``worst_abscissa_delta`` gave it.
    min_elastic_damping : float
        Smallest damping ratio of a closed-loop root within the elastic bands (+-``band`` around the open-loop
        elastic frequencies; nan if no band was given); ``min_damping_delta`` gave it.
    mean_abscissa : float
    params : tuple of str
        The names of delta's entries (k = 1 units).
    """

    n: int
    n_unstable: int
    worst_abscissa: float
    worst_abscissa_delta: np.ndarray
    min_elastic_damping: float
    min_damping_delta: np.ndarray
    mean_abscissa: float
    params: tuple = ()

    @property
    def fraction_unstable(self) -> float:
        return self.n_unstable / self.n if self.n else float("nan")


def _mc_chunk(cl: ClosedLFT, k: float, seed, n: int, bands) -> dict:
    """One chunk of a Monte Carlo sweep (a top-level function: it travels to other processes and machines)."""
    g = np.random.default_rng(seed)
    deltas = g.uniform(-k, k, size=(n, len(cl.reps)))
    lam = np.linalg.eigvals(cl.A_at(deltas))  # (n, nx)
    ab = lam.real.max(axis=1)
    i = int(np.argmax(ab))
    out = {
        "n": n,
        "n_unstable": int(np.sum(ab >= 0)),
        "worst": float(ab[i]),
        "worst_delta": deltas[i],
        "sum": float(ab.sum()),
        "min_damp": float("nan"),
        "min_damp_delta": np.full(len(cl.reps), np.nan),
    }
    if bands is not None and len(bands):
        mag = np.abs(lam)
        inband = np.zeros(lam.shape, dtype=bool)
        for lo, hi in bands:
            inband |= (lam.imag > 0) & (mag >= lo) & (mag <= hi)
        zeta = np.where(inband, -lam.real / np.where(mag > 0, mag, 1.0), np.inf).min(axis=1)
        j = int(np.argmin(zeta))
        if np.isfinite(zeta[j]):
            out["min_damp"], out["min_damp_delta"] = float(zeta[j]), deltas[j]
    return out


def _mc_chunk_args(args):
    return _mc_chunk(*args)


def monte_carlo(
    unc,
    K: ct.StateSpace,
    n: int,
    *,
    k: float = 1.0,
    seed: int = 0,
    chunk: int = 2000,
    elastic_rad_s=None,
    band: float = 0.15,
    executor=None,
) -> MonteCarloResult:
    """Monte Carlo stability over ``n`` deltas drawn uniformly from scaled(k), streamed in chunks.

    Memory stays bounded whatever ``n``: each chunk of ``chunk`` samples is drawn, closed, reduced to its
    statistics (worst abscissa, least elastic damping, the deltas that gave them) and dropped. About
    ``chunk * nx^2 * 40`` bytes a chunk at once (nx the closed loop's states): 2000 samples of a 23-state loop,
    about 40 MB.

    Parameters
    ----------
    unc : UncertainLFT
    K : control.StateSpace
    n : int
    k : float
        Scale of the uncertainty set (k = 1: the model's ranges).
    seed : int
        Each chunk draws from its own stream, ``SeedSequence(seed).spawn(n_chunks)``: the same (seed, chunk)
        give the same result on any executor.
    elastic_rad_s : sequence of float, optional
        Open-loop elastic frequencies; the least damped closed-loop root within +-``band`` of one is tracked.
    executor : concurrent.futures.Executor, optional
        Where the chunks run (:mod:`robust_hsv.parallel`); default in this process.
    """
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
        raise InputError(f"n must be a positive integer, got {n!r}")
    if isinstance(chunk, bool) or not isinstance(chunk, (int, np.integer)) or chunk < 1:
        raise InputError(f"chunk must be a positive integer, got {chunk!r}")
    cl = lft_closed_loop(unc, K)
    bands = None if elastic_rad_s is None else [((1 - band) * w, (1 + band) * w) for w in elastic_rad_s]
    parts = chunks(int(n), int(chunk))
    seeds = np.random.SeedSequence(seed).spawn(len(parts))
    res = run_map(
        _mc_chunk_args, [(cl, float(k), s, b - a, bands) for (a, b), s in zip(parts, seeds)], executor=executor
    )
    w = max(res, key=lambda r: r["worst"])
    damp = [r for r in res if np.isfinite(r["min_damp"])]
    d = min(damp, key=lambda r: r["min_damp"]) if damp else res[0]
    return MonteCarloResult(
        int(n),
        sum(r["n_unstable"] for r in res),
        w["worst"],
        w["worst_delta"],
        d["min_damp"] if damp else float("nan"),
        d["min_damp_delta"],
        sum(r["sum"] for r in res) / n,
        tuple(p.name for p in unc.params),
    )
