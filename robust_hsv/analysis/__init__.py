"""Numbers computed from models, not judged: loop margins (crossings, exact eigenvalue margins, disk, delay), norms.

May import: numpy, scipy, control, and the low layers (:mod:`robust_hsv.errors`,
:mod:`robust_hsv.scaling`, the child-process runner); never synthesis or
validation. Judging these numbers against requirements is
:mod:`robust_hsv.validation`'s job.
"""

from robust_hsv.analysis.margins import (
    BrokenLoop,
    Crossing,
    DiskMargin,
    ExactMargin,
    ExactMargins,
    crossings,
    delay_margin,
    disk_margin,
    exact_margins,
    frequency_grid,
    peak_gain,
)

from robust_hsv.analysis.norms import hinf_norm, response_difference

__all__ = [
    "hinf_norm",
    "response_difference",
    "BrokenLoop",
    "Crossing",
    "DiskMargin",
    "ExactMargin",
    "ExactMargins",
    "crossings",
    "delay_margin",
    "disk_margin",
    "exact_margins",
    "frequency_grid",
    "peak_gain",
]
