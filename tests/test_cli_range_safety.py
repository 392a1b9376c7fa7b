"""The command line's range-safety products: ``rocketjax iip`` (the IIP trace, its files and the
dispersed corridor) and ``footprint --zones`` / ``--probability`` (zone probabilities against a
direct count on samples.csv, ellipses of a given probability, their antimeridian split), and the
bad inputs of both (exit 2, one line, no traceback).

The runs fly the seed's vehicle from a launch site moved east so that the IIP trace and the
footprint straddle the antimeridian, with a coarse [solver] (accuracy is not the point here)."""

import contextlib
import csv
import io
import json
import math
import xml.etree.ElementTree as ET

import numpy as np
import pytest
from scipy.stats import chi2
from shapely.geometry import MultiPolygon, Point, Polygon

import rocketjax as rj
from rocketjax.analysis.corridor import iip_trace
from rocketjax.analysis.zones import clopper_pearson
from rocketjax.cli import main
from rocketjax.io.tables import read_samples_csv

# The seed's flight lands about 58.4 deg east of its launch (with drag; the vacuum IIP at burnout
# about 68.7 deg): from 121.65 E both come down near or past the antimeridian.
SCENARIO = """
[launch]
longitude_deg = 121.65
[solver]
powered_steps = 60
"""
EVERY_S = 19.0  # cut times 0, 19, 38, 57 and burnout at 76 s
IIP_SAMPLES = 40
FP_SAMPLES = 300
KEYS = ("cut_time_s", "landing_lat_deg", "landing_lon_deg", "range_km", "flight_time_s",
        "status")
ZONE_KEYS = {"name", "body", "n_inside", "n_unknown", "p_inside", "ci95_low", "ci95_high",
             "p_inside_linear"}


def box(lon0, lon1, lat0, lat1):
    return [[lon0, lat0], [lon1, lat0], [lon1, lat1], [lon0, lat1], [lon0, lat0]]


# A zone across the antimeridian, given split (RFC 7946), and one with a hole.
ZONES = {"type": "FeatureCollection", "features": [
    {"type": "Feature", "properties": {"name": "across 180"},
     "geometry": {"type": "MultiPolygon", "coordinates": [[box(178.0, 180.0, 19.0, 24.0)],
                                                          [box(-180.0, -177.0, 19.0, 24.0)]]}},
    {"type": "Feature", "properties": {"name": "ring"},
     "geometry": {"type": "Polygon", "coordinates": [box(175.0, 180.0, 20.0, 23.5),
                                                     box(177.0, 178.5, 21.0, 22.5)[::-1]]}},
]}


def run_cli(argv):
    """(exit status, stdout, stderr) of ``rocketjax argv`` run in this process."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main([str(a) for a in argv])
    return code, out.getvalue(), err.getvalue()


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    d = tmp_path_factory.mktemp("range_safety")
    (d / "sc.toml").write_text(SCENARIO)
    (d / "zones.geojson").write_text(json.dumps(ZONES))
    return d


@pytest.fixture(scope="module")
def iip_run(files):
    code, out, err = run_cli(["iip", files / "sc.toml", "--every-s", EVERY_S, "--samples",
                              IIP_SAMPLES, "--seed", 5, "--json", "--out", files / "iip"])
    assert code == 0, err
    return json.loads(out), files / "iip"


@pytest.fixture(scope="module")
def fp_run(files):
    code, out, err = run_cli(["footprint", files / "sc.toml", "--samples", FP_SAMPLES,
                              "--method", "both", "--zones", files / "zones.geojson",
                              "--probability", 0.99, "--probability", 0.5, "--json",
                              "--out", files / "fp"])
    assert code == 0, err
    return json.loads(out), files / "fp"


# ---------------------------------------------------------------------------------------------
# rocketjax iip


def test_iip_points_are_the_library_trace(iip_run, files):
    doc, _ = iip_run
    sc = rj.load_scenario(files / "sc.toml")
    ref = iip_trace(sc, EVERY_S, drag=False).points()
    assert doc["every_s"] == EVERY_S and doc["drag"] is False and doc["n_points"] == 5
    assert [p["cut_time_s"] for p in doc["points"]] == [0.0, 19.0, 38.0, 57.0, 76.0]
    for got, want in zip(doc["points"], ref, strict=True):
        assert set(got) == set(KEYS)
        assert got["status"] == want["status"] == "landed"
        for k in KEYS[:-1]:
            assert got[k] == pytest.approx(want[k], rel=1e-12, abs=1e-9), k
    # the trace crosses the antimeridian between the last two cuts
    assert doc["points"][-2]["landing_lon_deg"] > 120.0
    assert doc["points"][-1]["landing_lon_deg"] < -160.0


def test_iip_corridor_json(iip_run):
    cor = iip_run[0]["corridor"]
    assert cor["n_samples"] == IIP_SAMPLES and cor["seed"] == 5 and cor["sigma"] == 3.0
    assert len(cor["ellipses"]) == 5 and cor["envelope_parts"] >= 1
    # the default check: with 60 powered steps the burnout cut's landings are estimated 2.8-3.1
    # m off, so some of them miss the 3 m goal and are flagged (no impact point); none before
    flagged = cor["check"]["n_inaccurate"]
    assert cor["check"]["mode"] == "estimate" and 0 < flagged < IIP_SAMPLES
    assert [e["n_impact"] for e in cor["ellipses"]] == [IIP_SAMPLES] * 4 + [IIP_SAMPLES - flagged]
    for e in cor["ellipses"]:
        w = np.linalg.eigvalsh(np.asarray(e["cov_en_km2"]))
        assert e["semi_major_km"] == pytest.approx(3.0 * math.sqrt(w[1]), rel=1e-9)
        assert e["semi_minor_km"] == pytest.approx(3.0 * math.sqrt(max(w[0], 0.0)), rel=1e-6,
                                                   abs=1e-9)
    # the spread grows along the burn
    assert cor["ellipses"][-1]["semi_major_km"] > cor["ellipses"][1]["semi_major_km"] > 0


def test_iip_files(iip_run):
    doc, out = iip_run
    names = ["iip.csv", "iip.kml", "iip.geojson", "iip.png", "corridor.geojson", "corridor.kml",
             "iip.json"]
    assert doc["files"] == names
    for n in names:
        assert (out / n).stat().st_size > 0, n
    assert (out / "iip.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    with open(out / "iip.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert tuple(rows[0]) == KEYS and len(rows) == 5
    for r, p in zip(rows, doc["points"]):
        assert r["status"] == p["status"]
        assert float(r["landing_lon_deg"]) == p["landing_lon_deg"]  # written exactly
    # the trace is a line, cut where it crosses the antimeridian
    gj = json.loads((out / "iip.geojson").read_text())
    lines = [f["geometry"] for f in gj["features"] if f["properties"]["name"] == "IIP trace"]
    assert len(lines) == 1 and lines[0]["type"] == "MultiLineString"
    parts = lines[0]["coordinates"]
    assert parts[0][-1][0] == 180.0 and parts[1][0][0] == -180.0
    assert parts[0][-1][1] == parts[1][0][1]
    assert all(-180.0 <= p[0] <= 180.0 for part in parts for p in part)
    assert json.loads((out / "iip.json").read_text())["points"] == doc["points"]
    kml = ET.parse(out / "iip.kml").getroot()
    assert kml.find(".//{*}MultiGeometry/{*}LineString") is not None
    # the corridor: the envelope and one 3-sigma ellipse per cut time, split at +-180
    cg = json.loads((out / "corridor.geojson").read_text())
    kinds = [f["properties"]["name"] for f in cg["features"]]
    assert kinds.count("corridor") == doc["corridor"]["envelope_parts"]
    ell = [f for f in cg["features"] if "cut_time_s" in f["properties"]]
    assert [f["properties"]["cut_time_s"] for f in ell] == [0.0, 19.0, 38.0, 57.0, 76.0]
    assert ell[-1]["geometry"]["coordinates"][0][0][0] < -160.0  # past the antimeridian
    env = [f for f in cg["features"] if f["properties"]["name"] == "corridor"]
    assert any(g["geometry"]["type"] == "MultiPolygon" for g in env)  # it crosses: cut there
    for g in env:
        polys = (g["geometry"]["coordinates"] if g["geometry"]["type"] == "MultiPolygon"
                 else [g["geometry"]["coordinates"]])
        assert all(-180.0 <= p[0] <= 180.0 for poly in polys for p in poly[0])
    ET.parse(out / "corridor.kml")


def test_iip_corridor_resume_after_interrupt_is_identical(iip_run, files, tmp_path,
                                                          interrupt_dispatch):
    """An interrupted corridor run with --out keeps its finished chunks; --resume with the same
    arguments loads them and flies the rest, to the same corridor as one uninterrupted run (and
    a resume with other arguments is bad input)."""
    out = tmp_path / "iip_resumed"
    argv = ["iip", files / "sc.toml", "--every-s", EVERY_S, "--samples", IIP_SAMPLES, "--seed", 5,
            "--chunk", 30, "--json", "--out", out]
    interrupt_dispatch(5)  # two dispatches per chunk: the flights, their check
    assert run_cli(argv)[0] == 130  # Ctrl-C
    done = sorted((out / "chunks").glob("chunk_*.npz"))
    assert 1 <= len(done) < -(-5 * IIP_SAMPLES // 30)
    assert not (out / "iip.json").exists()
    assert json.loads((out / "run.json").read_text())["complete"] is False
    interrupt_dispatch(None)
    for wrong, opt in ((["--seed", 6], "--seed"), (["--every-s", 38], "--every-s"),
                       (["--drag"], "--drag")):
        code, _, err = run_cli(argv + wrong + ["--resume"])
        assert code == 2 and opt in err and len(err.strip().splitlines()) == 1, err
    code, _, err = run_cli(argv[:-2] + ["--resume"])  # no --out
    assert code == 2 and "--resume" in err
    code, text, err = run_cli(argv + ["--resume"])
    assert code == 0, err
    cor, ref = json.loads(text)["corridor"], iip_run[0]["corridor"]
    assert cor["n_resumed"] == 30 * len(done) and ref["n_resumed"] == 0
    assert {k: v for k, v in cor.items() if k != "n_resumed"} == {
        k: v for k, v in ref.items() if k != "n_resumed"}
    assert json.loads((out / "run.json").read_text())["complete"] is True
    assert (out / "corridor.geojson").read_bytes() == (iip_run[1] / "corridor.geojson").read_bytes()


def test_iip_text_report(files):
    code, out, err = run_cli(["iip", files / "sc.toml", "--every-s", 38])
    assert code == 0 and err == ""
    assert "Instantaneous impact points" in out and "vacuum" in out
    rows = [line for line in out.splitlines() if line.strip().split(" ")[0] in
            ("0.000", "38.000", "76.000")]
    assert len(rows) == 3 and all("landed" in r for r in rows)


# ---------------------------------------------------------------------------------------------
# rocketjax footprint --zones --probability


def test_zone_probabilities_against_a_direct_count(fp_run):
    doc, out = fp_run
    rows = read_samples_csv(out / "samples.csv")
    assert len(rows) == FP_SAMPLES
    assert [z["name"] for z in doc["zones"]] == ["across 180", "ring"]
    geoms = [MultiPolygon([Polygon(r[0]) for r in f["geometry"]["coordinates"]])
             if f["geometry"]["type"] == "MultiPolygon"
             else Polygon(f["geometry"]["coordinates"][0], f["geometry"]["coordinates"][1:])
             for f in ZONES["features"]]
    impact = [r for r in rows if r["status"] in ("landed", "impact_powered")]
    unknown = sum(r["status"] not in ("landed", "impact_powered", "no_impact") for r in rows)
    for z, g in zip(doc["zones"], geoms, strict=True):  # the seed's model: the payload only
        assert set(z) == ZONE_KEYS and z["body"] == "payload"
        k = sum(g.intersects(Point((r["landing_lon_deg"] + 180.0) % 360.0 - 180.0,
                                   r["landing_lat_deg"])) for r in impact)
        assert 0 < k < FP_SAMPLES  # the zones are where samples land (and miss)
        assert z["n_inside"] == k and z["n_unknown"] == unknown
        assert z["p_inside"] == k / FP_SAMPLES
        assert z["ci95_low"] == pytest.approx(clopper_pearson(k, FP_SAMPLES)[0], abs=1e-15)
        assert z["ci95_high"] == pytest.approx(clopper_pearson(k + unknown, FP_SAMPLES)[1],
                                               abs=1e-15)
        # the linear Gaussian agrees with the count within the sampling noise and the
        # linearisation
        se = math.sqrt(z["p_inside"] * (1 - z["p_inside"]) / FP_SAMPLES)
        assert abs(z["p_inside_linear"] - z["p_inside"]) < 4 * se + 0.03
    assert json.loads((out / "summary.json").read_text())["zones"] == doc["zones"]


def test_zones_in_the_map_files(fp_run):
    """footprint.geojson and footprint.kml carry every zone as given (the split MultiPolygon, the
    hole) with its row of the JSON ``zones`` table."""
    doc, out = fp_run
    gj = json.loads((out / "footprint.geojson").read_text())
    rows = {z["name"]: z for z in doc["zones"]}
    got = [f for f in gj["features"] if f["properties"].get("name") in rows]
    assert [f["properties"]["name"] for f in got] == ["across 180", "ring"]
    for f, want in zip(got, ZONES["features"], strict=True):
        assert f["properties"] == rows[f["properties"]["name"]]
        assert f["geometry"] == want["geometry"]  # as given: no cut, the hole kept
    kml = ET.parse(out / "footprint.kml").getroot()
    ns = "{http://www.opengis.net/kml/2.2}"
    folder = [fo for fo in kml.iter(f"{ns}Folder") if fo.findtext("{*}name") == "hazard zones"]
    assert len(folder) == 1
    marks = {pm.findtext("{*}name"): pm for pm in folder[0].iter(f"{ns}Placemark")}
    assert set(marks) == {"across 180", "ring"}
    assert len(marks["across 180"].findall("{*}MultiGeometry/{*}Polygon")) == 2
    ring = marks["ring"].find("{*}Polygon")
    inner = ring.findtext("{*}innerBoundaryIs/{*}LinearRing/{*}coordinates").split()
    hole = ZONES["features"][1]["geometry"]["coordinates"][1]
    assert [tuple(float(v) for v in c.split(",")[:2]) for c in inner] == [tuple(p) for p in hole]
    p = rows["ring"]["p_inside"]
    assert f"P(impact inside) {p:.4g}" in marks["ring"].findtext("{*}description")


def test_probability_ellipses(fp_run):
    doc, _ = fp_run
    for ells in (doc["ellipses"], doc["linear"]["ellipses"]):
        assert [e["sigma"] for e in ells[:3]] == [1, 2, 3] and len(ells) == 5
        one = ells[0]
        for e, p in zip(ells[3:], (0.99, 0.5)):
            k = math.sqrt(chi2.ppf(p, 2))
            assert e["probability"] == p and e["sigma"] == pytest.approx(k, rel=1e-13)
            assert e["semi_major_km"] == pytest.approx(k * one["semi_major_km"], rel=1e-13)
            assert e["semi_minor_km"] == pytest.approx(k * one["semi_minor_km"], rel=1e-13)
            assert e["orientation_deg"] == one["orientation_deg"]


def test_probability_ellipses_in_the_text_and_the_maps(fp_run, files):
    doc, out = fp_run
    gj = json.loads((out / "footprint.geojson").read_text())
    ell = [f for f in gj["features"] if f["properties"].get("probability") == 0.99]
    assert sorted(f["properties"]["method"] for f in ell) == ["linear", "mc"]
    for f in ell:  # the 99 % ellipses straddle the antimeridian: split there, closed on it
        g = f["geometry"]
        assert g["type"] == "MultiPolygon" and len(g["coordinates"]) == 2
        for poly in g["coordinates"]:
            ring = poly[0]
            assert ring[0] == ring[-1]
            assert all(-180.0 <= p[0] <= 180.0 for p in ring)
            assert any(abs(p[0]) == 180.0 for p in ring)
        assert (Polygon(g["coordinates"][0][0]).area + Polygon(g["coordinates"][1][0]).area
                > 0.0)
    kml = ET.parse(out / "footprint.kml").getroot()
    marks = [pm for pm in kml.iter("{http://www.opengis.net/kml/2.2}Placemark")
             if "(99.0 %)" in pm.findtext("{*}name")]
    assert len(marks) == 2 and all(pm.find("{*}MultiGeometry") is not None for pm in marks)
    assert (out / "footprint.png").stat().st_size > 0
    # the text report: the ellipses of the given probabilities and the zones table
    code, text, _ = run_cli(["footprint", files / "sc.toml", "--method", "linear",
                             "--zones", files / "zones.geojson", "--probability", 0.999])
    assert code == 0
    assert "3.717  0.9990" in text
    assert "across 180" in text and "ring" in text and "linear" in text


def test_zones_of_a_run_past_the_kept_samples(fp_run, files, monkeypatch):
    """Past the samples kept in memory the zones count the kept ones, and say so."""
    from rocketjax.analysis import footprint_stats

    monkeypatch.setattr(footprint_stats, "SUBSAMPLE_MAX", 120)
    code, out, err = run_cli(["footprint", files / "sc.toml", "--samples", FP_SAMPLES,
                              "--zones", files / "zones.geojson", "--json"])
    assert code == 0, err
    doc = json.loads(out)
    assert doc["zones_n_samples"] == 120 and "120" in doc["zones_subsample"]
    full = {z["name"]: z for z in fp_run[0]["zones"]}
    rows = read_samples_csv(fp_run[1] / "samples.csv")[:120]  # the same draws
    g = Polygon(ZONES["features"][1]["geometry"]["coordinates"][0],
                ZONES["features"][1]["geometry"]["coordinates"][1:])
    k = sum(r["status"] in ("landed", "impact_powered") and g.intersects(Point(
        (r["landing_lon_deg"] + 180.0) % 360.0 - 180.0, r["landing_lat_deg"])) for r in rows)
    ring = doc["zones"][1]
    assert ring["n_inside"] == k and ring["p_inside"] == k / 120
    assert ring["p_inside_linear"] == full["ring"]["p_inside_linear"]


# ---------------------------------------------------------------------------------------------
# Bad input


BAD_ZONES = [
    ("not json", "{", "not JSON"),
    ("no polygons", json.dumps({"type": "FeatureCollection", "features": []}), "no Polygon"),
    ("unclosed", json.dumps({"type": "FeatureCollection", "features": [
        {"type": "Feature", "properties": {"name": "a"},
         "geometry": {"type": "Polygon", "coordinates": [box(0, 1, 0, 1)[:-1] + [[0, 0.5]]]}}]}),
     "not closed"),
    ("bowtie", json.dumps({"type": "FeatureCollection", "features": [
        {"type": "Feature", "properties": {"name": "a"},
         "geometry": {"type": "Polygon",
                      "coordinates": [[[0, 0], [1, 1], [1, 0], [0, 1], [0, 0]]]}}]}),
     "self-intersection"),
    ("lon range", json.dumps({"type": "FeatureCollection", "features": [
        {"type": "Feature", "properties": {"name": "a"},
         "geometry": {"type": "Polygon", "coordinates": [box(179, 181, 0, 1)]}}]}),
     "longitude 181"),
]


@pytest.mark.parametrize("argv,needle", [
    (["iip", "--every-s", "0"], "--every-s"),
    (["iip", "--every-s", "-1"], "--every-s"),
    (["iip", "--every-s", "nan"], "--every-s"),
    (["iip", "--every-s", "inf"], "--every-s"),
    (["iip", "--every-s", "often"], "--every-s"),
    (["iip", "--every-s", "1e-9"], "--every-s"),
    (["iip", "--samples", "0"], "--samples"),
    (["iip", "--chunk", "-2"], "--chunk"),
    (["iip", "--seed", "-1"], "--seed"),
    (["footprint", "--probability", "0"], "--probability"),
    (["footprint", "--probability", "1"], "--probability"),
    (["footprint", "--probability", "1.5"], "--probability"),
    (["footprint", "--probability", "nan"], "--probability"),
    (["footprint", "--probability", "most"], "--probability"),
    (["footprint", "--zones", "no/such/zones.geojson"], "no/such/zones.geojson"),
])
def test_bad_arguments_exit_2_with_one_line(argv, needle):
    code, out, err = run_cli(argv)
    assert code == 2 and out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1 and needle in lines[0], err
    assert "Traceback" not in err


@pytest.mark.parametrize("name,text,needle", BAD_ZONES, ids=[b[0] for b in BAD_ZONES])
def test_bad_zone_files_exit_2_with_one_line(tmp_path, name, text, needle):
    path = tmp_path / "zones.geojson"
    path.write_text(text)
    code, out, err = run_cli(["footprint", "--samples", "10", "--zones", path,
                              "--out", tmp_path / "out"])
    assert code == 2 and out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1 and needle in lines[0] and "--zones" in lines[0], err
    assert str(path) in lines[0] and "Traceback" not in err
    assert not (tmp_path / "out" / "samples.csv").exists()  # refused before any flight
