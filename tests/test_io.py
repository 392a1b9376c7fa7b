"""rocketjax.io: one KML and one GeoJSON writer (cut at the antimeridian) and the library's result
objects written through them; the samples of a run in memory and as a handle on its chunk files."""

import importlib
import json
import xml.etree.ElementTree as ET

import numpy as np
import pytest

import rocketjax as rj
from rocketjax.analysis.runner import ChunkStore
from rocketjax.core.status import INACCURATE
from rocketjax.io import geo, products, tables

KML = "{http://www.opengis.net/kml/2.2}"
# coarse: 20 powered grid points and the time-scale cap loosened twice, so that the flights
# miss the accuracy goals (the batches below are about files, so they fly without the check that
# would flag every one: check="off")
SMALL = {"solver": {"powered_steps": 20, "coast_step_s": 4.0, "time_scale_fraction": 2.0}}


def _area(ring):
    x, y = np.asarray(ring, float).T
    return 0.5 * abs(np.dot(x[:-1], y[1:]) - np.dot(x[1:], y[:-1]))


def test_ring_split_at_the_antimeridian():
    lon = np.array([178.0, -178.0, -178.0, 178.0, 178.0])  # a 4 x 2 deg box over 180
    lat = np.array([10.0, 10.0, 12.0, 12.0, 10.0])
    parts = geo.split_ring_antimeridian(lon, lat)
    assert len(parts) == 2
    for p in parts:
        assert p[0] == p[-1]
        xs = [q[0] for q in p]
        assert all(-180.0 <= x <= 180.0 for x in xs)
        assert 180.0 in xs or -180.0 in xs
    assert sum(_area(p) for p in parts) == pytest.approx(8.0)
    # not crossing: unchanged, to the bit
    same = geo.split_ring_antimeridian(lon - 10.0, lat)
    assert same == [[[float(a), float(b)] for a, b in zip(lon - 10.0, lat)]]


def test_one_document_two_formats(tmp_path):
    ring = [[178.0, 10.0], [-178.0, 10.0], [-178.0, 12.0], [178.0, 12.0], [178.0, 10.0]]
    track = [[170.0, 0.0, 10.0], [179.0, 1.0, 20.0], [-179.0, 2.0, 30.0]]
    doc = geo.Document("test", [
        geo.Folder("shapes", [geo.Feature("box", "Polygon", ring, style="s"),
                              geo.Feature("track", "LineString", track, digits=7)]),
        geo.Feature("pt", "Point", (10.0, 20.0))], (geo.Style("s", "ff0000ff", "2", "0"),))
    geo.write_geojson(tmp_path / "a.geojson", doc)
    geo.write_kml(tmp_path / "a.kml", doc)
    gj = json.loads((tmp_path / "a.geojson").read_text())
    kinds = [f["geometry"]["type"] for f in gj["features"]]
    assert kinds == ["MultiPolygon", "MultiLineString", "Point"]
    root = ET.parse(tmp_path / "a.kml").getroot()
    multis = root.findall(f".//{KML}MultiGeometry")
    assert [len(m.findall(f"{KML}Polygon")) for m in multis[:1]] == [2]
    assert len(multis[1].findall(f"{KML}LineString")) == 2
    # the same positions in both files (KML: 8 decimals, or the feature's 7)
    kml_rings = [[[float(v) for v in c.split(",")[:2]] for c in e.text.split()]
                 for e in multis[0].iter(f"{KML}coordinates")]
    for kr, gr in zip(kml_rings, [p[0] for p in gj["features"][0]["geometry"]["coordinates"]]):
        np.testing.assert_allclose(kr, gr, atol=1e-8)
    line = gj["features"][1]["geometry"]["coordinates"]
    assert line[0][-1] == [180.0, 1.5, 25.0] and line[1][0] == [-180.0, 1.5, 25.0]


@pytest.fixture(scope="module")
def antimeridian_run(tmp_path_factory):
    """A small footprint landing on the antimeridian, in memory and with a chunk store."""
    sc = rj.scenario_from_dict({**SMALL, "launch": {"longitude_deg": 121.6},
                                "dispersion": {"azimuth_deg": 0.2, "elevation_deg": 0.02}})
    mem = rj.monte_carlo(sc, 96, 4, "both", chunk=40, check="off")
    d = tmp_path_factory.mktemp("am")
    stored = rj.monte_carlo(sc, 96, 4, "both", chunk=40, store=ChunkStore(d), check="off")
    return sc, mem, stored, d


def test_monte_carlo_result(antimeridian_run):
    sc, mem, stored, _ = antimeridian_run
    assert mem.samples.inputs_in_memory is not None and stored.samples.inputs_in_memory is None
    assert mem.ellipses == stored.ellipses and mem.statistics["n_landed"] == 96
    for k in sc.dispersion.names():
        np.testing.assert_array_equal(mem.samples.inputs()[k], stored.samples.inputs()[k])
    doc = mem.to_dict()
    assert {"n_samples", "cov_en_km2", "ellipses", "linear", "variance_budget",
            "linear_vs_mc", "nominal"} <= set(doc)
    lat, lon, ids = mem.landed_points()
    assert len(ids) == 96 and np.ptp(lon) > 300  # both sides of the antimeridian


def test_footprint_files_cut_at_the_antimeridian(antimeridian_run, tmp_path):
    _, mem, stored, d = antimeridian_run
    names = products.write_footprint_files(mem, tmp_path)
    assert names == ["samples.csv", "footprint.png", "histograms.png", "footprint.kml",
                     "footprint.geojson"]
    products.write_footprint_files(stored, d)  # samples.csv read back from the chunk files
    assert (d / "samples.csv").read_bytes() == (tmp_path / "samples.csv").read_bytes()
    assert len(tables.read_samples_csv(tmp_path / "samples.csv")) == 96
    gj = json.loads((tmp_path / "footprint.geojson").read_text())
    polys = [f for f in gj["features"] if f["geometry"]["type"].endswith("Polygon")]
    assert len(polys) == 6 and all(f["geometry"]["type"] == "MultiPolygon" for f in polys)
    for f in polys:
        for (ring,) in f["geometry"]["coordinates"]:
            assert all(-180.0 <= p[0] <= 180.0 for p in ring) and ring[0] == ring[-1]
    root = ET.parse(tmp_path / "footprint.kml").getroot()
    assert len(root.findall(f".//{KML}MultiGeometry")) == 6
    # the samples, the mean, and the nominal if its landing is trustworthy under its estimate
    assert len(root.findall(f".//{KML}Point")) == 96 + 1 + (mem.nominal["landing_lat_deg"]
                                                          is not None)


def test_entry_points_do_not_shadow_modules():
    for mod in ("footprint", "report", "sensitivity", "sweep", "targeting"):
        importlib.import_module(f"rocketjax.{mod}")
        assert type(getattr(rj, mod)).__name__ == "module"
    for fn in ("monte_carlo", "nominal", "grid_sweep", "aim", "sensitivities"):
        assert callable(getattr(rj, fn))


def test_sweep_and_aim_results():
    sc = rj.scenario_from_dict(SMALL)
    sw = rj.grid_sweep(sc, {"elevation_deg": np.array([55.0, 60.0, 65.0])}, check="off")
    assert sw.to_dict()["n_samples"] == 3 and sw.counts["landed"] == 3
    # checked, the coarse flights whose half-step estimate misses a goal are flagged
    checked = rj.grid_sweep(sc, {"elevation_deg": np.array([55.0, 60.0, 65.0])})
    out = checked.samples.outputs
    flagged = out["status"] == INACCURATE
    assert flagged.sum() >= 2 and checked.counts["inaccurate"] == flagged.sum()
    assert checked.to_dict()["check"] == {"mode": "estimate", "n_inaccurate": int(flagged.sum())}
    assert np.all(out["landing_error_indicator_m"][~flagged] <= 3.0)
    with pytest.raises(ValueError, match="azimuth_deg values must be in"):
        rj.grid_sweep(sc, [("azimuth_deg", [0.0, 400.0])])
    with pytest.raises(ValueError, match="swept twice"):
        rj.grid_sweep(sc, [("cd", [0.3]), ("cd", [0.2])])
    lat, lon = sw.samples.outputs["landing_lat_deg"][1], sw.samples.outputs["landing_lon_deg"][1]
    a = rj.aim(sc, lat_deg=float(lat), lon_deg=float(lon) + 360.0)
    assert a.target["target_lon_deg"] == pytest.approx(lon)
    assert a.to_dict()["miss_m"] < 1.0
    # on the target, but this coarse solver's flight misses the accuracy goals: not a solution
    assert a.solution.flight_status == "inaccurate" and a.solution.status == "not_converged"
    assert "[solver]" in a.to_dict()["reason"]
    with pytest.raises(ValueError):
        rj.aim(sc, lat_deg=10.0)
