"""One nominal flight to impact, reported in either Earth-fixed output frame.

The flight itself is frame-free (ECI dynamics); what depends on the Earth-fixed output frame is
every ECEF/LLA quantity: the landing point, the range, the ground track, the tracking angles, the
ECEF trajectory. Two frames are offered (docs/numerics.md, "Output frames"):

* ``"rotating"`` (default): the true Earth-fixed frame, sidereal angle ``theta(t) = GMST0 +
  omega t`` at each sample (``FlightHistory.theta_rad``); the ``FlightSummary`` values.
* ``"seed"``: the report's frozen output frame, one angle ``theta_out = GAST(JD(epoch))`` for every
  sample (``timescales.gast_deg``), which reproduces the printed landing point and range.

:func:`nominal` flies a scenario and returns a :class:`NominalResult` (its JSON document, the
history and the frame view); ``rocketjax.io`` writes its figures and files.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from . import frames, timescales
from .common import DEG
from .constants import R_EARTH_M
from .dynamics import air_velocity
from .flight import (
    FlightHistory,
    as_params,
    fly_history,
    fly_jit,
    landing_in_frame,
    sidereal_angle_rad,
    status_name,
)
from .orbit import kepler_elements, kepler_elements_history
from .tracking import track_history, visibility_windows

__all__ = [
    "FRAMES",
    "NominalFlight",
    "FrameView",
    "NominalResult",
    "fly_nominal",
    "frame_view",
    "nominal_outputs",
    "nominal",
]

FRAMES = ("rotating", "seed")
class NominalFlight(NamedTuple):
    """One nominal flight, flown once and viewable in either frame."""

    scenario: object  # rocketjax.scenario.Scenario
    params: object  # FlightParams of JAX scalars
    summary: dict  # FlightSummary fields as NumPy values (rotating-frame Earth-fixed values)
    history: FlightHistory
    theta_out_rad: float  # the report's frozen output angle, GAST of the launch epoch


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


def _check_frame(frame):
    if frame not in FRAMES:
        raise ValueError(f"frame must be one of {FRAMES}, got {frame!r}")


def fly_nominal(scenario) -> NominalFlight:
    """Fly the scenario's nominal flight: ``fly_jit`` for the summary, ``fly_history`` for plots."""
    p = as_params(scenario.params())
    s = jax.device_get(fly_jit(p, scenario.solver))
    summary = {k: np.asarray(v) for k, v in s._asdict().items()}
    history = fly_history(p, scenario.solver)
    theta_out = timescales.gast_deg(timescales.julian_day(scenario.epoch)) * DEG
    return NominalFlight(scenario, p, summary, history, float(theta_out))


_track_jit = jax.jit(track_history)
_kepler_jit = jax.jit(kepler_elements)
_kepler_history_jit = jax.jit(kepler_elements_history)
_landing_jit = jax.jit(landing_in_frame)


@jax.jit
def _ecef_lla(theta_rad, r_eci_m):
    r_ecef = frames.eci_to_ecef(theta_rad, r_eci_m)
    return (r_ecef,) + frames.ecef_to_lla(r_ecef)


def frame_view(flight: NominalFlight, frame="rotating") -> FrameView:
    """Earth-fixed histories and landing values of ``flight`` in ``frame`` ("rotating" | "seed")."""
    _check_frame(frame)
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
        _ecef_lla(jnp.asarray(theta), jnp.asarray(h.r_eci_m))))
    gs = flight.scenario.ground_station
    look = jax.device_get(_track_jit(jnp.asarray(r_ecef), gs["latitude_deg"],
                                     gs["longitude_deg"], gs["altitude_m"]))
    el = np.asarray(look.elevation_deg)
    return FrameView(frame, theta, r_ecef, lat / DEG, lon / DEG, np.asarray(look.azimuth_deg),
                     el, np.asarray(look.slant_range_m), visibility_windows(h.t_s, el),
                     float(lat_l), float(lon_l), float(rng))


@jax.jit
def _sub_point(theta_rad, r_eci_m, r0_ecef_m):
    """(lat, lon, central angle from r0) of an ECI position at sidereal angle ``theta_rad``."""
    r_ecef = frames.eci_to_ecef(theta_rad, r_eci_m)
    lat, lon, _ = frames.ecef_to_lla(r_ecef)
    return lat, lon, frames.central_angle_rad(r0_ecef_m, r_ecef)


def _elevation_deg(vec, up):
    """Angle of ``vec`` above the plane normal to the unit vector ``up`` [deg]; NaN if vec = 0."""
    horizontal = np.linalg.norm(vec - (vec @ up) * up)
    if not (np.isfinite(horizontal) and (horizontal > 0 or vec @ up != 0)):
        return math.nan
    return math.degrees(math.atan2(float(vec @ up), float(horizontal)))


def _burnout(flight: NominalFlight, view: FrameView) -> dict:
    s, p = flight.summary, flight.params
    r = np.asarray(s["r_eci_burnout_m"], float)
    v = np.asarray(s["v_eci_burnout_mps"], float)
    tb = float(s["burnout_time_s"])
    u = np.array(air_velocity(tuple(r) + tuple(v)), float)
    rn = np.linalg.norm(r)
    r_hat = r / rn if rn > 0 else r
    theta_b = (float(sidereal_angle_rad(p, tb)) if view.frame == "rotating"
               else flight.theta_out_rad)
    lat, lon, angle = jax.device_get(_sub_point(theta_b, jnp.asarray(r),
                                                jnp.asarray(view.r_ecef_m[0])))
    downrange = R_EARTH_M * float(angle) / 1e3
    return {
        "time_s": tb,
        "altitude_km": (rn - R_EARTH_M) / 1e3,
        "speed_inertial_mps": float(np.linalg.norm(v)),
        "speed_air_mps": float(np.linalg.norm(u)),
        "flight_path_angle_air_deg": _elevation_deg(u, r_hat),
        "flight_path_angle_inertial_deg": _elevation_deg(v, r_hat),
        "lat_deg": float(lat) / DEG,
        "lon_deg": float(lon) / DEG,
        "downrange_km": downrange,
    }


def _kepler_coast(flight: NominalFlight) -> dict:
    s = flight.summary
    el = jax.device_get(_kepler_jit(jnp.asarray(s["r_eci_burnout_m"]),
                                    jnp.asarray(s["v_eci_burnout_mps"])))
    e, a = float(el.e), float(el.a_m)
    return {
        "e": e,
        "a_km": a / 1e3,
        "inc_deg": math.degrees(float(el.inc_rad)),
        "raan_deg": math.degrees(float(el.raan_rad)),
        "argp_deg": math.degrees(float(el.argp_rad)),
        "true_anomaly_deg": math.degrees(float(el.true_anomaly_rad)),
        "h_m2ps": float(el.h_m2ps),
        "period_s": float(el.period_s),
        "perigee_alt_km": (a * (1.0 - e) - R_EARTH_M) / 1e3,
        "apogee_alt_km": (a * (1.0 + e) - R_EARTH_M) / 1e3 if e < 1.0 else math.inf,
    }


def _tracking(flight: NominalFlight, view: FrameView) -> dict:
    t = flight.history.t_s
    i = int(np.nanargmax(view.el_deg))
    w = view.windows
    return {
        "station": dict(flight.scenario.ground_station),
        "max_elevation_deg": float(view.el_deg[i]),
        "max_elevation_time_s": float(t[i]),
        "first_rise_s": w[0][0] if w else None,
        "last_set_s": w[-1][1] if w else None,
        "windows_s": [list(x) for x in w],
    }


def nominal_outputs(scenario, frame="rotating", *, flight: NominalFlight | None = None) -> dict:
    """The JSON document of ``rocketjax nominal`` for one scenario and frame (docs/outputs.md).

    Args:
      scenario: ``rocketjax.scenario.Scenario``.
      frame: "rotating" (true Earth-fixed frame) or "seed" (the report's frozen frame).
      flight: an already flown ``fly_nominal(scenario)``, to avoid flying again.
    Returns:
      dict of plain Python values; non-finite floats are left as they are (``io.jsonfile.dumps``
      writes them as null).
    """
    _check_frame(frame)
    flight = flight or fly_nominal(scenario)
    view = frame_view(flight, frame)
    other = "seed" if frame == "rotating" else "rotating"
    if other == "rotating":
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
    return {
        "status": status_name(s["status"]),
        "flight_time_s": f["flight_time_s"],
        "apogee_km": f["apogee_km"],
        "apogee_time_s": f["apogee_time_s"],
        "max_speed_mps": f["max_speed_mps"],
        "max_speed_time_s": f["max_speed_time_s"],
        "max_q_pa": f["max_q_pa"],
        "max_q_time_s": f["max_q_time_s"],
        "landing_lat_deg": view.landing_lat_deg,
        "landing_lon_deg": view.landing_lon_deg,
        "range_km": view.range_km,
        "burnout_time_s": f["burnout_time_s"],
        "frame": frame,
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
        "other_frame": {"frame": other, "landing_lat_deg": o_lat, "landing_lon_deg": o_lon,
                        "range_km": o_rng},
    }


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
        (0 m), or above the sphere at the last state when the flight did not land."""
        h = self.flight.history
        alt = np.array(h.alt_m, float)
        if self.doc["status"] != "landed":
            alt[-1] = float(np.linalg.norm(h.r_eci_m[-1])) - R_EARTH_M
        return alt

    def kepler_history(self):
        """``orbit.KeplerElements`` of (n,) arrays along the flight (two-body, osculating)."""
        h = self.flight.history
        return jax.device_get(_kepler_history_jit(jnp.asarray(h.r_eci_m),
                                                  jnp.asarray(h.v_eci_mps)))


def nominal(scenario, frame: str = "rotating") -> NominalResult:
    """Fly the scenario's nominal flight and report it in ``frame`` ("rotating" | "seed")."""
    _check_frame(frame)
    flight = fly_nominal(scenario)
    doc = nominal_outputs(scenario, frame, flight=flight)
    return NominalResult(scenario, frame, flight, frame_view(flight, frame), doc)
