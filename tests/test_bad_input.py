"""Bad input, all in one place: each a clear error naming the file, block, argument or value."""

import os

import numpy as np
import re

import pytest

import robust_hsv as rh
from robust_hsv.errors import PlantDataError, ScheduleError
from robust_hsv.synthesis.common import SynthesisInputError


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
    with pytest.raises(
        PlantDataError, match=r"mode_shapes.csv \[mode_shapes\]: line \d+, column 2: '1.2792E-O1' is not a number"
    ):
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
    assert rh.plant(6).A[10, 1] == 3.2156  # Table 3 (A21, Mach 6), row 2 column 2 = 3.2156E+00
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


@pytest.mark.parametrize(
    "kw,needle",
    [
        (dict(nominal=0.0, low=1.0, high=-1.0), "need low < high"),
        (dict(nominal=5.0, low=-1.0, high=1.0), "outside its range"),
        (dict(nominal=float("nan"), low=-1.0, high=1.0), "finite number"),
        (dict(nominal=0.0, low=0.0, high=0.0), "need low < high"),
    ],
)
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
        H = ct.ss(
            G.A, G.B, G.C, G.D, states=list(reversed(G.state_labels)), inputs=G.input_labels, outputs=G.output_labels
        )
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


@pytest.mark.parametrize(
    "method, key, value, words",
    [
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
        ("lmi", "time_limit_s", -1.0, "time_limit_s must be a positive number"),
        ("lmi", "solver", 5, "solver must name a cvxpy solver"),
        ("lmi", "solver", "NOPE", "solver must name a cvxpy solver"),
        ("lmi", "hinf", {"w": "theta", "z": ["theta"], "u_weight": "x"}, "hinf must be {w = state"),
        ("hinf", "noise", "x", "noise must be a table of sensor noise sizes >= 0"),
        ("hinf", "noise", {"theta": -1.0}, "noise must be a table of sensor noise sizes >= 0"),
        ("hinf", "gamma0", -1.0, "gamma0 must be a positive number"),
        ("hinf_state", "gamma_factor", 1e300, "gamma_factor must be a number in (1, 1e12]"),
    ],
)
def test_shared_spec_fields_are_checked_when_the_spec_is_built(tmp_path, method, key, value, words):
    """One check of the fields specs share: refused with the file and the key, before any solver."""
    import json as _json
    import tomllib

    from robust_hsv.synthesis.specs import SpecFileError, load_spec

    def toml(v):  # JSON scalars and arrays are TOML values; tables are written inline
        return (
            ("{" + ", ".join(f"{k} = {toml(x)}" for k, x in v.items()) + "}") if isinstance(v, dict) else _json.dumps(v)
        )

    body = f'name = "x"\nmethod = "{method}"\n{key} = {toml(value)}\n'
    p = tmp_path / "s.toml"
    p.write_text(body)
    tomllib.loads(body)  # the file itself is valid TOML
    with pytest.raises(SpecFileError, match=re.escape(words)) as e:
        load_spec(p)
    assert str(p) in str(e.value) and key in str(e.value)


# ---------------------------------------------------------------- data plausibility, reading, files


def test_a_block_whose_header_names_another_mach_is_refused(data_copy):
    """The Mach 10 table copied into mach6/ loads no more: its source header says Mach 10."""
    import shutil

    shutil.copy(data_copy / "mach10" / "A21.csv", data_copy / "mach6" / "A21.csv")
    with pytest.raises(
        PlantDataError,
        match=r"mach6/A21.csv \[A21\]: header '# source: Table 7.*names Mach 10, but "
        r"the manifest reads this file for Mach 6",
    ):
        rh.load_plant_data(data_copy)


def test_swapped_mach_folders_are_refused(data_copy):
    (data_copy / "mach6").rename(data_copy / "tmp")
    (data_copy / "mach10").rename(data_copy / "mach6")
    (data_copy / "tmp").rename(data_copy / "mach10")
    with pytest.raises(PlantDataError, match=r"names Mach 10, but the manifest reads this file for Mach 6"):
        rh.load_plant_data(data_copy)


@pytest.mark.parametrize("rel, block", [("mach6/A21.csv", "A21"), ("A33.csv", "A33")])
def test_an_implausible_magnitude_is_refused(data_copy, rel, block):
    """A 1e300 typed into a block is refused with its line, not turned into a +1e150 rad/s root."""
    p = data_copy / rel
    lines = p.read_text().splitlines()
    i = next(k for k, l in enumerate(lines) if l and not l.startswith("#"))
    toks = lines[i].split(",")
    toks[0] = "1e300"
    lines[i] = ",".join(toks)
    p.write_text("\n".join(lines) + "\n")
    with pytest.raises(PlantDataError, match=rf"\[{block}\]: line {i + 1}: 1e\+300 is outside the plausible range"):
        rh.load_plant_data(data_copy)


def test_duplicate_keys_are_refused(data_copy):
    s = data_copy / "sensitivities.csv"
    row = next(l for l in s.read_text().splitlines() if l.startswith("M_alpha"))
    s.write_text(s.read_text() + row + "\n")
    with pytest.raises(PlantDataError, match=r"row 'M_alpha' is given twice"):
        rh.load_plant_data(data_copy)


def test_a_second_schedule_entry_for_a_mach_is_refused(data_copy):
    p = data_copy / "alpha0_schedule.toml"
    text = p.read_text()
    i = text.index("[[mach]]")
    j = text.index("[[mach]]", i + 1)
    p.write_text(text + "\n" + text[i:j])
    with pytest.raises(PlantDataError, match=r"\[\[mach\]\] entry for Mach 6 is given twice"):
        rh.load_plant_data(data_copy)


def test_a_repeated_header_line_is_refused(data_copy):
    p = data_copy / "mach6" / "A22.csv"
    p.write_text("# block: A22\n" + p.read_text())
    with pytest.raises(PlantDataError, match=r"header '# block:' given twice"):
        rh.load_plant_data(data_copy)


@pytest.mark.parametrize(
    "section, key, value, words",
    [
        (
            "flight_condition",
            "dynamic_pressure_psf = 1840.0",
            "dynamic_pressure_psf = -1840.0",
            "'dynamic_pressure_psf' must be positive",
        ),
        ("flight_condition", "velocity_ft_s = 5845.0", "velocity_ft_s = 0.0", "'velocity_ft_s' must be positive"),
        ("vehicle", "weight_lb = 315722.0", "weight_lb = -1.0", "'weight_lb' must be positive"),
        ("actuator", "b19 = 30.619", "b19 = 0.0", "'b19' must be nonzero"),
    ],
)
def test_physical_constants(data_copy, section, key, value, words):
    _edit(data_copy / "plant.toml", key, value)
    with pytest.raises(PlantDataError, match=re.escape(words)):
        rh.load_plant_data(data_copy)


def test_a_byte_order_mark_is_accepted_and_non_utf8_is_named(data_copy):
    p = data_copy / "mach6" / "A23.csv"
    p.write_bytes(b"\xef\xbb\xbf" + p.read_bytes())  # what Excel writes
    ref = rh.load_plant_data()
    assert np.array_equal(rh.load_plant_data(data_copy).conditions[6.0].a23.values, ref.conditions[6.0].a23.values)
    p.write_bytes(p.read_bytes().replace(b"Mach 6", b"Mach\xe9 6"))
    with pytest.raises(PlantDataError, match=r"A23.csv \[A23\]: is not UTF-8 text \(byte \d+"):
        rh.load_plant_data(data_copy)


def test_folders_where_files_belong(tmp_path):
    from robust_hsv.synthesis.design import DesignFileError, load_design
    from robust_hsv.synthesis.specs import SpecFileError, load_spec

    with pytest.raises(SpecFileError, match=rf"{re.escape(str(tmp_path))}: is a folder, not a file"):
        load_spec(tmp_path)
    with pytest.raises(DesignFileError, match=rf"{re.escape(str(tmp_path))}: is a folder, not a file"):
        load_design(tmp_path)
    p = tmp_path / "s.toml"
    p.write_bytes(b'name = "\xff"\n')
    with pytest.raises(SpecFileError, match=r"s.toml: is not UTF-8 text"):
        load_spec(p)


def test_flags_where_numbers_belong():
    with pytest.raises(ScheduleError, match="alpha0 must be a number of degrees, got True"):
        rh.plant(6, alpha0=True)
    with pytest.raises(ScheduleError, match="mach must be a number, got True"):
        rh.plant(True)
    with pytest.raises(rh.InputError, match="station must be a number of inches"):
        rh.plant(6, sensor_stations=[True])


def test_flags_where_weights_belong():
    """A TOML `true` is not a weight: float(True) would have taken it as 1.0."""
    from robust_hsv.synthesis.lqr import LQRSpec, design_lqr

    # refused when the spec is built (the file read), before a design starts; R at the synthesis
    with pytest.raises(SynthesisInputError, match=r"Q's weights must be numbers >= 0, got \{'theta': True\}"):
        LQRSpec(name="flag", Q={"theta": True})
    with pytest.raises(SynthesisInputError, match="must be numbers"):
        LQRSpec(name="text", Q={"theta": "100"})
    m = rh.family(machs=[6], alpha0s=[2]).at(6, 2)
    with pytest.raises(SynthesisInputError, match="R must be a positive number"):
        design_lqr([m], LQRSpec(name="flag", R=True))


def test_the_central_path_solver_keeps_its_time_limit():
    """time_limit_s reaches the LMI designer's own central-path solver too (it went on to 'optimal' after
    0.49 s with a limit of 0.001 s): the design fails, saying the limit, and is never stored."""
    from robust_hsv.reporting.cache import storable
    from robust_hsv.synthesis.lmi import LMISpec, design_lmi

    m = rh.family(machs=[6], alpha0s=[2]).at(6, 2)
    spec = LMISpec(
        name="quick", objective="guaranteed_cost", Q={"theta": 100.0, "thetadot": 1.0}, R=1.0, time_limit_s=1e-4
    )
    d = design_lmi([m], spec)
    assert d.status.value == "failed" and "time limit (time_limit_s = 0.0001 s)" in d.message
    assert d.diagnostics["solver_status"] == "time_limit" and not storable(d)
    assert design_lmi(
        [m],
        LMISpec(
            name="ample", objective="guaranteed_cost", Q={"theta": 100.0, "thetadot": 1.0}, R=1.0, time_limit_s=600.0
        ),
    ).ok


def test_close_stations_get_names_of_their_own():
    """735 and 735.0004 in used to share theta_x735 (21 outputs, 18 names); now every station is named exactly."""
    sys = rh.plant(6, sensor_stations=[735, 735.0004])
    assert len(set(sys.output_labels)) == sys.noutputs
    assert {"theta_x735", "theta_x735p0004", "az_x735p0004"} <= set(sys.output_labels)
    # the acceleration row is the one of the exact station (its name is parsed back)
    from robust_hsv.model.sensors import acceleration_weights

    i = sys.output_labels.index("az_x735p0004")
    j = sys.output_labels.index("az_x735")
    assert not np.array_equal(sys.C[i], sys.C[j])
    assert np.allclose(
        acceleration_weights(rh.load_plant_data(), 735.0004)[:2], acceleration_weights(rh.load_plant_data(), 735.0)[:2]
    )


def test_written_files_get_the_mode_a_plain_open_gives(tmp_path):
    import os
    import stat

    from robust_hsv._io import atomic_write_text

    old = os.umask(0o027)
    try:
        p = atomic_write_text(tmp_path / "new.txt", "x")
        with open(tmp_path / "plain.txt", "w") as fh:
            fh.write("x")
        assert stat.S_IMODE(p.stat().st_mode) == stat.S_IMODE((tmp_path / "plain.txt").stat().st_mode) == 0o640
        os.chmod(p, 0o604)
        atomic_write_text(p, "y")  # an existing file keeps its mode, as with open(p, "w")
        assert stat.S_IMODE(p.stat().st_mode) == 0o604
    finally:
        os.umask(old)


# ---------------------------------------------------------------- the LMI's infeasible vs failed


@pytest.mark.parametrize("region", [{"decay_rate": 2.0}, {"decay_rate": 1e4}, {"max_frequency": 1e-3}])
def test_an_empty_lmi_region_is_infeasible_not_failed(region):
    """An empty region is 'infeasible', not 'failed': for the reference guaranteed-cost objective, phase one of
    the central-path method proves it (its gap bound); for the cvxpy objectives (min_gain here), where Clarabel
    breaks down on some of these regions, a feasibility pass tells the empty region from a numerical failure;
    nothing already set (scaling='balance') is suggested."""
    import dataclasses

    from robust_hsv.synthesis.specs import load_spec, synthesize
    from robust_hsv.synthesis import Status

    from conftest import DESIGNS

    base = load_spec(DESIGNS / "lmi_all.toml")
    assert base.scaling == "balance"
    spec = dataclasses.replace(base, region=dataclasses.replace(base.region, **region))
    d = synthesize(spec, rh.family())
    assert d.status is Status.INFEASIBLE, d.message
    assert "phase one" in d.message and "scaling='balance'" not in d.message
    d = synthesize(dataclasses.replace(spec, objective="min_gain", solver=None), rh.family())
    assert d.status is Status.INFEASIBLE, d.message
    assert "infeasible" in d.message and "scaling='balance'" not in d.message


# ---------------------------------------------------------------- compare's outputs


def test_the_html_report_refuses_what_it_cannot_show(tmp_path):
    """render_html takes ValidationReports, one row per report in their order, figures that exist and are the
    image their suffix says, and a manifest of plain JSON data; each refusal names what was wrong."""
    from robust_hsv.reporting.html import render_html, write_html_report

    with pytest.raises(TypeError, match=r"reports\[0\] must be a ValidationReport, got object"):
        render_html([object()])
    with pytest.raises(TypeError, match="reports must be a sequence of ValidationReport, got str"):
        render_html("lqr_m6")
    with pytest.raises(ValueError, match=r"rows are for designs \['x'\], the reports for \[\]"):
        render_html([], [{"design": "x"}])
    with pytest.raises(TypeError, match=r"rows\[0\] must be a dict with a 'design' key"):
        render_html([], [("x",)])
    with pytest.raises(ValueError, match=r"design_figures names design\(s\) \['nope'\] that are not among the reports"):
        render_html([], design_figures={"nope": []})
    with pytest.raises(ValueError, match="figure .*missing.png: cannot be read"):
        render_html([], family_figures=[tmp_path / "missing.png"])
    (tmp_path / "fake.png").write_text("not a picture")
    with pytest.raises(ValueError, match=r"figure .*fake.png: not a valid image/png file \(13 bytes"):
        render_html([], family_figures=[tmp_path / "fake.png"])
    with pytest.raises(ValueError, match=r"figure .*x.gif: the page embeds \['.jpeg', '.jpg', '.png', '.svg'\] files"):
        render_html([], family_figures=[tmp_path / "x.gif"])
    with pytest.raises(TypeError, match="family_figures must be a sequence of file paths, got PosixPath"):
        render_html([], family_figures=tmp_path / "fake.png")
    with pytest.raises(TypeError, match="manifest must hold plain JSON data"):
        render_html([], manifest={"when": object()})
    with pytest.raises(TypeError, match="manifest must be a dict"):
        write_html_report(tmp_path / "index.html", [], manifest=["not", "a", "dict"])
    assert not (tmp_path / "index.html").exists()  # refused before anything is written


def _cli(argv, capsys):
    from robust_hsv.cli import main

    rc = main(argv)
    cap = capsys.readouterr()
    return rc, cap.out, cap.err


@pytest.mark.parametrize(
    "extra, words",
    [
        (["--designs", ","], "--designs ',' names no design"),
        (["--designs", "lqr_m6,lqr_m6"], "--designs names lqr_m6 more than once"),
        (["--out", ""], "--out is empty: name a folder"),
    ],
)
def test_compare_refuses_bad_selections_and_outputs_before_any_work(extra, words, capsys, tmp_path):
    argv = ["compare", "--no-figures", "--no-robust"] + (["--out", str(tmp_path / "r")] if "--out" not in extra else [])
    rc, out, err = _cli(argv + extra, capsys)
    assert rc == 2 and words in err and len(err.strip().splitlines()) == 1
    assert "synthesizing" not in err  # refused before any work


def test_compare_out_that_is_a_file_foreign_or_unwritable(capsys, tmp_path):
    f = tmp_path / "file"
    f.write_text("x")
    rc, _, err = _cli(["compare", "--out", str(f)], capsys)
    assert rc == 2 and f"--out {f}: is a file, not a folder" in err and "synthesizing" not in err
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "thesis.tex").write_text("mine")
    rc, _, err = _cli(["compare", "--out", str(mine)], capsys)
    assert rc == 2 and "holds thesis.tex, which no report writes" in err
    assert (mine / "thesis.tex").read_text() == "mine"
    rc, _, err = _cli(["compare", "--out", str(f / "sub")], capsys)  # below a file: cannot be made
    assert rc == 2 and "cannot write there" in err and "synthesizing" not in err


def test_compare_twice_gives_the_same_tables_byte_for_byte(capsys, tmp_path, monkeypatch):
    """Timings are kept apart (timings.csv, the manifest): the comparison files are reproducible. Run a computes
    (and fills an empty run cache), run b reads the cache, run c computes again (--no-cache): all three give
    the same bytes."""
    import json

    monkeypatch.setenv("ROBUST_HSV_CACHE_DIR", str(tmp_path / "cache"))
    for out, extra in (("a", []), ("b", []), ("c", ["--no-cache"])):
        rc, _, err = _cli(
            [
                "compare",
                "--designs",
                "lqr_m6",
                "--machs",
                "6",
                "--alpha0s",
                "-1,3",
                "--no-figures",
                "--out",
                str(tmp_path / out),
                *extra,
            ],
            capsys,
        )
        assert rc == 0
        assert ("from the run cache" in err) == (out == "b"), err
    for name in ("comparison.csv", "comparison.md", "findings.csv"):
        for other in ("b", "c"):
            assert (tmp_path / "a" / name).read_bytes() == (tmp_path / other / name).read_bytes(), (name, other)
        assert b"synth" not in (tmp_path / "a" / name).read_bytes()
    stages_b = {t["stage"] for t in json.loads((tmp_path / "b" / "manifest.json").read_text())["timings"]}
    assert "cache" in stages_b and "synthesis" not in stages_b
    m = json.loads((tmp_path / "a" / "manifest.json").read_text())
    assert [d["name"] for d in m["designs"]] == ["lqr_m6"] and m["family"]["machs"] == [6.0]
    assert m["family"]["data_identity"] == rh.load_plant_data().identity
    assert {"control", "numpy", "python"} <= set(m["versions"]) and m["command"][:2] == ["robust-hsv", "compare"]
    assert sorted(m["files"]) == sorted(p.name for p in (tmp_path / "a").iterdir())
    stages = {(t["design"], t["stage"]) for t in m["timings"]}
    assert {("lqr_m6", "synthesis"), ("lqr_m6", "validation")} <= stages
    assert (tmp_path / "a" / "timings.csv").read_text().startswith("design,stage,seconds\n")


def test_a_report_folder_describes_one_run(monkeypatch, capsys, tmp_path):
    """Ctrl-C while figures are written leaves the older report whole (one line, exit 130); a narrower rerun
    leaves none of the older designs' figures behind; no staging folder is left beside it."""
    import robust_hsv.reporting.plots as plots

    out = tmp_path / "rep"
    few = ["--machs", "10", "--alpha0s", "2", "--no-robust"]  # what is tested is the folder, not the verdicts
    rc, _, _ = _cli(["compare", "--designs", "lqr_m6", *few, "--out", str(out)], capsys)
    assert rc == 0
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    assert "loop_lqr_m6.png" in before

    def interrupt(*a, **k):
        raise KeyboardInterrupt

    monkeypatch.setattr(plots, "loop_bode_nichols", interrupt)
    rc, _, err = _cli(["compare", "--designs", "hinf_state_m6", *few, "--out", str(out)], capsys)
    assert rc == 130 and "Traceback" not in err
    assert err.strip().splitlines()[-1] == (
        f"robust-hsv compare: interrupted; {out}/ is as it was before this run (its partial output was discarded)"
    )
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before
    monkeypatch.undo()
    rc, _, _ = _cli(["compare", "--designs", "hinf_state_m6", *few, "--out", str(out)], capsys)
    assert rc == 0
    names = {p.name for p in out.iterdir()}
    assert "loop_hinf_state_m6.png" in names and not any("lqr_m6" in n for n in names)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["rep"]


# ---------------------------------------------------------------- the bad-input hunt's list, case by case

#: Every bad input and fault the first bad-input hunt found, and the test that answers it (file::test). The test
#: below keeps this list honest: every test it names exists.
HUNT_CASES = [
    (
        "edited controller (signs, swapped inputs, A entry) loads as optimal",
        "test_synthesis_design.py::test_an_edited_design_file_is_refused",
    ),
    (
        "renamed / duplicated controller signals, edited metadata",
        "test_synthesis_design.py::test_an_edited_design_file_is_refused",
    ),
    ("compare without slycot: traceback", "test_cli.py::test_compare_without_slycot_names_it_and_goes_on"),
    ("spec name climbs out of --out, makes folders, is empty", "test_bad_input.py::test_a_spec_name_is_an_identifier"),
    ("two specs with the same name", "test_synthesis_registry.py::test_two_specs_with_one_name_are_refused"),
    (
        "bad spec values: tracebacks, raw messages, silent coercions",
        "test_bad_input.py::test_shared_spec_fields_are_checked_when_the_spec_is_built",
    ),
    ("plant(6, alpha0=True)", "test_bad_input.py::test_flags_where_numbers_belong"),
    (
        "infeasible LMI region reported as failed, advice already set",
        "test_bad_input.py::test_an_empty_lmi_region_is_infeasible_not_failed",
    ),
    ("1e300 in A21 or A33", "test_bad_input.py::test_an_implausible_magnitude_is_refused"),
    ("Mach 10 table in mach6/", "test_bad_input.py::test_a_block_whose_header_names_another_mach_is_refused"),
    ("Mach folders swapped", "test_bad_input.py::test_swapped_mach_folders_are_refused"),
    ("duplicated derivative row", "test_bad_input.py::test_duplicate_keys_are_refused"),
    ("second [[mach]] schedule entry", "test_bad_input.py::test_a_second_schedule_entry_for_a_mach_is_refused"),
    ("physical constants not positive, B19 zero", "test_bad_input.py::test_physical_constants"),
    ("files written 0600", "test_bad_input.py::test_written_files_get_the_mode_a_plain_open_gives"),
    (
        "Ctrl-C traceback; stale figures beside new tables; narrower rerun",
        "test_bad_input.py::test_a_report_folder_describes_one_run",
    ),
    ("run manifest", "test_bad_input.py::test_compare_twice_gives_the_same_tables_byte_for_byte"),
    ("stations 735 and 735.0004 share a name", "test_bad_input.py::test_close_stations_get_names_of_their_own"),
    (
        "--designs ',' and --designs lqr_m6,lqr_m6, --out ''",
        "test_bad_input.py::test_compare_refuses_bad_selections_and_outputs_before_any_work",
    ),
    (
        "--out a file or unwritable, found after the work",
        "test_bad_input.py::test_compare_out_that_is_a_file_foreign_or_unwritable",
    ),
    ("load_spec / load_design on a folder; non-UTF-8", "test_bad_input.py::test_folders_where_files_belong"),
    ("BOM'd or non-UTF-8 CSV", "test_bad_input.py::test_a_byte_order_mark_is_accepted_and_non_utf8_is_named"),
    (
        "comparison files not byte-identical (timings)",
        "test_bad_input.py::test_compare_twice_gives_the_same_tables_byte_for_byte",
    ),
    ("H-infinity assumption error eight lines", "test_synthesis_hinf.py::test_checker_flags_h_in_the_model"),
]


def test_issue_14_cases_each_have_a_test():
    import ast
    from pathlib import Path

    here = Path(__file__).parent
    for case, ref in HUNT_CASES:
        fname, test = ref.split("::")
        names = {n.name for n in ast.walk(ast.parse((here / fname).read_text())) if isinstance(n, ast.FunctionDef)}
        assert test in names, f"{case!r}: {ref} does not exist"


# ---------------------------------------------------------------- the cases the first hunt left open


def test_an_edited_controller_is_refused_naming_what_changed(tmp_path):
    """A design file's controller gain edited by hand (x10) still stabilizes its design model, so the status it
    carries would pass the re-check; the digest of the controller the evidence was computed for catches it."""
    import json

    from robust_hsv.synthesis.design import DesignFileError
    from robust_hsv.synthesis.specs import load_spec, synthesize

    from conftest import DESIGNS

    d = synthesize(load_spec(DESIGNS / "lqr_m6.toml"), rh.family(machs=[6]))
    p = rh.save_design(d, tmp_path / "d.json")
    assert rh.load_design(p).status is d.status  # untouched: loads as it was saved
    obj = json.loads(p.read_text())
    obj["controller"]["D"] = [[10.0 * x for x in obj["controller"]["D"][0]]]
    p.write_text(json.dumps(obj))
    with pytest.raises(DesignFileError, match=r"controller was edited .*\(controller\.D no longer match"):
        rh.load_design(p)
    del obj["digest"]
    p.write_text(json.dumps(obj))
    with pytest.raises(DesignFileError, match="no 'digest'"):
        rh.load_design(p)


def test_a_second_compare_into_the_same_folder_is_refused_while_the_first_runs(tmp_path, capsys):
    from robust_hsv._io import RunFolder

    out = tmp_path / "rep"
    with RunFolder(out):  # the first run, still writing
        rc, _, err = _cli(["compare", "--designs", "lqr_m6", "--no-robust", "--no-figures", "--out", str(out)], capsys)
        assert rc == 2 and "another robust-hsv run is writing this report now" in err and str(os.getpid()) in err
        assert len(err.strip().splitlines()) == 1
    with RunFolder(out):  # released: the next run may write
        pass
    assert sorted(p.name for p in tmp_path.iterdir()) == []  # no lock file and no staging folder left


def _children(pid: int) -> set:
    """The pids whose parent is ``pid`` (Linux /proc)."""
    out = set()
    for d in os.listdir("/proc"):
        if d.isdigit():
            try:
                with open(f"/proc/{d}/stat") as f:
                    if int(f.read().rsplit(")", 1)[1].split()[1]) == pid:
                        out.add(int(d))
            except (OSError, IndexError, ValueError):
                pass
    return out


def _alive(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


@pytest.mark.skipif(not os.path.isdir("/proc"), reason="reads the process table from /proc (Linux)")
@pytest.mark.parametrize("how", ["SIGKILL", "SIGINT"])
def test_no_worker_outlives_a_killed_or_interrupted_compare(tmp_path, how):
    """compare's worker processes end within a few seconds of their parent: killed (SIGKILL, which no handler
    sees: each worker watches its parent) or interrupted (SIGINT: the parent stops the pool)."""
    import signal
    import subprocess
    import sys
    import time

    cmd = [
        sys.executable,
        "-c",
        "import sys; from robust_hsv.cli import main; sys.exit(main(sys.argv[1:]))",
        "compare",
        "--designs",
        "lqr_m6,hinf_state_m6",
        "--jobs",
        "2",
        "--no-figures",
        "--out",
        str(tmp_path / "r"),
    ]
    p = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    try:
        workers, t0 = set(), time.monotonic()
        while time.monotonic() - t0 < 60 and len(workers) < 2:
            workers = {c for c in _children(p.pid) if "spawn_main" in open(f"/proc/{c}/cmdline").read()}
            time.sleep(0.2)
        assert len(workers) >= 2, "the workers did not start"
        time.sleep(1.0)  # inside their designs
        os.kill(p.pid, getattr(signal, how))
        t0 = time.monotonic()
        while time.monotonic() - t0 < 10 and any(_alive(w) for w in workers):
            time.sleep(0.2)
        left = [w for w in workers if _alive(w)]
        assert not left, f"workers {left} outlived their parent ({how})"
        if how == "SIGINT":
            assert p.wait(timeout=30) == 130
            assert "interrupted" in p.stderr.read()
    finally:
        if p.poll() is None:
            p.kill()
        p.wait()


def test_wrong_types_give_one_line_errors():
    with pytest.raises(ValueError, match=r"machs must be a sequence of numbers, e\.g\. \[6, 10\], got 6"):
        rh.family(machs=6)
    with pytest.raises(ValueError, match=r"alpha0s must hold finite numbers"):
        rh.family(alpha0s=[0, float("nan")])
    fam = rh.family(machs=[6], alpha0s=[2])
    with pytest.raises(
        ValueError,
        match=r"Family\.at\(mach, alpha0\) takes a Mach number and an alpha0 in deg, "
        r"got at\('x', None\)",
    ):
        fam.at("x")
    with pytest.raises(ValueError, match=r"got at\(6, 'x'\)"):
        fam.at(6, "x")
    A = rh.plant(6).A.copy()
    A[3, 4] = np.nan
    with pytest.raises(ValueError, match=r"non-finite entry \(nan at row 3, column 4\)"):
        rh.classify_poles(A)
    # a 0-d array is a number (numpy's own convention); a 2-d one is not a list of stations
    np.testing.assert_array_equal(rh.plant(6, sensor_stations=np.array(735.0)).C, rh.plant(6, sensor_stations=735.0).C)
    with pytest.raises(ValueError, match="sensor_stations must be a sequence of numbers"):
        rh.plant(6, sensor_stations=np.array([[735.0]]))


@pytest.mark.parametrize("method", ["lqr", "hinf_state", "lmi"])
def test_a_weight_table_given_as_true_is_refused(method):
    from robust_hsv.synthesis.specs import SpecFileError, spec_from_dict

    with pytest.raises(SpecFileError, match=r"t\.toml: spec 'x': Q must be a table of state weights .*got True"):
        spec_from_dict({"name": "x", "method": method, "Q": True}, "t.toml")


@pytest.mark.parametrize("method", ["lqr", "hinf_state", "lmi"])
@pytest.mark.parametrize(
    ("Q", "needle"),
    [
        ({"thetaa": 1.0}, r"Q names 'thetaa', not states of the 21-state model; they are h, theta, "),
        ({"theta": True}, r"Q's weights must be numbers >= 0, got \{'theta': True\}"),
        ({"theta": -1.0}, r"Q's weights must be numbers >= 0"),
    ],
)
def test_a_weight_table_with_a_misspelled_state_or_a_non_number_is_refused_when_read(method, Q, needle):
    """When the spec file is read (compare and design load every spec before they start), naming the file: not
    after the run has started, at the synthesis of that one design."""
    from robust_hsv.synthesis.specs import SpecFileError, spec_from_dict

    with pytest.raises(SpecFileError, match=r"t\.toml: spec 'x': " + needle):
        spec_from_dict({"name": "x", "method": method, "Q": Q}, "t.toml")


def test_a_misspelled_q_state_stops_compare_before_it_starts(tmp_path, capsys):
    """The CLI reads every spec first: a spec with 'thetaa' in Q exits 2 naming the file, before any design is
    synthesized."""
    from robust_hsv.synthesis.specs import default_designs_dir

    folder = tmp_path / "designs"
    folder.mkdir()
    text = (default_designs_dir() / "lqr_m6.toml").read_text()
    assert "theta = " in text
    (folder / "lqr_m6.toml").write_text(text.replace("theta = ", "thetaa = ", 1))
    rc, out, err = _cli(["compare", "--designs-dir", str(folder), "--out", str(tmp_path / "r")], capsys)
    assert rc == 2 and "lqr_m6.toml" in err and "thetaa" in err and "synthesizing" not in err + out


def test_plants_out_naming_a_file_is_refused_before_the_tables(tmp_path, capsys):
    f = tmp_path / "file.txt"
    f.write_text("x")
    rc, out, err = _cli(["plants", "--machs", "6", "--alpha0s", "2", "--out", str(f)], capsys)
    assert rc == 2 and out == "" and "is a file; a folder for the pole map is expected" in err


def test_findings_and_summaries_refuse_what_they_cannot_read():
    """A finding's severity, sense and numbers are checked when it is made; the summary and findings.csv take
    reports (and each design once)."""
    from types import SimpleNamespace

    from robust_hsv.reporting.findings import binding_order, findings_csv
    from robust_hsv.reporting.summary import format_summary, summary_rows
    from robust_hsv.requirements import Finding

    with pytest.raises(ValueError, match="Finding.severity must be 'fail' or 'warn', got 'bad'"):
        Finding("margins", "bad", "text")
    with pytest.raises(ValueError, match=r"Finding.sense must be one of \('>=', '<='\), got '<'"):
        Finding("margins", "warn", "text", sense="<")
    with pytest.raises(ValueError, match="Finding.value must be a number .*got '3'"):
        Finding("margins", "warn", "text", value="3")
    with pytest.raises(TypeError, match="summary_rows takes ValidationReports, got int"):
        summary_rows([1])
    with pytest.raises(TypeError, match="binding_order takes Finding records, got str"):
        binding_order(["a finding"])
    with pytest.raises(ValueError, match="findings_per_design must be a non-negative int, got -1"):
        format_summary([], findings_per_design=-1)
    twin = SimpleNamespace(design=SimpleNamespace(name="d"), findings=lambda: [])
    with pytest.raises(ValueError, match=r"design name\(s\) \['d'\] given more than once"):
        findings_csv([twin, twin])


@pytest.mark.parametrize(
    "edit, field",
    [
        (lambda o: o["spec"].update(R=123.0), "spec"),
        (lambda o: o["model"].update(members=o["model"]["members"] + [[10.0, 2.0]]), "model"),
        (lambda o: o["diagnostics"].update(riccati_residual=0.0), "diagnostics"),
        (lambda o: o.update(status="inaccurate"), "status"),
    ],
)
def test_a_design_file_whose_record_was_edited_is_refused(tmp_path, edit, field):
    """The digest covers everything the status vouches for: an edited spec, member list, diagnostic or status
    loaded as optimal when the digest covered the controller alone."""
    import json

    from robust_hsv.synthesis.design import DesignFileError
    from robust_hsv.synthesis.specs import load_spec, synthesize

    from conftest import DESIGNS

    p = rh.save_design(synthesize(load_spec(DESIGNS / "lqr_m6.toml"), rh.family(machs=[6])), tmp_path / "d.json")
    obj = json.loads(p.read_text())
    edit(obj)
    p.write_text(json.dumps(obj))
    with pytest.raises(DesignFileError, match=rf"d.json: its record was edited .*\({field} no longer match"):
        rh.load_design(p)


def test_a_static_controller_that_gained_states_names_the_file(tmp_path):
    """A static controller's empty A edited to name a state: refused naming the file and the field (numpy's
    'cannot reshape array of size 0' before)."""
    import json

    from robust_hsv.synthesis.design import DesignFileError, _digests
    from robust_hsv.synthesis.specs import load_spec, synthesize

    from conftest import DESIGNS

    p = rh.save_design(synthesize(load_spec(DESIGNS / "lqr_m6.toml"), rh.family(machs=[6])), tmp_path / "d.json")
    obj = json.loads(p.read_text())
    assert obj["controller"]["states"] == []
    obj["controller"]["states"] = ["x1"]
    obj["digest"] = _digests(obj)
    p.write_text(json.dumps(obj))
    with pytest.raises(DesignFileError, match=r"d.json: controller.A must be a finite 1x1 matrix, got shape \(0,\)"):
        rh.load_design(p)
