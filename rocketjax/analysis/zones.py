"""Hazard-area (zone) products of a landing footprint: impact counts and probabilities per polygon.

* :func:`load_zones` reads zones from a GeoJSON FeatureCollection (RFC 7946): Polygon and
  MultiPolygon features in (longitude, latitude) degrees, holes honoured, edges straight lines in
  longitude/latitude, polygons that cross the antimeridian given split at +-180 deg (RFC 7946,
  section 3.1.9). Every defect raises :class:`ZoneFileError` with one line naming the file, the
  feature and what is wrong. Validity (closed rings, no self-intersection, holes inside their
  shell, disjoint parts) is judged by shapely (GEOS, the OGC Simple Features rules).
* :func:`zone_table` gives, per zone, the Monte Carlo count and fraction of impacts inside
  (shapely's vectorised point-in-polygon on prepared geometries; points on the boundary count as
  inside), the exact Clopper-Pearson 95 % interval of that fraction (C. J. Clopper & E. S. Pearson,
  Biometrika 26, 404-413, 1934) with the samples of unknown impact point taken outside for the
  low and inside for the high bound, and the probability of the linear-covariance Gaussian inside
  the zone (:func:`gaussian_zone_probability`).
* :func:`gaussian_zone_probability`: the Gaussian of mean (lat0, lon0) and 2x2 covariance in the
  local azimuthal-equidistant (east, north) map about the mean (``common.to_east_north_km`` on the
  sphere, ``geodesy_host.to_east_north_km`` on WGS 84), integrated over the zone: the edges are
  densified in longitude/latitude, projected, and whitened by the Cholesky factor of the
  covariance; the standard bivariate normal mass of a polygon is then the signed sum over its
  edges of the masses of the triangles (origin, v_i, v_i+1), each exact in closed form with
  Owen's T function (D. B. Owen, Ann. Math. Statist. 27, 1075-1090, 1956): the triangle with a
  right angle at the foot of the perpendicular from the origin, of height h and base h a, holds
  ``atan(a) / (2 pi) - T(h, a)``. Holes (clockwise) subtract. A zone that contains the antipode
  of the mean (where the map is singular) adds the 1 that its projected boundary leaves out.
* :func:`probability_sigma`, :func:`probability_ellipse`, :func:`with_probability_ellipses`: the
  Gaussian ellipse holding any probability P, the 1-sigma ellipse scaled by
  ``k = sqrt(chi2.ppf(P, 2)) = sqrt(-2 ln(1 - P))``.
"""

from __future__ import annotations

import json
import math
import numbers
import re
from collections.abc import Mapping, Sequence
from typing import Any, NamedTuple

import numpy as np
import shapely
from scipy.special import ndtr, owens_t
from scipy.stats import beta
from shapely.geometry import LineString, MultiPolygon, Polygon
from shapely.geometry.polygon import orient

from rocketjax.analysis import geodesy_host
from rocketjax.core import common

__all__ = [
    "ZoneFileError",
    "Zone",
    "EARTH_MODELS",
    "DENSIFY_STEP_DEG",
    "load_zones",
    "zones_from_geojson",
    "clopper_pearson",
    "zone_table",
    "any_body_zone_table",
    "gaussian_zone_probability",
    "gaussian_polygon_mass",
    "probability_sigma",
    "probability_ellipse",
    "with_probability_ellipses",
]

EARTH_MODELS = ("sphere", "wgs84")
# Longest edge piece [deg of longitude or latitude] between the points at which zone edges (straight
# in lon/lat) are projected for the Gaussian integral. A piece of 0.01 deg (1.1 km) strays at most
# a few centimetres from the projected curve.
DENSIFY_STEP_DEG = 0.01
_POLYGON_TYPES = ("Polygon", "MultiPolygon")


class ZoneFileError(ValueError):
    """Bad zones input. ``str(err)`` is one line: ``"<file>: <what is wrong>"``.

    Attributes:
        source: The file path (or ``"<geojson>"``) the input came from.
        detail: The message without the ``source:`` prefix.
    """

    def __init__(self, source: str, detail: str):
        self.source = str(source)
        self.detail = " ".join(str(detail).split())  # one line, whatever the cause said
        super().__init__(f"{self.source}: {self.detail}")


class Zone(NamedTuple):
    """One hazard area: its name and its shapely Polygon or MultiPolygon in (lon, lat) [deg]."""

    name: str
    geometry: Polygon | MultiPolygon


# ---------------------------------------------------------------------------------------------
# Reading


def load_zones(path) -> list[Zone]:
    """Zones from a GeoJSON FeatureCollection file of Polygon/MultiPolygon features.

    Each feature's ``name`` property names its zone (a string, or a number written as text);
    without one, the zone is called ``"zone N"``, N the feature's position (from 1). Features of
    other geometry types (points, lines) and features without geometry are skipped.

    Args:
      path: the file.
    Returns:
      list of ``Zone`` in file order.
    Raises:
      ZoneFileError: unreadable file, not JSON, not a GeoJSON FeatureCollection, no polygon
        features, a bad or duplicate name, a malformed, non-numeric, non-finite or out-of-range
        coordinate, a ring of fewer than 4 positions or not closed, an invalid polygon (a
        self-intersecting ring, a hole outside its shell, overlapping parts).
    """
    src = str(path)
    try:
        with open(path, encoding="utf-8") as fh:
            text = fh.read()
    except (OSError, UnicodeDecodeError) as err:
        raise ZoneFileError(src, f"cannot read the zones file: {err}") from None
    try:
        doc = json.loads(text)
    except json.JSONDecodeError as err:
        raise ZoneFileError(src, f"not JSON: {err.msg} at line {err.lineno} column "
                            f"{err.colno}") from None
    return zones_from_geojson(doc, src)


def zones_from_geojson(doc: Any, source: str = "<geojson>") -> list[Zone]:
    """Zones from a parsed GeoJSON FeatureCollection (see :func:`load_zones`).

    Args:
      doc: the parsed JSON document.
      source: the name the error messages start with.
    """
    def fail(msg):
        raise ZoneFileError(source, msg)

    if not isinstance(doc, Mapping) or doc.get("type") != "FeatureCollection":
        kind = doc.get("type") if isinstance(doc, Mapping) else type(doc).__name__
        fail(f"not a GeoJSON FeatureCollection (top-level type {kind!r})")
    features = doc.get("features")
    if not isinstance(features, list):
        fail("not a GeoJSON FeatureCollection: 'features' is not a list")
    zones: list[Zone] = []
    seen: dict[str, int] = {}
    for i, feat in enumerate(features, start=1):
        where = f"feature {i}"
        if not isinstance(feat, Mapping) or feat.get("type") != "Feature":
            fail(f"{where}: not a GeoJSON Feature")
        geom = feat.get("geometry")
        if geom is None:
            continue
        if not isinstance(geom, Mapping) or not isinstance(geom.get("type"), str):
            fail(f"{where}: 'geometry' is not a GeoJSON geometry object")
        if geom["type"] not in _POLYGON_TYPES:
            continue
        name = _zone_name(feat.get("properties"), i, fail)
        where = f"feature {i} ({name!r})"
        if name in seen:
            fail(f"{where}: duplicate zone name (also feature {seen[name]})")
        seen[name] = i
        zones.append(Zone(name, _geometry(geom, where, fail)))
    if not zones:
        fail("no Polygon or MultiPolygon features")
    return zones


def _zone_name(props, i, fail) -> str:
    if props is None:
        return f"zone {i}"
    if not isinstance(props, Mapping):
        fail(f"feature {i}: 'properties' is not an object")
    name = props.get("name")
    if name is None:
        return f"zone {i}"
    if isinstance(name, bool) or not isinstance(name, (str, numbers.Real)):
        fail(f"feature {i}: the 'name' property is not a string")
    name = " ".join(str(name).split())
    if not name:
        fail(f"feature {i}: the 'name' property is empty")
    return name


def _geometry(geom, where, fail) -> Polygon | MultiPolygon:
    coords = geom.get("coordinates")
    if geom["type"] == "Polygon":
        poly = _polygon(coords, where, fail)
        result = poly
    else:
        if not isinstance(coords, list) or not coords:
            fail(f"{where}: MultiPolygon 'coordinates' is not a non-empty list of polygons")
        parts = [_polygon(c, f"{where}: polygon {j}", fail) for j, c in enumerate(coords, 1)]
        result = MultiPolygon(parts)
    if not shapely.is_valid(result):
        fail(f"{where}: invalid polygon: {_reason(shapely.is_valid_reason(result))}")
    if result.area <= 0.0:
        fail(f"{where}: the polygon has no area")
    return result


def _reason(text: str) -> str:
    """GEOS's validity reason ``"Self-intersection[lon lat]"`` as ``"self-intersection at
    (lon, lat) = (x, y)"``."""
    m = re.fullmatch(r"\s*(.*?)\s*\[\s*(\S+)\s+(\S+)\s*\]\s*", text)
    if not m:
        return text
    what = m.group(1)
    what = what[:1].lower() + what[1:]
    return f"{what} at (lon, lat) = ({m.group(2)}, {m.group(3)})"


def _polygon(rings, where, fail) -> Polygon:
    if not isinstance(rings, list) or not rings:
        fail(f"{where}: Polygon 'coordinates' is not a non-empty list of rings")
    out = []
    for k, ring in enumerate(rings, 1):
        label = f"{where}: ring {k}" + (" (the exterior)" if k == 1 else " (a hole)")
        if not isinstance(ring, list):
            fail(f"{label}: not a list of positions")
        pts = [_position(pos, f"{label}, position {m}", fail) for m, pos in enumerate(ring, 1)]
        if len(pts) < 4:
            fail(f"{label}: {len(pts)} positions; a ring needs at least 4 (closed)")
        if pts[0] != pts[-1]:
            fail(f"{label}: not closed (first position {list(pts[0])}, last {list(pts[-1])})")
        out.append(pts)
    return Polygon(out[0], out[1:])


def _position(pos, label, fail) -> tuple[float, float]:
    if not isinstance(pos, list) or len(pos) < 2:
        fail(f"{label}: not a [longitude, latitude] position")
    lon, lat = pos[0], pos[1]
    for v, what in ((lon, "longitude"), (lat, "latitude")):
        if isinstance(v, bool) or not isinstance(v, numbers.Real):
            fail(f"{label}: the {what} {v!r} is not a number")
        if not math.isfinite(v):
            fail(f"{label}: the {what} {v!r} is not finite")
    if not -180.0 <= lon <= 180.0:
        fail(f"{label}: longitude {lon} outside [-180, 180] (split a zone that crosses the "
             "antimeridian into parts, as RFC 7946 asks)")
    if not -90.0 <= lat <= 90.0:
        fail(f"{label}: latitude {lat} outside [-90, 90]")
    return float(lon), float(lat)


# ---------------------------------------------------------------------------------------------
# Monte Carlo counts and intervals


def clopper_pearson(k: int, n: int, confidence: float = 0.95) -> tuple[float, float]:
    """Exact (Clopper-Pearson) two-sided interval of a binomial proportion, k successes of n.

    ``low = Beta.ppf((1 - c) / 2; k, n - k + 1)`` (0 when k = 0), ``high = Beta.ppf((1 + c) / 2;
    k + 1, n - k)`` (1 when k = n); (0, 1) when n = 0.
    """
    k, n = int(k), int(n)
    if n < 0 or not 0 <= k <= n:
        raise ValueError(f"need 0 <= k <= n, got k = {k}, n = {n}")
    if n == 0:
        return 0.0, 1.0
    a = 0.5 * (1.0 - confidence)
    low = 0.0 if k == 0 else float(beta.ppf(a, k, n - k + 1))
    high = 1.0 if k == n else float(beta.ppf(1.0 - a, k + 1, n - k))
    return low, high


def zone_table(zones: Sequence[Zone], lat_deg, lon_deg, impact_mask, unknown_mask,
               n_samples: int, linear: Mapping | None = None, earth: str = "sphere",
               max_step_deg: float = DENSIFY_STEP_DEG) -> list[dict]:
    """Per zone: the Monte Carlo impacts inside, their fraction and its interval, and the linear
    Gaussian's probability.

    Args:
      zones: from :func:`load_zones`.
      lat_deg, lon_deg: (n,) impact points of the samples [deg] (latitudes as the Earth model
        gives them: geocentric on the sphere, geodetic on WGS 84); read only where
        ``impact_mask``.
      impact_mask: (n,) bool, the samples with a trustworthy ground impact point (status landed
        or impact_powered); one whose coordinates are not finite counts as unknown.
      unknown_mask: (n,) bool, the samples without a trustworthy impact point (not flown,
        non-finite, flagged inaccurate); disjoint from ``impact_mask``. Samples in neither (e.g.
        no impact within the horizon) are outside every zone.
      n_samples: the number of samples (the denominator), at least the size of the two masks'
        union.
      linear: the linear footprint (a mapping with ``mean_lat_deg``, ``mean_lon_deg`` and the 2x2
        ``cov_en_km2`` [km^2], east/north about the mean), or None; without those keys (no
        linear landing) ``p_inside_linear`` is None.
      earth: "sphere" or "wgs84", the map of the linear Gaussian.
      max_step_deg: densification of the zone edges for the Gaussian integral.
    Returns:
      list of ``{name, n_inside, n_unknown, p_inside, ci95_low, ci95_high, p_inside_linear}``
      in zone order (``p_inside`` None when ``n_samples`` is 0).
    """
    _check_earth(earth)
    inside, imp, unk = _inside(zones, lat_deg, lon_deg, impact_mask, unknown_mask, n_samples)
    n_samples = int(n_samples)
    n_unknown = int(unk.sum())
    mean = _linear_gaussian(linear)
    rows = []
    for z, ins in zip(zones, inside):
        k = int(np.count_nonzero(ins))
        low = clopper_pearson(k, n_samples)[0]
        high = clopper_pearson(k + n_unknown, n_samples)[1]
        p_lin = None
        if mean is not None:
            p_lin = gaussian_zone_probability(z.geometry, *mean, earth=earth,
                                              max_step_deg=max_step_deg)
        rows.append({"name": z.name, "n_inside": k, "n_unknown": n_unknown,
                     "p_inside": k / n_samples if n_samples else None,
                     "ci95_low": low, "ci95_high": high, "p_inside_linear": p_lin})
    return rows


def _inside(zones, lat_deg, lon_deg, impact_mask, unknown_mask, n_samples):
    """((Z, n) bool: sample i's trustworthy impact lies inside zone z; the impact mask; the
    unknown mask (a non-finite impact point counted unknown)), checked as :func:`zone_table`
    documents."""
    lat = np.asarray(lat_deg, np.float64).ravel()
    lon = np.asarray(lon_deg, np.float64).ravel()
    imp = np.asarray(impact_mask, bool).ravel()
    unk = np.asarray(unknown_mask, bool).ravel()
    if not (lat.shape == lon.shape == imp.shape == unk.shape):
        raise ValueError("lat_deg, lon_deg, impact_mask and unknown_mask differ in length")
    if np.any(imp & unk):
        raise ValueError("impact_mask and unknown_mask overlap")
    finite = np.isfinite(lat) & np.isfinite(lon)
    unk = unk | (imp & ~finite)
    imp = imp & finite
    n_unknown = int(unk.sum())
    if int(n_samples) < int(imp.sum()) + n_unknown:
        raise ValueError(f"n_samples = {int(n_samples)} is less than the impacts and unknowns "
                         f"({int(imp.sum()) + n_unknown})")
    lat_i = lat[imp]
    lon_i = common.wrap_180_deg(lon[imp])  # [-180, 180)
    out = np.zeros((len(zones), len(lat)), bool)
    for j, z in enumerate(zones):
        shapely.prepare(z.geometry)
        inside = shapely.intersects_xy(z.geometry, lon_i, lat_i)
        on_am = lon_i == -180.0  # on the antimeridian: a part may end at +180 instead
        if np.any(on_am):
            inside = inside | (on_am & shapely.intersects_xy(z.geometry, 180.0, lat_i))
        out[j, imp] = inside
    return out, imp, unk


def any_body_zone_table(zones: Sequence[Zone], bodies: Sequence, n_samples: int) -> list[dict]:
    """Per zone, the samples in which any body hit inside (the ``any`` rows of ``--zones``).

    Args:
      zones: from :func:`load_zones`.
      bodies: per body ``(lat_deg, lon_deg, impact_mask, unknown_mask)`` of the same samples, as
        :func:`zone_table` takes them.
      n_samples: the number of samples.
    Returns:
      list of ``{name, n_inside, n_unknown, p_inside, ci95_low, ci95_high, p_inside_linear}``
      in zone order: a sample is inside when some body's trustworthy impact lies inside, unknown
      when none does and some body has no trustworthy impact point (so ``n_inside`` is at least
      every body's own); its Clopper-Pearson interval takes the unknowns outside for the low and
      inside for the high bound; ``p_inside_linear`` None (no one Gaussian describes several
      bodies).
    """
    n_samples = int(n_samples)
    hits, unknown = None, None
    for lat, lon, imp, unk in bodies:
        ins, _, u = _inside(zones, lat, lon, imp, unk, n_samples)
        hits = ins if hits is None else hits | ins
        unknown = u if unknown is None else unknown | u
    rows = []
    for j, z in enumerate(zones):
        k = int(np.count_nonzero(hits[j]))
        n_unknown = int(np.count_nonzero(unknown & ~hits[j]))
        rows.append({"name": z.name, "n_inside": k, "n_unknown": n_unknown,
                     "p_inside": k / n_samples if n_samples else None,
                     "ci95_low": clopper_pearson(k, n_samples)[0],
                     "ci95_high": clopper_pearson(k + n_unknown, n_samples)[1],
                     "p_inside_linear": None})
    return rows


def _linear_gaussian(linear):
    """(lat0, lon0, cov) of a linear footprint mapping, or None without a landing."""
    if not linear:
        return None
    try:
        lat0, lon0 = float(linear["mean_lat_deg"]), float(linear["mean_lon_deg"])
        cov = np.asarray(linear["cov_en_km2"], np.float64)
    except (KeyError, TypeError, ValueError):
        return None
    if cov.shape != (2, 2) or not (np.all(np.isfinite(cov)) and math.isfinite(lat0)
                                   and math.isfinite(lon0)):
        return None
    return lat0, lon0, cov


def _check_earth(earth):
    if earth not in EARTH_MODELS:
        raise ValueError(f"earth must be one of {EARTH_MODELS}, got {earth!r}")


# ---------------------------------------------------------------------------------------------
# The linear Gaussian's probability of a zone


def _rings(geometry) -> list[np.ndarray]:
    """Closed (m, 2) (lon, lat) rings of a Polygon/MultiPolygon: exteriors counter-clockwise,
    holes clockwise."""
    polys = geometry.geoms if isinstance(geometry, MultiPolygon) else [geometry]
    out = []
    for poly in polys:
        poly = orient(poly, 1.0)
        out.append(np.asarray(poly.exterior.coords, np.float64)[:, :2])
        out.extend(np.asarray(r.coords, np.float64)[:, :2] for r in poly.interiors)
    return out


def _densify(ring: np.ndarray, max_step_deg: float) -> np.ndarray:
    """A closed (lon, lat) ring with every edge cut into pieces of at most ``max_step_deg`` in
    longitude and latitude (straight in lon/lat, RFC 7946); still closed."""
    a, b = ring[:-1], ring[1:]
    span = np.max(np.abs(b - a), axis=1)
    n = np.maximum(1, np.ceil(span / max_step_deg)).astype(np.int64)
    edge = np.repeat(np.arange(len(a)), n)
    frac = (np.arange(int(n.sum())) - np.repeat(np.cumsum(n) - n, n)) / np.repeat(n, n)
    pts = a[edge] + (b - a)[edge] * frac[:, None]
    return np.vstack([pts, ring[-1:]])


def _project(ring: np.ndarray, lat0, lon0, earth) -> np.ndarray:
    """(m, 2) (east, north) [km] of a (lon, lat) ring about (lat0, lon0)."""
    fn = common.to_east_north_km if earth == "sphere" else geodesy_host.to_east_north_km
    e, n = fn(ring[:, 1], ring[:, 0], lat0, lon0)
    return np.stack([np.asarray(e, np.float64), np.asarray(n, np.float64)], axis=1)


def gaussian_polygon_mass(rings_xy: Sequence[np.ndarray]) -> float:
    """Standard bivariate normal mass inside closed planar rings (exact, Owen's T).

    Args:
      rings_xy: closed (m, 2) rings in whitened coordinates; counter-clockwise rings add their
        enclosed mass, clockwise ones subtract it (so a polygon with holes is its exterior
        counter-clockwise and its holes clockwise).
    Returns:
      the signed sum of the rings' masses (not clipped).
    """
    total = 0.0
    for ring in rings_xy:
        ring = np.asarray(ring, np.float64)
        a, b = ring[:-1], ring[1:]
        d = b - a
        length = np.hypot(d[:, 0], d[:, 1])
        ok = length > 0.0
        a, b, d, length = a[ok], b[ok], d[ok], length[ok]
        u = d / length[:, None]
        cross = a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]
        h = np.abs(a[:, 0] * u[:, 1] - a[:, 1] * u[:, 0])  # distance of the edge's line
        sa = a[:, 0] * u[:, 0] + a[:, 1] * u[:, 1]  # along-line positions from the foot
        sb = sa + length
        good = h > 1e-300  # a line through the origin: a degenerate triangle, no mass
        hg = np.where(good, h, 1.0)

        def f(s, hg=hg):
            t = s / hg
            return np.arctan(t) / (2.0 * math.pi) - owens_t(hg, t)

        tri = np.where(good, np.sign(cross) * (f(sb) - f(sa)), 0.0)
        total += float(np.sum(tri))
    return total


def gaussian_zone_probability(geometry, lat0_deg: float, lon0_deg: float, cov_en_km2,
                              earth: str = "sphere",
                              max_step_deg: float = DENSIFY_STEP_DEG) -> float:
    """Probability that a Gaussian of the local (east, north) map falls inside a zone.

    The Gaussian has mean (lat0, lon0) (the map's centre) and covariance ``cov_en_km2`` [km^2]
    in the azimuthal-equidistant (east, north) map about it (module docstring). A singular
    covariance reduces to the 1-D normal along its major axis (or the point mass at the mean).

    Args:
      geometry: shapely Polygon or MultiPolygon in (lon, lat) [deg] (edges straight in lon/lat).
      lat0_deg, lon0_deg: mean [deg] (geocentric on the sphere, geodetic on WGS 84).
      cov_en_km2: (2, 2) covariance [km^2].
      earth: "sphere" (``common.to_east_north_km``) or "wgs84" (``geodesy_host``).
      max_step_deg: longest densified edge piece in longitude or latitude [deg].
    Returns:
      probability in [0, 1].
    """
    _check_earth(earth)
    if not max_step_deg > 0.0:
        raise ValueError(f"max_step_deg must be > 0, got {max_step_deg!r}")
    cov = np.asarray(cov_en_km2, np.float64)
    cov = 0.5 * (cov + cov.T)
    w, v = np.linalg.eigh(cov)
    if not np.all(np.isfinite(w)) or w[0] < -1e-9 * max(abs(w[1]), 1e-300):
        raise ValueError("cov_en_km2 is not a finite positive semi-definite 2x2 matrix")
    antipode = 0.0
    a_lat, a_lon = -lat0_deg, common.wrap_180_deg(lon0_deg + 180.0)
    if shapely.intersects_xy(geometry, a_lon, a_lat) or (
            abs(a_lon) == 180.0 and shapely.intersects_xy(geometry, -a_lon, a_lat)):
        antipode = 1.0
    if w[1] <= 0.0:  # no spread: the point mass at the mean
        return float(bool(shapely.intersects_xy(geometry, common.wrap_180_deg(lon0_deg),
                                                lat0_deg)))
    rings = [_project(_densify(r, max_step_deg), lat0_deg, lon0_deg, earth)
             for r in _rings(geometry)]
    if w[0] <= 1e-12 * w[1]:
        p = _line_mass(rings, v[:, 1], math.sqrt(w[1]), geometry, lat0_deg, lon0_deg)
    else:
        chol_inv = np.linalg.inv(np.linalg.cholesky(cov))  # det > 0: keeps orientation
        p = gaussian_polygon_mass([r @ chol_inv.T for r in rings]) + antipode
    return float(min(max(p, 0.0), 1.0))


def _line_mass(rings, axis, sigma, geometry, lat0, lon0) -> float:
    """Mass of a 1-D normal N(0, sigma^2) along ``axis`` through the origin inside the projected
    rings (a rank-1 covariance)."""
    reach = 40.0 * sigma
    line = LineString([(-reach * axis[0], -reach * axis[1]), (reach * axis[0], reach * axis[1])])
    polys, current = [], None
    for ring in rings:
        if _signed_area(ring) > 0.0:
            current = [ring, []]
            polys.append(current)
        elif current is not None:
            current[1].append(ring)
    shape = shapely.make_valid(MultiPolygon([Polygon(s, h) for s, h in polys]))
    cut = shape.intersection(line)
    total = 0.0
    for seg in getattr(cut, "geoms", [cut]):
        if seg.is_empty or seg.geom_type != "LineString":
            continue
        (x1, y1), (x2, y2) = seg.coords[0], seg.coords[-1]
        t1 = (x1 * axis[0] + y1 * axis[1]) / sigma
        t2 = (x2 * axis[0] + y2 * axis[1]) / sigma
        total += abs(float(ndtr(max(t1, t2)) - ndtr(min(t1, t2))))
    return total


def _signed_area(ring) -> float:
    x, y = ring[:, 0], ring[:, 1]
    return 0.5 * float(np.sum(x[:-1] * y[1:] - x[1:] * y[:-1]))


# ---------------------------------------------------------------------------------------------
# Ellipses at any probability


def probability_sigma(probability) -> float:
    """Scale k of the 2-D Gaussian ellipse holding ``probability`` P: ``k = sqrt(chi2.ppf(P, 2))
    = sqrt(-2 ln(1 - P))`` (1 sigma holds 0.3935).

    Raises:
      ValueError: P not a number strictly between 0 and 1 (one line).
    """
    p = probability
    if isinstance(p, bool) or not isinstance(p, numbers.Real) or not 0.0 < float(p) < 1.0:
        raise ValueError(f"probability must be a number strictly between 0 and 1, got {p!r}")
    return math.sqrt(-2.0 * math.log1p(-float(p)))


def probability_ellipse(semi_major_km: float, semi_minor_km: float,
                        probability) -> tuple[float, float, float]:
    """(semi-major [km], semi-minor [km], sigma) of the ellipse holding ``probability``, from the
    1-sigma semi-axes: both scaled by ``sigma = probability_sigma(probability)``."""
    k = probability_sigma(probability)
    return k * float(semi_major_km), k * float(semi_minor_km), k


def with_probability_ellipses(ellipses: Sequence[Mapping] | None,
                              probabilities: Sequence) -> list[dict] | None:
    """The ellipse list with one ellipse per probability appended, in the order given.

    Args:
      ellipses: ``footprint_stats.ellipses`` output (``{sigma, probability, semi_major_km,
        semi_minor_km, orientation_deg}``, with a ``sigma`` 1 entry), or None (no footprint).
      probabilities: each P in (0, 1).
    Returns:
      a new list (the given entries copied, then ``{sigma, probability, semi_major_km,
      semi_minor_km, orientation_deg}`` per P, ``sigma`` = sqrt(chi2.ppf(P, 2))), or None when
      ``ellipses`` is None.
    Raises:
      ValueError: a bad P (checked before anything else), or no 1-sigma entry.
    """
    ks = [probability_sigma(p) for p in probabilities]
    if ellipses is None:
        return None
    out = [dict(e) for e in ellipses]
    one = next((e for e in ellipses if e.get("sigma") == 1), None)
    if one is None:
        raise ValueError("the ellipse list has no 1-sigma entry")
    for p, k in zip(probabilities, ks):
        out.append({"sigma": k, "probability": float(p),
                    "semi_major_km": k * float(one["semi_major_km"]),
                    "semi_minor_km": k * float(one["semi_minor_km"]),
                    "orientation_deg": float(one["orientation_deg"])})
    return out
