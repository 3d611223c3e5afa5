"""The synthesis method registry: a method's name -> its spec class and its designer.

A synthesis method is one module that defines a frozen spec dataclass (with at
least ``name``) and a designer ``design_<method>(members, spec) -> Design``,
and registers them::

    register_method("lqr", LQRSpec, design_lqr)

Spec files (``method = "lqr"``), :func:`robust_hsv.synthesis.specs.synthesize`,
the family's sensor stations and the CLI all go through this table; nothing
else lists the methods. A spec that needs sensor stations in the family says so
with a ``sensor_stations()`` method (default: none).
"""

from __future__ import annotations

import dataclasses
import inspect
import re
from dataclasses import dataclass
from types import MappingProxyType

from robust_hsv.errors import InputError
from robust_hsv.parallel import one_blas_thread

__all__ = [
    "SpecFileError",
    "spec_from_dict",
    "synthesize",
    "Method",
    "register_method",
    "get_method",
    "method_of",
    "methods",
    "spec_classes",
    "sensor_stations",
]


@dataclass(frozen=True)
class Method:
    """One registered synthesis method."""

    name: str
    spec_class: type
    designer: object
    summary: str = ""


_METHODS: dict = {}
_SPEC_CLASSES: dict = {}


def register_method(name: str, spec_class: type, designer, *, summary: str = "", replace: bool = False) -> Method:
    """Register a synthesis method; returns its :class:`Method`.

    Raises
    ------
    InputError
        If ``name`` is taken (unless ``replace``), the spec class is not a dataclass with a ``name`` field,
        or the designer is not callable.
    """
    if not isinstance(name, str) or not name.isidentifier():
        raise InputError(f"a method name is an identifier, got {name!r}")
    if name in _METHODS and not replace:
        raise InputError(f"synthesis method {name!r} is registered already (by {_METHODS[name].designer.__module__})")
    if not dataclasses.is_dataclass(spec_class) or "name" not in {f.name for f in dataclasses.fields(spec_class)}:
        raise InputError(f"the spec class of method {name!r} must be a dataclass with a 'name' field")
    if not callable(designer):
        raise InputError(f"the designer of method {name!r} must be callable (members, spec) -> Design")
    m = Method(name, spec_class, designer, summary or (designer.__doc__ or "").strip().split("\n")[0])
    _METHODS[name] = m
    _SPEC_CLASSES[name] = spec_class
    return m


def unregister_method(name: str) -> None:
    """Remove a method (for tests that register one of their own)."""
    _METHODS.pop(name, None)
    _SPEC_CLASSES.pop(name, None)


def methods() -> dict:
    """name -> Method, in registration order (a read-only view)."""
    return MappingProxyType(_METHODS)


def spec_classes():
    """name -> spec class (a read-only, live view)."""
    return MappingProxyType(_SPEC_CLASSES)


def get_method(name: str) -> Method:
    try:
        return _METHODS[name]
    except (KeyError, TypeError):
        raise InputError(f"unknown synthesis method {name!r}; the methods are {sorted(_METHODS)}") from None


def method_of(spec) -> Method:
    """The registered method whose spec class ``spec`` is an instance of."""
    for m in _METHODS.values():
        if isinstance(spec, m.spec_class):
            return m
    raise TypeError(
        f"not a design spec of any registered method: {type(spec).__name__} (the methods are {sorted(_METHODS)})"
    )


def sensor_stations(spec) -> tuple:
    """The sensor stations (in) a spec needs in the family: its ``sensor_stations()``, else none."""
    f = getattr(spec, "sensor_stations", None)
    return tuple(float(x) for x in f()) if callable(f) else ()


# ----------------------------------------------------------------------------- specs from plain data

_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9_-]{0,63}")
_TUPLES = {"design_point", "elastic_modes", "measure", "members"}


class SpecFileError(InputError):
    """A design spec file is malformed; the message names the file and the key."""


def spec_from_dict(d: dict, source: str = "<dict>"):
    """Build the spec object of ``d['method']`` from plain data, checking every key."""
    if not isinstance(d, dict):
        raise SpecFileError(f"{source}: a spec must be a table, got {type(d).__name__}")
    method = d.get("method")
    name = d.get("name", None)
    if name is not None and (not isinstance(name, str) or not _NAME.fullmatch(name)):
        raise SpecFileError(
            f"{source}: 'name' must be letters, digits, '_' or '-' (it names the output files), got {name!r}"
        )
    if not isinstance(method, str) or method not in _SPEC_CLASSES:
        raise SpecFileError(f"{source}: 'method' must be one of {sorted(_SPEC_CLASSES)}, got {method!r}")
    cls = _SPEC_CLASSES[method]
    fields = {f.name for f in dataclasses.fields(cls)}
    kw = {}
    for k, v in d.items():
        if k in ("method", "description"):
            continue
        if k not in fields:
            raise SpecFileError(f"{source}: unknown key {k!r} for method {method!r}; allowed: {sorted(fields)}")
        if k in _TUPLES and v is not None:
            if not isinstance(v, list):
                raise SpecFileError(f"{source}: {k!r} must be a list, got {v!r}")
            v = tuple(tuple(x) if isinstance(x, list) else x for x in v)
        kw[k] = v
    try:
        return cls(**kw)
    except InputError as exc:
        raise SpecFileError(f"{source}: {exc}") from None
    except TypeError as exc:
        raise SpecFileError(f"{source}: {exc}") from None


@one_blas_thread()  # a user's registered designer too: small matrices, threads only cost (parallel.one_blas_thread)
def synthesize(spec, members, *, executor=None):
    """Run the designer of the spec's registered method: ``design_<method>(members, spec) -> Design``.

    With one BLAS thread in this process (:func:`robust_hsv.parallel.one_blas_thread`). ``executor``
    (optional) goes to a designer that takes one (``design_tuned``: its multi-starts, and its Mach numbers side
    by side); the others run as they are. The result is the same either way."""
    designer = method_of(spec).designer
    if executor is not None and "executor" in inspect.signature(designer).parameters:
        return designer(members, spec, executor=executor)
    return designer(members, spec)
