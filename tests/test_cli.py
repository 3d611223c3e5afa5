"""The robust-hsv command line: output, files, and exit code 2 with one line for bad input."""

import re
import subprocess
import sys

import numpy as np
import pytest

import robust_hsv as rh
from robust_hsv.cli import main
from robust_hsv.reporting.summary import short_legend

from conftest import REPO


def test_plants_prints_tables_and_writes_figure(tmp_path, capsys):
    rc = main(["plants", "--machs", "6", "--alpha0s", "2,3", "--out", str(tmp_path / "rep")])
    out = capsys.readouterr().out
    assert rc == 0
    lam = np.linalg.eigvals(rh.plant(6, 2).A)  # the root printed is numpy's largest real eigenvalue
    assert f"M6 a0=+2 deg: pitch root {lam[lam.imag == 0].real.max():+.4f} rad/s" in out
    assert out.count("elastic 7") == 2
    png = tmp_path / "rep" / "pole_map.png"
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert not list((tmp_path / "rep").glob(".*tmp"))


@pytest.mark.parametrize(
    "argv,needle",
    [
        (["plants", "--machs", "7"], "holds Mach 6, 10"),
        (["plants", "--alpha0s", "4"], "outside the propulsion schedule"),
        (["plants", "--data", "/no/such/dir"], "plant data folder not found"),
        (["plants", "--machs", "six"], "expected numbers"),
        (["nonsense"], "invalid choice"),
    ],
)
def test_bad_input_exit_2_one_line(argv, needle, capsys, tmp_path):
    with pytest.raises(SystemExit) as e:
        rc = main(argv + ([] if argv[0] != "plants" else ["--out", str(tmp_path)]))
        raise SystemExit(rc)
    assert e.value.code == 2
    err = capsys.readouterr().err
    assert needle in err and len(err.strip().splitlines()) == 1 and "Traceback" not in err


def test_malformed_data_folder_from_the_console_script(data_copy, tmp_path):
    (data_copy / "mach6" / "A21.csv").write_text("# block: A21\n# source: Table 3\n1,2,3\n")
    r = subprocess.run(
        [sys.executable, "-m", "robust_hsv.cli", "plants", "--data", str(data_copy), "--out", str(tmp_path)],
        capture_output=True,
        text=True,
    )
    assert r.returncode == 2
    assert "A21.csv [A21]: expected 9 rows" in r.stderr and "Traceback" not in r.stderr


@pytest.fixture(scope="module")
def cli_run(tmp_path_factory):
    """The command line's own run: two reference designs (a state feedback and a scheduled sensor design) on the
    alpha0 = 2 deg members of both Mach numbers, figures included, robust margins left out (what they print is
    checked on the reference run below), every finding printed (--verbose), --update-readme on a copy of the
    README."""
    import contextlib
    import io
    import shutil

    tmp = tmp_path_factory.mktemp("compare")
    readme = tmp / "README.md"
    shutil.copy(REPO / "README.md", readme)
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        rc = main(
            [
                "compare",
                "--designs",
                "lqr_m6,tuned_scheduled",
                "--alpha0s",
                "2",
                "--no-robust",
                "--verbose",
                "--out",
                str(tmp / "report"),
                "--update-readme",
                str(readme),
            ]
        )
    return {"rc": rc, "out": out.getvalue(), "err": err.getvalue(), "dir": tmp / "report", "readme": readme}


def test_compare_end_to_end(cli_run):
    """The main job's command line: progress per design, the summary and (--verbose) every finding printed, the
    tables, findings.csv, the figures and the manifest written, nothing staged left behind."""
    import csv
    import json

    from robust_hsv.parallel import free_cores

    out = cli_run["dir"]
    assert cli_run["rc"] == 0, cli_run["err"][-2000:]
    names = {"lqr_m6", "tuned_scheduled"}
    assert "[2/2]" in cli_run["err"]  # progress, one line per design as it finishes
    assert ("worker processes" in cli_run["err"]) == (free_cores() > 1)
    for name in sorted(names):
        assert name in cli_run["out"]
        for fig in (f"poles_{name}.png", f"loop_{name}.png", f"response_{name}.png"):
            assert (out / fig).read_bytes()[:4] == b"\x89PNG"
    rows = list(csv.DictReader((out / "comparison.csv").open()))
    assert {r["design"] for r in rows} == names
    assert all(r["stable_all"] == "True" for r in rows)
    # --no-robust: no intervals, so neither robust.csv nor a mu figure
    assert not (out / "robust.csv").exists() and not list(out.glob("mu_*.png"))
    found = list(csv.DictReader((out / "findings.csv").open()))
    assert {f["design"] for f in found} <= names
    for name in sorted(names):
        mine = [f for f in found if f["design"] == name]
        level = "FAIL" if any(f["severity"] == "fail" for f in mine) else "WARN" if mine else "PASS"
        assert re.search(rf"^{name}\s+\S.*?\s{{2,}}{level}\s", cli_run["out"], re.M), name  # its summary row
        assert f"{name}: {level}, {len(mine)} finding" in cli_run["out"]
        for f in mine:  # --verbose: every finding in full
            assert f"[{f['requirement']}] {f['text']}" in cli_run["out"]
    assert (out / "comparison.md").read_text().startswith("# Design comparison")
    assert (out / "pole_map_open_loop.png").exists()
    assert (out / "turbulence_deflection.png").read_bytes()[:4] == b"\x89PNG"
    m = json.loads((out / "manifest.json").read_text())
    assert [d["name"] for d in m["designs"]] == ["lqr_m6", "tuned_scheduled"] and m["family"]["alpha0s_deg"] == [2]
    assert not list(out.glob(".*tmp"))


def test_every_reference_row_carries_both_robust_margins(reference_run):
    """The comparison rows of the reference designs: both robust margin intervals per the worst Mach, ordered,
    the structural one inside the alpha0 one, and what limits the structural one."""
    from robust_hsv.reporting.tables import comparison_rows

    rows = comparison_rows([reference_run["reports"][s.name] for s in reference_run["specs"]])
    assert [r["design"] for r in rows] == [s.name for s in reference_run["specs"]]
    for r in rows:
        assert r["stable_all"]
        assert r["structural_margin_lower"] <= r["structural_margin_upper"]
        assert r["structural_margin_lower"] <= r["robust_margin_upper"]  # structural set holds the alpha0 one
        # the root that crosses at the destabilizing delta, labelled by continuation from the open loop
        assert any(w in r["structural_limited_by"] for w in ("elastic", "pitch", "plunge", "controller")), r


def test_update_readme_writes_the_runs_table_into_the_block(cli_run):
    """--update-readme rewrites the block between the markers with the summary this run printed (the same cells,
    as Markdown), nothing else."""
    from robust_hsv.reporting.tables import README_BEGIN, README_END

    before, after = (REPO / "README.md").read_text(), cli_run["readme"].read_text()
    i, j = after.index(README_BEGIN), after.index(README_END)
    assert after[:i] == before[: before.index(README_BEGIN)] and after[j:] == before[before.index(README_END) :]
    md_rows = {
        ln.split(" | ")[0][2:]: [c.strip() for c in ln.strip().strip("|").split("|")]
        for ln in after[i:j].splitlines()
        if ln.startswith("| ") and not ln.startswith("| design ")
    }
    # the printed cells: numbers are one space apart, text cells may hold one ("states (ideal)", "[a, b]")
    cell = re.compile(r"states \(ideal\)|\[[^\]]*\]|\S+")
    printed = {
        ln.split(" ", 1)[0]: cell.findall(ln)
        for ln in cli_run["out"].splitlines()
        if ln.split(" ", 1)[0] in ("lqr_m6", "tuned_scheduled") and re.search(r"\s{2}(WARN|PASS|FAIL)\s", ln)
    }
    assert set(md_rows) == set(printed) == {"lqr_m6", "tuned_scheduled"}
    for name, cells in printed.items():
        assert md_rows[name] == cells


_NUMBER = re.compile(r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?")


def _printed_agree(a: str, b: str, rel: float = 0.01) -> bool:
    """Two printed numbers agree: within one unit of the last printed digit of the coarser, or within rel."""

    def unit(t):
        mant = t.lower().split("e")[0]
        exp = int(t.lower().split("e")[1]) if "e" in t.lower() else 0
        dec = len(mant.split(".")[1]) if "." in mant else 0
        return 10.0 ** (exp - dec)

    x, y = float(a), float(b)
    return abs(x - y) <= max(unit(a), unit(b)) * (1 + 1e-9) or abs(x - y) <= rel * max(abs(x), abs(y))


#: relative tolerance of the robust-margin bounds, in the table's k columns and in the verdicts' "k in [a, b]":
#: each is a proven bound (a mu certificate found by local minimization) or a destabilizing point found by a
#: search, so their path through floating point moves them: measured 2-5 % between OpenBLAS's SkylakeX and
#: SandyBridge kernels on designs that agree to 1e-7 (lmi_all Mach 10 0.196 / 0.187, tuned_notch 0.668 / 0.647)
BOUND_TOL = 0.10
BOUND_COLUMNS = ("k lower", "k upper", "k struct lower", "k struct upper", "k a0", "k struct")
_INTERVAL = re.compile(r"k in \[[^\]]*\]")


def _block_mismatches(committed: str, produced: str, *, conventions=()) -> list:
    """Where two results blocks differ beyond the floating-point path: every word the same; every number the same
    within one unit of its last printed digit or 1 %, the robust-margin bounds within BOUND_TOL, and the 'worst
    pitch Re' of a design in ``conventions`` (its pitch label is a convention where pitch and plunge branches
    meet, so which pole carries it moves with the path) only of the same sign."""
    out = []
    la, lb = committed.splitlines(), produced.splitlines()
    if len(la) != len(lb):
        return [f"{len(la)} lines committed, {len(lb)} produced"]
    header = next((ln for ln in la if ln.startswith("| design |")), "")
    cols = [c.strip() for c in header.strip().strip("|").split("|")] if header else []
    for a, b in zip(la, lb):
        if _NUMBER.sub("#", a) != _NUMBER.sub("#", b):
            out.append(f"words differ:\n  committed: {a[:300]}\n  produced:  {b[:300]}")
            continue
        bad = []
        if a.startswith("| ") and not a.startswith("| design |"):
            ca, cb = a.strip().strip("|").split("|"), b.strip().strip("|").split("|")
            design = ca[0].strip()
            for col, x, y in zip(cols + [""] * len(ca), ca, cb):
                for u, v in zip(_NUMBER.findall(x), _NUMBER.findall(y)):
                    if col == "worst pitch Re (1/s)" and design in conventions:
                        ok = (float(u) < 0) == (float(v) < 0)
                    else:
                        ok = _printed_agree(u, v, BOUND_TOL if col in BOUND_COLUMNS else 0.01)
                    if not ok:
                        bad.append((col, u, v))
        else:
            ia, ib = _INTERVAL.findall(a), _INTERVAL.findall(b)
            for x, y in zip(ia, ib):
                bad += [
                    ("k interval", u, v)
                    for u, v in zip(_NUMBER.findall(x), _NUMBER.findall(y))
                    if not _printed_agree(u, v, BOUND_TOL)
                ]
            rest_a, rest_b = _INTERVAL.sub("", a), _INTERVAL.sub("", b)
            bad += [
                (u, v) for u, v in zip(_NUMBER.findall(rest_a), _NUMBER.findall(rest_b)) if not _printed_agree(u, v)
            ]
        if bad:
            out.append(f"numbers differ {bad[:5]} in: {a[:120]}")
    return out


def test_printed_numbers_agree_within_their_last_digit_and_no_further():
    assert _printed_agree("4.6", "4.7") and _printed_agree("0.973", "0.974") and _printed_agree("1.2e-06", "1.3e-06")
    assert not _printed_agree("4.6", "5.0") and not _printed_agree("23.0", "13.4")
    assert _block_mismatches("| a | 4.6 | x |", "| a | 4.6 | x |") == []
    assert _block_mismatches("| a | 4.6 | optimal |", "| a | 4.6 | inaccurate |")
    assert _block_mismatches("| a | 23.0 |", "| a | 13.4 |")
    head = "| design | worst pitch Re (1/s) | k struct lower |\n"
    assert _block_mismatches(head + "| d | -0.547 | 0.668 |", head + "| d | -0.547 | 0.647 |") == []  # a bound: 10 %
    assert _block_mismatches(head + "| d | -0.547 | 0.668 |", head + "| d | -0.547 | 0.55 |")
    assert _block_mismatches(head + "| d | -0.547 | 0.6 |", head + "| d | -0.647 | 0.6 |")
    assert _block_mismatches(head + "| d | -0.547 | 0.6 |", head + "| d | -0.647 | 0.6 |", conventions={"d"}) == []
    assert _block_mismatches(head + "| d | -0.547 | 0.6 |", head + "| d | +0.3 | 0.6 |", conventions={"d"})
    assert _block_mismatches("- **d**: k in [0.196, 1.25] and 4.6 dB", "- **d**: k in [0.187, 1.25] and 4.6 dB") == []
    assert _block_mismatches("- **d**: k in [0.196, 1.25] and 4.6 dB", "- **d**: k in [0.196, 1.25] and 4.9 dB")


def test_the_readme_results_table_is_what_compare_produces(reference_run):
    """README.md's results block is generated (robust-hsv compare --update-readme README.md, which writes
    tables.readme_table of its summary rows); it must not drift from what the reference designs give today.
    Compared word for word, and number by number within the printed precision (no test depends on the
    floating-point path beyond a stated tolerance)."""
    from robust_hsv.reporting.summary import summary_rows
    from robust_hsv.reporting.tables import README_BEGIN, README_END, readme_table

    def block(text):
        return text[text.index(README_BEGIN) : text.index(README_END)]

    reports = [reference_run["reports"][s.name] for s in reference_run["specs"]]
    produced = block(readme_table(summary_rows(reports)) + "\n")
    committed = block((REPO / "README.md").read_text())
    conventions = {
        r.design.name
        for r in reports
        for m in r.members
        if m.results.get("modes") is not None and any("pitch" in a.groups for a in m.results["modes"].ambiguous)
    }
    bad = _block_mismatches(committed, produced, conventions=conventions)
    assert not bad, "README results table is stale: run `robust-hsv compare --update-readme README.md`\n" + "\n".join(
        bad[:10]
    )


def test_check_exits_1_when_a_verdict_is_not_pass(tmp_path, capsys):
    """--check is for a user's CI: exit 1 unless every verdict is PASS (lqr_m6 is WARN: a mode-2 gain margin of
    3.4 dB, measured); without --check the same run exits 0."""
    args = [
        "compare",
        "--out",
        str(tmp_path),
        "--designs",
        "lqr_m6",
        "--machs",
        "6",
        "--alpha0s",
        "-1",
        "--no-figures",
        "--no-robust",
    ]
    assert main(args) == 0
    assert main(args + ["--check"]) == 1
    err = capsys.readouterr().err
    assert "not PASS: lqr_m6" in err
    # one design on one member: counted in the singular
    assert "robust-hsv compare: 1 design on 1 member (Mach 6; alpha0 -1 deg)" in err and "1 designs" not in err


def test_version_is_the_installed_distributions(capsys):
    """robust-hsv --version: the version pip installed (the package's metadata), and exit 0; the package's own
    __version__ says the same."""
    from importlib.metadata import version

    import robust_hsv

    assert robust_hsv.__version__ == version("robust-hsv")

    with pytest.raises(SystemExit) as stop:
        main(["--version"])
    assert stop.value.code == 0
    assert capsys.readouterr().out.strip() == f"robust-hsv {version('robust-hsv')}"


def test_update_readme_without_the_block_is_refused_before_any_work(tmp_path, capsys):
    bad = tmp_path / "README.md"
    bad.write_text("# no markers here\n")
    assert main(["compare", "--out", str(tmp_path / "r"), "--update-readme", str(bad)]) == 2
    err = capsys.readouterr().err
    assert "no '<!-- results:begin -->'" in err and "synthesizing" not in err


def test_only_the_workbenchs_own_errors_become_exit_2(monkeypatch, tmp_path):
    """A bug (any exception that is not a WorkbenchError or an OSError) keeps its traceback."""
    import robust_hsv.cli as cli

    def boom(args):
        raise RuntimeError("a bug")

    monkeypatch.setattr(cli, "_cmd_plants", boom)
    with pytest.raises(RuntimeError, match="a bug"):
        main(["plants", "--out", str(tmp_path)])

    def bad(args):
        raise rh.InputError("bad value x")

    monkeypatch.setattr(cli, "_cmd_plants", bad)
    assert main(["plants", "--out", str(tmp_path)]) == 2


def test_compare_narrowed(tmp_path, capsys):
    """Narrowing the family narrows what designs are judged on; they are still made at their own design points."""
    import csv

    rc = main(
        [
            "compare",
            "--out",
            str(tmp_path),
            "--designs",
            "lqr_m6",
            "--machs",
            "10",
            "--alpha0s",
            "-1,2",
            "--no-figures",
            "--no-robust",
        ]
    )
    assert rc == 0
    out = capsys.readouterr().out
    assert "lqr_m6" in out and "lmi_all" not in out
    lines = out.splitlines()
    row = next(ln for ln in lines if ln.startswith("lqr_m6 ") and "WARN" in ln)
    assert re.split(r"\s{2,}", row.strip())[:3] == ["lqr_m6", "states (ideal)", "WARN"]
    # under the table: at most three short lines of findings (the full verdicts only with --verbose)
    under = lines[lines.index("", lines.index(row)) + 1 :]
    mine = under[: next(i for i, ln in enumerate(under) if not ln.strip())]
    assert mine[0].startswith("lqr_m6 ") and 1 <= len(mine) <= 3 and all(len(ln) <= 120 for ln in lines)
    assert "stable on all members, but" not in out
    assert "\n\n" + short_legend() + "\n\n" in out  # the legend closes the table's block, a paragraph of its own
    rows = list(csv.DictReader((tmp_path / "comparison.csv").open()))
    assert len(rows) == 1 and rows[0]["n_members"] == "2"


@pytest.mark.parametrize(
    "argv,needle",
    [
        (["compare", "--designs", "nope"], "unknown design(s) ['nope']"),
        (["compare", "--machs", "7"], "holds Mach 6, 10"),
        (["compare", "--station", "5000"], "outside the mode-shape data"),
        (["compare", "--bogus"], "unrecognized arguments"),
    ],
)
def test_compare_bad_flags(argv, needle, tmp_path, capsys):
    with pytest.raises(SystemExit) as e:
        raise SystemExit(main(argv + ["--out", str(tmp_path)]))
    assert e.value.code == 2
    err = capsys.readouterr().err
    assert needle in err and "Traceback" not in err


def test_design_command_writes_loadable_designs(tmp_path, capsys):
    from robust_hsv import load_design

    from robust_hsv.synthesis.specs import default_designs_dir

    specs = [str(default_designs_dir() / f"{n}.toml") for n in ("lqr_m6", "lmi_all", "hinf_m10_x735", "hinf_state_m6")]
    rc = main(["design", *specs, "--out", str(tmp_path)])  # lmi_full (20 s) is synthesized by the compare test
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


def test_compare_without_slycot_names_it_and_goes_on(tmp_path):
    """slycot missing: the H-infinity design is skipped with a line naming slycot, the LQR is
    synthesized and judged, robust margins included (the mu bound does not need slycot); exit 0, no traceback."""
    code = (
        "import sys; sys.modules['slycot'] = None\n"
        "from robust_hsv.cli import main\n"
        "sys.exit(main(['compare', '--designs', 'lqr_m6,hinf_m10_x735', '--machs', '10', '--alpha0s', '-1,3', "
        f"'--no-figures', '--jobs', '1', '--out', {str(tmp_path)!r}]))"
    )  # in this process: a worker would import slycot afresh
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr[-2000:]
    assert "Traceback" not in r.stderr
    assert "hinf_m10_x735: NOT SYNTHESIZED: H-infinity output feedback (slycot sb10ad) needs slycot" in r.stdout
    assert re.search(r"^lqr_m6 +states \(ideal\) +WARN ", r.stdout, re.M) and "pip install slycot" in r.stdout
    assert "robust margin not computed" not in r.stdout
    import csv

    row = next(r for r in csv.DictReader(open(tmp_path / "comparison.csv")) if r["design"] == "lqr_m6")
    assert float(row["structural_margin_lower"]) > 0 and float(row["robust_margin_lower"]) > 0
    # robust.csv: lqr_m6's two sets at Mach 10, the structural lower end the comparison's
    got = {(r["set"], r["mach"]): r for r in csv.DictReader(open(tmp_path / "robust.csv"))}
    assert set(got) == {("alpha0", "10.0"), ("structural", "10.0")}
    assert float(got[("structural", "10.0")]["k_lower"]) == pytest.approx(float(row["structural_margin_lower"]))


# ---------------------------------------------------------------- robust-hsv prove


def _lqr_m6_loop(mach):
    from robust_hsv.analysis.closed_lft import lft_closed_loop
    from robust_hsv.synthesis.specs import default_designs_dir, load_spec, synthesize
    from robust_hsv.validation.robust import structural_loop_set

    spec = load_spec(default_designs_dir() / "lqr_m6.toml")
    fam = rh.family()
    K = synthesize(spec, fam).controller_for(mach)
    return lft_closed_loop(structural_loop_set(fam, mach, K, rh.Requirements(), data=fam.data), K)


def test_prove_proves_a_box_and_the_proof_holds_at_every_sampled_point(capsys):
    """lqr_m6 at Mach 10 on the structural set itself (k = 1): proven, exit 0; no point of the box, sampled
    densely (2,000 random points and 2,000 random vertices of the 15 parameters), is unstable."""
    rc = main(["prove", "lqr_m6", "--mach", "10", "--k", "1", "--max-steps", "40"])
    out = capsys.readouterr().out
    assert rc == 0 and "PROVEN" in out and "k_struct >= 1" in out, out
    cl = _lqr_m6_loop(10.0)
    rng = np.random.default_rng(5)
    p = len(cl.reps)
    pts = np.vstack([rng.uniform(-1, 1, (2000, p)), rng.choice([-1.0, 1.0], (2000, p))])
    assert cl.abscissa(pts).max() < 0


def test_prove_names_a_destabilizing_point_and_an_exhausted_budget(capsys):
    rc = main(["prove", "lqr_m6", "--mach", "6", "--k", "1"])
    out = capsys.readouterr().out
    assert rc == 1 and "DESTABILIZED" in out and "k_struct < 1" in out and "stiffness_eta" in out, out
    size = float(re.search(r"at size ([0-9.e+-]+)", out).group(1))
    assert 0 < size <= 1
    rc = main(["prove", "lqr_m6", "--mach", "10", "--k", "1", "--max-steps", "1"])
    out = capsys.readouterr().out
    assert rc == 1 and "UNDECIDED" in out and "give --max-steps more" in out, out


@pytest.mark.parametrize(
    "argv,needle",
    [
        (["prove", "nope", "--mach", "6", "--k", "1"], "unknown design 'nope'"),
        (["prove", "lqr_m6", "--mach", "7", "--k", "1"], "--mach 7: the family holds Mach 6, 10"),
        (["prove", "lqr_m6", "--mach", "6", "--k", "0"], "--k must be a positive finite box size"),
        (["prove", "lqr_m6", "--mach", "6", "--k", "inf"], "--k must be a positive finite box size"),
        (["prove", "lqr_m6", "--mach", "6", "--k", "1", "--max-steps", "0"], "--max-steps must be at least 1"),
        (["prove", "lqr_m6", "--k", "1"], "the following arguments are required: --mach"),
    ],
)
def test_prove_bad_input(argv, needle, capsys):
    with pytest.raises(SystemExit) as e:
        raise SystemExit(main(argv))
    assert e.value.code == 2
    err = capsys.readouterr().err
    assert needle in err and "Traceback" not in err and len(err.strip().splitlines()) == 1, err
