"""``rocketjax nominal``: one flight to impact, reported in the seed report's words."""

from __future__ import annotations

import math
from pathlib import Path

from ..io.products import write_nominal_files
from ..report import FRAMES, nominal
from .shell import CommandResult

__all__ = ["NAME", "HELP", "DESCRIPTION", "add_arguments", "run", "format_nominal"]

NAME = "nominal"
HELP = "one flight to impact, reported like the seed report"
DESCRIPTION = ("One flight to impact, reported like the seed report: flight time, apogee, maximum "
               "speed and dynamic pressure with their times, landing point and range, then the "
               "burnout state, the coast orbit, the ground station's tracking and the "
               "integrator's own error estimate. --out DIR writes the report's figures (PNG), "
               "trajectory.csv, ground_track.csv, ground_track.kml/.geojson and nominal.json.")


def add_arguments(p) -> None:
    p.add_argument("--frame", choices=FRAMES, default="rotating",
                   help="Earth-fixed output frame: rotating (the true Earth-fixed frame) or seed "
                        "(the report's frozen frame, which reproduces its printed numbers)")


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


def run(scenario, args) -> CommandResult:
    """``args.frame``, ``args.out`` (Path or None)."""
    result = nominal(scenario, getattr(args, "frame", None) or "rotating")
    files = []
    text = format_nominal(result.doc)
    out = getattr(args, "out", None)
    if out is not None:
        files = [str(p) for p in write_nominal_files(result, out)]
        text += f"\nWrote {len(files)} files into {out}: {', '.join(Path(f).name for f in files)}\n"
    return CommandResult(json=result.doc, text=text, files=files)
