"""Outputs a user chaining tools needs: the burnout's ground-relative speed and heading, the
Earth-fixed velocity in trajectory.csv, and samples.csv without a cd that is not flown."""

import csv
import math

import numpy as np
import pytest

from rocketjax.cli import main
from rocketjax.core.constants import OMEGA_EARTH_RAD_S
from rocketjax.io.tables import SamplesCsv, csv_columns
from rocketjax.scenario.loader import default_scenario, scenario_from_dict


@pytest.fixture(scope="module")
def seed_run(tmp_path_factory):
    import json

    out = tmp_path_factory.mktemp("nominal")
    assert main(["nominal", "--out", str(out)]) == 0
    doc = json.loads((out / "nominal.json").read_text())
    with open(out / "trajectory.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    cols = {k: np.array([float(r[k]) for r in rows]) for k in rows[0]}
    return doc, cols


def test_trajectory_csv_has_the_earth_fixed_velocity(seed_run):
    doc, c = seed_run
    # independent of the JAX path: rotate v - omega x r (ECI) by the sidereal angle of each row
    theta = math.radians(doc["launch"]["gmst_deg"]) + OMEGA_EARTH_RAD_S * c["t_s"]
    vx = c["vx_eci_mps"] + OMEGA_EARTH_RAD_S * c["y_eci_m"]
    vy = c["vy_eci_mps"] - OMEGA_EARTH_RAD_S * c["x_eci_m"]
    cos, sin = np.cos(theta), np.sin(theta)
    np.testing.assert_allclose(c["vx_ecef_mps"], cos * vx + sin * vy, atol=1e-6)
    np.testing.assert_allclose(c["vy_ecef_mps"], -sin * vx + cos * vy, atol=1e-6)
    np.testing.assert_allclose(c["vz_ecef_mps"], c["vz_eci_mps"], atol=0)
    # at lift-off it is the launch speed relative to the ground
    v0 = math.sqrt(sum(c[f"v{a}_ecef_mps"][0] ** 2 for a in "xyz"))
    assert v0 == pytest.approx(10.0, abs=1e-9)


def test_burnout_has_ground_relative_speed_and_heading(seed_run, capsys):
    doc, c = seed_run
    b = doc["burnout"]
    assert b["speed_ground_mps"] == pytest.approx(b["speed_air_mps"], rel=1e-12)  # still air
    k = int(np.flatnonzero(c["t_s"] == b["time_s"])[0])
    lat, lon = math.radians(c["lat_deg"][k]), math.radians(c["lon_deg"][k])
    v = np.array([c[f"v{a}_ecef_mps"][k] for a in "xyz"])
    east = np.array([-math.sin(lon), math.cos(lon), 0.0])
    north = np.array([-math.sin(lat) * math.cos(lon), -math.sin(lat) * math.sin(lon),
                      math.cos(lat)])
    assert np.linalg.norm(v) == pytest.approx(b["speed_ground_mps"], rel=1e-9)
    heading = math.degrees(math.atan2(v @ east, v @ north)) % 360.0
    assert b["heading_ground_deg"] == pytest.approx(heading, abs=1e-6)
    assert 85.0 < heading < 100.0  # launched due east
    assert main(["nominal"]) == 0
    out = capsys.readouterr().out
    assert (f"ground-relative speed {b['speed_ground_mps']:.4f} m/s heading "
            f"{b['heading_ground_deg']:.4f} deg") in out


def test_samples_csv_drops_cd_when_an_aerodynamics_table_replaces_it(tmp_path):
    plain = default_scenario()
    aero = scenario_from_dict({"aerodynamics": {"mach": [0.0, 1.0, 3.0],
                                                "cd": [0.3, 0.5, 0.3]}})
    assert [e.name for e in aero.dispersion.entries] == ["azimuth_deg", "elevation_deg",
                                                         "cd_scale"]
    for sc, has_cd in ((plain, True), (aero, False)):
        names = sc.dispersion.names()
        path = tmp_path / f"{has_cd}.csv"
        w = SamplesCsv(path, sc.params(), names)
        w.close()
        header = path.read_text().splitlines()[0].split(",")
        assert ("cd" in header) == has_cd
        assert ("cd_scale" in header) == (not has_cd)  # what is dispersed instead
        assert tuple(header) == csv_columns(names, aero_table=not has_cd)


def test_altitude_figure_is_drawn_from_the_dense_output():
    from rocketjax.analysis.report import nominal

    r = nominal(default_scenario())
    t, alt = r.dense_altitude()
    hist_t, hist_alt = r.flight.history.t_s, r.altitude_m()
    k = np.searchsorted(t, hist_t)
    np.testing.assert_allclose(alt[k], hist_alt, atol=1e-6)  # through every sample
    # the long upper steps cut the top of the arc (by metres: 8.4 m on the seed); the
    # interpolant reaches the refined apogee, ten times closer than the steps' own points
    apogee_m = 1e3 * r.doc["apogee_km"]
    assert apogee_m - hist_alt.max() > 1.0
    assert abs(alt.max() - apogee_m) < min(1.0, 0.1 * (apogee_m - hist_alt.max()))
    assert abs(t[np.argmax(alt)] - r.doc["apogee_time_s"]) < 1.0
