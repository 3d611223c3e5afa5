"""A cache on disk of design jobs (synthesis, validation and the design's figures), keyed by everything the
result depends on.

The engineer's loop is: change one spec, run ``robust-hsv compare`` again, read the verdict. Only the design
whose inputs changed needs its minutes of work again; the others come back from here. A result is stored
under a key (SHA-256) over

- the spec's contents (every field, canonical: dictionaries in their order, sets sorted, floats exactly,
  arrays by dtype, shape and bytes), and which registered designer makes it;
- both families' contents: per member its Mach number, alpha0, plant data identity (the hash over the data
  files), its matrices' bytes and its signal names; the sensor stations; the bytes of every file in the plant
  data folder (the turbulence data too, which the validation reads beside the tables);
- whether the robust margins are judged;
- the code: the bytes of every file of the installed ``robust_hsv`` package;
- the environment: Python, the machine, the versions of numpy, scipy, python-control, slycot (and whether it
  imports), cvxpy, Clarabel, SCS, OSQP, ECOS and threadpoolctl, and the BLAS library threadpoolctl reports (its
  kind, version and CPU kernel, since an
  LMI's digits can follow the kernel: NOTES.md, the LMI guaranteed cost).

Any change to any of these is another key, so an entry is never stale: it is just not found. What is found was
computed by the same code on the same inputs. The figures an entry holds are keyed apart as well
(:func:`figure_fingerprint`: matplotlib's settings and the versions of matplotlib, Pillow and kiwisolver), and
drawn again where that differs. Nothing is cached (no key) where the key could not name every input: a family
without its plant data folder (a plain list of members), a designer registered from outside the package, a
spec value with no canonical form, or package files changed on disk since the package was imported (an edit
in a running notebook). Nothing is stored that failed or that a time limit or crash shaped
(:func:`storable`). Entries are pickles written atomically (never half-written); one that cannot be read is
recomputed and replaced. The folder keeps its newest :data:`MAX_ENTRIES` entries.

Where: ``$ROBUST_HSV_CACHE_DIR``, else ``$XDG_CACHE_HOME/robust-hsv/runs``, else ``~/.cache/robust-hsv/runs``.
``ROBUST_HSV_CACHE=off`` (or ``0``, ``no``, ``false``) turns it off, and so does ``robust-hsv compare --no-cache``.
The cache holds what this machine computed: it is not shared between machines (the key names the BLAS kernel,
not the CPU model).
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import io
import os
import pickle
import platform
import sys
import time
from enum import Enum
from pathlib import Path

import numpy as np

from robust_hsv._io import atomic_write_bytes
from robust_hsv.errors import InputError

__all__ = [
    "RunCache",
    "default_cache",
    "job_key",
    "storable",
    "code_fingerprint",
    "figure_fingerprint",
    "tree_fingerprint",
    "MAX_ENTRIES",
    "FORMAT",
]

#: entries kept in the folder, the least recently used go first (one is 1-3 MB)
MAX_ENTRIES = 120
#: bumped when what an entry holds changes shape
FORMAT = 2
_OFF = {"0", "off", "no", "false"}
_LIBRARIES = ("numpy", "scipy", "control", "slycot", "cvxpy", "clarabel", "scs", "osqp", "ecos", "threadpoolctl")
#: what the figures also depend on (their part of an entry is keyed apart: :func:`figure_fingerprint`)
_FIGURE_LIBRARIES = ("matplotlib", "pillow", "kiwisolver")
#: statuses of a solver stopped by a limit or an error: a result they shaped is not stored
_LIMITED = ("limit", "error", "timeout")


class RunCache:
    """A folder of design-job results, keyed by :func:`job_key`.

    Parameters
    ----------
    folder : path-like
        Created on the first store.
    """

    def __init__(self, folder):
        self.folder = Path(folder)
        if self.folder.is_file():  # is_file: False (no error) where a parent cannot be searched
            raise InputError(
                f"run cache {self.folder}: is a file, not a folder; set ROBUST_HSV_CACHE_DIR to a "
                "folder, or ROBUST_HSV_CACHE=off"
            )

    def __repr__(self) -> str:
        return f"RunCache({str(self.folder)!r})"

    def _path(self, key: str) -> Path:
        return self.folder / f"{key}.pkl"

    def load(self, key: str):
        """The stored result under ``key``, or None (not stored, or not readable: it will be recomputed)."""
        path = self._path(key)
        try:
            with open(path, "rb") as fh:
                fmt, stored_key, value = pickle.load(fh)
        except Exception:  # not stored, or a truncated or foreign file (any unpickling error): a miss
            return None
        if fmt != FORMAT or stored_key != key:
            return None
        try:
            os.utime(path)  # recently used: kept longest
        except OSError:
            pass
        return value

    def store(self, key: str, value) -> Path | None:
        """Store ``value`` under ``key`` (atomically); None where the folder cannot be written (no error: the
        cache only saves time)."""
        buf = io.BytesIO()
        try:
            pickle.dump((FORMAT, key, value), buf, protocol=pickle.HIGHEST_PROTOCOL)
            path = atomic_write_bytes(self._path(key), buf.getvalue())
        except (OSError, pickle.PicklingError, TypeError, AttributeError):  # not writable, or not picklable
            return None
        self._prune()
        return path

    def _prune(self):
        try:
            entries = sorted(self.folder.glob("*.pkl"), key=lambda p: p.stat().st_mtime, reverse=True)
            for p in entries[MAX_ENTRIES:]:
                p.unlink(missing_ok=True)
            now = time.time()
            for p in self.folder.glob(".*.pkl.*.tmp"):  # a write whose process was killed (older than an hour)
                if now - p.stat().st_mtime > 3600:
                    p.unlink(missing_ok=True)
        except OSError:
            pass


def default_cache() -> RunCache | None:
    """The cache the environment asks for (module docstring), or None where ``ROBUST_HSV_CACHE`` turns it off."""
    if os.environ.get("ROBUST_HSV_CACHE", "").strip().lower() in _OFF:
        return None
    folder = os.environ.get("ROBUST_HSV_CACHE_DIR")
    if not folder:
        try:
            base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
        except RuntimeError:  # no HOME and no passwd entry (a container's arbitrary uid): no cache
            return None
        folder = Path(base) / "robust-hsv" / "runs"
    return RunCache(folder)


@functools.lru_cache(maxsize=1)
def code_fingerprint() -> str:
    """SHA-256 over the relative path and bytes of every file of the ``robust_hsv`` package (sorted), with the
    Python, machine, library versions and BLAS kernel of this process."""
    return tree_fingerprint(Path(__file__).resolve().parent.parent, extra=repr(_environment()))


def tree_fingerprint(folder, *, extra: str = "") -> str:
    """SHA-256 over the relative path and bytes of every file below ``folder`` (sorted; compiled bytecode
    left out), then ``extra``."""
    h = hashlib.sha256()
    folder = Path(folder)
    for p in _files(folder):
        h.update(repr((p.relative_to(folder).as_posix(), hashlib.sha256(p.read_bytes()).hexdigest())).encode())
    h.update(repr(extra).encode())
    return h.hexdigest()


def _files(folder: Path) -> list:
    return [
        p
        for p in sorted(Path(folder).rglob("*"))
        if p.is_file() and "__pycache__" not in p.parts and p.suffix not in (".pyc", ".pyo")
    ]


def _package_stat() -> tuple:
    """(path, size, mtime) of every file of the package: cheap, to tell whether the code changed since import."""
    pkg = Path(__file__).resolve().parent.parent
    out = []
    for p in _files(pkg):
        st = p.stat()
        out.append((p.relative_to(pkg).as_posix(), st.st_size, st.st_mtime_ns))
    return tuple(out)


#: the package's files when this module was imported (with the package): where they differ at a job's key,
#: the code running need not be the code on disk (an edit in a notebook session, autoreload), and nothing is
#: cached
_STAT_AT_IMPORT = _package_stat()


def figure_fingerprint() -> str:
    """SHA-256 over matplotlib's settings (rcParams, which a matplotlibrc file or a style can change) and the
    versions of matplotlib, Pillow and kiwisolver: the figures an entry holds are used only where it matches."""
    import matplotlib

    versions = _versions(_FIGURE_LIBRARIES)
    # not the backend: the figures are written as PNG files through Agg whichever is set (and choosing one
    # changes rcParams['backend'] itself)
    rc = sorted((k, repr(v)) for k, v in matplotlib.rcParams.items() if not k.startswith("backend"))
    return hashlib.sha256(repr((versions, rc)).encode()).hexdigest()


def _versions(names) -> tuple:
    """(name, installed version or None) of each distribution."""
    from importlib import metadata

    out = []
    for name in names:
        try:
            out.append((name, metadata.version(name)))
        except metadata.PackageNotFoundError:
            out.append((name, None))
    return tuple(out)


def _environment() -> tuple:
    versions = _versions(_LIBRARIES)
    try:  # installed is not importable (a broken build): the designs that use it degrade
        import slycot  # noqa: F401

        slycot_imports = True
    except ImportError:
        slycot_imports = False
    return (sys.version, platform.machine(), platform.system(), tuple(versions), slycot_imports, _blas())


def _blas() -> tuple:
    """The BLAS libraries the workbench computes with -- numpy's, scipy's and slycot's (each wheel brings its
    own OpenBLAS) -- with their version and CPU kernel, the same whatever else this process has loaded (SCS,
    which cvxpy imports, brings another). All BLAS libraries loaded where none is found by those names (a
    system-wide OpenBLAS, MKL)."""
    import scipy.linalg  # noqa: F401  (loaded before the libraries are listed; slycot is, by _environment)

    try:
        from threadpoolctl import threadpool_info

        libs = [d for d in threadpool_info() if d.get("user_api") == "blas"]
    except Exception:  # threadpoolctl missing or failing: the key names that instead
        return ("unknown",)
    ours = [d for d in libs if Path(str(d.get("filepath", ""))).parent.name.startswith(("numpy", "scipy", "slycot"))]
    return tuple(
        sorted(
            {(d.get("internal_api", ""), d.get("version") or "", d.get("architecture") or "") for d in (ours or libs)}
        )
    )


def storable(design) -> bool:
    """Whether a design may be stored: it succeeded, and nothing in it was shaped by a time limit or a
    crash -- an H-infinity norm check that timed out (``norm_check``, a ``gamma_verified`` of None), an LMI
    re-solve stopped at its time limit (a solver status naming a limit or an error). Another run need not
    hit them."""
    if design is None or not design.ok:
        return False

    def shaped(x) -> bool:
        if isinstance(x, dict):
            for k, v in x.items():
                if k == "norm_check" or (k in ("gamma_verified", "gamma_reduced") and v is None):
                    return True
                if "status" in str(k) and isinstance(v, str) and any(w in v.lower() for w in _LIMITED):
                    return True
                if shaped(v):
                    return True
        elif isinstance(x, (list, tuple)):
            return any(shaped(v) for v in x)
        return False

    return not shaped(getattr(design, "diagnostics", {}))


def job_key(spec, full, fam, *, robust: bool) -> str | None:
    """The key of one design job (module docstring), or None where the spec holds something with no canonical
    form (such a job is not cached)."""
    from robust_hsv.synthesis.registry import method_of

    if any(getattr(f, "data", None) is None for f in (full, fam)):
        return None  # a plain list of members: the validation would read the default data folder, not keyed
    try:
        designer = method_of(spec).designer
    except TypeError:
        return None
    where = getattr(designer, "__module__", "") or ""
    if where.split(".")[0] != "robust_hsv":
        return None  # a user's own designer: its code is not in the package's fingerprint
    if _package_stat() != _STAT_AT_IMPORT:
        return None  # the code on disk changed since import: what runs need not be what the key would name
    h = hashlib.sha256()
    try:
        h.update(
            repr(
                (
                    "spec",
                    type(spec).__module__,
                    type(spec).__qualname__,
                    _canon(spec),
                    "designer",
                    where,
                    getattr(designer, "__qualname__", ""),
                )
            ).encode()
        )
    except TypeError:
        return None
    for tag, f in (("full", full), ("fam", fam)):
        h.update(tag.encode())
        _family_digest(h, f)
    h.update(repr(("robust", bool(robust), "format", FORMAT)).encode())
    h.update(code_fingerprint().encode())
    return h.hexdigest()


def _family_digest(h, fam):
    h.update(repr(tuple(float(x) for x in getattr(fam, "sensor_stations", ()))).encode())
    data = getattr(fam, "data", None)
    if data is not None:  # every file of the data folder: the validation reads turbulence.toml too, which the
        h.update(tree_fingerprint(data.folder).encode())  # data identity (the plant tables') does not cover
    for m in fam:
        h.update(
            repr(
                (
                    float(m.mach),
                    float(m.alpha0),
                    m.data_identity,
                    tuple(m.sys.state_labels),
                    tuple(m.sys.input_labels),
                    tuple(m.sys.output_labels),
                )
            ).encode()
        )
        for M in (m.sys.A, m.sys.B, m.sys.C, m.sys.D):
            a = np.ascontiguousarray(M, dtype=float)
            h.update(repr(a.shape).encode())
            h.update(a.tobytes())


def _canon(x):
    """A canonical, hash-seed-free form of a spec's contents; TypeError for what has none."""
    if x is None or isinstance(x, (bool, int, str)):
        return x
    if isinstance(x, float):
        return ("f", x.hex())
    if isinstance(x, Enum):
        return ("enum", type(x).__qualname__, x.name)
    if isinstance(x, (np.integer, np.floating, np.bool_)):
        return _canon(x.item())
    if isinstance(x, np.ndarray):
        a = np.ascontiguousarray(x)
        if a.dtype == object:
            return ("objarray", a.shape, tuple(_canon(v) for v in a.ravel()))
        return ("array", repr(a.dtype.descr), a.shape, hashlib.sha256(a.tobytes()).hexdigest())
    if isinstance(x, Path):
        return ("path", str(x))
    if dataclasses.is_dataclass(x) and not isinstance(x, type):
        return ("dc", type(x).__qualname__, tuple((f.name, _canon(getattr(x, f.name))) for f in dataclasses.fields(x)))
    if isinstance(x, dict):
        # in their order: a spec's tables keep it (what the report prints, the first of two equal Mach keys)
        return ("dict", tuple((_canon(k), _canon(v)) for k, v in x.items()))
    if isinstance(x, (list, tuple)):
        return (type(x).__name__, tuple(_canon(v) for v in x))
    if isinstance(x, (set, frozenset)):
        return ("set", tuple(sorted((_canon(v) for v in x), key=repr)))
    raise TypeError(f"no canonical form for {type(x).__qualname__}")
