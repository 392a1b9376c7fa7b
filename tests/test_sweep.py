"""Deterministic grid sweeps through the batch machinery."""

import json

import numpy as np
import pytest

from rocketjax import cli
from rocketjax.analysis import sweep
from rocketjax.cli.sweep import parse_grid
from rocketjax.io.tables import CSV_COLUMNS, read_samples_csv


@pytest.fixture(scope="module")
def small_toml(tmp_path_factory):
    p = tmp_path_factory.mktemp("scen") / "small.toml"
    p.write_text("[solver]\npowered_steps = 100\ncoast_step_s = 4.0\n")
    return p


def test_parse_grid():
    key, v = parse_grid("azimuth_deg=0:360:73")
    assert key == "azimuth_deg" and len(v) == 73 and v[0] == 0.0 and v[-1] == 360.0
    assert v[1] == 5.0
    grid = sweep.grid_values([("azimuth_deg", np.array([0.0, 90.0])),
                              ("elevation_deg", np.array([50.0, 60.0, 70.0]))])
    assert grid["azimuth_deg"].tolist() == [0, 0, 0, 90, 90, 90]
    assert grid["elevation_deg"].tolist() == [50, 60, 70, 50, 60, 70]


@pytest.mark.parametrize("text, word", [
    ("azimuth=0:360:5", "azimuth"),
    ("epoch=0:1:2", "epoch"),
    ("azimuth_deg=0:360", "KEY=START:STOP:COUNT"),
    ("azimuth_deg=0:360:0", "COUNT"),
    ("azimuth_deg=0:360:2.5", "COUNT"),
    ("azimuth_deg=a:360:3", "START"),
    ("azimuth_deg=0:nan:3", "finite"),
    ("elevation_deg=-10:10:3", "elevation_deg"),
    ("cd", "KEY=START:STOP:COUNT"),
])
def test_bad_grid_is_a_usage_error(text, word):
    with pytest.raises(cli.UsageError) as e:
        parse_grid(text)
    assert word in str(e.value) and "--grid" in str(e.value)


def test_sweep_two_keys(small_toml, tmp_path, capsys):
    out = tmp_path / "sweep"
    argv = ["sweep", str(small_toml), "--grid", "azimuth_deg=0:360:5", "--grid",
            "elevation_deg=58:62:3", "--out", str(out), "--json"]
    assert cli.main(argv) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["n_samples"] == 15 and doc["n_landed"] == 15
    assert doc["status_counts"]["landed"] == 15
    assert isinstance(doc["elapsed_s"], float)
    rows = read_samples_csv(out / "samples.csv")
    header = (out / "samples.csv").read_text().splitlines()[0].split(",")
    assert header == list(CSV_COLUMNS) + ["landing_error_indicator_m"]
    assert [r["azimuth_deg"] for r in rows[:4]] == [0.0] * 3 + [90.0]
    assert [r["elevation_deg"] for r in rows[:3]] == [58.0, 60.0, 62.0]
    assert all(r["cd"] == 0.3 for r in rows)
    assert (out / "sweep.png").stat().st_size > 0
    # azimuth 0 and 360 are the same flight; due east lands east of the site, west lands west
    by = {(r["azimuth_deg"], r["elevation_deg"]): r for r in rows}
    for el in (58.0, 60.0, 62.0):
        assert by[0.0, el]["landing_lat_deg"] == pytest.approx(by[360.0, el]["landing_lat_deg"],
                                                               abs=1e-9)
        assert by[90.0, el]["landing_lon_deg"] > 29.0118 + 1
        assert by[270.0, el]["landing_lon_deg"] < 29.0118 - 1
    # range grows with elevation here (docs/numerics.md: d range / d elevation = 5570 km/deg)
    ranges = [by[90.0, el]["range_km"] for el in (58.0, 60.0, 62.0)]
    assert ranges == sorted(ranges)


def test_sweep_one_key_text(small_toml, capsys):
    assert cli.main(["sweep", str(small_toml), "--grid", "elevation_deg=55:65:3"]) == 0
    text = capsys.readouterr().out
    assert "flights 3" in text and "landed 3" in text
    # one row per grid point, without --out
    lines = text.splitlines()
    head = next(k for k, line in enumerate(lines) if "status" in line and "range_km" in line)
    rows = lines[head + 1:head + 4]
    assert [float(r.split()[0]) for r in rows] == [55.0, 60.0, 65.0]
    # latitude and longitude are written as "36.441200 N" "76.014400 W": range is the 7th
    assert all(r.split()[1] == "landed" and r.split()[3] in "NS" and r.split()[5] in "EW"
               and float(r.split()[6]) > 100 for r in rows)


def test_sweep_table_of_many_points_is_spread(small_toml, capsys, monkeypatch):
    from rocketjax.cli import sweep as cli_sweep

    monkeypatch.setattr(cli_sweep, "MAX_TABLE_ROWS", 4)
    assert cli.main(["sweep", str(small_toml), "--grid", "elevation_deg=55:65:9"]) == 0
    text = capsys.readouterr().out
    assert "(one grid point in every 3 of 9;" in text
    values = [float(line.split()[0]) for line in text.splitlines()
              if line.strip() and line.split()[0].replace(".", "").isdigit()
              and len(line.split()) == 9]
    assert values == [55.0, 58.75, 62.5]


def test_sweep_joint_invalid_keeps_rows(small_toml, tmp_path, capsys):
    out = tmp_path / "fuel"
    assert cli.main(["sweep", str(small_toml), "--grid", "fuel_mass_kg=4000:5000:3",
                     "--out", str(out), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["status_counts"]["invalid_input"] == 2  # 4500 and 5000 >= initial mass 4500
    rows = read_samples_csv(out / "samples.csv")
    assert [r["status"] for r in rows][1:] == ["invalid_input"] * 2


@pytest.mark.parametrize("argv", [
    ["sweep", "--grid", "bogus_key=0:1:3"],
    ["sweep", "--grid", "cd=0.1:0.2:0"],
    ["sweep", "--grid", "elevation_deg=55:65:1"],  # COUNT 1 would drop STOP silently
    ["sweep", "--grid", "cd=0.1:0.2:2", "--grid", "cd=0.1:0.3:2"],
    ["sweep", "--grid", "cd=0.1:0.2:2", "--grid", "azimuth_deg=0:1:2",
     "--grid", "elevation_deg=50:60:2"],
    ["sweep"],
])
def test_bad_sweep_exits_2(argv, capsys):
    assert cli.main(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith("rocketjax: error:") and err.count("\n") == 1
