"""The JAX flight against the independent SciPy reference path, the report's printed numbers, and
physical invariants."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import rocketjax as rj
from rocketjax.core.constants import MU_EARTH_M3_S2, R_EARTH_M
from rocketjax.core.params import FlightParams
from rocketjax.core.timescales import gast_deg, julian_day
from rocketjax.model import atmosphere
from rocketjax.reference.flight import reference_flight

BASE = rj.default_scenario().params()

# The nominal case and five more, each landing: southern hemisphere, over the North Pole, a hop
# whose apogee stays below 25 km, a near-vertical launch, and a 16,500 km flight.
CASES = {
    "nominal": {},
    "southern": dict(latitude_deg=-33.9, longitude_deg=151.2, azimuth_deg=200.0,
                     elevation_deg=60.0),
    "polar": dict(latitude_deg=80.0, longitude_deg=0.0, azimuth_deg=0.0, elevation_deg=62.0),
    "hop": dict(fuel_mass_kg=600.0, elevation_deg=80.0),
    "vertical": dict(fuel_mass_kg=2500.0, elevation_deg=89.5),
    "long": dict(latitude_deg=-33.9, longitude_deg=151.2, azimuth_deg=200.0, elevation_deg=65.0),
}


def surface_distance_m(lat0, lon0, lat1, lon1):
    lat0, lon0, lat1, lon1 = map(np.radians, (lat0, lon0, lat1, lon1))
    a = (np.sin((lat1 - lat0) / 2) ** 2
         + np.cos(lat0) * np.cos(lat1) * np.sin((lon1 - lon0) / 2) ** 2)
    return 2 * R_EARTH_M * np.arcsin(np.sqrt(a))


@pytest.fixture(scope="session")
def case_params():
    return {name: BASE._replace(**kw) for name, kw in CASES.items()}


@pytest.fixture(scope="session")
def references(case_params):
    return {name: reference_flight(p) for name, p in case_params.items()}


@pytest.fixture(scope="session")
def jax_flights(case_params):
    """All six flights in one vmapped batch (default solver settings)."""
    names = list(case_params)
    batched = {f: np.array([getattr(case_params[n], f) for n in names])
               for f in FlightParams._fields}
    s = jax.device_get(rj.fly_batch(BASE, batched))
    return {n: jax.tree_util.tree_map(lambda x, i=i: x[i], s) for i, n in enumerate(names)}


@pytest.mark.parametrize("name", list(CASES))
def test_against_reference(name, jax_flights, references):
    s, ref = jax_flights[name], references[name]
    assert ref["status"] == "landed"
    assert rj.status_name(s.status) == "landed"
    miss = surface_distance_m(ref["landing_lat_deg"], ref["landing_lon_deg"],
                              s.landing_lat_deg, s.landing_lon_deg)
    assert miss < 2.0
    assert abs(s.flight_time_s - ref["flight_time_s"]) < 0.01
    assert abs(s.apogee_km - ref["apogee_km"]) * 1e3 < 2.0
    assert abs(s.max_speed_mps - ref["max_speed_mps"]) < 0.1
    assert abs(s.max_q_pa / ref["max_q_pa"] - 1) < 0.005
    assert abs(s.range_km - ref["range_km"]) < 0.005
    assert abs(s.apogee_time_s - ref["apogee_time_s"]) < 0.05
    assert abs(s.max_q_time_s - ref["max_q_time_s"]) < 0.05


def test_nominal_goals(jax_flights, references):
    """The issue's accuracy goals for the seed case, with at most 2,000 RK4 steps."""
    s, ref = jax_flights["nominal"], references["nominal"]
    assert s.n_steps <= 2000
    miss = surface_distance_m(ref["landing_lat_deg"], ref["landing_lon_deg"],
                              s.landing_lat_deg, s.landing_lon_deg)
    assert miss < 2.0
    # the reference table of docs/numerics.md, rotating frame
    assert abs(s.flight_time_s - 1074.5426) < 0.01
    assert abs(s.apogee_km - 307.00518) < 2e-3
    assert abs(s.max_q_pa - 704731.05) / 704731.05 < 0.005
    assert abs(s.landing_lat_deg - 21.595405) < 5e-5 and abs(s.landing_lon_deg - 87.340807) < 5e-5
    assert abs(s.range_km - 5835.468) < 0.01
    assert abs(s.burnout_time_s - 76.0) < 1e-12
    assert abs(s.max_speed_time_s - 76.0) < 1e-9


def test_seed_frame_reproduces_report(jax_flights):
    """The report's frozen output frame reproduces its printed results."""
    s = jax_flights["nominal"]
    p = rj.as_params(BASE)
    gast = gast_deg(julian_day(rj.default_scenario().epoch))
    lat, lon, rng = jax.device_get(rj.landing_in_frame(
        p, jnp.asarray(s.r_eci_land_m), s.flight_time_s, theta_out_rad=np.radians(gast)))
    assert abs(s.flight_time_s - 1074.55) < 0.05
    assert abs(s.apogee_km - 307.0065) * 1e3 < 5.0
    assert abs(s.apogee_time_s - 532.50) < 0.1
    assert abs(s.max_speed_mps - 7091.8105) < 0.2
    assert abs(s.max_speed_time_s - 76.00) < 0.05
    assert abs(s.max_q_pa - 704731.0249) < 5.0
    assert abs(s.max_q_time_s - 1008.59) < 0.05
    assert abs(lat - 21.595291) < 0.002
    assert abs(lon - 91.833789) < 0.002
    assert abs(rng - 6212.1348) < 0.05
    # and the true frame differs by the Earth's turn during flight
    assert abs(s.landing_lon_deg - 87.3408) < 0.001


def test_vmap_matches_single_flights(case_params, jax_flights):
    for name in ("nominal", "hop"):
        single = jax.device_get(rj.fly_jit(rj.as_params(case_params[name])))
        for a, b in zip(single, jax_flights[name]):
            np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-9)


def test_statuses():
    """Orbit and ground impact under thrust are status values, not NaNs."""
    cfg = rj.SolverConfig(max_flight_time_s=3000.0)
    s = jax.device_get(rj.fly_batch(BASE, {"elevation_deg": np.array([60.0, 75.0, 0.0, 30.0])},
                                    cfg))
    names = [rj.status_name(c) for c in s.status]
    assert names[0] == "landed"
    assert names[1] == "no_impact"  # goes around the Earth for longer than the horizon
    assert names[2] == "impact_powered" and names[3] == "impact_powered"
    for leaf in s:
        assert np.all(np.isfinite(leaf))
    assert np.all(s.flight_time_s[:1] < 3000.0)
    assert abs(s.flight_time_s[1] - 3000.0) < 1.5


def test_history_matches_summary():
    h = rj.fly_history(BASE)
    s = jax.device_get(rj.fly_jit(rj.as_params(BASE)))
    assert h.t_s[0] == 0.0 and abs(h.t_s[-1] - s.flight_time_s) < 1e-9
    assert abs(h.alt_m[-1]) < 1e-6 and np.all(h.alt_m[1:-1] > -1e-3)
    assert np.all(np.diff(h.t_s) >= 0)
    np.testing.assert_allclose(h.r_eci_m[-1], s.r_eci_land_m, atol=1e-6)
    # refined maxima are at least the step-point maxima, and close to them: the apogee lies
    # within half a step of a step point, so at most g (dt / 2)^2 / 2 above it
    i = int(np.argmax(h.alt_m))
    dt = max(h.t_s[i + 1] - h.t_s[i], h.t_s[i] - h.t_s[i - 1])
    assert s.apogee_km * 1e3 >= h.alt_m.max() - 1e-6
    assert s.apogee_km * 1e3 - h.alt_m.max() < 0.5 * 9.81 * (dt / 2) ** 2
    assert s.max_q_pa >= h.q_pa.max() - 1e-6
    speeds = np.linalg.norm(h.v_eci_mps, axis=1)
    assert abs(s.max_speed_mps - speeds.max()) < 1e-6  # at burnout, a grid point
    # powered until burnout exactly, then coast
    burn = np.searchsorted(h.t_s, 76.0)
    assert h.t_s[burn] == pytest.approx(76.0, abs=1e-12)
    assert h.powered[burn] and not h.powered[burn + 1]


def test_vacuum_coast_invariants():
    """Without drag, specific energy and angular momentum are conserved after burnout."""
    h = rj.fly_history(BASE._replace(cd=0.0))
    coast = h.t_s > 76.0
    r = h.r_eci_m[coast]
    v = h.v_eci_mps[coast]
    energy = 0.5 * np.sum(v * v, 1) - MU_EARTH_M3_S2 / np.linalg.norm(r, axis=1)
    hvec = np.cross(r, v)
    assert np.ptp(energy) / abs(energy.mean()) < 1e-9
    assert np.max(np.linalg.norm(hvec - hvec[0], axis=1)) / np.linalg.norm(hvec[0]) < 1e-10


def test_layer_crossings_are_located():
    """Each crossing of 11 km and 25 km, up and down, happens at a step end: the step that
    carries the altitude across ends (or starts) within a centimetre of the level."""
    h = rj.fly_history(BASE)
    for level in (atmosphere.TROPOPAUSE_M, atmosphere.STRATOPAUSE_M):
        d = h.alt_m - level
        above = d > 0
        cross = np.where(above[:-1] != above[1:])[0]
        assert len(cross) == 2  # once up, once down
        for j in cross:
            assert min(abs(d[j]), abs(d[j + 1])) < 0.01
        assert set(h.layer[cross + 1]) == ({0, 1} if level < 2e4 else {1, 2})


def test_events_matter():
    """Without located layer crossings the landing point moves by tens of metres or more."""
    p = rj.as_params(BASE)
    a = jax.device_get(rj.fly_jit(p))
    b = jax.device_get(rj.fly_jit(p, rj.SolverConfig(locate_events=False)))
    d = surface_distance_m(a.landing_lat_deg, a.landing_lon_deg, b.landing_lat_deg,
                           b.landing_lon_deg)
    assert d > 10.0


def test_atmosphere_matches_report_formulas():
    for h in [0.0, 5000.0, 10999.0, 11000.0, 18000.0, 24999.0, 25000.0, 60000.0, 300000.0]:
        temp, p = jax.device_get(atmosphere.temperature_pressure(h))
        rho_report = p / (0.2869 * (temp + 273.1))
        assert float(atmosphere.density(h)) == pytest.approx(rho_report, rel=1e-13)
    # the layer formula is extended smoothly past its boundary (used between located events)
    rho_in, drho = atmosphere.density_in_layer(11000.0 + 1.0, 0)
    rho_b, _ = atmosphere.density_in_layer(11000.0, 0)
    assert float(rho_in) == pytest.approx(float(rho_b + drho), rel=1e-6)


_ALL_PHYSICS = dict(
    earth={"model": "wgs84"}, atmosphere={"model": "ussa1976"},
    vehicle={"initial_mass_kg": 600.0, "fuel_mass_kg": 400.0, "mass_flow_kgps": 40.0,
             "exhaust_velocity_mps": 2200.0, "reference_area_m2": 0.07},
    launch={"speed_mps": 40.0, "elevation_deg": 80.0},
    aerodynamics={"mach": [0.0, 0.8, 1.05, 1.3, 3.0], "cd": [0.30, 0.32, 0.48, 0.42, 0.30]},
    wind={"altitude_m": [0.0, 3000.0, 9000.0, 12000.0, 20000.0],
          "east_mps": [2.0, 12.0, 40.0, 55.0, 20.0], "north_mps": [1.0, -3.0, 8.0, 15.0, 5.0]})


@pytest.mark.parametrize("case", ["seed", "all_physics"])
def test_stage_loop_flies_bit_for_bit(case):
    """The rolled RK4 stages (``stage_loop``, which batch_jacobian's forward-mode derivatives fly
    through) do the same arithmetic in the same order: every output identical, bit for bit."""
    if case == "seed":
        sc = rj.default_scenario()
    else:
        sc = rj.scenario_from_dict(_ALL_PHYSICS)
    cfg = sc.solver._replace(powered_steps=120)
    p = rj.as_params(sc.params())
    az = float(p.azimuth_deg) + np.array([-20.0, 0.0, 35.0])
    el = float(p.elevation_deg) + np.array([-3.0, 0.0, 2.0])

    def flights(stage_loop):
        return jax.device_get(jax.jit(jax.vmap(lambda a, e: rj.fly(
            p._replace(azimuth_deg=a, elevation_deg=e), cfg, stage_loop=stage_loop)))(az, el))

    plain, rolled = flights(False), flights(True)
    assert np.all(plain.status == rj.integrator.LANDED)
    for name, a, b in zip(plain._fields, plain, rolled):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b), err_msg=name)
