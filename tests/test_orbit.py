"""Tests of rocketjax.orbit: Curtis Example 4.3, round trips over an edge-case grid, degenerate
orbits, and gradients."""

import itertools

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from rocketjax.core.constants import MU_EARTH_M3_S2
from rocketjax.model.orbit import KeplerElements, kepler_elements, kepler_elements_history

MU = MU_EARTH_M3_S2
TWO_PI = 2.0 * np.pi


def _r1(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, s], [0.0, -s, c]])


def _r3(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]])


def state_from_elements(h, e, raan, inc, argp, nu, mu=MU):
    """Test-side inverse (Curtis Algorithm 4.5): perifocal state rotated to ECI, in NumPy."""
    r_pf = h**2 / mu / (1.0 + e * np.cos(nu)) * np.array([np.cos(nu), np.sin(nu), 0.0])
    v_pf = mu / h * np.array([-np.sin(nu), e + np.cos(nu), 0.0])
    q_pf_to_eci = (_r3(argp) @ _r1(inc) @ _r3(raan)).T
    return q_pf_to_eci @ r_pf, q_pf_to_eci @ v_pf


def _angle_diff(a, b):
    """Signed difference a - b wrapped to (-pi, pi]."""
    return (np.asarray(a) - np.asarray(b) + np.pi) % TWO_PI - np.pi


RP_M = 7.0e6  # perigee radius of every grid orbit
ECCS = (0.0, 0.001, 0.3, 0.9)
INCS = (0.0, 0.1, np.pi / 2, np.deg2rad(179.0))
QUADRANT_ANGLES = (0.3, 2.0, 3.5, 5.5)  # one angle in each quadrant [rad]


def _grid():
    rows = list(itertools.product(ECCS, INCS, QUADRANT_ANGLES, QUADRANT_ANGLES, QUADRANT_ANGLES))
    el = np.array(rows)  # columns e, inc, raan, argp, nu
    h = np.sqrt(MU * RP_M * (1.0 + el[:, 0]))
    states = [state_from_elements(hk, *row[:2], *row[2:]) for hk, row in
              zip(h, el[:, [0, 2, 1, 3, 4]])]
    r = np.array([s[0] for s in states])
    v = np.array([s[1] for s in states])
    return h, el, r, v


def test_curtis_example_4_3():
    km = 1.0e3
    r = np.array([-6045.0, -3490.0, 2500.0]) * km
    v = np.array([-3.457, 6.618, 2.533]) * km
    el = kepler_elements(r, v, 398600.0e9)
    assert el.h_m2ps / 1e6 == pytest.approx(58310.0, rel=1e-4)
    assert el.e == pytest.approx(0.1712, abs=1e-4)
    assert np.rad2deg(el.raan_rad) == pytest.approx(255.3, abs=0.05)
    assert np.rad2deg(el.inc_rad) == pytest.approx(153.2, abs=0.05)
    assert np.rad2deg(el.argp_rad) == pytest.approx(20.07, abs=0.01)
    assert np.rad2deg(el.true_anomaly_rad) == pytest.approx(28.45, abs=0.01)
    assert el.a_m / km == pytest.approx(8788.0, abs=1.0)
    assert el.period_s == pytest.approx(2 * np.pi * np.sqrt(el.a_m**3 / 398600.0e9), rel=1e-12)
    assert el.period_s / 3600.0 == pytest.approx(2.278, abs=1e-3)  # Curtis: T = 2.278 h


def test_round_trip_edge_case_grid():
    h, el, r, v = _grid()
    out = kepler_elements_history(jnp.asarray(r), jnp.asarray(v))
    out = KeplerElements(*(np.asarray(x) for x in out))
    e, inc, raan, argp, nu = el.T

    for name, x in out._asdict().items():
        assert np.all(np.isfinite(x) | (name == "period_s")), name
        assert not np.any(np.isnan(x)), name
    for x in (out.raan_rad, out.argp_rad, out.true_anomaly_rad):
        assert np.all((x >= 0.0) & (x < TWO_PI))
    assert np.all((out.inc_rad >= 0.0) & (out.inc_rad <= np.pi))

    np.testing.assert_allclose(out.h_m2ps, h, rtol=1e-12)
    np.testing.assert_allclose(out.e, e, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(out.inc_rad, inc, rtol=0, atol=1e-12)
    a = RP_M / (1.0 - e)
    np.testing.assert_allclose(out.a_m, a, rtol=1e-9)
    np.testing.assert_allclose(out.period_s, TWO_PI * np.sqrt(a**3 / MU), rtol=1e-9)

    circular = e == 0.0
    equatorial = inc == 0.0
    tol = 1e-8  # [rad]; the e = 0.001 orbits lose about 3 digits in argp and nu

    # Generic orbits: every element recovered.
    g = ~circular & ~equatorial
    assert np.all(np.abs(_angle_diff(out.raan_rad[g], raan[g])) < tol)
    assert np.all(np.abs(_angle_diff(out.argp_rad[g], argp[g])) < tol)
    assert np.all(np.abs(_angle_diff(out.true_anomaly_rad[g], nu[g])) < tol)

    # Equatorial, eccentric: raan = 0, argp = longitude of periapsis.
    g = ~circular & equatorial
    assert np.all(out.raan_rad[g] == 0.0)
    assert np.all(np.abs(_angle_diff(out.argp_rad[g], raan[g] + argp[g])) < tol)
    assert np.all(np.abs(_angle_diff(out.true_anomaly_rad[g], nu[g])) < tol)

    # Circular, inclined: argp = 0, true anomaly = argument of latitude.
    g = circular & ~equatorial
    assert np.all(out.e[g] < 1e-10)
    assert np.all(np.abs(_angle_diff(out.raan_rad[g], raan[g])) < tol)
    assert np.all(out.argp_rad[g] == 0.0)
    assert np.all(np.abs(_angle_diff(out.true_anomaly_rad[g], argp[g] + nu[g])) < tol)

    # Circular equatorial: raan = argp = 0, true anomaly = true longitude.
    g = circular & equatorial
    assert np.all(out.raan_rad[g] == 0.0) and np.all(out.argp_rad[g] == 0.0)
    assert np.all(np.abs(_angle_diff(out.true_anomaly_rad[g], raan[g] + argp[g] + nu[g])) < tol)


@pytest.mark.parametrize("inc", [0.0, np.pi])
@pytest.mark.parametrize("e", [0.0, 0.2])
def test_exactly_equatorial_and_zero_angles(e, inc):
    """Zero angles land on 0, never 2 pi; retrograde equatorial measures argp in the orbit plane."""
    h = np.sqrt(MU * RP_M * (1.0 + e))
    r, v = state_from_elements(h, e, 0.0, inc, 0.0, 0.0)
    el = kepler_elements(r, v)
    assert el.inc_rad == pytest.approx(inc, abs=1e-15)
    assert el.raan_rad == 0.0
    for x in (el.argp_rad, el.true_anomaly_rad):
        assert 0.0 <= x < TWO_PI
        assert abs(_angle_diff(x, 0.0)) < 1e-12
    # Retrograde equatorial with raan, argp: equivalent argp is argp - raan (orbit-plane sense).
    r, v = state_from_elements(h, e, 1.0, inc, 0.5, 2.0)
    el = kepler_elements(r, v)
    lon = 0.5 + 1.0 if inc == 0.0 else 0.5 - 1.0
    if e > 0:
        assert abs(_angle_diff(el.argp_rad, lon)) < 1e-10
        assert abs(_angle_diff(el.true_anomaly_rad, 2.0)) < 1e-10
    else:
        assert el.argp_rad == 0.0
        assert abs(_angle_diff(el.true_anomaly_rad, lon + 2.0)) < 1e-10


@pytest.mark.parametrize("e", [1.0 + 1e-9, 1.5, 3.0])
def test_hyperbolic(e):
    h = np.sqrt(MU * RP_M * (1.0 + e))
    r, v = state_from_elements(h, e, 0.4, 0.7, 1.1, 0.5)
    el = kepler_elements(r, v)
    assert el.e == pytest.approx(e, rel=1e-9)
    assert el.a_m < 0.0
    assert el.a_m == pytest.approx(h**2 / MU / (1.0 - e**2), rel=1e-6)
    assert el.period_s == np.inf
    assert abs(_angle_diff(el.argp_rad, 1.1)) < 1e-9
    assert abs(_angle_diff(el.true_anomaly_rad, 0.5)) < 1e-9


def test_degenerate_states_are_finite():
    """Parabolic (a = inf), rectilinear (h = 0) and resting states give no NaN."""
    r = np.array([7.0e6, 0.0, 0.0])
    v_esc = np.sqrt(2 * MU / 7.0e6)
    cases = {
        "parabolic": (r, np.array([0.0, 0.0, v_esc])),
        "radial": (r, np.array([1.0e3, 0.0, 0.0])),
        "rest": (r, np.zeros(3)),
    }
    for name, (rr, vv) in cases.items():
        el = kepler_elements(rr, vv)
        vals = np.array(el)
        assert not np.any(np.isnan(vals)), name
        jac = jax.jacfwd(lambda x, y: jnp.stack(kepler_elements(x, y)[:-2]), argnums=(0, 1))(
            jnp.asarray(rr), jnp.asarray(vv))
        assert all(np.all(np.isfinite(j)) for j in jac), name
    el = kepler_elements(*cases["radial"])
    assert el.h_m2ps == 0.0 and el.e == pytest.approx(1.0)
    assert el.period_s == pytest.approx(2 * np.pi * np.sqrt(el.a_m**3 / MU))
    assert kepler_elements(*cases["parabolic"]).period_s == np.inf


def _elements_vector(x):
    """Elements without period as one (7,) vector, from a (6,) state."""
    return jnp.stack(kepler_elements(x[:3], x[3:])[:-1])


def test_gradient_matches_central_differences():
    km = 1.0e3
    x0 = np.concatenate([np.array([-6045.0, -3490.0, 2500.0]) * km,
                         np.array([-3.457, 6.618, 2.533]) * km])
    jac = np.asarray(jax.jacrev(_elements_vector)(jnp.asarray(x0)))
    jac_fwd = np.asarray(jax.jacfwd(_elements_vector)(jnp.asarray(x0)))
    np.testing.assert_allclose(jac, jac_fwd, rtol=1e-10, atol=1e-14)
    scale = np.abs(x0) * 1e-6
    fd = np.empty_like(jac)
    for k in range(6):
        dx = np.zeros(6)
        dx[k] = scale[k]
        fd[:, k] = (np.asarray(_elements_vector(x0 + dx)) - np.asarray(_elements_vector(x0 - dx))) \
            / (2 * scale[k])
    np.testing.assert_allclose(jac, fd, rtol=1e-5, atol=1e-12 * np.abs(jac).max())


def test_gradients_finite_over_grid_through_vmap():
    """jit(vmap(jacfwd)) over the edge-case grid, degenerate orbits included: no NaN or inf."""
    _, _, r, v = _grid()
    x = jnp.asarray(np.concatenate([r, v], axis=1))
    jac = jax.jit(jax.vmap(jax.jacfwd(_elements_vector)))(x)
    assert jac.shape == (x.shape[0], 7, 6)
    assert np.all(np.isfinite(np.asarray(jac)))
    grad_period = jax.vmap(jax.grad(lambda s: kepler_elements(s[:3], s[3:]).period_s))(x)
    assert np.all(np.isfinite(np.asarray(grad_period)))
