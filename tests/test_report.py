"""``rocketjax nominal``: JSON document, text, files (PNG, CSV, KML, GeoJSON), CLI.

The default scenario is flown once per module (``flight`` fixture) and its files written once.
"""

import csv
import json
import math
import re
import subprocess
import sys
from xml.etree import ElementTree as ET

import numpy as np
import pytest

import rocketjax
from rocketjax import cli
from rocketjax.analysis import report
from rocketjax.cli.nominal import format_nominal
from rocketjax.io import geo, plots, products, tables

JSON_KEYS = ("status", "flight_time_s", "apogee_km", "apogee_time_s", "max_speed_mps",
                  "max_speed_time_s", "max_q_pa", "max_q_time_s", "landing_lat_deg",
                  "landing_lon_deg", "range_km", "burnout_time_s")
EXTRA_KEYS = ("frame", "burnout", "launch", "n_steps", "tracking", "kepler_coast")
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
KML = "{http://www.opengis.net/kml/2.2}"


@pytest.fixture(scope="module")
def scenario():
    return rocketjax.default_scenario()


@pytest.fixture(scope="module")
def flight(scenario):
    return report.fly_nominal(scenario)


@pytest.fixture(scope="module")
def docs(scenario, flight):
    return {fr: report.nominal_outputs(scenario, fr, flight=flight) for fr in report.FRAMES}


@pytest.fixture(scope="module")
def files(tmp_path_factory, scenario, flight, docs):
    out = tmp_path_factory.mktemp("nominal")
    result = report.NominalResult(scenario, "rotating", flight,
                                  report.frame_view(flight, "rotating"), docs["rotating"])
    paths = products.write_nominal_files(result, out)
    return out, paths


def _numbers(x, prefix=""):
    """(name, value) of every number in a nested document."""
    if isinstance(x, dict):
        for k, v in x.items():
            yield from _numbers(v, f"{prefix}.{k}")
    elif isinstance(x, (list, tuple)):
        for i, v in enumerate(x):
            yield from _numbers(v, f"{prefix}[{i}]")
    elif isinstance(x, (int, float)) and not isinstance(x, bool):
        yield prefix, x


@pytest.mark.parametrize("frame", report.FRAMES)
def test_keys_present_and_finite(docs, frame):
    doc = docs[frame]
    for k in JSON_KEYS + EXTRA_KEYS:
        assert k in doc, k
    assert doc["status"] == "landed"
    assert doc["frame"] == frame
    assert isinstance(doc["n_steps"], int) and doc["n_steps"] > 100
    for name, v in _numbers({k: doc[k] for k in JSON_KEYS[1:]}):
        assert isinstance(v, float) and math.isfinite(v), name
    for section in ("burnout", "launch", "tracking", "kepler_coast"):
        for name, v in _numbers(doc[section], section):
            assert math.isfinite(v), name
    assert doc["tracking"]["first_rise_s"] is not None
    assert doc["launch"]["epoch"] == "2021-01-11T09:15:30"
    json.dumps(doc, allow_nan=False)  # plain JSON values only


def test_landing_in_both_frames(docs):
    rot, seed = docs["rotating"], docs["seed"]
    assert rot["landing_lon_deg"] == pytest.approx(87.34, abs=0.01)
    assert seed["landing_lon_deg"] == pytest.approx(91.83, abs=0.01)
    assert rot["landing_lat_deg"] == pytest.approx(21.595, abs=0.001)
    assert seed["landing_lat_deg"] == pytest.approx(rot["landing_lat_deg"], abs=1e-9)
    assert rot["range_km"] == pytest.approx(5835.5, abs=1.0)
    assert seed["range_km"] == pytest.approx(6212.1, abs=1.0)
    for a, b in ((rot, seed), (seed, rot)):  # each document names the other frame's values
        o = a["other_frame"]
        assert o["frame"] == b["frame"]
        for k in ("landing_lat_deg", "landing_lon_deg", "range_km"):
            assert o[k] == pytest.approx(b[k], abs=1e-9)
    for k in ("flight_time_s", "apogee_km", "max_speed_mps", "max_q_pa"):  # frame-free
        assert rot[k] == seed[k]


def test_burnout_and_coast_orbit(docs):
    b, k = docs["rotating"]["burnout"], docs["rotating"]["kepler_coast"]
    assert b["time_s"] == pytest.approx(76.0)
    assert b["speed_inertial_mps"] == pytest.approx(docs["rotating"]["max_speed_mps"], rel=1e-6)
    assert 0 < b["altitude_km"] < 100 and 0 < b["flight_path_angle_air_deg"] < 60
    assert b["speed_air_mps"] < b["speed_inertial_mps"]  # launched eastward
    assert 0 < k["e"] < 1 and k["perigee_alt_km"] < 0  # suborbital
    assert k["inc_deg"] == pytest.approx(41.06, abs=0.1)
    assert k["apogee_alt_km"] == pytest.approx(docs["rotating"]["apogee_km"], rel=0.3)


@pytest.mark.parametrize("frame", report.FRAMES)
def test_track_ends_at_landing(flight, docs, frame):
    v = report.frame_view(flight, frame)
    assert v.lat_deg[-1] == pytest.approx(docs[frame]["landing_lat_deg"], abs=1e-7)
    assert v.lon_deg[-1] == pytest.approx(docs[frame]["landing_lon_deg"], abs=1e-7)
    if frame == "rotating":
        assert v.lat_deg[0] == pytest.approx(41.0605, abs=1e-9)
        assert v.lon_deg[0] == pytest.approx(29.0118, abs=1e-9)


def test_text_reads_like_the_report(docs):
    text = format_nominal(docs["rotating"])
    for pattern in (r"Total flight time is \d+\.\d\d seconds",
                    r"Maximum altitude of the orbit: \d+\.\d{4} km",
                    r"Corresponding time: \d+\.\d\d seconds",
                    r"The maximum velocity during flight: \d+\.\d{4} m/s",
                    r"The maximum dynamic pressure during flight: \d+\.\d{4} Pa",
                    r"Landing coordinates: 21\.59\d{4} N , 87\.34\d{4} E",
                    r"Range of the flight: 5835\.\d{4} km", r"Burnout", r"Frame: rotating",
                    r"--frame seed\): landing 21\.59\d{4} N , 91\.83\d{4} E"):
        assert re.search(pattern, text), pattern
    assert "91.83" in text and "Frame: seed" in format_nominal(docs["seed"])


def test_files_written(files):
    out, paths = files
    names = sorted(p.name for p in paths)
    assert names == sorted(products.NOMINAL_FILES)
    for p in paths:
        assert p.exists() and p.stat().st_size > 0, p
        if p.suffix == ".png":
            assert p.read_bytes()[:8] == PNG_MAGIC
            assert p.stat().st_size > 10_000, p  # something was drawn


def _read_csv(path):
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    return rows[0], rows[1:]


def test_csv_header_and_rows(files, flight):
    out, _ = files
    n = len(flight.history.t_s)
    header, rows = _read_csv(out / "trajectory.csv")
    assert tuple(header) == tables.TRAJECTORY_COLUMNS
    assert len(rows) == n and all(len(r) == len(header) for r in rows)
    data = np.array(rows, float)
    assert np.all(np.diff(data[:, 0]) >= 0)
    assert data[0, header.index("powered")] == 1 and data[-1, header.index("powered")] == 0
    # the landing point is on h = 0 to the rounding of its 6.4e6 m radius (one ulp: 9.3e-10 m)
    assert abs(data[-1, header.index("alt_m")]) <= 2e-9
    header, rows = _read_csv(out / "ground_track.csv")
    assert tuple(header) == tables.GROUND_TRACK_COLUMNS
    assert len(rows) == n


def test_kml(files, flight):
    out, _ = files
    root = ET.parse(out / "ground_track.kml").getroot()
    assert root.tag == f"{KML}kml"
    lines = root.findall(f".//{KML}Placemark/{KML}LineString")
    assert len(lines) == 2  # powered and coast
    counts = []
    for ls in lines:
        assert ls.find(f"{KML}altitudeMode").text == "absolute"
        coords = ls.find(f"{KML}coordinates").text.split()
        lon, lat, alt = np.array([c.split(",") for c in coords], float).T
        assert np.all(np.abs(lon) <= 180) and np.all(np.abs(lat) <= 90) and np.all(alt >= 0)
        counts.append(len(coords))
    n = len(flight.history.t_s)
    assert sum(counts) == n + 1  # the burnout sample ends one line and starts the other
    assert counts[0] == int(np.sum(flight.history.powered))
    styles = {s.get("id") for s in root.iter(f"{KML}Style")}
    urls = {u.text.lstrip("#") for u in root.iter(f"{KML}styleUrl")}
    assert urls <= styles and {"powered", "coast"} <= urls
    points = root.findall(f".//{KML}Placemark/{KML}Point")
    assert len(points) == 2


def test_geojson(files, flight):
    out, _ = files
    doc = json.loads((out / "ground_track.geojson").read_text())
    assert doc["type"] == "FeatureCollection"
    feats = {f["properties"]["name"]: f for f in doc["features"]}
    assert {"powered flight", "coast flight", "launch", "landing"} <= set(feats)
    _, rows = _read_csv(out / "ground_track.csv")
    gt = np.array(rows, float)  # t, lat, lon, alt, powered
    lines = []
    for name in ("powered flight", "coast flight"):
        g = feats[name]["geometry"]
        parts = [g["coordinates"]] if g["type"] == "LineString" else g["coordinates"]
        coords = np.array([p for part in parts for p in part], float)
        assert np.all(np.abs(coords[:, 0]) <= 180) and np.all(np.abs(coords[:, 1]) <= 90)
        lines.append(coords)
    k = len(lines[0])
    assert k == int(gt[:, 4].sum())
    # lon, lat order: matches the CSV's lon_deg, lat_deg columns.
    np.testing.assert_allclose(lines[0][:, 0], gt[:k, 2], atol=1e-6)
    np.testing.assert_allclose(lines[0][:, 1], gt[:k, 1], atol=1e-6)
    np.testing.assert_allclose(lines[1][:, :2], gt[k - 1:, [2, 1]], atol=1e-6)
    land = feats["landing"]["geometry"]["coordinates"]
    assert land == pytest.approx([gt[-1, 2], gt[-1, 1]], abs=1e-6)


def test_split_antimeridian():
    lon = np.array([170.0, 175.0, -175.0, -170.0])
    lat = np.array([10.0, 11.0, 13.0, 14.0])
    parts = geo.split_antimeridian(lon, lat, alt_m=[0.0, 1.0, 3.0, 4.0])
    assert len(parts) == 2
    assert parts[0][-1] == pytest.approx([180.0, 12.0, 2.0])
    assert parts[1][0] == pytest.approx([-180.0, 12.0, 2.0])
    assert [p[0] for p in parts[0][:-1]] == [170.0, 175.0]
    west = geo.split_antimeridian(lon[::-1], lat[::-1])  # westward crossing
    assert west[0][-1] == pytest.approx([-180.0, 12.0])
    assert west[1][0] == pytest.approx([180.0, 12.0])
    assert len(geo.split_antimeridian([10.0, 20.0, 30.0], [0.0, 1.0, 2.0])) == 1


def test_ground_track_wrapping(tmp_path):
    lon, off = plots.display_longitudes([170.0, 179.0, -179.0, -170.0])
    assert off == 360 and np.all(np.abs(np.diff(lon)) < 180)
    lon, off = plots.display_longitudes(np.linspace(-180, 540, 50))  # circles the globe
    assert off == 0 and np.all(np.abs(lon) <= 180)
    t = np.linspace(0, 1, 200)
    for i, lons in enumerate((170 + 40 * t, np.linspace(0, 720, 200))):
        p = plots.plot_ground_track(30 * np.sin(6 * t), (lons + 180) % 360 - 180, t < 0.2,
                                    tmp_path / f"gt{i}.png", launch=(0.0, lons[0]),
                                    landing=(30 * np.sin(6.0), lons[-1]))
        assert open(p, "rb").read(8) == PNG_MAGIC


def test_cli_json(capsys):
    assert cli.main(["nominal", "--json", "--frame", "seed"]) == 0
    doc = json.loads(capsys.readouterr().out)  # exactly one JSON document on stdout
    assert set(JSON_KEYS) <= set(doc) and doc["frame"] == "seed"
    assert doc["landing_lon_deg"] == pytest.approx(91.83, abs=0.01)
    assert cli.main(["nominal", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["frame"] == "rotating"
    assert doc["landing_lon_deg"] == pytest.approx(87.34, abs=0.01)


def test_core_does_not_import_matplotlib():
    code = ("import sys, rocketjax, rocketjax.report, rocketjax.cli; "
            "assert 'matplotlib' not in sys.modules, 'matplotlib imported'")
    subprocess.run([sys.executable, "-c", code], check=True)


# Accepted inputs whose flights the figures once failed on (non-finite states, all samples at
# t = 0, the coarsest accepted steps): every file is still written, no traceback, no warning.
EXTREME = {
    "coarsest_steps": "[solver]\ncoast_step_s = 10\nupper_coast_step_s = 60\n",
    "exhaust_1e308": "[vehicle]\nexhaust_velocity_mps = 1e308\n",
    "area_1e308": "[vehicle]\nreference_area_m2 = 1e308\n",
    "massless": "[vehicle]\ninitial_mass_kg = 1e-300\nfuel_mass_kg = 0\n",
}


@pytest.mark.parametrize("name", EXTREME)
def test_figures_cope_with_any_accepted_flight(name, tmp_path, capsys, recwarn):
    import warnings

    warnings.simplefilter("always")
    path = tmp_path / f"{name}.toml"
    path.write_text(EXTREME[name])
    out = tmp_path / "out"
    code = cli.main(["nominal", str(path), "--out", str(out)])
    text, err = capsys.readouterr()
    assert "Traceback" not in err
    status = json.loads((out / "nominal.json").read_text())["status"]  # exit 6: not to be trusted
    assert code == (6 if status in ("nonfinite", "inaccurate", "step_limit") else 0), status
    assert not [w for w in recwarn if "matplotlib" in str(w.filename) or
                issubclass(w.category, UserWarning)], [str(w.message) for w in recwarn]
    for f in products.NOMINAL_FILES:
        assert (out / f).stat().st_size > 0, f
    for f in ("ground_track.geojson",):
        json.loads((out / f).read_text())  # strict JSON: no NaN
    ET.parse(out / "ground_track.kml")


def test_coast_orbit_where_the_flight_has_left_the_atmosphere(docs):
    doc = docs["rotating"]
    k = doc["kepler_coast"]
    assert k["out_of_atmosphere"] and k["altitude_km"] > 100.0
    assert k["time_s"] > doc["burnout_time_s"]
    # a Kepler arc out of the air peaks where the flight does (at burnout it said 375.6 km)
    assert k["apogee_alt_km"] == pytest.approx(doc["apogee_km"], abs=0.5)


def test_nominal_error_estimate_json_text_and_no_warning(docs, capsys):
    doc = docs["rotating"]
    assert doc["status"] == "landed"
    est = doc["landing_error_estimate_m"]
    assert 0.0 < est < 3.0 and doc["error_estimate"]["landing_m"] == est
    assert doc["error_estimate"]["goals"] == {"landing_m": 3.0, "flight_time_s": 0.01,
                                              "apogee_m": 2.0}
    text = format_nominal(doc)
    assert re.search(r"Error estimate \(the same flight at half the steps.*\): landing "
                     r"\d\.\d+ m", text)
    assert cli.main(["nominal"]) == 0
    assert capsys.readouterr().err == ""


def test_coarse_solver_is_flagged_inaccurate_with_a_warning(tmp_path, capsys):
    path = tmp_path / "coarse.toml"
    path.write_text("[solver]\ntime_scale_fraction = 2.0\n")
    assert cli.main(["nominal", str(path), "--json"]) == cli.EXIT_UNTRUSTED == 6
    out, err = capsys.readouterr()
    doc = json.loads(out)
    assert doc["status"] == "inaccurate"
    assert doc["landing_error_estimate_m"] > 3.0
    assert doc["landing_lat_deg"] is None and doc["range_km"] is None  # not trustworthy
    assert doc["final_state"]["lat_deg"] is not None
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("rocketjax: warning:")
    assert "time_scale_fraction" in lines[0] and "powered_steps" in lines[0]
    assert "3 m" in lines[0] and "exit status 6" in lines[0]
    text = format_nominal(doc)
    assert "n/a m" not in text and re.search(r"Status: inaccurate: .*landing \d", text)


NOT_LANDING = {
    # impact under thrust 0.01 s after lift-off
    "impact_powered": "[launch]\nelevation_deg = 0\n",
    # escapes: still up at the horizon
    "no_impact": "[launch]\nelevation_deg = 89\n[vehicle]\nfuel_mass_kg = 4000\n",
    # the state becomes non-finite in the first step
    "nonfinite": "[vehicle]\nexhaust_velocity_mps = 1e308\n",
}


@pytest.mark.parametrize("status", NOT_LANDING)
def test_reports_of_flights_that_do_not_land(status, tmp_path, capsys):
    path = tmp_path / "s.toml"
    path.write_text(NOT_LANDING[status])
    # a physical outcome exits 0, a state that is not finite 6; either is said on stderr
    code = cli.main(["nominal", str(path), "--json"])
    out, err = capsys.readouterr()
    assert code == (cli.EXIT_UNTRUSTED if status == "nonfinite" else cli.EXIT_OK)
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("rocketjax: warning:")
    assert f"status {status}" in lines[0]
    assert ("exit status 6" in lines[0]) == (status == "nonfinite")
    doc = json.loads(out)
    assert doc["status"] == status
    text = format_nominal(doc)
    assert "nan" not in text.lower().replace("nan s", "")  # no 'nan S , nan W'
    assert "did not end on the ground" not in text
    if status == "impact_powered":
        assert "hit the ground under thrust" in text and "Impact coordinates" in text
        assert "No burnout" in text and "Burnout at" not in text
        assert doc["burnout"]["reached"] is False and doc["kepler_coast"] is None
        assert "Coast orbit" not in text
        assert doc["landing_lat_deg"] == pytest.approx(41.0605, abs=1e-3)
    else:
        assert doc["landing_lat_deg"] is None and doc["other_frame"]["landing_lat_deg"] is None
        assert "Landing coordinates" not in text and "No landing" in text
        assert "In the seed frame" not in text
    if status == "no_impact":
        assert "horizon" in text and doc["final_state"]["altitude_km"] > 1000
        assert doc["landing_error_estimate_m"] is None  # it does not come down
    if status == "nonfinite":
        assert "not to be used" in text and "No burnout" in text
    assert "n/a m" not in text and "n/a s" not in text  # no unit after a missing number
    if status != "impact_powered":
        assert "landing not estimated" in text


def test_nominal_out_writes_its_json(files, docs):
    out, paths = files
    assert "nominal.json" in products.NOMINAL_FILES
    assert json.loads((out / "nominal.json").read_text())["range_km"] == pytest.approx(
        docs["rotating"]["range_km"], rel=1e-12)
