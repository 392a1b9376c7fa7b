"""Footprints per body: every spent stage's per-sample outputs through the run (chunks, resume,
multi-process merges), the JSON ``bodies`` statistics, samples.csv columns, zones and map layers."""

import csv
import json

import numpy as np
import pytest

from rocketjax.analysis import runner
from rocketjax.analysis.footprint import BODY_KEYS, body_outputs, monte_carlo
from rocketjax.analysis.footprint_stats import BODY_PERCENTILE_KEYS, mc_statistics
from rocketjax.core.common import is_landed
from rocketjax.core.inputs import with_inputs
from rocketjax.core.params import body_names
from rocketjax.solver.flight import fly_batch

# one process runs this module, so its shared fixtures compile once (pyproject: loadgroup)
pytestmark = pytest.mark.xdist_group("bodies_footprint")

BODY_COLUMNS = ("status", "landing_lat_deg", "landing_lon_deg", "range_km", "flight_time_s",
                "impact_speed_mps")
# each body's landing error indicator, last (the check's estimate of every sample)
INDICATORS = ("landing_error_indicator_m", "booster_landing_error_indicator_m")


def test_output_fields_per_body(bodies_footprint):
    scenario, result, _ = bodies_footprint
    model = scenario.solver.model
    assert body_names(model) == ("payload", "booster")
    fields = runner.output_fields(model)
    assert fields[:len(runner.OUTPUT_FIELDS)] == runner.OUTPUT_FIELDS
    assert fields[len(runner.OUTPUT_FIELDS):] == ("impact_speed_mps",) + tuple(
        f"booster_{f}" for f in BODY_COLUMNS) + INDICATORS
    assert tuple(result.samples.outputs) == fields
    from rocketjax.scenario.loader import default_scenario
    seed = default_scenario().solver.model
    assert runner.output_fields(seed) == runner.OUTPUT_FIELDS + INDICATORS[:1]
    # a [vehicle] with a rail (mode vehicle, no canopy): the outputs it had before bodies; with
    # a canopy the payload's impact speed too
    vehicle = seed._replace(vehicle="vehicle")
    assert body_names(vehicle) == ("payload",)
    assert runner.output_fields(vehicle) == runner.OUTPUT_FIELDS + INDICATORS[:1]
    chute = vehicle._replace(parachutes=(("drogue", "payload", "apogee"),))
    assert runner.output_fields(chute) == runner.OUTPUT_FIELDS + ("impact_speed_mps",
                                                                  INDICATORS[0])
    assert runner.output_fields(model, bodies=False) == runner.OUTPUT_FIELDS + (
        "impact_speed_mps", INDICATORS[0])


def test_body_outputs_equal_fly_batch(bodies_footprint):
    """Every body's per-sample outputs are the kernel's FlightSummary.bodies of the same inputs
    (to 1e-9: another compiled batch function, whose rounding differs in the last digits),
    and its statistics those of mc_statistics on those arrays."""
    scenario, result, _ = bodies_footprint
    cfg = scenario.solver
    ins = result.samples.inputs()
    p, fields = with_inputs(scenario.params(), ins, cfg.model)
    s = fly_batch(scenario.params(), {f: getattr(p, f) for f in fields}, cfg)
    out = result.samples.outputs
    for b, name in enumerate(body_names(cfg.model)):
        kb = s.bodies[b]
        mine = body_outputs(out, name)
        np.testing.assert_array_equal(mine["status"], np.asarray(kb.status))
        for f in BODY_COLUMNS[1:]:
            np.testing.assert_allclose(mine[f], np.asarray(getattr(kb, f)), rtol=1e-9,
                                       atol=1e-9, err_msg=f"{name} {f}")
        direct = {f: np.asarray(getattr(kb, f)) for f in BODY_COLUMNS}
        direct["status"] = direct["status"].astype(np.int32)
        st = mc_statistics(direct, earth=cfg.model.earth, percentile_keys=BODY_PERCENTILE_KEYS)
        entry = result.bodies[b]
        assert entry["name"] == name
        assert entry["n_landed"] == st["n_landed"] == int(is_landed(direct["status"]).sum())
        assert entry["status_counts"] == st["status_counts"]
        assert entry["n_landed"] >= 3
        for k in ("mean_lat_deg", "mean_lon_deg", "cep50_km", "r90_km", "r95_km"):
            assert entry[k] == pytest.approx(st[k], rel=1e-9, abs=1e-9), (name, k)
        np.testing.assert_allclose(entry["cov_en_km2"], st["cov_en_km2"], rtol=1e-8)
        for e1, e2 in zip(entry["ellipses"], st["ellipses"], strict=True):
            assert e1["semi_major_km"] == pytest.approx(e2["semi_major_km"], rel=1e-8)
        assert set(entry["percentiles"]) == set(BODY_PERCENTILE_KEYS)
        assert entry["bootstrap"]["semi_major_km_95"][0] <= entry["ellipses"][0][
            "semi_major_km"] <= entry["bootstrap"]["semi_major_km_95"][1] * 1.5
    # the payload's entry is the top-level statistics
    top = result.statistics
    for k in BODY_KEYS:
        if k != "percentiles":
            assert result.bodies[0][k] == top[k], k
    # the booster falls near the pad, the payload far downrange: different footprints
    assert result.bodies[1]["mean_lat_deg"] != result.bodies[0]["mean_lat_deg"]


def test_bodies_json_keys_and_linear(bodies_footprint):
    scenario, result, _ = bodies_footprint
    doc = json.loads(json.dumps(result.to_dict(), allow_nan=False))
    names = [b["name"] for b in doc["bodies"]]
    assert names == ["payload", "booster"]
    for b in doc["bodies"]:
        for k in ("name", "n_landed", "status_counts", "mean_lat_deg", "mean_lon_deg",
                  "cov_en_km2", "ellipses", "cep50_km", "r90_km", "r95_km", "bootstrap",
                  "linear", "nominal", "landing_error_estimate_m"):
            assert k in b, (b["name"], k)
        lin = b["linear"]
        assert lin["status"] == "landed"
        assert len(lin["ellipses"]) == 3 and lin["cep50_km"] > 0
        # the linear and Monte Carlo footprints of the same body agree roughly (16 samples)
        assert 0.3 < lin["ellipses"][0]["semi_major_km"] / b["ellipses"][0]["semi_major_km"] < 3
        assert b["nominal"]["status"] == "landed"
        assert b["nominal"]["impact_speed_mps"] > 0
        assert b["landing_error_estimate_m"] is not None
    # the payload's linear is the top-level one
    for k in ("mean_lat_deg", "cov_en_km2", "cep50_km"):
        assert doc["bodies"][0]["linear"][k] == doc["linear"][k]
    assert "_bodies" not in doc["linear"]


def test_samples_csv_columns_per_body(bodies_footprint, tmp_path):
    from rocketjax.io.tables import read_samples_csv, write_samples_csv

    scenario, result, _ = bodies_footprint
    write_samples_csv(tmp_path / "samples.csv", result.samples)
    with open(tmp_path / "samples.csv") as f:
        header = next(csv.reader(f))
    tail = ["impact_speed_mps"] + [f"booster_{c}" for c in BODY_COLUMNS] + list(INDICATORS)
    assert header[-len(tail):] == tail
    assert header.index("max_speed_mps") == len(header) - len(tail) - 1
    rows = read_samples_csv(tmp_path / "samples.csv")
    out = result.samples.outputs
    assert len(rows) == result.samples.n
    from rocketjax.solver.flight import status_name
    for i, r in enumerate(rows):
        assert r["booster_status"] == status_name(out["booster_status"][i])
        for c in BODY_COLUMNS[1:]:
            assert r[f"booster_{c}"] == float(out[f"booster_{c}"][i])
        assert r["impact_speed_mps"] == float(out["impact_speed_mps"][i])


def test_bodies_through_chunks_and_resume(bodies_footprint):
    """The chunk files hold every body's outputs; a resumed run loads them and gives the same
    bodies; a chunk file without them (an older run's) is flown again."""
    scenario, result, out = bodies_footprint
    store = runner.ChunkStore(out)
    names = result.samples.names
    fields = result.samples.fields
    ch = store.load(1, 8, 8, names, fields)
    assert ch is not None
    for k in fields:
        np.testing.assert_array_equal(ch.outputs[k], result.samples.outputs[k][8:16])
    again = monte_carlo(scenario, 16, seed=5, method="mc", chunk=8, store=store,
                        progress=False)
    assert again.run.n_loaded == 16 and again.run.n_flown == 0
    for b1, b2 in zip(again.bodies, result.bodies, strict=True):
        for k in BODY_KEYS:
            assert b1[k] == b2[k], (b1["name"], k)
    # an older chunk without the body outputs does not match the run's fields
    old = runner.Chunk(0, 0, 8, ch.inputs, {k: ch.outputs[k] for k in runner.OUTPUT_FIELDS})
    tmp = runner.ChunkStore(out / "old")
    tmp.save(old)
    assert tmp.load(0, 0, 8, names, fields) is None
    assert tmp.load(0, 0, 8, names) is not None


def test_distributed_chunk_bytes_carry_bodies(bodies_footprint):
    from rocketjax.cli.distributed import chunk_from_bytes, chunk_to_bytes

    _, result, out = bodies_footprint
    ch = runner.ChunkStore(out).load(0, 0, 8, result.samples.names, result.samples.fields)
    back = chunk_from_bytes(chunk_to_bytes(ch), result.samples.names)
    assert set(back.outputs) == set(result.samples.fields)
    for k in result.samples.fields:
        np.testing.assert_array_equal(back.outputs[k], ch.outputs[k])


def test_invalid_sample_every_body_invalid(bodies_footprint):
    """A drawn sample that is not flown is invalid_input for every body (NaN outputs)."""
    from rocketjax.analysis.dispersion import INVALID_INPUT

    sc, result, _ = bodies_footprint
    base = sc.params()
    # the run's batched keys and block size: its compiled function
    rows = {k: np.full(2, sc.input_value(base, k)) for k in result.samples.names}
    rows["parachute.drogue.cd_area_m2"][1] = -1.0
    got = runner.fly_rows(base, rows, sc.solver, pad_to=result.run.batch)
    assert got["status"][1] == INVALID_INPUT and got["status"][0] != INVALID_INPUT
    assert got["booster_status"][1] == INVALID_INPUT
    assert np.isnan(got["booster_landing_lat_deg"][1])
    assert np.isfinite(got["booster_landing_lat_deg"][0])


def _box(name, lat, lon, half_deg):
    from shapely.geometry import box

    from rocketjax.analysis.zones import Zone

    return Zone(name, box(lon - half_deg, lat - half_deg, lon + half_deg, lat + half_deg))


def test_zone_rows_per_body_and_any(bodies_footprint):
    from shapely.geometry import Point

    from rocketjax.analysis.zones import zone_table
    from rocketjax.cli.footprint import zone_rows
    from rocketjax.core.common import has_impact_point

    scenario, result, _ = bodies_footprint
    pay, boo = result.bodies
    zones = [_box("pad", boo["mean_lat_deg"], boo["mean_lon_deg"], 0.01),
             _box("downrange", pay["mean_lat_deg"], pay["mean_lon_deg"], 0.005),
             _box("both", 0.5 * (boo["mean_lat_deg"] + pay["mean_lat_deg"]),
                  0.5 * (boo["mean_lon_deg"] + pay["mean_lon_deg"]), 0.3),
             _box("nowhere", 10.0, 10.0, 0.1)]
    rows = zone_rows(result, zones)
    assert [r["body"] for r in rows] == ["payload"] * 4 + ["booster"] * 4 + ["any"] * 4
    assert all(r["name"] == z.name for r, z in zip(rows, zones * 3))
    # the payload's rows are those of a scenario without bodies (plus body)
    o = result.samples.outputs
    imp = has_impact_point(o["status"])
    plain = zone_table(zones, o["landing_lat_deg"], o["landing_lon_deg"], imp, ~imp, 16,
                       result.linear, earth=scenario.earth)
    for r, p in zip(rows[:4], plain):
        assert {k: v for k, v in r.items() if k != "body"} == p
    by = {(r["body"], r["name"]): r for r in rows}
    lat, lon = o["booster_landing_lat_deg"], o["booster_landing_lon_deg"]
    for z in zones:
        g = z.geometry
        direct = sum(bool(g.covers(Point(x, y))) for x, y in zip(lon, lat))
        assert by[("booster", z.name)]["n_inside"] == direct
        a = by[("any", z.name)]
        assert a["p_inside_linear"] is None
        for b in ("payload", "booster"):
            assert a["n_inside"] >= by[(b, z.name)]["n_inside"]
            assert a["p_inside"] >= by[(b, z.name)]["p_inside"]
            assert a["ci95_high"] >= by[(b, z.name)]["ci95_high"] - 1e-15
    assert by[("booster", "pad")]["n_inside"] > 0
    assert by[("payload", "pad")]["n_inside"] == 0
    assert by[("any", "pad")]["n_inside"] == by[("booster", "pad")]["n_inside"]
    assert by[("any", "both")]["n_inside"] == 16
    assert by[("any", "nowhere")]["n_inside"] == 0
    # each body's linear Gaussian: the booster's sits in the pad zone
    assert by[("booster", "pad")]["p_inside_linear"] > 0.9
    assert by[("payload", "pad")]["p_inside_linear"] < 1e-6


def test_any_body_rows_unknown():
    """any: inside when some body hit inside; unknown when none did and some body's impact is
    not trustworthy; the interval widens with the unknowns."""
    from rocketjax.analysis.zones import any_body_zone_table, clopper_pearson

    z = [_box("z", 0.0, 0.0, 1.0)]
    n = 6
    a = (np.array([0.0, 0.0, 5.0, 5.0, np.nan, 5.0]), np.zeros(n),
         np.array([1, 1, 1, 1, 0, 1], bool), np.array([0, 0, 0, 0, 1, 0], bool))
    b = (np.array([5.0, np.nan, 0.0, np.nan, 0.0, 5.0]), np.zeros(n),
         np.array([1, 0, 1, 0, 1, 1], bool), np.array([0, 1, 0, 1, 0, 0], bool))
    row, = any_body_zone_table(z, [a, b], n)
    # inside: samples 0, 1 (a), 2 (a and b), 4 (b); unknown: sample 3 (b unknown, a outside)
    assert row["n_inside"] == 4 and row["n_unknown"] == 1
    assert row["p_inside"] == pytest.approx(4 / 6)
    assert row["ci95_low"] == clopper_pearson(4, 6)[0]
    assert row["ci95_high"] == clopper_pearson(5, 6)[1]
    assert row["p_inside_linear"] is None


def test_map_layers_per_body(bodies_footprint, tmp_path):
    import xml.etree.ElementTree as ET

    from rocketjax.io.products import write_footprint_files

    scenario, result, _ = bodies_footprint
    files = write_footprint_files(result, tmp_path)
    assert "footprint.png" in files and (tmp_path / "footprint.png").stat().st_size > 0
    g = json.loads((tmp_path / "footprint.geojson").read_text())
    bodies = {}
    for f in g["features"]:
        bodies.setdefault(f["properties"]["body"], []).append(f)
    assert set(bodies) == {"payload", "booster"}
    n_boo = result.bodies[1]["n_landed"]
    pts = [f for f in bodies["booster"] if "sample" in f["properties"]]
    assert len(pts) == n_boo
    lat = result.samples.outputs["booster_landing_lat_deg"]
    for f in pts:
        assert f["geometry"]["coordinates"][1] == lat[f["properties"]["sample"]]
    assert sum(f["geometry"]["type"] == "Polygon" for f in bodies["booster"]) == 6  # mc+linear
    ns = {"k": "http://www.opengis.net/kml/2.2"}
    root = ET.parse(tmp_path / "footprint.kml").getroot()
    folder_tag = "{http://www.opengis.net/kml/2.2}Folder"
    folders = [f.find("k:name", ns).text for f in root.iter(folder_tag)]
    assert folders == ["ellipses", "samples", "booster"]
    boo = next(f for f in root.iter(folder_tag)
               if f.find("k:name", ns).text == "booster")
    assert len(boo.findall("k:Placemark", ns)) == len(bodies["booster"])


SMALL = "[solver]\npowered_steps = 100\ncoast_step_s = 4.0\n"


def test_seed_footprint_unchanged_plus_payload_body(tmp_path):
    """A scenario without spent stages: the same samples.csv columns and map features as before,
    zone rows only the payload's, and bodies with the payload's entry (its top-level values)."""
    import tomllib

    from rocketjax.cli.footprint import zone_rows
    from rocketjax.io.products import write_footprint_files
    from rocketjax.io.tables import csv_columns
    from rocketjax.scenario.loader import default_scenario, scenario_from_dict

    base = default_scenario()
    sc = scenario_from_dict(tomllib.loads(SMALL + "[dispersion]\nazimuth_deg = 0.5\n"),
                            source="seed-small")
    assert base.solver.model.vehicle == sc.solver.model.vehicle == "seed"
    res = monte_carlo(sc, 16, seed=1, progress=False)
    assert tuple(res.samples.outputs) == runner.OUTPUT_FIELDS + INDICATORS[:1]
    assert [b["name"] for b in res.bodies] == ["payload"]
    for k in BODY_KEYS:
        if k != "percentiles":
            assert res.bodies[0][k] == res.statistics[k]
    doc = res.to_dict()
    assert doc["bodies"][0]["linear"] is None
    write_footprint_files(res, tmp_path)
    with open(tmp_path / "samples.csv") as f:
        header = tuple(next(csv.reader(f)))
    assert header == csv_columns(res.samples.names) + INDICATORS[:1]
    g = json.loads((tmp_path / "footprint.geojson").read_text())
    assert all("body" not in f["properties"] for f in g["features"])
    zones = [_box("z", doc["mean_lat_deg"], doc["mean_lon_deg"], 0.5)]
    rows = zone_rows(res, zones)
    assert [r["body"] for r in rows] == ["payload"]


def test_casualty_expectation_counts_the_spent_stage(bodies_footprint):
    """--population: the booster's impacts count under by_body with its own casualty area."""
    from rocketjax.analysis.risk import read_population_text
    from rocketjax.cli.risk import casualty_of

    _, result, _ = bodies_footprint
    pay, boo = result.bodies
    lat0 = min(pay["mean_lat_deg"], boo["mean_lat_deg"]) - 0.2
    lon0 = min(pay["mean_lon_deg"], boo["mean_lon_deg"]) - 0.2
    grid = read_population_text(
        f"ncols 4\nnrows 4\nxllcorner {lon0}\nyllcorner {lat0}\ncellsize 0.2\n"
        "NODATA_value -9999\n" + "100 100 100 100\n" * 4)
    ce = casualty_of(result, grid, {"payload": 1.0, "booster": 3.0})
    by = ce.doc["by_body"]
    assert set(by) == {"payload", "booster"}
    assert by["booster"]["n_impacts"] == boo["n_landed"]
    assert by["booster"]["ec"] > 0 and by["payload"]["ec"] > 0
    assert ce.doc["ec"] == pytest.approx(by["booster"]["ec"] + by["payload"]["ec"])


def test_text_report_lists_spent_stages(bodies_footprint):
    from rocketjax.cli.footprint import _text_report

    _, result, _ = bodies_footprint
    doc = {**result.to_dict(), "elapsed_s": 1.0}
    text = _text_report(doc)
    boo = result.bodies[1]
    line = next(ln for ln in text.splitlines() if ln.strip().startswith("booster"))
    assert f"CEP50 {boo['cep50_km']:.3f} km" in line
    assert "linear:" in text
    # --method linear: no samples, the stage's name on its linear line
    lin_only = {**doc, "n_samples": 0,
                "bodies": [doc["bodies"][0], {**boo, "mean_lat_deg": None}]}
    line = next(ln for ln in _text_report(lin_only).splitlines()
                if ln.strip().startswith("booster"))
    assert "linear:" in line


def _differences(bodies_footprint):
    """(names, per body (central differences of its landing in east/north km, its linear
    Jacobian)) of the inputs about their mean, flown by fly_batch in one batch of 16 (the shape
    of test_body_outputs_equal_fly_batch's, so its compiled function)."""
    from rocketjax.analysis import dispersion
    from rocketjax.analysis.linear import east_north_jacobian_km

    scenario, result, _ = bodies_footprint
    cfg = scenario.solver
    spec = scenario.dispersion
    names = spec.names()
    mean = dispersion.input_mean(spec, scenario.params())
    steps = {"azimuth_deg": 1e-3, "elevation_deg": 1e-3, "parachute.drogue.cd_area_m2": 1e-4,
             "stage.booster.spent_cd": 1e-4}
    rows = {k: np.full(16, float(mean[k])) for k in names}
    for j, k in enumerate(names):
        rows[k][2 * j] += steps[k]
        rows[k][2 * j + 1] -= steps[k]
    p, fields = with_inputs(scenario.params(), rows, cfg.model)
    s = fly_batch(scenario.params(), {f: getattr(p, f) for f in fields}, cfg)
    out = []
    for b in (0, 1):
        kb = s.bodies[b]
        lat, lon = np.asarray(kb.landing_lat_deg), np.asarray(kb.landing_lon_deg)
        d = np.stack([[(lat[2 * j] - lat[2 * j + 1]) / (2 * steps[k])
                       for j, k in enumerate(names)],
                      [(lon[2 * j] - lon[2 * j + 1]) / (2 * steps[k])
                       for j, k in enumerate(names)]])
        lin = result.bodies[b]["linear"]
        fd = east_north_jacobian_km(d, ("landing_lat_deg", "landing_lon_deg"),
                                    lin["mean_lat_deg"], cfg.model.earth)
        out.append((fd, np.asarray(lin["jacobian_en_km"])))
    return names, out


def _rel(fd, jac, j):
    return np.linalg.norm(fd[:, j] - jac[:, j]) / np.linalg.norm(jac[:, j])


def test_body_linear_jacobian_against_differences(bodies_footprint):
    """Each spent stage's linear Jacobian (forward mode through its separation state) against
    central differences of its landing point: the booster's launch-angle columns (measured
    2e-5, 1.5e-4) and the payload's drogue column (3e-7); a body's landing does not depend on
    another body's drag (exact zeros both ways)."""
    names, ((fd0, j0), (fd1, j1)) = _differences(bodies_footprint)
    az, el = names.index("azimuth_deg"), names.index("elevation_deg")
    drogue = names.index("parachute.drogue.cd_area_m2")
    spent = names.index("stage.booster.spent_cd")
    assert _rel(fd1, j1, az) < 1e-3 and _rel(fd1, j1, el) < 1e-3
    assert _rel(fd0, j0, drogue) < 1e-5
    assert np.all(j1[:, drogue] == 0) and np.all(fd1[:, drogue] == 0)
    assert np.all(j0[:, spent] == 0) and np.all(fd0[:, spent] == 0)
    assert np.linalg.norm(j1[:, spent]) > 1e-3


def test_body_linear_jacobian_canopy_columns(bodies_footprint):
    """The payload's landing wrt the elevation through its drogue's apogee trigger (the trigger
    time's tangent) against the kernel's own central differences. (A spent stage's spent_cd
    column is checked against the reference path's differences in test_bodies: the kernel's own
    differences of that column sit 0.3-0.7 % off its exact derivative, which agrees with the
    reference's to 2e-4.)"""
    names, ((fd0, j0), _) = _differences(bodies_footprint)
    assert _rel(fd0, j0, names.index("elevation_deg")) < 1e-3


def test_cli_footprint_zones_per_body(bodies_footprint, tmp_path):
    """The command line end to end: --zones with --probability and --out; the JSON bodies, zone
    rows of every body and any, the files of every body; --resume loads every body's chunks."""
    import contextlib
    import io
    from pathlib import Path

    from rocketjax.cli import main

    scenario, result, _ = bodies_footprint
    pay, boo = result.bodies
    zones = {"type": "FeatureCollection", "features": [
        {"type": "Feature", "properties": {"name": "pad"}, "geometry": {
            "type": "Polygon", "coordinates": [[
                [boo["mean_lon_deg"] - 0.01, boo["mean_lat_deg"] - 0.01],
                [boo["mean_lon_deg"] + 0.01, boo["mean_lat_deg"] - 0.01],
                [boo["mean_lon_deg"] + 0.01, boo["mean_lat_deg"] + 0.01],
                [boo["mean_lon_deg"] - 0.01, boo["mean_lat_deg"] + 0.01],
                [boo["mean_lon_deg"] - 0.01, boo["mean_lat_deg"] - 0.01]]]}}]}
    (tmp_path / "z.geojson").write_text(json.dumps(zones))
    scen = Path(__file__).resolve().parents[1] / "tests/data/bodies_chute.toml"
    argv = ["footprint", scen, "--samples", "16", "--seed", "5", "--chunk", "8", "--zones",
            tmp_path / "z.geojson", "--probability", "0.99", "--out", tmp_path / "run", "--json"]
    for extra in ([], ["--resume"]):
        out = io.StringIO()
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(io.StringIO()):
            code = main([str(a) for a in argv + extra])
        assert code == 0
        doc = json.loads(out.getvalue())
        assert [b["name"] for b in doc["bodies"]] == ["payload", "booster"]
        assert doc["bodies"][1]["cep50_km"] == pytest.approx(boo["cep50_km"], rel=1e-12)
        assert [e["probability"] for e in doc["bodies"][1]["ellipses"]][-1] == 0.99
        assert [(r["body"], r["name"]) for r in doc["zones"]] == [
            ("payload", "pad"), ("booster", "pad"), ("any", "pad")]
        assert doc["zones"][2]["n_inside"] >= doc["zones"][1]["n_inside"] > 0
    assert doc["n_resumed"] == 16
    g = json.loads((tmp_path / "run" / "footprint.geojson").read_text())
    zf = next(f for f in g["features"] if f["properties"]["name"] == "pad")
    assert zf["properties"]["body"] == "payload"
    assert zf["properties"]["p_inside_by_body"] == {r["body"]: r["p_inside"]
                                                     for r in doc["zones"]}
    header = (tmp_path / "run" / "samples.csv").read_text().splitlines()[0].split(",")
    assert "booster_landing_lat_deg" in header and "impact_speed_mps" in header


def test_untrustworthy_statuses():
    """The zones' unknowns: no trustworthy outcome; an orbit, no lift-off or no impact within
    the horizon is a trustworthy outcome that comes down nowhere (outside every zone)."""
    from rocketjax.analysis.dispersion import INVALID_INPUT
    from rocketjax.core import status as st
    from rocketjax.core.common import untrustworthy

    codes = np.array([st.LANDED, st.IMPACT_POWERED, st.NO_IMPACT, st.ORBIT, st.NO_LIFTOFF,
                      st.NONFINITE, st.STEP_LIMIT, st.INACCURATE, INVALID_INPUT])
    assert untrustworthy(codes).tolist() == [False] * 5 + [True] * 4


def test_run_estimate_counts_the_spent_stages():
    from rocketjax.analysis.footprint import run_estimate

    a, b = run_estimate(10**6, 3, True), run_estimate(10**6, 3, True, n_spent=2)
    assert b["memory_bytes"] > a["memory_bytes"] and b["disk_bytes"] > a["disk_bytes"]
    assert run_estimate(10**6, 3, True, n_spent=0) == a


def test_bodies_past_the_kept_samples(bodies_footprint):
    """Past the samples kept in memory each body keeps its running sums: its counts, mean and
    covariance over every sample equal those of all the samples in memory."""
    from rocketjax.analysis.footprint import footprint_bodies

    scenario, result, out = bodies_footprint
    sm = result.samples
    chunks = list(sm.chunks())
    part = runner.collect_samples(chunks, sm.n, scenario.params(), sm.names, sm.chunk,
                                  max_kept=8, earth=scenario.earth)
    assert part.n_kept == 8 and set(part.beyond_bodies) == {"booster"}
    mc = mc_statistics(part.outputs, beyond=part.beyond, earth=scenario.earth)
    entries = footprint_bodies(scenario, mc, part, result.nominal, None, [(None, None)], None,
                               None)
    full = result.bodies[1]
    got = entries[1]
    assert got["n_samples"] == full["n_samples"] == 16
    assert got["n_landed"] == full["n_landed"]
    assert got["status_counts"] == full["status_counts"]
    assert got["mean_lat_deg"] == pytest.approx(full["mean_lat_deg"], abs=1e-12)
    assert got["mean_lon_deg"] == pytest.approx(full["mean_lon_deg"], abs=1e-12)
    # the covariance over every sample, in the map about the first samples' mean (as the
    # payload's: footprint_stats.mc_statistics)
    from rocketjax.analysis.footprint_stats import local_map

    o = sm.outputs
    landed = is_landed(o["booster_status"])
    centre = part.beyond_bodies["booster"].centre
    e, n = local_map(scenario.earth)[0](o["booster_landing_lat_deg"][landed],
                                       o["booster_landing_lon_deg"][landed], *centre)
    np.testing.assert_allclose(got["cov_en_km2"], np.cov(np.stack([e, n]), ddof=1),
                               rtol=1e-9, atol=1e-15)
    np.testing.assert_allclose(got["cov_en_km2"], full["cov_en_km2"], rtol=1e-4)
    assert got["subsample"]["n_samples"] == 8
    assert got["subsample"]["covariance_map_centre_deg"] == list(centre)


# ---------------------------------------------------------------------------------------------
# --rare per body: a spent stage's design point on its own landing and exact Jacobian


def _far_ring(lin, k_sigma, toward=None):
    """(lon, lat) ring of a box beyond ``k_sigma`` along the major axis of a linear footprint
    (``lin``: ``cov_en_km2``, ``mean_lat_deg``, ``mean_lon_deg``), 6 sigma deep, +-4 wide; the
    axis's sign toward the (east, north) [km] point ``toward`` when given."""
    import math

    from rocketjax.core.common import from_east_north_km

    w, v = np.linalg.eigh(np.asarray(lin["cov_en_km2"]))
    s, sm = math.sqrt(w[1]), math.sqrt(w[0])
    major = v[:, 1] if toward is None or v[:, 1] @ toward >= 0 else -v[:, 1]
    ring = []
    for a, b in ((k_sigma, -4), (k_sigma + 6, -4), (k_sigma + 6, 4), (k_sigma, 4),
                 (k_sigma, -4)):
        e, n = a * s * major + b * max(sm, 0.3 * s) * v[:, 0]
        la, lo = from_east_north_km(e, n, lin["mean_lat_deg"], lin["mean_lon_deg"])
        ring.append((float(lo), float(la)))
    return ring


def test_rare_spent_stage_agrees_with_plain_monte_carlo(bodies_footprint):
    """The booster's impact probability of a box beyond 2.4 sigma of its own linear footprint
    (P ~ 8e-3): 400 importance samples about its design point (found on its own landing's
    exact Jacobian) against 3,000 plain flights; the two 95 % intervals overlap, importance
    sampling's standard error is under half the plain one's, the design point's beta is the
    linear one's to 2 %."""
    import math

    from shapely.geometry import Polygon

    from rocketjax.analysis.rare import rare_zone_probability, zone_contains
    from rocketjax.analysis.zones import Zone, clopper_pearson, gaussian_zone_probability

    sc, result, _ = bodies_footprint
    lin = result.bodies[1]["linear"]
    zone = Zone("pad", Polygon(_far_ring(lin, 2.4)))
    p_lin = gaussian_zone_probability(zone.geometry, lin["mean_lat_deg"], lin["mean_lon_deg"],
                                      lin["cov_en_km2"])
    assert 3e-3 < p_lin < 2e-2
    r = rare_zone_probability(sc, zone, 400, 5, body="booster", check="off")
    row = r.row
    assert row["body"] == "booster" and row["method"] == "importance_sampling"
    assert row["beta"] == pytest.approx(2.4, rel=0.02)
    assert row["design_points"][0]["converged"]
    assert set(row["design_point"]) == set(sc.dispersion.names())
    # the samples count the booster's own landing and status
    assert np.array_equal(r.samples["inside"].astype(bool),
                          zone_contains(zone.geometry, r.samples["landing_lat_deg"],
                                        r.samples["landing_lon_deg"]))
    n = 3000
    mc = monte_carlo(sc, n, seed=5, method="mc", progress=False, check="off")
    o = mc.samples.outputs
    k = int(np.count_nonzero(zone_contains(zone.geometry, o["booster_landing_lat_deg"],
                                           o["booster_landing_lon_deg"])))
    lo, hi = clopper_pearson(k, n)
    assert k > 5
    assert row["ci95_low"] <= hi and lo <= row["ci95_high"], (row["p_inside"], k / n)
    assert row["standard_error"] < 0.5 * math.sqrt(k / n * (1 - k / n) / n)
    with pytest.raises(ValueError, match="no body 'sustainer'"):
        rare_zone_probability(sc, zone, 10, 5, body="sustainer")


def _scenario_path():
    from pathlib import Path

    return Path(__file__).resolve().parents[1] / "tests/data/bodies_chute.toml"


def _run_cli(argv):
    import contextlib
    import io

    from rocketjax.cli import main

    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main([str(a) for a in argv])
    return code, out.getvalue(), err.getvalue()


def test_cli_rare_per_body(bodies_footprint, tmp_path):
    """--rare on the command line estimates every body's row: the booster's by importance
    sampling about its own design point (its plain Monte Carlo under ``mc``), the payload's by
    plain Monte Carlo (the zone holds its nominal landing), the ``any`` row plain Monte Carlo;
    rare.csv names the body of every sample."""
    from shapely.geometry import MultiPoint, Polygon

    from rocketjax.analysis.zones import gaussian_zone_probability
    from rocketjax.core.common import to_east_north_km

    sc, result, _ = bodies_footprint
    boo, pay = result.bodies[1]["linear"], result.bodies[0]["linear"]
    e, n = to_east_north_km(pay["mean_lat_deg"], pay["mean_lon_deg"], boo["mean_lat_deg"],
                            boo["mean_lon_deg"])
    ring = _far_ring(boo, 2.4, toward=np.array([float(e), float(n)]))
    la, lo = pay["mean_lat_deg"], pay["mean_lon_deg"]
    # the box beyond the booster's 2.4 sigma and the payload's landing, in one convex polygon
    hull = MultiPoint(ring + [(lo - 0.02, la - 0.02), (lo + 0.02, la - 0.02),
                              (lo + 0.02, la + 0.02), (lo - 0.02, la + 0.02)]).convex_hull
    p_lin = gaussian_zone_probability(hull, boo["mean_lat_deg"], boo["mean_lon_deg"],
                                      boo["cov_en_km2"])
    assert 3e-3 < p_lin < 2e-2
    coords = [list(c) for c in Polygon(hull).exterior.coords]
    (tmp_path / "z.geojson").write_text(json.dumps({"type": "FeatureCollection", "features": [
        {"type": "Feature", "properties": {"name": "corridor"},
         "geometry": {"type": "Polygon", "coordinates": [coords]}}]}))
    code, out, err = _run_cli(["footprint", _scenario_path(), "--samples", 16, "--seed", 5,
                              "--chunk", 8, "--zones", tmp_path / "z.geojson", "--rare",
                              "--rare-samples", 200, "--check", "off", "--json", "--out",
                              tmp_path / "out"])
    assert code == 0, err
    doc = json.loads(out)
    rows = {r["body"]: r for r in doc["zones"]}
    assert list(rows) == ["payload", "booster", "any"]
    p, b, a = rows["payload"], rows["booster"], rows["any"]
    assert p["method"] == "monte_carlo" and p["beta"] == 0.0 and p["p_inside"] == 1.0
    assert b["method"] == "importance_sampling" and b["n_rare_samples"] == 200
    assert b["ci95_low"] <= p_lin <= b["ci95_high"]
    assert b["beta"] == pytest.approx(2.4, rel=0.02)
    assert set(b["mc"]) == {"n_inside", "n_unknown", "p_inside", "ci95_low", "ci95_high"}
    assert "method" not in a and a["p_inside"] == 1.0  # any body: plain Monte Carlo
    assert doc["rare"]["bodies"] == ["payload", "booster"]
    with open(tmp_path / "out" / "rare.csv") as f:
        table = list(csv.DictReader(f))
    assert len(table) == 200 and {(t["zone"], t["body"]) for t in table} == {
        ("corridor", "booster")}
    w = np.array([float(t["weight"]) * int(t["inside"]) for t in table])
    assert w.sum() / 200 == pytest.approx(b["p_inside"], rel=1e-12)
    from rocketjax.cli.risk import text_lines

    text = "\n".join(text_lines(doc))  # the text report's --rare lines
    assert "corridor (booster)" in text and "corridor (payload)" in text


def test_cli_rare_spent_stage_without_design_point(bodies_footprint, monkeypatch):
    """A spent stage's row without a design point (its origin flight does not come down) keeps
    its plain Monte Carlo values with ``rare_error`` and a warning; the payload's is bad input."""
    from types import SimpleNamespace

    from shapely.geometry import box

    from rocketjax.analysis import rare
    from rocketjax.analysis.zones import Zone
    from rocketjax.cli import risk
    from rocketjax.cli.shell import UsageError

    sc, _, _ = bodies_footprint

    def fake(scenario, zone, n, seed, *, body="payload", **kw):
        if body == "booster" or kw.get("zone_index") == 1:
            raise ValueError("the flight of the latent origin has no landing point")
        return None  # the payload's zone holds its nominal landing

    monkeypatch.setattr(rare, "rare_zone_probability", fake)
    mc = {"n_inside": 3, "n_unknown": 0, "p_inside": 0.1875, "ci95_low": 0.04,
          "ci95_high": 0.45, "p_inside_linear": 0.2}
    doc = {"n_samples": 16, "zones": [{"name": "z", "body": b, **mc}
                                      for b in ("payload", "booster", "any")]}
    result = SimpleNamespace(scenario=sc, run=SimpleNamespace(check="off"))
    run = risk.RiskRun(rare=True, rare_samples=8)
    zones = [Zone("z", box(0, 0, 1, 1))]
    files, warnings = risk.finish(run, result, doc, zones, None, seed=0, chunk=8, devices=None)
    p, b, a = doc["zones"]
    assert p["method"] == "monte_carlo" and p["mc"]["n_inside"] == 3
    assert "method" not in b and b["rare_error"].startswith("the flight of the latent origin")
    assert b["p_inside"] == 0.1875 and "method" not in a
    assert any("'z' (booster)" in w and "plain Monte Carlo" in w for w in warnings)
    doc2 = {"n_samples": 16, "zones": [{"name": "z", "body": "payload", **mc},
                                       {"name": "y", "body": "payload", **mc}]}
    with pytest.raises(UsageError, match="zone 'y'"):
        risk.finish(run, result, doc2, zones + [Zone("y", box(0, 0, 1, 1))], None, seed=0,
                    chunk=8, devices=None)
