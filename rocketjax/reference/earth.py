"""Independent WGS 84 Earth for the reference path: plain Python floats (math) and geographiclib.

Shares no code with the JAX path (``geodesy``): only the defining constants. Each piece is a
different algorithm from the JAX one, so the two check each other:

* geodetic to ECEF: the textbook closed form with the prime-vertical radius N;
* ECEF to geodetic: Newton's method on the latitude, solving
  ``F(lat) = rho sin(lat) - z cos(lat) - e^2 N(lat) sin(lat) cos(lat) = 0`` (the ellipsoid normal
  at ``lat`` passes through the point), started from the surface-normal latitude
  ``atan(z / ((1 - e^2) rho))`` and iterated until the step is below 1e-15 rad; the height from
  ``rho / cos(lat) - N`` (equatorward of 45 deg) or ``z / sin(lat) - N (1 - e^2)`` (poleward);
* gravity: the gradient of ``V = GM / r (1 - J2 (a/r)^2 P2(sin psi))`` written in spherical
  components (radial and geocentric-latitude directions), psi the geocentric latitude;
* local geodetic frame: east, north, up from the geodetic latitude and longitude (trigonometry);
* geodesic distance and azimuths: geographiclib's ``Geodesic.WGS84.Inverse`` (Karney 2013).

All functions take and return plain floats (the SciPy right-hand side calls them per evaluation),
angles in radians, lengths in metres.
"""

from __future__ import annotations

import math

from geographiclib.geodesic import Geodesic

from rocketjax.core.constants import WGS84_A_M, WGS84_F, WGS84_GM_M3_S2, WGS84_J2

_A = WGS84_A_M
_E2 = WGS84_F * (2.0 - WGS84_F)
_NEWTON_TOL_RAD = 1e-15
_NEWTON_MAX = 30


def geodetic_to_ecef(lat_rad: float, lon_rad: float, h_m: float) -> tuple[float, float, float]:
    """Geodetic latitude, longitude [rad] and ellipsoidal height [m] to ECEF (x, y, z) [m]."""
    sl, cl = math.sin(lat_rad), math.cos(lat_rad)
    n = _A / math.sqrt(1.0 - _E2 * sl * sl)
    return ((n + h_m) * cl * math.cos(lon_rad), (n + h_m) * cl * math.sin(lon_rad),
            (n * (1.0 - _E2) + h_m) * sl)


def ecef_to_geodetic(x: float, y: float, z: float) -> tuple[float, float, float]:
    """ECEF (x, y, z) [m] to (geodetic latitude [rad], longitude [rad], height [m]) by Newton.

    Converges for every point outside the evolute of the meridian ellipse (within 43 km of the
    centre); raises if it does not converge (it never should in that domain).
    """
    rho = math.hypot(x, y)
    lat = math.atan2(z, (1.0 - _E2) * rho)
    for _ in range(_NEWTON_MAX):
        s, c = math.sin(lat), math.cos(lat)
        w2 = 1.0 - _E2 * s * s
        n = _A / math.sqrt(w2)
        f = rho * s - z * c - _E2 * n * s * c
        dn = n * _E2 * s * c / w2  # dN/dlat
        df = rho * c + z * s - _E2 * (dn * s * c + n * (c * c - s * s))
        step = f / df
        lat -= step
        if abs(step) < _NEWTON_TOL_RAD:
            break
    else:
        raise ArithmeticError(f"geodetic latitude did not converge at ({x}, {y}, {z})")
    s, c = math.sin(lat), math.cos(lat)
    n = _A / math.sqrt(1.0 - _E2 * s * s)
    h = rho / c - n if abs(c) > abs(s) else z / s - n * (1.0 - _E2)
    lon = math.atan2(y, x) if rho > 0.0 else 0.0
    return lat, lon, h


def geodetic_height_m(x: float, y: float, z: float) -> float:
    """Height above the WGS 84 ellipsoid [m] of a point (ECEF or ECI: z is the rotation axis)."""
    return ecef_to_geodetic(x, y, z)[2]


def gravity_j2(x: float, y: float, z: float) -> tuple[float, float, float]:
    """Point-mass + J2 gravitational acceleration [m/s^2] at (x, y, z) [m] (z the rotation axis).

    ``g = dV/dr r_hat + (1/r) dV/dpsi psi_hat`` with ``psi_hat`` the unit vector toward geocentric
    north; ``cos(psi) psi_hat = (-sin(psi) x / r, -sin(psi) y / r, rho^2 / r^2)`` has no
    singularity on the axis.
    """
    r2 = x * x + y * y + z * z
    r = math.sqrt(r2)
    sp = z / r  # sin(psi)
    j = WGS84_J2 * _A * _A / r2
    p2 = 1.5 * sp * sp - 0.5
    gr = -WGS84_GM_M3_S2 / r2 * (1.0 - 3.0 * j * p2)  # dV/dr
    gp_over_c = -WGS84_GM_M3_S2 / r2 * j * 3.0 * sp  # (1/r) dV/dpsi / cos(psi)
    ux, uy, uz = x / r, y / r, z / r
    cx, cy, cz = -sp * ux, -sp * uy, (x * x + y * y) / r2  # cos(psi) psi_hat
    return gr * ux + gp_over_c * cx, gr * uy + gp_over_c * cy, gr * uz + gp_over_c * cz


def enu_basis(lat_rad: float, lon_rad: float):
    """(east, north, up) unit vectors in ECEF at a geodetic latitude and longitude [rad]."""
    sl, cl = math.sin(lat_rad), math.cos(lat_rad)
    so, co = math.sin(lon_rad), math.cos(lon_rad)
    return (-so, co, 0.0), (-sl * co, -sl * so, cl), (cl * co, cl * so, sl)


def enu_basis_at(x: float, y: float, z: float):
    """(east, north, up) at a position (ECEF, or ECI for inertial vectors); east as at longitude 0
    on the axis."""
    lat, lon, _ = ecef_to_geodetic(x, y, z)
    return enu_basis(lat, lon)


def geodesic_inverse(lat1_rad: float, lon1_rad: float, lat2_rad: float,
                     lon2_rad: float) -> tuple[float, float, float]:
    """WGS 84 geodesic (geographiclib): (distance [m], azimuth at 1 [rad], forward azimuth at 2
    [rad]), azimuths clockwise from north."""
    g = Geodesic.WGS84.Inverse(math.degrees(lat1_rad), math.degrees(lon1_rad),
                               math.degrees(lat2_rad), math.degrees(lon2_rad))
    return g["s12"], math.radians(g["azi1"]), math.radians(g["azi2"])


def geodesic_range_m(lat1_rad: float, lon1_rad: float, lat2_rad: float, lon2_rad: float) -> float:
    """WGS 84 geodesic distance [m] between two geodetic points [rad] (geographiclib)."""
    return geodesic_inverse(lat1_rad, lon1_rad, lat2_rad, lon2_rad)[0]
