"""Read and validate a plant data folder (``plants/``) into plain arrays with provenance.

The folder holds the paper's tables as CSV files and a TOML manifest
(``plant.toml``) that names them; see ``plants/plant.toml``. Nothing here
knows a model number: every value comes from the folder, every block keeps
the source table its file names.

Validation is strict because these numbers feed Riccati and LMI solvers: a
missing block, a wrong shape, a non-number, a NaN or a broken invariant of
the paper (the elastic block of A22 is symmetric to printing precision) is a
:class:`~robust_hsv.errors.PlantDataError` naming the file and the block.

Plausibility is checked where it can be:

* a block file's ``# source:`` header that names a Mach number must name the
  Mach of the flight condition that uses it (the Mach 10 table copied into
  ``mach6/`` is refused);
* no key twice: a header line, a sensitivity row, a ``[[mach]]`` schedule
  entry (TOML itself refuses a repeated key in one table);
* every entry of a block lies within :data:`PLAUSIBLE_MAGNITUDE` (about a
  hundred times the largest entry the paper prints in that block): a 1e300
  typed into A21 is refused here instead of becoming a +1e150 rad/s root;
* weight, inertia, length, gravity, dynamic pressure and velocity are
  positive and B19 is nonzero.

What cannot be checked here: two columns swapped inside a table, or a digit
changed within the plausible range. The data identity hash (``PlantData.identity``)
changes then, and a saved design refuses to load against the changed data.
"""

from __future__ import annotations

import hashlib
import math
import os
import re
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from robust_hsv.errors import PlantDataError
from robust_hsv._io import read_text, shipped_folder
from robust_hsv.errors import ScheduleError
import dataclasses

__all__ = [
    "PlantData",
    "FlightCondition",
    "Vehicle",
    "Alpha0Schedule",
    "Block",
    "load_plant_data",
    "default_data_dir",
    "N_MODES",
    "PROPULSIVE_DERIVATIVES",
    "PLAUSIBLE_MAGNITUDE",
]

N_MODES = 7
#: The derivatives the alpha0 schedule scales (Table 2 rows that enter the
#: rigid-body acceleration rows); X_* is axial and does not enter this model.
PROPULSIVE_DERIVATIVES = ("Z_alpha", "M_alpha") + tuple(
    f"{f}_eta{j}" for j in range(1, N_MODES + 1) for f in ("Z", "M")
)

#: Largest magnitude accepted in each block, about a hundred times the largest
#: entry the paper prints there (A21: 1.5e5, A22: 1.8e3, A23: 2.3e7, A33: 7.4e4,
#: Table 1 mode shapes: order 1). Larger is a typing or unit error.
PLAUSIBLE_MAGNITUDE = {"A21": 1e7, "A22": 1e5, "A23": 1e9, "A33": 1e7, "mode_shapes": 1e4}


@dataclass(frozen=True)
class Block:
    """One matrix read from a data file, with where it came from."""

    name: str
    values: np.ndarray
    path: Path
    source: str


@dataclass(frozen=True)
class Vehicle:
    """Vehicle constants, in the units the model needs.

    Attributes
    ----------
    weight_lb, iyy_lbm_in2, length_ft, g0_ft_s2 : float
        As printed (g0 is standard gravity).
    mass_slug : float
        ``weight_lb / g0``.
    iyy_slug_ft2 : float
        ``iyy_lbm_in2 / g0 / 144``.
    cg_station_in : float
        Assumed station of the rigid-body reference point (not in the paper).
    default_sensor_station_in : float
        Station of the default pitch sensors (an assumption).
    """

    weight_lb: float
    iyy_lbm_in2: float
    length_ft: float
    g0_ft_s2: float
    cg_station_in: float
    default_sensor_station_in: float

    @property
    def mass_slug(self) -> float:
        return self.weight_lb / self.g0_ft_s2

    @property
    def iyy_slug_ft2(self) -> float:
        return self.iyy_lbm_in2 / self.g0_ft_s2 / 144.0


@dataclass(frozen=True)
class FlightCondition:
    """One flight condition: its air data and the Mach-dependent blocks of A."""

    mach: float
    altitude_ft: float
    dynamic_pressure_psf: float
    velocity_ft_s: float
    a21: Block
    a22: Block
    a23: Block
    sensitivities: dict  # name -> value at alpha0 nominal (Table 2), lb or ft-lb per rad / unit eta


@dataclass(frozen=True)
class Alpha0Schedule:
    """``D(alpha0) = D_Table2 * (1 + kappa * (alpha0 - nominal))`` per Mach and force."""

    path: Path
    nominal_deg: float
    min_deg: float
    max_deg: float
    grid_deg: tuple
    kappa_z_per_deg: dict  # mach -> kappa
    kappa_m_per_deg: dict

    def factor(self, mach: float, alpha0_deg: float, force: str) -> float:
        """The multiplier ``1 + kappa * (alpha0 - nominal)`` on derivatives of ``force`` ('Z' or 'M')."""
        kappa = (self.kappa_z_per_deg if force == "Z" else self.kappa_m_per_deg)[mach]
        return 1.0 + kappa * (alpha0_deg - self.nominal_deg)


@dataclass(frozen=True)
class PlantData:
    """Everything a plant data folder holds, validated.

    Attributes
    ----------
    folder : Path
    name : str
    vehicle : Vehicle
    b19 : float
        The control input gain on a1dot (rad/s per rad of command).
    a33 : Block
        The actuator block (Table 6), common to all flight conditions.
    stations_in : ndarray, shape (13,)
        Fuselage stations of the deflection outputs, inches from the nose.
    mode_shapes : Block
        ``values`` has shape (13, 7): Table 1, inches per unit eta_j.
    conditions : dict[float, FlightCondition]
    schedule : Alpha0Schedule
    identity : str
        SHA-256 over the contents of every file read, in a fixed order: a
        design saved on this data refuses to load on other data.
    """

    folder: Path
    name: str
    vehicle: Vehicle
    b19: float
    a33: Block
    stations_in: np.ndarray
    mode_shapes: Block
    conditions: dict
    schedule: Alpha0Schedule
    identity: str
    files: tuple = field(default=())

    @property
    def machs(self) -> tuple:
        return tuple(sorted(self.conditions))

    def condition(self, mach) -> FlightCondition:
        """The flight condition at ``mach``; a :class:`ScheduleError` names the Mach numbers held."""
        try:
            if isinstance(mach, (bool, np.bool_)):
                raise TypeError
            m = float(mach)
        except (TypeError, ValueError):
            raise ScheduleError(
                f"mach must be a number, got {mach!r}; the data holds Mach {_fmt(self.machs)}"
            ) from None
        if m not in self.conditions:
            raise ScheduleError(
                f"mach={mach!r} is not in the plant data ({self.folder}); it holds Mach {_fmt(self.machs)} "
                "and does not interpolate between flight conditions"
            )
        return self.conditions[m]


def _fmt(values) -> str:
    return ", ".join(f"{v:g}" for v in values)


def default_data_dir() -> Path:
    """The data folder used when none is given.

    ``$ROBUST_HSV_DATA`` if set; else the ``plants/`` folder of the checkout
    this package runs from (``pip install -e .``); else the copy shipped in
    the wheel (``robust_hsv/_plants``).
    """
    env = os.environ.get("ROBUST_HSV_DATA")
    if env:
        return Path(env)
    return shipped_folder("plants")


# ----------------------------------------------------------------------------- reading


def _read_text(path: Path, block: str) -> str:
    """A data file's text: UTF-8 (a leading byte-order mark is accepted), any failure naming the file."""
    return read_text(path, lambda problem: PlantDataError(path, block, problem))


def _read_csv(path: Path, block: str, shape: tuple, *, first_col_label: str | None = None):
    """Read a numeric CSV block with '# key: value' header lines.

    Returns (values, header dict, optional first-column labels).
    """
    if not path.exists():
        raise PlantDataError(path, block, "file not found (the manifest plant.toml names it)")
    header = {}
    rows = []
    labels = []
    text = _read_text(path, block)
    for lineno, raw in enumerate(text.splitlines(), start=1):
        line = raw.strip()
        if not line:
            continue
        if line.startswith("#"):
            key, sep, val = line[1:].partition(":")
            if sep:
                if key.strip() in header:
                    raise PlantDataError(path, block, f"line {lineno}: header '# {key.strip()}:' given twice")
                header[key.strip()] = val.strip()
            continue
        toks = [t.strip() for t in line.split(",")]
        if first_col_label is not None:
            if toks[0] == first_col_label:  # the column-name row
                continue
            labels.append(toks[0])
            toks = toks[1:]
        vals = []
        for col, tok in enumerate(toks, start=1):
            try:
                v = float(tok)
            except ValueError:
                raise PlantDataError(path, block, f"line {lineno}, column {col}: {tok!r} is not a number") from None
            if not math.isfinite(v):
                raise PlantDataError(path, block, f"line {lineno}, column {col}: {tok!r} is not finite")
            vals.append(v)
        rows.append((lineno, vals))
    if header.get("block") != block:
        raise PlantDataError(
            path, block, f"header '# block: {block}' expected, found {header.get('block')!r}: is this the right file?"
        )
    if not header.get("source"):
        raise PlantDataError(path, block, "header '# source: ...' naming the source table is missing")
    if len(rows) != shape[0]:
        raise PlantDataError(path, block, f"expected {shape[0]} rows of numbers, found {len(rows)}")
    for lineno, vals in rows:
        if len(vals) != shape[1]:
            raise PlantDataError(path, block, f"line {lineno}: expected {shape[1]} values, found {len(vals)}")
    arr = np.array([v for _, v in rows], dtype=float)
    bound = PLAUSIBLE_MAGNITUDE.get(block)
    if bound is not None:
        vals = arr if first_col_label is None and block != "mode_shapes" else arr[:, 1:]
        if vals.size and np.abs(vals).max() > bound:
            i, j = np.unravel_index(np.argmax(np.abs(vals)), vals.shape)
            lineno = rows[i][0]
            raise PlantDataError(
                path,
                block,
                f"line {lineno}: {vals[i, j]:.4g} is outside the plausible range |x| <= {bound:.0e} for {block} "
                "(about 100x the paper's largest entry there): a typing or unit error?",
            )
    return arr, header, labels


def _read_block(folder: Path, rel: str, block: str, shape: tuple) -> Block:
    path = folder / rel
    arr, header, _ = _read_csv(path, block, shape)
    return Block(block, arr, path, header["source"])


def table_number(table: dict, key: str, path: Path, section: str) -> float:
    if key not in table:
        raise PlantDataError(path, section, f"key '{key}' is missing")
    v = table[key]
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise PlantDataError(path, section, f"'{key}' must be a finite number, got {v!r}")
    return float(v)


def _str(table: dict, key: str, path: Path, section: str) -> str:
    v = table.get(key)
    if not isinstance(v, str) or not v:
        raise PlantDataError(path, section, f"'{key}' must name a file, got {v!r}")
    return v


def _section_file(t: dict, manifest: Path, key: str) -> str:
    """The ``file`` named by the manifest's section [key]."""
    sec = t.get(key)
    if not isinstance(sec, dict):
        raise PlantDataError(manifest, key, f"section [{key}] is missing")
    return _str(sec, "file", manifest, key)


def read_toml(path: Path, block: str) -> dict:
    if not path.exists():
        raise PlantDataError(path, block, "file not found")
    try:
        return tomllib.loads(_read_text(path, block))
    except tomllib.TOMLDecodeError as exc:
        raise PlantDataError(path, block, f"not valid TOML: {exc}") from None


def _print_ulp(x: float) -> float:
    """One unit in the last printed place of a value printed as d.dddd E+xx."""
    if x == 0.0:
        return 0.0
    return 10.0 ** (math.floor(math.log10(abs(x))) - 4)


def _check_elastic_symmetry(block: Block):
    """The 7x7 elastic block of A22 (aerodynamic damping) is symmetric to printing precision."""
    e = block.values[2:, 2:]
    for i in range(N_MODES):
        for j in range(i + 1, N_MODES):
            a, b = e[i, j], e[j, i]
            tol = 1.0001 * max(_print_ulp(a), _print_ulp(b))
            if abs(a - b) > tol:
                raise PlantDataError(
                    block.path,
                    block.name,
                    f"elastic block not symmetric: row {i + 3} column {j + 3} = {a:.4E} but row {j + 3} "
                    f"column {i + 3} = {b:.4E} (the paper's block is symmetric to the last printed digit)",
                )


def _check_source_mach(block: Block, mach: float):
    """A block's source header that names a Mach number must name the flight condition that reads it."""
    named = {float(x) for x in re.findall(r"\bMach\s+(\d+(?:\.\d*)?)", block.source)}
    if named and named != {float(mach)}:
        raise PlantDataError(
            block.path,
            block.name,
            f"header '# source: {block.source}' names Mach {', '.join(f'{x:g}' for x in sorted(named))}, "
            f"but the manifest reads this file for Mach {mach:g}: is this the right table?",
        )


def _read_sensitivities(folder: Path, rel: str, machs) -> dict:
    path = folder / rel
    if not path.exists():
        raise PlantDataError(path, "sensitivities", "file not found (the manifest plant.toml names it)")
    text = _read_text(path, "sensitivities")
    lines = [l for l in text.splitlines() if l.strip() and not l.lstrip().startswith("#")]
    header_lines = [l for l in text.splitlines() if l.lstrip().startswith("#")]
    if not any(l.lstrip("# ").startswith("block: sensitivities") for l in header_lines):
        raise PlantDataError(path, "sensitivities", "header '# block: sensitivities' expected")
    if not lines or lines[0].split(",")[0].strip() != "parameter":
        raise PlantDataError(path, "sensitivities", "first data row must name the columns: parameter,mach6,mach10,...")
    cols = [c.strip() for c in lines[0].split(",")]
    out = {}
    for m in machs:
        col = f"mach{m:g}"
        if col not in cols:
            raise PlantDataError(path, "sensitivities", f"no column '{col}' for the flight condition Mach {m:g}")
        k = cols.index(col)
        vals = {}
        for l in lines[1:]:
            toks = [t.strip() for t in l.split(",")]
            if len(toks) != len(cols):
                raise PlantDataError(
                    path, "sensitivities", f"row {l!r}: expected {len(cols)} fields, found {len(toks)}"
                )
            try:
                v = float(toks[k])
            except ValueError:
                raise PlantDataError(
                    path, "sensitivities", f"{toks[0]} at {col}: {toks[k]!r} is not a number"
                ) from None
            if not math.isfinite(v):
                raise PlantDataError(path, "sensitivities", f"{toks[0]} at {col}: {toks[k]!r} is not finite")
            if toks[0] in vals:
                raise PlantDataError(path, "sensitivities", f"row {toks[0]!r} is given twice; keep one")
            vals[toks[0]] = v
        missing = [d for d in PROPULSIVE_DERIVATIVES if d not in vals]
        if missing:
            raise PlantDataError(path, "sensitivities", f"missing rows {missing} (needed by the alpha0 schedule)")
        out[m] = vals
    return out


def _read_schedule(folder: Path, rel: str, machs) -> Alpha0Schedule:
    path = folder / rel
    t = read_toml(path, "alpha0_schedule")
    sec = "alpha0_schedule"
    nominal = table_number(t, "alpha0_nominal_deg", path, sec)
    lo = table_number(t, "alpha0_min_deg", path, sec)
    hi = table_number(t, "alpha0_max_deg", path, sec)
    if not lo <= nominal <= hi:
        raise PlantDataError(
            path, sec, f"need alpha0_min_deg <= alpha0_nominal_deg <= alpha0_max_deg, got {lo}, {nominal}, {hi}"
        )
    grid = t.get("alpha0_grid_deg")
    if (
        not isinstance(grid, list)
        or not grid
        or not all(isinstance(g, (int, float)) and not isinstance(g, bool) for g in grid)
    ):
        raise PlantDataError(path, sec, f"'alpha0_grid_deg' must be a list of numbers, got {grid!r}")
    grid = tuple(float(g) for g in grid)
    if any(not lo <= g <= hi for g in grid) or nominal not in grid:
        raise PlantDataError(
            path, sec, f"alpha0_grid_deg {list(grid)} must lie in [{lo}, {hi}] and contain the nominal {nominal}"
        )
    kz, km = {}, {}
    entries = t.get("mach")
    if not isinstance(entries, list):
        raise PlantDataError(path, sec, "no [[mach]] tables with kappa_z_per_deg and kappa_m_per_deg")
    for e in entries:
        m = table_number(e, "mach", path, "mach")
        if m in kz:
            raise PlantDataError(path, sec, f"[[mach]] entry for Mach {m:g} is given twice; keep one")
        kz[m] = table_number(e, "kappa_z_per_deg", path, f"mach {m:g}")
        km[m] = table_number(e, "kappa_m_per_deg", path, f"mach {m:g}")
    for m in machs:
        if m not in kz:
            raise PlantDataError(path, sec, f"no [[mach]] entry for Mach {m:g}")
    return Alpha0Schedule(path, nominal, lo, hi, grid, kz, km)


_CACHE: dict = {}


def load_plant_data(data=None) -> PlantData:
    """Read and validate a plant data folder.

    Parameters
    ----------
    data : str, Path, PlantData or None
        The folder (holding ``plant.toml``); ``None`` means
        :func:`default_data_dir`. A :class:`PlantData` is returned as is.

    Returns
    -------
    PlantData

    Raises
    ------
    PlantDataError
        Naming the file, the block and what was wrong.

    Notes
    -----
    Results are cached per folder and file modification times, so calling
    this for every plant is cheap.
    """
    if isinstance(data, PlantData):
        return data
    if data is not None and not isinstance(data, (str, os.PathLike)):
        raise TypeError(f"data must be a folder path or PlantData, got {type(data).__name__}")
    folder = Path(data) if data is not None else default_data_dir()
    manifest = folder / "plant.toml"
    if not folder.is_dir():
        raise PlantDataError(
            folder, None, "plant data folder not found (pass data=DIR with a plant.toml, or set ROBUST_HSV_DATA)"
        )
    if not manifest.is_file():
        raise PlantDataError(manifest, None, "manifest not found: a plant data folder holds plant.toml")
    stamp = tuple(sorted((str(p), p.stat().st_mtime_ns, p.stat().st_size) for p in folder.rglob("*") if p.is_file()))
    key = (str(folder.resolve()), stamp)
    if key in _CACHE:
        return _CACHE[key]
    pd = _freeze(_load(folder, manifest))
    _CACHE.clear()
    _CACHE[key] = pd
    return pd


def _freeze(obj, _seen=None):
    """Make every array reachable from the loaded data read-only (the data are cached and shared by every plant).

    Without it ``load_plant_data().a33.values[0, 0] = -1`` would change every later ``plant(6)`` while the data
    identity hash still matched.
    """
    seen = set() if _seen is None else _seen
    if id(obj) in seen:
        return obj
    seen.add(id(obj))
    if isinstance(obj, np.ndarray):
        obj.setflags(write=False)
    elif dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        for f in dataclasses.fields(obj):
            _freeze(getattr(obj, f.name), seen)
    elif isinstance(obj, dict):
        for v in obj.values():
            _freeze(v, seen)
    elif isinstance(obj, (list, tuple)):
        for v in obj:
            _freeze(v, seen)
    return obj


def _load(folder: Path, manifest: Path) -> PlantData:
    t = read_toml(manifest, "manifest")
    if t.get("schema") != 1:
        raise PlantDataError(manifest, "manifest", f"schema = 1 expected, got {t.get('schema')!r}")
    files = [manifest]
    v = t.get("vehicle")
    if not isinstance(v, dict):
        raise PlantDataError(manifest, "vehicle", "section [vehicle] is missing")
    vehicle = Vehicle(
        weight_lb=table_number(v, "weight_lb", manifest, "vehicle"),
        iyy_lbm_in2=table_number(v, "iyy_lbm_in2", manifest, "vehicle"),
        length_ft=table_number(v, "length_ft", manifest, "vehicle"),
        g0_ft_s2=table_number(v, "g0_ft_s2", manifest, "vehicle"),
        cg_station_in=table_number(v, "cg_station_in", manifest, "vehicle"),
        default_sensor_station_in=table_number(v, "default_sensor_station_in", manifest, "vehicle"),
    )
    for k in ("weight_lb", "iyy_lbm_in2", "length_ft", "g0_ft_s2"):
        if getattr(vehicle, k) <= 0:
            raise PlantDataError(manifest, "vehicle", f"'{k}' must be positive, got {getattr(vehicle, k)}")

    act = t.get("actuator")
    if not isinstance(act, dict):
        raise PlantDataError(manifest, "actuator", "section [actuator] is missing")
    b19 = table_number(act, "b19", manifest, "actuator")
    if b19 == 0:
        raise PlantDataError(manifest, "actuator", "'b19' must be nonzero (the actuator's command gain, rad/s per rad)")
    a33 = _read_block(folder, _str(act, "a33", manifest, "actuator"), "A33", (3, 3))
    files.append(a33.path)

    ms_path = folder / _section_file(t, manifest, "mode_shapes")
    raw, header, _ = _read_csv(ms_path, "mode_shapes", (13, 1 + N_MODES))
    stations = raw[:, 0].copy()
    if np.any(np.diff(stations) <= 0):
        raise PlantDataError(ms_path, "mode_shapes", f"stations must increase strictly, got {stations.tolist()}")
    mode_shapes = Block("mode_shapes", raw[:, 1:].copy(), ms_path, header["source"])
    files.append(ms_path)

    fcs = t.get("flight_condition")
    if not isinstance(fcs, list) or not fcs:
        raise PlantDataError(manifest, "flight_condition", "no [[flight_condition]] tables")
    machs = []
    for fc in fcs:
        m = table_number(fc, "mach", manifest, "flight_condition")
        if m in machs:
            raise PlantDataError(manifest, "flight_condition", f"Mach {m:g} is listed twice")
        machs.append(m)

    sens_rel = _section_file(t, manifest, "sensitivities")
    sens = _read_sensitivities(folder, sens_rel, machs)
    files.append(folder / sens_rel)

    sched_rel = _section_file(t, manifest, "alpha0_schedule")
    schedule = _read_schedule(folder, sched_rel, machs)
    files.append(folder / sched_rel)

    conditions = {}
    for fc, m in zip(fcs, machs):
        sec = f"flight_condition Mach {m:g}"
        blocks = {}
        for key, name, shape in (("a21", "A21", (9, 9)), ("a22", "A22", (9, 9)), ("a23", "A23", (9, 3))):
            blocks[key] = _read_block(folder, _str(fc, key, manifest, sec), name, shape)
            files.append(blocks[key].path)
        _check_elastic_symmetry(blocks["a22"])
        for b in blocks.values():
            _check_source_mach(b, m)
        conditions[m] = FlightCondition(
            mach=m,
            altitude_ft=table_number(fc, "altitude_ft", manifest, sec),
            dynamic_pressure_psf=table_number(fc, "dynamic_pressure_psf", manifest, sec),
            velocity_ft_s=table_number(fc, "velocity_ft_s", manifest, sec),
            sensitivities=sens[m],
            **blocks,
        )
        for k in ("dynamic_pressure_psf", "velocity_ft_s"):
            if getattr(conditions[m], k) <= 0:
                raise PlantDataError(manifest, sec, f"'{k}' must be positive, got {getattr(conditions[m], k)}")

    h = hashlib.sha256()
    for p in files:
        h.update(p.name.encode())
        h.update(p.read_bytes())
    return PlantData(
        folder=folder,
        name=str(t.get("name", folder.name)),
        vehicle=vehicle,
        b19=b19,
        a33=a33,
        stations_in=stations,
        mode_shapes=mode_shapes,
        conditions=conditions,
        schedule=schedule,
        identity=h.hexdigest(),
        files=tuple(files),
    )
