"""Every flight of a batch checked (rocketjax.solver.checks): the judgement and the screen on
host outputs, the runner's three modes against the error estimate of each flight, fly_batch's
check, and robust aiming's fixed set of usable samples."""

import jax
import numpy as np
import pytest

import rocketjax as rj
from rocketjax.analysis.runner import RunStats, run_batches
from rocketjax.core.constants import R_EARTH_M
from rocketjax.core.status import IMPACT_POWERED, INACCURATE, LANDED, NO_IMPACT, ORBIT
from rocketjax.solver import checks
from rocketjax.solver.flight import fly_with_estimate_jit

pytestmark = pytest.mark.xdist_group("checks")

# Coarse (20 powered grid points, the cap loosened twice): some flights miss the goals, and
# which ones depends on the launch angle.
COARSE = {"solver": {"powered_steps": 20, "coast_step_s": 4.0, "time_scale_fraction": 2.0}}
N = 24


def _outputs(status, lat, lon, ft=0.0, apo=100.0):
    n = len(status)
    return {"status": np.asarray(status, np.int32), "landing_lat_deg": np.asarray(lat, float),
            "landing_lon_deg": np.asarray(lon, float),
            "flight_time_s": np.full(n, ft, float), "apogee_km": np.full(n, apo, float)}


def test_judge_and_screen_on_host_outputs():
    deg_m = 180.0 / (np.pi * R_EARTH_M)  # a metre of latitude on the sphere, in degrees
    full = _outputs([LANDED, LANDED, IMPACT_POWERED, ORBIT, LANDED, NO_IMPACT],
                    [0.0] * 6, [0.0] * 6)
    # half steps: 1 m, 4 m, 4 m, 4 m away; one lands as impact_powered; flight time off 0.02 s
    half = _outputs([LANDED, LANDED, IMPACT_POWERED, ORBIT, IMPACT_POWERED, NO_IMPACT],
                    np.array([1.0, 4.0, 4.0, 4.0, 0.0, 0.0]) * deg_m, [0.0] * 6)
    half["flight_time_s"][5] = 0.02
    est, status = checks.judge(full, half)
    assert est["landing_m"][:3] == pytest.approx(np.array([1.0, 4.0, 4.0]) * 16 / 15, rel=1e-4)
    assert np.isnan(est["landing_m"][4])  # the statuses differ: no landing estimate
    assert status["payload"].tolist() == [LANDED, INACCURATE, INACCURATE, ORBIT, INACCURATE,
                                          INACCURATE]
    # the screen: a third of a goal; 1/15 of the distance at doubled steps
    coarse = _outputs([LANDED] * 3, np.array([14.0, 16.0, 0.0]) * deg_m, [0.0] * 3)
    coarse["apogee_km"][2] += 1e-3 * 15.0  # apogee indicator 1 m > 2/3 m
    full3 = _outputs([LANDED] * 3, [0.0] * 3, [0.0] * 3)
    ind, again = checks.screen(full3, coarse)
    assert ind["landing_m"][:2] == pytest.approx([14.0 / 15, 16.0 / 15], rel=1e-4)
    assert again.tolist() == [False, True, True]
    with pytest.raises(ValueError, match="check must be one of"):
        checks.run_check("fast")
    assert checks.run_check(None, default_on=False) == "off" and checks.run_check(True) == \
        "estimate"


@pytest.fixture(scope="module")
def coarse_runs():
    sc = rj.scenario_from_dict(COARSE)
    base = sc.params()
    el = np.linspace(30.0, 85.0, N)
    runs = {}
    for mode in checks.RUN_CHECKS:
        st = RunStats()
        chunks = list(run_batches(base, ("elevation_deg",), lambda s, c: {
            "elevation_deg": el[s:s + c]}, N, 10, sc.solver, progress=False, stats=st,
            check=mode))
        out = {k: np.concatenate([c.outputs[k] for c in chunks]) for k in chunks[0].outputs}
        runs[mode] = (out, st)
    own = [jax.device_get(fly_with_estimate_jit(rj.as_params(base._replace(elevation_deg=e)),
                                                sc.solver)) for e in el]
    return sc, el, runs, own


def test_estimate_mode_judges_each_flight_as_its_error_estimate(coarse_runs):
    _, _, runs, own = coarse_runs
    out, st = runs["estimate"]
    want = np.array([int(s.status) for s, _ in own])
    assert (out["status"] == want).all()
    assert 0 < (want == INACCURATE).sum() < N  # the coarse steps flag some, not all
    est = np.array([float(e.landing_m) for _, e in own])
    # (a flight in a block and alone differ in their last bits: the estimate, a difference of
    # two landings, to 1e-6 m)
    np.testing.assert_allclose(out["landing_error_indicator_m"], est, rtol=1e-5, atol=1e-6)
    # flagged flights have no landing point; the counts say how many were flagged
    assert np.isnan(out["landing_lat_deg"][want == INACCURATE]).all()
    assert st.check == "estimate" and st.n_flagged == (want == INACCURATE).sum()


def test_indicator_mode_judges_what_it_screens_like_the_estimate(coarse_runs):
    _, _, runs, _ = coarse_runs
    ind, st = runs["indicator"]
    est, _ = runs["estimate"]
    off, _ = runs["off"]
    again = np.isclose(ind["landing_error_indicator_m"], est["landing_error_indicator_m"],
                       rtol=1e-12, atol=0.0)
    assert st.n_rechecked == again.sum() > 0
    # the flights flown again at half the steps: the estimate's statuses; the others their own,
    # with an indicator below a third of the landing goal
    assert (ind["status"][again] == est["status"][again]).all()
    assert (ind["status"][~again] == off["status"][~again]).all()
    assert (ind["landing_error_indicator_m"][~again] <= 1.0).all()
    # on these flights the screen misses nothing the estimate flags
    assert (ind["status"] == est["status"]).all()


def test_off_mode_is_the_integrator_alone(coarse_runs):
    _, _, runs, _ = coarse_runs
    off, st = runs["off"]
    assert np.isnan(off["landing_error_indicator_m"]).all() and st.n_rechecked == 0
    assert (off["status"] == LANDED).sum() > (runs["estimate"][0]["status"] == LANDED).sum()


def test_fly_batch_checks_every_flight(coarse_runs):
    sc, el, runs, own = coarse_runs
    p = rj.as_params(sc.params())
    s = jax.device_get(rj.fly_batch(p, {"elevation_deg": el}, sc.solver))
    assert (np.asarray(s.status) == runs["estimate"][0]["status"]).all()
    s2, e2 = jax.device_get(rj.fly_batch(p, {"elevation_deg": el}, sc.solver,
                                         error_estimate=True))
    assert (np.asarray(s2.status) == np.asarray(s.status)).all()
    np.testing.assert_allclose(np.asarray(e2.landing_m),
                               [float(e.landing_m) for _, e in own], rtol=1e-5, atol=1e-6)
    raw = jax.device_get(rj.fly_batch(p, {"elevation_deg": el}, sc.solver, check="off"))
    assert (np.asarray(raw.status) == runs["off"][0]["status"]).all()
    with pytest.raises(ValueError, match="check must be one of"):
        rj.fly_batch(p, {"elevation_deg": el}, sc.solver, check="indicator")


@pytest.mark.slow  # 17-29 s of CI's time (cold); run with -m slow
def test_robust_aim_leaves_out_the_samples_flagged_at_the_start():
    from rocketjax.analysis.aiming import robust_aim

    sc = rj.scenario_from_dict({**COARSE, "dispersion": {"cd": 0.003}})
    r = robust_aim(sc, 25.0, 80.0, n_samples=8, max_iter=1)
    # every sample of this coarse solver misses the goals: none is usable
    assert r.n_flagged == 8 and r.n_landed == 0 and r.status == "unreachable"
