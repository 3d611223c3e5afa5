"""Design models: a family member reduced to chosen states, for synthesis.

A design model keeps the rigid-body states theta, hdot, thetadot, the
actuator a1..a3 and the chosen elastic modes (eta_j, eta_jdot), and treats
the rest as follows:

- h: ``'drop'`` (default) removes it. h is an outer-loop quantity: its pole
  sits near the origin and it is nearly undetectable from pitch sensors (with
  h in the model sb10ad finds no stabilizing controller). Its couplings into
  the kept rows (A21 column 1, entries of 1e-5..1e-10 per inch) are what is
  lost. ``'keep'`` keeps it (and the H-infinity assumption check will say why
  that fails). h cannot be residualized: its row is ``hdot`` itself, so
  setting its derivative to zero would force hdot = 0, not a quasi-steady h.
- the other elastic modes: ``'truncate'`` (default) removes them exactly as
  they stand (the kept rows and columns of A, B, C, D are the full model's
  entries); ``'residualize'`` keeps their static contribution (singular
  perturbation: eta_j, eta_jdot derivatives set to zero), matching the DC
  gain of the full model from the kept states' point of view.

State-feedback gains computed on a design model act on the full model with
zero gain on every state the design model does not have.
"""

from __future__ import annotations

from dataclasses import dataclass

import control as ct
import numpy as np

from robust_hsv.model.data import N_MODES
from robust_hsv.errors import InputError
from robust_hsv.model.plant import STATE_NAMES

__all__ = ["DesignModel", "design_model", "kept_states"]

_H_CHOICES = ("drop", "keep")
_UNMODELLED = ("truncate", "residualize")


def _check_modes(modes) -> tuple:
    try:
        modes = tuple(sorted({int(j) for j in modes}))
    except (TypeError, ValueError):
        raise InputError(f"elastic_modes must be integers 1..{N_MODES}, got {modes!r}") from None
    bad = [j for j in modes if not 1 <= j <= N_MODES]
    if bad:
        raise InputError(f"elastic_modes must be integers 1..{N_MODES}, got {bad}")
    return modes


def kept_states(elastic_modes=(1, 2), h="drop") -> tuple:
    """Names of the states a design model keeps, in the order of Eq. (3)."""
    if h not in _H_CHOICES:
        raise InputError(f"h must be one of {_H_CHOICES}, got {h!r}")
    modes = _check_modes(elastic_modes)
    keep = {"theta", "hdot", "thetadot", "a1", "a2", "a3"} | {f"eta{j}" for j in modes} | {f"eta{j}dot" for j in modes}
    if h == "keep":
        keep.add("h")
    return tuple(n for n in STATE_NAMES if n in keep)


@dataclass(frozen=True)
class DesignModel:
    """A reduced model for synthesis and where it came from.

    Attributes
    ----------
    sys : control.StateSpace
        States ``states``; the member's inputs and outputs.
    states : tuple of str
    mach, alpha0 : float
    elastic_modes : tuple of int
    h : str
    unmodelled : str
    """

    sys: ct.StateSpace
    states: tuple
    mach: float
    alpha0: float
    elastic_modes: tuple
    h: str
    unmodelled: str

    @property
    def index(self) -> np.ndarray:
        """Indices of the kept states in the 21-state model."""
        return np.array([STATE_NAMES.index(n) for n in self.states])

    def embed_gain(self, K: np.ndarray) -> np.ndarray:
        """A gain on the design-model states as a gain on the 21 states (zeros elsewhere)."""
        K = np.atleast_2d(K)
        F = np.zeros((K.shape[0], len(STATE_NAMES)))
        F[:, self.index] = K
        return F


def design_model(member, *, elastic_modes=(1, 2), h="drop", unmodelled="truncate", outputs=None) -> DesignModel:
    """Reduce a family member to a design model.

    Parameters
    ----------
    member : Member
        A family member (it knows its mach and alpha0).
    elastic_modes : sequence of int
        Elastic modes to keep (default modes 1 and 2: the rigid-only design
        drives the 24 rad/s wing mode 2 unstable on the full model).
    h : {'drop', 'keep'}
    unmodelled : {'truncate', 'residualize'}
        What to do with the elastic modes not kept (see the module docstring).
    outputs : sequence of str, optional
        Keep only these outputs (default all).

    Returns
    -------
    DesignModel
    """
    sys = getattr(member, "sys", None)
    if not isinstance(sys, ct.StateSpace) or tuple(sys.state_labels) != STATE_NAMES:
        raise TypeError("design_model() takes a family Member (a 21-state plant with the states of Eq. (3))")
    if unmodelled not in _UNMODELLED:
        raise InputError(f"unmodelled must be one of {_UNMODELLED}, got {unmodelled!r}")
    names = kept_states(elastic_modes, h)
    modes = _check_modes(elastic_modes)
    keep = np.array([STATE_NAMES.index(n) for n in names])
    A, B, C, D = sys.A, sys.B, sys.C, sys.D
    if outputs is not None:
        missing = [o for o in outputs if o not in sys.output_index]
        if missing:
            raise InputError(f"unknown output(s) {missing}; the plant has {list(sys.output_labels)}")
        rows = [sys.output_index[o] for o in outputs]
        C, D = C[rows], D[rows]
        out_names = list(outputs)
    else:
        out_names = list(sys.output_labels)
    if unmodelled == "residualize":
        drop_modes = [j for j in range(1, N_MODES + 1) if j not in modes]
        elim = np.array(
            [STATE_NAMES.index(f"eta{j}") for j in drop_modes] + [STATE_NAMES.index(f"eta{j}dot") for j in drop_modes],
            dtype=int,
        )
        if elim.size:
            rest = np.array([i for i in range(len(STATE_NAMES)) if i not in set(elim)])
            A11, A12, A21, A22 = (
                A[np.ix_(rest, rest)],
                A[np.ix_(rest, elim)],
                A[np.ix_(elim, rest)],
                A[np.ix_(elim, elim)],
            )
            B1, B2 = B[rest], B[elim]
            C1, C2 = C[:, rest], C[:, elim]
            X = np.linalg.solve(A22, np.hstack([A21, B2]))
            Xa, Xb = X[:, : len(rest)], X[:, len(rest) :]
            Ar, Br = A11 - A12 @ Xa, B1 - A12 @ Xb
            Cr, Dr = C1 - C2 @ Xa, D - C2 @ Xb
            pos = {int(i): k for k, i in enumerate(rest)}
            sel = np.array([pos[int(i)] for i in keep])
            A, B, C, D = Ar[np.ix_(sel, sel)], Br[sel], Cr[:, sel], Dr
            red = ct.ss(A, B, C, D, states=list(names), inputs=list(sys.input_labels), outputs=out_names)
            return DesignModel(red, names, member.mach, member.alpha0, modes, h, unmodelled)
    red = ct.ss(
        A[np.ix_(keep, keep)],
        B[keep],
        C[:, keep],
        D,
        states=list(names),
        inputs=list(sys.input_labels),
        outputs=out_names,
    )
    return DesignModel(red, names, member.mach, member.alpha0, modes, h, unmodelled)
