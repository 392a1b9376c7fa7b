"""Instantaneous impact points along the powered flight (rocketjax.corridor): the vacuum trace
against the closed-form two-body fall, the drag trace against the reference flown with the thrust
cut, and the dispersed corridor."""

import math

import jax
import numpy as np
import pytest
from shapely.geometry import Point, Polygon

import rocketjax as rj
from rocketjax.analysis.corridor import cut_times, iip_corridor, iip_trace
from rocketjax.model import iip
from rocketjax.reference.flight import reference_flight

SC = rj.default_scenario()


def miss_m(a, b, c, d):
    a, b, c, d = map(math.radians, (a, b, c, d))
    h = math.sin((c - a) / 2) ** 2 + math.cos(a) * math.cos(c) * math.sin((d - b) / 2) ** 2
    return 2 * rj.constants.R_EARTH_M * math.asin(math.sqrt(h))


def test_cut_times():
    np.testing.assert_array_equal(cut_times(76.0, 10.0), [0, 10, 20, 30, 40, 50, 60, 70, 76])
    np.testing.assert_array_equal(cut_times(20.0, 5.0), [0, 5, 10, 15, 20])
    with pytest.raises(ValueError):
        cut_times(76.0, 0.0)


@pytest.fixture(scope="module")
def vacuum():
    return iip_trace(SC, every_s=4.0)


def test_vacuum_trace_is_the_two_body_fall(vacuum):
    """Each cut's drag-free coast lands where the closed-form two-body fall of its state at the
    cut says (the state from the same flight with the thrust cut there)."""
    p = SC.params()
    fuel = np.minimum(p.mass_flow_kgps * vacuum.cut_time_s, p.fuel_mass_kg)
    cfg = SC.solver._replace(model=SC.solver.model._replace(drag_after_burnout=False))
    s = jax.device_get(rj.fly_batch(p, {"fuel_mass_kg": fuel}, cfg))
    cf = jax.device_get(iip.vacuum_iip_batch(s.r_eci_burnout_m, s.v_eci_burnout_mps,
                                             vacuum.cut_time_s, p.gmst0_deg))
    assert np.all(cf.status == iip.IIP_IMPACT)
    for i in range(len(fuel)):
        assert rj.status_name(vacuum.status[i]) == "landed"
        assert miss_m(vacuum.landing_lat_deg[i], vacuum.landing_lon_deg[i], cf.lat_deg[i],
                      cf.lon_deg[i]) < 0.05  # centimetres
        assert abs(vacuum.flight_time_s[i] - cf.impact_time_s[i]) < 1e-4
    # the trace moves down-range as the burn goes on
    assert np.all(np.diff(vacuum.range_km) > 0)


@pytest.mark.parametrize("i", [0, 6, 12, -1])
def test_drag_trace_against_the_reference_with_the_thrust_cut(i):
    tr = iip_trace(SC, every_s=4.0, drag=True)
    p = SC.params()
    t = tr.cut_time_s[i]
    ref = reference_flight(p._replace(fuel_mass_kg=min(p.mass_flow_kgps * t, p.fuel_mass_kg)))
    assert miss_m(ref["landing_lat_deg"], ref["landing_lon_deg"], tr.landing_lat_deg[i],
                  tr.landing_lon_deg[i]) < 3.0
    assert abs(ref["flight_time_s"] - tr.flight_time_s[i]) < 0.01


def test_vacuum_cut_at_launch_on_wgs84():
    """A cut at t = 0 on WGS84: the drag-free fall of the launch state, as the reference flies a
    drag-free vehicle without propellant."""
    sc = rj.scenario_from_dict({"earth": {"model": "wgs84"}, "launch": {"speed_mps": 300.0}})
    tr = iip_trace(sc, every_s=40.0)
    ref = reference_flight(sc.params()._replace(fuel_mass_kg=0.0, cd=0.0), model=sc.solver.model)
    from geographiclib.geodesic import Geodesic

    d = Geodesic.WGS84.Inverse(ref["landing_lat_deg"], ref["landing_lon_deg"],
                               tr.landing_lat_deg[0], tr.landing_lon_deg[0])["s12"]
    assert d < 0.05 and abs(ref["flight_time_s"] - tr.flight_time_s[0]) < 1e-3


def test_corridor():
    c = iip_corridor(SC, n_samples=120, seed=3, every_s=10.0)
    assert len(c.cut_time_s) == 9 and np.all(c.n_impact == 120)
    assert np.all(np.isfinite(c.cov_en_km2))
    # the spread grows along the burn (the elevation dispersion acts longer)
    a = [e["semi_major_km"] for e in c.ellipses]
    assert a[-1] > a[1]
    env = [Polygon(list(zip(lon, lat))) for lat, lon in c.envelope]
    for lat, lon in zip(c.mean_lat_deg, c.mean_lon_deg):
        assert any(g.buffer(1e-9).contains(Point(lon, lat)) for g in env)
