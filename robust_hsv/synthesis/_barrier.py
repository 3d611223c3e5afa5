"""A small log-barrier (central-path) method for LMI problems whose minimizer must be unique.

Why it exists: an interior-point SDP solver returns *some* point within its
tolerances of the optimal set. Where that set is flat (the guaranteed-cost
LMIs here: the cost hardly sees the unweighted states' directions of the
Lyapunov matrix), the point it returns depends on its tolerances, its
regularization and the BLAS kernel, and so does the gain. The central-path
point

    x(mu) = argmin_x  f0(x) + mu * phi(x),    phi(x) = -sum_L logdet S_L(x),

with every ``S_L`` affine in x, is unique (phi is strictly convex when the
map x -> (S_L(x)) is injective, f0 is convex), lies strictly inside every
LMI, and is within ``mu * nu`` of the best value of f0 over the LMIs
(nu = sum of the LMIs' sizes; Boyd and Vandenberghe, Convex Optimization,
sec. 11.6). Damped Newton converges to it quadratically, so what comes back
is x(mu) to near machine precision whatever the floating-point path.

Everything is dense numpy: the problems here have at most a few hundred
variables and LMIs of at most a few dozen rows. On matrices that small BLAS
threads only cost (measured: 8 ms against 0.2 ms for one Hessian block with
two threads against one), so the callers run it within
``robust_hsv.parallel.one_blas_thread()``; one thread is also one summation
order.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
import scipy.linalg

__all__ = [
    "AffineLMI",
    "affine_lmis",
    "BarrierResult",
    "central_point",
    "strictly_feasible_point",
    "BarrierError",
    "NoInterior",
]


class BarrierError(ArithmeticError):
    """Newton's method could not proceed (no descent direction, no feasible step)."""


class TimeLimitReached(BarrierError):
    """The solve passed its deadline (``time_limit_s``): no result, said as a limit, not as a failure."""


def _check_deadline(deadline) -> None:
    if deadline is not None and time.perf_counter() > deadline:
        raise TimeLimitReached("the time limit was reached before the central point")


class NoInterior(BarrierError):
    """Phase one found no point strictly inside every LMI; the message says how that was decided."""


@dataclass(frozen=True)
class AffineLMI:
    """``S(x) = S0 + sum_i x_i S[i] > 0`` (positive definite), with a name for messages."""

    name: str
    S0: np.ndarray  # (p, p)
    S: np.ndarray  # (m, p, p)

    @property
    def size(self) -> int:
        return self.S0.shape[0]

    def value(self, x) -> np.ndarray:
        return self.S0 + np.tensordot(x, self.S, axes=(0, 0))


def affine_lmis(fun, m: int) -> list:
    """The affine LMIs ``S(x) > 0`` that ``fun(x) -> [(name, S), ...]`` builds (affine in x, m variables).

    From m + 1 evaluations of ``fun``: S0 = fun(0), S[i] = fun(e_i) - S0.
    """
    first = fun(np.zeros(m))
    names = [n for n, _ in first]
    S0 = [np.asarray(S, dtype=float) for _, S in first]
    Ss = [np.empty((m,) + S.shape) for S in S0]
    e = np.zeros(m)
    for i in range(m):
        e[i] = 1.0
        for k, (_, S) in enumerate(fun(e)):
            Ss[k][i] = np.asarray(S, dtype=float) - S0[k]
        e[i] = 0.0
    return [AffineLMI(n, (a + a.T) / 2, (b + np.swapaxes(b, 1, 2)) / 2) for n, a, b in zip(names, S0, Ss)]


def _barrier(lmis, x, need_hessian=True):
    """phi(x), its gradient and Hessian; phi = inf where some S_L(x) is not positive definite."""
    m = len(x)
    phi, g = 0.0, np.zeros(m)
    H = np.zeros((m, m)) if need_hessian else None
    for L in lmis:
        try:
            C = np.linalg.cholesky(L.value(x))
        except np.linalg.LinAlgError:
            return np.inf, None, None
        phi -= 2.0 * np.sum(np.log(np.diag(C)))
        if not need_hessian:
            continue
        Ci = np.linalg.inv(C)
        T = np.matmul(np.matmul(Ci, L.S), Ci.T).reshape(m, -1)  # C^-1 S_i C^-T, flattened
        g -= T @ np.eye(L.size).ravel()  # -tr(S^-1 S_i)
        H += T @ T.T  # tr(S^-1 S_i S^-1 S_j)
    return phi, g, H


@dataclass(frozen=True)
class BarrierResult:
    x: np.ndarray
    newton_steps: int
    decrement: float  # the last Newton decrement lambda^2 / 2 (an estimate of F(x) - F(x(mu)))
    mu: float = float("nan")


def _newton_direction(H, g):
    """-H^-1 g with Jacobi scaling (H's diagonal spans many decades here); eigh where Cholesky fails."""
    if not (np.all(np.isfinite(H)) and np.all(np.isfinite(g))):
        raise BarrierError("the Newton system overflowed (the iterate approaches the LMIs' boundary without end)")
    dd = np.sqrt(np.maximum(np.diag(H), np.finfo(float).tiny))
    Hs = H / dd[:, None] / dd[None, :]
    gs = g / dd
    try:
        c = scipy.linalg.cho_factor(Hs)
        return -scipy.linalg.cho_solve(c, gs) / dd
    except np.linalg.LinAlgError:
        w, V = np.linalg.eigh(Hs)
        keep = w > w.max() * 1e-14
        return -(V[:, keep] @ ((V[:, keep].T @ gs) / w[keep])) / dd


def _center(objective, lmis, x, scale, tol, max_steps, steps_done=0, stop=None, deadline=None):
    """argmin objective(x)/scale + phi(x) by damped Newton from a strictly feasible x (checking ``deadline``, a
    time.perf_counter() value, before every step)."""

    def F(z, hess=True):
        phi, gp, Hp = _barrier(lmis, z, hess)
        if not np.isfinite(phi):
            return np.inf, None, None
        f, gf, Hf = objective(z, hess)
        if not np.isfinite(f):
            return np.inf, None, None
        if not hess:
            return f / scale + phi, None, None
        return f / scale + phi, gf / scale + gp, Hf / scale + Hp

    val, g, H = F(x)
    if not np.isfinite(val):
        raise BarrierError("the starting point is not strictly inside every LMI")
    steps = steps_done
    dec = prev = np.inf
    while steps < max_steps:
        _check_deadline(deadline)
        dx = _newton_direction(H, g)
        slope = float(g @ dx)
        dec = -slope / 2.0
        if slope >= 0:
            if dec <= tol:
                break
            raise BarrierError(f"Newton direction is not a descent direction (g'dx = {slope:.3g})")
        if dec <= tol or (dec < 1e-8 and dec > prev / 4):  # converged, or at the floating-point floor
            break
        prev = dec
        t = 1.0
        if dec < 1e-3 and np.isfinite(F(x + dx, hess=False)[0]):
            pass  # the quadratic-convergence region: the full step (an Armijo test cannot resolve it)
        else:
            while True:
                new, _, _ = F(x + t * dx, hess=False)
                if np.isfinite(new) and new <= val + 0.25 * t * slope:
                    break
                t *= 0.5
                if t < 1e-14:
                    raise BarrierError(f"no feasible step along the Newton direction (decrement {dec:.3g})")
        x = x + t * dx
        steps += 1
        if stop is not None and stop(x):
            return BarrierResult(x, steps, dec)
        val, g, H = F(x)
    return BarrierResult(x, steps, dec)


def central_point(frame, x0, gap, *, tol=1e-10, max_steps=400, deadline=None) -> BarrierResult:
    """x(mu) = argmin f0(x) + mu * phi(x) with mu * nu = gap * f0(x(mu)), for a convex f0 > 0.

    ``frame(x) -> (objective, lmis, xt, back)`` states the problem in
    coordinates centred on the point x (a change of variables xt -> back(xt)
    that maps xt to x; congruences leave x(mu) where it is, since they only
    add constants to phi); ``objective(xt, hessian: bool) -> (f0,
    gradient, Hessian)``; ``x0`` strictly inside every LMI; nu = the LMIs'
    sizes summed. Each stage of Newton steps works in the frame of the
    point it starts from, so the Newton systems stay well conditioned where
    the Lyapunov matrix's eigenvalues span many decades.

    The gap bound f0(x(mu)) - min f0 <= mu nu then says that the best value
    over the LMIs is at least (1 - gap) f0(x(mu)). mu is found by the fixed
    point mu <- gap f0(x(mu)) / nu (a contraction: f0(x(mu)) moves by at
    most nu per unit of mu, so the error shrinks by at least ``gap`` a
    pass); the path from the start is followed down by factors of 8. The
    result is x(mu) itself, to the Newton tolerance ``tol`` (on lambda^2 /
    2), whatever the path.
    """
    x = np.asarray(x0, dtype=float)
    here = frame(x)  # the start's frame: it also gives nu and f, and serves the first stage
    objective, lmis, xt, _ = here
    nu = sum(L.size for L in lmis)
    f = objective(xt, False)[0]
    mu = max(f / nu, 1e-300)
    steps = 0

    def stage(here, x, mu, tol):  # a stage works in the frame of its start (the first one's is built above)
        objective, lmis, xt, back = here or frame(x)
        r = _center(objective, lmis, xt, mu, tol, max_steps, steps, deadline=deadline)
        return back(r.x), r, objective(r.x, False)[0]

    while mu > 8.0 * gap * f / nu:  # down the path, to near the fixed point
        mu /= 8.0
        x, r, f = stage(here, x, mu, 1e-6)
        here, steps = None, r.newton_steps
    for _ in range(60):  # the fixed point, each centering to tol
        mu = gap * f / nu
        x, r, f = stage(here, x, mu, tol)
        here, steps = None, r.newton_steps
        if steps >= max_steps:
            raise BarrierError(f"{max_steps} Newton steps were not enough to reach the central point")
        if abs(gap * f / nu - mu) <= 1e-9 * mu:
            return BarrierResult(x, steps, r.decrement, gap * f / nu)
    raise BarrierError("the barrier weight did not settle (mu = gap f0 / nu)")


def strictly_feasible_point(lmis, x0, *, shifted, max_steps=400, deadline=None):
    """A point strictly inside every LMI; :class:`NoInterior` where there is none.

    Phase one: minimize s with ``S_L(x) + s I > 0`` for the LMIs named in
    ``shifted`` (the others must hold at x0 already), by the barrier method,
    stopping as soon as s < 0. No interior is decided by the gap bound
    (s* >= s(t) - nu / t > 0: proven), or where s falls below 1e-12 of its
    start without crossing 0 (the infimum of s is 0: the LMIs hold at best
    on their boundary, as a homogeneous set of LMIs does at x = 0).
    """
    x0 = np.asarray(x0, dtype=float)
    m = len(x0)
    aug = []
    s0 = 0.0
    for L in lmis:
        extra = np.eye(L.size)[None] if L.name in shifted else np.zeros((1, L.size, L.size))
        aug.append(AffineLMI(L.name, L.S0, np.concatenate([L.S, extra])))
        if L.name in shifted:
            s0 = max(s0, -float(np.linalg.eigvalsh(L.value(x0)).min()))
    z = np.append(x0, 2.0 * s0 + 1.0)
    # s bounded below keeps the phase-one problem bounded: S + s I > 0 and s > -1 - ... (s + s_floor > 0)
    floor = AffineLMI(
        "s_floor", np.array([[1.0 + 2.0 * s0]]), np.concatenate([np.zeros((m, 1, 1)), np.ones((1, 1, 1))])
    )
    aug.append(floor)
    nu = sum(L.size for L in aug)

    def lin(zz, hess=True):
        g = np.zeros(m + 1)
        g[-1] = 1.0
        return zz[-1], g, (np.zeros((m + 1, m + 1)) if hess else None)

    t = 1.0 / max(s0, 1e-12)
    steps = 0
    start = z[-1]
    while steps < max_steps:
        try:
            r = _center(lin, aug, z, 1.0 / t, 1e-6, max_steps, steps, stop=lambda zz: zz[-1] < 0, deadline=deadline)
        except TimeLimitReached:
            raise
        except BarrierError as exc:
            if not 0 <= z[-1] < 1e-6 * start:  # not the boundary-only case: a numerical failure, said as one
                raise
            raise NoInterior(
                f"phase one drives the worst LMI violation from {start:.3g} to {z[-1]:.3g} but not "
                f"below 0 ({exc}): at best the LMIs hold on their boundary"
            ) from None
        z, steps = r.x, r.newton_steps
        if z[-1] < 0:
            return z[:m]
        if z[-1] - nu / t > 0:
            raise NoInterior(
                f"phase one's gap bound proves it: the worst LMI violation is at least {z[-1] - nu / t:.3g} everywhere"
            )
        if z[-1] < 1e-12 * start:
            raise NoInterior(
                f"phase one drives the worst LMI violation from {start:.3g} to {z[-1]:.3g} but not "
                f"below 0: at best the LMIs hold on their boundary"
            )
        t *= 8.0
    raise BarrierError(f"phase one did not end in {max_steps} Newton steps")
