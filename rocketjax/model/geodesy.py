"""The WGS 84 Earth in JAX: geodetic coordinates, local geodetic frame, J2 gravity, geodesics.

Model (constants in ``constants``: ``WGS84_A_M``, ``WGS84_F``, ``WGS84_GM_M3_S2``, ``WGS84_J2``):

* The WGS 84 ellipsoid (NIMA TR8350.2). Geodetic latitude ``lat`` is the angle between the
  ellipsoid normal and the equator; height ``h`` is measured along the normal above the ellipsoid
  (not above the geoid). With N = a / sqrt(1 - e^2 sin^2 lat), the prime-vertical radius,
  ``r_ecef = ((N + h) cos lat cos lon, (N + h) cos lat sin lon, (N (1 - e^2) + h) sin lat)``.
* ``ecef_to_geodetic``: the closed form of H. Vermeille, "An analytical method to transform
  geocentric into geodetic coordinates", J. Geodesy 85, 105-117 (2011), in its form for points
  outside the evolute of the meridian ellipse (a small curve within a e^2 = 43 km of the centre):
  the whole flight domain. No iteration: exact to rounding.
* ``geodetic_height_m`` and ``vertical`` (the in-kernel height): one step of B. R. Bowring's
  iteration ("Transformation from spatial to geographical coordinates", Survey Review 23, 323-327,
  1976) from the reduced latitude of the point gives the normal direction, then the height is the
  distance from the point to the tangent plane of the ellipsoid at that normal,
  ``h = rho cos lat + z sin lat - a sqrt(1 - e^2 sin^2 lat)`` (rho = sqrt(x^2 + y^2)). That
  distance is stationary in ``lat`` at the exact latitude (and never above the exact height), so
  its error is second order, about (|r| / 2) dlat^2 for a latitude error dlat: Bowring's single
  step leaves dlat below 1e-8 rad from the surface to 1e8 m from the centre (below 1e-7 rad down
  to 3,000 km below the surface), so the height is exact to rounding (far below 0.1 mm) over that
  whole range. A second Bowring step makes the normal itself exact to rounding too (for h', h''
  and the local frame). Everything is written in rho^2 = x^2 + y^2 and cos(lat) / rho, so nothing
  divides by rho and the poles need no special case.
* Time derivatives of the height along a trajectory: the gradient of h is the unit normal ``up``
  at the foot point, so ``h' = up . v``; its Hessian has the eigenvalues 1 / (M + h) (north) and
  1 / (N + h) (east), M = a (1 - e^2) / W^3 the meridional radius, so
  ``h'' = up . a + (|v|^2 - h'^2) / (M + h) + v_east^2 (1 / (N + h) - 1 / (M + h))``. The
  ellipsoid is symmetric about the rotation axis, so all of these take ECI or ECEF vectors alike
  (inertial position, velocity and acceleration give the inertial h', h'').
* Local geodetic frame: east, north, up with up the ellipsoid normal, as a (3, 3) matrix whose
  columns are those unit vectors (the form of ``frames.enu_to_ecef_matrix``), from (lat, lon) or
  straight from a position without trigonometry. At the poles (rho = 0) east is taken as it is at
  longitude 0 (the longitude ``ecef_to_geodetic`` returns there).
* Gravity: point mass plus the J2 zonal term, gradient of
  ``V = GM / r (1 - J2 (a / r)^2 (3 (z / r)^2 - 1) / 2)``, in any frame whose z is the rotation
  axis (no centrifugal term: the equations of motion are inertial).
* ``geodesic_inverse``: the shortest path on the ellipsoid, a port of C. F. F. Karney,
  "Algorithms for geodesics", J. Geodesy 87, 43-55 (2013), as GeographicLib 2.x implements it
  (series to order 6 in the third flattening, the astroid starting guess for nearly antipodal
  points, Newton's method on the azimuth with bisection as the fallback), with every branch as a
  ``jnp.where`` and a fixed number of Newton iterations (``GEODESIC_ITERATIONS``). Its derivatives
  are not traced through the iteration: they are the first variations of the geodesic (distance:
  the unit tangents at the ends; azimuths: through the reduced length m12 and the geodesic scales
  M12, M21 of Karney's paper), supplied by ``jax.custom_jvp``.

All JAX functions are written for one point (positions as (3,) arrays; most also broadcast over
leading axes) and are pure: jit them, vmap them, differentiate them. Host-side helpers (NumPy and
geographiclib: geodesic distances, the azimuthal-equidistant projection) are in
``geodesy_host``; the independent reference versions are in ``reference_earth``.
"""

import math
from typing import NamedTuple

import jax
import jax.numpy as jnp
from jax import lax

from rocketjax.core.constants import (
    R_EARTH_M,
    WGS84_A_M,
    WGS84_B_M,
    WGS84_E2,
    WGS84_F,
    WGS84_GM_M3_S2,
    WGS84_J2,
)

_A = WGS84_A_M
_B = WGS84_B_M
_E2 = WGS84_E2
_EP2 = WGS84_E2 / (1.0 - WGS84_E2)  # second eccentricity squared
_E4 = WGS84_E2 * WGS84_E2

# ---------------------------------------------------------------------------------------------
# Geodetic coordinates
# ---------------------------------------------------------------------------------------------


def geodetic_to_ecef(lat_rad, lon_rad, h_m):
    """Geodetic latitude, longitude, height above the WGS 84 ellipsoid to ECEF position.

    Args:
      lat_rad: geodetic latitude [rad].
      lon_rad: longitude [rad].
      h_m: height above the ellipsoid along its normal [m].
    Returns:
      (3,) position in ECEF [m].
    """
    sl, cl = jnp.sin(lat_rad), jnp.cos(lat_rad)
    n = _A / jnp.sqrt(1.0 - _E2 * sl * sl)
    rc = (n + h_m) * cl
    return jnp.stack([rc * jnp.cos(lon_rad), rc * jnp.sin(lon_rad), (n * (1.0 - _E2) + h_m) * sl])


def _xyz(v):
    """(x, y, z) of a vector: a 3-tuple of components (as the flight kernel keeps its state,
    one scalar each) or an array whose last axis holds them."""
    if isinstance(v, (tuple, list)):
        return tuple(v)
    return v[..., 0], v[..., 1], v[..., 2]


def _vec(x, y, z, like):
    """The vector in the form of ``like``: a tuple for a tuple, else stacked on the last axis."""
    return (x, y, z) if isinstance(like, (tuple, list)) else jnp.stack([x, y, z], axis=-1)


def _guarded_sqrt(s):
    """sqrt(s) for s >= 0 with a zero (not infinite) derivative at s = 0."""
    pos = s > 0
    return jnp.where(pos, jnp.sqrt(jnp.where(pos, s, 1.0)), 0.0)


def ecef_to_geodetic(r_ecef_m):
    """ECEF position to (geodetic latitude [rad], longitude [rad] in (-pi, pi], height [m]).

    Vermeille's closed form (module docstring): exact to rounding for every point outside the
    evolute of the meridian ellipse (a curve within a e^2 = 43 km of the centre), so for every
    position a flight can reach. Longitude is 0 on the axis. Finite derivatives everywhere in
    that domain; on the axis the latitude and longitude, which have no derivative there, get 0
    for their derivatives across the axis.

    Args:
      r_ecef_m: (3,) position in ECEF (or ECI: then the longitude is the inertial one) [m].
    """
    x, y, z = r_ecef_m[..., 0], r_ecef_m[..., 1], r_ecef_m[..., 2]
    rho2 = x * x + y * y
    p = rho2 / (_A * _A)
    q = (1.0 - _E2) / (_A * _A) * z * z
    r = (p + q - _E4) / 6.0
    s = 0.25 * _E4 * p * q
    r2 = r * r
    r3 = r * r2
    # u = r (1 + t + 1 / t), t^3 = 1 + s / r^3 + sqrt(...): written with T = r t. T + r^2 / T is
    # even in the square root, so the guard (zero derivative at s = 0: axis, equator) is exact.
    t = jnp.cbrt(s + r3 + _guarded_sqrt(s * (s + 2.0 * r3)))
    u = r + t + r2 / t
    v = jnp.sqrt(u * u + _E4 * q)
    uv = u + v
    w = _E2 * (uv - q) / (2.0 * v)
    k = uv / (jnp.sqrt(uv + w * w) + w)
    rho = _guarded_sqrt(rho2)
    d = k * rho / (k + _E2)
    dz = jnp.sqrt(d * d + z * z)
    h = (k + _E2 - 1.0) / k * dz
    lat = jnp.arctan2(z, d)
    on_axis = rho2 > 0
    lon = jnp.where(on_axis, jnp.arctan2(jnp.where(on_axis, y, 0.0), jnp.where(on_axis, x, 1.0)),
                    0.0)
    return lat, lon, h


class Vertical(NamedTuple):
    """The local vertical at a point: its geodetic height and normal (see ``vertical``).

    ``up = (x c, y c, sin_lat)`` with ``c = cos_lat_per_rho``; ``cos_lat = rho c``.
    """

    h_m: jax.Array  # height above the ellipsoid [m]
    sin_lat: jax.Array  # sine of the geodetic latitude [-]
    cos_lat_per_rho: jax.Array  # cos(lat) / sqrt(x^2 + y^2) [1/m], finite on the axis
    w: jax.Array  # sqrt(1 - e^2 sin^2 lat) [-]; N = a / w, M = a (1 - e^2) / w^3


def vertical(r_m, steps=2):
    """Geodetic height and ellipsoid normal of a position: the in-kernel computation.

    Bowring steps for the normal, then the tangent-plane distance (module docstring), all without
    trigonometry and without dividing by rho, so the poles need no special case and the
    derivatives are finite everywhere. ``steps`` (static): 1 gives the height exact to rounding
    but the normal (``sin_lat``, ``cos_lat_per_rho``) only to within 1e-8 rad above the surface
    (1e-11 rad up to 100 km); 2 gives both exact to rounding. Valid from 3,000 km below the
    surface to 1e8 m from the centre. Cost: 2 rsqrt + 1 sqrt + 30 multiply/adds for one step,
    3 rsqrt + 1 sqrt + 49 for two; no division, no trigonometry. The sphere's ``|r| - R`` is
    1 sqrt + 6.

    Args:
      r_m: (..., 3) position in ECEF or ECI [m] (the z axis is the rotation axis).
      steps: 1 or 2 Bowring steps (Python int).
    Returns:
      ``Vertical``.
    """
    x, y, z = _xyz(r_m)
    rho2 = x * x + y * y
    z2 = z * z
    # Reduced latitude beta of the point: tan(beta) = a z / (b rho); 1 / q^3 with q^2 below.
    iq = lax.rsqrt((_A * _A) * z2 + (_B * _B) * rho2)
    iq3 = iq * iq * iq
    # Bowring: tan(lat) = (z + e'^2 b sin^3 beta) / (rho - e^2 a cos^3 beta) = zn / (rho pn).
    zn = z * (1.0 + (_EP2 * _B * _A ** 3) * z2 * iq3)
    pn = 1.0 - (_E2 * _A * _B ** 3) * rho2 * iq3
    for _ in range(steps - 1):
        # Again from tan(beta) = (b / a) tan(lat): sin(beta) ~ b zn, cos(beta) ~ a rho pn.
        iq = lax.rsqrt((_B * _B) * zn * zn + (_A * _A) * rho2 * pn * pn)
        iq3 = iq * iq * iq
        zn, pn = (z + (_EP2 * _B ** 4) * zn * zn * zn * iq3,
                  1.0 - (_E2 * _A ** 4) * rho2 * pn * pn * pn * iq3)
    idn = lax.rsqrt(zn * zn + rho2 * pn * pn)
    s = zn * idn  # sin(lat)
    c = pn * idn  # cos(lat) / rho
    w = jnp.sqrt(1.0 - _E2 * s * s)
    h = rho2 * c + z * s - _A * w
    return Vertical(h, s, c, w)


def geodetic_height_m(r_m):
    """Height above the WGS 84 ellipsoid [m] of a position in ECEF or ECI (one Bowring step).

    The in-kernel height (atmosphere, winds, events): 2 rsqrt + 1 sqrt + 30 multiply/adds, no
    division, no trigonometry; exact to rounding from 3,000 km below the surface to 1e8 m from the
    centre (module docstring). Args: ``r_m`` (..., 3) [m].
    """
    return vertical(r_m, steps=1).h_m


def up_vector(r_m, steps=2):
    """Unit ellipsoid normal ``up`` at a position, in the frame of ``r_m`` (ECEF or ECI). (..., 3).

    ``steps`` as in ``vertical`` (2: exact to rounding)."""
    vt = vertical(r_m, steps)
    c = vt.cos_lat_per_rho
    x, y, _ = _xyz(r_m)
    return _vec(x * c, y * c, vt.sin_lat, r_m)


def height_derivatives(r_m, v_mps, a_mps2, steps=2):
    """Height above the ellipsoid and its first two time derivatives along a trajectory.

    ``h' = up . v`` and ``h'' = up . a + v_t^2 / (M + h) - v_east^2 (N - M) / ((N + h) (M + h))``
    (module docstring), with v_t^2 = |v|^2 - h'^2 and v_east^2 (N - M) computed as
    ``(x vy - y vx)^2 a e^2 (cos(lat) / rho)^2 / w^3``, which stays finite on the axis. The
    integrator's crossing prediction h + h' tau + h'' tau^2 / 2 needs exactly these. Cost beyond
    ``vertical``: 2 divisions + about 40 multiply/adds. For h' alone see ``height_rate_mps``.
    With ``steps=1`` (``vertical``) h' and h'' carry a relative error up to the normal's 1e-8
    rad (1e-11 rad below 100 km); the default 2 makes them exact to rounding.

    Args:
      r_m: (..., 3) position [m]; v_mps: velocity [m/s]; a_mps2: acceleration [m/s^2]; all in one
        frame with z along the rotation axis: ECI (inertial v and a give the inertial h', h'') or
        ECEF (Earth-relative ones).
      steps: Bowring steps, as in ``vertical``.
    Returns:
      (h [m], h' [m/s], h'' [m/s^2]).
    """
    vt = vertical(r_m, steps)
    x, y, _ = _xyz(r_m)
    vx, vy, vz = _xyz(v_mps)
    ax, ay, az = _xyz(a_mps2)
    c, s = vt.cos_lat_per_rho, vt.sin_lat
    hdot = c * (x * vx + y * vy) + s * vz
    hacc = c * (x * ax + y * ay) + s * az
    iw = 1.0 / vt.w
    w3 = vt.w * vt.w * vt.w
    n_h = _A * iw + vt.h_m  # N + h
    m_h = (_A * (1.0 - _E2)) * iw * iw * iw + vt.h_m  # M + h
    vt2 = vx * vx + vy * vy + vz * vz - hdot * hdot  # horizontal speed squared
    lz = x * vy - y * vx  # rho * v_east
    # h'' = hacc + vt2 / (M + h) - v_east^2 (N - M) / ((N + h)(M + h)), N - M = a e^2 cos^2 / w^3
    num = vt2 * w3 * n_h - lz * lz * (_A * _E2) * c * c
    hddot = hacc + num / (w3 * n_h * m_h)
    return vt.h_m, hdot, hddot


def height_rate_mps(r_m, v_mps, steps=2):
    """Time derivative of the height above the ellipsoid, ``up . v`` [m/s] (frames and ``steps``
    as in ``height_derivatives``). Cost beyond ``vertical``: 5 multiply/adds."""
    vt = vertical(r_m, steps)
    x, y, _ = _xyz(r_m)
    vx, vy, vz = _xyz(v_mps)
    return vt.cos_lat_per_rho * (x * vx + y * vy) + vt.sin_lat * vz


# ---------------------------------------------------------------------------------------------
# Local geodetic frame
# ---------------------------------------------------------------------------------------------


def enu_to_ecef_matrix(lat_rad, lon_rad):
    """Local geodetic frame at (geodetic lat, lon): columns east, north, up (the ellipsoid normal)
    in ECEF. (3, 3); ``enu_to_ecef_matrix(lat, lon) @ v_enu`` is ``v_ecef``."""
    sl, cl = jnp.sin(lat_rad), jnp.cos(lat_rad)
    so, co = jnp.sin(lon_rad), jnp.cos(lon_rad)
    return jnp.array(
        [[-so, -sl * co, cl * co],
         [co, -sl * so, cl * so],
         [0.0 * sl, cl, sl]]
    )


def enu_axes(r_m, steps=2, vt=None):
    """Local geodetic east, north, up unit vectors at a position, without trigonometry.

    ``east = z_hat x r / |z_hat x r|``, ``up`` the ellipsoid normal (``vertical``),
    ``north = up x east``, all in the frame of ``r_m`` (ECI for inertial winds, or ECEF). On the
    axis east is (0, 1, 0), the east of longitude 0, with finite derivatives. Cost beyond
    ``vertical``: 1 rsqrt + about 10 multiply/adds.

    Args:
      r_m: (..., 3) position in ECEF or ECI [m].
      steps: Bowring steps, as in ``vertical`` (1 leaves the axes within 1e-8 rad, 1e-11 rad below
        100 km, which is plenty for winds).
      vt: the ``vertical(r_m, steps)`` already computed, if any (then ``steps`` is not used).
    Returns:
      (east, north, up), each (..., 3).
    """
    vt = vertical(r_m, steps) if vt is None else vt
    x, y, _ = _xyz(r_m)
    rho2 = x * x + y * y
    off = rho2 > 0
    irho = jnp.where(off, lax.rsqrt(jnp.where(off, rho2, 1.0)), 0.0)
    clon = jnp.where(off, x * irho, 1.0)
    slon = jnp.where(off, y * irho, 0.0)
    s = vt.sin_lat
    cl = rho2 * vt.cos_lat_per_rho * irho  # cos(lat) = rho c
    east = _vec(-slon, clon, 0.0 * s, r_m)
    north = _vec(-s * clon, -s * slon, cl, r_m)
    up = _vec(cl * clon, cl * slon, s, r_m)
    return east, north, up


def horizontal_vector(r_m, east, north, steps=1, vt=None):
    """``east * e_hat + north * n_hat`` at a position, in the frame of ``r_m``: e.g. the wind
    velocity in ECI from its east and north components (``enu_axes`` without building the axes).

    Args:
      r_m: (..., 3) position in ECEF or ECI [m].
      east, north: components along the local east and north (any unit, e.g. [m/s]).
      steps, vt: as in ``enu_axes`` (default one Bowring step).
    Returns:
      (..., 3) vector in the frame of ``r_m``.
    """
    e, n, _ = enu_axes(r_m, steps, vt)
    return e * jnp.expand_dims(east, -1) + n * jnp.expand_dims(north, -1)


def enu_matrix(r_m, steps=2):
    """Local geodetic frame at a position, without trigonometry, as the (3, 3) matrix whose columns
    are east, north, up (``enu_axes``): local ENU to the frame of ``r_m`` (ECEF or ECI)."""
    return jnp.stack(enu_axes(r_m, steps), axis=-1)


# ---------------------------------------------------------------------------------------------
# Gravity
# ---------------------------------------------------------------------------------------------


def potential_j2(r_m):
    """Gravitational potential of point mass + J2 [m^2/s^2], positive, gravity = its gradient.

    ``V = GM / r (1 - J2 (a / r)^2 (3 (z / r)^2 - 1) / 2)``. Args: ``r_m`` (..., 3) [m], z along
    the rotation axis.
    """
    x, y, z = _xyz(r_m)
    r2 = x * x + y * y + z * z
    r = jnp.sqrt(r2)
    return WGS84_GM_M3_S2 / r * (1.0 - WGS84_J2 * _A * _A / r2 * (1.5 * z * z / r2 - 0.5))


def gravity_j2(r_m):
    """Gravitational acceleration of point mass + J2 (reference radius a) [m/s^2]. (..., 3).

    ``g = -GM r / r^3 - 3/2 J2 GM a^2 / r^5 (x (1 - 5 z^2/r^2), y (1 - 5 z^2/r^2),
    z (3 - 5 z^2/r^2))``, in ECI or ECEF (any frame whose z is the rotation axis; no centrifugal
    term). Cost: 1 sqrt + 1 division + 25 multiply/adds (the point mass alone: the same roots
    and 9). (Written with one sqrt and one division rather than ``lax.rsqrt``, whose XLA CPU code
    is slower here.)

    Args:
      r_m: (..., 3) position [m].
    """
    x, y, z = _xyz(r_m)
    r2 = x * x + y * y + z * z
    r = jnp.sqrt(r2)
    ir3 = 1.0 / (r2 * r)
    ir2 = ir3 * r
    gm_r3 = WGS84_GM_M3_S2 * ir3
    k = (1.5 * WGS84_J2 * _A * _A) * ir2
    t = 5.0 * z * z * ir2
    fxy = -gm_r3 * (1.0 + k * (1.0 - t))
    fz = -gm_r3 * (1.0 + k * (3.0 - t))
    return _vec(fxy * x, fxy * y, fz * z, r_m)


# ---------------------------------------------------------------------------------------------
# Geodesics (port of Karney 2013 / GeographicLib's Geodesic.Inverse; degrees inside, as there)
# ---------------------------------------------------------------------------------------------

# Fixed Newton/bisection iterations of geodesic_inverse (GeographicLib: at most 20 Newton steps).
GEODESIC_ITERATIONS = 20

_F = WGS84_F
_F1 = 1.0 - WGS84_F
_N3 = WGS84_F / (2.0 - WGS84_F)  # third flattening
_ORDER = 6
_MAXIT1 = 20  # GeographicLib: Newton iterations before it falls back on bisection only
_TINY = math.sqrt(2.2250738585072014e-308)
_TOL0 = 2.220446049250313e-16
_TOL1 = 200.0 * _TOL0
_TOL2 = math.sqrt(_TOL0)
_TOLB = _TOL0
_XTHRESH = 1000.0 * _TOL2
_ETOL2 = 0.1 * _TOL2 / math.sqrt(max(0.001, abs(_F)) * min(1.0, 1.0 - _F / 2.0) / 2.0)
_DEG = math.pi / 180.0


def _polyval(coeffs, x):
    """Horner evaluation of coeffs[0] x^n + ... + coeffs[n] (coefficients are Python floats)."""
    y = coeffs[0] + 0.0 * x
    for c in coeffs[1:]:
        y = y * x + c
    return y


def _poly_table(coeff, counts):
    """Split one of Karney's packed coefficient tables: each entry is m + 1 polynomial
    coefficients and a divisor; returns the list of (coefficients / divisor)."""
    out, o = [], 0
    for m in counts:
        out.append([c / coeff[o + m + 1] for c in coeff[o:o + m + 1]])
        o += m + 2
    return out


def _host_polyval(c, x):
    y = 0.0
    for ci in c:
        y = y * x + ci
    return y


# A3 and C3 coefficients as polynomials in the third flattening n (Karney 2013, eqs. 24-25; the
# tables of GeographicLib's _A3coeff/_C3coeff), evaluated once for WGS 84.
_A3_COEFF = [-3, 128, -2, -3, 64, -1, -3, -1, 16, 3, -1, -2, 8, 1, -1, 2, 1, 1]
_C3_COEFF = [3, 128, 2, 5, 128, -1, 3, 3, 64, -1, 0, 1, 8, -1, 1, 4, 5, 256, 1, 3, 128, -3, -2, 3,
             64, 1, -3, 2, 32, 7, 512, -10, 9, 384, 5, -9, 5, 192, 7, 512, -14, 7, 512, 21, 2560]


def _a3x():
    counts = [min(_ORDER - j - 1, j) for j in range(_ORDER - 1, -1, -1)]
    return [_host_polyval(p, _N3) for p in _poly_table(_A3_COEFF, counts)]


def _c3x():
    counts = [min(_ORDER - j - 1, j)
              for ll in range(1, _ORDER) for j in range(_ORDER - 1, ll - 1, -1)]
    return [_host_polyval(p, _N3) for p in _poly_table(_C3_COEFF, counts)]


_A3X = _a3x()  # coefficients of eps^5 .. eps^0 of A3
_C3X = _c3x()

# C1, C1', C2 series in eps (Karney 2013, eqs. 17, 18, 42, 43), order 6.
_C1_COEFF = [-1, 6, -16, 32, -9, 64, -128, 2048, 9, -16, 768, 3, -5, 512, -7, 1280, -7, 2048]
_C2_COEFF = [1, 2, 16, 32, 35, 64, 384, 2048, 15, 80, 768, 7, 35, 512, 63, 1280, 77, 2048]
_C12_COUNTS = [(_ORDER - ll) // 2 for ll in range(1, _ORDER + 1)]
_C1_POLYS = _poly_table(_C1_COEFF, _C12_COUNTS)
_C2_POLYS = _poly_table(_C2_COEFF, _C12_COUNTS)


def _a1m1(eps):
    t = _polyval([1 / 256, 4 / 256, 64 / 256, 0.0], eps * eps)
    return (t + eps) / (1.0 - eps)


def _a2m1(eps):
    t = _polyval([-11 / 256, -28 / 256, -192 / 256, 0.0], eps * eps)
    return (t - eps) / (1.0 + eps)


def _c_series(polys, eps):
    """[None, c1, ..., c6] with c_l = eps^l poly_l(eps^2)."""
    eps2 = eps * eps
    out, d = [None], eps
    for p in polys:
        out.append(d * _polyval(p, eps2))
        d = d * eps
    return out


def _a3f(eps):
    return _polyval(_A3X, eps)


def _c3f(eps):
    """[None, c1, ..., c5] of the C3 series."""
    out, o, mult = [None], 0, 1.0
    for ll in range(1, _ORDER):
        m = _ORDER - ll - 1
        mult = mult * eps
        out.append(mult * _polyval(_C3X[o:o + m + 1], eps))
        o += m + 1
    return out


def _sin_series(sinx, cosx, c):
    """Clenshaw sum of c[l] sin(2 l x), l = 1 .. len(c) - 1 (c[0] unused)."""
    k = len(c)
    n = k - 1
    ar = 2.0 * (cosx - sinx) * (cosx + sinx)
    y0, y1 = 0.0 * sinx, 0.0 * sinx
    if n & 1:
        k -= 1
        y0 = y0 + c[k]
    for _ in range(n // 2):
        k -= 1
        y1 = ar * y0 - y1 + c[k]
        k -= 1
        y0 = ar * y1 - y0 + c[k]
    return 2.0 * sinx * cosx * y0


def _norm2(x, y):
    r = jnp.hypot(x, y)
    return x / r, y / r


def _ang_round(x):
    z = 1.0 / 16.0
    y = jnp.abs(x)
    y = jnp.where(y < z, z - (z - y), y)
    return jnp.copysign(y, x)


def _remainder360(x):
    """IEEE remainder of x / 360, in [-180, 180]."""
    return x - 360.0 * jnp.round(x / 360.0)


def _two_sum(u, v):
    s = u + v
    up = s - v
    vpp = s - up
    up = up - u
    vpp = vpp - v
    t = jnp.where(s == 0, s, 0.0 - (up + vpp))
    return s, t


def _ang_diff(x, y):
    """(d, t): y - x reduced to [-180, 180] as the exact sum d + t (GeographicLib AngDiff)."""
    d, t = _two_sum(_remainder360(-x), _remainder360(y))
    d, t = _two_sum(_remainder360(d), t)
    edge = (d == 0) | (jnp.abs(d) == 180.0)
    d = jnp.where(edge, jnp.copysign(d, jnp.where(t == 0, y - x, -t)), d)
    return d, t


def _quadrant(s, c, q):
    q = q.astype(jnp.int32) % 4
    s2 = jnp.where(q == 1, c, jnp.where(q == 2, -s, jnp.where(q == 3, -c, s)))
    c2 = jnp.where(q == 1, -s, jnp.where(q == 2, -c, jnp.where(q == 3, s, c)))
    return s2, c2


def _sincosd(x):
    r = jnp.fmod(x, 360.0)
    q = jnp.round(r / 90.0)
    r = (r - 90.0 * q) * _DEG
    s, c = _quadrant(jnp.sin(r), jnp.cos(r), q)
    c = c + 0.0
    s = jnp.where(s == 0, jnp.copysign(s, x), s)
    return s, c


def _sincosde(x, t):
    q = jnp.round(x / 90.0)
    r = _ang_round((x - 90.0 * q) + t) * _DEG
    s, c = _quadrant(jnp.sin(r), jnp.cos(r), q)
    c = c + 0.0
    s = jnp.where(s == 0, jnp.copysign(s, x), s)
    return s, c


def _lengths(eps, sig12, ssig1, csig1, dn1, ssig2, csig2, dn2, cbet1, cbet2, reduced_only=False):
    """(s12 / b, m12 / b, M12, M21) (Karney 2013 eqs. 38, 39, 40, 41; GeographicLib _Lengths).

    ``reduced_only``: the variant for Newton's derivative (m12 / b only, one combined series).
    """
    a1 = _a1m1(eps)
    c1a = _c_series(_C1_POLYS, eps)
    a2 = _a2m1(eps)
    c2a = _c_series(_C2_POLYS, eps)
    m0x = a1 - a2
    a2 = 1.0 + a2
    a1 = 1.0 + a1
    if reduced_only:
        c = [None] + [a1 * c1a[ll] - a2 * c2a[ll] for ll in range(1, _ORDER + 1)]
        j12 = m0x * sig12 + (_sin_series(ssig2, csig2, c) - _sin_series(ssig1, csig1, c))
        m12b = dn2 * (csig1 * ssig2) - dn1 * (ssig1 * csig2) - csig1 * csig2 * j12
        return m12b
    b1 = _sin_series(ssig2, csig2, c1a) - _sin_series(ssig1, csig1, c1a)
    s12b = a1 * (sig12 + b1)
    b2 = _sin_series(ssig2, csig2, c2a) - _sin_series(ssig1, csig1, c2a)
    j12 = m0x * sig12 + (a1 * b1 - a2 * b2)
    m12b = dn2 * (csig1 * ssig2) - dn1 * (ssig1 * csig2) - csig1 * csig2 * j12
    csig12 = csig1 * csig2 + ssig1 * ssig2
    t = _EP2 * (cbet1 - cbet2) * (cbet1 + cbet2) / (dn1 + dn2)
    m12s = csig12 + (t * ssig2 - csig2 * j12) * ssig1 / dn1
    m21s = csig12 - (t * ssig1 - csig1 * j12) * ssig2 / dn2
    return s12b, m12b, m12s, m21s


def _astroid(x, y):
    """Positive root k of k^4 + 2 k^3 - (x^2 + y^2 - 1) k^2 - 2 y^2 k - y^2 = 0."""
    p = x * x
    q = y * y
    r = (p + q - 1.0) / 6.0
    regular = ~((q == 0) & (r <= 0))
    s = p * q / 4.0
    r2 = r * r
    r3 = r * r2
    disc = s * (s + 2.0 * r3)
    t3 = s + r3
    sq = jnp.sqrt(jnp.maximum(disc, 0.0))
    t3 = t3 + jnp.where(t3 < 0, -sq, sq)
    t = jnp.cbrt(t3)
    u_pos = r + t + jnp.where(t != 0, r2 / jnp.where(t != 0, t, 1.0), 0.0)
    ang = jnp.arctan2(jnp.sqrt(jnp.maximum(-disc, 0.0)), -(s + r3))
    u_neg = r + 2.0 * r * jnp.cos(ang / 3.0)
    u = jnp.where(disc >= 0, u_pos, u_neg)
    v = jnp.sqrt(u * u + q)
    uv = jnp.where(u < 0, q / (v - u), u + v)
    w = (uv - q) / (2.0 * v)
    k = uv / (jnp.sqrt(uv + w * w) + w)
    return jnp.where(regular, k, 0.0)


def _inverse_start(sbet1, cbet1, dn1, sbet2, cbet2, dn2, lam12, slam12, clam12):
    """Starting azimuth for Newton (GeographicLib _InverseStart), and the short-line solution.

    Returns (sig12 (>= 0 only for a really short line, else -1), salp1, calp1, salp2, calp2,
    dnm).
    """
    sbet12 = sbet2 * cbet1 - cbet2 * sbet1
    cbet12 = cbet2 * cbet1 + sbet2 * sbet1
    sbet12a = sbet2 * cbet1 + cbet2 * sbet1
    shortline = (cbet12 >= 0) & (sbet12 < 0.5) & (cbet2 * lam12 < 0.5)
    sbetm2 = (sbet1 + sbet2) ** 2
    sbetm2 = sbetm2 / (sbetm2 + (cbet1 + cbet2) ** 2)
    dnm = jnp.sqrt(1.0 + _EP2 * sbetm2)
    omg12 = lam12 / (_F1 * dnm)
    somg12 = jnp.where(shortline, jnp.sin(omg12), slam12)
    comg12 = jnp.where(shortline, jnp.cos(omg12), clam12)

    salp1 = cbet2 * somg12
    calp1 = jnp.where(comg12 >= 0,
                      sbet12 + cbet2 * sbet1 * somg12 * somg12 / (1.0 + comg12),
                      sbet12a - cbet2 * sbet1 * somg12 * somg12 / (1.0 - comg12))
    ssig12 = jnp.hypot(salp1, calp1)
    csig12 = sbet1 * sbet2 + cbet1 * cbet2 * comg12

    really_short = shortline & (ssig12 < _ETOL2)
    salp2s = cbet1 * somg12
    calp2s = sbet12 - cbet1 * sbet2 * jnp.where(comg12 >= 0, somg12 * somg12 / (1.0 + comg12),
                                                1.0 - comg12)
    salp2s, calp2s = _norm2(salp2s, calp2s)
    sig12s = jnp.arctan2(ssig12, csig12)

    spherical_ok = (abs(_N3) >= 0.1) | (csig12 >= 0) | (ssig12 >= 6.0 * abs(_N3) * math.pi
                                                        * cbet1 * cbet1)
    use_astroid = ~really_short & ~spherical_ok
    # Nearly antipodal: scale to the astroid's coordinates (oblate case, f > 0).
    lam12x = jnp.arctan2(-slam12, -clam12)
    k2 = sbet1 * sbet1 * _EP2
    eps = k2 / (2.0 * (1.0 + jnp.sqrt(1.0 + k2)) + k2)
    lamscale = _F * cbet1 * _a3f(eps) * math.pi
    betscale = lamscale * cbet1
    x = lam12x / lamscale
    y = sbet12a / betscale
    near_cut = (y > -_TOL1) & (x > -1.0 - _XTHRESH)
    salp1c = jnp.minimum(1.0, -x)
    calp1c = -jnp.sqrt(jnp.maximum(1.0 - salp1c * salp1c, 0.0))
    k = _astroid(x, y)
    omg12a = lamscale * (-x * k / (1.0 + k))
    somg12a = jnp.sin(omg12a)
    comg12a = -jnp.cos(omg12a)
    salp1a = cbet2 * somg12a
    calp1a = sbet12a - cbet2 * sbet1 * somg12a * somg12a / (1.0 - comg12a)
    salp1 = jnp.where(use_astroid, jnp.where(near_cut, salp1c, salp1a), salp1)
    calp1 = jnp.where(use_astroid, jnp.where(near_cut, calp1c, calp1a), calp1)

    ok = ~(salp1 <= 0)  # (the reversed test lets NaN through, as GeographicLib does)
    sn, cn = _norm2(salp1, calp1)
    salp1 = jnp.where(ok, sn, 1.0)
    calp1 = jnp.where(ok, cn, 0.0)
    sig12 = jnp.where(really_short, sig12s, -1.0)
    return sig12, salp1, calp1, salp2s, calp2s, dnm


def _lambda12(sbet1, cbet1, dn1, sbet2, cbet2, dn2, salp1, calp1, slam120, clam120):
    """Longitude difference of the geodesic leaving at azimuth alp1, and d/d alp1
    (GeographicLib _Lambda12). Returns (lam12 - lam120, salp2, calp2, sig12, ssig1, csig1, ssig2,
    csig2, eps, dlam12)."""
    calp1 = jnp.where((sbet1 == 0) & (calp1 == 0), -_TINY, calp1)
    salp0 = salp1 * cbet1
    calp0 = jnp.hypot(calp1, salp1 * sbet1)
    ssig1, csig1 = _norm2(sbet1, calp1 * cbet1)
    somg1, comg1 = salp0 * sbet1, calp1 * cbet1
    salp2 = jnp.where(cbet2 != cbet1, salp0 / cbet2, salp1)
    inner = (calp1 * cbet1) ** 2 + jnp.where(cbet1 < -sbet1, (cbet2 - cbet1) * (cbet1 + cbet2),
                                             (sbet1 - sbet2) * (sbet1 + sbet2))
    calp2 = jnp.where((cbet2 != cbet1) | (jnp.abs(sbet2) != -sbet1),
                      jnp.sqrt(jnp.maximum(inner, 0.0)) / cbet2, jnp.abs(calp1))
    ssig2, csig2 = _norm2(sbet2, calp2 * cbet2)
    somg2, comg2 = salp0 * sbet2, calp2 * cbet2
    sig12 = jnp.arctan2(jnp.maximum(0.0, csig1 * ssig2 - ssig1 * csig2) + 0.0,
                        csig1 * csig2 + ssig1 * ssig2)
    somg12 = jnp.maximum(0.0, comg1 * somg2 - somg1 * comg2) + 0.0
    comg12 = comg1 * comg2 + somg1 * somg2
    eta = jnp.arctan2(somg12 * clam120 - comg12 * slam120, comg12 * clam120 + somg12 * slam120)
    k2 = calp0 * calp0 * _EP2
    eps = k2 / (2.0 * (1.0 + jnp.sqrt(1.0 + k2)) + k2)
    c3a = _c3f(eps)
    b312 = _sin_series(ssig2, csig2, c3a) - _sin_series(ssig1, csig1, c3a)
    domg12 = -_F * _a3f(eps) * salp0 * (sig12 + b312)
    v = eta + domg12
    m12b = _lengths(eps, sig12, ssig1, csig1, dn1, ssig2, csig2, dn2, cbet1, cbet2,
                    reduced_only=True)
    calp2_safe = jnp.where(calp2 == 0, 1.0, calp2)
    sbet1_safe = jnp.where(sbet1 == 0, 1.0, sbet1)
    dv = jnp.where(calp2 == 0, -2.0 * _F1 * dn1 / sbet1_safe, m12b * _F1 / (calp2_safe * cbet2))
    return v, salp2, calp2, sig12, ssig1, csig1, ssig2, csig2, eps, dv


class _NewtonState(NamedTuple):
    salp1: jax.Array
    calp1: jax.Array
    salp1a: jax.Array
    calp1a: jax.Array
    salp1b: jax.Array
    calp1b: jax.Array
    tripn: jax.Array
    tripb: jax.Array
    done: jax.Array
    numit: jax.Array
    last: tuple  # (salp1, calp1, v, salp2, calp2, sig12, ssig1, csig1, ssig2, csig2, eps) of the
    # last evaluation of _lambda12, at the azimuth (salp1, calp1) stored with it


def _newton(sbet1, cbet1, dn1, sbet2, cbet2, dn2, slam12, clam12, salp1, calp1, n_iter):
    """GeographicLib's Newton iteration on alp1 with its bracketing, for a fixed count: once it
    has converged (its own exit test), the state is frozen. ``n_iter`` >= 1."""

    def body(_, st):
        v, salp2, calp2, sig12, ssig1, csig1, ssig2, csig2, eps, dv = _lambda12(
            sbet1, cbet1, dn1, sbet2, cbet2, dn2, st.salp1, st.calp1, slam12, clam12)
        last = tuple(jnp.where(st.done, a, b) for a, b in zip(
            st.last, (st.salp1, st.calp1, v, salp2, calp2, sig12, ssig1, csig1, ssig2, csig2,
                      eps)))
        brk = st.tripb | ~(jnp.abs(v) >= jnp.where(st.tripn, 8.0, 1.0) * _TOL0)
        active = ~(st.done | brk)
        late = st.numit > _MAXIT1
        upd_b = (v > 0) & (late | (st.calp1 / st.salp1 > st.calp1b / st.salp1b))
        upd_a = ~(v > 0) & (v < 0) & (late | (st.calp1 / st.salp1 < st.calp1a / st.salp1a))
        salp1b = jnp.where(upd_b, st.salp1, st.salp1b)
        calp1b = jnp.where(upd_b, st.calp1, st.calp1b)
        salp1a = jnp.where(upd_a, st.salp1, st.salp1a)
        calp1a = jnp.where(upd_a, st.calp1, st.calp1a)
        numit = st.numit + 1
        dalp1 = -v / jnp.where(dv > 0, dv, 1.0)
        sd, cd = jnp.sin(dalp1), jnp.cos(dalp1)
        nsalp1 = st.salp1 * cd + st.calp1 * sd
        newton = (numit < _MAXIT1) & (dv > 0) & (jnp.abs(dalp1) < math.pi) & (nsalp1 > 0)
        sn, cn = _norm2(nsalp1, st.calp1 * cd - st.salp1 * sd)
        sm, cm = _norm2((salp1a + salp1b) / 2.0, (calp1a + calp1b) / 2.0)
        tripb_m = ((jnp.abs(salp1a - sm) + (calp1a - cm) < _TOLB)
                   | (jnp.abs(sm - salp1b) + (cm - calp1b) < _TOLB))
        new = _NewtonState(
            salp1=jnp.where(newton, sn, sm), calp1=jnp.where(newton, cn, cm),
            salp1a=salp1a, calp1a=calp1a, salp1b=salp1b, calp1b=calp1b,
            tripn=jnp.where(newton, jnp.abs(v) <= 16.0 * _TOL0, False),
            tripb=jnp.where(newton, st.tripb, tripb_m),
            done=jnp.asarray(False), numit=numit, last=last)
        return jax.tree.map(lambda a, b: jnp.where(active, a, b), new,
                            st._replace(done=jnp.asarray(True), last=last))

    z = jnp.zeros_like(salp1)
    st = _NewtonState(salp1, calp1, z + _TINY, z + 1.0, z + _TINY, z - 1.0,
                      jnp.asarray(False), jnp.asarray(False), jnp.asarray(False),
                      jnp.asarray(0, jnp.int32), (z,) * 11)
    return lax.fori_loop(0, n_iter, body, st)


class _Inverse(NamedTuple):
    s12_m: jax.Array
    salp1: jax.Array
    calp1: jax.Array
    salp2: jax.Array
    calp2: jax.Array
    m12_m: jax.Array  # reduced length
    big_m12: jax.Array  # geodesic scale M12
    big_m21: jax.Array  # geodesic scale M21
    converged: jax.Array  # bool: the iteration met its own exit test (or was not needed)
    iterations: jax.Array  # int32


def _inverse_deg(lat1, lon1, lat2, lon2, n_iter=GEODESIC_ITERATIONS):
    """GeographicLib's _GenInverse, branch-free, for one pair in degrees. Returns ``_Inverse``."""
    lon12, lon12s = _ang_diff(lon1, lon2)
    lonsign = jnp.where(jnp.signbit(lon12), -1.0, 1.0)
    lon12 = lonsign * lon12
    lon12s = lonsign * lon12s
    lam12 = lon12 * _DEG
    slam12, clam12 = _sincosde(lon12, lon12s)
    lon12s = (180.0 - lon12) - lon12s  # the supplementary longitude difference

    lat1 = _ang_round(jnp.clip(lat1, -90.0, 90.0))
    lat2 = _ang_round(jnp.clip(lat2, -90.0, 90.0))
    swap = jnp.abs(lat1) < jnp.abs(lat2)
    swapp = jnp.where(swap, -1.0, 1.0)
    lonsign = jnp.where(swap, -lonsign, lonsign)
    lat1, lat2 = jnp.where(swap, lat2, lat1), jnp.where(swap, lat1, lat2)
    latsign = jnp.where(jnp.signbit(-lat1), -1.0, 1.0)
    lat1 = lat1 * latsign
    lat2 = lat2 * latsign

    sbet1, cbet1 = _sincosd(lat1)
    sbet1, cbet1 = _norm2(sbet1 * _F1, cbet1)
    cbet1 = jnp.maximum(_TINY, cbet1)
    sbet2, cbet2 = _sincosd(lat2)
    sbet2, cbet2 = _norm2(sbet2 * _F1, cbet2)
    cbet2 = jnp.maximum(_TINY, cbet2)
    sens = cbet1 < -sbet1
    sbet2 = jnp.where(sens & (cbet2 == cbet1), jnp.copysign(sbet1, sbet2), sbet2)
    cbet2 = jnp.where(~sens & (jnp.abs(sbet2) == -sbet1), cbet1, cbet2)
    dn1 = jnp.sqrt(1.0 + _EP2 * sbet1 * sbet1)
    dn2 = jnp.sqrt(1.0 + _EP2 * sbet2 * sbet2)

    # Meridional: both points on one full meridian. (GeographicLib falls back on the general case
    # when the meridian is not the shortest line, m12 < 0: that happens only on prolate
    # ellipsoids, never on WGS 84, so the meridian's lengths share one _lengths with Newton's.)
    meridian = (lat1 == -90.0) | (slam12 == 0)
    calp1m, salp1m = clam12, slam12
    csig1m = calp1m * cbet1
    sig12m = jnp.arctan2(jnp.maximum(0.0, csig1m * sbet2 - sbet1 * cbet2) + 0.0,
                         csig1m * cbet2 + sbet1 * sbet2)

    # Equatorial (both on the equator, the line along it shorter than the alternatives).
    equatorial = ~meridian & (sbet1 == 0) & (lon12s >= _F * 180.0)
    sig12e = lam12 / _F1
    s12e = _A * lam12
    m12e = _B * jnp.sin(sig12e)
    mme = jnp.cos(sig12e)

    # General: start, then the short-line solution or Newton.
    sig12s, salp1g, calp1g, salp2s, calp2s, dnm = _inverse_start(
        sbet1, cbet1, dn1, sbet2, cbet2, dn2, lam12, slam12, clam12)
    short = sig12s >= 0
    s12s = sig12s * _B * dnm
    m12s = dnm * dnm * _B * jnp.sin(sig12s / dnm)
    mms = jnp.cos(sig12s / dnm)

    st = _newton(sbet1, cbet1, dn1, sbet2, cbet2, dn2, slam12, clam12, salp1g, calp1g, n_iter)
    salp1n, calp1n, v, salp2n, calp2n, sig12n, ssig1, csig1, ssig2, csig2, eps = st.last
    converged_n = st.done | ~(jnp.abs(v) >= 8.0 * _TOL0)

    def mer(a, b):
        return jnp.where(meridian, a, b)

    s12l, m12l, mm12l, mm21l = _lengths(
        mer(_N3, eps), mer(sig12m, sig12n), mer(sbet1, ssig1), mer(csig1m, csig1), dn1,
        mer(sbet2, ssig2), mer(cbet2, csig2), dn2, cbet1, cbet2)
    zero = meridian & ((sig12m < 3.0 * _TINY)
                       | ((sig12m < _TOL0) & ((s12l < 0) | (m12l < 0))))
    s12l = jnp.where(zero, 0.0, s12l) * _B
    m12l = jnp.where(zero, 0.0, m12l) * _B

    def pick(m, e, s, n):
        return jnp.where(meridian, m, jnp.where(equatorial, e, jnp.where(short, s, n)))

    s12 = pick(s12l, s12e, s12s, s12l) + 0.0
    m12 = pick(m12l, m12e, m12s, m12l) + 0.0
    big_m12 = pick(mm12l, mme, mms, mm12l)
    big_m21 = pick(mm21l, mme, mms, mm21l)
    salp1 = pick(salp1m, 1.0, salp1g, salp1n)
    calp1 = pick(calp1m, 0.0, calp1g, calp1n)
    salp2 = pick(0.0, 1.0, salp2s, salp2n)
    calp2 = pick(1.0, 0.0, calp2s, calp2n)
    general = ~meridian & ~equatorial & ~short
    converged = ~general | converged_n
    iterations = jnp.where(general, st.numit, 0)

    salp1, salp2 = jnp.where(swap, salp2, salp1), jnp.where(swap, salp1, salp2)
    calp1, calp2 = jnp.where(swap, calp2, calp1), jnp.where(swap, calp1, calp2)
    big_m12, big_m21 = jnp.where(swap, big_m21, big_m12), jnp.where(swap, big_m12, big_m21)
    salp1 = salp1 * swapp * lonsign
    calp1 = calp1 * swapp * latsign
    salp2 = salp2 * swapp * lonsign
    calp2 = calp2 * swapp * latsign
    return _Inverse(s12, salp1, calp1, salp2, calp2, m12, big_m12, big_m21, converged, iterations)


def geodesic_inverse_full(lat1_rad, lon1_rad, lat2_rad, lon2_rad, n_iter=GEODESIC_ITERATIONS):
    """The whole inverse solution of one pair (no custom derivative): distance, the sines and
    cosines of both azimuths, reduced length m12 [m], geodesic scales M12, M21, a convergence flag
    and the iteration count. For tests and diagnostics; ``geodesic_inverse`` is the API."""
    k = 180.0 / math.pi  # as numpy.degrees
    return _inverse_deg(lat1_rad * k, lon1_rad * k, lat2_rad * k, lon2_rad * k, n_iter)


@jax.custom_jvp
def geodesic_inverse(lat1_rad, lon1_rad, lat2_rad, lon2_rad):
    """Shortest geodesic on the WGS 84 ellipsoid between two points (Karney's algorithm).

    Jittable and vmappable, a fixed number of iterations (``GEODESIC_ITERATIONS``), and agrees with
    GeographicLib's ``Geodesic.WGS84.Inverse`` to rounding, nearly antipodal points included.
    The one regime where the fixed count can stop short of GeographicLib's convergence test is a
    line over a pole between longitudes 180 deg apart to rounding, where Newton's step always
    lands on the far side of alp1 = 0 or pi and only bisection is left; there the distance error
    is second order in the azimuth error left (micrometres). ``geodesic_inverse_full`` reports
    the convergence.
    Derivatives (forward and reverse mode) are the geodesic's first variations: ``d s12`` is the
    displacement of each end along its unit tangent, so it is finite for every pair (at
    coincident points it is a one-sided value); the azimuth derivatives divide by the reduced
    length m12 and are set to 0 where m12 = 0 (coincident or exactly antipodal points, where the
    azimuths are not differentiable).

    Args:
      lat1_rad, lon1_rad: geodetic latitude and longitude of the first point [rad].
      lat2_rad, lon2_rad: the second point [rad].
    Returns:
      (s12 [m], azi1 [rad], azi2 [rad]): the distance, the azimuth (clockwise from north, in
      [-pi, pi]) at point 1 toward point 2, and the forward azimuth at point 2.
    """
    g = geodesic_inverse_full(lat1_rad, lon1_rad, lat2_rad, lon2_rad)
    return g.s12_m, jnp.arctan2(g.salp1, g.calp1), jnp.arctan2(g.salp2, g.calp2)


@geodesic_inverse.defjvp
def _geodesic_inverse_jvp(primals, tangents):
    lat1, lon1, lat2, lon2 = primals
    dlat1, dlon1, dlat2, dlon2 = tangents
    g = geodesic_inverse_full(lat1, lon1, lat2, lon2)
    out = (g.s12_m, jnp.arctan2(g.salp1, g.calp1), jnp.arctan2(g.salp2, g.calp2))

    def east_north(lat, dlat, dlon):  # displacement of a point [m], east and north
        sl, cl = jnp.sin(lat), jnp.cos(lat)
        w2 = 1.0 - _E2 * sl * sl
        w = jnp.sqrt(w2)
        return _A / w * cl * dlon, _A * (1.0 - _E2) / (w2 * w) * dlat, sl

    de1, dn1, sl1 = east_north(lat1, dlat1, dlon1)
    de2, dn2, sl2 = east_north(lat2, dlat2, dlon2)
    # Along each end's unit tangent (east sin(azi), north cos(azi)): the distance.
    ds = (g.salp2 * de2 + g.calp2 * dn2) - (g.salp1 * de1 + g.calp1 * dn1)
    # To the right of each end's direction (east cos(azi), north -sin(azi)): the azimuths.
    perp1 = g.calp1 * de1 - g.salp1 * dn1
    perp2 = g.calp2 * de2 - g.salp2 * dn2
    ok = g.m12_m != 0
    inv_m12 = jnp.where(ok, 1.0 / jnp.where(ok, g.m12_m, 1.0), 0.0)
    dazi1 = (perp2 - g.big_m12 * perp1) * inv_m12 + sl1 * dlon1
    dazi2 = (g.big_m21 * perp2 - perp1) * inv_m12 + sl2 * dlon2
    return out, (ds, dazi1, dazi2)


def radii_of_curvature_m(lat_deg: float, earth: str = "sphere") -> tuple[float, float]:
    """(meridional, prime-vertical) radii of curvature at a latitude [m]: the sphere's radius
    twice on "sphere"; M = a (1 - e^2) / w^3 and N = a / w, w = sqrt(1 - e^2 sin^2 lat), on
    "wgs84" (the local east/north distance per radian of latitude and of longitude / cos lat)."""
    if earth != "wgs84":
        return R_EARTH_M, R_EARTH_M
    s = math.sin(math.radians(lat_deg))
    w = math.sqrt(1.0 - WGS84_E2 * s * s)
    return WGS84_A_M * (1.0 - WGS84_E2) / w ** 3, WGS84_A_M / w


__all__ = [
    "radii_of_curvature_m",
    "GEODESIC_ITERATIONS",
    "Vertical",
    "ecef_to_geodetic",
    "enu_axes",
    "enu_matrix",
    "enu_to_ecef_matrix",
    "geodesic_inverse",
    "geodesic_inverse_full",
    "geodetic_height_m",
    "geodetic_to_ecef",
    "gravity_j2",
    "height_derivatives",
    "height_rate_mps",
    "horizontal_vector",
    "potential_j2",
    "up_vector",
    "vertical",
]
