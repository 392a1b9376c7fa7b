"""Tabulated air in JAX (rocketjax.air): atmosphere tables, cd(Mach) and winds against the
independent reference models, the piece convention, end rules, padding, derivatives, rotation."""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from rocketjax.model import air
from rocketjax.model import atmosphere as glenn
from rocketjax.reference import air as ra
from rocketjax.reference import flight as reference

# Compiled once: tables are traced arguments, so one compilation per table shape.
_table = jax.jit(jax.vmap(air.table_density, in_axes=(0, None, None, None, None)))
_table_piece = jax.jit(jax.vmap(air.table_density_in_piece, in_axes=(0, 0, None, None, None, None)))
_table_piece_of = jax.jit(jax.vmap(air.table_piece_of, in_axes=(0, None)))
_table_bounds = jax.jit(jax.vmap(air.table_piece_bounds, in_axes=(0, None)))
_cd = jax.jit(jax.vmap(air.cd_at_mach, in_axes=(0, None, None, None)))
_wind = jax.jit(jax.vmap(air.wind, in_axes=(0, None, None, None, None, None)))
_wind_piece = jax.jit(jax.vmap(air.wind_in_piece, in_axes=(0, 0, None, None, None, None, None)))
_glenn = jax.jit(jax.vmap(air.glenn_in_layer, in_axes=(0, 0)))


def _rel(a, b):
    return np.abs(np.asarray(a) / np.asarray(b) - 1.0)


def _same(a, b, atol=0.0):
    """Equal to rounding: separately compiled functions may contract arithmetic differently."""
    np.testing.assert_allclose(np.asarray(a), np.asarray(b), rtol=1e-14, atol=atol)


@pytest.fixture(scope="module")
def table():
    """A sounding-like table of 12 rows, 0.3-40 km, densities and temperatures irregular."""
    rng = np.random.default_rng(12)
    z = np.concatenate([[300.0], np.sort(rng.uniform(500.0, 39000.0, 10)), [40000.0]])
    rho = 1.2 * np.exp(-z / 8000.0) * rng.uniform(0.9, 1.1, z.size)
    t = 288.0 - 0.006 * np.minimum(z, 11000.0) + rng.uniform(-3, 3, z.size)
    return z, rho, t


@pytest.fixture(scope="module")
def profile():
    rng = np.random.default_rng(13)
    z = np.concatenate([[0.0], np.sort(rng.uniform(100.0, 14000.0, 8)), [15000.0]])
    return z, rng.uniform(-20, 40, z.size), rng.uniform(-15, 15, z.size)


def _probe(nodes, rng, n=400, margin=3000.0):
    lo, hi = float(nodes[0]), float(nodes[-1])
    return np.concatenate([rng.uniform(lo - margin, hi + margin, n), nodes, nodes - 1e-3,
                           nodes + 1e-3])


# --------------------------------------------------------------------------------------------
# Atmosphere table
# --------------------------------------------------------------------------------------------


def test_table_against_reference(table):
    z, rho, t = table
    x = _probe(z, np.random.default_rng(0))
    ref = ra.ReferenceAtmosphere("table", 1.03, z, rho, t)
    r, _, tt = _table(jnp.asarray(x), jnp.asarray(z), jnp.asarray(rho), jnp.asarray(t), 1.03)
    out = np.array([ref(float(a)) for a in x])
    air_ = out[:, 0] > 0
    assert np.array_equal(air_, np.asarray(r) > 0) and np.all(air_ == (x < z[-1]))
    assert np.max(_rel(np.asarray(r)[air_], out[air_, 0])) < 1e-12
    assert np.max(_rel(tt, out[:, 1])) < 1e-12


def test_table_end_rules_and_rows(table):
    z, rho, t = table
    args = (jnp.asarray(z), jnp.asarray(rho), jnp.asarray(t), 1.0)
    r, d, tt = _table(jnp.asarray([z[0] - 500.0, -50.0, z[-1], z[-1] + 1e4]), *args)
    assert float(r[0]) == rho[0] and float(tt[0]) == t[0] and float(d[0]) == 0.0
    assert float(r[1]) == rho[0]
    assert float(r[2]) == 0.0 and float(r[3]) == 0.0 and float(d[3]) == 0.0
    assert float(tt[2]) == t[-1] and float(tt[3]) == t[-1]
    # the rows themselves, and the log-linear midpoints
    r, _, tt = _table(jnp.asarray(z[:-1]), *args)
    assert np.max(_rel(r, rho[:-1])) < 1e-14 and np.max(np.abs(np.asarray(tt) - t[:-1])) < 1e-12
    mid = 0.5 * (z[1:] + z[:-1])
    r, _, tt = _table(jnp.asarray(mid), *args)
    assert np.max(_rel(r, np.sqrt(rho[1:] * rho[:-1]))) < 1e-14
    assert np.max(np.abs(np.asarray(tt) - 0.5 * (t[1:] + t[:-1]))) < 1e-12


def test_table_pieces_derivatives_and_jumps(table):
    z, rho, t = table
    args = (jnp.asarray(z), jnp.asarray(rho), jnp.asarray(t), 1.0)
    x = _probe(z, np.random.default_rng(1))
    p = _table_piece_of(jnp.asarray(x), args[0])
    lo, hi = _table_bounds(p, args[0])
    assert np.all((np.asarray(lo) <= x) & (x < np.asarray(hi)))
    assert set(np.asarray(p).tolist()) == set(range(z.size + 1))
    plain = _table(jnp.asarray(x), *args)
    inp = _table_piece(jnp.asarray(x), p, *args)
    for a, b in zip(plain, inp):
        _same(a, b)
    # derivative: in-piece central differences (exact for an exponential up to rounding)
    h = 0.25
    fd = (np.asarray(_table_piece(jnp.asarray(x + h), p, *args)[0])
          - np.asarray(_table_piece(jnp.asarray(x - h), p, *args)[0])) / (2 * h)
    d = np.asarray(inp[1])
    nz = d != 0
    assert np.max(np.abs(fd[nz] / d[nz] - 1)) < 1e-7 and np.all(fd[~nz] == 0)
    # continuity at every interior row from both pieces, the jump to vacuum at the top
    k = np.arange(1, z.size)
    below = _table_piece(jnp.asarray(z[1:]), jnp.asarray(k), *args)
    above = _table_piece(jnp.asarray(z[1:]), jnp.asarray(k + 1), *args)
    assert np.max(_rel(below[0][:-1], above[0][:-1])) < 1e-13
    assert np.max(np.abs(np.asarray(below[2]) - np.asarray(above[2]))) < 1e-11
    assert float(above[0][-1]) == 0.0 and float(below[0][-1]) == pytest.approx(rho[-1], rel=1e-13)
    # the bottom row: a kink, continuous
    b0 = _table_piece(jnp.asarray([z[0], z[0]]), jnp.asarray([0, 1]), *args)
    assert float(b0[0][0]) == pytest.approx(float(b0[0][1]), rel=1e-14)


def test_table_padding_and_gradients(table):
    z, rho, t = table
    zp, rp, tp = air.pad_nodes(z.size + 5, z, rho, t)
    assert np.isinf(zp[-1]) and rp[-1] == rho[-1]
    x = _probe(z, np.random.default_rng(2), n=100)
    a = _table(jnp.asarray(x), jnp.asarray(z), jnp.asarray(rho), jnp.asarray(t), 1.0)
    b = _table(jnp.asarray(x), jnp.asarray(zp), jnp.asarray(rp), jnp.asarray(tp), 1.0)
    for u, v in zip(a, b):
        _same(u, v)
    # exact derivatives with respect to the table's values, through the padding
    alt = 0.5 * (z[4] + z[5]) + 123.0

    f = jax.jit(lambda r, zz: air.table_density(alt, zz, r, jnp.asarray(tp), 1.0)[0])
    g_r, g_z = jax.jit(jax.grad(f, argnums=(0, 1)))(jnp.asarray(rp), jnp.asarray(zp))
    assert np.all(np.isfinite(np.asarray(g_r))) and np.all(np.isfinite(np.asarray(g_z)))
    assert np.count_nonzero(np.asarray(g_r)) == 2 and np.count_nonzero(np.asarray(g_z)) == 2
    for i in (4, 5):
        e = np.zeros(zp.size)
        e[i] = 1e-6 * rp[i]
        fd = (float(f(jnp.asarray(rp + e), jnp.asarray(zp)))
              - float(f(jnp.asarray(rp - e), jnp.asarray(zp)))) / (2 * e[i])
        assert float(g_r[i]) == pytest.approx(fd, rel=1e-7)


# --------------------------------------------------------------------------------------------
# cd(Mach)
# --------------------------------------------------------------------------------------------

MACH = np.array([0.0, 0.8, 1.05, 1.3, 3.0])
CD = np.array([0.30, 0.32, 0.48, 0.42, 0.30])


def test_cd_against_reference_and_end_rules():
    rng = np.random.default_rng(4)
    m = np.concatenate([rng.uniform(-0.5, 5.0, 300), MACH, MACH + 1e-9, [10.0, 50.0]])
    cd, dcd = _cd(jnp.asarray(m), jnp.asarray(MACH), jnp.asarray(CD), 1.1)
    ref = ra.ReferenceDrag(MACH, CD, cd_scale=1.1)
    out = np.array([ref(float(x)) for x in m])
    assert np.max(np.abs(np.asarray(cd) - out)) < 1e-14
    assert float(cd[-1]) == pytest.approx(1.1 * 0.30) and float(dcd[-1]) == 0.0
    neg = m < 0
    assert np.all(np.asarray(cd)[neg] == pytest.approx(1.1 * 0.30))
    assert np.all(np.asarray(dcd)[neg] == 0)
    # slopes: piecewise constant, the secants of the table
    inside = (m > 0) & (m < 3.0)
    k = np.searchsorted(MACH, m[inside], side="right")
    slope = 1.1 * (CD[k] - CD[k - 1]) / (MACH[k] - MACH[k - 1])
    assert np.max(np.abs(np.asarray(dcd)[inside] - slope)) < 1e-14
    # the piece variant with the same convention; padding changes nothing
    piece = air.drag_piece_of(1.2, jnp.asarray(MACH))
    assert int(piece) == 3
    c = air.drag_piece_constants(piece, jnp.asarray(MACH), jnp.asarray(CD), 1.0)
    assert float(air.drag_from_constants(1.4, c)[0]) == pytest.approx(0.48 - 0.06 / 0.25 * 0.35)
    mp, cp = air.pad_nodes(8, MACH, CD)
    cd2 = _cd(jnp.asarray(m), jnp.asarray(mp), jnp.asarray(cp), 1.1)[0]
    _same(cd2, cd)


def test_half_cd_area_of_the_right_hand_side_with_dispersed_scale_and_area():
    """The right-hand side's 0.5 cd(Mach) A cd_scale (the table's ramps times one per-flight
    factor) against the reference's cd(Mach) for flights whose cd_scale and area differ, with
    the table padded, and its derivative with respect to cd_scale."""
    from rocketjax import default_scenario
    from rocketjax.model import dynamics

    mp, cp = air.pad_nodes(7, MACH, CD)
    base = default_scenario().params()._replace(aero_mach=tuple(mp), aero_cd=tuple(cp))
    rng = np.random.default_rng(11)
    m = np.concatenate([rng.uniform(-0.5, 5.0, 200), MACH, [20.0]])
    scale = rng.uniform(0.8, 1.2, m.size)
    area = rng.uniform(0.05, 0.5, m.size)

    def one(mach, sc, a):
        veh = dynamics.vehicle_from_params(base._replace(cd_scale=sc, reference_area_m2=a))
        return dynamics.half_cd_area_at_mach(mach, veh)

    got = np.asarray(jax.vmap(one)(jnp.asarray(m), jnp.asarray(scale), jnp.asarray(area)))
    want = np.array([0.5 * a * ra.ReferenceDrag(MACH, CD, cd_scale=sc)(float(x))
                     for x, sc, a in zip(m, scale, area)])
    assert np.max(_rel(got, want)) < 1e-14
    d = np.asarray(jax.vmap(jax.grad(one, argnums=1))(jnp.asarray(m), jnp.asarray(scale),
                                                      jnp.asarray(area)))
    np.testing.assert_allclose(d, want / scale, rtol=1e-13)


# --------------------------------------------------------------------------------------------
# Winds
# --------------------------------------------------------------------------------------------


def test_wind_against_reference(profile):
    z, e, n = profile
    x = _probe(z, np.random.default_rng(5))
    for scale, deg in ((1.0, 0.0), (0.7, 37.0), (1.3, -140.0)):
        out = _wind(jnp.asarray(x), jnp.asarray(z), jnp.asarray(e), jnp.asarray(n), scale,
                    math.radians(deg))
        ref = ra.ReferenceWind(z, e, n, scale=scale, direction_deg=deg)
        want = np.array([ref(float(a)) for a in x])
        assert np.max(np.abs(np.asarray(out[0]) - want[:, 0])) < 1e-12
        assert np.max(np.abs(np.asarray(out[1]) - want[:, 1])) < 1e-12


def test_wind_rotation_and_scale():
    z = jnp.asarray([0.0, 1000.0])
    east, north = jnp.asarray([10.0, 10.0]), jnp.asarray([0.0, 0.0])
    # a wind toward the east turned 90 deg clockwise (seen from above) blows toward the south
    e, n, _, _ = air.wind(500.0, z, east, north, 1.0, math.pi / 2)
    assert float(e) == pytest.approx(0.0, abs=1e-14) and float(n) == pytest.approx(-10.0)
    # toward the north turned 90 deg clockwise: toward the east
    e, n, _, _ = air.wind(500.0, z, north, east, 2.0, math.pi / 2)
    assert float(e) == pytest.approx(20.0) and float(n) == pytest.approx(0.0, abs=1e-14)
    # the documented formula, and the speed kept
    th = 0.4
    e, n = air.rotate_wind(3.0, 4.0, 1.0, th)
    assert float(e) == pytest.approx(3 * math.cos(th) + 4 * math.sin(th))
    assert float(n) == pytest.approx(-3 * math.sin(th) + 4 * math.cos(th))
    assert math.hypot(float(e), float(n)) == pytest.approx(5.0)


def test_wind_pieces_derivatives_end_rules(profile):
    z, e, n = profile
    args = (jnp.asarray(z), jnp.asarray(e), jnp.asarray(n), 1.2, 0.3)
    x = _probe(z, np.random.default_rng(6))
    p = jax.vmap(air.wind_piece_of, in_axes=(0, None))(jnp.asarray(x), args[0])
    plain = _wind(jnp.asarray(x), *args)
    inp = _wind_piece(jnp.asarray(x), p, *args)
    for a, b in zip(plain, inp):
        _same(a, b, atol=1e-13)
    h = 0.5
    for comp in (0, 1):
        fd = (np.asarray(_wind_piece(jnp.asarray(x + h), p, *args)[comp])
              - np.asarray(_wind_piece(jnp.asarray(x - h), p, *args)[comp])) / (2 * h)
        assert np.max(np.abs(fd - np.asarray(inp[2 + comp]))) < 1e-9
    # end values held, zero derivative outside the nodes
    out = _wind(jnp.asarray([-100.0, z[-1] + 5000.0]), *args)
    ee, nn = air.rotate_wind(jnp.asarray(e[[0, -1]]), jnp.asarray(n[[0, -1]]), 1.2, 0.3)
    assert np.allclose(np.asarray(out[0]), np.asarray(ee), atol=1e-13, rtol=0)
    assert np.allclose(np.asarray(out[1]), np.asarray(nn), atol=1e-13, rtol=0)
    assert np.all(np.asarray(out[2]) == 0) and np.all(np.asarray(out[3]) == 0)
    # continuity at the nodes from both sides
    k = np.arange(1, z.size)
    below = _wind_piece(jnp.asarray(z[1:]), jnp.asarray(k), *args)
    above = _wind_piece(jnp.asarray(z[1:]), jnp.asarray(k + 1), *args)
    assert np.max(np.abs(np.asarray(below[0]) - np.asarray(above[0]))) < 1e-12


def test_wind_ensemble_member_and_padding(profile):
    z, e, n = profile
    east = np.stack([e, 2 * e, -e])
    north = np.stack([n, 0.5 * n, n + 1])
    zp, ep, np_ = air.pad_nodes(z.size + 3, z, east, north)
    assert ep.shape == (3, z.size + 3)
    x = _probe(z, np.random.default_rng(8), n=50)
    for member in range(3):
        em, nm = air.member_profile(jnp.asarray(ep), jnp.asarray(np_), member)
        out = _wind(jnp.asarray(x), jnp.asarray(zp), em, nm, 0.9, 1.0)
        ref = ra.ReferenceWind(z, east.tolist(), north.tolist(), member, 0.9, math.degrees(1.0))
        want = np.array([ref(float(a)) for a in x])
        assert np.max(np.abs(np.asarray(out[0]) - want[:, 0])) < 1e-12
        assert np.max(np.abs(np.asarray(out[1]) - want[:, 1])) < 1e-12
    # exact derivatives with respect to node values (the wind-weighting inputs), padded
    g = jax.grad(lambda ee: air.wind(0.5 * (z[2] + z[3]), jnp.asarray(zp), ee, jnp.asarray(np_[0]),
                                     1.0, 0.0)[0])(jnp.asarray(ep[0]))
    assert np.asarray(g)[2] == pytest.approx(0.5) and np.asarray(g)[3] == pytest.approx(0.5)
    assert np.count_nonzero(np.asarray(g)) == 2


# --------------------------------------------------------------------------------------------
# Glenn through the same triple, speeds of sound, breakpoints for the reference
# --------------------------------------------------------------------------------------------


def test_glenn_triple_and_speed_of_sound():
    rng = np.random.default_rng(9)
    x = rng.uniform(-100.0, 200000.0, 300)
    layer = np.asarray(glenn.layer_of(jnp.asarray(x)))
    rho, _, t = _glenn(jnp.asarray(x), jnp.asarray(layer))
    ref = ra.ReferenceAtmosphere("glenn")
    out = np.array([ref(float(a)) for a in x])
    assert np.max(_rel(rho, out[:, 0])) < 1e-12
    assert np.max(np.abs(np.asarray(t) - out[:, 1])) < 1e-10
    assert np.max(_rel(rho, [reference.atmosphere_density_kgpm3(float(a), int(k))
                             for a, k in zip(x, layer)])) < 1e-12
    # the fit's d ln rho / dh, which the step control's drag-free floor uses for every model
    x_hi = np.concatenate([x, rng.uniform(2e5, 2e6, 100)])
    rate = np.asarray(glenn.log_density_rate(jnp.asarray(x_hi)))
    r, dr = glenn.density_in_layer(jnp.asarray(x_hi), glenn.layer_of(jnp.asarray(x_hi)))
    assert np.max(_rel(rate, np.asarray(dr) / np.asarray(r))) < 1e-12 and np.all(rate < 0)
    a = float(air.speed_of_sound_mps(288.15 - 0.1, air.GLENN_GAS_CONSTANT_J_PER_KG_K))
    assert a == pytest.approx(ref.speed_of_sound_mps(288.05))
    assert a == pytest.approx(math.sqrt(1.4 * 286.9 * 288.05))
    a_std = math.sqrt(1.4 * 287.0531 * 216.65)
    assert float(air.speed_of_sound_mps(216.65)) == pytest.approx(a_std)


def test_reference_breakpoints(table, profile):
    z, rho, t = table
    zw, e, n = profile
    atm = ra.ReferenceAtmosphere("table", 1.0, z, rho, t)
    wind = ra.ReferenceWind(zw, e, n)
    bp = ra.breakpoints_m(atm, wind)
    assert list(bp) == sorted(set(z.tolist()) | set(zw.tolist()))
    us = ra.ReferenceAtmosphere("ussa1976")
    bps = us.breakpoints_m()
    assert len(bps) == 6 + 915 and bps[6] == 86000.0 and bps[-1] == 1.0e6
    assert len(ra.ReferenceAtmosphere("ussa1976", km_nodes=False).breakpoints_m()) == 8
    assert ra.breakpoints_m(ra.ReferenceAtmosphere("glenn")) == (11000.0, 25000.0)
    # a piece of the reference spans [breakpoint k-1, breakpoint k)
    for a in (5000.0, 11000.0, 86000.0, 86500.0, 999999.0, 1.0e6):
        k = us.piece_of(a)
        lo = -math.inf if k == 0 else bps[k - 1]
        hi = math.inf if k == len(bps) else bps[k]
        assert lo <= a < hi


def test_flight_wind_is_the_profile_scaled_and_turned_once(profile):
    """A flight's profile is scaled and turned once, outside the loop: its piece constants give
    the wind that ``air.wind`` gives from the raw profile with that scale and direction, at every
    probe altitude, for flights whose scale and direction differ."""
    from rocketjax import default_scenario
    from rocketjax.model import dynamics

    z, e, n = profile
    base = default_scenario().params()._replace(
        wind_altitude_m=tuple(z), wind_east_mps=(tuple(e),), wind_north_mps=(tuple(n),))
    rng = np.random.default_rng(21)
    alt = _probe(z, rng, n=100)
    for scale, direction in ((1.0, 0.0), (0.6, 35.0), (1.4, -170.0)):
        ph = dynamics.physics_from_params(base._replace(wind_scale=scale,
                                                        wind_direction_deg=direction))
        got = np.array([[float(v) for v in air.wind_from_constants(
            a, dynamics.wind_constants(dynamics.wind_piece_of(a, ph), ph))[:2]] for a in alt])
        want = np.array([[float(v) for v in air.wind(
            a, jnp.asarray(z), jnp.asarray(e), jnp.asarray(n), scale,
            math.radians(direction))[:2]] for a in alt])
        assert np.max(np.abs(got - want)) < 1e-12


def test_wind_vector_on_the_sphere_matches_the_local_axes():
    """The sphere's wind vector (east and north folded in before one reciprocal square root)
    equals east * e_hat + north * n_hat of ``local_east_north``, off the axis and on it."""
    from rocketjax.core.params import ModelConfig
    from rocketjax.model import dynamics

    model = ModelConfig()
    wind = air.WindPieceConstants(1000.0, 12.0, 3e-3, -7.0, -2e-3)
    rng = np.random.default_rng(4)
    pts = rng.normal(size=(64, 3))
    pts = pts / np.linalg.norm(pts, axis=1, keepdims=True) * (6.4e6 + 3e4 * rng.random((64, 1)))
    pts = np.vstack([pts, [[0.0, 0.0, 6.39e6], [0.0, 0.0, -6.39e6], [1e-3, 0.0, 6.39e6]]])
    for x, y, z in pts:
        alt = float(np.sqrt(x * x + y * y + z * z)) - dynamics.R_EARTH_M
        w, dw = dynamics._wind_vector(x, y, z, alt, wind, model)
        e, n, de, dn = air.wind_from_constants(alt, wind)
        ev, nv = dynamics.local_east_north(x, y, z, model)
        for got, (a, b) in ((w, (e, n)), (dw, (de, dn))):
            want = np.array([a * u + b * v for u, v in zip(ev, nv)], dtype=float)
            got = np.array([float(g) for g in got])
            assert np.max(np.abs(got - want)) <= 1e-13 * max(1.0, np.max(np.abs(want)))


@pytest.mark.parametrize("n_nodes", [5, 12])
def test_node_bounds_at_is_the_bounds_of_the_piece(n_nodes):
    """``node_bounds_at`` (the integrator's cd(Mach) bounds, no piece index) equals the bounds of
    the piece ``node_piece_of`` finds, at and between the nodes, beyond both ends and with +inf
    padding; unrolled for short tables, through the piece index for long ones."""
    rng = np.random.default_rng(n_nodes)
    nodes = np.cumsum(rng.uniform(0.1, 1.0, n_nodes)) - 0.5
    x = np.concatenate([rng.uniform(nodes[0] - 1, nodes[-1] + 1, 400), nodes,
                        np.nextafter(nodes, -np.inf), [-1e9, 1e9]])
    for table in (nodes, np.concatenate([nodes, [np.inf, np.inf]])):
        t = jnp.asarray(table)
        lo, hi = jax.vmap(lambda v, t=t: air.node_bounds_at(v, t))(jnp.asarray(x))
        lo_p, hi_p = jax.vmap(lambda v, t=t: air.node_piece_bounds(air.node_piece_of(v, t), t))(
            jnp.asarray(x))
        np.testing.assert_array_equal(np.asarray(lo), np.asarray(lo_p))
        np.testing.assert_array_equal(np.asarray(hi), np.asarray(hi_p))
        assert np.all(np.asarray(lo) <= x) and np.all(x < np.asarray(hi))
