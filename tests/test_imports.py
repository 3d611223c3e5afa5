"""The package's import graph: no module imports one that imports it back (data flows one way)."""

import ast
from pathlib import Path

PKG = Path(__file__).resolve().parent.parent / "robust_hsv"


def _imports(path: Path) -> set:
    """Modules of the package that ``path`` imports (at any depth: function-level imports count too)."""
    mod = ".".join(path.relative_to(PKG.parent).with_suffix("").parts)
    if mod.endswith(".__init__"):
        mod = mod[: -len(".__init__")]
        pkg = mod
    else:
        pkg = mod.rsplit(".", 1)[0]
    out = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = pkg.split(".")
                base = base[: len(base) - (node.level - 1)]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            if target.startswith("robust_hsv"):
                out.add(target)
                for a in node.names:  # "from . import analysis" names a module
                    if (PKG.parent / (target.replace(".", "/") + "/" + a.name)).exists() or (
                        PKG.parent / (target.replace(".", "/") + "/" + a.name + ".py")
                    ).exists():
                        out.add(f"{target}.{a.name}")
        elif isinstance(node, ast.Import):
            out |= {a.name for a in node.names if a.name.startswith("robust_hsv")}
    return out - {mod}


def test_no_two_modules_import_each_other():
    graph = {}
    for p in PKG.rglob("*.py"):
        mod = ".".join(p.relative_to(PKG.parent).with_suffix("").parts).removesuffix(".__init__")
        graph[mod] = _imports(p)
    pairs = sorted(
        {
            tuple(sorted((a, b)))
            for a, deps in graph.items()
            for b in deps
            if b in graph
            and a in graph.get(b, ())
            and a != "robust_hsv"
            and b != "robust_hsv"
            and not a.startswith(b + ".")
            and not b.startswith(a + ".")
        }
    )
    assert pairs == [], pairs
