"""Landing footprints, files: GeoJSON and KML of the ellipses and samples, and the figures.

Ellipse rings are drawn in the azimuthal equidistant (east, north) coordinates of
``rocketjax.footprint_stats`` about the footprint's centre and mapped back to (lat, lon).
``rocketjax footprint`` puts the landed points into ``footprint.kml`` and ``footprint.geojson``
only for runs of at most ``MAX_KML_POINTS`` samples; ``footprint.png`` draws at most
``MAX_PLOT_POINTS`` of them (a fixed random subset). :func:`is_wide` and :func:`set_map_axes`
are shared with ``rocketjax sweep``.
"""

from __future__ import annotations

import json
import math

import numpy as np

from .common import DEG, R_EARTH_KM, from_east_north_km, is_landed, to_east_north_km
from .footprint_stats import PERCENTILES

__all__ = [
    "MAX_KML_POINTS",
    "MAX_PLOT_POINTS",
    "write_geojson",
    "write_kml",
    "add_scale_bar",
    "is_wide",
    "set_map_axes",
    "plot_footprint",
    "plot_histograms",
]

MAX_KML_POINTS = 5000
MAX_PLOT_POINTS = 20000


def _ellipse_ring(cov, k, lat0, lon0, n_pts=145):
    """Closed (lat, lon) ring [deg] of the k-sigma ellipse of ``cov`` about (lat0, lon0)."""
    cov = np.asarray(cov, np.float64)
    w, v = np.linalg.eigh(0.5 * (cov + cov.T))
    w = np.sqrt(np.clip(w, 0.0, None))
    t = np.linspace(0.0, 2 * math.pi, n_pts)
    pts = k * (np.outer(np.cos(t), w[1] * v[:, 1]) + np.outer(np.sin(t), w[0] * v[:, 0]))
    return from_east_north_km(pts[:, 0], pts[:, 1], lat0, lon0)


def _rings(doc):
    """(label, method, sigma, probability, lat, lon) of every ellipse polygon of a result."""
    out = []
    for method, d in (("mc", doc), ("linear", doc.get("linear") or {})):
        if d.get("cov_en_km2") is None or d.get("mean_lat_deg") is None:
            continue
        for el in d["ellipses"]:
            lat, lon = _ellipse_ring(d["cov_en_km2"], el["sigma"], d["mean_lat_deg"],
                                     d["mean_lon_deg"])
            out.append((f"{method} {el['sigma']}-sigma ({100 * el['probability']:.1f} %)", method,
                        el["sigma"], el["probability"], lat, lon))
    return out


def write_geojson(path, doc, lat=None, lon=None, sample_ids=None) -> None:
    """Ellipses as polygons, the nominal point, and the landed points when given."""
    feats = []
    for label, method, k, p, la, lo in _rings(doc):
        feats.append({"type": "Feature",
                      "properties": {"name": label, "method": method, "sigma": k, "probability": p},
                      "geometry": {"type": "Polygon",
                                   "coordinates": [[[float(x), float(y)]
                                                    for x, y in zip(lo, la)]]}})
    nom = doc.get("nominal") or {}
    if nom.get("landing_lat_deg") is not None:
        feats.append({"type": "Feature", "properties": {"name": "nominal landing"},
                      "geometry": {"type": "Point", "coordinates": [nom["landing_lon_deg"],
                                                                    nom["landing_lat_deg"]]}})
    if doc.get("mean_lat_deg") is not None:
        feats.append({"type": "Feature", "properties": {"name": "mean landing (Monte Carlo)"},
                      "geometry": {"type": "Point", "coordinates": [doc["mean_lon_deg"],
                                                                    doc["mean_lat_deg"]]}})
    if lat is not None:
        for i, la, lo in zip(sample_ids, lat, lon):
            feats.append({"type": "Feature", "properties": {"name": f"sample {int(i)}",
                                                            "sample": int(i)},
                          "geometry": {"type": "Point", "coordinates": [float(lo), float(la)]}})
    with open(path, "w") as f:
        json.dump({"type": "FeatureCollection", "features": feats}, f)


def write_kml(path, doc, lat=None, lon=None, sample_ids=None) -> None:
    """KML 2.2: ellipse polygons (MC solid, linear dashed-style colours), nominal, samples."""
    from xml.sax.saxutils import escape

    colors = {("mc", 1): "ff0000ff", ("mc", 2): "ff00a5ff", ("mc", 3): "ff00ffff",
              ("linear", 1): "ffff0000", ("linear", 2): "ffff8000", ("linear", 3): "ffffff00"}
    lines = ['<?xml version="1.0" encoding="UTF-8"?>',
             '<kml xmlns="http://www.opengis.net/kml/2.2">', "<Document>",
             "<name>rocketjax landing footprint</name>"]
    for (m, k), c in colors.items():
        lines.append(f'<Style id="{m}{k}"><LineStyle><color>{c}</color><width>2</width>'
                     f"</LineStyle><PolyStyle><fill>0</fill></PolyStyle></Style>")
    lines.append('<Style id="pt"><IconStyle><scale>0.4</scale></IconStyle></Style>')
    lines.append("<Folder><name>ellipses</name>")
    for label, method, k, _, la, lo in _rings(doc):
        coords = " ".join(f"{x:.8f},{y:.8f},0" for x, y in zip(lo, la))
        lines.append(f"<Placemark><name>{escape(label)}</name><styleUrl>#{method}{k}</styleUrl>"
                     "<Polygon><tessellate>1</tessellate><outerBoundaryIs><LinearRing>"
                     f"<coordinates>{coords}</coordinates></LinearRing></outerBoundaryIs>"
                     "</Polygon></Placemark>")
    lines.append("</Folder>")
    nom = doc.get("nominal") or {}
    if nom.get("landing_lat_deg") is not None:
        lines.append("<Placemark><name>nominal landing</name><Point><coordinates>"
                     f"{nom['landing_lon_deg']:.8f},{nom['landing_lat_deg']:.8f},0"
                     "</coordinates></Point></Placemark>")
    if doc.get("mean_lat_deg") is not None:
        lines.append("<Placemark><name>mean landing (Monte Carlo)</name><Point><coordinates>"
                     f"{doc['mean_lon_deg']:.8f},{doc['mean_lat_deg']:.8f},0"
                     "</coordinates></Point></Placemark>")
    if lat is not None:
        lines.append("<Folder><name>samples</name>")
        for i, la, lo in zip(sample_ids, lat, lon):
            lines.append(f"<Placemark><name>{int(i)}</name><styleUrl>#pt</styleUrl><Point>"
                         f"<coordinates>{lo:.8f},{la:.8f},0</coordinates></Point></Placemark>")
        lines.append("</Folder>")
    lines += ["</Document>", "</kml>"]
    with open(path, "w") as f:
        f.write("\n".join(lines) + "\n")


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


def is_wide(lat_deg, lon_deg) -> bool:
    """Whether points span more than 60 deg of longitude or 40 deg of latitude."""
    lat_deg, lon_deg = np.asarray(lat_deg, float), np.asarray(lon_deg, float)
    ok = np.isfinite(lat_deg) & np.isfinite(lon_deg)
    return bool(ok.any() and (np.ptp(lon_deg[ok]) > 60.0 or np.ptp(lat_deg[ok]) > 40.0))


def set_map_axes(ax, lat_deg, lon_deg, lat_c):
    """Degrees axes for a set of points: local (aspect 1/cos(lat), km scale bar) or, when the
    points span more than 60 deg of longitude or 40 of latitude, the whole plate carree world."""
    wide = is_wide(lat_deg, lon_deg)
    ax.set_xlabel("longitude [deg E]")
    ax.set_ylabel("latitude [deg N]")
    ax.grid(alpha=0.3)
    if wide:
        ax.set_xlim(-180.0, 180.0)
        ax.set_ylim(-90.0, 90.0)
        ax.set_xticks(np.arange(-180, 181, 60))
        ax.set_yticks(np.arange(-90, 91, 30))
        ax.set_aspect(1.0)
        ax.figure.canvas.draw()
        ax.text(0.01, 0.01, "plate carree; 10 deg = 1113 km along the equator and meridians",
                transform=ax.transAxes, fontsize=8, va="bottom")
        return
    ax.ticklabel_format(useOffset=False)
    ax.set_aspect(1.0 / max(math.cos(lat_c * DEG), 1e-3), adjustable="datalim")
    ax.figure.canvas.draw()
    add_scale_bar(ax, lat_c)


def _frame(doc):
    """(lat0, lon0, orientation_deg) of the local along/cross-track frame: the MC mean and
    major axis, else the linear ones; None without either."""
    for d in (doc, doc.get("linear") or {}):
        if d.get("cov_en_km2") is not None and d.get("mean_lat_deg") is not None:
            return d["mean_lat_deg"], d["mean_lon_deg"], d["ellipses"][0]["orientation_deg"]
    return None


def _plot_local(ax, doc, lat, lon, idx, colors):
    """Right panel: along-track (major axis) vs cross-track [km] about the centre, not to scale."""
    lat0, lon0, orient = _frame(doc)
    t = math.radians(orient)
    rot = np.array([[math.sin(t), math.cos(t)], [math.cos(t), -math.sin(t)]])  # (e,n)->(u,v)
    if lat is not None and len(idx):
        e, n = to_east_north_km(lat[idx], lon[idx], lat0, lon0)
        u, v = rot @ np.stack([e, n])
        ax.scatter(u, v, s=5, c="0.3", alpha=0.5, lw=0, zorder=2)
    tt = np.linspace(0.0, 2 * math.pi, 241)
    for method, d in (("mc", doc), ("linear", doc.get("linear") or {})):
        if d.get("cov_en_km2") is None or d.get("mean_lat_deg") is None:
            continue
        c = rot @ np.asarray(d["cov_en_km2"]) @ rot.T
        w, vec = np.linalg.eigh(0.5 * (c + c.T))
        w = np.sqrt(np.clip(w, 0.0, None))
        off = rot @ np.array(to_east_north_km(d["mean_lat_deg"], d["mean_lon_deg"], lat0, lon0))
        for el in d["ellipses"]:
            k = el["sigma"]
            ring = k * (np.outer(np.cos(tt), w[1] * vec[:, 1])
                        + np.outer(np.sin(tt), w[0] * vec[:, 0]))
            mc = method == "mc"
            ax.plot(ring[:, 0] + off[0], ring[:, 1] + off[1], color=colors[method, k],
                    lw=2.2 if mc else 1.4, ls="-" if mc else "--", zorder=3 if mc else 4)
    nom = doc.get("nominal") or {}
    if nom.get("landing_lat_deg") is not None:
        u, v = rot @ np.array(to_east_north_km(nom["landing_lat_deg"], nom["landing_lon_deg"],
                                               lat0, lon0))
        ax.plot(u, v, marker="*", ms=16, color="tab:blue", mec="k", ls="none", zorder=6)
    ax.plot(0.0, 0.0, marker="+", ms=14, mew=2, color="k", ls="none", zorder=6)
    ax.set_xlabel(f"along the major axis [km] (bearing {orient:.1f} deg)")
    ax.set_ylabel(f"across [km] (bearing {(orient + 90.0) % 360.0:.1f} deg)")
    ax.set_title("Local frame about the mean, axes not to scale", fontsize=10)
    ax.grid(alpha=0.3)


def plot_footprint(path, doc, lat, lon):
    """``footprint.png``: landed points, MC (solid) and linear (dashed) ellipses, nominal point.

    Left: the map in degrees (true shape, km scale bar). Right: along/cross-track km about the
    mean with independent axis scales, so a thin footprint's width stays visible.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    local = _frame(doc) is not None
    fig, axes = plt.subplots(1, 2 if local else 1, figsize=(15.5 if local else 8.5, 7.2),
                             dpi=110, squeeze=False,
                             gridspec_kw={"width_ratios": [1.15, 1]} if local else None)
    ax = axes[0, 0]
    n_pts = 0 if lat is None else len(lat)
    idx = np.arange(n_pts)
    if n_pts > MAX_PLOT_POINTS:
        idx = np.sort(np.random.default_rng(0).choice(n_pts, MAX_PLOT_POINTS, replace=False))
    if n_pts:
        ax.scatter(lon[idx], lat[idx], s=5, c="0.3", alpha=0.5, lw=0, zorder=2,
                   label=f"landed samples ({len(idx):,}" + (f" of {n_pts:,})" if len(idx) < n_pts
                                                             else ")"))
    colors = {("mc", 1): "tab:red", ("mc", 2): "tab:orange", ("mc", 3): "goldenrod",
              ("linear", 1): "navy", ("linear", 2): "royalblue", ("linear", 3): "deepskyblue"}
    for label, method, k, _, la, lo in _rings(doc):
        mc = method == "mc"
        ax.plot(lo, la, color=colors[method, k], lw=2.2 if mc else 1.4, ls="-" if mc else "--",
                label=label, zorder=3 if mc else 4)
    nom = doc.get("nominal") or {}
    if nom.get("landing_lat_deg") is not None:
        ax.plot(nom["landing_lon_deg"], nom["landing_lat_deg"], marker="*", ms=16, color="tab:blue",
                mec="k", ls="none", label="nominal landing", zorder=6)
    if doc.get("mean_lat_deg") is not None:
        ax.plot(doc["mean_lon_deg"], doc["mean_lat_deg"], marker="+", ms=14, mew=2, color="k",
                ls="none", label="mean landing (MC)", zorder=6)
    lat_c = doc.get("mean_lat_deg")
    if lat_c is None:
        lat_c = nom.get("landing_lat_deg") or 0.0
    title = "Landing footprint"
    if doc.get("n_samples"):
        title += f": {doc['n_landed']:,} of {doc['n_samples']:,} samples landed"
    if doc.get("cep50_km") is not None:
        title += f"\nCEP50 {doc['cep50_km']:.2f} km, R95 {doc['r95_km']:.2f} km"
    elif (doc.get("linear") or {}).get("cep50_km") is not None:
        title += f"\nlinear CEP50 {doc['linear']['cep50_km']:.2f} km"
    ax.set_title(title, fontsize=11)
    ax.legend(fontsize=8, loc="upper right", framealpha=0.85)
    pts_lat = [] if lat is None else list(lat[idx])
    pts_lon = [] if lon is None else list(lon[idx])
    for *_, la, lo in _rings(doc):
        pts_lat += list(la)
        pts_lon += list(lo)
    if nom.get("landing_lat_deg") is not None:
        pts_lat.append(nom["landing_lat_deg"])
        pts_lon.append(nom["landing_lon_deg"])
    set_map_axes(ax, pts_lat, pts_lon, lat_c)
    if local:
        _plot_local(axes[0, 1], doc, lat, lon, idx, colors)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def plot_histograms(path, outputs):
    """``histograms.png``: range, flight time, apogee and max q of the landed samples."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    landed = is_landed(np.asarray(outputs["status"]))
    items = [("range_km", 1.0, "range [km]"), ("flight_time_s", 1.0, "flight time [s]"),
             ("apogee_km", 1.0, "apogee [km]"), ("max_q_pa", 1e-3, "max dynamic pressure [kPa]")]
    fig, axes = plt.subplots(2, 2, figsize=(10, 7), dpi=110)
    for ax, (k, scale, label) in zip(axes.ravel(), items):
        x = np.asarray(outputs[k])[landed] * scale
        x = x[np.isfinite(x)]
        if len(x):
            ax.hist(x, bins=min(80, max(10, int(math.sqrt(len(x))))), color="tab:blue", alpha=0.8)
            for p, ls in zip(np.percentile(x, PERCENTILES), (":", "-", ":")):
                ax.axvline(p, color="k", ls=ls, lw=1)
        ax.set_xlabel(label)
        ax.set_ylabel("samples")
        ax.ticklabel_format(useOffset=False, axis="x")
        ax.grid(alpha=0.3)
    fig.suptitle(f"Landed samples: {int(landed.sum()):,} (lines: 5, 50, 95 % percentiles)")
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
