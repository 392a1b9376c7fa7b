"""Parameter pytrees: what one flight depends on, and the static solver settings.

``FlightParams`` holds every numeric ``[vehicle]`` and ``[launch]`` key of a scenario under its
scenario name (units in the names, degrees at this edge only), the sidereal angle of the launch
epoch, the scale factors of the physics beyond the seed (``density_scale``, ``cd_scale``,
``wind_scale``, ``wind_direction_deg``, ``wind_member``) and the tables of the ``[atmosphere]``,
``[aerodynamics]`` and ``[wind]`` sections, and the vehicle sections (``stage_*``, ``payload_*``,
``guidance_*``, ``rail_length_m``, ``ground_height_m``), each field prefixed by its section (empty
arrays when the section is absent). Every field is a leaf, so any subset can be batched with
``vmap`` or differentiated. ``SolverConfig`` is hashable and passed statically: it fixes shapes,
step counts and (``ModelConfig``) the choice of Earth, atmosphere and vehicle models.
"""

from typing import NamedTuple

import numpy as np

VEHICLE_KEYS = (
    "cd",
    "reference_area_m2",
    "exhaust_velocity_mps",
    "initial_mass_kg",
    "fuel_mass_kg",
    "mass_flow_kgps",
)
LAUNCH_KEYS = (
    "latitude_deg",
    "longitude_deg",
    "altitude_m",
    "speed_mps",
    "azimuth_deg",
    "elevation_deg",
)
NUMERIC_KEYS = VEHICLE_KEYS + LAUNCH_KEYS
# Scale factors of the physics beyond the seed: FlightParams leaves and dispersion keys.
SCALE_KEYS = ("density_scale", "cd_scale", "wind_scale", "wind_direction_deg", "wind_member")
SCALE_NOMINAL = {"density_scale": 1.0, "cd_scale": 1.0, "wind_scale": 1.0,
                 "wind_direction_deg": 0.0, "wind_member": 0.0}
# Table leaves, by section (empty arrays when the section is absent).
TABLE_KEYS = ("atm_altitude_m", "atm_density_kgpm3", "atm_temperature_k", "aero_mach", "aero_cd",
              "wind_altitude_m", "wind_east_mps", "wind_north_mps")
# The vehicle sections' leaves ([[stage]], [payload], [guidance], rail, ground height).
STAGE_LEAF_KEYS = ("dry_mass_kg", "propellant_mass_kg", "cd", "cd_scale", "reference_area_m2",
                   "aero_mach", "aero_cd", "mass_flow_kgps", "exhaust_velocity_mps",
                   "thrust_time_s", "thrust_n", "thrust_scale", "isp_scale",
                   "nozzle_exit_area_m2", "reference_pressure_pa", "ignition_delay_s",
                   "separation_delay_s", "spent_cd", "spent_reference_area_m2",
                   "casualty_area_m2", "impact_height_m")
# [[parachute]]: one entry per canopy, in file order.
PARACHUTE_LEAF_KEYS = ("cd_area_m2", "lag_s", "trigger_value")
# A canopy's inputs by name ("parachute.NAME.KEY"); its trigger value is not one.
PARACHUTE_INPUT_KEYS = ("cd_area_m2", "lag_s")
# ModelConfig.parachutes triggers: "apogee", { altitude_m }, { after_s }, { after_burnout_s }.
PARACHUTE_TRIGGERS = ("apogee", "altitude", "after", "after_burnout")
VEHICLE_SECTION_KEYS = (tuple("stage_" + k for k in STAGE_LEAF_KEYS)
                        + ("payload_mass_kg", "payload_cd", "payload_reference_area_m2",
                           "payload_casualty_area_m2", "payload_impact_height_m",
                           "guidance_time_s", "guidance_elevation_deg", "guidance_azimuth_deg",
                           "guidance_azimuth_ref_deg", "guidance_elevation_ref_deg",
                           "rail_length_m", "ground_height_m")
                        + tuple("parachute_" + k for k in PARACHUTE_LEAF_KEYS))

# The seed report's example (Appendix A.9): the embedded default scenario.
SEED_VEHICLE = {
    "cd": 0.3,
    "reference_area_m2": 0.78,
    "exhaust_velocity_mps": 5000.0,
    "initial_mass_kg": 4500.0,
    "fuel_mass_kg": 3800.0,
    "mass_flow_kgps": 50.0,
}
SEED_LAUNCH = {
    "epoch": "2021-01-11T09:15:30",
    "latitude_deg": 41.0605,
    "longitude_deg": 29.0118,
    "altitude_m": 0.001,
    "speed_mps": 10.0,
    "azimuth_deg": 90.0,
    "elevation_deg": 60.0,
}
SEED_GROUND_STATION = {"latitude_deg": 41.1015, "longitude_deg": 29.0215, "altitude_m": 0.001}


class FlightParams(NamedTuple):
    """Inputs of one flight. Each field a scalar (or batched) leaf, float64."""

    cd: float  # drag coefficient [-]
    reference_area_m2: float  # [m^2]
    exhaust_velocity_mps: float  # [m/s]; thrust = mass_flow_kgps * exhaust_velocity_mps
    initial_mass_kg: float  # [kg]
    fuel_mass_kg: float  # [kg]; burnout at fuel_mass_kg / mass_flow_kgps
    mass_flow_kgps: float  # [kg/s]
    latitude_deg: float  # geocentric [deg]
    longitude_deg: float  # [deg]
    altitude_m: float  # above the sphere [m]
    speed_mps: float  # initial speed relative to the ground [m/s]
    azimuth_deg: float  # clockwise from north [deg]
    elevation_deg: float  # from the local horizontal [deg]
    gmst0_deg: float  # sidereal angle (GMST) of the launch epoch [deg]; ECEF->ECI at t = 0
    density_scale: float = 1.0  # multiplies the density of any atmosphere model [-]
    cd_scale: float = 1.0  # multiplies cd or the whole cd(Mach) table [-]
    wind_scale: float = 1.0  # multiplies both wind components at every altitude [-]
    wind_direction_deg: float = 0.0  # turns the wind clockwise seen from above [deg]
    wind_member: float = 0.0  # ensemble member flown (an integer value) [-]
    atm_altitude_m: tuple = ()  # "table" atmosphere: (n,) strictly increasing [m]
    atm_density_kgpm3: tuple = ()  # (n,) [kg/m^3], log-linear between rows
    atm_temperature_k: tuple = ()  # (n,) [K], linear between rows
    aero_mach: tuple = ()  # [aerodynamics]: (k,) Mach nodes, strictly increasing [-]
    aero_cd: tuple = ()  # (k,) drag coefficient at the nodes (replaces ``cd``) [-]
    wind_altitude_m: tuple = ()  # [wind]: (w,) node altitudes, strictly increasing [m]
    wind_east_mps: tuple = ()  # (members, w) air velocity toward the east [m/s]
    wind_north_mps: tuple = ()  # (members, w) toward the north [m/s]
    # The vehicle sections ([[stage]], [payload], [guidance], [launch] rail_length_m, [earth]
    # ground_height_m; ModelConfig.vehicle != "seed"). S stages (bottom first), K thrust-curve
    # points (padded by repeating a curve's last point), M cd(Mach) nodes (padded with +inf
    # nodes holding the last value), G guidance points; () when absent.
    stage_dry_mass_kg: tuple = ()  # (S,) [kg]
    stage_propellant_mass_kg: tuple = ()  # (S,) [kg]
    stage_cd: tuple = ()  # (S,) constant cd; 1 for a stage with a cd(Mach) table [-]
    stage_cd_scale: tuple = ()  # (S,) the stage's own cd scale, nominal 1 [-]
    stage_reference_area_m2: tuple = ()  # (S,) [m^2]
    stage_aero_mach: tuple = ()  # (S, M) cd(Mach) nodes; M = 0 without stage tables [-]
    stage_aero_cd: tuple = ()  # (S, M) cd at the nodes [-]
    stage_mass_flow_kgps: tuple = ()  # (S,) constant-thrust form; 0 for a curve [kg/s]
    stage_exhaust_velocity_mps: tuple = ()  # (S,) constant form; a curve's only checked [m/s]
    stage_thrust_time_s: tuple = ()  # (S, K) curve times from ignition; zeros for constant [s]
    stage_thrust_n: tuple = ()  # (S, K) curve thrust [N]
    stage_thrust_scale: tuple = ()  # (S,) s: a curve flies s F(s tau), constant mdot s [-]
    stage_isp_scale: tuple = ()  # (S,) k: thrust k F at the same mass flow [-]
    stage_nozzle_exit_area_m2: tuple = ()  # (S,) A_e of the pressure term [m^2]
    stage_reference_pressure_pa: tuple = ()  # (S,) pressure at which F holds [Pa]
    stage_ignition_delay_s: tuple = ()  # (S,) from the previous separation (stage 1: t = 0) [s]
    stage_separation_delay_s: tuple = ()  # (S,) burnout to separation [s]
    stage_spent_cd: tuple = ()  # (S,) the dropped stage's cd [-]
    stage_spent_reference_area_m2: tuple = ()  # (S,) [m^2]
    stage_casualty_area_m2: tuple = ()  # (S,) [m^2]
    stage_impact_height_m: tuple = ()  # (S,) the dropped stage's ground [m]
    payload_mass_kg: float = 0.0  # [kg]
    payload_cd: float = 0.0  # [-]
    payload_reference_area_m2: float = 0.0  # [m^2]
    payload_casualty_area_m2: float = 0.0  # [m^2]
    payload_impact_height_m: float = 0.0  # [m]
    guidance_time_s: tuple = ()  # (G,) from launch, strictly increasing [s]
    guidance_elevation_deg: tuple = ()  # (G,) thrust elevation in the local ENU [deg]
    guidance_azimuth_deg: tuple = ()  # (G,) thrust azimuth, clockwise from north [deg]
    guidance_azimuth_ref_deg: float = 0.0  # the scenario's launch azimuth: offsets turn the table
    guidance_elevation_ref_deg: float = 0.0  # the scenario's launch elevation [deg]
    rail_length_m: float = 0.0  # used with ModelConfig.rail [m]
    ground_height_m: float = 0.0  # impacts where a body descends through it (not "seed") [m]
    # [[parachute]]: C canopies in file order (ModelConfig.parachutes: name, body, trigger).
    parachute_cd_area_m2: tuple = ()  # (C,) Cd x S of the canopy, > 0 [m^2]
    parachute_lag_s: tuple = ()  # (C,) from the trigger to full drag, >= 0 [s]
    # (C,) the trigger's value: altitude_m above ground_height_m [m], after_s from the body's
    # arming [s], after_burnout_s from the burnout of the body's own stage [s]; 0 for "apogee"
    parachute_trigger_value: tuple = ()


def host_params(p):
    """``FlightParams`` on the host: Python floats for the scalar leaves, float64 NumPy arrays for
    the tables (whatever the leaves were: JAX or NumPy arrays, numbers, tuples)."""
    return FlightParams(*(float(v) if np.ndim(v) == 0 else np.asarray(v, np.float64) for v in p))


class ModelConfig(NamedTuple):
    """Static model choices of a scenario (hashable; part of ``SolverConfig``).

    ``earth``: "sphere" (the seed's: radius ``R_EARTH_M``, point-mass gravity, geocentric
    latitudes) or "wgs84" (the ellipsoid with J2 gravity, geodetic latitudes and heights).
    ``atmosphere``: "glenn" (the seed's three NASA Glenn layers), "ussa1976" or "table". Whether
    a wind profile or a cd(Mach) table is flown follows from their (static) array shapes.
    """

    earth: str = "sphere"
    atmosphere: str = "glenn"
    # False: no drag once the thrust is off (the classical vacuum instantaneous impact point,
    # rocketjax.iip); not a scenario setting.
    drag_after_burnout: bool = True
    # The vehicle: "seed" (no vehicle section: the seed's model, untouched), "vehicle" ([vehicle]
    # with [guidance], a rail or a ground height: one non-separating stage built from the
    # [vehicle] leaves, payload mass 0) or "stages" ([[stage]] and [payload]: the stage_* and
    # payload_* leaves).
    vehicle: str = "seed"
    stage_thrust: tuple = ()  # per stage "constant" (mass flow x exhaust velocity) | "curve"
    last_stage_separates: bool = False
    rail: bool = False  # [launch] rail_length_m given
    pressure_thrust: bool = False  # some stage has nozzle_exit_area_m2 > 0
    stage_names: tuple = ()  # bottom first ("vehicle" in mode "vehicle"): resolves input names
    # [[parachute]] in file order: (name, body, trigger) with body "payload" or a separating
    # stage's name and trigger one of PARACHUTE_TRIGGERS (the values are leaves)
    parachutes: tuple = ()


class SolverConfig(NamedTuple):
    """Static settings of the fixed-step RK4 integrator (the scenario's ``[solver]`` section).

    Powered flight takes ``powered_steps`` steps graded as t_k = t_b (k / n)^grading_exponent, so
    burnout lies on the grid; coast takes steps of ``coast_step_s``, and of ``upper_coast_step_s``
    where the whole step stays above ``upper_altitude_m`` (near-vacuum, near-Keplerian arcs).
    Every step is also capped by ``time_scale_fraction`` times the flight's own time-scale limit
    (drag relaxation, density change along the path, propellant burn; see
    ``rocketjax.integrator``). Layer crossings and impact are located (the step is cut on them)
    when ``locate_events`` is true. ``max_flight_time_s`` is the horizon.
    """

    powered_steps: int = 400
    grading_exponent: float = 3.5
    coast_step_s: float = 4.0
    upper_coast_step_s: float = 20.0
    upper_altitude_m: float = 120000.0
    max_flight_time_s: float = 7200.0
    locate_events: bool = True
    time_scale_fraction: float = 1.0
    model: ModelConfig = ModelConfig()  # set by the scenario's [earth] and [atmosphere]


assert FlightParams._fields[-len(VEHICLE_SECTION_KEYS):] == VEHICLE_SECTION_KEYS


# --------------------------------------------------------------------------------------------
# Input names: the scenario's names of the inputs a run varies, and the leaves they are
# --------------------------------------------------------------------------------------------


def parachute_names(model) -> tuple[str, ...]:
    """The canopies' names of a ``ModelConfig``, in file order."""
    return tuple(c[0] for c in model.parachutes)


def body_names(model) -> tuple[str, ...]:
    """The bodies that fly to impact: ``("payload",)`` then each separating stage's name, bottom
    first (stage i separates iff i < S - 1 or ``model.last_stage_separates``); mode "vehicle":
    ``("payload",)``; the seed's model: ``()``."""
    if model.vehicle == "seed":
        return ()
    if model.vehicle != "stages":
        return ("payload",)
    names = tuple(model.stage_names)
    n = len(names)
    return ("payload",) + tuple(s for i, s in enumerate(names)
                                if i < n - 1 or model.last_stage_separates)


def parachute_bodies(model) -> tuple[int, ...]:
    """Each canopy's body as an index into :func:`body_names` (0: the payload), in file order."""
    bodies = body_names(model)
    return tuple(bodies.index(c[1]) for c in model.parachutes)


def _input_names(stage_names, chutes) -> tuple[tuple, tuple]:
    """(stage names, parachute names): from a ``ModelConfig`` in place of ``stage_names``, else as
    given."""
    if isinstance(stage_names, ModelConfig):
        return tuple(stage_names.stage_names), parachute_names(stage_names)
    return tuple(stage_names), tuple(chutes)


def input_leaf(name: str, stage_names=(), parachute_names=()) -> tuple[str, int | None]:
    """The ``FlightParams`` field of an input name and, for a stage's or a canopy's input, its
    index: ``"stage.NAME.KEY"`` -> (``"stage_KEY"``, i), ``"parachute.NAME.KEY"`` (KEY
    ``cd_area_m2`` or ``lag_s``) -> (``"parachute_KEY"``, j), ``"payload.KEY"`` ->
    (``"payload_KEY"``, None), any other name (a field) -> (it, None).

    ``stage_names`` may instead be a ``ModelConfig``: its stages and canopies resolve the names.

    Raises:
        KeyError: a stage name not in ``stage_names``, a canopy name not in
            ``parachute_names``, or a canopy key that is not an input.
    """
    stages, chutes = _input_names(stage_names, parachute_names)
    parts = name.split(".")
    if len(parts) == 3 and parts[0] == "stage":
        if parts[1] not in stages:
            raise KeyError(f"no stage named {parts[1]!r} (stages: {', '.join(stages)})")
        return "stage_" + parts[2], stages.index(parts[1])
    if len(parts) == 3 and parts[0] == "parachute":
        if parts[1] not in chutes:
            raise KeyError(f"no parachute named {parts[1]!r} (parachutes: "
                           f"{', '.join(chutes)})")
        if parts[2] not in PARACHUTE_INPUT_KEYS:
            raise KeyError(f"{name!r}: a parachute's inputs are "
                           f"{', '.join(PARACHUTE_INPUT_KEYS)}")
        return "parachute_" + parts[2], chutes.index(parts[1])
    if len(parts) == 2 and parts[0] == "payload":
        return "payload_" + parts[1], None
    return name, None


def input_value(p, name: str, stage_names=(), parachute_names=()) -> float:
    """The host value (a float) of the input ``name`` in ``FlightParams`` ``p`` (names resolved
    as by :func:`input_leaf`)."""
    leaf, index = input_leaf(name, stage_names, parachute_names)
    value = np.asarray(getattr(p, leaf), np.float64)
    return float(value if index is None else value[..., index])


def pad_vehicle_leaves(p, curve_points: int | None = None, cd_nodes: int | None = None,
                       guidance_points: int | None = None):
    """``p`` (host values) with its vehicle tables padded to common sizes, so that flights of
    different tables batch together (the sizes are static): thrust curves to ``curve_points`` by
    repeating each curve's last point, stage cd(Mach) tables to ``cd_nodes`` with +inf nodes
    holding the last value, the guidance table to ``guidance_points`` by repeating its last point
    (zero-width pieces: the flight is the same). None keeps a size.

    Raises:
        ValueError: a size smaller than the table's.
    """
    def grow(a, n, fill):
        a = np.asarray(a, np.float64)
        k = a.shape[-1]
        if n is None or a.ndim == 0 or n == k:
            return a
        if n < k:
            raise ValueError(f"cannot pad a table of {k} points to {n}")
        if fill == "last":
            if k == 0:
                return np.zeros(a.shape[:-1] + (n,))
            tail = np.repeat(a[..., -1:], n - k, axis=-1)
        else:
            tail = np.full(a.shape[:-1] + (n - k,), fill)
        return np.concatenate([a, tail], axis=-1)

    out = {}
    if np.size(p.stage_dry_mass_kg):
        out.update(stage_thrust_time_s=grow(p.stage_thrust_time_s, curve_points, "last"),
                   stage_thrust_n=grow(p.stage_thrust_n, curve_points, "last"))
        mach = np.asarray(p.stage_aero_mach, np.float64)
        if cd_nodes is not None and mach.shape[-1] == 0 and cd_nodes > 0:
            # constant cds as tables: [0, inf, ...] of ones (the cd stays in stage_cd)
            mach = np.zeros(mach.shape[:-1] + (1,))
            cd = np.ones_like(mach)
        else:
            cd = np.asarray(p.stage_aero_cd, np.float64)
        out.update(stage_aero_mach=grow(mach, cd_nodes, np.inf), stage_aero_cd=grow(cd, cd_nodes,
                                                                                   "last"))
    if np.size(p.guidance_time_s):
        out.update({k: grow(getattr(p, k), guidance_points, "last")
                    for k in ("guidance_time_s", "guidance_elevation_deg",
                              "guidance_azimuth_deg")})
    return p._replace(**out)
