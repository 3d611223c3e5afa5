"""Design spec files (TOML in ``designs/``) -> spec objects -> Designs.

A spec file names its method and the fields of that method's spec class::

    name = "lqr_m6"
    method = "lqr"
    description = "..."            # free text, kept in the design
    design_point = [6.0, -1.0]
    [Q]
    theta = 100.0

Unknown keys, wrong types and missing methods are errors naming the file and
the key, with the allowed keys listed.
"""

from __future__ import annotations

import tomllib
from pathlib import Path

from robust_hsv.synthesis import hinf, hinf_state, lmi, lqr, observer, tuned  # noqa: F401  (each registers its method)
from robust_hsv.synthesis.registry import SpecFileError, sensor_stations, spec_classes, spec_from_dict, synthesize
from robust_hsv._io import read_text
from robust_hsv._io import shipped_folder

__all__ = [
    "SpecFileError",
    "load_spec",
    "spec_from_dict",
    "reference_specs",
    "synthesize",
    "default_designs_dir",
    "SPEC_CLASSES",
    "spec_stations",
]

#: method name -> spec class: a live, read-only view of the registry (robust_hsv.synthesis.registry)
SPEC_CLASSES = spec_classes()


def default_designs_dir() -> Path:
    """The reference specs: the checkout's ``designs/`` folder, else the copy shipped in the wheel."""
    return shipped_folder("designs")


def load_spec(path):
    """Read a design spec file (TOML)."""
    path = Path(path)
    text = read_text(path, lambda problem: SpecFileError(f"{path}: {problem} (a spec file is expected)"))
    try:
        d = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise SpecFileError(f"{path}: not valid TOML ({exc})") from None
    return spec_from_dict(d, str(path))


def reference_specs(folder=None) -> list:
    """Every spec file (``*.toml``) in the designs folder, sorted by name."""
    folder = Path(folder) if folder is not None else default_designs_dir()
    if not folder.is_dir():
        raise SpecFileError(f"{folder}: designs folder not found")
    files = sorted(folder.glob("*.toml"))
    if not files:
        raise SpecFileError(f"{folder}: holds no design spec (*.toml)")
    specs = [load_spec(p) for p in files]
    names = [s.name for s in specs]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise SpecFileError(f"{folder}: design name(s) used twice: {dup}")
    return specs


def spec_stations(spec) -> tuple:
    """The sensor stations a spec needs in the family (its ``sensor_stations()``; none for state feedback)."""
    return sensor_stations(spec)
