"""The seed's three-layer NASA Glenn atmosphere (NASA Glenn Research Center, "Earth Atmosphere
Model", metric units), exactly as the seed report gives it (its Eqs. 3-5):

| layer | altitude h [m] | T [deg C] | p [kPa] |
|---|---|---|---|
| 0 troposphere | h < 11000 | 15.04 - 0.00649 h | 101.29 [(T + 273.1) / 288.08]^5.256 |
| 1 lower stratosphere | 11000 <= h < 25000 | -56.46 | 22.65 exp(1.73 - 0.000157 h) |
| 2 upper stratosphere | h >= 25000 | -131.21 + 0.00299 h | 2.488 [(T + 273.1) / 216.6]^-11.388 |

and rho = p / (0.2869 (T + 273.1)) [kg/m^3]. The model is discontinuous at 11 km (about 0.1 % in
pressure) and 25 km (about 1.6 %). The integrator therefore evaluates the layer it was told, not
the layer the altitude falls in (``density_in_layer``): each layer's formula is smooth and is
extended analytically a little past its boundaries, and the integrator switches the layer only at
located crossings, so no RK4 step straddles a jump.

Every layer is written as rho = exp(A + B h + N ln(T0 + L h)), so one evaluation costs one log and
one exp, whichever layer (the constants below are the report's, rearranged, not refitted).
"""

import math

import jax.numpy as jnp

from rocketjax.core import vecmath
from rocketjax.core.constants import STRATOPAUSE_M, TROPOPAUSE_M

_R_AIR = 0.2869  # specific gas constant in the fit's units [kJ/(kg K)]
_K = 273.1  # the fit's Celsius offset [K]

# (A, B [1/m], N, T0 [K], L [K/m]) per layer, with rho = exp(A + B h + N ln(T0 + L h)).
_LAYERS = (
    (math.log(101.29) - 5.256 * math.log(288.08) - math.log(_R_AIR), 0.0, 5.256 - 1.0,
     15.04 + _K, -0.00649),
    (math.log(22.65) + 1.73 - math.log(_R_AIR), -0.000157, -1.0, -56.46 + _K, 0.0),
    (math.log(2.488) + 11.388 * math.log(216.6) - math.log(_R_AIR), 0.0, -11.388 - 1.0,
     -131.21 + _K, 0.00299),
)

# Boundaries of each layer (lower, upper) [m]; the ground is the troposphere's lower event level.
LAYER_BOUNDS_M = ((0.0, TROPOPAUSE_M), (TROPOPAUSE_M, STRATOPAUSE_M), (STRATOPAUSE_M, math.inf))


def layer_of(alt_m):
    """Index of the layer that contains ``alt_m`` (0, 1 or 2; int32)."""
    return (jnp.asarray(alt_m >= TROPOPAUSE_M, jnp.int32)
            + jnp.asarray(alt_m >= STRATOPAUSE_M, jnp.int32))


def layer_constants(layer):
    """(A, B, N, T0, L) of ``layer`` for ``density_from_constants`` (select once, use often)."""
    return tuple(vecmath.pick(layer, [lay[i] for lay in _LAYERS]) for i in range(5))


def density_from_constants(alt_m, consts):
    """(rho [kg/m^3], d rho / d h [kg/m^4]) from the constants of one layer."""
    a, b, n, t0, lapse = consts
    temp_k = t0 + lapse * alt_m
    rho = jnp.exp(a + b * alt_m + n * vecmath.log(temp_k))
    return rho, rho * (b + n * lapse / temp_k)


def log_density_rate(alt_m):
    """d ln rho / dh [1/m] of the model at ``alt_m`` (the layer it is in): B + N L / (T0 + L h)."""
    _, b, n, t0, lapse = layer_constants(layer_of(alt_m))
    return b + n * lapse / (t0 + lapse * alt_m)


def density_in_layer(alt_m, layer):
    """Density [kg/m^3] from the formula of ``layer``, at any altitude (analytic extension).

    Args:
      alt_m: altitude above the sphere [m].
      layer: int layer index 0, 1, 2.
    Returns:
      (rho [kg/m^3], d rho / d h [kg/m^4]).
    """
    return density_from_constants(alt_m, layer_constants(layer))


def density(alt_m):
    """Density [kg/m^3] of the seed atmosphere at ``alt_m`` (the layer the altitude is in)."""
    return density_in_layer(alt_m, layer_of(alt_m))[0]


def temperature_pressure(alt_m):
    """(temperature [deg C], pressure [kPa]) of the seed model, literal form, for reports/tests."""
    t_tropo = 15.04 - 0.00649 * alt_m
    t_upper = -131.21 + 0.00299 * alt_m
    temp = jnp.where(alt_m < TROPOPAUSE_M, t_tropo,
                     jnp.where(alt_m < STRATOPAUSE_M, -56.46, t_upper))
    p_tropo = 101.29 * ((t_tropo + _K) / 288.08) ** 5.256
    p_lower = 22.65 * jnp.exp(1.73 - 0.000157 * alt_m)
    p_upper = 2.488 * ((t_upper + _K) / 216.6) ** -11.388
    p = jnp.where(alt_m < TROPOPAUSE_M, p_tropo, jnp.where(alt_m < STRATOPAUSE_M, p_lower, p_upper))
    return temp, p
