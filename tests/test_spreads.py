"""Dispersions a footprint can describe: one-sigma values beyond a key's physical range are
refused, and the footprint says how well its Gaussian ellipses hold the landed samples."""

import math

import numpy as np
import pytest

from rocketjax.analysis.footprint_stats import CHI2_PROBABILITIES, ellipse_containment
from rocketjax.cli import main
from rocketjax.cli.footprint import containment_lines, containment_warnings
from rocketjax.scenario.errors import ScenarioError
from rocketjax.scenario.loader import scenario_from_dict
from rocketjax.scenario.ranges import DISPERSION_RANGES, SIGMA_AT_MOST_NOMINAL, SIGMA_MAX


def test_every_dispersible_key_has_a_sigma_limit():
    for key in DISPERSION_RANGES:
        if key == "wind_member":  # an ensemble member: drawn uniformly, no sigma
            continue
        assert key in SIGMA_MAX or key in SIGMA_AT_MOST_NOMINAL, key


@pytest.mark.parametrize("key,bad,good", [
    ("azimuth_deg", 1e300, 180.0), ("azimuth_deg", 180.5, 10.0), ("elevation_deg", 90.01, 90.0),
    ("latitude_deg", 91.0, 1.0), ("longitude_deg", 181.0, 1.0), ("altitude_m", 6e5, 10.0),
    ("speed_mps", 1.5e4, 1.0), ("cd", 0.31, 0.3), ("initial_mass_kg", 5000.0, 100.0),
    ("density_scale", 1.5, 0.05)])
def test_a_sigma_beyond_the_physical_range_is_refused_naming_the_key(key, bad, good):
    scenario_from_dict({"dispersion": {key: good}})  # at the limit and below: accepted
    for value in (bad, {"normal": bad}):
        with pytest.raises(ScenarioError) as e:
            scenario_from_dict({"dispersion": {key: value}})
        text = str(e.value)
        assert "\n" not in text and f"[dispersion] {key}" in text and "at most" in text


def test_the_nominal_limit_follows_the_scenario():
    # the nominal cd is the vehicle's, the nominal density_scale the [atmosphere]'s
    scenario_from_dict({"vehicle": {"cd": 0.8}, "dispersion": {"cd": 0.5}})
    with pytest.raises(ScenarioError, match="nominal density_scale"):
        scenario_from_dict({"atmosphere": {"model": "glenn", "density_scale": 0.5},
                            "dispersion": {"density_scale": 0.6}})


def test_the_command_line_refuses_a_huge_spread_with_exit_2(tmp_path, capsys):
    path = tmp_path / "s.toml"
    path.write_text("[dispersion]\nazimuth_deg = 1e300\n")
    assert main(["footprint", str(path), "--samples", "10"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "azimuth_deg" in err[0] and "at most 180 deg" in err[0]


def test_containment_of_gaussian_points_is_near_nominal():
    rng = np.random.default_rng(1)
    cov = np.array([[9.0, 2.0], [2.0, 1.0]])
    pts = rng.multivariate_normal([5.0, -3.0], cov, 20000)
    c = ellipse_containment(pts[:, 0], pts[:, 1], (5.0, -3.0), cov)
    assert c["n_points"] == 20000
    for row in c["rows"]:
        assert row["nominal"] == CHI2_PROBABILITIES[row["sigma"]]
        # binomial standard error at n = 20000 is at most 0.35 points
        assert abs(row["empirical"] - row["nominal"]) < 0.015, row
    assert c["max_deviation_points"] < 1.5


def test_containment_of_a_ring_is_far_from_nominal_and_warned():
    t = np.linspace(0, 2 * math.pi, 5000, endpoint=False)
    e, n = 100 * np.cos(t), 100 * np.sin(t)  # a ring: every point at radius sqrt(2) sigma
    cov = np.cov(np.stack([e, n]))
    c = ellipse_containment(e, n, (0.0, 0.0), cov)
    assert c["rows"][0]["empirical"] == 0.0 and c["rows"][1]["empirical"] == 1.0
    assert c["max_deviation_points"] > 30
    doc = {"containment": c}
    (line,) = containment_lines(doc)
    assert "1-sigma 0.0 % (nominal 39.3)" in line and "2-sigma 100.0 % (86.5)" in line
    (warning,) = containment_warnings(doc)
    assert "poorly" in warning and "0.0 % inside the 1-sigma ellipse (nominal 39.3 %)" in warning
    assert ellipse_containment(e, 0 * n, (0.0, 0.0), np.cov(np.stack([e, 0 * n]))) is None


def test_few_gaussian_samples_off_by_their_noise_are_not_warned():
    rng = np.random.default_rng(5)
    worst = 0.0
    for _ in range(20):  # 40 samples: a 1-sigma share's standard error is 7.7 points
        pts = rng.multivariate_normal([0.0, 0.0], np.eye(2), 40)
        c = ellipse_containment(pts[:, 0], pts[:, 1], (0.0, 0.0), np.eye(2))
        worst = max(worst, c["max_deviation_points"])
        assert not c["poor"] and containment_warnings({"containment": c}) == []
    assert worst > 5.0  # the 5-point rule alone would have warned


def test_a_footprint_reports_its_containment_in_text_and_json(capsys):
    import json

    assert main(["footprint", "--samples", "300", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    c = doc["containment"]
    assert c["n_points"] == doc["n_landed"] == 300
    assert [r["sigma"] for r in c["rows"]] == [1, 2, 3]
    # the seed's default dispersion is close to Gaussian at the landing: within 5 points
    assert c["max_deviation_points"] < 5.0
    assert main(["footprint", "--samples", "300"]) == 0
    captured = capsys.readouterr()
    assert "inside the ellipses    1-sigma" in captured.out
    assert "poorly" not in captured.err


def test_without_ground_station_the_station_is_at_a_new_launch_site():
    from rocketjax.core.params import SEED_GROUND_STATION

    seed = scenario_from_dict({})
    assert seed.ground_station == SEED_GROUND_STATION
    # [launch] at the seed's latitude and longitude (written or not): the seed's station
    same = scenario_from_dict({"launch": {"latitude_deg": 41.0605, "longitude_deg": 29.0118,
                                          "altitude_m": 5.0}})
    assert same.ground_station == SEED_GROUND_STATION
    moved = scenario_from_dict({"launch": {"latitude_deg": 36.85, "longitude_deg": -76.29,
                                           "altitude_m": 3.0}})
    assert moved.ground_station == {"latitude_deg": 36.85, "longitude_deg": -76.29,
                                    "altitude_m": 3.0}
    assert scenario_from_dict(moved.to_dict()).ground_station == moved.ground_station
    given = scenario_from_dict({"launch": {"longitude_deg": -76.29},
                                "ground_station": {"latitude_deg": 10.0}})
    assert given.ground_station["latitude_deg"] == 10.0  # a [ground_station] is taken as given
    assert given.ground_station["longitude_deg"] == SEED_GROUND_STATION["longitude_deg"]


def test_the_shipped_sounding_rocket_is_tracked_from_its_own_site():
    from pathlib import Path

    from rocketjax.scenario.loader import load_scenario

    path = Path(__file__).resolve().parents[1] / "studies" / "scenarios" / "sounding_rocket.toml"
    s = load_scenario(path)
    assert (s.ground_station["latitude_deg"], s.ground_station["longitude_deg"]) == (
        s.launch["latitude_deg"], s.launch["longitude_deg"])


def test_latitudes_and_longitudes_have_one_text_form():
    from rocketjax.cli.latlon import lat_text, latlon_text, lon_text

    assert latlon_text(36.4412, -76.0144) == "36.441200 N 76.014400 W"
    assert latlon_text(-21.5, 87.25, "  ") == "21.500000 S  87.250000 E"
    assert lon_text(283.9856) == "76.014400 W" and lon_text(-1e-9) == "0.000000 E"
    assert lat_text(float("nan")) == "n/a" and lon_text(None) == "n/a"


def test_west_longitudes_print_with_w_in_every_report(tmp_path, capsys):
    import re

    path = tmp_path / "west.toml"
    path.write_text("[launch]\nlongitude_deg = -100.0\n[dispersion]\nazimuth_deg = 0.05\n")
    for argv in (["footprint", str(path), "--samples", "20"],
                 ["sweep", str(path), "--grid", "elevation_deg=59:61:2"]):
        assert main(argv) == 0
        out = capsys.readouterr().out
        assert re.search(r"\d+\.\d{6} W", out), out
        assert not re.search(r"-\d+\.\d+ [NSEW]\b", out), out
