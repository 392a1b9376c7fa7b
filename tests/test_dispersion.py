"""Sampling of dispersed inputs: reproducibility, marginals, copula correlations, validity."""

import math

import numpy as np
import pytest

from rocketjax.analysis import dispersion
from rocketjax.scenario.loader import scenario_from_dict


@pytest.fixture(scope="module")
def mixed():
    return scenario_from_dict({"dispersion": {
        "cd": 0.003,
        "initial_mass_kg": {"uniform": [4400.0, 4600.0]},
        "azimuth_deg": 0.05,
        "elevation_deg": {"uniform": [59.0, 61.0]},
        "correlation": {"cd,azimuth_deg": 0.6, "initial_mass_kg,elevation_deg": -0.5,
                        "cd,elevation_deg": 0.3},
    }})


def test_sample_depends_only_on_seed_and_index(mixed):
    spec, base = mixed.dispersion, mixed.params()
    whole = dispersion.sample_inputs(spec, base, 11, 0, 3000)
    pieces = [dispersion.sample_inputs(spec, base, 11, s, c)
              for s, c in ((0, 7), (7, 1017), (1024, 1), (1025, 1975))]
    for name in spec.names():
        joined = np.concatenate([p[name] for p in pieces])
        assert joined.tobytes() == whole[name].tobytes()
    other = dispersion.sample_inputs(spec, base, 12, 0, 3000)
    assert not np.array_equal(other["cd"], whole["cd"])
    assert list(whole) == list(spec.names())


def test_marginals_and_correlations(mixed):
    spec, base = mixed.dispersion, mixed.params()
    n = 40000
    x = dispersion.sample_inputs(spec, base, 3, 0, n)
    cd, az = x["cd"], x["azimuth_deg"]
    assert abs(cd.mean() - 0.3) < 4 * 0.003 / math.sqrt(n)
    assert cd.std() == pytest.approx(0.003, rel=0.02)
    assert az.std() == pytest.approx(0.05, rel=0.02)
    m0, el = x["initial_mass_kg"], x["elevation_deg"]
    assert m0.min() >= 4400.0 and m0.max() <= 4600.0
    assert el.min() >= 59.0 and el.max() <= 61.0
    assert m0.std() == pytest.approx(200.0 / math.sqrt(12.0), rel=0.02)
    assert el.mean() == pytest.approx(60.0, abs=0.02)
    c = np.corrcoef(np.stack([x[k] for k in spec.names()]))
    names = list(spec.names())
    i = {k: j for j, k in enumerate(names)}
    assert c[i["cd"], i["azimuth_deg"]] == pytest.approx(0.6, abs=0.02)
    assert c[i["initial_mass_kg"], i["elevation_deg"]] == pytest.approx(
        6 / math.pi * math.asin(-0.25), abs=0.02)
    assert c[i["cd"], i["elevation_deg"]] == pytest.approx(0.3 * math.sqrt(3 / math.pi), abs=0.02)
    # the analytic input covariance matches the draws
    emp = np.cov(np.stack([x[k] for k in names]))
    sig = dispersion.input_covariance(spec)
    d = np.sqrt(np.diag(sig))
    assert np.allclose(emp / np.outer(d, d), sig / np.outer(d, d), atol=0.025)


def test_input_mean_and_covariance_of_uniform(mixed):
    mean = dispersion.input_mean(mixed.dispersion, mixed.params())
    assert mean["initial_mass_kg"] == 4500.0 and mean["elevation_deg"] == 60.0
    assert mean["cd"] == 0.3
    sig = dispersion.input_covariance(mixed.dispersion)
    assert sig[1, 1] == pytest.approx(200.0**2 / 12.0)
    assert np.allclose(sig, sig.T)
    np.linalg.cholesky(sig)


def test_periodic_angles_are_wrapped_not_rejected():
    sc = scenario_from_dict({"launch": {"azimuth_deg": 0.0, "longitude_deg": 179.9},
                             "dispersion": {"azimuth_deg": 1.0, "longitude_deg": 0.5}})
    x = dispersion.sample_inputs(sc.dispersion, sc.params(), 0, 0, 2000)
    az, lon = x["azimuth_deg"], x["longitude_deg"]
    assert az.min() >= 0.0 and az.max() < 360.0
    assert (az > 350.0).sum() > 500 and (az < 10.0).sum() > 500
    assert lon.min() >= -180.0 and lon.max() <= 360.0
    assert dispersion.valid_mask(x, sc.params()).all()


def test_valid_mask_flags_unphysical_samples():
    base = scenario_from_dict({}).params()
    vals = {
        "fuel_mass_kg": np.array([3800.0, 4500.0, 4600.0, 3800.0, 3800.0, 3800.0, np.nan]),
        "cd": np.array([0.3, 0.3, 0.3, -0.01, 0.3, 0.3, 0.3]),
        "mass_flow_kgps": np.array([50.0, 50.0, 50.0, 50.0, 0.0, -1.0, 50.0]),
    }
    ok = dispersion.valid_mask(vals, base)
    assert ok.tolist() == [True, False, False, False, False, False, False]
    assert dispersion.valid_mask({"initial_mass_kg": np.array([3700.0, 3900.0])}, base).tolist() \
        == [False, True]
    assert dispersion.STATUS_NAMES[dispersion.INVALID_INPUT] == "invalid_input"


def test_valid_mask_applies_the_liftoff_rule_per_sample_and_member():
    """With a [wind] ensemble the lift-off rule of every sample uses its own member, altitude,
    scale and direction: the mask equals the rule checked one sample at a time."""
    from rocketjax.scenario.sections import liftoff_problem

    z = [0.0, 500.0, 3000.0]
    east = [[3.0, 9.0, 20.0], [-4.0, -12.0, 5.0], [0.0, 30.0, 1.0]]
    north = [[1.0, -2.0, 0.0], [2.0, 8.0, -6.0], [-9.0, 0.5, 2.0]]
    base = scenario_from_dict({"wind": {"altitude_m": z, "east_mps": east, "north_mps": north},
                               "launch": {"azimuth_deg": 90.0}}).params()
    rng = np.random.default_rng(4)
    n = 400
    vals = {"speed_mps": rng.uniform(0.0, 12.0, n), "altitude_m": rng.uniform(0.0, 800.0, n),
            "elevation_deg": rng.uniform(-5.0, 90.0, n), "wind_member": rng.integers(0, 3, n),
            "wind_scale": rng.uniform(0.0, 2.0, n), "wind_direction_deg": rng.uniform(0, 360, n)}
    ok = dispersion.valid_mask(vals, base)
    want = []
    for i in range(n):
        k = int(vals["wind_member"][i])
        we = np.interp(vals["altitude_m"][i], z, east[k])
        wn = np.interp(vals["altitude_m"][i], z, north[k])
        th, sc = math.radians(vals["wind_direction_deg"][i]), vals["wind_scale"][i]
        we, wn = sc * (we * math.cos(th) + wn * math.sin(th)), sc * (wn * math.cos(th) -
                                                                    we * math.sin(th))
        want.append(liftoff_problem(vals["speed_mps"][i], 90.0, vals["elevation_deg"][i], we,
                                    wn) is None and vals["elevation_deg"][i] >= 0.0)
    assert ok.tolist() == want
    assert 20 < (~ok).sum() < n - 20  # both kinds occur


def test_copula_correlation_limits():
    assert dispersion.copula_correlation("uniform", "uniform", 1.0) == pytest.approx(1.0)
    assert dispersion.copula_correlation("normal", "normal", -0.4) == -0.4
    assert abs(dispersion.copula_correlation("normal", "uniform", 1.0)) < 1.0
