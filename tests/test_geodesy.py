"""WGS 84 building blocks: the JAX geodesy against known values, the independent reference
(reference_earth), finite differences and geographiclib."""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from geographiclib.geodesic import Geodesic

from rocketjax.analysis import geodesy_host as H
from rocketjax.core.constants import WGS84_A_M, WGS84_B_M, WGS84_E2, WGS84_GM_M3_S2, WGS84_J2
from rocketjax.model import geodesy as G
from rocketjax.reference import earth as R

WGS84 = Geodesic.WGS84
UM = 1e-6  # [m]

# Compiled once for the module.
to_ecef = jax.jit(jax.vmap(G.geodetic_to_ecef))
to_geodetic = jax.jit(jax.vmap(G.ecef_to_geodetic))
height = jax.jit(jax.vmap(G.geodetic_height_m))
height_derivs = jax.jit(jax.vmap(G.height_derivatives))
enu_at = jax.jit(jax.vmap(G.enu_matrix))
enu_latlon = jax.jit(jax.vmap(G.enu_to_ecef_matrix))
gravity = jax.jit(jax.vmap(G.gravity_j2))
inverse_full = jax.jit(jax.vmap(G.geodesic_inverse_full))


def _stack_inverse(x):
    return jnp.stack(G.geodesic_inverse(x[0], x[1], x[2], x[3]))


# forward- and reverse-mode Jacobians in one compilation (they share the primal solution)
inverse_jacs = jax.jit(jax.vmap(lambda x: (jax.jacfwd(_stack_inverse)(x),
                                           jax.jacrev(_stack_inverse)(x))))

# Edge points: both poles, the equator on both axes, next to the axis, and a generic one.
B = WGS84_B_M
EDGE_POINTS = np.array([[0.0, 0.0, B], [0.0, 0.0, -B - 1e3], [WGS84_A_M, 0.0, 0.0],
                        [0.0, -WGS84_A_M - 5e4, 0.0], [1e-7, 0.0, B + 1e5],
                        [3.1e6, -4.2e6, 3.3e6], [-7.0e6, 1.0e6, -2.0e6],
                        [1.0, 0.5, B + 10.0], [WGS84_A_M + 100.0, 0.0, 1.0],
                        [0.0, 2e-3, -WGS84_A_M], [1e7, -3e7, 5e7]])


# ---------------------------------------------------------------------------------------------
# Geodetic conversion
# ---------------------------------------------------------------------------------------------


def _grid():
    lat = np.concatenate([np.linspace(-math.pi / 2, math.pi / 2, 361),
                          [math.pi / 2 - 1e-12, -math.pi / 2 + 1e-12, 1e-13, -1e-13]])
    lon = np.radians([0.0, 45.0, 90.0, 135.0, 180.0, -135.0, -90.0, -45.0, -180.0, 17.3])
    h = np.array([-3e6, -1e3, 0.0, 1.0, 1e3, 1e4, 1e5, 1e6, 1e7, 1e8])
    la, lo, hh = (v.ravel() for v in np.meshgrid(lat, lon, h, indexing="ij"))
    return la, lo, hh


def test_geodetic_round_trip_edge_grid():
    """geodetic -> ECEF -> geodetic over poles, equator, every quadrant, -3,000 km to 1e8 m:
    micrometres (Vermeille's closed form and the Bowring height)."""
    la, lo, hh = _grid()
    r = to_ecef(la, lo, hh)
    lat, lon, h = to_geodetic(r)
    n_h = np.asarray(WGS84_A_M / np.sqrt(1 - WGS84_E2 * np.sin(la) ** 2) + hh)
    assert np.max(np.abs(h - hh)) < UM
    assert np.max(np.abs(lat - la) * n_h) < UM
    dlon = np.abs((lon - lo + math.pi) % (2 * math.pi) - math.pi)
    assert np.max(dlon * np.cos(la) * n_h) < UM
    assert np.max(np.abs(to_ecef(lat, lon, h) - r)) < UM
    assert np.max(np.abs(height(r) - hh)) < UM


def test_geodetic_known_points():
    """Published coordinates (EPSG Guidance Note 7-2, geographic/geocentric example, WGS 84) and
    exact points on the axes."""
    lat = math.radians(53 + 48 / 60 + 33.82 / 3600)
    lon = math.radians(2 + 7 / 60 + 46.38 / 3600)
    xyz = np.array([3771793.97, 140253.34, 5124304.35])  # published to the centimetre
    assert np.max(np.abs(G.geodetic_to_ecef(lat, lon, 73.0) - xyz)) < 0.006
    la, lo, h = G.ecef_to_geodetic(jnp.asarray(xyz))
    assert abs(float(la) - lat) * 6.4e6 < 0.01 and abs(float(lo) - lon) * 3.8e6 < 0.01
    assert abs(float(h) - 73.0) < 0.01
    for p, want in [((WGS84_A_M, 0.0, 0.0), (0.0, 0.0, 0.0)),
                    ((0.0, -WGS84_A_M - 10.0, 0.0), (0.0, -math.pi / 2, 10.0)),
                    ((0.0, 0.0, B + 1e3), (math.pi / 2, 0.0, 1e3)),
                    ((0.0, 0.0, -B + 1e3), (-math.pi / 2, 0.0, -1e3))]:
        got = np.array([float(v) for v in G.ecef_to_geodetic(jnp.asarray(p))])
        assert np.allclose(got[:2], want[:2], rtol=0, atol=1e-15) and abs(got[2] - want[2]) < 1e-8
        assert abs(float(G.geodetic_height_m(jnp.asarray(p))) - want[2]) < 1e-8


def test_geodetic_against_reference():
    """The JAX conversions against the reference's Newton solution on random points from 60 km to
    1e8 m from the centre (Vermeille) and above 6,300 km (Bowring height)."""
    rng = np.random.default_rng(11)
    u = rng.normal(size=(1500, 3))
    u /= np.linalg.norm(u, axis=1)[:, None]
    rad = np.concatenate([10 ** rng.uniform(np.log10(6e4), 8, 500),
                          rng.uniform(B - 2e3, WGS84_A_M + 5e4, 1000)])
    x = u * rad[:, None]
    ref = np.array([R.ecef_to_geodetic(*p) for p in x])
    lat, lon, h = to_geodetic(x)
    assert np.max(np.abs(h - ref[:, 2])) < UM
    assert np.max(np.abs(lat - ref[:, 0]) * rad) < UM
    assert np.max(np.abs(lon - ref[:, 1]) * rad) < UM
    far = rad > 6.3e6
    assert np.max(np.abs(height(x) - ref[:, 2])[far]) < UM
    fwd = np.array([R.geodetic_to_ecef(*p) for p in ref])
    assert np.max(np.abs(to_ecef(*ref.T) - fwd)) < UM
    assert np.max(np.abs(fwd - x)) < UM


@jax.jit
def _edge_jacobians(pts, v, a):
    return [jax.vmap(jax.jacfwd(lambda r: jnp.stack(G.ecef_to_geodetic(r))))(pts),
            jax.vmap(jax.jacrev(lambda r: jnp.stack(G.ecef_to_geodetic(r))))(pts),
            jax.vmap(jax.jacfwd(lambda r: jnp.stack(tuple(G.vertical(r, 1)))))(pts),
            jax.vmap(jax.jacfwd(lambda r: jnp.stack(tuple(G.vertical(r, 2)))))(pts),
            jax.vmap(jax.jacfwd(lambda r, v, a: jnp.stack(G.height_derivatives(r, v, a)),
                                argnums=(0, 1, 2)))(pts, v, a),
            jax.vmap(jax.jacfwd(G.enu_matrix))(pts),
            jax.vmap(jax.jacfwd(G.gravity_j2))(pts),
            jax.vmap(jax.grad(G.geodetic_height_m))(pts),
            jax.vmap(G.up_vector)(pts),
            jax.vmap(jax.jacfwd(G.geodetic_to_ecef, argnums=(0, 1, 2)))(
                jnp.array([math.pi / 2, -math.pi / 2, 0.0]), jnp.array([0.0, 1.0, -3.0]),
                jnp.array([0.0, 10.0, 1e5]))]


def test_conversion_derivatives_finite_at_poles_and_equator():
    """Every in-kernel function has finite derivatives at the poles, the equator and near the
    axis; the height's gradient is the unit normal there."""
    n = len(EDGE_POINTS)
    out = _edge_jacobians(jnp.asarray(EDGE_POINTS),
                          jnp.tile(jnp.array([100.0, -200.0, 30.0]), (n, 1)),
                          jnp.tile(jnp.array([1.0, 2.0, -9.8]), (n, 1)))
    assert all(bool(jnp.all(jnp.isfinite(j))) for j in jax.tree.leaves(out))
    grad_h, up = np.asarray(out[-3]), np.asarray(out[-2])
    assert np.max(np.abs(grad_h - up)) < 1e-12
    assert np.allclose(grad_h[0], [0, 0, 1], atol=1e-15)
    assert np.allclose(grad_h[1], [0, 0, -1], atol=1e-15)
    # Off the axis the Jacobian of (lat, lon, h) is (north / (M + h), east / rho, up), with
    # rho = (N + h) cos lat, in forward and reverse mode alike.
    lat, _, h = (np.asarray(q) for q in to_geodetic(EDGE_POINTS))
    m_h = WGS84_A_M * (1 - WGS84_E2) / (1 - WGS84_E2 * np.sin(lat) ** 2) ** 1.5 + h
    rho = np.hypot(EDGE_POINTS[:, 0], EDGE_POINTS[:, 1])
    enu = np.asarray(enu_at(EDGE_POINTS))
    off = rho > 0
    want = np.stack([enu[off, :, 1] / m_h[off, None], enu[off, :, 0] / rho[off, None],
                     enu[off, :, 2]], 1)
    for jac in out[:2]:
        err = np.abs(np.asarray(jac)[off] - want) / np.linalg.norm(want, axis=2)[:, :, None]
        assert np.max(err) < 1e-12


# ---------------------------------------------------------------------------------------------
# Height derivatives along a trajectory
# ---------------------------------------------------------------------------------------------


def test_height_derivatives_against_finite_differences():
    """h' and h'' of ``height_derivatives`` against central differences of the height along
    r(t) = r0 + v t + a t^2 / 2 (random states, and crossings of the pole and the equator)."""
    rng = np.random.default_rng(12)
    n = 200
    u = rng.normal(size=(n, 3))
    u /= np.linalg.norm(u, axis=1)[:, None]
    r0 = u * rng.uniform(B - 500.0, 2e7, n)[:, None]
    v = rng.normal(size=(n, 3)) * rng.uniform(10.0, 8000.0, n)[:, None]
    acc = rng.normal(size=(n, 3)) * 20.0
    r0[:3] = [[0.0, 0.0, B + 1e4], [0.0, 0.0, -B - 30.0], [WGS84_A_M + 2e3, 0.0, 0.0]]
    v[:3] = [[7000.0, 1000.0, 50.0], [-300.0, 200.0, -10.0], [0.0, 500.0, 6000.0]]
    h0, hd, hdd = (np.asarray(q) for q in height_derivs(r0, v, acc))
    dt = 0.05
    hs = [np.asarray(height(r0 + v * t + 0.5 * acc * t * t)) for t in (-2 * dt, -dt, dt, 2 * dt)]
    fd1 = (hs[0] - 8 * hs[1] + 8 * hs[2] - hs[3]) / (12 * dt)
    fd2 = (-hs[0] + 16 * hs[1] - 30 * h0 + 16 * hs[2] - hs[3]) / (12 * dt * dt)
    assert np.max(np.abs(h0 - np.asarray(height(r0)))) < 1e-7  # 2 Bowring steps against 1
    assert np.max(np.abs(hd - fd1)) < 1e-6
    assert np.max(np.abs(hdd - fd2)) < 1e-4
    assert np.allclose(np.asarray(jax.vmap(G.height_rate_mps)(r0, v)), hd, rtol=0, atol=1e-9)


# ---------------------------------------------------------------------------------------------
# Local geodetic frame
# ---------------------------------------------------------------------------------------------


def test_enu_frame():
    """``enu_matrix`` (no trigonometry) equals ``enu_to_ecef_matrix`` at the point's geodetic
    latitude and longitude and the reference's frame; orthonormal and right-handed; the poles
    take longitude 0's east; it rotates with the position about z (ECI use)."""
    rng = np.random.default_rng(13)
    u = rng.normal(size=(300, 3))
    u /= np.linalg.norm(u, axis=1)[:, None]
    x = np.concatenate([u * rng.uniform(B - 1e3, 1e8, 300)[:, None], EDGE_POINTS])
    m = np.asarray(enu_at(x))
    lat, lon, _ = to_geodetic(x)
    assert np.max(np.abs(m - np.asarray(enu_latlon(lat, lon)))) < 1e-14
    ref = np.array([np.array(R.enu_basis_at(*p)).T for p in x])
    assert np.max(np.abs(m - ref)) < 1e-14
    assert np.max(np.abs(np.einsum("nji,njk->nik", m, m) - np.eye(3))) < 1e-14
    assert np.allclose(np.linalg.det(m), 1.0, atol=1e-14)
    assert np.allclose(m[300], [[0, -1, 0], [1, 0, 0], [0, 0, 1]], atol=1e-15)  # north pole
    assert np.allclose(m[301], [[0, 1, 0], [1, 0, 0], [0, 0, -1]], atol=1e-15)  # south pole
    w = np.asarray(jax.vmap(G.horizontal_vector)(jnp.asarray(x), jnp.full(len(x), 3.0),
                                                 jnp.full(len(x), -2.0)))
    # one Bowring step (the default for winds): within the normal's 1e-8 rad (1e-11 rad low down)
    dw = np.max(np.abs(w - m[:, :, :2] @ np.array([3.0, -2.0])), axis=1)
    assert np.max(dw) < 3.6 * 1e-8
    h = np.asarray(to_geodetic(x)[2])
    low = (h > -1e3) & (h < 1e5)
    assert np.max(dw[low]) < 3.6 * 1.4e-11
    th = 0.7
    rz = np.array([[math.cos(th), -math.sin(th), 0], [math.sin(th), math.cos(th), 0], [0, 0, 1]])
    m_rot = np.asarray(enu_at(x[:300] @ rz.T))
    assert np.max(np.abs(m_rot - rz @ m[:300])) < 1e-14


# ---------------------------------------------------------------------------------------------
# Gravity
# ---------------------------------------------------------------------------------------------


def test_gravity_equator_and_pole():
    """|g| on the ellipsoid at the equator (about 9.8142 m/s^2) and the poles (about 9.8321),
    without rotation, and the closed forms GM/a^2 (1 + 3/2 J2), GM/b^2 (1 - 3 J2 a^2/b^2)."""
    g_eq = np.linalg.norm(G.gravity_j2(jnp.array([WGS84_A_M, 0.0, 0.0])))
    g_po = np.linalg.norm(G.gravity_j2(jnp.array([0.0, 0.0, -B])))
    assert abs(g_eq - 9.8142) < 5e-5 and abs(g_po - 9.8321) < 5e-5
    mu = WGS84_GM_M3_S2
    assert abs(g_eq - mu / WGS84_A_M ** 2 * (1 + 1.5 * WGS84_J2)) < 1e-14
    assert abs(g_po - mu / B ** 2 * (1 - 3 * WGS84_J2 * (WGS84_A_M / B) ** 2)) < 1e-14
    g = np.asarray(G.gravity_j2(jnp.array([0.0, WGS84_A_M, 0.0])))
    assert g[0] == 0.0 and g[2] == 0.0 and g[1] < 0


def test_gravity_against_reference_and_potential():
    """Random points from 6,000 km to 1e8 m: the reference's spherical-component gravity to
    1e-12 relative, and g = grad V of ``potential_j2``."""
    rng = np.random.default_rng(14)
    u = rng.normal(size=(1000, 3))
    u /= np.linalg.norm(u, axis=1)[:, None]
    x = np.concatenate([u * (10 ** rng.uniform(np.log10(6e6), 8, 1000))[:, None], EDGE_POINTS])
    g = np.asarray(gravity(x))
    ref = np.array([R.gravity_j2(*p) for p in x])
    rel = np.linalg.norm(g - ref, axis=1) / np.linalg.norm(ref, axis=1)
    assert np.max(rel) < 1e-12
    grad_v = np.asarray(jax.vmap(jax.grad(G.potential_j2))(jnp.asarray(x)))
    assert np.max(np.linalg.norm(grad_v - g, axis=1) / np.linalg.norm(g, axis=1)) < 1e-13
    # J2 pulls toward the equatorial plane off the equator and the poles
    r = np.linalg.norm(x, axis=1)
    pm = -WGS84_GM_M3_S2 * x / r[:, None] ** 3
    sin_psi = x[:, 2] / r
    band = np.abs(sin_psi) < 0.5
    assert np.all(np.sign((g - pm)[band, 2]) == -np.sign(x[band, 2]))


# ---------------------------------------------------------------------------------------------
# Geodesics
# ---------------------------------------------------------------------------------------------

# GeographicLib's own hard cases (its test suite's GeodSolve inputs) plus degenerate ones [deg].
SPECIAL_PAIRS = [
    (88.202499451857, 0, -88.202499451857, 179.981022032992859592),
    (89.262080389218, 0, -89.262080389218, 179.992207982775375662),
    (89.333123580033, 0, -89.333123580032997687, 179.99295812360148422),
    (56.320923501171, 0, -56.320923501171, 179.664747671772880215),
    (52.784459512564, 0, -52.784459512563990912, 179.634407464943777557),
    (48.522876735459, 0, -48.52287673545898293, 179.599720456223079643),
    (36.493349428792, 0, 36.49334942879201, 0.0000008),
    (0.07476, 0, -0.07476, 180), (0.1, 0, -0.1, 180), (0, 0, 0, 179), (0, 0, 0, 179.5),
    (0, 0, 0, 180), (0, 0, 1, 180), (0, 0, 0, 90), (0, 0, 1e-6, 1e-6), (20.001, 0, 20.001, 0),
    (90, 0, 90, 180), (5, 1e-14, 10, 180), (27.2, 0, -27.1, 179.5), (45, 0, -45, 179.572719),
    (37.757540000000006, -122.47018, 37.75754, -122.470177),
    (-(41 + 19 / 60), 174 + 49 / 60, 40 + 58 / 60, -(5 + 30 / 60)),
    (90, 0, -90, 0), (-90, 10, 90, -30), (0, 0, 0, 0), (-90, 0, -90, 0), (10, 20, -10, -160),
    (0, 0, 0, -180), (30, 0, 30, 180), (90, 0, 0, 0), (0, 10, -90, 0), (-45, 30, 45, -150),
    # over the pole with lon2 - lon1 = 180 to rounding: Newton always overshoots, bisection only
    (-86.36359520092672, -179.10399665133858, -86.04454657791817, 0.8960033486614235),
]


def _pairs(n, seed):
    """Random pairs [deg]: uniform, nearly antipodal (offsets 1e-12 to 3 deg), nearly
    meridional, near the equator, near the poles, coincident, plus SPECIAL_PAIRS."""
    rng = np.random.default_rng(seed)
    lat1, lon1 = rng.uniform(-90, 90, n), rng.uniform(-180, 180, n)
    lat2, lon2 = rng.uniform(-90, 90, n), rng.uniform(-180, 180, n)
    k = n // 6
    off = 10 ** rng.uniform(-12, 0.5, (2, k)) * rng.choice([-1, 0, 1], (2, k))
    s = slice(0, k)
    lat2[s], lon2[s] = -lat1[s] + off[0], lon1[s] + 180 + off[1]  # nearly antipodal
    s = slice(k, 2 * k)
    lon2[s] = lon1[s] + rng.choice([0.0, 180.0], k) + off[0] * 1e-3  # nearly meridional
    s = slice(2 * k, 3 * k)
    lat1[s], lat2[s] = off[0] * 1e-2, off[1] * 1e-2  # near the equator, any longitude
    s = slice(3 * k, 4 * k)
    lat1[s] = np.copysign(90 - np.abs(off[0]), rng.normal(size=k))  # near a pole
    s = slice(4 * k, 4 * k + 20)
    lat2[s], lon2[s] = lat1[s], lon1[s]  # coincident
    s = slice(4 * k + 20, 5 * k)  # near one pole, nearly opposite meridians (over the pole)
    lat1[s] = rng.uniform(60, 90, k - 20) * rng.choice([-1, 1], k - 20)
    lat2[s] = np.sign(lat1[s]) * rng.uniform(60, 90, k - 20)
    lon2[s] = lon1[s] + 180 + 10 ** rng.uniform(-15, 0, k - 20) * rng.choice([-1, 1], k - 20)
    pairs = np.stack([lat1, lon1, np.clip(lat2, -90, 90), (lon2 + 180) % 360 - 180], 1)
    pairs = np.concatenate([pairs, np.array(SPECIAL_PAIRS, float)])
    return np.radians(pairs)


@pytest.fixture(scope="module")
def geodesic_cases():
    """(pairs [rad], the JAX solution, geographiclib's s12, azi1, azi2 [deg], m12)."""
    x = _pairs(3000, 21)
    d = np.degrees(x)  # the same degrees as the JAX port sees (it multiplies by 180 / pi)
    ref = np.array([[g["s12"], g["azi1"], g["azi2"], g["m12"]] for g in
                    (WGS84.Inverse(*p, WGS84.STANDARD | WGS84.REDUCEDLENGTH) for p in d)])
    sol = jax.device_get(inverse_full(*(jnp.asarray(x[:, i]) for i in range(4))))
    return x, sol, ref


def test_geodesic_inverse_matches_geographiclib(geodesic_cases):
    """Distance within 1 mm (in fact within rounding) of geographiclib on every pair, nearly
    antipodal, meridional, equatorial, polar and coincident ones included; azimuths within
    rounding as their conditioning allows. The fixed iteration count meets GeographicLib's own
    convergence test on all but the bisection-only case (over the pole, longitudes 180 deg apart
    to rounding), whose distance error is second order in its azimuth error."""
    _, sol, ref = geodesic_cases
    ds = np.abs(sol.s12_m - ref[:, 0])
    conv = sol.converged
    assert np.max(ds) < 1e-3
    assert np.max(ds[conv]) < 1e-7  # what the port reaches: GeographicLib's own rounding level
    assert np.max(ds) < 1e-5
    assert np.sum(~conv) <= 1 and not conv[-1]  # SPECIAL_PAIRS[-1] needs 53 iterations
    assert np.max(np.abs(sol.m12_m - ref[:, 3])[conv]) < 1e-6
    for k, (s, c) in enumerate([(sol.salp1, sol.calp1), (sol.salp2, sol.calp2)]):
        d = np.abs((np.degrees(np.arctan2(s, c)) - ref[:, 1 + k] + 180) % 360 - 180)
        # an azimuth error moves the far end sideways by about m12 * d: sub-micrometre
        ok = (np.radians(d) * np.abs(ref[:, 3]) < UM) | (ref[:, 0] < 1.0)
        assert np.all(ok[conv])
        long_lines = (np.abs(ref[:, 3]) > 1e5) & conv
        assert np.max(d[long_lines]) < 1e-9


def test_geodesic_inverse_gradients(geodesic_cases):
    """Forward and reverse derivatives (custom JVP: first variations) agree with each other and
    with central differences on non-degenerate pairs, and are finite on degenerate ones; under
    jit and vmap."""
    x, sol, ref = geodesic_cases
    h = 1e-6
    fd = np.zeros((len(x), 3, 4))
    for k in range(4):  # central differences of the JAX solution, at the fixture's batch shape
        e = np.zeros(4)
        e[k] = h
        sp = inverse_full(*(jnp.asarray((x + e)[:, i]) for i in range(4)))
        sm = inverse_full(*(jnp.asarray((x - e)[:, i]) for i in range(4)))
        fd[:, 0, k] = (sp.s12_m - sm.s12_m) / (2 * h)
        for row, (a, b) in ((1, ("salp1", "calp1")), (2, ("salp2", "calp2"))):
            dz = np.arctan2(getattr(sp, a), getattr(sp, b)) - np.arctan2(getattr(sm, a),
                                                                         getattr(sm, b))
            fd[:, row, k] = ((dz + np.pi) % (2 * np.pi) - np.pi) / (2 * h)
    good = np.flatnonzero((np.abs(ref[:, 3]) > 1e5) & (ref[:, 0] > 1e5) & sol.converged)[:250]
    special = np.arange(len(x) - len(SPECIAL_PAIRS), len(x))  # degenerate ones among them
    idx = np.concatenate([good, special])
    jf, jr = (np.asarray(j) for j in inverse_jacs(x[idx]))
    assert np.all(np.isfinite(jf)) and np.all(np.isfinite(jr))
    assert np.max(np.abs(jf - jr)) < 1e-9 * np.max(np.abs(jf))
    jf, fd = jf[:len(good)], fd[good]
    assert np.max(np.abs(jf[:, 0] - fd[:, 0])) < 1e-6 * WGS84_A_M  # [m/rad]
    assert np.max(np.abs(jf[:, 1:] - fd[:, 1:]) / (np.abs(fd[:, 1:]) + 1.0)) < 1e-5


def test_reference_geodesic_is_geographiclib():
    """The reference path's range is geographiclib's, in radians at its edges."""
    s, a1, a2 = R.geodesic_inverse(0.3, 1.0, -0.2, 2.5)
    g = WGS84.Inverse(math.degrees(0.3), math.degrees(1.0), math.degrees(-0.2), math.degrees(2.5))
    assert s == g["s12"] and a1 == math.radians(g["azi1"]) and a2 == math.radians(g["azi2"])
    assert R.geodesic_range_m(0.3, 1.0, -0.2, 2.5) == s


# ---------------------------------------------------------------------------------------------
# Host-side azimuthal-equidistant projection
# ---------------------------------------------------------------------------------------------


def test_aeqd_projection():
    """The ellipsoidal azimuthal-equidistant projection: round trip to the micrometre, radius =
    geographiclib distance, (0, 0) at the centre, the local tangent plane near the centre."""
    rng = np.random.default_rng(15)
    lat0, lon0 = 41.3, 179.2  # across the antimeridian
    s = 10 ** rng.uniform(-1, 7.2, 400)  # 0.1 m .. 16,000 km
    az = rng.uniform(-180, 180, 400)
    lat, lon = H.geodesic_direct_deg(lat0, lon0, az, s)
    e, n = H.to_east_north_km(lat, lon, lat0, lon0)
    assert np.max(np.abs(np.hypot(e, n) * 1e3 - s)) < UM * 10
    assert np.max(np.abs(np.hypot(e, n) - H.surface_distance_km(lat0, lon0, lat, lon))) < 1e-11
    lat2, lon2 = H.from_east_north_km(e, n, lat0, lon0)
    s_back = np.array([WGS84.Inverse(a, b, c, d)["s12"] for a, b, c, d in
                       zip(lat, lon, lat2, lon2)])
    assert np.max(s_back) < UM
    assert H.to_east_north_km(lat0, lon0, lat0, lon0) == (0.0, 0.0)
    # within 100 m of the centre it is the local east/north plane (to 1e-7 relative: rounding of
    # the ECEF differences for the shortest)
    near = s < 100
    r0 = np.asarray(G.geodetic_to_ecef(math.radians(lat0), math.radians(lon0), 0.0))
    m = np.asarray(G.enu_to_ecef_matrix(math.radians(lat0), math.radians(lon0)))
    r = np.asarray(to_ecef(np.radians(lat[near]), np.radians(lon[near]), 0 * lat[near]))
    en = (r - r0) @ m[:, :2] / 1e3
    assert np.max(np.hypot(en[:, 0] - e[near], en[:, 1] - n[near]) / (s[near] / 1e3)) < 1e-7
    lat_m, lon_m = H.mean_point([lat0 + 1, lat0 - 1], [lon0, lon0])
    assert abs(lat_m - lat0) < 1e-12 and abs(lon_m - lon0) < 1e-12
