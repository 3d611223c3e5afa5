"""robust.csv and the mu figure: the engine's robust results as an engineer reads them, from the reference run."""

import csv
import io
import math

import numpy as np
import pytest

from robust_hsv.reporting.intervals import INTERVAL_FIELDS, interval_rows, intervals_csv


@pytest.fixture(scope="module")
def reports(reference_run):
    return [reference_run["reports"][s.name] for s in reference_run["specs"] if s.name in reference_run["reports"]]


def test_robust_csv_holds_every_interval_with_its_perturbation(reports):
    """One row per design, set and Mach number; each number is the RobustMargin's own, unrounded; every
    parameter of the destabilizing delta in its delta_<name> column; the frequency in Hz is the rad/s one over
    2 pi; 'decided' is the interval's own decision against the requirement of its set."""
    rows = list(csv.DictReader(io.StringIO(intervals_csv(reports))))
    assert list(rows[0])[: len(INTERVAL_FIELDS)] == list(INTERVAL_FIELDS)
    expected = sum(len(r.robust) + len(r.structural) for r in reports)
    assert len(rows) == expected > 0
    by = {(r["design"], r["set"], float(r["mach"])): r for r in rows}
    for rep in reports:
        for which, table, need in (
            ("alpha0", rep.robust, rep.requirements.robust_margin),
            ("structural", rep.structural, rep.requirements.structural_margin),
        ):
            for mach, rm in table.items():
                row = by[(rep.design.name, which, float(mach))]
                assert float(row["k_lower"]) == rm.lower and float(row["k_upper"]) == rm.upper
                assert row["decided"] == str(rm.decided(need)) and float(row["requirement"]) == need
                w = float(row["critical_freq_rad_s"])
                assert (math.isnan(w) and math.isnan(rm.peak_freq_rad_s)) or w == rm.peak_freq_rad_s
                if not math.isnan(w):
                    assert float(row["critical_freq_hz"]) == pytest.approx(w / (2 * math.pi), rel=1e-15)
                if rm.delta is None:
                    assert not any(row[k] for k in row if k.startswith("delta_"))
                else:
                    got = np.array([float(row[f"delta_{n}"]) for n in rm.params])
                    assert np.array_equal(got, np.asarray(rm.delta, float))
                if which == "structural":
                    assert row["limiting_mode"] == rep.results["robust"].limiting[mach].label


def test_robust_csv_refuses_what_it_cannot_write(reports):
    from robust_hsv.errors import InputError

    with pytest.raises(InputError, match="more than once"):
        intervals_csv([reports[0], reports[0]])
    with pytest.raises(TypeError, match="ValidationReport"):
        intervals_csv(["lqr_m6"])
    assert interval_rows([]) == []


def test_the_mu_figure_draws_each_machs_bound_and_the_requirements(reports):
    """The figure's curves are the engine's own (RobustMargin.mu_curve, positive frequencies), one per Mach
    number of the structural set, with the requirement mu = 1 / k struct drawn."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from robust_hsv.reporting.robust_plots import mu_bound_plot

    rep = next(r for r in reports if any(len(rm.mu_curve[0]) for rm in r.structural.values()))
    fig = mu_bound_plot(rep)
    try:
        ax = fig.axes[0]
        ys = [np.asarray(line.get_ydata(), float) for line in ax.get_lines()]
        for rm in rep.structural.values():
            w, b = rm.mu_curve
            want = b[(w > 0) & np.isfinite(b)]
            assert any(y.shape == want.shape and np.array_equal(y, want) for y in ys)
        need = 1.0 / rep.requirements.structural_margin
        assert any(y.size == 2 and np.all(y == need) for y in ys)
    finally:
        plt.close(fig)
