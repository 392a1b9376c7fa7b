"""Map figures of many flights: ``footprint.png``, ``histograms.png``, ``sweep.png``, ``iip.png``.

Built like every rocketjax figure (``plots.new_figure``: a ``Figure`` on an Agg canvas). Points are
drawn in longitude/latitude degrees with a km scale bar, or on the whole plate carree world when
they span more than 60 deg of longitude or 40 of latitude.
"""

from __future__ import annotations

import math

import numpy as np
from matplotlib.ticker import FuncFormatter, MaxNLocator

from rocketjax.analysis.footprint_stats import PERCENTILES, local_map
from rocketjax.core.common import DEG, R_EARTH_KM, is_landed
from rocketjax.io.plots import _lat_label, _lon_label, new_figure, save_figure

__all__ = [
    "MAX_PLOT_POINTS",
    "add_scale_bar",
    "is_wide",
    "set_map_axes",
    "display_lon",
    "plot_footprint",
    "BODY_COLORS",
    "plot_histograms",
    "INPUT_LABELS",
    "input_label",
    "plot_sweep",
    "plot_iip",
    "draw_zones",
]

MAX_PLOT_POINTS = 20000  # footprint.png draws at most this many landed samples (a fixed subset)
MIN_MAP_SPAN_DEG = 0.02  # a local map spans at least this much (about 2 km), e.g. no dispersion
MIN_LOCAL_SPAN_KM = 1.0  # the along/across-track panel spans at least this much

COLORS = {("mc", 1): "tab:red", ("mc", 2): "tab:orange", ("mc", 3): "goldenrod",
          ("linear", 1): "navy", ("linear", 2): "royalblue", ("linear", 3): "deepskyblue"}
# The ellipses of --probability P after the 1, 2, 3-sigma ones: one colour each, told apart
# from the first three and from the other method's (warm for Monte Carlo, cool for linear).
EXTRA_COLORS = {"mc": ("tab:purple", "tab:brown", "tab:pink", "darkred", "olive", "magenta"),
                "linear": ("tab:green", "tab:cyan", "darkslategray", "lime", "slateblue",
                           "teal")}

# Each spent stage's colour on footprint.png, in body order from the first spent stage (the hues
# of its layer in footprint.kml, io.products)
BODY_COLORS = ("#f57f0c", "#2ca02c", "#9467bd", "#8c564b", "#2e77c2", "#bcbd22")

# Readable names and units of the keys that can be dispersed or swept, for axis labels.
INPUT_LABELS = {
    "latitude_deg": ("launch latitude", "deg"), "longitude_deg": ("launch longitude", "deg"),
    "altitude_m": ("launch altitude", "m"), "speed_mps": ("launch speed", "m/s"),
    "azimuth_deg": ("launch azimuth", "deg"), "elevation_deg": ("launch elevation", "deg"),
    "cd": ("drag coefficient cd", "-"), "reference_area_m2": ("reference area", "m$^2$"),
    "exhaust_velocity_mps": ("exhaust velocity", "m/s"),
    "initial_mass_kg": ("initial mass", "kg"), "fuel_mass_kg": ("fuel mass", "kg"),
    "mass_flow_kgps": ("mass flow", "kg/s"), "density_scale": ("density scale factor", "-"),
    "cd_scale": ("cd scale factor", "-"), "wind_scale": ("wind scale factor", "-"),
    "wind_direction_deg": ("wind direction turned", "deg"),
    "wind_member": ("wind ensemble member", "index"),
}


def input_label(key, suffix="") -> str:
    """A key's axis label with its unit: ``launch azimuth [deg]`` (``suffix`` after the name,
    e.g. " flown"); the key itself for one not in ``INPUT_LABELS``."""
    name, unit = INPUT_LABELS.get(key, (key, None))
    return f"{name}{suffix}" + (f" [{unit}]" if unit else "")


def ellipse_label(method, sigma, probability) -> str:
    """How an ellipse is named in the figures and the map files."""
    return f"{method} {sigma:.6g}-sigma ({100 * probability:.{_percent_digits(probability)}f} %)"


def _percent_digits(probability) -> int:
    """Decimals that show a probability in per cent without rounding it to 100 (99.9, 99.99)."""
    d = 1
    while d < 6 and round(100 * probability, d) >= 100.0:
        d += 1
    return d


def _nice_length(x):
    """A 1-2-5 number close below ``x``."""
    if x <= 0:
        return 1.0
    p = 10 ** math.floor(math.log10(x))
    for m in (5, 2, 1):
        if m * p <= x:
            return m * p
    return p


def add_scale_bar(ax, lat0_deg):
    """A km scale bar in the lower left of a lon/lat axes (degrees)."""
    x0, x1 = ax.get_xlim()
    y0, y1 = ax.get_ylim()
    km_per_deg = R_EARTH_KM * DEG * max(math.cos(lat0_deg * DEG), 1e-6)
    length_km = _nice_length(0.25 * (x1 - x0) * km_per_deg)
    length_deg = length_km / km_per_deg
    xs, ys = x0 + 0.05 * (x1 - x0), y0 + 0.06 * (y1 - y0)
    ax.plot([xs, xs + length_deg], [ys, ys], color="k", lw=3, solid_capstyle="butt", zorder=5)
    ax.text(xs + 0.5 * length_deg, ys + 0.02 * (y1 - y0), f"{length_km:g} km", ha="center",
            va="bottom", fontsize=9, zorder=5,
            bbox={"facecolor": "white", "alpha": 0.7, "edgecolor": "none", "pad": 1})


def _hemisphere_ticks(ax):
    """Degree ticks written as the text reports write them: 76.2°W, 36.4°N (not -76.2)."""
    ax.xaxis.set_major_formatter(FuncFormatter(_lon_label))
    ax.yaxis.set_major_formatter(FuncFormatter(_lat_label))


def is_wide(lat_deg, lon_deg) -> bool:
    """Whether points span more than 60 deg of longitude or 40 deg of latitude."""
    lat_deg, lon_deg = np.asarray(lat_deg, float), np.asarray(lon_deg, float)
    ok = np.isfinite(lat_deg) & np.isfinite(lon_deg)
    return bool(ok.any() and (np.ptp(lon_deg[ok]) > 60.0 or np.ptp(lat_deg[ok]) > 40.0))


def set_map_axes(ax, lat_deg, lon_deg, lat_c):
    """Degrees axes for a set of points: local (aspect 1/cos(lat), km scale bar) or, when the
    points span more than 60 deg of longitude or 40 of latitude, the whole plate carree world
    (longitudes -180 .. 180, or 0 .. 360 where the points were moved there by ``display_lon``)."""
    wide = is_wide(lat_deg, lon_deg)
    ax.set_xlabel("longitude")
    ax.set_ylabel("latitude")
    ax.grid(alpha=0.3)
    if wide:
        # the world from -180 to 180, or from 0 to 360 for longitudes that display_lon moved
        # into [0, 360) (a set straddling the antimeridian), so that every point is on the map
        lo = np.asarray(lon_deg, float)
        lo = lo[np.isfinite(lo)]
        x0 = 0.0 if lo.size and lo.max() > 180.0 else -180.0
        ax.set_xlim(x0, x0 + 360.0)
        ax.set_ylim(-90.0, 90.0)
        ax.set_xticks(np.arange(x0, x0 + 361.0, 60))
        ax.set_yticks(np.arange(-90, 91, 30))
        _hemisphere_ticks(ax)
        ax.set_aspect(1.0)
        ax.figure.canvas.draw()
        ax.text(0.01, 0.01, "plate carree; 10 deg = 1113 km along the equator and meridians",
                transform=ax.transAxes, fontsize=8, va="bottom")
        return
    la = np.asarray(lat_deg, float)
    lo = np.asarray(lon_deg, float)
    ok = np.isfinite(la) & np.isfinite(lo)
    if ok.any():  # the points' box, at least MIN_MAP_SPAN_DEG across (no float-noise axes)
        half_x = max(0.5 * np.ptp(lo[ok]) * 1.1, 0.5 * MIN_MAP_SPAN_DEG)
        half_y = max(0.5 * np.ptp(la[ok]) * 1.1, 0.5 * MIN_MAP_SPAN_DEG)
        cx, cy = 0.5 * (lo[ok].min() + lo[ok].max()), 0.5 * (la[ok].min() + la[ok].max())
        ax.set_xlim(cx - half_x, cx + half_x)
        ax.set_ylim(max(cy - half_y, -90.0), min(cy + half_y, 90.0))
    ax.xaxis.set_major_locator(MaxNLocator(6))  # room for each label
    _hemisphere_ticks(ax)
    ax.set_aspect(1.0 / max(math.cos(lat_c * DEG), 1e-3), adjustable="box")
    ax.figure.canvas.draw()
    add_scale_bar(ax, lat_c)


def display_lon(*lons):
    """A function for the longitudes of a map: into [0, 360) when the points straddle the
    antimeridian but not the Greenwich meridian (so the map stays in one piece), else as given."""
    parts = [np.atleast_1d(np.asarray(x, float)).ravel() for x in lons if x is not None]
    lon = np.concatenate(parts) if parts else np.zeros(0)
    lon = lon[np.isfinite(lon)]
    if lon.size and np.ptp(lon) > 180.0 and np.ptp(np.mod(lon, 360.0)) < 180.0:
        return lambda x: np.mod(np.asarray(x, float), 360.0)
    return lambda x: x


def _frame(doc):
    """(lat0, lon0, orientation_deg) of the local along/cross-track frame: the MC mean and
    major axis, else the linear ones; None without either."""
    for d in (doc, doc.get("linear") or {}):
        if d.get("cov_en_km2") is not None and d.get("mean_lat_deg") is not None:
            return d["mean_lat_deg"], d["mean_lon_deg"], d["ellipses"][0]["orientation_deg"]
    return None


def _ellipse_style(method, k, index=0):
    """Line style of the ``index``-th ellipse of ``method`` (sigma ``k``): the 1, 2, 3-sigma
    colours of ``COLORS``, then one of ``EXTRA_COLORS`` each; Monte Carlo solid, linear dashed."""
    mc = method == "mc"
    color = COLORS.get((method, k)) if index < 3 else None
    if color is None:
        extra = EXTRA_COLORS[method if method in EXTRA_COLORS else "mc"]
        color = extra[max(index - 3, 0) % len(extra)]
    return dict(color=color, lw=1.4 if mc else 1.2, ls="-" if mc else "--", alpha=0.9, zorder=3)


def _plot_local(ax, doc, lat, lon, idx, earth="sphere", landed_map=None):
    """Right panel: along-track (major axis) vs cross-track [km] about the centre, not to scale
    (the statistics' map of ``earth``, ``footprint_stats.local_map``; the points' (east, north)
    taken from ``landed_map`` when it is that map about the same centre)."""
    to_east_north_km = local_map(earth)[0]
    lat0, lon0, orient = _frame(doc)
    mc_centre = doc.get("cov_en_km2") is not None and doc.get("mean_lat_deg") is not None
    t = math.radians(orient)
    rot = np.array([[math.sin(t), math.cos(t)], [math.cos(t), -math.sin(t)]])  # (e,n)->(u,v)
    us, vs = [0.0], [0.0]
    if lat is not None and len(idx):
        if (landed_map is not None and tuple(landed_map[2]) == (lat0, lon0)
                and len(landed_map[0]) == len(lat)):
            e, n = np.asarray(landed_map[0])[idx], np.asarray(landed_map[1])[idx]
        else:
            e, n = to_east_north_km(lat[idx], lon[idx], lat0, lon0)
        u, v = rot @ np.stack([e, n])
        ax.scatter(u, v, s=5, c="0.25", alpha=0.6, lw=0, zorder=4)
        us += list(u)
        vs += list(v)
    tt = np.linspace(0.0, 2 * math.pi, 241)
    for method, d in (("mc", doc), ("linear", doc.get("linear") or {})):
        if d.get("cov_en_km2") is None or d.get("mean_lat_deg") is None:
            continue
        c = rot @ np.asarray(d["cov_en_km2"]) @ rot.T
        w, vec = np.linalg.eigh(0.5 * (c + c.T))
        w = np.sqrt(np.clip(w, 0.0, None))
        off = rot @ np.array(to_east_north_km(d["mean_lat_deg"], d["mean_lon_deg"], lat0, lon0))
        for i, el in enumerate(d["ellipses"]):
            k = el["sigma"]
            ring = k * (np.outer(np.cos(tt), w[1] * vec[:, 1])
                        + np.outer(np.sin(tt), w[0] * vec[:, 0]))
            ax.plot(ring[:, 0] + off[0], ring[:, 1] + off[1], **_ellipse_style(method, k, i))
            us += list(ring[:, 0] + off[0])
            vs += list(ring[:, 1] + off[1])
    nom = doc.get("nominal") or {}
    if nom.get("landing_lat_deg") is not None:
        u, v = rot @ np.array(to_east_north_km(nom["landing_lat_deg"], nom["landing_lon_deg"],
                                               lat0, lon0))
        ax.plot(u, v, marker="*", ms=16, color="tab:blue", mec="k", ls="none", zorder=6)
        us.append(float(u))
        vs.append(float(v))
    ax.plot(0.0, 0.0, marker="+", ms=14, mew=2, color="k", ls="none", zorder=6)
    # to scale: a square of equal spans in a square box, so 1 km is as long both ways
    mids, halves = [], []
    for values in (us, vs):
        x = np.asarray(values, float)
        x = x[np.isfinite(x)]
        lo, hi = float(x.min()), float(x.max())
        mids.append(0.5 * (lo + hi))
        halves.append(max(0.55 * (hi - lo), 0.5 * MIN_LOCAL_SPAN_KM))
    half = max(halves)
    ax.set_xlim(mids[0] - half, mids[0] + half)
    ax.set_ylim(mids[1] - half, mids[1] + half)
    ax.set_aspect("equal", adjustable="box")
    ax.ticklabel_format(useOffset=False)
    ax.set_xlabel(f"along the major axis [km] (bearing {orient:.1f} deg)")
    ax.set_ylabel(f"across [km] (bearing {(orient + 90.0) % 360.0:.1f} deg)")
    centre = ("Monte Carlo mean" if mc_centre else
              "linear-covariance centre (the mean-input flight's landing)")
    d = doc if mc_centre else doc.get("linear") or {}
    el = (d.get("ellipses") or [{}])[0]
    axes = (f"; 1-sigma {el['semi_major_km']:.4g} x {el['semi_minor_km']:.4g} km"
            if el.get("semi_major_km") is not None else "")
    ax.set_title(f"Along and across the major axis about the {centre},\nto scale{axes}",
                 fontsize=10)
    ax.grid(alpha=0.3)


def _plot_body(ax, result, entry, color, show):
    """A spent stage's impact points, ellipses (Monte Carlo solid, linear dashed) and nominal
    impact on the footprint map, in ``color``. Returns the (lat, lon) lists drawn (for the
    extent)."""
    name = entry["name"]
    lat_out, lon_out = [], []
    pts = result.body_points(name)
    if pts is not None and len(pts[0]):
        la, lo = pts[0], pts[1]
        idx = np.arange(len(la))
        if len(la) > MAX_PLOT_POINTS:
            idx = np.sort(np.random.default_rng(1).choice(len(la), MAX_PLOT_POINTS,
                                                          replace=False))
        ax.scatter(show(lo[idx]), la[idx], s=5, color=color, alpha=0.6, lw=0, zorder=4,
                   label=f"{name} impacts ({len(idx):,}"
                         + (f" of {len(la):,})" if len(idx) < len(la) else ")"))
        lat_out += list(la[idx])
        lon_out += list(show(lo[idx]))
    labelled = set()
    for method, _k, _p, la, lo in result.body_rings(entry):
        label = None
        if method not in labelled:
            labelled.add(method)
            label = f"{name} {'Monte Carlo' if method == 'mc' else 'linear'} ellipses"
        ax.plot(show(lo), la, color=color, lw=1.2, ls="-" if method == "mc" else "--",
                alpha=0.9, zorder=3, label=label)
        lat_out += list(la)
        lon_out += list(show(lo))
    nom = entry.get("nominal") or {}
    if nom.get("landing_lat_deg") is not None:
        ax.plot(show(nom["landing_lon_deg"]), nom["landing_lat_deg"], marker="*", ms=13,
                color=color, mec="k", ls="none", label=f"{name} nominal impact", zorder=6)
        lat_out.append(nom["landing_lat_deg"])
        lon_out.append(float(show(nom["landing_lon_deg"])))
    return lat_out, lon_out


def plot_footprint(path, result, zones=None):
    """``footprint.png`` of a ``footprint.MonteCarloResult``: landed points, MC (solid) and linear
    (dashed) ellipses, the nominal and mean landing points.

    Left: the map in degrees (true shape, km scale bar). Right: along/cross-track km about the
    mean with independent axis scales, so a thin footprint's width stays visible. The samples are
    drawn over the thin ellipse outlines; the legend has one entry per kind. Without any landing
    the map shows the launch site and says why. ``zones`` (``zones.Zone``s) are outlined on the
    map with their names (the map's extent stays the footprint's). Each spent stage
    (``result.bodies`` past the payload) adds its impact points, ellipses and nominal impact in
    its own colour (``BODY_COLORS``) on the map; the right panel stays the payload's.
    """
    doc = result.to_dict()
    pts = result.landed_points()
    lat, lon = (None, None) if pts is None else pts[:2]
    rings = result.ellipse_rings()
    nom = doc.get("nominal") or {}
    site = (float(result.scenario.launch["latitude_deg"]),
            float(result.scenario.launch["longitude_deg"]))
    show = display_lon(lon, *(r[-1] for r in rings), nom.get("landing_lon_deg"),
                       doc.get("mean_lon_deg"))
    local = _frame(doc) is not None
    fig = new_figure((15.5 if local else 8.5, 8.4), dpi=110, layout="constrained")
    axes = fig.subplots(1, 2 if local else 1, squeeze=False,
                        gridspec_kw={"width_ratios": [1.15, 1]} if local else None)
    ax = axes[0, 0]
    n_pts = 0 if lat is None else len(lat)
    idx = np.arange(n_pts)
    if n_pts > MAX_PLOT_POINTS:
        idx = np.sort(np.random.default_rng(0).choice(n_pts, MAX_PLOT_POINTS, replace=False))
    if n_pts:
        ax.scatter(show(lon[idx]), lat[idx], s=5, c="0.25", alpha=0.6, lw=0, zorder=4,
                   label=f"landed samples ({len(idx):,}" + (f" of {n_pts:,})" if len(idx) < n_pts
                                                             else ")"))
    index = {}
    for method, k, p, la, lo in rings:
        i = index[method] = index.get(method, -1) + 1
        name = "Monte Carlo" if method == "mc" else "linear"
        label = f"{name} {k:.4g}-sigma ({100 * p:.{_percent_digits(p)}f} %)"
        ax.plot(show(lo), la, label=label, **_ellipse_style(method, k, i))
    if nom.get("landing_lat_deg") is not None:
        ax.plot(show(nom["landing_lon_deg"]), nom["landing_lat_deg"], marker="*", ms=16,
                color="tab:blue", mec="k", ls="none", label="nominal landing", zorder=6)
    if doc.get("mean_lat_deg") is not None:
        ax.plot(show(doc["mean_lon_deg"]), doc["mean_lat_deg"], marker="+", ms=14, mew=2, color="k",
                ls="none", label="mean landing (Monte Carlo)", zorder=6)
    pts_lat = [] if lat is None else list(lat[idx])
    pts_lon = [] if lon is None else list(show(lon[idx]))
    for *_, la, lo in rings:
        pts_lat += list(la)
        pts_lon += list(show(lo))
    if nom.get("landing_lat_deg") is not None:
        pts_lat.append(nom["landing_lat_deg"])
        pts_lon.append(float(show(nom["landing_lon_deg"])))
    spent = (getattr(result, "bodies", None) or [])[1:]
    for i, entry in enumerate(spent):  # each spent stage's layer in its own colour
        la_b, lo_b = _plot_body(ax, result, entry, BODY_COLORS[i % len(BODY_COLORS)], show)
        pts_lat += la_b
        pts_lon += lo_b
    empty = not pts_lat
    if empty:  # nothing landed: the launch site, and why
        ax.plot(site[1] if site[1] <= 180 else site[1] - 360, site[0], marker="^", ms=10,
                color="tab:red", mec="k", ls="none", label="launch site", zorder=6)
        pts_lat, pts_lon = [site[0] - 5.0, site[0] + 5.0], [site[1] - 5.0, site[1] + 5.0]
        counts = ", ".join(f"{k} {v:,}" for k, v in (doc.get("status_counts") or {}).items()
                           if v)
        ax.text(0.5, 0.75, "no sample landed" + (f"\n({counts})" if counts else ""),
                ha="center", va="center", transform=ax.transAxes, fontsize=11, color="0.3")
    lat_c = doc.get("mean_lat_deg")
    if lat_c is None:
        lat_c = nom.get("landing_lat_deg") or float(np.mean(pts_lat))
    title = "Landing footprint" + (" (payload; the spent stages in colour)" if spent else "")
    if doc.get("n_samples"):
        title += f": {doc['n_landed']:,} of {doc['n_samples']:,} samples landed"
    if doc.get("cep50_km") is not None:
        title += f"\nCEP50 {doc['cep50_km']:.2f} km, R95 {doc['r95_km']:.2f} km"
    elif (doc.get("linear") or {}).get("cep50_km") is not None:
        title += f"\nlinear CEP50 {doc['linear']['cep50_km']:.2f} km"
    ax.set_title(title, fontsize=11)
    if zones:
        draw_zones(ax, zones, show)
    handles, labels = ax.get_legend_handles_labels()
    # below the panels, off the samples: one entry per ellipse, each in its own colour
    fig.legend(handles, labels, loc="outside lower center", ncol=min(4, max(1, len(labels))),
               fontsize=8, framealpha=0.9)
    set_map_axes(ax, pts_lat, pts_lon, lat_c)
    if local:
        _plot_local(axes[0, 1], doc, lat, lon, idx, result.scenario.solver.model.earth,
                    getattr(result, "landed_map", None))
    save_figure(fig, path)


def plot_histograms(path, outputs, nominal=None, inputs=None, input_nominal=None,
                    inputs_note=""):
    """``histograms.png``: range, flight time, apogee and max q of the landed samples
    (``outputs``: ``runner.OUTPUT_FIELDS`` arrays), with the 5/50/95 % percentiles and the
    nominal flight's value (``nominal``: name -> value), and a row of the dispersed inputs flown
    (``inputs``: name -> values, ``input_nominal``: name -> nominal value; ``inputs_note`` says
    which samples they are)."""
    landed = is_landed(np.asarray(outputs["status"]))
    items = [("range_km", 1.0, "range [km]"), ("flight_time_s", 1.0, "flight time [s]"),
             ("apogee_km", 1.0, "apogee [km]"), ("max_q_pa", 1e-3, "max dynamic pressure [kPa]")]
    inputs = {k: v for k, v in (inputs or {}).items() if len(v)}
    n_in = len(inputs)
    cols = max(4, min(n_in, 4))
    rows = 1 + -(-n_in // cols)
    fig = new_figure((4.2 * cols, 3.6 * rows + 0.6), dpi=110)
    grid = fig.subplots(rows, cols, squeeze=False)
    nominal = nominal or {}

    def hist(ax, x, label, nom, percentiles=True):
        x = np.asarray(x, float)
        x = x[np.isfinite(x) & (np.abs(x) <= 1e100)]
        if len(x):
            ax.hist(x, bins=min(80, max(10, int(math.sqrt(len(x))))), color="tab:blue",
                    alpha=0.8)
            if percentiles:
                for p, ls in zip(np.percentile(x, PERCENTILES), (":", "-", ":")):
                    ax.axvline(p, color="k", ls=ls, lw=1)
        else:
            ax.text(0.5, 0.5, "no values", ha="center", va="center", transform=ax.transAxes,
                    color="0.4")
        if nom is not None and np.isfinite(nom):
            ax.axvline(nom, color="tab:red", lw=1.6, label="nominal")
            ax.legend(fontsize=8, loc="upper right")
        ax.set_xlabel(label)
        ax.set_ylabel("samples")
        ax.ticklabel_format(useOffset=False, axis="x")
        ax.grid(alpha=0.3)

    for ax, (k, scale, label) in zip(grid[0], items):
        nom = nominal.get(k)
        hist(ax, np.asarray(outputs[k])[landed] * scale, label,
             None if nom is None else float(nom) * scale)
    for ax in grid[0][len(items):]:
        ax.set_visible(False)
    flat = [ax for r in grid[1:] for ax in r]
    for ax, (k, v) in zip(flat, inputs.items()):
        hist(ax, v, input_label(k, " flown"), (input_nominal or {}).get(k), percentiles=False)
    for ax in flat[n_in:]:
        ax.set_visible(False)
    title = (f"Landed samples: {int(landed.sum()):,} (black lines: 5, 50, 95 % percentiles; red: "
             "the nominal flight)")
    if n_in:
        title += f"; bottom: the dispersed inputs flown{inputs_note}"
    fig.suptitle(title)
    fig.tight_layout()
    save_figure(fig, path)


def _colorbar(fig, ax, mappable, label):
    """A colour bar beside ``ax`` exactly as tall as its drawn box (an inset in axes
    coordinates, so it follows the box that the map's fixed aspect leaves)."""
    cax = ax.inset_axes([1.03, 0.0, 0.035, 1.0])
    return fig.colorbar(mappable, cax=cax, label=label)


_NOT_LANDED_MARKERS = ("x", "v", "s", "D", "P", "*")


def _sweep_1d(fig, key, x, outputs, landed, status_names):
    """The panels of a one-key sweep: range, flight time and the landing latitude and
    longitude against the swept value, each non-landing point marked by its status."""
    axes = fig.subplots(2, 2, sharex=True)
    order = np.argsort(x, kind="stable")
    x = np.asarray(x, float)[order]
    landed = landed[order]
    status = np.asarray(outputs["status"])[order]
    panels = (("range_km", "range [km]"), ("flight_time_s", "flight time [s]"),
              ("landing_lat_deg", "landing latitude [deg N]"),
              ("landing_lon_deg", "landing longitude [deg E]"))
    for ax, (k, label) in zip(axes.flat, panels):
        y = np.asarray(outputs[k], float)[order]
        if landed.any():
            ax.plot(x[landed], y[landed], "o-", ms=3.5, lw=1.2, color="tab:blue",
                    label="landed")
        for m, code in zip(_NOT_LANDED_MARKERS, sorted(set(status[~landed].tolist()))):
            sel = status == code
            name = status_names.get(int(code), str(code))
            ax.plot(x[sel], np.zeros(int(sel.sum())), ls="none", marker=m, ms=7,
                    color="tab:red", label=f"{name} ({int(sel.sum())}; not landed)",
                    transform=ax.get_xaxis_transform(), clip_on=False, zorder=5)
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
        ax.ticklabel_format(useOffset=False, axis="y")
    for ax in axes[1]:
        ax.set_xlabel(input_label(key))
    handles, labels = axes[0, 0].get_legend_handles_labels()
    if handles:
        axes[0, 0].legend(handles, labels, fontsize=8, loc="best")


def plot_sweep(path, result) -> None:
    """``sweep.png`` of a ``sweep.SweepResult``. One swept key: range, flight time and the
    landing latitude and longitude against the swept value, the points that did not land marked
    by their status. Two keys: the landing points over lon/lat, coloured by each swept key (one
    panel each)."""
    from ..analysis.dispersion import STATUS_NAMES

    values, outputs, scenario = result.values, result.samples.outputs, result.scenario
    landed = is_landed(outputs["status"])
    keys = list(values)
    n, nl = len(landed), int(landed.sum())
    title = f"Sweep over {' x '.join(input_label(k) for k in keys)}: {nl:,} of {n:,} landed"
    if len(keys) == 1:
        fig = new_figure((12.0, 7.5), dpi=110, layout="constrained")
        _sweep_1d(fig, keys[0], values[keys[0]], outputs, landed, STATUS_NAMES)
        fig.suptitle(title)
        save_figure(fig, path)
        return
    lat, lon = outputs["landing_lat_deg"][landed], outputs["landing_lon_deg"][landed]
    show = display_lon(lon)
    lon = show(lon)
    site = (scenario.launch["latitude_deg"], scenario.launch["longitude_deg"])
    wide = is_wide(lat, lon)
    site_lon = float(show(site[1] if site[1] <= 180 else site[1] - 360))
    near = landed.any() and (lat.min() - 2 <= site[0] <= lat.max() + 2
                             and lon.min() - 2 <= site_lon <= lon.max() + 2)
    size = (9.0, 5.6) if wide else (7.5, 7.0)
    fig = new_figure((size[0] * len(keys), size[1]), dpi=110, layout="constrained")
    axes = fig.subplots(1, len(keys), squeeze=False)
    for ax, k in zip(axes[0], keys):
        shown_site = wide or near or not landed.any()
        lat_c = float(np.mean(lat)) if landed.any() else site[0]
        set_map_axes(ax, np.append(lat, site[0]) if shown_site else lat,
                     np.append(lon, site_lon) if shown_site else lon, lat_c)
        if landed.any():
            sc = ax.scatter(lon, lat, c=values[k][landed], s=8, cmap="viridis", lw=0)
            _colorbar(fig, ax, sc, input_label(k))
        if shown_site:
            ax.plot(site_lon, site[0], marker="^", ms=10, color="tab:red", mec="k", ls="none",
                    label="launch site")
            ax.legend(loc="upper right", fontsize=8)
        ax.set_title(f"coloured by {input_label(k)}", fontsize=10)
    fig.suptitle(title)
    save_figure(fig, path)


def draw_zones(ax, zones, show=lambda x: x) -> None:
    """Outline hazard zones (``zones.Zone``: name and shapely (Multi)Polygon in lon/lat [deg]) on
    a lon/lat map: exteriors solid, holes dashed, the name at a point inside each part; the axes
    limits are left alone (set them afterwards)."""
    first = True
    for z in zones:
        parts = getattr(z.geometry, "geoms", [z.geometry])
        for part in parts:
            x, y = part.exterior.xy
            ax.plot(show(np.asarray(x)), y, color="tab:brown", lw=1.2, zorder=2,
                    label="zones" if first else None)
            first = False
            for hole in part.interiors:
                hx, hy = hole.xy
                ax.plot(show(np.asarray(hx)), hy, color="tab:brown", lw=0.9, ls="--", zorder=2)
            ax.fill(show(np.asarray(x)), y, color="tab:brown", alpha=0.06, lw=0, zorder=1)
            c = part.representative_point()
            ax.annotate(z.name, (float(show(c.x)), c.y), color="tab:brown", fontsize=8,
                        ha="center", va="center", zorder=2, annotation_clip=True)


def plot_iip(path, trace, track=None, corridor=None, launch=None) -> None:
    """``iip.png``: the instantaneous impact points of a ``corridor.IIPTrace`` coloured by cut
    time, over the nominal ground track, with the dispersed corridor when given.

    Args:
      path: the PNG file.
      trace: the IIP trace (cut times with no impact point are left out).
      track: (lat [deg], lon [deg], powered bool) arrays of the nominal flight's ground track, or
        None.
      corridor: a ``corridor.IIPCorridor`` (its 3-sigma ellipses and envelope), or None.
      launch: (lat, lon) of the launch site [deg], or None.
    """
    lat, lon, t = (np.asarray(a, float) for a in (trace.landing_lat_deg, trace.landing_lon_deg,
                                                   trace.cut_time_s))
    ok = np.isfinite(lat) & np.isfinite(lon)
    env = corridor.envelope if corridor is not None else []
    ells = [e for e in (corridor.ellipses if corridor is not None else []) if e]
    t_lat = t_lon = None
    if track is not None:
        t_lat, t_lon = np.asarray(track[0], float), np.asarray(track[1], float)
    show = display_lon(lon[ok], t_lon, *(r[1] for r in env),
                       None if launch is None else launch[1])
    fig = new_figure((10.0, 7.0), dpi=110, layout="constrained")
    ax = fig.subplots()
    cbar = None
    pts_lat, pts_lon = list(lat[ok]), list(show(lon[ok]))
    for i, (elat, elon) in enumerate(env):
        ax.fill(show(elon), elat, color="tab:orange", alpha=0.25, lw=0, zorder=1,
                label="3-sigma corridor" if i == 0 else None)
        pts_lat += list(elat)
        pts_lon += list(show(elon))
    for i, e in enumerate(ells):
        rlat, rlon = e["ring"]
        ax.plot(show(np.asarray(rlon)), rlat, color="tab:orange", lw=0.6, alpha=0.8, zorder=2,
                label="3-sigma ellipse per cut time" if i == 0 else None)
    if t_lat is not None:
        powered = np.asarray(track[2], bool)
        fin = np.isfinite(t_lat) & np.isfinite(t_lon)
        k = int(np.flatnonzero(powered)[-1]) if powered.any() else 0
        for idx, color, name in ((np.arange(0, k + 1), "tab:red", "ground track, powered"),
                                 (np.arange(k, len(t_lat)), "tab:blue", "ground track, coast")):
            idx = idx[fin[idx]]
            if len(idx) > 1:
                ax.plot(show(t_lon[idx]), t_lat[idx], color=color, lw=1.0, zorder=2, label=name)
                pts_lat += list(t_lat[idx])
                pts_lon += list(show(t_lon[idx]))
    if ok.any():
        ax.plot(show(lon[ok]), lat[ok], color="0.3", lw=0.7, zorder=3)
        sc = ax.scatter(show(lon[ok]), lat[ok], c=t[ok], s=16, cmap="viridis", zorder=4,
                        label="IIP (thrust cut at t)")
        cbar = (sc, "cut time [s]")
    if launch is not None:
        lo = float(show(((launch[1] + 180.0) % 360.0) - 180.0))
        ax.plot(lo, launch[0], marker="^", ms=10, color="tab:red", mec="k", ls="none",
                label="launch site", zorder=5)
        pts_lat.append(launch[0])
        pts_lon.append(lo)
    kind = "with drag" if trace.drag else "vacuum"
    title = f"Instantaneous impact points ({kind}), {int(ok.sum())} of {len(t)} cut times impact"
    if corridor is not None:
        title += f"\n3-sigma corridor of {corridor.n_samples:,} Monte Carlo samples"
    ax.set_title(title, fontsize=11)
    ax.legend(fontsize=8, loc="best", framealpha=0.85)
    lat_c = float(np.mean(pts_lat)) if pts_lat else 0.0
    if is_wide(pts_lat, pts_lon) and np.ptp(pts_lon) < 300.0 and np.ptp(pts_lat) < 120.0:
        _box_axes(ax, pts_lat, pts_lon)  # a long trace: its own box, not the whole world
    else:
        set_map_axes(ax, pts_lat, pts_lon, lat_c)
    if cbar is not None:
        _colorbar(fig, ax, *cbar)
    save_figure(fig, path)


def _box_axes(ax, lat_deg, lon_deg):
    """Degrees axes about the points' box (5 % margins), aspect 1/cos of its middle latitude."""
    la, lo = np.asarray(lat_deg, float), np.asarray(lon_deg, float)
    ok = np.isfinite(la) & np.isfinite(lo)
    la, lo = la[ok], lo[ok]
    hx, hy = 0.55 * np.ptp(lo), 0.55 * np.ptp(la)
    cx, cy = 0.5 * (lo.min() + lo.max()), 0.5 * (la.min() + la.max())
    ax.set_xlim(cx - hx, cx + hx)
    ax.set_ylim(max(cy - hy, -90.0), min(cy + hy, 90.0))
    ax.set_xlabel("longitude")
    ax.set_ylabel("latitude")
    _hemisphere_ticks(ax)
    ax.grid(alpha=0.3)
    ax.set_aspect(1.0 / max(math.cos(cy * DEG), 0.2), adjustable="box")
    ax.text(0.01, 0.01, f"equirectangular, true scale at {cy:.0f} deg latitude",
            transform=ax.transAxes, fontsize=8, va="bottom")
