"""The scenario's air sections: parsing and validation of ``[atmosphere]``, ``[aerodynamics]`` and
``[wind]``, and the rules that tie them to ``[vehicle]``, ``[launch]`` and ``[dispersion]``.

Pure functions of the TOML-like tables (as ``tomllib`` gives them) and the scenario's folder, which
return frozen specs holding NumPy arrays (read-only) and, for every file read, its path and SHA-256.

``[atmosphere]``: ``model`` = "glenn" (the default), "ussa1976" or "table"; ``density_scale``
(>= 0, default 1); with "table" the rows as inline arrays ``altitude_m``, ``density_kgpm3``,
``temperature_k`` or ``file`` = a CSV with those columns. ``[aerodynamics]``: ``mach``, ``cd`` or a
CSV ``file`` with those columns. ``[wind]``: ``altitude_m``, ``east_mps``, ``north_mps`` or a CSV
``file`` with those columns and optionally an integer ``member`` column, which makes it an
ensemble (inline, 2-D ``east_mps``/``north_mps`` arrays, one row per member, do the same).

Rules: at least two rows/nodes; arrays of equal length; every value a finite number; altitudes
and Mach numbers strictly increasing; wind altitudes and Mach numbers >= 0; density and
temperature > 0 (log-linear interpolation needs them positive); cd >= 0. In a CSV: a header line
naming exactly the section's columns (any order; ``#`` comment lines and blank lines skipped),
then one row per line. Ensemble members are numbered from 0 without gaps and must all have the
same altitudes, in the same (increasing) order; rows of different members may interleave.
Members with different altitudes are refused rather than resampled: resampling onto the union of
the altitudes would be exact for linear interpolation, but would multiply the node count (and so
the cost and the located breakpoints of every member) and make the wind-weighting nodes differ
from the rows the user gave; resample to common levels beforehand.

Errors raise ``rocketjax.scenario.ScenarioError`` with one line naming the ``[section] key`` (for
a CSV: the file and line).
"""

from __future__ import annotations

import csv
import difflib
import hashlib
import io
import math
import numbers
import os
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from rocketjax.scenario.errors import ScenarioError
from rocketjax.scenario.ranges import describe_value as _describe
from rocketjax.scenario.ranges import format_number as _fmt

__all__ = [
    "ATMOSPHERE_MODELS",
    "AtmosphereSpec",
    "AerodynamicsSpec",
    "WindSpec",
    "FileRecord",
    "SCALE_KEY_RANGES",
    "parse_atmosphere",
    "parse_aerodynamics",
    "parse_wind",
    "parse_air_sections",
    "base_dir_for",
    "check_vehicle_cd",
    "check_dispersion_keys",
    "default_dispersion",
    "wind_at_altitude",
    "liftoff_air_velocity_enu",
    "liftoff_problem",
    "liftoff_invalid",
    "check_liftoff",
]

ATMOSPHERE_MODELS = ("glenn", "ussa1976", "table")
ATMOSPHERE_COLUMNS = ("altitude_m", "density_kgpm3", "temperature_k")
AERODYNAMICS_COLUMNS = ("mach", "cd")
WIND_COLUMNS = ("altitude_m", "east_mps", "north_mps")
ATMOSPHERE_KEYS = ("model", "density_scale", "file") + ATMOSPHERE_COLUMNS
AERODYNAMICS_KEYS = ("file",) + AERODYNAMICS_COLUMNS
WIND_KEYS = ("file",) + WIND_COLUMNS

# Allowed values of the new dispersed keys (low, high; None = open), for sample validity.
SCALE_KEY_RANGES = {
    "density_scale": (0.0, None),
    "cd_scale": (0.0, None),
    "wind_scale": (0.0, None),
    "wind_direction_deg": (None, None),
}
LIFTOFF_MIN_AIR_SPEED_MPS = 1.0


def _error(source, detail):
    return ScenarioError(source, detail)


# --------------------------------------------------------------------------------------------
# Specs
# --------------------------------------------------------------------------------------------


def _frozen(a) -> np.ndarray | None:
    if a is None:
        return None
    a = np.array(a, dtype=np.float64)
    a.setflags(write=False)
    return a


def _same(a, b) -> bool:
    if a is None or b is None:
        return a is None and b is None
    return a.shape == b.shape and bool(np.array_equal(a, b))


def _key(a):
    return None if a is None else (a.shape, a.tobytes())


@dataclass(frozen=True)
class FileRecord:
    """A file read for a section: its resolved path and the SHA-256 of its bytes (hex)."""

    section: str
    path: str
    sha256: str


@dataclass(frozen=True, eq=False)
class AtmosphereSpec:
    """The ``[atmosphere]`` section.

    Attributes:
        model: "glenn", "ussa1976" or "table".
        density_scale: Multiplies the density of the model.
        altitude_m, density_kgpm3, temperature_k: (n,) rows of a "table" [m, kg/m^3, K], else None.
        files: The files read (not part of equality).
    """

    model: str = "glenn"
    density_scale: float = 1.0
    altitude_m: np.ndarray | None = None
    density_kgpm3: np.ndarray | None = None
    temperature_k: np.ndarray | None = None
    files: tuple[FileRecord, ...] = field(default=(), compare=False)

    def __post_init__(self):
        for name in ATMOSPHERE_COLUMNS:
            object.__setattr__(self, name, _frozen(getattr(self, name)))

    @property
    def n_rows(self) -> int:
        """Rows of the table (0 for the built-in models)."""
        return 0 if self.altitude_m is None else int(self.altitude_m.shape[0])

    def __eq__(self, other):
        if not isinstance(other, AtmosphereSpec):
            return NotImplemented
        return (self.model == other.model and self.density_scale == other.density_scale
                and all(_same(getattr(self, k), getattr(other, k)) for k in ATMOSPHERE_COLUMNS))

    def __hash__(self):
        return hash((self.model, self.density_scale)
                    + tuple(_key(getattr(self, k)) for k in ATMOSPHERE_COLUMNS))

    def to_dict(self) -> dict:
        """The section as a TOML-like dict with inline arrays (``parse_atmosphere`` reads it back
        to an equal spec)."""
        out: dict[str, Any] = {"model": self.model, "density_scale": self.density_scale}
        if self.model == "table":
            for k in ATMOSPHERE_COLUMNS:
                out[k] = getattr(self, k).tolist()
        return out


@dataclass(frozen=True, eq=False)
class AerodynamicsSpec:
    """The ``[aerodynamics]`` section: cd against Mach, linear between nodes, ends held.

    Attributes:
        mach: (n,) strictly increasing Mach numbers >= 0.
        cd: (n,) drag coefficients >= 0.
        files: The files read (not part of equality).
    """

    mach: np.ndarray
    cd: np.ndarray
    files: tuple[FileRecord, ...] = field(default=(), compare=False)

    def __post_init__(self):
        for name in AERODYNAMICS_COLUMNS:
            object.__setattr__(self, name, _frozen(getattr(self, name)))

    @property
    def n_nodes(self) -> int:
        return int(self.mach.shape[0])

    def __eq__(self, other):
        if not isinstance(other, AerodynamicsSpec):
            return NotImplemented
        return _same(self.mach, other.mach) and _same(self.cd, other.cd)

    def __hash__(self):
        return hash((_key(self.mach), _key(self.cd)))

    def to_dict(self) -> dict:
        return {"mach": self.mach.tolist(), "cd": self.cd.tolist()}


@dataclass(frozen=True, eq=False)
class WindSpec:
    """The ``[wind]`` section: one profile, or an ensemble of profiles on the same altitudes.

    Attributes:
        altitude_m: (n,) strictly increasing node altitudes >= 0 [m].
        east_mps, north_mps: (m, n) wind toward the east / north relative to the ground [m/s]; m = 1
            for a single profile, else one row per member (member k is row k).
        ensemble: True when given as an ensemble (a ``member`` column or 2-D arrays), even of one
            member.
        files: The files read (not part of equality).
    """

    altitude_m: np.ndarray
    east_mps: np.ndarray
    north_mps: np.ndarray
    ensemble: bool = False
    files: tuple[FileRecord, ...] = field(default=(), compare=False)

    def __post_init__(self):
        for name in WIND_COLUMNS:
            object.__setattr__(self, name, _frozen(getattr(self, name)))

    @property
    def n_nodes(self) -> int:
        return int(self.altitude_m.shape[0])

    @property
    def n_members(self) -> int:
        return int(self.east_mps.shape[0])

    def profile(self, member: int = 0) -> tuple[np.ndarray, np.ndarray]:
        """(east (n,), north (n,)) of one member [m/s]."""
        return self.east_mps[member], self.north_mps[member]

    def __eq__(self, other):
        if not isinstance(other, WindSpec):
            return NotImplemented
        return self.ensemble == other.ensemble and all(
            _same(getattr(self, k), getattr(other, k)) for k in WIND_COLUMNS)

    def __hash__(self):
        return hash((self.ensemble,) + tuple(_key(getattr(self, k)) for k in WIND_COLUMNS))

    def to_dict(self) -> dict:
        """Inline arrays: 1-D components for a profile, 2-D (one row per member) for an ensemble."""
        if self.ensemble:
            return {"altitude_m": self.altitude_m.tolist(), "east_mps": self.east_mps.tolist(),
                    "north_mps": self.north_mps.tolist()}
        return {"altitude_m": self.altitude_m.tolist(), "east_mps": self.east_mps[0].tolist(),
                "north_mps": self.north_mps[0].tolist()}


# --------------------------------------------------------------------------------------------
# Small helpers (messages as scenario.py writes them)
# --------------------------------------------------------------------------------------------


def _suggest(name: str, candidates) -> str:
    candidates = list(candidates)
    by_lower = {c.lower(): c for c in candidates}
    close = difflib.get_close_matches(str(name).lower(), list(by_lower), n=1, cutoff=0.6)
    return f" (did you mean {by_lower[close[0]]}?)" if close else ""


def _is_number(value: Any) -> bool:
    return isinstance(value, numbers.Real) and not isinstance(value, (bool, np.bool_))


def _check_table(source, section, table, allowed):
    if not isinstance(table, Mapping):
        raise _error(source, f"[{section}] must be a table, got {_describe(table)}")
    for key in table:
        if key not in allowed:
            raise _error(source, f"unknown key [{section}] {key}{_suggest(key, allowed)}")


def _scalar(source, where, value, low=None, low_closed=True) -> float:
    if not _is_number(value):
        raise _error(source, f"{where} must be a number, got {_describe(value)}")
    x = float(value)
    if not math.isfinite(x):
        raise _error(source, f"{where} must be finite, got {_fmt(x)}")
    if low is not None and (x < low or (x == low and not low_closed)):
        raise _error(source, f"{where} = {_fmt(value)} must be {'>=' if low_closed else '>'} "
                             f"{_fmt(low)}")
    return x


def base_dir_for(source: str | os.PathLike | None) -> Path:
    """The folder that relative ``file`` paths of a scenario resolve against: the scenario file's
    folder, or the current directory for a scenario that is no file (``"<dict>"``, ``None``)."""
    if source is None or str(source).startswith("<"):
        return Path.cwd()
    return Path(os.fspath(source)).parent


# --------------------------------------------------------------------------------------------
# Columns: inline arrays and CSV files, with the location of every value for messages
# --------------------------------------------------------------------------------------------


class _Columns:
    """Named float columns with where each value came from (inline index or CSV line)."""

    def __init__(self, section, source, data, lines=None, members=None, suffix=""):
        self.section = section
        self.source = source  # the scenario file, or the CSV file
        self.data = data  # {name: list[float]}
        self.lines = lines  # CSV line number of each row, or None inline
        self.members = members  # member of each row (CSV ensemble), or None
        self.suffix = suffix  # appended to CSV messages: " ([wind] file)"

    def where(self, name, i) -> str:
        if self.lines is None:
            return f"[{self.section}] {name}[{i}]"
        return f"line {self.lines[i]}: {name}"

    def fail(self, detail):
        return _error(self.source, detail + self.suffix)

    def finite(self):
        for name, vals in self.data.items():
            for i, x in enumerate(vals):
                if not math.isfinite(x):
                    raise self.fail(f"{self.where(name, i)} must be finite, got {_fmt(x)}")

    def at_least(self, name, low, closed, why=""):
        for i, x in enumerate(self.data[name]):
            if x < low or (x == low and not closed):
                raise self.fail(f"{self.where(name, i)} = {_fmt(x)} must be "
                                f"{'>=' if closed else '>'} {_fmt(low)}{why}")

    def increasing(self, name, rows=None):
        """Strictly increasing over ``rows`` (indices; default all)."""
        vals = self.data[name]
        rows = range(len(vals)) if rows is None else rows
        prev = None
        for i in rows:
            if prev is not None and not vals[i] > vals[prev]:
                if self.lines is None:
                    raise self.fail(f"[{self.section}] {name} must be strictly increasing: "
                                    f"{name}[{i}] = {_fmt(vals[i])} follows {name}[{prev}] = "
                                    f"{_fmt(vals[prev])}")
                raise self.fail(f"line {self.lines[i]}: {name} = {_fmt(vals[i])} must be greater "
                                f"than {_fmt(vals[prev])} on line {self.lines[prev]} (strictly "
                                "increasing)")
            prev = i


def _inline(source, section, table, names, min_rows, what) -> _Columns:
    """Inline 1-D arrays ``names`` of ``table`` (all present), equal lengths, >= min_rows."""
    data = {}
    for name in names:
        value = table[name]
        if not isinstance(value, (list, tuple)):
            raise _error(source, f"[{section}] {name} must be an array of numbers, got "
                                 f"{_describe(value)}")
        for i, x in enumerate(value):
            if not _is_number(x):
                raise _error(source, f"[{section}] {name}[{i}] must be a number, got "
                                     f"{_describe(x)}")
        data[name] = [float(x) for x in value]
    lengths = [len(data[n]) for n in names]
    if len(set(lengths)) > 1:
        listed = ", ".join(f"{n} has {k}" for n, k in zip(names, lengths))
        raise _error(source, f"[{section}] {', '.join(names)} must have equal lengths ({listed})")
    if lengths[0] < min_rows:
        raise _error(source, f"[{section}] {names[0]} needs at least {min_rows} {what}, got "
                             f"{lengths[0]}")
    return _Columns(section, source, data)


def _resolve(source, section, value, base_dir) -> Path:
    if not isinstance(value, str) or not value.strip():
        raise _error(source, f"[{section}] file must be a file name (a string), got "
                             f"{_describe(value)}")
    p = Path(value).expanduser()
    if not p.is_absolute():
        p = Path(base_dir if base_dir is not None else base_dir_for(source)) / p
    return p


def _read_csv(source, section, file_value, base_dir, columns, optional=()):
    """Read a CSV for ``section``: (_Columns, optional-column raw strings, FileRecord)."""
    path = _resolve(source, section, file_value, base_dir)
    try:
        raw = path.read_bytes()
    except FileNotFoundError:
        raise _error(source, f'[{section}] file = "{file_value}": no such file ({path})') from None
    except IsADirectoryError:
        raise _error(source,
                     f'[{section}] file = "{file_value}": is a directory ({path})') from None
    except OSError as exc:
        raise _error(source, f'[{section}] file = "{file_value}": cannot read ({path}): '
                             f"{exc.strerror or exc}") from None
    record = FileRecord(section, str(path), hashlib.sha256(raw).hexdigest())
    csv_source = str(path)
    suffix = f" ([{section}] file)"
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise _error(csv_source, f"not UTF-8 text (byte {exc.start}){suffix}") from None
    header, header_line, rows, lines = None, 0, [], []
    for lineno, fields in _csv_lines(text):
        if header is None:
            header, header_line = [f.strip() for f in fields], lineno
            continue
        if len(fields) != len(header):
            raise _error(csv_source, f"line {lineno}: {len(fields)} fields, the header on line "
                                     f"{header_line} has {len(header)}{suffix}")
        rows.append([f.strip() for f in fields])
        lines.append(lineno)
    expected = ",".join(columns)
    if header is None:
        raise _error(csv_source, f"no header line (expected {expected}){suffix}")
    allowed = tuple(columns) + tuple(optional)
    seen = set()
    for name in header:
        if name not in allowed:
            hint = _suggest(name, allowed) if name else ""
            shown = f'"{name}"' if name else "an empty name"
            raise _error(csv_source, f"line {header_line}: unknown column {shown}{hint} "
                                     f"(expected {expected}){suffix}")
        if name in seen:
            raise _error(csv_source, f"line {header_line}: column {name} appears twice{suffix}")
        seen.add(name)
    missing = [c for c in columns if c not in seen]
    if missing:
        plural = "s" if len(missing) > 1 else ""
        raise _error(csv_source, f"line {header_line}: missing column{plural}"
                                 f" {', '.join(missing)} (expected {expected}){suffix}")
    data = {c: [] for c in columns}
    extra = {c: [] for c in optional if c in seen}
    for fields, lineno in zip(rows, lines):
        for name, text_value in zip(header, fields):
            if name in extra:
                extra[name].append(text_value)
                continue
            try:
                x = float(text_value)
            except ValueError:
                shown = f'"{text_value}"' if text_value else "empty"
                raise _error(csv_source, f"line {lineno}: {name} = {shown} is not a number"
                                         f"{suffix}") from None
            data[name].append(x)
    return _Columns(section, csv_source, data, lines, suffix=suffix), extra, record


def _csv_lines(text):
    """(line number, fields) of each non-blank, non-comment line."""
    for lineno, line in enumerate(io.StringIO(text), start=1):
        stripped = line.strip()
        if not stripped or stripped.startswith("#"):
            continue
        yield lineno, next(csv.reader([line]))


def _min_rows(cols: _Columns, min_rows, what):
    n = len(next(iter(cols.data.values())))
    if n < min_rows:
        raise cols.fail(f"needs at least {min_rows} {what}, got {n}")


# --------------------------------------------------------------------------------------------
# The sections
# --------------------------------------------------------------------------------------------


def parse_atmosphere(source: str, table: Mapping | None,
                     base_dir: str | os.PathLike | None = None) -> AtmosphereSpec:
    """Validate ``[atmosphere]`` (None: the section is absent, the default "glenn" model).

    Args:
        source: The scenario's name for messages (its path, ``"<dict>"``, ...).
        table: The section as ``tomllib`` gives it, or None.
        base_dir: Folder for a relative ``file``; default :func:`base_dir_for` (source).

    Returns:
        AtmosphereSpec.

    Raises:
        ScenarioError: Any invalid content (one line naming the key, or the file and line).
    """
    if table is None:
        return AtmosphereSpec()
    _check_table(source, "atmosphere", table, ATMOSPHERE_KEYS)
    model = table.get("model", "glenn")
    if not isinstance(model, str):
        raise _error(source, f"[atmosphere] model must be a string, one of "
                             f"{', '.join(ATMOSPHERE_MODELS)}; got {_describe(model)}")
    if model not in ATMOSPHERE_MODELS:
        raise _error(source, f'[atmosphere] model = "{model}" is not a model (one of '
                             f"{', '.join(ATMOSPHERE_MODELS)}){_suggest(model, ATMOSPHERE_MODELS)}")
    scale = _scalar(source, "[atmosphere] density_scale", table.get("density_scale", 1.0), 0.0)
    given = [k for k in ("file",) + ATMOSPHERE_COLUMNS if k in table]
    if model != "table":
        if given:
            raise _error(source, f'[atmosphere] {given[0]} is only for model = "table" (model is '
                                 f'"{model}")')
        return AtmosphereSpec(model=model, density_scale=scale)
    files = ()
    if "file" in table:
        if len(given) > 1:
            raise _error(source, f"[atmosphere] give the rows either in file or as "
                                 f"{'/'.join(ATMOSPHERE_COLUMNS)}, not both ({given[1]} is given "
                                 "with file)")
        cols, _, record = _read_csv(source, "atmosphere", table["file"], base_dir,
                                    ATMOSPHERE_COLUMNS)
        _min_rows(cols, 2, "rows")
        files = (record,)
    else:
        missing = [k for k in ATMOSPHERE_COLUMNS if k not in table]
        if missing:
            raise _error(source, f'[atmosphere] model = "table" needs file or '
                                 f"{', '.join(ATMOSPHERE_COLUMNS)} (missing {', '.join(missing)})")
        cols = _inline(source, "atmosphere", table, ATMOSPHERE_COLUMNS, 2, "rows")
    cols.finite()
    cols.increasing("altitude_m")
    cols.at_least("density_kgpm3", 0.0, False)
    cols.at_least("temperature_k", 0.0, False)
    return AtmosphereSpec(model="table", density_scale=scale, files=files,
                          **{k: cols.data[k] for k in ATMOSPHERE_COLUMNS})


def parse_aerodynamics(source: str, table: Mapping | None,
                       base_dir: str | os.PathLike | None = None) -> AerodynamicsSpec | None:
    """Validate ``[aerodynamics]`` (None when the section is absent).

    See :func:`parse_atmosphere`."""
    if table is None:
        return None
    _check_table(source, "aerodynamics", table, AERODYNAMICS_KEYS)
    files = ()
    if "file" in table:
        other = [k for k in AERODYNAMICS_COLUMNS if k in table]
        if other:
            raise _error(source, f"[aerodynamics] give the table either in file or as mach/cd, "
                                 f"not both ({other[0]} is given with file)")
        cols, _, record = _read_csv(source, "aerodynamics", table["file"], base_dir,
                                    AERODYNAMICS_COLUMNS)
        _min_rows(cols, 2, "rows")
        files = (record,)
    else:
        missing = [k for k in AERODYNAMICS_COLUMNS if k not in table]
        if missing:
            raise _error(source, f"[aerodynamics] needs file or mach and cd (missing "
                                 f"{', '.join(missing)})")
        cols = _inline(source, "aerodynamics", table, AERODYNAMICS_COLUMNS, 2, "nodes")
    cols.finite()
    cols.at_least("mach", 0.0, True)
    cols.increasing("mach")
    cols.at_least("cd", 0.0, True)
    return AerodynamicsSpec(mach=cols.data["mach"], cd=cols.data["cd"], files=files)


def parse_wind(source: str, table: Mapping | None,
               base_dir: str | os.PathLike | None = None) -> WindSpec | None:
    """Validate ``[wind]`` (None when the section is absent). See :func:`parse_atmosphere`."""
    if table is None:
        return None
    _check_table(source, "wind", table, WIND_KEYS)
    if "file" in table:
        other = [k for k in WIND_COLUMNS if k in table]
        if other:
            raise _error(source, f"[wind] give the profile either in file or as "
                                 f"{'/'.join(WIND_COLUMNS)}, not both ({other[0]} is given with "
                                 "file)")
        return _wind_csv(source, table["file"], base_dir)
    missing = [k for k in WIND_COLUMNS if k not in table]
    if missing:
        raise _error(source, f"[wind] needs file or {', '.join(WIND_COLUMNS)} (missing "
                             f"{', '.join(missing)})")
    east = table["east_mps"]
    if isinstance(east, (list, tuple)) and east and all(isinstance(r, (list, tuple)) for r in east):
        return _wind_inline_ensemble(source, table)
    cols = _inline(source, "wind", table, WIND_COLUMNS, 2, "nodes")
    cols.finite()
    cols.at_least("altitude_m", 0.0, True)
    cols.increasing("altitude_m")
    return WindSpec(altitude_m=cols.data["altitude_m"], east_mps=[cols.data["east_mps"]],
                    north_mps=[cols.data["north_mps"]], ensemble=False)


def _wind_inline_ensemble(source, table) -> WindSpec:
    """Inline ensemble: 2-D east_mps/north_mps, one row per member, on altitude_m."""
    alt = _inline(source, "wind", {"altitude_m": table["altitude_m"]}, ("altitude_m",), 2, "nodes")
    alt.finite()
    alt.at_least("altitude_m", 0.0, True)
    alt.increasing("altitude_m")
    n = len(alt.data["altitude_m"])
    comps = {}
    for name in ("east_mps", "north_mps"):
        rows = table[name]
        if not isinstance(rows, (list, tuple)) or not all(isinstance(r, (list, tuple))
                                                          for r in rows):
            raise _error(source, f"[wind] {name} must be an array of per-member arrays like "
                                 f"east_mps, got {_describe(rows)}")
        out = []
        for k, row in enumerate(rows):
            if len(row) != n:
                raise _error(source, f"[wind] {name}[{k}] (member {k}) has {len(row)} values, "
                                     f"altitude_m has {n}")
            vals = []
            for i, x in enumerate(row):
                if not _is_number(x):
                    raise _error(source, f"[wind] {name}[{k}][{i}] must be a number, got "
                                         f"{_describe(x)}")
                if not math.isfinite(float(x)):
                    raise _error(source, f"[wind] {name}[{k}][{i}] must be finite, got "
                                         f"{_fmt(float(x))}")
                vals.append(float(x))
            out.append(vals)
        comps[name] = out
    if len(comps["east_mps"]) != len(comps["north_mps"]):
        raise _error(source, f"[wind] east_mps has {len(comps['east_mps'])} members, north_mps "
                             f"has {len(comps['north_mps'])}")
    return WindSpec(altitude_m=alt.data["altitude_m"], east_mps=comps["east_mps"],
                    north_mps=comps["north_mps"], ensemble=True)


def _wind_csv(source, file_value, base_dir) -> WindSpec:
    cols, extra, record = _read_csv(source, "wind", file_value, base_dir, WIND_COLUMNS,
                                    optional=("member",))
    cols.finite()
    cols.at_least("altitude_m", 0.0, True)
    if "member" not in extra:
        _min_rows(cols, 2, "rows")
        cols.increasing("altitude_m")
        return WindSpec(altitude_m=cols.data["altitude_m"], east_mps=[cols.data["east_mps"]],
                        north_mps=[cols.data["north_mps"]], ensemble=False, files=(record,))
    members = []
    for i, text_value in enumerate(extra["member"]):
        try:
            k = int(text_value)
        except ValueError:
            shown = f'"{text_value}"' if text_value else "empty"
            raise cols.fail(f"line {cols.lines[i]}: member = {shown} must be an integer "
                            "(0, 1, ...)") from None
        if k < 0:
            raise cols.fail(f"line {cols.lines[i]}: member = {k} must be >= 0")
        members.append(k)
    if not members:
        raise cols.fail("needs at least 2 rows, got 0")
    rows_of: dict[int, list[int]] = {}
    for i, k in enumerate(members):
        rows_of.setdefault(k, []).append(i)
    n_members = max(rows_of) + 1
    absent = [k for k in range(n_members) if k not in rows_of]
    if absent:
        raise cols.fail(f"members must be numbered 0..{n_members - 1} without gaps: member "
                        f"{absent[0]} has no rows")
    for k in range(n_members):
        cols.increasing("altitude_m", rows_of[k])
    base = rows_of[0]
    if len(base) < 2:
        raise cols.fail(f"member 0 needs at least 2 rows, got {len(base)}")
    alt = cols.data["altitude_m"]
    for k in range(1, n_members):
        rows = rows_of[k]
        if len(rows) != len(base):
            raise cols.fail(f"member {k} has {len(rows)} rows, member 0 has {len(base)}: every "
                            "member must have the same altitudes")
        for i, i0 in zip(rows, base):
            if alt[i] != alt[i0]:
                raise cols.fail(f"line {cols.lines[i]}: member {k} altitude_m = {_fmt(alt[i])} "
                                f"differs from member 0's {_fmt(alt[i0])} (line {cols.lines[i0]}):"
                                " every member must have the same altitudes")
    east = [[cols.data["east_mps"][i] for i in rows_of[k]] for k in range(n_members)]
    north = [[cols.data["north_mps"][i] for i in rows_of[k]] for k in range(n_members)]
    return WindSpec(altitude_m=[alt[i] for i in base], east_mps=east, north_mps=north,
                    ensemble=True, files=(record,))


def parse_air_sections(source: str, data: Mapping, base_dir: str | os.PathLike | None = None):
    """(AtmosphereSpec, AerodynamicsSpec | None, WindSpec | None) from a whole scenario dict."""
    return (parse_atmosphere(source, data.get("atmosphere"), base_dir),
            parse_aerodynamics(source, data.get("aerodynamics"), base_dir),
            parse_wind(source, data.get("wind"), base_dir))


# --------------------------------------------------------------------------------------------
# Rules across sections
# --------------------------------------------------------------------------------------------


def check_vehicle_cd(source: str, vehicle_table: Mapping, aerodynamics: AerodynamicsSpec | None):
    """Refuse ``cd`` in both ``[vehicle]`` and ``[aerodynamics]``."""
    if aerodynamics is not None and "cd" in vehicle_table:
        raise _error(source, "[vehicle] cd and [aerodynamics] both give the drag coefficient: "
                             "remove [vehicle] cd ([aerodynamics] replaces it)")


def check_dispersion_keys(source: str, dispersion_table: Mapping,
                          aerodynamics: AerodynamicsSpec | None, wind: WindSpec | None):
    """The ``[dispersion]`` rules that depend on the air sections.

    A ``cd`` dispersion with ``[aerodynamics]`` (disperse ``cd_scale``); ``wind_member`` other
    than "uniform", or without a ``[wind]`` ensemble; ``wind_scale`` or ``wind_direction_deg``
    without ``[wind]``.
    """
    if aerodynamics is not None and "cd" in dispersion_table:
        raise _error(source, "[dispersion] cd cannot be dispersed with [aerodynamics] (disperse "
                             "cd_scale, which multiplies the whole cd table)")
    if "wind_member" in dispersion_table:
        value = dispersion_table["wind_member"]
        if value != "uniform" or not isinstance(value, str):
            raise _error(source, f'[dispersion] wind_member must be "uniform", got '
                                 f"{_describe(value)}")
        if wind is None:
            raise _error(source, "[dispersion] wind_member needs a [wind] ensemble (a member "
                                 "column), and there is no [wind] section")
        if not wind.ensemble:
            raise _error(source, "[dispersion] wind_member needs a [wind] ensemble (a member "
                                 "column), and [wind] is a single profile")
    for key in ("wind_scale", "wind_direction_deg"):
        if key in dispersion_table and wind is None:
            raise _error(source, f"[dispersion] {key} needs a [wind] section")


def default_dispersion(aerodynamics: AerodynamicsSpec | None) -> dict:
    """The dispersion taken when ``[dispersion]`` is absent: with ``[aerodynamics]``, ``cd_scale``
    = 0.01 instead of ``cd``."""
    from rocketjax.scenario.ranges import DEFAULT_DISPERSION

    out = dict(DEFAULT_DISPERSION)
    if aerodynamics is not None:
        out.pop("cd", None)
        out["cd_scale"] = 0.01
    return out


# --------------------------------------------------------------------------------------------
# Host-side wind at the launch site and the lift-off rule
# --------------------------------------------------------------------------------------------


def wind_at_altitude(wind: WindSpec, alt_m, member=0, scale=1.0, direction_deg=0.0):
    """(east, north) wind [m/s] of ``member`` at ``alt_m`` [m] (NumPy; arrays broadcast), scaled
    and turned clockwise by ``direction_deg`` as the flight sees it."""
    alt_m = np.asarray(alt_m, dtype=np.float64)
    member = np.asarray(member)
    e = np.vectorize(lambda a, k: np.interp(a, wind.altitude_m, wind.east_mps[k]))(alt_m, member)
    n = np.vectorize(lambda a, k: np.interp(a, wind.altitude_m, wind.north_mps[k]))(alt_m, member)
    th = np.radians(direction_deg)
    c, s = np.cos(th), np.sin(th)
    return scale * (e * c + n * s), scale * (n * c - e * s)


def liftoff_air_velocity_enu(speed_mps, azimuth_deg, elevation_deg, wind_east_mps,
                             wind_north_mps):
    """(east, north, up) of the launch velocity relative to the air [m/s] (NumPy, broadcasts):
    the ground-relative launch velocity minus the (horizontal) wind."""
    az, el = np.radians(azimuth_deg), np.radians(elevation_deg)
    speed = np.asarray(speed_mps, dtype=np.float64)
    return (speed * np.cos(el) * np.sin(az) - wind_east_mps,
            speed * np.cos(el) * np.cos(az) - wind_north_mps,
            speed * np.sin(el))


def liftoff_invalid(speed_mps, azimuth_deg, elevation_deg, wind_east_mps, wind_north_mps):
    """True where the air-relative launch velocity is under 1 m/s or points below the horizontal
    (NumPy bool array; NaN inputs count as invalid)."""
    e, n, u = liftoff_air_velocity_enu(speed_mps, azimuth_deg, elevation_deg, wind_east_mps,
                                       wind_north_mps)
    with np.errstate(invalid="ignore"):
        ok = (np.sqrt(e * e + n * n + u * u) >= LIFTOFF_MIN_AIR_SPEED_MPS) & (u >= 0.0)
    return ~ok


def liftoff_problem(speed_mps, azimuth_deg, elevation_deg, wind_east_mps,
                    wind_north_mps) -> str | None:
    """Why a launch breaks the lift-off rule (a message fragment), or None when it does not."""
    e, n, u = (float(v) for v in liftoff_air_velocity_enu(
        speed_mps, azimuth_deg, elevation_deg, wind_east_mps, wind_north_mps))
    air_speed = math.sqrt(e * e + n * n + u * u)
    if air_speed < LIFTOFF_MIN_AIR_SPEED_MPS:
        return (f"the launch velocity relative to the air is {air_speed:.3g} m/s, under "
                f"{_fmt(LIFTOFF_MIN_AIR_SPEED_MPS)} m/s")
    if u < 0.0:
        return "the launch velocity relative to the air points below the horizontal"
    return None


def check_liftoff(source: str, launch: Mapping, wind: WindSpec | None, member: int = 0,
                  scale: float = 1.0, direction_deg: float = 0.0):
    """Refuse a launch (``[launch]`` speed_mps, azimuth_deg, elevation_deg, altitude_m, floats)
    whose velocity relative to the wind at the launch altitude is under 1 m/s or below the
    horizontal. Without ``[wind]`` the air is still and only the speed counts."""
    we, wn = (0.0, 0.0) if wind is None else (
        float(v) for v in wind_at_altitude(wind, launch["altitude_m"], member, scale,
                                           direction_deg))
    why = liftoff_problem(launch["speed_mps"], launch["azimuth_deg"], launch["elevation_deg"],
                          we, wn)
    if why is not None:
        raise _error(source, f"[launch] speed_mps = {_fmt(launch['speed_mps'])}, azimuth_deg = "
                             f"{_fmt(launch['azimuth_deg'])}, elevation_deg = "
                             f"{_fmt(launch['elevation_deg'])} with the [wind] at the launch "
                             f"(east {we:.3g}, north {wn:.3g} m/s): {why}")
