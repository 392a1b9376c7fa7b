"""The command line of aiming under uncertainty and of the wind/aerodynamics sensitivity:
``target --robust`` (re-flown by ``footprint`` with the same N and seed, the mean is on the
target), ``target --wind-correction`` (equal to the library's), ``sensitivity`` with a [wind]
profile and an [aerodynamics] table (wind weighting, cd_scale, the scale factors in the variance
budget), the linear path without the ensemble member, and the bad inputs (exit 2, one line).

Coarse [solver] settings throughout: accuracy is not what these tests are about."""

import contextlib
import io
import json
import math

import jax
import numpy as np
import pytest

import rocketjax as rj
from rocketjax.analysis.aiming import wind_correction
from rocketjax.cli import build_parser, main
from rocketjax.core.common import to_east_north_km

N, SEED = 64, 3
TARGET = (40.9, 30.2)

VEHICLE = """
[vehicle]
initial_mass_kg = 600
fuel_mass_kg = 400
mass_flow_kgps = 40
exhaust_velocity_mps = 2200
reference_area_m2 = 0.07
"""
SOLVER = """
[solver]
powered_steps = 60
coast_step_s = 4.0
time_scale_fraction = 2.0
"""
LAUNCH = """
[launch]
speed_mps = 45
elevation_deg = {el!r}
azimuth_deg = {az!r}
"""
# An ensemble of two profiles, a cd(Mach) table and every scale factor dispersed, the member
# drawn uniformly: one scenario for every test, so that they share their compiled flights.
SECTIONS = """
[aerodynamics]
mach = [0.0, 0.8, 1.05, 1.3, 3.0]
cd = [0.30, 0.32, 0.48, 0.42, 0.30]

[wind]
altitude_m = [0, 2000, 6000, 12000]
east_mps = [[2, 5, 12, 25], [3, 6, 10, 20]]
north_mps = [[1, 2, 4, 6], [0, 1, 3, 5]]

[dispersion]
azimuth_deg = 0.5
elevation_deg = 0.3
cd_scale = 0.02
density_scale = 0.02
wind_scale = 0.1
wind_direction_deg = 5.0
wind_member = "uniform"
"""


def _scenario_text(az=90.0, el=80.0):
    return VEHICLE + LAUNCH.format(el=el, az=az) + SOLVER + SECTIONS


def _run(argv):
    """One command in-process through the parser: its ``CommandResult`` (JSON, text, exit)."""
    args = build_parser().parse_args(argv)
    return args.run(rj.load_scenario(args.scenario), args)


def _main_json(argv):
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        code = main(argv + ["--json"])
    return code, json.loads(out.getvalue())


def _miss_m(lat, lon, lat0, lon0):
    return 1e3 * math.hypot(*to_east_north_km(lat, lon, lat0, lon0))


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    d = tmp_path_factory.mktemp("aiming")
    (d / "wind.toml").write_text(_scenario_text())
    return d


@pytest.fixture(scope="module")
def robust(files):
    return _run(["target", str(files / "wind.toml"), "--lat", str(TARGET[0]), "--lon",
                 str(TARGET[1]), "--robust", "--samples", str(N), "--seed", str(SEED),
                 "--tol-m", "0.1", "--wind-correction"])


def test_robust_mean_is_on_the_target_when_footprint_reflies_it(robust, files):
    doc = robust.json
    assert robust.exit_code == 0 and doc["status"] == "converged"
    assert doc["flight_status"] == "landed" and doc["mean_miss_m"] < 0.1
    assert doc["n_samples"] == N and doc["seed"] == SEED and doc["iterations"] >= 1
    assert [e["sigma"] for e in doc["ellipses"]] == [1, 2, 3]
    # the answer re-flown by `footprint` with the same N and S: its mean is on the target
    path = files / "answer.toml"
    path.write_text(_scenario_text(az=doc["azimuth_deg"], el=doc["elevation_deg"]))
    code, fp = _main_json(["footprint", str(path), "--samples", str(N), "--seed", str(SEED)])
    assert code == 0
    assert _miss_m(fp["mean_lat_deg"], fp["mean_lon_deg"], *TARGET) < 1.0
    assert _miss_m(fp["mean_lat_deg"], fp["mean_lon_deg"], doc["mean_lat_deg"],
                   doc["mean_lon_deg"]) < 0.01  # the same samples, the same mean
    assert fp["n_landed"] == doc["n_landed"]
    for a, b in zip(fp["ellipses"][:3], doc["ellipses"]):
        assert a["semi_major_km"] == pytest.approx(b["semi_major_km"], rel=1e-6)
    # miss_m and landing_* are the nominal flight's at the answer, which is off the target
    s = jax.device_get(rj.fly_jit(rj.as_params(rj.load_scenario(path).params()),
                                  rj.load_scenario(path).solver))
    assert doc["landing_lat_deg"] == pytest.approx(float(s.landing_lat_deg), abs=1e-9)
    assert doc["landing_lon_deg"] == pytest.approx(float(s.landing_lon_deg), abs=1e-9)
    assert doc["miss_m"] == pytest.approx(_miss_m(doc["landing_lat_deg"],
                                                  doc["landing_lon_deg"], *TARGET), rel=1e-6)
    assert doc["miss_m"] > 100.0  # the nominal aim is not the robust one here
    assert doc["nominal_aim"]["mean_miss_m"] == doc["history"][0] > 100.0


def test_robust_text(robust):
    t = robust.text
    for needle in ("accepted step  1: mean miss", "iterations (", f"of {N} samples landed",
                   "semi-major", "forward batches", "converged: azimuth"):
        assert needle in t, needle
    assert len([line for line in t.splitlines() if " deg" in line and "km" in line]) >= 3


def test_wind_correction_equals_the_library(robust, files):
    wc = robust.json["wind_correction"]
    ref = wind_correction(rj.load_scenario(files / "wind.toml"), *TARGET, tol_m=0.1)
    assert wc["azimuth_deg"] == pytest.approx(ref["azimuth_deg"], abs=1e-9)
    assert wc["elevation_deg"] == pytest.approx(ref["elevation_deg"], abs=1e-9)
    assert wc["status"] == "converged" and abs(wc["azimuth_deg"]) > 0.1
    assert "Wind correction" in robust.text


@pytest.mark.slow  # 17-29 s of CI's time (cold); run with -m slow
def test_robust_iteration_limit_exits_4(files):
    r = _run(["target", str(files / "wind.toml"), "--lat", str(TARGET[0]), "--lon",
              str(TARGET[1]), "--robust", "--samples", str(N), "--seed", str(SEED),
              "--max-iter", "1"])
    assert r.exit_code == 4 and r.json["status"] == "not_converged"
    assert r.json["iterations"] == 1 and r.json["mean_miss_m"] > 1.0 and r.json["reason"]


def test_robust_range_is_the_point_along_the_azimuth(files):
    r = _run(["target", str(files / "wind.toml"), "--range-km", "100", "--robust", "--samples",
              str(N), "--seed", str(SEED)])
    doc = r.json
    assert r.exit_code == 0 and doc["status"] == "converged" and doc["target_range_km"] == 100
    e, n = to_east_north_km(doc["target_lat_deg"], doc["target_lon_deg"], 41.0605, 29.0118)
    assert math.hypot(e, n) == pytest.approx(100.0, abs=1e-9)
    assert math.degrees(math.atan2(e, n)) == pytest.approx(90.0, abs=1e-9)
    assert _miss_m(doc["mean_lat_deg"], doc["mean_lon_deg"], doc["target_lat_deg"],
                   doc["target_lon_deg"]) < 1.0


@pytest.fixture(scope="module")
def ensemble_sensitivity(files):
    return _run(["sensitivity", str(files / "wind.toml")])


def test_sensitivity_wind_weighting(ensemble_sensitivity):
    rows = ensemble_sensitivity.json["wind_weighting"]
    keys = {"altitude_m", "d_east_km_per_east_mps", "d_north_km_per_east_mps",
            "d_east_km_per_north_mps", "d_north_km_per_north_mps", "fraction"}
    assert [r["altitude_m"] for r in rows] == [0, 2000, 6000, 12000]
    assert all(set(r) == keys for r in rows)
    assert sum(r["fraction"] for r in rows) == pytest.approx(1.0, abs=1e-12)
    assert all(math.isfinite(r[k]) for r in rows for k in keys)
    assert "Wind weighting" in ensemble_sensitivity.text


def test_sensitivity_inputs_with_a_cd_table(ensemble_sensitivity, files):
    doc = ensemble_sensitivity.json
    assert "cd" not in doc["inputs"] and "cd_scale" in doc["inputs"]
    assert {"density_scale", "wind_scale", "wind_direction_deg"} <= set(doc["inputs"])
    assert "wind_member" not in doc["inputs"]
    jac = np.asarray(doc["jacobian"])
    assert jac.shape == (len(doc["outputs"]), len(doc["inputs"]))
    # each scale factor's column against central differences of the flight
    sc = rj.load_scenario(files / "wind.toml")
    p = rj.as_params(sc.params())
    row = doc["outputs"].index("range_km")
    for name, h in (("cd_scale", 1e-3), ("density_scale", 1e-3), ("wind_scale", 1e-3),
                    ("wind_direction_deg", 1e-2)):
        x = float(getattr(p, name))
        up, dn = (float(rj.fly_jit(p._replace(**{name: np.float64(x + d)}), sc.solver).range_km)
                  for d in (h, -h))
        fd = (up - dn) / (2 * h)
        assert jac[row, doc["inputs"].index(name)] == pytest.approx(fd, rel=1e-3, abs=1e-6), name


def test_linear_path_leaves_the_ensemble_member_out(ensemble_sensitivity, files):
    budget = ensemble_sensitivity.json["variance_budget"]
    names = [r["name"] for r in budget["inputs"]]
    assert names == ["azimuth_deg", "elevation_deg", "density_scale", "cd_scale", "wind_scale",
                     "wind_direction_deg"]
    assert budget["excluded_inputs"] == ["wind_member"]
    assert sum(r["share"] for r in budget["inputs"]) == pytest.approx(1.0)
    assert "left out: wind_member" in ensemble_sensitivity.text
    lin = _run(["footprint", str(files / "wind.toml"), "--method", "linear"])
    assert lin.exit_code == 0
    doc = lin.json["linear"]
    assert doc["inputs"] == names and doc["excluded_inputs"] == ["wind_member"]
    # all entries normal: the footprint's Jacobian is at the nominal, as the budget's
    np.testing.assert_allclose(doc["cov_en_km2"], budget["cov_en_km2"], rtol=1e-9, atol=1e-12)
    assert "leaves out wind_member" in lin.text


@pytest.mark.parametrize("extra,needle", [
    (["--robust", "--samples", "8"], "elevation_deg"),  # uniform bounds on an aimed angle
    (["--wind-correction"], "[wind]"),
    (["--samples", "8"], "--samples"),
    (["--seed", "2"], "--seed"),
    (["--robust", "--seed", "-1"], "--seed"),
    (["--robust", "--branch", "lofted"], "--branch"),
])
def test_bad_aiming_input_exits_2_with_one_line(tmp_path, capsys, extra, needle):
    path = tmp_path / "s.toml"
    path.write_text('[dispersion]\nelevation_deg = { uniform = [59.9, 60.1] }\n'
                    if needle == "elevation_deg" else "")
    assert main(["target", str(path), "--lat", "41", "--lon", "30"] + extra) == 2
    out, err = capsys.readouterr()
    lines = err.strip().splitlines()
    assert out == "" and len(lines) == 1 and needle in lines[0] and "Traceback" not in err


def test_wind_correction_with_a_range_exits_2(files, capsys):
    assert main(["target", str(files / "wind.toml"), "--range-km", "90",
                 "--wind-correction"]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "--range-km" in err
