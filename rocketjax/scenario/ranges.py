"""The inputs of a run as types: numeric ranges, the solver keys, and the dispersion model.

Shared by the scenario parser (``rocketjax.scenario``), which builds them from a file, and the
Monte Carlo sampler (``rocketjax.dispersion``), which draws from them. The keys and their ranges
are listed in docs/scenario.md.
"""

from __future__ import annotations

import datetime
import math
import numbers
from collections.abc import Mapping
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any

import numpy as np

from rocketjax.core.params import SolverConfig

__all__ = [
    "NumericRange",
    "NUMERIC_RANGES",
    "SCALE_RANGES",
    "DISPERSION_RANGES",
    "SIGMA_MAX",
    "SIGMA_AT_MOST_NOMINAL",
    "sigma_limit",
    "SOLVER_RANGES",
    "DEFAULT_DISPERSION",
    "DispersionEntry",
    "DispersionSpec",
    "format_number",
    "describe_value",
]


def format_number(x: Any) -> str:
    """A number as the user would write it: 4500 for 4500.0, 1000000 for 1e6, repr otherwise."""
    if isinstance(x, bool):
        return "true" if x else "false"
    if isinstance(x, numbers.Integral):
        return str(int(x))
    if isinstance(x, numbers.Real):
        x = float(x)
        if math.isfinite(x) and x == int(x) and abs(x) < 1e16:
            return str(int(x))
        return repr(x)
    return repr(x)


# Taken when the [dispersion] section is missing: one-sigma values (docs/scenario.md).
DEFAULT_DISPERSION = {"azimuth_deg": 0.05, "elevation_deg": 0.01, "cd": 0.003}


@dataclass(frozen=True)
class NumericRange:
    """An interval of allowed values; ``None`` for an open end at infinity."""

    low: float | None
    high: float | None
    low_closed: bool = True
    high_closed: bool = True

    def contains(self, x: float) -> bool:
        if self.low is not None and (x < self.low or (x == self.low and not self.low_closed)):
            return False
        if self.high is not None and (x > self.high or (x == self.high and not self.high_closed)):
            return False
        return True

    def describe(self) -> str:
        """E.g. ``in [0, 180]``, ``in (0, 20000)``, ``> 0``, ``>= 0``."""
        if self.high is None and self.low is None:
            return "finite"
        if self.high is None:
            return f"{'>=' if self.low_closed else '>'} {format_number(self.low)}"
        if self.low is None:
            return f"{'<=' if self.high_closed else '<'} {format_number(self.high)}"
        lb = "[" if self.low_closed else "("
        rb = "]" if self.high_closed else ")"
        return f"in {lb}{format_number(self.low)}, {format_number(self.high)}{rb}"


# Physical ranges of the numeric [vehicle] and [launch] keys (and [ground_station], same names).
# fuel_mass_kg has the further constraint fuel_mass_kg < initial_mass_kg.
NUMERIC_RANGES: Mapping[str, NumericRange] = MappingProxyType(
    {
        "cd": NumericRange(0.0, 100.0),
        "reference_area_m2": NumericRange(0.0, None, low_closed=False),
        "exhaust_velocity_mps": NumericRange(0.0, None, low_closed=False),
        "initial_mass_kg": NumericRange(0.0, None, low_closed=False),
        "fuel_mass_kg": NumericRange(0.0, None),
        "mass_flow_kgps": NumericRange(0.0, None, low_closed=False),
        "latitude_deg": NumericRange(-90.0, 90.0),
        "longitude_deg": NumericRange(-180.0, 360.0),
        # The flight ends at h = 0, so a start below the surface is meaningless; 1000 km caps it.
        "altitude_m": NumericRange(0.0, 1.0e6, high_closed=False),
        # The thrust points along the air-relative velocity, undefined at zero speed.
        "speed_mps": NumericRange(0.0, 20000.0, low_closed=False, high_closed=False),
        "azimuth_deg": NumericRange(0.0, 360.0),
        "elevation_deg": NumericRange(0.0, 180.0),
    }
)

# The scale factors of the physics beyond the seed (params.SCALE_KEYS), as dispersed keys.
# wind_member is an ensemble member's index, drawn uniformly ("uniform", DispersionEntry kind
# "member"): its range is that of the [wind] ensemble.
SCALE_RANGES: Mapping[str, NumericRange] = MappingProxyType(
    {
        "density_scale": NumericRange(0.0, None),
        "cd_scale": NumericRange(0.0, None),
        "wind_scale": NumericRange(0.0, None),
        "wind_direction_deg": NumericRange(None, None),
        "wind_member": NumericRange(0.0, None),
    }
)
# Every dispersable key's range.
DISPERSION_RANGES: Mapping[str, NumericRange] = MappingProxyType(
    {**NUMERIC_RANGES, **SCALE_RANGES})

# The vehicle inputs' ranges for drawn values ("stage.NAME.KEY" and "parachute.NAME.KEY" by
# KEY, "payload.KEY", rail_length_m): a sample outside them is invalid_input (docs/scenario.md).
_OPEN = NumericRange(0.0, None, low_closed=False)
_NONNEG = NumericRange(0.0, None)
STAGE_DRAWN_RANGES: Mapping[str, NumericRange] = MappingProxyType({
    "dry_mass_kg": _NONNEG,
    "propellant_mass_kg": _OPEN,
    "ignition_delay_s": _NONNEG,
    "separation_delay_s": _NONNEG,
    "spent_cd": NumericRange(0.0, 100.0),
    "cd": NumericRange(0.0, 100.0),
    "cd_scale": _OPEN,
    "thrust_scale": _OPEN,
    "isp_scale": _OPEN,
})
PARACHUTE_DRAWN_RANGES: Mapping[str, NumericRange] = MappingProxyType({
    "cd_area_m2": _OPEN,
    "lag_s": _NONNEG,
})
OTHER_DRAWN_RANGES: Mapping[str, NumericRange] = MappingProxyType({
    "payload.mass_kg": _NONNEG,
    "payload.cd": NumericRange(0.0, 100.0),
    "rail_length_m": _OPEN,
})


def vehicle_range(name: str) -> NumericRange | None:
    """The range of a vehicle input's drawn values (None: not a vehicle input)."""
    parts = name.split(".")
    if len(parts) == 3 and parts[0] == "stage":
        return STAGE_DRAWN_RANGES.get(parts[2])
    if len(parts) == 3 and parts[0] == "parachute":
        return PARACHUTE_DRAWN_RANGES.get(parts[2])
    return OTHER_DRAWN_RANGES.get(name)


def drawn_range(name: str) -> NumericRange:
    """The range a drawn value of any dispersable input must keep (``KeyError`` if none)."""
    return vehicle_range(name) or DISPERSION_RANGES[name]

# The largest one-sigma of a normal [dispersion] entry (docs/scenario.md, "[dispersion]"). An
# angle's spread beyond half its circle (azimuth, longitude, wind direction: 180 deg; latitude and
# elevation: 90 deg) wraps its draws into a nearly uniform ring, and half the allowed interval
# bounds the launch altitude and speed; beyond these the Gaussian footprint statistics describe
# nothing. The keys that must stay positive (SIGMA_AT_MOST_NOMINAL) take their nominal value as
# the limit: a larger one-sigma puts more than 16 % of the draws at or below zero.
SIGMA_MAX: Mapping[str, float] = MappingProxyType(
    {
        "azimuth_deg": 180.0,
        "elevation_deg": 90.0,
        "latitude_deg": 90.0,
        "longitude_deg": 180.0,
        "wind_direction_deg": 180.0,
        "altitude_m": 5.0e5,
        "speed_mps": 1.0e4,
    }
)
SIGMA_AT_MOST_NOMINAL = ("cd", "reference_area_m2", "exhaust_velocity_mps", "initial_mass_kg",
                         "fuel_mass_kg", "mass_flow_kgps", "density_scale", "cd_scale",
                         "wind_scale")


def sigma_limit(key: str, nominal: float | None = None) -> float:
    """The largest allowed one-sigma of a normal dispersion of ``key`` (:data:`SIGMA_MAX`, or
    the key's ``nominal`` value for :data:`SIGMA_AT_MOST_NOMINAL`); inf for a key without one."""
    if key in SIGMA_MAX:
        return SIGMA_MAX[key]
    if key in SIGMA_AT_MOST_NOMINAL and nominal is not None:
        return abs(float(nominal))
    return math.inf

# [solver] keys: (type, range). The keys are exactly the fields of params.SolverConfig.
SOLVER_RANGES: Mapping[str, tuple[type, NumericRange | None]] = MappingProxyType(
    {
        "powered_steps": (int, NumericRange(20, 100000)),
        "grading_exponent": (float, NumericRange(1.0, 6.0)),
        "coast_step_s": (float, NumericRange(0.0, 10.0, low_closed=False)),
        "upper_coast_step_s": (float, NumericRange(0.0, 60.0, low_closed=False)),
        "upper_altitude_m": (float, NumericRange(25000.0, 1.0e8)),
        "max_flight_time_s": (float, NumericRange(0.0, 1.0e6, low_closed=False)),
        "locate_events": (bool, None),
        "time_scale_fraction": (float, NumericRange(0.0, 2.0, low_closed=False)),
    }
)
assert tuple(SOLVER_RANGES) == SolverConfig._fields[:-1]  # all but the model choices


@dataclass(frozen=True)
class DispersionEntry:
    """The distribution of one dispersed key.

    Attributes:
        name: A numeric ``[vehicle]`` or ``[launch]`` key, or a scale factor
            (``params.SCALE_KEYS``).
        kind: ``"normal"`` (the nominal value plus a zero-mean normal perturbation of standard
            deviation ``sigma``), ``"uniform"`` (the value flown drawn uniformly from
            ``[low, high]``: absolute values, not offsets from the nominal) or ``"member"`` (an
            ensemble member's index drawn uniformly from the integers ``low .. high - 1``).
        sigma: One-sigma of the normal perturbation (``kind == "normal"``), else ``None``.
        low: Lower bound of the uniform distribution (``kind == "uniform"``), else ``None``.
        high: Upper bound of the uniform distribution (``kind == "uniform"``), else ``None``.
    """

    name: str
    kind: str
    sigma: float | None = None
    low: float | None = None
    high: float | None = None


@dataclass(frozen=True)
class DispersionSpec:
    """The ``[dispersion]`` section: per-key distributions and their correlations.

    Attributes:
        entries: One entry per dispersed key, in the order of ``params.NUMERIC_KEYS`` (then the
            vehicle inputs ``"stage.NAME.KEY"``, ``"payload.KEY"``, ``"parachute.NAME.KEY"``,
            ``rail_length_m``).
        correlation: ``(a, b, rho)`` triples; ``a`` precedes ``b`` in ``entries``, sorted by
            position. Pairs not listed are uncorrelated.
    """

    entries: tuple[DispersionEntry, ...] = ()
    correlation: tuple[tuple[str, str, float], ...] = ()
    # the scenario's stages, bottom first, which resolve "stage.NAME.KEY" entries to leaves
    stage_names: tuple[str, ...] = ()
    # its canopies, in file order, which resolve "parachute.NAME.KEY" entries
    parachute_names: tuple[str, ...] = ()

    def names(self) -> tuple[str, ...]:
        """The dispersed keys, in ``entries`` order."""
        return tuple(e.name for e in self.entries)

    def correlation_matrix(self) -> np.ndarray:
        """The (k, k) correlation matrix in ``entries`` order: identity plus the listed rho's."""
        names = self.names()
        index = {n: i for i, n in enumerate(names)}
        c = np.eye(len(names))
        for a, b, rho in self.correlation:
            c[index[a], index[b]] = c[index[b], index[a]] = rho
        return c

    def entry(self, name: str) -> DispersionEntry:
        """The entry of a dispersed key (``KeyError`` if it is not dispersed)."""
        for e in self.entries:
            if e.name == name:
                return e
        raise KeyError(name)


def describe_value(value: Any) -> str:
    """A value with its TOML type name, for 'got ...' in messages."""
    if isinstance(value, bool):
        return f"boolean {format_number(value)}"
    if isinstance(value, str):
        shown = value if len(value) <= 40 else value[:37] + "..."
        return (
            'string "' + shown.replace("\\", "\\\\").replace('"', '\\"').replace("\n", "\\n") + '"'
        )
    if isinstance(value, Mapping):
        return "table"
    if isinstance(value, (list, tuple)):
        return "array"
    if isinstance(value, datetime.datetime):
        return f"datetime {value.isoformat()}"
    if isinstance(value, datetime.date):
        return f"date {value.isoformat()}"
    if isinstance(value, datetime.time):
        return f"time {value.isoformat()}"
    if isinstance(value, numbers.Integral):
        return f"integer {format_number(value)}"
    if isinstance(value, numbers.Real):
        return f"float {float(value)!r}"
    if value is None:
        return "nothing (None)"
    return type(value).__name__
