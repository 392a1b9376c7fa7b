"""Tests of rocketjax.reference, the independent DOP853 reference of the seed's flight.

Expected values: the table of docs/numerics.md (an earlier independent integration at rtol
2.3e-14) and
the seed report's printed output (a variable-step Simulink run; compared with the issue's
tolerances).
"""

import math

import numpy as np
import pytest

from rocketjax.core import timescales
from rocketjax.core.constants import MU_EARTH_M3_S2, OMEGA_EARTH_RAD_S, R_EARTH_M
from rocketjax.core.params import FlightParams
from rocketjax.reference import flight as reference
from rocketjax.reference.flight import atmosphere_density_kgpm3, reference_flight

SEED_EPOCH = "2021-01-11T09:15:30"
SEED = FlightParams(cd=0.3, reference_area_m2=0.78, exhaust_velocity_mps=5000.,
                    initial_mass_kg=4500., fuel_mass_kg=3800., mass_flow_kgps=50.,
                    latitude_deg=41.0605, longitude_deg=29.0118, altitude_m=0.001, speed_mps=10.,
                    azimuth_deg=90., elevation_deg=60.,
                    gmst0_deg=timescales.gmst_deg(timescales.julian_day(SEED_EPOCH)))

# The report's printed output (seed section 7).
PRINT = {"flight_time_s": 1074.55, "apogee_km": 307.0065, "max_speed_mps": 7091.8105,
         "max_q_pa": 704731.0249, "lat_deg": 21.595291, "lon_deg": 91.833789,
         "range_km": 6212.1348}


@pytest.fixture(scope="module")
def nominal():
    return reference_flight(SEED, epoch=SEED_EPOCH, n_dense=4001)


def test_nominal_rotating_frame_matches_the_true_values(nominal):
    r = nominal
    assert r["status"] == "landed"
    assert r["burnout_time_s"] == 76.0
    assert r["flight_time_s"] == pytest.approx(1074.5426, abs=0.002)
    assert r["apogee_km"] == pytest.approx(307.00518, abs=0.5e-3)
    assert r["apogee_time_s"] == pytest.approx(532.549, abs=0.01)
    assert r["max_q_pa"] == pytest.approx(704731.05, abs=1.0)
    assert r["max_q_time_s"] == pytest.approx(1008.574, abs=0.01)
    assert r["landing_lat_deg"] == pytest.approx(21.595405, abs=2e-6)
    assert r["landing_lon_deg"] == pytest.approx(87.340807, abs=2e-6)
    assert r["range_km"] == pytest.approx(5835.468, abs=0.005)


def test_max_speed_is_the_burnout_kink(nominal):
    # Speed grows under thrust and falls right after burnout: the maximum is |v| at t_b exactly.
    # (an earlier reference gave 7091.7246 m/s; |v_eci(76 s)| of the same trajectory is
    # 7091.8082 m/s, 0.0023 m/s from the report's print; 7091.7246 is |v| 0.26 ms before burnout.)
    r = nominal
    assert r["max_speed_time_s"] == pytest.approx(76.0, abs=1e-6)
    assert r["max_speed_mps"] == pytest.approx(r["burnout"]["speed_inertial_mps"], abs=1e-9)
    assert r["max_speed_mps"] == pytest.approx(PRINT["max_speed_mps"], abs=0.01)
    h = r["history"]
    speeds = np.linalg.norm(h["v_eci_mps"], axis=1)
    assert r["max_speed_mps"] >= speeds.max()
    assert r["max_speed_mps"] - speeds.max() < 10.0  # grid spacing 0.27 s near a 357 m/s^2 kink


def test_burnout_state(nominal):
    b = nominal["burnout"]
    assert b["time_s"] == 76.0
    assert 30.0 < b["altitude_km"] < 50.0
    # the atmosphere co-rotates: air-relative speed is below inertial for an eastward launch
    assert b["speed_relative_mps"] < b["speed_inertial_mps"] - 300.0
    assert 0.0 < b["flight_path_angle_deg"] < 30.0


def test_maxima_are_refined_between_steps(nominal):
    r, h = nominal, nominal["history"]
    # refined maxima bound the dense-grid maxima from above and sit close to them
    assert r["max_q_pa"] >= h["q_pa"].max()
    assert r["max_q_pa"] - h["q_pa"].max() < 0.01 * r["max_q_pa"]
    assert r["apogee_km"] * 1e3 >= h["alt_m"].max()
    assert r["apogee_km"] * 1e3 - h["alt_m"].max() < 1.0
    # grid neighbours of the q peak straddle the refined time
    i = int(np.argmax(h["q_pa"]))
    assert h["t_s"][i - 1] < r["max_q_time_s"] < h["t_s"][i + 1]


def test_frozen_frame_matches_the_report_and_its_print(nominal):
    r = nominal
    # latitude and range are the same in any frame that turns launch and landing alike
    assert r["seed_landing_lat_deg"] == pytest.approx(21.595405, abs=2e-6)
    assert r["seed_range_km"] == pytest.approx(6212.113, abs=0.005)
    # the report's print, with the tolerances
    assert r["flight_time_s"] == pytest.approx(PRINT["flight_time_s"], abs=0.05)
    assert r["apogee_km"] == pytest.approx(PRINT["apogee_km"], abs=5e-3)
    assert r["seed_landing_lat_deg"] == pytest.approx(PRINT["lat_deg"], abs=0.002)
    assert r["seed_landing_lon_deg"] == pytest.approx(PRINT["lon_deg"], abs=0.002)
    assert r["seed_range_km"] == pytest.approx(PRINT["range_km"], abs=0.05)


def test_frozen_frame_longitude_identity(nominal):
    # frozen lon = rotating lon + omega t_f - (GAST - GMST)
    r = nominal
    expected = (r["landing_lon_deg"] + math.degrees(OMEGA_EARTH_RAD_S * r["flight_time_s"])
                - r["gast_minus_gmst_deg"])
    assert r["seed_landing_lon_deg"] == pytest.approx(expected, abs=1e-9)
    assert r["gast_minus_gmst_deg"] == timescales.gast_minus_gmst_deg(SEED_EPOCH)


def test_frozen_frame_gast_variants():
    corrected = reference_flight(SEED, epoch=SEED_EPOCH, gast_variant="corrected")
    # the frozen column of docs/numerics.md, 91.834403 E, came from a slightly different GAST
    # (2.2e-5 deg)
    assert corrected["seed_landing_lon_deg"] == pytest.approx(91.834403, abs=5e-5)
    offset = timescales.gast_minus_gmst_deg(SEED_EPOCH, "corrected")
    override = reference_flight(SEED, gast_minus_gmst_deg=offset)
    assert override["seed_landing_lon_deg"] == corrected["seed_landing_lon_deg"]
    # no epoch and no offset: the frozen frame sits at gmst0
    plain = reference_flight(SEED)
    assert plain["gast_minus_gmst_deg"] == 0.0
    assert plain["seed_landing_lon_deg"] - corrected["seed_landing_lon_deg"] == pytest.approx(
        offset, abs=1e-9)


def _print_residual_m(r):
    """The print minus the computed frozen landing point: (down-range, cross-range) [m]."""
    lat, lon = math.radians(r["seed_landing_lat_deg"]), math.radians(r["seed_landing_lon_deg"])
    d_north = math.radians(PRINT["lat_deg"] - r["seed_landing_lat_deg"]) * R_EARTH_M
    d_east = math.radians(PRINT["lon_deg"] - r["seed_landing_lon_deg"]) * R_EARTH_M * math.cos(lat)
    lat0, lon0 = math.radians(SEED.latitude_deg), math.radians(SEED.longitude_deg)
    lon0 -= math.radians(r["gast_minus_gmst_deg"])  # launch point in the same frozen frame
    # bearing at the landing point of the great circle from the launch point, continued onward
    dlon = lon0 - lon
    back = math.atan2(math.sin(dlon) * math.cos(lat0),
                      math.cos(lat) * math.sin(lat0)
                      - math.sin(lat) * math.cos(lat0) * math.cos(dlon))
    fwd = back + math.pi
    return (d_north * math.cos(fwd) + d_east * math.sin(fwd),
            -d_north * math.sin(fwd) + d_east * math.cos(fwd))


def test_default_variant_explains_the_print(nominal):
    # With the default (Koblick 2010) GAST the printed landing point differs from ours only
    # down-range, by as much as the printed range is longer; the corrected GAST leaves 46 m
    # sideways. This is why koblick2010 is the default.
    along, cross = _print_residual_m(nominal)
    assert abs(cross) < 1.0
    assert along == pytest.approx((PRINT["range_km"] - nominal["seed_range_km"]) * 1e3, abs=1.0)
    other = reference_flight(SEED, epoch=SEED_EPOCH, gast_variant="corrected")
    assert abs(_print_residual_m(other)[1]) > 30.0


def test_self_convergence(nominal):
    coarse = reference_flight(SEED, rtol=1e-12)
    d_land_m = np.linalg.norm(coarse["r_eci_land_m"] - nominal["r_eci_land_m"])
    assert d_land_m < 0.1
    assert abs(coarse["flight_time_s"] - nominal["flight_time_s"]) < 1e-4
    assert abs(coarse["apogee_km"] - nominal["apogee_km"]) * 1e3 < 0.01
    assert abs(coarse["max_q_pa"] - nominal["max_q_pa"]) < 0.05
    looser = reference_flight(SEED, rtol=1e-10)
    # ... and the error really shrinks with the tolerance
    assert np.linalg.norm(looser["r_eci_land_m"] - nominal["r_eci_land_m"]) > 2 * d_land_m


def test_initial_state_is_the_launch_condition(nominal):
    h = nominal["history"]
    r0, v0 = h["r_eci_m"][0], h["v_eci_mps"][0]
    assert np.linalg.norm(r0) == pytest.approx(R_EARTH_M + 0.001, abs=1e-6)
    theta = math.radians(SEED.gmst0_deg)
    lon = math.atan2(r0[1], r0[0]) - theta
    assert math.degrees(math.atan2(r0[2], math.hypot(r0[0], r0[1]))) == pytest.approx(41.0605)
    assert math.degrees(lon) % 360.0 == pytest.approx(29.0118)
    v_rel = v0 - OMEGA_EARTH_RAD_S * np.array([-r0[1], r0[0], 0.0])
    up = r0 / np.linalg.norm(r0)
    east = np.array([-math.sin(lon + theta), math.cos(lon + theta), 0.0])
    north = np.cross(up, east)
    assert np.linalg.norm(v_rel) == pytest.approx(10.0, abs=1e-9)
    assert math.degrees(math.asin(v_rel @ up / 10.0)) == pytest.approx(60.0, abs=1e-9)
    assert math.degrees(math.atan2(v_rel @ east, v_rel @ north)) == pytest.approx(90.0, abs=1e-9)


def test_vacuum_coast_conserves_energy_and_angular_momentum():
    # cd = 0: after burnout only the central force acts.
    r = reference_flight(SEED._replace(cd=0.0), max_time_s=1500.0, n_dense=3001)
    h = r["history"]
    sel = (h["t_s"] > r["burnout_time_s"]) & (h["alt_m"] > 200e3)
    assert sel.sum() > 1000
    rr, vv = h["r_eci_m"][sel], h["v_eci_mps"][sel]
    energy = 0.5 * np.sum(vv**2, axis=1) - MU_EARTH_M3_S2 / np.linalg.norm(rr, axis=1)
    ang = np.cross(rr, vv)
    assert np.ptp(energy) < 1e-10 * abs(energy[0])
    assert np.max(np.linalg.norm(ang - ang[0], axis=1)) < 1e-10 * np.linalg.norm(ang[0])
    assert np.all(h["q_pa"] >= 0.0)


def test_drag_dissipates_energy_after_burnout(nominal):
    h = nominal["history"]
    sel = h["t_s"] > nominal["burnout_time_s"]
    energy = (0.5 * np.sum(h["v_eci_mps"][sel] ** 2, axis=1)
              - MU_EARTH_M3_S2 / np.linalg.norm(h["r_eci_m"][sel], axis=1))
    assert np.all(np.diff(energy) < 0.0)


def test_impact_before_burnout():
    r = reference_flight(SEED._replace(elevation_deg=1.0))
    assert r["status"] == "impact_powered"
    assert r["flight_time_s"] < r["burnout_time_s"]
    assert r["burnout"] is None
    assert np.linalg.norm(r["r_eci_land_m"]) == pytest.approx(R_EARTH_M, abs=1e-6)
    assert r["range_km"] < 1.0
    assert r["landing_lat_deg"] == pytest.approx(SEED.latitude_deg, abs=0.01)


def test_no_impact_within_max_time():
    r = reference_flight(SEED, max_time_s=600.0)
    assert r["status"] == "no_impact"
    assert r["flight_time_s"] == 600.0
    assert math.isnan(r["landing_lat_deg"]) and math.isnan(r["range_km"])
    # apogee (532.5 s) is already behind it
    assert r["apogee_time_s"] == pytest.approx(532.549, abs=0.01)


def test_short_hop_below_the_stratosphere():
    # a 2 s burn: never reaches 11 km, lands near the pad, one layer throughout
    p = SEED._replace(fuel_mass_kg=100.0, elevation_deg=80.0)
    r = reference_flight(p)
    assert r["status"] == "landed"
    assert r["apogee_km"] < 11.0
    # powered (in its lift-off segments), then coast: no layer crossing
    assert r["n_segments"] == len(reference._liftoff_grid(p, r["burnout_time_s"])) + 1
    assert r["range_km"] < 5.0


def test_atmosphere_literal_form():
    # seed Eq. (5) at sea level: T = 15.04 C, p = 101.29 (288.14 / 288.08)^5.256 kPa
    p0 = 101.29 * (288.14 / 288.08) ** 5.256
    assert atmosphere_density_kgpm3(0.0, 0) == pytest.approx(p0 / (0.2869 * 288.14), rel=1e-14)
    assert atmosphere_density_kgpm3(0.0, 0) == pytest.approx(1.2266, abs=1e-4)
    # the layer formulas do not join: about 0.1 % at 11 km, 1.6 % at 25 km (docs/numerics.md)
    jump_11 = atmosphere_density_kgpm3(11000.0, 1) / atmosphere_density_kgpm3(11000.0, 0) - 1
    jump_25 = atmosphere_density_kgpm3(25000.0, 2) / atmosphere_density_kgpm3(25000.0, 1) - 1
    assert 0.0005 < abs(jump_11) < 0.002
    assert 0.01 < abs(jump_25) < 0.02
