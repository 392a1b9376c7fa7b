"""The reference path's real vehicles (rocketjax.reference.vehicle) against closed forms and the
seed's reference: the rail (rest, lift-off, exit speed), the rocket equation over two stages in
vacuum, a curve's propellant and impulse under thrust_scale, the schedule with delays, guidance
offsets, the pressure term's clamp (no lift-off), orbit."""

import copy
import math
import tomllib
from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import quad
from scipy.optimize import brentq

from rocketjax.core.constants import OMEGA_EARTH_RAD_S
from rocketjax.reference import earth as rearth
from rocketjax.reference import vehicle as rv
from rocketjax.reference.flight import reference_flight
from rocketjax.scenario import vehicle as vehicle_sections
from rocketjax.scenario.loader import default_scenario, scenario_from_dict

SCENARIOS = Path(__file__).resolve().parents[1] / "studies" / "scenarios"


@pytest.fixture(autouse=True)
def _kernel_flies(monkeypatch):
    monkeypatch.setattr(vehicle_sections, "KERNEL_FLIES", True)


def fly(data, overrides=None, base_dir=".", **kw):
    s = scenario_from_dict(data, source=str(Path(base_dir) / "s.toml"))
    return rv.reference_vehicle_flight(s.params(), data, model=s.solver.model,
                                       base_dir=base_dir, overrides=overrides, **kw), s


def vacuum(data):
    return {**data, "atmosphere": {"density_scale": 0.0}}


def test_seed_as_one_stage_matches_the_seed_reference():
    s = default_scenario()
    new = rv.reference_vehicle_flight(s.params(), {}, model=s.solver.model)
    old = reference_flight(s.params(), rtol=1e-12)
    assert new["status"] == old["status"] == "landed"
    assert new["flight_time_s"] == pytest.approx(old["flight_time_s"], abs=1e-6)
    assert new["apogee_km"] == pytest.approx(old["apogee_km"], abs=1e-6)
    assert new["max_q_pa"] == pytest.approx(old["max_q_pa"], rel=1e-9)
    assert new["max_speed_mps"] == pytest.approx(old["max_speed_mps"], rel=1e-10)
    # landing within 1 mm on the ground
    assert abs(new["landing_lat_deg"] - old["landing_lat_deg"]) * 111e3 < 1e-3
    assert abs(new["landing_lon_deg"] - old["landing_lon_deg"]) * 111e3 < 2e-3
    assert [e["name"] for e in new["events"]] == ["vehicle.ignition", "vehicle.burnout",
                                                  "payload.apogee", "payload.impact"]


def rail_rocket(thrust_n, rail=6.0, el=80.0, lat=30.0):
    mdot = 2.0
    return {
        "stage": [{"name": "motor", "dry_mass_kg": 30.0, "propellant_mass_kg": 20.0, "cd": 0.0,
                   "reference_area_m2": 0.01, "mass_flow_kgps": mdot,
                   "exhaust_velocity_mps": thrust_n / mdot}],
        "payload": {"mass_kg": 10.0},
        "launch": {"rail_length_m": rail, "elevation_deg": el, "azimuth_deg": 40.0,
                   "latitude_deg": lat, "longitude_deg": 10.0},
        "solver": {"max_flight_time_s": 9.0},
    }


def _g_along_rail(p, el, az, s=0.0):
    """(g + centrifugal) . u at s along the rail (sphere, point mass) [m/s^2]."""
    lat, lon = math.radians(p.latitude_deg), math.radians(p.longitude_deg)
    from rocketjax.core.constants import MU_EARTH_M3_S2, R_EARTH_M

    r = R_EARTH_M + p.altitude_m
    r0 = r * np.array([math.cos(lat) * math.cos(lon), math.cos(lat) * math.sin(lon),
                       math.sin(lat)])
    e, n, up = (np.array(v) for v in rearth.enu_basis(lat, lon))  # sphere: geocentric = same
    u = (math.cos(el) * math.sin(az) * e + math.cos(el) * math.cos(az) * n
         + math.sin(el) * up)
    x = r0 + s * u
    g = -MU_EARTH_M3_S2 * x / np.linalg.norm(x) ** 3 + OMEGA_EARTH_RAD_S**2 * np.array(
        [x[0], x[1], 0.0])
    return float(g @ u)


@pytest.mark.parametrize("thrust_n", [3000.0, 560.0])
def test_rail_exit_against_the_closed_form(thrust_n):
    """No drag: v0 = c ln(m_l / m) - g_u (t - t_l), s0 its integral, at rest until F / m > g_u
    (the 560 N motor waits for its mass to fall: lift-off at (m0 - F / g_u) / mdot); plus the
    first-order effect of gravity's change along the rail, G' s0 (G' = d(g . u)/ds)."""
    data = vacuum(rail_rocket(thrust_n))
    r, s = fly(data)
    p = s.params()
    mdot, c, m0, L = 2.0, thrust_n / 2.0, 60.0, 6.0
    el, az = math.radians(80.0), math.radians(40.0)
    gu = -_g_along_rail(p, el, az)
    dg = (_g_along_rail(p, el, az, 10.0) - _g_along_rail(p, el, az, -10.0)) / 20.0
    t_l = max(0.0, (m0 - thrust_n / gu) / mdot)
    m_l = m0 - mdot * t_l

    def v0(t):
        return c * math.log(m_l / (m_l - mdot * (t - t_l))) - gu * (t - t_l)

    def s0(t):
        return quad(v0, t_l, t, epsabs=1e-14, epsrel=1e-13)[0]

    def s_of(t):  # s0 + G' integral of (t - tau) s0(tau)
        return s0(t) + dg * quad(lambda tau: (t - tau) * s0(tau), t_l, t, epsabs=1e-14)[0]

    t_exit = brentq(lambda t: s_of(t) - L, t_l + 1e-6, 8.9, xtol=1e-14)
    v_exit = v0(t_exit) + dg * quad(s0, t_l, t_exit, epsabs=1e-14)[0]
    assert r["liftoff_time_s"] == pytest.approx(t_l, abs=1e-9)
    assert r["rail_exit_time_s"] == pytest.approx(t_exit, abs=1e-8)
    assert r["rail_exit_speed_mps"] == pytest.approx(v_exit, abs=1e-8)
    # no wind: the air speed at the exit is the ground speed
    assert r["rail_exit_air_speed_mps"] == pytest.approx(r["rail_exit_speed_mps"], abs=1e-9)
    names = [e["name"] for e in r["events"]]
    # simultaneous events in the documented order: liftoff before the ignition at t = 0
    assert names[:3] == (["liftoff", "motor.ignition", "rail.exit"] if t_l == 0.0
                         else ["motor.ignition", "liftoff", "rail.exit"])


def test_no_liftoff_when_the_pressure_term_clamps_the_thrust():
    """A nozzle whose (p_ref - p) A_e outweighs F at sea level delivers max(F + term, 0) = 0: the
    vehicle rests on the rail through its burn (status no_liftoff)."""
    data = rail_rocket(3000.0)
    data["stage"][0]["nozzle_exit_area_m2"] = 0.05  # 101325 Pa x 0.05 m^2 = 5066 N > 3000 N
    data["solver"] = {"max_flight_time_s": 30.0}
    r, _ = fly(data)
    assert r["status"] == "no_liftoff" and math.isnan(r["liftoff_time_s"])
    assert r["flight_time_s"] == pytest.approx(10.0)  # the burn's end (20 kg at 2 kg/s)


def two_stage_vacuum(rtol=1e-12):
    """Two stages (a curve, then the constant form) straight along a guidance direction,
    horizontal, in vacuum at 600 km."""
    return vacuum({
        "stage": [
            {"name": "one", "dry_mass_kg": 100.0, "propellant_mass_kg": 300.0, "cd": 0.0,
             "reference_area_m2": 1.0, "thrust_time_s": [0.0, 0.5, 4.0, 5.0],
             "thrust_n": [0.0, 200000.0, 180000.0, 0.0]},
            {"name": "two", "dry_mass_kg": 20.0, "propellant_mass_kg": 80.0, "cd": 0.0,
             "reference_area_m2": 1.0, "mass_flow_kgps": 20.0, "exhaust_velocity_mps": 3000.0,
             "separates": True},
        ],
        "payload": {"mass_kg": 30.0, "cd": 0.0, "reference_area_m2": 1.0},
        "guidance": {"time_s": [0.0, 20.0], "elevation_deg": [0.0, 0.0],
                     "azimuth_deg": [90.0, 90.0]},
        "launch": {"speed_mps": 0.0, "altitude_m": 600000.0, "elevation_deg": 0.0,
                   "azimuth_deg": 90.0, "latitude_deg": 0.0, "longitude_deg": 0.0},
        "solver": {"max_flight_time_s": 12.0},
    })


def test_vacuum_two_stage_burnout_speed_is_the_rocket_equation():
    """Delta v of the thrust = c1 ln(m0 / m1) + c2 ln(m2 / m3), c1 = I / m_prop of the curve:
    measured as v(t_b) - v(0) - the integral of gravity along the flight."""
    data = two_stage_vacuum()
    s = scenario_from_dict(data)
    veh = rv.read_vehicle(data, s.params())
    flight = rv.VehicleFlight(s.params(), s.solver.model, veh, rtol=1e-12, max_time_s=12.0)
    flight.fly()
    sched = flight.sched
    t_b = sched.bo[1]
    assert sched.ign[1] == sched.sep[0] == sched.bo[0] == 5.0 and t_b == 9.0
    y0 = flight.segments[0].state(0.0)
    yb = next(seg.state(t_b) for seg in flight.segments if seg.t0 <= t_b <= seg.t1)

    def g(t, k):
        seg = next(sg for sg in flight.segments if sg.t0 <= t <= sg.t1)
        x = seg.state(t)
        return flight.air_model._gravity(x[0], x[1], x[2])[k]

    g_int = np.array([quad(g, 0.0, t_b, args=(k,), points=[5.0], epsabs=1e-10,
                           epsrel=1e-12, limit=200)[0] for k in range(3)])
    dv = np.asarray(yb[3:]) - np.asarray(y0[3:]) - g_int
    impulse = 0.5 * (0 + 2e5) * 0.5 + 0.5 * (2e5 + 1.8e5) * 3.5 + 0.5 * 1.8e5 * 1.0
    c1 = impulse / 300.0
    m0 = 100 + 300 + 20 + 80 + 30.0
    expected = c1 * math.log(m0 / (m0 - 300.0)) + 3000.0 * math.log(130.0 / 50.0)
    # the horizontal direction turns by v t / R (~ 1e-3 rad) over the burn: cos ~ 1 - 5e-7
    assert np.linalg.norm(dv) == pytest.approx(expected, rel=2e-6)
    # along the table's direction: east (azimuth 90, elevation 0) of the local frame, which
    # turns with the vehicle by the angle it travels around the Earth, ~ v t / R
    r0, rb = np.asarray(y0[:3]), np.asarray(yb[:3])
    mid = r0 + rb
    east = np.array([-mid[1], mid[0], 0.0]) / np.hypot(mid[0], mid[1])
    travelled = math.acos(float(r0 @ rb) / (np.linalg.norm(r0) * np.linalg.norm(rb)))
    assert math.acos(float(dv @ east) / np.linalg.norm(dv)) < travelled
    assert [e["name"] for e in flight.events][:5] == [
        "one.ignition", "one.burnout", "one.separation", "two.ignition", "two.burnout"]


def test_curve_propellant_and_impulse_under_thrust_scale():
    """s F(s tau): burn time T / s, impulse unchanged, the flown propellant burns exactly."""
    st = rv.RefStage(name="x", dry=1.0, prop=7.0, area=1.0, cd=0.3, form="curve",
                     t_curve=[0.0, 0.2, 1.5, 3.0], f_curve=[0.0, 900.0, 700.0, 50.0],
                     thrust_scale=1.25, isp_scale=1.1)
    tb = st.burn_time()
    assert tb == pytest.approx(3.0 / 1.25)
    pts = [t / 1.25 for t in st.t_curve]
    impulse = quad(st.raw_thrust, 0.0, tb, points=pts, epsabs=1e-12)[0] / st.isp_scale
    assert impulse == pytest.approx(st.impulse(), rel=1e-12)
    assert st.burned(tb) == 7.0 and st.burned(tb * 0.999999) < 7.0
    # mass flow = s F(s tau) m_prop / I: the burnt mass is its integral
    for tau in (0.1, 0.9, 2.0):
        flow = quad(lambda t: st.raw_thrust(t) / st.isp_scale * 7.0 / st.impulse(), 0.0, tau,
                    points=[p for p in pts if p < tau], epsabs=1e-12)[0]
        assert st.burned(tau) == pytest.approx(flow, rel=1e-11)
    # a cutoff: the last point's thrust holds to the burn's end
    assert st.raw_thrust(tb) == pytest.approx(1.1 * 1.25 * 50.0)


def test_schedule_with_delays_and_events_in_order():
    data = tomllib.loads((SCENARIOS / "two_stage_dart.toml").read_text())
    r, s = fly(data, base_dir=SCENARIOS, max_time_s=30.0)
    sch = r["schedule"]
    assert sch["ignition_s"] == [0.0, 6.5] and sch["burnout_s"] == [4.0, 14.5]
    assert sch["separation_s"] == [4.5, 14.5]
    names = [e["name"] for e in r["events"]]
    assert names == ["booster.ignition", "liftoff", "rail.exit", "booster.burnout",
                     "booster.separation", "sustainer.ignition", "sustainer.burnout",
                     "sustainer.separation"]
    times = [e["time_s"] for e in r["events"]]
    assert times == sorted(times) and r["status"] == "no_impact"
    # a dispersed ignition delay moves the sustainer
    r2, _ = fly(data, overrides={"stage.sustainer.ignition_delay_s": 1.0}, base_dir=SCENARIOS,
                max_time_s=20.0)
    assert r2["schedule"]["ignition_s"][1] == 5.5


def test_guidance_offsets_turn_the_programme():
    """A launch azimuth/elevation 2 deg/1 deg off the scenario's turns every table point: the
    same flight as a table written with those angles."""
    base = copy.deepcopy(two_stage_vacuum())
    base["guidance"]["elevation_deg"] = [10.0, 5.0]
    moved = copy.deepcopy(base)
    moved["guidance"]["elevation_deg"] = [11.0, 6.0]
    moved["guidance"]["azimuth_deg"] = [92.0, 92.0]
    moved["launch"].update(azimuth_deg=92.0, elevation_deg=1.0)
    s_moved = scenario_from_dict(moved)
    r_moved = rv.reference_vehicle_flight(s_moved.params(), moved, model=s_moved.solver.model)
    s_base = scenario_from_dict(base)
    p_off = s_base.params()._replace(azimuth_deg=92.0, elevation_deg=1.0)
    r_off = rv.reference_vehicle_flight(p_off, base, model=s_base.solver.model)
    np.testing.assert_allclose(r_off["r_eci_end_m"], r_moved["r_eci_end_m"], rtol=0, atol=1e-6)
    r_base = rv.reference_vehicle_flight(s_base.params(), base, model=s_base.solver.model)
    assert np.linalg.norm(r_base["r_eci_end_m"] - r_moved["r_eci_end_m"]) > 100.0


def test_three_stage_launcher_reaches_orbit():
    data = tomllib.loads((SCENARIOS / "three_stage_launcher.toml").read_text())
    r, _ = fly(data, base_dir=SCENARIOS)
    assert r["status"] == "orbit" and r["flight_time_s"] == pytest.approx(383.0)
    assert r["orbit"]["perigee_km"] > 150.0
    assert math.isnan(r["landing_lat_deg"])


def test_thrust_through_zero_in_a_tail_off_is_located():
    """Stage two's nozzle term (0 - p) A_e outweighs its curve in the tail-off: the delivered
    thrust is clamped at 0 from that crossing (an event, restarted once, not re-found)."""
    import sys

    sys.path.insert(0, str(SCENARIOS.parent))
    import vehicle_accuracy

    data = copy.deepcopy(vehicle_accuracy.THREE_STAGE_SUBORBITAL)
    s = scenario_from_dict(data)
    veh = rv.read_vehicle(data, s.params())
    flight = rv.VehicleFlight(s.params(), s.solver.model, veh, max_time_s=60.0)
    flight.fly()
    second = [seg for seg in flight.segments if 23.0 < seg.t0 < 41.0]
    ends = [seg.t1 for seg in second]
    # the crossing: F(tau) = p A_e on the last piece of the curve (36 kN -> 0 over 2 s)
    cross = [t for t in ends if 39.0 < t < 41.0 and t not in flight.sched.times()]
    assert len(cross) == 1
    t = cross[0]
    seg = next(sg for sg in second if sg.t1 == t)
    y = seg.state(t)
    h = flight.air_model.height_m(y[:3])
    rho, temp = flight.air_model.atm.in_piece(h, flight.air_model.atm.piece_of(h))
    assert flight.thrust(t, 1, rho, temp) == pytest.approx(0.0, abs=1e-6)
    assert flight.status == "no_impact" and len(flight.segments) < 40


def test_random_vehicles_are_valid_and_fly():
    """The accuracy campaign's vehicle draws (1-3 stages, random curves, guidance, rails): every
    one is a valid scenario and the reference flies it to a final status, events in order."""
    import sys

    sys.path.insert(0, str(SCENARIOS.parent))
    import vehicle_accuracy

    drawn = vehicle_accuracy.random_vehicles(12, 5)
    assert drawn == vehicle_accuracy.random_vehicles(12, 5)
    counts = {1: 0, 2: 0, 3: 0}
    for data in drawn:
        s = scenario_from_dict(data)
        counts[len(s.stage_names)] += 1
        r = rv.reference_vehicle_flight(s.params(), data, model=s.solver.model)
        assert r["status"] in ("landed", "impact_powered", "no_liftoff", "no_impact")
        times = [e["time_s"] for e in r["events"]]
        assert times == sorted(times)
        if r["status"] in ("landed", "impact_powered"):
            assert r["events"][-1]["name"] == "payload.impact"
            assert r["events"][-1]["time_s"] == r["flight_time_s"]
            assert r["events"][-1]["altitude_m"] == pytest.approx(s.params().ground_height_m,
                                                                  abs=1e-6)
    assert all(counts.values())


# Launched at 5.7 m/s from 1 mm above the ground, its first stage's curve from 0 thrust under a
# nozzle pressure loss: it climbs 1.6 m, sinks back and passes through the ground at 1.37 s, then
# (had the ground not been there) its thrust would have carried it up again within the same
# solver step. A draw of the accuracy campaign's staged vehicles.
SINKS_THROUGH_THE_GROUND = {
    "atmosphere": {"model": "ussa1976"}, "earth": {"model": "wgs84"},
    "guidance": {"azimuth_deg": [142.273, 140.959, 140.636],
                 "elevation_deg": [83.415, 75.421, 71.565], "time_s": [0.0, 34.5466, 39.4552]},
    "launch": {"azimuth_deg": 141.542, "elevation_deg": 80.13, "latitude_deg": -55.655,
               "longitude_deg": 99.3724, "speed_mps": 5.679},
    "payload": {"cd": 0.224, "mass_kg": 47.7181, "reference_area_m2": 0.060992},
    "stage": [{"cd": 0.409, "dry_mass_kg": 7.3788, "name": "s1", "nozzle_exit_area_m2": 0.016268,
               "propellant_mass_kg": 49.824, "reference_area_m2": 0.127688,
               "separation_delay_s": 0.812,
               "thrust_n": [0.0, 3554.98, 7557.843, 4771.258, 6557.788, 6278.874],
               "thrust_time_s": [0.0, 1.301284, 2.526427, 2.61837, 5.719684, 19.076736]},
              {"cd": 0.543, "dry_mass_kg": 4.0703, "exhaust_velocity_mps": 3007.706,
               "ignition_delay_s": 2.417, "mass_flow_kgps": 0.634103, "name": "s2",
               "nozzle_exit_area_m2": 0.002585, "propellant_mass_kg": 22.1137,
               "reference_area_m2": 0.087131, "separates": True}],
    "wind": {"altitude_m": [0.0, 3000.0, 10000.0, 20000.0],
             "east_mps": [-18.94, 16.11, 4.69, -6.03], "north_mps": [15.89, -6.7, -16.98, -18.47]},
}


def test_a_powered_flight_that_sinks_through_the_ground_within_a_step_impacts_there():
    """The impact is the first descent through the ground even where the solver's step ends
    both lie above it: status impact_powered at that crossing, the height above the ground
    never negative before it."""
    data = SINKS_THROUGH_THE_GROUND
    s = scenario_from_dict(data)
    veh = rv.read_vehicle(data, s.params())
    flight = rv.VehicleFlight(s.params(), s.solver.model, veh)
    flight.fly()
    assert flight.status == "impact_powered"
    t_f = flight.segments[-1].t1
    assert 1.3 < t_f < 1.45
    heights = [flight.air_model.height_m(seg.state(t)[:3]) for seg in flight.segments
               for t in np.linspace(seg.t0, seg.t1, 200)]
    assert min(heights) > -1e-7 and abs(heights[-1]) < 1e-7
    assert max(heights) == pytest.approx(1.59, abs=0.01)  # the climb before it sinks back
    r = rv.reference_vehicle_flight(s.params(), data, model=s.solver.model)
    assert r["status"] == "impact_powered" and r["flight_time_s"] == t_f
    assert r["events"][-1]["name"] == "payload.impact"
