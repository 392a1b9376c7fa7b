"""Elementary functions in plain arithmetic that XLA's CPU backend vectorises across a batch.

XLA's CPU code generator has its own vectorised float64 ``exp``, ``sqrt`` and division, but calls
the C library, one element at a time, for float64 ``log`` and ``pow``: in the flight kernel those
calls were about a sixth of the time of a step (one ``log`` in every atmosphere evaluation and a
``pow`` in the powered step schedule). ``log`` here is the classic fdlibm algorithm (Sun
Microsystems' freely distributable ``e_log.c``: reduction to [sqrt(2)/2, sqrt(2)) by the exponent
bits, then a degree-14 minimax polynomial in s = f / (2 + f)), written with integer bit operations
and float arithmetic only, so that it vectorises like the rest of the step; its error is below one
unit in the last place (measured: at most 0.78 ulp against a 120-bit reference, where the C
library's is 0.56), so a result differs from ``jnp.log``'s by at most one ulp.

Only float64 takes this path (float32, under ``JAX_ENABLE_X64=0``, goes to ``jnp.log``).
Special values as ``jnp.log``: log(0) = -inf, log(x < 0) = nan, log(inf) = inf, log(nan) = nan.
Subnormal inputs count as zero (XLA's CPU backend flushes subnormals to zero in arithmetic).
Derivatives are exact: d log(x) = dx / x (a custom JVP; the bit operations have none).

``pick`` looks a value up in a short static table by unrolled selects, for the same reason: a
gather per flight does not vectorise across a batch.
"""

import jax
import jax.numpy as jnp
from jax import lax

_LN2_HI = 6.93147180369123816490e-01  # high 32 bits of ln 2
_LN2_LO = 1.90821492927058770002e-10  # ln 2 - _LN2_HI
# fdlibm's Lg1..Lg7: the minimax polynomial R(z), z = s^2, of (log(1 + f) - 2 s) / s ~ R(z).
_LG = (6.666666666666735130e-01, 3.999999999940941908e-01, 2.857142874366239149e-01,
       2.222219843214978396e-01, 1.818357216161805012e-01, 1.531383769920937332e-01,
       1.479819860511658591e-01)
_TINY = 2.2250738585072014e-308  # the smallest normal float64


@jax.custom_jvp
def log(x):
    """Natural logarithm, elementwise: of a float64 array vectorisable (see the module); of any
    other dtype (float32 under ``JAX_ENABLE_X64=0``, which XLA vectorises itself) ``jnp.log``."""
    x = jnp.asarray(x)
    if x.dtype != jnp.float64:
        return jnp.log(x)
    bits = lax.bitcast_convert_type(x, jnp.int64)
    hx = bits >> 32
    k = (hx >> 20) - 1023
    hx = hx & 0x000FFFFF
    # scale the mantissa into [sqrt(2)/2, sqrt(2)): i is 0x100000 when it is at or above sqrt(2)
    i = (hx + 0x95F64) & 0x100000
    m = lax.bitcast_convert_type(((hx | (i ^ 0x3FF00000)) << 32) | (bits & 0xFFFFFFFF),
                                 jnp.float64)
    k = k + (i >> 20)
    f = m - 1.0
    s = f / (2.0 + f)
    dk = k.astype(jnp.float64)
    z = s * s
    w = z * z
    r = (z * (_LG[0] + w * (_LG[2] + w * (_LG[4] + w * _LG[6])))
         + w * (_LG[1] + w * (_LG[3] + w * _LG[5])))
    hfsq = 0.5 * f * f
    wide = ((hx - 0x6147A) | (0x6B851 - hx)) > 0  # f far from 0: the form with f^2 / 2 split off
    out = jnp.where(wide, dk * _LN2_HI - ((hfsq - (s * (hfsq + r) + dk * _LN2_LO)) - f),
                    dk * _LN2_HI - ((s * (f - r) - dk * _LN2_LO) - f))
    normal = (x >= _TINY) & (x < jnp.inf)
    return jnp.where(normal, out, jnp.where(
        x >= 0, jnp.where(x == jnp.inf, x, -jnp.inf), jnp.nan))


@log.defjvp
def _log_jvp(primals, tangents):
    (x,), (dx,) = primals, tangents
    y = log(x)
    return y, jnp.asarray(dx, y.dtype) / jnp.asarray(x, y.dtype)


def pow_positive(x, p):
    """x ** p for x > 0 (float64 array) and a real p, as exp(p log(x)) with ``log`` above:
    vectorisable; exactly 1 where x = 1; elsewhere within (|p log x| + 2) * 2.3e-16 relative
    of x ** p (the rounding of p log x, amplified by exp)."""
    return jnp.exp(p * log(x))


def pick(i, values):
    """``values[i]`` for a short static sequence of floats and an integer index of any shape
    (traced or not): unrolled selects, which vectorise across a batch of flights where a gather
    per flight does not. An index outside 0..len(values) - 1 gives ``values[0]``."""
    out = jnp.full(jnp.shape(i), float(values[0]))
    for j in range(1, len(values)):
        out = jnp.where(i == j, float(values[j]), out)
    return out
