"""One nominal flight to impact, reported in either Earth-fixed output frame.

The flight itself is frame-free (ECI dynamics); what depends on the Earth-fixed output frame is
every ECEF/LLA quantity: the landing point, the range, the ground track, the tracking angles, the
ECEF trajectory. Two frames are offered (docs/numerics.md, "Output frames"):

* ``"rotating"`` (default): the true Earth-fixed frame, sidereal angle ``theta(t) = GMST0 +
  omega t`` at each sample (``FlightHistory.theta_rad``); the ``FlightSummary`` values.
* ``"seed"``: the report's frozen output frame, one angle ``theta_out = GAST(JD(epoch))`` for every
  sample (``timescales.gast_deg``), which reproduces the printed landing point and range. Defined
  on the sphere only: refused (``ValueError``) on ``[earth] model = "wgs84"``.

On the sphere, latitudes are geocentric and heights above the sphere of radius ``R_EARTH_M``; on
WGS 84 they are geodetic and above the ellipsoid (``geodesy.ecef_to_geodetic``), the ground station
and its look angles are in the local geodetic frame, distances along the ground are WGS 84
geodesics (``geodesy_host``) and the coast orbit uses WGS 84's GM.

The summary comes from ``flight.fly_with_estimate``: the flight and the same flight at half the
step sizes in one compiled function, so the report carries the integrator's own error estimate
and the status says ``inaccurate`` where it misses the accuracy goals. A flight without a ground
impact point (docs/outputs.md, statuses) has no landing values; its last state is reported
instead. The coast orbit is osculating where the flight has left the sensible atmosphere (the
first sample after burnout whose drag acceleration is below ``COAST_DRAG_MPS2``).

:func:`nominal` flies a scenario and returns a :class:`NominalResult` (its JSON document, the
history and the frame view); ``rocketjax.io`` writes its figures and files.
"""

from __future__ import annotations

import math
from functools import partial
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from rocketjax.analysis.vehicle_outputs import vehicle_history, vehicle_outputs
from rocketjax.core import timescales
from rocketjax.core.common import DEG
from rocketjax.core.constants import MU_EARTH_M3_S2, R_EARTH_M, WGS84_GM_M3_S2
from rocketjax.core.params import ModelConfig, body_names
from rocketjax.model import air, dynamics, frames, geodesy
from rocketjax.model.dynamics import air_velocity
from rocketjax.model.orbit import kepler_elements, kepler_elements_history
from rocketjax.model.tracking import track_history, visibility_windows
from rocketjax.solver.flight import (
    ACCURACY_GOALS,
    FlightHistory,
    as_params,
    fly_histories,
    fly_with_estimate_jit,
    landing_in_frame,
    sidereal_angle_rad,
    status_name,
)

__all__ = [
    "FRAMES",
    "SEED_FRAME_SPHERE_ONLY",
    "COAST_DRAG_MPS2",
    "NominalFlight",
    "burnout_reached",
    "coast_point",
    "has_landing",
    "FrameView",
    "NominalResult",
    "fly_nominal",
    "frame_view",
    "nominal_outputs",
    "nominal",
]

FRAMES = ("rotating", "seed")
# The coast orbit is taken at the first sample after burnout whose drag acceleration is below
# this: out of the sensible atmosphere [m/s^2].
COAST_DRAG_MPS2 = 1e-3


class NominalFlight(NamedTuple):
    """One nominal flight, flown once and viewable in either frame."""

    scenario: object  # rocketjax.scenario.Scenario
    params: object  # FlightParams of JAX scalars
    summary: dict  # FlightSummary fields as NumPy values (rotating-frame Earth-fixed values)
    history: FlightHistory
    theta_out_rad: float  # the report's frozen output angle, GAST of the launch epoch
    estimate: dict | None = None  # flight.ErrorEstimate fields as floats (NaN: not applicable)
    # every body's BodySummary fields as NumPy values, with its "name" and
    # "landing_error_estimate_m" (the payload first; () on the seed's model)
    bodies: tuple = ()
    body_histories: tuple = ()  # each spent stage's FlightHistory (None: never separated)


def has_landing(status: str) -> bool:
    """Whether a flight of this status name has a ground impact point (landed or
    impact_powered; ``common.has_impact_point`` by name)."""
    return status in ("landed", "impact_powered")


class FrameView(NamedTuple):
    """The Earth-fixed quantities of a flight in one output frame."""

    frame: str
    theta_rad: np.ndarray  # (n,) ECI->ECEF angle at each sample
    r_ecef_m: np.ndarray  # (n, 3)
    lat_deg: np.ndarray  # (n,) geocentric
    lon_deg: np.ndarray  # (n,) (-180, 180]
    az_deg: np.ndarray  # (n,) ground-station azimuth
    el_deg: np.ndarray  # (n,) ground-station elevation
    slant_range_m: np.ndarray  # (n,)
    windows: list  # [(rise_s, set_s), ...]
    landing_lat_deg: float
    landing_lon_deg: float
    range_km: float
    v_ecef_mps: np.ndarray | None = None  # (n, 3) Earth-relative velocity v - omega x r, axes
    #                                       of the frame (the frame's angle at each sample)


SEED_FRAME_SPHERE_ONLY = ("the seed report's frozen output frame is defined on the sphere only; "
                          '[earth] model = "wgs84" is reported in the rotating frame')


def _check_frame(frame, earth="sphere"):
    if frame not in FRAMES:
        raise ValueError(f"frame must be one of {FRAMES}, got {frame!r}")
    if frame == "seed" and earth == "wgs84":
        raise ValueError(SEED_FRAME_SPHERE_ONLY)


def _earth(flight) -> str:
    """The flight's Earth model: "sphere" or "wgs84"."""
    return flight.scenario.solver.model.earth


def _mu(earth) -> float:
    return WGS84_GM_M3_S2 if earth == "wgs84" else MU_EARTH_M3_S2


def _height_m(r_m, earth) -> float:
    """Height of a position (ECI or ECEF) above the sphere or the ellipsoid [m] (host-side)."""
    r = np.asarray(r_m, float)
    if earth == "wgs84":
        return float(jax.device_get(_geodetic_jit(jnp.asarray(r)))[2])
    return float(np.linalg.norm(r)) - R_EARTH_M


def _ground_distance_km(lat0_deg, lon0_deg, lat_deg, lon_deg) -> float:
    """WGS 84 geodesic distance between two geodetic points [km] (geographiclib)."""
    from rocketjax.analysis.geodesy_host import surface_distance_km
    return float(surface_distance_km(lat0_deg, lon0_deg, lat_deg, lon_deg))


def fly_nominal(scenario) -> NominalFlight:
    """Fly the scenario's nominal flight: ``fly_with_estimate`` for the summary and the error
    estimate (its status judged against ``flight.ACCURACY_GOALS``), ``fly_history`` for plots."""
    p = as_params(scenario.params())
    cfg = scenario.solver
    s, est = jax.device_get(fly_with_estimate_jit(p, cfg))
    summary = {k: np.asarray(v) for k, v in s._asdict().items() if k != "bodies"}
    bodies = tuple(dict({k: np.asarray(v) for k, v in b._asdict().items()}, name=name,
                        landing_error_estimate_m=float(e))
                   for name, b, e in zip(body_names(cfg.model), s.bodies, est.bodies_landing_m))
    history, body_histories = fly_histories(p, cfg)  # one compiled function for every body
    theta_out = timescales.gast_deg(timescales.julian_day(scenario.epoch)) * DEG
    return NominalFlight(scenario, p, summary, history, float(theta_out),
                         {k: float(v) for k, v in est._asdict().items()
                          if k != "bodies_landing_m"}, bodies, body_histories)


_track_jit = jax.jit(track_history, static_argnames=("earth",))
_kepler_jit = jax.jit(kepler_elements)
_kepler_history_jit = jax.jit(kepler_elements_history)
_landing_jit = jax.jit(landing_in_frame)
_geodetic_jit = jax.jit(geodesy.ecef_to_geodetic)


_eci_to_ecef_jit = jax.jit(frames.eci_to_ecef)


@partial(jax.jit, static_argnames=("earth",))
def _ecef_lla(theta_rad, r_eci_m, earth="sphere"):
    r_ecef = frames.eci_to_ecef(theta_rad, r_eci_m)
    to_lla = geodesy.ecef_to_geodetic if earth == "wgs84" else frames.ecef_to_lla
    return (r_ecef,) + to_lla(r_ecef)


def frame_view(flight: NominalFlight, frame="rotating") -> FrameView:
    """Earth-fixed histories and landing values of ``flight`` in ``frame`` ("rotating" | "seed";
    "seed" on the sphere only)."""
    earth = _earth(flight)
    _check_frame(frame, earth)
    h, s = flight.history, flight.summary
    if frame == "rotating":
        theta = np.asarray(h.theta_rad, float)
        lat_l, lon_l, rng = s["landing_lat_deg"], s["landing_lon_deg"], s["range_km"]
    else:
        theta = np.full_like(h.t_s, flight.theta_out_rad)
        lat_l, lon_l, rng = jax.device_get(_landing_jit(
            flight.params, jnp.asarray(s["r_eci_land_m"]), jnp.asarray(s["flight_time_s"]),
            theta_out_rad=flight.theta_out_rad))
    r_ecef, lat, lon, _ = (np.asarray(x) for x in jax.device_get(
        _ecef_lla(jnp.asarray(theta), jnp.asarray(h.r_eci_m), earth=earth)))
    gs = flight.scenario.ground_station
    look = jax.device_get(_track_jit(jnp.asarray(r_ecef), gs["latitude_deg"],
                                     gs["longitude_deg"], gs["altitude_m"], earth=earth))
    el = np.asarray(look.elevation_deg)
    _, v_ecef = jax.device_get(_eci_to_ecef_jit(jnp.asarray(theta), jnp.asarray(h.r_eci_m),
                                                jnp.asarray(h.v_eci_mps)))
    return FrameView(frame, theta, r_ecef, lat / DEG, lon / DEG, np.asarray(look.azimuth_deg),
                     el, np.asarray(look.slant_range_m), visibility_windows(h.t_s, el),
                     float(lat_l), float(lon_l), float(rng), np.asarray(v_ecef))


@partial(jax.jit, static_argnames=("earth",))
def _sub_point(theta_rad, r_eci_m, r0_ecef_m, earth="sphere"):
    """(lat, lon, central angle from r0) of an ECI position at sidereal angle ``theta_rad``
    (geocentric on the sphere, geodetic on WGS 84)."""
    r_ecef = frames.eci_to_ecef(theta_rad, r_eci_m)
    to_lla = geodesy.ecef_to_geodetic if earth == "wgs84" else frames.ecef_to_lla
    lat, lon, _ = to_lla(r_ecef)
    return lat, lon, frames.central_angle_rad(r0_ecef_m, r_ecef)


@partial(jax.jit, static_argnames=("earth",))
def _wind_air_velocity(p, r_eci_m, v_eci_mps, earth="sphere"):
    """Velocity relative to the moving air, v - omega x r - w (ECI), at a position of a flight with
    a ``[wind]`` profile (the member, scale and direction of ``p``, as the kernel flies them)."""
    model = ModelConfig(earth=earth)
    a = dynamics.physics_from_params(p).air
    x, y, z = r_eci_m[0], r_eci_m[1], r_eci_m[2]
    _, alt = dynamics.gravity_and_height(x, y, z, model)
    e, n, _, _ = air.wind(alt, a.wind_altitude_m, a.wind_east_mps, a.wind_north_mps)
    ev, nv = dynamics.local_east_north(x, y, z, model)
    u = air_velocity(tuple(r_eci_m) + tuple(v_eci_mps))
    return jnp.stack([ui - e * ei - n * ni for ui, ei, ni in zip(u, ev, nv)])


@partial(jax.jit, static_argnames=("earth",))
def _east_north_jit(r_m, earth="sphere"):
    """Local east and north unit vectors (ECI components) at a position (``earth``'s frame)."""
    e, n = dynamics.local_east_north(r_m[0], r_m[1], r_m[2], ModelConfig(earth=earth))
    return jnp.stack(e), jnp.stack(n)


def _elevation_deg(vec, up):
    """Angle of ``vec`` above the plane normal to the unit vector ``up`` [deg]; NaN if vec = 0."""
    horizontal = np.linalg.norm(vec - (vec @ up) * up)
    if not (np.isfinite(horizontal) and (horizontal > 0 or vec @ up != 0)):
        return math.nan
    return math.degrees(math.atan2(float(vec @ up), float(horizontal)))


def burnout_reached(flight: NominalFlight) -> bool:
    """Whether the flight reached burnout: a step of it was flown without thrust."""
    powered = np.asarray(flight.history.powered, bool)
    return bool(len(powered) > 1 and not powered[1:].all())


def _burnout(flight: NominalFlight, view: FrameView) -> dict:
    s, p = flight.summary, flight.params
    earth = _earth(flight)
    tb = float(s["burnout_time_s"])
    if not burnout_reached(flight):
        return {"reached": False, "time_s": tb, "altitude_km": None, "speed_inertial_mps": None,
                "speed_air_mps": None, "speed_ground_mps": None, "heading_ground_deg": None,
                "flight_path_angle_ground_deg": None, "flight_path_angle_air_deg": None,
                "flight_path_angle_inertial_deg": None, "lat_deg": None, "lon_deg": None,
                "downrange_km": None}
    r = np.asarray(s["r_eci_burnout_m"], float)
    v = np.asarray(s["v_eci_burnout_mps"], float)
    g = np.array(air_velocity(tuple(r) + tuple(v)), float)  # relative to the ground
    if flight.scenario.wind is not None:  # relative to the moving air, as the kernel flies it
        u = np.asarray(jax.device_get(_wind_air_velocity(p, jnp.asarray(r), jnp.asarray(v),
                                                         earth=earth)), float)
    else:
        u = g
    east, north = (np.asarray(a, float) for a in jax.device_get(
        _east_north_jit(jnp.asarray(r), earth=earth)))
    heading = math.degrees(math.atan2(float(g @ east), float(g @ north))) % 360.0
    rn = np.linalg.norm(r)
    if earth == "wgs84":  # the local vertical: the ellipsoid normal
        r_hat = np.asarray(jax.device_get(geodesy.up_vector(jnp.asarray(r))), float)
    else:
        r_hat = r / rn if rn > 0 else r
    theta_b = (float(sidereal_angle_rad(p, tb)) if view.frame == "rotating"
               else flight.theta_out_rad)
    lat, lon, angle = jax.device_get(_sub_point(theta_b, jnp.asarray(r),
                                                jnp.asarray(view.r_ecef_m[0]), earth=earth))
    if earth == "wgs84":
        downrange = _ground_distance_km(float(p.latitude_deg), float(p.longitude_deg),
                                        float(lat) / DEG, float(lon) / DEG)
    else:
        downrange = R_EARTH_M * float(angle) / 1e3
    return {
        "reached": True,
        "time_s": tb,
        "altitude_km": _height_m(r, earth) / 1e3 if earth == "wgs84" else (rn - R_EARTH_M) / 1e3,
        "speed_inertial_mps": float(np.linalg.norm(v)),
        "speed_air_mps": float(np.linalg.norm(u)),
        "speed_ground_mps": float(np.linalg.norm(g)),
        "heading_ground_deg": heading,
        "flight_path_angle_ground_deg": _elevation_deg(g, r_hat),
        "flight_path_angle_air_deg": _elevation_deg(u, r_hat),
        "flight_path_angle_inertial_deg": _elevation_deg(v, r_hat),
        "lat_deg": float(lat) / DEG,
        "lon_deg": float(lon) / DEG,
        "downrange_km": downrange,
    }


def _drag_per_q(p) -> float:
    """Drag acceleration per unit dynamic pressure after burnout, cd A / m_dry [m^2/kg] (the
    largest cd of a cd(Mach) table)."""
    table = np.asarray(getattr(p, "aero_cd", ()), float)
    cd = float(table.max()) if table.size else float(p.cd)
    cd *= float(getattr(p, "cd_scale", 1.0))
    m_dry = float(p.initial_mass_kg) - float(p.fuel_mass_kg)
    return cd * float(p.reference_area_m2) / m_dry if m_dry > 0 else math.inf


def coast_point(flight: NominalFlight) -> tuple[int | None, bool]:
    """(index of the history sample where the coast orbit is taken, whether it lies out of the
    sensible atmosphere): the first sample after burnout whose drag acceleration is below
    ``COAST_DRAG_MPS2``; the burnout sample when the flight never gets there (False); None
    without a burnout."""
    if not burnout_reached(flight):
        return None, False
    h = flight.history
    powered = np.asarray(h.powered, bool)
    k_burn = int(np.flatnonzero(powered)[-1]) if powered.any() else 0
    drag = np.asarray(h.q_pa, float) * _drag_per_q(flight.params)
    ok = np.isfinite(h.r_eci_m).all(axis=1) & np.isfinite(h.v_eci_mps).all(axis=1)
    after = np.flatnonzero((np.arange(len(drag)) >= k_burn) & ok & (drag < COAST_DRAG_MPS2))
    if after.size:
        return int(after[0]), True
    return k_burn, False


def _apsis_heights_km(r, v, a, e, earth):
    """(perigee, apogee) heights [km] of the osculating ellipse: radius minus the sphere's on the
    sphere; on WGS 84 the heights above the ellipsoid of the two apsis points (along the
    eccentricity vector, or the position when the orbit is circular). The apogee is +inf for
    an unbound orbit."""
    bound = 0.0 <= e < 1.0
    if earth != "wgs84":
        return ((a * (1.0 - e) - R_EARTH_M) / 1e3,
                (a * (1.0 + e) - R_EARTH_M) / 1e3 if bound else math.inf)
    mu = _mu(earth)
    e_vec = ((v @ v - mu / np.linalg.norm(r)) * r - (r @ v) * v) / mu
    norm = np.linalg.norm(e_vec)
    direction = e_vec / norm if norm > 1e-10 else r / np.linalg.norm(r)
    perigee = _height_m(a * (1.0 - e) * direction, earth) / 1e3
    apogee = _height_m(-a * (1.0 + e) * direction, earth) / 1e3 if bound else math.inf
    return perigee, apogee


def _kepler_coast(flight: NominalFlight) -> dict | None:
    k, out_of_air = coast_point(flight)
    if k is None:
        return None
    earth = _earth(flight)
    h = flight.history
    r, v = np.asarray(h.r_eci_m[k], float), np.asarray(h.v_eci_mps[k], float)
    if earth == "wgs84":
        el = jax.device_get(_kepler_jit(jnp.asarray(r), jnp.asarray(v), _mu(earth)))
    else:
        el = jax.device_get(_kepler_jit(jnp.asarray(r), jnp.asarray(v)))
    e, a = float(el.e), float(el.a_m)
    perigee_km, apogee_km = _apsis_heights_km(r, v, a, e, earth)
    return {
        "time_s": float(h.t_s[k]),
        "altitude_km": (_height_m(r, earth) / 1e3 if earth == "wgs84"
                        else (float(np.linalg.norm(r)) - R_EARTH_M) / 1e3),
        "out_of_atmosphere": out_of_air,
        "e": e,
        "a_km": a / 1e3,
        "inc_deg": math.degrees(float(el.inc_rad)),
        "raan_deg": math.degrees(float(el.raan_rad)),
        "argp_deg": math.degrees(float(el.argp_rad)),
        "true_anomaly_deg": math.degrees(float(el.true_anomaly_rad)),
        "h_m2ps": float(el.h_m2ps),
        "period_s": float(el.period_s),
        "perigee_alt_km": perigee_km,
        "apogee_alt_km": apogee_km,
    }


def _tracking(flight: NominalFlight, view: FrameView) -> dict:
    t = flight.history.t_s
    el = np.asarray(view.el_deg, float)
    w = view.windows
    i = int(np.nanargmax(el)) if np.isfinite(el).any() else None
    return {
        "station": dict(flight.scenario.ground_station),
        "max_elevation_deg": float(el[i]) if i is not None else None,
        "max_elevation_time_s": float(t[i]) if i is not None else None,
        "first_rise_s": w[0][0] if w else None,
        "last_set_s": w[-1][1] if w else None,
        "windows_s": [list(x) for x in w],
    }


def _final_state(flight: NominalFlight, view: FrameView) -> dict:
    """The last finite sample of the flight: where it ended (the landing point after a landing)."""
    h = flight.history
    ok = np.flatnonzero(np.isfinite(view.lat_deg) & np.isfinite(view.lon_deg)
                        & np.isfinite(h.t_s))
    if not ok.size:
        return {"time_s": None, "lat_deg": None, "lon_deg": None, "altitude_km": None}
    k = int(ok[-1])
    earth = _earth(flight)
    alt_km = (_height_m(h.r_eci_m[k], earth) / 1e3 if earth == "wgs84"
              else (float(np.linalg.norm(h.r_eci_m[k])) - R_EARTH_M) / 1e3)
    return {"time_s": float(h.t_s[k]), "lat_deg": float(view.lat_deg[k]),
            "lon_deg": float(view.lon_deg[k]), "altitude_km": alt_km}


def nominal_outputs(scenario, frame="rotating", *, flight: NominalFlight | None = None) -> dict:
    """The JSON document of ``rocketjax nominal`` for one scenario and frame (docs/outputs.md).

    Args:
      scenario: ``rocketjax.scenario.Scenario``.
      frame: "rotating" (true Earth-fixed frame) or "seed" (the report's frozen frame; on the
        sphere only).
      flight: an already flown ``fly_nominal(scenario)``, to avoid flying again.
    Returns:
      dict of plain Python values; non-finite floats are left as they are (``io.jsonfile.dumps``
      writes them as null). On WGS 84 every latitude is geodetic, every height above the
      ellipsoid, and ``other_frame`` is None (the seed frame is the sphere's).
    """
    _check_frame(frame, scenario.solver.model.earth)
    flight = flight or fly_nominal(scenario)
    view = frame_view(flight, frame)
    other = "seed" if frame == "rotating" else "rotating"
    wgs84 = scenario.solver.model.earth == "wgs84"
    if wgs84:
        o_lat = o_lon = o_rng = math.nan
    elif other == "rotating":
        o_lat, o_lon, o_rng = (float(flight.summary[k]) for k in
                               ("landing_lat_deg", "landing_lon_deg", "range_km"))
    else:
        o_lat, o_lon, o_rng = (float(x) for x in jax.device_get(_landing_jit(
            flight.params, jnp.asarray(flight.summary["r_eci_land_m"]),
            jnp.asarray(flight.summary["flight_time_s"]), theta_out_rad=flight.theta_out_rad)))
    s = flight.summary
    f = {k: float(s[k]) for k in ("flight_time_s", "apogee_km", "apogee_time_s", "max_speed_mps",
                                  "max_speed_time_s", "max_q_pa", "max_q_time_s",
                                  "burnout_time_s")}
    jd = timescales.julian_day(scenario.epoch)
    status = status_name(s["status"])
    landed = has_landing(status)

    def landing(x):
        return float(x) if landed else math.nan

    est = flight.estimate or {}
    doc = {
        "status": status,
        "flight_time_s": f["flight_time_s"],
        "apogee_km": f["apogee_km"],
        "apogee_time_s": f["apogee_time_s"],
        "max_speed_mps": f["max_speed_mps"],
        "max_speed_time_s": f["max_speed_time_s"],
        "max_q_pa": f["max_q_pa"],
        "max_q_time_s": f["max_q_time_s"],
        "landing_lat_deg": landing(view.landing_lat_deg),
        "landing_lon_deg": landing(view.landing_lon_deg),
        "range_km": landing(view.range_km),
        "burnout_time_s": f["burnout_time_s"],
        "landing_error_estimate_m": est.get("landing_m", math.nan),
        "error_estimate": {
            "landing_m": est.get("landing_m", math.nan),
            "flight_time_s": est.get("flight_time_s", math.nan),
            "apogee_m": est.get("apogee_m", math.nan),
            "max_speed_mps": est.get("max_speed_mps", math.nan),
            "max_q_pa": est.get("max_q_pa", math.nan),
            "goals": dict(ACCURACY_GOALS),
        },
        "frame": frame,
        "final_state": _final_state(flight, view),
        "max_flight_time_s": float(scenario.solver.max_flight_time_s),
        "burnout": _burnout(flight, view),
        "launch": {
            "latitude_deg": float(scenario.launch["latitude_deg"]),
            "longitude_deg": float(scenario.launch["longitude_deg"]),
            "altitude_m": float(scenario.launch["altitude_m"]),
            "epoch": scenario.epoch.isoformat(),
            "julian_day": jd,
            "gmst_deg": float(timescales.gmst_deg(jd)),
            "gast_deg": float(timescales.gast_deg(jd)),
        },
        "n_steps": int(s["n_steps"]),
        "tracking": _tracking(flight, view),
        "kepler_coast": _kepler_coast(flight),
        "other_frame": None if wgs84 else {
            "frame": other, "landing_lat_deg": landing(o_lat), "landing_lon_deg": landing(o_lon),
            "range_km": landing(o_rng)},
    }
    # the vehicle's keys (events, rail exit, acceleration, Mach, impact speed), after the others
    doc.update(vehicle_outputs(flight, status))
    return doc


class NominalResult(NamedTuple):
    """A nominal flight reported in one frame: the JSON document and what the files are made of."""

    scenario: object  # rocketjax.scenario.Scenario
    frame: str  # "rotating" | "seed"
    flight: NominalFlight
    view: FrameView
    doc: dict  # nominal_outputs(scenario, frame)

    def to_dict(self) -> dict:
        """The JSON document of ``rocketjax nominal``."""
        return self.doc

    def altitude_m(self) -> np.ndarray:
        """(n,) altitude history [m]: ``fly_history``'s, whose last sample is the landing point
        (0 m), or the height of the last state (above the sphere or the ellipsoid) when the
        flight did not land."""
        h = self.flight.history
        alt = np.array(h.alt_m, float)
        if not has_landing(self.doc["status"]):
            earth = _earth(self.flight)
            alt[-1] = (_height_m(h.r_eci_m[-1], earth) if earth == "wgs84"
                       else float(np.linalg.norm(h.r_eci_m[-1])) - R_EARTH_M)
        return alt

    def dense_altitude(self, per_step: int = 16) -> tuple[np.ndarray, np.ndarray]:
        """(t [s], altitude [m]) between the history's samples from the RK4 step's own dense
        output: the cubic Hermite interpolant of the position through the positions and
        velocities at both ends of each step, ``per_step`` points per step (the samples
        themselves included), the height taken above the sphere or the ellipsoid. Steps with a
        non-finite end are left out."""
        h = self.flight.history
        t = np.asarray(h.t_s, float)
        r, v = np.asarray(h.r_eci_m, float), np.asarray(h.v_eci_mps, float)
        ok = np.isfinite(t) & np.isfinite(r).all(axis=1) & np.isfinite(v).all(axis=1)
        t, r, v = t[ok], r[ok], v[ok]
        if len(t) < 2:
            return t, self.altitude_m()[ok]
        s = np.linspace(0.0, 1.0, per_step + 1)[:-1][None, :, None]
        dt = np.diff(t)[:, None, None]
        h00, h10 = 2 * s**3 - 3 * s**2 + 1, s**3 - 2 * s**2 + s
        h01, h11 = -2 * s**3 + 3 * s**2, s**3 - s**2
        r0, r1, v0, v1 = r[:-1, None], r[1:, None], v[:-1, None], v[1:, None]
        rd = h00 * r0 + h10 * dt * v0 + h01 * r1 + h11 * dt * v1  # (steps, per_step, 3)
        td = (t[:-1, None] + s[..., 0] * dt[..., 0]).ravel()
        rd = np.concatenate([rd.reshape(-1, 3), r[-1:]])
        td = np.concatenate([td, t[-1:]])
        if _earth(self.flight) == "wgs84":
            alt = np.array(jax.device_get(_geodetic_jit(jnp.asarray(rd)))[2], float)
        else:
            alt = np.linalg.norm(rd, axis=1) - R_EARTH_M
        alt[-1] = self.altitude_m()[ok][-1]  # the landing point's height (0 after a landing)
        return td, alt

    def vehicle_history(self):
        """``vehicle_outputs.VehicleHistory``: thrust, mass and non-gravitational acceleration
        at each sample (left and right values at the breaks)."""
        return vehicle_history(self.flight)

    def kepler_history(self):
        """``orbit.KeplerElements`` of (n,) arrays along the flight (two-body, osculating; the
        Earth model's GM)."""
        h = self.flight.history
        earth = _earth(self.flight)
        if earth == "wgs84":
            return jax.device_get(_kepler_history_jit(jnp.asarray(h.r_eci_m),
                                                      jnp.asarray(h.v_eci_mps), _mu(earth)))
        return jax.device_get(_kepler_history_jit(jnp.asarray(h.r_eci_m),
                                                  jnp.asarray(h.v_eci_mps)))


def nominal(scenario, frame: str = "rotating") -> NominalResult:
    """Fly the scenario's nominal flight and report it in ``frame`` ("rotating" | "seed"; "seed"
    on the sphere only: ValueError on WGS 84)."""
    _check_frame(frame, scenario.solver.model.earth)
    flight = fly_nominal(scenario)
    doc = nominal_outputs(scenario, frame, flight=flight)
    return NominalResult(scenario, frame, flight, frame_view(flight, frame), doc)
