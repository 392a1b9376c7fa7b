"""Host-side WGS 84 geodesics for outputs and statistics (NumPy + geographiclib; no JAX).

The counterparts, on the ellipsoid, of the sphere's helpers in ``footprint_stats`` (same names and
arguments, degrees at the edges): geodesic distance and azimuths from geographiclib's
``Geodesic.WGS84`` (C. F. F. Karney, "Algorithms for geodesics", J. Geodesy 87, 43-55, 2013), and
the local azimuthal-equidistant projection about a centre: a point at geodesic distance s and
azimuth alpha (at the centre, clockwise from north) from the centre maps to
``(east, north) = s (sin alpha, cos alpha)``; the inverse is the direct geodesic problem. Both are
exact on the ellipsoid (distances from the centre are true), and the centre's own image is (0, 0).

Every function takes arrays (broadcast against each other) and loops over the points in Python
with geographiclib: for outputs and statistics, not for kernels (``geodesy.geodesic_inverse`` is
the JAX one). Latitudes are geodetic.
"""

from __future__ import annotations

import math

import numpy as np
from geographiclib.geodesic import Geodesic

_WGS84 = Geodesic.WGS84
_INV_MASK = Geodesic.DISTANCE | Geodesic.AZIMUTH
_DIR_MASK = Geodesic.LATITUDE | Geodesic.LONGITUDE


def geodesic_inverse_deg(lat1_deg, lon1_deg, lat2_deg, lon2_deg):
    """WGS 84 geodesics between point pairs (broadcast arrays, degrees).

    Returns:
      (s12 [m], azi1 [deg], azi2 [deg]) arrays: distance, azimuth at point 1 toward point 2 and
      the forward azimuth at point 2, clockwise from north in [-180, 180].
    """
    b = np.broadcast_arrays(*(np.asarray(v, np.float64) for v in
                              (lat1_deg, lon1_deg, lat2_deg, lon2_deg)))
    s12, azi1, azi2 = (np.empty(b[0].shape) for _ in range(3))
    for i in np.ndindex(b[0].shape):
        g = _WGS84.Inverse(float(b[0][i]), float(b[1][i]), float(b[2][i]), float(b[3][i]),
                           _INV_MASK)
        s12[i], azi1[i], azi2[i] = g["s12"], g["azi1"], g["azi2"]
    return s12, azi1, azi2


def geodesic_direct_deg(lat1_deg, lon1_deg, azi1_deg, s12_m):
    """End points of WGS 84 geodesics of length ``s12_m`` [m] leaving (lat1, lon1) at ``azi1``
    (broadcast arrays, degrees). Returns (lat2 [deg], lon2 [deg] in [-180, 180])."""
    b = np.broadcast_arrays(*(np.asarray(v, np.float64) for v in
                              (lat1_deg, lon1_deg, azi1_deg, s12_m)))
    lat2, lon2 = np.empty(b[0].shape), np.empty(b[0].shape)
    for i in np.ndindex(b[0].shape):
        g = _WGS84.Direct(float(b[0][i]), float(b[1][i]), float(b[2][i]), float(b[3][i]),
                          _DIR_MASK)
        lat2[i], lon2[i] = g["lat2"], g["lon2"]
    return lat2, lon2


def surface_distance_km(lat0_deg, lon0_deg, lat_deg, lon_deg):
    """WGS 84 geodesic distance [km] from the point (lat0, lon0) to each (lat, lon) [deg]: the
    radius of :func:`to_east_north_km`."""
    return geodesic_inverse_deg(lat0_deg, lon0_deg, lat_deg, lon_deg)[0] / 1e3


def to_east_north_km(lat_deg, lon_deg, lat0_deg, lon0_deg):
    """Azimuthal equidistant (east, north) [km] on the ellipsoid of points about (lat0, lon0).

    ``east = s sin(azi)``, ``north = s cos(azi)`` with s and azi the geodesic distance and azimuth
    from the centre to the point (module docstring).
    """
    s, azi, _ = geodesic_inverse_deg(lat0_deg, lon0_deg, lat_deg, lon_deg)
    a = np.radians(azi)
    return s * np.sin(a) / 1e3, s * np.cos(a) / 1e3


def from_east_north_km(east_km, north_km, lat0_deg, lon0_deg):
    """Inverse of :func:`to_east_north_km`: (lat, lon) [deg], lon in [-180, 180]."""
    e, n = np.asarray(east_km, np.float64), np.asarray(north_km, np.float64)
    azi = np.degrees(np.arctan2(e, n))
    return geodesic_direct_deg(lat0_deg, lon0_deg, azi, np.hypot(e, n) * 1e3)


def mean_point(lat_deg, lon_deg) -> tuple[float, float]:
    """Mean direction of the ellipsoid normals at geodetic (lat, lon) [deg], as a geodetic
    (lat, lon) [deg]: the normalised mean of the unit normals (the centre for the projection)."""
    lat, lon = np.radians(np.asarray(lat_deg)), np.radians(np.asarray(lon_deg))
    x = np.mean(np.cos(lat) * np.cos(lon))
    y = np.mean(np.cos(lat) * np.sin(lon))
    z = np.mean(np.sin(lat))
    lat0 = math.degrees(math.atan2(z, math.hypot(x, y)))
    return float(lat0), float(math.degrees(math.atan2(y, x)))


__all__ = [
    "from_east_north_km",
    "geodesic_direct_deg",
    "geodesic_inverse_deg",
    "mean_point",
    "surface_distance_km",
    "to_east_north_km",
]
