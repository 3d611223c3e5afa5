"""Robust stability margin over an uncertainty set: an interval [lower, upper] for k_max.

k_max is the largest k for which the closed loop is stable for every delta
in ``scaled(k)`` (every parameter range k times as wide about its middle,
i.e. ``|delta_i| <= k``).

- **upper bound** (``upper``): the size ``max_i |delta_i|`` of the smallest
  destabilizing delta found by a search (coordinate axes, cube corners when
  there are few parameters, seeded random directions; along each, a scan and
  a bisection on the spectral abscissa of the closed loop, evaluated on
  stacked arrays). The loop is unstable at that delta, so k_max <= upper.
  The delta is reported.
- **lower bound** (``lower``): ``1 / max_w mu_ub(N(jw))`` where N is the closed
  loop seen by Delta and mu_ub is the D-G scaled upper bound on the mixed
  structured singular value (Fan, Tits and Doyle), minimized here
  (:func:`dg_bound`; slycot's ab13md with ``mu_solver='ab13md'``), on a
  frequency grid dense around the elastic modes and the closed-loop poles,
  with w = 0 included. Two details keep it a valid lower bound on k_max: a
  repeated delta_i I_r is bounded as r independent real scalars (a larger
  set); and real-only mu is discontinuous in frequency, so a gridded real
  bound can miss its peak -- each real channel gets a small complex companion
  (``complex_eps``, 5 % of the range by default), which makes mu continuous
  and the set larger. The bound is then for a slightly larger set, hence
  conservative. Why not ab13md by default: on this workbench's 30 x 30
  structural matrices it takes 0.4-1 s a call; the bound minimized here,
  takes about 0.2 s and is as tight within about 1 %, tighter at some
  frequencies (exact on rank-one matrices, where ab13md was seen 0.3 % loose;
  see the tests).

A gridded bound is a numerical estimate: between grid points mu can
still peak. The grid is dense where that happens (elastic and closed-loop
pole frequencies).

"Lower" and "upper" here are bounds on the stability margin k_max, the
quantity compare ranks by; on mu they are the other way round
(mu_peak is between 1/upper and 1/lower).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import control as ct
import numpy as np

from .errors import InputError
from .loops import measurement_matrices

__all__ = ["RobustMargin", "lft_closed_loop", "robust_margin", "destabilizing_delta", "mu_lower_margin", "dg_bound",
           "sampled_abscissa", "monte_carlo", "MonteCarloResult"]


@dataclass(frozen=True)
class ClosedLFT:
    """The closed loop seen by Delta: states x (plant, controller), w -> z; A(delta) = A + Bw Delta (I - Dzw Delta)^-1 Cz."""

    A: np.ndarray
    Bw: np.ndarray
    Cz: np.ndarray
    Dzw: np.ndarray
    reps: tuple

    def A_at(self, deltas: np.ndarray) -> np.ndarray:
        """Closed-loop A at each row of ``deltas`` (N, p): shape (N, n, n)."""
        deltas = np.atleast_2d(deltas)
        nw = self.Dzw.shape[0]
        D = np.zeros((deltas.shape[0], nw, nw))
        idx = np.arange(nw)
        D[:, idx, idx] = np.repeat(deltas, self.reps, axis=1)   # diag(delta_i repeated reps_i times), (N, nw, nw)
        E = np.linalg.solve(np.eye(nw)[None] - D @ self.Dzw[None], D)  # (N, nw, nw)
        return self.A[None] + self.Bw[None] @ E @ self.Cz[None]

    def abscissa(self, deltas: np.ndarray) -> np.ndarray:
        return np.max(np.linalg.eigvals(self.A_at(deltas)).real, axis=1)

    def N_at(self, w: float) -> np.ndarray:
        n = self.A.shape[0]
        return self.Cz @ np.linalg.solve(1j * w * np.eye(n) - self.A, self.Bw) + self.Dzw


def lft_closed_loop(unc, K: ct.StateSpace) -> ClosedLFT:
    """Close an :class:`~robust_hsv.uncertainty.UncertainLFT` with a controller (u = K y)."""
    M = unc.M
    nw = unc.nw
    sig = unc.signals
    plant_like = ct.ss(M.A, M.B[:, nw:], M.C[nw:], M.D[nw:, nw:], states=list(sig.states), inputs=list(sig.inputs),
                       outputs=list(sig.outputs))
    Cm, Dmu = measurement_matrices(plant_like, list(K.input_labels))
    # rows of the measured signals in the w columns (an output that depends on an uncertain parameter)
    Dmw = np.zeros((len(K.input_labels), nw))
    for i, name in enumerate(K.input_labels):
        if name in plant_like.output_index:
            Dmw[i] = M.D[nw + plant_like.output_index[name], :nw]
    from .interconnection import lower_lft

    Acl, Bcl, Ccl, Dcl = lower_lft(M.A, M.B[:, :nw], M.B[:, nw:], M.C[:nw], Cm, M.D[:nw, :nw], M.D[:nw, nw:], Dmw,
                                   Dmu, K.A, K.B, K.C, K.D)
    return ClosedLFT(Acl, Bcl, Ccl, Dcl, tuple(unc.reps))


def _directions(p: int, n_random: int, rng) -> np.ndarray:
    dirs = [np.eye(p)[i] * s for i in range(p) for s in (1.0, -1.0)]
    if p <= 8:
        from itertools import product

        dirs += [np.array(c) for c in product((-1.0, 1.0), repeat=p)]
    g = np.random.default_rng(rng)
    for _ in range(n_random):
        v = g.uniform(-1, 1, p)
        dirs.append(v / np.max(np.abs(v)))
    return np.unique(np.round(np.array(dirs), 12), axis=0)


def destabilizing_delta(cl: ClosedLFT, *, k_max: float = 10.0, n_random: int = 64, rng=0, tol: float = 1e-4):
    """The smallest destabilizing delta found (inf-norm), or (inf, None) if none up to ``k_max``.

    Along each direction v (||v||_inf = 1) the spectral abscissa of A(t v) is
    scanned on a geometric grid of t in (0, k_max] and the first crossing
    refined by bisection to ``tol`` relative.
    """
    p = len(cl.reps)
    dirs = _directions(p, n_random, rng)
    ts = np.concatenate([[0.0], np.geomspace(1e-3, k_max, 48)])
    best_t, best_d = np.inf, None
    for v in dirs:
        ab = cl.abscissa(ts[:, None] * v[None, :])
        if ab[0] >= 0:
            return 0.0, np.zeros(p)  # unstable at the centre already
        idx = np.nonzero(ab >= 0)[0]
        if idx.size == 0:
            continue
        hi = ts[idx[0]]
        lo = ts[idx[0] - 1]
        if lo >= best_t:
            continue
        while hi - lo > tol * hi:
            mid = 0.5 * (lo + hi)
            if cl.abscissa((mid * v)[None])[0] >= 0:
                hi = mid
            else:
                lo = mid
        if hi < best_t:
            best_t, best_d = hi, hi * v
    return best_t, best_d


def _grid(cl: ClosedLFT, extra=()) -> np.ndarray:
    eig = np.linalg.eigvals(cl.A)
    base = np.concatenate([[0.0], np.geomspace(1e-3, 2e3, 400)])
    dense = []
    for w0 in list(np.abs(eig.imag[eig.imag > 1e-6])) + list(extra):
        dense.append(w0 * np.linspace(0.9, 1.1, 41))
    return np.unique(np.concatenate([base] + dense)) if dense else base


def _companion(N: np.ndarray, complex_eps: float) -> np.ndarray:
    """Each real channel with a small complex companion: Z = [[N, N], [eps N, eps N]] (stacked over the first axis)."""
    if complex_eps <= 0:
        return N
    return np.concatenate([np.concatenate([N, N], axis=-1),
                           np.concatenate([complex_eps * N, complex_eps * N], axis=-1)], axis=-2)


def _structure(nw: int, complex_eps: float):
    if complex_eps > 0:
        return np.ones(2 * nw, dtype=int), np.array([1] * nw + [2] * nw, dtype=int)
    return np.ones(nw, dtype=int), np.ones(nw, dtype=int)


def _ab13md(Z, nblock, itype):
    """slycot's ab13md on one matrix: (mu, d, ghat), its certificate in the scaled form of
    :func:`_certificate_bound`."""
    from .errors import require_slycot

    slycot = require_slycot("the ab13md cross-check of the mu bound")
    mu, d, g, _ = slycot.ab13md(np.asarray(Z, dtype=complex), nblock, itype)
    d = np.asarray(d, dtype=float)
    g = np.asarray(g, dtype=float)
    return float(mu), d, (g / d ** 2 if np.all(d > 0) else np.zeros_like(g))


def _scaled_norm_bound(Z: np.ndarray, iters: int = 30):
    """A cheap upper bound on mu for a stack of matrices: sigma_max(D Z D^-1), D from Osborne's balancing of |Z|.

    Any positive diagonal D gives a valid upper bound on complex mu, which is
    itself above mixed real/complex mu; Osborne's iteration makes it a good one.
    Returns (bounds, d) with d the balancing per matrix (a start for :func:`dg_bound`).
    """
    A = np.abs(Z)
    n = A.shape[-1]
    A = A * (1.0 - np.eye(n))[None]
    d = np.ones(A.shape[:-1])
    for _ in range(iters):
        S = A * (d[..., :, None] / d[..., None, :])
        r, c = S.sum(-1), S.sum(-2)
        ok = (r > 0) & (c > 0)
        f = np.where(ok, np.sqrt(np.where(ok, c, 1.0) / np.where(ok, r, 1.0)), 1.0)
        d = d * f
        d = d / np.exp(np.mean(np.log(d), axis=-1, keepdims=True))
    Zs = d[..., :, None] * Z / d[..., None, :]
    return np.linalg.norm(Zs, ord=2, axis=(-2, -1)), d


def _certificate_bound(Z: np.ndarray, d: np.ndarray, ghat: np.ndarray) -> np.ndarray:
    """The mu upper bound that one (D, G) scaling certifies for each matrix of a stack (Fan, Tits and Doyle 1991).

    mu(Z) <= beta whenever Z^H D^2 Z + j (G Z - Z^H G) - beta^2 D^2 <= 0 for a
    positive diagonal D = diag(d) and a real diagonal G, zero on the complex
    blocks. In the scaled form Y = D Z D^-1, Ghat = D^-1 G D^-1 this is
    beta^2 = lambda_max(Y^H Y + j (Ghat Y - Y^H Ghat)), which is how it is
    computed (no D^2 that could span 30 orders of magnitude).
    """
    Y = d[:, None] * Z / d[None, :]
    Yh = np.conj(np.swapaxes(Y, -1, -2))
    M = Yh @ Y + 1j * (ghat[:, None] * Y - Yh * ghat[None, :])
    M = 0.5 * (M + np.conj(np.swapaxes(M, -1, -2)))
    return np.sqrt(np.maximum(np.linalg.eigvalsh(M)[..., -1], 0.0))


def _dg_value_grad(p: np.ndarray, Z: np.ndarray, real: np.ndarray, smooth: float = 0.0):
    """beta^2 of :func:`_certificate_bound` at p = (log d, ghat on the real blocks), and its gradient.

    With ``smooth`` > 0, the log-sum-exp ``smooth * log sum exp(lambda_i / smooth)`` of all eigenvalues
    instead of the largest (a smooth function above it, within ``smooth * log m``). The gradient of each
    eigenvalue at its eigenvector v: with Y = D Z D^-1, a = Y v, q = a - j Ghat v,
    d/d(log d_i) = 2 Re(conj(q_i) a_i - conj((Y^H q)_i) v_i) and d/d(ghat_i) = -2 Im(conj(v_i) a_i).
    """
    m = Z.shape[0]
    d = np.exp(p[:m])
    gh = np.zeros(m)
    gh[real] = p[m:]
    Y = d[:, None] * Z / d[None, :]
    Yh = Y.conj().T
    M = Yh @ Y + 1j * (gh[:, None] * Y - Yh * gh[None, :])
    lam, V = np.linalg.eigh(0.5 * (M + M.conj().T))
    if smooth > 0:
        e = np.exp((lam - lam[-1]) / smooth)
        w = e / e.sum()
        f = lam[-1] + smooth * np.log(e.sum())
    else:
        V, w, f = V[:, -1:], np.ones(1), lam[-1]
    a = Y @ V
    q = a - 1j * gh[:, None] * V
    gx = 2.0 * np.real((np.conj(q) * a - np.conj(Yh @ q) * V) @ w)
    gg = -2.0 * np.imag((np.conj(V) * a) @ w)
    return float(f), np.concatenate([gx, gg[real]])


def dg_bound(Z: np.ndarray, real, d0=None, ghat0=None, *, maxiter: int = 100):
    """The mixed real/complex mu upper bound of one matrix over scalar blocks: (beta, d, ghat).

    Minimizes the Fan-Tits-Doyle certificate (:func:`_certificate_bound`) over
    D > 0 and G from (d0, ghat0) (default: no scaling): BFGS with exact
    gradients on a log-sum-exp smoothing of the eigenvalues at three levels
    (1e-2, 1e-3, 1e-4 of the value; the largest eigenvalue is not smooth where
    it is multiple, and BFGS on it alone stalls there), then on the largest
    eigenvalue itself, ``maxiter`` iterations each. Every (d, ghat) is a
    certificate, so beta is a proven bound wherever the minimization stops;
    it is only as tight as the minimization got. Here about 0.2 s a matrix
    against 0.4-1 s for slycot's ab13md on the workbench's 30 x 30 structural
    matrices, and as tight within about 1 % (tighter at some frequencies);
    exact on rank-one matrices (tests/test_robustness.py).

    Parameters
    ----------
    Z : (m, m) complex array
    real : (m,) bool array
        Which scalar blocks are real (the others are complex).
    d0, ghat0 : (m,) arrays, optional
        A start (a certificate of a nearby frequency, or an Osborne balancing).
    """
    from scipy.optimize import minimize

    Z = np.asarray(Z, dtype=complex)
    real = np.asarray(real, dtype=bool)
    m = Z.shape[0]
    d0 = np.ones(m) if d0 is None else np.asarray(d0, dtype=float)
    ghat0 = np.zeros(m) if ghat0 is None else np.asarray(ghat0, dtype=float)
    p = np.concatenate([np.log(d0), ghat0[real]])
    best_f, best_p = _dg_value_grad(p, Z, real)[0], p
    opts = {"maxiter": maxiter, "gtol": 1e-10}
    for level in (1e-2, 1e-3, 1e-4, 0.0):
        r = minimize(_dg_value_grad, best_p, args=(Z, real, level * best_f), jac=True, method="BFGS", options=opts)
        f = _dg_value_grad(r.x, Z, real)[0] if level else r.fun
        if np.isfinite(f) and f < best_f:
            best_f, best_p = f, r.x
    d = np.exp(best_p[:m] - np.mean(best_p[:m]))   # a common factor in d changes nothing (nor ghat)
    gh = np.zeros(m)
    gh[real] = best_p[m:]
    return float(_certificate_bound(Z[None], d, gh)[0]), d, gh


def mu_lower_margin(cl: ClosedLFT, *, complex_eps: float = 0.05, extra_freqs=(), floor: float = 0.0,
                    max_calls: int | None = None, solver: str = "dg"):
    """(1 / max mu_ub, the frequency of the peak, the grid, bound refinements): a lower bound on k_max.

    Every grid point gets a certified upper bound on mu; the maximum over the
    grid is the peak. Every point starts with the cheap D-scaled complex
    bound (:func:`_scaled_norm_bound`); the point whose bound is highest is
    then refined to the D-G scaled mixed bound (:func:`dg_bound`, from its
    Osborne balancing, or slycot's ab13md with ``solver='ab13md'``), and that point's (D, G) certificate bounds every
    other point too (:func:`_certificate_bound`). The search stops when no
    point's bound is above both the largest refined value and ``floor``: a
    point whose bound is at most the peak cannot raise it, and with
    ``floor = 1/upper`` (the destabilizing delta found) a point below the
    floor could only matter where the caller clamps the bound to ``upper``.
    With ``max_calls``, the search stops after that many refinements and
    every point not refined keeps its certified bound: still a valid lower
    bound on k_max, only less tight.
    """
    if solver not in ("dg", "ab13md"):
        raise InputError(f"solver={solver!r}: expected 'dg' (the D-G bound minimized here) or 'ab13md' (slycot)")
    if np.max(np.linalg.eigvals(cl.A).real) >= 0:
        return 0.0, float("nan"), np.zeros(0), 0
    grid = _grid(cl, extra_freqs)
    n = cl.A.shape[0]
    I = np.eye(n)
    N = cl.Cz[None] @ np.linalg.solve(1j * grid[:, None, None] * I[None] - cl.A[None],
                                      np.broadcast_to(cl.Bw, (grid.size,) + cl.Bw.shape)) + cl.Dzw[None]
    Z = _companion(N, complex_eps)
    nblock, itype = _structure(N.shape[1], complex_eps)
    real = itype == 1
    bound, d_osb = _scaled_norm_bound(Z)
    done = np.zeros(grid.size, dtype=bool)
    peak, w_peak, calls = 0.0, float("nan"), 0
    while True:
        cand = np.where(done, -np.inf, bound)
        i = int(np.argmax(cand))
        if not np.isfinite(cand[i]) or cand[i] <= max(peak, floor) or (max_calls is not None and calls >= max_calls):
            break
        if solver == "ab13md":
            mu, d, gh = _ab13md(Z[i], nblock, itype)
            if np.all(d > 0):
                mu = max(mu, float(_certificate_bound(Z[i:i + 1], d, gh)[0]))  # never below what it proves
        else:
            # from this point's own Osborne balancing: measured tighter at the peak than a start from the
            # certificate of another frequency (which can sit where the largest eigenvalue is multiple)
            mu, d, gh = dg_bound(Z[i], real, d_osb[i])
        calls += 1
        mu = min(mu, bound[i])   # both are proven bounds
        done[i] = True
        bound[i] = mu
        if mu > peak:
            peak, w_peak = mu, float(grid[i])
        if np.all(d > 0):
            # the certificate bounds every other point; only those still above the peak can matter again
            live = np.flatnonzero(~done & (bound > peak))
            if live.size:
                bound[live] = np.minimum(bound[live], _certificate_bound(Z[live], d, gh))
    top = float(np.max(bound)) if bound.size else 0.0
    if top > peak:  # a point below the floor: its bound stands for it
        peak, w_peak = top, float(grid[int(np.argmax(bound))])
    return (1.0 / peak if peak > 0 else float("inf")), w_peak, grid, calls


@dataclass(frozen=True)
class RobustMargin:
    """k_max lies in [lower, upper].

    Attributes
    ----------
    lower : float
        1/mu upper bound (structured singular value, D-G scaled bound): stable for every
        delta in scaled(k) with k < lower (up to the frequency grid).
    upper : float
        Size of the smallest destabilizing delta found (inf if none up to k_search).
    delta : ndarray or None
        That delta (normalized, in units of the k = 1 ranges).
    params : tuple of str
    peak_freq_rad_s : float
        Where mu peaks.
    """

    lower: float
    upper: float
    delta: np.ndarray | None
    params: tuple
    peak_freq_rad_s: float = float("nan")
    notes: dict = field(default_factory=dict)

    def format(self) -> str:
        d = "none found" if self.delta is None else ", ".join(f"{n}={v:+.3g}" for n, v in zip(self.params, self.delta))
        return f"k in [{self.lower:.3g}, {self.upper:.3g}] (lower: 1/mu bound; upper: destabilizing delta {d})"


def robust_margin(unc, K: ct.StateSpace, *, k_search: float = 10.0, complex_eps: float = 0.05, n_random: int = 64,
                  rng=0, extra_freqs=(), max_mu_calls: int | None = None, decided_below: float | None = None,
                  decided_mu_calls: int = 2, mu_solver: str = "dg") -> RobustMargin:
    """The robust stability margin interval of controller K over the uncertain system ``unc`` (an UncertainLFT).

    Parameters
    ----------
    unc : UncertainLFT
        Its k = 1 set is the reference (the paper's alpha0 spread for the
        family's alpha0 model).
    K : control.StateSpace
        A design's controller.
    k_search : float
        How far the destabilizing search looks.
    complex_eps : float
        Relative size of the complex companion of each real channel in the mu bound.
    n_random, rng : the random directions of the search (seeded: reproducible).
    mu_solver : {'dg', 'ab13md'}
        Who minimizes the D-G bound at each refined frequency: :func:`dg_bound` or slycot's ab13md.
    max_mu_calls : int, optional
        A budget of bound refinements for the mu bound (see :func:`mu_lower_margin`): the bound stays valid,
        only less tight; ``notes['mu_budget_reached']`` says when it was spent.
    decided_below, decided_mu_calls : float, int
        When the destabilizing delta found is smaller than ``decided_below`` (a requirement on k, already
        missed whatever the mu bound says), the mu bound gets only ``decided_mu_calls`` refinements.
    """
    cl = lft_closed_loop(unc, K)
    upper, delta = destabilizing_delta(cl, k_max=k_search, n_random=n_random, rng=rng)
    floor = 1.0 / upper if np.isfinite(upper) and upper > 0 else 0.0
    budget = max_mu_calls
    if decided_below is not None and upper < decided_below:
        budget = decided_mu_calls if budget is None else min(budget, decided_mu_calls)
    lower, wpk, grid, calls = mu_lower_margin(cl, complex_eps=complex_eps, extra_freqs=extra_freqs, floor=floor,
                                              max_calls=budget, solver=mu_solver)
    notes = {"grid_points": int(grid.size), "mu_refinements": int(calls), "mu_solver": mu_solver,
             "complex_eps": complex_eps,
             "k_search": k_search, "mu_budget_reached": bool(budget is not None and calls >= budget)}
    if lower > upper:
        # mu's peak fell between grid points: the found delta proves instability, so the bound must give way
        notes["grid_missed_mu_peak"] = float(lower)
        lower = upper
    return RobustMargin(float(lower), float(upper), delta, tuple(p.name for p in unc.params), wpk, notes)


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
    out = np.concatenate([cl.abscissa(deltas[i:i + chunk]) for i in range(0, len(deltas), chunk)])
    return deltas, out


# ----------------------------------------------------------------------------- streaming Monte Carlo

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
    lam = np.linalg.eigvals(cl.A_at(deltas))                       # (n, nx)
    ab = lam.real.max(axis=1)
    i = int(np.argmax(ab))
    out = {"n": n, "n_unstable": int(np.sum(ab >= 0)), "worst": float(ab[i]), "worst_delta": deltas[i],
           "sum": float(ab.sum()), "min_damp": float("nan"), "min_damp_delta": np.full(len(cl.reps), np.nan)}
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


def monte_carlo(unc, K: ct.StateSpace, n: int, *, k: float = 1.0, seed: int = 0, chunk: int = 2000,
                elastic_rad_s=None, band: float = 0.15, executor=None) -> MonteCarloResult:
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
    from .parallel import chunks, run_map

    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
        raise InputError(f"n must be a positive integer, got {n!r}")
    if isinstance(chunk, bool) or not isinstance(chunk, (int, np.integer)) or chunk < 1:
        raise InputError(f"chunk must be a positive integer, got {chunk!r}")
    cl = lft_closed_loop(unc, K)
    bands = None if elastic_rad_s is None else [((1 - band) * w, (1 + band) * w) for w in elastic_rad_s]
    parts = chunks(int(n), int(chunk))
    seeds = np.random.SeedSequence(seed).spawn(len(parts))
    res = run_map(_mc_chunk_args, [(cl, float(k), s, b - a, bands) for (a, b), s in zip(parts, seeds)],
                  executor=executor)
    w = max(res, key=lambda r: r["worst"])
    damp = [r for r in res if np.isfinite(r["min_damp"])]
    d = min(damp, key=lambda r: r["min_damp"]) if damp else res[0]
    return MonteCarloResult(int(n), sum(r["n_unstable"] for r in res), w["worst"], w["worst_delta"],
                            d["min_damp"] if damp else float("nan"), d["min_damp_delta"],
                            sum(r["sum"] for r in res) / n, tuple(p.name for p in unc.params))
