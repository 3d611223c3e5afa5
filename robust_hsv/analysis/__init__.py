"""Numbers computed from models, not judged: loop margins (crossings, exact eigenvalue margins, disk, delay).

May import: numpy, scipy, :mod:`robust_hsv.errors`. Judging these numbers
against requirements is :mod:`robust_hsv.validation`'s job.
"""

from .margins import (BrokenLoop, Crossing, DiskMargin, ExactMargin, ExactMargins, crossings, delay_margin,
                      disk_margin, exact_margins, frequency_grid, peak_gain)

__all__ = ["BrokenLoop", "Crossing", "DiskMargin", "ExactMargin", "ExactMargins", "crossings", "delay_margin",
           "disk_margin", "exact_margins", "frequency_grid", "peak_gain"]
