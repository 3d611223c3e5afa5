"""The robust-hsv command line: output, files, and exit code 2 with one line for bad input."""

import subprocess
import sys

import pytest

from robust_hsv.cli import main


def test_plants_prints_tables_and_writes_figure(tmp_path, capsys):
    rc = main(["plants", "--machs", "6", "--alpha0s", "2,3", "--out", str(tmp_path / "rep")])
    out = capsys.readouterr().out
    assert rc == 0
    assert "M6 a0=+2 deg: pitch root +1.6481 rad/s" in out
    assert out.count("elastic 7") == 2
    png = tmp_path / "rep" / "pole_map.png"
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert not list((tmp_path / "rep").glob(".*tmp"))


@pytest.mark.parametrize("argv,needle", [
    (["plants", "--machs", "7"], "holds Mach 6, 10"),
    (["plants", "--alpha0s", "4"], "outside the propulsion schedule"),
    (["plants", "--data", "/no/such/dir"], "plant data folder not found"),
    (["plants", "--machs", "six"], "expected numbers"),
    (["nonsense"], "invalid choice"),
])
def test_bad_input_exit_2_one_line(argv, needle, capsys, tmp_path):
    with pytest.raises(SystemExit) as e:
        rc = main(argv + ([] if argv[0] != "plants" else ["--out", str(tmp_path)]))
        raise SystemExit(rc)
    assert e.value.code == 2
    err = capsys.readouterr().err
    assert needle in err and len(err.strip().splitlines()) == 1 and "Traceback" not in err


def test_malformed_data_folder_from_the_console_script(data_copy, tmp_path):
    (data_copy / "mach6" / "A21.csv").write_text("# block: A21\n# source: Table 3\n1,2,3\n")
    r = subprocess.run([sys.executable, "-m", "robust_hsv.cli", "plants", "--data", str(data_copy),
                        "--out", str(tmp_path)], capture_output=True, text=True)
    assert r.returncode == 2
    assert "A21.csv [A21]: expected 9 rows" in r.stderr and "Traceback" not in r.stderr


def test_compare_end_to_end(tmp_path, capsys):
    """The main job, as the README runs it (all reference designs, the whole family)."""
    import csv

    out = tmp_path / "report"
    rc = main(["compare", "--out", str(out)])
    cap = capsys.readouterr()
    assert rc == 0
    assert "validating" in cap.err  # progress
    names = {"lqr_m6", "lmi_all", "lmi_full", "hinf_m10_x735", "hinf_state_m6"}
    for name in sorted(names):
        assert name in cap.out
        for fig in (f"poles_{name}.png", f"loop_{name}.png", f"response_{name}.png"):
            assert (out / fig).read_bytes()[:4] == b"\x89PNG"
    rows = list(csv.DictReader((out / "comparison.csv").open()))
    assert {r["design"] for r in rows} == names
    assert all(r["stable_all"] == "True" for r in rows)
    for name in ("lmi_full", "lqr_m6", "hinf_state_m6"):
        assert f"{name}: PASS" in cap.out
    assert (out / "comparison.md").read_text().startswith("# Design comparison")
    assert (out / "robust_margins.png").exists() and (out / "pole_map_open_loop.png").exists()
    assert not list(out.glob(".*tmp"))


def test_compare_narrowed(tmp_path, capsys):
    """Narrowing the family narrows what designs are judged on; they are still made at their own design points."""
    import csv

    rc = main(["compare", "--out", str(tmp_path), "--designs", "lqr_m6", "--machs", "10", "--alpha0s", "-1,2",
               "--no-figures", "--no-robust"])
    assert rc == 0
    out = capsys.readouterr().out
    assert "lqr_m6" in out and "lmi_all" not in out and "stable on all 2" in out
    rows = list(csv.DictReader((tmp_path / "comparison.csv").open()))
    assert len(rows) == 1 and rows[0]["n_members"] == "2"


@pytest.mark.parametrize("argv,needle", [
    (["compare", "--designs", "nope"], "unknown design(s) ['nope']"),
    (["compare", "--machs", "7"], "holds Mach 6, 10"),
    (["compare", "--station", "5000"], "outside the mode-shape data"),
    (["compare", "--bogus"], "unrecognized arguments"),
])
def test_compare_bad_flags(argv, needle, tmp_path, capsys):
    with pytest.raises(SystemExit) as e:
        raise SystemExit(main(argv + ["--out", str(tmp_path)]))
    assert e.value.code == 2
    err = capsys.readouterr().err
    assert needle in err and "Traceback" not in err


def test_design_command_writes_loadable_designs(tmp_path, capsys):
    from robust_hsv import load_design

    rc = main(["design", "--out", str(tmp_path)])
    assert rc == 0
    out = capsys.readouterr().out
    for name in ("lqr_m6", "lmi_all", "hinf_m10_x735", "hinf_state_m6"):
        assert f"{name} [" in out
        d = load_design(tmp_path / f"{name}.json")
        assert d.ok and d.name == name


def test_design_command_bad_spec(tmp_path, capsys):
    bad = tmp_path / "x.toml"
    bad.write_text('name = "x"\nmethod = "lqr"\nQ = {h = 1.0}\n')
    with pytest.raises(SystemExit) as e:
        raise SystemExit(main(["design", str(bad), "--out", str(tmp_path)]))
    assert e.value.code == 2
    assert "Q names state(s) ['h']" in capsys.readouterr().err
