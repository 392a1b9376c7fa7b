"""The event interface: what the model declares, and the integrator locating any declared event
(a time, a height, a sign change of the height rate) through it."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import rocketjax as rj
from rocketjax.core.constants import R_EARTH_M
from rocketjax.core.status import LANDED, NO_IMPACT
from rocketjax.model import dynamics
from rocketjax.model.events import (
    CLIMB,
    HEIGHT,
    JUMP_ACCELERATION,
    JUMP_AIR_RATE,
    KINK,
    MACH,
    SMOOTH,
    TIME,
    Event,
)
from rocketjax.solver import events as locate
from rocketjax.solver import integrator
from rocketjax.solver.flight import initial_state

SOUNDING = {
    "vehicle": {"initial_mass_kg": 600.0, "fuel_mass_kg": 400.0, "mass_flow_kgps": 40.0,
                "exhaust_velocity_mps": 2200.0, "reference_area_m2": 0.07, "cd": 0.3},
    "launch": {"latitude_deg": 36.85, "longitude_deg": -76.29, "speed_mps": 45.0,
               "azimuth_deg": 100.0, "elevation_deg": 82.0},
}
WIND = {"altitude_m": [0.0, 3000.0, 9000.0], "east_mps": [2.0, 10.0, 25.0],
        "north_mps": [0.0, -3.0, 4.0]}
MACH_TABLE = {"mach": [0.0, 0.9, 1.2, 3.0], "cd": [0.3, 0.35, 0.5, 0.3]}


def _events_of(d):
    sc = rj.scenario_from_dict(d)
    ph = dynamics.physics_from_params(rj.as_params(sc.params()))
    return dynamics.FlightModel(ph, sc.solver.model).events


def test_each_model_piece_declares_its_events():
    names = [(e.name, e.on, e.jump, e.end is not None) for e in _events_of({})]
    assert names == [("atmosphere", HEIGHT, JUMP_ACCELERATION, False),
                     ("ground", HEIGHT, SMOOTH, True), ("burnout", TIME, JUMP_ACCELERATION, False)]
    veh = {k: v for k, v in SOUNDING["vehicle"].items() if k != "cd"}
    evs = _events_of(dict(SOUNDING, vehicle=veh, wind=WIND, aerodynamics=MACH_TABLE))
    assert [(e.name, e.on, e.jump) for e in evs] == [
        ("atmosphere", HEIGHT, JUMP_ACCELERATION), ("ground", HEIGHT, SMOOTH),
        ("wind", HEIGHT, JUMP_AIR_RATE), ("drag", MACH, KINK),
        ("burnout", TIME, JUMP_ACCELERATION)]
    wind = evs[2]
    piece = wind.piece_of(jnp.asarray(5000.0))
    assert [float(v) for v in wind.levels(piece)] == [3000.0, 9000.0]
    assert [float(v) for v in evs[3].levels(jnp.asarray(1.0))] == [0.9, 1.2]


def test_levels_merge_to_the_nearest_pair():
    lo, hi = locate.merge([(jnp.asarray(11000.0), jnp.asarray(25000.0)), (0.0, float("inf")),
                           (jnp.asarray(12000.0), jnp.asarray(13500.0))])
    assert (float(lo), float(hi)) == (12000.0, 13500.0)
    # fixed infinite levels merge without arithmetic
    assert locate.merge([(-float("inf"), float("inf")), (0.0, float("inf"))]) == (
        0.0, float("inf"))


def test_first_crossing_takes_the_earliest_and_ties_the_first():
    t, f = jnp.asarray(True), jnp.asarray(False)

    def pred(tau, down=t):
        return locate.Prediction(0.0, 1.0, down, f, jnp.asarray(tau))

    taken, tau = locate.first_crossing((pred(0.5), pred(0.2), pred(0.2)), t)
    assert [bool(x) for x in taken] == [False, True, False] and float(tau) == 0.2
    taken, tau = locate.first_crossing((pred(0.5), pred(0.2, down=f)), t)
    assert [bool(x) for x in taken] == [True, False] and float(tau) == 0.5
    taken, _ = locate.first_crossing((pred(0.5),), f)  # location off
    assert not bool(taken[0])


class _WithEvents(dynamics.FlightModel):
    """The seed's flight model with more events declared through the same interface."""

    def __init__(self, ph, model, extra):
        super().__init__(ph, model)
        self.events = self.events + tuple(extra(self))
        self.index = {e.name: i for i, e in enumerate(self.events)}


def _fly(d, extra, n_max=900):
    sc = rj.scenario_from_dict(d)
    p = rj.as_params(sc.params())
    cfg = sc.solver

    @jax.jit
    def go(p):
        ph = dynamics.physics_from_params(p)
        fm = _WithEvents(ph, cfg.model, extra)
        c, hist = integrator.run(initial_state(p, cfg.model), ph, cfg, history=True,
                                 n_max=n_max, fm=fm)
        t_end = integrator.finish(c, ph, cfg, fm=fm)[1]
        return c, t_end, hist[0], hist[1]

    c, t_end, t, y = jax.device_get(go(p))
    n = int(c.n_steps)
    h = np.linalg.norm(np.stack(y[:3], -1)[:n], axis=1) - R_EARTH_M
    return c, float(t_end), np.asarray(t)[:n], h, jax.device_get(rj.fly_jit(p, cfg))


@pytest.fixture(scope="module")
def declared():
    """The sounding rocket with a height level at 5 km (no mode: a located level only) and a
    time at 20 s, declared by a model piece."""
    def extra(fm):
        level = 5000.0
        return (Event("level_5km", HEIGHT, SMOOTH,
                      levels=lambda piece: (jnp.where(piece > 0, level, -jnp.inf),
                                            jnp.where(piece > 0, jnp.inf, level)),
                      piece_of=lambda h: (h >= level).astype(jnp.int32)),
                Event("t20", TIME, SMOOTH,
                      levels=lambda t: (jnp.where(t < 20.0, -jnp.inf, 20.0),
                                        jnp.where(t < 20.0, 20.0, jnp.inf))))
    return _fly(SOUNDING, extra)


def test_a_declared_height_level_ends_a_step_on_the_way_up_and_down(declared):
    c, t_end, t, h, plain = declared
    assert int(c.status) == LANDED
    # one step end on it going up and one coming down (the cubic's aim within centimetres)
    on = np.flatnonzero(np.abs(h - 5000.0) < 0.01)
    assert len(on) == 2 and on[0] < np.argmax(h) < on[1]
    # no step straddles it: every step lies on one side of it
    side = np.where(np.abs(h - 5000.0) < 0.01, 0.0, np.sign(h - 5000.0))
    assert np.all(side[1:] * side[:-1] >= 0)
    # the level is no discontinuity: the same flight, to the integration's accuracy
    assert abs(t_end - float(plain.flight_time_s)) < 1e-3
    assert int(c.n_steps) > int(plain.n_steps)


def test_a_declared_time_ends_a_step_on_it_exactly(declared):
    t = declared[2]
    assert 20.0 in t.tolist()  # to the bit: the scheduled end is moved onto it


def test_a_declared_sign_change_of_the_height_rate_is_located():
    """An end at apogee (h' through 0, start-known): the flight stops there."""
    def extra(fm):
        return (Event("apogee", CLIMB, SMOOTH,
                      levels=lambda hdot: (jnp.where(hdot >= 0, 0.0, -jnp.inf),
                                           jnp.where(hdot >= 0, jnp.inf, 0.0)),
                      end=lambda _t, _y: NO_IMPACT),)
    c, t_end, t, h, plain = _fly(SOUNDING, extra)
    assert int(c.status) == NO_IMPACT
    assert t_end == float(c.t)
    assert abs(float(c.t) - float(plain.apogee_time_s)) < 1e-3
    assert abs(h[-1] - 1e3 * float(plain.apogee_km)) < 0.01  # the Hermite maximum's accuracy


@pytest.mark.parametrize("cls", [JUMP_ACCELERATION, JUMP_AIR_RATE, KINK])
def test_smoothness_flags_by_class(cls):
    t, f = jnp.asarray(True), jnp.asarray(False)
    flags = locate.smooth_flags([(JUMP_ACCELERATION, t), (cls, f)])
    # the class changed, and every weaker class reads it
    assert not bool(locate.smooth_upto(flags, KINK))
    assert bool(locate.smooth_upto(flags, JUMP_ACCELERATION)) == (cls != JUMP_ACCELERATION)
    # a class no event has reads as the next stronger one
    assert (flags[KINK] is None) == (cls != KINK)


def test_a_level_grazed_within_one_step_is_crossed():
    """An apogee just above a level (or a dip just below one) that neither end of the step
    shows: the cubic's turning point lies beyond it, so the step ends on its first crossing."""
    h, v, a, dt, hi = 24_990.0, 20.0, -9.8, 5.0, 25_000.0  # apex 25,010.4 m at 2.04 s
    end = h + dt * (v + 0.5 * a * dt)
    assert end < hi  # the step's end alone shows no crossing
    p = locate.predict_height(h, v, a, 0.0, dt, -jnp.inf, hi)
    assert bool(p.up) and not bool(p.down)
    first = (v - np.sqrt(v * v + 2 * a * (hi - h))) / -a  # the rising root
    # approached: the step ends at 0.9 of it, and the next one locates it from close by
    assert float(p.tau) == pytest.approx(locate.CLIMB_APPROACH_FRACTION * first, rel=1e-12)
    close = locate.predict_height(hi - 0.005, 0.5, a, 0.0, dt, -jnp.inf, hi)
    assert bool(close.up) and float(close.tau) < locate.CLIMB_APPROACH_S
    assert float(close.tau) == pytest.approx(
        (0.5 - np.sqrt(0.25 + 2 * a * 0.005)) / -a, rel=1e-9)
    # below the level at the apex: no crossing; a dip through a lower level: crossed
    assert not bool(locate.predict_height(h, v, a, 0.0, dt, -jnp.inf, 25_020.0).up)
    q = locate.predict_height(11_010.0, -20.0, 9.8, 0.0, dt, 11_000.0, jnp.inf)
    assert bool(q.down) and float(q.tau) == pytest.approx(
        locate.CLIMB_APPROACH_FRACTION * (20.0 - np.sqrt(400.0 - 2 * 9.8 * 10.0)) / 9.8,
        rel=1e-12)
    # an apogee predicted just below a level (within 5 % of the rise): the step ends at 0.9 of
    # the turning point, where the next prediction is short and sure
    near = locate.predict_height(h, v, a, 0.0, dt, -jnp.inf, 25_010.6)
    assert bool(near.up) and float(near.tau) == pytest.approx(
        locate.CLIMB_APPROACH_FRACTION * v / -a, rel=1e-12)


def test_grazing_apogee_flies_as_the_reference():
    """A near-orbital flight whose apogee (25.011 km) grazes the seed atmosphere's 25 km join
    (hypersonic low in the air: max q 33 MPa at burnout). Before the grazes were crossings the
    kernel flew the arc above 25 km with the lower layer's formulas (29.6 m off, and the
    reference likewise, 28 m from the converged kernel), or, where the aimed step ended within
    its tolerance below the level, flew the return across it in one step (4.0 m off, by the
    last bits of the inputs). Now at its default steps it lands 1.7 m from the reference,
    whatever those bits, its own estimate says so, and at half the steps 0.11 m."""
    from rocketjax.core.common import surface_distance_km
    from rocketjax.reference.flight import reference_flight
    from rocketjax.solver.flight import fly_with_estimate_jit

    sc = rj.scenario_from_dict({
        "vehicle": {"cd": 0.6632607310074112, "reference_area_m2": 0.014150052845328073,
                    "exhaust_velocity_mps": 4333.773173166756,
                    "initial_mass_kg": 2307.964108950067, "fuel_mass_kg": 2103.1804582214454,
                    "mass_flow_kgps": 218.83456065093355},
        "launch": {"epoch": "1910-03-26T23:58:50", "latitude_deg": 20.978807275651086,
                   "longitude_deg": 41.46854481067362, "altitude_m": 204.36453507096013,
                   "speed_mps": 3.3777020765975987, "azimuth_deg": 26.014107901766522,
                   "elevation_deg": 16.16193582779669}})
    p = rj.as_params(sc.params())
    ref = reference_flight(sc.params())
    assert 25.0 < ref["apogee_km"] < 25.02
    half = jax.device_get(rj.fly(p, sc.solver, step_scale=0.5))
    miss = 1e3 * float(surface_distance_km(ref["landing_lat_deg"], ref["landing_lon_deg"],
                                           float(half.landing_lat_deg),
                                           float(half.landing_lon_deg)))
    assert miss < 0.2
    s, est = jax.device_get(fly_with_estimate_jit(p, sc.solver))
    full = 1e3 * float(surface_distance_km(ref["landing_lat_deg"], ref["landing_lon_deg"],
                                           float(s.landing_lat_deg), float(s.landing_lon_deg)))
    assert rj.status_name(s.status) == "landed" and 1.0 < full < 2.5
    assert float(est.landing_m) == pytest.approx(full, rel=0.05)
    # the last bits of the launch angle no longer decide between two answers
    el = float(p.elevation_deg) + np.linspace(-1e-6, 1e-6, 9)
    b = jax.device_get(rj.fly_batch(p, {"elevation_deg": el}, sc.solver, check="off"))
    lat = np.asarray(b.landing_lat_deg)  # smooth in the angle: no jumps of metres
    assert np.abs(np.diff(lat, 2)).max() < 1e-3 * np.abs(np.diff(lat)).max()
    assert len(set(b.n_steps.tolist())) == 1
