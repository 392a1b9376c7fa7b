"""The reference path with the physics beyond the seed: WGS 84 with J2, the 1976 and tabulated
atmospheres, density_scale, cd(Mach) and cd_scale, winds (profiles, ensembles, scale, direction).

Each piece is checked on its own: the WGS 84 launch state against the published EPSG example and
geographiclib, the J2 Jacobi integral on a vacuum coast, neutral settings against the seed's own
model, density, Mach, cd and the air-relative speed along flights recomputed from the air models,
the drift under a uniform wind, convergence in rtol with every model on, and the restarts at every
breakpoint and Mach node.
"""

import ast
import math
from pathlib import Path

import numpy as np
import pytest
from geographiclib.geodesic import Geodesic

from rocketjax.core.constants import (
    OMEGA_EARTH_RAD_S,
    R_EARTH_M,
    WGS84_A_M,
    WGS84_B_M,
    WGS84_GM_M3_S2,
    WGS84_J2,
)
from rocketjax.core.params import FlightParams, ModelConfig
from rocketjax.reference import air as ra
from rocketjax.reference import earth as rearth
from rocketjax.reference.flight import atmosphere_density_kgpm3, reference_flight

SEED = FlightParams(cd=0.3, reference_area_m2=0.78, exhaust_velocity_mps=5000.,
                    initial_mass_kg=4500., fuel_mass_kg=3800., mass_flow_kgps=50.,
                    latitude_deg=41.0605, longitude_deg=29.0118, altitude_m=0.001, speed_mps=10.,
                    azimuth_deg=90., elevation_deg=60., gmst0_deg=109.5)
# A sounding rocket: 30 s burn, 40 m/s off the rail at 80 deg, apogee near 190 km.
SOUNDING = SEED._replace(initial_mass_kg=1000., fuel_mass_kg=600., mass_flow_kgps=20.,
                         exhaust_velocity_mps=2500., speed_mps=40., elevation_deg=80., cd=0.4,
                         reference_area_m2=0.1, azimuth_deg=30.)
# A hop: 25 s burn; in the table atmosphere below, apogee near 63 km, just above its top.
HOP = SOUNDING._replace(fuel_mass_kg=500., elevation_deg=70.)

MACH = dict(aero_mach=np.array([0.0, 0.8, 1.05, 1.3, 3.0]),
            aero_cd=np.array([0.30, 0.32, 0.48, 0.42, 0.30]))
ENSEMBLE = dict(wind_altitude_m=np.array([0., 1000., 5000., 10000., 12000., 20000.]),
                wind_east_mps=np.array([[3., 8., 15., 30., 45., 10.],
                                        [1., 4., 20., 40., 35., 5.]]),
                wind_north_mps=np.array([[0., -2., 4., 10., 8., 0.],
                                         [2., 1., -3., -8., -5., 1.]]),
                wind_member=1.0, wind_scale=1.2, wind_direction_deg=20.0)
_Z = np.array([0., 5e3, 11e3, 20e3, 32e3, 47e3, 60e3])
TABLE = dict(atm_altitude_m=_Z, atm_density_kgpm3=1.2 * np.exp(-_Z / 7200.0),
             atm_temperature_k=np.array([288., 256., 217., 217., 229., 271., 247.]))
PROFILE = dict(wind_altitude_m=np.array([500., 3000., 9000.]),
               wind_east_mps=np.array([[-4., 12., 25.]]),
               wind_north_mps=np.array([[6., -3., 9.]]), wind_direction_deg=-30.0)
FULL = ModelConfig("wgs84", "ussa1976")
TABLE_MODEL = ModelConfig("sphere", "table")


def full_params():
    return SOUNDING._replace(density_scale=1.05, cd_scale=0.97, **MACH, **ENSEMBLE)


def table_params():
    return HOP._replace(density_scale=0.9, cd_scale=1.1, **TABLE, **MACH, **PROFILE)


@pytest.fixture(scope="module")
def full():
    """The sounding rocket on WGS 84 in the 1976 atmosphere, cd(Mach), ensemble member 1."""
    return reference_flight(full_params(), model=FULL, n_dense=20001)


@pytest.fixture(scope="module")
def table():
    """The hop on the sphere in a tabulated atmosphere, cd(Mach), a single profile."""
    return reference_flight(table_params(), model=TABLE_MODEL, n_dense=20001)


def _diff(a, b):
    return {"land_m": float(np.linalg.norm(a["r_eci_land_m"] - b["r_eci_land_m"])),
            "time_s": abs(a["flight_time_s"] - b["flight_time_s"]),
            "apogee_m": 1e3 * abs(a["apogee_km"] - b["apogee_km"]),
            "q_rel": abs(a["max_q_pa"] / b["max_q_pa"] - 1.0),
            "speed_mps": abs(a["max_speed_mps"] - b["max_speed_mps"])}


# ---------------------------------------------------------------------------------------------
# The seed's model and neutral settings
# ---------------------------------------------------------------------------------------------


def test_empty_sections_fly_the_seed_path():
    hop = SEED._replace(fuel_mass_kg=600., elevation_deg=80.)
    plain = reference_flight(hop)
    empty = reference_flight(hop._replace(**{k: np.zeros((0,)) for k in (
        "atm_altitude_m", "atm_density_kgpm3", "atm_temperature_k", "aero_mach", "aero_cd",
        "wind_altitude_m")}, wind_east_mps=np.zeros((1, 0)), wind_north_mps=np.zeros((1, 0)),
        wind_scale=0.5, wind_direction_deg=10.0), model=ModelConfig())
    for key in ("flight_time_s", "apogee_km", "max_q_pa", "max_speed_mps", "landing_lat_deg",
                "landing_lon_deg", "range_km", "seed_range_km", "n_rhs_evals"):
        assert empty[key] == plain[key], key
    assert np.array_equal(empty["r_eci_land_m"], plain["r_eci_land_m"])


@pytest.mark.parametrize("flight", ["seed", "sounding"])
def test_neutral_settings_fly_the_seed_model(flight):
    # The full model with a zero-wind profile, a profile at wind_scale 0, a constant cd(Mach)
    # table, and density_scale = cd_scale = 1: the seed's flight to rounding (it restarts at
    # the wind nodes and Mach nodes). The seed's flight is hypersensitive to its air.
    p = SEED if flight == "seed" else SOUNDING
    base = reference_flight(p)
    nodes = np.array([0., 5000., 12000.])
    variants = {
        "zero wind": dict(wind_altitude_m=nodes, wind_east_mps=np.zeros((1, 3)),
                          wind_north_mps=np.zeros((1, 3))),
        "wind_scale 0": dict(ENSEMBLE, wind_scale=0.0),
        "constant cd(Mach)": dict(aero_mach=MACH["aero_mach"], aero_cd=np.full(5, p.cd)),
    }
    for name, kw in variants.items():
        r = reference_flight(p._replace(**kw))
        assert r["n_segments"] > base["n_segments"], name  # the full model, with its restarts
        d = _diff(r, base)
        assert d["land_m"] < 1e-3 and d["time_s"] < 1e-6 and d["apogee_m"] < 1e-4, (name, d)
        assert d["q_rel"] < 1e-9 and d["speed_mps"] < 1e-6, (name, d)


def test_scales_act_on_the_drag_alone():
    # density_scale, cd_scale, a scaled cd and a scaled area all multiply rho cd A: one flight.
    # The cd(Mach) case: density_scale against cd_scale against a scaled table.
    hop = SEED._replace(fuel_mass_kg=600., elevation_deg=80.)
    ref = reference_flight(hop._replace(cd=hop.cd * 1.3))  # the seed's own model
    for kw in (dict(density_scale=1.3), dict(cd_scale=1.3),
               dict(reference_area_m2=hop.reference_area_m2 * 1.3, density_scale=1.0 + 1e-16)):
        r = reference_flight(hop._replace(**kw))
        d = _diff(r, ref)
        assert d["land_m"] < 1e-3 and d["time_s"] < 1e-6 and d["speed_mps"] < 1e-6, (kw, d)
        # q = 0.5 rho u^2 takes the scaled density, not the scaled cd or area
        q_ratio = kw.get("density_scale", 1.0) if kw.get("cd_scale") is None else 1.0
        assert r["max_q_pa"] / ref["max_q_pa"] == pytest.approx(q_ratio, rel=1e-9), kw
    tab = reference_flight(hop._replace(aero_mach=MACH["aero_mach"],
                                        aero_cd=MACH["aero_cd"] * 1.3))
    for kw in (dict(density_scale=1.3), dict(cd_scale=1.3)):
        r = reference_flight(hop._replace(**MACH, **kw))
        d = _diff(r, tab)
        assert d["land_m"] < 1e-3 and d["time_s"] < 1e-6 and d["speed_mps"] < 1e-6, (kw, d)
        assert r["max_q_pa"] / tab["max_q_pa"] == pytest.approx(kw.get("density_scale", 1.0),
                                                                rel=1e-9), kw
    assert abs(tab["range_km"] - ref["range_km"]) > 1.0  # the table is flown


# ---------------------------------------------------------------------------------------------
# WGS 84
# ---------------------------------------------------------------------------------------------


def test_wgs84_launch_state():
    # EPSG Guidance Note 7-2, geographic/geocentric conversion example (WGS 84):
    # 53d48'33.820"N 2d07'46.380"E, h = 73 m -> X 3771793.968, Y 140253.342, Z 5124304.349 m
    lat = 53.0 + 48.0 / 60.0 + 33.820 / 3600.0
    lon = 2.0 + 7.0 / 60.0 + 46.380 / 3600.0
    p = HOP._replace(latitude_deg=lat, longitude_deg=lon, altitude_m=73.0, azimuth_deg=137.0,
                     elevation_deg=71.0, speed_mps=45.0, fuel_mass_kg=20.0)
    r = reference_flight(p, model=ModelConfig("wgs84"), n_dense=11)
    h = r["history"]
    theta = math.radians(p.gmst0_deg)
    c, s = math.cos(theta), math.sin(theta)
    rot = np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]])  # ECI -> ECEF at t = 0
    r_ecef = rot @ h["r_eci_m"][0]
    assert np.max(np.abs(r_ecef - [3771793.968, 140253.342, 5124304.349])) < 1e-3
    assert h["alt_m"][0] == pytest.approx(73.0, abs=1e-6)
    v_ecef = rot @ (h["v_eci_mps"][0] - OMEGA_EARTH_RAD_S * np.array(
        [-h["r_eci_m"][0][1], h["r_eci_m"][0][0], 0.0]))
    assert np.linalg.norm(v_ecef) == pytest.approx(45.0, abs=1e-9)
    # the ellipsoid's normal, the gradient of x^2/a^2 + y^2/a^2 + z^2/b^2 (at 73 m it tilts by
    # less than 1e-7 rad from the one at the foot point)
    normal = r_ecef / np.array([WGS84_A_M**2, WGS84_A_M**2, WGS84_B_M**2])
    normal /= np.linalg.norm(normal)
    assert math.degrees(math.asin(normal @ v_ecef / 45.0)) == pytest.approx(71.0, abs=1e-5)
    # the azimuth: geographiclib's geodesic from the pad toward a point 0.5 m along the velocity
    lat2, lon2, _ = rearth.ecef_to_geodetic(*(r_ecef + v_ecef * (0.5 / 45.0)))
    azi = Geodesic.WGS84.Inverse(lat, lon, math.degrees(lat2), math.degrees(lon2))["azi1"]
    assert azi % 360.0 == pytest.approx(137.0, abs=1e-4)


def test_wgs84_landing_point_range_and_apogee(full):
    r = full
    assert r["status"] == "landed"
    theta = math.radians(full_params().gmst0_deg) + OMEGA_EARTH_RAD_S * r["flight_time_s"]
    c, s = math.cos(theta), math.sin(theta)
    r_land = np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]]) @ r["r_eci_land_m"]
    # the landing point on the ellipsoid (closed-form forward conversion: independent of Newton)
    back = rearth.geodetic_to_ecef(math.radians(r["landing_lat_deg"]),
                                   math.radians(r["landing_lon_deg"]), 0.0)
    assert np.max(np.abs(r_land - back)) < 1e-6
    g = Geodesic.WGS84.Inverse(SOUNDING.latitude_deg, SOUNDING.longitude_deg,
                               r["landing_lat_deg"], r["landing_lon_deg"])
    assert r["range_km"] == pytest.approx(g["s12"] / 1e3, abs=1e-9)
    assert all(math.isnan(r[k]) for k in ("seed_landing_lat_deg", "seed_landing_lon_deg",
                                          "seed_range_km"))
    h = r["history"]
    assert r["apogee_km"] * 1e3 >= h["alt_m"].max()
    assert r["apogee_km"] * 1e3 - h["alt_m"].max() < 1.0
    # geodetic, not above a sphere: the heights differ by kilometres at 41 N
    assert abs(r["apogee_km"] * 1e3 + R_EARTH_M
               - np.linalg.norm(h["r_eci_m"][np.argmax(h["alt_m"])])) > 5e3


def test_wgs84_vacuum_coast_conserves_the_j2_jacobi_integral():
    # cd = 0 on WGS 84: after burnout only the point-mass + J2 field acts. It is axially
    # symmetric and fixed in the inertial frame, so the energy with the J2 potential, the polar
    # angular momentum and the Jacobi integral E - omega h_z are constants of the motion.
    p = SEED._replace(cd=0.0, azimuth_deg=30.0, elevation_deg=70.0)
    r = reference_flight(p, model=ModelConfig("wgs84"), max_time_s=1500.0, n_dense=3001)
    h = r["history"]
    sel = h["t_s"] > r["burnout_time_s"]
    assert sel.sum() > 2500
    rr, vv = h["r_eci_m"][sel], h["v_eci_mps"][sel]
    rn = np.linalg.norm(rr, axis=1)
    sin_psi = rr[:, 2] / rn
    potential = WGS84_GM_M3_S2 / rn * (1.0 - WGS84_J2 * (WGS84_A_M / rn) ** 2
                                       * (1.5 * sin_psi**2 - 0.5))
    kinetic = 0.5 * np.sum(vv**2, axis=1)
    energy = kinetic - potential
    h_z = rr[:, 0] * vv[:, 1] - rr[:, 1] * vv[:, 0]
    jacobi = energy - OMEGA_EARTH_RAD_S * h_z
    assert np.ptp(energy) < 1e-11 * abs(energy[0])
    assert np.ptp(h_z) < 1e-11 * abs(h_z[0])
    assert np.ptp(jacobi) < 1e-11 * abs(jacobi[0])
    # ... and J2 matters: the point-mass energy and the full angular momentum are not constant
    point_mass = kinetic - WGS84_GM_M3_S2 / rn
    assert np.ptp(point_mass) > 1e-5 * abs(point_mass[0])
    ang = np.cross(rr, vv)
    assert np.max(np.linalg.norm(ang - ang[0], axis=1)) > 1e-5 * np.linalg.norm(ang[0])


# ---------------------------------------------------------------------------------------------
# The air along the flight
# ---------------------------------------------------------------------------------------------


def _air_columns(r, params, model):
    """Density, Mach and cd along a flight's history, recomputed from the history's states with
    the air models called directly (piece from the altitude), plus the air-relative speed."""
    h = r["history"]
    if model.atmosphere == "table":
        atm = ra.ReferenceAtmosphere("table", params.density_scale, params.atm_altitude_m,
                                     params.atm_density_kgpm3, params.atm_temperature_k)
    else:
        atm = ra.ReferenceAtmosphere(model.atmosphere, params.density_scale)
    member = int(params.wind_member)
    wind = ra.ReferenceWind(params.wind_altitude_m, params.wind_east_mps[member],
                            params.wind_north_mps[member], 0, params.wind_scale,
                            params.wind_direction_deg)
    drag = ra.ReferenceDrag(params.aero_mach, params.aero_cd, params.cd_scale)
    out = {k: [] for k in ("alt_m", "density_kgpm3", "mach", "cd", "wind_east_mps",
                           "speed_mps")}
    for r_eci, v_eci in zip(h["r_eci_m"], h["v_eci_mps"]):
        if model.earth == "wgs84":
            alt = rearth.geodetic_height_m(*r_eci)
            east, north, _ = (np.array(e) for e in rearth.enu_basis_at(*r_eci))
        else:
            alt = np.linalg.norm(r_eci) - R_EARTH_M
            up = r_eci / np.linalg.norm(r_eci)
            east = np.cross([0.0, 0.0, 1.0], up)
            east /= np.linalg.norm(east)
            north = np.cross(up, east)
        rho, temp = atm(alt)
        w_e, w_n = wind(alt)
        air = OMEGA_EARTH_RAD_S * np.array([-r_eci[1], r_eci[0], 0.0]) + w_e * east + w_n * north
        speed = np.linalg.norm(v_eci - air)
        mach = speed / atm.speed_of_sound_mps(temp)
        for k, v in zip(out, (alt, rho, mach, drag(mach), w_e, speed)):
            out[k].append(v)
    return {k: np.array(v) for k, v in out.items()}


@pytest.mark.parametrize("case", ["full", "table"])
def test_air_along_the_flight(case, full, table):
    r, p, m = (full, full_params(), FULL) if case == "full" else (table, table_params(),
                                                                  TABLE_MODEL)
    h, mine = r["history"], _air_columns(r, p, m)
    np.testing.assert_allclose(h["alt_m"], mine["alt_m"], rtol=0, atol=1e-6)
    np.testing.assert_allclose(h["density_kgpm3"], mine["density_kgpm3"], rtol=1e-12, atol=0)
    np.testing.assert_allclose(h["mach"], mine["mach"], rtol=1e-11, atol=0)
    np.testing.assert_allclose(h["cd"], mine["cd"], rtol=1e-11, atol=0)
    np.testing.assert_allclose(h["wind_east_mps"], mine["wind_east_mps"], rtol=0, atol=1e-10)
    np.testing.assert_allclose(h["q_pa"], 0.5 * mine["density_kgpm3"] * mine["speed_mps"] ** 2,
                               rtol=1e-11, atol=0)
    # the flight samples the whole range of the models: supersonic, several layers, winds
    assert h["mach"].max() > 2.0 and mine["cd"].max() > 0.4
    if case == "full":
        assert h["alt_m"].max() > 150e3 and h["density_kgpm3"].min() < 1e-8
        # the standard's published sea-level density
        assert h["density_kgpm3"][0] == pytest.approx(1.05 * 1.225, rel=1e-4)
    else:  # above the table's top (60 km) there is no air
        assert h["alt_m"].max() > 60e3
        above = h["alt_m"] >= 60e3
        assert np.all(h["density_kgpm3"][above] == 0.0)


def test_glenn_density_scale_along_the_flight():
    hop = SEED._replace(fuel_mass_kg=600., elevation_deg=80., density_scale=1.07)
    h = reference_flight(hop, n_dense=801)["history"]
    layers = np.searchsorted([11000.0, 25000.0], h["alt_m"], side="right")
    glenn = np.array([atmosphere_density_kgpm3(a, int(k)) for a, k in zip(h["alt_m"], layers)])
    np.testing.assert_allclose(h["density_kgpm3"], 1.07 * glenn, rtol=1e-13)
    # the seed's speed of sound: R = 286.9, T = T_C + 273.1
    assert h["temperature_k"][0] == pytest.approx(15.04 + 273.1 - 0.00649 * h["alt_m"][0])


# ---------------------------------------------------------------------------------------------
# Winds
# ---------------------------------------------------------------------------------------------

# A light, draggy body (terminal speed about 28 m/s) thrown straight up at 200 m/s with a
# negligible burn: it takes up the wind within a few seconds.
DRAGGY = FlightParams(cd=1.0, reference_area_m2=0.2, exhaust_velocity_mps=100.,
                      initial_mass_kg=10., fuel_mass_kg=0.05, mass_flow_kgps=0.1,
                      latitude_deg=30.0, longitude_deg=10.0, altitude_m=0.0, speed_mps=200.,
                      azimuth_deg=0., elevation_deg=90., gmst0_deg=100.0)
UNIFORM = dict(wind_altitude_m=np.array([0., 20000.]), wind_east_mps=np.array([[10., 10.]]),
               wind_north_mps=np.array([[0., 0.]]))


def _displacement(a, b, earth):
    """(distance [m], azimuth [deg]) from landing point a to b: on the sphere the great circle
    (its latitudes are geocentric), on WGS 84 the geodesic."""
    if earth == "wgs84":
        g = Geodesic.WGS84.Inverse(a["landing_lat_deg"], a["landing_lon_deg"],
                                   b["landing_lat_deg"], b["landing_lon_deg"])
        return g["s12"], g["azi1"]
    lat1, lon1, lat2, lon2 = np.radians([a["landing_lat_deg"], a["landing_lon_deg"],
                                         b["landing_lat_deg"], b["landing_lon_deg"]])
    dlon = lon2 - lon1
    azi = math.degrees(math.atan2(math.sin(dlon) * math.cos(lat2),
                                  math.cos(lat1) * math.sin(lat2)
                                  - math.sin(lat1) * math.cos(lat2) * math.cos(dlon)))
    hav = (math.sin((lat2 - lat1) / 2) ** 2
           + math.cos(lat1) * math.cos(lat2) * math.sin(dlon / 2) ** 2)
    return 2 * R_EARTH_M * math.asin(math.sqrt(hav)), azi


def _ground_velocity_en(r, earth):
    """East and north components of the ground-relative velocity at landing [m/s]."""
    rf, vf = r["r_eci_land_m"], r["v_eci_land_mps"]
    vg = vf - OMEGA_EARTH_RAD_S * np.array([-rf[1], rf[0], 0.0])
    if earth == "wgs84":
        east, north, _ = (np.array(e) for e in rearth.enu_basis_at(*rf))
    else:
        up = rf / np.linalg.norm(rf)
        east = np.cross([0.0, 0.0, 1.0], up)
        east /= np.linalg.norm(east)
        north = np.cross(up, east)
    return float(vg @ east), float(vg @ north)


@pytest.mark.parametrize("earth", ["sphere", "wgs84"])
def test_uniform_wind_carries_a_draggy_body_downwind(earth):
    model = ModelConfig(earth)
    still = reference_flight(DRAGGY, model=model)
    assert still["status"] == "landed" and still["flight_time_s"] > 10.0
    # (scale, direction) -> the wind toward the east turned clockwise: east, south, north-west
    for scale, direction, azimuth in ((1.0, 0.0, 90.0), (2.0, 90.0, 180.0), (0.5, -135.0, -45.0)):
        r = reference_flight(DRAGGY._replace(**UNIFORM, wind_scale=scale,
                                             wind_direction_deg=direction), model=model)
        dist, azi = _displacement(still, r, earth)
        speed = 10.0 * scale
        assert (azi - azimuth + 180.0) % 360.0 - 180.0 == pytest.approx(0.0, abs=0.05)
        # the body starts at rest horizontally and lags the air by a few seconds
        assert 0.8 * speed * r["flight_time_s"] < dist < speed * r["flight_time_s"]
        # at landing it moves with the air (the still-air landing velocity removed)
        ve, vn = np.subtract(_ground_velocity_en(r, earth), _ground_velocity_en(still, earth))
        az = math.radians(azimuth)
        assert ve == pytest.approx(speed * math.sin(az), abs=0.03 * speed)
        assert vn == pytest.approx(speed * math.cos(az), abs=0.03 * speed)


def test_thrust_along_the_air_relative_velocity_turns_into_the_wind():
    # Launched straight up (relative to the ground) into a crosswind, a thrusting vehicle turns
    # into the wind, as it flies along its velocity relative to the air: it lands upwind.
    p = DRAGGY._replace(exhaust_velocity_mps=1000., fuel_mass_kg=2.0, mass_flow_kgps=1.0,
                        reference_area_m2=0.05, speed_mps=30.0)
    still = reference_flight(p, model=ModelConfig("wgs84"))
    r = reference_flight(p._replace(**UNIFORM), model=ModelConfig("wgs84"))
    g = Geodesic.WGS84.Inverse(still["landing_lat_deg"], still["landing_lon_deg"],
                               r["landing_lat_deg"], r["landing_lon_deg"])
    assert g["azi1"] == pytest.approx(-90.0, abs=1.0)  # toward the west, into the wind
    assert g["s12"] > 50.0


# ---------------------------------------------------------------------------------------------
# Convergence and restarts
# ---------------------------------------------------------------------------------------------


@pytest.mark.parametrize("case", ["full", "table"])
def test_convergence_in_rtol_with_every_model_on(case, full, table):
    params, model, fine = ((full_params(), FULL, full) if case == "full"
                           else (table_params(), TABLE_MODEL, table))
    coarse = reference_flight(params, model=model, rtol=1e-11)
    d = _diff(coarse, fine)
    assert d["land_m"] < 3e-3 and d["time_s"] < 1e-5 and d["apogee_m"] < 1e-3, d
    assert d["q_rel"] < 1e-8 and d["speed_mps"] < 1e-5, d
    assert coarse["n_segments"] == fine["n_segments"]


def _crossings(t, x, level):
    """Grid intervals [t_i, t_i+1] where x crosses level: (t_i, t_i+1, +1 up / -1 down)."""
    above = x >= level
    idx = np.nonzero(above[1:] != above[:-1])[0]
    return [(t[i], t[i + 1], 1 if above[i + 1] else -1) for i in idx]


@pytest.mark.parametrize("case", ["full", "table"])
def test_restart_at_every_breakpoint_and_mach_node(case, full, table):
    r, p = (full, full_params()) if case == "full" else (table, table_params())
    h = r["history"]
    ends = r["segment_ends"]
    assert len(ends) == r["n_segments"]
    if case == "full":
        atm = ra.ReferenceAtmosphere("ussa1976")
        levels = set(atm.breakpoints_m()) | set(p.wind_altitude_m.tolist())
    else:
        levels = set(p.atm_altitude_m.tolist()) | set(p.wind_altitude_m.tolist())
    levels = sorted(b for b in levels if 0.0 < b < h["alt_m"].max())
    n_alt = n_mach = 0
    for series, kinds, nodes in ((h["alt_m"], ("up", "down"), levels),
                                 (h["mach"], ("mach_up", "mach_down"), p.aero_mach.tolist())):
        for level in nodes:
            seen = _crossings(h["t_s"], series, level)
            events = [(t, 1 if kind == kinds[0] else -1) for t, kind, value in ends
                      if kind in kinds and value == level]
            assert len(events) == len(seen), (kinds[0], level)
            for (t0, t1, direction), (te, de) in zip(seen, events):
                assert t0 <= te <= t1 and de == direction, (kinds[0], level)
            if kinds[0] == "up":
                n_alt += len(events)
            else:
                n_mach += len(events)
    # every altitude restart is on a breakpoint, every Mach restart on a node
    assert n_alt == sum(k in ("up", "down") for _, k, _ in ends)
    assert n_mach == sum(k in ("mach_up", "mach_down") for _, k, _ in ends)
    assert n_mach >= 6
    assert n_alt >= (200 if case == "full" else 10)
    assert [k for _, k, _ in ends].count("burnout") == 1 and ends[-1][1] == "impact"


def test_bad_models_and_tables_are_refused():
    with pytest.raises(ValueError, match="earth"):
        reference_flight(HOP, model=ModelConfig("oblate"))
    with pytest.raises(ValueError, match="atmosphere"):
        reference_flight(HOP, model=ModelConfig("sphere", "coesa"))
    with pytest.raises(ValueError, match="atmosphere table"):
        reference_flight(HOP, model=TABLE_MODEL)
    with pytest.raises(ValueError, match="wind_member"):
        reference_flight(HOP._replace(**dict(ENSEMBLE, wind_member=2.0)))


def test_grazing_crossings_are_restarts_too(table):
    # A node just below the apogee and one just below the Mach number's peak in the descent,
    # each adding no kink (values interpolated): the excursions beyond them last less than a
    # step, yet each is a restart, found from the located extremum on the dense output.
    h, p = table["history"], table_params()
    z_node = table["apogee_km"] * 1e3 - 0.5
    wind_east = np.interp(z_node, p.wind_altitude_m, p.wind_east_mps[0])
    wind_north = np.interp(z_node, p.wind_altitude_m, p.wind_north_mps[0])
    descent = h["t_s"] > table["apogee_time_s"]
    m_node = h["mach"][descent].max() - 2e-4
    assert m_node > 1.3
    k = np.searchsorted(p.aero_mach, m_node)
    q = p._replace(wind_altitude_m=np.append(p.wind_altitude_m, z_node),
                   wind_east_mps=np.append(p.wind_east_mps, [[wind_east]], axis=1),
                   wind_north_mps=np.append(p.wind_north_mps, [[wind_north]], axis=1),
                   aero_mach=np.insert(p.aero_mach, k, m_node),
                   aero_cd=np.insert(p.aero_cd, k, np.interp(m_node, p.aero_mach, p.aero_cd)))
    r = reference_flight(q, model=TABLE_MODEL)
    kinds = [(kind, value) for _, kind, value in r["segment_ends"]]
    assert kinds.count(("up", z_node)) == 1 and kinds.count(("down", z_node)) == 1
    t_up, t_down = (t for t, kind, value in r["segment_ends"] if value == z_node)
    assert 0.0 < t_down - t_up < 1.0
    late = [kind for t, kind, value in r["segment_ends"]
            if value == m_node and t > r["apogee_time_s"]]
    assert late == ["mach_up", "mach_down"]
    # the same flight: the new nodes add restarts, not physics
    d = _diff(r, table)
    assert d["land_m"] < 1e-3 and d["time_s"] < 1e-6 and d["apogee_m"] < 1e-4, d


def test_the_reference_path_shares_no_code_with_the_jax_path():
    # the reference modules and everything of rocketjax they import, followed through the source
    root = Path(__file__).resolve().parents[1]

    def path_of(module):
        p = root.joinpath(*module.split("."))
        return p / "__init__.py" if p.is_dir() else p.with_suffix(".py")

    seen, todo = set(), [f"rocketjax.reference.{m.stem}"
                         for m in (root / "rocketjax" / "reference").glob("*.py")]
    while todo:
        name = todo.pop()
        if name in seen:
            continue
        seen.add(name)
        for node in ast.walk(ast.parse(path_of(name).read_text())):
            if isinstance(node, ast.ImportFrom):
                assert node.level == 0, name  # absolute imports only, so the walk sees them all
                mod = node.module or ""
                assert mod.split(".")[0] != "jax", name
                if mod.startswith("rocketjax"):
                    subs = [f"{mod}.{a.name}" for a in node.names]
                    todo += [m for m in subs if path_of(m).exists()] or [mod]
            elif isinstance(node, ast.Import):
                assert not any(a.name.split(".")[0] in ("jax", "rocketjax") for a in node.names)
    outside = {m for m in seen if not m.startswith("rocketjax.reference")}
    assert outside <= {"rocketjax.core.timescales", "rocketjax.core.constants",
                       "rocketjax.core.params"}, outside
    assert "rocketjax.reference.flight" in seen and "rocketjax.reference.air" in seen
