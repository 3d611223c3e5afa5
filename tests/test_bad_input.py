"""Bad input, all in one place: each a clear error naming the file, block, argument or value."""

import numpy as np
import re

import pytest

import robust_hsv as rh
from robust_hsv.errors import PlantDataError, ScheduleError


def _edit(path, old, new, count=1):
    text = path.read_text()
    assert old in text, f"{old!r} not in {path}"
    path.write_text(text.replace(old, new, count))


def test_unknown_mach_names_the_allowed():
    with pytest.raises(ScheduleError, match=r"holds Mach 6, 10"):
        rh.plant(8)
    with pytest.raises(ValueError, match="Mach 6, 10"):
        rh.family(machs=(6, 7))


@pytest.mark.parametrize("alpha0", [-1.5, 3.01, float("nan"), "two"])
def test_alpha0_out_of_range(alpha0):
    with pytest.raises(ScheduleError, match=r"alpha0"):
        rh.plant(6, alpha0=alpha0)


def test_alpha0_inside_the_range_is_allowed():
    assert rh.plant(10, alpha0=-1.0).nstates == 21
    assert rh.plant(10, alpha0=2.5).nstates == 21


def test_missing_block_file(data_copy):
    (data_copy / "mach10" / "A22.csv").unlink()
    with pytest.raises(PlantDataError, match=r"mach10/A22.csv \[A22\]: file not found"):
        rh.load_plant_data(data_copy)


def test_wrong_shape(data_copy):
    p = data_copy / "mach6" / "A23.csv"
    lines = p.read_text().splitlines()
    p.write_text("\n".join(lines[:-1]) + "\n")
    with pytest.raises(PlantDataError, match=r"A23.csv \[A23\]: expected 9 rows of numbers, found 8"):
        rh.load_plant_data(data_copy)


def test_short_row(data_copy):
    _edit(data_copy / "A33.csv", "0.0000E+00,0.0000E+00,1.0000E+00", "0.0000E+00,1.0000E+00")
    with pytest.raises(PlantDataError, match=r"A33.csv \[A33\]: line \d+: expected 3 values, found 2"):
        rh.load_plant_data(data_copy)


def test_nan(data_copy):
    _edit(data_copy / "mach6" / "A21.csv", "9.9152E+03", "nan")
    with pytest.raises(PlantDataError, match=r"A21.csv \[A21\]: line \d+, column 2: 'nan' is not finite"):
        rh.load_plant_data(data_copy)


def test_not_a_number(data_copy):
    _edit(data_copy / "mode_shapes.csv", "1.2792E-01", "1.2792E-O1")
    with pytest.raises(PlantDataError, match=r"mode_shapes.csv \[mode_shapes\]: line \d+, column 2: '1.2792E-O1' is not a number"):
        rh.load_plant_data(data_copy)


def test_asymmetric_elastic_block(data_copy):
    _edit(data_copy / "mach6" / "A22.csv", "1.7310E-01", "1.7410E-01")
    with pytest.raises(PlantDataError, match=r"A22.csv \[A22\]: elastic block not symmetric"):
        rh.load_plant_data(data_copy)


def test_wrong_file_for_block(data_copy):
    _edit(data_copy / "plant.toml", 'a21 = "mach6/A21.csv"', 'a21 = "mach6/A22.csv"')
    with pytest.raises(PlantDataError, match=r"header '# block: A21' expected, found 'A22'"):
        rh.load_plant_data(data_copy)


def test_missing_manifest_key(data_copy):
    _edit(data_copy / "plant.toml", "weight_lb = 315722.0", "")
    with pytest.raises(PlantDataError, match=r"plant.toml \[vehicle\]: key 'weight_lb' is missing"):
        rh.load_plant_data(data_copy)


def test_missing_sensitivity_row(data_copy):
    p = data_copy / "sensitivities.csv"
    p.write_text("\n".join(l for l in p.read_text().splitlines() if not l.startswith("M_eta4")) + "\n")
    with pytest.raises(PlantDataError, match=r"sensitivities.csv \[sensitivities\]: missing rows \['M_eta4'\]"):
        rh.load_plant_data(data_copy)


def test_schedule_without_a_mach(data_copy):
    p = data_copy / "alpha0_schedule.toml"
    text = p.read_text()
    p.write_text(text[: text.rindex("[[mach]]")])
    with pytest.raises(PlantDataError, match=r"no \[\[mach\]\] entry for Mach 10"):
        rh.load_plant_data(data_copy)


def test_not_a_folder(tmp_path):
    with pytest.raises(PlantDataError, match="plant data folder not found"):
        rh.load_plant_data(tmp_path / "nowhere")
    with pytest.raises(PlantDataError, match="manifest not found"):
        rh.load_plant_data(tmp_path)
    with pytest.raises(TypeError, match="data must be a folder path"):
        rh.load_plant_data(42)


def test_a_user_folder_is_used(data_copy):
    """Another folder with the same layout changes the model: the SRGULL / ISAC path in."""
    _edit(data_copy / "mach6" / "A21.csv", "3.2156E+00", "3.5000E+00")
    G = rh.plant(6, data=data_copy)
    assert G.A[10, 1] == 3.5
    assert rh.plant(6).A[10, 1] == 3.2156
    assert np.any(rh.family(machs=[6], alpha0s=[2], data=data_copy)[0].A != rh.plant(6).A)


def test_family_repeats_and_empty():
    with pytest.raises(ValueError, match="must not repeat"):
        rh.family(alpha0s=(1, 1))
    with pytest.raises(ValueError, match="at least one"):
        rh.family(machs=())
    with pytest.raises(ValueError, match="given twice"):
        rh.plant(6, sensor_stations=(646, 646))
    with pytest.raises(ValueError, match="no member at Mach"):
        rh.family().at(6, 2.5)
    with pytest.raises(ValueError, match="unknown state"):
        rh.state_index("alpha")


# ---------------------------------------------------------------- uncertainty layer

from robust_hsv.uncertainty import RealParam, add_elastic_frequency  # noqa: E402


@pytest.mark.parametrize("kw,needle", [
    (dict(nominal=0.0, low=1.0, high=-1.0), "need low < high"),
    (dict(nominal=5.0, low=-1.0, high=1.0), "outside its range"),
    (dict(nominal=float("nan"), low=-1.0, high=1.0), "finite number"),
    (dict(nominal=0.0, low=0.0, high=0.0), "need low < high"),
])
def test_real_param_bad_ranges(kw, needle):
    with pytest.raises(ValueError, match=needle):
        RealParam("p", **kw)


def test_param_name_used_twice():
    am = rh.affine_from_family(rh.family(machs=[6]))
    m = add_elastic_frequency(am, 2, 5)
    with pytest.raises(ValueError, match="used twice|already depends"):
        add_elastic_frequency(m, 2, 5)
    with pytest.raises(ValueError, match=r"used twice: \['alpha0'\]"):
        m.with_param(RealParam("alpha0", 0, -1, 1), np.zeros_like(m.M0))


def test_mixing_members_of_different_layouts():
    a = rh.family(machs=[6], alpha0s=[2])[0]
    b = rh.family(machs=[6], alpha0s=[3], sensor_stations=(646,))[0]
    with pytest.raises(ValueError, match="does not match model 0 in its outputs"):
        rh.fit_affine([a, b], [RealParam("alpha0", 2, 2, 3)], [[2], [3]])
    with pytest.raises(ValueError, match="state order"):
        import control as ct
        G = rh.plant(6)
        H = ct.ss(G.A, G.B, G.C, G.D, states=list(reversed(G.state_labels)), inputs=G.input_labels,
                  outputs=G.output_labels)
        rh.fit_affine([G, H], [RealParam("x", 0, 0, 1)], [[0], [1]])


def test_delta_outside_the_set():
    am = rh.affine_from_family(rh.family(machs=[10]))
    with pytest.raises(ValueError, match=r"delta outside \[-1, 1\]: alpha0=1.5; pass extrapolate=True"):
        am.at([1.5])
    with pytest.raises(ValueError, match="outside"):
        am.lft().at([-1.01])
    assert am.at([1.5], extrapolate=True).nstates == 21
    with pytest.raises(ValueError, match="must have 1 entries"):
        am.at([0.1, 0.2])
    with pytest.raises(ValueError, match="unknown parameter"):
        am.at_values(beta=1.0)
    with pytest.raises(ValueError, match="positive"):
        am.scaled(0)
    with pytest.raises(ValueError, match="weights must be >= 0 and sum to 1"):
        rh.polytope(rh.family(machs=[10])).at([0.5, 0.6, 0, 0, 0])
    with pytest.raises(ValueError, match="pick one with mach="):
        rh.affine_from_family(rh.family())
    with pytest.raises(ValueError, match="integer 1..7"):
        add_elastic_frequency(am, 8, 5)
    with pytest.raises(ValueError, match=r"percentage in \(0, 100\)"):
        add_elastic_frequency(am, 1, -5)


@pytest.mark.parametrize("name", ["../../x", "/abs/path", "a/b", "", " lqr", 5, "x" * 65])
def test_a_spec_name_is_an_identifier(name):
    """A spec's name becomes output file names: it may not climb out of --out, make folders or be empty."""
    from robust_hsv.synthesis.specs import SpecFileError, spec_from_dict

    with pytest.raises(SpecFileError, match="'name' must be letters, digits"):
        spec_from_dict({"method": "lqr", "name": name}, "t.toml")
    assert spec_from_dict({"method": "lqr", "name": "lqr_m6-b2"}, "t.toml").name == "lqr_m6-b2"


@pytest.mark.parametrize("method, key, value, words", [
    ("lqr", "design_point", [6.0], "design_point must be [mach, alpha0]"),
    ("lqr", "design_point", [6.0, 2.0, 3.0], "design_point must be [mach, alpha0]"),
    ("lqr", "design_point", ["6", 2.0], "design_point must be [mach, alpha0]"),
    ("lqr", "elastic_modes", [1.5, 2], "elastic_modes must be distinct integers 1..7"),
    ("lqr", "elastic_modes", [True, 2], "elastic_modes must be distinct integers 1..7"),
    ("lqr", "elastic_modes", ["1", "2"], "elastic_modes must be distinct integers 1..7"),
    ("lqr", "R", True, "R must be a positive number"),
    ("lqr", "scaling", "magic", "scaling must be one of"),
    ("hinf", "reduce_order", 4.7, "reduce_order must be an integer"),
    ("hinf", "reduce_order", "x", "reduce_order must be an integer"),
    ("hinf", "station", "735", "station must be a number of inches"),
    ("hinf", "timeout_s", -1.0, "timeout_s must be a positive number"),
    ("hinf_state", "gtol", -1e-3, "gtol must be a positive number"),
    ("lmi", "members", [], "members must be a non-empty list"),
    ("lmi", "members", [[6, -1], [6]], "each of members must be [mach, alpha0]"),
    ("lmi", "time_limit_s", "soon", "time_limit_s must be a positive number"),
])
def test_shared_spec_fields_are_checked_when_the_spec_is_built(tmp_path, method, key, value, words):
    """One check of the fields specs share (issue 12/14): refused with the file and the key, before any solver."""
    import json as _json
    import tomllib

    from robust_hsv.synthesis.specs import SpecFileError, load_spec

    body = f'name = "x"\nmethod = "{method}"\n{key} = {_json.dumps(value)}\n'   # JSON values are TOML values
    p = tmp_path / "s.toml"
    p.write_text(body)
    tomllib.loads(body)   # the file itself is valid TOML
    with pytest.raises(SpecFileError, match=re.escape(words)) as e:
        load_spec(p)
    assert str(p) in str(e.value) and key in str(e.value)
