"""The NumPy-vectorised RK4 of the benchmark (studies/numpy_rk4.py) against rocketjax ``fly_batch``:
two independent implementations of the same scheme (graded powered steps, located layer crossings
and impact, layer modes) must land together."""

import sys
from pathlib import Path

import jax
import numpy as np

import rocketjax as rj

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "studies"))
import numpy_rk4  # noqa: E402

# Coarser than the default so the test stays quick; both sides use the same settings (a longer
# step above the upper altitude where the SolverConfig has one).
CFG = rj.SolverConfig(powered_steps=100, coast_step_s=4.0)
if "upper_coast_step_s" in rj.SolverConfig._fields:
    CFG = CFG._replace(upper_coast_step_s=8.0)


def test_numpy_rk4_matches_fly_batch():
    base = rj.default_scenario().params()
    elev = 60.0 + 0.001 * np.random.default_rng(5).standard_normal(4)
    s = jax.device_get(rj.fly_batch(base, {"elevation_deg": elev}, CFG))
    r = numpy_rk4.fly_numpy(base._replace(elevation_deg=elev), CFG)
    assert np.all(r.status == numpy_rk4.LANDED)
    np.testing.assert_array_equal(r.status, s.status)
    np.testing.assert_array_equal(r.n_steps, s.n_steps)
    miss = numpy_rk4.surface_distance_m(s.landing_lat_deg, s.landing_lon_deg, r.landing_lat_deg,
                                        r.landing_lon_deg)
    assert np.all(miss < 1.0), miss
    np.testing.assert_allclose(r.flight_time_s, s.flight_time_s, atol=1e-3)
    np.testing.assert_allclose(r.r_eci_land_m, s.r_eci_land_m, atol=1.0)
