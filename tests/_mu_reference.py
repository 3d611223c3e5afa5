"""Reference answers for the mu tests, computed from the definitions by cvxpy (Clarabel), independent of the
workbench's own solvers."""

import numpy as np


def rank_one_mu(a, b, real):
    """Mixed mu of a b^H exactly: det(I - Delta a b^H) = 1 - sum delta_i conj(b_i) a_i, so 1/mu is the smallest
    max |delta_i| (real on the real blocks) with sum delta_i c_i = 1 -- a second-order cone program."""
    import cvxpy as cp

    c = np.conj(b) * a
    t = cp.Variable()
    dr = cp.Variable(int(real.sum()))
    dc = cp.Variable(int((~real).sum()), complex=True)
    s = c[real] @ dr + c[~real] @ dc
    cp.Problem(cp.Minimize(t), [cp.real(s) == 1, cp.imag(s) == 0, cp.abs(dr) <= t, cp.abs(dc) <= t]).solve(
        solver="CLARABEL"
    )
    return 1.0 / t.value


def dg_feasibility(Z, real, reps, beta, gamma=np.inf):
    """min nu over D >= 0 with tr D = 1 and G, block diagonal over Delta's blocks (full r x r blocks for a real
    scalar repeated r times, G zero on the complex ones), of lambda_max(Z^H D Z + j (G Z - Z^H G) - beta^2 D).

    nu < 0: a (D > 0, G) certificate of mu(Z) < beta exists (D + eps I keeps it strict); nu > 0: no D-G scaling
    proves beta. The Fan-Tits-Doyle LMI as it is written, on Z unscaled, with cvxpy's complex variables; with
    a finite ``gamma``, G is bounded by -gamma D <= G <= gamma D on each real block.
    """
    import cvxpy as cp

    m = Z.shape[0]
    mask = np.zeros((m, m), bool)
    gmask = np.zeros((m, m), bool)
    s = 0
    for r in reps:
        mask[s : s + r, s : s + r] = True
        gmask[s : s + r, s : s + r] = bool(real[s])
        s += r
    D = cp.Variable((m, m), hermitian=True)
    G = cp.Variable((m, m), hermitian=True)
    nu = cp.Variable()
    M = Z.conj().T @ D @ Z + 1j * (G @ Z - Z.conj().T @ G) - beta**2 * D
    cons = [
        D >> 0,
        cp.real(cp.trace(D)) == 1,
        cp.multiply(~mask, D) == 0,
        cp.multiply(~gmask, G) == 0,
        0.5 * (M + M.H) << nu * np.eye(m),
    ]
    if np.isfinite(gamma):
        cons += [gamma * D - G >> 0, gamma * D + G >> 0]  # block diagonal, so blockwise
    prob = cp.Problem(cp.Minimize(nu), cons)
    prob.solve(solver="CLARABEL")
    if prob.status != cp.OPTIMAL:
        raise RuntimeError(f"the reference LMI was not solved: cvxpy status {prob.status!r}")
    return float(nu.value)
