"""The step control off the seed's corner: the time-scale cap, the energy check, the error estimate
(the same flight at half the steps) and the statuses that say when a flight could not be
integrated to the accuracy goals."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import rocketjax as rj
from rocketjax.core.constants import R_EARTH_M
from rocketjax.model.dynamics import vehicle_from_params
from rocketjax.reference.flight import reference_flight
from rocketjax.solver import integrator
from rocketjax.solver.flight import ACCURACY_GOALS, fly_with_estimate_jit

BASE = rj.default_scenario().params()
CFG = rj.SolverConfig()
NO_CAP = CFG._replace(time_scale_fraction=1e9)  # the time-scale cap never binds

# Off the seed's corner: a draggy light vehicle burning out low (the drag relaxation rate reaches
# several per second after burnout), and a short, hot burn to 4 km/s at a few km altitude.
DRAGGY = BASE._replace(initial_mass_kg=60.0, fuel_mass_kg=30.0, mass_flow_kgps=6.0,
                       exhaust_velocity_mps=2500.0, cd=1.2, reference_area_m2=0.5,
                       speed_mps=30.0, elevation_deg=70.0)
HOT = BASE._replace(initial_mass_kg=1000.0, fuel_mass_kg=800.0, mass_flow_kgps=250.0,
                    exhaust_velocity_mps=3000.0, cd=0.3, reference_area_m2=0.05,
                    speed_mps=2.0, elevation_deg=40.0)


def miss_m(a_lat, a_lon, b_lat, b_lon):
    a_lat, a_lon, b_lat, b_lon = map(np.radians, (a_lat, a_lon, b_lat, b_lon))
    h = (np.sin((b_lat - a_lat) / 2) ** 2
         + np.cos(a_lat) * np.cos(b_lat) * np.sin((b_lon - a_lon) / 2) ** 2)
    return 2 * R_EARTH_M * np.arcsin(np.sqrt(h))


@pytest.fixture(scope="module")
def flights():
    """Both off-corner flights: default solver (with error estimates), and without the cap."""
    names = ("DRAGGY", "HOT")
    ps = (DRAGGY, HOT)
    batched = {f: np.array([getattr(p, f) for p in ps]) for f in rj.FlightParams._fields}
    s, est = jax.device_get(rj.fly_batch(BASE, batched, CFG, error_estimate=True))
    raw = jax.device_get(rj.fly_batch(BASE, batched, CFG))
    nocap = jax.device_get(rj.fly_batch(BASE, batched, NO_CAP))

    def pick(tree, i):
        return jax.tree_util.tree_map(lambda x: x[i], tree)

    return {n: dict(est=pick(s, i), err=pick(est, i), raw=pick(raw, i), nocap=pick(nocap, i),
                    ref=reference_flight(p))
            for i, (n, p) in enumerate(zip(names, ps))}


@pytest.mark.parametrize("name", ["DRAGGY", "HOT"])
def test_off_corner_flights_meet_the_goals(flights, name):
    f = flights[name]
    s, ref = f["raw"], f["ref"]
    assert rj.status_name(s.status) == ref["status"] == "landed"
    assert miss_m(ref["landing_lat_deg"], ref["landing_lon_deg"], s.landing_lat_deg,
                  s.landing_lon_deg) < ACCURACY_GOALS["landing_m"]
    assert abs(s.flight_time_s - ref["flight_time_s"]) < ACCURACY_GOALS["flight_time_s"]
    assert abs(s.apogee_km - ref["apogee_km"]) * 1e3 < ACCURACY_GOALS["apogee_m"]
    assert abs(s.max_q_pa / ref["max_q_pa"] - 1) < 0.005
    # the estimate keeps the status and is of the size of the real error
    assert rj.status_name(f["est"].status) == "landed"
    real = miss_m(ref["landing_lat_deg"], ref["landing_lon_deg"], s.landing_lat_deg,
                  s.landing_lon_deg)
    assert f["err"].landing_m < ACCURACY_GOALS["landing_m"]
    assert f["err"].landing_m < 10 * real + 0.05


@pytest.mark.parametrize("name", ["DRAGGY", "HOT"])
def test_without_the_cap_the_same_flights_miss(flights, name):
    """The cap is what makes them right: with the seed's fixed coast steps they are far off or
    blow up."""
    f = flights[name]
    s, ref = f["nocap"], f["ref"]
    miss = miss_m(ref["landing_lat_deg"], ref["landing_lon_deg"], s.landing_lat_deg,
                  s.landing_lon_deg)
    assert not (rj.status_name(s.status) == "landed" and miss < ACCURACY_GOALS["landing_m"])
    assert f["raw"].n_steps > s.n_steps or rj.status_name(s.status) != "landed"


def test_the_cap_binds_in_dense_air():
    """Every coast step of the draggy flight is within its time-scale limit: lambda dt stays below
    the cap's drag fraction (far inside RK4's stability limit of 2.785)."""
    h = rj.fly_history(DRAGGY)
    veh = vehicle_from_params(rj.as_params(DRAGGY))
    dt = np.diff(h.t_s)
    mid = slice(0, len(dt) - 1)  # the last interval is the landing correction
    rho = np.array([float(rj.atmosphere.density(a)) for a in h.alt_m[:-1]])
    r = h.r_eci_m[:-1]
    v = h.v_eci_mps[:-1]
    w = rj.constants.OMEGA_EARTH_RAD_S
    u = np.linalg.norm(v - w * np.stack([-r[:, 1], r[:, 0], 0 * r[:, 0]], -1), axis=1)
    coast = ~h.powered[1:]
    mass = float(veh.dry_mass_kg)
    lam = 2 * float(veh.half_cd_area_m2) * rho * u / mass
    assert lam[coast].max() * 1.0 > 3.0  # the flight really has a stiff phase
    frac = integrator.STEP_FRACTIONS[0]
    assert np.all((lam * dt)[mid][coast[mid]] <= frac * (1 + 1e-9))


def test_energy_check_flags_a_blow_up():
    """Without the cap, a vehicle whose drag relaxation rate far exceeds RK4's stability limit on
    1 s coast steps blows up: the energy check stops it as INACCURATE (never landed with
    garbage)."""
    p = rj.as_params(DRAGGY._replace(cd=1.5, reference_area_m2=3.0, initial_mass_kg=50.0,
                                     fuel_mass_kg=40.0, mass_flow_kgps=20.0))
    s = jax.device_get(rj.fly_jit(p, NO_CAP))
    assert rj.status_name(s.status) in ("inaccurate", "nonfinite")
    ok = jax.device_get(rj.fly_jit(p, CFG))
    assert rj.status_name(ok.status) == "landed"
    assert float(ok.max_speed_mps) < 1000.0


def test_energy_never_rises_in_an_accurate_coast():
    """Along the seed's coast (1000 s, through the atmosphere twice) the rotating-frame energy
    never rises above its running minimum by more than a thousandth of the check's tolerance."""
    h = rj.fly_history(BASE)
    coast = ~h.powered
    r, v = h.r_eci_m[coast], h.v_eci_mps[coast]
    w = rj.constants.OMEGA_EARTH_RAD_S
    u = v - w * np.stack([-r[:, 1], r[:, 0], 0 * r[:, 0]], -1)
    e = (0.5 * np.sum(u * u, 1) - rj.constants.MU_EARTH_M3_S2 / np.linalg.norm(r, axis=1)
         - 0.5 * w * w * (r[:, 0] ** 2 + r[:, 1] ** 2))
    rise = e - np.minimum.accumulate(e)
    assert rise.max() < 1e-3 * integrator.ENERGY_GAIN_TOL_JPKG
    assert e[-1] < e[0] - 1e5  # the drag took energy


def test_error_estimate_on_the_seed_flight(nominal_reference):
    s, est = jax.device_get(fly_with_estimate_jit(rj.as_params(BASE), CFG))
    ref = nominal_reference
    real = miss_m(ref["landing_lat_deg"], ref["landing_lon_deg"], s.landing_lat_deg,
                  s.landing_lon_deg)
    assert rj.status_name(s.status) == "landed"
    assert 0.5 * real < est.landing_m < 2.0 * real  # the estimate is of the size of the error
    assert est.landing_m < ACCURACY_GOALS["landing_m"]
    plain = jax.device_get(rj.fly_jit(rj.as_params(BASE), CFG))
    assert s.n_steps == plain.n_steps  # the full-step half of the pair is the flight (vmapped
    for k in ("landing_lat_deg", "landing_lon_deg", "flight_time_s", "apogee_km", "max_q_pa"):
        np.testing.assert_allclose(getattr(s, k), getattr(plain, k), rtol=1e-11)  # code: ulps)


@pytest.mark.parametrize("solver", [dict(powered_steps=25, time_scale_fraction=8.0),
                                    dict(time_scale_fraction=8.0),
                                    dict(upper_coast_step_s=200.0)])
def test_coarse_solver_settings_are_flagged(solver, nominal_reference):
    """Coarse [solver] settings land 100 m to kilometres off; the estimate says so (INACCURATE)
    instead of reporting them as landed. (A coarse powered grid alone no longer does: the cap's
    turn-over term holds the powered steps, see the next test.)"""
    cfg = CFG._replace(**solver)
    s, est = jax.device_get(fly_with_estimate_jit(rj.as_params(BASE), cfg))
    ref = nominal_reference
    real = miss_m(ref["landing_lat_deg"], ref["landing_lon_deg"], s.landing_lat_deg,
                  s.landing_lon_deg)
    assert real > 100.0
    assert rj.status_name(s.status) == "inaccurate"
    assert est.landing_m > ACCURACY_GOALS["landing_m"]


@pytest.mark.parametrize("solver", [dict(powered_steps=25), dict(grading_exponent=1.0)])
def test_a_coarse_powered_grid_is_held_by_the_cap(solver, nominal_reference):
    """With 25 powered grid points, or without the grading, the seed's flight still meets the
    goals: the time-scale cap (the turn-over and burn terms) holds the powered steps."""
    s, est = jax.device_get(fly_with_estimate_jit(rj.as_params(BASE), CFG._replace(**solver)))
    ref = nominal_reference
    assert rj.status_name(s.status) == "landed"
    assert miss_m(ref["landing_lat_deg"], ref["landing_lon_deg"], s.landing_lat_deg,
                  s.landing_lon_deg) < ACCURACY_GOALS["landing_m"]
    assert est.landing_m < ACCURACY_GOALS["landing_m"]


def test_traced_step_scale_is_bit_identical():
    """``step_scale = 1`` traced (the error estimate's compiled pair) flies exactly the default."""
    p = rj.as_params(HOT)
    a = jax.device_get(rj.fly_jit(p, CFG))
    b = jax.device_get(rj.fly_jit(p, CFG, step_scale=jnp.float64(1.0)))
    for x, y in zip(a, b):
        np.testing.assert_array_equal(x, y)


def test_half_steps_halve_every_step():
    """At ``step_scale = 0.5`` the seed's flight takes about twice the steps and lands closer."""
    p = rj.as_params(BASE)
    a = jax.device_get(rj.fly_jit(p, CFG))
    b = jax.device_get(rj.fly(p, CFG, step_scale=0.5))
    assert 1.9 < b.n_steps / a.n_steps < 2.1


def test_quadratic_crossing_time_is_the_first_root_ahead():
    """The cd(Mach) node's crossing time, in closed form: the first root in [0, dt] of
    v tau + a tau^2 / 2 = d, moving towards the level or reaching it after turning back, against
    NumPy's roots; clipped to dt where the root lies beyond the step."""
    rng = np.random.default_rng(7)
    d, v, a = rng.normal(size=(3, 4000)) * np.array([[1.0], [1.0], [2.0]])
    a[:200] = 0.0  # linear: d / v
    d[200:220] = 0.0  # on the level
    want = np.full(d.shape, np.inf)
    for i in range(len(d)):
        r = np.roots([0.5 * a[i], v[i], -d[i]]) if a[i] != 0 else np.array(
            [d[i] / v[i]] if v[i] != 0 else [])
        r = r[np.isreal(r)].real
        r = r[r >= -1e-15]
        if r.size:
            want[i] = max(r.min(), 0.0)
    dt = 3.0
    got = np.asarray(jax.vmap(lambda *z: integrator._time_to_quadratic_level(*z, dt))(
        jnp.asarray(d), jnp.asarray(v), jnp.asarray(a)))
    has = np.isfinite(want)
    assert has.sum() > 2000 and (has & (want > 1.0) & (d * v < 0)).sum() > 200  # turning back
    np.testing.assert_allclose(got[has], np.minimum(want[has], dt), rtol=1e-12, atol=1e-14)
    # the tangent with respect to the level is the implicit one, 1 / (v + a tau)
    i = np.flatnonzero(has & (want > 0.1) & (want < dt - 0.1))[:50]
    g = jax.vmap(jax.grad(lambda dd, vv, aa: integrator._time_to_quadratic_level(dd, vv, aa, dt)))(
        jnp.asarray(d[i]), jnp.asarray(v[i]), jnp.asarray(a[i]))
    np.testing.assert_allclose(np.asarray(g), 1.0 / (v[i] + a[i] * want[i]), rtol=1e-9)


def test_drag_free_steps_do_not_depend_on_the_atmosphere():
    """The density-change term's floor is the same function of height and climb rate under every
    atmosphere model: a drag-free ballistic arc to 240 km takes the seed fit's steps under the
    1976 standard (whose density falls up to 1.8 times faster between 80 and 120 km: 143 steps
    before, against 120) and in a table that ends at 100 km (109 before), give or take the event
    steps of their own levels, and lands where they land."""
    p = BASE._replace(fuel_mass_kg=0.0, cd=0.0, speed_mps=2400.0, elevation_deg=60.0)
    out = {}
    for name, sections in {"glenn": {},
                           "ussa1976": {"atmosphere": {"model": "ussa1976"}},
                           "table": {"atmosphere": {"model": "table", "altitude_m": [0, 5e4, 1e5],
                                                    "density_kgpm3": [1.2, 1e-3, 5e-7],
                                                    "temperature_k": [288, 270, 200]}}}.items():
        sc = rj.scenario_from_dict(sections)
        q = sc.params()._replace(**{k: getattr(p, k) for k in (
            "fuel_mass_kg", "cd", "speed_mps", "elevation_deg")})
        out[name] = jax.device_get(rj.fly_jit(rj.as_params(q), sc.solver))
    g = out["glenn"]
    assert rj.status_name(g.status) == "landed" and g.apogee_km > 200.0
    for name in ("ussa1976", "table"):
        s = out[name]
        assert abs(int(s.n_steps) - int(g.n_steps)) <= 3, name
        assert miss_m(g.landing_lat_deg, g.landing_lon_deg, s.landing_lat_deg,
                      s.landing_lon_deg) < 1e-3


# A near-orbital vehicle (exhaust velocity 4.1 km/s, propellant fraction 0.92, a 28 s burn) that
# burns out at 8.4 km/s low in the air and then climbs through it with an hour still to fly: the
# time-to-go term of the cap (integrator.DRAG_TIME_REF_MPS) tightens that climb; without it the
# landing is 15 m off.
NEAR_ORBITAL = {
    "vehicle": {"cd": 0.39147616064614604, "reference_area_m2": 0.2488129516711162,
                "exhaust_velocity_mps": 4149.145507544595, "initial_mass_kg": 15332.028224072686,
                "fuel_mass_kg": 14073.79991889443, "mass_flow_kgps": 497.9429226787163},
    "launch": {"epoch": "2071-10-31T18:08:06", "latitude_deg": -4.743691331641499,
               "longitude_deg": -70.16921642112831, "altitude_m": 0.0015536852603379118,
               "speed_mps": 6.442522513991257, "azimuth_deg": 260.5843771658596,
               "elevation_deg": 35.39056179050325}}


def _with_and_without(monkeypatch, data, constant, off):
    """(reference flight, the kernel's flight, the kernel's flight with ``integrator.<constant>``
    set to ``off``) of the scenario ``data``."""
    params = rj.scenario_from_dict(data).params()
    ref = reference_flight(params)
    p = rj.as_params(params)
    s = jax.device_get(rj.fly(p, CFG))
    monkeypatch.setattr(integrator, constant, off)
    return ref, s, jax.device_get(rj.fly(p, CFG))


def test_near_orbital_climb_needs_the_time_to_go_term(monkeypatch):
    ref, s, old = _with_and_without(monkeypatch, NEAR_ORBITAL, "DRAG_TIME_REF_MPS", float("inf"))
    miss = miss_m(ref["landing_lat_deg"], ref["landing_lon_deg"], s.landing_lat_deg,
                  s.landing_lon_deg)
    assert rj.status_name(s.status) == ref["status"] == "landed"
    assert miss < ACCURACY_GOALS["landing_m"]
    assert abs(s.flight_time_s - ref["flight_time_s"]) < ACCURACY_GOALS["flight_time_s"]
    assert abs(s.apogee_km - ref["apogee_km"]) * 1e3 < ACCURACY_GOALS["apogee_m"]
    assert miss_m(ref["landing_lat_deg"], ref["landing_lon_deg"], old.landing_lat_deg,
                  old.landing_lon_deg) > 5 * ACCURACY_GOALS["landing_m"]
    assert old.n_steps < s.n_steps


# Launched at 0.58 m/s: gravity turns the velocity over in the first 0.1 s while the thrust
# multiplies the air speed; the turn term of the cap (integrator.TURN_FRACTION) holds those
# steps, without it the landing is 35 m off.
SLOW_LAUNCH = {
    "vehicle": {"cd": 1.07558804054465, "reference_area_m2": 0.02008101779678886,
                "exhaust_velocity_mps": 4369.594411890727, "initial_mass_kg": 16983.797551364692,
                "fuel_mass_kg": 15358.920673215043, "mass_flow_kgps": 487.3291311517572},
    "launch": {"epoch": "1916-06-29T23:39:49", "latitude_deg": 14.864236326156698,
               "longitude_deg": 157.7138507173936, "altitude_m": 0.0021437966938877835,
               "speed_mps": 0.5781082787864356, "azimuth_deg": 313.99381120736905,
               "elevation_deg": 40.21652674752963}}


def test_slow_launch_turn_over_needs_the_turn_term(monkeypatch):
    ref, s, old = _with_and_without(monkeypatch, SLOW_LAUNCH, "TURN_FRACTION", float("inf"))
    assert rj.status_name(s.status) == ref["status"] == "landed"
    assert miss_m(ref["landing_lat_deg"], ref["landing_lon_deg"], s.landing_lat_deg,
                  s.landing_lon_deg) < ACCURACY_GOALS["landing_m"]
    assert abs(s.flight_time_s - ref["flight_time_s"]) < ACCURACY_GOALS["flight_time_s"]
    assert abs(s.apogee_km - ref["apogee_km"]) * 1e3 < ACCURACY_GOALS["apogee_m"]
    assert miss_m(ref["landing_lat_deg"], ref["landing_lon_deg"], old.landing_lat_deg,
                  old.landing_lon_deg) > 5 * ACCURACY_GOALS["landing_m"]
    assert old.n_steps < s.n_steps


def test_the_turn_term_leaves_the_seed_alone(monkeypatch):
    """The seed's flight (launched at 10 m/s) takes the same steps with and without it."""
    s = jax.device_get(rj.fly(rj.as_params(BASE), CFG))
    monkeypatch.setattr(integrator, "TURN_FRACTION", float("inf"))
    old = jax.device_get(rj.fly(rj.as_params(BASE), CFG))
    assert int(s.n_steps) == int(old.n_steps) == 635
    assert float(s.landing_lat_deg) == float(old.landing_lat_deg)


# A near-vertical flight (elevation 89.6 deg) of a light, draggy vehicle (terminal speed about
# 18 m/s near its 2.76 km apogee): at the apogee the air speed and with it every rate of the cap
# vanish, so one step of 3.9 s spanned the fall from rest to nearly the terminal speed (the
# relaxation rate growing from 0 to 1.1/s within it) and the flight time came out 0.757 s off;
# the cap's drag-onset floor (integrator.DRAG_ONSET) holds those steps.
DRAG_ONSET_FLIGHT = {
    "vehicle": {"cd": 1.1156378251661865, "reference_area_m2": 1.860858116150758,
                "exhaust_velocity_mps": 3201.6258289831367, "initial_mass_kg": 199.03964112503715,
                "fuel_mass_kg": 156.71367911087378, "mass_flow_kgps": 8.70016138942354},
    "launch": {"epoch": "1951-04-25T19:24:04", "latitude_deg": -25.396888539660072,
               "longitude_deg": -8.61444170751787, "altitude_m": 3.8693600858026764,
               "speed_mps": 2.62786569117618, "azimuth_deg": 345.2091960551734,
               "elevation_deg": 89.6047756614957}}


def test_fall_from_an_apogee_at_rest_needs_the_onset_floor(monkeypatch):
    ref, s, old = _with_and_without(monkeypatch, DRAG_ONSET_FLIGHT, "DRAG_ONSET", 0.0)
    assert rj.status_name(s.status) == ref["status"] == "landed"
    assert miss_m(ref["landing_lat_deg"], ref["landing_lon_deg"], s.landing_lat_deg,
                  s.landing_lon_deg) < 0.01
    assert abs(s.flight_time_s - ref["flight_time_s"]) < 0.01 * ACCURACY_GOALS["flight_time_s"]
    assert abs(old.flight_time_s - ref["flight_time_s"]) > 50 * ACCURACY_GOALS["flight_time_s"]
    assert old.n_steps < s.n_steps
