"""Aiming under uncertainty (rocketjax.aiming): the robust aim puts the Monte Carlo mean on the
target (re-flown by the footprint with the same N and seed), the nominal aim does not; the wind
correction of the launcher against aims flown by the reference path."""

import math

import jax
import numpy as np
import pytest

import rocketjax as rj
from rocketjax.analysis.aiming import AimInputError, robust_aim, wind_correction
from rocketjax.analysis.footprint import monte_carlo
from rocketjax.reference.flight import reference_flight

N, SEED = 300, 4


def miss_m(a, b, c, d):
    a, b, c, d = map(math.radians, (a, b, c, d))
    h = math.sin((c - a) / 2) ** 2 + math.cos(a) * math.cos(c) * math.sin((d - b) / 2) ** 2
    return 2 * rj.constants.R_EARTH_M * math.asin(math.sqrt(h))


@pytest.fixture(scope="module")
def seed_aim():
    sc = rj.default_scenario()
    s = jax.device_get(rj.fly_jit(rj.as_params(sc.params()), sc.solver))
    target = (float(s.landing_lat_deg) + 0.3, float(s.landing_lon_deg) - 0.4)
    return sc, target, robust_aim(sc, *target, n_samples=N, seed=SEED)


def test_robust_aim_puts_the_footprint_mean_on_the_target(seed_aim):
    sc, target, r = seed_aim
    assert r.status == "converged" and r.mean_miss_m < 1.0
    aimed = sc.replace(azimuth_deg=r.azimuth_deg, elevation_deg=r.elevation_deg)
    fp = monte_carlo(aimed, N, SEED)
    assert miss_m(fp.statistics["mean_lat_deg"], fp.statistics["mean_lon_deg"], *target) < 1.0
    assert fp.statistics["n_landed"] == r.n_landed


def test_nominal_aim_misses_by_kilometres(seed_aim):
    sc, target, r = seed_aim
    nom = r.nominal
    assert nom.miss_m < 1.0  # the nominal flight is on the target ...
    aimed = sc.replace(azimuth_deg=nom.azimuth_deg, elevation_deg=nom.elevation_deg)
    fp = monte_carlo(aimed, N, SEED)
    # ... but the mean of its scatter lands kilometres away (the seed's flight is non-linear)
    assert miss_m(fp.statistics["mean_lat_deg"], fp.statistics["mean_lon_deg"], *target) > 1000.0
    assert r.history[0] > 1000.0


def test_uniform_bounds_on_an_aimed_angle_are_refused():
    sc = rj.scenario_from_dict({"dispersion": {"elevation_deg": {"uniform": [59.9, 60.1]}}})
    with pytest.raises(AimInputError, match="elevation_deg"):
        robust_aim(sc, 21.0, 87.0, n_samples=10)


def _reference_aim(p, model, target, az, el, h=1e-4):
    """Newton with central-difference Jacobians of the reference path's landing point."""
    def en(az, el):
        r = reference_flight(p._replace(azimuth_deg=az, elevation_deg=el), model=model)
        lat, lon = r["landing_lat_deg"], r["landing_lon_deg"]
        m = math.radians(lat - target[0]) * 6378.1366e3
        e = math.radians((lon - target[1] + 180) % 360 - 180) * 6378.1366e3 * math.cos(
            math.radians(target[0]))
        return np.array([e, m])
    x = np.array([az, el])
    for _ in range(8):
        f = en(*x)
        if np.hypot(*f) < 0.05:
            break
        j = np.stack([(en(x[0] + h, x[1]) - en(x[0] - h, x[1])) / (2 * h),
                      (en(x[0], x[1] + h) - en(x[0], x[1] - h)) / (2 * h)], axis=1)
        x = x - np.linalg.solve(j, f)
    return x


@pytest.mark.slow  # 17-29 s of CI's time (cold); run with -m slow
def test_wind_correction_against_reference_aims():
    sc = rj.scenario_from_dict({
        "vehicle": {"initial_mass_kg": 600.0, "fuel_mass_kg": 400.0, "mass_flow_kgps": 40.0,
                    "exhaust_velocity_mps": 2200.0, "reference_area_m2": 0.07},
        "launch": {"speed_mps": 45.0, "elevation_deg": 80.0},
        "wind": {"altitude_m": [0, 2000, 6000, 12000], "east_mps": [2, 5, 12, 25],
                 "north_mps": [1, 2, 4, 6]}})
    s = jax.device_get(rj.fly_jit(rj.as_params(sc.params()), sc.solver))
    target = (float(s.landing_lat_deg) + 0.05, float(s.landing_lon_deg) + 0.2)
    wc = wind_correction(sc, *target)
    assert wc["with_wind"].miss_m < 1.0 and wc["still_air"].miss_m < 1.0
    p = sc.params()
    still = p._replace(wind_altitude_m=(), wind_east_mps=(), wind_north_mps=())
    a = _reference_aim(p, sc.solver.model, target, wc["with_wind"].azimuth_deg,
                       wc["with_wind"].elevation_deg)
    b = _reference_aim(still, sc.solver.model, target, wc["still_air"].azimuth_deg,
                       wc["still_air"].elevation_deg)
    ref = a - b
    assert abs(wc["azimuth_deg"] - ref[0]) < 1e-3 + 0.01 * abs(ref[0])
    assert abs(wc["elevation_deg"] - ref[1]) < 1e-3 + 0.01 * abs(ref[1])
    assert abs(wc["elevation_deg"]) > 0.01  # the wind really requires a correction
