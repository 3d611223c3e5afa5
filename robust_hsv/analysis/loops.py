"""Closing a design's loop on a plant: what the controller measures, how it feeds back, and the broken loop.

A controller's inputs are names: plant states (state feedback: zero gain
on every state it does not name) or plant outputs (sensors). Its output is
``delta_cmd``. With y = Cy x + Dy u the measured signals and
``u = Ck xk + Dk y + d`` (d an input disturbance at the actuator command):

    (I - Dk Dy) u = Ck xk + Dk Cy x + d

The closed loop has the plant's 21 states first, then the controller's, so
:func:`robust_hsv.model.modes.classify_poles` can label it against the open loop.
"""

from __future__ import annotations

import control as ct
import numpy as np

from robust_hsv.errors import InputError
from robust_hsv.analysis.interconnection import lower_lft
from robust_hsv.model.plant import INPUT_NAME
from robust_hsv.analysis.margins import BrokenLoop

__all__ = ["measurement_matrices", "closed_loop", "loop_transfer", "broken_loop", "closed_loop_A_stack"]


def measurement_matrices(G: ct.StateSpace, names) -> tuple:
    """(Cy, Dy) selecting the named states or outputs of G."""
    states = list(G.state_labels)
    n, m = G.nstates, G.ninputs
    Cy = np.zeros((len(names), n))
    Dy = np.zeros((len(names), m))
    for i, name in enumerate(names):
        if name in G.output_index:
            k = G.output_index[name]
            Cy[i], Dy[i] = G.C[k], G.D[k]
        elif name in states:
            Cy[i, states.index(name)] = 1.0
        else:
            raise InputError(
                f"the controller measures {name!r}, which the plant neither has as a state nor as an output; "
                f"build the family with the sensor station it needs (sensor_stations=...)"
            )
    return Cy, Dy


def _check_K(G, K):
    if not isinstance(K, ct.StateSpace):
        raise TypeError(f"controller must be a control.StateSpace, got {type(K).__name__}")
    if list(K.output_labels) != [INPUT_NAME] or list(G.input_labels) != [INPUT_NAME]:
        raise InputError(
            f"controller output must be [{INPUT_NAME!r}] and the plant's input the same; "
            f"got {list(K.output_labels)} and {list(G.input_labels)}"
        )


def closed_loop(G: ct.StateSpace, K: ct.StateSpace) -> ct.StateSpace:
    """The closed loop of plant G and controller K (u = K y + d).

    Returns
    -------
    control.StateSpace
        States: G's then K's; input ``d_cmd`` (disturbance added at the
        actuator command, rad); outputs: G's outputs, then ``delta_cmd``.
    """
    _check_K(G, K)
    Cy, Dy = measurement_matrices(G, list(K.input_labels))
    A, B, C, D = G.A, G.B, G.C, G.D
    # w = d, u = K y: the plant input is d + u, and delta_cmd (d + u) is an output too
    I1, Z = np.eye(1), np.zeros((1, A.shape[0]))
    Acl, Bcl, Ccl, Dcl = lower_lft(
        A, B, B, np.vstack([C, Z]), Cy, np.vstack([D, I1]), np.vstack([D, I1]), Dy, Dy, K.A, K.B, K.C, K.D
    )
    states = list(G.state_labels) + [f"K_{s}" for s in K.state_labels] if K.nstates else list(G.state_labels)
    return ct.ss(Acl, Bcl, Ccl, Dcl, states=states, inputs=["d_cmd"], outputs=list(G.output_labels) + [INPUT_NAME])


def loop_transfer(G: ct.StateSpace, K: ct.StateSpace) -> ct.StateSpace:
    """The loop broken at the actuator command: L = -K G from the command back to itself.

    With u = K y the loop closes as u = -L u_in; so L is what margins are read
    from (negative-feedback convention: 1 + L = 0 at instability).
    """
    _check_K(G, K)
    Cy, Dy = measurement_matrices(G, list(K.input_labels))
    Gy = ct.ss(G.A, G.B, Cy, Dy)
    KG = ct.series(Gy, ct.ss(K.A, K.B, K.C, K.D))
    return ct.ss(KG.A, KG.B, -KG.C, -KG.D, inputs=["u_in"], outputs=["u_out"])


def broken_loop(G: ct.StateSpace, K: ct.StateSpace):
    """The loop broken at the actuator command as a :class:`~robust_hsv.analysis.BrokenLoop` (balanced).

    ``L = -K G_y``: states G's then K's,
    ``A_L = [[A, 0], [Bk Cy, Ak]]``, ``B_L = [B; Bk Dy]``, ``C_L = -[Dk Cy, Ck]``,
    ``D_L = -Dk Dy``; closing it with loop gain 1 gives :func:`closed_loop`'s A.
    """
    _check_K(G, K)
    Cy, Dy = measurement_matrices(G, list(K.input_labels))
    n, nk = G.nstates, K.nstates
    A = np.block([[G.A, np.zeros((n, nk))], [K.B @ Cy, K.A]])
    B = np.vstack([G.B, K.B @ Dy])
    C = -np.hstack([K.D @ Cy, K.C])
    D = -(K.D @ Dy)
    return BrokenLoop.from_matrices(A, B, C, D)


def closed_loop_A_stack(As, Bs, Cy_list, Dy_list, K: ct.StateSpace) -> np.ndarray:
    """Closed-loop A matrices of many plants with one controller, stacked: shape (N, n + nk, n + nk).

    For sweeps over thousands of sampled members (Monte Carlo): no
    python-control objects per member. ``K`` needs only ``A, B, C, D``; a
    complex ``C, D`` (a loop rotated in phase) gives complex matrices.
    """
    As, Bs = np.asarray(As), np.asarray(Bs)
    Cy, Dy = np.asarray(Cy_list), np.asarray(Dy_list)
    N, n = As.shape[0], As.shape[1]
    return lower_lft(
        As, np.zeros((N, n, 0)), Bs, np.zeros((N, 0, n)), Cy, None, None, None, Dy, K.A, K.B, K.C, K.D, a_only=True
    )
