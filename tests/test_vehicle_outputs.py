"""``rocketjax nominal``'s vehicle outputs (analysis/vehicle_outputs.py): the events against the
schedule worked out here from the scenario file, the rail exit and the impact against the flown
history, thrust and mass against the curves, ``thrust.png``; a ``[vehicle]`` scenario keeps every
older key of its JSON unchanged."""

import json
import math
import tomllib
from pathlib import Path

import numpy as np
import pytest

import rocketjax as rj
from rocketjax.analysis import report, vehicle_outputs
from rocketjax.cli.nominal import format_nominal
from rocketjax.core.constants import OMEGA_EARTH_RAD_S
from rocketjax.io import jsonfile, products
from rocketjax.reference.vehicle import reference_vehicle_flight

# one process runs this module, so its shared fixtures compile once (pyproject: loadgroup)
pytestmark = pytest.mark.xdist_group("dart_nominal")

SCEN = Path(__file__).resolve().parent.parent / "studies" / "scenarios"
NEW_KEYS = ("bodies", "events", "rail_exit_time_s", "rail_exit_speed_mps",
            "rail_exit_air_speed_mps", "liftoff_thrust_to_weight", "max_acceleration_mps2",
            "max_mach", "apogee_above_ground_m", "impact_speed_mps")
# the keys of nominal's JSON before the vehicle outputs, in their order
OLD_KEYS = ("status", "flight_time_s", "apogee_km", "apogee_time_s", "max_speed_mps",
            "max_speed_time_s", "max_q_pa", "max_q_time_s", "landing_lat_deg",
            "landing_lon_deg", "range_km", "burnout_time_s", "landing_error_estimate_m",
            "error_estimate", "frame", "final_state", "max_flight_time_s", "burnout", "launch",
            "n_steps", "tracking", "kepler_coast", "other_frame")
G0 = 9.80665


def _ground_speed(r, v):
    r, v = np.asarray(r, float), np.asarray(v, float)
    return float(np.linalg.norm(v - OMEGA_EARTH_RAD_S * np.array([-r[1], r[0], 0.0])))


@pytest.fixture(scope="module")
def dart():
    """The two-stage dart off its 8 m rail (curves, a separation delay, a coast)."""
    path = SCEN / "two_stage_dart.toml"
    return tomllib.loads(path.read_text()), rj.nominal(rj.load_scenario(str(path)))


@pytest.fixture(scope="module")
def seed():
    return rj.nominal(rj.default_scenario())


def _schedule(d):
    """[(name, time)] of a [[stage]] file's schedule, worked out from the file: ign_k = the
    previous separation + ignition_delay_s, burnout = ign_k + the curve's last time /
    thrust_scale, separation = burnout + separation_delay_s."""
    out, t_sep = [], 0.0
    stages = d["stage"]
    for i, s in enumerate(stages):
        ign = t_sep + s.get("ignition_delay_s", 0.0)
        bo = ign + s["thrust_time_s"][-1] / s.get("thrust_scale", 1.0)
        out += [(f"{s['name']}.ignition", ign), (f"{s['name']}.burnout", bo)]
        if i < len(stages) - 1 or s.get("separates", False):
            t_sep = bo + s.get("separation_delay_s", 0.0)
            out.append((f"{s['name']}.separation", t_sep))
    return out


def test_events_follow_the_schedule_in_order(dart):
    d, res = dart
    doc, h = res.doc, res.flight.history
    times = [e["time_s"] for e in doc["events"]]
    assert times == sorted(times)
    # the payload's flight; each spent stage's apogee and impact are its body's
    ev = [e for e in doc["events"] if e["body"] == "payload"]
    names = [e["name"] for e in ev]
    assert names == ["booster.ignition", "liftoff", "rail.exit", "booster.burnout",
                     "booster.separation", "sustainer.ignition", "sustainer.burnout",
                     "sustainer.separation", "payload.apogee", "payload.impact"]
    for stage in ("booster", "sustainer"):
        mine = [e["name"] for e in doc["events"] if e["body"] == stage]
        assert mine == [f"{stage}.apogee", f"{stage}.impact"]
    by_name = {e["name"]: e for e in ev}
    t = np.asarray(h.t_s, float)
    for name, time in _schedule(d):
        e = by_name[name]
        assert e["body"] == "payload"
        assert e["time_s"] == pytest.approx(time, abs=1e-9), name
        # a located event ends a step: the history has a sample there, and its values are it
        k = int(np.argmin(np.abs(t - time)))
        assert abs(t[k] - time) < 1e-9, name
        assert e["altitude_m"] == pytest.approx(float(h.alt_m[k]), abs=1e-9)
        assert e["speed_mps"] == pytest.approx(_ground_speed(h.r_eci_m[k], h.v_eci_mps[k]),
                                               abs=1e-9)
    # simultaneous: the sustainer burns out and separates at once, burnout first
    assert by_name["sustainer.separation"]["time_s"] == by_name["sustainer.burnout"]["time_s"]
    apo, imp = by_name["payload.apogee"], by_name["payload.impact"]
    assert apo["time_s"] == doc["apogee_time_s"] and apo["altitude_m"] == doc["apogee_km"] * 1e3
    assert apo["speed_mps"] < 0.5 * doc["max_speed_mps"]  # it is moving horizontally only
    assert imp["time_s"] == doc["flight_time_s"]
    assert imp["altitude_m"] == pytest.approx(0.0, abs=1e-3)


def test_rail_exit_and_liftoff_against_the_history(dart):
    d, res = dart
    doc, h = res.doc, res.flight.history
    view = report.frame_view(res.flight, "rotating")
    r_ecef = np.asarray(view.r_ecef_m, float)
    along = np.linalg.norm(r_ecef - r_ecef[0], axis=1)
    t = np.asarray(h.t_s, float)
    k = int(np.flatnonzero(t == doc["rail_exit_time_s"])[0])
    rail = d["launch"]["rail_length_m"]
    assert along[k] == pytest.approx(rail, abs=2e-3)  # the rail's end (its event tolerance)
    assert (along[:k] < rail).all()
    speed = np.linalg.norm(np.asarray(view.v_ecef_mps, float), axis=1)
    assert doc["rail_exit_speed_mps"] == pytest.approx(speed[k], rel=1e-12)
    assert doc["rail_exit_air_speed_mps"] == pytest.approx(float(h.air_speed_mps[k]), rel=1e-12)
    assert 10.0 < doc["rail_exit_speed_mps"] < 100.0
    # at rest before the lift-off, moving after it
    t_lo = next(e["time_s"] for e in doc["events"] if e["name"] == "liftoff")
    assert 0.0 < t_lo < doc["rail_exit_time_s"]
    assert (speed[t < t_lo] < 1e-9).all() and (speed[t > t_lo] > 0).all()
    # the thrust to weight at the rail's exit (the rail departure's): the thrust there over the
    # weight there, well above the lift-off's (where the thrust just beats the weight's
    # component along the rail, about sin(elevation) of it)
    vh = vehicle_outputs.vehicle_history(res.flight)
    tw = doc["liftoff_thrust_to_weight"]
    assert tw == pytest.approx(float(vh.thrust_right_n[k]) / (float(vh.mass_right_kg[k]) * G0),
                               rel=1e-12)
    assert tw > 5.0 * math.sin(math.radians(d["launch"]["elevation_deg"]))


def test_rail_steps(dart):
    """On the rail the graded grid is skipped (the direction is held: no turn-over to resolve):
    steps of at most RAIL_STEP_S, shorter at the thrust curve's points, the lift-off and the
    rail's end (approached in halves), then the grid again from the rail's exit on."""
    from rocketjax.solver import integrator

    doc, h = dart[1].doc, dart[1].flight.history
    t = np.asarray(h.t_s, float)
    k = int(np.flatnonzero(t == doc["rail_exit_time_s"])[0])
    dt = np.diff(t[:k + 1])
    assert (dt <= integrator.RAIL_STEP_S * (1 + 1e-12)).all()
    assert 10 <= k <= 25  # the grid alone took 195 steps to the rail's end
    # after the exit the powered grid's own points (graded from the booster's ignition)
    n, p = 400, 3.5
    grid = 4.0 * (np.arange(1, n + 1) / n) ** p
    after = t[k + 1:k + 4]
    assert all(np.min(np.abs(grid - x)) < 1e-12 for x in after)


def test_vehicle_outputs_against_the_reference(dart):
    """The same keys of the independent reference path (its own events, rail and impact)."""
    d, res = dart
    doc = res.doc
    ref = reference_vehicle_flight(res.scenario.params(), d, model=res.scenario.solver.model,
                                   base_dir=str(SCEN))
    assert [e["name"] for e in doc["events"]] == [e["name"] for e in ref["all_events"]]
    for a, b in zip(doc["events"], ref["all_events"]):
        located = a["name"].rsplit(".", 1)[-1] not in ("apogee", "impact")
        assert abs(a["time_s"] - b["time_s"]) < (1e-9 if located else 0.01), a["name"]
        assert abs(a["altitude_m"] - b["altitude_m"]) < 2.0, a["name"]
        assert abs(a["speed_mps"] - b["speed_mps"]) < 0.01, a["name"]
    assert abs(doc["rail_exit_time_s"] - ref["rail_exit_time_s"]) < 1e-8
    for key in ("rail_exit_speed_mps", "rail_exit_air_speed_mps"):
        assert abs(doc[key] - ref[key]) < 1e-6, key
    assert doc["liftoff_thrust_to_weight"] == pytest.approx(ref["liftoff_thrust_to_weight"],
                                                            rel=1e-9)
    assert abs(doc["impact_speed_mps"] - ref["impact_speed_mps"]) < 0.01
    assert abs(doc["apogee_above_ground_m"] - ref["apogee_above_ground_m"]) < 2.0
    assert doc["max_mach"] == pytest.approx(ref["max_mach"], rel=1e-4)


def test_impact_speed_max_mach_and_apogee(dart):
    _, res = dart
    doc, h = res.doc, res.flight.history
    view = report.frame_view(res.flight, "rotating")
    assert doc["impact_speed_mps"] == pytest.approx(
        float(np.linalg.norm(view.v_ecef_mps[-1])), rel=1e-12)
    assert doc["impact_speed_mps"] == doc["events"][-1]["speed_mps"]
    assert doc["max_mach"] == pytest.approx(float(np.nanmax(h.mach)), rel=1e-12)
    assert doc["apogee_above_ground_m"] == pytest.approx(doc["apogee_km"] * 1e3, abs=1e-9)


def test_thrust_and_mass_follow_the_curves(dart):
    d, res = dart
    vh = res.vehicle_history()
    t = np.asarray(vh.t_s, float)
    booster, sustainer = d["stage"]
    m0 = (sum(s["dry_mass_kg"] + s["propellant_mass_kg"] for s in d["stage"])
          + d["payload"]["mass_kg"])
    u, f = np.asarray(booster["thrust_time_s"]), np.asarray(booster["thrust_n"], float)
    impulse = np.trapezoid(f, u)
    for j in range(1, len(u) - 1):  # each interior curve point is a step end
        k = int(np.argmin(np.abs(t - u[j])))
        assert t[k] == pytest.approx(u[j], abs=1e-9)
        burnt = booster["propellant_mass_kg"] * np.trapezoid(f[:j + 1], u[:j + 1]) / impulse
        assert vh.thrust_right_n[k] == pytest.approx(f[j], rel=1e-9)
        assert vh.mass_right_kg[k] == pytest.approx(m0 - burnt, rel=1e-9)
    # the booster's burnout: the whole propellant gone; its separation drops its dry mass
    k_bo = int(np.argmin(np.abs(t - u[-1])))
    assert vh.mass_left_kg[k_bo] == pytest.approx(m0 - booster["propellant_mass_kg"], rel=1e-9)
    t_sep = u[-1] + booster["separation_delay_s"]
    k_sep = int(np.argmin(np.abs(t - t_sep)))
    assert vh.mass_right_kg[k_sep] == pytest.approx(
        m0 - booster["propellant_mass_kg"] - booster["dry_mass_kg"], rel=1e-9)
    assert vh.thrust_right_n[k_sep] == 0.0
    # the largest acceleration of thrust and drag: at least the booster's peak thrust over the
    # mass then, less the drag it meets
    doc = res.doc
    j = int(np.argmax(f))
    k = int(np.argmin(np.abs(t - u[j])))
    a_thrust = f[j] / vh.mass_right_kg[k]
    drag = float(res.flight.history.q_pa[k]) * booster["cd"] * booster["reference_area_m2"]
    assert doc["max_acceleration_mps2"] >= a_thrust - drag / vh.mass_right_kg[k] - 1e-9
    assert doc["max_acceleration_mps2"] <= f.max() / (m0 - booster["propellant_mass_kg"])


def test_text_and_thrust_png(dart, tmp_path):
    _, res = dart
    text = format_nominal(res.doc)
    assert "Events (time, altitude, speed relative to the ground):" in text
    for e in res.doc["events"]:
        assert e["name"] in text
    assert "Rail exit at" in text and "thrust-to-weight there" in text
    paths = products.write_nominal_files(res, tmp_path)
    assert tmp_path / "thrust.png" in paths
    assert (tmp_path / "thrust.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert sorted(p.name for p in paths) == sorted(products.NOMINAL_FILES)
    doc = json.loads((tmp_path / "nominal.json").read_text())
    assert [e["name"] for e in doc["events"]] == [e["name"] for e in res.doc["events"]]


def test_vehicle_scenario_keeps_its_keys(seed, monkeypatch):
    doc = seed.doc
    assert tuple(doc)[:len(OLD_KEYS)] == OLD_KEYS
    assert tuple(doc)[len(OLD_KEYS):] == NEW_KEYS
    # the older keys come out byte for byte as without the vehicle outputs
    monkeypatch.setattr(report, "vehicle_outputs", lambda flight, status: {})
    old = report.nominal_outputs(seed.scenario, "rotating", flight=seed.flight)
    assert tuple(old) == OLD_KEYS
    assert jsonfile.dumps(old) == jsonfile.dumps({k: doc[k] for k in OLD_KEYS})


def test_vehicle_scenario_events(seed):
    doc = seed.doc
    p = seed.scenario.params()
    assert [e["name"] for e in doc["events"]] == ["vehicle.burnout", "payload.apogee",
                                                  "payload.impact"]
    t_b = float(p.fuel_mass_kg) / float(p.mass_flow_kgps)
    assert doc["events"][0]["time_s"] == pytest.approx(t_b, abs=1e-9)
    h = seed.flight.history
    k = int(np.argmin(np.abs(np.asarray(h.t_s) - t_b)))
    assert doc["events"][0]["speed_mps"] == pytest.approx(
        _ground_speed(h.r_eci_m[k], h.v_eci_mps[k]), rel=1e-12)
    for key in ("rail_exit_time_s", "rail_exit_speed_mps", "rail_exit_air_speed_mps"):
        assert doc[key] is None
    tw = float(p.mass_flow_kgps) * float(p.exhaust_velocity_mps) / (float(p.initial_mass_kg) * G0)
    assert doc["liftoff_thrust_to_weight"] == pytest.approx(tw, rel=1e-12)
    # at least the thrust less the drag over the mass at burnout (the lightest under thrust)
    m_b = float(p.initial_mass_kg) - float(p.fuel_mass_kg)
    thrust = float(p.mass_flow_kgps) * float(p.exhaust_velocity_mps)
    drag = float(h.q_pa[k]) * float(h.cd[k]) * float(p.reference_area_m2)
    assert doc["max_acceleration_mps2"] >= (thrust - drag) / m_b * (1 - 1e-9)
    assert doc["impact_speed_mps"] == doc["events"][-1]["speed_mps"] > 0
    assert doc["apogee_above_ground_m"] == doc["apogee_km"] * 1e3
    assert isinstance(vehicle_outputs.vehicle_outputs(seed.flight, doc["status"]), dict)


def test_a_vehicle_on_a_rail_over_raised_ground():
    """[vehicle] flown as one stage off a rail, the ground 20 m up: lift-off, rail exit, the
    vehicle's burnout (no ignition event), apogee and impact; heights above that ground."""
    d = {"vehicle": {"initial_mass_kg": 600.0, "fuel_mass_kg": 400.0, "mass_flow_kgps": 40.0,
                     "exhaust_velocity_mps": 2200.0, "reference_area_m2": 0.07, "cd": 0.3},
         "launch": {"latitude_deg": 36.85, "longitude_deg": -76.29, "rail_length_m": 6.0,
                    "azimuth_deg": 100.0, "elevation_deg": 82.0, "altitude_m": 20.001},
         "earth": {"ground_height_m": 20.0}}
    res = rj.nominal(rj.scenario_from_dict(d))
    doc, h = res.doc, res.flight.history
    assert doc["status"] == "landed"
    ev = {e["name"]: e for e in doc["events"]}
    assert list(ev) == ["liftoff", "rail.exit", "vehicle.burnout", "payload.apogee",
                        "payload.impact"]
    assert ev["liftoff"]["time_s"] == 0.0  # the thrust beats the weight at once
    assert ev["vehicle.burnout"]["time_s"] == pytest.approx(400.0 / 40.0, abs=1e-9)
    t = np.asarray(h.t_s, float)
    for name in ("rail.exit", "vehicle.burnout"):
        k = int(np.argmin(np.abs(t - ev[name]["time_s"])))
        assert t[k] == ev[name]["time_s"]
        assert ev[name]["speed_mps"] == pytest.approx(
            _ground_speed(h.r_eci_m[k], h.v_eci_mps[k]), rel=1e-12)
    assert doc["rail_exit_speed_mps"] == ev["rail.exit"]["speed_mps"] > 0
    # at the rail's exit: the constant thrust over the mass left there
    m_exit = 600.0 - 40.0 * doc["rail_exit_time_s"]
    assert doc["liftoff_thrust_to_weight"] == pytest.approx(40.0 * 2200.0 / (m_exit * G0),
                                                            rel=1e-12)
    assert doc["apogee_above_ground_m"] == pytest.approx(doc["apogee_km"] * 1e3 - 20.0,
                                                         abs=1e-9)
    assert ev["payload.impact"]["altitude_m"] == pytest.approx(20.0, abs=1e-3)
    # under thrust the largest acceleration is at burnout: thrust less drag over the dry mass
    k = int(np.argmin(np.abs(t - 10.0)))
    drag = float(h.q_pa[k]) * 0.3 * 0.07
    assert doc["max_acceleration_mps2"] >= (88000.0 - drag) / 200.0 * (1 - 1e-9)


def test_nominal_maps_carry_every_body(dart, tmp_path):
    """ground_track.kml/.geojson: each spent stage's track from its separation and its impact
    point (the body's landing in the JSON), with the property body."""
    import xml.etree.ElementTree as ET

    from rocketjax.io.geo import write_geojson, write_kml

    _, res = dart
    doc = products.ground_track_document(res)
    write_geojson(tmp_path / "t.geojson", doc)
    write_kml(tmp_path / "t.kml", doc)
    g = json.loads((tmp_path / "t.geojson").read_text())
    feats = {f["properties"]["name"]: f for f in g["features"]}
    for body in res.doc["bodies"][1:]:
        name = body["name"]
        line, pt = feats[f"{name} (spent)"], feats[f"{name} impact"]
        assert line["properties"]["body"] == pt["properties"]["body"] == name
        assert line["properties"]["t_start_s"] == pytest.approx(body["separation_time_s"])
        assert pt["properties"]["t_s"] == pytest.approx(body["flight_time_s"])
        lon, lat = pt["geometry"]["coordinates"][:2]
        assert lat == pytest.approx(body["landing_lat_deg"], abs=1e-6)
        assert lon == pytest.approx(body["landing_lon_deg"], abs=1e-6)
        assert line["geometry"]["coordinates"][-1][:2] == pytest.approx([lon, lat], abs=1e-6)
    assert {f["properties"].get("body") for f in g["features"]} == {None, "booster",
                                                                    "sustainer"}
    names = [p.text for p in ET.parse(tmp_path / "t.kml").getroot().iter(
        "{http://www.opengis.net/kml/2.2}name")]
    assert "booster (spent)" in names and "sustainer impact" in names
