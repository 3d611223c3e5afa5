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


def dg_feasibility(Z, real, reps, beta):
    """min nu over D >= 0 with tr D = 1 and G, block diagonal over Delta's blocks (full r x r blocks for a real
    scalar repeated r times, G zero on the complex ones), of lambda_max(Z^H D Z + j (G Z - Z^H G) - beta^2 D).

    nu < 0: a (D > 0, G) certificate of mu(Z) < beta exists (D + eps I keeps it strict); nu > 0: no D-G scaling
    proves beta. The Fan-Tits-Doyle LMI as it is written, on Z unscaled, with cvxpy's complex variables, one
    variable per block (a D and a G with zero entries forced by equality constraints is solved to
    'optimal_inaccurate' more often), G unbounded. Returns (cvxpy's status, its nu, and lambda_max of the LMI
    evaluated at the D and G it returned: an upper bound on the minimum whatever the status, which proves
    feasibility where it is negative). (A bound -gamma D <= G <= gamma D with gamma of 4e3 put the solver's
    answer 1.2e-5 off in nu, its tolerance at that scale: the tests ask the unbounded problem where G is inside
    the bound.)
    """
    import cvxpy as cp

    m = Z.shape[0]
    dblocks, gblocks, cons = [], [], []
    s = 0
    for r in reps:
        Dk = cp.Variable((r, r), hermitian=True)
        cons.append(Dk >> 0)
        dblocks.append(Dk)
        gblocks.append(cp.Variable((r, r), hermitian=True) if real[s] else None)  # G is zero on a complex block
        s += r

    def block_diagonal(blocks):
        out, start = 0, 0
        for r, blk in zip(reps, blocks):
            E = np.zeros((r, m))
            E[:, start : start + r] = np.eye(r)
            if blk is not None:
                out = out + E.T @ blk @ E
            start += r
        return out

    D, G = block_diagonal(dblocks), block_diagonal(gblocks)
    nu = cp.Variable()
    M = Z.conj().T @ D @ Z + 1j * (G @ Z - Z.conj().T @ G) - beta**2 * D
    cons += [cp.real(cp.trace(D)) == 1, 0.5 * (M + M.H) << nu * np.eye(m)]
    prob = cp.Problem(cp.Minimize(nu), cons)
    prob.solve(solver="CLARABEL")
    if prob.status not in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE):
        raise RuntimeError(f"the reference LMI was not solved: cvxpy status {prob.status!r}")
    Dv, Gv = D.value, (G.value if any(g is not None for g in gblocks) else np.zeros((m, m)))
    Dv = 0.5 * (Dv + Dv.conj().T)
    L = Z.conj().T @ Dv @ Z + 1j * (Gv @ Z - Z.conj().T @ Gv) - beta**2 * Dv
    evaluated = float(np.linalg.eigvalsh(0.5 * (L + L.conj().T)).max())
    if np.linalg.eigvalsh(Dv).min() < 0:
        evaluated = float("inf")  # not a certificate
    return prob.status, float(nu.value), evaluated
