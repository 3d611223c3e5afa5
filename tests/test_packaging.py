"""The wheel works outside the repository: plants/ and designs/ ship in it and are found there."""

import os
import subprocess
import sys
from pathlib import Path

import pytest

from conftest import REPO


def _run(cmd, **kw):
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=600, **kw)
    assert r.returncode == 0, f"{cmd}\n{r.stdout[-2000:]}\n{r.stderr[-3000:]}"
    return r


@pytest.fixture(scope="module")
def venv(tmp_path_factory):
    """A fresh venv outside the repository with the wheel installed (--no-deps): its dependencies come from the
    running interpreter's site-packages, named in a .pth file in the venv, so nothing is downloaded, however the
    suite was started (system interpreter, venv, conda). --system-site-packages would reach the *base*
    interpreter's site-packages, which inside a venv hold none of the dependencies. A .pth line only appends its
    folder to sys.path (the .pth files there are not run), so the checkout's editable install stays out of it,
    and the venv's own site-packages, with the wheel, come first."""
    tmp = tmp_path_factory.mktemp("wheel")
    try:
        import setuptools  # noqa: F401
        import wheel  # noqa: F401

        isolation = ["--no-build-isolation"]
    except ImportError:  # pip builds it in an isolated environment instead (needs the package index)
        isolation = []
    _run([sys.executable, "-m", "pip", "wheel", str(REPO), "--no-deps", *isolation, "-w", str(tmp / "dist"), "-q"])
    whl = next((tmp / "dist").glob("robust_hsv-*.whl"))
    from importlib.metadata import version

    import site

    py = tmp / "venv" / "bin" / "python"
    new_pip = tuple(int(x) for x in version("pip").split(".")[:2]) >= (22, 3)
    # without its own pip where this interpreter's pip can install into it (--python; ensurepip is 3 s)
    _run([sys.executable, "-m", "venv", *(["--without-pip"] if new_pip else []), str(tmp / "venv")])
    inner = _run([str(py), "-c", "import site; print(site.getsitepackages()[0])"]).stdout.strip()
    outer = [p for p in site.getsitepackages() + [site.getusersitepackages()] if Path(p).is_dir()]
    (Path(inner) / "_outer_site_packages.pth").write_text("".join(f"{p}\n" for p in outer))
    if new_pip:
        _run([sys.executable, "-m", "pip", "--python", str(py), "install", "--no-deps", "-q", str(whl)])
    else:
        _run([str(py), "-m", "pip", "install", "--no-deps", "-q", str(whl)])
    return tmp, py


def test_the_wheel_finds_its_data_and_designs_outside_the_repository(venv):
    tmp, py = venv
    env = {k: v for k, v in os.environ.items() if k not in ("ROBUST_HSV_DATA", "PYTHONPATH")}
    where = _run(
        [
            str(py),
            "-c",
            "import robust_hsv, robust_hsv.model.data as d, robust_hsv.synthesis.specs as s; "
            "print(robust_hsv.__file__); print(d.default_data_dir()); print(s.default_designs_dir())",
        ],
        cwd=tmp,
        env=env,
    ).stdout.split()
    site = Path(where[0]).parent
    assert REPO not in Path(where[0]).parents and (tmp / "venv") in site.parents  # the wheel's copy, not the checkout
    assert Path(where[1]) == site / "_plants" and Path(where[2]) == site / "_designs"
    exe = tmp / "venv" / "bin" / "robust-hsv"
    r = _run([str(exe), "plants", "--machs", "6", "--alpha0s", "2", "--out", str(tmp / "out")], cwd=tmp, env=env)
    import numpy as np

    import robust_hsv as rh

    lam = np.linalg.eigvals(rh.plant(6, 2).A)  # the checkout's plant: the wheel's data must give the same root
    assert f"pitch root {lam[lam.imag == 0].real.max():+.4f} rad/s" in r.stdout and str(site / "_plants") in r.stdout
    # the main job on one reference design (judged on one member, robust margins left out: the point is finding
    # the files)
    r = _run(
        [
            str(exe),
            "compare",
            "--designs",
            "lqr_m6",
            "--machs",
            "10",
            "--alpha0s",
            "2",
            "--no-robust",
            "--out",
            str(tmp / "rep"),
        ],
        cwd=tmp,
        env=env,
    )
    assert "lqr_m6" in r.stdout and (tmp / "rep" / "comparison.csv").is_file()
    assert "lqr_m6" in (tmp / "rep" / "index.html").read_text()  # the page's templates ship in the wheel
