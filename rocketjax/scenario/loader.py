"""Scenario files: read, validate and hold the inputs of a rocketjax run.

A scenario is a TOML file (``tomllib``) with the optional sections ``[vehicle]``, ``[launch]``,
``[ground_station]``, ``[dispersion]`` (and ``[dispersion.correlation]``), ``[solver]``, and the
physics beyond the seed ``[earth]``, ``[atmosphere]``, ``[aerodynamics]`` and ``[wind]``
(``rocketjax.sections``), every key optional (docs/scenario.md): the empty file, or no file
(:func:`default_scenario`), is the seed report's flight. Bad input raises
:class:`ScenarioError`, one line naming the file and the ``[section] key``. A
:class:`Scenario` is frozen: :meth:`Scenario.params` gives the ``FlightParams`` the simulator
takes, :meth:`Scenario.replace` validated variants, and :meth:`Scenario.to_dict` a dict that
:func:`scenario_from_dict` reads back to an equal scenario.
"""

from __future__ import annotations

import dataclasses
import datetime
import difflib
import hashlib
import json
import math
import numbers
import os
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any

import numpy as np

from rocketjax.core.params import (
    LAUNCH_KEYS,
    NUMERIC_KEYS,
    SCALE_KEYS,
    SCALE_NOMINAL,
    SEED_GROUND_STATION,
    SEED_LAUNCH,
    SEED_VEHICLE,
    VEHICLE_KEYS,
    FlightParams,
    ModelConfig,
    SolverConfig,
    input_leaf,
    input_value,
)
from rocketjax.scenario import sections
from rocketjax.scenario import vehicle as vehicle_sections
from rocketjax.scenario.errors import ScenarioError
from rocketjax.scenario.ranges import (  # DEFAULT_DISPERSION: importable from here too
    DEFAULT_DISPERSION,
    DISPERSION_RANGES,
    NUMERIC_RANGES,
    SIGMA_AT_MOST_NOMINAL,
    SOLVER_RANGES,
    DispersionEntry,
    DispersionSpec,
    NumericRange,
    format_number,
    sigma_limit,
)
from rocketjax.scenario.ranges import describe_value as _describe

__all__ = [
    "DEFAULT_DISPERSION",
    "ScenarioError",
    "Scenario",
    "default_scenario",
    "load_scenario",
    "scenario_from_dict",
    "scenario_hash",
]

SECTIONS = ("vehicle", "launch", "ground_station", "dispersion", "solver", "earth", "atmosphere",
            "aerodynamics", "wind", "stage", "payload", "guidance", "parachute")
ARRAY_SECTIONS = ("stage", "parachute")  # arrays of tables: [[stage]], [[parachute]]
EARTH_MODELS = ("sphere", "wgs84")
DISPERSION_KEYS = NUMERIC_KEYS + SCALE_KEYS
GROUND_STATION_KEYS = ("latitude_deg", "longitude_deg", "altitude_m")
EPOCH_YEAR_RANGE = (1901, 2099)  # validity of the seed report's Julian-day formula


def _frozen_mapping(d: Mapping[str, Any]) -> Mapping[str, Any]:
    return MappingProxyType(dict(d))


@dataclass(frozen=True)
class Scenario:
    """A validated scenario. Build it with :func:`load_scenario` or :func:`scenario_from_dict`.

    Attributes:
        vehicle: The numeric ``[vehicle]`` keys (``params.VEHICLE_KEYS``), python floats.
        launch: The numeric ``[launch]`` keys (``params.LAUNCH_KEYS``), python floats; the epoch
            is held apart in ``epoch``.
        epoch: The launch epoch, naive UTC.
        ground_station: ``latitude_deg``, ``longitude_deg``, ``altitude_m`` of the tracking
            station, python floats.
        dispersion: The ``[dispersion]`` section.
        solver: The ``[solver]`` section, with ``solver.model`` the ``[earth]`` and
            ``[atmosphere]`` model choices.
        atmosphere: The ``[atmosphere]`` section (``sections.AtmosphereSpec``; "glenn" when
            absent).
        aerodynamics: The ``[aerodynamics]`` cd(Mach) table, or None.
        wind: The ``[wind]`` profile or ensemble, or None (still air).
        source: Where it came from: the file path, ``"<default>"`` or ``"<dict>"``. Not part of
            equality (a scenario read back from its ``to_dict()`` equals the original).
        source_file: The scenario file read (``sections.FileRecord``: path, SHA-256 of its
            bytes) for a scenario from :func:`load_scenario`, else None. Not part of equality.
    """

    vehicle: Mapping[str, float]
    launch: Mapping[str, float]
    epoch: datetime.datetime
    ground_station: Mapping[str, float]
    dispersion: DispersionSpec
    solver: SolverConfig
    source: str = field(default="<default>", compare=False)
    atmosphere: sections.AtmosphereSpec = sections.AtmosphereSpec()
    aerodynamics: sections.AerodynamicsSpec | None = None
    wind: sections.WindSpec | None = None
    source_file: sections.FileRecord | None = field(default=None, compare=False)
    vehicle_spec: vehicle_sections.VehicleSpec | None = None
    payload_casualty_area_m2: float | None = None  # [payload] beside [vehicle] (a risk input)

    def __post_init__(self):
        for name in ("vehicle", "launch", "ground_station"):
            object.__setattr__(self, name, _frozen_mapping(getattr(self, name)))

    def __reduce__(self):
        # MappingProxyType does not pickle; rebuild from plain dicts (for pickle and deepcopy).
        return (
            type(self),
            (
                dict(self.vehicle),
                dict(self.launch),
                self.epoch,
                dict(self.ground_station),
                self.dispersion,
                self.solver,
                self.source,
                self.atmosphere,
                self.aerodynamics,
                self.wind,
                self.source_file,
                self.vehicle_spec,
                self.payload_casualty_area_m2,
            ),
        )

    def __hash__(self) -> int:
        return hash(
            (
                tuple(self.vehicle.items()),
                tuple(self.launch.items()),
                self.epoch,
                tuple(self.ground_station.items()),
                self.dispersion,
                self.solver,
                self.atmosphere,
                self.aerodynamics,
                self.wind,
                self.vehicle_spec,
                self.payload_casualty_area_m2,
            )
        )

    @property
    def earth(self) -> str:
        """The ``[earth]`` model: "sphere" or "wgs84"."""
        return self.solver.model.earth

    @property
    def files(self) -> tuple:
        """Every file the scenario read (``sections.FileRecord``: section, path, SHA-256): the
        scenario file itself first (section "scenario"; none for a scenario from a dict), then the
        files of its sections (a wind, atmosphere or cd(Mach) CSV)."""
        out = (self.source_file,) if self.source_file is not None else ()
        out += tuple(self.atmosphere.files)
        for spec in (self.aerodynamics, self.wind):
            if spec is not None:
                out += tuple(spec.files)
        return out + vehicle_sections.files_of(self.vehicle_spec)

    @property
    def stage_names(self) -> tuple[str, ...]:
        """The stages' names, bottom first: ``("vehicle",)`` for a ``[vehicle]`` flown with the
        vehicle sections, ``()`` for the seed's model."""
        return () if self.vehicle_spec is None else self.vehicle_spec.stage_names

    @property
    def parachute_names(self) -> tuple[str, ...]:
        """The ``[[parachute]]`` canopies' names, in file order (``()`` without any)."""
        return () if self.vehicle_spec is None else self.vehicle_spec.parachute_names

    @property
    def body_names(self) -> tuple[str, ...]:
        """The bodies flown to impact: ``"payload"`` (the main flight), then each separating
        stage, bottom first; ``("payload",)`` for a ``[vehicle]`` flown with the vehicle
        sections, ``()`` for the seed's model."""
        return () if self.vehicle_spec is None else self.vehicle_spec.body_names

    def input_names(self) -> tuple[str, ...]:
        """Every numeric input of the scenario by its name: the ``[launch]`` keys, the
        ``[vehicle]`` keys (without ``[[stage]]``) and the vehicle inputs (``"stage.NAME.KEY"``,
        ``"payload.KEY"``, ``"parachute.NAME.KEY"``, ``rail_length_m``)."""
        spec = self.vehicle_spec
        out = tuple(LAUNCH_KEYS)
        if spec is None or spec.mode != "stages":
            out = tuple(VEHICLE_KEYS) + out
        if spec is not None:
            out += vehicle_sections.dispersion_keys(spec)
        return out

    def input_value(self, params: FlightParams, name: str) -> float:
        """The value of the input ``name`` in ``params`` (a dotted name reads its stage's or
        canopy's entry)."""
        return input_value(params, name, self.stage_names, self.parachute_names)

    def batch_leaves(self, values: Mapping[str, Any], base: FlightParams | None = None) -> dict:
        """``{field: array}`` for ``fly_batch`` from input values by name: a dotted stage input
        becomes its whole ``stage_*`` leaf, (n, S), with the stage's column set (the other
        columns from ``base``, default :meth:`params`), a canopy's input its ``parachute_*``
        leaf, (n, C), likewise; other names pass through."""
        base = self.params() if base is None else base
        out: dict[str, Any] = {}
        for name, value in values.items():
            leaf, index = input_leaf(name, self.stage_names, self.parachute_names)
            if index is None:
                out[leaf] = value
                continue
            v = np.asarray(value, np.float64)
            if leaf not in out:
                row = np.asarray(getattr(base, leaf), np.float64)
                out[leaf] = np.array(np.broadcast_to(row, v.shape + row.shape))
            out[leaf][..., index] = v
        return out

    def params(self) -> FlightParams:
        """The inputs of the nominal flight, python floats.

        ``gmst0_deg`` is the sidereal angle of ``epoch``, from ``rocketjax.timescales``.

        Returns:
            FlightParams: Every numeric ``[vehicle]`` and ``[launch]`` key, ``gmst0_deg``, the
            nominal scale factors (``density_scale`` from ``[atmosphere]``) and the tables of
            the sections present (NumPy arrays; empty tuples for absent sections).
        """
        from rocketjax.core import (
            timescales,  # lazy: keeps scenario validation free of the time module
        )

        gmst0 = float(timescales.gmst_deg(timescales.julian_day(self.epoch)))
        values = {**self.vehicle, **self.launch}
        extra: dict[str, Any] = {}
        if self.atmosphere.density_scale != SCALE_NOMINAL["density_scale"]:
            extra["density_scale"] = float(self.atmosphere.density_scale)
        if self.atmosphere.model == "table":
            extra.update(atm_altitude_m=self.atmosphere.altitude_m,
                         atm_density_kgpm3=self.atmosphere.density_kgpm3,
                         atm_temperature_k=self.atmosphere.temperature_k)
        if self.aerodynamics is not None:
            extra.update(aero_mach=self.aerodynamics.mach, aero_cd=self.aerodynamics.cd)
        if self.wind is not None:
            extra.update(wind_altitude_m=self.wind.altitude_m, wind_east_mps=self.wind.east_mps,
                         wind_north_mps=self.wind.north_mps)
        spec = self.vehicle_spec
        if spec is not None:
            extra.update(spec.leaves(self.launch))
            if spec.mode == "stages":  # no [vehicle]: its leaves are not flown
                values.update({k: math.nan for k in VEHICLE_KEYS})
        if self.payload_casualty_area_m2 is not None:
            extra["payload_casualty_area_m2"] = float(self.payload_casualty_area_m2)
        return FlightParams(**{k: float(values[k]) for k in NUMERIC_KEYS}, gmst0_deg=gmst0,
                            **extra)

    def replace(self, **numeric_overrides: float) -> Scenario:
        """A new scenario with some numeric ``[vehicle]``/``[launch]`` keys changed.

        The result is validated as a file would be (ranges, ``fuel_mass_kg < initial_mass_kg``);
        everything else, the source included, is kept.

        Args:
            **numeric_overrides: New values by scenario name, e.g. ``azimuth_deg=45.0``.

        Returns:
            Scenario: The changed scenario.

        Raises:
            ScenarioError: An override names no numeric key or is invalid.
        """
        data = self.to_dict()
        for key, value in numeric_overrides.items():
            if self.vehicle_spec is not None and key in vehicle_sections.dispersion_keys(
                    self.vehicle_spec):
                _replace_vehicle_input(data, key, value)
            elif key in VEHICLE_KEYS and not (self.vehicle_spec is not None
                                              and self.vehicle_spec.mode == "stages"):
                data["vehicle"][key] = value
            elif key in LAUNCH_KEYS:
                data["launch"][key] = value
            elif key == "density_scale":
                data.setdefault("atmosphere", {})["density_scale"] = value
            else:
                extra = " (the epoch is not a numeric key)" if key == "epoch" else ""
                raise ScenarioError(
                    self.source,
                    f"replace(): unknown numeric key {key}"
                    f"{_suggest(key, self.input_names())}{extra}",
                )
        return scenario_from_dict(data, source=self.source)

    def to_dict(self) -> dict:
        """Everything as a TOML-like dict (for ``summary.json`` and reproducibility).

        The epoch is written as an ISO-8601 string; a normal dispersion as its sigma, a uniform
        one as ``{"uniform": [low, high]}``; correlations under ``dispersion.correlation`` as
        ``"a,b": rho`` (omitted when there are none). ``scenario_from_dict(s.to_dict()) == s``.

        Returns:
            dict: Fresh nested dicts of plain python values (JSON- and TOML-serialisable).
        """
        dispersion: dict[str, Any] = {}
        for e in self.dispersion.entries:
            if e.kind == "normal":
                dispersion[e.name] = e.sigma
            elif e.kind == "member":
                dispersion[e.name] = "uniform"
            else:
                dispersion[e.name] = {"uniform": [e.low, e.high]}
        if self.dispersion.correlation:
            dispersion["correlation"] = {
                f"{a},{b}": rho for a, b, rho in self.dispersion.correlation
            }
        out = {
            "vehicle": dict(self.vehicle),
            "launch": {"epoch": self.epoch.isoformat(), **self.launch},
            "ground_station": dict(self.ground_station),
            "dispersion": dispersion,
            "solver": {k: getattr(self.solver, k) for k in SOLVER_RANGES},
        }
        # The sections beyond the seed only when they change something, so that a scenario
        # without them writes (and hashes) as it always did.
        if self.earth != "sphere":
            out["earth"] = {"model": self.earth}
        if self.atmosphere != sections.AtmosphereSpec():
            out["atmosphere"] = self.atmosphere.to_dict()
        if self.aerodynamics is not None:
            out["aerodynamics"] = self.aerodynamics.to_dict()
            out["vehicle"].pop("cd", None)  # [aerodynamics] replaces it
        if self.wind is not None:
            out["wind"] = self.wind.to_dict()
        spec = self.vehicle_spec
        if spec is not None:
            out.update(spec.to_dict())
            if spec.mode == "stages":
                out.pop("vehicle")
            if spec.rail_length_m is not None:
                out["launch"]["rail_length_m"] = spec.rail_length_m
            if spec.ground_height_given:
                out.setdefault("earth", {"model": self.earth})["ground_height_m"] = (
                    spec.ground_height_m)
        if self.payload_casualty_area_m2 is not None:
            out["payload"] = {"casualty_area_m2": self.payload_casualty_area_m2}
        return out


# --------------------------------------------------------------------------------------------
# Construction
# --------------------------------------------------------------------------------------------


def scenario_hash(scenario: Scenario) -> str:
    """SHA-256 of the scenario's canonical JSON (:meth:`Scenario.to_dict`, keys sorted)."""
    text = json.dumps(scenario.to_dict(), sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()


def default_scenario() -> Scenario:
    """The embedded default: the seed report's example.

    ``params.SEED_VEHICLE``, ``SEED_LAUNCH``, ``SEED_GROUND_STATION``, the default dispersion
    (:data:`DEFAULT_DISPERSION`) and ``SolverConfig()``.
    """
    return scenario_from_dict({}, source="<default>")


def load_scenario(path: str | os.PathLike | None) -> Scenario:
    """Read and validate a scenario file.

    Args:
        path: A TOML file, or ``None`` for :func:`default_scenario`.

    Returns:
        Scenario: The validated scenario, ``source`` the path as given.

    Raises:
        ScenarioError: A missing or unreadable file, malformed TOML, or any invalid content.
    """
    if path is None:
        return default_scenario()
    source = os.fspath(path)
    try:
        with open(source, "rb") as f:
            raw = f.read()
    except FileNotFoundError:
        raise ScenarioError(source, "no such file") from None
    except IsADirectoryError:
        raise ScenarioError(source, "is a directory, not a scenario file") from None
    except OSError as exc:
        raise ScenarioError(source, f"cannot read: {exc.strerror or exc}") from None
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ScenarioError(
            source, f"malformed TOML: not UTF-8 ({exc.reason} at byte {exc.start})"
        ) from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(source, f"malformed TOML: {exc}") from None
    record = sections.FileRecord("scenario", source, hashlib.sha256(raw).hexdigest())
    return dataclasses.replace(scenario_from_dict(data, source=source), source_file=record)


def scenario_from_dict(data: Mapping[str, Any], source: str = "<dict>") -> Scenario:
    """Validate a TOML-like dict (as ``tomllib`` gives, or :meth:`Scenario.to_dict` writes).

    The same rules as for a file; for the Python API. ``data`` is not modified.

    Args:
        data: ``{section: {key: value}}``; every section and key optional.
        source: Named in error messages and kept as ``Scenario.source``.

    Returns:
        Scenario: The validated scenario.

    Raises:
        ScenarioError: Any invalid content.
    """
    if not isinstance(data, Mapping):
        raise ScenarioError(source, f"a scenario must be a table, got {_describe(data)}")
    for name in data:
        if name not in SECTIONS:
            raise ScenarioError(
                source, f"unknown section [{name}]{_suggest(name, SECTIONS, '[{}]')}"
            )
        if name in ARRAY_SECTIONS:
            continue  # checked by the vehicle sections
        if not isinstance(data[name], Mapping):
            raise ScenarioError(source, f"[{name}] must be a table, got {_describe(data[name])}")

    vehicle_in = data.get("vehicle", {})
    launch_in = data.get("launch", {})
    station_in = data.get("ground_station", {})
    solver_in = data.get("solver", {})

    _check_keys(source, "vehicle", vehicle_in, VEHICLE_KEYS)
    _check_keys(source, "launch", launch_in, ("epoch",) + LAUNCH_KEYS + ("rail_length_m",))
    _check_keys(source, "ground_station", station_in, GROUND_STATION_KEYS)
    _check_keys(source, "solver", solver_in, tuple(SOLVER_RANGES))
    earth = _earth(source, data.get("earth", {}))
    base_dir = sections.base_dir_for(source if source not in ("<dict>", "<default>") else None)
    vspec = vehicle_sections.parse_vehicle_sections(source, data, base_dir)
    casualty = vehicle_sections.payload_casualty_area(source, data)
    atmosphere, aerodynamics, wind = sections.parse_air_sections(source, data, base_dir)
    sections.check_vehicle_cd(source, vehicle_in, aerodynamics)

    vehicle = {
        k: _number(source, "vehicle", k, vehicle_in.get(k, SEED_VEHICLE[k]), NUMERIC_RANGES[k])
        for k in VEHICLE_KEYS
    }
    if vspec is not None and vspec.mode == "stages":
        vehicle = {}  # [[stage]] replaces [vehicle]
    elif not vehicle["fuel_mass_kg"] < vehicle["initial_mass_kg"]:
        raise ScenarioError(
            source,
            f"[vehicle] fuel_mass_kg = {format_number(vehicle['fuel_mass_kg'])} must be less than "
            f"initial_mass_kg = {format_number(vehicle['initial_mass_kg'])}",
        )
    launch_ranges = dict(NUMERIC_RANGES)
    launch_seed = {**SEED_LAUNCH, **vehicle_sections.launch_defaults(vspec, launch_in)}
    if vspec is not None:
        # a launch at rest is allowed where the thrust direction is defined there (checked
        # below); a ground height lowers the lowest launch height to it
        launch_ranges["speed_mps"] = NumericRange(0.0, 20000.0, high_closed=False)
        low = min(0.0, vspec.ground_height_m)
        launch_ranges["altitude_m"] = NumericRange(low, 1.0e6, high_closed=False)
    launch = {
        k: _number(source, "launch", k, launch_in.get(k, launch_seed[k]), launch_ranges[k])
        for k in LAUNCH_KEYS
    }
    if vspec is not None:
        vehicle_sections.check_launch(source, vspec, launch)
    epoch = _epoch(source, launch_in.get("epoch", SEED_LAUNCH["epoch"]))
    station_default = dict(SEED_GROUND_STATION)
    if "ground_station" not in data and any(
            launch[k] != SEED_LAUNCH[k] for k in ("latitude_deg", "longitude_deg")):
        # no [ground_station], and the launch is not the seed's site: the station is at the
        # launch site (the seed's station, 4.6 km from its site, would be anywhere on Earth)
        station_default = {k: launch[k] for k in GROUND_STATION_KEYS}
    station = {
        k: _number(
            source,
            "ground_station",
            k,
            station_in.get(k, station_default[k]),
            launch_ranges[k],  # a ground height below 0 lowers the station's lowest height too
        )
        for k in GROUND_STATION_KEYS
    }
    solver = _solver(source, solver_in)._replace(model=vehicle_sections.model_config(
        ModelConfig(earth=earth, atmosphere=atmosphere.model), vspec))
    if "dispersion" in data:
        disp_in = data["dispersion"]
    elif vspec is not None and vspec.mode == "stages":
        disp_in = vehicle_sections.default_dispersion(vspec)
    else:
        disp_in = sections.default_dispersion(aerodynamics)
    if isinstance(disp_in, Mapping):
        sections.check_dispersion_keys(source, disp_in, aerodynamics, wind)
        vehicle_sections.check_dispersion(source, disp_in, vspec)
    extra_keys = () if vspec is None else vehicle_sections.dispersion_keys(vspec)
    nominal = ({**vehicle, **launch, **SCALE_NOMINAL,
                "density_scale": float(atmosphere.density_scale)}
               if "dispersion" in data else None)  # the default dispersion is not checked
    dispersion = _dispersion(source, disp_in, wind, extra_keys, nominal)
    if vspec is not None:
        dispersion = dataclasses.replace(dispersion, stage_names=vspec.stage_names,
                                         parachute_names=vspec.parachute_names)
    # in still air any launch speed above 0 is allowed (the seed's rule); the lift-off rule
    # holds where the thrust follows the air-relative velocity at t = 0
    if wind is not None and vehicle_sections.thrust_follows_air_at_launch(vspec):
        sections.check_liftoff(source, launch, wind)
    vehicle_sections.refuse_unflown(source, vspec)
    return Scenario(
        vehicle=vehicle,
        launch=launch,
        epoch=epoch,
        ground_station=station,
        dispersion=dispersion,
        solver=solver,
        source=str(source),
        atmosphere=atmosphere,
        aerodynamics=aerodynamics,
        wind=wind,
        vehicle_spec=vspec,
        payload_casualty_area_m2=casualty,
    )


def _replace_vehicle_input(data: dict, key: str, value: float) -> None:
    """Set a vehicle input (``"stage.NAME.KEY"``, ``"payload.KEY"``, ``"parachute.NAME.KEY"``,
    ``rail_length_m``) in a scenario dict (``Scenario.to_dict``). A stage's scales have no key of
    their own in the file: they are refused here (give them as dispersions or batch values)."""
    parts = key.split(".")
    if key == "rail_length_m":
        data["launch"]["rail_length_m"] = value
    elif parts[0] == "payload":
        data["payload"][parts[1]] = value
    elif parts[0] == "parachute":
        table = next(t for t in data["parachute"] if t["name"] == parts[1])
        table[parts[2]] = value
    else:
        if parts[2] in ("cd_scale", "thrust_scale", "isp_scale"):
            raise ScenarioError("<replace>", f"replace(): {key} is a scale with no scenario key "
                                             "(batch it instead)")
        table = next(t for t in data["stage"] if t["name"] == parts[1])
        table[parts[2]] = value


def _earth(source: str, table: Mapping) -> str:
    """The ``[earth]`` section's model: "sphere" (default) or "wgs84"."""
    _check_keys(source, "earth", table, ("model", "ground_height_m"))
    model = table.get("model", "sphere")
    if not isinstance(model, str) or model not in EARTH_MODELS:
        shown = f'"{model}"' if isinstance(model, str) else _describe(model)
        hint = _suggest(model, EARTH_MODELS) if isinstance(model, str) else ""
        raise ScenarioError(source, f"[earth] model = {shown} is not a model (one of "
                                    f"{', '.join(EARTH_MODELS)}){hint}")
    return model


# --------------------------------------------------------------------------------------------
# Validation helpers
# --------------------------------------------------------------------------------------------


def _suggest(name: str, candidates, template: str = "{}") -> str:
    """`` (did you mean X?)`` for the closest candidate, or empty."""
    candidates = list(candidates)
    by_lower = {c.lower(): c for c in candidates}
    close = difflib.get_close_matches(str(name).lower(), list(by_lower), n=1, cutoff=0.6)
    return f" (did you mean {template.format(by_lower[close[0]])}?)" if close else ""


def _check_keys(source: str, section: str, table: Mapping, allowed) -> None:
    """Raise on the first key of ``table`` not in ``allowed``, with a suggestion."""
    for key in table:
        if key in allowed:
            continue
        hint = _suggest(key, allowed)
        if not hint:
            for other, keys in (
                ("vehicle", VEHICLE_KEYS),
                ("launch", ("epoch",) + LAUNCH_KEYS),
                ("solver", tuple(SOLVER_RANGES)),
            ):
                if other != section and key in keys:
                    hint = f" (it belongs in [{other}])"
                    break
        raise ScenarioError(source, f"unknown key [{section}] {key}{hint}")


def _is_number(value: Any) -> bool:
    return isinstance(value, numbers.Real) and not isinstance(value, (bool, np.bool_))


def _finite(source: str, where: str, value: Any, what: str = "a number") -> float:
    """``value`` as a finite python float, or raise naming ``where``."""
    if not _is_number(value):
        raise ScenarioError(source, f"{where} must be {what}, got {_describe(value)}")
    x = float(value)
    if not math.isfinite(x):
        raise ScenarioError(source, f"{where} must be finite, got {format_number(x)}")
    return x


def _number(source: str, section: str, key: str, value: Any, allowed: NumericRange) -> float:
    """A finite float in its physical range."""
    where = f"[{section}] {key}"
    x = _finite(source, where, value)
    if not allowed.contains(x):
        raise ScenarioError(
            source, f"{where} = {format_number(value)} must be {allowed.describe()}"
        )
    return x


def _epoch(source: str, value: Any) -> datetime.datetime:
    """A TOML datetime or an ISO-8601 string, as naive UTC, years 1901..2099."""
    where = "[launch] epoch"
    if isinstance(value, datetime.datetime):
        t = value
    elif isinstance(value, datetime.date):
        raise ScenarioError(
            source,
            f"{where} must be a date and time (e.g. 2021-01-11T09:15:30), got {_describe(value)}",
        )
    elif isinstance(value, datetime.time):
        raise ScenarioError(
            source,
            f"{where} must be a date and time (e.g. 2021-01-11T09:15:30), got {_describe(value)}",
        )
    elif isinstance(value, str):
        text = value.strip()
        try:
            datetime.date.fromisoformat(text)
        except ValueError:
            pass
        else:
            raise ScenarioError(
                source,
                f"{where} must be a date and time (e.g. 2021-01-11T09:15:30), got "
                f"{_describe(value)}",
            )
        try:
            t = datetime.datetime.fromisoformat(text)
        except ValueError:
            raise ScenarioError(
                source,
                f"{where} must be an ISO-8601 date and time (e.g. 2021-01-11T09:15:30), got "
                f"{_describe(value)}",
            ) from None
    else:
        raise ScenarioError(
            source, f"{where} must be a TOML datetime or an ISO-8601 string, got {_describe(value)}"
        )
    if t.utcoffset() is not None:
        try:
            t = t.astimezone(datetime.UTC).replace(tzinfo=None)
        except OverflowError:
            raise ScenarioError(source, f"{where} = {value} is out of range") from None
    else:
        t = t.replace(tzinfo=None)
    lo, hi = EPOCH_YEAR_RANGE
    if not lo <= t.year <= hi:
        raise ScenarioError(
            source,
            f"{where} = {t.isoformat()} (UTC) must lie in the years {lo}..{hi} "
            "(the range of the Julian-day formula)",
        )
    return t


def _solver(source: str, table: Mapping) -> SolverConfig:
    """The ``[solver]`` section: SolverConfig defaults for missing keys."""
    defaults = SolverConfig()
    values = {}
    for key, (kind, allowed) in SOLVER_RANGES.items():
        where = f"[solver] {key}"
        if key not in table:
            values[key] = getattr(defaults, key)
            continue
        value = table[key]
        if kind is bool:
            if not isinstance(value, (bool, np.bool_)):
                raise ScenarioError(source, f"{where} must be a boolean, got {_describe(value)}")
            values[key] = bool(value)
            continue
        if kind is int:
            if not isinstance(value, numbers.Integral) or isinstance(value, (bool, np.bool_)):
                raise ScenarioError(source, f"{where} must be an integer, got {_describe(value)}")
            x = int(value)
        else:
            x = _finite(source, where, value)
        if not allowed.contains(x):
            raise ScenarioError(
                source, f"{where} = {format_number(value)} must be {allowed.describe()}"
            )
        values[key] = x
    return SolverConfig(**values)


def _dispersion(source: str, table: Mapping, wind=None, extra_keys=(),
                nominal=None) -> DispersionSpec:
    """The ``[dispersion]`` section (see :class:`DispersionEntry`). ``extra_keys``: the vehicle
    inputs of the scenario (``"stage.NAME.KEY"``, ``"payload.KEY"``, ``rail_length_m``); a
    normal entry's one-sigma is at most ``ranges.sigma_limit`` of the key (``nominal``: the
    nominal values by key)."""
    if not isinstance(table, Mapping):
        raise ScenarioError(source, f"[dispersion] must be a table, got {_describe(table)}")
    keys = DISPERSION_KEYS + tuple(extra_keys)
    for key in table:
        if key == "correlation" or key in keys:
            continue
        if key == "epoch":
            raise ScenarioError(
                source,
                "[dispersion] epoch cannot be dispersed (only numeric [vehicle] and [launch] keys)",
            )
        hint = _suggest(key, DISPERSION_KEYS + ("correlation",))
        raise ScenarioError(source, f"unknown key [dispersion] {key}{hint}")

    entries = []
    for key in keys:  # stable order
        if key not in table:
            continue
        if key == "wind_member":  # checked by sections.check_dispersion_keys
            entries.append(DispersionEntry(name=key, kind="member", low=0.0,
                                           high=float(wind.n_members)))
        else:
            entries.append(_dispersion_entry(source, key, table[key]))
            if nominal is not None:
                _check_sigma(source, entries[-1], table[key], nominal.get(key))
    names = [e.name for e in entries]

    correlation = []
    corr_in = table.get("correlation", {})
    if not isinstance(corr_in, Mapping):
        raise ScenarioError(
            source,
            f'[dispersion] correlation must be a table of "a,b" = rho, got {_describe(corr_in)}',
        )
    seen: dict[tuple[str, str], str] = {}
    for pair, rho in corr_in.items():
        where = f'[dispersion.correlation] "{pair}"'
        parts = [p.strip() for p in str(pair).split(",")]
        if len(parts) != 2 or not all(parts):
            raise ScenarioError(source, f'{where}: a key must name two dispersed keys as "a,b"')
        for p in parts:
            if p == "wind_member":
                raise ScenarioError(source, f"{where}: wind_member (an ensemble member) cannot "
                                            "be correlated")
            if p not in names:
                if p in keys:
                    raise ScenarioError(
                        source, f"{where}: {p} is not dispersed (give it a [dispersion] entry)"
                    )
                raise ScenarioError(
                    source, f"{where}: unknown key {p}{_suggest(p, names or keys)}"
                )
        a, b = parts
        if a == b:
            raise ScenarioError(source, f"{where}: a key cannot be correlated with itself")
        x = _finite(source, where, rho)
        if not -1.0 <= x <= 1.0:
            raise ScenarioError(source, f"{where} = {format_number(rho)} must be in [-1, 1]")
        ia, ib = sorted((names.index(a), names.index(b)))
        canon = (names[ia], names[ib])
        if canon in seen:
            raise ScenarioError(source, f'{where}: the pair is already given as "{seen[canon]}"')
        seen[canon] = str(pair)
        correlation.append((ia, ib, x))
    correlation.sort()
    spec = DispersionSpec(
        entries=tuple(entries),
        correlation=tuple((names[ia], names[ib], x) for ia, ib, x in correlation),
    )
    if spec.correlation:
        try:
            np.linalg.cholesky(spec.correlation_matrix())
        except np.linalg.LinAlgError:
            raise ScenarioError(
                source, "[dispersion.correlation] matrix is not positive definite"
            ) from None
    return spec


def _dispersion_entry(source: str, key: str, value: Any) -> DispersionEntry:
    """One ``[dispersion]`` value: sigma, ``{normal = sigma}`` or ``{uniform = [low, high]}``."""
    where = f"[dispersion] {key}"
    usage = "a one-sigma number, { normal = sigma } or { uniform = [low, high] }"
    if isinstance(value, Mapping):
        if len(value) != 1 or next(iter(value)) not in ("normal", "uniform"):
            keys = ", ".join(str(k) for k in value) or "nothing"
            raise ScenarioError(source, f"{where} must be {usage}, got a table of {keys}")
        kind, arg = next(iter(value.items()))
        if kind == "normal":
            return _normal(source, f"{where}.normal", key, arg)
        if not isinstance(arg, (list, tuple)) or len(arg) != 2:
            raise ScenarioError(
                source, f"{where}.uniform must be an array [low, high], got {_describe(arg)}"
            )
        low = _finite(source, f"{where}.uniform low", arg[0])
        high = _finite(source, f"{where}.uniform high", arg[1])
        if not low < high:
            raise ScenarioError(
                source,
                f"{where}.uniform = [{format_number(arg[0])}, {format_number(arg[1])}] must have "
                "low < high",
            )
        allowed = vehicle_sections.dispersion_range(key) or DISPERSION_RANGES[key]
        for bound, x in (("low", low), ("high", high)):
            if not allowed.contains(x):
                raise ScenarioError(
                    source,
                    f"{where}.uniform {bound} = {format_number(x)} must be {allowed.describe()} "
                    f"(uniform bounds are absolute values of {key})",
                )
        return DispersionEntry(name=key, kind="uniform", low=low, high=high)
    if _is_number(value):
        return _normal(source, where, key, value)
    raise ScenarioError(source, f"{where} must be {usage}, got {_describe(value)}")


def _check_sigma(source: str, entry: DispersionEntry, value: Any, nominal) -> None:
    """Refuse a normal entry's one-sigma beyond its key's limit (``ranges.sigma_limit``)."""
    if entry.kind != "normal":
        return
    key = entry.name
    limit = sigma_limit(key, nominal)
    if entry.sigma <= limit:
        return
    where = f"[dispersion] {key}" + (".normal" if isinstance(value, Mapping) else "")
    shown = format_number(entry.sigma)
    if key in SIGMA_AT_MOST_NOMINAL:
        raise ScenarioError(
            source, f"{where} = {shown} is beyond the key's physical range: a one-sigma must be "
                    f"at most the nominal {key} ({format_number(limit)}; a larger one puts more "
                    "than 16 % of the draws at or below zero)")
    raise ScenarioError(
        source, f"{where} = {shown} is beyond the key's physical range: a one-sigma must be at "
                f"most {format_number(limit)} {_UNITS.get(key.rsplit('_', 1)[-1], '')}".rstrip())


_UNITS = {"deg": "deg", "m": "m", "mps": "m/s"}


def _normal(source: str, where: str, key: str, value: Any) -> DispersionEntry:
    sigma = _finite(source, where, value, "a number (one-sigma)")
    if sigma < 0.0:
        raise ScenarioError(source, f"{where} = {format_number(value)} must be >= 0 (a one-sigma)")
    return DispersionEntry(name=key, kind="normal", sigma=sigma)
