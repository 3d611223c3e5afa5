"""What every figure of the report shares: the legend and title layout, one colour per Mach number."""

from __future__ import annotations

import matplotlib.pyplot as plt


def _finish(fig, handles, title, *, fontsize=13, bottom=0.05, ncol=None):
    """Legend under the axes, a title, and the layout that keeps them apart."""
    fig.legend(handles=handles, loc="lower center", ncol=ncol or len(handles), fontsize=9, frameon=False)
    fig.suptitle(title, fontsize=fontsize)
    fig.tight_layout(rect=(0, bottom, 1, 0.95))
    return fig


def _mach_colors(machs):
    base = {6.0: "tab:blue", 10.0: "tab:red"}
    cyc = plt.get_cmap("tab10")
    return {m: base.get(m, cyc(i)) for i, m in enumerate(machs)}
