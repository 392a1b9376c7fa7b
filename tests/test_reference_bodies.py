"""The reference path's bodies (rocketjax.reference.bodies): spent stages and parachute descents
against closed forms, and the trigger rules.

* a payload under its main canopy lands at the terminal speed sqrt(2 m g / (rho cd_area)) (plus
  its first-order lag in a density that grows as it falls), on the sphere and on WGS 84; under a
  steady wind it drifts with the air;
* a spent stage without drag (spent_cd 0) lands at the two-body (Kepler) impact point of its
  separation state, rotated into the Earth-fixed frame at the impact time;
* triggers: ties of full time (the later listed counts), the latest full counts, an altitude
  trigger above the apogee fires at the apogee, after_s / after_burnout_s from arming, apogee
  triggers of a body separated while descending fire at its separation, triggers and full times
  after the impact are ignored;
* a scenario without [[parachute]] and without a separating stage flies bit for bit as before
  (tests/data/reference_vehicle_golden.json, written by the reference before bodies existed).
"""

import copy
import json
import math
import tomllib
from pathlib import Path

import numpy as np
import pytest

from rocketjax.core.constants import MU_EARTH_M3_S2, OMEGA_EARTH_RAD_S, R_EARTH_M
from rocketjax.reference import vehicle as rv
from rocketjax.reference.flight import _FullModel, _rot_z
from rocketjax.scenario.loader import default_scenario, scenario_from_dict

ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = ROOT / "studies" / "scenarios"
GOLDEN = Path(__file__).resolve().parent / "data" / "reference_vehicle_golden.json"
HORIZON = 4000.0
W = OMEGA_EARTH_RAD_S


def rocket(earth="sphere", sep_delay=1.0, ground=0.0, **stage):
    """A one-stage solid that separates from a 10 kg payload: burnout 3 s, separation 4 s at
    2.8 km and 1.0 km/s; the payload's apogee 16.5 km near 51 s (no canopy)."""
    st = {"name": "booster", "dry_mass_kg": 20.0, "propellant_mass_kg": 30.0, "cd": 0.4,
          "reference_area_m2": 0.02, "mass_flow_kgps": 10.0, "exhaust_velocity_mps": 2000.0,
          "separation_delay_s": sep_delay, "spent_cd": 1.5, "separates": True}
    st.update(stage)
    data = {
        "stage": [st],
        "payload": {"mass_kg": 10.0, "cd": 0.3, "reference_area_m2": 0.01},
        "launch": {"rail_length_m": 5.0, "elevation_deg": 85.0, "azimuth_deg": 90.0,
                   "latitude_deg": 30.0, "longitude_deg": 10.0, "altitude_m": ground + 0.001},
        "earth": {"model": earth, "ground_height_m": ground},
    }
    return data


def chute(name, cd_area, trigger, lag=0.0, body="payload"):
    return {"name": name, "body": body, "cd_area_m2": cd_area, "trigger": trigger, "lag_s": lag}


DROGUE = chute("drogue", 0.5, "apogee", 1.0)
MAIN = chute("main", 5.0, {"altitude_m": 450.0}, 2.0)


def fly(data, chutes=(), overrides=None, scales=None, **kw):
    """The reference flight of ``data`` with ``chutes`` (the scenario object is built without
    them: the parameters the reference reads do not depend on them); ``scales``: FlightParams
    fields replaced (``cd_scale``...)."""
    s = scenario_from_dict(data)
    full = {**data, "parachute": [dict(c) for c in chutes]} if chutes else data
    kw.setdefault("max_time_s", HORIZON)
    params = s.params()._replace(**(scales or {}))
    r = rv.reference_vehicle_flight(params, full, model=s.solver.model, overrides=overrides,
                                    **kw)
    return r, s


def body(r, name):
    return next(b for b in r["bodies"] if b["name"] == name)


def steady_descent(s, b, cd_area, mass, wind_en=(0.0, 0.0)):
    """(descent rate, ground speed) of a body at its terminal velocity at the impact point of
    body ``b``: the air-relative velocity u with 0.5 rho cd_area |u| u = m F, F = gravity +
    centrifugal - 2 omega x (u + wind) (a fixed point), rho at the impact height; plus the lag
    of a body whose terminal speed falls as the air thickens: |u| + v_t^3 / (4 g H) with
    1 / H = -(d rho / d h) / rho (v_t = |u|, g = |F|)."""
    am = _FullModel(s.params(), s.solver.model)
    r = np.asarray(b["r_eci_land_m"])
    x, y, z = (float(c) for c in r)
    up = np.array(am._up(x, y, z)) if am.wgs84 else r / np.linalg.norm(r)
    east = np.cross([0.0, 0.0, 1.0], up)
    east /= np.linalg.norm(east)
    north = np.cross(up, east)
    omega = np.array([0.0, 0.0, W])
    g = np.array(am._gravity(x, y, z)) + W * W * np.array([x, y, 0.0])
    wind = wind_en[0] * east + wind_en[1] * north
    h = am.height_m(r)

    def rho(hh):
        return am.atm.in_piece(hh, am.atm.piece_of(hh))[0]

    c = 0.5 * rho(h) * cd_area
    u = np.zeros(3)
    for _ in range(50):
        f = g - 2.0 * np.cross(omega, u + wind)
        u = f / np.linalg.norm(f) * math.sqrt(mass * np.linalg.norm(f) / c)
    dh = 1.0
    inv_h = -(rho(h + dh) - rho(h - dh)) / (2 * dh) / rho(h)
    vt, gn = float(np.linalg.norm(u)), float(np.linalg.norm(f))
    u = u * (1.0 + vt**2 * inv_h / (4.0 * gn))
    v = u + wind
    return -float(v @ up), float(np.linalg.norm(v))


def terminal_speed(s, b, cd_area, mass):
    return steady_descent(s, b, cd_area, mass)[0]


# ---------------------------------------------------------------------------------------------
# Descent under a canopy
# ---------------------------------------------------------------------------------------------


@pytest.mark.parametrize("earth", ["sphere", "wgs84"])
def test_descent_under_the_main_reaches_the_terminal_speed(earth):
    r, s = fly(rocket(earth), [DROGUE, MAIN])
    p = body(r, "payload")
    assert p["status"] == r["status"] == "landed"
    vt = terminal_speed(s, p, 5.0, 10.0)
    assert 5.0 < vt < 6.5
    assert p["descent_rate_mps"] == pytest.approx(vt, rel=1e-6)
    # still air: the ground speed at the impact is nearly the descent (the drogue's drift has
    # decayed; what is left is the Coriolis and centrifugal drift, ~5 mm/s)
    assert p["impact_speed_mps"] == pytest.approx(steady_descent(s, p, 5.0, 10.0)[1], rel=1e-6)
    assert p["impact_speed_mps"] == pytest.approx(p["descent_rate_mps"], rel=1e-5)
    # the drogue alone (main never full) gives its own, faster descent
    r2, _ = fly(rocket(earth), [DROGUE])
    p2 = body(r2, "payload")
    assert p2["descent_rate_mps"] == pytest.approx(terminal_speed(s, p2, 0.5, 10.0), rel=1e-5)


def test_canopy_drag_has_the_density_scale_and_not_the_cd_scale():
    """density_scale 0.8 and cd_scale 2: the descent under the main is the terminal speed in
    the scaled air with the canopy's own Cd S."""
    data = rocket()
    data["atmosphere"] = {"density_scale": 0.8}
    r, s = fly(data, [DROGUE, MAIN], scales={"cd_scale": 2.0})
    p = body(r, "payload")
    vt = terminal_speed(s, p, 5.0, 10.0)  # s's air: density_scale 0.8
    assert p["descent_rate_mps"] == pytest.approx(vt, rel=1e-6)
    nominal, s0 = fly(rocket(), [DROGUE, MAIN])
    p0 = body(nominal, "payload")
    # sqrt(0.8) but for the lag term (v_t^3 / (4 g H) / v_t ~ 1e-4, larger in thinner air)
    assert p0["descent_rate_mps"] / p["descent_rate_mps"] == pytest.approx(math.sqrt(0.8),
                                                                           rel=1e-4)
    assert p["apogee_km"] < p0["apogee_km"] - 0.5  # the ascent did take the cd_scale


def test_wind_drift_under_the_canopy():
    """A uniform 7 m/s wind from the west: under the main the body moves with the air, so its
    ground speed at the impact is sqrt(descent^2 + 7^2) (less the Coriolis terms)."""
    data = rocket()
    data["wind"] = {"altitude_m": [0.0, 30000.0], "east_mps": [7.0, 7.0],
                    "north_mps": [0.0, 0.0]}
    r, s = fly(data, [DROGUE, MAIN])
    p = body(r, "payload")
    descent, speed = steady_descent(s, p, 5.0, 10.0, wind_en=(7.0, 0.0))
    assert p["impact_speed_mps"] == pytest.approx(speed, rel=1e-6)
    assert p["descent_rate_mps"] == pytest.approx(descent, rel=1e-6)
    assert p["impact_speed_mps"] == pytest.approx(math.hypot(descent, 7.0), rel=1e-4)


def test_dispersed_cd_area_and_lag():
    nominal, s = fly(rocket(), [DROGUE, MAIN])
    r, _ = fly(rocket(), [DROGUE, MAIN], overrides={"parachute.main.cd_area_m2": 10.0,
                                                    "parachute.main.lag_s": 4.5})
    p, p0 = body(r, "payload"), body(nominal, "payload")
    assert p["descent_rate_mps"] == pytest.approx(terminal_speed(s, p, 10.0, 10.0), rel=1e-6)
    assert p["chute_full_s"][1] == p["chute_trigger_s"][1] + 4.5
    assert p0["chute_full_s"][1] == p0["chute_trigger_s"][1] + 2.0
    # same trigger (the drogue's flight down to 450 m is the same)
    assert p["chute_trigger_s"] == p0["chute_trigger_s"]
    with pytest.raises(ValueError, match="parachute.reserve.lag_s"):
        fly(rocket(), [DROGUE, MAIN], overrides={"parachute.reserve.lag_s": 1.0})
    with pytest.raises(ValueError, match="'main': cd_area_m2 must be > 0"):
        fly(rocket(), [DROGUE, MAIN], overrides={"parachute.main.cd_area_m2": 0.0})


# ---------------------------------------------------------------------------------------------
# A spent stage in vacuum: the two-body impact point
# ---------------------------------------------------------------------------------------------


def kepler_impact(r0, v0, radius):
    """(time of flight, ECI position) from (r0, v0) to the first descent through |r| = radius
    on the two-body conic (closed form: true, eccentric and mean anomalies)."""
    h = np.cross(r0, v0)
    rn = np.linalg.norm(r0)
    e_vec = np.cross(v0, h) / MU_EARTH_M3_S2 - r0 / rn
    e = np.linalg.norm(e_vec)
    a = 1.0 / (2.0 / rn - float(v0 @ v0) / MU_EARTH_M3_S2)
    p = float(h @ h) / MU_EARTH_M3_S2
    pv = e_vec / e
    qv = np.cross(h, pv) / np.linalg.norm(h)
    nu0 = math.atan2(float(r0 @ qv), float(r0 @ pv)) % (2 * math.pi)
    nu1 = 2 * math.pi - math.acos((p / radius - 1.0) / e)  # the descending branch
    assert nu1 > nu0

    def mean(nu):
        ecc = 2.0 * math.atan(math.sqrt((1 - e) / (1 + e)) * math.tan(nu / 2.0))
        return ecc - e * math.sin(ecc)

    dm = (mean(nu1) - mean(nu0)) % (2 * math.pi)
    tof = dm * math.sqrt(a**3 / MU_EARTH_M3_S2)
    return tof, radius * (math.cos(nu1) * pv + math.sin(nu1) * qv)


def test_spent_stage_without_drag_lands_at_the_kepler_point():
    data = rocket(spent_cd=0.0, impact_height_m=-30.0)
    r, s = fly(data)
    b = body(r, "booster")
    assert b["status"] == "landed" and b["separation_time_s"] == 4.0
    r0, v0 = np.asarray(b["r_eci_sep_m"]), np.asarray(b["v_eci_sep_mps"])
    # the separation state is the stack's at the booster's separation event
    sep = next(e for e in r["events"] if e["name"] == "booster.separation")
    assert np.linalg.norm(r0) - R_EARTH_M == pytest.approx(sep["altitude_m"], abs=1e-9)
    tof, r_imp = kepler_impact(r0, v0, R_EARTH_M - 30.0)
    assert b["flight_time_s"] == pytest.approx(4.0 + tof, abs=1e-7)
    assert np.linalg.norm(np.asarray(b["r_eci_land_m"]) - r_imp) < 1e-3
    gmst0 = math.radians(float(s.params().gmst0_deg))
    x, y, z = _rot_z(-(gmst0 + W * b["flight_time_s"]), r_imp)
    lat, lon = math.degrees(math.atan2(z, math.hypot(x, y))), math.degrees(math.atan2(y, x))
    assert abs(b["landing_lat_deg"] - lat) * 111e3 < 1e-3
    assert abs(b["landing_lon_deg"] - lon) * 111e3 < 1e-3
    # its own apogee: the conic's (located on DOP853's dense output: 3e-6 m off)
    rn = np.linalg.norm(r0)
    a = 1.0 / (2.0 / rn - float(v0 @ v0) / MU_EARTH_M3_S2)
    e = np.linalg.norm(np.cross(v0, np.cross(r0, v0)) / MU_EARTH_M3_S2 - r0 / rn)
    assert b["apogee_km"] * 1e3 == pytest.approx(a * (1 + e) - R_EARTH_M, abs=1e-4)
    assert math.isnan(b["descent_rate_mps"])
    imp = next(e for e in b["events"] if e["name"] == "booster.impact")
    assert imp["altitude_m"] == pytest.approx(-30.0, abs=1e-6)
    # with its drag it comes down far shorter; the payload's flight is the same either way
    r2, _ = fly(rocket())
    assert body(r2, "booster")["apogee_km"] < 0.2 * b["apogee_km"]
    assert r2["flight_time_s"] == r["flight_time_s"]
    r3, _ = fly(rocket(), overrides={"stage.booster.spent_cd": 0.0})
    assert body(r3, "booster")["apogee_km"] == pytest.approx(b["apogee_km"], rel=1e-12)


@pytest.mark.parametrize("earth", ["sphere", "wgs84"])
def test_a_spent_stage_flies_as_the_payload_would(earth):
    """A booster with the payload's mass and Cd S (spent_cd 0.3 x 0.02 m^2 = payload cd 0.3 x
    0.01 m^2 x cd_scale 2: the spent drag takes no cd_scale) separates with it: the body's own
    integration lands where the main flight's does, under a wind."""
    data = rocket(earth, dry_mass_kg=10.0, spent_cd=0.3, impact_height_m=-20.0)
    data["payload"]["impact_height_m"] = -20.0
    data["wind"] = {"altitude_m": [0.0, 3000.0, 12000.0], "east_mps": [3.0, 12.0, 30.0],
                    "north_mps": [1.0, -4.0, 5.0]}
    r, _ = fly(data, scales={"cd_scale": 2.0})
    p, b = body(r, "payload"), body(r, "booster")
    assert p["status"] == b["status"] == "landed"
    # measured: 6e-10 s, 2.4e-7 m (sphere); 5e-11 s, 1.7e-8 m (WGS 84)
    assert b["flight_time_s"] == pytest.approx(p["flight_time_s"], abs=1e-8)
    assert np.linalg.norm(b["r_eci_land_m"] - p["r_eci_land_m"]) < 1e-5
    assert b["apogee_km"] == pytest.approx(p["apogee_km"], abs=1e-9)
    assert b["impact_speed_mps"] == pytest.approx(p["impact_speed_mps"], rel=1e-9)
    assert b["range_km"] == pytest.approx(p["range_km"], abs=1e-6)


def test_spent_stage_without_drag_on_wgs84_keeps_its_energy_and_axial_momentum():
    """WGS 84 (J2 gravity, static and axisymmetric): without drag the body's inertial energy
    0.5 v^2 - GM / r (1 - J2 (a / r)^2 P2(sin psi)) and the z component of r x v are those of
    its separation state at its impact on the ellipsoid height -30 m (measured: 1.3e-13 and
    7e-14 relative)."""
    from rocketjax.core.constants import WGS84_A_M, WGS84_GM_M3_S2, WGS84_J2
    from rocketjax.reference import earth as rearth

    def energy(r, v):
        rn = np.linalg.norm(r)
        sp = r[2] / rn
        pot = -WGS84_GM_M3_S2 / rn * (1.0 - WGS84_J2 * (WGS84_A_M / rn) ** 2
                                      * (1.5 * sp * sp - 0.5))
        return 0.5 * float(v @ v) + pot

    r, _ = fly(rocket("wgs84", spent_cd=0.0, impact_height_m=-30.0))
    b = body(r, "booster")
    r0, v0 = np.asarray(b["r_eci_sep_m"]), np.asarray(b["v_eci_sep_mps"])
    r1, v1 = np.asarray(b["r_eci_land_m"]), np.asarray(b["v_eci_land_mps"])
    assert b["flight_time_s"] - b["separation_time_s"] > 150.0
    assert energy(r1, v1) == pytest.approx(energy(r0, v0), rel=1e-11)
    assert np.cross(r1, v1)[2] == pytest.approx(np.cross(r0, v0)[2], rel=1e-11)
    assert rearth.ecef_to_geodetic(*(float(c) for c in r1))[2] == pytest.approx(-30.0, abs=1e-6)


# ---------------------------------------------------------------------------------------------
# Trigger rules
# ---------------------------------------------------------------------------------------------


def test_tied_full_times_count_the_later_listed():
    a = chute("a", 1.0, "apogee", 2.0)
    b = chute("b", 4.0, "apogee", 2.0)
    r1, s = fly(rocket(), [a, b])
    r2, _ = fly(rocket(), [b, a])
    p1, p2 = body(r1, "payload"), body(r2, "payload")
    assert p1["chute_full_s"][0] == p1["chute_full_s"][1]
    assert p1["descent_rate_mps"] == pytest.approx(terminal_speed(s, p1, 4.0, 10.0), rel=1e-6)
    assert p2["descent_rate_mps"] == pytest.approx(terminal_speed(s, p2, 1.0, 10.0), rel=1e-6)


def test_the_latest_full_counts_even_when_smaller():
    """The main at apogee (no lag), a small canopy at 450 m: the small one is full last and
    replaces the main's drag."""
    main = chute("main", 5.0, "apogee")
    small = chute("small", 1.0, {"altitude_m": 450.0})
    r, s = fly(rocket(), [main, small])
    p = body(r, "payload")
    assert p["chute_full_s"][1] > p["chute_full_s"][0] == p["chute_trigger_s"][0]
    assert p["descent_rate_mps"] == pytest.approx(terminal_speed(s, p, 1.0, 10.0), rel=1e-6)
    ev = {e["name"]: e for e in r["events"]}
    assert ev["small.trigger"]["altitude_m"] == pytest.approx(450.0, abs=1e-6)


def test_altitude_trigger_at_the_apogee_when_the_apogee_is_lower():
    high = chute("high", 0.5, {"altitude_m": 50000.0}, 1.0)
    low = chute("low", 5.0, {"altitude_m": 450.0}, 2.0)
    r, s = fly(rocket(ground=100.0), [high, low])
    p = body(r, "payload")
    assert 15.0 < p["apogee_km"] < 17.0
    assert p["chute_trigger_s"][0] == pytest.approx(p["apogee_time_s"], abs=1e-9)
    ev = {e["name"]: e for e in r["events"]}
    # above [earth] ground_height_m, after the apogee
    assert ev["low.trigger"]["altitude_m"] == pytest.approx(550.0, abs=1e-6)
    assert ev["low.trigger"]["time_s"] > p["apogee_time_s"]
    assert ev["payload.impact"]["altitude_m"] == pytest.approx(100.0, abs=1e-6)
    # and the same as an "apogee" trigger
    r2, _ = fly(rocket(ground=100.0), [chute("high", 0.5, "apogee", 1.0), low])
    assert body(r2, "payload")["chute_trigger_s"][0] == pytest.approx(p["chute_trigger_s"][0],
                                                                      abs=1e-9)
    assert body(r2, "payload")["landing_lon_deg"] == pytest.approx(p["landing_lon_deg"],
                                                                   abs=1e-9)


def test_timed_triggers_count_from_arming_and_burnout():
    """Burnout 3 s, separation 4 s: the payload arms at 4 s; after_burnout_s 0.5 cannot fire
    before arming (4 s), 7 s fires at 10 s; after_s 7 at 11 s; the booster's own canopy after
    its burnout, its lag added."""
    cs = [chute("a", 0.1, {"after_burnout_s": 0.5}), chute("b", 0.2, {"after_burnout_s": 7.0}),
          chute("c", 0.3, {"after_s": 7.0}, 1.5),
          chute("bb", 2.0, {"after_burnout_s": 8.0}, 0.25, body="booster"),
          chute("bc", 2.0, {"after_s": 0.0}, 0.0, body="booster")]
    r, _ = fly(rocket(), cs)
    p, b = body(r, "payload"), body(r, "booster")
    assert p["chute_trigger_s"] == [4.0, 10.0, 11.0]
    assert p["chute_full_s"] == [4.0, 10.0, 12.5]
    assert b["chute_trigger_s"] == [11.0, 4.0] and b["chute_full_s"] == [11.25, 4.0]
    assert [c["name"] for c in b["chutes"]] == ["bb", "bc"]
    assert b["descent_rate_mps"] > 0.0
    names = [e["name"] for e in r["all_events"] if e["time_s"] == 4.0]
    assert names == ["booster.separation", "a.trigger", "bc.trigger", "a.full", "bc.full"]


def test_apogee_triggers_of_bodies_separated_while_descending_fire_at_separation():
    """Separation 100 s after burnout, past the stack's apogee: the booster's and the payload's
    "apogee" canopies fire at the separation; the booster's apogee is its separation point."""
    cs = [chute("p", 1.0, "apogee"), chute("b", 2.0, "apogee", 3.0, body="booster")]
    r, _ = fly(rocket(sep_delay=100.0), cs)
    p, b = body(r, "payload"), body(r, "booster")
    assert p["apogee_time_s"] < 103.0
    assert p["chute_trigger_s"] == [103.0] and b["chute_trigger_s"] == [103.0]
    assert b["chute_full_s"] == [106.0]
    assert b["apogee_time_s"] == 103.0 and b["separation_time_s"] == 103.0


def test_triggers_after_the_impact_are_ignored():
    base, _ = fly(rocket())
    late = [chute("late", 5.0, {"after_s": 3000.0}),
            chute("slow", 5.0, "apogee", 3000.0, body="booster")]
    r, _ = fly(rocket(), late)
    p, b = body(r, "payload"), body(r, "booster")
    assert math.isnan(p["chute_trigger_s"][0]) and math.isnan(p["chute_full_s"][0])
    assert b["chute_trigger_s"][0] > 0.0 and math.isnan(b["chute_full_s"][0])
    assert math.isnan(p["descent_rate_mps"]) and math.isnan(b["descent_rate_mps"])
    assert not [e for e in r["all_events"] if e["name"].startswith("late.")]
    # nothing else changes: the same flights as without them
    for key in ("flight_time_s", "landing_lat_deg", "landing_lon_deg", "apogee_km"):
        assert r[key] == base[key]
        # the booster's canopy trigger restarts its integration (nothing else)
        assert b[key] == pytest.approx(body(base, "booster")[key], rel=1e-10)


def test_a_stage_that_never_separates_shares_the_flights_end():
    r, _ = fly(rocket(sep_delay=3000.0), [chute("b", 2.0, "apogee", body="booster")])
    p, b = body(r, "payload"), body(r, "booster")
    assert r["status"] == "landed" and r["flight_time_s"] < 1000.0
    assert math.isnan(b["separation_time_s"]) and math.isnan(p["separation_time_s"])
    for key in ("status", "flight_time_s", "landing_lat_deg", "landing_lon_deg", "range_km",
                "impact_speed_mps"):
        assert b[key] == p[key]
    assert math.isnan(b["chute_trigger_s"][0])


def test_bodies_and_events_of_a_full_flight():
    data = rocket(impact_height_m=-50.0)
    data["payload"]["impact_height_m"] = 20.0
    cs = [DROGUE, MAIN, chute("bchute", 2.0, {"after_burnout_s": 8.0}, body="booster")]
    r, s = fly(data, cs)
    assert [b["name"] for b in r["bodies"]] == ["payload", "booster"]
    p, b = r["bodies"]
    assert p["separation_time_s"] == 4.0 and b["separation_time_s"] == 4.0
    assert p["flight_time_s"] == r["flight_time_s"] and p["range_km"] == r["range_km"]
    ev = r["all_events"]
    times = [e["time_s"] for e in ev]
    assert times == sorted(times)
    names = {e["name"]: e for e in ev}
    for n in ("drogue.trigger", "drogue.full", "main.trigger", "main.full", "bchute.trigger",
              "bchute.full", "payload.apogee", "payload.impact", "booster.apogee",
              "booster.impact"):
        assert n in names
    assert names["bchute.trigger"]["body"] == "booster"
    assert names["booster.impact"]["altitude_m"] == pytest.approx(-50.0, abs=1e-6)
    assert names["payload.impact"]["altitude_m"] == pytest.approx(20.0, abs=1e-6)
    assert names["booster.impact"]["time_s"] == b["flight_time_s"]
    assert names["booster.impact"]["speed_mps"] == pytest.approx(b["impact_speed_mps"])
    assert b["descent_rate_mps"] == pytest.approx(terminal_speed(s, b, 2.0, 20.0), rel=1e-5)
    # the payload's own list: its flight's events only
    assert {e["body"] for e in r["events"]} == {"payload"}
    assert "booster.impact" not in {e["name"] for e in r["events"]}
    # a range from the launch point; the payload drifts, the booster under canopy too
    assert 0.0 < b["range_km"] < p["range_km"] < 10.0
    with pytest.raises(ValueError, match="body 'sustainer'"):
        fly(data, [chute("x", 1.0, "apogee", body="sustainer")])


# ---------------------------------------------------------------------------------------------
# Bit for bit as before
# ---------------------------------------------------------------------------------------------


def _golden_cases():
    seed = default_scenario()
    m1670 = tomllib.loads((SCENARIOS / "solid_m1670.toml").read_text())
    s = scenario_from_dict(m1670, source=str(SCENARIOS / "s.toml"))
    return {"seed": (seed.params(), {}, seed.solver.model, "."),
            "m1670": (s.params(), m1670, s.solver.model, SCENARIOS)}


def _record(r: dict) -> dict:
    """The result's fields before bodies existed, floats as hex (exact)."""
    def enc(v):
        if isinstance(v, dict):
            return {k: enc(x) for k, x in v.items()}
        if isinstance(v, (list, tuple, np.ndarray)):
            return [enc(x) for x in v]
        if isinstance(v, (float, np.floating)):
            return float(v).hex()
        return v
    return {k: enc(v) for k, v in r.items() if k not in ("bodies", "all_events")}


def test_without_bodies_bit_for_bit_as_before():
    golden = json.loads(GOLDEN.read_text())
    for name, (params, data, model, base) in _golden_cases().items():
        r = rv.reference_vehicle_flight(params, copy.deepcopy(data), model=model, base_dir=base)
        assert _record(r) == golden[name], name
        assert [b["name"] for b in r["bodies"]] == ["payload"]


if __name__ == "__main__":  # rewrite the golden file (only for an intended change)
    out = {}
    for name, (params, data, model, base) in _golden_cases().items():
        out[name] = _record(rv.reference_vehicle_flight(params, data, model=model,
                                                        base_dir=base))
    GOLDEN.write_text(json.dumps(out, indent=1, sort_keys=True) + "\n")


def test_vehicle_section_with_canopies_under_a_wind_profile():
    """[vehicle] (one body, the payload: the vehicle's dry mass) on WGS 84 and the 1976
    atmosphere under a sheared wind: the main's descent at the impact is the terminal one, the
    trigger at 450 m above the ground."""
    data = tomllib.loads((SCENARIOS / "sounding_rocket.toml").read_text())
    data["launch"]["elevation_deg"] = 88.0
    cs = [chute("drogue", 3.0, "apogee", 1.0), chute("main", 60.0, {"altitude_m": 450.0}, 3.0)]
    r, s = fly(data, cs, max_time_s=7200.0)
    assert [b["name"] for b in r["bodies"]] == ["payload"]
    p = r["bodies"][0]
    assert r["status"] == p["status"] == "landed"
    descent, _ = steady_descent(s, p, 60.0, 200.0, wind_en=(4.0, 1.0))
    assert p["descent_rate_mps"] == pytest.approx(descent, rel=1e-5)
    ev = {e["name"]: e for e in r["events"]}
    assert ev["drogue.trigger"]["time_s"] == pytest.approx(p["apogee_time_s"], abs=1e-9)
    assert ev["main.trigger"]["altitude_m"] == pytest.approx(450.0, abs=1e-6)
    assert ev["vehicle.burnout"]["time_s"] < ev["drogue.trigger"]["time_s"]


def test_a_trigger_level_on_a_wind_node():
    """The main's 450 m is a node of the wind profile (two terminal events at once, of which
    scipy keeps one): the landing is the mean of those with the level 1 mm below and above it
    (the landing moves by ~1 mm per mm of level, linearly), for the payload and the booster."""
    def with_level(level):
        data = rocket()
        data["wind"] = {"altitude_m": [0.0, 450.0, 3000.0, 20000.0],
                        "east_mps": [2.0, 10.0, 0.0, 5.0], "north_mps": [0.0, 3.0, -2.0, 0.0]}
        cs = [DROGUE, chute("main", 5.0, {"altitude_m": level}, 2.0),
              chute("bmain", 2.0, {"altitude_m": level}, 0.0, body="booster")]
        return fly(data, cs)[0]

    on, lo, hi = with_level(450.0), with_level(449.999), with_level(450.001)
    for name in ("payload", "booster"):
        a, b, c = body(on, name), body(lo, name), body(hi, name)
        assert not any(math.isnan(x) for x in a["chute_full_s"])
        def en_m(x, y):  # (east, north) of landing x from landing y [m]
            k = math.pi / 180.0 * R_EARTH_M
            return np.array([(x["landing_lon_deg"] - y["landing_lon_deg"]) * k
                             * math.cos(math.radians(y["landing_lat_deg"])),
                             (x["landing_lat_deg"] - y["landing_lat_deg"]) * k])
        assert 5e-4 < np.linalg.norm(en_m(c, b)) < 1e-2
        assert np.linalg.norm(en_m(a, b) - 0.5 * en_m(c, b)) < 1e-6
        assert a["flight_time_s"] == pytest.approx(
            0.5 * (b["flight_time_s"] + c["flight_time_s"]), abs=1e-8)
    ev = {e["name"]: e for e in on["all_events"]}
    assert ev["main.trigger"]["altitude_m"] == pytest.approx(450.0, abs=1e-6)
    assert ev["bmain.trigger"]["altitude_m"] == pytest.approx(450.0, abs=1e-6)
