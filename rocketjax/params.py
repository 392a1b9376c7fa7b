"""Parameter pytrees: what one flight depends on, and the static solver settings.

``FlightParams`` holds every numeric ``[vehicle]`` and ``[launch]`` key of a scenario under its
scenario name (units in the names, degrees at this edge only), plus the sidereal angle of the launch
epoch. Every field is a leaf, so any subset can be batched with ``vmap`` or differentiated.
``SolverConfig`` is hashable and passed statically: it fixes shapes and step counts.
"""

from typing import NamedTuple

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
    coast_step_s: float = 2.0
    upper_coast_step_s: float = 20.0
    upper_altitude_m: float = 120000.0
    max_flight_time_s: float = 7200.0
    locate_events: bool = True
    time_scale_fraction: float = 1.0
