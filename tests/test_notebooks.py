"""The notebooks run top to bottom (nbclient, a timeout per notebook); a failing cell fails the test.

Each notebook's parameters cell (tagged ``parameters``, as papermill reads it) holds the full run's values; the
suite runs them narrower by injecting a cell of overrides right after it -- the notebooks hold no branch of
their own for the suite. The structural-mode robust margin and the ten-member judgement are the compare run's
to test (tests/test_cli.py and the reference-design tests).
"""

from pathlib import Path

import nbformat
import pytest
from nbclient import NotebookClient

NB_DIR = Path(__file__).resolve().parent.parent / "notebooks"
NOTEBOOKS = sorted(NB_DIR.glob("[0-9][0-9]_*.ipynb"))
EXTREMES = "JUDGE_ALPHA0S = [-1, 3]"

#: notebook -> the suite's overrides of its parameters ("" for a notebook that runs whole)
OVERRIDES = {
    "01_plant_family": "",
    "02_lqr": EXTREMES,
    "03_hinf": f"ROBUST = False\n{EXTREMES}\nSTATION_STEP = 6\nGAMMA_FACTORS = (1.2, 100.0)",
    "04_lmi": EXTREMES,
    "05_compare": f"DESIGNS = ['lqr_m6', 'tuned_blend']\n{EXTREMES}\nSTRUCTURAL = False",
    "06_turbulence": f"DESIGNS = ['lqr_m6', 'tuned_blend']\n{EXTREMES}\nRECORD_S = 5.0",
    "07_sensor_tuning": (
        f"MAX_EVALUATIONS = 40\n{EXTREMES}\nPHASE_TARGETS = [20, 45]\nTRADE_OFF_BUDGET = 80\n"
        "STATION_BUDGET = 60\nSWEEP_STATIONS = [500.0, 1100.0]"
    ),
    "08_robust_tuning": (
        "ROUNDS = 1\nMAX_EVALUATIONS = 20\nMACHS = [10.0]\nMU_BUDGETS = [8]\n"
        "VALIDATE_ROBUST = False\nBNB_LEVELS = 1\nBNB_STEPS = 20\nTRADE_OFF_K = [1.25]\nTRADE_OFF_BUDGET = 20\n"
        "TRADE_OFF_ROUNDS = 1"
    ),
}


def with_overrides(nb, code: str):
    """The notebook with ``code`` as a new cell right after its parameters cell (a copy; the file is untouched)."""
    if not code:
        return nb
    idx = [i for i, c in enumerate(nb.cells) if "parameters" in c.get("metadata", {}).get("tags", [])]
    assert len(idx) == 1, "a notebook with overrides needs exactly one cell tagged 'parameters'"
    params = nb.cells[idx[0]].source
    unknown = [ln.split("=")[0].strip() for ln in code.splitlines() if ln.split("=")[0].strip() + " =" not in params]
    assert not unknown, f"overrides name no parameter of the notebook: {unknown}"
    out = nbformat.from_dict(nb)
    out.cells.insert(idx[0] + 1, nbformat.v4.new_code_cell(code, metadata={"tags": ["injected-parameters"]}))
    return out


def test_every_notebook_has_its_overrides_and_they_name_its_parameters():
    """A notebook added, renamed or removed, or an override that names no parameter, fails here first."""
    assert sorted(OVERRIDES) == [p.stem for p in NOTEBOOKS]
    for p in NOTEBOOKS:
        with_overrides(nbformat.read(p, as_version=4), OVERRIDES[p.stem])
    nb = nbformat.read(NB_DIR / "02_lqr.ipynb", as_version=4)
    with pytest.raises(AssertionError, match="name no parameter"):
        with_overrides(nb, "NOT_A_PARAMETER = 1")


@pytest.mark.parametrize("path", NOTEBOOKS, ids=[p.stem for p in NOTEBOOKS])
def test_notebook_runs(path, tmp_path):
    nb = nbformat.read(path, as_version=4)
    assert all(not c.get("outputs") for c in nb.cells if c.cell_type == "code"), "commit notebooks without outputs"
    nb = with_overrides(nb, OVERRIDES[path.stem])
    client = NotebookClient(nb, timeout=240, kernel_name="python3", resources={"metadata": {"path": str(tmp_path)}})
    client.execute()
    errors = [
        o for c in nb.cells if c.cell_type == "code" for o in c.get("outputs", []) if o.get("output_type") == "error"
    ]
    assert not errors


def test_every_notebook_is_in_the_documentation_site():
    """mkdocs.yml's nav lists every notebook (a strict docs build refuses a page left out of the nav)."""
    nav = (NB_DIR.parent / "mkdocs.yml").read_text()
    missing = [p.name for p in NOTEBOOKS if f"notebooks/{p.name}" not in nav]
    assert not missing, f"add to mkdocs.yml's nav: {missing}"
