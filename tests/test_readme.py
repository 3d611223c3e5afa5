"""README.md is for the first hour: short, the two commands, no development history, and what it shows works.

(Its generated results block is checked against the reference designs in test_cli.py.)
"""

import re
import tomllib

import robust_hsv as rh
from robust_hsv.synthesis.registry import spec_from_dict

from conftest import REPO

README = (REPO / "README.md").read_text()


def test_the_readme_is_short_and_starts_with_the_two_commands():
    assert len(README.splitlines()) <= 250
    start = README.index("## Start here")
    for cmd in ("pip install -e . && robust-hsv compare", 'pip install -e ".[test]" && pytest'):
        assert cmd in README[start : start + 400], cmd


def test_the_readme_holds_no_development_history():
    """How the work went belongs in NOTES.md: no issue or round numbers, no "before", no "how it was found", no
    measured times of a particular machine."""
    prose = README[: README.index("<!-- results:begin -->")] + README[README.index("<!-- results:end -->") :]
    for pattern in (
        r"\bissue \d+",
        r"\bround \d+",
        r"\bbefore (this|these|that|the last)\b",
        r"[Hh]ow it was found",
        r"\bmeasured\b",
        r"\b\d+(\.\d+)? s\b",
        r"\bsession\b",
    ):
        hits = [ln for ln in prose.splitlines() if re.search(pattern, ln)]
        assert not hits, (pattern, hits)


def test_the_example_spec_is_a_valid_spec():
    block = re.search(r"```toml\n(.*?)```", README, re.S).group(1)
    spec = spec_from_dict(tomllib.loads(block), "README.md")
    assert spec.name == "lqr_m6_heavy" and isinstance(spec, rh.LQRSpec)


def test_the_api_lines_name_what_the_package_has():
    block = re.search(r"```python\n(.*?)```", README, re.S).group(1)
    for name in sorted(set(re.findall(r"\brh\.(\w+)", block))):
        assert hasattr(rh, name), name


def test_the_api_example_finds_its_spec_from_any_folder(tmp_path, monkeypatch):
    """The example's spec line works outside the checkout (the shipped designs, not a path relative to it)."""
    block = re.search(r"```python\n(.*?)```", README, re.S).group(1)
    line = next(ln for ln in block.splitlines() if ln.startswith("spec = "))
    monkeypatch.chdir(tmp_path)
    scope = {"rh": rh}
    exec(line, scope)
    assert scope["spec"].name == "hinf_m10_x735"


def test_the_layout_names_files_that_exist():
    """Every top-level entry of the layout tree, and every module or package named under robust_hsv/, exists."""
    tree = re.search(r"## Layout\n\n```\n(.*?)```", README, re.S).group(1)
    pkg = REPO / "robust_hsv"
    checked = 0
    for line in tree.splitlines():
        m = re.match(r"( *)(\S+(?: \S+)*)", line)
        if m is None or len(m.group(1)) > 2:  # a description's continuation line
            continue
        names = m.group(2).split()
        base = REPO if not m.group(1) else pkg
        for n in names:
            assert (base / n.rstrip("/")).exists(), n
            checked += 1
    assert checked >= 20
