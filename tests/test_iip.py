"""The vacuum instantaneous impact point in closed form against the numerical two-body fall."""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from rocketjax.core.constants import MU_EARTH_M3_S2 as MU
from rocketjax.core.constants import OMEGA_EARTH_RAD_S
from rocketjax.core.constants import R_EARTH_M as R
from rocketjax.model.iip import (
    IIP_BELOW_SURFACE,
    IIP_ESCAPE,
    IIP_IMPACT,
    IIP_INVALID,
    IIP_ORBIT,
    IIP_STATUS_NAMES,
    stumpff_cs,
    vacuum_iip,
    vacuum_iip_batch,
)
from rocketjax.reference.iip import reference_vacuum_iip

T_S, GMST0_DEG = 12.0, 30.0


@pytest.fixture(scope="module")
def iip_jit():
    return jax.jit(vacuum_iip)


def _state(alt_m, speed_mps, fpa_deg, rng):
    """A state at altitude ``alt_m`` in a random direction, with speed and flight-path angle."""
    u = rng.normal(size=3)
    u /= np.linalg.norm(u)
    w = rng.normal(size=3)
    w -= w.dot(u) * u
    w /= np.linalg.norm(w)
    f = math.radians(fpa_deg)
    return (R + alt_m) * u, speed_mps * (math.sin(f) * u + math.cos(f) * w)


def _ground_m(lat1, lon1, lat2, lon2):
    """Distance on the sphere between two (geocentric lat, lon) [deg] points [m]."""
    p = [np.array([math.cos(math.radians(a)) * math.cos(math.radians(o)),
                   math.cos(math.radians(a)) * math.sin(math.radians(o)),
                   math.sin(math.radians(a))]) for a, o in ((lat1, lon1), (lat2, lon2))]
    return R * math.atan2(np.linalg.norm(np.cross(p[0], p[1])), p[0].dot(p[1]))


def _compare(iip_jit, r, v, t_s=T_S, gmst0_deg=GMST0_DEG, pos_m=0.01, time_s=1e-6, **kw):
    res = iip_jit(r, v, t_s, gmst0_deg)
    ref = reference_vacuum_iip(r, v, t_s, gmst0_deg, **kw)
    assert IIP_STATUS_NAMES[int(res.status)] == ref["status"] == "impact"
    assert np.linalg.norm(np.asarray(res.r_eci_m) - ref["r_eci_m"]) < pos_m
    assert abs(float(res.tof_s) - ref["tof_s"]) < time_s
    assert abs(float(res.impact_time_s) - (t_s + ref["tof_s"])) < time_s
    assert _ground_m(float(res.lat_deg), float(res.lon_deg), ref["lat_deg"],
                     ref["lon_deg"]) < pos_m
    assert abs(np.linalg.norm(np.asarray(res.r_eci_m)) - R) < 1e-6
    speed_ref = np.linalg.norm(ref["v_eci_mps"])
    assert np.linalg.norm(np.asarray(res.v_eci_mps) - ref["v_eci_mps"]) < 1e-5 * speed_ref
    return res, ref


def test_random_suborbital_states_against_dop853(iip_jit):
    """Rising and falling states from the pad to 400 km, 0.2 to 7.5 km/s: centimetres, 1e-6 s."""
    rng = np.random.default_rng(20240611)
    n_done = 0
    while n_done < 24:
        r, v = _state(rng.uniform(0.0, 400e3), rng.uniform(200.0, 7500.0),
                      rng.uniform(-40.0, 89.9), rng)
        if int(iip_jit(r, v, T_S, GMST0_DEG).status) != IIP_IMPACT:
            continue  # (a few fast horizontal ones orbit)
        _compare(iip_jit, r, v, rtol=1e-12)
        n_done += 1


@pytest.mark.parametrize("factor", [0.9, 1 - 1e-9, 1 - 1e-14, 1.0, 1 + 1e-12, 1 + 1e-7, 1.5, 5.0])
def test_near_parabolic_and_hyperbolic_falls(iip_jit, factor):
    """Falling from 1000 km at a multiple of the escape speed, through the parabola."""
    r0 = R + 1000e3
    s = factor * math.sqrt(2.0 * MU / r0)
    f = math.radians(-30.0)
    r, v = np.array([r0, 0.0, 0.0]), np.array([s * math.sin(f), 0.0, s * math.cos(f)])
    _compare(iip_jit, r, v, rtol=1e-12)


def test_parabola_is_smooth(iip_jit):
    """The time of flight is continuous through e = 1 (no branch jump at the parabola)."""
    r0 = R + 1000e3
    f = math.radians(-30.0)
    tofs = []
    for factor in (1 - 1e-13, 1.0, 1 + 1e-13):
        s = factor * math.sqrt(2.0 * MU / r0)
        res = iip_jit(np.array([r0, 0.0, 0.0]), np.array([s * math.sin(f), s * math.cos(f), 0]),
                      0.0, 0.0)
        tofs.append(float(res.tof_s))
    assert abs(tofs[0] - tofs[1]) < 1e-9 and abs(tofs[2] - tofs[1]) < 1e-9


@pytest.mark.parametrize("factor", [0.3, 0.5, 0.8, 0.95])
def test_rising_from_the_pad_long_arcs(iip_jit, factor):
    """A state on the surface (|r| = R, altitude 0) rising: the fall passes apoapsis; arcs up to
    16 h, where the reference needs rtol 1e-13 to hold centimetres."""
    s = factor * math.sqrt(2.0 * MU / R)
    f = math.radians(20.0)
    r, v = np.array([R, 0.0, 0.0]), np.array([s * math.sin(f), s * math.cos(f), 0.0])
    _compare(iip_jit, r, v, rtol=1e-13, atol=1e-8, max_tof_s=1e5)


@pytest.mark.parametrize("name, r, v", [
    ("vertical up", [0.0, 0.0, R + 100e3], [0.0, 0.0, 3000.0]),
    ("vertical down", [0.0, R + 100e3, 0.0], [0.0, -3000.0, 0.0]),
    ("at rest", [R + 100e3, 0.0, 0.0], [0.0, 0.0, 0.0]),
    ("at apoapsis", [R + 1000e3, 0.0, 0.0], [0.0, 0.9 * math.sqrt(MU / (R + 1000e3)), 0.0]),
    ("just before apoapsis", [R + 1000e3, 0.0, 0.0], [1e-9, 0.9 * math.sqrt(MU / (R + 1e6)), 0]),
    ("just after apoapsis", [R + 1000e3, 0.0, 0.0], [-1e-9, 0.9 * math.sqrt(MU / (R + 1e6)), 0]),
])
def test_rectilinear_and_apoapsis_states(iip_jit, name, r, v):
    _compare(iip_jit, np.array(r), np.array(v), t_s=0.0, gmst0_deg=0.0, rtol=1e-12)


def test_rotation_of_the_earth(iip_jit):
    """The impact longitude moves west by omega (t + tof) with the launch's sidereal angle."""
    rng = np.random.default_rng(3)
    r, v = _state(50e3, 2000.0, 45.0, rng)
    a = iip_jit(r, v, 0.0, 0.0)
    b = iip_jit(r, v, 100.0, 10.0)
    assert float(b.tof_s) == float(a.tof_s)
    dlon = (float(a.lon_deg) - float(b.lon_deg)) % 360.0
    assert dlon == pytest.approx(10.0 + math.degrees(OMEGA_EARTH_RAD_S * 100.0), abs=1e-9)
    assert float(b.lat_deg) == pytest.approx(float(a.lat_deg), abs=1e-12)


def test_statuses(iip_jit):
    r0 = R + 1000e3
    vc, vesc = math.sqrt(MU / r0), math.sqrt(2.0 * MU / r0)
    rp = R + 1000.0  # an orbit whose perigee is 1 km above the surface
    va = math.sqrt(2.0 * MU * rp / (r0 * (r0 + rp)))  # apoapsis speed for that perigee
    cases = [
        ([r0, 0, 0], [0, vc, 0], IIP_ORBIT),
        ([r0, 0, 0], [0, va, 0], IIP_ORBIT),
        ([r0, 0, 0], [0, 0.9999 * va, 0], IIP_IMPACT),
        ([r0, 0, 0], [1.01 * vesc, 0, 0], IIP_ESCAPE),
        ([r0, 0, 0], [vesc, 0, 0], IIP_ESCAPE),
        ([r0, 0, 0], [100.0, 1.5 * vesc, 0], IIP_ESCAPE),  # hyperbola past periapsis
        ([r0, 0, 0], [-100.0, 1.5 * vesc, 0], IIP_ESCAPE),  # periapsis above the surface
        ([R - 1.0, 0, 0], [0, 0, 0], IIP_BELOW_SURFACE),
        ([math.nan, 0, 0], [0, 0, 0], IIP_INVALID),
        ([0, 0, 0], [0, 0, 0], IIP_INVALID),
        ([r0, 0, 0], [0, math.inf, 0], IIP_INVALID),
    ]
    for r, v, expect in cases:
        res = iip_jit(np.array(r, float), np.array(v, float), 0.0, 0.0)
        assert int(res.status) == expect, (r, v)
        if expect != IIP_IMPACT:
            assert np.isnan(float(res.tof_s)) and np.isnan(float(res.lat_deg))
            assert np.all(np.isnan(np.asarray(res.r_eci_m)))
    # the perigee-above-surface orbit really stays up (one period of the reference)
    period = 2 * math.pi * math.sqrt(((r0 + rp) / 2) ** 3 / MU)
    ref = reference_vacuum_iip([r0, 0, 0], [0, va, 0], max_tof_s=1.01 * period)
    assert ref["status"] == "no_impact"


def test_on_and_just_below_the_surface(iip_jit):
    """On the surface falling: impact now; within 1 mm below it still counts as on it; a pad
    state rising from |r| = R comes down after its ballistic arc."""
    for r0 in (R, R - 0.0005):
        res = iip_jit(np.array([r0, 0, 0]), np.array([-100.0, 0, 0]), 5.0, 0.0)
        assert int(res.status) == IIP_IMPACT and abs(float(res.tof_s)) < 1e-9
        assert float(res.impact_time_s) == pytest.approx(5.0, abs=1e-9)
    res, _ = _compare(iip_jit, np.array([R, 0, 0]), np.array([100.0, 0, 0]), 0.0, 0.0,
                      rtol=1e-12)
    # about 2 v / g (g falls by 2 h / R up to the 510 m apex)
    assert float(res.tof_s) == pytest.approx(2 * 100.0 / (MU / R**2), rel=2e-4)


def test_vmap_over_1000_states(iip_jit):
    rng = np.random.default_rng(7)
    n = 1000
    r = np.stack([_state(a, 0.0, 0.0, rng)[0] for a in rng.uniform(0, 500e3, n)])
    u = r / np.linalg.norm(r, axis=1, keepdims=True)
    v = rng.normal(0.0, 4000.0, (n, 3)) + 2000.0 * u
    t = rng.uniform(0.0, 200.0, n)
    res = vacuum_iip_batch(r, v, t, GMST0_DEG)
    status = np.asarray(res.status)
    assert res.tof_s.shape == (n,) and res.r_eci_m.shape == (n, 3)
    assert {IIP_IMPACT, IIP_ORBIT, IIP_ESCAPE} <= set(status.tolist())
    for i in range(0, n, 97):
        one = iip_jit(r[i], v[i], t[i], GMST0_DEG)
        assert int(one.status) == status[i]
        for a, b in zip(one, res):
            np.testing.assert_allclose(np.asarray(a), np.asarray(b)[i], rtol=1e-13, atol=1e-9)
    hit = status == IIP_IMPACT
    assert np.all(np.isfinite(np.asarray(res.lat_deg)[hit]))
    assert np.all(np.isnan(np.asarray(res.lat_deg)[~hit]))


def _outputs(x):
    res = vacuum_iip(x[:3], x[3:], T_S, GMST0_DEG)
    return jnp.stack([res.lat_deg, res.lon_deg, res.impact_time_s])


@pytest.fixture(scope="module")
def derivative_fns():
    return jax.jit(_outputs), jax.jit(jax.jacfwd(_outputs)), jax.jit(jax.jacrev(_outputs))


@pytest.mark.parametrize("name, x", [
    ("rising", [R + 50e3, 1e5, 2e5, 1500.0, 2000.0, 500.0]),
    ("falling", [R + 300e3, -2e5, 1e5, -800.0, 3000.0, 2500.0]),
    ("apoapsis", [R + 1e6, 0.0, 0.0, 0.0, 0.9 * math.sqrt(MU / (R + 1e6)), 100.0]),
    ("vertical", [R + 100e3, 0.0, 1e3, 3000.0, 0.0, 0.0]),
    ("parabola", [R + 1e6, 0.0, 0.0, -math.sqrt(2 * MU / (R + 1e6)) * 0.5,
                  math.sqrt(2 * MU / (R + 1e6)) * math.sqrt(0.75), 0.0]),
    ("hyperbola", [R + 1e6, 0.0, 0.0, -8000.0, 9000.0, 1000.0]),
])
def test_gradients_match_central_differences(derivative_fns, name, x):
    f, jf, jr = derivative_fns
    x = np.array(x)
    a, b = np.asarray(jf(x)), np.asarray(jr(x))
    assert np.all(np.isfinite(a)) and np.all(np.isfinite(b))
    np.testing.assert_allclose(a, b, rtol=1e-10, atol=1e-14)
    steps = np.array([1.0, 1.0, 1.0, 1e-3, 1e-3, 1e-3])  # [m], [m/s]
    cd = np.stack([(np.asarray(f(x + h * e)) - np.asarray(f(x - h * e))) / (2 * h)
                   for h, e in zip(steps, np.eye(6))], axis=1)
    scale = np.max(np.abs(a), axis=1, keepdims=True)
    assert np.max(np.abs(a - cd) / scale) < 1e-6


def test_stumpff_functions_series_and_closed_forms():
    z = np.array([-30.0, -1.0 - 1e-12, -1.0 + 1e-12, -0.3, 0.0, 1e-8, 0.5, 1.0 - 1e-12,
                  1.0 + 1e-12, 10.0, 4 * math.pi**2])
    c, s = (np.asarray(x) for x in stumpff_cs(jnp.asarray(z)))
    for zi, ci, si in zip(z, c, s):
        if zi > 0:
            q = math.sqrt(zi)
            ce, se = (1 - math.cos(q)) / zi, (q - math.sin(q)) / q**3
        elif zi < 0:
            q = math.sqrt(-zi)
            ce, se = (math.cosh(q) - 1) / -zi, (math.sinh(q) - q) / q**3
        if abs(zi) < 1e-3:  # the closed forms lose digits near 0: the Taylor polynomials
            ce, se = 0.5 - zi / 24 + zi**2 / 720, 1 / 6 - zi / 120 + zi**2 / 5040
        assert ci == pytest.approx(ce, rel=1e-13, abs=1e-16)
        assert si == pytest.approx(se, rel=1e-13)


def test_drag_free_flight_lands_at_the_iip_of_its_burnout_state(iip_jit):
    """End to end: the seed vehicle flown without drag (and with less fuel, so that it comes
    down) by the simulator's own integrator lands where the vacuum IIP of its burnout state
    says; the tolerance is the integrator's landing accuracy goal, not the IIP's."""
    import rocketjax as rj
    from rocketjax.core.common import surface_distance_km
    from rocketjax.solver.flight import as_params, fly_jit

    scn = rj.default_scenario()
    p = scn.params()._replace(cd=0.0, fuel_mass_kg=2500.0)
    out = fly_jit(as_params(p), scn.solver)
    assert rj.status_name(out.status) == "landed"
    res = iip_jit(out.r_eci_burnout_m, out.v_eci_burnout_mps, out.burnout_time_s, p.gmst0_deg)
    assert int(res.status) == IIP_IMPACT
    miss_m = 1e3 * surface_distance_km(float(res.lat_deg), float(res.lon_deg),
                                       float(out.landing_lat_deg), float(out.landing_lon_deg))
    assert miss_m < 1.0
    assert abs(float(res.impact_time_s) - float(out.flight_time_s)) < 1e-3
