"""Transcription of the paper's tables into plants/: shapes, entries with sign and exponent, provenance.

Reference values are read off the paper (shared/seed/000_4a4bf09be904bb75.txt),
table, row and column as printed (1-based).
"""

import re

import numpy as np
import pytest

import robust_hsv as rh
from conftest import SEED


# (table, block getter, row, col, printed value)
ENTRIES = [
    ("Table 3", lambda d: d.conditions[6.0].a21, 1, 1, -1.9950e-07),
    ("Table 3", lambda d: d.conditions[6.0].a21, 1, 2, 9.9152e03),
    ("Table 3", lambda d: d.conditions[6.0].a21, 2, 1, -9.2167e-10),
    ("Table 3", lambda d: d.conditions[6.0].a21, 9, 9, -4.7468e03),
    ("Table 3", lambda d: d.conditions[6.0].a21, 8, 2, -1.4982e05),
    ("Table 4", lambda d: d.conditions[6.0].a22, 2, 2, -1.8062e-01),
    ("Table 4", lambda d: d.conditions[6.0].a22, 4, 8, 6.0570e-02),
    ("Table 4", lambda d: d.conditions[6.0].a22, 8, 4, 6.0569e-02),
    ("Table 4", lambda d: d.conditions[6.0].a22, 9, 2, -1.8137e03),
    ("Table 5", lambda d: d.conditions[6.0].a23, 4, 1, -2.3299e07),
    ("Table 5", lambda d: d.conditions[6.0].a23, 4, 2, 2.3268e07),
    ("Table 5", lambda d: d.conditions[6.0].a23, 2, 3, 2.4628e-01),
    ("Table 6", lambda d: d.a33, 1, 1, -3.0619e01),
    ("Table 6", lambda d: d.a33, 2, 3, 1.0),
    ("Table 6", lambda d: d.a33, 3, 1, 7.4474e04),
    ("Table 6", lambda d: d.a33, 3, 3, -1.3850e02),
    ("Table 7", lambda d: d.conditions[10.0].a21, 1, 1, -9.3420e-08),
    ("Table 7", lambda d: d.conditions[10.0].a21, 2, 1, -4.5563e-10),
    ("Table 7", lambda d: d.conditions[10.0].a21, 9, 2, 5.2589e04),
    ("Table 7", lambda d: d.conditions[10.0].a21, 8, 9, 2.0684e-01),
    ("Table 8", lambda d: d.conditions[10.0].a22, 1, 1, -2.6792e-02),
    ("Table 8", lambda d: d.conditions[10.0].a22, 2, 8, -6.2456e-08),
    ("Table 8", lambda d: d.conditions[10.0].a22, 9, 9, -2.0843e00),
    ("Table 9", lambda d: d.conditions[10.0].a23, 1, 2, -2.4575e04),
    ("Table 9", lambda d: d.conditions[10.0].a23, 9, 3, -1.6173e02),
    ("Table 1", lambda d: d.mode_shapes, 1, 6, -1.7685e-01),
    ("Table 1", lambda d: d.mode_shapes, 13, 7, -2.0009e-01),
    ("Table 1", lambda d: d.mode_shapes, 5, 3, -8.3334e-04),
]


@pytest.mark.parametrize("table,get,row,col,value", ENTRIES)
def test_entries_as_printed(data, table, get, row, col, value):
    assert get(data).values[row - 1, col - 1] == value, f"{table} ({row},{col})"


def test_shapes_and_sources(data):
    for m, (t21, t22, t23) in {6.0: (3, 4, 5), 10.0: (7, 8, 9)}.items():
        fc = data.conditions[m]
        assert fc.a21.values.shape == (9, 9) and fc.a21.source.startswith(f"Table {t21}")
        assert fc.a22.values.shape == (9, 9) and fc.a22.source.startswith(f"Table {t22}")
        assert fc.a23.values.shape == (9, 3) and fc.a23.source.startswith(f"Table {t23}")
    assert data.a33.values.shape == (3, 3) and data.a33.source.startswith("Table 6")
    assert data.mode_shapes.values.shape == (13, 7) and data.mode_shapes.source.startswith("Table 1")


def test_stations_of_eq4(data):
    assert data.stations_in.tolist() == [47, 92, 158, 247, 336, 469, 646, 824, 1001, 1178, 1356, 1534, 1711]


def test_scalars(data):
    v = data.vehicle
    # paper, section "Configuration": 315,722 lb, 3.978e10 lbm-in^2, length 150 ft; B19 = 30.619 after Eq. (5)
    assert v.weight_lb == 315722.0 and v.iyy_lbm_in2 == 3.978e10 and v.length_ft == 150.0
    assert data.b19 == 30.619
    # MODEL-NOTES, by hand: m = 315722 / 32.174 = 9,813.0 slug, Iyy = 3.978e10 / 32.174 / 144 = 8.5861e6 slug ft^2
    assert v.mass_slug == pytest.approx(9813.0, abs=0.1)
    assert v.iyy_slug_ft2 == pytest.approx(8.5861e6, rel=1e-4)
    fc6, fc10 = data.conditions[6.0], data.conditions[10.0]
    # paper, section "Configuration": Mach 6 at 75,000 ft, 1840 psf, 5845 ft/s;
    # Mach 10 at 95,000 ft, 2010 psf, 9860 ft/s
    assert (fc6.altitude_ft, fc6.dynamic_pressure_psf, fc6.velocity_ft_s) == (75000.0, 1840.0, 5845.0)
    assert (fc10.altitude_ft, fc10.dynamic_pressure_psf, fc10.velocity_ft_s) == (95000.0, 2010.0, 9860.0)


def test_table2(data):
    s6, s10 = data.conditions[6.0].sensitivities, data.conditions[10.0].sensitivities
    # Table 2, SRGULL columns (Mach 6, Mach 10): rows Z_alpha, M_alpha, X_eta1, M_eta6, Z_eta7 / X_eta7;
    # 24 = Table 2's rows: Z, M, X for alpha and for each of eta1..eta7 (3 x 8)
    assert s6["Z_alpha"] == 8.1008e04 and s10["Z_alpha"] == 6.8059e04
    assert s6["M_alpha"] == 1.0748e06 and s10["M_alpha"] == 1.1756e06
    assert s6["X_eta1"] == -1.4462e00 and s10["X_eta1"] == -6.1318e01
    assert s6["M_eta6"] == -2.4174e04 and s10["M_eta6"] == -2.1489e04
    assert s6["Z_eta7"] == -5.2305e02 and s10["X_eta7"] == -1.3024e02
    assert len(s6) == len(s10) == 24


def test_paper_invariants(data):
    # A23 column 1 (inertial reaction of the wing, on a1) is the same at both Mach numbers
    assert np.array_equal(data.conditions[6.0].a23.values[:, 0], data.conditions[10.0].a23.values[:, 0])
    # A22 elastic blocks symmetric to the last printed digit (Mach 6 eta2/eta6 differs by 1e-6:
    # Table 4 row 4 column 8 = 6.0570E-02 vs row 8 column 4 = 6.0569E-02; Table 8 is exactly symmetric)
    for m in (6.0, 10.0):
        e = data.conditions[m].a22.values[2:, 2:]
        assert np.max(np.abs(e - e.T)) <= 1.0001e-6


def _seed_tables():
    text = SEED.read_text()
    lines = text.splitlines()

    def grab(title, nrows):
        i = next(k for k, l in enumerate(lines) if l.startswith(title))
        rows, k = [], i + 1
        while len(rows) < nrows:
            toks = re.sub(r"E\s*([+-])\s*(\d+)", r"E\1\2", lines[k]).split()
            k += 1
            if toks and all(re.fullmatch(r"-?\d\.\d+E[+-]\d\d", t) for t in toks):
                rows.append([float(t) for t in toks])
        return np.array(rows)

    return {t: grab(f"Table {t}", n) for t, n in [(1, 13), (3, 9), (4, 9), (5, 9), (6, 3), (7, 9), (8, 9), (9, 9)]}


@pytest.mark.skipif(
    not SEED.is_file(),
    reason="the paper's text (shared/seed) is not beside this clone; "
    "the printed-entry tests above still check the transcription",
)
def test_every_entry_against_the_paper_text(data):
    """Parse the paper's text independently and compare every transcribed number."""
    t = _seed_tables()
    assert np.array_equal(t[1], data.mode_shapes.values)
    assert np.array_equal(t[3], data.conditions[6.0].a21.values)
    assert np.array_equal(t[4], data.conditions[6.0].a22.values)
    assert np.array_equal(t[5], data.conditions[6.0].a23.values)
    assert np.array_equal(t[6], data.a33.values)
    assert np.array_equal(t[7], data.conditions[10.0].a21.values)
    assert np.array_equal(t[8], data.conditions[10.0].a22.values)
    assert np.array_equal(t[9], data.conditions[10.0].a23.values)


def test_identity_is_stable_and_content_based(data, data_copy):
    assert len(data.identity) == 64  # a SHA-256 hex digest (robust_hsv/model/data.py: hashlib.sha256().hexdigest())
    assert rh.load_plant_data(data_copy).identity == data.identity
    p = data_copy / "mach6" / "A21.csv"
    p.write_text(p.read_text().replace("9.9152E+03", "9.9153E+03"))
    assert rh.load_plant_data(data_copy).identity != data.identity


def test_cached_plant_data_is_read_only():
    """The loaded data are cached and shared: an in-place edit must fail, not change every later plant(6)."""
    import numpy as np

    d = rh.load_plant_data()
    with pytest.raises(ValueError, match="read-only"):
        d.a33.values[0, 0] = -1.0
    A = rh.plant(6).A
    A[0, 0] = 5.0  # the plant's own matrices are the caller's to change
    assert rh.plant(6).A[0, 0] == 0.0 and np.all(np.isfinite(d.a33.values))
