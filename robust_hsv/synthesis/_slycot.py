"""Thin slycot backend: sb10ad (H-infinity synthesis) under a time limit, with its errors made readable.

Why not ``control.hinfsyn``: it starts sb10ad's gamma search at 1e100 and,
when the bisection cannot settle (h in the model), it hangs (python-control/python-control#152 on
GitHub). Here sb10ad runs in a forked child process that is killed at the
time limit, with a finite starting gamma (job=1, bisection), and the start
is raised by decades only when sb10ad says gamma was too small.

sb10ad also reports a false gamma floor for some partitions (3 disturbances,
2 errors, 2 measurements, 1 control: the lower bound it computes is
overwritten by a later workspace query and it claims gamma >= 67 where 0.11
is achievable). A zero dummy disturbance column, which changes neither the
problem nor its norm, avoids it; it is always added and removed again here.
"""

from __future__ import annotations

import time

import numpy as np

from robust_hsv._subprocess import SlycotCrash, SlycotFailure, SlycotTimeout, run_with_timeout

__all__ = ["SlycotTimeout", "SlycotFailure", "SlycotCrash", "run_with_timeout", "hinf_sb10ad", "SB10AD_INFO"]

SB10AD_INFO = {
    1: "the matrix [A - jwI, B2; C1, D12] lost full column rank: P12 has a zero on the imaginary axis",
    2: "the matrix [A - jwI, B1; C2, D21] lost full row rank: P21 has a zero on the imaginary axis",
    3: "D12 is not of full column rank: the control must be weighted in z (add a KS or control-effort weight)",
    4: "D21 is not of full row rank: every measurement needs noise (add sensor noise weights)",
    5: "an SVD did not converge",
    6: "the controller is not admissible for this gamma (gamma too small)",
    7: "the X-Riccati equation could not be solved (no admissible controller, or numerical trouble)",
    8: "the Y-Riccati equation could not be solved (no admissible controller, or numerical trouble)",
    9: "the determinant of Im2 + Tu*D11HAT*Ty*D22 is zero",
    10: "numerical problems estimating singular values of D11 blocks",
    11: "the matrices involved in gamma-iteration lost rank",
    12: "no stabilizing controller was found (the closed loop is unstable for every gamma tried)",
}


def _sb10ad_bracketed(A, B, C, D, ncon, nmeas, gamma0, gamma_max, gtol):
    """sb10ad job=1 from a finite gamma, raising the start by decades while it is 'too small' (info 6)."""
    import slycot  # through require_slycot's message when missing

    n, m = B.shape
    np_ = C.shape[0]
    gamma = gamma0
    tried = []
    while True:
        try:
            out = slycot.sb10ad(n, m, np_, ncon, nmeas, gamma, A, B, C, D, job=1, gtol=gtol)
            return out, tried
        except slycot.exceptions.SlycotArithmeticError as exc:
            info = getattr(exc, "info", None)
            tried.append((gamma, info))
            if info in (6, 7, 8, 12) and gamma * 10 <= gamma_max:
                gamma *= 10
                continue
            detail = SB10AD_INFO.get(info, str(exc))
            raise SlycotFailure("sb10ad", info, f"{detail} (gamma start {gamma:g}; tried {tried})") from None


def hinf_sb10ad(
    A,
    B,
    C,
    D,
    *,
    ncon: int,
    nmeas: int,
    gamma0: float = 10.0,
    gamma_max: float = 1e6,
    gtol: float = 1e-4,
    timeout: float = 30.0,
):
    """H-infinity synthesis by sb10ad with a bracketed bisection, a zero dummy disturbance and a time limit.

    Returns
    -------
    dict
        gamma, Ak, Bk, Ck, Dk, rcond (4 reciprocal condition numbers),
        time_s, starts (the (gamma, info) pairs that failed before success).
    """
    A, B, C, D = (np.asarray(X, dtype=float) for X in (A, B, C, D))
    n = A.shape[0]
    nw = B.shape[1] - ncon
    B1 = np.hstack([B[:, :nw], np.zeros((n, 1)), B[:, nw:]])
    D1 = np.hstack([D[:, :nw], np.zeros((D.shape[0], 1)), D[:, nw:]])
    t0 = time.perf_counter()
    out, tried = run_with_timeout(
        _sb10ad_bracketed, A, B1, C, D1, ncon, nmeas, gamma0, gamma_max, gtol, timeout=timeout
    )
    gamma, Ak, Bk, Ck, Dk, Ac, Bc, Cc, Dc, rcond = out
    return dict(
        gamma=float(gamma),
        Ak=np.asarray(Ak),
        Bk=np.asarray(Bk),
        Ck=np.asarray(Ck),
        Dk=np.asarray(Dk),
        rcond=np.asarray(rcond, dtype=float).tolist(),
        time_s=time.perf_counter() - t0,
        starts=[(float(g), i) for g, i in tried],
    )
