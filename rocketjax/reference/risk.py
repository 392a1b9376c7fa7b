"""Reference casualty expectation: an independent, plain implementation of ``analysis.risk``.

The ESRI ASCII grid read token by token in Python, the cell area on the WGS 84 ellipsoid by
Gauss-Legendre quadrature of the area element ``M(phi) N(phi) cos(phi) dphi dlon`` (M, N the
meridian and prime-vertical radii of curvature) instead of the closed form, the cell of a point
found by bisection of the cell edges, the geocentric-to-geodetic conversion by the parametric
(reduced) latitude, and Ec summed sample by sample. For the tests only (NumPy; ``rocketjax.core``).
"""

from __future__ import annotations

import bisect
import math

import numpy as np

from rocketjax.core.constants import WGS84_A_M, WGS84_E2, WGS84_F

__all__ = ["read_grid", "cell_area_m2", "geodetic_from_geocentric_deg", "casualty_expectation"]


def read_grid(path):
    """(header dict with lower-case keys, rows of floats north to south) of an ESRI ASCII grid."""
    head, rows = {}, []
    with open(path) as fh:
        for line in fh:
            parts = line.split()
            if not parts:
                continue
            if parts[0][0].isalpha():
                head[parts[0].lower()] = float(parts[1])
            else:
                rows.append([float(t) for t in parts])
    return head, rows


def cell_area_m2(lat1_deg, lat2_deg, dlon_deg, nodes=24):
    """Area of a lon/lat cell on WGS 84 by Gauss-Legendre quadrature in latitude."""
    x, w = np.polynomial.legendre.leggauss(nodes)
    p1, p2 = math.radians(lat1_deg), math.radians(lat2_deg)
    phi = 0.5 * (p2 - p1) * x + 0.5 * (p1 + p2)
    s2 = np.sin(phi) ** 2
    m = WGS84_A_M * (1.0 - WGS84_E2) / (1.0 - WGS84_E2 * s2) ** 1.5
    n = WGS84_A_M / np.sqrt(1.0 - WGS84_E2 * s2)
    return float(0.5 * (p2 - p1) * np.sum(w * m * n * np.cos(phi)) * math.radians(dlon_deg))


def geodetic_from_geocentric_deg(lat_deg):
    """Geodetic latitude of the surface point at a geocentric latitude, via the reduced
    latitude beta: tan(beta) = tan(geocentric) / (1 - f), tan(geodetic) = tan(beta) / (1 - f)."""
    beta = math.atan2(math.sin(math.radians(lat_deg)),
                      (1.0 - WGS84_F) * math.cos(math.radians(lat_deg)))
    return math.degrees(math.atan2(math.sin(beta), (1.0 - WGS84_F) * math.cos(beta)))


def casualty_expectation(path, lat_deg, lon_deg, casualty_area_m2, geocentric=False):
    """(Ec, per-sample contributions, n_outside) of impacts (lat, lon) [deg] (NaN: no impact)
    on the grid file ``path``: sample by sample, the cell by bisection of its edges."""
    head, rows = read_grid(path)
    nc, nr = int(head["ncols"]), int(head["nrows"])
    c = head.get("cellsize")
    x0 = head["xllcorner"] if "xllcorner" in head else head["xllcenter"] - 0.5 * c
    y0 = head["yllcorner"] if "yllcorner" in head else head["yllcenter"] - 0.5 * c
    nodata = head.get("nodata_value")
    x_edges = [x0 + i * c for i in range(nc + 1)]
    y_edges = [y0 + j * c for j in range(nr + 1)]  # from the south
    contrib, outside = [], 0
    for la, lo in zip(lat_deg, lon_deg):
        if not (math.isfinite(la) and math.isfinite(lo)):
            contrib.append(0.0)
            continue
        if geocentric:
            la = geodetic_from_geocentric_deg(la)
        lo = x0 + (lo - x0) % 360.0
        i = bisect.bisect_right(x_edges, lo) - 1
        j = bisect.bisect_right(y_edges, la) - 1
        if not (0 <= i < nc and 0 <= j < nr):
            outside += 1
            contrib.append(0.0)
            continue
        people = rows[nr - 1 - j][i]
        if nodata is not None and people == nodata:
            outside += 1
            contrib.append(0.0)
            continue
        area = cell_area_m2(y_edges[j], y_edges[j + 1], c)
        contrib.append(casualty_area_m2 * people / area)
    return sum(contrib) / len(contrib), contrib, outside
