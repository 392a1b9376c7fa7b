"""Figures of one flight, as in the seed report's section 7 and Appendix A.9 (matplotlib, PNG).

Every function takes NumPy arrays (SI units unless the name says otherwise), writes one PNG to
``path`` and returns ``path``. Figures are built on ``matplotlib.figure.Figure`` with the Agg
canvas (:func:`new_figure`), never through pyplot's global state, so they work headless and from
threads.

Deliberate departures from the report's MATLAB figures: the ground track has longitude on x and
latitude on y with the axes labelled accordingly (the report swapped the labels), and it is zoomed
to the track instead of always showing the whole world; the 3-D view adds a close-up panel.
"""

from __future__ import annotations

import math
import os

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.ticker import FuncFormatter, MultipleLocator

from rocketjax.core.constants import R_EARTH_M

__all__ = [
    "plot_eci_state",
    "plot_kepler",
    "plot_ground_track",
    "plot_trajectory_3d",
    "plot_tracking",
    "plot_dynamic_pressure",
    "plot_altitude",
    "plot_density",
    "plot_mach",
    "plot_thrust",
    "plot_cd",
    "plot_wind",
    "ascent_peak",
    "display_longitudes",
    "new_figure",
    "save_figure",
]

POWERED_COLOR = "tab:red"
COAST_COLOR = "tab:blue"
_DPI = 120


def new_figure(figsize, dpi=_DPI, layout=None) -> Figure:
    """A ``Figure`` on its own Agg canvas: the one way every rocketjax figure is made (no pyplot,
    no global state, no backend switch). ``layout``: as ``Figure`` takes it (e.g.
    ``"constrained"``)."""
    fig = Figure(figsize=figsize, dpi=dpi, layout=layout)
    FigureCanvasAgg(fig)
    return fig


def save_figure(fig, path):
    """Write ``fig`` as a PNG at its own dpi; returns ``path``."""
    path = os.fspath(path)
    fig.savefig(path, dpi=fig.dpi)
    return path


PLOT_LIMIT = 1e100  # values beyond this magnitude (or not finite) are left out of the figures


def plottable(x):
    """``x`` as a float array with non-finite values, and values beyond ``PLOT_LIMIT`` in
    magnitude (which matplotlib cannot scale axes to), replaced by NaN: what the figures draw, so
    that any flight the simulator accepts can be drawn."""
    x = np.array(x, dtype=float)
    with np.errstate(invalid="ignore"):
        x[~(np.abs(x) <= PLOT_LIMIT)] = np.nan
    return x


def _finite_rows(a):
    """Rows of a (n, k) array whose every entry is plottable."""
    a = plottable(a)
    return a[np.all(np.isfinite(a), axis=1)] if a.ndim == 2 else a[np.isfinite(a)]


def _span(values, pad_if_equal=0.5):
    """(low, high) of the finite values, widened when they are all equal; (0, 1) without any."""
    v = plottable(values)
    v = v[np.isfinite(v)]
    if not v.size:
        return 0.0, 1.0
    lo, hi = float(v.min()), float(v.max())
    if hi - lo <= 1e-12 * max(abs(lo), abs(hi), 1.0):
        w = max(pad_if_equal, 1e-6 * abs(lo))
        lo, hi = lo - w, hi + w
    return lo, hi


def _set_time_axis(ax, t):
    ax.set_xlim(*_span(t))


def _line(ax, x, y, **kw):
    """``ax.plot`` that also marks the points when fewer than three are finite (a line through
    one point is invisible)."""
    n = int(np.count_nonzero(np.isfinite(x) & np.isfinite(y)))
    if n < 3:
        kw.setdefault("marker", "o")
    return ax.plot(x, y, **kw)


def _no_data(ax, what="no finite values"):
    ax.text(0.5, 0.5, what, ha="center", va="center", transform=ax.transAxes, color="0.4")


def _mark_burnout(ax, burnout_t):
    if burnout_t is not None and np.isfinite(burnout_t):
        ax.axvline(burnout_t, color="0.5", lw=0.8, ls=":", zorder=0, label="burnout")


def _time_panel(ax, t, y, ylabel, title, burnout_t=None, **kw):
    """``y`` against time on ``ax`` (or 'no finite values'), the burnout line, the time axis and
    its labels."""
    if np.isfinite(y).any():
        _line(ax, t, y, **kw)
    else:
        _no_data(ax)
    _mark_burnout(ax, burnout_t)
    _set_time_axis(ax, t)
    ax.set_xlabel("Time (s)")
    ax.set_ylabel(ylabel)
    ax.set_title(title)


def _break_jumps(x, y, jump):
    """Insert NaN between consecutive samples whose ``y`` differs by more than ``jump``."""
    x = np.asarray(x, float)
    y = np.asarray(y, float)
    if len(y) < 2:
        return x, y
    cut = np.flatnonzero(np.abs(np.diff(y)) > jump) + 1
    return np.insert(x, cut, np.nan), np.insert(y, cut, np.nan)


def _last_powered(powered):
    idx = np.flatnonzero(np.asarray(powered, bool))
    return int(idx[-1]) if idx.size else None


def plot_eci_state(t, r_eci, v_eci, path, *, burnout_t=None):
    """The report's 2x4 grid: |r|, r_x, r_y, r_z (km) and |v|, v_x, v_y, v_z (m/s) in ECI vs time.

    Args:
      t: (n,) time since launch [s].
      r_eci: (n, 3) ECI position [m].
      v_eci: (n, 3) ECI (inertial) velocity [m/s].
      path: output PNG.
      burnout_t: optional burnout time [s], drawn as a dotted line.
    """
    t = plottable(t)
    r = plottable(np.asarray(r_eci, float) / 1e3)
    v = plottable(v_eci)
    fig = new_figure((16, 7.5))
    axes = fig.subplots(2, 4)
    series = [
        (np.linalg.norm(r, axis=1), "|r| (km)"), (r[:, 0], "r_x (km)"), (r[:, 1], "r_y (km)"),
        (r[:, 2], "r_z (km)"),
        (np.linalg.norm(v, axis=1), "|v| (m/s)"), (v[:, 0], "v_x (m/s)"), (v[:, 1], "v_y (m/s)"),
        (v[:, 2], "v_z (m/s)"),
    ]
    for ax, (y, label) in zip(axes.flat, series):
        _time_panel(ax, t, plottable(y), label, label.split(" ")[0], burnout_t, lw=1.2)
        ax.grid(alpha=0.3)
    fig.suptitle("Time vs position and velocity in ECI"
                 + (" (dotted line: burnout)" if burnout_t is not None else ""))
    fig.tight_layout()
    return save_figure(fig, path)


def plot_kepler(t, elements, path, *, burnout_t=None):
    """The report's 2x4 grid of classical elements vs time (``orbit.KeplerElements`` history).

    Angular momentum [m^2/s], eccentricity, RAAN, inclination, argument of perigee, true anomaly
    [deg], semi-major axis [km] and period [s] (only where finite, i.e. bound orbits).

    Args:
      t: (n,) time [s].
      elements: ``KeplerElements`` (or any object with its field names) of (n,) arrays, SI/rad.
      path: output PNG.
      burnout_t: optional burnout time [s].
    """
    t = plottable(t)
    el = {k: plottable(getattr(elements, k)) for k in
          ("h_m2ps", "e", "raan_rad", "inc_rad", "argp_rad", "true_anomaly_rad", "a_m", "period_s")}
    period = np.where(np.isfinite(el["period_s"]), el["period_s"], np.nan)
    panels = [
        ("Angular momentum", "h (m$^2$/s)", el["h_m2ps"], None),
        ("Eccentricity", "e (-)", el["e"], None),
        ("Right ascension of the node", "RAAN (deg)", np.rad2deg(el["raan_rad"]), 180.0),
        ("Inclination", "Inclination (deg)", np.rad2deg(el["inc_rad"]), None),
        ("Argument of perigee", "Argument of perigee (deg)", np.rad2deg(el["argp_rad"]), 180.0),
        ("True anomaly", "True anomaly (deg)", np.rad2deg(el["true_anomaly_rad"]), 180.0),
        ("Semi-major axis", "a (km)", el["a_m"] / 1e3, None),
        ("Period (bound orbits)", "Period (s)", period, None),
    ]
    fig = new_figure((16, 7.5))
    axes = fig.subplots(2, 4)
    for ax, (title, label, y, wrap) in zip(axes.flat, panels):
        x = t
        if wrap is not None:  # angles in [0, 360): do not draw the wrap as a vertical line
            x, y = _break_jumps(t, y, wrap)
        if np.isfinite(y).any():
            _line(ax, x, y, lw=1.2)
        else:
            ax.text(0.5, 0.5, "not finite (unbound)", ha="center", va="center",
                    transform=ax.transAxes, color="0.4")
        _mark_burnout(ax, burnout_t)
        _set_time_axis(ax, t)
        ax.set_title(title)
        ax.set_xlabel("Time (s)")
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    fig.suptitle("Time vs Kepler elements (two-body, osculating)"
                 + (" (dotted line: burnout)" if burnout_t is not None else ""))
    fig.tight_layout()
    return save_figure(fig, path)


def display_longitudes(lon_deg):
    """Longitudes for display, shifted by a multiple of 360 so that a track stays continuous.

    A track with no jump over 180 deg in (-180, 180] is returned as is. One that crosses the
    antimeridian but not the Greenwich meridian is shown in [0, 360). One that does both (it
    circles the globe) is returned in (-180, 180] and the caller breaks the line at the jumps.

    Returns:
      (lon_display_deg (n,), offset) with offset 0 or 360 (the window's lower edge is -180 or 0).
    """
    lon = plottable(lon_deg)
    wrapped = (lon + 180.0) % 360.0 - 180.0
    wrapped = np.where(wrapped == -180.0, 180.0, wrapped)
    ok = np.isfinite(wrapped)  # jumps are judged between the finite samples
    if ok.sum() < 2 or np.all(np.abs(np.diff(wrapped[ok])) <= 180.0):
        return wrapped, 0
    shifted = np.mod(wrapped, 360.0)
    if np.all(np.abs(np.diff(shifted[ok])) <= 180.0):
        return shifted, 360
    return wrapped, 0


def _lon_label(x, _pos=None):
    lon = (x + 180.0) % 360.0 - 180.0
    if abs(lon) < 1e-9 or abs(abs(lon) - 180.0) < 1e-9:
        return f"{abs(lon):g}°"
    return f"{abs(lon):g}°{'E' if lon > 0 else 'W'}"


def _lat_label(y, _pos=None):
    if abs(y) < 1e-9:
        return "0°"
    return f"{abs(y):g}°{'N' if y > 0 else 'S'}"


def _tick_step(span):
    for step in (0.1, 0.2, 0.5, 1, 2, 5, 10, 15, 20, 30, 45, 60, 90):
        if span / step <= 9:
            return step
    return 90


# each spent stage's track on ground_track.png (body order from the first spent stage)
BODY_TRACK_COLORS = ("#f57f0c", "#2ca02c", "#9467bd", "#8c564b", "#2e77c2", "#bcbd22")


def plot_ground_track(lat, lon, powered_mask, path, launch=None, landing=None, station=None,
                      *, title="Ground track", latitude="geocentric", bodies=()):
    """Ground track on a plain latitude/longitude grid: longitude on x, latitude on y [deg].

    The powered part is red, the rest blue. The view is zoomed to the track (and the markers) plus a
    margin; a track over the antimeridian is drawn in [0, 360) so it stays continuous, and one that
    circles the globe is broken where it wraps.

    Args:
      lat: (n,) latitude [deg] (geocentric on the sphere, geodetic on WGS 84).
      lon: (n,) longitude [deg], any wrapping.
      powered_mask: (n,) bool, thrust on.
      path: output PNG.
      launch, landing, station: optional ``(lat_deg, lon_deg)`` markers.
      title: figure title.
      latitude: what the latitudes are ("geocentric" or "geodetic"), for the axis label.
      bodies: each spent stage's track, ``(name, lat, lon, impact)`` with ``impact`` its
        ``(lat_deg, lon_deg)`` or None, drawn in its colour (``BODY_TRACK_COLORS``) from its
        separation, with a marker at its impact.
    """
    lat = plottable(lat)
    lon_d, offset = display_longitudes(lon)
    lat = np.where(np.isfinite(lon_d), lat, np.nan)
    lon_d = np.where(np.isfinite(lat), lon_d, np.nan)
    powered = np.asarray(powered_mask, bool)

    def to_display(p):
        la, lo = float(p[0]), float(p[1])
        lo = (lo + 180.0) % 360.0 - 180.0
        if offset:
            lo = lo % 360.0
        return la, lo

    def finite(p):
        return p is not None and bool(np.all(np.isfinite(plottable(p))))

    # The station first and below (a large open square), so a launch site beside it stays seen.
    markers = []
    if finite(station):
        markers.append(("ground station", to_display(station),
                        dict(marker="s", color="darkorange", ms=13, mfc="none", mew=1.5,
                             zorder=4)))
    if finite(launch):
        markers.append(("launch", to_display(launch),
                        dict(marker="^", color="green", mec="k", ms=8, zorder=6)))
    if finite(landing):
        markers.append(("landing", to_display(landing),
                        dict(marker="X", color="black", ms=9, zorder=6)))

    tracks = []  # the spent stages' (name, lat, display lon, impact or None)
    for name, b_lat, b_lon, impact in bodies:
        b_lat = plottable(b_lat)
        b_lon = (np.asarray(b_lon, float) + 180.0) % 360.0 - 180.0
        if offset:
            b_lon = b_lon % 360.0
        tracks.append((name, b_lat, b_lon, to_display(impact) if finite(impact) else None))

    # Zoom: the bounding box of the track and markers, a margin, a reasonable aspect ratio.
    all_lat = np.concatenate([lat, [m[1][0] for m in markers]]
                             + [t[1] for t in tracks] + [[t[3][0]] for t in tracks if t[3]])
    all_lon = np.concatenate([lon_d, [m[1][1] for m in markers]]
                             + [t[2] for t in tracks] + [[t[3][1]] for t in tracks if t[3]])
    ok = np.isfinite(all_lat) & np.isfinite(all_lon)
    if not ok.any():  # nothing to zoom to: the whole world
        all_lat, all_lon, ok = np.array([-90.0, 90.0]), np.array([-180.0, 180.0]), np.ones(2, bool)
    lat0, lat1 = float(all_lat[ok].min()), float(all_lat[ok].max())
    lon0, lon1 = float(all_lon[ok].min()), float(all_lon[ok].max())
    pad = max(0.12 * max(lat1 - lat0, lon1 - lon0), 0.15)
    lat0, lat1, lon0, lon1 = lat0 - pad, lat1 + pad, lon0 - pad, lon1 + pad
    lat_mid = 0.5 * (lat0 + lat1)
    coslat = max(math.cos(math.radians(np.clip(lat_mid, -80.0, 80.0))), 0.17)
    box_ratio = 1.6  # target width / height of the map, in ground distance
    w, h = (lon1 - lon0) * coslat, lat1 - lat0
    if w / h < box_ratio:
        extra = (box_ratio * h / coslat - (lon1 - lon0)) / 2
        lon0, lon1 = lon0 - extra, lon1 + extra
    else:
        extra = (w / box_ratio - h) / 2
        lat0, lat1 = lat0 - extra, lat1 + extra
    if lat1 - lat0 > 180.0:
        lat0, lat1 = -90.0, 90.0
    elif lat0 < -90.0:
        lat0, lat1 = -90.0, lat1 - 90.0 - lat0
    elif lat1 > 90.0:
        lat0, lat1 = lat0 - (lat1 - 90.0), 90.0
    if lon1 - lon0 >= 360.0:  # circles the globe: the whole window
        lon0 = -180.0 if offset == 0 else 0.0
        lon1 = lon0 + 360.0

    fig = new_figure((10, 6.6))
    ax = fig.add_subplot()
    la, lo = _break_jumps(lat, lon_d, 180.0)  # break where the longitude wraps
    ax.plot(lo, la, color=COAST_COLOR, lw=1.6, label="coast")
    k = _last_powered(powered)
    if k is not None:
        la, lo = _break_jumps(np.where(powered, lat, np.nan)[:k + 1], lon_d[:k + 1], 180.0)
        ax.plot(lo, la, color=POWERED_COLOR, lw=2.4, label="powered")
    for name, (la, lo), style in markers:
        ax.plot([lo], [la], ls="none", label=name, **style)
    for i, (name, b_lat, b_lon, impact) in enumerate(tracks):
        color = BODY_TRACK_COLORS[i % len(BODY_TRACK_COLORS)]
        la, lo = _break_jumps(b_lat, b_lon, 180.0)
        ax.plot(lo, la, color=color, lw=1.4, ls="-.", label=f"{name} (spent)")
        if impact is not None:
            ax.plot([impact[1]], [impact[0]], ls="none", marker="X", color=color, mec="k",
                    ms=8, zorder=6, label=f"{name} impact")

    ax.set_xlim(lon0, lon1)
    ax.set_ylim(lat0, lat1)
    ax.set_aspect(1.0 / coslat, adjustable="box")
    step = _tick_step(max(lon1 - lon0, (lat1 - lat0) * 1.0))
    ax.xaxis.set_major_locator(MultipleLocator(step))
    ax.yaxis.set_major_locator(MultipleLocator(step))
    ax.xaxis.set_major_formatter(FuncFormatter(_lon_label))
    ax.yaxis.set_major_formatter(FuncFormatter(_lat_label))
    ax.grid(True, color="0.8", lw=0.6)
    ax.axhline(0.0, color="0.6", lw=0.8)  # equator
    for lon_special in (-180.0, 0.0, 180.0, 360.0):
        if lon0 < lon_special < lon1:
            ax.axvline(lon_special, color="0.6", lw=0.8)
    ax.set_xlabel("Longitude (deg)")
    ax.set_ylabel(f"Latitude (deg, {latitude})")
    ax.set_title(title)
    if not np.isfinite(lat).any():
        _no_data(ax, "no finite position to draw")
    ax.legend(loc="best", fontsize=9, framealpha=0.9)
    fig.tight_layout()
    return save_figure(fig, path)


def _sphere(ax, radius_km, view_dir=None):
    """A light surface plus a 15-degree graticule of the sphere; with ``view_dir`` (unit vector
    towards the camera) only the graticule on the visible hemisphere is drawn."""
    u = np.deg2rad(np.linspace(-180.0, 180.0, 73))
    v = np.deg2rad(np.linspace(-90.0, 90.0, 37))
    lon_g, lat_g = np.meshgrid(u, v)
    ax.plot_surface(radius_km * np.cos(lat_g) * np.cos(lon_g),
                    radius_km * np.cos(lat_g) * np.sin(lon_g), radius_km * np.sin(lat_g),
                    color="lightsteelblue", alpha=0.3, linewidth=0, shade=False, zorder=0)
    s = np.deg2rad(np.linspace(-180.0, 180.0, 361))

    def line(lat, lon):
        p = np.stack([np.cos(lat) * np.cos(lon), np.cos(lat) * np.sin(lon),
                      np.sin(lat) * np.ones_like(lon)], -1)
        if view_dir is not None:
            p[p @ np.asarray(view_dir) < 0.0] = np.nan
        ax.plot(*(radius_km * p.T), color="slategray", lw=0.45, alpha=0.7, zorder=1)

    for lat_line in np.arange(-75.0, 90.0, 15.0):  # parallels
        line(np.deg2rad(lat_line), s)
    for lon_line in np.arange(-180.0, 180.0, 15.0):  # meridians
        line(s[90:271] * 1.0, np.deg2rad(lon_line) * np.ones(181))


def _set_equal_3d(ax, center, half):
    ax.set_xlim(center[0] - half, center[0] + half)
    ax.set_ylim(center[1] - half, center[1] + half)
    ax.set_zlim(center[2] - half, center[2] + half)
    ax.set_box_aspect((1, 1, 1))


def _bisector(r_km):
    """Unit vector halfway (in angle) between the first and last positions (or the first one)."""
    a = r_km[0] / np.linalg.norm(r_km[0])
    b = r_km[-1] / np.linalg.norm(r_km[-1])
    m = a + b
    return m / np.linalg.norm(m) if np.linalg.norm(m) > 1e-6 else a


def _view_direction(r_km):
    """Camera direction: mostly along the normal of the launch-landing plane (so the arc shows its
    height above the limb), tilted 45 deg towards the launch-landing bisector."""
    m_hat = _bisector(r_km)
    n = np.cross(r_km[0], r_km[-1])
    if np.linalg.norm(n) < 1e-6 * np.linalg.norm(r_km[0]) ** 2:
        d = m_hat
    else:
        n = n / np.linalg.norm(n)
        d = math.cos(math.radians(45.0)) * n + math.sin(math.radians(45.0)) * m_hat
    d = d / np.linalg.norm(d)
    return d


def plot_trajectory_3d(r_ecef, powered_mask, path, *, title="Trajectory in ECEF",
                       end_label="landing", bodies=()):
    """The 3-D trajectory in ECEF [km] over the spherical Earth, equal scale on every axis.

    Left: the whole Earth (as in the report, +-8000 km), viewed obliquely to the trajectory's
    plane. Right: a true-scale side view in the launch-landing plane (the track projected on it,
    the Earth's surface as the circle of radius R), zoomed to the track.

    Args:
      r_ecef: (n, 3) ECEF position [m].
      powered_mask: (n,) bool, thrust on (drawn red).
      path: output PNG.
      title: figure title.
      end_label: what the last point is called ("landing", or e.g. "end of flight").
      bodies: each spent stage's ``(name, r_ecef (m, 3) [m])`` from its separation, dash-dotted
        in its colour (``BODY_TRACK_COLORS``) in both views.
    """
    re_km = R_EARTH_M / 1e3
    spent = []
    for name, rb in bodies:
        rb = plottable(np.asarray(rb, float) / 1e3)
        rb = rb[np.all(np.isfinite(rb), axis=1)] if rb.ndim == 2 else rb[:0]
        if len(rb) >= 2:
            spent.append((name, rb))
    r = plottable(np.asarray(r_ecef, float) / 1e3)
    ok = np.all(np.isfinite(r), axis=1)
    powered = np.asarray(powered_mask, bool)[ok]
    r = r[ok]
    empty = not len(r)
    if empty:  # nothing finite to draw: the Earth alone, seen from above the equator
        r, powered = np.array([[re_km, 0.0, 0.0]]), np.zeros(1, bool)
    k = _last_powered(powered)
    d = _view_direction(r)
    azim = math.degrees(math.atan2(d[1], d[0]))
    elev = float(np.clip(math.degrees(math.asin(np.clip(d[2], -1.0, 1.0))), -30.0, 30.0))
    d = np.array([math.cos(math.radians(elev)) * math.cos(math.radians(azim)),
                  math.cos(math.radians(elev)) * math.sin(math.radians(azim)),
                  math.sin(math.radians(elev))])

    fig = new_figure((15, 7))
    ax = fig.add_subplot(1, 2, 1, projection="3d")
    ax.computed_zorder = False  # draw in call order: Earth, then the track facing the viewer
    _sphere(ax, re_km, d)
    ax.plot(r[:, 0], r[:, 1], r[:, 2], color=COAST_COLOR, lw=2.0, zorder=3, label="coast")
    if k is not None:
        ax.plot(r[:k + 1, 0], r[:k + 1, 1], r[:k + 1, 2], color=POWERED_COLOR, lw=2.8,
                zorder=4, label="powered")
    if not empty:
        ax.plot(*r[0], marker="^", color="green", ls="none", zorder=5, label="launch")
        ax.plot(*r[-1], marker="X", color="black", ls="none", zorder=5, label=end_label)
    for i, (name, rb) in enumerate(spent):
        ax.plot(rb[:, 0], rb[:, 1], rb[:, 2], color=BODY_TRACK_COLORS[i % len(BODY_TRACK_COLORS)],
                lw=1.4, ls="-.", zorder=3, label=f"{name} (spent)")
    _set_equal_3d(ax, (0.0, 0.0, 0.0), 8000.0)
    ax.view_init(elev=elev, azim=azim)
    ax.set_xlabel("X (km)")
    ax.set_ylabel("Y (km)")
    ax.set_zlabel("Z (km)")
    ax.tick_params(labelsize=8)
    ax.set_title("ECEF, whole Earth")
    ax.legend(loc="upper left", fontsize=8)

    # Side view: in-plane axes e1 (to the middle of the track), e2 (along the track).
    ax2 = fig.add_subplot(1, 2, 2)
    e1 = _bisector(r)
    chord = r[-1] - r[0]
    e2 = chord - (chord @ e1) * e1
    if np.linalg.norm(e2) < 1e-9:
        e2 = np.cross(e1, [0.0, 0.0, 1.0]) if abs(e1[2]) < 0.9 else np.cross(e1, [1.0, 0.0, 0.0])
    e2 = e2 / np.linalg.norm(e2)
    x, y = r @ e2, r @ e1  # along-track, radial-ish

    def surface(xv):
        return np.sqrt(np.maximum(re_km**2 - np.minimum(np.abs(xv), re_km) ** 2, 0.0))

    # Limits: the track plus margins, widened to a landscape box (the height stays true scale).
    x0, x1 = float(x.min()), float(x.max())
    x0, x1 = x0 - 0.05 * (x1 - x0), x1 + 0.05 * (x1 - x0)
    for _ in range(4):
        w = x1 - x0
        y_top = float(y.max()) + 0.1 * max(w, float(y.max() - y.min()), 1.0)
        y_bot = min(float(y.min()), float(surface(x0)), float(surface(x1))) - 0.05 * max(w, 1.0)
        h = y_top - y_bot
        if w < 1.6 * h:
            x0, x1 = x0 - (1.6 * h - w) / 2, x1 + (1.6 * h - w) / 2
        else:
            break
    xe = np.linspace(x0, x1, 400)
    ax2.fill_between(xe, surface(xe), y_bot, color="lightsteelblue", alpha=0.5, lw=0,
                     label="Earth (sphere)")
    ax2.plot(xe, surface(xe), color="slategray", lw=0.8)
    ax2.plot(x, y, color=COAST_COLOR, lw=1.8, label="coast")
    if k is not None:
        ax2.plot(x[:k + 1], y[:k + 1], color=POWERED_COLOR, lw=2.6, label="powered")
    if not empty:
        ax2.plot(x[0], y[0], "^", color="green", label="launch")
        ax2.plot(x[-1], y[-1], "X", color="black", label=end_label)
    else:
        _no_data(ax2, "no finite position to draw")
    for i, (name, rb) in enumerate(spent):
        ax2.plot(rb @ e2, rb @ e1, color=BODY_TRACK_COLORS[i % len(BODY_TRACK_COLORS)], lw=1.3,
                 ls="-.", label=f"{name} (spent)")
    ax2.set_xlim(x0, x1)
    ax2.set_ylim(y_bot, y_top)
    ax2.set_aspect("equal", adjustable="box")
    ax2.set_xlabel("Along the launch-landing plane (km)")
    ax2.set_ylabel("From the centre, towards mid-track (km)")
    ax2.set_title("Side view, true scale")
    ax2.grid(alpha=0.3)
    ax2.legend(loc="best", fontsize=8, ncol=3)
    fig.suptitle(title)
    fig.subplots_adjust(left=0.02, right=0.97, bottom=0.08, top=0.9, wspace=0.15)
    return save_figure(fig, path)


def plot_tracking(t, az_deg, el_deg, path, windows=None, *, title=None, slant_range_m=None):
    """Azimuth, elevation and (given) slant range of the ground-station antenna vs time,
    visibility shaded.

    Args:
      t: (n,) time [s].
      az_deg: (n,) azimuth, clockwise from north [deg], [0, 360).
      el_deg: (n,) elevation above the local horizontal [deg].
      path: output PNG.
      windows: optional list of ``(rise_s, set_s)`` visibility windows, shaded on every panel.
      title: figure title.
      slant_range_m: optional (n,) distance from the station [m], a third panel [km].
    """
    t = plottable(t)
    panels = 3 if slant_range_m is not None else 2
    fig = new_figure((10, 7 if panels == 2 else 9.5))
    axs = fig.subplots(panels, 1, sharex=True)
    ax_az, ax_el = axs[0], axs[1]
    x, y = _break_jumps(t, plottable(az_deg), 180.0)
    ax_az.plot(x, y, lw=1.3)
    ax_az.set_ylabel("Azimuth (deg)")
    ax_az.set_ylim(0.0, 360.0)
    ax_az.yaxis.set_major_locator(MultipleLocator(90))
    ax_el.plot(t, plottable(el_deg), lw=1.3)
    ax_el.axhline(0.0, color="k", lw=0.9, label="horizon (elevation 0)")
    ax_el.set_ylabel("Elevation (deg)")
    if panels == 3:
        rng = plottable(slant_range_m) / 1e3
        ax_r = axs[2]
        if np.isfinite(rng).any():
            _line(ax_r, t, rng, lw=1.3)
        else:
            _no_data(ax_r)
        ax_r.set_ylabel("Slant range (km)")
        ax_r.ticklabel_format(useOffset=False, axis="y")
    axs[-1].set_xlabel("Time (s)")
    for i, (rise, set_) in enumerate(windows or []):
        for ax in axs:
            ax.axvspan(rise, set_, color="tab:green", alpha=0.12, lw=0,
                       label="visible" if (i == 0 and ax is ax_el) else None)
    for ax in axs:
        ax.grid(alpha=0.3)
        _set_time_axis(ax, t)
    ax_el.legend(loc="best", fontsize=9)
    fig.suptitle(title or ("Azimuth, elevation and slant range of the tracking antenna"
                           if panels == 3 else "Azimuth and elevation of the tracking antenna"))
    fig.tight_layout()
    return save_figure(fig, path)


def _time_series(t, y, path, *, mark, mark_label, ylabel, title, legend_loc, burnout_t,
                 ylim_bottom=None, more_marks=(), more_lines=()):
    """One quantity against time, with an optional marked point (and ``more_marks``: (t, y,
    label, colour) tuples; ``more_lines``: (t, y, label, colour) curves, e.g. spent stages) and
    the burnout line (a mark or burnout time that is not finite is left out)."""
    t, y = plottable(t), plottable(y)
    fig = new_figure((9, 5.5))
    ax = fig.add_subplot()
    if np.isfinite(y).any():
        _line(ax, t, y, lw=1.3)
    else:
        _no_data(ax)
    for tl, yl, label, color in more_lines:
        tl, yl = plottable(tl), plottable(yl)
        if np.isfinite(yl).any():
            ax.plot(tl, yl, color=color, lw=1.2, ls="-.", label=label)
            t = np.concatenate([t, tl])
            y = np.concatenate([y, yl])
    _mark_burnout(ax, burnout_t)
    shown = mark is not None and bool(np.all(np.isfinite(plottable(mark))))
    if shown:
        ax.plot([mark[0]], [mark[1]], "o", color="tab:red", label=mark_label, zorder=5)
    for tm, ym, label, color in more_marks:
        if np.all(np.isfinite(plottable([tm, ym]))):
            ax.plot([tm], [ym], "o", color=color, label=label, zorder=5)
            shown = True
    if shown or more_lines or (burnout_t is not None and np.isfinite(burnout_t)):
        ax.legend(loc=legend_loc)
    _set_time_axis(ax, t)
    if ylim_bottom is not None:
        top = np.nanmax(y) if np.isfinite(y).any() else 1.0
        ax.set_ylim(bottom=ylim_bottom, top=max(float(top) * 1.05, ylim_bottom + 1e-3))
    ax.set_xlabel("Time (s)")
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    return save_figure(fig, path)


def ascent_peak(t, q, apogee_time_s):
    """(t_s, q) of the largest sample of ``q`` before the apogee (the ascent's peak), or None."""
    t, q = plottable(t), plottable(q)
    before = np.isfinite(q) & np.isfinite(t) & (t <= apogee_time_s)
    if not np.isfinite(apogee_time_s) or not before.any():
        return None
    i = int(np.flatnonzero(before)[np.argmax(q[before])])
    return float(t[i]), float(q[i])


def plot_dynamic_pressure(t, q, path, max_q=None, *, burnout_t=None, apogee_time_s=None):
    """Dynamic pressure vs time [kPa], with the maximum marked and, given the apogee time, the
    ascent's peak (the largest sample before the apogee) too.

    Args:
      t: (n,) time [s].
      q: (n,) dynamic pressure [Pa].
      path: output PNG.
      max_q: optional ``(t_s, q_pa)`` of the maximum.
      burnout_t: optional burnout time [s].
      apogee_time_s: optional time of the apogee [s].
    """
    mark = label = None
    if max_q is not None:
        tq, qq = float(max_q[0]), float(max_q[1])
        mark, label = (tq, qq / 1e3), f"max q {qq / 1e3:.1f} kPa at {tq:.2f} s"
    more = []
    peak = ascent_peak(t, q, apogee_time_s) if apogee_time_s is not None else None
    if peak is not None and (max_q is None or abs(peak[0] - float(max_q[0])) > 1e-6):
        more.append((peak[0], peak[1] / 1e3,
                     f"ascent peak {peak[1] / 1e3:.1f} kPa at {peak[0]:.2f} s", "tab:orange"))
    return _time_series(t, np.asarray(q, float) / 1e3, path, mark=mark, mark_label=label,
                        ylabel="Dynamic pressure (kPa)", title="Dynamic pressure variation",
                        legend_loc="upper center", burnout_t=burnout_t, more_marks=more)


def plot_altitude(t, alt, path, apogee=None, *, burnout_t=None, dense=None, bodies=()):
    """Altitude (above the sphere, or the WGS 84 ellipsoid) vs time [km], with the apogee marked.

    Args:
      t: (n,) time [s].
      alt: (n,) altitude [m].
      path: output PNG.
      apogee: optional ``(t_s, h_km)`` of the apogee (kilometres, as the report prints it).
      burnout_t: optional burnout time [s].
      dense: optional ``(t_s, alt_m)`` of the dense output between the samples (e.g.
        ``NominalResult.dense_altitude``), drawn instead of straight lines between them.
      bodies: each spent stage's ``(name, t_s, alt_m)`` from its separation, in its colour
        (``BODY_TRACK_COLORS``).
    """
    mark = label = None
    if apogee is not None:
        ta, ha = float(apogee[0]), float(apogee[1])
        mark, label = (ta, ha), f"apogee {ha:.1f} km at {ta:.2f} s"
    if dense is not None:
        t, alt = dense
    return _time_series(t, np.asarray(alt, float) / 1e3, path, mark=mark, mark_label=label,
                        ylabel="Altitude (km)", title="Altitude variation",
                        legend_loc="lower center", burnout_t=burnout_t, ylim_bottom=0.0,
                        more_lines=[(tb, np.asarray(ab, float) / 1e3, f"{name} (spent)",
                                     BODY_TRACK_COLORS[i % len(BODY_TRACK_COLORS)])
                                    for i, (name, tb, ab) in enumerate(bodies)])


def plot_thrust(t_thrust, thrust_n, t_mass, mass_kg, path, events=()):
    """Thrust and mass against time (two panels), the events marked on both.

    Args:
      t_thrust, thrust_n: (k,) the thrust delivered [N] (a jump drawn as two points at one time).
      t_mass, mass_kg: (k,) the vehicle's mass [kg].
      path: output PNG.
      events: the ``events`` of the nominal JSON (``name``, ``time_s``), a vertical line each.
    """
    fig = new_figure((11, 8))
    ax_f, ax_m = fig.subplots(2, 1, sharex=True)
    tf, f = plottable(t_thrust), plottable(thrust_n)
    tm, m = plottable(t_mass), plottable(mass_kg)
    for ax, x, y in ((ax_f, tf, f / 1e3), (ax_m, tm, m)):
        if np.isfinite(x).any() and np.isfinite(y).any():
            _line(ax, x, y, lw=1.4, color=POWERED_COLOR if ax is ax_f else COAST_COLOR)
        else:
            _no_data(ax)
        ax.grid(alpha=0.3)
    colors = ("tab:green", "tab:purple", "tab:orange", "tab:brown", "tab:pink", "tab:olive",
              "tab:cyan", "0.4")
    seen = {}
    for e in events:
        te = e.get("time_s")
        if te is None or not np.isfinite(te):
            continue
        c = seen.setdefault(e["name"], colors[len(seen) % len(colors)])
        for ax in (ax_f, ax_m):
            ax.axvline(te, color=c, lw=0.9, ls="--", zorder=0,
                       label=f"{e['name']} {te:.2f} s" if ax is ax_f else None)
    span = np.concatenate([tf[np.isfinite(tf)], tm[np.isfinite(tm)]])
    note = ""
    if span.size:
        _set_time_axis(ax_m, span)
        # a burn that is a small part of the flight: the figure shows the powered phase
        powered = [e["time_s"] for e in events if e.get("time_s") is not None
                   and np.isfinite(e["time_s"]) and e["name"].rsplit(".", 1)[-1]
                   in ("ignition", "burnout", "separation", "exit", "liftoff")]
        lit = tf[np.isfinite(tf) & np.isfinite(f) & (f > 0)]
        t_on = max(powered + ([float(lit.max())] if lit.size else []), default=0.0)
        t_end = float(span.max())
        if 0.0 < t_on < 0.4 * t_end:
            ax_m.set_xlim(float(span.min()), 1.25 * t_on)
            note = f" (the first {1.25 * t_on:.3g} s of {t_end:.4g} s: no thrust after)"
    ax_f.set_ylabel("Thrust (kN)")
    ax_f.set_title("Thrust delivered (the pressure term included)" + note)
    ax_m.set_ylabel("Mass (kg)")
    ax_m.set_title("Mass of the vehicle")
    ax_m.set_xlabel("Time (s)")
    ax_f.set_ylim(bottom=0.0)
    if seen:
        ax_f.legend(loc="upper right", fontsize=8)
    fig.suptitle("Thrust and mass against time, with the flight's events")
    fig.tight_layout()
    return save_figure(fig, path)


# ---------------------------------------------------------------------------------------------
# The air along the flight: density, Mach number, cd; the wind profile
# ---------------------------------------------------------------------------------------------


def _positive(x):
    """``plottable(x)`` with values <= 0 also left out (for a logarithmic axis)."""
    x = plottable(x)
    with np.errstate(invalid="ignore"):
        x[~(x > 0.0)] = np.nan
    return x


def _log_axis(ax, *ys, axis="y"):
    """A logarithmic ``axis`` when any of ``ys`` has a positive finite value (else it stays
    linear, so matplotlib has nothing to warn about)."""
    if any(np.isfinite(_positive(y)).any() for y in ys):
        (ax.set_yscale if axis == "y" else ax.set_xscale)("log")
        return True
    return False


def plot_density(t, alt_m, density_kgpm3, path, *, burnout_t=None, model=None):
    """Air density met along the flight (the atmosphere model's, ``density_scale`` included):
    against time and against altitude, logarithmic where there is air.

    Args:
      t: (n,) time [s].
      alt_m: (n,) altitude of each sample [m].
      density_kgpm3: (n,) density at each sample [kg/m^3] (0 where there is no air).
      path: output PNG.
      burnout_t: optional burnout time [s].
      model: optional name of the atmosphere model, for the title.
    """
    t, alt, rho = plottable(t), plottable(np.asarray(alt_m, float) / 1e3), _positive(density_kgpm3)
    fig = new_figure((14, 5.5))
    ax_t, ax_h = fig.subplots(1, 2)
    if np.isfinite(rho).any():
        _line(ax_t, t, rho, lw=1.3)
        _log_axis(ax_t, rho)
        ok = np.isfinite(rho) & np.isfinite(alt)
        if ok.any():
            _line(ax_h, rho, alt, lw=1.3)
            _log_axis(ax_h, rho, axis="x")
        else:
            _no_data(ax_h)
    else:
        _no_data(ax_t, "no air along the flight")
        _no_data(ax_h, "no air along the flight")
    _mark_burnout(ax_t, burnout_t)
    _set_time_axis(ax_t, t)
    ax_t.set_xlabel("Time (s)")
    ax_t.set_ylabel("Density (kg/m$^3$)")
    ax_t.set_title("Density along the flight")
    ax_h.set_xlabel("Density (kg/m$^3$)")
    ax_h.set_ylabel("Altitude (km)")
    ax_h.set_title("Density against altitude (ascent and descent)")
    for ax in (ax_t, ax_h):
        ax.grid(alpha=0.3, which="both")
    if burnout_t is not None and np.isfinite(burnout_t):
        ax_t.legend(loc="best")
    fig.suptitle("Air density met by the vehicle" + (f" ({model} atmosphere)" if model else ""))
    fig.tight_layout()
    return save_figure(fig, path)


def plot_mach(t, mach, path, *, burnout_t=None):
    """Mach number along the flight: air-relative speed over the atmosphere model's speed of
    sound, with its maximum marked and Mach 1 drawn.

    Args:
      t: (n,) time [s].
      mach: (n,) Mach number (not finite where the model has no temperature, e.g. no air).
      path: output PNG.
      burnout_t: optional burnout time [s].
    """
    t, m = plottable(t), plottable(mach)
    ok = np.isfinite(t) & np.isfinite(m)
    mark = label = None
    if ok.any():
        i = int(np.flatnonzero(ok)[np.argmax(m[ok])])
        mark, label = (float(t[i]), float(m[i])), f"max Mach {m[i]:.2f} at {t[i]:.2f} s"
    path = _time_series(t, m, path, mark=mark, mark_label=label, ylabel="Mach number (-)",
                        title="Mach number along the flight (speed relative to the air)",
                        legend_loc="best", burnout_t=burnout_t, ylim_bottom=0.0)
    return path


def plot_cd(t, mach, cd, path, *, table=None, burnout_t=None):
    """Drag coefficient along the flight (cd(Mach) of the ``[aerodynamics]`` table, times
    ``cd_scale``): against time, and against Mach with the table's nodes.

    Args:
      t: (n,) time [s].
      mach: (n,) Mach number at each sample.
      cd: (n,) drag coefficient in force at each sample [-].
      path: output PNG.
      table: optional ``(mach_nodes, cd_nodes)`` of the table (as given, before ``cd_scale``).
      burnout_t: optional burnout time [s].
    """
    t, m, c = plottable(t), plottable(mach), plottable(cd)
    fig = new_figure((14, 5.5))
    ax_t, ax_m = fig.subplots(1, 2)
    _time_panel(ax_t, t, c, "cd (-)", "Drag coefficient along the flight", burnout_t, lw=1.3)
    ok = np.isfinite(m) & np.isfinite(c)
    if ok.any():
        ax_m.plot(m[ok], c[ok], ".", ms=3, color="tab:blue", label="along the flight")
    if table is not None:
        tm, tc = plottable(table[0]), plottable(table[1])
        if (np.isfinite(tm) & np.isfinite(tc)).any():
            ax_m.plot(tm, tc, "o--", color="0.4", ms=5, lw=0.9, label="table nodes (cd_scale 1)")
    if not ok.any() and table is None:
        _no_data(ax_m)
    ax_m.set_xlabel("Mach number (-)")
    ax_m.set_ylabel("cd (-)")
    ax_m.set_title("cd against Mach")
    if ax_m.get_legend_handles_labels()[0]:
        ax_m.legend(loc="best", fontsize=9)
    for ax in (ax_t, ax_m):
        ax.grid(alpha=0.3)
    if burnout_t is not None and np.isfinite(burnout_t):
        ax_t.legend(loc="best")
    fig.suptitle("Drag coefficient cd(Mach)")
    fig.tight_layout()
    return save_figure(fig, path)


def plot_wind(altitude_m, east_mps, north_mps, path, *, member=0, top_m=None, title=None):
    """The wind profile (east and north components against altitude) and its hodograph.

    Linear between the nodes, the end values held above and below them (drawn dashed up to
    ``top_m``). An ensemble's other members are drawn thin and grey behind the member flown.

    Args:
      altitude_m: (n,) node altitudes [m].
      east_mps, north_mps: (n,) or (members, n) wind toward the east / north [m/s], as flown
        (scale and direction applied).
      path: output PNG.
      member: the member flown (drawn in colour).
      top_m: optional altitude up to which the held top value is drawn (e.g. the apogee) [m].
      title: figure title.
    """
    z = plottable(np.asarray(altitude_m, float) / 1e3)
    east = np.atleast_2d(plottable(east_mps))
    north = np.atleast_2d(plottable(north_mps))
    member = int(np.clip(member, 0, east.shape[0] - 1))
    fig = new_figure((14, 6.2))
    ax_p, ax_h = fig.subplots(1, 2, gridspec_kw={"width_ratios": [1.1, 1]})
    top = None if top_m is None else float(plottable([top_m])[0]) / 1e3
    z_ok = z[np.isfinite(z)]
    for k in range(east.shape[0]):
        if k == member:
            continue
        ax_p.plot(east[k], z, color="0.75", lw=0.7, zorder=1)
        ax_p.plot(north[k], z, color="0.75", lw=0.7, ls="--", zorder=1)
        ax_h.plot(east[k], north[k], color="0.75", lw=0.7, zorder=1)
    e, n = east[member], north[member]
    ax_p.plot(e, z, "o-", color="tab:red", ms=3, lw=1.4, label="east (toward)", zorder=3)
    ax_p.plot(n, z, "s-", color="tab:blue", ms=3, lw=1.4, label="north (toward)", zorder=3)
    if z_ok.size and top is not None and np.isfinite(top) and top > z_ok.max():
        j = int(np.nanargmax(z))
        span = max(float(z_ok.max() - z_ok.min()), 1e-3)
        shown = min(top, float(z_ok.max()) + 0.2 * span)  # the profile stays readable
        for comp, color in ((e, "tab:red"), (n, "tab:blue")):
            ax_p.plot([comp[j], comp[j]], [z[j], shown], color=color, lw=1.0, ls=":", zorder=2)
        ax_p.set_ylim(top=shown)
        ax_p.text(0.02, 0.98, f"dotted: the top values held above {z_ok.max():g} km (the "
                  f"flight reaches {top:.4g} km)", transform=ax_p.transAxes, va="top",
                  fontsize=8, color="0.3")
    ax_p.axvline(0.0, color="0.6", lw=0.8)
    ax_p.set_xlabel("Wind speed component (m/s)")
    ax_p.set_ylabel("Altitude (km)")
    ax_p.set_title("Wind profile" + (f" (member {member} of {east.shape[0]}; others grey)"
                                     if east.shape[0] > 1 else ""))
    ax_p.legend(loc="lower right", fontsize=9)
    ok = np.isfinite(e) & np.isfinite(n)
    if ok.any():
        ax_h.plot(e, n, "-", color="tab:purple", lw=1.4, zorder=3)
        sc = ax_h.scatter(e[ok], n[ok], c=z[ok] if np.isfinite(z[ok]).all() else None, s=22,
                          cmap="viridis", zorder=4)
        if np.isfinite(z[ok]).all():
            fig.colorbar(sc, ax=ax_h, label="Altitude (km)")
        idx = np.flatnonzero(ok)
        for i in idx[::max(1, len(idx) // 8)]:
            if np.isfinite(z[i]):
                ax_h.annotate(f"{z[i]:g} km", (e[i], n[i]), textcoords="offset points",
                              xytext=(4, 4), fontsize=7, color="0.25")
    else:
        _no_data(ax_h)
    ax_h.plot([0.0], [0.0], "k+", ms=10)
    ax_h.set_aspect("equal", adjustable="datalim")
    ax_h.set_xlabel("East (m/s)")
    ax_h.set_ylabel("North (m/s)")
    ax_h.set_title("Hodograph (the tip of the wind vector with altitude)")
    for ax in (ax_p, ax_h):
        ax.grid(alpha=0.3)
    fig.suptitle(title or "Wind relative to the ground (velocity of the air, toward)")
    fig.tight_layout()
    return save_figure(fig, path)
