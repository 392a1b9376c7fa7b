"""Wind weighting (rocketjax.weighting): exact derivatives of the landing point with respect to
every wind node, against central differences of the independent reference path."""

import math
import sys
from pathlib import Path

import numpy as np
import pytest

from rocketjax.analysis.weighting import radii_of_curvature_m, wind_jacobian, wind_weighting
from rocketjax.reference.flight import reference_flight

sys.path.insert(0, str(Path(__file__).resolve().parent))
import test_physics  # noqa: E402  (the flights of the physics tests)


@pytest.fixture(scope="module", params=["sounding_jet", "wgs_everything"])
def case(request):
    s, p = test_physics.build(request.param)
    return s, p, wind_jacobian(p, s.solver), wind_weighting(p, s.solver)


def _landing_en_km(s, p, lat0, lon0):
    r = reference_flight(p, model=s.solver.model)
    m_r, n_r = radii_of_curvature_m(lat0, s.earth)
    dlat = math.radians(r["landing_lat_deg"] - lat0)
    dlon = math.radians((r["landing_lon_deg"] - lon0 + 180.0) % 360.0 - 180.0)
    return np.array([n_r * math.cos(math.radians(lat0)) * dlon, m_r * dlat]) / 1e3


@pytest.mark.parametrize("node", [0, 2, 5])
def test_against_reference_central_differences(case, node):
    s, p, jac, _ = case
    lat0, lon0 = jac["landing_lat_deg"], jac["landing_lon_deg"]
    h = 0.02  # m/s
    for comp, key in ((0, "wind_east_mps"), (1, "wind_north_mps")):
        tab = np.array(getattr(p, key), float)
        up, dn = tab.copy(), tab.copy()
        up[0, node] += h
        dn[0, node] -= h
        d = (_landing_en_km(s, p._replace(**{key: up}), lat0, lon0)
             - _landing_en_km(s, p._replace(**{key: dn}), lat0, lon0)) / (2 * h)
        exact = np.array([jac["d_east_km"][comp, node], jac["d_north_km"][comp, node]])
        big = np.abs(d).max()
        assert np.all(np.abs(exact - d) <= 0.01 * big + 1e-6), (node, comp, exact, d)


def test_fractions(case):
    s, p, _, table = case
    assert [r["altitude_m"] for r in table] == list(np.asarray(p.wind_altitude_m))
    assert sum(r["fraction"] for r in table) == pytest.approx(1.0)
    # a slow rail exit: the wind near the ground weighs most
    assert table[0]["fraction"] > 0.5
