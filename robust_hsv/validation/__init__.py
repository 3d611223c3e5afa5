"""Validation of a design on the full 21-state model of every member: ``validate(design, members) -> ValidationReport``.

Holds: the requirements and limits (:mod:`.requirements`), the metric
protocol and the per-member context (:mod:`.metric`), one module per metric
-- stability and modes (:mod:`.stability`), loop margins judged crossing by
crossing with the exact margins as cross-check (:mod:`.margins`), the
actuator response (:mod:`.actuator`), the RMS responses to Dryden turbulence
(:mod:`.turbulence`), the robust margins (:mod:`.robust`) -- and the report
with its verdict (:mod:`.judgement`).

May import: numpy, scipy, and the layers below it (layout, data, plant,
model, uncertainty, analysis); never synthesis internals
(a Design is used through its controller) nor report/plots/cli.

Whatever model a design was made on, it is judged here on the full plant,
through the signals it really measures (state feedback: the states it names,
zero gain on the rest; output feedback: the sensor outputs). The worst case
over the members is what a design is ranked by.
"""

from __future__ import annotations

import numpy as np

from robust_hsv.errors import InputError
from robust_hsv.parallel import one_blas_thread
from robust_hsv.analysis.loops import broken_loop, closed_loop_A_stack, measurement_matrices
from robust_hsv.model.modes import RootLabel, track_branches, classify_poles, modal_basis
from robust_hsv.validation.actuator import ActuatorMetric, ActuatorResult, disturbance_response
from robust_hsv.validation.margins import LoopMargins, MarginsMetric, ModeStabilization, judge_loop, loop_grid
from robust_hsv.validation.metric import Column, MemberContext, Metric
from robust_hsv.validation.judgement import ElasticModeResult, MemberResult, ValidationReport
from robust_hsv.requirements import FAIL, WARN, Finding, Level, Limits, Requirements, Verdict
from robust_hsv.validation.robust import RobustMetric, RobustResult
from robust_hsv.validation.stability import ElasticMode, ModesResult, StabilityMetric
from robust_hsv.validation.turbulence import TurbulenceMetric, TurbulenceResult

__all__ = [
    "Limits",
    "Requirements",
    "Finding",
    "FAIL",
    "WARN",
    "Level",
    "Verdict",
    "Metric",
    "Column",
    "MemberContext",
    "StabilityMetric",
    "MarginsMetric",
    "ActuatorMetric",
    "TurbulenceMetric",
    "TurbulenceResult",
    "RobustMetric",
    "default_metrics",
    "ElasticMode",
    "ModesResult",
    "LoopMargins",
    "ModeStabilization",
    "ActuatorResult",
    "RobustResult",
    "ElasticModeResult",
    "MemberResult",
    "ValidationReport",
    "validate",
    "judge_loop",
    "loop_grid",
    "disturbance_response",
    "stability_sweep",
]


def default_metrics(
    *, limits: Limits = Limits(), robust: bool = True, uncertainty=None, structural: bool = True, executor=None
):
    """The metrics ``validate`` runs unless told otherwise: modes, margins, actuator, turbulence and (optionally)
    robust margins (their structural margins per Mach number through ``executor``, if given)."""
    out = [StabilityMetric(), MarginsMetric(), ActuatorMetric(limits), TurbulenceMetric()]
    if robust:
        out.append(RobustMetric(uncertainty, structural=structural, executor=executor))
    return tuple(out)


def stability_sweep(K, As, Bs, Cy, Dy) -> np.ndarray:
    """Spectral abscissa of the closed loop for many plants at once (stacked arrays); for Monte Carlo sweeps."""
    Acl = closed_loop_A_stack(As, Bs, Cy, Dy, K)
    return np.max(np.linalg.eigvals(Acl).real, axis=1)


def _members(members):
    ms = [members] if hasattr(members, "sys") else list(members)
    if not ms or not all(hasattr(m, "sys") and hasattr(m, "mach") for m in ms):
        raise TypeError("validate() takes a Family, a Member or a list of Members")
    return ms


def _root_labeller(loop, cl_table):
    """label(c, k, s): the label of root k of the loop closed with gain c, by continuation from c = 1."""
    A1 = loop.closed_loop_A(1.0)
    lam1 = np.linalg.eigvals(A1)
    ref = [(p.s, p.label) for p in cl_table.poles] + [
        (p.s.conjugate(), p.label) for p in cl_table.poles if p.s.imag != 0
    ]
    labels = [min(ref, key=lambda t: abs(t[0] - s))[1] for s in lam1]

    def label(c, k, s):
        perm, _, _ = track_branches(A1.astype(complex), loop.closed_loop_A(c).astype(complex), lam1, groups=labels)
        branch = int(np.nonzero(perm == k)[0][0])
        # the root sits on the imaginary axis by construction: its real part is rounding (1e-8 and below, and it
        # changes with the BLAS's summation order), so only its frequency is printed
        re = f"{s.real:+.2g}" if abs(s.real) > 1e-6 * max(1.0, abs(s)) else ""
        return RootLabel(labels[branch], (f"root {re}{s.imag:+.4g}j rad/s",))

    return label


@one_blas_thread()  # matrices of at most ~40 x 40: BLAS threads only cost (robust_hsv.parallel.one_blas_thread)
def validate(
    design,
    members,
    *,
    limits: Limits = Limits(),
    requirements: Requirements = Requirements(),
    robust: bool = True,
    uncertainty=None,
    structural: bool = True,
    metrics=None,
    progress=None,
    executor=None,
) -> ValidationReport:
    """Judge a design on the full model of every member.

    Parameters
    ----------
    design : Design
        Must carry a controller (``design.ok``).
    members : Family, Member or list of Members
        With the sensor outputs the controller measures.
    limits, requirements : Limits, Requirements
    robust : bool
        Compute the robust stability margins (per Mach): over the alpha0
        spread, and with ``structural`` also over the structural-mode
        uncertainty of ``requirements``.
    uncertainty : dict {mach: UncertainLFT} or callable(mach, members) -> UncertainLFT, optional
        Replaces the alpha0 model of each Mach's members (k = 1 is their spread).
    metrics : sequence of Metric, optional
        Default :func:`default_metrics` (``limits``, ``robust``, ``uncertainty``, ``structural`` set them up).
    progress : callable(str), optional
        Called with a short message per step.
    executor : concurrent.futures.Executor, optional
        Where the structural margins of the Mach numbers run (the largest cost of a validation, independent per
        Mach number): a process pool (:func:`robust_hsv.parallel.process_pool`) runs them side by side, with the
        same result. Default: one after another, in this process.

    Returns
    -------
    ValidationReport

    Examples
    --------
    >>> import robust_hsv as rh
    >>> fam = rh.family(machs=[6], alpha0s=[2])
    >>> d = rh.design_lqr(fam, rh.LQRSpec(design_point=(6, 2), Q={"theta": 100, "thetadot": 1}))
    >>> rep = rh.validate(d, fam, robust=False)
    >>> rep.stable_all
    True
    """
    if not getattr(design, "ok", False) or design.controller is None:
        raise InputError(
            f"design {getattr(design, 'name', design)!r} has no controller "
            f"(status {getattr(getattr(design, 'status', None), 'value', None)}); nothing to validate"
        )
    ms = _members(members)
    Ks = [design.controller_for(m.mach) for m in ms]  # a scheduled design flies its Mach number's controller
    note = progress or (lambda s: None)
    mets = tuple(
        default_metrics(limits=limits, robust=robust, uncertainty=uncertainty, structural=structural, executor=executor)
        if metrics is None
        else metrics
    )
    for mt in mets:
        if not isinstance(mt, Metric):
            raise TypeError(f"metrics must be Metric instances, got {type(mt).__name__}")
    # stacked eigen-analysis of every member's closed loop (one stack per controller)
    Acl = [None] * len(ms)
    for K in {id(K): K for K in Ks}.values():
        idx = [i for i, Ki in enumerate(Ks) if Ki is K]
        Cys, Dys = zip(*(measurement_matrices(ms[i].sys, list(K.input_labels)) for i in idx))
        stack = closed_loop_A_stack(
            np.stack([ms[i].A for i in idx]), np.stack([ms[i].B for i in idx]), np.stack(Cys), np.stack(Dys), K
        )
        for k, i in enumerate(idx):
            Acl[i] = stack[k]
    absc = np.array([np.linalg.eigvals(a).real.max() for a in Acl])
    results = []
    for i, m in enumerate(ms):
        note(f"{design.name}: {m.name}")
        basis = modal_basis(m.sys)
        ol = basis.table()
        cl = classify_poles(Acl[i], reference=basis)
        stable = bool(absc[i] < 0)
        loop = broken_loop(m.sys, Ks[i])
        w = loop_grid(loop, ol.elastic, requirements.elastic_band)
        L = loop(w)
        ctx = MemberContext(
            m,
            design,
            Acl[i],
            stable,
            float(absc[i]),
            basis,
            ol,
            cl,
            loop,
            w,
            L,
            requirements,
            _root_labeller(loop, cl) if stable else None,
        )
        res = {mt.name: mt.member(ctx) for mt in mets}
        results.append(
            MemberResult(
                m.name,
                m.mach,
                m.alpha0,
                stable,
                float(absc[i]),
                cl,
                ol,
                {k: v for k, v in res.items() if v is not None},
                {"w": w, "L": L},
            )
        )
    report = ValidationReport(design, tuple(results), limits, requirements, mets, {})
    for mt in mets:
        r = mt.design(report, members if hasattr(members, "data") else ms, progress=note)
        if r is not None:
            report.results[mt.name] = r
    return report
