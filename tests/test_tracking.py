"""Tests of rocketjax.tracking: zenith and horizon geometry, azimuth quadrants, the seed's
ECEF2topo formula, and visibility windows with known answers."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from rocketjax.core.constants import R_EARTH_M
from rocketjax.model.frames import enu_to_ecef_matrix, lla_to_ecef, topocentric_vector
from rocketjax.model.tracking import (
    LookAngles,
    look_angles,
    station_ecef,
    track_history,
    visibility_windows,
    visible,
)

# The seed report's ground station (section 7).
LAT, LON, ALT = 41.1015, 29.0215, 0.001


def _point_at(az_deg, el_deg, range_m, lat=LAT, lon=LON, alt=ALT):
    """ECEF point seen from the station at the given look angles (the local tangent-plane frame)."""
    enu = topocentric_vector(range_m, np.deg2rad(az_deg), np.deg2rad(el_deg))
    q = enu_to_ecef_matrix(np.deg2rad(lat), np.deg2rad(lon))
    return station_ecef(lat, lon, alt) + q @ enu


def _ecef2topo_seed(lat_deg, lon_deg, rho):
    """The seed's ECEF2topo (A.3), transcribed in NumPy: asin elevation, sin/cos azimuth."""
    lat, lon = np.deg2rad(lat_deg), np.deg2rad(lon_deg)
    q = np.array([[-np.sin(lon), np.cos(lon), 0.0],
                  [-np.sin(lat) * np.cos(lon), -np.sin(lat) * np.sin(lon), np.cos(lat)],
                  [np.cos(lat) * np.cos(lon), np.cos(lat) * np.sin(lon), np.sin(lat)]])
    topo = q @ rho
    elv = np.rad2deg(np.arcsin(topo[2] / np.linalg.norm(topo)))
    sin_azm = topo[0] / (np.cos(np.deg2rad(elv)) * np.linalg.norm(topo))
    cos_azm = topo[1] / (np.cos(np.deg2rad(elv)) * np.linalg.norm(topo))
    return np.rad2deg(np.arctan2(sin_azm, cos_azm)), elv


def test_station_ecef_on_sphere():
    r = np.asarray(station_ecef(LAT, LON, 100.0))
    assert np.linalg.norm(r) == pytest.approx(R_EARTH_M + 100.0, rel=1e-15)
    np.testing.assert_allclose(r, lla_to_ecef(np.deg2rad(LAT), np.deg2rad(LON), 100.0))


@pytest.mark.parametrize("lat,lon", [(LAT, LON), (0.0, 0.0), (-33.9, 151.2), (89.0, -120.0)])
def test_zenith(lat, lon):
    height = 250.0e3
    point = lla_to_ecef(np.deg2rad(lat), np.deg2rad(lon), ALT + height)
    la = look_angles(point, lat, lon, ALT)
    assert la.elevation_deg == pytest.approx(90.0, abs=1e-9)
    assert la.slant_range_m == pytest.approx(height, rel=1e-12)
    assert np.isfinite(la.azimuth_deg) and 0.0 <= la.azimuth_deg < 360.0
    grads = jax.jacfwd(lambda p: jnp.stack(look_angles(p, lat, lon, ALT)))(jnp.asarray(point))
    assert np.all(np.isfinite(np.asarray(grads)))


@pytest.mark.parametrize("az", [0.0, 90.0, 180.0, 270.0])
def test_horizon_cardinal_directions(az):
    d = 500.0e3
    la = look_angles(_point_at(az, 0.0, d), LAT, LON, ALT)
    assert la.azimuth_deg == pytest.approx(az, abs=1e-9)
    assert la.elevation_deg == pytest.approx(0.0, abs=1e-9)
    assert la.slant_range_m == pytest.approx(d, rel=1e-12)


def test_horizon_on_sphere_curvature():
    """A point at the same altitude as the station lies below its horizon by half the central
    angle; one in the tangent plane lies at elevation 0."""
    lat_n = LAT + 5.0
    la = look_angles(lla_to_ecef(np.deg2rad(lat_n), np.deg2rad(LON), ALT), LAT, LON, ALT)
    assert la.azimuth_deg == pytest.approx(0.0, abs=1e-9)
    assert la.elevation_deg == pytest.approx(-2.5, abs=1e-9)


@pytest.mark.parametrize("az", [10.0, 45.0, 89.9, 135.0, 190.0, 225.0, 300.0, 359.9])
@pytest.mark.parametrize("el", [-20.0, 0.0, 30.0, 85.0])
def test_azimuth_quadrants_round_trip(az, el):
    d = 120.0e3
    point = _point_at(az, el, d)
    la = look_angles(point, LAT, LON, ALT)
    assert la.azimuth_deg == pytest.approx(az, abs=1e-9)
    assert la.elevation_deg == pytest.approx(el, abs=1e-9)
    assert la.slant_range_m == pytest.approx(d, rel=1e-12)
    # Same as the seed's ECEF2topo, whose azimuth is in (-180, 180].
    rho = np.asarray(point) - np.asarray(station_ecef(LAT, LON, ALT))
    azm, elv = _ecef2topo_seed(LAT, LON, rho)
    assert la.azimuth_deg == pytest.approx(azm % 360.0, abs=1e-8)
    assert la.elevation_deg == pytest.approx(elv, abs=1e-8)


def test_track_history_vmap_jit_and_visible():
    az = np.linspace(0.0, 350.0, 36)
    el = np.linspace(-30.0, 60.0, 36)
    pts = jnp.stack([_point_at(a, e, 1.0e5 + 1e3 * k) for k, (a, e) in enumerate(zip(az, el))])
    track = jax.jit(track_history)(pts, LAT, LON, ALT)
    assert isinstance(track, LookAngles)
    assert track.azimuth_deg.shape == (36,)
    np.testing.assert_allclose(track.azimuth_deg, az, atol=1e-8)
    np.testing.assert_allclose(track.elevation_deg, el, atol=1e-8)
    np.testing.assert_array_equal(np.asarray(visible(track.elevation_deg)),
                                  np.asarray(track.elevation_deg) > 0.0)
    np.testing.assert_array_equal(np.asarray(visible(track.elevation_deg, 10.0)),
                                  np.asarray(track.elevation_deg) > 10.0)


def test_look_angles_gradient_matches_central_differences():
    p0 = np.asarray(_point_at(123.0, 25.0, 300.0e3))
    def f(p):
        return jnp.stack(look_angles(p, LAT, LON, ALT))

    jac = np.asarray(jax.jacrev(f)(jnp.asarray(p0)))
    fd = np.empty_like(jac)
    h = 1.0
    for k in range(3):
        dp = np.zeros(3)
        dp[k] = h
        fd[:, k] = (np.asarray(f(p0 + dp)) - np.asarray(f(p0 - dp))) / (2 * h)
    np.testing.assert_allclose(jac, fd, rtol=1e-6, atol=1e-12)


def test_visibility_windows_piecewise_linear():
    """Piecewise-linear samples, so linear interpolation is exact."""
    t = np.arange(11.0)
    el = np.array([-5.0, -3.0, -1.0, 1.0, 3.0, 1.0, -1.0, -3.0, -1.0, 1.0, 3.0])
    assert visibility_windows(t, el) == [(2.5, 5.5), (8.5, 10.0)]
    assert visibility_windows(t, el, mask_deg=2.0) == [(3.5, 4.5), (9.5, 10.0)]
    assert visibility_windows(t, el, mask_deg=5.0) == []
    assert visibility_windows(t, -el) == [(0.0, 2.5), (5.5, 8.5)]
    assert visibility_windows(t, np.full(11, 10.0)) == [(0.0, 10.0)]
    # Touching the mask is not visible; a single visible sample gives a short window.
    assert visibility_windows(t, np.array([0, 0, 2, 0, 0, 0, 0, 0, 0, 0, 0.0])) == [(1.0, 3.0)]


def test_visibility_windows_smooth_profile():
    """el = 30 sin(2 pi t / 100) - 15 is above 0 for t in (100/12, 500/12) each period."""
    t = np.linspace(0.0, 200.0, 4001)
    el = 30.0 * np.sin(2 * np.pi * t / 100.0) - 15.0
    windows = visibility_windows(t, el)
    expected = [(100 / 12, 500 / 12), (100 + 100 / 12, 100 + 500 / 12)]
    assert len(windows) == 2
    np.testing.assert_allclose(np.array(windows), np.array(expected), atol=1e-3)


def test_visibility_windows_rejects_mismatched_shapes():
    with pytest.raises(ValueError):
        visibility_windows(np.arange(3.0), np.arange(4.0))
