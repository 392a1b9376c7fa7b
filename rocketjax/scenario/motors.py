"""Solid-motor thrust-curve files: RASP ``.eng`` and RockSim ``.rse``.

RASP ``.eng`` (the format of thrustcurve.org and OpenRocket): ``;`` comment lines, then per motor
a header line of seven fields ``name diameter_mm length_mm delays propellant_kg total_kg
manufacturer`` followed by ``time_s thrust_n`` pairs, the last with thrust 0; the curve starts at
an implied (0, 0) point. Only the first motor of a file is read. RockSim ``.rse`` (XML):
``<engine code=... mfg=... propWt=... initWt=...>`` (masses in grams) holding ``<eng-data t=...
f=...>`` points. Every error raises :class:`MotorFileError`, one line naming the file and line.
"""

from __future__ import annotations

import hashlib
import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from xml.parsers import expat

import numpy as np

__all__ = ["MotorFileError", "Motor", "read_motor", "parse_eng", "parse_rse"]


class MotorFileError(ValueError):
    """A malformed motor file: ``str(err)`` is one line, ``path: line N: what``."""


@dataclass(frozen=True, eq=False)
class Motor:
    """One motor of a file.

    Attributes:
        name: The motor's designation (e.g. ``"J350W"``).
        manufacturer: As the file gives it.
        time_s, thrust_n: (n,) the curve from ignition, the implied (0, 0) point included; times
            strictly increasing from 0, thrust >= 0, the last thrust 0 [s, N].
        propellant_mass_kg: The file's propellant mass [kg].
        total_mass_kg: The file's loaded motor mass [kg].
        path: The file read; sha256: the SHA-256 of its bytes.
    """

    name: str
    manufacturer: str
    time_s: np.ndarray
    thrust_n: np.ndarray
    propellant_mass_kg: float
    total_mass_kg: float
    path: str = ""
    sha256: str = field(default="", compare=False)

    @property
    def case_mass_kg(self) -> float:
        """The implied empty case: loaded minus propellant mass [kg]."""
        return self.total_mass_kg - self.propellant_mass_kg

    @property
    def total_impulse_ns(self) -> float:
        """The curve's impulse (trapezoids: exact for the piecewise-linear curve) [N s]."""
        t, f = self.time_s, self.thrust_n
        return float(np.sum(0.5 * (f[1:] + f[:-1]) * (t[1:] - t[:-1])))

    @property
    def burn_time_s(self) -> float:
        return float(self.time_s[-1])


def _fail(path, line, detail):
    where = f"{path}: line {line}: " if line else f"{path}: "
    return MotorFileError(" ".join((where + detail).split()))


def _num(path, line, text, what):
    try:
        x = float(text)
    except ValueError:
        raise _fail(path, line, f'{what} = "{text}" is not a number') from None
    if not math.isfinite(x):
        raise _fail(path, line, f"{what} must be finite, got {text}")
    return x


def _check_curve(path, times, thrusts, lines, implied_zero):
    """Validate the points (after the implied (0, 0)); returns (time, thrust) arrays."""
    if not times:
        raise _fail(path, lines[0] if lines else 0, "the motor has no thrust points")
    prev_t, prev_line = (0.0, None) if implied_zero else (None, None)
    for t, f, ln in zip(times, thrusts, lines):
        if t < 0.0:
            raise _fail(path, ln, f"time = {t:g} s must be >= 0")
        if f < 0.0:
            raise _fail(path, ln, f"thrust = {f:g} N must be >= 0")
        if prev_t is not None and not t > prev_t:
            after = f"the point on line {prev_line}" if prev_line else "the implied (0, 0) point"
            raise _fail(path, ln, f"time = {t:g} s must be greater than {prev_t:g} s of {after} "
                                  "(strictly increasing)")
        prev_t, prev_line = t, ln
    if thrusts[-1] > 0.0:
        raise _fail(path, lines[-1], f"the last point's thrust = {thrusts[-1]:g} N must be 0 "
                                     "(the end of the burn)")
    t = np.array(([0.0] if implied_zero else []) + list(times), np.float64)
    f = np.array(([0.0] if implied_zero else []) + list(thrusts), np.float64)
    if len(t) < 2:
        raise _fail(path, lines[-1], "the curve needs at least 2 points")
    impulse = float(np.sum(0.5 * (f[1:] + f[:-1]) * np.diff(t)))
    if not impulse > 0.0:
        raise _fail(path, lines[-1], "the curve has no impulse (every thrust is 0)")
    return t, f


def parse_eng(text: str, path: str = "<eng>") -> Motor:
    """The first motor of a RASP ``.eng`` text (see the module docstring)."""
    header = None
    times, thrusts, lines = [], [], []
    header_line = 0
    for lineno, raw in enumerate(text.splitlines(), start=1):
        line = raw.split(";", 1)[0].strip()
        if not line:
            continue
        fields = line.split()
        if header is None:
            if len(fields) < 7:
                raise _fail(path, lineno, f"the header needs 7 fields (name diameter_mm length_mm "
                                          f"delays propellant_kg total_kg manufacturer), got "
                                          f"{len(fields)}")
            header, header_line = fields, lineno
            continue
        # a new header (a second motor) ends the first: its first field is not a number
        try:
            float(fields[0])
        except ValueError:
            if times:
                break
            raise _fail(path, lineno,
                        f'"{fields[0]}" is not a time (expected "time_s thrust_n")') from None
        if len(fields) != 2:
            raise _fail(path, lineno, f"a point needs 2 fields (time_s thrust_n), got "
                                      f"{len(fields)}")
        times.append(_num(path, lineno, fields[0], "time"))
        thrusts.append(_num(path, lineno, fields[1], "thrust"))
        lines.append(lineno)
    if header is None:
        raise _fail(path, 0, "no motor in the file (no header line)")
    prop = _num(path, header_line, header[4], "propellant mass (5th header field)")
    total = _num(path, header_line, header[5], "total mass (6th header field)")
    for x, what in ((prop, "propellant mass"), (total, "total mass")):
        if not x > 0.0:
            raise _fail(path, header_line, f"{what} = {x:g} kg must be > 0")
    if not prop <= total:
        raise _fail(path, header_line, f"propellant mass {prop:g} kg exceeds the total mass "
                                       f"{total:g} kg")
    for k, what in ((1, "diameter"), (2, "length")):
        _num(path, header_line, header[k], what)
    if not times:
        raise _fail(path, header_line, "the motor has no thrust points")
    implied = times[0] > 0.0
    t, f = _check_curve(path, times, thrusts, lines, implied)
    return Motor(name=header[0], manufacturer=" ".join(header[6:]), time_s=t, thrust_n=f,
                 propellant_mass_kg=prop, total_mass_kg=total, path=path)


def parse_rse(text: str, path: str = "<rse>") -> Motor:
    """The first ``<engine>`` of a RockSim ``.rse`` XML text (masses in grams)."""
    engines: list[tuple[dict, int]] = []
    points: list[tuple[dict, int]] = []
    state = {"in_first": False, "done": False}
    parser = expat.ParserCreate()

    def start(name, attrs):
        ln = parser.CurrentLineNumber
        low = name.lower()
        if low == "engine" and not state["done"]:
            engines.append((attrs, ln))
            state["in_first"] = True
        elif low == "eng-data" and state["in_first"]:
            points.append((attrs, ln))

    def end(name):
        if name.lower() == "engine" and state["in_first"]:
            state["in_first"], state["done"] = False, True

    parser.StartElementHandler = start
    parser.EndElementHandler = end
    try:
        parser.Parse(text, True)
    except expat.ExpatError as exc:
        raise _fail(path, exc.lineno, f"malformed XML: {expat.ErrorString(exc.code)}") from None
    if not engines:
        raise _fail(path, 0, "no <engine> element")
    attrs, ln = engines[0]

    def attr(name, what):
        for k, v in attrs.items():
            if k.lower() == name.lower():
                return _num(path, ln, v, what)
        raise _fail(path, ln, f"<engine> has no {name} attribute ({what})")

    prop = attr("propWt", "propellant mass [g]") / 1e3
    total = attr("initWt", "loaded mass [g]") / 1e3
    for x, what in ((prop, "propWt"), (total, "initWt")):
        if not x > 0.0:
            raise _fail(path, ln, f"{what} = {x * 1e3:g} g must be > 0")
    if not prop <= total:
        raise _fail(path, ln, f"propWt {prop * 1e3:g} g exceeds initWt {total * 1e3:g} g")
    times, thrusts, lines = [], [], []
    for a, pln in points:
        low = {k.lower(): v for k, v in a.items()}
        if "t" not in low or "f" not in low:
            raise _fail(path, pln, "<eng-data> needs attributes t and f")
        times.append(_num(path, pln, low["t"], "t"))
        thrusts.append(_num(path, pln, low["f"], "f"))
        lines.append(pln)
    if not times:
        raise _fail(path, ln, "the motor has no thrust points (<eng-data>)")
    t, f = _check_curve(path, times, thrusts, lines, times[0] > 0.0)
    name = next((v for k, v in attrs.items() if k.lower() == "code"), "")
    mfg = next((v for k, v in attrs.items() if k.lower() == "mfg"), "")
    return Motor(name=name, manufacturer=mfg, time_s=t, thrust_n=f, propellant_mass_kg=prop,
                 total_mass_kg=total, path=path)


def read_motor(path: str | os.PathLike) -> Motor:
    """Read a ``.eng`` or ``.rse`` file (by its suffix; anything else is read as ``.eng``).

    Raises:
        MotorFileError: A missing, unreadable or malformed file (one line, file and line).
    """
    p = Path(path)
    try:
        raw = p.read_bytes()
    except FileNotFoundError:
        raise MotorFileError(f"{p}: no such file") from None
    except IsADirectoryError:
        raise MotorFileError(f"{p}: is a directory, not a motor file") from None
    except OSError as exc:
        raise MotorFileError(f"{p}: cannot read: {exc.strerror or exc}") from None
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError:
        text = raw.decode("latin-1")
    parse = parse_rse if p.suffix.lower() == ".rse" else parse_eng
    motor = parse(text, str(p))
    return Motor(**{**motor.__dict__, "sha256": hashlib.sha256(raw).hexdigest()})
