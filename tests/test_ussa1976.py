"""The 1976 standard atmosphere (rocketjax.ussa1976): the committed table, the standard's published
values, the ussa1976 package itself, the breakpoints, in-piece evaluation, derivatives, and the
independent reference model."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from rocketjax.model import ussa1976 as us
from rocketjax.reference import air as ra

# Compiled once for the whole module: (n,) altitudes -> (n,) rho, drho/dz, T.
_density = jax.jit(jax.vmap(us.density))
_in_piece = jax.jit(jax.vmap(us.density_in_piece, in_axes=(0, 0)))
_piece_of = jax.jit(jax.vmap(us.piece_of))
_bounds = jax.jit(jax.vmap(us.piece_bounds))

LAYER_BASE_T_K = (288.15, 216.65, 216.65, 228.65, 270.65, 270.65, 214.65)


def _rel(a, b):
    return np.abs(np.asarray(a) / np.asarray(b) - 1.0)


@pytest.fixture(scope="module")
def random_altitudes():
    rng = np.random.default_rng(1976)
    return np.concatenate([rng.uniform(-500.0, 120e3, 1500), rng.uniform(120e3, 1.05e6, 500),
                           np.asarray(us.BREAKPOINTS_M), [0.0, 86000.0 - 1e-6]])


def test_table_file_and_model_at_every_row():
    z, rho, temp = us.load_upper_table()
    assert z.shape == (915,) and z[0] == 86000.0 and z[-1] == 1.0e6
    assert np.all(np.diff(z) == 1000.0)
    r, _, t = _density(jnp.asarray(z[:-1]))  # 1000 km itself starts the vacuum piece
    assert np.max(_rel(r, rho[:-1])) < 1e-14
    assert np.max(np.abs(np.asarray(t) - temp[:-1])) < 1e-12
    # the last interval, extended to its end, gives the last row
    r_top, _, t_top = us.density_in_piece(1.0e6, us.UPPER_PIECE)
    assert abs(float(r_top) / rho[-1] - 1) < 1e-13 and abs(float(t_top) - temp[-1]) < 1e-10


def test_published_values():
    rho, _, t = _density(jnp.asarray([0.0, 86000.0 - 1e-9, 86000.0, 100000.0, 999999.999]))
    rho, t = np.asarray(rho), np.asarray(t)
    assert rho[0] == pytest.approx(1.2250, rel=5e-5)  # the standard: 1.2250 kg/m^3
    assert rho[1] == pytest.approx(6.958e-6, rel=1e-4)  # 6.958e-6 below the join (formula)
    assert rho[2] == pytest.approx(6.958e-6, rel=1e-4)  # and above it (table)
    # 5.604e-7 at 100 km; the package's value is 0.15 % higher (its integration on a grid)
    assert rho[3] == pytest.approx(5.604e-7, rel=2e-3)
    # 3.561e-15 at 1000 km; the package's value is 0.3 % higher
    assert rho[4] == pytest.approx(3.561e-15, rel=5e-3)
    assert t[2] == pytest.approx(186.8673, abs=1e-9)  # kinetic temperature at 86 km
    assert t[1] == pytest.approx(186.946, abs=1e-3)  # molecular-scale temperature at 84.852 km'
    assert float(us.speed_of_sound_mps(288.15)) == pytest.approx(340.294, abs=1e-3)


def test_layer_bases():
    bases = np.array([0.0] + list(us.BREAKPOINTS_M[:6]))
    # the bases are the standard's geopotential heights, converted
    h = us.R0_M * bases / (us.R0_M + bases)
    assert np.max(np.abs(h - np.array(us.LAYER_BASE_GEOPOTENTIAL_M))) < 1e-8
    _, _, t = _density(jnp.asarray(bases))
    assert np.max(np.abs(np.asarray(t) - LAYER_BASE_T_K)) < 1e-9
    assert 86000.0 * us.R0_M / (us.R0_M + 86000.0) == pytest.approx(84852.0, abs=0.05)


def test_against_the_ussa1976_package():
    ussa = pytest.importorskip("ussa1976")
    if not ussa.__version__.startswith("0.3."):
        pytest.skip(f"ussa1976 {ussa.__version__}: the table is defined with 0.3.x")
    rng = np.random.default_rng(7)
    z = np.sort(np.concatenate([rng.uniform(0.0, 86000.0, 200), np.asarray(us.BREAKPOINTS_M[:6]),
                                rng.uniform(86000.0, 1.0e6, 200)]))
    ds = ussa.compute(z=z, variables=["rho", "t"])
    rho, _, t = _density(jnp.asarray(z))
    rho, t = np.asarray(rho), np.asarray(t)
    low = z < 86000.0
    # Below 86 km the package takes M0 = 28.964425 kg/kmol (its mixture) against the standard's
    # 28.9644: about 1e-6 relative at sea level, growing with height to 1.0e-5 below 86 km.
    assert np.max(_rel(rho[low], ds.rho.values[low])) < 2e-5
    assert np.max(np.abs(t[low] - ds.t.values[low])) < 1e-9
    # Above: log-linear between the package's 1 km values against the package anywhere.
    assert np.max(_rel(rho[~low], ds.rho.values[~low])) < 2e-3
    assert np.max(np.abs(t[~low] - ds.t.values[~low])) < 0.5


def test_breakpoint_jumps_and_kinks():
    """Continuity of each piece's formula at its bounds, measured jumps and kinks."""
    for k, zb in enumerate(us.BREAKPOINTS_M[:6]):  # layer bases: continuous, kinked
        rl, dl, tl = (float(v) for v in us.density_in_piece(zb, k))
        rh, dh, th = (float(v) for v in us.density_in_piece(zb, k + 1))
        assert abs(rl / rh - 1) < 1e-13 and abs(tl - th) < 1e-9
        # a kink where the lapse rate changes: d rho / dz jumps by L (g0 M0/R* ...) relative
        if us.LAYER_LAPSE_K_PER_M[k] != us.LAYER_LAPSE_K_PER_M[k + 1]:
            assert abs(dl / dh - 1) > 1e-3
    # the 86 km join: a jump of +8.1e-6 in density and -0.079 K in temperature
    rl, _, tl = (float(v) for v in us.density_in_piece(86000.0, 6))
    rh, _, th = (float(v) for v in us.density_in_piece(86000.0, 7))
    assert 7.5e-6 < rh / rl - 1 < 8.5e-6
    assert -0.080 < th - tl < -0.078
    # 1000 km: the jump to vacuum
    assert float(us.density(1.0e6)[0]) == 0.0 and float(us.density(1.0e6 - 1e-6)[0]) > 3e-15
    # the 1 km rows inside piece 7: continuous, kinked (not located)
    z, rho, _ = us.load_upper_table()
    zn = jnp.asarray(z[1:-1])
    below = _density(zn - 1e-7)
    above = _density(zn)
    assert np.max(_rel(below[0], above[0])) < 1e-9
    dlnr = np.abs(np.asarray(below[1]) / np.asarray(above[1]) - 1.0)
    assert 0.0 < np.max(dlnr) < 0.1  # the largest kink, relative in d rho / dz


def test_pieces(random_altitudes):
    z = jnp.asarray(random_altitudes)
    p = _piece_of(z)
    lo, hi = _bounds(p)
    assert np.all((np.asarray(lo) <= random_altitudes) & (random_altitudes < np.asarray(hi)))
    assert set(np.asarray(p).tolist()) == set(range(us.N_PIECES))
    plain = _density(z)
    piece = _in_piece(z, p)
    for a, b in zip(plain, piece):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))


def test_analytic_extension():
    """Each piece's formula 2 km past its bounds is the analytic extension (the reference
    model's formula of the same piece), finite, and near the neighbour's (the kinks are small)."""
    ref = ra.ReferenceAtmosphere("ussa1976", km_nodes=False)
    rng = np.random.default_rng(3)
    for k, (lo, hi) in enumerate(us.PIECE_BOUNDS_M):
        lo = max(lo, -2000.0)
        hi = min(hi, 1.2e6)
        z = np.concatenate([rng.uniform(lo - 2000.0, hi + 2000.0, 60), [lo - 2000.0, hi + 2000.0]])
        rho, drho, t = _in_piece(jnp.asarray(z), jnp.full(z.shape, k, jnp.int32))
        out = np.array([ref.in_piece(float(a), k) for a in z])
        assert np.all(np.isfinite(np.asarray(drho)))
        if k == us.VACUUM_PIECE:
            assert np.all(np.asarray(rho) == 0.0) and np.all(out[:, 0] == 0.0)
        else:
            assert np.max(_rel(rho, out[:, 0])) < 1e-12
        assert np.max(_rel(t, out[:, 1])) < 1e-12
    for k, zb in enumerate(us.BREAKPOINTS_M[:7]):
        for piece, z in ((k, zb + 200.0), (k + 1, zb - 200.0)):
            r = float(us.density_in_piece(z, piece)[0])
            assert abs(r / float(us.density(z)[0]) - 1) < 1e-2


def test_derivative_against_finite_differences(random_altitudes):
    z = random_altitudes[(random_altitudes > 0) & (random_altitudes < 0.99e6)]
    p = _piece_of(jnp.asarray(z))
    step = 0.5
    up = _in_piece(jnp.asarray(z + step), p)[0]
    dn = _in_piece(jnp.asarray(z - step), p)[0]
    fd = (np.asarray(up) - np.asarray(dn)) / (2 * step)
    d = np.asarray(_in_piece(jnp.asarray(z), p)[1])
    assert np.max(np.abs(fd / d - 1)) < 1e-6
    # and the returned derivative is the autodiff one
    g = jax.jit(jax.vmap(jax.grad(lambda a, k: us.density_in_piece(a, k)[0])))(jnp.asarray(z), p)
    assert np.max(np.abs(np.asarray(g) / d - 1)) < 1e-12


def test_density_scale():
    r1 = us.density(50000.0)
    r2 = us.density(50000.0, 1.07)
    assert float(r2[0]) == pytest.approx(1.07 * float(r1[0]), rel=1e-15)
    assert float(r2[1]) == pytest.approx(1.07 * float(r1[1]), rel=1e-15)
    assert float(r2[2]) == float(r1[2])


def test_against_the_reference_model(random_altitudes):
    ref = ra.ReferenceAtmosphere("ussa1976")
    rho, _, t = _density(jnp.asarray(random_altitudes))
    out = np.array([ref(float(a)) for a in random_altitudes])
    air = out[:, 0] > 0
    assert np.array_equal(air, np.asarray(rho) > 0)
    assert np.max(_rel(np.asarray(rho)[air], out[air, 0])) < 1e-12
    assert np.max(_rel(t, out[:, 1])) < 1e-12
    # the reference's one-piece variant above 86 km agrees too
    one = ra.ReferenceAtmosphere("ussa1976", km_nodes=False)
    sel = (random_altitudes > 86e3) & (random_altitudes < 1e6)
    out1 = np.array([one(float(a)) for a in random_altitudes[sel]])
    assert np.max(_rel(out1[:, 0], out[sel, 0])) < 1e-15


def test_import_does_not_start_jax():
    """The models build their constants in NumPy: importing them leaves configure_cpu possible."""
    import subprocess
    import sys

    code = ("import rocketjax.ussa1976, rocketjax.air, rocketjax.reference_air\n"
            "import rocketjax.sections\n"
            "from rocketjax.cpu import _backend_started\n"
            "print(_backend_started())")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"
