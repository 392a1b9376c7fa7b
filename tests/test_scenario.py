"""Tests of rocketjax.scenario: defaults, the docs/scenario.md example, every class of bad input.

Pure Python and fast: nothing here runs a flight.
"""

import copy
import dataclasses
import datetime
import json
import math
import pickle
import sys
import types
from pathlib import Path

import numpy as np
import pytest

from rocketjax.core import params
from rocketjax.core.params import (
    LAUNCH_KEYS,
    NUMERIC_KEYS,
    SEED_GROUND_STATION,
    SEED_LAUNCH,
    SEED_VEHICLE,
    VEHICLE_KEYS,
    FlightParams,
    SolverConfig,
)
from rocketjax.scenario.loader import (
    DEFAULT_DISPERSION,
    DispersionEntry,
    DispersionSpec,
    ScenarioError,
    default_scenario,
    load_scenario,
    scenario_from_dict,
)

DATA = Path(__file__).parent / "data"
SEED_EPOCH = datetime.datetime(2021, 1, 11, 9, 15, 30)


# ----------------------------------------------------------------------------------------------
# helpers
# ----------------------------------------------------------------------------------------------


def write(tmp_path, text, name="scenario.toml"):
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def load_text(tmp_path, text):
    return load_scenario(write(tmp_path, text))


def expect_error(tmp_path, text, *fragments):
    """Loading ``text`` raises a one-line ScenarioError naming the file and every fragment."""
    path = write(tmp_path, text)
    with pytest.raises(ScenarioError) as info:
        load_scenario(path)
    return check_message(info.value, str(path), *fragments)


def check_message(err, source, *fragments):
    msg = str(err)
    assert isinstance(err, ValueError)
    assert "\n" not in msg and "\r" not in msg, msg
    assert msg.startswith(f"{source}: "), msg
    for fragment in fragments:
        assert fragment in msg, (fragment, msg)
    return msg


def dict_error(data, *fragments):
    with pytest.raises(ScenarioError) as info:
        scenario_from_dict(data)
    return check_message(info.value, "<dict>", *fragments)


# ----------------------------------------------------------------------------------------------
# defaults and good input
# ----------------------------------------------------------------------------------------------


def test_default_equals_seed_values():
    s = default_scenario()
    assert dict(s.vehicle) == SEED_VEHICLE
    assert dict(s.launch) == {k: SEED_LAUNCH[k] for k in LAUNCH_KEYS}
    assert tuple(s.vehicle) == VEHICLE_KEYS and tuple(s.launch) == LAUNCH_KEYS
    assert s.epoch == SEED_EPOCH and s.epoch.tzinfo is None
    assert dict(s.ground_station) == SEED_GROUND_STATION
    assert s.solver == SolverConfig()
    assert s.source == "<default>"
    assert s.dispersion.names() == ("cd", "azimuth_deg", "elevation_deg")  # NUMERIC_KEYS order
    assert {e.name: e.sigma for e in s.dispersion.entries} == DEFAULT_DISPERSION
    assert all(
        e.kind == "normal" and e.low is None and e.high is None for e in s.dispersion.entries
    )
    assert s.dispersion.correlation == ()
    for value in (*s.vehicle.values(), *s.launch.values(), *s.ground_station.values()):
        assert type(value) is float


def test_load_none_and_empty_file_give_default(tmp_path):
    assert load_scenario(None) == default_scenario()
    empty = load_text(tmp_path, "")
    assert empty == default_scenario()
    assert empty.source == str(tmp_path / "scenario.toml")


def test_full_interface_example_loads():
    s = load_scenario(DATA / "full.toml")
    assert s == default_scenario()
    assert s.source == str(DATA / "full.toml")
    # ints in the file become floats
    assert type(s.vehicle["exhaust_velocity_mps"]) is float
    assert type(s.launch["azimuth_deg"]) is float


def test_scenario_is_immutable():
    s = default_scenario()
    with pytest.raises(TypeError):  # a read-only mapping
        s.vehicle["cd"] = 1.0
    with pytest.raises(dataclasses.FrozenInstanceError):
        s.epoch = SEED_EPOCH


def test_missing_keys_take_seed_defaults(tmp_path):
    s = load_text(tmp_path, "[vehicle]\ncd = 0.5\n[launch]\nazimuth_deg = 45\n")
    assert s.vehicle["cd"] == 0.5
    assert s.vehicle["initial_mass_kg"] == SEED_VEHICLE["initial_mass_kg"]
    assert s.launch["azimuth_deg"] == 45.0
    assert s.launch["elevation_deg"] == SEED_LAUNCH["elevation_deg"]
    assert s.epoch == SEED_EPOCH


@pytest.mark.parametrize(
    "section,key,value",
    [
        ("vehicle", "cd", 0),
        ("vehicle", "cd", 100),
        ("vehicle", "fuel_mass_kg", 0),
        ("launch", "latitude_deg", -90),
        ("launch", "latitude_deg", 90),
        ("launch", "longitude_deg", -180),
        ("launch", "longitude_deg", 360),
        ("launch", "altitude_m", 0),
        ("launch", "speed_mps", 19999.9),
        ("launch", "azimuth_deg", 0),
        ("launch", "azimuth_deg", 360),
        ("launch", "elevation_deg", 0),
        ("launch", "elevation_deg", 180),
        ("ground_station", "altitude_m", 999999),
    ],
)
def test_boundary_values_accepted(section, key, value):
    s = scenario_from_dict({section: {key: value}})
    assert getattr(s, section)[key] == value


# ----------------------------------------------------------------------------------------------
# out of range, for every numeric key
# ----------------------------------------------------------------------------------------------

OUT_OF_RANGE = [
    ("vehicle", "cd", -0.1, "[0, 100]"),
    ("vehicle", "cd", 100.5, "[0, 100]"),
    ("vehicle", "reference_area_m2", 0, "> 0"),
    ("vehicle", "reference_area_m2", -0.78, "> 0"),
    ("vehicle", "exhaust_velocity_mps", 0, "> 0"),
    ("vehicle", "exhaust_velocity_mps", -5000, "> 0"),
    ("vehicle", "initial_mass_kg", 0, "> 0"),
    ("vehicle", "initial_mass_kg", -1, "> 0"),
    ("vehicle", "fuel_mass_kg", -1, ">= 0"),
    ("vehicle", "mass_flow_kgps", 0, "> 0"),
    ("vehicle", "mass_flow_kgps", -50, "> 0"),
    ("launch", "latitude_deg", -90.5, "[-90, 90]"),
    ("launch", "latitude_deg", 90.5, "[-90, 90]"),
    ("launch", "longitude_deg", -180.5, "[-180, 360]"),
    ("launch", "longitude_deg", 360.5, "[-180, 360]"),
    ("launch", "altitude_m", -1, "[0, 1000000)"),
    ("launch", "altitude_m", 1e6, "[0, 1000000)"),
    ("launch", "speed_mps", 0, "(0, 20000)"),
    ("launch", "speed_mps", -10, "(0, 20000)"),
    ("launch", "speed_mps", 20000, "(0, 20000)"),
    ("launch", "azimuth_deg", -0.1, "[0, 360]"),
    ("launch", "azimuth_deg", 360.1, "[0, 360]"),
    ("launch", "elevation_deg", -1, "[0, 180]"),
    ("launch", "elevation_deg", 181, "[0, 180]"),
    ("ground_station", "latitude_deg", 91, "[-90, 90]"),
    ("ground_station", "latitude_deg", -91, "[-90, 90]"),
    ("ground_station", "longitude_deg", 361, "[-180, 360]"),
    ("ground_station", "longitude_deg", -181, "[-180, 360]"),
    ("ground_station", "altitude_m", -1, "[0, 1000000)"),
    ("ground_station", "altitude_m", 2e6, "[0, 1000000)"),
]


def test_out_of_range_covers_every_numeric_key():
    covered = {key for section, key, _, _ in OUT_OF_RANGE if section != "ground_station"}
    assert covered == set(NUMERIC_KEYS)


@pytest.mark.parametrize("section,key,value,allowed", OUT_OF_RANGE)
def test_out_of_range(tmp_path, section, key, value, allowed):
    msg = expect_error(
        tmp_path, f"[{section}]\n{key} = {value!r}\n", f"[{section}] {key} = ", allowed
    )
    assert "must be" in msg


def test_fuel_not_less_than_initial_mass(tmp_path):
    msg = expect_error(tmp_path, "[vehicle]\nfuel_mass_kg = 4600\n")
    assert msg.endswith(
        "scenario.toml: [vehicle] fuel_mass_kg = 4600 must be less than initial_mass_kg = 4500"
    )
    expect_error(
        tmp_path, "[vehicle]\nfuel_mass_kg = 4500\n", "fuel_mass_kg = 4500", "initial_mass_kg"
    )
    expect_error(
        tmp_path,
        "[vehicle]\ninitial_mass_kg = 1000\n",
        "fuel_mass_kg = 3800",
        "initial_mass_kg = 1000",
    )


def test_non_positive_mass_flow(tmp_path):
    expect_error(tmp_path, "[vehicle]\nmass_flow_kgps = 0\n", "[vehicle] mass_flow_kgps = 0", "> 0")
    expect_error(tmp_path, "[vehicle]\nmass_flow_kgps = -1.5\n", "[vehicle] mass_flow_kgps = -1.5")


# ----------------------------------------------------------------------------------------------
# unknown sections and keys, wrong types, non-finite numbers
# ----------------------------------------------------------------------------------------------


def test_unknown_section(tmp_path):
    expect_error(
        tmp_path, "[vehicl]\ncd = 0.3\n", "unknown section [vehicl]", "did you mean [vehicle]?"
    )
    expect_error(tmp_path, "[weather]\nwind = 3\n", "unknown section [weather]")
    expect_error(tmp_path, "cd = 0.3\n", "unknown section [cd]")


def test_section_must_be_table(tmp_path):
    expect_error(tmp_path, "vehicle = 3\n", "[vehicle] must be a table")


def test_unknown_key_with_suggestion(tmp_path):
    msg = expect_error(tmp_path, "[launch]\nelevaton_deg = 60\n")
    assert msg.endswith(
        "scenario.toml: unknown key [launch] elevaton_deg (did you mean elevation_deg?)"
    )
    expect_error(tmp_path, "[vehicle]\nCd = 0.3\n", "unknown key [vehicle] Cd", "did you mean cd?")
    expect_error(tmp_path, "[ground_station]\nlat = 41\n", "unknown key [ground_station] lat")
    expect_error(
        tmp_path, "[launch]\nmass_flow_kgps = 50\n", "[launch] mass_flow_kgps", "[vehicle]"
    )
    expect_error(
        tmp_path, "[solver]\npowered_step = 400\n", "[solver] powered_step", "powered_steps"
    )


@pytest.mark.parametrize(
    "toml_value,got",
    [
        ('"east"', 'got string "east"'),
        ('"90"', 'got string "90"'),
        ("true", "got boolean true"),
        ("false", "got boolean false"),
        ("{ value = 90 }", "got table"),
        ("[90]", "got array"),
        ("2021-01-11", "got date"),
    ],
)
def test_wrong_type(tmp_path, toml_value, got):
    msg = expect_error(tmp_path, f"[launch]\nazimuth_deg = {toml_value}\n", "[launch] azimuth_deg")
    assert "must be a number" in msg and got in msg


def test_wrong_type_message_exact(tmp_path):
    msg = expect_error(tmp_path, '[launch]\nazimuth_deg = "east"\n')
    assert msg.endswith('scenario.toml: [launch] azimuth_deg must be a number, got string "east"')


def test_wrong_type_in_python_api():
    dict_error({"vehicle": {"cd": None}}, "[vehicle] cd must be a number")
    dict_error({"vehicle": {"cd": np.bool_(True)}}, "[vehicle] cd must be a number")
    dict_error({"vehicle": 3}, "[vehicle] must be a table")
    dict_error([1, 2], "must be a table")
    # numpy scalars are numbers
    s = scenario_from_dict({"vehicle": {"cd": np.float64(0.4), "mass_flow_kgps": np.int64(40)}})
    assert s.vehicle["cd"] == 0.4 and type(s.vehicle["mass_flow_kgps"]) is float


@pytest.mark.parametrize("value", ["nan", "inf", "-inf", "+inf"])
@pytest.mark.parametrize(
    "section,key", [("vehicle", "cd"), ("launch", "speed_mps"), ("ground_station", "altitude_m")]
)
def test_non_finite(tmp_path, section, key, value):
    expect_error(tmp_path, f"[{section}]\n{key} = {value}\n", f"[{section}] {key} must be finite")


# ----------------------------------------------------------------------------------------------
# files
# ----------------------------------------------------------------------------------------------


def test_malformed_toml(tmp_path):
    msg = expect_error(tmp_path, "[vehicle]\ncd = \n", "malformed TOML: ")
    assert "line 2" in msg
    expect_error(tmp_path, "[vehicle]\ncd = 0.3\ncd = 0.4\n", "malformed TOML")
    expect_error(tmp_path, "[vehicle\n", "malformed TOML")


def test_not_utf8(tmp_path):
    path = tmp_path / "scenario.toml"
    path.write_bytes(b"[vehicle]\ncd = 0.3 # \xff\xfe\n")
    with pytest.raises(ScenarioError) as info:
        load_scenario(path)
    check_message(info.value, str(path), "malformed TOML", "UTF-8")


def test_missing_file(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    with pytest.raises(ScenarioError) as info:
        load_scenario("nofile.toml")
    assert str(info.value) == "nofile.toml: no such file"
    with pytest.raises(ScenarioError) as info:
        load_scenario(Path("nofile.toml"))
    assert str(info.value) == "nofile.toml: no such file"


def test_directory_is_not_a_file(tmp_path):
    with pytest.raises(ScenarioError) as info:
        load_scenario(tmp_path)
    check_message(info.value, str(tmp_path), "directory")


# ----------------------------------------------------------------------------------------------
# epoch
# ----------------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "toml_value,expected",
    [
        ('"2021-01-11T09:15:30"', SEED_EPOCH),
        ('"2021-01-11 09:15:30"', SEED_EPOCH),
        ('"2021-01-11T09:15:30Z"', SEED_EPOCH),
        ('"2021-01-11T12:15:30+03:00"', SEED_EPOCH),
        ('"2021-01-11T09:15:30.250"', SEED_EPOCH.replace(microsecond=250000)),
        ("2021-01-11T09:15:30", SEED_EPOCH),
        ("2021-01-11 09:15:30", SEED_EPOCH),
        ("2021-01-11T09:15:30Z", SEED_EPOCH),
        ("2021-01-11T04:15:30-05:00", SEED_EPOCH),
        ("2021-01-11T00:00:00+01:00", datetime.datetime(2021, 1, 10, 23)),
        ("2099-12-31T23:59:59", datetime.datetime(2099, 12, 31, 23, 59, 59)),
        ("1901-01-01T00:00:00", datetime.datetime(1901, 1, 1)),
    ],
)
def test_epoch_accepted(tmp_path, toml_value, expected):
    s = load_text(tmp_path, f"[launch]\nepoch = {toml_value}\n")
    assert s.epoch == expected
    assert s.epoch.tzinfo is None


def test_epoch_from_python_datetime():
    aware = datetime.datetime(
        2021, 1, 11, 10, 15, 30, tzinfo=datetime.timezone(datetime.timedelta(hours=1))
    )
    assert scenario_from_dict({"launch": {"epoch": aware}}).epoch == SEED_EPOCH
    assert scenario_from_dict({"launch": {"epoch": SEED_EPOCH}}).epoch == SEED_EPOCH


@pytest.mark.parametrize(
    "toml_value,fragment",
    [
        ("2021-01-11", "date and time"),  # TOML date only
        ("09:15:30", "date and time"),  # TOML time only
        ('"2021-01-11"', "date and time"),  # ISO date only
        ('"09:15:30"', "ISO-8601"),
        ('"yesterday"', "ISO-8601"),
        ('"2021-13-01T00:00:00"', "ISO-8601"),
        ('""', "ISO-8601"),
        ("2021", "got integer 2021"),
        ("true", "got boolean"),
        ("{ year = 2021 }", "got table"),
        ('"1900-12-31T23:59:59"', "1901..2099"),
        ("2100-01-01T00:00:00", "1901..2099"),
        ("2099-12-31T23:00:00-05:00", "1901..2099"),  # 2100 in UTC
        ("1901-01-01T00:30:00+01:00", "1901..2099"),  # 1900 in UTC
    ],
)
def test_bad_epoch(tmp_path, toml_value, fragment):
    expect_error(tmp_path, f"[launch]\nepoch = {toml_value}\n", "[launch] epoch", fragment)


def test_epoch_cannot_be_dispersed(tmp_path):
    expect_error(tmp_path, "[dispersion]\nepoch = 1\n", "[dispersion] epoch cannot be dispersed")


# ----------------------------------------------------------------------------------------------
# solver
# ----------------------------------------------------------------------------------------------


def test_solver_values(tmp_path):
    s = load_text(
        tmp_path,
        "[solver]\npowered_steps = 800\ngrading_exponent = 2\ncoast_step_s = 0.5\n"
        "upper_coast_step_s = 4\nupper_altitude_m = 150000\n"
        "max_flight_time_s = 3600\nlocate_events = false\n",
    )
    assert s.solver == SolverConfig(
        powered_steps=800,
        grading_exponent=2.0,
        coast_step_s=0.5,
        upper_coast_step_s=4.0,
        upper_altitude_m=150000.0,
        max_flight_time_s=3600.0,
        locate_events=False,
    )
    assert type(s.solver.powered_steps) is int and type(s.solver.grading_exponent) is float
    partial = load_text(tmp_path, "[solver]\ncoast_step_s = 2\n")
    assert partial.solver == SolverConfig()._replace(coast_step_s=2.0)


@pytest.mark.parametrize(
    "key,toml_value,fragment",
    [
        ("powered_steps", "400.0", "must be an integer, got float 400"),
        ("powered_steps", "19", "[20, 100000]"),
        ("powered_steps", "100001", "[20, 100000]"),
        ("powered_steps", "true", "must be an integer, got boolean"),
        ("powered_steps", '"400"', "must be an integer"),
        ("grading_exponent", "0.5", "[1, 6]"),
        ("grading_exponent", "6.5", "[1, 6]"),
        ("grading_exponent", "nan", "finite"),
        ("grading_exponent", '"3"', "must be a number"),
        ("coast_step_s", "0", "(0, 10]"),
        ("coast_step_s", "-1", "(0, 10]"),
        ("coast_step_s", "60", "(0, 10]"),
        ("upper_coast_step_s", "600", "(0, 60]"),
        ("time_scale_fraction", "0", "(0, 2]"),
        ("time_scale_fraction", "3", "(0, 2]"),
        ("max_flight_time_s", "0", "(0, 1000000]"),
        ("max_flight_time_s", "1e7", "(0, 1000000]"),
        ("max_flight_time_s", "inf", "finite"),
        ("locate_events", "1", "must be a boolean, got integer 1"),
        ("locate_events", '"yes"', "must be a boolean"),
    ],
)
def test_bad_solver(tmp_path, key, toml_value, fragment):
    expect_error(tmp_path, f"[solver]\n{key} = {toml_value}\n", f"[solver] {key}", fragment)


# ----------------------------------------------------------------------------------------------
# dispersion
# ----------------------------------------------------------------------------------------------


def test_missing_dispersion_is_default_and_empty_is_none(tmp_path):
    assert load_text(tmp_path, "[vehicle]\ncd = 0.3\n").dispersion == default_scenario().dispersion
    empty = load_text(tmp_path, "[dispersion]\n")
    assert empty.dispersion == DispersionSpec((), ())
    assert empty.dispersion.names() == ()
    assert empty.dispersion.correlation_matrix().shape == (0, 0)


RICH = """
[launch]
epoch = 2021-01-11T12:15:30.5+03:00

[dispersion]
elevation_deg = 0.01
speed_mps = { uniform = [8, 12] }
cd = { normal = 0.003 }
azimuth_deg = 0.05
mass_flow_kgps = 0

[dispersion.correlation]
"elevation_deg , azimuth_deg" = 0.3
"cd,speed_mps" = -0.2

[solver]
powered_steps = 200
locate_events = false
"""


def test_rich_dispersion(tmp_path):
    s = load_text(tmp_path, RICH)
    d = s.dispersion
    assert d.names() == ("cd", "mass_flow_kgps", "speed_mps", "azimuth_deg", "elevation_deg")
    assert d.entry("cd") == DispersionEntry("cd", "normal", sigma=0.003)
    assert d.entry("mass_flow_kgps").sigma == 0.0
    assert d.entry("speed_mps") == DispersionEntry("speed_mps", "uniform", low=8.0, high=12.0)
    assert d.correlation == (("cd", "speed_mps", -0.2), ("azimuth_deg", "elevation_deg", 0.3))
    c = d.correlation_matrix()
    expected = np.eye(5)
    expected[0, 2] = expected[2, 0] = -0.2
    expected[3, 4] = expected[4, 3] = 0.3
    np.testing.assert_array_equal(c, expected)
    assert s.epoch == SEED_EPOCH.replace(microsecond=500000)


@pytest.mark.parametrize(
    "body,fragments",
    [
        ("azimuth = 0.05", ("unknown key [dispersion] azimuth", "did you mean azimuth_deg?")),
        ("wind_mps = 1", ("unknown key [dispersion] wind_mps",)),
        ("epoch = 0.1", ("[dispersion] epoch cannot be dispersed",)),
        ("cd = -0.1", ("[dispersion] cd = -0.1 must be >= 0",)),
        ('cd = "0.1"', ("[dispersion] cd must be", 'got string "0.1"')),
        ("cd = true", ("[dispersion] cd must be", "got boolean")),
        ("cd = nan", ("[dispersion] cd must be finite",)),
        ("cd = [0.1, 0.2]", ("[dispersion] cd must be", "got array")),
        ("cd = { uniform = [0.4, 0.2] }", ("[dispersion] cd.uniform", "low < high")),
        ("cd = { uniform = [0.2, 0.2] }", ("[dispersion] cd.uniform", "low < high")),
        ("cd = { uniform = [0.2] }", ("[dispersion] cd.uniform must be an array [low, high]",)),
        ("cd = { uniform = 0.2 }", ("[dispersion] cd.uniform must be an array",)),
        ('cd = { uniform = ["a", 0.2] }', ("[dispersion] cd.uniform low must be a number",)),
        ("cd = { uniform = [0.1, inf] }", ("[dispersion] cd.uniform high must be finite",)),
        (
            "speed_mps = { uniform = [-1, 5] }",
            ("[dispersion] speed_mps.uniform low = -1", "(0, 20000)"),
        ),
        ("cd = { uniform = [0.1, 101] }", ("[dispersion] cd.uniform high = 101", "[0, 100]")),
        ("cd = { normal = -1 }", ("[dispersion] cd.normal = -1 must be >= 0",)),
        ("cd = { gauss = 0.1 }", ("[dispersion] cd must be", "got a table of gauss")),
        ("cd = { normal = 0.1, uniform = [0, 1] }", ("[dispersion] cd must be",)),
        ("cd = {}", ("[dispersion] cd must be",)),
        ("correlation = 0.5", ("[dispersion] correlation must be a table",)),
    ],
)
def test_bad_dispersion(tmp_path, body, fragments):
    expect_error(tmp_path, f"[dispersion]\n{body}\n", *fragments)


@pytest.mark.parametrize(
    "pairs,fragments",
    [
        (
            '"cd,azimuth_deg" = 1.5',
            ('[dispersion.correlation] "cd,azimuth_deg" = 1.5 must be in [-1, 1]',),
        ),
        ('"cd,azimuth_deg" = -1.01', ("must be in [-1, 1]",)),
        ('"cd,azimuth_deg" = "high"', ("[dispersion.correlation]", "must be a number")),
        ('"cd,azimuth_deg" = nan', ("[dispersion.correlation]", "finite")),
        ('"cd,cd" = 0.5', ("[dispersion.correlation]", "itself")),
        ('"cd" = 0.5', ("[dispersion.correlation]", '"a,b"')),
        ('"cd,azimuth_deg,elevation_deg" = 0.5', ("[dispersion.correlation]", '"a,b"')),
        ('"cd," = 0.5', ("[dispersion.correlation]", '"a,b"')),
        ('"cd,speed_mps" = 0.5', ("[dispersion.correlation]", "speed_mps is not dispersed")),
        ('"cd,azimuth" = 0.5', ("[dispersion.correlation]", "unknown key azimuth", "azimuth_deg")),
        (
            '"cd,azimuth_deg" = 0.5\n"azimuth_deg, cd" = 0.4',
            ("[dispersion.correlation]", "already given"),
        ),
        ('"cd,azimuth_deg" = 1', ("[dispersion.correlation] matrix is not positive definite",)),
        (
            '"cd,azimuth_deg" = 0.9\n"cd,elevation_deg" = 0.9\n"azimuth_deg,elevation_deg" = -0.9',
            ("[dispersion.correlation] matrix is not positive definite",),
        ),
    ],
)
def test_bad_correlation(tmp_path, pairs, fragments):
    text = "[dispersion]\ncd = 0.003\nazimuth_deg = 0.05\nelevation_deg = 0.01\n"
    text += f"[dispersion.correlation]\n{pairs}\n"
    expect_error(tmp_path, text, *fragments)


def test_correlation_needs_dispersed_keys(tmp_path):
    expect_error(
        tmp_path, '[dispersion.correlation]\n"cd,azimuth_deg" = 0.1\n', "cd is not dispersed"
    )


def test_good_correlation_is_pd(tmp_path):
    text = (
        "[dispersion]\ncd = 0.003\nazimuth_deg = 0.05\nelevation_deg = 0.01\n"
        '[dispersion.correlation]\n"cd,azimuth_deg" = 0.9\n"cd,elevation_deg" = 0.9\n'
        '"azimuth_deg,elevation_deg" = 0.9\n'
    )
    c = load_text(tmp_path, text).dispersion.correlation_matrix()
    np.linalg.cholesky(c)
    assert c.shape == (3, 3) and np.allclose(c, c.T)


# ----------------------------------------------------------------------------------------------
# to_dict, replace, params
# ----------------------------------------------------------------------------------------------


def test_to_dict_round_trips(tmp_path):
    for s in (default_scenario(), load_text(tmp_path, RICH), load_text(tmp_path, "[dispersion]\n")):
        d = s.to_dict()
        assert isinstance(d["launch"]["epoch"], str)
        assert scenario_from_dict(d) == s
        # through JSON too (summary.json)
        assert scenario_from_dict(json.loads(json.dumps(d))) == s
        # to_dict gives fresh dicts
        d["vehicle"]["cd"] = 99.0
        assert s.vehicle["cd"] != 99.0


def test_to_dict_layout(tmp_path):
    d = load_text(tmp_path, RICH).to_dict()
    assert set(d) == {"vehicle", "launch", "ground_station", "dispersion", "solver"}
    assert d["launch"]["epoch"] == "2021-01-11T09:15:30.500000"
    assert d["dispersion"]["speed_mps"] == {"uniform": [8.0, 12.0]}
    assert d["dispersion"]["cd"] == 0.003
    assert d["dispersion"]["correlation"] == {
        "cd,speed_mps": -0.2,
        "azimuth_deg,elevation_deg": 0.3,
    }
    cfg = SolverConfig(powered_steps=200, locate_events=False)._asdict()
    assert d["solver"] == {k: v for k, v in cfg.items() if k != "model"}
    assert "correlation" not in default_scenario().to_dict()["dispersion"]


def test_pickle_copy_hash(tmp_path):
    s = load_text(tmp_path, RICH)
    for t in (pickle.loads(pickle.dumps(s)), copy.deepcopy(s), copy.copy(s)):
        assert t == s and hash(t) == hash(s) and t.source == s.source
    assert s != default_scenario()


def test_replace():
    s = default_scenario()
    t = s.replace(azimuth_deg=45, cd=0.35)
    assert t.launch["azimuth_deg"] == 45.0 and t.vehicle["cd"] == 0.35
    assert type(t.launch["azimuth_deg"]) is float
    assert s.launch["azimuth_deg"] == 90.0  # original unchanged
    assert t.epoch == s.epoch and t.dispersion == s.dispersion and t.solver == s.solver
    assert t.source == s.source
    assert s.replace() == s


def test_replace_validates(tmp_path):
    s = load_text(tmp_path, "")
    src = str(tmp_path / "scenario.toml")
    with pytest.raises(ScenarioError) as info:
        s.replace(fuel_mass_kg=5000)
    check_message(info.value, src, "fuel_mass_kg = 5000 must be less than initial_mass_kg = 4500")
    with pytest.raises(ScenarioError) as info:
        s.replace(elevation_deg=200)
    check_message(info.value, src, "[launch] elevation_deg = 200", "[0, 180]")
    with pytest.raises(ScenarioError) as info:
        s.replace(mass_flow_kgps=0)
    check_message(info.value, src, "mass_flow_kgps = 0")
    with pytest.raises(ScenarioError) as info:
        s.replace(speed_mps=float("nan"))
    check_message(info.value, src, "speed_mps must be finite")
    with pytest.raises(ScenarioError) as info:
        s.replace(azimuth_deg="east")
    check_message(info.value, src, 'azimuth_deg must be a number, got string "east"')
    with pytest.raises(ScenarioError) as info:
        s.replace(azimuth=10)
    check_message(info.value, src, "unknown numeric key azimuth", "azimuth_deg")
    with pytest.raises(ScenarioError) as info:
        s.replace(epoch="2022-01-01T00:00:00")
    check_message(info.value, src, "epoch")


@pytest.fixture
def timescales(monkeypatch):
    """The real rocketjax.timescales, or (until it exists) a stub of its two functions."""
    try:
        from rocketjax.core import timescales as ts
    except ImportError:
        ts = types.ModuleType("rocketjax.timescales")

        def julian_day(epoch):
            if isinstance(epoch, str):
                epoch = datetime.datetime.fromisoformat(epoch)
            y, m = epoch.year, epoch.month
            day = (
                epoch.day
                + (epoch.hour + (epoch.minute + (epoch.second + epoch.microsecond / 1e6) / 60) / 60)
                / 24
            )
            return (
                367 * y - int(7 * (y + int((m + 9) / 12)) / 4) + int(275 * m / 9) + day + 1721013.5
            )

        def gmst_deg(jd):
            t = (jd - 2451545.0) / 36525.0
            return (280.46061837 + 360.98564736629 * (jd - 2451545.0) + 0.000387933 * t * t) % 360.0

        ts.julian_day, ts.gmst_deg = julian_day, gmst_deg
        monkeypatch.setitem(sys.modules, "rocketjax.timescales", ts)
    return ts


def test_params(timescales):
    s = default_scenario().replace(azimuth_deg=45)
    p = s.params()
    assert isinstance(p, FlightParams)
    assert p._fields == (NUMERIC_KEYS + ("gmst0_deg",) + params.SCALE_KEYS + params.TABLE_KEYS
                         + params.VEHICLE_SECTION_KEYS)
    for key in VEHICLE_KEYS:
        assert p._asdict()[key] == s.vehicle[key]
    for key in LAUNCH_KEYS:
        assert p._asdict()[key] == s.launch[key]
    assert all(type(v) is float for v in p[:len(NUMERIC_KEYS) + 1 + len(params.SCALE_KEYS)])
    assert all(getattr(p, k) == params.SCALE_NOMINAL[k] for k in params.SCALE_KEYS)
    assert all(np.size(getattr(p, k)) == 0 for k in params.TABLE_KEYS)  # no such sections
    assert p.azimuth_deg == 45.0
    expected = float(timescales.gmst_deg(timescales.julian_day(SEED_EPOCH)))
    assert math.isclose(p.gmst0_deg, expected, rel_tol=0, abs_tol=1e-9)
    assert math.isfinite(p.gmst0_deg)


def test_params_module_constants_untouched():
    # scenario validation must not mutate the seed tables it reads defaults from
    default_scenario().replace(cd=0.9)
    assert params.SEED_VEHICLE["cd"] == 0.3
    assert params.SEED_LAUNCH["epoch"] == "2021-01-11T09:15:30"
