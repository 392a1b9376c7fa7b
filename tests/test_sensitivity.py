"""Exact derivatives of the flight (rocketjax.sensitivity): forward against reverse mode, against
central differences of the independent reference path, vmap of grad against grad in a loop, and
the ``rocketjax sensitivity`` command.

Central differences: each input has its own step h (below), sized so that truncation (h^2 f''' / 6)
and the reference's noise (DOP853 at rtol 1e-13, relative noise ~1e-12 of the outputs, divided by
2 h) are both far below 0.1 %. An entry counts as *resolved* when the differences with h and h/2
agree to 0.1 % (so both errors are known to be small); on resolved entries the exact derivative
must agree with the h/2 difference within 1 %. The other entries are derivatives that vanish by
symmetry (a launch-longitude shift only rotates the flight about the Earth's axis) or by physics
(maximum q before burnout does not depend on the fuel load): there the difference is noise, and
the exact derivative must be at that noise level too.
"""

import contextlib
import io
import json
import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import rocketjax as rj
from rocketjax import cli
from rocketjax.analysis import sensitivity
from rocketjax.analysis.sensitivity import INPUTS, OUTPUTS
from rocketjax.core.constants import R_EARTH_M
from rocketjax.reference.flight import reference_flight
from rocketjax.solver.flight import fly

SCEN = rj.default_scenario()
BASE = SCEN.params()
CFG = SCEN.solver

# The seed case, a hop whose apogee stays below 25 km (crosses 11 km only; maximum q at the
# burnout kink), and a lower-energy vehicle (1500 kg of fuel: burnout at 30 s, apogee 15.5 km).
CASES = {
    "seed": {},
    "hop": dict(elevation_deg=57.0),
    "low_energy": dict(fuel_mass_kg=1500.0),
}
# Slow extras: a southern flight through 25 km up and down, and a 13,000 km flight over the pole.
SLOW_CASES = {
    "south": dict(fuel_mass_kg=2500.0, azimuth_deg=200.0),
    "polar": dict(azimuth_deg=0.0, elevation_deg=62.0),
}

# Central-difference steps, in each input's unit.
STEPS = {
    "azimuth_deg": 1e-3, "elevation_deg": 1e-4, "speed_mps": 1e-2, "initial_mass_kg": 0.1,
    "fuel_mass_kg": 0.1, "mass_flow_kgps": 1e-3, "exhaust_velocity_mps": 0.1, "cd": 1e-4,
    "reference_area_m2": 1e-4, "latitude_deg": 1e-3, "longitude_deg": 1e-3,
    "altitude_m": 8e-4,  # the site is at 1 mm: keep h below it
}
N_MAX_REV = 1536  # one reverse-mode scan length (compiled once) for all non-slow cases


def params_of(kw):
    return BASE._replace(**kw)


def ref_outputs(p):
    r = reference_flight(p)
    assert r["status"] == "landed", r["status"]
    return np.array([r[k] for k in OUTPUTS])


def central_difference(p, h_scale=1.0):
    """(len(OUTPUTS), len(INPUTS)) central differences of the reference, longitude unwrapped."""
    cols = []
    for name in INPUTS:
        h = STEPS[name] * h_scale
        v = getattr(p, name)
        d = ref_outputs(p._replace(**{name: v + h})) - ref_outputs(p._replace(**{name: v - h}))
        i = OUTPUTS.index("landing_lon_deg")
        d[i] = (d[i] + 180.0) % 360.0 - 180.0
        cols.append(d / (2.0 * h))
    return np.stack(cols, axis=1)


def compare_to_reference(jac, p):
    """Resolved mask, relative errors, and the checks described in the module docstring."""
    d1 = central_difference(p, 1.0)
    d2 = central_difference(p, 0.5)
    y = ref_outputs(p)
    with np.errstate(divide="ignore", invalid="ignore"):
        resolved = (np.abs(d1 - d2) <= 1e-3 * np.abs(d2)) & (d2 != 0)
        rel = np.abs(jac - d2) / np.abs(d2)
    h = np.array([STEPS[n] for n in INPUTS])
    scale = np.maximum(np.abs(y), 1.0)[:, None]
    noise = 10.0 * np.maximum(np.abs(d1), np.abs(d2)) + 1e-9 * scale / h
    return resolved, rel, noise


@pytest.fixture(scope="module")
def jac_fwd():
    return {name: np.asarray(sensitivity.jacobian(params_of(kw), CFG, mode="fwd"))
            for name, kw in CASES.items()}


@pytest.fixture(scope="module")
def jac_rev():
    return {name: np.asarray(sensitivity.jacobian(params_of(kw), CFG, mode="rev",
                                                  n_max=N_MAX_REV))
            for name, kw in CASES.items()}


def test_shapes_and_names():
    assert set(["azimuth_deg", "elevation_deg", "speed_mps", "initial_mass_kg", "fuel_mass_kg",
                "mass_flow_kgps", "exhaust_velocity_mps", "cd", "reference_area_m2",
                "latitude_deg", "longitude_deg", "altitude_m"]) <= set(INPUTS)
    assert set(["landing_lat_deg", "landing_lon_deg", "range_km", "flight_time_s", "apogee_km",
                "max_q_pa", "max_speed_mps"]) <= set(OUTPUTS)
    with pytest.raises(ValueError):
        sensitivity.jacobian(BASE, CFG, inputs=("gmst0_deg",))
    with pytest.raises(ValueError):
        sensitivity.jacobian(BASE, CFG, outputs=("n_steps",))
    with pytest.raises(ValueError):
        sensitivity.jacobian(BASE, CFG, mode="sideways")
    with pytest.raises(ValueError, match="too short"):
        sensitivity.jacobian(BASE, CFG, mode="rev", n_max=100)


def test_seed_matches_the_measured_sensitivities(jac_fwd):
    # The reference's central differences (docs/numerics.md, "The seed case is extremely
    # sensitive").
    j = jac_fwd["seed"]
    el, az = INPUTS.index("elevation_deg"), INPUTS.index("azimuth_deg")
    rows = [OUTPUTS.index(k) for k in ("range_km", "flight_time_s", "landing_lat_deg",
                                       "landing_lon_deg")]
    np.testing.assert_allclose(j[rows, el], [5568.73, 866.23, -30.887, 42.370], rtol=2e-4)
    np.testing.assert_allclose(j[rows, az], [-4.1515, -0.6706, -0.6110, -0.5258], rtol=2e-4)


@pytest.mark.parametrize("name", list(CASES))
def test_forward_equals_reverse(name, jac_fwd, jac_rev):
    f, r = jac_fwd[name], jac_rev[name]
    # rtol 1e-8 on every entry; entries that vanish by symmetry (~1e-11 of their row) get an
    # absolute floor of 1e-9 of the row's largest entry.
    floor = 1e-9 * np.max(np.abs(f), axis=1, keepdims=True)
    assert np.all(np.abs(f - r) <= 1e-8 * np.abs(f) + floor), np.max(
        np.abs(f - r) / (np.abs(f) + floor))


@pytest.mark.parametrize("name", list(CASES))
def test_against_reference_central_differences(name, jac_fwd):
    p = params_of(CASES[name])
    j = jac_fwd[name]
    resolved, rel, noise = compare_to_reference(j, p)
    assert resolved.sum() >= 76, resolved.sum()  # of 84: all but the symmetric zeros
    bad = resolved & ~(rel <= 1e-2)
    assert not bad.any(), [(OUTPUTS[i], INPUTS[k], rel[i, k]) for i, k in zip(*np.nonzero(bad))]
    unresolved_ok = np.abs(j) <= noise
    assert np.all(unresolved_ok | resolved)
    # The event-time sensitivities (burnout moves with fuel and mass flow; layer crossings and
    # impact move with everything) are among the resolved entries.
    for inp in ("fuel_mass_kg", "mass_flow_kgps"):
        for out in ("range_km", "flight_time_s", "apogee_km"):
            assert resolved[OUTPUTS.index(out), INPUTS.index(inp)]


@pytest.mark.slow
@pytest.mark.parametrize("name", list(SLOW_CASES))
def test_against_reference_central_differences_more_flights(name):
    p = params_of(SLOW_CASES[name])
    j = np.asarray(sensitivity.jacobian(p, CFG, mode="fwd"))
    resolved, rel, noise = compare_to_reference(j, p)
    assert resolved.sum() >= 76, resolved.sum()
    bad = resolved & ~(rel <= 1e-2)
    assert not bad.any(), [(OUTPUTS[i], INPUTS[k], rel[i, k]) for i, k in zip(*np.nonzero(bad))]
    assert np.all((np.abs(j) <= noise) | resolved)
    r = np.asarray(sensitivity.jacobian(p, CFG, mode="rev"))
    floor = 1e-9 * np.max(np.abs(j), axis=1, keepdims=True)
    assert np.all(np.abs(j - r) <= 1e-8 * np.abs(j) + floor)


def test_longitude_is_wrap_safe_at_the_antimeridian(jac_fwd):
    # Shift the launch site east so that the seed flight lands 0.0005 deg short of 180 E: the
    # central difference crosses the antimeridian (unwrapped) and the derivative is unaffected.
    lon_land = float(rj.fly_jit(rj.as_params(BASE), CFG).landing_lon_deg)
    p = BASE._replace(longitude_deg=BASE.longitude_deg + (180.0 - lon_land) - 5e-4)
    s = rj.fly_jit(rj.as_params(p), CFG)
    assert 179.999 < float(s.landing_lon_deg) < 180.0
    row = OUTPUTS.index("landing_lon_deg")
    j = np.asarray(sensitivity.jacobian(p, CFG))[row:row + 1]  # the compiled full Jacobian
    j_seed = jac_fwd["seed"][row:row + 1]
    np.testing.assert_allclose(j, j_seed, rtol=1e-7, atol=1e-12)  # rotation about the axis
    for name in ("elevation_deg", "azimuth_deg", "longitude_deg"):
        h = STEPS[name] * 50  # big enough that p +- h lands on both sides of 180 E
        plus = reference_flight(p._replace(**{name: getattr(p, name) + h}))["landing_lon_deg"]
        minus = reference_flight(p._replace(**{name: getattr(p, name) - h}))["landing_lon_deg"]
        d = ((plus - minus + 180.0) % 360.0 - 180.0) / (2 * h)
        assert abs(j[0, INPUTS.index(name)] - d) <= 2e-3 * abs(d)


@pytest.mark.slow
def test_vmap_of_grad_equals_grad_in_a_loop():
    names = list(CASES)
    xs = jnp.stack([sensitivity.split(rj.as_params(params_of(CASES[n])), INPUTS)[0]
                    for n in names])
    rest = rj.as_params(BASE)

    def range_of(x):
        s = fly(sensitivity.combine(x, rest, INPUTS), CFG, early_exit=False, n_max=N_MAX_REV)
        return s.range_km

    for n in names:  # the fixed-length scan must cover every flight
        assert int(rj.fly_jit(rj.as_params(params_of(CASES[n])), CFG).n_steps) < N_MAX_REV
    g = jax.jit(jax.grad(range_of))
    loop = np.stack([np.asarray(g(x)) for x in xs])
    batched = np.asarray(jax.jit(jax.vmap(jax.grad(range_of)))(xs))
    np.testing.assert_allclose(batched, loop, rtol=1e-10, atol=1e-12 * np.abs(loop).max())


def _run_cli(argv):
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        code = cli.main(argv)
    return code, buf.getvalue()


def test_cli_json_and_variance_budget(jac_fwd):
    code, out = _run_cli(["sensitivity", "--json"])
    assert code == 0
    doc = json.loads(out)
    assert doc["inputs"] == list(INPUTS) and doc["outputs"] == list(OUTPUTS)
    jac = np.array(doc["jacobian"])
    assert jac.shape == (len(OUTPUTS), len(INPUTS))
    np.testing.assert_allclose(jac, jac_fwd["seed"], rtol=1e-12, atol=0)
    # The default scenario disperses azimuth, elevation and cd: the budget covers them and its
    # shares add up to one; the total is J Sigma J^T computed here from the Jacobian.
    b = doc["variance_budget"]
    assert sorted(r["name"] for r in b["inputs"]) == ["azimuth_deg", "cd", "elevation_deg"]
    assert math.isclose(sum(r["share"] for r in b["inputs"]), 1.0, rel_tol=1e-12)
    k = R_EARTH_M / 1e3 * math.pi / 180
    lat = doc["nominal"]["landing_lat_deg"]
    jen = np.stack([k * math.cos(math.radians(lat)) * jac[OUTPUTS.index("landing_lon_deg")],
                    k * jac[OUTPUTS.index("landing_lat_deg")]])
    sig = {r["name"]: r["sigma"] for r in b["inputs"]}
    cols = [INPUTS.index(n) for n in sig]
    cov = jen[:, cols] @ np.diag([sig[n] ** 2 for n in sig]) @ jen[:, cols].T
    np.testing.assert_allclose(np.array(b["cov_en_km2"]), cov, rtol=1e-10)
    # The drag coefficient dominates the default dispersion (-89,000 km of range per unit cd at
    # sigma 0.003), then elevation (5570 km/deg at 0.01 deg), then azimuth.
    share = {r["name"]: r["share"] for r in b["inputs"]}
    assert share["cd"] > share["elevation_deg"] > share["azimuth_deg"] > 0
    for r in b["inputs"]:
        i = INPUTS.index(r["name"])
        assert math.isclose(r["east_km"], jen[0, i] * r["sigma"], rel_tol=1e-12)
        assert math.isclose(r["north_km"], jen[1, i] * r["sigma"], rel_tol=1e-12)


def test_cli_text_table():
    code, out = _run_cli(["sensitivity"])
    assert code == 0
    assert "range_km [km]" in out and "elevation_deg" in out and "per deg" in out
    assert "variance budget" in out


_BJ_CFG = rj.SolverConfig(powered_steps=100, coast_step_s=4.0)
_BJ_OUTPUTS = ("landing_lat_deg", "landing_lon_deg", "range_km", "apogee_km")
_BJ_AZ = np.array([89.0, 90.0, 91.5, 90.2])
_BJ_EL = np.array([59.9, 60.0, 60.05, 59.7])


@pytest.fixture(scope="module")
def vmap_jacfwd_4():
    """vmap(jacfwd) of four flights (the per-flight truth for batch_jacobian)."""
    base = rj.as_params(rj.default_scenario().params())

    def one(x):
        s = rj.fly(base._replace(azimuth_deg=x[0], elevation_deg=x[1]), _BJ_CFG)
        return jnp.stack([getattr(s, o) for o in _BJ_OUTPUTS])

    return base, np.asarray(jax.jit(jax.vmap(jax.jacfwd(one)))(jnp.stack([_BJ_AZ, _BJ_EL], 1)))


@pytest.mark.slow
def test_batch_jacobian_matches_vmap_of_jacfwd(vmap_jacfwd_4):
    """The tangent-major batch Jacobian equals vmap(jacfwd) flight by flight."""
    from rocketjax.analysis.sensitivity import batch_jacobian

    base, jv = vmap_jacfwd_4
    jb = batch_jacobian(base, {"azimuth_deg": _BJ_AZ, "elevation_deg": _BJ_EL},
                        outputs=_BJ_OUTPUTS, cfg=_BJ_CFG)
    assert isinstance(jb, np.ndarray) and jb.shape == (4, len(_BJ_OUTPUTS), 2)
    np.testing.assert_allclose(jb, jv, rtol=1e-9, atol=1e-12)


def test_batch_jacobian_blocks(vmap_jacfwd_4, monkeypatch):
    """Several compiled blocks (the last one padded) give each flight its own Jacobian."""
    from rocketjax.analysis import sensitivity
    from rocketjax.solver import dispatch

    monkeypatch.setattr(dispatch, "LANES_PER_DEVICE", 64)
    assert dispatch.block_size(130, 1) == 64
    assert dispatch.block_size(5, 1) == 64
    assert dispatch.block_size(130, 2) == 128
    base, jv = vmap_jacfwd_4
    n, idx = 130, np.array([0, 63, 64, 129])  # first, last of block 0; first of 1; last real of 2
    az, el = np.full(n, float(base.azimuth_deg)), np.full(n, float(base.elevation_deg))
    az[idx], el[idx] = _BJ_AZ, _BJ_EL
    jb = sensitivity.batch_jacobian(base, {"azimuth_deg": az, "elevation_deg": el},
                                    outputs=_BJ_OUTPUTS, cfg=_BJ_CFG)
    assert jb.shape == (n, len(_BJ_OUTPUTS), 2)
    np.testing.assert_allclose(jb[idx], jv, rtol=1e-9, atol=1e-12)
    rest = np.setdiff1d(np.arange(n), idx)  # every other lane flies the base case
    np.testing.assert_allclose(jb[rest], np.broadcast_to(jb[rest[0]], jb[rest].shape), rtol=0,
                               atol=1e-12)
    assert sensitivity.batch_jacobian(base, {"azimuth_deg": az[:0], "elevation_deg": el[:0]},
                                      cfg=_BJ_CFG).shape == (0, 2, 2)
    with pytest.raises(ValueError, match="differ in length"):
        sensitivity.batch_jacobian(base, {"azimuth_deg": az, "elevation_deg": el[:3]}, cfg=_BJ_CFG)


def test_batch_jacobian_nan_for_flights_that_do_not_land():
    """A flight still up at the horizon has no landing point: its Jacobian row is NaN."""
    from rocketjax.analysis.sensitivity import batch_jacobian

    cfg = _BJ_CFG._replace(max_flight_time_s=600.0)  # the seed flight lands at 1,075 s
    base = rj.as_params(rj.default_scenario().params())
    j = batch_jacobian(base, {"azimuth_deg": np.array([90.0, 90.0]),
                              "elevation_deg": np.array([60.0, 20.0])}, cfg=cfg)
    assert np.all(np.isnan(j[0]))  # no_impact
    # at 20 deg the rocket comes down under thrust after 1.9 s: impact_powered has a landing
    # point (as in the runner), so a finite Jacobian
    assert np.all(np.isfinite(j[1])) and np.any(j[1] != 0.0)


# Off the seed's corner, where the time-scale cap sets the coast steps (their dependence on the
# state is stopped in the tangents): a draggy light vehicle burning out low, and a short, hot burn
# to 4 km/s a few km up.
OFF_CORNER = {
    "draggy": dict(initial_mass_kg=60.0, fuel_mass_kg=30.0, mass_flow_kgps=6.0,
                   exhaust_velocity_mps=2500.0, cd=1.2, reference_area_m2=0.5, speed_mps=30.0,
                   elevation_deg=70.0),
    "hot": dict(initial_mass_kg=1000.0, fuel_mass_kg=800.0, mass_flow_kgps=250.0,
                exhaust_velocity_mps=3000.0, cd=0.3, reference_area_m2=0.05, speed_mps=2.0,
                elevation_deg=40.0),
}


@pytest.mark.parametrize("name", list(OFF_CORNER))
def test_off_corner_against_reference_central_differences(name):
    p = params_of(OFF_CORNER[name])
    j = np.asarray(sensitivity.jacobian(p, CFG, mode="fwd"))
    resolved, rel, noise = compare_to_reference(j, p)
    assert resolved.sum() >= 70, resolved.sum()
    bad = resolved & ~(rel <= 1e-2)
    assert not bad.any(), [(OUTPUTS[i], INPUTS[k], rel[i, k]) for i, k in zip(*np.nonzero(bad))]
    assert np.all((np.abs(j) <= noise) | resolved)


def test_sensitivity_out_says_what_it_wrote(tmp_path, capsys):
    from rocketjax import cli

    assert cli.main(["sensitivity", "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert f"Wrote {tmp_path / 'sensitivity.json'}" in out
    assert (tmp_path / "sensitivity.json").exists()


def test_sensitivity_status_under_the_error_estimate(tmp_path, capsys):
    import json

    from rocketjax import cli

    assert cli.main(["sensitivity", "--json"]) == 0
    captured = capsys.readouterr()
    doc = json.loads(captured.out)
    assert doc["status"] == "landed" and 0 < doc["landing_error_estimate_m"] < 3.0
    assert captured.err == ""
    coarse = tmp_path / "coarse.toml"
    coarse.write_text("[solver]\ntime_scale_fraction = 2.0\n")
    assert cli.main(["sensitivity", str(coarse), "--json"]) == cli.EXIT_UNTRUSTED == 6
    captured = capsys.readouterr()
    doc = json.loads(captured.out)
    assert doc["status"] == "inaccurate" and doc["landing_error_estimate_m"] > 3.0
    assert captured.err.startswith("rocketjax: warning:") and captured.err.count("\n") == 1
    assert "exit status 6" in captured.err
