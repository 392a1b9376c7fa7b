"""Hazard-area (zone) products: reading GeoJSON zones, Monte Carlo counts and Clopper-Pearson
intervals, the linear Gaussian's probability of a polygon, ellipses at any probability."""

import json
import math

import numpy as np
import pytest
import shapely
from scipy.special import erf, ndtr
from scipy.stats import beta, chi2
from shapely.geometry import MultiPolygon, Polygon, box

from rocketjax.analysis import geodesy_host
from rocketjax.analysis.footprint_stats import ellipses as sigma_ellipses
from rocketjax.analysis.zones import (
    Zone,
    ZoneFileError,
    clopper_pearson,
    gaussian_polygon_mass,
    gaussian_zone_probability,
    load_zones,
    probability_ellipse,
    probability_sigma,
    with_probability_ellipses,
    zone_table,
    zones_from_geojson,
)
from rocketjax.core import common

COV = np.array([[4.0, 1.5], [1.5, 2.0]])  # km^2, anisotropic and tilted


def _feature(geom_type, coords, name=None):
    props = {} if name is None else {"name": name}
    return {"type": "Feature", "properties": props,
            "geometry": {"type": geom_type, "coordinates": coords}}


def _collection(*features):
    return {"type": "FeatureCollection", "features": list(features)}


def _ring(lon0, lat0, lon1, lat1):
    return [[lon0, lat0], [lon1, lat0], [lon1, lat1], [lon0, lat1], [lon0, lat0]]


def _crossing_number_inside(rings, lon, lat):
    """Independent point-in-polygon: even-odd ray casting over all rings (holes included)."""
    inside = np.zeros(lon.shape, bool)
    for ring in rings:
        r = np.asarray(ring, float)
        for (x1, y1), (x2, y2) in zip(r[:-1], r[1:]):
            straddle = (y1 > lat) != (y2 > lat)
            with np.errstate(divide="ignore", invalid="ignore"):
                x_cross = x1 + (lat - y1) * (x2 - x1) / (y2 - y1)
            inside ^= straddle & (lon < x_cross)
    return inside


# ---------------------------------------------------------------------------------------------
# Reading


def test_load_zones_polygons_holes_multipolygons_names(tmp_path):
    doc = _collection(
        _feature("Polygon", [_ring(10, 40, 12, 42), _ring(10.5, 40.5, 11, 41)], "range"),
        {"type": "Feature", "properties": {"note": "launch pad"},
         "geometry": {"type": "Point", "coordinates": [10, 40]}},
        _feature("MultiPolygon", [[_ring(178, -5, 180, 5)], [_ring(-180, -5, -178, 5)]]),
        _feature("Polygon", [_ring(0, 0, 1, 1)], 7),
        {"type": "Feature", "properties": None, "geometry": None},
    )
    path = tmp_path / "zones.geojson"
    path.write_text(json.dumps(doc))
    zones = load_zones(path)
    assert [z.name for z in zones] == ["range", "zone 3", "7"]
    assert all(isinstance(z, Zone) for z in zones)
    assert isinstance(zones[0].geometry, Polygon) and len(zones[0].geometry.interiors) == 1
    assert isinstance(zones[1].geometry, MultiPolygon) and len(zones[1].geometry.geoms) == 2
    assert zones[0].geometry.area == pytest.approx(4.0 - 0.25)


BAD_FILES = [
    ("{not json", "not JSON: Expecting property name enclosed in double quotes at line 1 column 2"),
    (json.dumps({"type": "Polygon", "coordinates": [_ring(0, 0, 1, 1)]}),
     "not a GeoJSON FeatureCollection (top-level type 'Polygon')"),
    (json.dumps([1, 2]), "not a GeoJSON FeatureCollection (top-level type 'list')"),
    (json.dumps({"type": "FeatureCollection", "features": {}}),
     "not a GeoJSON FeatureCollection: 'features' is not a list"),
    (json.dumps(_collection({"type": "Polygon"})), "feature 1: not a GeoJSON Feature"),
    (json.dumps(_collection()), "no Polygon or MultiPolygon features"),
    (json.dumps(_collection({"type": "Feature", "properties": {},
                             "geometry": {"type": "LineString", "coordinates": [[0, 0], [1, 1]]}})),
     "no Polygon or MultiPolygon features"),
    (json.dumps(_collection({"type": "Feature", "geometry": [1]})),
     "feature 1: 'geometry' is not a GeoJSON geometry object"),
    (json.dumps(_collection(_feature("Polygon", [[[0, 0], [1, 0], [1, 1], [0, 1]]], "a"))),
     "feature 1 ('a'): ring 1 (the exterior): not closed (first position [0.0, 0.0], last [0.0, 1.0])"),
    (json.dumps(_collection(_feature("Polygon", [_ring(0, 0, 4, 4), [[1, 1], [2, 1], [2, 2], [1, 2]]], "a"))),
     "feature 1 ('a'): ring 2 (a hole): not closed (first position [1.0, 1.0], last [1.0, 2.0])"),
    (json.dumps(_collection(_feature("Polygon", [[[0, 0], [1, 0], [0, 0]]], "a"))),
     "feature 1 ('a'): ring 1 (the exterior): 3 positions; a ring needs at least 4 (closed)"),
    (json.dumps(_collection(_feature("Polygon", [[[0, 0], [1, 1], [1, 0], [0, 1], [0, 0]]], "bow tie"))),
     "feature 1 ('bow tie'): invalid polygon: self-intersection at (lon, lat) = (0.5, 0.5)"),
    (json.dumps(_collection(_feature("Polygon", [_ring(0, 0, 1, 1), _ring(2, 2, 3, 3)], "a"))),
     "feature 1 ('a'): invalid polygon: hole lies outside shell at (lon, lat) = (2, 2)"),
    (json.dumps(_collection(_feature("MultiPolygon", [[_ring(0, 0, 2, 2)], [_ring(1, 1, 3, 3)]], "a"))),
     "feature 1 ('a'): invalid polygon: self-intersection at (lon, lat) = (1, 2)"),
    (json.dumps(_collection(_feature("Polygon", [_ring(170, 0, 190, 1)], "a"))),
     "feature 1 ('a'): ring 1 (the exterior), position 2: longitude 190 outside [-180, 180] (split a "
     "zone that crosses the antimeridian into parts, as RFC 7946 asks)"),
    (json.dumps(_collection(_feature("Polygon", [_ring(0, 80, 1, 95)], "a"))),
     "feature 1 ('a'): ring 1 (the exterior), position 3: latitude 95 outside [-90, 90]"),
    (json.dumps(_collection(_feature("Polygon", [[[0, 0], ["1", 0], [1, 1], [0, 0]]], "a"))),
     "feature 1 ('a'): ring 1 (the exterior), position 2: the longitude '1' is not a number"),
    (json.dumps(_collection(_feature("Polygon", [[[0, 0], [1, None], [1, 1], [0, 0]]], "a"))),
     "feature 1 ('a'): ring 1 (the exterior), position 2: the latitude None is not a number"),
    (json.dumps(_collection(_feature("Polygon", [[[0, 0], [1, True], [1, 1], [0, 0]]], "a"))),
     "feature 1 ('a'): ring 1 (the exterior), position 2: the latitude True is not a number"),
    ('{"type": "FeatureCollection", "features": [{"type": "Feature", "properties": {"name": "a"}, '
     '"geometry": {"type": "Polygon", "coordinates": [[[0, 0], [1, NaN], [1, 1], [0, 0]]]}}]}',
     "feature 1 ('a'): ring 1 (the exterior), position 2: the latitude nan is not finite"),
    (json.dumps(_collection(_feature("Polygon", [[[0, 0], [1], [1, 1], [0, 0]]], "a"))),
     "feature 1 ('a'): ring 1 (the exterior), position 2: not a [longitude, latitude] position"),
    (json.dumps(_collection(_feature("Polygon", [_ring(0, 0, 1, 1)], ["x"]))),
     "feature 1: the 'name' property is not a string"),
    (json.dumps(_collection(_feature("Polygon", [_ring(0, 0, 1, 1)], " "))),
     "feature 1: the 'name' property is empty"),
    (json.dumps(_collection(_feature("Polygon", [_ring(0, 0, 1, 1)], "a"),
                            _feature("Polygon", [_ring(2, 2, 3, 3)], "a"))),
     "feature 2 ('a'): duplicate zone name (also feature 1)"),
    (json.dumps(_collection(_feature("Polygon", {}, "a"))),
     "feature 1 ('a'): Polygon 'coordinates' is not a non-empty list of rings"),
    (json.dumps(_collection(_feature("MultiPolygon", [], "a"))),
     "feature 1 ('a'): MultiPolygon 'coordinates' is not a non-empty list of polygons"),
    (json.dumps(_collection(_feature("MultiPolygon", [[_ring(0, 0, 1, 1)], [[[5, 5], [6, 5], [6, 6], [5, 5.5]]]], "a"))),
     "feature 1 ('a'): polygon 2: ring 1 (the exterior): not closed (first position [5.0, 5.0], last [5.0, 5.5])"),
    (json.dumps(_collection(_feature("Polygon", [[[0, 0], [1, 0], [2, 0], [0, 0]]], "flat"))),
     "feature 1 ('flat'): invalid polygon: self-intersection at (lon, lat) = (1, 0)"),
]


@pytest.mark.parametrize("content, message", BAD_FILES)
def test_load_zones_bad_input_one_line(tmp_path, content, message):
    path = tmp_path / "zones.geojson"
    path.write_text(content)
    with pytest.raises(ZoneFileError) as err:
        load_zones(path)
    assert str(err.value) == f"{path}: {message}"
    assert "\n" not in str(err.value)
    assert isinstance(err.value, ValueError)


def test_load_zones_missing_file(tmp_path):
    path = tmp_path / "nowhere.geojson"
    with pytest.raises(ZoneFileError) as err:
        load_zones(path)
    msg = str(err.value)
    assert msg.startswith(f"{path}: cannot read the zones file: ") and "\n" not in msg
    assert "No such file" in msg


# ---------------------------------------------------------------------------------------------
# Clopper-Pearson


@pytest.mark.parametrize("k, n", [(0, 1), (0, 50), (1, 50), (17, 50), (49, 50), (50, 50),
                                  (3, 100000), (1, 1)])
def test_clopper_pearson_against_beta_quantiles(k, n):
    low, high = clopper_pearson(k, n)
    exp_low = 0.0 if k == 0 else beta.ppf(0.025, k, n - k + 1)
    exp_high = 1.0 if k == n else beta.ppf(0.975, k + 1, n - k)
    assert low == pytest.approx(exp_low, rel=1e-14, abs=0)
    assert high == pytest.approx(exp_high, rel=1e-14, abs=0)
    if k == 0:  # closed forms at the edges: (alpha/2)^(1/n)
        assert high == pytest.approx(1.0 - 0.025 ** (1.0 / n), rel=1e-12)
    if k == n:
        assert low == pytest.approx(0.025 ** (1.0 / n), rel=1e-12)
    assert 0.0 <= low <= k / n <= high <= 1.0


def test_clopper_pearson_edge_cases():
    assert clopper_pearson(0, 0) == (0.0, 1.0)
    for k, n in ((-1, 5), (6, 5)):
        with pytest.raises(ValueError):
            clopper_pearson(k, n)


# ---------------------------------------------------------------------------------------------
# Counts


@pytest.fixture(scope="module")
def samples():
    """3000 samples about (10 N, 179.5 E): impacts, unknowns and samples in neither."""
    rng = np.random.default_rng(20240611)
    n = 3000
    lat = 10.0 + rng.normal(0.0, 1.0, n)
    lon = common.wrap_180_deg(179.5 + rng.normal(0.0, 1.5, n))
    u = rng.uniform(size=n)
    impact = u < 0.9
    unknown = (u >= 0.9) & (u < 0.96)
    lat = np.where(impact, lat, np.nan)
    return lat, lon, impact, unknown


def test_zone_table_against_direct_count(samples):
    lat, lon, impact, unknown = samples
    holed = [_ring(178.0, 9.0, 180.0, 11.5), _ring(179.0, 9.5, 179.6, 10.2)]
    multi = [[_ring(179.0, 8.0, 180.0, 9.0)], [_ring(-180.0, 8.0, -179.0, 9.5)],
             [_ring(-179.5, 11.0, -178.0, 12.0), _ring(-179.0, 11.2, -178.5, 11.6)]]
    doc = _collection(_feature("Polygon", holed, "holed"),
                      _feature("MultiPolygon", multi, "split"))
    zones = zones_from_geojson(doc)
    rows = zone_table(zones, lat, lon, impact, unknown, len(lat))
    n_unknown = int(unknown.sum())
    expect_rings = [holed, [r for part in multi for r in part]]
    for row, rings in zip(rows, expect_rings):
        inside = _crossing_number_inside(rings, lon[impact], lat[impact])
        k = int(inside.sum())
        n = len(lat)
        assert row["n_inside"] == k > 20
        assert row["n_unknown"] == n_unknown
        assert row["p_inside"] == k / n
        assert row["ci95_low"] == pytest.approx(beta.ppf(0.025, k, n - k + 1), rel=1e-13)
        ku = k + n_unknown
        assert row["ci95_high"] == pytest.approx(beta.ppf(0.975, ku + 1, n - ku), rel=1e-13)
        assert row["p_inside_linear"] is None
        assert set(row) == {"name", "n_inside", "n_unknown", "p_inside", "ci95_low",
                            "ci95_high", "p_inside_linear"}
    assert [r["name"] for r in rows] == ["holed", "split"]


def test_zone_table_masks_and_boundaries():
    zone = [Zone("a", box(179.0, -1.0, 180.0, 1.0)), Zone("b", box(-180.0, -1.0, -179.0, 1.0))]
    lat = np.array([0.0, 0.0, 0.0, 0.0, np.nan, 0.5])
    lon = np.array([179.5, -180.0, 180.0, -179.5, 0.0, np.inf])
    impact = np.array([True, True, True, True, False, True])  # the last: not finite -> unknown
    unknown = np.array([False, False, False, False, True, False])
    rows = zone_table(zone, lat, lon, impact, unknown, 10)
    # lon = +-180 lies on both zones' boundary: counted in both (closed zones)
    assert [r["n_inside"] for r in rows] == [3, 3]
    assert [r["n_unknown"] for r in rows] == [2, 2]
    assert rows[0]["p_inside"] == 0.3
    with pytest.raises(ValueError, match="overlap"):
        zone_table(zone, lat, lon, impact, impact, 10)
    with pytest.raises(ValueError, match="n_samples"):
        zone_table(zone, lat, lon, impact, unknown, 5)
    with pytest.raises(ValueError, match="earth"):
        zone_table(zone, lat, lon, impact, unknown, 10, earth="flat")
    empty = zone_table(zone, lat[:0], lon[:0], impact[:0], unknown[:0], 0)
    assert empty[0]["p_inside"] is None and (empty[0]["ci95_low"], empty[0]["ci95_high"]) == (0, 1)


def test_zone_table_linear_none_without_landing(samples):
    lat, lon, impact, unknown = samples
    zones = [Zone("a", box(179.0, 9.0, 180.0, 11.0))]
    for lin in (None, {}, {"status": "no_impact", "error": "the mean-input flight did not land"}):
        assert zone_table(zones, lat, lon, impact, unknown, len(lat), lin)[0][
            "p_inside_linear"] is None
    lin = {"mean_lat_deg": 10.0, "mean_lon_deg": 179.8, "cov_en_km2": COV.tolist()}
    p = zone_table(zones, lat, lon, impact, unknown, len(lat), lin)[0]["p_inside_linear"]
    assert p == pytest.approx(gaussian_zone_probability(zones[0].geometry, 10.0, 179.8, COV))
    assert 0.99 < p <= 1.0


# ---------------------------------------------------------------------------------------------
# The Gaussian's probability of a polygon


def _gl_polygon_mass(rings, n_nodes=64, pieces=16):
    """Independent: (1/2pi) * integral over each edge's angle of (1 - exp(-r(theta)^2 / 2)),
    composite Gauss-Legendre in the angle, summed with the sign of the swept angle."""
    x, w = np.polynomial.legendre.leggauss(n_nodes)
    total = 0.0
    for ring in rings:
        for a, b in zip(ring[:-1], ring[1:]):
            th_a = math.atan2(a[1], a[0])
            dth = math.atan2(a[0] * b[1] - a[1] * b[0], a[0] * b[0] + a[1] * b[1])
            d = b - a
            edges = np.linspace(0.0, dth, pieces + 1)
            for t0, t1 in zip(edges[:-1], edges[1:]):
                th = th_a + 0.5 * (t0 + t1) + 0.5 * (t1 - t0) * x
                u = np.stack([np.cos(th), np.sin(th)], 1)
                # ray s u meets the line a + t d: s = (a x d) / (u x d)
                s = (a[0] * d[1] - a[1] * d[0]) / (u[:, 0] * d[1] - u[:, 1] * d[0])
                total += 0.5 * (t1 - t0) * float(np.sum(w * (1.0 - np.exp(-0.5 * s * s))))
    return total / (2.0 * math.pi)


def test_polygon_mass_closed_forms():
    for s, (cx, cy) in ((1.3, (0.0, 0.0)), (0.4, (0.7, -0.2)), (3.0, (-1.0, 2.5))):
        sq = np.array([[-s, -s], [s, -s], [s, s], [-s, s], [-s, -s]]) + [cx, cy]

        def side(c, s=s):
            return 0.5 * (erf((s + c) / math.sqrt(2)) - erf((c - s) / math.sqrt(2)))

        assert gaussian_polygon_mass([sq]) == pytest.approx(side(cx) * side(cy), abs=1e-15)
        assert gaussian_polygon_mass([sq[::-1]]) == pytest.approx(-side(cx) * side(cy),
                                                                  abs=1e-15)
    # the centred square: erf(s / sqrt 2)^2
    sq = np.array([[-1, -1], [1, -1], [1, 1], [-1, 1], [-1, -1]], float)
    assert gaussian_polygon_mass([sq]) == pytest.approx(erf(1 / math.sqrt(2)) ** 2, abs=1e-15)
    # half-plane y > 0 as a big box, and a wedge of angle phi from the origin
    hp = np.array([[-40, 0], [40, 0], [40, 40], [-40, 40], [-40, 0]], float)
    assert gaussian_polygon_mass([hp]) == pytest.approx(0.5, abs=1e-15)
    phi = 0.7
    wedge = np.array([[0, 0], [60, 0], [60 * math.cos(phi), 60 * math.sin(phi)], [0, 0]])
    assert gaussian_polygon_mass([wedge]) == pytest.approx(phi / (2 * math.pi), abs=1e-14)


def test_polygon_mass_against_quadrature():
    rng = np.random.default_rng(5)
    for _ in range(6):
        m = 7
        ang = np.sort(rng.uniform(0, 2 * math.pi, m))
        rad = rng.uniform(0.3, 3.0, m)
        c = rng.normal(0, 1.0, 2)
        ring = np.stack([c[0] + rad * np.cos(ang), c[1] + rad * np.sin(ang)], 1)
        ring = np.vstack([ring, ring[:1]])
        hole = 0.2 * (ring - ring.mean(0)) + ring[:-1].mean(0)
        rings = [ring, hole[::-1]]
        if not Polygon(ring, [hole]).is_valid:
            rings = [ring]
        assert gaussian_polygon_mass(rings) == pytest.approx(_gl_polygon_mass(rings), abs=1e-12)


def test_zone_probability_half_plane():
    """The meridian through the mean is a straight line through the centre of the map: a zone
    bounded by it holds exactly half of any centred Gaussian."""
    lat0, lon0 = 28.5, -80.6
    east = box(lon0, lat0 - 2.0, lon0 + 2.0, lat0 + 2.0)
    west = box(lon0 - 2.0, lat0 - 2.0, lon0, lat0 + 2.0)
    for earth in ("sphere", "wgs84"):
        pe = gaussian_zone_probability(east, lat0, lon0, COV, earth=earth, max_step_deg=0.02)
        pw = gaussian_zone_probability(west, lat0, lon0, COV, earth=earth, max_step_deg=0.02)
        assert pe == pytest.approx(0.5, abs=1e-12)
        assert pw == pytest.approx(0.5, abs=1e-12)


def _mc_probability(geometry, lat0, lon0, cov, n, earth, seed):
    rng = np.random.default_rng(seed)
    x = rng.multivariate_normal([0.0, 0.0], cov, n)
    inv = common.from_east_north_km if earth == "sphere" else geodesy_host.from_east_north_km
    la, lo = inv(x[:, 0], x[:, 1], lat0, lon0)
    return np.count_nonzero(shapely.intersects_xy(geometry, lo, la)) / n


@pytest.mark.parametrize("earth, n", [("sphere", 400_000), ("wgs84", 20_000)])
def test_zone_probability_against_monte_carlo(earth, n):
    lat0, lon0 = 45.0, 179.99  # the Gaussian straddles the antimeridian
    cov = np.array([[300.0, -120.0], [-120.0, 150.0]])  # km^2
    holed = Polygon([(179.8, 44.8), (180.0, 44.9), (180.0, 45.2), (179.9, 45.25)],
                    [[(179.95, 44.95), (179.99, 44.95), (179.99, 45.05), (179.95, 45.05)]])
    split = MultiPolygon([box(179.9, 44.7, 180.0, 44.95),
                          Polygon([(-180.0, 44.7), (-179.7, 44.8), (-179.8, 45.1),
                                   (-180.0, 44.95)])])
    for geom in (holed, split):
        p = gaussian_zone_probability(geom, lat0, lon0, cov, earth=earth)
        q = _mc_probability(geom, lat0, lon0, cov, n, earth, seed=11)
        se = math.sqrt(p * (1 - p) / n)
        assert 0.05 < p < 0.95
        assert abs(q - p) < 4.0 * se, (p, q, se)


def test_zone_probability_converges_with_densification():
    """Edges straight in lon/lat are curves in the map: the result settles as they are cut
    finer (a large zone near the pole, where lon/lat lines bend most)."""
    lat0, lon0 = 84.1, 30.0
    cov = np.array([[400.0, 0.0], [0.0, 400.0]])
    zone = box(0.0, 84.0, 60.0, 85.0)  # its south edge: the parallel 84 N, 11 km from the mean
    coarse = gaussian_zone_probability(zone, lat0, lon0, cov, max_step_deg=5.0)
    fine = gaussian_zone_probability(zone, lat0, lon0, cov, max_step_deg=0.01)
    finer = gaussian_zone_probability(zone, lat0, lon0, cov, max_step_deg=0.002)
    assert abs(coarse - fine) > 1e-3  # the densification matters here
    assert abs(fine - finer) < 1e-7


def test_zone_probability_degenerate_and_global():
    lat0, lon0 = 10.0, 20.0
    zone = box(lon0 - 1.0, lat0 - 1.0, lon0 + 1.0, lat0 + 1.0)
    assert gaussian_zone_probability(zone, lat0, lon0, np.zeros((2, 2))) == 1.0
    assert gaussian_zone_probability(box(0, 0, 1, 1), lat0, lon0, np.zeros((2, 2))) == 0.0
    # rank 1 along east (sigma 3 km): the 1-D normal over the part of the map's east axis (the
    # great circle leaving the mean due east: tan(lat) = tan(lat0) cos(dlon)) inside the zone
    strip = box(lon0 + 0.01, lat0 - 1.0, lon0 + 0.04, lat0 + 1.0)
    ends = []
    for dlon in (0.01, 0.04):
        lat_x = math.degrees(math.atan(math.tan(math.radians(lat0)) * math.cos(math.radians(dlon))))
        e, n = common.to_east_north_km(lat_x, lon0 + dlon, lat0, lon0)
        assert abs(n) < 1e-9
        ends.append(e)
    expect = ndtr(ends[1] / 3.0) - ndtr(ends[0] / 3.0)
    got = gaussian_zone_probability(strip, lat0, lon0, np.diag([9.0, 0.0]))
    assert got == pytest.approx(expect, rel=1e-9)
    # a zone holding the mean's antipode (where the map is singular), with and without the mean
    world = Polygon([(-179.0, -89.0), (179.0, -89.0), (179.0, 89.0), (-179.0, 89.0)])
    assert gaussian_zone_probability(world, lat0, lon0, COV, max_step_deg=0.5) == pytest.approx(
        1.0, abs=1e-12)
    far = box(-175.0, -40.0, -150.0, 20.0)  # holds the antipode (-10, -160), not the mean
    assert gaussian_zone_probability(far, lat0, lon0, COV, max_step_deg=0.5) == pytest.approx(
        0.0, abs=1e-12)
    with pytest.raises(ValueError):
        gaussian_zone_probability(zone, lat0, lon0, np.array([[1.0, 0.0], [0.0, -1.0]]))


# ---------------------------------------------------------------------------------------------
# Ellipses at any probability


@pytest.mark.parametrize("p", [0.01, 0.5, 0.9, 0.95, 0.99, 0.999, 0.999999])
def test_probability_ellipse_scales_the_one_sigma_one(p):
    a1, b1 = 3.2, 1.1
    a, b, k = probability_ellipse(a1, b1, p)
    assert k == pytest.approx(math.sqrt(chi2.ppf(p, 2)), rel=1e-12)
    assert a == pytest.approx(k * a1, rel=1e-15) and b == pytest.approx(k * b1, rel=1e-15)


def test_with_probability_ellipses_appends_in_order():
    base = sigma_ellipses(COV)
    out = with_probability_ellipses(base, [0.999, 0.99])
    assert out[:3] == base and len(out) == 5
    for e, p in zip(out[3:], (0.999, 0.99)):
        k = math.sqrt(chi2.ppf(p, 2))
        assert set(e) == set(base[0])
        assert e["probability"] == p and e["sigma"] == pytest.approx(k, rel=1e-12)
        assert e["semi_major_km"] == pytest.approx(k * base[0]["semi_major_km"], rel=1e-12)
        assert e["semi_minor_km"] == pytest.approx(k * base[0]["semi_minor_km"], rel=1e-12)
        assert e["orientation_deg"] == base[0]["orientation_deg"]
    # the 2-sigma ellipse is the one of probability 1 - exp(-2)
    e2 = with_probability_ellipses(base, [1.0 - math.exp(-2.0)])[-1]
    assert e2["semi_major_km"] == pytest.approx(base[1]["semi_major_km"], rel=1e-12)
    assert with_probability_ellipses(None, [0.9]) is None


@pytest.mark.parametrize("p", [0.0, 1.0, -0.1, 1.5, math.nan, math.inf, True, "0.9", None])
def test_bad_probability_one_line(p):
    with pytest.raises(ValueError) as err:
        probability_sigma(p)
    assert str(err.value) == f"probability must be a number strictly between 0 and 1, got {p!r}"
    with pytest.raises(ValueError):
        with_probability_ellipses(None, [0.5, p])
