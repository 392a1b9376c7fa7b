"""Ground-station tracking: look angles (azimuth, elevation, slant range) and visibility windows.

Source: the seed report, section 7 and Appendix A.3 (``ECEF2topo``): the station-to-vehicle vector
``rho = r - r_station`` in ECEF is rotated into the station's topocentric horizon frame (east,
north, up) by the transpose of the seed's Eq. (2) matrix (``frames.enu_to_ecef_matrix``); then
``elevation = atan2(up, hypot(east, north))`` (the seed's ``asin(up / |rho|)``, accurate near
+-90 deg) and ``azimuth = atan2(east, north)``, clockwise from north, wrapped to [0, 360).
The station sits on the seed's spherical Earth at geocentric latitude (``frames.lla_to_ecef``),
or with ``earth="wgs84"`` at geodetic latitude and height above the WGS 84 ellipsoid
(``geodesy.geodetic_to_ecef``), its horizon the local geodetic one (up the ellipsoid normal).

``station_ecef``, ``look_angles`` and ``visible`` are JAX functions for one point (jit-, vmap- and
grad-able; straight above the station the azimuth is set to 0 with a finite gradient);
``track_history`` vmaps over a trajectory. ``visibility_windows`` is host-side NumPy.
"""

from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from rocketjax.model import geodesy
from rocketjax.model.frames import enu_to_ecef_matrix, lla_to_ecef
from rocketjax.model.frames import guarded_atan2 as _guarded_atan2
from rocketjax.model.frames import safe_norm as _safe_norm


class LookAngles(NamedTuple):
    """Look angles from a station to a point (scalars) or along a track (each (N,))."""

    azimuth_deg: jax.Array  # [0, 360), clockwise from north; 0 at the zenith
    elevation_deg: jax.Array  # [-90, 90] above the local horizontal plane
    slant_range_m: jax.Array  # station-to-point distance [m]


def station_ecef(lat_deg, lon_deg, alt_m=0.0):
    """ECEF position of a ground station on the spherical Earth.

    Args:
      lat_deg: geocentric latitude [deg].
      lon_deg: longitude [deg].
      alt_m: altitude above the sphere [m].

    Returns:
      (3,) position in ECEF [m].
    """
    return lla_to_ecef(jnp.deg2rad(lat_deg), jnp.deg2rad(lon_deg), alt_m)


def look_angles(r_ecef_m, station_lat_deg, station_lon_deg, station_alt_m=0.0,
                earth="sphere") -> LookAngles:
    """Azimuth, elevation and slant range from a ground station to one point (seed A.3).

    Args:
      r_ecef_m: (3,) position of the tracked point in ECEF [m].
      station_lat_deg: station geocentric latitude [deg].
      station_lon_deg: station longitude [deg].
      station_alt_m: station altitude above the sphere [m].
      earth: static, "sphere" or "wgs84" (then the latitude is geodetic, the altitude above the
        ellipsoid and the horizon the local geodetic one).

    Returns:
      LookAngles of scalars.
    """
    lat = jnp.deg2rad(station_lat_deg)
    lon = jnp.deg2rad(station_lon_deg)
    if earth == "wgs84":
        station = geodesy.geodetic_to_ecef(lat, lon, station_alt_m)
        enu = geodesy.enu_to_ecef_matrix(lat, lon)
    else:
        station, enu = lla_to_ecef(lat, lon, station_alt_m), enu_to_ecef_matrix(lat, lon)
    rho_ecef = jnp.asarray(r_ecef_m) - station
    east, north, up = enu.T @ rho_ecef

    horizontal = _safe_norm(jnp.stack([east, north]))
    off_zenith = horizontal > 0.0
    azimuth = jnp.mod(jnp.rad2deg(_guarded_atan2(east, north, off_zenith)), 360.0)
    azimuth = jnp.where(azimuth >= 360.0, azimuth - 360.0, azimuth)  # mod(-tiny) rounds to 360
    elevation = jnp.rad2deg(_guarded_atan2(up, horizontal, off_zenith | (up != 0.0)))
    return LookAngles(azimuth, elevation, _safe_norm(rho_ecef))


def visible(elevation_deg, mask_deg=0.0):
    """Whether a point is above the station's elevation mask: ``elevation_deg > mask_deg``."""
    return jnp.asarray(elevation_deg) > mask_deg


def track_history(r_ecef_m, station_lat_deg, station_lon_deg, station_alt_m=0.0,
                  earth="sphere") -> LookAngles:
    """Look angles along a trajectory: ``look_angles`` vmapped over points.

    Args:
      r_ecef_m: (N, 3) positions in ECEF [m].
      station_lat_deg, station_lon_deg, station_alt_m, earth: the station, as in
        ``look_angles``.

    Returns:
      LookAngles whose fields are (N,).
    """
    return jax.vmap(lambda r: look_angles(r, station_lat_deg, station_lon_deg, station_alt_m,
                                          earth))(r_ecef_m)


def visibility_windows(t_s, elevation_deg, mask_deg=0.0):
    """Intervals during which the elevation is above the mask (host-side NumPy).

    A sample is visible when ``elevation_deg > mask_deg`` (NaN samples are not visible). Rise and
    set times are interpolated linearly between the bracketing samples; a window open at the first
    or last sample starts or ends at that sample's time.

    Args:
      t_s: (N,) increasing sample times [s].
      elevation_deg: (N,) elevation at those times [deg].
      mask_deg: elevation mask [deg].

    Returns:
      list of ``(rise_s, set_s)`` float pairs in time order; empty if never visible.
    """
    t = np.asarray(t_s, dtype=float)
    f = np.asarray(elevation_deg, dtype=float) - float(mask_deg)
    if t.shape != f.shape or t.ndim != 1:
        raise ValueError(f"t_s and elevation_deg must be equal-length 1-D arrays, got "
                         f"{t.shape} and {f.shape}")
    above = f > 0.0
    if not above.any():
        return []

    def crossing(i, j):
        """Time of the mask crossing between samples i (one side) and j (the other side)."""
        if not (np.isfinite(f[i]) and np.isfinite(f[j])):
            return float(t[j]) if above[j] else float(t[i])
        return float(t[i] + (t[j] - t[i]) * (0.0 - f[i]) / (f[j] - f[i]))

    edges = np.diff(above.astype(np.int8))
    starts = list(np.flatnonzero(edges == 1) + 1)  # first visible sample of a run
    ends = list(np.flatnonzero(edges == -1))  # last visible sample of a run
    if above[0]:
        starts.insert(0, 0)
    if above[-1]:
        ends.append(len(f) - 1)

    windows = []
    for s, e in zip(starts, ends):
        rise = float(t[0]) if s == 0 else crossing(s - 1, s)
        set_ = float(t[-1]) if e == len(f) - 1 else crossing(e, e + 1)
        windows.append((rise, set_))
    return windows
