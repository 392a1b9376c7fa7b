"""Risk products: the population grid (reader, cell areas, lookup), the casualty expectation Ec
against an independent direct count on samples.csv (``rocketjax.reference.risk``), and small zone
probabilities by importance sampling (``--rare``) against the linear Gaussian's exact probability
on a near-linear case, deterministic whatever the chunking.

The flights are the seed's vehicle with a coarse [solver] (accuracy is not the point here), on
the sphere, so the lookup's geocentric-to-geodetic conversion is exercised."""

import contextlib
import csv
import io
import json
import math

import numpy as np
import pytest

from rocketjax.analysis import dispersion
from rocketjax.analysis.linear import linear_footprint
from rocketjax.analysis.rare import LatentMap, rare_zone_probability
from rocketjax.analysis.risk import (
    PopulationGridError,
    RiskBody,
    casualty_expectation,
    cell_area_m2,
    geocentric_to_geodetic_deg,
    read_population_text,
)
from rocketjax.analysis.zones import gaussian_zone_probability, zones_from_geojson
from rocketjax.cli import main
from rocketjax.core.common import from_east_north_km
from rocketjax.io.tables import read_samples_csv
from rocketjax.reference import risk as reference
from rocketjax.scenario import scenario_from_dict

SOLVER = {"powered_steps": 60}
SCENARIO = "[solver]\npowered_steps = 60\n"
N_SAMPLES = 300
AREA_M2 = 8.0


def run_cli(argv):
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main([str(a) for a in argv])
    return code, out.getvalue(), err.getvalue()


def grid_text(people, x0, y0, cell, corner=True, nodata=-9999):
    kx, ky = ("xllcorner", "yllcorner") if corner else ("xllcenter", "yllcenter")
    off = 0.0 if corner else 0.5 * cell
    head = (f"ncols {people.shape[1]}\nnrows {people.shape[0]}\n{kx} {x0 + off!r}\n"
            f"{ky} {y0 + off!r}\ncellsize {cell!r}\nNODATA_value {nodata}\n")
    return head + "\n".join(" ".join(f"{v:g}" for v in row) for row in people) + "\n"


# ---------------------------------------------------------------------------------------------
# Cell geometry and the reader (no flights)


def test_cell_area_is_exact_on_the_ellipsoid():
    # the whole ellipsoid: 4 pi times the authalic radius squared (WGS 84: 510,065,621.7 km^2)
    assert cell_area_m2(-90.0, 90.0, 360.0) == pytest.approx(5.10065621724e14, rel=1e-11)
    for lat in (-89.5, -60.0, 0.0, 36.43, 71.2):
        for d in (1e-3, 0.0083333, 0.25, 1.0):
            assert cell_area_m2(lat, lat + d, d) == pytest.approx(
                reference.cell_area_m2(lat, lat + d, d), rel=1e-11)


def test_geocentric_to_geodetic():
    for lat in (-89.0, -45.0, -10.0, 0.0, 21.6, 60.0, 89.9):
        assert float(geocentric_to_geodetic_deg(lat)) == pytest.approx(
            reference.geodetic_from_geocentric_deg(lat), abs=1e-12)
    assert float(geocentric_to_geodetic_deg(45.0)) - 45.0 == pytest.approx(0.1924, abs=1e-4)


def test_corner_and_centre_headers_agree_and_cells_are_half_open():
    people = np.arange(12.0).reshape(3, 4)
    a = read_population_text(grid_text(people, 10.0, 20.0, 0.5), "a.asc")
    b = read_population_text(grid_text(people, 10.0, 20.0, 0.5, corner=False), "b.asc")
    assert (a.x0_deg, a.y0_deg) == pytest.approx((b.x0_deg, b.y0_deg), abs=1e-12)
    assert np.array_equal(a.people, b.people)
    # row 0 is the north: lat [21.0, 21.5); west edge in, east edge out
    row, col, inside = a.cell_of([21.0, 20.0, 21.49, 21.5, 20.2, 20.2],
                                 [10.0, 10.0, 11.99, 10.0, 12.0, 9.99])
    assert inside.tolist() == [True, True, True, False, False, False]
    assert row[:3].tolist() == [0, 2, 0] and col[:3].tolist() == [0, 0, 3]
    # longitudes are wrapped into the grid's span
    w = read_population_text(grid_text(np.ones((2, 4)), 350.0, 0.0, 5.0), "w.asc")
    _, col, inside = w.cell_of([1.0, 1.0, 1.0], [5.0, -5.0, 10.0])
    assert col.tolist()[:2] == [3, 1] and inside.tolist() == [True, True, False]


@pytest.mark.parametrize("text, line, words", [
    ("ncols 2\nnrows 1\nxllcorner 0\nyllcorner 0\ncellsize 1\n1 2 3\n", 6, "3 values"),
    ("ncols 2\nnrows 2\nxllcorner 0\nyllcorner 0\ncellsize 1\n1 2\n3 x\n", 7, "'x'"),
    ("ncols 2\nnrows 2\nxllcorner 0\nyllcorner 0\ncellsize 1\n1 2\n", 6, "after 1 rows"),
    ("ncols 2\nnrows 1\nxllcorner 0\nyllcorner 0\ncellsize 1\n1 -3\n", 6, "-3 people"),
    ("ncols 2\nnrows 1\nxllcorner 0\nyllcorner 0\ncellsize 1\n1 nan\n", 6, "nan people"),
    ("ncols 2\nnrows 1\nxllcorner 0\nyllcorner 0\ncellsize 1\nNODATA_value -9\n1 -9\n3 4\n",
     8, "2 rows"),
    ("ncols 2\nnrows 1\nxllcorner 0\nyllcorner 0\ncelsize 1\n1 2\n", 5, "celsize"),
    ("ncols 2\nnrows 1\nxllcorner 0\nyllcorner 0\ncellsize 0\n1 2\n", None, "positive"),
    ("ncols 2.5\nnrows 1\nxllcorner 0\nyllcorner 0\ncellsize 1\n1 2\n", None, "integer"),
    ("ncols 2\nnrows 1\nyllcorner 0\ncellsize 1\n1 2\n", 5, "xllcorner or xllcenter missing"),
    ("ncols 2\nnrows 1\nxllcorner 0\nyllcorner 89.5\ncellsize 1\n1 2\n", None, "[-90, 90]"),
    ("ncols 2\nnrows 1\nxllcorner 0\nyllcorner 0\ncellsize abc\n1 2\n", 5, "not a number"),
])
def test_bad_grid_names_file_and_line(text, line, words):
    with pytest.raises(PopulationGridError) as e:
        read_population_text(text, "pop.asc")
    msg = str(e.value)
    assert msg.startswith("pop.asc: ") and "\n" not in msg
    assert words in msg
    assert e.value.line == line


def test_nodata_and_no_hit_rule():
    people = np.array([[10.0, -9999.0], [0.0, 40.0]])
    g = read_population_text(grid_text(people, 0.0, 0.0, 1.0), "g.asc")
    n = 50
    lat, lon = np.full(n, 5.0), np.full(n, 5.0)  # off the grid
    lat[:3], lon[:3] = 1.5, 1.5  # NODATA
    body = RiskBody("payload", 4.0, lat, lon, np.ones(n, bool), np.zeros(n, bool))
    ce = casualty_expectation(g, [body], n, "wgs84")
    r = ce.doc
    assert r["ec"] == 0.0 and r["n_outside"] == n and r["n_nodata"] == 3
    rho_max = 40.0 / cell_area_m2(0.0, 1.0, 1.0)
    assert r["ec_ci95_low"] == 0.0
    assert r["ec_ci95_high"] == pytest.approx(3.0 * rho_max * 4.0 / n, rel=1e-12)
    # untrustworthy impacts are excluded and counted; all casualty areas 0 is bad input
    unk = np.zeros(n, bool)
    unk[10:20] = True
    lat2 = lat.copy()
    lat2[:] = 0.5
    lon2 = np.full(n, 1.5)
    imp = ~unk
    r2 = casualty_expectation(g, [RiskBody("payload", 4.0, lat2, lon2, imp, unk)], n, "wgs84")
    assert r2.doc["n_untrustworthy"] == 10
    assert r2.doc["ec"] == pytest.approx(40 * 4.0 * 40.0 / cell_area_m2(0.0, 1.0, 1.0) / n)
    assert r2.doc["ec_ci95_low"] < r2.doc["ec"] < r2.doc["ec_ci95_high"]
    with pytest.raises(ValueError, match="not all 0"):
        casualty_expectation(g, [body._replace(casualty_area_m2=0.0)], n, "wgs84")


# ---------------------------------------------------------------------------------------------
# Ec through the command line, against a direct count on samples.csv


@pytest.fixture(scope="module")
def ec_run(tmp_path_factory):
    d = tmp_path_factory.mktemp("risk")
    (d / "sc.toml").write_text(SCENARIO)
    rng = np.random.default_rng(3)
    people = np.round(rng.gamma(0.6, 300.0, (64, 76)), 1)  # 0.25 deg cells, 78..97 E, 14..30 N
    people[:10, :12] = -9999.0
    (d / "pop.asc").write_text(grid_text(people, 78.0, 14.0, 0.25, corner=False))
    code, out, err = run_cli(["footprint", d / "sc.toml", "--samples", N_SAMPLES, "--seed", 4,
                              "--population", d / "pop.asc", "--casualty-area-m2", AREA_M2,
                              "--json", "--out", d / "out"])
    assert code == 0, err
    return json.loads(out), d, err


def test_ec_equals_a_direct_count_on_samples_csv(ec_run):
    doc, d, err = ec_run
    r = doc["risk"]
    rows = read_samples_csv(d / "out" / "samples.csv")
    assert len(rows) == N_SAMPLES
    hit = [row["status"] in ("landed", "impact_powered") for row in rows]
    lat = [row["landing_lat_deg"] if h else math.nan for row, h in zip(rows, hit)]
    lon = [row["landing_lon_deg"] if h else math.nan for row, h in zip(rows, hit)]
    ec, contrib, outside = reference.casualty_expectation(d / "pop.asc", lat, lon, AREA_M2,
                                                          geocentric=True)
    assert ec > 0
    assert r["ec"] == pytest.approx(ec, rel=1e-10)
    assert r["n_outside"] == outside
    s = np.std(contrib, ddof=1) / math.sqrt(N_SAMPLES)
    assert r["ec_ci95_high"] == pytest.approx(ec + 1.959964 * s, rel=1e-6)
    assert r["ec_ci95_low"] == pytest.approx(max(0.0, ec - 1.959964 * s), rel=1e-6, abs=1e-300)
    assert r["by_body"]["payload"]["ec"] == r["ec"]
    assert r["by_body"]["payload"]["casualty_area_m2"] == AREA_M2
    assert r["n_untrustworthy"] == sum(
        row["status"] not in ("landed", "impact_powered", "no_impact") for row in rows)
    if outside:
        assert "outside the population grid" in err
    # risk.csv: one row per cell hit, its Ec summing to the total
    with open(d / "out" / "risk.csv") as f:
        cells = list(csv.DictReader(f))
    assert sum(float(c["ec"]) for c in cells) == pytest.approx(r["ec"], rel=1e-10)
    assert sum(int(c["payload_impacts"]) for c in cells) == sum(hit) - outside
    assert (d / "out" / "risk.png").stat().st_size > 10000
    assert "risk.png" in doc["files"] and "risk.csv" in doc["files"]


@pytest.mark.parametrize("extra, words", [
    (["--population", "missing.asc", "--casualty-area-m2", "1"], "missing.asc"),
    (["--population", "POP"], "--casualty-area-m2"),
    (["--population", "POP", "--casualty-area-m2", "0"], "every casualty area is 0"),
    (["--population", "POP", "--casualty-area-m2", "-1"], "--casualty-area-m2"),
    (["--population", "BAD", "--casualty-area-m2", "1"], "line 7"),
    (["--rare"], "--rare needs --zones"),
    (["--casualty-area-m2", "3"], "needs --population"),
])
def test_bad_risk_input_is_one_line_exit_2(ec_run, extra, words):
    _, d, _ = ec_run
    (d / "bad.asc").write_text("ncols 2\nnrows 2\nxllcorner 0\nyllcorner 0\ncellsize 1\n"
                               "1 2\n3\n")
    extra = [str(d / "pop.asc") if a == "POP" else str(d / "bad.asc") if a == "BAD" else a
             for a in extra]
    code, out, err = run_cli(["footprint", d / "sc.toml", "--samples", 10, *extra])
    assert code == 2
    assert out == ""
    assert words in err and "Traceback" not in err and len(err.strip().splitlines()) == 1


# ---------------------------------------------------------------------------------------------
# --rare: importance sampling about the design point


def test_latent_map_is_the_samplers():
    sc = scenario_from_dict({"solver": SOLVER, "dispersion": {
        "azimuth_deg": 0.05, "elevation_deg": {"uniform": [59.9, 60.1]}, "cd": 0.003,
        "correlation": {"elevation_deg,cd": 0.6, "azimuth_deg,cd": -0.3}}})
    spec, base = sc.dispersion, sc.params()
    drawn = dispersion.sample_inputs(spec, base, 11, 1000, 40)
    import jax

    key = jax.random.PRNGKey(11)
    eps = np.stack([np.asarray(jax.random.normal(jax.random.fold_in(key, i), (3,)))
                    for i in range(1000, 1040)])
    lm = LatentMap(spec, base)
    mapped = lm.values(eps)
    for k in spec.names():
        assert np.allclose(mapped[k], drawn[k], rtol=1e-13, atol=1e-12), k
    # the map's exact derivative (the design point's gradients) against central differences
    u, h = eps[3], 1e-6
    fd = np.stack([(np.array([lm.values(u + h * e)[k][0] for k in lm.names])
                    - np.array([lm.values(u - h * e)[k][0] for k in lm.names])) / (2 * h)
                   for e in np.eye(3)], axis=1)
    assert np.allclose(lm.dx_du(u), fd, rtol=1e-6, atol=1e-12)


def far_zone(sc, k_sigma):
    """A box beyond k_sigma along the linear footprint's major axis (6 sigma deep, +-4 wide)."""
    lin = linear_footprint(sc)
    cov = np.asarray(lin["cov_en_km2"])
    lat0, lon0 = lin["mean_lat_deg"], lin["mean_lon_deg"]
    w, v = np.linalg.eigh(cov)
    s, sm = math.sqrt(w[1]), math.sqrt(w[0])
    ring = []
    for a, b in ((k_sigma, -4), (k_sigma + 6, -4), (k_sigma + 6, 4), (k_sigma, 4), (k_sigma, -4)):
        e, n = a * s * v[:, 1] + b * max(sm, 0.3 * s) * v[:, 0]
        la, lo = from_east_north_km(e, n, lat0, lon0)
        ring.append([float(lo), float(la)])
    zone = zones_from_geojson({"type": "FeatureCollection", "features": [
        {"type": "Feature", "properties": {"name": "far"},
         "geometry": {"type": "Polygon", "coordinates": [ring]}}]})[0]
    return zone, gaussian_zone_probability(zone.geometry, lat0, lon0, cov)


@pytest.fixture(scope="module")
def near_linear():
    """The seed's vehicle with a hundredth of its default dispersion: the landing is linear in
    the inputs to a few 1e-3 of a sigma out to 6 sigma."""
    sc = scenario_from_dict({"solver": SOLVER, "dispersion": {
        "azimuth_deg": 0.0005, "elevation_deg": 0.0001, "cd": 0.00003}})
    zone, p_lin = far_zone(sc, 5.73)
    return sc, zone, p_lin


def test_rare_agrees_with_the_linear_gaussian_at_1e_8(near_linear):
    sc, zone, p_lin = near_linear
    assert 3e-9 < p_lin < 3e-8
    r = rare_zone_probability(sc, zone, 1000, 0)
    row = r.row
    assert row["ci95_low"] <= p_lin <= row["ci95_high"]
    assert abs(row["p_inside"] / p_lin - 1.0) < 0.2
    assert row["standard_error"] / row["p_inside"] < 0.1
    assert row["design_points"][0]["converged"]
    assert row["beta"] == pytest.approx(5.73, abs=0.05)
    assert 50 < row["effective_samples"] <= 1000
    assert row["plain_mc_equivalent"] > 1e9  # what plain Monte Carlo would need for this interval
    assert set(row["design_point"]) == {"cd", "azimuth_deg", "elevation_deg"}
    w = r.samples["weight"]
    assert np.all(np.isfinite(w)) and np.all(w > 0)


def test_rare_is_deterministic_whatever_the_chunking(near_linear):
    sc, zone, _ = near_linear
    a = rare_zone_probability(sc, zone, 600, 7, chunk=600)
    b = rare_zone_probability(sc, zone, 600, 7, chunk=128)
    for k in ("p_inside", "ci95_low", "ci95_high", "effective_samples"):
        assert a.row[k] == b.row[k], k
    assert np.array_equal(a.samples["weight"], b.samples["weight"])
    c = rare_zone_probability(sc, zone, 600, 8, chunk=600)
    assert c.row["p_inside"] != a.row["p_inside"]


def test_cli_rare_rows_fallback_and_rare_csv(tmp_path):
    """--rare on the command line: the far zone by importance sampling, a zone about the nominal
    landing by plain Monte Carlo (its design point the latent origin), rare.csv's weights."""
    sc = scenario_from_dict({"solver": SOLVER, "dispersion": {
        "azimuth_deg": 0.0005, "elevation_deg": 0.0001, "cd": 0.00003}})
    far, p_lin = far_zone(sc, 5.0)
    lin = linear_footprint(sc)
    la, lo = lin["mean_lat_deg"], lin["mean_lon_deg"]
    near = [[lo - 1, la - 1], [lo + 1, la - 1], [lo + 1, la + 1], [lo - 1, la + 1],
            [lo - 1, la - 1]]
    feats = [{"type": "Feature", "properties": {"name": "far"},
              "geometry": {"type": "Polygon",
                           "coordinates": [[list(c) for c in far.geometry.exterior.coords]]}},
             {"type": "Feature", "properties": {"name": "near"},
              "geometry": {"type": "Polygon", "coordinates": [near]}}]
    (tmp_path / "z.geojson").write_text(json.dumps({"type": "FeatureCollection",
                                                    "features": feats}))
    (tmp_path / "sc.toml").write_text(SCENARIO + "[dispersion]\nazimuth_deg = 0.0005\n"
                                      "elevation_deg = 0.0001\ncd = 0.00003\n")
    code, out, err = run_cli(["footprint", tmp_path / "sc.toml", "--samples", 200,
                              "--zones", tmp_path / "z.geojson", "--rare", "--rare-samples", 400,
                              "--json", "--out", tmp_path / "out"])
    assert code == 0, err
    doc = json.loads(out)
    far_row, near_row = doc["zones"]
    assert far_row["method"] == "importance_sampling" and far_row["n_rare_samples"] == 400
    assert far_row["ci95_low"] <= p_lin <= far_row["ci95_high"]
    assert far_row["mc"]["n_inside"] == 0  # 200 plain samples see nothing at 3e-7
    assert near_row["method"] == "monte_carlo" and near_row["beta"] == 0.0
    assert near_row["p_inside"] == near_row["mc"]["p_inside"] == 1.0
    assert near_row["design_point"]["cd"] == pytest.approx(0.3)
    with open(tmp_path / "out" / "rare.csv") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 400 and {r["zone"] for r in rows} == {"far"}
    p = sum(float(r["weight"]) * int(r["inside"]) for r in rows) / 400
    assert p == pytest.approx(far_row["p_inside"], rel=1e-12)
    assert "rare.csv" in doc["files"]
    kml = (tmp_path / "out" / "footprint.kml").read_text()
    assert "by importance sampling" in kml and "plain Monte Carlo 0 impacts inside" in kml


def test_rare_mixture_over_two_regions(near_linear):
    """A MultiPolygon with a part on each side of the footprint: one design point per part, the
    flights shared between them, the estimate the sum of the two linear probabilities."""
    sc, zone, p_far = near_linear
    lin = linear_footprint(sc)
    lat0, lon0 = lin["mean_lat_deg"], lin["mean_lon_deg"]
    ring = np.asarray(zone.geometry.exterior.coords)
    # the far box mirrored through the mean (in lon/lat: the footprint is a few km across)
    mirror = np.stack([2 * lon0 - ring[:, 0], 2 * lat0 - ring[:, 1]], axis=1)[::-1]
    both = zones_from_geojson({"type": "FeatureCollection", "features": [
        {"type": "Feature", "properties": {"name": "both sides"},
         "geometry": {"type": "MultiPolygon", "coordinates": [[ring.tolist()],
                                                              [mirror.tolist()]]}}]})[0]
    p_lin = gaussian_zone_probability(both.geometry, lat0, lon0, lin["cov_en_km2"])
    assert p_lin == pytest.approx(2 * p_far, rel=0.05)
    r = rare_zone_probability(sc, both, 1000, 3)
    parts = sorted(d["part"] for d in r.row["design_points"] if d["n_samples"])
    assert parts == [0, 1]
    assert all(300 <= d["n_samples"] <= 700 for d in r.row["design_points"] if d["n_samples"])
    assert r.row["ci95_low"] <= p_lin <= r.row["ci95_high"]


@pytest.mark.slow  # 21 s; CI keeps the other --rare tests
def test_rare_stratifies_ensemble_members():
    """A two-member wind ensemble (calm, and a light westerly aloft): each member gets half the
    flights and its own design point, and the estimate is the mean of the members' linear
    probabilities (each member's own near-linear Gaussian)."""
    alt = [0.0, 5000.0, 15000.0]
    calm, west = [0.0, 0.0, 0.0], [0.0, 0.03, 0.03]  # the flight is very sensitive aloft
    disp = {"azimuth_deg": 0.0005, "elevation_deg": 0.0001, "cd": 0.00003}

    def scen(east, north, member=False):
        d = dict(disp, **({"wind_member": "uniform"} if member else {}))
        return scenario_from_dict({"solver": SOLVER, "dispersion": d, "wind": {
            "altitude_m": alt, "east_mps": east, "north_mps": north}})

    ens = scen([calm, west], [calm, calm], member=True)
    one = [scen(calm, calm), scen(west, calm)]
    zone, _ = far_zone(one[0], 4.0)
    p = []
    for sc in one:
        lin = linear_footprint(sc)
        p.append(gaussian_zone_probability(zone.geometry, lin["mean_lat_deg"],
                                           lin["mean_lon_deg"], lin["cov_en_km2"]))
    lm = LatentMap(ens.dispersion, ens.params())
    assert lm.n_members == 2 and lm.dim == 3 and lm.member == "wind_member"
    r = rare_zone_probability(ens, zone, 800, 1)
    members = {d["member"]: d["n_samples"] for d in r.row["design_points"] if d["n_samples"]}
    assert sum(v for k, v in members.items() if k == 0) == 400
    assert np.array_equal(np.unique(r.samples["wind_member"]), [0.0, 1.0])
    assert np.count_nonzero(r.samples["wind_member"] == 1.0) == 400
    p_strat = 0.5 * (p[0] + p[1])
    assert r.row["ci95_low"] <= p_strat <= r.row["ci95_high"]


@pytest.mark.parametrize("disp", [None, {
    "azimuth_deg": 0.05, "elevation_deg": {"uniform": [59.98, 60.02]}, "cd": 0.003,
    "correlation": {"elevation_deg,cd": 0.6}}], ids=["default", "uniform-correlated"])
def test_rare_agrees_with_plain_monte_carlo_on_a_nonlinear_case(disp):
    """The seed's default dispersion (a footprint 270 km long, curved), and one with a uniform
    elevation correlated with cd: a zone of P ~ 1e-2, 500 importance samples against 3,000 plain
    ones; the intervals overlap. (The 1e-4 case against 2,000,000 plain flights is
    studies/risk.py.)"""
    from rocketjax.analysis.footprint import monte_carlo
    from rocketjax.analysis.rare import zone_contains
    from rocketjax.analysis.zones import clopper_pearson

    sc = scenario_from_dict({"solver": SOLVER, **({"dispersion": disp} if disp else {})})
    zone, p_lin = far_zone(sc, 2.3 if disp is None else 2.5)
    assert 3e-3 < p_lin < 3e-2
    mc = monte_carlo(sc, 3000, 5, progress=False)
    o = mc.samples.outputs
    k = int(np.count_nonzero(zone_contains(zone.geometry, o["landing_lat_deg"],
                                           o["landing_lon_deg"])))
    lo, hi = clopper_pearson(k, 3000)
    r = rare_zone_probability(sc, zone, 500, 5).row
    assert r["ci95_low"] <= hi and lo <= r["ci95_high"]
    assert r["standard_error"] < 0.5 * math.sqrt(k / 3000 * (1 - k / 3000) / 3000)


def test_accumulator_in_chunks_equals_one_pass():
    from rocketjax.analysis.risk import CasualtyAccumulator

    rng = np.random.default_rng(8)
    people = np.round(rng.gamma(0.6, 300.0, (20, 30)), 1)
    people[0, :5] = -9999.0
    g = read_population_text(grid_text(people, 10.0, 40.0, 0.1), "g.asc")
    n = 1000
    lat, lon = rng.normal(41.0, 0.6, n), rng.normal(11.5, 0.8, n)
    imp = rng.random(n) > 0.05
    unk = ~imp & (rng.random(n) > 0.5)
    one = casualty_expectation(g, [RiskBody("payload", 6.0, lat, lon, imp, unk)], n, "sphere")
    acc = CasualtyAccumulator(g, {"payload": 6.0}, "sphere")
    for a, b in ((0, 7), (7, 400), (400, 1000)):
        acc.add([RiskBody("payload", 6.0, lat[a:b], lon[a:b], imp[a:b], unk[a:b])])
    parts = acc.result()
    for k in ("ec", "ec_ci95_low", "ec_ci95_high"):
        assert parts.doc[k] == pytest.approx(one.doc[k], rel=1e-12), k
    for k in ("n_outside", "n_nodata", "n_untrustworthy", "n_samples"):
        assert parts.doc[k] == one.doc[k], k
    assert all(np.array_equal(parts.cells[k], one.cells[k]) for k in one.cells)


def test_ec_past_the_samples_kept_reads_the_chunk_files(ec_run, monkeypatch):
    """A run longer than the samples kept in memory: Ec from every sample, read back from the
    run's chunks (here: 100 kept of 300), equal to the run that kept them all."""
    from rocketjax.analysis import footprint_stats

    doc, d, _ = ec_run
    monkeypatch.setattr(footprint_stats, "SUBSAMPLE_MAX", 100)
    code, out, err = run_cli(["footprint", d / "sc.toml", "--samples", N_SAMPLES, "--seed", 4,
                              "--chunk", 100, "--population", d / "pop.asc",
                              "--casualty-area-m2", AREA_M2, "--json", "--out", d / "out2"])
    assert code == 0, err
    r = json.loads(out)["risk"]
    assert "subsample" not in r and r["n_samples"] == N_SAMPLES
    for k in ("ec", "ec_ci95_low", "ec_ci95_high"):
        assert r[k] == pytest.approx(doc["risk"][k], rel=1e-12), k


def test_bodies_slot_in_by_name():
    """A spent stage with its own outputs and casualty area is a second body: its own Ec under
    by_body, the total their sum (the bodies of a multi-stage vehicle, once its runs carry them)."""
    from rocketjax.analysis.risk import CasualtyAccumulator
    from rocketjax.cli.risk import _bodies, body_names

    people = np.full((10, 10), 50.0)
    g = read_population_text(grid_text(people, 0.0, 0.0, 0.1), "g.asc")
    rng = np.random.default_rng(2)
    n = 400
    outputs = {"status": np.full(n, 1), "landing_lat_deg": rng.uniform(0.2, 0.8, n),
               "landing_lon_deg": rng.uniform(0.2, 0.8, n),
               "booster_status": np.where(rng.random(n) < 0.1, 6, 1),
               "booster_landing_lat_deg": rng.uniform(0.0, 1.5, n),
               "booster_landing_lon_deg": rng.uniform(0.0, 1.0, n)}
    areas = {"payload": 2.0, "booster": 30.0, "sustainer": 5.0}
    assert body_names(outputs, areas) == ["payload", "booster"]
    areas = {k: areas[k] for k in body_names(outputs, areas)}
    acc = CasualtyAccumulator(g, areas, "wgs84")
    acc.add(_bodies(outputs, areas))
    r = acc.result().doc
    b = r["by_body"]
    assert list(b) == ["payload", "booster"]
    assert r["ec"] == pytest.approx(b["payload"]["ec"] + b["booster"]["ec"], rel=1e-12)
    assert b["booster"]["n_untrustworthy"] == int(np.count_nonzero(outputs["booster_status"] == 6))
    assert b["booster"]["n_outside"] > 0 and b["payload"]["n_outside"] == 0
