"""Launch-angle targeting (rocketjax.targeting) on the seed case, with the default SolverConfig.

Every solution is re-flown through the independent reference path (DOP853 at rtol 1e-13) and must
land within 5 m of its target. Each target is solved once per module (fixtures); the flight
kernel with its 2x2 Jacobian compiles once for the whole file, the batched solver once.
"""

import contextlib
import io
import json
import math

import numpy as np
import pytest

import rocketjax as rj
from rocketjax import cli
from rocketjax.analysis import targeting
from rocketjax.core.constants import R_EARTH_M
from rocketjax.reference.flight import reference_flight
from rocketjax.solver import dispatch

SCEN = rj.default_scenario()
BASE = SCEN.params()  # azimuth 90, elevation 60
CFG = SCEN.solver


def gc_m(lat0, lon0, lat1, lon1):
    lat0, lon0, lat1, lon1 = map(math.radians, (lat0, lon0, lat1, lon1))
    a = (math.sin((lat1 - lat0) / 2) ** 2
         + math.cos(lat0) * math.cos(lat1) * math.sin((lon1 - lon0) / 2) ** 2)
    return 2 * R_EARTH_M * math.asin(math.sqrt(a))


def destination(lat, lon, bearing_deg, dist_km):
    la, lo, b = map(math.radians, (lat, lon, bearing_deg))
    c = dist_km * 1e3 / R_EARTH_M
    la2 = math.asin(math.sin(la) * math.cos(c) + math.cos(la) * math.sin(c) * math.cos(b))
    lo2 = lo + math.atan2(math.sin(b) * math.sin(c) * math.cos(la),
                          math.cos(c) - math.sin(la) * math.sin(la2))
    return math.degrees(la2), (math.degrees(lo2) + 180.0) % 360.0 - 180.0


def bearing_deg(lat0, lon0, lat1, lon1):
    la0, lo0, la1, lo1 = map(math.radians, (lat0, lon0, lat1, lon1))
    y = math.sin(lo1 - lo0) * math.cos(la1)
    x = math.cos(la0) * math.sin(la1) - math.sin(la0) * math.cos(la1) * math.cos(lo1 - lo0)
    return math.degrees(math.atan2(y, x))


def landing_of(**kw):
    s = rj.fly_jit(rj.as_params(BASE._replace(**kw)), CFG)
    return float(s.landing_lat_deg), float(s.landing_lon_deg)


@pytest.fixture(scope="module")
def targets():
    nominal = landing_of()
    back = bearing_deg(*nominal, BASE.latitude_deg, BASE.longitude_deg)
    return {
        # A degree of elevation and two of azimuth away: 3,970 km from the nominal landing.
        "el59_az92": landing_of(elevation_deg=59.0, azimuth_deg=92.0),
        # 1000 km short of the nominal landing, along the ground track back toward the site.
        "1000km_short": destination(*nominal, back, 1000.0),
        # 1500 km south of the nominal landing (12 deg of azimuth).
        "1500km_south": destination(*nominal, 180.0, 1500.0),
    }


@pytest.fixture(scope="module")
def solved(targets):
    return {name: targeting.solve_target(BASE, CFG, *tg) for name, tg in targets.items()}


def check_with_reference(res, lat, lon, tol_m=5.0):
    ref = reference_flight(BASE._replace(azimuth_deg=res.azimuth_deg,
                                         elevation_deg=res.elevation_deg))
    assert ref["status"] == "landed"
    miss = gc_m(ref["landing_lat_deg"], ref["landing_lon_deg"], lat, lon)
    assert miss < tol_m, miss
    return miss


@pytest.mark.parametrize("name", ["el59_az92", "1000km_short", "1500km_south"])
def test_solves_target_below_one_metre(name, targets, solved):
    res = solved[name]
    assert res.status == "converged", res
    assert res.iterations <= 10
    assert res.miss_m < 1.0
    assert len(res.history) == res.iterations + 1 and res.history[-1] == res.miss_m
    assert res.history[0] > 1e5  # each starts hundreds of km or more away
    assert 0.0 <= res.azimuth_deg < 360.0 and 0.0 < res.elevation_deg <= 90.0
    assert res.branch == "depressed"  # from the scenario's 60 deg, below the 64.17 deg maximum
    assert res.flight_status == "landed" and res.landing_error_estimate_m < 3.0
    # rocketjax's own landing point is the one reported, and it is on the target
    assert gc_m(res.landing_lat_deg, res.landing_lon_deg, *targets[name]) < 1.0
    check_with_reference(res, *targets[name])


def test_recovers_the_angles_that_made_the_target(solved):
    res = solved["el59_az92"]
    # A degree of elevation below the start: the seed case's 5570 km/deg sensitivity.
    assert abs(res.elevation_deg - 59.0) < 1e-5
    assert abs(res.azimuth_deg - 92.0) < 1e-4


def test_lofted_branch_finds_the_other_solution(targets, solved):
    tg = targets["el59_az92"]
    lofted = targeting.solve_target(BASE, CFG, *tg, branch="lofted")
    assert lofted.status == "converged" and lofted.miss_m < 1.0 and lofted.iterations <= 10
    assert lofted.branch == "lofted"
    el_max = lofted.max_range_elevation_deg
    assert 64.0 < el_max < 64.4  # maximum range along azimuth 90 (18,900 km)
    assert lofted.elevation_deg > el_max > solved["el59_az92"].elevation_deg
    check_with_reference(lofted, *tg)


@pytest.fixture(scope="module")
def range_solutions():
    r = 4835.469  # 1000 km short of the nominal 5835.469 km
    return r, {b: targeting.solve_range(BASE, CFG, r, branch=b) for b in (None, "lofted")}


def test_range_target_and_both_branches(range_solutions):
    r, sols = range_solutions
    dep, lof = sols[None], sols["lofted"]
    for res in (dep, lof):
        assert res.status == "converged" and res.iterations <= 10
        assert res.miss_m < 1.0
        assert res.azimuth_deg == 90.0
        ref = reference_flight(BASE._replace(elevation_deg=res.elevation_deg))
        assert abs(ref["range_km"] - r) * 1e3 < 5.0
    assert dep.branch == "depressed" and 59.5 < dep.elevation_deg < 60.0
    assert lof.branch == "lofted" and lof.elevation_deg > 80.0
    dep2 = targeting.solve_range(BASE, CFG, r, branch="depressed")
    assert abs(dep2.elevation_deg - dep.elevation_deg) < 1e-6


def _cli(argv):
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = cli.main(argv)
    return code, out.getvalue(), err.getvalue()


def test_cli_target_json(targets):
    lat, lon = targets["1000km_short"]
    code, out, err = _cli(["target", "--lat", repr(lat), "--lon", repr(lon), "--json"])
    assert code == 0, err
    doc = json.loads(out)
    for key in ("status", "azimuth_deg", "elevation_deg", "landing_lat_deg", "landing_lon_deg",
                "miss_m", "iterations", "branch", "history"):
        assert key in doc
    assert doc["status"] == "converged" and doc["miss_m"] < 1.0
    assert len(doc["history"]) == doc["iterations"] + 1


def test_cli_text_shows_iterations(targets):
    code, out, err = _cli(["target", "--range-km", "4835.469"])
    assert code == 0, err
    assert "iteration  1:" in out and "converged" in out and "depressed" in out


@pytest.mark.parametrize("argv", [
    ["target", "--lat", "-41.0605", "--lon", "-150.9882", "--json"],  # the launch site's antipode
    ["target", "--range-km", "19500", "--json"],  # beyond the maximum range along azimuth 90
])
def test_unreachable_exits_3_with_closest_point(argv):
    code, out, err = _cli(argv)
    assert code == cli.EXIT_UNREACHABLE == 3
    assert "Traceback" not in err and err == ""
    doc = json.loads(out)
    assert doc["status"] == "unreachable"
    assert "beyond the maximum range" in doc["reason"]
    assert doc["flight_status"] == "landed"
    assert math.isfinite(doc["landing_lat_deg"]) and math.isfinite(doc["landing_lon_deg"])
    assert doc["miss_m"] > 1e5
    if "--range-km" in argv:
        # the closest is the maximum range along the azimuth: 18,900 km
        assert 18800 < doc["range_km"] < 19000
        assert abs(doc["elevation_deg"] - doc["max_range_elevation_deg"]) < 1e-6


@pytest.mark.parametrize("argv", [
    ["target", "--lat", "10"],
    ["target", "--lon", "10"],
    ["target", "--lat", "10", "--lon", "20", "--range-km", "100"],
    ["target", "--lat", "95", "--lon", "20"],
    ["target", "--range-km", "-5"],
    ["target", "--range-km", "30000"],  # beyond half the circumference: refused up front
])
def test_bad_arguments_exit_2(argv):
    code, out, err = _cli(argv)
    assert code == 2
    assert out == "" and err.count("\n") == 1 and "Traceback" not in err


def test_batched_matches_single(targets, solved):
    names = list(targets)
    lats, lons = np.array([targets[n] for n in names]).T
    batch = targeting.solve_targets(BASE, CFG, lats, lons)
    for k, name in enumerate(names):
        single = solved[name]
        assert batch.status[k] == single.status == "converged"
        assert batch.iterations[k] == single.iterations
        assert abs(batch.azimuth_deg[k] - single.azimuth_deg) < 1e-9
        assert abs(batch.elevation_deg[k] - single.elevation_deg) < 1e-9
        assert batch.miss_m[k] < 1.0
        assert batch.branch[k] == single.branch
        np.testing.assert_allclose(batch.history[k, :single.iterations + 1], single.history,
                                   rtol=1e-6, atol=1e-3)


def test_batched_in_blocks(targets, solved, monkeypatch):
    """Blocks of 2 (the last one padded) give each target its own solution; no targets, none."""
    monkeypatch.setattr(dispatch, "LANES_PER_DEVICE", 2)
    names = list(targets)
    assert len(names) % 2 == 1  # so that the last block is padded
    lats, lons = np.array([targets[n] for n in names]).T
    batch = targeting.solve_targets(BASE, CFG, lats, lons)
    assert batch.history.shape == (len(names), 11)
    for k, name in enumerate(names):
        single = solved[name]
        assert batch.status[k] == "converged" and batch.iterations[k] == single.iterations
        assert abs(batch.azimuth_deg[k] - single.azimuth_deg) < 1e-9
        assert abs(batch.elevation_deg[k] - single.elevation_deg) < 1e-9
        assert batch.branch[k] == single.branch
    empty = targeting.solve_targets(BASE, CFG, [], [])
    assert empty.azimuth_deg.shape == (0,) and empty.history.shape == (0, 11)


# ---------------------------------------------------------------------------------------------
# Outcomes: a solution coasts down onto the target; unreachable only when no coasting landing
# exists on either branch (with the reason); running out of iterations is not_converged
# ---------------------------------------------------------------------------------------------


@pytest.mark.parametrize("argv,why", [
    # every flight that comes down within ~92 km along azimuth 90 hits the ground under thrust
    (["target", "--range-km", "20", "--json"], "only powered impacts"),
    (["target", "--range-km", "1", "--json"], "only powered impacts"),
    (["target", "--lat", "41.0605", "--lon", "29.0118", "--json"], "only powered impacts"),
])
def test_powered_impacts_are_no_solution(argv, why):
    code, out, err = _cli(argv)
    doc = json.loads(out)
    assert code == 3 and doc["status"] == "unreachable", doc["reason"]
    assert why in doc["reason"] and "shortest coasting landing" in doc["reason"]
    assert doc["flight_status"] in rj.STATUS_NAMES.values()
    assert doc["range_km"] > 85.0  # the closest is a coasting landing, not the powered impact
    lo, hi = min(r[0] for r in doc["coasting_ranges_km"]), max(r[1] for r in
                                                               doc["coasting_ranges_km"])
    assert 85.0 < lo < 100.0 and 18800.0 < hi < 19000.0


def test_iteration_limit_is_not_converged():
    code, out, err = _cli(["target", "--lat", "25", "--lon", "80", "--max-iter", "1", "--json"])
    doc = json.loads(out)
    assert code == cli.EXIT_NOT_CONVERGED == 4
    assert doc["status"] == "not_converged" and "iteration limit" in doc["reason"]
    assert doc["flight_status"] == "landed" and doc["iterations"] == len(doc["trials"])
    # --max-iter counts every trial flight of the run (the reachability survey aside)
    assert doc["iterations"] == 1 and doc["evaluations"] > 1
    text = _cli(["target", "--lat", "25", "--lon", "80", "--max-iter", "1"])[1]
    assert "after 1 iteration (one trial flight each;" in text
    # with more iterations the same target converges
    code, out, _ = _cli(["target", "--lat", "25", "--lon", "80", "--json"])
    assert code == 0 and json.loads(out)["status"] == "converged"


def test_lofted_branch_is_kept_and_its_start_reported():
    code, out, err = _cli(["target", "--range-km", "1", "--branch", "lofted"])
    assert code == 3, err
    start = next(line for line in out.splitlines() if line.strip().startswith("start:"))
    el_start = float(start.split("elevation")[1].split()[0])
    assert el_start == pytest.approx(68.34, abs=0.05)  # mirrored about the 64.17 deg maximum
    assert "lofted branch" in start
    # the miss printed is that of the flight from the start printed
    s0 = rj.fly_jit(rj.as_params(BASE._replace(elevation_deg=el_start)), CFG)
    miss_km = float(start.split("miss")[1].split()[0])
    assert miss_km == pytest.approx(float(s0.range_km) - 1.0, abs=0.01)
    code, out, err = _cli(["target", "--range-km", "1", "--branch", "lofted", "--json"])
    doc = json.loads(out)
    assert doc["branch"] == "lofted" and doc["elevation_deg"] > doc["max_range_elevation_deg"]
    assert doc["start_elevation_deg"] == pytest.approx(el_start, abs=1e-6)
    assert doc["history"][0] == pytest.approx(miss_km * 1e3, abs=10.0)
    assert "on the lofted branch" in doc["reason"]


def test_target_out_says_what_it_wrote(tmp_path):
    code, out, _ = _cli(["target", "--range-km", "4835.469", "--out", str(tmp_path)])
    assert code == 0 and f"Wrote {tmp_path / 'target.json'}" in out
    assert json.loads((tmp_path / "target.json").read_text())["status"] == "converged"


def test_answer_flight_not_to_be_trusted_exits_6(tmp_path):
    """A miss within --tol-m whose flight misses the integrator's accuracy goals is not an
    answer: exit status 6 (it wins over 0), the JSON says not_converged and why."""
    from rocketjax.cli.target import _exit_code

    assert _exit_code("not_converged", "inaccurate", hit=True) == cli.EXIT_UNTRUSTED == 6
    assert _exit_code("not_converged", "inaccurate", hit=False) == 4  # the limit came first
    assert _exit_code("converged", "landed", hit=True) == 0
    assert _exit_code("unreachable", "nonfinite", hit=False) == 3
    coarse = tmp_path / "coarse.toml"
    coarse.write_text("[solver]\npowered_steps = 20\ntime_scale_fraction = 2.0\n")
    code, out, err = _cli(["target", str(coarse), "--lat", "21.6", "--lon", "87.3", "--json"])
    doc = json.loads(out)
    assert code == 6, err
    assert doc["status"] == "not_converged" and doc["flight_status"] == "inaccurate"
    assert doc["miss_m"] < 1.0 and "inaccurate" in doc["reason"]
    assert "exit status 6" in err and len(err.strip().splitlines()) == 1
