"""Empirical order of the default scheme (graded steps, located events) on the seed flight."""

import jax
import numpy as np
import pytest

import rocketjax as rj
from rocketjax.core.constants import R_EARTH_M


@pytest.mark.slow
def test_fourth_order_with_located_events(nominal_reference):
    p = rj.as_params(rj.default_scenario().params())
    cfg = rj.SolverConfig(max_flight_time_s=2000.0)
    steps, miss = [], []
    for f in (0.35, 0.5, 0.7):  # every step (graded, coast, time-scale cap) longer by 1 / f
        s = jax.device_get(rj.fly_jit(p, cfg, step_scale=1.0 / f))
        lat0, lon0 = np.radians([nominal_reference["landing_lat_deg"],
                                 nominal_reference["landing_lon_deg"]])
        lat1, lon1 = np.radians([s.landing_lat_deg, s.landing_lon_deg])
        a = (np.sin((lat1 - lat0) / 2) ** 2
             + np.cos(lat0) * np.cos(lat1) * np.sin((lon1 - lon0) / 2) ** 2)
        steps.append(int(s.n_steps))
        miss.append(2 * R_EARTH_M * np.arcsin(np.sqrt(a)))
    order = -np.polyfit(np.log(steps), np.log(miss), 1)[0]
    assert 3.5 < order < 4.6, (steps, miss, order)
