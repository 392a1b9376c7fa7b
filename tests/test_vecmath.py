"""rocketjax.vecmath: the vectorisable log against NumPy's (the C library's) and its derivative."""

import math

import jax
import jax.numpy as jnp
import numpy as np

from rocketjax.core import vecmath


def _ulps(got, ref):
    return np.abs(got - ref) / np.spacing(np.abs(ref))


def test_log_within_one_ulp_of_the_c_library_over_the_whole_range():
    rng = np.random.default_rng(5)
    x = np.concatenate([
        np.exp(rng.uniform(-708.0, 709.0, 200_000)),  # every binade
        rng.uniform(0.5, 2.0, 200_000),  # around 1, both reduction branches
        1.0 + rng.uniform(-1e-6, 1e-6, 20_000),  # log near 0: relative accuracy
        rng.uniform(150.0, 2500.0, 20_000),  # temperatures, as the atmospheres use it
        np.array([1.0, 2.0, 0.5, math.sqrt(2.0), math.sqrt(0.5), np.nextafter(1.0, 2.0),
                  np.nextafter(1.0, 0.0), 2.2250738585072014e-308, 1.7976931348623157e308]),
    ])
    got = np.asarray(jax.jit(vecmath.log)(x))
    ref = np.log(x)
    nonzero = ref != 0
    assert np.all(got[~nonzero] == 0.0)  # log(1) = 0 exactly
    assert _ulps(got[nonzero], ref[nonzero]).max() <= 1.0
    # not a copy of the C library: most agree bit for bit, some by one ulp
    assert np.mean(got == ref) > 0.9


def test_log_special_values():
    x = np.array([0.0, -0.0, -1.0, -np.inf, np.inf, np.nan, 5e-324])
    got = np.asarray(vecmath.log(jnp.asarray(x)))
    assert got[0] == -np.inf and got[1] == -np.inf
    assert np.isnan(got[2]) and np.isnan(got[3])
    assert got[4] == np.inf
    assert np.isnan(got[5])
    assert got[6] == -np.inf  # subnormals count as zero, as XLA's CPU arithmetic flushes them


def test_log_derivatives_are_exact():
    x = jnp.asarray([0.3, 1.0, 7.5, 288.15])
    assert np.allclose(jax.vmap(jax.grad(vecmath.log))(x), 1.0 / np.asarray(x), rtol=1e-15)
    tangent = jax.jvp(vecmath.log, (x,), (jnp.ones_like(x) * 2.0,))[1]
    assert np.allclose(tangent, 2.0 / np.asarray(x), rtol=1e-15)


def test_pow_positive_matches_the_power_and_is_exact_at_one():
    rng = np.random.default_rng(2)
    x = rng.uniform(1e-4, 1.0, 10_000)
    for p in (3.5, 3.0, 0.5, 5.256, -11.388):
        got = np.asarray(vecmath.pow_positive(jnp.asarray(x), p))
        ref = x ** p
        bound = (np.abs(p * np.log(x)) + 2.0) * 2.3e-16  # the documented relative bound
        assert np.all(np.abs(got - ref) <= bound * np.abs(ref))
        assert float(vecmath.pow_positive(jnp.asarray(1.0), p)) == 1.0


def test_log_of_other_dtypes_is_jnp_log():
    """float32 (the ``JAX_ENABLE_X64=0`` experiments) takes jnp.log, which XLA vectorises; the
    float64 bit manipulation would be wrong on 32-bit words."""
    x = jnp.asarray([0.5, 1.0, 288.15, 1e-30], jnp.float32)
    got = vecmath.log(x)
    assert got.dtype == jnp.float32
    assert np.array_equal(np.asarray(got), np.asarray(jnp.log(x)))
    assert np.allclose(jax.grad(lambda v: vecmath.log(v))(jnp.float32(4.0)), 0.25)


def test_pick_selects_from_a_static_sequence_for_any_index_shape():
    """``pick`` is indexing for in-range indices (scalar, array, traced under vmap), values[0]
    outside the range, and float64 values bit for bit."""
    values = (-math.inf, 11019.07, 0.1 + 0.2, -0.0, 7.5e-310)
    idx = np.array([[0, 1, 2], [3, 4, 1]])
    got = np.asarray(vecmath.pick(jnp.asarray(idx), values))
    want = np.asarray(values)[idx]
    assert got.dtype == np.float64
    assert np.array_equal(got.view(np.int64), want.view(np.int64))
    assert math.copysign(1.0, float(vecmath.pick(3, values))) < 0  # -0.0 stays -0.0
    out = jax.jit(jax.vmap(lambda i: vecmath.pick(i, values)))(jnp.asarray([4, -1, 5, 2]))
    assert np.array_equal(np.asarray(out), [values[4], values[0], values[0], values[2]])
