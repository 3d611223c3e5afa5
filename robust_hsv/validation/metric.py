"""The metric protocol, and the per-member context every metric reads from.

A metric is one file that subclasses :class:`Metric`: it says its ``name``
and its table ``columns``, computes a result per member (``member``) and/or
once per design (``design``), and judges them (``findings``). The report,
the verdict, the CSV/Markdown columns and the comparison rows are built from
these, so a new metric needs no edits anywhere else: pass it to
``validate(..., metrics=DEFAULT_METRICS + (MyMetric(),))``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

__all__ = ["Column", "Metric", "MemberContext"]


@dataclass(frozen=True)
class Column:
    """One column of the comparison table: ``key`` (CSV), ``header`` (text and Markdown, with its unit), ``fmt``."""

    key: str
    header: str
    fmt: str = "{:.3g}"


@dataclass(frozen=True)
class MemberContext:
    """What every metric may use about one member's closed loop (computed once by ``validate``).

    Attributes
    ----------
    member : Member
    design : Design
    A_cl : ndarray
        Closed-loop matrix (plant states first, then the controller's).
    stable : bool
    abscissa : float
    basis : ModalBasis
        The open-loop modal decomposition of the member.
    open_loop, closed_loop : ModeTable
        Labelled open-loop poles, and closed-loop poles labelled by continuation.
    loop : BrokenLoop
        The loop broken at the actuator command.
    w : ndarray
        The loop's frequency grid (rad/s), dense at its lightly damped poles, zeros and the elastic bands.
    L : ndarray
        ``loop(w)``.
    requirements : Requirements
    label_root : callable(c, root_index, root) -> str or None
        Names a root of the loop closed with loop gain c (by continuation from c = 1); None when unstable.
    """

    member: object
    design: object
    A_cl: np.ndarray
    stable: bool
    abscissa: float
    basis: object
    open_loop: object
    closed_loop: object
    loop: object
    w: np.ndarray = field(repr=False)
    L: np.ndarray = field(repr=False)
    requirements: object = None
    label_root: object = None


class Metric:
    """Base class of a validation metric.

    Subclasses set ``name`` (the key of their results) and ``columns``, and
    override what they need:

    - ``member(ctx) -> result`` per member (stored in ``MemberResult.results[name]``);
    - ``design(report, members) -> result`` once per design, after every member
      (stored in ``ValidationReport.results[name]``);
    - ``findings(report) -> list of Finding`` (FAIL or WARN clauses of the verdict);
    - ``summary(report) -> dict`` the values of its columns (worst case over the members);
    - ``passed(report) -> str`` a clause for a PASS verdict ('' for none).
    """

    name: str = ""
    columns: tuple = ()

    def member(self, ctx: MemberContext):
        return None

    def design(self, report, members, progress=None):
        return None

    def findings(self, report) -> list:
        return []

    def summary(self, report) -> dict:
        return {}

    def passed(self, report) -> str:
        return ""
