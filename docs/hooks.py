"""MkDocs hooks of the documentation site (``hooks:`` in mkdocs.yml).

- The notebooks (``notebooks/*.ipynb``) and the lab notes (``NOTES.md``) stay where they are in the
  repository; they are added to the site's files at build time (read from their own place, nothing is
  copied into ``docs/`` or committed twice). mkdocs-jupyter then renders the notebooks, as committed.
- Tables whose numbers the code holds are generated from the code at build time, so the text follows it:
  a line ``<!-- generated: NAME ARG -->`` in a page is replaced by the table ``NAME`` makes (see
  ``_GENERATORS``). A name not known, or an argument it does not take, fails the build.
"""

from __future__ import annotations

import dataclasses
import re
import tomllib
from pathlib import Path

from mkdocs.exceptions import PluginError
from mkdocs.plugins import event_priority
from mkdocs.structure.files import File

ROOT = Path(__file__).resolve().parent.parent


# ----------------------------------------------------------------------------- files from outside docs/


def _outside_files() -> list:
    """The repository files the site shows, as paths relative to the repository root (= their site paths)."""
    return [p.relative_to(ROOT).as_posix() for p in sorted((ROOT / "notebooks").glob("*.ipynb"))] + ["NOTES.md"]


@event_priority(100)  # before mkdocs-jupyter's on_files, which then takes the notebooks as pages
def on_files(files, config):
    for uri in _outside_files():
        if files.get_file_from_path(uri) is not None:
            raise PluginError(f"docs/{uri} exists, but the site reads {uri} from the repository: remove the copy")
        # a file whose source folder is the repository root: read in place (mkdocs-jupyter needs a real
        # source path, which File.generated does not give its wrapper)
        files.append(
            File(uri, src_dir=str(ROOT), dest_dir=config["site_dir"], use_directory_urls=config["use_directory_urls"])
        )
    return files


def on_serve(server, config, builder):
    for uri in _outside_files():  # `mkdocs serve` rebuilds when a notebook or NOTES.md changes
        server.watch(str(ROOT / uri))
    return server


# ----------------------------------------------------------------------------- tables from the code


def _md_table(header, rows) -> str:
    def cell(x):
        return str(x).replace("|", "\\|").replace("\n", " ")

    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(cell(x) for x in r) + " |" for r in rows]
    return "\n".join(lines)


def _default(f: dataclasses.Field):
    if f.default is not dataclasses.MISSING:
        return f.default
    if f.default_factory is not dataclasses.MISSING:
        return f.default_factory()
    return None


def _literal(v) -> str:
    """A default as it is written in a spec file (TOML-like)."""
    if v is None:
        return "(none)"
    if dataclasses.is_dataclass(v) and not isinstance(v, type):
        v = {k: x for k, x in dataclasses.asdict(v).items() if x is not None}
    if isinstance(v, bool):
        return "`true`" if v else "`false`"
    if isinstance(v, str):
        return f'`"{v}"`'
    if isinstance(v, (tuple, list)):
        return "`[" + ", ".join(_literal(x).strip("`") for x in v) + "]`" if v else "`[]`"
    if isinstance(v, dict):
        return "`{" + ", ".join(f"{k} = {_literal(x).strip('`')}" for k, x in v.items()) + "}`" if v else "`{}`"
    if isinstance(v, float):
        text = (
            repr(v)
            if 1e-4 <= abs(v) < 1e6 or v == 0
            else re.sub(r"e([+-])0*(\d)", lambda m: "e" + ("-" if m.group(1) == "-" else "") + m.group(2), f"{v:g}")
        )
        return f"`{text}`"
    return f"`{v!r}`"


_ROLE = re.compile(r":(?:py:)?\w+:`~?\.?([\w.]+)`")


def _attribute_docs(cls) -> dict:
    """field name -> its meaning, from the class's numpydoc Attributes section (``a, b : type`` covers both)."""
    import inspect

    import griffe

    out = {}
    for section in griffe.Docstring(inspect.getdoc(cls) or "", parser="numpy").parse():
        if section.kind.value != "attributes":
            continue
        for a in section.value:
            kind, desc = " ".join(str(a.annotation or "").split()), " ".join(a.description.split())
            text = f"*{kind}*" + (f": {desc}" if desc else "") if kind else desc
            text = _ROLE.sub(lambda m: f"`{m.group(1)}`", text)
            for name in (n.strip() for n in a.name.split(",")):
                out[name] = text
    return out


def _fields_table(cls, first_rows=(), prefix="") -> list:
    docs = _attribute_docs(cls)
    return list(first_rows) + [
        (f"`{prefix}{f.name}`", _literal(_default(f)), docs.get(f.name, "")) for f in dataclasses.fields(cls)
    ]


def spec_keys(method: str) -> str:
    """Every key of a method's spec class, its default and its meaning, from the registered dataclass."""
    from robust_hsv.synthesis.specs import SPEC_CLASSES

    if method not in SPEC_CLASSES:
        raise PluginError(f"spec-keys: unknown method {method!r}; the methods are {sorted(SPEC_CLASSES)}")
    first = [
        ("`method`", f'`"{method}"`', "required: the method's registered name"),
        ("`description`", "(none)", "free text, kept with the design"),
    ]
    return _md_table(["key", "default", "meaning"], _fields_table(SPEC_CLASSES[method], first))


def reference_designs(method: str) -> str:
    """The reference specs in ``designs/`` that use a method: name, file and description."""
    rows = []
    for p in sorted((ROOT / "designs").glob("*.toml")):
        d = tomllib.loads(p.read_text(encoding="utf-8"))
        if method in ("all", d.get("method")):
            rows.append(
                (f"`{d.get('name', p.stem)}`", f"`{d.get('method')}`", f"`designs/{p.name}`", d.get("description", ""))
            )
    if not rows:
        return "No reference design uses this method."
    return _md_table(["design", "method", "file", "description"], rows)


def spec_file(name: str) -> str:
    """A reference spec file of ``designs/``, as it is."""
    path = ROOT / "designs" / f"{name}.toml"
    if not path.is_file():
        raise PluginError(f"spec-file: designs/{name}.toml not found")
    return f"`designs/{name}.toml`:\n\n```toml\n{path.read_text(encoding='utf-8').rstrip()}\n```"


def plant_files(_arg: str = "") -> str:
    """Every CSV file of ``plants/`` with its block and the source table its header names."""
    rows = []
    for p in sorted((ROOT / "plants").rglob("*.csv")):
        head = {}
        for line in p.read_text(encoding="utf-8-sig").splitlines():
            m = re.match(r"#\s*(\w+):\s*(.*)", line)
            if not line.startswith("#"):
                break
            if m:
                head.setdefault(m.group(1), m.group(2))
        if "source" not in head:
            raise PluginError(f"plant-files: {p.relative_to(ROOT)} names no source in its header")
        rows.append((f"`{p.relative_to(ROOT).as_posix()}`", head.get("block", ""), head["source"]))
    return _md_table(["file", "block", "source in the paper"], rows)


def data_values(name: str) -> str:
    """Every value of a TOML file of ``plants/`` (``plant`` or ``alpha0_schedule``) with its inline comment: the
    source or the assumption each value names. Read line by line, so the table follows the file."""
    files = {"plant": "plant.toml", "alpha0_schedule": "alpha0_schedule.toml"}
    if name not in files:
        raise PluginError(f"data-values: takes one of {sorted(files)}, got {name!r}")
    path = ROOT / "plants" / files[name]
    tomllib.loads(path.read_text(encoding="utf-8"))  # the file must be valid, as the loader reads it
    rows, table, pending, seen = [], "", [], {}
    for line in path.read_text(encoding="utf-8").splitlines():
        stripped = line.strip()
        if stripped.startswith("[["):  # an array of tables: numbered from 1, as a reader counts them
            name = stripped.strip("[]")
            seen[name] = seen.get(name, 0) + 1
            table, pending = f"{name}[{seen[name]}]", []
            continue
        if stripped.startswith("["):
            table, pending = stripped.strip("[]"), []
            continue
        if stripped.startswith("#"):
            text = stripped.lstrip("#").strip()
            if text.startswith("assumption"):
                pending = [text]
            elif pending:
                pending.append(text)
            continue
        m = re.match(r"([\w\"]+)\s*=\s*([^#]*?)\s*(?:#\s*(.*))?$", stripped)
        if not m:
            pending = []
            continue
        note = m.group(3) or " ".join(pending)
        key = f"{table}.{m.group(1)}" if table else m.group(1)
        rows.append((f"`{key}`", f"`{m.group(2)}`", note))
        pending = []
    return _md_table(["key", "value", "source or assumption"], rows)


def requirements(_arg: str = "") -> str:
    """Every field of ``Requirements`` and ``Limits``: its default and its meaning, from the dataclasses."""
    from robust_hsv.requirements import Limits, Requirements

    rows = _fields_table(Requirements, prefix="Requirements.") + _fields_table(Limits, prefix="Limits.")
    return _md_table(["field", "default", "meaning"], rows)


def open_loop(_arg: str = "") -> str:
    """The family's open-loop poles, computed from the plant data: pitch pair, unstable plunge root, elastic band."""
    import math

    from robust_hsv.model.modes import PoleKind, classify_poles
    from robust_hsv.model.plant import family

    rows = []
    for m in family():
        t = classify_poles(m.sys)
        pitch = sorted(p.s.real for p in t.of_kind(PoleKind.PITCH))
        plunge = max(p.s.real for p in t.of_kind(PoleKind.PLUNGE))
        hz = [p.freq_rad_s / (2 * math.pi) for p in t.elastic]
        zeta = [100 * p.damping for p in t.elastic]
        rows.append(
            (
                f"{m.mach:g}",
                f"{m.alpha0:+g}",
                " / ".join(f"{x:+.3f}" for x in pitch),
                f"{plunge:+.5f}",
                f"{min(hz):.2f} .. {max(hz):.2f}",
                f"{min(zeta):.2f} .. {max(zeta):.2f}",
            )
        )
    return _md_table(
        [
            "Mach",
            "alpha0 (deg)",
            "pitch roots (rad/s)",
            "largest plunge root (rad/s)",
            "elastic modes (Hz)",
            "elastic damping (%)",
        ],
        rows,
    )


def tuned_structure(what: str) -> str:
    """The tuner's closed sets, from robust_hsv.synthesis.tuned.spec: stage kinds and their parameters, or the
    tuning targets with the validation's default where the target is a Requirements field."""
    from robust_hsv.requirements import Requirements
    from robust_hsv.synthesis.tuned.spec import STAGE_KINDS, TARGETS

    if what == "stages":
        return _md_table(
            ["kind", "parameters"], [(f"`{k}`", ", ".join(f"`{p}`" for p in v)) for k, v in STAGE_KINDS.items()]
        )
    if what == "targets":
        req = {f.name: _default(f) for f in dataclasses.fields(Requirements)}
        return _md_table(
            ["target", "default"], [(f"`{t}`", _literal(req[t]) if t in req else "see below") for t in TARGETS]
        )
    raise PluginError(f"tuned-structure: takes 'stages' or 'targets', got {what!r}")


_GENERATORS = {
    "spec-keys": spec_keys,
    "reference-designs": reference_designs,
    "plant-files": plant_files,
    "requirements": requirements,
    "open-loop": open_loop,
    "tuned-structure": tuned_structure,
    "data-values": data_values,
    "spec-file": spec_file,
}
_MARK = re.compile(r"^<!--[ \t]*generated:[ \t]*([\w-]+)[ \t]*([\w-]*)[ \t]*-->[ \t]*$", re.M)


def on_page_markdown(markdown, page, config, files):
    def replace(m):
        name, arg = m.group(1), m.group(2)
        if name not in _GENERATORS:
            raise PluginError(f"{page.file.src_uri}: unknown generated table {name!r}; known: {sorted(_GENERATORS)}")
        return _GENERATORS[name](arg)

    return _MARK.sub(replace, markdown)
