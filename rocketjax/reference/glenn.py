"""The seed report's three-layer NASA Glenn atmosphere, Eqs. (3)-(5), in plain Python floats.

The reference path's own copy, written from the report and shared with no JAX code.
"""

from __future__ import annotations

import math

from rocketjax.core.constants import STRATOPAUSE_M, TROPOPAUSE_M

__all__ = ["layer_of_altitude", "atmosphere_density_kgpm3"]


def layer_of_altitude(alt_m: float) -> int:
    """Atmosphere layer index of an altitude: 0 troposphere, 1 lower, 2 upper stratosphere."""
    if alt_m < TROPOPAUSE_M:
        return 0
    if alt_m < STRATOPAUSE_M:
        return 1
    return 2


def atmosphere_density_kgpm3(alt_m: float, layer: int) -> float:
    """Seed Eqs. (3)-(5), literal form, evaluated with the given layer's formula.

    Args:
      alt_m: altitude above the sphere [m].
      layer: 0 (h < 11 km, Eq. 5), 1 (11-25 km, Eq. 4) or 2 (h >= 25 km, Eq. 3).

    Returns:
      Air density [kg/m^3].
    """
    if layer == 0:
        temp_c = 15.04 - 0.00649 * alt_m
        if temp_c + 273.1 <= 0.0:  # the formula far past its layer (a trial stage): no air
            return 0.0
        p_kpa = 101.29 * ((temp_c + 273.1) / 288.08) ** 5.256
    elif layer == 1:
        temp_c = -56.46
        p_kpa = 22.65 * math.exp(1.73 - 0.000157 * alt_m)
    else:
        temp_c = -131.21 + 0.00299 * alt_m
        if temp_c + 273.1 <= 0.0:
            return 0.0
        p_kpa = 2.488 * ((temp_c + 273.1) / 216.6) ** -11.388
    return p_kpa / (0.2869 * (temp_c + 273.1))
