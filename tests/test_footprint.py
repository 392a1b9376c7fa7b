"""Monte Carlo and linear-covariance footprints: statistics, reproducibility, resume, files, CLI."""

import json
import math
import os
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import jax
import numpy as np
import pytest

from rocketjax import cli
from rocketjax.analysis import dispersion, runner
from rocketjax.analysis.footprint_stats import (
    ellipse_axes,
    ellipses,
    gaussian_radial_quantiles,
    linear_vs_mc,
    mc_statistics,
    mean_point,
    radial_quantiles,
)
from rocketjax.analysis.linear import linear_footprint, variance_budget
from rocketjax.core.common import from_east_north_km, surface_distance_km, to_east_north_km
from rocketjax.core.params import NUMERIC_KEYS, FlightParams
from rocketjax.io.tables import (
    CSV_INPUT_COLUMNS,
    CSV_OUTPUT_COLUMNS,
    SamplesCsv,
    read_samples_csv,
)
from rocketjax.scenario.loader import default_scenario
from rocketjax.solver import dispatch
from rocketjax.solver.integrator import LANDED

REPO = Path(__file__).resolve().parents[1]
SMALL_SOLVER = "[solver]\npowered_steps = 100\ncoast_step_s = 4.0\n"
N = 128


# ---------------------------------------------------------------------------------------------
# Statistics on synthetic samples with known answers
# ---------------------------------------------------------------------------------------------


def _gaussian(n, a, b, orient_deg, seed=0):
    """East/north samples of a 2-D Gaussian: 1-sigma semi-axes a, b; major axis at orient_deg."""
    rng = np.random.default_rng(seed)
    u = rng.standard_normal((2, n)) * np.array([[a], [b]])
    t = math.radians(orient_deg)
    major = np.array([math.sin(t), math.cos(t)])  # (east, north) of the major axis
    minor = np.array([math.cos(t), -math.sin(t)])
    en = np.outer(major, u[0]) + np.outer(minor, u[1])
    return en[0], en[1]


@pytest.mark.parametrize("orient", [0.0, 35.0, 90.0, 128.0, 171.0])
def test_ellipse_of_known_gaussian(orient):
    e, n = _gaussian(200_000, 30.0, 8.0, orient, seed=int(orient))
    a, b, o = ellipse_axes(np.cov(np.stack([e, n])))
    assert a == pytest.approx(30.0, rel=0.02)
    assert b == pytest.approx(8.0, rel=0.02)
    assert abs((o - orient + 90.0) % 180.0 - 90.0) < 2.0
    els = ellipses(np.cov(np.stack([e, n])))
    assert [el["sigma"] for el in els] == [1, 2, 3]
    assert [el["probability"] for el in els] == [0.393469, 0.864665, 0.988891]
    assert els[2]["semi_major_km"] == pytest.approx(3 * a)
    # the stated probabilities hold empirically: fraction inside the k-sigma ellipse
    cov = np.cov(np.stack([e, n]))
    m2 = np.einsum("ij,ji->i", np.stack([e, n]).T @ np.linalg.inv(cov), np.stack([e, n]))
    for el in els:
        assert np.mean(m2 <= el["sigma"] ** 2) == pytest.approx(el["probability"], abs=0.005)


def test_cep_of_isotropic_gaussian():
    sigma = 5.0
    e, n = _gaussian(400_000, sigma, sigma, 0.0, seed=7)
    q = radial_quantiles(e, n)
    assert q["cep50_km"] == pytest.approx(sigma * math.sqrt(2 * math.log(2)), rel=0.01)
    assert q["r90_km"] == pytest.approx(sigma * math.sqrt(-2 * math.log(0.1)), rel=0.01)
    assert q["r95_km"] == pytest.approx(sigma * math.sqrt(-2 * math.log(0.05)), rel=0.01)
    g = gaussian_radial_quantiles(np.eye(2) * sigma**2)
    assert g[0] == pytest.approx(sigma * math.sqrt(2 * math.log(2)), rel=1e-6)
    assert g[2] == pytest.approx(sigma * math.sqrt(-2 * math.log(0.05)), rel=1e-6)


def test_gaussian_radial_quantiles_match_samples_for_elongated_cov():
    e, n = _gaussian(400_000, 20.0, 3.0, 60.0, seed=3)
    cov = np.cov(np.stack([e, n]))
    g = gaussian_radial_quantiles(cov)
    q = radial_quantiles(e, n)
    assert g == pytest.approx([q["cep50_km"], q["r90_km"], q["r95_km"]], rel=0.01)
    # rank-1 limit: the 1-D normal
    g1 = gaussian_radial_quantiles(np.array([[4.0, 0.0], [0.0, 0.0]]))
    assert g1[0] == pytest.approx(2.0 * 0.6744897501960817, rel=1e-9)


def test_projection_round_trip_and_mean_point():
    lat0, lon0 = 21.6, 87.3
    rng = np.random.default_rng(1)
    e, n = rng.normal(0, 300, 1000), rng.normal(0, 500, 1000)
    lat, lon = from_east_north_km(e, n, lat0, lon0)
    e2, n2 = to_east_north_km(lat, lon, lat0, lon0)
    assert np.allclose(e, e2, atol=1e-7) and np.allclose(n, n2, atol=1e-7)
    # distances from the centre are great-circle distances
    d = np.hypot(e2, n2)
    la, lo, la0, lo0 = map(np.radians, (lat, lon, lat0, lon0))
    gc = 6378.1366 * np.arccos(np.clip(np.sin(la) * np.sin(la0)
                                       + np.cos(la) * np.cos(la0) * np.cos(lo - lo0), -1, 1))
    assert np.allclose(d, gc, rtol=1e-6, atol=1e-4)
    assert np.allclose(surface_distance_km(lat0, lon0, lat, lon), gc, rtol=1e-6, atol=1e-4)
    # one degree of a meridian, a metre on the equator, and the antipode
    r_km = 6378.1366
    d = surface_distance_km
    assert d(10.0, 20.0, 11.0, 20.0) == pytest.approx(r_km * math.pi / 180, rel=1e-12)
    assert d(0.0, 0.0, 0.0, math.degrees(1e-3 / r_km)) == pytest.approx(1e-3, rel=1e-9)
    assert d(30.0, 40.0, -30.0, -140.0) == pytest.approx(r_km * math.pi, rel=1e-12)
    # mean point of points symmetric about a pole-free centre, and across the antimeridian
    assert mean_point([10.0, -10.0], [179.0, -179.0]) == pytest.approx((0.0, 180.0), abs=1e-9) \
        or mean_point([10.0, -10.0], [179.0, -179.0]) == pytest.approx((0.0, -180.0), abs=1e-9)


def test_mc_statistics_on_synthetic_landings():
    lat0, lon0 = -33.0, 151.0
    e, n = _gaussian(50_000, 12.0, 4.0, 20.0, seed=5)
    lat, lon = from_east_north_km(e, n, lat0, lon0)
    status = np.full(len(e) + 3, LANDED, np.int32)
    status[-3:] = [2, 3, -1]
    pad = np.full(3, np.nan)
    outputs = {k: np.concatenate([np.zeros(len(e)), pad]) for k in runner.OUTPUT_FIELDS}
    outputs.update(status=status, landing_lat_deg=np.concatenate([lat, pad]),
                   landing_lon_deg=np.concatenate([lon, pad]))
    doc = mc_statistics(outputs)
    assert doc["n_samples"] == len(e) + 3 and doc["n_landed"] == len(e)
    assert doc["status_counts"] == {"landed": len(e), "no_impact": 1, "impact_powered": 1,
                                    "nonfinite": 0, "invalid_input": 1, "step_limit": 0,
                                    "inaccurate": 0, "orbit": 0, "no_liftoff": 0}
    assert doc["mean_lat_deg"] == pytest.approx(lat0, abs=0.01)
    assert doc["mean_lon_deg"] == pytest.approx(lon0, abs=0.01)
    el = doc["ellipses"][0]
    assert el["semi_major_km"] == pytest.approx(12.0, rel=0.02)
    assert el["semi_minor_km"] == pytest.approx(4.0, rel=0.02)
    assert el["orientation_deg"] == pytest.approx(20.0, abs=2.0)
    lo, hi = doc["bootstrap"]["semi_major_km_95"]
    assert lo < el["semi_major_km"] < hi and hi - lo < 0.05 * el["semi_major_km"]


def test_variance_budget_splits_cross_terms_evenly():
    jac = np.array([[1.0, 2.0], [0.0, 1.0]])
    sig = np.array([[4.0, 1.0], [1.0, 9.0]])
    b = variance_budget(jac, sig, ["x", "y"])
    total = np.trace(jac @ sig @ jac.T)
    g = jac.T @ jac
    assert sum(v["variance_km2"] for v in b) == pytest.approx(total)
    assert sum(v["share"] for v in b) == pytest.approx(1.0)
    assert b[0]["variance_km2"] == pytest.approx(4.0 * g[0, 0] + 1.0 * g[0, 1])
    assert b[1]["sigma_alone_km"] == pytest.approx(math.sqrt(9.0 * g[1, 1]))


# ---------------------------------------------------------------------------------------------
# Runs on the seed case (small solver where accuracy is not the subject)
# ---------------------------------------------------------------------------------------------


@pytest.fixture(scope="session")
def small_toml(tmp_path_factory):
    p = tmp_path_factory.mktemp("scen") / "small.toml"
    p.write_text(SMALL_SOLVER)
    return p


@pytest.fixture(scope="session")
def status_toml(tmp_path_factory):
    p = tmp_path_factory.mktemp("scen") / "status.toml"
    p.write_text(SMALL_SOLVER + "max_flight_time_s = 3000.0\n\n[dispersion]\n"
                 "elevation_deg = { uniform = [0.0, 90.0] }\n"
                 "exhaust_velocity_mps = { uniform = [4000.0, 6500.0] }\n"
                 "fuel_mass_kg = 400.0\nmass_flow_kgps = 20.0\n")
    return p


def _run(argv):
    return cli.main([str(a) for a in argv])


@pytest.fixture(scope="session")
def chunk_runs(small_toml, tmp_path_factory):
    """The same footprint with --chunk 7, --chunk 64 and one chunk (auto: 128)."""
    root = tmp_path_factory.mktemp("chunks")
    dirs = {}
    for chunk in (7, 64, None):
        d = root / f"c{chunk}"
        argv = ["footprint", small_toml, "--samples", N, "--seed", 5, "--out", d, "--json"]
        if chunk is not None:
            argv += ["--chunk", chunk]
        assert _run(argv) == 0
        dirs[chunk] = d
    return dirs


def test_samples_csv_identical_for_any_chunking(chunk_runs, capsys):
    capsys.readouterr()
    ref = (chunk_runs[None] / "samples.csv").read_bytes()
    for chunk in (7, 64):
        assert (chunk_runs[chunk] / "samples.csv").read_bytes() == ref
    s7 = json.loads((chunk_runs[7] / "summary.json").read_text())
    s1 = json.loads((chunk_runs[None] / "summary.json").read_text())
    for k in ("mean_lat_deg", "mean_lon_deg", "cov_en_km2", "ellipses", "cep50_km", "r95_km",
              "bootstrap", "percentiles", "status_counts"):
        assert s7[k] == s1[k]
    assert s1["chunk"] == N and s7["chunk"] == 7


def test_samples_csv_columns_and_values(chunk_runs):
    text = (chunk_runs[7] / "samples.csv").read_text().splitlines()
    header = text[0].split(",")
    assert header == (["sample"] + list(CSV_INPUT_COLUMNS) + ["status"]
                      + list(CSV_OUTPUT_COLUMNS) + ["landing_error_indicator_m"])
    assert set(CSV_INPUT_COLUMNS) == set(NUMERIC_KEYS)
    assert len(text) == N + 1
    rows = read_samples_csv(chunk_runs[7] / "samples.csv")
    assert [r["sample"] for r in rows] == list(range(N))
    base = default_scenario().params()
    assert all(r["reference_area_m2"] == base.reference_area_m2 for r in rows)
    assert len({r["cd"] for r in rows}) == N  # dispersed
    assert all(r["status"] == "landed" for r in rows)
    # every sample's half-step landing estimate (the default check), within the 3 m goal
    assert all(0.0 < r["landing_error_indicator_m"] <= 3.0 for r in rows)


def test_two_devices_identical_to_one(chunk_runs, small_toml, tmp_path):
    env = dict(os.environ, XLA_FLAGS="--xla_force_host_platform_device_count=2",
               JAX_PLATFORMS="cpu", PYTHONPATH=str(REPO) + os.pathsep
               + os.environ.get("PYTHONPATH", ""))
    out = tmp_path / "two"
    proc = subprocess.run(
        [sys.executable, "-m", "rocketjax", "footprint", str(small_toml), "--samples", str(N),
         "--seed", "5", "--chunk", "7", "--out", str(out), "--json"],
        env=env, capture_output=True, text=True, timeout=600, cwd=REPO)
    assert proc.returncode == 0, proc.stderr
    doc = json.loads(proc.stdout)
    assert doc["n_devices"] == 2
    assert (out / "samples.csv").read_bytes() == (chunk_runs[7] / "samples.csv").read_bytes()


def test_kml_and_geojson_parse(chunk_runs):
    d = chunk_runs[7]
    summary = json.loads((d / "summary.json").read_text())
    root = ET.parse(d / "footprint.kml").getroot()
    ns = {"k": "http://www.opengis.net/kml/2.2"}
    polys = root.findall(".//k:Polygon", ns)
    assert len(polys) == 3
    ring = polys[0].find(".//k:coordinates", ns).text.split()
    lon, lat, _ = map(float, ring[0].split(","))
    assert abs(lat - summary["mean_lat_deg"]) < 10 and abs(lon - summary["mean_lon_deg"]) < 10
    points = root.findall(".//k:Point", ns)
    # samples, mean, and the nominal when it has a trustworthy landing (this coarse solver's is
    # flagged inaccurate by its error estimate)
    with_nominal = summary["nominal"]["landing_lat_deg"] is not None
    assert summary["nominal"]["status"] == ("landed" if with_nominal else "inaccurate")
    assert len(points) == summary["n_landed"] + 1 + with_nominal
    gj = json.loads((d / "footprint.geojson").read_text())
    assert gj["type"] == "FeatureCollection"
    kinds = [f["geometry"]["type"] for f in gj["features"]]
    assert kinds.count("Polygon") == 3
    assert kinds.count("Point") == summary["n_landed"] + 1 + with_nominal
    poly = gj["features"][0]["geometry"]["coordinates"][0]
    assert poly[0] == poly[-1]
    for name in ("footprint.png", "histograms.png", "summary.json", "run.json"):
        assert (d / name).stat().st_size > 0


def test_summary_json_keys(chunk_runs):
    s = json.loads((chunk_runs[None] / "summary.json").read_text())
    for k in ("n_samples", "n_landed", "status_counts", "mean_lat_deg", "mean_lon_deg",
              "cov_en_km2", "ellipses", "cep50_km", "r90_km", "r95_km", "elapsed_s",
              "nominal", "percentiles", "bootstrap"):
        assert k in s
    assert s["n_samples"] == N and s["n_landed"] == N
    assert [e["sigma"] for e in s["ellipses"]] == [1, 2, 3]
    assert set(s["ellipses"][0]) == {"sigma", "probability", "semi_major_km", "semi_minor_km",
                                     "orientation_deg"}
    assert "linear" not in s
    assert np.array(s["cov_en_km2"]).shape == (2, 2)


def test_cli_json_prints_one_document(small_toml, capsys):
    assert _run(["footprint", small_toml, "--json", "--samples", 64]) == 0
    out = capsys.readouterr().out
    doc = json.loads(out)  # exactly one document, nothing else on stdout
    assert doc["n_samples"] == 64 and doc["n_landed"] == 64
    assert doc["status_counts"]["landed"] == 64
    assert isinstance(doc["elapsed_s"], float)


def test_resume_after_interrupt_is_identical(chunk_runs, small_toml, tmp_path,
                                             interrupt_dispatch, capsys):
    out = tmp_path / "resumed"
    argv = ["footprint", small_toml, "--samples", N, "--seed", 5, "--chunk", 7, "--out", out,
            "--json"]
    interrupt_dispatch(4)
    assert _run(argv) == 130  # Ctrl-C
    done = sorted(p.name for p in (out / "chunks").glob("chunk_*.npz"))
    assert 1 <= len(done) < N // 7
    assert not (out / "samples.csv").exists()
    interrupt_dispatch(None)

    # a mismatched resume is bad input
    assert _run(["footprint", small_toml, "--samples", N, "--seed", 6, "--chunk", 7, "--out", out,
                 "--resume"]) == 2
    assert "--seed" in capsys.readouterr().err
    assert _run(["footprint", small_toml, "--samples", N + 1, "--seed", 5, "--out", out,
                 "--resume"]) == 2
    assert _run(["footprint", "--samples", N, "--seed", 5, "--out", out, "--resume"]) == 2
    capsys.readouterr()

    assert _run(argv + ["--resume"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["n_resumed"] == 7 * len(done) and doc["n_flown"] == N - 7 * len(done)
    assert (out / "samples.csv").read_bytes() == (chunk_runs[7] / "samples.csv").read_bytes()
    ref = json.loads((chunk_runs[7] / "summary.json").read_text())
    for k in ("mean_lat_deg", "cov_en_km2", "ellipses", "cep50_km", "bootstrap", "percentiles"):
        assert doc[k] == ref[k]
    # resuming a finished run flies nothing and gives the same result again
    assert _run(argv + ["--resume"]) == 0
    again = json.loads(capsys.readouterr().out)
    assert again["n_flown"] == 0 and again["ellipses"] == ref["ellipses"]


def test_resume_needs_a_run(tmp_path, capsys):
    assert _run(["footprint", "--samples", 8, "--resume"]) == 2
    assert _run(["footprint", "--samples", 8, "--resume", "--out", tmp_path / "none"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 2 and "--resume" in err


@pytest.mark.parametrize("argv", [
    ["footprint", "--samples", "-5"],
    ["footprint", "--samples", "0"],
    ["footprint", "--chunk", "0"],
    ["footprint", "--seed", "-1", "--samples", "8"],
    ["footprint", "--method", "quadratic"],
])
def test_bad_footprint_arguments_exit_2(argv, capsys):
    assert cli.main(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith("rocketjax: error:") and err.count("\n") == 1


def test_status_handling_keeps_every_row(status_toml, tmp_path, capsys):
    out = tmp_path / "status"
    assert _run(["footprint", status_toml, "--samples", N, "--out", out, "--json",
                 "--method", "both"]) == 0
    doc = json.loads(capsys.readouterr().out)
    rows = read_samples_csv(out / "samples.csv")
    assert len(rows) == N
    counts = {}
    for r in rows:
        counts[r["status"]] = counts.get(r["status"], 0) + 1
    assert {k: v for k, v in doc["status_counts"].items() if v} == counts
    for s in ("landed", "no_impact", "impact_powered", "invalid_input"):
        assert counts.get(s, 0) > 0, s
    assert doc["n_landed"] == counts["landed"]
    for r in rows:
        if r["status"] == "invalid_input":
            assert math.isnan(r["landing_lat_deg"]) and math.isnan(r["apogee_km"])
            assert r["fuel_mass_kg"] >= r["initial_mass_kg"] or r["mass_flow_kgps"] <= 0
        elif r["status"] == "no_impact":
            assert math.isnan(r["landing_lat_deg"]) and r["flight_time_s"] >= 3000.0 - 1e-6
        elif r["status"] == "landed":
            assert math.isfinite(r["landing_lat_deg"]) and math.isfinite(r["range_km"])
    # the mean-input flight of this scenario does not land: linear says so, no traceback
    assert doc["linear"]["error"]
    assert doc["ellipses"] is not None


# ---------------------------------------------------------------------------------------------
# Default accuracy: linear vs Monte Carlo, and re-flying rows through the reference
# ---------------------------------------------------------------------------------------------


@pytest.fixture(scope="session")
def seed_case_mc(tmp_path_factory):
    """4,096 samples of the seed case at the default solver, with the linear footprint."""
    sc = default_scenario()
    parts = list(runner.run_samples(sc, 4096, 2, 1024))
    outputs = {k: np.concatenate([p.outputs[k] for p in parts]) for k in runner.OUTPUT_FIELDS}
    inputs = {k: np.concatenate([p.inputs[k] for p in parts]) for k in parts[0].inputs}
    csv_path = tmp_path_factory.mktemp("seed") / "samples.csv"
    w = SamplesCsv(csv_path, sc.params())
    for p in parts[:1]:
        w.write(p)
    w.close()
    return sc, inputs, outputs, linear_footprint(sc), csv_path


@pytest.mark.slow
def test_linear_matches_monte_carlo_for_small_dispersions(seed_case_mc):
    sc, inputs, outputs, lin, _ = seed_case_mc
    mc = mc_statistics(outputs, bootstrap=False)
    assert mc["n_landed"] == 4096
    d = linear_vs_mc(lin, mc)
    assert abs(d["semi_major_rel"]) < 0.04
    assert abs(d["semi_minor_rel"]) < 0.04
    assert abs(d["orientation_deg"]) < 0.5
    assert d["centre_offset_in_sigma"] < 0.1
    assert abs(lin["cep50_km"] / mc["cep50_km"] - 1) < 0.05
    # without the sampling noise: the Jacobian applied to the same input draws
    jac = np.array(lin["jacobian_en_km"])
    x = np.stack([inputs[k] - inputs[k].mean() for k in lin["inputs"]])
    a, b, o = ellipse_axes(np.cov(jac @ x))
    a_mc, b_mc, o_mc = ellipse_axes(mc["cov_en_km2"])
    assert a / a_mc == pytest.approx(1.0, abs=0.01)
    assert b / b_mc == pytest.approx(1.0, abs=0.01)
    shares = [v["share"] for v in variance_budget(jac, np.array(lin["input_covariance"]),
                                                             lin["inputs"])]
    assert sum(shares) == pytest.approx(1.0)


@pytest.mark.slow
def test_sampled_rows_refly_through_reference(seed_case_mc):
    reference = pytest.importorskip("rocketjax.reference")
    sc, _, _, _, csv_path = seed_case_mc
    rows = read_samples_csv(csv_path)
    gmst0 = sc.params().gmst0_deg
    for r in rows[:3]:
        p = FlightParams(**{k: r[k] for k in NUMERIC_KEYS}, gmst0_deg=gmst0)
        ref = reference.reference_flight(p)
        assert ref["status"] == r["status"] == "landed"
        la, lo, la0, lo0 = map(math.radians, (r["landing_lat_deg"], r["landing_lon_deg"],
                                             ref["landing_lat_deg"], ref["landing_lon_deg"]))
        hav = (math.sin(0.5 * (la - la0)) ** 2
               + math.cos(la) * math.cos(la0) * math.sin(0.5 * (lo - lo0)) ** 2)
        miss_m = 2 * 6378136.6 * math.asin(math.sqrt(hav))
        assert miss_m < 5.0, (r["sample"], miss_m)


def test_chunks_larger_than_the_compiled_batch_are_identical():
    """A chunk above the compiled batch flies as several batches of the one compiled shape, so
    its flights are bit-identical to small-chunk runs (large compiled batches were not)."""
    sc = default_scenario()
    cfg = sc.solver._replace(powered_steps=100, coast_step_s=4.0)
    n = dispatch.LANES_PER_DEVICE + 300
    runs = []
    for chunk in (n, 500):
        chs = list(runner.run_samples(sc, n, 3, chunk, cfg=cfg, progress=False))
        runs.append({k: np.concatenate([c.outputs[k] for c in chs]) for k in chs[0].outputs})
    for k in runs[0]:
        np.testing.assert_array_equal(runs[0][k], runs[1][k])


def test_resume_removes_what_killed_runs_left(small_toml, tmp_path, capsys):
    out = tmp_path / "left"
    argv = ["footprint", small_toml, "--samples", 16, "--chunk", 8, "--out", out]
    assert _run(argv) == 0
    dead = 999_999_999  # no such process
    stale = [out / f".samples.csv.tmp{dead}", out / f".summary.json.tmp{dead}",
             out / "chunks" / f".chunk_000001.npz.tmp{dead}"]
    for p in stale:
        p.write_text("partial")
    mine = out / f".samples.csv.tmp{os.getppid()}"  # a live process's file is kept
    mine.write_text("in use")
    assert _run(argv + ["--resume"]) == 0
    assert not any(p.exists() for p in stale) and mine.exists()
    capsys.readouterr()


def test_sigterm_keeps_finished_chunks_and_leaves_no_temporaries(small_toml, tmp_path):
    import signal
    import time

    out = tmp_path / "term"
    proc = subprocess.Popen(
        [sys.executable, "-m", "rocketjax", "footprint", str(small_toml), "--samples", "200000",
         "--chunk", "1024", "--out", str(out)], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
        text=True, cwd=REPO)
    deadline = time.time() + 300
    while time.time() < deadline and proc.poll() is None:
        if len(list((out / "chunks").glob("chunk_*.npz"))) >= 2:
            break
        time.sleep(0.05)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 143, err
    assert "terminated" in err and "Traceback" not in err and "done in" not in err
    assert list((out / "chunks").glob("chunk_*.npz"))
    assert not list(out.glob(".*.tmp*")) and not list((out / "chunks").glob(".*.tmp*"))
    assert not json.loads((out / "run.json").read_text())["complete"]


# ---------------------------------------------------------------------------------------------
# The integrator's error estimate of a footprint, bounded memory, stated cost and progress
# ---------------------------------------------------------------------------------------------


def test_footprint_error_estimate_default_solver(tmp_path, capsys):
    import jax

    import rocketjax as rj
    from rocketjax.solver.flight import fly_with_estimate_jit

    out = tmp_path / "est"
    assert _run(["footprint", "--samples", 40, "--seed", 3, "--out", out, "--json"]) == 0
    captured = capsys.readouterr()
    assert captured.err == ""  # within the goal: no warning
    doc = json.loads(captured.out)
    est = doc["error_estimate"]
    assert est["samples"] == list(range(8)) and len(est["landing_m"]) == 8
    assert doc["landing_error_estimate_m"] == max(est["landing_m"]) < 3.0
    assert json.loads((out / "summary.json").read_text())["landing_error_estimate_m"] == \
        doc["landing_error_estimate_m"]
    assert doc["nominal"]["status"] == "landed"
    # the same estimates as the library's fly_with_estimate (other compiled programs: the
    # landings agree to micrometres)
    sc = default_scenario()
    _, ref = jax.device_get(fly_with_estimate_jit(rj.as_params(sc.params()), sc.solver))
    assert doc["nominal"]["landing_error_estimate_m"] == pytest.approx(float(ref.landing_m),
                                                                       abs=1e-4)
    row = read_samples_csv(out / "samples.csv")[5]
    p = sc.params()._replace(**{k: row[k] for k in ("azimuth_deg", "elevation_deg", "cd")})
    _, ref5 = jax.device_get(fly_with_estimate_jit(rj.as_params(p), sc.solver))
    assert est["landing_m"][5] == pytest.approx(float(ref5.landing_m), abs=1e-4)
    assert _run(["footprint", "--samples", 40, "--seed", 3]) == 0
    text = capsys.readouterr().out
    assert "error estimate (the first 8 landed samples at half the steps): largest landing" in text


def test_coarse_footprint_warns(tmp_path, capsys):
    coarse = tmp_path / "coarse.toml"  # 20 powered grid points, the cap loosened: 11 m off
    coarse.write_text("[solver]\npowered_steps = 20\ntime_scale_fraction = 2.0\n")
    # the default check flies every sample again at half the steps: all 16 are flagged
    assert _run(["footprint", coarse, "--samples", 16, "--json"]) == 0
    captured = capsys.readouterr()
    doc = json.loads(captured.out)
    assert doc["check"] == {"mode": "estimate", "n_inaccurate": 16}
    assert doc["status_counts"]["inaccurate"] == 16 and doc["n_landed"] == 0
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("rocketjax: warning: 16 of 16 samples flagged")
    assert "time_scale_fraction" in lines[0]
    assert doc["nominal"]["status"] == "inaccurate" and doc["nominal"]["landing_lat_deg"] is None
    # without it the samples are reported landed, and the 8 re-flown samples' estimate warns
    assert _run(["footprint", coarse, "--samples", 16, "--json", "--check", "off"]) == 0
    captured = capsys.readouterr()
    doc = json.loads(captured.out)
    assert doc["check"] == {"mode": "off", "n_inaccurate": 0} and doc["n_landed"] == 16
    assert doc["landing_error_estimate_m"] > 3.0
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("rocketjax: warning:")
    assert "time_scale_fraction" in lines[0] and "3 m goal" in lines[0]


def test_memory_bounded_past_the_subsample(small_toml, tmp_path, monkeypatch):
    import rocketjax as rj
    from rocketjax.analysis import footprint_stats
    from rocketjax.io import products

    sc = rj.load_scenario(small_toml)
    full = rj.monte_carlo(sc, N, 9, chunk=16)
    monkeypatch.setattr(footprint_stats, "SUBSAMPLE_MAX", 50)
    d = tmp_path / "bounded"
    part = rj.monte_carlo(sc, N, 9, chunk=16, store=runner.ChunkStore(d))
    assert len(part.samples.outputs["status"]) == 50 and part.samples.beyond.n == N - 50
    a, b = part.statistics, full.statistics
    assert a["n_samples"] == N and a["n_landed"] == b["n_landed"]
    assert a["status_counts"] == b["status_counts"]
    assert a["mean_lat_deg"] == pytest.approx(b["mean_lat_deg"], abs=1e-9)
    assert a["mean_lon_deg"] == pytest.approx(b["mean_lon_deg"], abs=1e-9)
    sub = a["subsample"]
    # the covariance over every sample, in the map about the first samples' mean (exactly)
    o = full.samples.outputs
    e, n = to_east_north_km(o["landing_lat_deg"], o["landing_lon_deg"],
                            *sub["covariance_map_centre_deg"])
    np.testing.assert_allclose(a["cov_en_km2"], np.cov(np.stack([e, n])), rtol=1e-9)
    # which differs from the covariance about the mean by the map's distortion over the offset
    # of the centres (here that of 50 samples; of 10 million in a real run)
    np.testing.assert_allclose(a["cov_en_km2"], b["cov_en_km2"], rtol=0.01)
    assert sub["n_samples"] == 50 and "bootstrap" in sub["used_for"]
    first = {k: v[:50] for k, v in full.samples.outputs.items()}
    assert a["cep50_km"] == pytest.approx(mc_statistics(first)["cep50_km"], rel=1e-9)
    assert b["subsample"] is None
    products.write_footprint_files(part, d)  # every row, read back from the chunk files
    assert len(read_samples_csv(d / "samples.csv")) == N


def test_progress_lines_and_cost_without_a_terminal(small_toml, capsys, monkeypatch):
    from rocketjax.cli import footprint as cli_footprint

    monkeypatch.setattr(runner, "PROGRESS_EVERY_S", 0.0)
    monkeypatch.setattr(cli_footprint, "LONG_RUN_SAMPLES", 10)
    assert _run(["footprint", small_toml, "--samples", 64, "--chunk", 8, "--json"]) == 0
    err = capsys.readouterr().err.splitlines()
    assert "footprint of 64 samples: memory about" in err[0]
    progress = [e for e in err if " of 64 flights" in e]
    assert len(progress) >= 3 and "flights/s" in progress[1] and "left" in progress[1]
    assert "done in" in progress[-1]


def test_map_files_say_when_points_are_left_out(small_toml, tmp_path, capsys, monkeypatch):
    from rocketjax.io import products

    monkeypatch.setattr(products, "MAX_MAP_POINTS", 10)
    out = tmp_path / "many"
    assert _run(["footprint", small_toml, "--samples", 16, "--out", out]) == 0
    text = capsys.readouterr().out
    assert "sample points are left out" in text
    gj = json.loads((out / "footprint.geojson").read_text())
    assert "left out" in gj["description"] and not any(
        f["geometry"]["type"] == "Point" and "sample" in f["properties"] for f in gj["features"])
    assert "left out" in (out / "footprint.kml").read_text()


def test_text_report_headers_and_even_columns(small_toml, capsys):
    assert _run(["footprint", small_toml, "--samples", 32]) == 0
    text = capsys.readouterr().out
    assert "orientation (major axis, clockwise from north)" in text
    lines = text.splitlines()
    i = next(k for k, line in enumerate(lines) if line.strip().startswith("landed samples"))
    table = lines[i:i + 5]
    assert len({len(r) for r in table}) == 1, table  # one width: the columns line up
    assert "max_q [kPa]" in text
    assert _run(["footprint", small_toml, "--method", "linear"]) == 0
    text = capsys.readouterr().out
    assert "seed" not in text.splitlines()[0] and "linear covariance" in text.splitlines()[0]
    assert "orientation (major axis, clockwise from north)" in text  # the rows have a header


def test_small_runs_fly_in_small_blocks_with_identical_flights():
    """Runs under dispatch.SMALL_RUN_FLIGHTS fly in blocks of SMALL_LANES_PER_DEVICE lanes per
    device (1,000 flights do not pay for 1,024 lanes on every device), and a flight's result does
    not depend on the block it flies in."""
    nd = len(jax.devices())
    assert dispatch.run_block_size(1000, nd) == dispatch.SMALL_LANES_PER_DEVICE * nd
    assert dispatch.run_block_size(dispatch.SMALL_RUN_FLIGHTS, nd) == dispatch.LANES_PER_DEVICE * nd
    sc = default_scenario()
    cfg = sc.solver._replace(powered_steps=100, coast_step_s=4.0)
    spec, base = sc.dispersion, sc.params()
    names = runner.sample_names(spec)

    def values(s, c):
        return dispersion.sample_inputs(spec, base, 5, s, c)

    runs = []
    for lanes in (dispatch.SMALL_LANES_PER_DEVICE, dispatch.LANES_PER_DEVICE):
        chs = list(runner.run_batches(base, names, values, 600, 600, cfg, progress=False,
                                      pad_to=lanes * nd))
        runs.append({k: np.concatenate([c.outputs[k] for c in chs]) for k in chs[0].outputs})
    for k in runs[0]:
        np.testing.assert_array_equal(runs[0][k], runs[1][k])
