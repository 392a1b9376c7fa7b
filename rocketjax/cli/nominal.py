"""``rocketjax nominal``: one flight to impact, reported in the seed report's words."""

from __future__ import annotations

import math
from pathlib import Path

from rocketjax.analysis.report import FRAMES, SEED_FRAME_SPHERE_ONLY, nominal
from rocketjax.cli.shell import (
    CommandResult,
    UsageError,
    flight_exit_code,
    flight_status_note,
)
from rocketjax.io.products import write_nominal_files

__all__ = ["NAME", "HELP", "DESCRIPTION", "add_arguments", "run", "format_nominal",
           "format_vehicle", "format_estimate", "estimate_warnings"]

NAME = "nominal"
HELP = "one flight to impact, reported like the seed report"
DESCRIPTION = ("One flight to impact, reported like the seed report: flight time, apogee, maximum "
               "speed and dynamic pressure with their times, landing point and range, then the "
               "burnout state, the vehicle's events, the coast orbit, the ground station's "
               "tracking and the integrator's own error estimate. --out DIR writes the report's "
               "figures (PNG, thrust.png among them), "
               "trajectory.csv, ground_track.csv, ground_track.kml/.geojson and nominal.json.")


def add_arguments(p) -> None:
    p.add_argument("--frame", choices=FRAMES, default="rotating",
                   help="Earth-fixed output frame: rotating (the true Earth-fixed frame) or seed "
                        "(the report's frozen frame, which reproduces its printed numbers; sphere "
                        "only, refused with [earth] model = \"wgs84\")")


def _ns(x, pos, neg):
    if x is None or not math.isfinite(x):
        return "n/a"
    return f"{abs(x):.6f} {pos if x >= 0 else neg}"


def _latlon(lat, lon):
    if lat is None or lon is None or not (math.isfinite(lat) and math.isfinite(lon)):
        return "n/a (not finite)"
    return f"{_ns(lat, 'N', 'S')} , {_ns(lon, 'E', 'W')}"


def _fmt(x, spec):
    return "n/a" if x is None or not math.isfinite(x) else format(x, spec)


_FRAME_WORDS = {
    "rotating": "rotating (true Earth-fixed frame: the sidereal angle advances during flight)",
    "seed": "seed (the report's frozen output frame: GAST of the launch epoch for every output)",
}


def _status_line(doc) -> str | None:
    """What a flight that did not simply land means, in words (None after a landing)."""
    st, end = doc["status"], doc["final_state"]
    t = _fmt(end["time_s"], ".2f")
    if st == "landed":
        return None
    if st == "impact_powered":
        return (f"Status: impact_powered: the vehicle hit the ground under thrust at {t} s, "
                f"before its burnout time ({_fmt(doc['burnout_time_s'], '.2f')} s); the impact "
                "point is given below")
    if st == "no_impact":
        return (f"Status: no_impact: still in flight at the horizon (max_flight_time_s = "
                f"{doc['max_flight_time_s']:g} s): no landing; the values are those up to then")
    if st == "nonfinite":
        return (f"Status: nonfinite: the state stopped being finite after {t} s: no landing, "
                "and the values below are not to be used")
    if st == "step_limit":
        return (f"Status: step_limit: the integrator's iteration budget ran out at {t} s: no "
                "landing")
    if st == "inaccurate":
        est = doc.get("error_estimate") or {}
        return ("Status: inaccurate: the integration misses its accuracy goals (error estimate: "
                f"{_landing_estimate(est.get('landing_m'))}, flight time "
                f"{_unit(est.get('flight_time_s'), 's')}, apogee "
                f"{_unit(est.get('apogee_m'), 'm')}): no trustworthy landing point; finer "
                "[solver] settings (e.g. a smaller time_scale_fraction, more powered_steps) fix it")
    return f"Status: {st}"


def _unit(x, unit) -> str:
    """An estimate with its unit ("n/a (not finite)" without one)."""
    return "n/a (not finite)" if x is None or not math.isfinite(x) else f"{x:.3g} {unit}"


def _landing_estimate(land) -> str:
    """The landing part of an error-estimate line: the distance, or why there is none."""
    if land is not None and math.isfinite(land):
        return f"landing {land:.3g} m"
    return ("landing not estimated (the flight and the same flight at half the steps do not both "
            "come down at the ground)")


def format_estimate(doc) -> str:
    """The error-estimate line of the text report."""
    est = doc.get("error_estimate") or {}
    goals = est.get("goals") or {}
    return (f"Error estimate (the same flight at half the steps, 16/15 of the difference): "
            f"{_landing_estimate(est.get('landing_m'))}, flight time "
            f"{_unit(est.get('flight_time_s'), 's')}, apogee "
            f"{_unit(est.get('apogee_m'), 'm')} (goals {goals.get('landing_m', 3):g} m, "
            f"{goals.get('flight_time_s', 0.01):g} s, {goals.get('apogee_m', 2):g} m)")


def estimate_warnings(doc) -> list[str]:
    """The one-line warning when the landing error estimate exceeds the 3 m goal (or the flight
    is flagged inaccurate)."""
    est = doc.get("error_estimate") or {}
    goal = (est.get("goals") or {}).get("landing_m", 3.0)
    land = doc.get("landing_error_estimate_m")
    advice = ("finer [solver] settings (e.g. a smaller time_scale_fraction or more "
              "powered_steps) bring it down")
    if land is not None and math.isfinite(land) and land > goal:
        flagged = (" (status inaccurate, exit status 6)" if doc["status"] == "inaccurate"
                   else "")
        return [f"the integrator's landing error estimate is {land:.3g} m, above the {goal:g} m "
                f"goal{flagged}: {advice}"]
    if doc["status"] == "inaccurate":
        return [f"the flight misses the integrator's accuracy goals (status inaccurate, exit "
                f"status 6): {advice}"]
    return []


def _with_unit(x, spec, unit) -> str:
    """A number and its unit, or "n/a" alone when it is missing or not finite."""
    return "n/a" if x is None or not math.isfinite(x) else f"{format(x, spec)} {unit}"


def format_vehicle(doc: dict) -> list[str]:
    """The text report's lines of the vehicle: its events (time, altitude, speed relative to the
    ground), the rail exit, the thrust-to-weight ratio, the largest acceleration and Mach
    number, the apogee above the ground and the impact speed."""
    if "events" not in doc:
        return []
    lines = ["Events (time, altitude, speed relative to the ground):"]
    for e in doc["events"]:
        lines.append(f"  {_with_unit(e['time_s'], '9.3f', 's')}  {e['name']:<28} altitude "
                     f"{_with_unit(e['altitude_m'], '.1f', 'm')}, speed "
                     f"{_with_unit(e['speed_mps'], '.2f', 'm/s')}")
    tw = _fmt(doc["liftoff_thrust_to_weight"], ".3f")
    t_exit = doc["rail_exit_time_s"]
    if t_exit is not None and math.isfinite(t_exit):
        lines.append(f"Rail exit at {t_exit:.3f} s: speed "
                     f"{_with_unit(doc['rail_exit_speed_mps'], '.2f', 'm/s')} relative to the "
                     f"ground, {_with_unit(doc['rail_exit_air_speed_mps'], '.2f', 'm/s')} to "
                     f"the air; thrust-to-weight there {tw}")
    else:
        lines.append(f"Thrust-to-weight at the first ignition: {tw}")
    acc = doc["max_acceleration_mps2"]
    g = (f" ({acc / 9.80665:.2f} g0)" if acc is not None and math.isfinite(acc) else "")
    impact = doc["impact_speed_mps"]
    impact = (f"; impact speed {impact:.2f} m/s"
              if impact is not None and math.isfinite(impact) else "")
    lines.append(f"Maximum acceleration (thrust and drag) {_with_unit(acc, '.2f', 'm/s^2')}{g}; "
                 f"maximum Mach {_fmt(doc['max_mach'], '.3f')}; apogee "
                 f"{_with_unit(doc['apogee_above_ground_m'], '.1f', 'm')} above the ground"
                 f"{impact}")
    return lines + format_bodies(doc)


def format_bodies(doc: dict) -> list[str]:
    """The text report's lines of the bodies (with spent stages or canopies): each body's
    status, impact point, range, flight time, impact speed, descent rate under its last canopy
    and landing error estimate."""
    bodies = doc.get("bodies") or []
    if len(bodies) < 2 and not any(b["descent_rate_mps"] is not None for b in bodies):
        return []
    lines = ["Bodies (impact point, range from the launch point, flight time from lift-off):"]
    for b in bodies:
        if b["landing_lat_deg"] is None:
            lines.append(f"  {b['name']:<12} {b['status']}")
            continue
        rate = b["descent_rate_mps"]
        rate = f", descent {rate:.2f} m/s under canopy" if rate is not None else ""
        lines.append(f"  {b['name']:<12} {b['status']}: {b['landing_lat_deg']:.6f} N "
                     f"{b['landing_lon_deg']:.6f} E, {b['range_km']:.3f} km, "
                     f"{b['flight_time_s']:.2f} s, impact "
                     f"{_with_unit(b['impact_speed_mps'], '.2f', 'm/s')}{rate}, error estimate "
                     f"{_with_unit(b['landing_error_estimate_m'], '.3f', 'm')}")
    return lines


def format_nominal(doc: dict) -> str:
    """Text report in the seed report's wording (its printed lines), plus burnout, coast orbit,
    tracking, frames and the error estimate; a flight that did not land says so in words."""
    st = doc["status"]
    ground = st in ("landed", "impact_powered")
    lines = []
    status = _status_line(doc)
    if status:
        lines += [status, ""]
    if st == "landed":
        lines.append(f"Total flight time is {doc['flight_time_s']:.2f} seconds")
    else:
        lines.append(f"The flight ended after {_fmt(doc['final_state']['time_s'], '.2f')} seconds")
    lines += [
        "",
        f"Maximum altitude of the orbit: {_fmt(doc['apogee_km'], '.4f')} km",
        f"Corresponding time: {_fmt(doc['apogee_time_s'], '.2f')} seconds",
        "",
        f"The maximum velocity during flight: {_fmt(doc['max_speed_mps'], '.4f')} m/s",
        f"Corresponding time: {_fmt(doc['max_speed_time_s'], '.2f')} seconds",
        "",
        f"The maximum dynamic pressure during flight: {_fmt(doc['max_q_pa'], '.4f')} Pa",
        f"Corresponding time: {_fmt(doc['max_q_time_s'], '.2f')} seconds",
        "",
    ]
    if st == "landed":
        lines += [f"Landing coordinates: {_latlon(doc['landing_lat_deg'], doc['landing_lon_deg'])}",
                  "", f"Range of the flight: {_fmt(doc['range_km'], '.4f')} km", ""]
    elif st == "impact_powered":
        lines += [f"Impact coordinates (under thrust): "
                  f"{_latlon(doc['landing_lat_deg'], doc['landing_lon_deg'])}", "",
                  f"Range of the flight: {_fmt(doc['range_km'], '.4f')} km", ""]
    else:
        end = doc["final_state"]
        lines += [f"No landing. Last state at {_fmt(end['time_s'], '.2f')} s: "
                  f"{_latlon(end['lat_deg'], end['lon_deg'])}, altitude "
                  f"{_fmt(end['altitude_km'], '.4f')} km", ""]
    b = doc["burnout"]
    if b.get("reached", True):
        lines += [
            f"Burnout at {b['time_s']:.2f} seconds: altitude {_fmt(b['altitude_km'], '.4f')} km, "
            f"downrange {_fmt(b['downrange_km'], '.4f')} km",
            f"  inertial speed {_fmt(b['speed_inertial_mps'], '.4f')} m/s, ground-relative "
            f"speed {_fmt(b['speed_ground_mps'], '.4f')} m/s heading "
            f"{_fmt(b['heading_ground_deg'], '.4f')} deg (clockwise from north), air-relative "
            f"speed {_fmt(b['speed_air_mps'], '.4f')} m/s",
            f"  flight-path angle {_fmt(b['flight_path_angle_air_deg'], '.4f')} deg relative to "
            f"the air, {_fmt(b['flight_path_angle_ground_deg'], '.4f')} deg to the ground, "
            f"{_fmt(b['flight_path_angle_inertial_deg'], '.4f')} deg inertial",
        ]
    else:
        lines.append(f"No burnout: the flight ended at "
                     f"{_fmt(doc['final_state']['time_s'], '.2f')} s, before its burnout time "
                     f"({b['time_s']:.2f} s)")
    k = doc["kepler_coast"]
    if k is not None:
        where = (f"at {k['time_s']:.2f} s, {k['altitude_km']:.1f} km up, where drag has fallen "
                 "below 0.001 m/s^2" if k["out_of_atmosphere"] else
                 "at burnout, still in the atmosphere (drag changes it)")
        lines.append(
            f"Coast orbit (osculating, {where}): e = {_fmt(k['e'], '.6f')}, a = "
            f"{_fmt(k['a_km'], '.4f')} km, inclination {_fmt(k['inc_deg'], '.4f')} deg, period "
            f"{_fmt(k['period_s'], '.2f')} s, apogee altitude {_fmt(k['apogee_alt_km'], '.4f')} "
            f"km, perigee altitude {_fmt(k['perigee_alt_km'], '.4f')} km")
    lines += format_vehicle(doc)
    tr = doc["tracking"]
    if tr["first_rise_s"] is None:
        lines.append("Tracking: the vehicle is never above the ground station's horizon")
    else:
        lines.append(
            f"Tracking: maximum elevation {tr['max_elevation_deg']:.4f} deg at "
            f"{tr['max_elevation_time_s']:.2f} seconds; visible from {tr['first_rise_s']:.2f} "
            f"to {tr['last_set_s']:.2f} seconds")
    lines.append(format_estimate(doc))
    lines += ["", f"Frame: {_FRAME_WORDS[doc['frame']]}"]
    if doc["other_frame"] is None:  # WGS 84: the seed's frozen frame is the sphere's
        lines.append("Earth: WGS 84 (geodetic latitudes, heights above the ellipsoid, not the "
                     "geoid)")
    o = doc["other_frame"]
    if ground and o:
        lines.append(
            f"In the {o['frame']} frame (--frame {o['frame']}): "
            f"{'landing' if st == 'landed' else 'impact'} "
            f"{_latlon(o['landing_lat_deg'], o['landing_lon_deg'])}, range "
            f"{_fmt(o['range_km'], '.4f')} km")
    return "\n".join(lines) + "\n"


def motor_checks(scenario) -> list[dict]:
    """The motor file of each stage that has one, with the file's implied case mass (loaded
    minus propellant), which the stage's ``dry_mass_kg`` should include."""
    spec = scenario.vehicle_spec
    out = []
    for st in (spec.stages if spec is not None else ()):
        m = st.motor
        if m is None:
            continue
        out.append({"stage": st.name, "file": m.path, "motor": m.name,
                    "manufacturer": m.manufacturer, "total_impulse_ns": st.total_impulse_ns,
                    "burn_time_s": st.burn_time_s, "propellant_mass_kg": m.propellant_mass_kg,
                    "loaded_mass_kg": m.total_mass_kg, "case_mass_kg": m.case_mass_kg,
                    "stage_dry_mass_kg": st.dry_mass_kg})
    return out


def format_motors(motors: list[dict]) -> str:
    return "".join(
        f"Motor of stage {m['stage']}: {m['motor']} ({m['manufacturer']}), {m['file']}: impulse "
        f"{m['total_impulse_ns']:.1f} N s over {m['burn_time_s']:.3f} s, propellant "
        f"{m['propellant_mass_kg']:.4g} kg, loaded {m['loaded_mass_kg']:.4g} kg: implied case "
        f"mass {m['case_mass_kg']:.4g} kg (the stage's dry_mass_kg "
        f"{m['stage_dry_mass_kg']:.6g} kg should include it)\n" for m in motors)


def run(scenario, args) -> CommandResult:
    """``args.frame``, ``args.out`` (Path or None)."""
    frame = getattr(args, "frame", None) or "rotating"
    if frame == "seed" and scenario.solver.model.earth == "wgs84":
        raise UsageError(f"--frame seed: {SEED_FRAME_SPHERE_ONLY}")
    result = nominal(scenario, frame)
    files = []
    text = format_nominal(result.doc)
    motors = motor_checks(scenario)
    if motors:  # the motor files' case masses, as a check of the stages' dry masses
        result.doc["motors"] = motors
        text += "\n" + format_motors(motors)
    out = getattr(args, "out", None)
    if out is not None:
        files = [str(p) for p in write_nominal_files(result, out)]
        text += f"\nWrote {len(files)} files into {out}: {', '.join(Path(f).name for f in files)}\n"
    warnings = estimate_warnings(result.doc)
    status = result.doc["status"]
    if status != "inaccurate":  # the estimate's warning says that one
        note = flight_status_note(status)
        if note:
            warnings.append(note)
    return CommandResult(json=result.doc, text=text, files=files, warnings=warnings,
                         exit_code=flight_exit_code(status))
