"""``rocketjax nominal``: one flight to impact, reported as the seed report does (INTERFACE.md).

The flight itself is frame-free (ECI dynamics); what depends on the Earth-fixed output frame is
every ECEF/LLA quantity: the landing point, the range, the ground track, the tracking angles, the
ECEF trajectory. Two frames are offered (FINDINGS.md section 2):

* ``"rotating"`` (default): the true Earth-fixed frame, sidereal angle ``theta(t) = GMST0 +
  omega t`` at each sample (``FlightHistory.theta_rad``); the ``FlightSummary`` values.
* ``"seed"``: the report's frozen output frame, one angle ``theta_out = GAST(JD(epoch))`` for every
  sample (``timescales.gast_deg``), which reproduces the printed landing point and range.

``nominal_outputs`` builds the JSON document, ``format_nominal`` its text, ``write_nominal_files``
the figures (``rocketjax.plots``) and the files (CSV, KML 2.2, GeoJSON per RFC 7946; standard
library only), ``run_nominal`` is the CLI entry point.
"""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path
from typing import NamedTuple
from xml.etree import ElementTree as ET

import jax
import jax.numpy as jnp
import numpy as np

from . import frames, timescales
from .common import DEG
from .constants import R_EARTH_M
from .dynamics import air_velocity
from .flight import (FlightHistory, as_params, fly_history, fly_jit, landing_in_frame,
                     sidereal_angle_rad, status_name)
from .orbit import kepler_elements, kepler_elements_history
from .tracking import track_history, visibility_windows

__all__ = [
    "FRAMES",
    "NominalFlight",
    "FrameView",
    "fly_nominal",
    "frame_view",
    "nominal_outputs",
    "format_nominal",
    "write_nominal_files",
    "run_nominal",
    "split_antimeridian",
    "FILE_NAMES",
]

FRAMES = ("rotating", "seed")
FILE_NAMES = (
    "eci_state.png",
    "kepler_elements.png",
    "ground_track.png",
    "trajectory_3d.png",
    "tracking.png",
    "dynamic_pressure.png",
    "altitude.png",
    "trajectory.csv",
    "ground_track.csv",
    "ground_track.kml",
    "ground_track.geojson",
)
TRAJECTORY_COLUMNS = (
    "t_s", "x_eci_m", "y_eci_m", "z_eci_m", "vx_eci_mps", "vy_eci_mps", "vz_eci_mps",
    "x_ecef_m", "y_ecef_m", "z_ecef_m", "lat_deg", "lon_deg", "alt_m", "q_pa", "powered", "layer",
    "track_az_deg", "track_el_deg", "track_slant_range_m",
)
GROUND_TRACK_COLUMNS = ("t_s", "lat_deg", "lon_deg", "alt_m", "powered")
KML_NS = "http://www.opengis.net/kml/2.2"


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
    """The JSON document of ``rocketjax nominal`` (INTERFACE.md) for one scenario and frame.

    Args:
      scenario: ``rocketjax.scenario.Scenario``.
      frame: "rotating" (true Earth-fixed frame) or "seed" (the report's frozen frame).
      flight: an already flown ``fly_nominal(scenario)``, to avoid flying again.
    Returns:
      dict of plain Python values; non-finite floats are left as they are (``cli.dumps`` writes
      them as null).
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


def _ns(x, pos, neg):
    return f"{abs(x):.6f} {pos if x >= 0 else neg}"


def _fmt(x, spec):
    return "n/a" if x is None or not math.isfinite(x) else format(x, spec)


_FRAME_WORDS = {
    "rotating": "rotating (true Earth-fixed frame: the sidereal angle advances during flight)",
    "seed": "seed (the report's frozen output frame: GAST of the launch epoch for every output)",
}


def format_nominal(doc: dict) -> str:
    """Text report in the seed report's wording (its printed lines), plus burnout and frames."""
    lines = []
    if doc["status"] != "landed":
        lines += [f"Status: {doc['status']} (the flight did not end on the ground; values are at "
                  f"the last state)", ""]
    lines += [
        f"Total flight time is {doc['flight_time_s']:.2f} seconds",
        "",
        f"Maximum altitude of the orbit: {doc['apogee_km']:.4f} km",
        f"Corresponding time: {doc['apogee_time_s']:.2f} seconds",
        "",
        f"The maximum velocity during flight: {doc['max_speed_mps']:.4f} m/s",
        f"Corresponding time: {doc['max_speed_time_s']:.2f} seconds",
        "",
        f"The maximum dynamic pressure during flight: {doc['max_q_pa']:.4f} Pa",
        f"Corresponding time: {doc['max_q_time_s']:.2f} seconds",
        "",
        f"{'Landing' if doc['status'] == 'landed' else 'Final'} coordinates: "
        f"{_ns(doc['landing_lat_deg'], 'N', 'S')} , "
        f"{_ns(doc['landing_lon_deg'], 'E', 'W')}",
        "",
        f"Range of the flight: {doc['range_km']:.4f} km",
        "",
    ]
    b = doc["burnout"]
    lines += [
        f"Burnout at {b['time_s']:.2f} seconds: altitude {b['altitude_km']:.4f} km, "
        f"downrange {b['downrange_km']:.4f} km",
        f"  inertial speed {b['speed_inertial_mps']:.4f} m/s, air-relative speed "
        f"{b['speed_air_mps']:.4f} m/s",
        f"  flight-path angle {b['flight_path_angle_air_deg']:.4f} deg relative to the air, "
        f"{b['flight_path_angle_inertial_deg']:.4f} deg inertial",
    ]
    k = doc["kepler_coast"]
    lines += [
        f"Coast orbit after burnout: e = {k['e']:.6f}, a = {k['a_km']:.4f} km, "
        f"inclination {k['inc_deg']:.4f} deg, period {_fmt(k['period_s'], '.2f')} s, "
        f"perigee altitude {k['perigee_alt_km']:.4f} km",
    ]
    tr = doc["tracking"]
    if tr["first_rise_s"] is None:
        lines.append("Tracking: the vehicle is never above the ground station's horizon")
    else:
        lines.append(
            f"Tracking: maximum elevation {tr['max_elevation_deg']:.4f} deg at "
            f"{tr['max_elevation_time_s']:.2f} seconds; visible from {tr['first_rise_s']:.2f} "
            f"to {tr['last_set_s']:.2f} seconds")
    lines += ["", f"Frame: {_FRAME_WORDS[doc['frame']]}"]
    o = doc["other_frame"]
    lines.append(
        f"In the {o['frame']} frame (--frame {o['frame']}): landing "
        f"{_ns(o['landing_lat_deg'], 'N', 'S')} , {_ns(o['landing_lon_deg'], 'E', 'W')}, "
        f"range {o['range_km']:.4f} km")
    return "\n".join(lines) + "\n"


# ----------------------------------------------------------------------------------------------
# Files
# ----------------------------------------------------------------------------------------------


def _phase_slices(powered):
    """(powered indices, coast indices) of a launch-to-landing history; they share the burnout
    sample so that the two lines join."""
    idx = np.flatnonzero(np.asarray(powered, bool))
    n = len(powered)
    k = int(idx[-1]) if idx.size else -1
    return np.arange(0, k + 1), np.arange(max(k, 0), n)


def split_antimeridian(lon_deg, lat_deg, alt_m=None):
    """Cut a polyline where it crosses the antimeridian (RFC 7946 section 3.1.9).

    Consecutive points whose longitudes (in [-180, 180]) differ by more than 180 deg cross the
    antimeridian; the crossing latitude (and altitude) is interpolated and each part ends or starts
    exactly on +-180.

    Returns:
      list of parts, each a list of ``[lon, lat]`` (or ``[lon, lat, alt]``) positions.
    """
    lon = (np.asarray(lon_deg, float) + 180.0) % 360.0 - 180.0
    lon = np.where((lon == -180.0) & (np.asarray(lon_deg, float) > 0), 180.0, lon)
    lat = np.asarray(lat_deg, float)
    alt = None if alt_m is None else np.asarray(alt_m, float)

    def pos(lo, la, al):
        return [lo, la] if alt is None else [lo, la, al]

    parts, cur = [], []
    for i in range(len(lon)):
        a = None if alt is None else float(alt[i])
        if i > 0 and abs(lon[i] - lon[i - 1]) > 180.0:
            lo0, lo1 = lon[i - 1], lon[i]
            east = lo0 > 0  # eastward crossing +180 -> -180
            edge0, edge1 = (180.0, -180.0) if east else (-180.0, 180.0)
            lo1u = lo1 + 360.0 if east else lo1 - 360.0
            f = (edge0 - lo0) / (lo1u - lo0) if lo1u != lo0 else 0.0
            la_c = float(lat[i - 1] + f * (lat[i] - lat[i - 1]))
            al_c = None if alt is None else float(alt[i - 1] + f * (alt[i] - alt[i - 1]))
            cur.append(pos(edge0, la_c, al_c))
            parts.append(cur)
            cur = [pos(edge1, la_c, al_c)]
        cur.append(pos(float(lon[i]), float(lat[i]), a))
    if cur:
        parts.append(cur)
    return parts


def _round_pos(p):
    out = [round(p[0], 7), round(p[1], 7)]
    if len(p) > 2:
        out.append(round(p[2], 2))
    return out


def _write_geojson(path, t, lat, lon, alt, powered, launch, landing, frame):
    features = []
    for phase, idx, color in (("powered", _phase_slices(powered)[0], "#d62728"),
                              ("coast", _phase_slices(powered)[1], "#1f77b4")):
        if len(idx) < 2:
            continue
        parts = [[_round_pos(p) for p in part]
                 for part in split_antimeridian(lon[idx], lat[idx], alt[idx])]
        geom = ({"type": "LineString", "coordinates": parts[0]} if len(parts) == 1
                else {"type": "MultiLineString", "coordinates": parts})
        features.append({
            "type": "Feature",
            "geometry": geom,
            "properties": {"name": f"{phase} flight", "phase": phase, "frame": frame,
                           "t_start_s": float(t[idx[0]]), "t_end_s": float(t[idx[-1]]),
                           "max_alt_m": float(np.max(alt[idx])), "stroke": color},
        })
    for name, (la, lo, ti) in (("launch", launch), ("landing", landing)):
        features.append({
            "type": "Feature",
            "geometry": {"type": "Point", "coordinates": _round_pos([lo, la])},
            "properties": {"name": name, "t_s": ti, "frame": frame},
        })
    doc = {"type": "FeatureCollection", "features": features}
    Path(path).write_text(json.dumps(doc, indent=1, allow_nan=False) + "\n")


def _kml_sub(parent, tag, text=None, **attrib):
    el = ET.SubElement(parent, f"{{{KML_NS}}}{tag}", attrib)
    if text is not None:
        el.text = text
    return el


def _write_kml(path, t, lat, lon, alt, powered, launch, landing, frame):
    ET.register_namespace("", KML_NS)
    root = ET.Element(f"{{{KML_NS}}}kml")
    doc = _kml_sub(root, "Document")
    _kml_sub(doc, "name", "rocketjax nominal flight")
    _kml_sub(doc, "description", f"Ground track in the {frame} Earth-fixed frame; altitudes above "
                                 f"the spherical Earth (R = {R_EARTH_M} m)")
    for sid, color, width in (("powered", "ff2827d6", "4"), ("coast", "ffb4771f", "3")):
        st = _kml_sub(doc, "Style", id=sid)
        ls = _kml_sub(st, "LineStyle")
        _kml_sub(ls, "color", color)
        _kml_sub(ls, "width", width)
    for sid, color in (("launch", "ff00a000"), ("landing", "ff000000")):
        st = _kml_sub(doc, "Style", id=sid)
        _kml_sub(_kml_sub(st, "IconStyle"), "color", color)
    for phase, idx in zip(("powered", "coast"), _phase_slices(powered)):
        if len(idx) < 2:
            continue
        pm = _kml_sub(doc, "Placemark")
        _kml_sub(pm, "name", f"{phase} flight")
        _kml_sub(pm, "description", f"t = {t[idx[0]]:.3f} .. {t[idx[-1]]:.3f} s")
        _kml_sub(pm, "styleUrl", f"#{phase}")
        ls = _kml_sub(pm, "LineString")
        _kml_sub(ls, "extrude", "0")
        _kml_sub(ls, "tessellate", "0")
        _kml_sub(ls, "altitudeMode", "absolute")
        _kml_sub(ls, "coordinates", " ".join(
            f"{lon[i]:.7f},{lat[i]:.7f},{alt[i]:.2f}" for i in idx))
    for name, (la, lo, ti) in (("launch", launch), ("landing", landing)):
        pm = _kml_sub(doc, "Placemark")
        _kml_sub(pm, "name", name)
        _kml_sub(pm, "description", f"t = {ti:.3f} s")
        _kml_sub(pm, "styleUrl", f"#{name}")
        pt = _kml_sub(pm, "Point")
        _kml_sub(pt, "altitudeMode", "clampToGround")
        _kml_sub(pt, "coordinates", f"{lo:.7f},{la:.7f},0")
    tree = ET.ElementTree(root)
    ET.indent(tree, space=" ")
    tree.write(path, encoding="UTF-8", xml_declaration=True)


def _write_csv(path, header, columns):
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(header)
        for row in zip(*columns):
            w.writerow([repr(float(x)) if isinstance(x, (float, np.floating)) else x for x in row])


def write_nominal_files(out_dir, scenario, frame="rotating", *,
                        flight: NominalFlight | None = None, doc: dict | None = None) -> list:
    """Write the report's figures and the flight's files into ``out_dir`` (created if needed).

    Files (``FILE_NAMES``): eci_state.png, kepler_elements.png, ground_track.png,
    trajectory_3d.png, tracking.png, dynamic_pressure.png, altitude.png, trajectory.csv,
    ground_track.csv, ground_track.kml, ground_track.geojson. Earth-fixed values in ``frame``.

    Args:
      out_dir: directory.
      scenario: ``Scenario``.
      frame: "rotating" or "seed".
      flight, doc: an already flown ``fly_nominal`` and its ``nominal_outputs``, to reuse.
    Returns:
      list of the written ``Path``s.
    """
    from . import plots  # matplotlib only here, never in the numerical core

    _check_frame(frame)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    flight = flight or fly_nominal(scenario)
    doc = doc or nominal_outputs(scenario, frame, flight=flight)
    view = frame_view(flight, frame)
    h = flight.history
    t = h.t_s
    tb = doc["burnout_time_s"]
    # fly_history sets the last altitude to 0 (the landing point); recompute it if not landed.
    alt = np.array(h.alt_m, float)
    if doc["status"] != "landed":
        alt[-1] = float(np.linalg.norm(h.r_eci_m[-1])) - R_EARTH_M
    frame_word = "rotating frame" if frame == "rotating" else "seed report's frozen frame"
    paths = [
        plots.plot_eci_state(t, h.r_eci_m, h.v_eci_mps, out / "eci_state.png", burnout_t=tb),
        plots.plot_kepler(t, jax.device_get(_kepler_history_jit(
            jnp.asarray(h.r_eci_m), jnp.asarray(h.v_eci_mps))), out / "kepler_elements.png",
            burnout_t=tb),
        plots.plot_ground_track(
            view.lat_deg, view.lon_deg, h.powered, out / "ground_track.png",
            launch=(view.lat_deg[0], view.lon_deg[0]),
            landing=(view.landing_lat_deg, view.landing_lon_deg),
            station=(scenario.ground_station["latitude_deg"],
                     scenario.ground_station["longitude_deg"]),
            title=f"Ground track ({frame_word}); range {view.range_km:.1f} km"),
        plots.plot_trajectory_3d(view.r_ecef_m, h.powered, out / "trajectory_3d.png",
                                 title=f"Trajectory in ECEF ({frame_word})"),
        plots.plot_tracking(t, view.az_deg, view.el_deg, out / "tracking.png", view.windows,
                            title=f"Azimuth and elevation of the tracking antenna ({frame_word})"),
        plots.plot_dynamic_pressure(t, h.q_pa, out / "dynamic_pressure.png",
                                    max_q=(doc["max_q_time_s"], doc["max_q_pa"]), burnout_t=tb),
        plots.plot_altitude(t, alt, out / "altitude.png",
                            apogee=(doc["apogee_time_s"], doc["apogee_km"]), burnout_t=tb),
    ]
    paths = [Path(p) for p in paths]

    powered = np.asarray(h.powered, bool)
    _write_csv(out / "trajectory.csv", TRAJECTORY_COLUMNS, [
        t, *h.r_eci_m.T, *h.v_eci_mps.T, *view.r_ecef_m.T, view.lat_deg, view.lon_deg, alt,
        h.q_pa, powered.astype(int), np.asarray(h.layer, int), view.az_deg, view.el_deg,
        view.slant_range_m])
    _write_csv(out / "ground_track.csv", GROUND_TRACK_COLUMNS,
               [t, view.lat_deg, view.lon_deg, alt, powered.astype(int)])
    launch = (float(view.lat_deg[0]), float(view.lon_deg[0]), float(t[0]))
    landing = (view.landing_lat_deg, view.landing_lon_deg, float(doc["flight_time_s"]))
    args = (t, view.lat_deg, view.lon_deg, alt, powered, launch, landing, frame)
    _write_kml(out / "ground_track.kml", *args)
    _write_geojson(out / "ground_track.geojson", *args)
    paths += [out / n for n in ("trajectory.csv", "ground_track.csv", "ground_track.kml",
                                "ground_track.geojson")]
    return paths


def run_nominal(scenario, args):
    """CLI entry point of ``rocketjax nominal``: ``args.frame``, ``args.out`` (Path or None)."""
    from .cli import CommandResult

    frame = getattr(args, "frame", None) or "rotating"
    flight = fly_nominal(scenario)
    doc = nominal_outputs(scenario, frame, flight=flight)
    files = []
    text = format_nominal(doc)
    out = getattr(args, "out", None)
    if out is not None:
        files = [str(p) for p in write_nominal_files(out, scenario, frame, flight=flight, doc=doc)]
        text += f"\nWrote {len(files)} files into {out}: {', '.join(Path(f).name for f in files)}\n"
    return CommandResult(json=doc, text=text, files=files)
