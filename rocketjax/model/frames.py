"""Frames of the seed's spherical-Earth model: LLA, topocentric horizon (east, north, up), ECEF, ECI.

Geocentric latitude on a sphere of radius ``R_EARTH_M`` (seed A.1); the topocentric-to-ECEF matrix
is the seed's Eq. (2) (A.2, A.3); ECI and ECEF differ by a rotation about z through the sidereal
angle ``theta`` (seed A.4, A.5). All functions are written for one point and work on JAX or NumPy
scalars; vmap them for many points.
"""

import jax.numpy as jnp

from rocketjax.core.constants import OMEGA_EARTH_RAD_S, R_EARTH_M


def lla_to_ecef(lat_rad, lon_rad, alt_m):
    """Geocentric latitude, longitude, altitude on the sphere to ECEF position.

    Returns:
      (3,) position in ECEF [m].
    """
    r = R_EARTH_M + alt_m
    clat = jnp.cos(lat_rad)
    return jnp.stack([r * clat * jnp.cos(lon_rad), r * clat * jnp.sin(lon_rad), r * jnp.sin(lat_rad)])


def ecef_to_lla(r_ecef_m):
    """ECEF position to (geocentric latitude [rad], longitude [rad] in (-pi, pi], altitude [m])."""
    x, y, z = r_ecef_m[..., 0], r_ecef_m[..., 1], r_ecef_m[..., 2]
    rho = jnp.hypot(x, y)
    return jnp.arctan2(z, rho), jnp.arctan2(y, x), jnp.hypot(rho, z) - R_EARTH_M


def enu_to_ecef_matrix(lat_rad, lon_rad):
    """Seed Eq. (2): columns are the local east, north, up unit vectors in ECEF. (3, 3)."""
    sl, cl = jnp.sin(lat_rad), jnp.cos(lat_rad)
    so, co = jnp.sin(lon_rad), jnp.cos(lon_rad)
    return jnp.array(
        [[-so, -sl * co, cl * co],
         [co, -sl * so, cl * so],
         [0.0 * sl, cl, sl]]
    )


def topocentric_vector(speed, azimuth_rad, elevation_rad):
    """Seed Eq. (1): a vector of length ``speed`` at azimuth (from north, clockwise) and elevation,
    in east/north/up components. (3,)."""
    ce = jnp.cos(elevation_rad)
    return jnp.stack([speed * ce * jnp.sin(azimuth_rad), speed * ce * jnp.cos(azimuth_rad),
                      speed * jnp.sin(elevation_rad)])


def rotation_z(theta_rad, r):
    """Rotate the vector ``r`` (..., 3) by +theta about z (ECEF to ECI at sidereal angle theta)."""
    c, s = jnp.cos(theta_rad), jnp.sin(theta_rad)
    x, y = r[..., 0], r[..., 1]
    return jnp.stack([c * x - s * y, s * x + c * y, r[..., 2]], axis=-1)


def ecef_to_eci(theta_rad, r_ecef_m, v_ecef_mps):
    """ECEF position and Earth-relative velocity to ECI at sidereal angle ``theta_rad`` (seed A.4).

    ``v_eci = R v_ecef + omega x r_eci``.
    """
    r_eci = rotation_z(theta_rad, r_ecef_m)
    v_eci = rotation_z(theta_rad, v_ecef_mps) + OMEGA_EARTH_RAD_S * jnp.stack(
        [-r_eci[..., 1], r_eci[..., 0], 0.0 * r_eci[..., 2]], axis=-1)
    return r_eci, v_eci


def eci_to_ecef(theta_rad, r_eci_m, v_eci_mps=None):
    """ECI to ECEF at sidereal angle ``theta_rad`` (seed A.5); velocity is Earth-relative."""
    r_ecef = rotation_z(-theta_rad, r_eci_m)
    if v_eci_mps is None:
        return r_ecef
    v_rel = v_eci_mps - OMEGA_EARTH_RAD_S * jnp.stack(
        [-r_eci_m[..., 1], r_eci_m[..., 0], 0.0 * r_eci_m[..., 2]], axis=-1)
    return r_ecef, rotation_z(-theta_rad, v_rel)


def central_angle_rad(r1, r2):
    """Angle between two position vectors, accurate at all separations (atan2 form). (...)."""
    c = jnp.cross(r1, r2)
    return jnp.arctan2(jnp.linalg.norm(c, axis=-1), jnp.sum(r1 * r2, axis=-1))


def safe_norm(x):
    """Euclidean norm over the last axis with a zero (not NaN) gradient at the origin."""
    s = jnp.sum(x * x, axis=-1)
    pos = s > 0
    return jnp.where(pos, jnp.sqrt(jnp.where(pos, s, 1.0)), 0.0)


def guarded_atan2(y, x, ok):
    """``arctan2(y, x)`` where ``ok``, else 0; the double ``where`` keeps gradients finite."""
    return jnp.where(ok, jnp.arctan2(jnp.where(ok, y, 0.0), jnp.where(ok, x, 1.0)), 0.0)
