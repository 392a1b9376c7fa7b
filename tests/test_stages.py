"""The stage kernel (dynamics.StackFlightModel) against the independent reference path
(reference/vehicle.py): stages with delays and curves, a motor file, the rail, pressure thrust,
guidance, a launch at rest, the ground height, [vehicle] flown as one stage, orbit; and its
exact derivatives."""

import tomllib
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import rocketjax as rj
from rocketjax.core.common import surface_distance_km
from rocketjax.model import dynamics, stack, stages
from rocketjax.reference.vehicle import reference_vehicle_flight
from rocketjax.scenario import vehicle as vehicle_sections

SCEN = Path(__file__).resolve().parent.parent / "studies" / "scenarios"
WIND = {"altitude_m": [0.0, 3000.0, 9000.0, 20000.0], "east_mps": [2.0, 10.0, 25.0, 5.0],
        "north_mps": [0.0, -3.0, 4.0, 1.0]}
# accuracy goals against the reference (landing [m], flight time [s], apogee [m])
GOALS = (3.0, 0.01, 2.0)


@pytest.fixture(scope="module", autouse=True)
def kernel_flies():
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(vehicle_sections, "KERNEL_FLIES", True)
        yield


def _dart(**launch):
    d = tomllib.loads((SCEN / "two_stage_dart.toml").read_text())
    d["launch"].pop("rail_length_m")
    d["launch"].update({"speed_mps": 30.0, **launch})
    return d


def _rich():
    d = _dart()
    d.update(earth={"model": "wgs84", "ground_height_m": 300.0},
             atmosphere={"model": "ussa1976"}, wind=WIND)
    d["launch"]["altitude_m"] = 300.001
    for s in d["stage"]:
        s["nozzle_exit_area_m2"], s["reference_pressure_pa"] = 0.004, 101325.0
    return d


def _launcher():
    """The three-stage launcher at rest under its pitch programme (pressure thrust on two
    stages), on a steeper programme that comes down."""
    d = tomllib.loads((SCEN / "three_stage_launcher.toml").read_text())
    d["guidance"]["elevation_deg"] = [90.0, 89.5, 87.0, 84.0, 82.0, 80.0, 80.0, 80.0, 80.0]
    for s in d["stage"]:
        s["propellant_mass_kg"] *= 0.25
    d["stage"][2]["thrust_n"] = [0.2 * f for f in d["stage"][2]["thrust_n"]]
    return d


def _vehicle():
    return {"vehicle": {"initial_mass_kg": 600.0, "fuel_mass_kg": 400.0, "mass_flow_kgps": 40.0,
                        "exhaust_velocity_mps": 2200.0, "reference_area_m2": 0.07, "cd": 0.3},
            "launch": {"latitude_deg": 36.85, "longitude_deg": -76.29, "speed_mps": 45.0,
                       "azimuth_deg": 100.0, "elevation_deg": 82.0, "altitude_m": 20.001},
            "earth": {"ground_height_m": 20.0}}


def _dart_on_rail():
    return tomllib.loads((SCEN / "two_stage_dart.toml").read_text())


CASES = {
    "two stages, curves, delays, rail": _dart_on_rail,
    "one .eng motor on a rail": None,
    "wgs84 + 1976 + wind, pressure thrust, ground 300 m": _rich,
    "three stages, guidance, pressure thrust, at rest": _launcher,
    "[vehicle] as one stage, ground 20 m": _vehicle,
}


@pytest.mark.parametrize("name", list(CASES))
def test_stage_kernel_against_the_reference(name):
    if CASES[name] is None:  # the Cesaroni M1670 scenario file, its .eng motor beside it
        path = SCEN / "solid_m1670.toml"
        d, sc = tomllib.loads(path.read_text()), rj.load_scenario(str(path))
    else:
        d = CASES[name]()
        sc = rj.scenario_from_dict(d)
    assert sc.solver.model.vehicle != "seed"
    s = jax.device_get(rj.fly_jit(rj.as_params(sc.params()), sc.solver))
    ref = reference_vehicle_flight(sc.params(), d, model=sc.solver.model, base_dir=str(SCEN))
    assert rj.status_name(s.status) == ref["status"] == "landed"
    miss = 1e3 * surface_distance_km(float(s.landing_lat_deg), float(s.landing_lon_deg),
                                     ref["landing_lat_deg"], ref["landing_lon_deg"])
    assert miss < GOALS[0]
    assert abs(float(s.flight_time_s) - ref["flight_time_s"]) < GOALS[1]
    assert abs(1e3 * (float(s.apogee_km) - ref["apogee_km"])) < GOALS[2]
    assert float(s.burnout_time_s) == pytest.approx(ref["burnout_time_s"], abs=1e-9)


def test_stage_events_are_declared():
    sc = rj.scenario_from_dict(_launcher())
    p = rj.as_params(sc.params())
    fm = dynamics.flight_model(dynamics.flight_physics(p, sc.solver.model), sc.solver.model)
    assert [e.name for e in fm.events] == ["atmosphere", "ground", "stages", "thrust_zero",
                                          "thrust_curve", "guidance_ends", "guidance", "burnout"]
    sp = fm.sp
    # ignition, burnout, separation of each stage (the kick stage separates too)
    assert sp.schedule.shape == (9,) and np.all(np.diff(np.asarray(sp.schedule)) >= 0)
    assert float(sp.last_burnout_s) == float(sp.schedule[-2])


def test_the_carried_piece_follows_the_breaks():
    """The piece in time the integrator carries from step to step (``stages.next_piece`` from
    the piece before) is the one found among every break, across coincident breaks: the
    booster's 10-point curve padded to the sustainer's 30 points, a separation at an ignition
    without delay, the payload's separation at the sustainer's burnout."""
    d = _dart()
    d["stage"][1]["ignition_delay_s"] = 0.0
    sc = rj.scenario_from_dict(d)
    sp = dynamics.flight_physics(rj.as_params(sc.params()), sc.solver.model).veh
    b = np.asarray(sp.breaks)
    assert np.sum(np.diff(b) == 0) >= 20
    # every break and the midpoints between: at most one break time from one to the next
    ts = np.unique(np.concatenate([b, 0.5 * (b[1:] + b[:-1]), [0.0, b[-1] + 1.0]]))
    j = stages.piece_at(jnp.asarray(0.0), sp)
    for t in ts:
        j = stages.next_piece(j, jnp.asarray(t), sp)
        assert int(j) == int(stages.piece_at(jnp.asarray(t), sp)) == np.sum(b <= t)


def test_a_batch_that_draws_stage_inputs_gathers_the_same_rows():
    """A batch whose stage inputs are drawn has a piece table per flight, and gathers its rows
    (``stages.gathered_pieces``, chosen by ``per_flight_tables`` from the drawn leaves): the
    same constants as the select of a shared table's few rows."""
    assert stages.per_flight_tables(("stage_thrust_scale", "azimuth_deg"))
    assert stages.per_flight_tables(("cd_scale",))
    assert not stages.per_flight_tables(("azimuth_deg", "elevation_deg", "rail_length_m"))
    sc = rj.scenario_from_dict(_vehicle())
    p = rj.as_params(sc.params())
    scales = jnp.linspace(0.9, 1.1, 5)

    def rows(scale, j):
        st = stack.stack_from_params(p._replace(initial_mass_kg=600.0 * scale),
                                              sc.solver.model)
        sp = stages.stack_pieces(st, sc.solver.model, p.cd_scale)
        return stages.constants_at(None, sp, j)

    assert 1 < len(dynamics.flight_physics(p, sc.solver.model).veh.burning) \
        <= stages.UNROLL_PIECES
    js = jnp.arange(5, dtype=jnp.int32) % 3
    selected = jax.vmap(rows)(scales, js)
    with stages.gathered_pieces():
        gathered = jax.vmap(rows)(scales, js)
    assert not stages._GATHERED[0]
    for k in stages.CONSTS:
        np.testing.assert_array_equal(selected[k], gathered[k])
    assert len(set(np.asarray(selected["b0"]).tolist())) == 5  # a table per flight


@pytest.mark.slow
def test_stage_derivatives_against_reference_differences():
    """d(landing)/d(booster thrust_scale) and d/d(sustainer ignition delay): forward mode
    through the located events against central differences of the reference (1 %)."""
    d = _dart()
    sc = rj.scenario_from_dict(d)
    p0 = rj.as_params(sc.params())
    cfg = sc.solver

    def land(x):
        scale = p0.stage_thrust_scale.at[0].set(x[0])
        delay = p0.stage_ignition_delay_s.at[1].set(x[1])
        s = rj.fly(p0._replace(stage_thrust_scale=scale, stage_ignition_delay_s=delay), cfg,
                   extrema=False, stage_loop=True)
        return jnp.stack([s.landing_lat_deg, s.landing_lon_deg])

    x0 = jnp.asarray([1.0, float(p0.stage_ignition_delay_s[1])])
    jac = np.asarray(jax.jit(jax.jacfwd(land))(x0))
    keys = ("stage.booster.thrust_scale", "stage.sustainer.ignition_delay_s")
    for j, (key, h) in enumerate(zip(keys, (1e-3, 1e-2))):
        out = []
        for sgn in (1, -1):
            r = reference_vehicle_flight(sc.params(), d, model=cfg.model, base_dir=str(SCEN),
                                         overrides={key: float(x0[j]) + sgn * h})
            out.append(np.array([r["landing_lat_deg"], r["landing_lon_deg"]]))
        fd = (out[0] - out[1]) / (2 * h)
        np.testing.assert_allclose(jac[:, j], fd, rtol=0.01)


def test_a_launcher_that_reaches_orbit_ends_at_its_last_burnout():
    d = tomllib.loads((SCEN / "three_stage_launcher.toml").read_text())
    sc = rj.scenario_from_dict(d)
    s = jax.device_get(rj.fly_jit(rj.as_params(sc.params()), sc.solver))
    ref = reference_vehicle_flight(sc.params(), d, model=sc.solver.model, base_dir=str(SCEN))
    assert rj.status_name(s.status) == ref["status"] == "orbit"
    assert float(s.flight_time_s) == float(s.burnout_time_s) == pytest.approx(
        ref["burnout_time_s"], abs=1e-9)
    r = np.linalg.norm(s.r_eci_burnout_m) - rj.core.constants.R_EARTH_M
    assert r > 150e3
