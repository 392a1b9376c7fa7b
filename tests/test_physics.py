"""The physics beyond the seed (WGS84, the 1976 and tabulated atmospheres, cd(Mach), winds)
against the independent reference path, on the flights the issues name: sounding rockets (rail exit
30-60 m/s, elevations 65-85 deg) and hops, the seed's flight, polar, equatorial and long flights.
Goals: landing 3 m, flight time 0.01 s, apogee 2 m, max q 0.5 %; and the error estimate of the
same size as the real error."""

import math

import jax
import numpy as np
import pytest
from geographiclib.geodesic import Geodesic

import rocketjax as rj
from rocketjax.reference.flight import reference_flight
from rocketjax.solver.flight import ACCURACY_GOALS, fly_with_estimate_jit

MACH = {"mach": [0.0, 0.8, 1.05, 1.3, 3.0, 6.0], "cd": [0.30, 0.32, 0.48, 0.42, 0.30, 0.25]}
SOUNDING = {"initial_mass_kg": 600.0, "fuel_mass_kg": 400.0, "mass_flow_kgps": 40.0,
            "exhaust_velocity_mps": 2200.0, "reference_area_m2": 0.07}
SOUNDING2 = {"initial_mass_kg": 1200.0, "fuel_mass_kg": 800.0, "mass_flow_kgps": 100.0,
             "exhaust_velocity_mps": 2400.0, "reference_area_m2": 0.1}
HOP = {"initial_mass_kg": 300.0, "fuel_mass_kg": 120.0, "mass_flow_kgps": 30.0,
       "exhaust_velocity_mps": 2000.0, "reference_area_m2": 0.05}
JET = {"altitude_m": [0, 2000, 6000, 9000, 11000, 13000, 16000, 20000, 30000],
       "east_mps": [4, 10, 25, 45, 60, 50, 25, 10, 5],
       "north_mps": [1, 3, 8, 12, 15, 10, 5, 2, 0]}
_Z50 = np.linspace(0.0, 24500.0, 50)
SOUNDING50 = {"altitude_m": _Z50.tolist(),
              "east_mps": (20 * np.sin(_Z50 / 4000.0) + _Z50 / 1000.0).tolist(),
              "north_mps": (8 * np.cos(_Z50 / 3000.0)).tolist()}
# 3 m/s at the ground to 35 m/s at 10 km, toward the east-north-east
BREEZE = {"altitude_m": [0.0, 10000.0], "east_mps": [3 * 0.924, 35 * 0.924],
          "north_mps": [3 * 0.383, 35 * 0.383]}
ENSEMBLE = {"altitude_m": [0, 3000, 8000, 15000],
            "east_mps": [[2, 6, 15, 20], [5, 12, 30, 25], [-2, 4, 10, 15]],
            "north_mps": [[0, 2, 5, 5], [1, -3, 0, 4], [3, 6, 10, 8]]}
TABLE = {"model": "table", "altitude_m": [0, 2000, 5000, 10000, 20000, 40000],
         "density_kgpm3": [1.2, 1.0, 0.74, 0.41, 0.089, 0.004],
         "temperature_k": [288, 275, 256, 223, 217, 250]}
WGS = {"earth": {"model": "wgs84"}}

CASES = {
    # [atmosphere] and [aerodynamics]
    "sounding_ussa_mach": dict(vehicle=SOUNDING, launch=dict(speed_mps=40, elevation_deg=80),
                               atmosphere={"model": "ussa1976"}, aerodynamics=MACH),
    "sounding2_ussa_mach_scaled": dict(
        vehicle=SOUNDING2, launch=dict(speed_mps=55, elevation_deg=70, azimuth_deg=30),
        atmosphere={"model": "ussa1976", "density_scale": 1.03}, aerodynamics=MACH),
    "hop_ussa_mach": dict(vehicle=HOP, launch=dict(speed_mps=30, elevation_deg=65),
                          atmosphere={"model": "ussa1976"}, aerodynamics=MACH),
    "hop_table_mach": dict(vehicle=HOP, launch=dict(speed_mps=35, elevation_deg=75),
                           atmosphere=TABLE, aerodynamics=MACH),
    "seed_mach": dict(aerodynamics=MACH),
    # [wind]
    "sounding_jet": dict(vehicle=SOUNDING, launch=dict(speed_mps=45, elevation_deg=82), wind=JET),
    "sounding2_jet": dict(vehicle=SOUNDING2,
                          launch=dict(speed_mps=35, elevation_deg=75, azimuth_deg=250), wind=JET),
    "sounding_50_levels": dict(vehicle=SOUNDING, launch=dict(speed_mps=50, elevation_deg=78),
                               wind=SOUNDING50),
    "ensemble_member": dict(vehicle=SOUNDING, launch=dict(speed_mps=40, elevation_deg=85),
                            wind=ENSEMBLE,
                            _params=dict(wind_member=1.0, wind_scale=1.2, wind_direction_deg=25.0)),
    "seed_breeze": dict(wind=BREEZE),
    "sounding_jet_ussa_mach": dict(vehicle=SOUNDING, launch=dict(speed_mps=40, elevation_deg=80),
                                   wind=JET, atmosphere={"model": "ussa1976"}, aerodynamics=MACH),
    # [earth] wgs84
    "wgs_seed": dict(**WGS),
    "wgs_polar": dict(**WGS, launch=dict(latitude_deg=80.0, longitude_deg=0.0, azimuth_deg=0.0,
                                         elevation_deg=62.0)),
    "wgs_equatorial": dict(**WGS, vehicle={"fuel_mass_kg": 3000.0},
                           launch=dict(latitude_deg=0.5, longitude_deg=-50.0, azimuth_deg=90.0,
                                       elevation_deg=65.0)),
    "wgs_sounding": dict(**WGS, vehicle=SOUNDING, launch=dict(speed_mps=40, elevation_deg=80)),
    "wgs_long_across_equator": dict(**WGS, launch=dict(latitude_deg=20.0, longitude_deg=100.0,
                                                       azimuth_deg=170.0, elevation_deg=64.0)),
    "wgs_everything": dict(**WGS, vehicle=SOUNDING, launch=dict(speed_mps=40, elevation_deg=80),
                           wind=JET, atmosphere={"model": "ussa1976"}, aerodynamics=MACH),
}
FAST = ("sounding_ussa_mach", "hop_table_mach", "seed_mach", "sounding_50_levels",
        "ensemble_member", "seed_breeze", "wgs_seed", "wgs_polar", "wgs_everything")


def build(name):
    d = {k: v for k, v in CASES[name].items() if k != "_params"}
    s = rj.scenario_from_dict(d)
    return s, s.params()._replace(**CASES[name].get("_params", {}))


def distance_m(earth, lat0, lon0, lat1, lon1):
    if earth == "wgs84":
        return Geodesic.WGS84.Inverse(lat0, lon0, lat1, lon1)["s12"]
    a, b, c, d = map(math.radians, (lat0, lon0, lat1, lon1))
    h = math.sin((c - a) / 2) ** 2 + math.cos(a) * math.cos(c) * math.sin((d - b) / 2) ** 2
    return 2 * rj.constants.R_EARTH_M * math.asin(math.sqrt(h))


def check(name):
    s, p = build(name)
    ref = reference_flight(p, model=s.solver.model)
    j, est = jax.device_get(fly_with_estimate_jit(rj.as_params(p), s.solver))
    assert ref["status"] == "landed"
    assert rj.status_name(j.status) == "landed", (name, est)
    miss = distance_m(s.earth, ref["landing_lat_deg"], ref["landing_lon_deg"],
                      float(j.landing_lat_deg), float(j.landing_lon_deg))
    g = ACCURACY_GOALS
    assert miss < g["landing_m"], (name, miss)
    assert abs(j.flight_time_s - ref["flight_time_s"]) < g["flight_time_s"]
    assert abs(j.apogee_km - ref["apogee_km"]) * 1e3 < g["apogee_m"]
    assert abs(j.max_q_pa / ref["max_q_pa"] - 1) < 0.005
    assert abs(j.range_km - ref["range_km"]) * 1e3 < g["landing_m"]
    # the integrator's own estimate is of the size of its real error
    assert est.landing_m < 3 * miss + 0.02 and miss < 3 * est.landing_m + 0.02, (miss, est)


@pytest.mark.parametrize("name", FAST)
def test_against_reference(name):
    check(name)


@pytest.mark.slow
@pytest.mark.parametrize("name", [n for n in CASES if n not in FAST])
def test_against_reference_more_flights(name):
    check(name)


def test_seed_sensitivity_figures():
    """The seed's flight is hypersensitive to the physics: on WGS84 it lands about 5,321 km away
    and with 5 % denser air about 4,633 km away (instead of 5,835 km), in both paths."""
    s, p = build("wgs_seed")
    j = jax.device_get(rj.fly_jit(rj.as_params(p), s.solver))
    assert abs(float(j.range_km) - 5321.0) < 1.0
    d = rj.scenario_from_dict({"atmosphere": {"density_scale": 1.05}})
    j = jax.device_get(rj.fly_jit(rj.as_params(d.params()), d.solver))
    assert abs(float(j.range_km) - 4632.7) < 1.0


def test_wind_nodes_are_located_in_one_step_each():
    """Every crossing of a wind node ends a step (within 1e-4 s of the node in time: 1 mm, or
    the climb or sink rate times 1e-4 s), and each costs one step: no step after lift-off
    shorter than 1 ms except at the atmosphere's layer levels, whose aims keep their 1 mm
    tolerance (a step aimed at a node used to fall centimetres short and leave a second step of
    microseconds)."""
    s, p = build("sounding_50_levels")
    h = rj.fly_history(p, s.solver)
    t, alt = np.asarray(h.t_s), np.asarray(h.alt_m)
    dt = np.diff(t)
    rate = np.abs(np.diff(alt)) / np.where(dt > 0, dt, 1.0)  # mean |h'| of each step
    for node in SOUNDING50["altitude_m"][1:]:
        d = alt - node
        cross = np.where((d[:-1] > 0) != (d[1:] > 0))[0]
        assert len(cross) == 2, node  # once up, once down
        for j in cross:
            near = min(abs(d[j]), abs(d[j + 1]))
            tol = max(1e-3, 1e-4 * max(rate[max(j - 1, 0)], rate[j], rate[min(j + 1, len(dt) - 1)]))
            assert near < tol, (node, d[j], d[j + 1], tol)
    short = np.where((dt < 1e-3) & (t[:-1] > 1.0))[0]
    layers = np.array([11000.0, 25000.0])
    for j in short:
        assert np.min(np.abs(alt[j + 1] - layers)) < 0.01, (t[j], dt[j], alt[j + 1])
