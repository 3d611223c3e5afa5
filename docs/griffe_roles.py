"""A griffe extension for the API reference: Sphinx roles as cross-references, each object documented once.

The numpydoc docstrings name other objects the Sphinx way (``:func:`design_lqr```,
``:mod:`.generalized```, ``:class:`~robust_hsv.validation.Requirements```). mkdocstrings reads Markdown, where
those roles would show as literal text. This rewrites each role to an optional autorefs link: the target is
resolved as Sphinx would (a leading ``.`` relative to the current module and then its parents, a bare name
against the current module, its class and the package), and links where the site documents it; where it
does not (a private helper, another package) the name is shown as code without a link, never a broken one.
``~`` shows the last component only, as in Sphinx.

A numpydoc entry that documents several parameters at once (``gain_step_db, phase_step_deg : float``) shows
each parameter's own default from the signature (griffe gives them all the first one's).

A name a module imports and re-exports in its ``__all__`` (``robust_hsv.validation.Requirements``) is documented
where it is defined (``robust_hsv.requirements``), not again under every module that re-exports it.
"""

from __future__ import annotations

import html
import re

import griffe

_ROLE = re.compile(r":(?:py:)?(?:func|meth|class|mod|attr|data|exc|obj):`(~?)([\w.]+)(?:\(\))?`")


def _lookup(pkg: griffe.Module, path: str):
    parts = path.split(".")
    if parts[0] != pkg.name:
        return None
    obj = pkg
    try:
        for p in parts[1:]:
            obj = obj.get_member(p)
    except (KeyError, griffe.AliasResolutionError, griffe.CyclicAliasError):
        return None
    return obj


def _candidates(obj: griffe.Object, target: str):
    """Full paths the target may mean, most specific first."""
    if target.startswith("."):
        scope = obj.module if not obj.is_module else obj
        while scope is not None:
            yield f"{scope.path}{target}"
            scope = scope.parent
        return
    scope = obj
    while scope is not None:
        yield f"{scope.path}.{target}"
        scope = scope.parent
    yield target


def _resolve(pkg: griffe.Module, obj: griffe.Object, target: str, by_name: dict) -> str:
    for path in _candidates(obj, target):
        found = _lookup(pkg, path)
        if found is not None:
            try:
                return found.final_target.path if found.is_alias else found.path
            except (griffe.AliasResolutionError, griffe.CyclicAliasError):
                return found.path
    # a bare name defined once in the package (``:func:`dg_bound``` from another module): that definition
    unique = by_name.get(target.lstrip(".").split(".")[-1], ())
    return unique[0] if len(unique) == 1 and "." not in target.lstrip(".") else target.lstrip(".")


def _rewrite(pkg: griffe.Module, obj: griffe.Object, text: str, by_name: dict) -> str:
    def repl(m):
        short, target = m.group(1), m.group(2)
        path = _resolve(pkg, obj, target, by_name)
        shown = target.lstrip(".").split(".")[-1] if short else target.lstrip(".")
        return f'<autoref identifier="{html.escape(path)}" optional><code>{html.escape(shown)}</code></autoref>'

    return _ROLE.sub(repl, text)


def _walk(obj: griffe.Object, seen: set):
    if obj.path in seen:
        return
    seen.add(obj.path)
    yield obj
    for member in obj.members.values():
        if member.is_alias:
            continue
        yield from _walk(member, seen)


def _own_defaults(func: griffe.Function) -> None:
    """Each documented parameter's default from the signature (after the role rewrite: parsing is cached)."""
    for section in func.docstring.parsed:
        if section.kind is griffe.DocstringSectionKind.parameters:
            for p in section.value:
                if p.name in func.parameters and func.parameters[p.name].default is not None:
                    p.value = func.parameters[p.name].default


class SphinxRoles(griffe.Extension):
    """Rewrite Sphinx roles in every docstring, and hide re-exports, once the package is loaded."""

    def on_package(self, *, pkg: griffe.Module, **kwargs) -> None:
        objects = list(_walk(pkg, set()))
        by_name: dict = {}
        for obj in objects:
            by_name.setdefault(obj.name, []).append(obj.path)
        for obj in objects:
            if obj.docstring is not None and ":" in obj.docstring.value:
                obj.docstring.value = _rewrite(pkg, obj, obj.docstring.value, by_name)
            if obj.is_function and obj.docstring is not None and obj.docstring.parser is not None:
                _own_defaults(obj)
            if obj.is_module:
                for member in obj.members.values():
                    if member.is_alias:
                        member.public = False
