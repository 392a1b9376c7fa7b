"""The command line on the physics beyond the seed: `nominal` and `footprint` on the WGS 84 Earth
(geodetic outputs, the seed frame refused, statistics in the ellipsoid's azimuthal-equidistant map),
run.json's file hashes, the figures of the air and the wind, and the sphere's outputs as before.

One sounding rocket: on WGS 84 with the 1976 atmosphere, a cd(Mach) table and a wind CSV; on the
sphere with the seed's physics (no new section). Every command is run once per module and shared
by the tests."""

import contextlib
import csv
import hashlib
import io
import json
import math
import warnings
import xml.etree.ElementTree as ET

import numpy as np
import pytest
from geographiclib.geodesic import Geodesic

import rocketjax as rj
from rocketjax.analysis.footprint_stats import mc_statistics
from rocketjax.cli import main
from rocketjax.core import common
from rocketjax.core.constants import R_EARTH_M, WGS84_GM_M3_S2
from rocketjax.io import plots
from rocketjax.reference import earth as reference_earth
from rocketjax.solver.flight import fly_with_estimate_jit

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
WIND_CSV = "altitude_m,east_mps,north_mps\n0,3,0\n1000,8,-2\n5000,15,4\n10000,30,10\n"
VEHICLE = """\
[vehicle]
initial_mass_kg = 600.0
fuel_mass_kg = 400.0
mass_flow_kgps = 40.0
exhaust_velocity_mps = 2200.0
reference_area_m2 = 0.07

[launch]
speed_mps = 40.0
elevation_deg = 80.0

[solver]
powered_steps = 100
"""
PHYSICS = """\
[earth]
model = "wgs84"

[atmosphere]
model = "ussa1976"

[aerodynamics]
mach = [0.0, 0.8, 1.05, 1.3, 3.0]
cd = [0.30, 0.32, 0.48, 0.42, 0.30]

[wind]
file = "wind.csv"
"""
N_SAMPLES = 64
GEOD = Geodesic.WGS84


def _run(argv):
    """(exit status, stdout, stderr, warnings) of one in-process command."""
    out, err = io.StringIO(), io.StringIO()
    with warnings.catch_warnings(record=True) as caught, contextlib.redirect_stdout(out), \
            contextlib.redirect_stderr(err):
        warnings.simplefilter("always")
        code = main(argv)
    return code, out.getvalue(), err.getvalue(), list(caught)


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    d = tmp_path_factory.mktemp("physics")
    (d / "wind.csv").write_text(WIND_CSV)
    (d / "wgs84.toml").write_text(VEHICLE + "\n" + PHYSICS)
    (d / "sphere.toml").write_text(VEHICLE)
    return d


@pytest.fixture(scope="module")
def wgs_nominal(folder):
    """`nominal --json --out` on WGS 84: (document, output folder, warnings)."""
    out = folder / "nominal_wgs84"
    code, text, err, caught = _run(["nominal", str(folder / "wgs84.toml"), "--json", "--out",
                                    str(out)])
    assert code == 0, err
    return json.loads(text), out, caught


@pytest.fixture(scope="module")
def sphere_nominal(folder):
    out = folder / "nominal_sphere"
    code, text, err, caught = _run(["nominal", str(folder / "sphere.toml"), "--json", "--out",
                                    str(out)])
    assert code == 0, err
    return json.loads(text), out, caught


@pytest.fixture(scope="module")
def wgs_footprint(folder):
    """`footprint --method both --out` on WGS 84: (document, output folder)."""
    out = folder / "footprint_wgs84"
    code, text, err, _ = _run(["footprint", str(folder / "wgs84.toml"), "--samples",
                               str(N_SAMPLES), "--method", "both", "--json", "--out", str(out)])
    assert code == 0, err
    return json.loads(text), out


def _scenario(folder, earth):
    return rj.load_scenario(folder / f"{earth}.toml")


# ---------------------------------------------------------------------------------------------
# nominal on WGS 84
# ---------------------------------------------------------------------------------------------


def test_wgs84_nominal_landing_is_that_of_fly(folder, wgs_nominal, wgs_footprint):
    doc = wgs_nominal[0]
    s = _scenario(folder, "wgs84")
    assert s.earth == "wgs84" and doc["status"] == "landed"
    p = rj.as_params(s.params())
    full = fly_with_estimate_jit(p, s.solver)[0]
    for k in ("landing_lat_deg", "landing_lon_deg", "range_km", "flight_time_s", "apogee_km"):
        assert doc[k] == float(getattr(full, k)), k
    # the footprint's nominal: fly() on the same parameters through the runner's batch
    nom = wgs_footprint[0]["nominal"]
    for k in ("landing_lat_deg", "landing_lon_deg"):
        assert abs(doc[k] - nom[k]) < 1e-9, k
    assert abs(doc["range_km"] - nom["range_km"]) < 1e-6
    # geodetic latitude and the geodesic range, as geographiclib has them
    g = GEOD.Inverse(s.launch["latitude_deg"], s.launch["longitude_deg"],
                     doc["landing_lat_deg"], doc["landing_lon_deg"])
    assert abs(doc["range_km"] - g["s12"] / 1e3) < 1e-6
    end = doc["final_state"]
    assert abs(end["lat_deg"] - doc["landing_lat_deg"]) < 1e-9
    assert abs(end["altitude_km"]) < 1e-6  # on the ellipsoid
    assert doc["other_frame"] is None


def test_wgs84_burnout_coast_and_tracking_are_geodetic(folder, wgs_nominal):
    doc = wgs_nominal[0]
    s = _scenario(folder, "wgs84")
    p = rj.as_params(s.params())
    summ = fly_with_estimate_jit(p, s.solver)[0]
    b = doc["burnout"]
    theta = math.radians(float(p.gmst0_deg)) + rj.constants.OMEGA_EARTH_RAD_S * b["time_s"]
    x, y, z = np.asarray(summ.r_eci_burnout_m, float)
    c, sn = math.cos(theta), math.sin(theta)
    lat, lon, h = reference_earth.ecef_to_geodetic(c * x + sn * y, -sn * x + c * y, z)
    assert abs(b["lat_deg"] - math.degrees(lat)) < 1e-9
    assert abs(b["lon_deg"] - math.degrees(lon)) < 1e-9
    assert abs(b["altitude_km"] - h / 1e3) < 1e-6
    g = GEOD.Inverse(s.launch["latitude_deg"], s.launch["longitude_deg"], math.degrees(lat),
                     math.degrees(lon))
    assert abs(b["downrange_km"] - g["s12"] / 1e3) < 1e-6
    # flight-path angle against the ellipsoid normal
    v = np.asarray(summ.v_eci_burnout_mps, float)
    up = np.array(reference_earth.enu_basis_at(x, y, z)[2])
    gamma = math.degrees(math.asin(float(v @ up) / float(np.linalg.norm(v))))
    assert abs(b["flight_path_angle_inertial_deg"] - gamma) < 1e-8
    # the coast orbit with WGS 84's GM (vis-viva)
    k = doc["kepler_coast"]
    h_hist = rj.fly_history(p, s.solver)
    i = int(np.flatnonzero(np.isclose(h_hist.t_s, k["time_s"], rtol=0, atol=1e-9))[0])
    r, vv = np.linalg.norm(h_hist.r_eci_m[i]), np.linalg.norm(h_hist.v_eci_mps[i])
    a = WGS84_GM_M3_S2 * r / (2 * WGS84_GM_M3_S2 - r * vv * vv)
    assert abs(k["a_km"] - a / 1e3) < 1e-6 * abs(a / 1e3)
    # the ground station in the local geodetic frame: its elevation at the highest sample
    st = s.ground_station
    sx, sy, sz = reference_earth.geodetic_to_ecef(math.radians(st["latitude_deg"]),
                                                  math.radians(st["longitude_deg"]),
                                                  st["altitude_m"])
    e_, n_, u_ = (np.array(w) for w in reference_earth.enu_basis(
        math.radians(st["latitude_deg"]), math.radians(st["longitude_deg"])))
    tr = doc["tracking"]
    j = int(np.argmin(np.abs(h_hist.t_s - tr["max_elevation_time_s"])))
    th = h_hist.theta_rad[j]
    xe, ye, ze = h_hist.r_eci_m[j]
    rho = np.array([math.cos(th) * xe + math.sin(th) * ye - sx,
                    -math.sin(th) * xe + math.cos(th) * ye - sy, ze - sz])
    el = math.degrees(math.atan2(rho @ u_, math.hypot(rho @ e_, rho @ n_)))
    assert abs(tr["max_elevation_deg"] - el) < 1e-7


def test_frame_seed_is_refused_on_wgs84(folder, capsys):
    assert main(["nominal", str(folder / "wgs84.toml"), "--frame", "seed"]) == 2
    out, err = capsys.readouterr()
    assert out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "--frame seed" in lines[0] and "sphere" in lines[0]
    with pytest.raises(ValueError, match="sphere only"):
        rj.report.nominal(_scenario(folder, "wgs84"), "seed")


def test_wgs84_map_files_say_geodetic(wgs_nominal):
    _, out, _ = wgs_nominal
    gj = json.loads((out / "ground_track.geojson").read_text())
    assert "geodetic" in gj["description"] and "ellipsoid" in gj["description"]
    kml = ET.parse(out / "ground_track.kml").getroot()
    assert any("not the geoid" in (e.text or "") for e in kml.iter()
               if e.tag.endswith("description"))


# ---------------------------------------------------------------------------------------------
# footprint on WGS 84
# ---------------------------------------------------------------------------------------------


def _project(lat0, lon0, lat, lon):
    """Azimuthal equidistant (east, north) [km] about (lat0, lon0) with geographiclib."""
    e, n = np.empty(len(lat)), np.empty(len(lat))
    for i, (la, lo) in enumerate(zip(lat, lon)):
        g = GEOD.Inverse(lat0, lon0, float(la), float(lo))
        a = math.radians(g["azi1"])
        e[i], n[i] = g["s12"] * math.sin(a) / 1e3, g["s12"] * math.cos(a) / 1e3
    return e, n


def test_wgs84_footprint_statistics_are_the_ellipsoid_projection_of_samples(wgs_footprint):
    doc, out = wgs_footprint
    with open(out / "samples.csv", newline="") as f:
        rows = [r for r in csv.DictReader(f) if r["status"] == "landed"]
    lat = np.array([float(r["landing_lat_deg"]) for r in rows])
    lon = np.array([float(r["landing_lon_deg"]) for r in rows])
    landed = np.ones(len(rows), bool)
    assert doc["n_landed"] == landed.sum() >= 3
    # the mean: the mean direction of the ellipsoid normals
    la, lo = np.radians(lat), np.radians(lon)
    m = np.array([np.mean(np.cos(la) * np.cos(lo)), np.mean(np.cos(la) * np.sin(lo)),
                  np.mean(np.sin(la))])
    lat0, lon0 = math.degrees(math.atan2(m[2], math.hypot(m[0], m[1]))), math.degrees(
        math.atan2(m[1], m[0]))
    assert abs(doc["mean_lat_deg"] - lat0) < 1e-9 and abs(doc["mean_lon_deg"] - lon0) < 1e-9
    e, n = _project(lat0, lon0, lat, lon)
    cov = np.cov(np.stack([e, n]), ddof=1)
    np.testing.assert_allclose(doc["cov_en_km2"], cov, rtol=1e-7, atol=1e-12)
    r = np.hypot(e, n)
    for key, q in (("cep50_km", 0.5), ("r90_km", 0.9), ("r95_km", 0.95)):
        assert abs(doc[key] - np.quantile(r, q)) < 1e-9 * max(1.0, doc[key]), key
    # the sphere's map would give a different covariance: the test tells the two apart
    es, ns = common.to_east_north_km(lat, lon, lat0, lon0)
    assert not np.allclose(np.cov(np.stack([es, ns]), ddof=1), cov, rtol=1e-4, atol=0)


def test_wgs84_footprint_figure_reuses_the_statistics_map(folder, wgs_footprint, tmp_path,
                                                           monkeypatch):
    """The result keeps the landed samples' (east, north) of the statistics' map, and
    footprint.png draws them from it instead of one geodesic per sample again: the same figure,
    byte for byte, as when it projects them itself."""
    import dataclasses

    from rocketjax.analysis import geodesy_host
    from rocketjax.analysis.footprint import monte_carlo
    from rocketjax.io.maps import plot_footprint

    sc = rj.load_scenario(folder / "wgs84.toml")
    res = monte_carlo(sc, N_SAMPLES, 0, "both")  # the command's run: compiled once above
    lat, lon, _ = res.landed_points()
    e, n, centre = res.landed_map
    assert centre == (res.statistics["mean_lat_deg"], res.statistics["mean_lon_deg"])
    want = geodesy_host.to_east_north_km(lat, lon, *centre)
    assert np.array_equal(e, want[0]) and np.array_equal(n, want[1])
    sizes = []
    project = geodesy_host.to_east_north_km

    def counting(la, *args):
        sizes.append(np.size(la))
        return project(la, *args)

    monkeypatch.setattr(geodesy_host, "to_east_north_km", counting)
    plot_footprint(tmp_path / "kept.png", res)
    assert max(sizes, default=0) <= 1  # only single points (nominal, linear centre)
    sizes.clear()
    plot_footprint(tmp_path / "again.png", dataclasses.replace(res, landed_map=None))
    assert max(sizes) == len(lat) >= 3
    assert (tmp_path / "kept.png").read_bytes() == (tmp_path / "again.png").read_bytes()


def test_wgs84_ellipse_rings_map_back_with_the_ellipsoid(wgs_footprint):
    doc, out = wgs_footprint
    gj = json.loads((out / "footprint.geojson").read_text())
    assert "geodetic" in gj["description"]
    rings = [f for f in gj["features"] if f["geometry"]["type"] == "Polygon"]
    assert {f["properties"]["method"] for f in rings} == {"mc", "linear"}
    for f in rings:
        props = f["properties"]
        d = doc if props["method"] == "mc" else doc["linear"]
        inv = np.linalg.inv(np.asarray(d["cov_en_km2"]))
        ring = np.asarray(f["geometry"]["coordinates"][0])
        e, n = _project(d["mean_lat_deg"], d["mean_lon_deg"], ring[:, 1], ring[:, 0])
        x = np.stack([e, n])
        q = np.einsum("ik,ij,jk->k", x, inv, x)
        # coordinates are written to 7 decimals: 1e-7 deg is about 1 cm
        np.testing.assert_allclose(np.sqrt(q), props["sigma"], rtol=1e-3)


def test_wgs84_linear_footprint_in_the_ellipsoid_metric(folder, wgs_footprint):
    """The linear Jacobian's east/north is the derivative of the ellipsoid's map about the
    landing point (central differences of two flights, projected with geographiclib)."""
    doc = wgs_footprint[0]
    lin = doc["linear"]
    s = _scenario(folder, "wgs84")
    j = lin["inputs"].index("azimuth_deg")
    base = rj.as_params(s.params()._replace(**dict(zip(lin["inputs"], lin["input_mean"]))))
    h = 1e-3
    pts = [fly_with_estimate_jit(base._replace(azimuth_deg=base.azimuth_deg + d), s.solver)[0]
           for d in (h, -h)]
    e, n = _project(lin["mean_lat_deg"], lin["mean_lon_deg"],
                    [float(q.landing_lat_deg) for q in pts],
                    [float(q.landing_lon_deg) for q in pts])
    fd = np.array([(e[0] - e[1]) / (2 * h), (n[0] - n[1]) / (2 * h)])
    jac = np.asarray(lin["jacobian_en_km"])[:, j]
    np.testing.assert_allclose(jac, fd, rtol=2e-5, atol=1e-9)


def test_run_json_records_the_hash_of_every_file_read(folder, wgs_footprint):
    run = json.loads((wgs_footprint[1] / "run.json").read_text())
    files = {f["section"]: f for f in run["files"]}
    assert set(files) == {"scenario", "wind"}
    for section, name in (("scenario", "wgs84.toml"), ("wind", "wind.csv")):
        path = folder / name
        assert files[section]["sha256"] == hashlib.sha256(path.read_bytes()).hexdigest()
        assert files[section]["path"].endswith(name)
    assert run["complete"] is True


# ---------------------------------------------------------------------------------------------
# figures
# ---------------------------------------------------------------------------------------------


def _png(path):
    assert path.read_bytes()[:8] == PNG_MAGIC, path
    assert path.stat().st_size > 10_000, path


def test_air_and_wind_figures_written_without_warnings(wgs_nominal, sphere_nominal):
    _, out, caught = wgs_nominal
    for name in ("density.png", "mach.png", "cd.png", "wind.png"):
        _png(out / name)
    assert not [str(w.message) for w in caught]
    _, out, caught = sphere_nominal  # without [aerodynamics] and [wind]: no cd or wind figure
    for name in ("density.png", "mach.png"):
        _png(out / name)
    assert not (out / "cd.png").exists() and not (out / "wind.png").exists()
    assert not [str(w.message) for w in caught]


def test_air_figures_cope_with_non_finite_values(tmp_path):
    t = np.array([0.0, 1.0, 2.0, np.nan, 4.0])
    bad = np.array([np.nan, np.inf, -np.inf, 1e300, np.nan])
    none = np.full(5, np.nan)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        plots.plot_density(t, bad, np.zeros(5), tmp_path / "d0.png")  # no air at all
        plots.plot_density(t, bad, bad, tmp_path / "d1.png", burnout_t=np.nan)
        plots.plot_mach(t, none, tmp_path / "m.png")
        plots.plot_cd(t, none, bad, tmp_path / "c.png", table=([0.0, 1.0], [0.3, np.nan]))
        plots.plot_wind([0.0, 1e3], [[np.nan, np.inf]], [[0.0, np.nan]], tmp_path / "w.png",
                        top_m=np.inf)
        plots.plot_wind([0.0, 1e3, 5e3], [[1.0, 2.0, 3.0], [0.0, 1.0, 2.0]],
                        [[0.0, 1.0, 0.0], [1.0, 1.0, 1.0]], tmp_path / "w2.png", member=1,
                        top_m=2e4)
    assert not [str(w.message) for w in caught]
    for name in ("d0", "d1", "m", "c", "w", "w2"):
        assert (tmp_path / f"{name}.png").read_bytes()[:8] == PNG_MAGIC


# ---------------------------------------------------------------------------------------------
# the sphere, as before
# ---------------------------------------------------------------------------------------------


def test_sphere_nominal_keeps_the_sphere_formulas(folder, sphere_nominal):
    doc, out, _ = sphere_nominal
    s = _scenario(folder, "sphere")
    p = rj.as_params(s.params())
    summ = fly_with_estimate_jit(p, s.solver)[0]
    b = doc["burnout"]
    r = float(np.linalg.norm(np.asarray(summ.r_eci_burnout_m)))
    assert b["altitude_km"] == (r - R_EARTH_M) / 1e3
    k = doc["kepler_coast"]
    a, e = k["a_km"] * 1e3, k["e"]
    assert k["perigee_alt_km"] == (a * (1.0 - e) - R_EARTH_M) / 1e3
    assert doc["other_frame"]["frame"] == "seed"
    for name in ("landing_lat_deg", "landing_lon_deg", "range_km"):
        assert doc[name] == float(getattr(summ, name))
    gj = json.loads((out / "ground_track.geojson").read_text())
    assert "geocentric" in gj["description"] and "wgs84" in gj["description"]


def test_sphere_statistics_use_the_sphere_map():
    rng = np.random.default_rng(3)
    lat = 41.0 + 0.05 * rng.standard_normal(50)
    lon = 29.0 + 0.05 * rng.standard_normal(50)
    outputs = {"status": np.full(50, rj.integrator.LANDED, np.int32), "landing_lat_deg": lat,
               "landing_lon_deg": lon,
               **{k: rng.random(50) for k in ("apogee_km", "max_q_pa", "flight_time_s",
                                               "range_km")}}
    sphere = mc_statistics(outputs, bootstrap=False)
    wgs = mc_statistics(outputs, bootstrap=False, earth="wgs84")
    e, n = common.to_east_north_km(lat, lon, sphere["mean_lat_deg"], sphere["mean_lon_deg"])
    np.testing.assert_array_equal(sphere["cov_en_km2"], np.cov(np.stack([e, n]), ddof=1))
    e, n = _project(wgs["mean_lat_deg"], wgs["mean_lon_deg"], lat, lon)
    np.testing.assert_allclose(wgs["cov_en_km2"], np.cov(np.stack([e, n]), ddof=1), rtol=1e-9)
