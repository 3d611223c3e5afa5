"""Packed system matrices [[A, B], [C, D]] with their signal names, and member checks."""

from __future__ import annotations

from dataclasses import dataclass

import control as ct
import numpy as np

from robust_hsv.errors import InputError

__all__ = ["Signals", "signals_of", "pack", "unpack", "as_systems", "to_ss"]


@dataclass(frozen=True)
class Signals:
    """State, input and output names of a model; two models fit together only if these agree."""

    states: tuple
    inputs: tuple
    outputs: tuple

    @property
    def nx(self) -> int:
        return len(self.states)

    @property
    def nu(self) -> int:
        return len(self.inputs)

    @property
    def ny(self) -> int:
        return len(self.outputs)


def signals_of(sys) -> Signals:
    return Signals(tuple(sys.state_labels), tuple(sys.input_labels), tuple(sys.output_labels))


def pack(sys) -> np.ndarray:
    return np.block([[sys.A, sys.B], [sys.C, sys.D]]).astype(float)


def unpack(M: np.ndarray, sig: Signals):
    n = sig.nx
    return M[:n, :n], M[:n, n:], M[n:, :n], M[n:, n:]


def to_ss(M: np.ndarray, sig: Signals, name=None) -> ct.StateSpace:
    A, B, C, D = unpack(M, sig)
    kw = {} if name is None else {"name": name}
    return ct.ss(A, B, C, D, states=list(sig.states), inputs=list(sig.inputs), outputs=list(sig.outputs), **kw)


def as_systems(members) -> tuple:
    """StateSpace objects of Members or systems, checked to share one state/input/output layout."""
    systems = tuple(getattr(m, "sys", m) for m in members)
    if not systems:
        raise InputError("need at least one model")
    for s in systems:
        if not isinstance(s, ct.StateSpace):
            raise TypeError(f"expected control.StateSpace or family Member, got {type(s).__name__}")
    ref = signals_of(systems[0])
    for i, s in enumerate(systems[1:], start=1):
        sig = signals_of(s)
        if sig != ref:
            what = "state order" if sig.states != ref.states else "inputs" if sig.inputs != ref.inputs else "outputs"
            raise InputError(
                f"model {i} does not match model 0 in its {what} "
                f"({sig.nx} states, {sig.nu} inputs, {sig.ny} outputs against {ref.nx}, {ref.nu}, {ref.ny}); "
                "build all members with the same sensor_stations and state order"
            )
    return systems
