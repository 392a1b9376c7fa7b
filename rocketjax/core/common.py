"""Small definitions shared across rocketjax: degrees, angle wrapping, landings, the local map.

The functions take Python floats, NumPy arrays or JAX arrays (traced or not) alike and return the
same kind, so the JAX kernels and the NumPy statistics share one implementation (the inverse map,
:func:`from_east_north_km`, is NumPy only). The local map is the azimuthal equidistant projection
on the sphere of radius ``R_EARTH_M`` (Snyder, "Map Projections: A Working Manual", USGS
Professional Paper 1395, section 25).
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np

from rocketjax.core.constants import R_EARTH_M
from rocketjax.core.status import IMPACT_POWERED, LANDED, NO_IMPACT, NO_LIFTOFF, ORBIT

__all__ = [
    "DEG",
    "R_EARTH_KM",
    "wrap_180_deg",
    "wrap_360_deg",
    "is_landed",
    "has_impact_point",
    "untrustworthy",
    "to_east_north_km",
    "from_east_north_km",
    "surface_distance_km",
]

DEG = math.pi / 180.0  # radians per degree
R_EARTH_KM = R_EARTH_M / 1e3


def wrap_180_deg(x):
    """Angle wrapped into [-180, 180) [deg]."""
    return (x + 180.0) % 360.0 - 180.0


def wrap_360_deg(x):
    """Angle wrapped into [0, 360) [deg]."""
    return x % 360.0


def is_landed(status):
    """Whether a flight landed: status ``landed`` only (it came down after burnout).

    The footprint statistics, ellipses, plotted and exported landing points, ``n_landed``, the
    linear footprint's mean-input flight and the targeting iteration use this one; a flight
    flagged ``inaccurate`` is not landed.
    """
    return status == LANDED


def has_impact_point(status):
    """Whether a flight has a ground impact point: status ``landed`` or ``impact_powered``.

    Its landing latitude, longitude and range are kept (the runner sets them to NaN otherwise)
    and its landing Jacobian is finite (``batch_jacobian``). The other statuses have none:
    ``no_impact``, ``nonfinite``, ``step_limit``, and ``inaccurate`` (the integration failed its
    own check or its error estimate: no trustworthy landing point). The targeting iteration
    accepts coasting landings only (:func:`is_landed`).
    """
    return (status == LANDED) | (status == IMPACT_POWERED)


def untrustworthy(status):
    """Whether a flight has no trustworthy outcome: no ground impact point
    (:func:`has_impact_point`) and none of the outcomes that come down nowhere (``no_impact``
    within the horizon, ``orbit``, ``no_liftoff``): not flown, ``nonfinite``, ``step_limit``,
    ``inaccurate``. The hazard zones count these samples unknown."""
    return ~has_impact_point(status) & (status != NO_IMPACT) & (status != ORBIT) & (
        status != NO_LIFTOFF)


def _xp(*xs):
    """``jax.numpy`` when any argument is a JAX array (or tracer), else ``numpy``."""
    return jnp if any(isinstance(x, jax.Array) for x in xs) else np


def to_east_north_km(lat_deg, lon_deg, lat0_deg, lon0_deg):
    """Azimuthal equidistant (east, north) [km] of points about the centre (lat0, lon0) [deg].

    The length of (east, north) is the great-circle distance from the centre and its direction
    the initial bearing; exact at any distance short of the antipode, and smooth (so
    differentiable) at the centre itself: (east, north) = R c / sin(c) (u . e, u . n) for the
    unit vector u of the point, e and n the centre's east and north, c the central angle. The
    antipode maps to (0, pi R).
    """
    xp = _xp(lat_deg, lon_deg, lat0_deg, lon0_deg)
    la, dlo = lat_deg * DEG, (lon_deg - lon0_deg) * DEG
    la0 = lat0_deg * DEG
    east = xp.cos(la) * xp.sin(dlo)
    north = xp.cos(la0) * xp.sin(la) - xp.sin(la0) * xp.cos(la) * xp.cos(dlo)
    up = xp.sin(la0) * xp.sin(la) + xp.cos(la0) * xp.cos(la) * xp.cos(dlo)
    s2 = east * east + north * north
    small = s2 < 1e-24  # at the centre (or its antipode, taken as due north)
    s = xp.sqrt(xp.where(small, 1.0, s2))
    scale = R_EARTH_KM * xp.where(small, 1.0 + s2 / 6.0, xp.arctan2(s, up) / s)
    antipode = small & (up < 0.0)
    return (xp.where(antipode, 0.0, scale * east),
            xp.where(antipode, math.pi * R_EARTH_KM, scale * north))


def from_east_north_km(east_km, north_km, lat0_deg, lon0_deg):
    """Inverse of :func:`to_east_north_km` (NumPy): (lat, lon) [deg], lon in [-180, 180)."""
    e, n = np.asarray(east_km, np.float64), np.asarray(north_km, np.float64)
    c = np.hypot(e, n) / R_EARTH_KM
    b = np.arctan2(e, n)
    la0, lo0 = lat0_deg * DEG, lon0_deg * DEG
    sin_la = math.sin(la0) * np.cos(c) + math.cos(la0) * np.sin(c) * np.cos(b)
    la = np.arcsin(np.clip(sin_la, -1.0, 1.0))
    lo = lo0 + np.arctan2(np.sin(b) * np.sin(c) * math.cos(la0),
                          np.cos(c) - math.sin(la0) * np.sin(la))
    lo = (lo + math.pi) % (2 * math.pi) - math.pi
    return la / DEG, lo / DEG


def surface_distance_km(lat0_deg, lon0_deg, lat_deg, lon_deg):
    """Great-circle distance [km] from the point (lat0, lon0) to each (lat, lon) [deg]: the
    radius of :func:`to_east_north_km`, accurate at all separations."""
    xp = _xp(lat0_deg, lon0_deg, lat_deg, lon_deg)
    return xp.hypot(*to_east_north_km(lat_deg, lon_deg, lat0_deg, lon0_deg))
