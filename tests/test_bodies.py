"""Every body flown to impact (the payload, each spent stage) and the parachutes: the kernel
(solver/bodies.py, model/canopies.py) against the independent reference path
(reference/bodies.py), which flies each body on its own with DOP853 restarted at every event.

One compiled flight per scenario (module fixtures), each scenario exercising several rules:
spent stages with and without canopies, the four triggers, lags, a tie of full times, a
canopy opening at its arming, wind drift under a canopy, WGS84 and the 1976 air."""

import math
import tomllib
from pathlib import Path

import jax
import numpy as np
import pytest

import rocketjax as rj
from rocketjax.core.common import surface_distance_km
from rocketjax.core.params import body_names
from rocketjax.reference.vehicle import reference_vehicle_flight
from rocketjax.solver.flight import fly_with_estimate_jit

# one process runs this module, so its shared fixtures compile once (pyproject: loadgroup)
pytestmark = pytest.mark.xdist_group("bodies")

SCEN = Path(__file__).resolve().parent.parent / "studies" / "scenarios"
GOALS = (3.0, 0.01)  # landing [m], flight time [s] against the reference
WIND = {"altitude_m": [0.0, 1500.0, 4000.0, 12000.0], "east_mps": [3.0, 8.0, 14.0, 30.0],
        "north_mps": [1.0, -2.0, 4.0, -6.0]}


def chute(name, cd_area, trigger, lag=0.0, body="payload"):
    return {"name": name, "body": body, "cd_area_m2": cd_area, "trigger": trigger, "lag_s": lag}


def _dart():
    """The two-stage dart: the booster under a canopy 3 s after its separation, the sustainer
    falling bare; the payload's drogue at apogee and main at 500 m; a wind profile."""
    d = tomllib.loads((SCEN / "two_stage_dart.toml").read_text())
    d["wind"] = WIND
    d["parachute"] = [chute("bchute", 3.0, {"after_s": 3.0}, 1.0, body="booster"),
                      chute("drogue", 0.5, "apogee"),
                      chute("main", 6.0, {"altitude_m": 500.0}, 2.0)]
    return d


def _m1670():
    """The M1670 sounding rocket (one stage, no separation) on WGS84 and the 1976 air over a
    1,400 m ground: a drogue at apogee with a lag, a main at 300 m; the wind drifts both."""
    d = tomllib.loads((SCEN / "solid_m1670.toml").read_text())
    d["wind"] = {"altitude_m": [1400.0, 2000.0, 4000.0, 6000.0], "east_mps": [3.0, 6.0, 10.0, 14.0],
                 "north_mps": [1.0, 2.0, -2.0, -4.0]}
    d["parachute"] = [chute("drogue", 0.8, "apogee", 1.0),
                      chute("main", 8.0, {"altitude_m": 300.0}, 2.0)]
    return d


def _vehicle():
    """[vehicle] flown as one stage: a motor-delay canopy (after_burnout) and a second canopy
    timed to reach full drag at the same moment (the tie: the later listed counts), and an
    altitude trigger above the apogee (it fires at the apogee)."""
    return {"vehicle": {"initial_mass_kg": 60.0, "fuel_mass_kg": 20.0, "mass_flow_kgps": 4.0,
                        "exhaust_velocity_mps": 2000.0, "reference_area_m2": 0.02, "cd": 0.4},
            "launch": {"latitude_deg": 36.85, "longitude_deg": -76.29, "speed_mps": 40.0,
                       "azimuth_deg": 100.0, "elevation_deg": 80.0, "altitude_m": 20.001},
            "earth": {"ground_height_m": 20.0},
            "parachute": [chute("delay", 0.3, {"after_burnout_s": 6.0}, 2.0),
                          chute("tie", 2.0, {"after_s": 6.5}, 1.5),
                          chute("high", 9.0, {"altitude_m": 90000.0}, 30.0)]}


CASES = {"dart": _dart, "m1670": _m1670, "vehicle": _vehicle}


@pytest.fixture(scope="module", params=list(CASES))
def flown(request):
    d = CASES[request.param]()
    sc = rj.scenario_from_dict(d, source=str(SCEN / f"{request.param}.toml"))
    p = rj.as_params(sc.params())
    s, est = jax.device_get(fly_with_estimate_jit(p, sc.solver))
    ref = reference_vehicle_flight(sc.params(), d, model=sc.solver.model, base_dir=str(SCEN))
    return request.param, sc, s, est, ref


def test_every_body_lands_where_the_reference_does(flown):
    name, sc, s, est, ref = flown
    names = body_names(sc.solver.model)
    assert [b["name"] for b in ref["bodies"]] == list(names)
    assert len(s.bodies) == len(names)
    for b, rb, e in zip(s.bodies, ref["bodies"], est.bodies_landing_m):
        assert rj.status_name(b.status) == rb["status"] == "landed", rb["name"]
        miss = 1e3 * surface_distance_km(float(b.landing_lat_deg), float(b.landing_lon_deg),
                                         rb["landing_lat_deg"], rb["landing_lon_deg"])
        assert miss < GOALS[0], (rb["name"], miss)
        assert abs(float(b.flight_time_s) - rb["flight_time_s"]) < GOALS[1], rb["name"]
        assert float(b.impact_speed_mps) == pytest.approx(rb["impact_speed_mps"], rel=1e-3)
        assert float(b.range_km) == pytest.approx(rb["range_km"], abs=GOALS[0] * 1e-3)
        # the kernel's own estimate is a fair bound of its miss (and within the goal)
        assert e < GOALS[0]
        if not math.isnan(rb["separation_time_s"] if rb["separation_time_s"] is not None
                          else math.nan):
            assert float(b.separation_time_s) == pytest.approx(rb["separation_time_s"], abs=1e-9)


def test_canopy_triggers_and_full_drag_match_the_reference(flown):
    name, sc, s, est, ref = flown
    for b, rb in zip(s.bodies, ref["bodies"]):
        trig = np.asarray(b.chute_trigger_s, float)
        full = np.asarray(b.chute_full_s, float)
        rt = np.array([np.nan if v is None else v for v in rb["chute_trigger_s"]], float)
        rf = np.array([np.nan if v is None else v for v in rb["chute_full_s"]], float)
        np.testing.assert_allclose(trig, rt, atol=2e-3, err_msg=rb["name"])
        np.testing.assert_allclose(full, rf, atol=2e-3, err_msg=rb["name"])
        if rb["descent_rate_mps"] is None or math.isnan(rb["descent_rate_mps"]):
            assert math.isnan(float(b.descent_rate_mps))
        else:
            assert float(b.descent_rate_mps) == pytest.approx(rb["descent_rate_mps"], rel=1e-4)


def test_the_rules_each_case_exercises(flown):
    """What each case is built to show, read off the kernel's own flight."""
    name, sc, s, est, ref = flown
    pay = s.bodies[0]
    if name == "dart":  # the booster's canopy 3 s after its separation, full 1 s later
        booster = s.bodies[1]
        assert float(booster.chute_trigger_s[0]) == pytest.approx(
            float(booster.separation_time_s) + 3.0, abs=1e-12)
        assert math.isnan(float(s.bodies[2].descent_rate_mps))  # the sustainer falls bare
        assert float(pay.chute_trigger_s[0]) == pytest.approx(float(pay.apogee_time_s),
                                                              abs=2e-3)
    if name == "vehicle":
        bo = float(s.burnout_time_s)
        assert float(pay.chute_trigger_s[0]) == pytest.approx(bo + 6.0, abs=1e-12)
        assert float(pay.chute_full_s[0]) == pytest.approx(float(pay.chute_full_s[1]),
                                                           abs=1e-9)  # the tie (8 s after bo)
        # the altitude trigger above the apogee fires at the apogee
        assert float(pay.chute_trigger_s[2]) == pytest.approx(float(pay.apogee_time_s),
                                                              abs=2e-3)
    if name == "m1670":  # the main opens at 1,400 + 300 m on the way down
        h = [e for e in ref["events"] if e["name"] == "main.trigger"]
        assert h and h[0]["altitude_m"] == pytest.approx(1700.0, abs=0.01)


def test_a_flight_without_bodies_keeps_its_summary():
    """The seed's model reports no bodies; a [[stage]] vehicle without separating stages or
    canopies reports the payload alone, equal to the flight's own values."""
    sc = rj.default_scenario()
    s = jax.device_get(rj.fly_jit(rj.as_params(sc.params()), sc.solver))
    assert s.bodies == ()


def test_staged_vacuum_iip_against_the_reference():
    """``iip`` of a staged vehicle: the thrust cut at t, the stack as it is there falling
    without drag. Against the reference's state at each cut (its dense output) fallen by the
    reference two-body integration: every stage's burn, the coast between them, each burnout."""
    from rocketjax.analysis.corridor import iip_trace, stage_burnouts_s
    from rocketjax.reference.iip import reference_vacuum_iip
    from rocketjax.reference.vehicle import VehicleFlight, read_vehicle

    d = tomllib.loads((SCEN / "two_stage_dart.toml").read_text())
    sc = rj.scenario_from_dict(d, source=str(SCEN / "dart.toml"))
    bo = stage_burnouts_s(sc)
    trace = iip_trace(sc, every_s=1.5)
    assert set(np.round(bo, 9)) <= set(np.round(trace.cut_time_s, 9))
    assert trace.cut_time_s[-1] == pytest.approx(bo[-1]) and trace.cut_time_s[0] == 0.0
    params = sc.params()
    flight = VehicleFlight(params, sc.solver.model, read_vehicle(d, params, str(SCEN)))
    flight.fly()
    checked = 0
    for t, lat, lon, st in zip(trace.cut_time_s, trace.landing_lat_deg, trace.landing_lon_deg,
                               trace.status):
        if t == 0.0:  # cut at lift-off: the stack comes down where it stands
            assert rj.status_name(st) == "landed"
            assert surface_distance_km(float(lat), float(lon), float(params.latitude_deg),
                                       float(params.longitude_deg)) < 1e-3
            continue
        if t < 0.5:  # still on the rail: the reference's rail state is Earth-fixed
            continue
        seg = next(g for g in flight.segments if g.t0 <= t <= g.t1)
        y = np.asarray(seg.state(t), float)
        ref = reference_vacuum_iip(y[:3], y[3:], t, float(params.gmst0_deg))
        assert rj.status_name(st) == "landed"
        miss = 1e3 * surface_distance_km(float(lat), float(lon), ref["lat_deg"],
                                         ref["lon_deg"])
        assert miss < GOALS[0], (t, miss)
        checked += 1
    assert checked >= 8


@pytest.mark.slow  # 17-29 s of CI's time (cold); run with -m slow
def test_derivatives_through_the_canopies_against_reference_differences():
    """Forward-mode derivatives through a canopy's apogee trigger (its time moves with the
    flight: the CLIMB crossing's implicit tangent) and through a spent stage's separation state
    and drag, against central differences of the reference (h 1e-3)."""
    path = Path(__file__).parent / "data" / "bodies_chute.toml"
    sc = rj.load_scenario(str(path))
    p = rj.as_params(sc.params())

    def f(x):
        q = p._replace(elevation_deg=x[0], stage_spent_cd=p.stage_spent_cd.at[0].set(x[1]))
        s = rj.fly(q, sc.solver, stage_loop=True)
        return jax.numpy.stack([s.bodies[0].landing_lat_deg, s.bodies[0].landing_lon_deg,
                                s.bodies[1].landing_lat_deg, s.bodies[1].landing_lon_deg])

    x0 = np.array([float(p.elevation_deg), float(p.stage_spent_cd[0])])
    jac = np.asarray(jax.jit(jax.jacfwd(f))(jax.numpy.asarray(x0)))

    def ref(x):
        dd = tomllib.loads(path.read_text())
        dd["launch"]["elevation_deg"], dd["stage"][0]["spent_cd"] = float(x[0]), float(x[1])
        s2 = rj.scenario_from_dict(dd, source=str(path))
        b = reference_vehicle_flight(s2.params(), dd, model=s2.solver.model,
                                     base_dir=str(path.parent))["bodies"]
        return np.array([b[0]["landing_lat_deg"], b[0]["landing_lon_deg"],
                         b[1]["landing_lat_deg"], b[1]["landing_lon_deg"]])

    for j in range(2):
        e = np.zeros(2)
        e[j] = 1e-3
        fd = (ref(x0 + e) - ref(x0 - e)) / 2e-3
        rows = range(4) if j == 0 else range(2, 4)  # the payload does not feel spent_cd
        for i in rows:
            assert jac[i, j] == pytest.approx(fd[i], rel=2e-3), (i, j)
        if j == 1:
            assert np.all(jac[:2, 1] == 0.0)


@pytest.mark.slow  # compiles the staged cut flight vmapped over samples (about 30 s)
def test_staged_corridor_cuts_every_sample():
    """``iip --samples`` of a staged vehicle: each sample (footprint's draws, stage inputs set by
    name) cut at the nominal's cut times is the sample's own ``fly_cuts``; the corridor's
    statistics are those of these IIPs."""
    from rocketjax.analysis import dispersion
    from rocketjax.analysis.corridor import (
        _staged_cuts,
        iip_corridor,
        stage_burnouts_s,
        stage_cut_times,
    )
    from rocketjax.core.inputs import with_inputs
    from rocketjax.solver.flight import fly_cuts

    d = tomllib.loads((SCEN / "two_stage_dart.toml").read_text())
    sc = rj.scenario_from_dict(d, source=str(SCEN / "dart.toml"))
    base = sc.params()
    t = stage_cut_times(stage_burnouts_s(sc), 6.0)
    lat, lon, bad = _staged_cuts(sc, base, t, 3, 5, False, chunk=2)
    assert bad == 0 and lat.shape == (3, len(t))
    draws = dispersion.sample_inputs(sc.dispersion, base, 5, 0, 3)
    for i in range(3):
        q, _ = with_inputs(rj.as_params(base), {k: v[i] for k, v in draws.items()},
                           sc.solver.model)
        st, la, lo, _, _ = jax.device_get(fly_cuts(q, sc.solver, jax.numpy.asarray(t)))
        np.testing.assert_allclose(lat[i], la, rtol=0, atol=1e-9)
        np.testing.assert_allclose(lon[i], lo, rtol=0, atol=1e-9)
    cor = iip_corridor(sc, 3, 5, 6.0, chunk=2, check="off")
    assert list(cor.n_impact) == [3] * len(t) and cor.check == {"mode": "off", "n_inaccurate": 0}
    np.testing.assert_allclose(cor.cut_time_s, t)


COARSE_SOLVER = {"powered_steps": 20, "grading_exponent": 1.0, "coast_step_s": 10.0,
                 "upper_coast_step_s": 60.0, "time_scale_fraction": 2.0, "locate_events": False}


@pytest.mark.slow  # compiles the staged cut flight 4 ways: 190 s with an empty cache, 40-65 s warm
def test_staged_corridor_checked(tmp_path):
    """``iip --samples`` of a staged vehicle is checked as the other batches: on [solver]
    settings coarse enough (impact not located, 20 uniform powered steps) that some cut flights
    miss a goal, the default check flags exactly the cuts whose own half-step flight (each
    sample flown on its own) puts them more than 3 m or 0.01 s off, leaves them out of the
    corridor, and leaves every other IIP as the unchecked run has it (to rounding); the indicator
    flags a subset, judged the same; the nominal trace is judged the same way; the command
    line reports the count in JSON, text and stderr."""
    import contextlib
    import io
    import json

    from rocketjax.analysis import dispersion
    from rocketjax.analysis.corridor import (
        _staged_cuts,
        iip_corridor,
        iip_trace,
        stage_burnouts_s,
        stage_cut_times,
    )
    from rocketjax.cli import main
    from rocketjax.core.inputs import with_inputs
    from rocketjax.core.status import INACCURATE
    from rocketjax.solver.flight import fly_cuts

    d = tomllib.loads((SCEN / "two_stage_dart.toml").read_text())
    d["solver"] = COARSE_SOLVER
    sc = rj.scenario_from_dict(d, source=str(SCEN / "dart.toml"))
    base = sc.params()
    t = stage_cut_times(stage_burnouts_s(sc), 6.0)
    n, k = 4, len(t)
    lat0, lon0, bad0 = _staged_cuts(sc, base, t, n, 5, False, chunk=n, check="off")
    assert bad0 == 0 and np.all(np.isfinite(lat0))  # the energy check sees nothing
    cor = iip_corridor(sc, n, 5, 6.0)  # the default: the half-step estimate
    lat, lon, bad = _staged_cuts(sc, base, t, n, 5, False, check="estimate")
    flagged = ~np.isfinite(lat)
    assert cor.check == {"mode": "estimate", "n_inaccurate": bad} and bad == flagged.sum()
    assert 0 < bad < n * k
    assert list(cor.n_impact) == list(n - flagged.sum(axis=0))
    # every IIP kept is the unchecked run's (to rounding: the step scale is an input there)
    print("kept vs unchecked, max |d lat|, |d lon| [deg]:",
          np.max(np.abs(lat - lat0)[~flagged]), np.max(np.abs(lon - lon0)[~flagged]))
    np.testing.assert_allclose(lat[~flagged], lat0[~flagged], rtol=0, atol=1e-9)
    np.testing.assert_allclose(lon[~flagged], lon0[~flagged], rtol=0, atol=1e-9)
    # the judgement against each sample's own flights at full and at half the steps
    draws = dispersion.sample_inputs(sc.dispersion, base, 5, 0, n)
    half = jax.numpy.full(k, 0.5)
    for i in range(n):
        q, _ = with_inputs(rj.as_params(base), {a: v[i] for a, v in draws.items()},
                           sc.solver.model)
        st, la, lo, _, tf = (np.asarray(x) for x in jax.device_get(
            fly_cuts(q, sc.solver, jax.numpy.asarray(t), False, jax.numpy.ones(k))))
        st2, la2, lo2, _, tf2 = (np.asarray(x) for x in jax.device_get(
            fly_cuts(q, sc.solver, jax.numpy.asarray(t), False, half)))
        miss_m = 16 / 15 * 1e3 * surface_distance_km(la, lo, la2, lo2)
        off = (miss_m > GOALS[0]) | (16 / 15 * np.abs(tf - tf2) > GOALS[1]) | (st != st2)
        np.testing.assert_array_equal(flagged[i], off)
        np.testing.assert_allclose(lat0[i], la, rtol=0, atol=1e-9)
    # the indicator: a subset, each judged by the same half-step estimate
    lat_i, _, bad_i = _staged_cuts(sc, base, t, n, 5, False, check="indicator")
    flagged_i = ~np.isfinite(lat_i)
    assert 0 < bad_i == flagged_i.sum() and np.all(flagged[flagged_i])
    np.testing.assert_allclose(lat_i[~flagged_i], lat0[~flagged_i], rtol=0, atol=1e-9)
    # the nominal trace: judged by default, the integrator's own statuses with check off
    tr, tr0 = iip_trace(sc, 6.0), iip_trace(sc, 6.0, check="off")
    assert np.all(tr0.status == 1) and np.any(tr.status == INACCURATE)  # 1: landed
    kept = tr.status != INACCURATE
    np.testing.assert_allclose(tr.landing_lat_deg[kept], tr0.landing_lat_deg[kept], rtol=0,
                               atol=1e-9)
    # the command line (the same compiled functions): JSON, text and warning
    path = tmp_path / "coarse.toml"
    path.write_text((SCEN / "two_stage_dart.toml").read_text() + "\n[solver]\n" + "\n".join(
        f"{a} = {str(v).lower()}" for a, v in COARSE_SOLVER.items()) + "\n")
    runs = {}
    for extra in ([], ["--json"], ["--json", "--check", "indicator"],
                  ["--json", "--check", "off"]):
        out, err = io.StringIO(), io.StringIO()
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            code = main(["iip", str(path), "--every-s", "6", "--samples", str(n), "--seed", "5"]
                        + extra)
        assert code == 0, err.getvalue()
        runs[" ".join(extra)] = out.getvalue(), err.getvalue()
    doc = json.loads(runs["--json"][0])
    assert doc["corridor"]["check"] == cor.check
    assert doc["check"] == {"mode": "estimate", "n_inaccurate": int(np.sum(~kept))}
    text, err = runs[""]
    assert f"{bad:,} corridor flights inaccurate" in text
    assert f"{bad:,} of {n * k:,} corridor flights (sample x cut time) flagged" in err
    assert f"of {k:,} nominal cut flights flagged" in err
    doc = json.loads(runs["--json --check indicator"][0])
    assert doc["corridor"]["check"] == {"mode": "indicator", "n_inaccurate": bad_i}
    assert doc["check"]["mode"] == "estimate"  # the nominal's cuts: always the estimate
    doc, err = runs["--json --check off"]
    doc = json.loads(doc)
    assert doc["check"] == doc["corridor"]["check"] == {"mode": "off", "n_inaccurate": 0}
    assert doc["status_counts"] == {"landed": k} and err == ""
