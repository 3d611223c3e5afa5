"""The package's layers, enforced: no module imports from a layer above its own.

Data flows one way -- plant data -> model -> uncertainty -> analysis -> requirements -> synthesis -> validation
-> reporting -> command line -- and so do the imports. Every import counts, the ones inside functions too
(they are read from the source, not from what happens to be loaded). A new module must be given a layer here.
"""

import ast
from pathlib import Path

from conftest import REPO

PKG = REPO / "robust_hsv"

#: lowest first; a module may import from its own layer and the ones before it
LAYERS = [
    (
        "base",
        ["robust_hsv.errors", "robust_hsv._io", "robust_hsv._subprocess", "robust_hsv.parallel", "robust_hsv.scaling"],
    ),
    ("plant data", ["robust_hsv.model.data", "robust_hsv.model.layout"]),
    (
        "model",
        [
            "robust_hsv.model",
            "robust_hsv.model.sensors",
            "robust_hsv.model.modes",
            "robust_hsv.model.plant",
            "robust_hsv.model.gust",
        ],
    ),
    ("uncertainty", ["robust_hsv.uncertainty*"]),
    ("analysis", ["robust_hsv.analysis*"]),
    ("requirements", ["robust_hsv.requirements"]),
    ("synthesis", ["robust_hsv.synthesis*"]),
    ("validation", ["robust_hsv.validation*"]),
    ("reporting", ["robust_hsv.reporting*"]),
    ("command line and package", ["robust_hsv.cli", "robust_hsv.cli_parser", "robust_hsv"]),
]


def module_name(path: Path) -> str:
    parts = list(path.relative_to(REPO).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def layer_of(mod: str) -> int:
    hits = [
        i
        for i, (_, pats) in enumerate(LAYERS)
        for p in pats
        if mod == p or (p.endswith("*") and (mod == p[:-1] or mod.startswith(p[:-1] + ".")))
    ]
    assert len(hits) == 1, f"{mod} is in {len(hits)} layers; give it one in tests/test_layers.py"
    return hits[0]


def imports(path: Path) -> set:
    """Every robust_hsv module this file imports (from X import Y counts X, and X.Y where Y is a module)."""
    mod = module_name(path)
    pkg = mod if path.name == "__init__.py" else mod.rsplit(".", 1)[0]
    out = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = pkg.split(".")[: len(pkg.split(".")) - (node.level - 1)]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            if target.split(".")[0] != "robust_hsv":
                continue
            out.add(target)
            for a in node.names:
                sub = REPO / (f"{target}.{a.name}".replace(".", "/"))
                if sub.with_suffix(".py").is_file() or sub.is_dir():
                    out.add(f"{target}.{a.name}")
        elif isinstance(node, ast.Import):
            out |= {a.name for a in node.names if a.name.split(".")[0] == "robust_hsv"}
    return out - {mod}


def test_no_module_imports_from_a_layer_above_its_own():
    bad = []
    for path in sorted(PKG.rglob("*.py")):
        mod = module_name(path)
        own = layer_of(mod)
        for target in sorted(imports(path)):
            if target == "robust_hsv" and mod != "robust_hsv":
                bad.append(f"{mod} imports the package root (import the module it needs)")
            elif layer_of(target) > own:
                bad.append(f"{mod} ({LAYERS[own][0]}) imports {target} ({LAYERS[layer_of(target)][0]})")
    assert not bad, "\n".join(bad)


def test_the_walker_sees_imports_inside_functions_and_relative_ones(tmp_path):
    """The check itself: a function-level relative import of a higher layer is seen."""
    p = PKG / "synthesis" / "lqr.py"
    assert "robust_hsv.scaling" in imports(p) and "robust_hsv.synthesis.common" in imports(p)
    tuned = imports(PKG / "synthesis" / "tuned" / "objective.py")
    assert "robust_hsv.requirements" in tuned  # imported inside a function there
    assert layer_of("robust_hsv.validation.margins") > layer_of("robust_hsv.synthesis.tuned")
