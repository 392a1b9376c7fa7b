"""The scenario's vehicle sections: ``[[stage]]``, ``[payload]``, ``[guidance]``, ``[launch]
rail_length_m``, ``[earth] ground_height_m`` and ``[[parachute]]``, parsed, validated and turned
into parameter leaves (docs/scenario.md, "Your own vehicle").

A scenario without any of them keeps the seed's model untouched (``ModelConfig.vehicle`` =
"seed"). ``[vehicle]`` with ``[guidance]``, a rail, a ground height or a parachute flies as one
non-separating stage named ``vehicle`` (mode "vehicle": the leaves stay the ``[vehicle]`` ones;
its canopies belong to the body ``payload``). ``[[stage]]`` (listed bottom first) with
``[payload]`` is mode "stages". Every numeric value becomes a leaf of ``FlightParams``
(``stage_*`` arrays of one entry per stage, ``payload_*``, ``guidance_*``, ``rail_length_m``,
``ground_height_m``, ``parachute_*`` arrays of one entry per canopy); the number of stages and
canopies, their thrust forms, bodies and trigger kinds, and the padded table sizes are static
``ModelConfig`` choices.

Errors raise ``ScenarioError`` with one line naming the ``[section] key`` (``[[stage]] "NAME"
key`` for a stage, ``[[parachute]] "NAME" key`` for a canopy), or the motor file and line.
"""

from __future__ import annotations

import math
import numbers
import re
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from rocketjax.core.params import PARACHUTE_INPUT_KEYS, VEHICLE_KEYS, ModelConfig, input_leaf
from rocketjax.scenario import motors as motor_files
from rocketjax.scenario import sections
from rocketjax.scenario.errors import ScenarioError
from rocketjax.scenario.ranges import NumericRange, format_number, vehicle_range
from rocketjax.scenario.sections import _frozen
from rocketjax.scenario.sections import _key as _arr_key

__all__ = [
    "KERNEL_FLIES",
    "StageSpec",
    "PayloadSpec",
    "GuidanceSpec",
    "ParachuteSpec",
    "VehicleSpec",
    "STAGE_KEYS",
    "PARACHUTE_KEYS",
    "STAGE_DISPERSION_KEYS",
    "PAYLOAD_DISPERSION_KEYS",
    "PARACHUTE_DISPERSION_KEYS",
    "parse_vehicle_sections",
    "input_leaf",
    "dispersion_range",
]

# The vehicle features the JAX kernel flies (checked against the reference path); a scenario that
# uses another is refused (one line) after it has been validated. True: all of them.
FEATURES = ("stages", "guidance", "rail", "ground_height", "parachutes")
KERNEL_FLIES = frozenset({"stages", "guidance", "rail", "ground_height", "parachutes"})

NAME_RE = re.compile(r"[a-z0-9_]+")
RESERVED_NAMES = ("payload", "any", "vehicle", "rail", "liftoff")
THRUST_CURVE_KEYS = ("thrust_time_s", "thrust_n")
STAGE_KEYS = ("name", "dry_mass_kg", "propellant_mass_kg", "cd", "reference_area_m2",
              "aerodynamics", "mass_flow_kgps", "exhaust_velocity_mps", "thrust_time_s",
              "thrust_n", "motor_file", "nozzle_exit_area_m2", "reference_pressure_pa",
              "ignition_delay_s", "separation_delay_s", "separates", "spent_cd",
              "spent_reference_area_m2", "casualty_area_m2", "impact_height_m")
PAYLOAD_KEYS = ("mass_kg", "cd", "reference_area_m2", "casualty_area_m2", "impact_height_m")
GUIDANCE_KEYS = ("time_s", "elevation_deg", "azimuth_deg")
PARACHUTE_KEYS = ("name", "body", "cd_area_m2", "trigger", "lag_s")
# trigger = "apogee" | { KEY = value }: the table's key and the trigger kind it gives
# (ModelConfig.parachutes; params.PARACHUTE_TRIGGERS)
PARACHUTE_TRIGGER_KEYS = {"altitude_m": "altitude", "after_s": "after",
                          "after_burnout_s": "after_burnout"}
HEIGHT_RANGE = NumericRange(-12000.0, 12000.0)
STANDARD_PRESSURE_PA = 101325.0  # default reference pressure with a motor file (static tests)
PROPELLANT_AGREEMENT = 0.01  # a curve's impulse / exhaust velocity against propellant_mass_kg

_OPEN = NumericRange(0.0, None, low_closed=False)
_NONNEG = NumericRange(0.0, None)
STAGE_RANGES = {
    "dry_mass_kg": _NONNEG,
    "propellant_mass_kg": _OPEN,
    "cd": NumericRange(0.0, 100.0),
    "reference_area_m2": _OPEN,
    "mass_flow_kgps": _OPEN,
    "exhaust_velocity_mps": _OPEN,
    "nozzle_exit_area_m2": _NONNEG,
    "reference_pressure_pa": NumericRange(0.0, 1.0e7),
    "ignition_delay_s": NumericRange(0.0, 1.0e5),
    "separation_delay_s": NumericRange(0.0, 1.0e5),
    "spent_cd": NumericRange(0.0, 100.0),
    "spent_reference_area_m2": _OPEN,
    "casualty_area_m2": _NONNEG,
    "impact_height_m": HEIGHT_RANGE,
}
PAYLOAD_RANGES = {
    "mass_kg": _NONNEG,
    "cd": NumericRange(0.0, 100.0),
    "reference_area_m2": _OPEN,
    "casualty_area_m2": _NONNEG,
    "impact_height_m": HEIGHT_RANGE,
}
PARACHUTE_RANGES = {
    "cd_area_m2": _OPEN,
    "lag_s": NumericRange(0.0, 1.0e5),
    "altitude_m": NumericRange(0.0, 1.0e5),  # above [earth] ground_height_m
    "after_s": NumericRange(0.0, 1.0e5),
    "after_burnout_s": NumericRange(0.0, 1.0e5),
}
RAIL_RANGE = NumericRange(0.0, 1.0e4, low_closed=False)
GUIDANCE_ELEVATION_RANGE = NumericRange(-90.0, 90.0)

# Dispersion keys "stage.NAME.KEY" and "payload.KEY", and the ranges a drawn value must keep
# (outside them a sample is invalid_input).
STAGE_DISPERSION_KEYS = ("dry_mass_kg", "propellant_mass_kg", "ignition_delay_s",
                         "separation_delay_s", "spent_cd", "cd", "cd_scale", "thrust_scale",
                         "isp_scale")
PAYLOAD_DISPERSION_KEYS = ("mass_kg", "cd")
PARACHUTE_DISPERSION_KEYS = PARACHUTE_INPUT_KEYS  # "parachute.NAME.cd_area_m2", ".lag_s"


def _error(source, detail):
    return ScenarioError(source, detail)


# --------------------------------------------------------------------------------------------
# Specs
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class MotorInfo:
    """The motor file a stage's curve came from (not part of a stage's equality)."""

    path: str
    name: str
    manufacturer: str
    propellant_mass_kg: float
    total_mass_kg: float
    sha256: str

    @property
    def case_mass_kg(self) -> float:
        """Loaded minus propellant mass: the empty case, part of the stage's dry mass [kg]."""
        return self.total_mass_kg - self.propellant_mass_kg


@dataclass(frozen=True, eq=False)
class StageSpec:
    """One ``[[stage]]`` (see docs/scenario.md). Arrays are read-only float64.

    Attributes:
        thrust: "constant" (mass_flow_kgps x exhaust_velocity_mps) or "curve".
        thrust_time_s, thrust_n: the curve from ignition (None for "constant") [s, N].
        cd: constant cd, or None with ``aerodynamics`` (the stage's cd(Mach) table).
        exhaust_velocity_mps: form (a)'s, or a curve's given value (checked only), or None.
        motor: the motor file (``MotorInfo``) of a curve read from one, else None.
    """

    name: str
    dry_mass_kg: float
    propellant_mass_kg: float
    reference_area_m2: float
    thrust: str
    cd: float | None = None
    aerodynamics: sections.AerodynamicsSpec | None = None
    mass_flow_kgps: float | None = None
    exhaust_velocity_mps: float | None = None
    thrust_time_s: np.ndarray | None = None
    thrust_n: np.ndarray | None = None
    nozzle_exit_area_m2: float = 0.0
    reference_pressure_pa: float = 0.0
    ignition_delay_s: float = 0.0
    separation_delay_s: float = 0.0
    separates: bool = True
    spent_cd: float = 1.0
    spent_reference_area_m2: float | None = None  # None: the stage's reference_area_m2
    casualty_area_m2: float = 0.0
    impact_height_m: float | None = None  # None: [earth] ground_height_m
    motor: MotorInfo | None = field(default=None, compare=False)

    def __post_init__(self):
        object.__setattr__(self, "thrust_time_s", _frozen(self.thrust_time_s))
        object.__setattr__(self, "thrust_n", _frozen(self.thrust_n))

    def _key(self):
        return tuple(_arr_key(v) if isinstance(v, np.ndarray) else v
                     for k, v in self.__dict__.items() if k != "motor")

    def __eq__(self, other):
        if not isinstance(other, StageSpec):
            return NotImplemented
        return self._key() == other._key()

    def __hash__(self):
        return hash(self._key())

    @property
    def total_impulse_ns(self) -> float:
        """The curve's impulse (exact for the piecewise-linear curve), or mass flow x exhaust
        velocity x burn time [N s]."""
        if self.thrust == "curve":
            t, f = self.thrust_time_s, self.thrust_n
            return float(np.sum(0.5 * (f[1:] + f[:-1]) * np.diff(t)))
        return self.propellant_mass_kg * self.exhaust_velocity_mps

    @property
    def burn_time_s(self) -> float:
        """Nominal burn time (thrust_scale 1) [s]."""
        if self.thrust == "curve":
            return float(self.thrust_time_s[-1])
        return self.propellant_mass_kg / self.mass_flow_kgps

    def to_dict(self) -> dict:
        """The stage as a TOML-like table (a motor file's curve written inline)."""
        out: dict[str, Any] = {"name": self.name, "dry_mass_kg": self.dry_mass_kg,
                               "propellant_mass_kg": self.propellant_mass_kg,
                               "reference_area_m2": self.reference_area_m2}
        if self.aerodynamics is not None:
            out["aerodynamics"] = self.aerodynamics.to_dict()
        else:
            out["cd"] = self.cd
        if self.thrust == "constant":
            out["mass_flow_kgps"] = self.mass_flow_kgps
            out["exhaust_velocity_mps"] = self.exhaust_velocity_mps
        else:
            out["thrust_time_s"] = self.thrust_time_s.tolist()
            out["thrust_n"] = self.thrust_n.tolist()
        for k in ("nozzle_exit_area_m2", "reference_pressure_pa", "ignition_delay_s",
                  "separation_delay_s", "separates", "spent_cd", "casualty_area_m2"):
            out[k] = getattr(self, k)
        for k in ("spent_reference_area_m2", "impact_height_m"):
            if getattr(self, k) is not None:
                out[k] = getattr(self, k)
        return out


@dataclass(frozen=True)
class PayloadSpec:
    """``[payload]``: what flies on after the last separation."""

    mass_kg: float
    cd: float | None = None  # None: not given (the payload never flies alone)
    reference_area_m2: float | None = None
    casualty_area_m2: float = 0.0
    impact_height_m: float | None = None

    def to_dict(self) -> dict:
        out = {"mass_kg": self.mass_kg, "casualty_area_m2": self.casualty_area_m2}
        for k in ("cd", "reference_area_m2", "impact_height_m"):
            if getattr(self, k) is not None:
                out[k] = getattr(self, k)
        return out


@dataclass(frozen=True, eq=False)
class GuidanceSpec:
    """``[guidance]``: thrust elevation/azimuth against time (local east-north-up)."""

    time_s: np.ndarray
    elevation_deg: np.ndarray
    azimuth_deg: np.ndarray

    def __post_init__(self):
        for k in GUIDANCE_KEYS:
            object.__setattr__(self, k, _frozen(getattr(self, k)))

    def __eq__(self, other):
        if not isinstance(other, GuidanceSpec):
            return NotImplemented
        return all(_arr_key(getattr(self, k)) == _arr_key(getattr(other, k))
                   for k in GUIDANCE_KEYS)

    def __hash__(self):
        return hash(tuple(_arr_key(getattr(self, k)) for k in GUIDANCE_KEYS))

    def covers(self, t: float) -> bool:
        return bool(self.time_s[0] <= t < self.time_s[-1])

    def to_dict(self) -> dict:
        return {k: getattr(self, k).tolist() for k in GUIDANCE_KEYS}


@dataclass(frozen=True)
class ParachuteSpec:
    """One ``[[parachute]]`` (see docs/scenario.md).

    Attributes:
        body: "payload" or the name of the separating stage whose spent body carries it.
        trigger: "apogee", "altitude" (``trigger_value`` = altitude_m above [earth]
            ground_height_m), "after" (after_s from the body's arming) or "after_burnout"
            (after_burnout_s from the burnout of the body's own stage; the payload: the last).
        trigger_value: The trigger's number (0 for "apogee").
    """

    name: str
    body: str
    cd_area_m2: float
    trigger: str
    trigger_value: float = 0.0
    lag_s: float = 0.0

    def trigger_dict(self):
        """The trigger as written: "apogee" or {key: value}."""
        if self.trigger == "apogee":
            return "apogee"
        key = next(k for k, v in PARACHUTE_TRIGGER_KEYS.items() if v == self.trigger)
        return {key: self.trigger_value}

    def to_dict(self) -> dict:
        return {"name": self.name, "body": self.body, "cd_area_m2": self.cd_area_m2,
                "trigger": self.trigger_dict(), "lag_s": self.lag_s}


@dataclass(frozen=True)
class VehicleSpec:
    """The vehicle sections of a scenario.

    Attributes:
        mode: "vehicle" ([vehicle] as one non-separating stage) or "stages".
        stages: The ``[[stage]]`` specs, bottom first (empty in mode "vehicle").
        payload: ``[payload]`` (None in mode "vehicle": mass 0).
        guidance: ``[guidance]`` or None.
        rail_length_m: ``[launch] rail_length_m`` or None (no rail).
        ground_height_m: ``[earth] ground_height_m`` (0 when not given).
        ground_height_given: whether ``[earth] ground_height_m`` was given.
        parachutes: The ``[[parachute]]`` specs, in file order.
    """

    mode: str
    stages: tuple = ()
    payload: PayloadSpec | None = None
    guidance: GuidanceSpec | None = None
    rail_length_m: float | None = None
    ground_height_m: float = 0.0
    ground_height_given: bool = False
    parachutes: tuple = ()

    @property
    def stage_names(self) -> tuple[str, ...]:
        return tuple(s.name for s in self.stages) if self.mode == "stages" else ("vehicle",)

    @property
    def parachute_names(self) -> tuple[str, ...]:
        return tuple(c.name for c in self.parachutes)

    @property
    def body_names(self) -> tuple[str, ...]:
        """The bodies flown to impact: the payload, then each separating stage, bottom first."""
        if self.mode != "stages":
            return ("payload",)
        return ("payload",) + tuple(s.name for s in self.stages if s.separates)

    @property
    def last_stage_separates(self) -> bool:
        return bool(self.stages[-1].separates) if self.mode == "stages" else False

    def model_fields(self) -> dict:
        """The ``ModelConfig`` fields of this vehicle."""
        if self.mode == "vehicle":
            thrust = ("constant",)
            pressure = False
        else:
            thrust = tuple(s.thrust for s in self.stages)
            pressure = any(s.nozzle_exit_area_m2 > 0.0 for s in self.stages)
        return {"vehicle": self.mode, "stage_thrust": thrust,
                "last_stage_separates": self.last_stage_separates,
                "rail": self.rail_length_m is not None, "pressure_thrust": pressure,
                "stage_names": self.stage_names,
                "parachutes": tuple((c.name, c.body, c.trigger) for c in self.parachutes)}

    def leaves(self, launch: Mapping[str, float]) -> dict:
        """The ``FlightParams`` leaves of the vehicle sections (docs: the parameter layout)."""
        out: dict[str, Any] = {"ground_height_m": float(self.ground_height_m)}
        if self.rail_length_m is not None:
            out["rail_length_m"] = float(self.rail_length_m)
        if self.guidance is not None:
            out.update(guidance_time_s=self.guidance.time_s,
                       guidance_elevation_deg=self.guidance.elevation_deg,
                       guidance_azimuth_deg=self.guidance.azimuth_deg,
                       guidance_azimuth_ref_deg=float(launch["azimuth_deg"]),
                       guidance_elevation_ref_deg=float(launch["elevation_deg"]))
        if self.parachutes:
            out.update({f"parachute_{k}": np.array([getattr(c, k) for c in self.parachutes],
                                                   np.float64)
                        for k in ("cd_area_m2", "lag_s", "trigger_value")})
        if self.mode != "stages":
            # the payload's body is the [vehicle] itself: its ground is [earth] ground_height_m
            out["payload_impact_height_m"] = float(self.ground_height_m)
            return out
        st = self.stages
        n = len(st)

        def col(f):
            return np.array([f(s) for s in st], np.float64)

        out.update(
            stage_dry_mass_kg=col(lambda s: s.dry_mass_kg),
            stage_propellant_mass_kg=col(lambda s: s.propellant_mass_kg),
            stage_cd=col(lambda s: 1.0 if s.cd is None else s.cd),
            stage_cd_scale=np.ones(n),
            stage_reference_area_m2=col(lambda s: s.reference_area_m2),
            stage_mass_flow_kgps=col(lambda s: s.mass_flow_kgps if s.thrust == "constant"
                                     else 0.0),
            stage_exhaust_velocity_mps=col(lambda s: s.exhaust_velocity_mps or 0.0),
            stage_thrust_scale=np.ones(n),
            stage_isp_scale=np.ones(n),
            stage_nozzle_exit_area_m2=col(lambda s: s.nozzle_exit_area_m2),
            stage_reference_pressure_pa=col(lambda s: s.reference_pressure_pa),
            stage_ignition_delay_s=col(lambda s: s.ignition_delay_s),
            stage_separation_delay_s=col(lambda s: s.separation_delay_s),
            stage_spent_cd=col(lambda s: s.spent_cd),
            stage_spent_reference_area_m2=col(
                lambda s: s.reference_area_m2 if s.spent_reference_area_m2 is None
                else s.spent_reference_area_m2),
            stage_casualty_area_m2=col(lambda s: s.casualty_area_m2),
            stage_impact_height_m=col(
                lambda s: self.ground_height_m if s.impact_height_m is None
                else s.impact_height_m),
            payload_mass_kg=float(self.payload.mass_kg),
            payload_cd=float(self.payload.cd or 0.0),
            payload_reference_area_m2=float(self.payload.reference_area_m2 or 0.0),
            payload_casualty_area_m2=float(self.payload.casualty_area_m2),
            payload_impact_height_m=float(self.ground_height_m
                                          if self.payload.impact_height_m is None
                                          else self.payload.impact_height_m),
        )
        # thrust curves, padded by repeating the last point (zero-width intervals)
        k = max((len(s.thrust_time_s) for s in st if s.thrust == "curve"), default=0)
        tt, ff = np.zeros((n, k)), np.zeros((n, k))
        for i, s in enumerate(st):
            if s.thrust == "curve":
                m = len(s.thrust_time_s)
                tt[i, :m], ff[i, :m] = s.thrust_time_s, s.thrust_n
                tt[i, m:], ff[i, m:] = s.thrust_time_s[-1], s.thrust_n[-1]
        out.update(stage_thrust_time_s=tt, stage_thrust_n=ff)
        # cd(Mach) tables, padded with +inf nodes holding the last value
        m = max((s.aerodynamics.n_nodes for s in st if s.aerodynamics is not None), default=0)
        mach, cd = np.full((n, m), np.inf), np.ones((n, m))
        for i, s in enumerate(st):
            if m == 0:
                break
            if s.aerodynamics is None:
                mach[i, 0] = 0.0
                continue
            j = s.aerodynamics.n_nodes
            mach[i, :j], cd[i, :j] = s.aerodynamics.mach, s.aerodynamics.cd
            cd[i, j:] = s.aerodynamics.cd[-1]
        out.update(stage_aero_mach=mach, stage_aero_cd=cd)
        return out

    def to_dict(self) -> dict:
        """{"stage": [...], "payload": {...}, "guidance": {...}, "parachute": [...]} (sections
        present only)."""
        out: dict[str, Any] = {}
        if self.mode == "stages":
            out["stage"] = [s.to_dict() for s in self.stages]
            out["payload"] = self.payload.to_dict()
        if self.guidance is not None:
            out["guidance"] = self.guidance.to_dict()
        if self.parachutes:
            out["parachute"] = [c.to_dict() for c in self.parachutes]
        return out


# --------------------------------------------------------------------------------------------
# Helpers (messages as the loader writes them)
# --------------------------------------------------------------------------------------------


def _is_number(v):
    return isinstance(v, numbers.Real) and not isinstance(v, (bool, np.bool_))


def _number(source, where, value, allowed: NumericRange) -> float:
    if not _is_number(value):
        raise _error(source, f"{where} must be a number, got {sections._describe(value)}")
    x = float(value)
    if not math.isfinite(x):
        raise _error(source, f"{where} must be finite, got {format_number(x)}")
    if not allowed.contains(x):
        raise _error(source, f"{where} = {format_number(value)} must be {allowed.describe()}")
    return x


def _array(source, where, value, min_len=2) -> list[float]:
    if not isinstance(value, (list, tuple)):
        raise _error(source, f"{where} must be an array of numbers, got "
                             f"{sections._describe(value)}")
    out = []
    for i, x in enumerate(value):
        if not _is_number(x):
            raise _error(source, f"{where}[{i}] must be a number, got {sections._describe(x)}")
        if not math.isfinite(float(x)):
            raise _error(source, f"{where}[{i}] must be finite, got {format_number(float(x))}")
        out.append(float(x))
    if len(out) < min_len:
        raise _error(source, f"{where} needs at least {min_len} points, got {len(out)}")
    return out


def _check_keys(source, label, table, allowed):
    if not isinstance(table, Mapping):
        raise _error(source, f"{label} must be a table, got {sections._describe(table)}")
    for key in table:
        if key not in allowed:
            raise _error(source, f"unknown key {label} {key}{sections._suggest(key, allowed)}")


def _increasing(source, where, vals):
    for i in range(1, len(vals)):
        if not vals[i] > vals[i - 1]:
            raise _error(source, f"{where} must be strictly increasing: {where.split()[-1]}[{i}]"
                                 f" = {format_number(vals[i])} follows "
                                 f"{format_number(vals[i - 1])}")


# --------------------------------------------------------------------------------------------
# The sections
# --------------------------------------------------------------------------------------------


def _stage_name(source, i, table) -> str:
    return _table_name(source, f"[[stage]] #{i + 1}", table, "booster")


def _table_name(source, where, table, example) -> str:
    """The ``name`` of a [[stage]] or [[parachute]] table: required, [a-z0-9_]+, not reserved."""
    if "name" not in table:
        raise _error(source, f"{where} needs a name (name = \"{example}\", [a-z0-9_]+)")
    name = table["name"]
    if not isinstance(name, str) or not NAME_RE.fullmatch(name):
        shown = sections._describe(name)
        raise _error(source, f"{where} name = {shown.removeprefix('string ')} must be "
                             "lower-case letters, digits and _ ([a-z0-9_]+)")
    if name in RESERVED_NAMES:
        raise _error(source, f"{where} name = \"{name}\" is reserved (not one of "
                             f"{', '.join(RESERVED_NAMES)})")
    return name


def _stage_aerodynamics(source, name, table, base_dir):
    section = f"stage.{name}.aerodynamics"
    key_label = f"[{section}]"
    _check_keys(source, key_label, table, sections.AERODYNAMICS_KEYS)
    if "file" in table:
        other = [k for k in sections.AERODYNAMICS_COLUMNS if k in table]
        if other:
            raise _error(source, f"{key_label}: give the table either in file or as mach/cd, "
                                 f"not both ({other[0]} is given with file)")
        cols, _, record = sections._read_csv(source, section, table["file"], base_dir,
                                             sections.AERODYNAMICS_COLUMNS)
        sections._min_rows(cols, 2, "rows")
        files = (record,)
    else:
        missing = [k for k in sections.AERODYNAMICS_COLUMNS if k not in table]
        if missing:
            raise _error(source, f"{key_label} needs file or mach and cd (missing "
                                 f"{', '.join(missing)})")
        cols = sections._inline(source, section, table, sections.AERODYNAMICS_COLUMNS, 2,
                                "nodes")
        files = ()
    cols.finite()
    cols.at_least("mach", 0.0, True)
    cols.increasing("mach")
    cols.at_least("cd", 0.0, True)
    return sections.AerodynamicsSpec(mach=cols.data["mach"], cd=cols.data["cd"], files=files)


def _motor(source, label, value, base_dir):
    where = f"{label} motor_file"
    if not isinstance(value, str) or not value.strip():
        raise _error(source, f"{where} must be a file name (a string), got "
                             f"{sections._describe(value)}")
    path = sections._resolve(source, label, value, base_dir)
    try:
        motor = motor_files.read_motor(path)
    except motor_files.MotorFileError as exc:
        raise _error(source, f'{where} = "{value}": {exc}') from None
    return motor, path


def _parse_stage(source, i, n, table, base_dir, names):
    if not isinstance(table, Mapping):
        raise _error(source, f"[[stage]] #{i + 1} must be a table, got "
                             f"{sections._describe(table)}")
    name = _stage_name(source, i, table)
    if name in names:
        raise _error(source, f"[[stage]] #{i + 1} name = \"{name}\" is already the name of "
                             f"stage #{names.index(name) + 1}")
    label = f'[[stage]] "{name}"'
    _check_keys(source, label, table, STAGE_KEYS)
    last = i == n - 1

    def num(key, default=None, required=False):
        if key not in table:
            if required:
                raise _error(source, f"{label} needs {key}")
            return default
        return _number(source, f"{label} {key}", table[key], STAGE_RANGES[key])

    dry = num("dry_mass_kg", required=True)
    area = num("reference_area_m2", required=True)
    aero = None
    if "aerodynamics" in table:
        if "cd" in table:
            raise _error(source, f"{label} cd and [stage.aerodynamics] both give the drag "
                                 "coefficient: remove cd (the table replaces it)")
        aero = _stage_aerodynamics(source, name, table["aerodynamics"], base_dir)
        cd = None
    else:
        cd = num("cd", required=True)
        if cd is None:
            raise _error(source, f"{label} needs cd (or a [stage.aerodynamics] table)")
    # the thrust: exactly one form
    forms = [f for f, keys in (("mass_flow_kgps", ("mass_flow_kgps",)),
                               ("thrust_time_s/thrust_n", THRUST_CURVE_KEYS),
                               ("motor_file", ("motor_file",)))
             if any(k in table for k in keys)]
    if not forms:
        raise _error(source, f"{label} needs a thrust: mass_flow_kgps with exhaust_velocity_mps,"
                             " a curve thrust_time_s/thrust_n, or motor_file")
    if len(forms) > 1:
        raise _error(source, f"{label} gives the thrust twice ({forms[0]} and {forms[1]}): "
                             "exactly one of mass_flow_kgps, thrust_time_s/thrust_n, motor_file")
    ve = num("exhaust_velocity_mps")
    prop = num("propellant_mass_kg")
    motor_info = None
    p_ref_default = 0.0
    if forms[0] == "mass_flow_kgps":
        thrust = "constant"
        mdot = num("mass_flow_kgps")
        if ve is None:
            raise _error(source, f"{label} mass_flow_kgps needs exhaust_velocity_mps")
        if prop is None:
            raise _error(source, f"{label} needs propellant_mass_kg")
        times = forces = None
    else:
        thrust, mdot = "curve", None
        if forms[0] == "motor_file":
            motor, path = _motor(source, label, table["motor_file"], base_dir)
            times, forces = motor.time_s.tolist(), motor.thrust_n.tolist()
            motor_info = MotorInfo(str(path), motor.name, motor.manufacturer,
                                   motor.propellant_mass_kg, motor.total_mass_kg, motor.sha256)
            if prop is None:
                prop = motor.propellant_mass_kg
            p_ref_default = STANDARD_PRESSURE_PA
        else:
            missing = [k for k in THRUST_CURVE_KEYS if k not in table]
            if missing:
                raise _error(source, f"{label} a thrust curve needs both thrust_time_s and "
                                     f"thrust_n (missing {missing[0]})")
            times = _array(source, f"{label} thrust_time_s", table["thrust_time_s"])
            forces = _array(source, f"{label} thrust_n", table["thrust_n"])
            if len(times) != len(forces):
                raise _error(source, f"{label} thrust_time_s and thrust_n must have equal "
                                     f"lengths (thrust_time_s has {len(times)}, thrust_n has "
                                     f"{len(forces)})")
            if times[0] != 0.0:
                raise _error(source, f"{label} thrust_time_s[0] = {format_number(times[0])} "
                                     "must be 0 (times from ignition)")
            _increasing(source, f"{label} thrust_time_s", times)
            for j, f in enumerate(forces):
                if f < 0.0:
                    raise _error(source, f"{label} thrust_n[{j}] = {format_number(f)} must be "
                                         ">= 0")
        impulse = float(np.sum(0.5 * (np.add(forces[1:], forces[:-1])) * np.diff(times)))
        if not impulse > 0.0:
            raise _error(source, f"{label} the thrust curve has no impulse (every thrust is 0)")
        if prop is None:
            if ve is None:
                raise _error(source, f"{label} needs propellant_mass_kg (or exhaust_velocity_mps"
                                     " with the curve: propellant = impulse / exhaust velocity)")
            prop = impulse / ve
        elif ve is not None:
            implied = impulse / ve
            if abs(implied - prop) > PROPELLANT_AGREEMENT * prop:
                raise _error(source, f"{label} propellant_mass_kg = {format_number(prop)} and "
                                     f"the curve's impulse / exhaust_velocity_mps = "
                                     f"{implied:.6g} kg differ by more than 1 %")
    p_ref = num("reference_pressure_pa", p_ref_default)
    nozzle = num("nozzle_exit_area_m2", 0.0)
    separates = table.get("separates", not last)
    if not isinstance(separates, (bool, np.bool_)):
        raise _error(source, f"{label} separates must be true or false, got "
                             f"{sections._describe(separates)}")
    if not last and not separates:
        raise _error(source, f"{label} separates = false: every stage but the last separates")
    return StageSpec(
        name=name, dry_mass_kg=dry, propellant_mass_kg=float(prop), reference_area_m2=area,
        thrust=thrust, cd=cd, aerodynamics=aero, mass_flow_kgps=mdot, exhaust_velocity_mps=ve,
        thrust_time_s=times, thrust_n=forces, nozzle_exit_area_m2=nozzle,
        reference_pressure_pa=p_ref, ignition_delay_s=num("ignition_delay_s", 0.0),
        separation_delay_s=num("separation_delay_s", 0.0), separates=bool(separates),
        spent_cd=num("spent_cd", 1.0), spent_reference_area_m2=num("spent_reference_area_m2"),
        casualty_area_m2=num("casualty_area_m2", 0.0), impact_height_m=num("impact_height_m"),
        motor=motor_info)


def _parse_payload(source, table, last_separates):
    label = "[payload]"
    _check_keys(source, label, table, PAYLOAD_KEYS)
    if "mass_kg" not in table:
        raise _error(source, "[payload] needs mass_kg (what flies on after the last separation)")
    vals = {k: _number(source, f"{label} {k}", table[k], PAYLOAD_RANGES[k])
            for k in PAYLOAD_KEYS if k in table}
    if last_separates:
        if not vals["mass_kg"] > 0.0:
            raise _error(source, f"[payload] mass_kg = {format_number(vals['mass_kg'])} must be "
                                 "> 0 when the last stage separates")
        for k in ("cd", "reference_area_m2"):
            if k not in vals:
                raise _error(source, f"[payload] needs {k} when the last stage separates (the "
                                     "payload then flies alone)")
    return PayloadSpec(mass_kg=vals["mass_kg"], cd=vals.get("cd"),
                       reference_area_m2=vals.get("reference_area_m2"),
                       casualty_area_m2=vals.get("casualty_area_m2", 0.0),
                       impact_height_m=vals.get("impact_height_m"))


def _parse_guidance(source, table):
    label = "[guidance]"
    _check_keys(source, label, table, GUIDANCE_KEYS)
    missing = [k for k in GUIDANCE_KEYS if k not in table]
    if missing:
        raise _error(source, f"[guidance] needs {', '.join(GUIDANCE_KEYS)} (missing "
                             f"{', '.join(missing)})")
    cols = {k: _array(source, f"{label} {k}", table[k]) for k in GUIDANCE_KEYS}
    lengths = {k: len(v) for k, v in cols.items()}
    if len(set(lengths.values())) > 1:
        listed = ", ".join(f"{k} has {n}" for k, n in lengths.items())
        raise _error(source, f"[guidance] {', '.join(GUIDANCE_KEYS)} must have equal lengths "
                             f"({listed})")
    if cols["time_s"][0] < 0.0:
        raise _error(source, f"[guidance] time_s[0] = {format_number(cols['time_s'][0])} must "
                             "be >= 0 (times from launch)")
    _increasing(source, f"{label} time_s", cols["time_s"])
    for j, el in enumerate(cols["elevation_deg"]):
        if not GUIDANCE_ELEVATION_RANGE.contains(el):
            raise _error(source, f"[guidance] elevation_deg[{j}] = {format_number(el)} must be "
                                 f"{GUIDANCE_ELEVATION_RANGE.describe()}")
    return GuidanceSpec(**cols)


_TRIGGER_USAGE = ('"apogee", { altitude_m = X }, { after_s = X } or { after_burnout_s = X }')


def _parachute_name(source, i, table, taken):
    where = f"[[parachute]] #{i + 1}"
    name = _table_name(source, where, table, "drogue")
    if name in taken:
        raise _error(source, f"{where} name = \"{name}\" is already the name of {taken[name]} "
                             "(stages and parachutes share one namespace)")
    return name


def _parachute_body(source, label, table, mode, stages):
    bodies = ("payload",) if mode != "stages" else (
        ("payload",) + tuple(s.name for s in stages if s.separates))
    if "body" not in table:
        if len(bodies) == 1:
            return "payload"
        raise _error(source, f"{label} needs body (one of {', '.join(bodies)}: the payload or "
                             "a separating stage's spent body)")
    body = table["body"]
    if not isinstance(body, str):
        raise _error(source, f"{label} body must be a body's name (one of {', '.join(bodies)}), "
                             f"got {sections._describe(body)}")
    if body in bodies:
        return body
    if mode != "stages" and body == "vehicle":
        raise _error(source, f"{label} body = \"vehicle\": [vehicle] flies as the payload's "
                             "body (body = \"payload\")")
    if mode == "stages" and body in (s.name for s in stages):
        raise _error(source, f"{label} body = \"{body}\": that stage does not separate (it "
                             "stays in the payload's body: body = \"payload\")")
    raise _error(source, f"{label} body = \"{body}\" is not a body (one of "
                         f"{', '.join(bodies)}){sections._suggest(body, bodies)}")


def _parachute_trigger(source, label, value):
    where = f"{label} trigger"
    if isinstance(value, str):
        if value == "apogee":
            return "apogee", 0.0
        raise _error(source, f"{where} = \"{value}\" is not a trigger (one of "
                             f"{_TRIGGER_USAGE}){sections._suggest(value, ('apogee',))}")
    if not isinstance(value, Mapping):
        raise _error(source, f"{where} must be {_TRIGGER_USAGE}, got "
                             f"{sections._describe(value)}")
    for key in value:
        if key not in PARACHUTE_TRIGGER_KEYS:
            raise _error(source, f"unknown key {where}.{key}"
                                 f"{sections._suggest(key, PARACHUTE_TRIGGER_KEYS)} (a trigger "
                                 f"is {_TRIGGER_USAGE})")
    if len(value) != 1:
        given = ", ".join(value) or "nothing"
        raise _error(source, f"{where} must give exactly one of "
                             f"{', '.join(PARACHUTE_TRIGGER_KEYS)}, got {given}")
    key, x = next(iter(value.items()))
    return PARACHUTE_TRIGGER_KEYS[key], _number(source, f"{where}.{key}", x,
                                                PARACHUTE_RANGES[key])


def _parse_parachutes(source, tables, mode, stages):
    if isinstance(tables, Mapping):
        raise _error(source, "[parachute] must be an array of tables: write [[parachute]] (one "
                             "per canopy)")
    if not isinstance(tables, (list, tuple)) or not tables:
        raise _error(source, "[[parachute]] must be one or more tables")
    taken = {s.name: f"stage #{i + 1}" for i, s in enumerate(stages)}
    out = []
    for i, table in enumerate(tables):
        if not isinstance(table, Mapping):
            raise _error(source, f"[[parachute]] #{i + 1} must be a table, got "
                                 f"{sections._describe(table)}")
        name = _parachute_name(source, i, table, taken)
        taken[name] = f"parachute #{i + 1}"
        label = f'[[parachute]] "{name}"'
        _check_keys(source, label, table, PARACHUTE_KEYS)
        body = _parachute_body(source, label, table, mode, stages)
        if "cd_area_m2" not in table:
            raise _error(source, f"{label} needs cd_area_m2 (Cd x S of the canopy, m^2)")
        area = _number(source, f"{label} cd_area_m2", table["cd_area_m2"],
                       PARACHUTE_RANGES["cd_area_m2"])
        if "trigger" not in table:
            raise _error(source, f"{label} needs trigger ({_TRIGGER_USAGE})")
        trigger, value = _parachute_trigger(source, label, table["trigger"])
        lag = (_number(source, f"{label} lag_s", table["lag_s"], PARACHUTE_RANGES["lag_s"])
               if "lag_s" in table else 0.0)
        out.append(ParachuteSpec(name=name, body=body, cd_area_m2=area, trigger=trigger,
                                 trigger_value=value, lag_s=lag))
    return tuple(out)


def parse_vehicle_sections(source: str, data: Mapping, base_dir) -> VehicleSpec | None:
    """The vehicle sections of a scenario dict, or None when it has none of them (the seed's
    model). Checks the rules between them and ``[vehicle]``/``[aerodynamics]``; the rules that
    need the launch values are in :func:`check_launch`.

    Raises:
        ScenarioError: Any invalid content (one line naming the key, or the file and line).
    """
    launch = data.get("launch", {})
    earth = data.get("earth", {})
    has_stage = "stage" in data
    rail_given = isinstance(launch, Mapping) and "rail_length_m" in launch
    ground_given = isinstance(earth, Mapping) and "ground_height_m" in earth
    if not (has_stage or "guidance" in data or rail_given or ground_given
            or "parachute" in data):
        return None
    if has_stage and "vehicle" in data:
        raise _error(source, "[[stage]] and [vehicle] both describe the vehicle: give one "
                             "([[stage]] replaces [vehicle])")
    if has_stage and "aerodynamics" in data:
        raise _error(source, "[aerodynamics] cannot be given with [[stage]]: each stage has its "
                             "own ([stage.aerodynamics] under its [[stage]])")
    stages: tuple = ()
    payload = None
    if has_stage:
        tables = data["stage"]
        if isinstance(tables, Mapping):
            raise _error(source, "[stage] must be an array of tables: write [[stage]] (one per "
                                 "stage, bottom first)")
        if not isinstance(tables, (list, tuple)) or not tables:
            raise _error(source, "[[stage]] must be one or more tables")
        names: list[str] = []
        out = []
        for i, t in enumerate(tables):
            st = _parse_stage(source, i, len(tables), t, base_dir, names)
            names.append(st.name)
            out.append(st)
        stages = tuple(out)
        if "payload" not in data:
            raise _error(source, "[[stage]] needs a [payload] section (mass_kg: what flies on "
                                 "after the last separation)")
        payload = _parse_payload(source, data["payload"], stages[-1].separates)
    guidance = _parse_guidance(source, data["guidance"]) if "guidance" in data else None
    rail = None
    if rail_given:
        rail = _number(source, "[launch] rail_length_m", launch["rail_length_m"], RAIL_RANGE)
    ground = 0.0
    if ground_given:
        ground = _number(source, "[earth] ground_height_m", earth["ground_height_m"],
                         HEIGHT_RANGE)
    mode = "stages" if has_stage else "vehicle"
    chutes = (_parse_parachutes(source, data["parachute"], mode, stages)
              if "parachute" in data else ())
    return VehicleSpec(mode=mode, stages=stages, payload=payload, guidance=guidance,
                       rail_length_m=rail, ground_height_m=ground,
                       ground_height_given=ground_given, parachutes=chutes)


def payload_casualty_area(source: str, data: Mapping) -> float | None:
    """``[payload] casualty_area_m2`` of a scenario without ``[[stage]]`` (a risk input only: it
    changes no flight), or None. Any other ``[payload]`` key needs ``[[stage]]``."""
    if "payload" not in data or "stage" in data:
        return None
    table = data["payload"]
    _check_keys(source, "[payload]", table, PAYLOAD_KEYS)
    other = [k for k in table if k != "casualty_area_m2"]
    if other:
        raise _error(source, f"[payload] {other[0]} needs [[stage]] sections (with [vehicle], "
                             "[payload] may give casualty_area_m2 only)")
    if "casualty_area_m2" not in table:
        return None
    return _number(source, "[payload] casualty_area_m2", table["casualty_area_m2"],
                   PAYLOAD_RANGES["casualty_area_m2"])


def launch_defaults(spec: VehicleSpec | None, launch_in: Mapping) -> dict:
    """Defaults of ``[launch]`` that the vehicle sections change: speed_mps 0 on a rail, and
    altitude_m ground_height_m + 0.001 with a ground height."""
    out = {}
    if spec is None:
        return out
    if spec.rail_length_m is not None and "speed_mps" not in launch_in:
        out["speed_mps"] = 0.0
    if spec.ground_height_given and "altitude_m" not in launch_in:
        out["altitude_m"] = spec.ground_height_m + 0.001
    return out


def first_ignition_s(spec: VehicleSpec) -> float:
    return spec.stages[0].ignition_delay_s if spec.mode == "stages" else 0.0


def check_launch(source: str, spec: VehicleSpec, launch: Mapping[str, float]) -> None:
    """The rules between the vehicle sections and the ``[launch]`` values: a rail starts at rest;
    a launch at rest without a rail needs a guidance table covering stage 1's ignition; the launch
    height is not below the ground."""
    if launch["altitude_m"] < spec.ground_height_m:
        raise _error(source, f"[launch] altitude_m = {format_number(launch['altitude_m'])} is "
                             f"below [earth] ground_height_m = "
                             f"{format_number(spec.ground_height_m)}")
    if spec.rail_length_m is not None:
        if launch["speed_mps"] != 0.0:
            raise _error(source, f"[launch] speed_mps = {format_number(launch['speed_mps'])} "
                                 "with rail_length_m: a rail launch starts at rest (speed_mps 0)")
        return
    if launch["speed_mps"] == 0.0:
        t_ign = first_ignition_s(spec)
        if spec.guidance is None or not spec.guidance.covers(t_ign):
            raise _error(source, "[launch] speed_mps = 0 without a rail: the thrust direction "
                                 "at ignition is undefined (give rail_length_m, a [guidance] "
                                 f"table covering the first ignition at t = "
                                 f"{format_number(t_ign)} s, or a speed > 0)")


def thrust_follows_air_at_launch(spec: VehicleSpec | None) -> bool:
    """Whether the thrust follows the air-relative velocity at t = 0 (then the wind's lift-off
    rule applies): no rail and no guidance covering t = 0."""
    if spec is None:
        return True
    return spec.rail_length_m is None and (spec.guidance is None or not spec.guidance.covers(0.0))


def model_config(base: ModelConfig, spec: VehicleSpec | None) -> ModelConfig:
    return base if spec is None else base._replace(**spec.model_fields())


# --------------------------------------------------------------------------------------------
# Input names: "stage.NAME.KEY", "payload.KEY", "parachute.NAME.KEY", rail_length_m
# --------------------------------------------------------------------------------------------


def dispersion_range(name: str) -> NumericRange | None:
    """The range a drawn value of a vehicle input must keep (None: not a vehicle input)."""
    return vehicle_range(name)


def dispersion_keys(spec: VehicleSpec) -> tuple[str, ...]:
    """Every vehicle dispersion key of a scenario, in a stable order."""
    out = []
    if spec.mode == "stages":
        for s in spec.stages:
            for k in STAGE_DISPERSION_KEYS:
                if k == "cd" and s.cd is None:
                    continue
                out.append(f"stage.{s.name}.{k}")
        out += [f"payload.{k}" for k in PAYLOAD_DISPERSION_KEYS]
    for c in spec.parachutes:
        out += [f"parachute.{c.name}.{k}" for k in PARACHUTE_DISPERSION_KEYS]
    if spec.rail_length_m is not None:
        out.append("rail_length_m")
    return tuple(out)


def default_dispersion(spec: VehicleSpec) -> dict:
    """With ``[[stage]]``: azimuth 0.05 deg, elevation 0.01 deg, each stage's cd_scale 0.01."""
    out = {"azimuth_deg": 0.05, "elevation_deg": 0.01}
    out.update({f"stage.{s.name}.cd_scale": 0.01 for s in spec.stages})
    return out


def nominal_value(spec: VehicleSpec, name: str) -> float:
    """The scenario's value of a vehicle input (scales 1)."""
    parts = name.split(".")
    if name == "rail_length_m":
        return float(spec.rail_length_m)
    if parts[0] == "payload":
        return float(getattr(spec.payload, parts[1]) or 0.0)
    if parts[0] == "parachute":
        return float(getattr(spec.parachutes[spec.parachute_names.index(parts[1])], parts[2]))
    st = spec.stages[spec.stage_names.index(parts[1])]
    key = parts[2]
    if key in ("cd_scale", "thrust_scale", "isp_scale"):
        return 1.0
    if key == "spent_cd":
        return float(st.spent_cd)
    return float(getattr(st, key))


def check_dispersion(source: str, table: Mapping, spec: VehicleSpec | None) -> None:
    """The ``[dispersion]`` rules of the vehicle sections: nested (unquoted dotted) keys, names of
    stages or parachutes that do not exist, ``[vehicle]`` keys with ``[[stage]]``, ``cd`` of a
    stage with a table, ``speed_mps`` on a rail, and one-sigma values beyond a key's physical
    range."""
    for key, value in table.items():
        if key in ("stage", "payload", "parachute") and isinstance(value, Mapping):
            inner = _first_leaf(value)
            raise _error(source, f"[dispersion] {key}.{inner} must be quoted: "
                                 f"\"{key}.{inner}\" = ... (an unquoted dotted key makes "
                                 "nested tables)")
    if spec is None:
        for key in table:
            if "." in key or key == "rail_length_m":
                raise _error(source, f"[dispersion] {key} needs [[stage]] or [[parachute]] "
                                     f"sections or a rail (unknown key)")
        return
    keys = set(dispersion_keys(spec))
    for key, value in table.items():
        if key == "correlation":
            continue
        if spec.mode == "stages" and key in VEHICLE_KEYS:
            raise _error(source, f"[dispersion] {key} is a [vehicle] key, and the vehicle is "
                                 f"given by [[stage]] (disperse \"stage.NAME.{key}\" or the "
                                 "stage's keys)")
        if key == "speed_mps" and spec.rail_length_m is not None:
            raise _error(source, "[dispersion] speed_mps cannot be dispersed on a rail (the "
                                 "launch starts at rest); disperse rail_length_m")
        if "." in key or key == "rail_length_m":
            if key not in keys:
                parts = key.split(".")
                if len(parts) == 3 and parts[0] == "stage" and parts[1] in spec.stage_names:
                    st = spec.stages[spec.stage_names.index(parts[1])]
                    if parts[2] == "cd" and st.cd is None:
                        raise _error(source, f"[dispersion] {key} cannot be dispersed: the "
                                             f"stage has a cd table (disperse "
                                             f"\"stage.{parts[1]}.cd_scale\")")
                    raise _error(source, f"unknown key [dispersion] \"{key}\""
                                         f"{sections._suggest(key, sorted(keys))} (a stage "
                                         f"disperses {', '.join(STAGE_DISPERSION_KEYS)})")
                if len(parts) == 3 and parts[0] == "stage":
                    raise _error(source, f"[dispersion] \"{key}\": there is no stage named "
                                         f"\"{parts[1]}\" (stages: "
                                         f"{', '.join(spec.stage_names)})")
                if (len(parts) == 3 and parts[0] == "parachute"
                        and parts[1] in spec.parachute_names):
                    raise _error(source, f"unknown key [dispersion] \"{key}\" (a parachute "
                                         f"disperses {', '.join(PARACHUTE_DISPERSION_KEYS)})")
                if len(parts) == 3 and parts[0] == "parachute":
                    known = ", ".join(spec.parachute_names) or "none"
                    raise _error(source, f"[dispersion] \"{key}\": there is no parachute named "
                                         f"\"{parts[1]}\" (parachutes: {known})")
                raise _error(source, f"unknown key [dispersion] \"{key}\""
                                     f"{sections._suggest(key, sorted(keys))}")
            _check_sigma(source, key, value, nominal_value(spec, key), dispersion_range(key))


def _first_leaf(d):
    parts = []
    while isinstance(d, Mapping) and d:
        k = next(iter(d))
        parts.append(str(k))
        d = d[k]
        if isinstance(d, Mapping) and set(d) <= {"normal", "uniform"}:
            break
    return ".".join(parts)


def _check_sigma(source, key, value, nominal, allowed):
    """One-sigma beyond the key's physical range: nominal +- sigma must stay inside it."""
    sigma = value.get("normal") if isinstance(value, Mapping) else value
    if not _is_number(sigma) or allowed is None:
        return
    s = float(sigma)
    if not math.isfinite(s) or s < 0.0:
        return
    for x in (nominal - s, nominal + s):
        if not allowed.contains(x):
            raise _error(source, f"[dispersion] \"{key}\" = {format_number(sigma)}: one sigma "
                                 f"from the nominal {format_number(nominal)} reaches "
                                 f"{format_number(x)}, outside the key's range "
                                 f"{allowed.describe()}")


def sensitivity_inputs(spec: VehicleSpec | None) -> tuple[str, ...] | None:
    """``sensitivity``'s inputs with ``[[stage]]`` (None: the default inputs)."""
    if spec is None or spec.mode != "stages":
        return None
    out = ["azimuth_deg", "elevation_deg",
           "rail_length_m" if spec.rail_length_m is not None else "speed_mps"]
    for s in spec.stages:
        for k in ("dry_mass_kg", "propellant_mass_kg", "thrust_scale", "isp_scale"):
            out.append(f"stage.{s.name}.{k}")
        out.append(f"stage.{s.name}.{'cd' if s.cd is not None else 'cd_scale'}")
    return tuple(out)


def files_of(spec: VehicleSpec | None) -> tuple:
    """``sections.FileRecord`` of every file the vehicle sections read."""
    if spec is None:
        return ()
    out = []
    for s in spec.stages:
        if s.motor is not None:
            out.append(sections.FileRecord(f"stage.{s.name}.motor_file", s.motor.path,
                                           s.motor.sha256))
        if s.aerodynamics is not None:
            out.extend(s.aerodynamics.files)
    return tuple(out)


def features_of(spec: VehicleSpec | None) -> tuple[str, ...]:
    """The vehicle features (``FEATURES``) a scenario uses, with the section that names each."""
    if spec is None:
        return ()
    used = {"stages": spec.mode == "stages", "guidance": spec.guidance is not None,
            "rail": spec.rail_length_m is not None, "ground_height": spec.ground_height_given,
            "parachutes": bool(spec.parachutes)}
    return tuple(f for f in FEATURES if used[f])


_FEATURE_SECTIONS = {"stages": "[[stage]]", "guidance": "[guidance]",
                     "rail": "[launch] rail_length_m", "ground_height": "[earth] ground_height_m",
                     "parachutes": "[[parachute]]"}


def refuse_unflown(source: str, spec: VehicleSpec | None) -> None:
    """A feature the kernel does not fly yet (not in ``KERNEL_FLIES``): one line naming it."""
    flown = set(FEATURES) if KERNEL_FLIES is True else set(KERNEL_FLIES or ())
    for f in features_of(spec):
        if f not in flown:
            raise _error(source, f"{_FEATURE_SECTIONS[f]} is not flown yet by this version of "
                                 "rocketjax (the scenario is valid)")

