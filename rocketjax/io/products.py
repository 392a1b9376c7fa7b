"""The files of each result: what ``--out DIR`` holds after ``nominal``, ``footprint``, ``sweep``,
``iip``.

Each writer takes the library's result object (``report.NominalResult``,
``footprint.MonteCarloResult``, ``sweep.SweepResult``, ``corridor.IIPTrace`` and
``corridor.IIPCorridor``) and a folder, and composes the formats of
this package (CSV tables, KML and GeoJSON maps, PNG figures). The files and their columns are
listed in docs/outputs.md.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from rocketjax.core.constants import R_EARTH_M
from rocketjax.io.geo import Document, Feature, Folder, Style, write_geojson, write_kml
from rocketjax.io.jsonfile import write_json
from rocketjax.io.tables import (
    GROUND_TRACK_COLUMNS,
    TRAJECTORY_COLUMNS,
    write_samples_csv,
    write_table,
)

__all__ = [
    "NOMINAL_FILES",
    "NOMINAL_OPTIONAL_FILES",
    "earth_note",
    "MAX_MAP_POINTS",
    "ground_track_document",
    "footprint_document",
    "write_nominal_files",
    "write_footprint_files",
    "write_sweep_files",
    "IIP_COLUMNS",
    "iip_document",
    "corridor_document",
    "write_iip_files",
]

NOMINAL_FILES = (
    "eci_state.png",
    "kepler_elements.png",
    "ground_track.png",
    "trajectory_3d.png",
    "tracking.png",
    "dynamic_pressure.png",
    "altitude.png",
    "density.png",
    "mach.png",
    "thrust.png",
    "trajectory.csv",
    "ground_track.csv",
    "ground_track.kml",
    "ground_track.geojson",
    "nominal.json",
)
# Written besides NOMINAL_FILES when the scenario has an [aerodynamics] table (cd.png) or a [wind]
# profile (wind.png).
NOMINAL_OPTIONAL_FILES = ("cd.png", "wind.png")
# each spent stage's layer (aabbggrr), in body order from the first spent stage; the same hues as
# footprint.png's BODY_COLORS (io.maps) and ground_track.png's (io.plots), as CSS for GeoJSON
_KML_BODY_COLORS = ("ff0c7ff5", "ff2ca02c", "ffbd6794", "ff4b568c", "ffc2772e", "ff22bdbc")
_BODY_STROKES = ("#f57f0c", "#2ca02c", "#9467bd", "#8c564b", "#2e77c2", "#bcbd22")
MAX_MAP_POINTS = 5000  # footprint.kml/.geojson carry the landed samples only up to this many
MAX_HISTOGRAM_INPUTS = 1_000_000  # histograms.png draws the inputs of at most this many samples


# ---------------------------------------------------------------------------------------------
# rocketjax nominal
# ---------------------------------------------------------------------------------------------


def _phase_slices(powered):
    """(powered indices, coast indices) of a launch-to-landing history; they share the burnout
    sample so that the two lines join."""
    idx = np.flatnonzero(np.asarray(powered, bool))
    n = len(powered)
    k = int(idx[-1]) if idx.size else -1
    return np.arange(0, k + 1), np.arange(max(k, 0), n)


def earth_note(earth: str) -> str:
    """What the latitudes and heights of a map file are, by Earth model (its description)."""
    if earth == "wgs84":
        return ("latitudes geodetic on the WGS 84 ellipsoid; heights above the ellipsoid (not "
                "the geoid)")
    return (f"latitudes geocentric on the spherical Earth (R = {R_EARTH_M} m), not WGS 84 "
            "geodetic (about 0.19 deg apart at mid-latitudes; [earth] model = \"wgs84\" for "
            "real maps); altitudes above the sphere")


def _ends_on_ground(result) -> bool:
    """Whether the flight's last sample is a ground impact (landed or impact_powered)."""
    return result.doc["status"] in ("landed", "impact_powered")


def body_tracks(result) -> list:
    """Each spent stage's track of a ``report.NominalResult`` in the result's frame: a list of
    ``(name, t [s], lat [deg], lon [deg], alt [m], impact, r_ecef (n, 3) [m])`` from its
    separation to its end (``report.NominalFlight.body_histories``; stages that never separated
    left out), ``impact`` its ``(lat, lon, t)`` (the track's last point) when the body landed,
    else None. Latitudes as the main track's (geocentric on the sphere, geodetic on WGS 84)."""
    import jax
    import jax.numpy as jnp

    from rocketjax.analysis.report import _ecef_lla
    from rocketjax.solver.flight import status_name

    flight = result.flight
    earth = result.scenario.solver.model.earth
    out = []
    for b, h in enumerate(getattr(flight, "body_histories", ()) or (), start=1):
        if h is None or b >= len(flight.bodies) or len(h.t_s) < 1:
            continue
        body = flight.bodies[b]
        theta = (np.asarray(h.theta_rad, float) if result.frame == "rotating"
                 else np.full_like(np.asarray(h.t_s, float), flight.theta_out_rad))
        r_ecef, lat, lon, _ = (np.asarray(x) for x in jax.device_get(
            _ecef_lla(jnp.asarray(theta), jnp.asarray(h.r_eci_m), earth=earth)))
        lat, lon = lat / np.pi * 180.0, lon / np.pi * 180.0
        alt = np.asarray(h.alt_m, float)
        t = np.asarray(h.t_s, float)
        landed = status_name(int(body["status"])) in ("landed", "impact_powered")
        impact = ((float(lat[-1]), float(lon[-1]), float(t[-1]))
                  if landed and np.isfinite([lat[-1], lon[-1]]).all() else None)
        out.append((body["name"], t, lat, lon, alt, impact, r_ecef))
    return out


def _body_track_items(tracks, frame) -> list:
    """The spent stages' tracks (lines) and impact points of :func:`body_tracks` as map
    features, each with the property ``body``; KML styles ``body<i>``."""
    items = []
    for i, (name, t, lat, lon, alt, impact, _r) in enumerate(tracks):
        ok = np.isfinite(lat) & np.isfinite(lon) & np.isfinite(alt) & np.isfinite(t)
        idx = np.flatnonzero(ok)
        if len(idx) >= 2:
            props = {"name": f"{name} (spent)", "body": name, "phase": "spent", "frame": frame,
                     "t_start_s": float(t[idx[0]]), "t_end_s": float(t[idx[-1]]),
                     "max_alt_m": float(np.max(alt[idx])), "stroke": _BODY_STROKES[
                         i % len(_BODY_STROKES)]}
            items.append(Feature(f"{name} (spent)", "LineString",
                                 np.stack([lon[idx], lat[idx], alt[idx]], axis=1), props,
                                 f"body{i}", f"t = {t[idx[0]]:.3f} .. {t[idx[-1]]:.3f} s",
                                 (("extrude", "0"), ("tessellate", "0"),
                                  ("altitudeMode", "absolute")), digits=7))
        if impact is not None:
            la, lo, ti = impact
            items.append(Feature(f"{name} impact", "Point", (lo, la),
                                 {"name": f"{name} impact", "body": name, "t_s": ti,
                                  "frame": frame}, f"body{i}pt", f"t = {ti:.3f} s",
                                 (("altitudeMode", "clampToGround"),), digits=7))
    return items


def ground_track_document(result) -> Document:
    """The ground track of a ``report.NominalResult`` as a map document (7 decimals of degrees,
    altitudes in metres above the sphere or the WGS 84 ellipsoid, :func:`earth_note`). Samples
    that are not finite are left out; the last point is the landing (or impact) point, or the end
    of a flight that did not come down."""
    view, t, frame = result.view, result.flight.history.t_s, result.frame
    lat, lon, alt = view.lat_deg, view.lon_deg, result.altitude_m()
    finite = np.isfinite(lat) & np.isfinite(lon) & np.isfinite(alt) & np.isfinite(t)
    items = []
    for phase, idx, color in zip(("powered", "coast"), _phase_slices(result.flight.history.powered),
                                 ("#d62728", "#1f77b4")):
        idx = idx[finite[idx]]
        if len(idx) < 2:
            continue
        props = {"name": f"{phase} flight", "phase": phase, "frame": frame,
                 "t_start_s": float(t[idx[0]]), "t_end_s": float(t[idx[-1]]),
                 "max_alt_m": float(np.max(alt[idx])), "stroke": color}
        items.append(Feature(f"{phase} flight", "LineString",
                             np.stack([lon[idx], lat[idx], alt[idx]], axis=1), props, phase,
                             f"t = {t[idx[0]]:.3f} .. {t[idx[-1]]:.3f} s",
                             (("extrude", "0"), ("tessellate", "0"), ("altitudeMode", "absolute")),
                             digits=7))
    points = [("launch", (float(lat[0]), float(lon[0]), float(t[0])))]
    if _ends_on_ground(result):
        points.append(("landing", (view.landing_lat_deg, view.landing_lon_deg,
                                   float(result.doc["flight_time_s"]))))
    elif finite.any():
        k = int(np.flatnonzero(finite)[-1])
        points.append(("end of flight", (float(lat[k]), float(lon[k]), float(t[k]))))
    for name, (la, lo, ti) in points:
        if not all(np.isfinite([la, lo, ti])):
            continue
        style = "landing" if name != "launch" else "launch"
        items.append(Feature(name, "Point", (lo, la), {"name": name, "t_s": ti, "frame": frame},
                             style, f"t = {ti:.3f} s", (("altitudeMode", "clampToGround"),),
                             digits=7))
    styles = (Style("powered", "ff2827d6", "4"), Style("coast", "ffb4771f", "3"),
              Style("launch", icon_color="ff00a000"), Style("landing", icon_color="ff000000"))
    tracks = body_tracks(result)
    items += _body_track_items(tracks, frame)
    for i in range(len(tracks)):
        styles += (Style(f"body{i}", _KML_BODY_COLORS[i % len(_KML_BODY_COLORS)], "2"),
                   Style(f"body{i}pt", icon_color=_KML_BODY_COLORS[i % len(_KML_BODY_COLORS)]))
    spent = (f"; each spent stage's track from its separation and its impact point "
             f"({', '.join(t[0] for t in tracks)}; property body)") if tracks else ""
    return Document("rocketjax nominal flight", items, styles,
                    f"Ground track in the {frame} Earth-fixed frame; "
                    f"{earth_note(result.scenario.solver.model.earth)}; "
                    f"status {result.doc['status']}{spent}")


def _physics_figures(result, out) -> list:
    """``cd.png`` with an ``[aerodynamics]`` table and ``wind.png`` with a ``[wind]`` profile
    (the wind as flown: the nominal member, scale and direction)."""
    from rocketjax.io import plots

    scenario, h, doc = result.scenario, result.flight.history, result.doc
    p = result.flight.params
    tb = doc["burnout_time_s"]
    paths = []
    if scenario.aerodynamics is not None:
        paths.append(plots.plot_cd(h.t_s, h.mach, h.cd, out / "cd.png", burnout_t=tb,
                                   table=(scenario.aerodynamics.mach, scenario.aerodynamics.cd)))
    if scenario.wind is not None:
        w = scenario.wind
        theta, scale = np.radians(float(p.wind_direction_deg)), float(p.wind_scale)
        east = scale * (w.east_mps * np.cos(theta) + w.north_mps * np.sin(theta))
        north = scale * (w.north_mps * np.cos(theta) - w.east_mps * np.sin(theta))
        alt = plots.plottable(h.alt_m)
        alt = alt[np.isfinite(alt)]
        top = float(alt.max()) if alt.size else None
        paths.append(plots.plot_wind(w.altitude_m, east, north, out / "wind.png",
                                     member=int(float(p.wind_member)), top_m=top))
    return paths


def write_nominal_files(result, out_dir) -> list:
    """Write the report's figures and the flight's files (``NOMINAL_FILES``) of a
    ``report.NominalResult`` into ``out_dir`` (created if needed); Earth-fixed values in the
    result's frame. Returns the written ``Path``s."""
    from rocketjax.io import plots  # matplotlib only when figures are written

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    scenario, frame, view, doc = result.scenario, result.frame, result.view, result.doc
    h = result.flight.history
    t, tb, alt = h.t_s, doc["burnout_time_s"], result.altitude_m()
    frame_word = "rotating frame" if frame == "rotating" else "seed report's frozen frame"
    gs = scenario.ground_station
    earth = scenario.solver.model.earth
    tracks = body_tracks(result)
    paths = [
        plots.plot_eci_state(t, h.r_eci_m, h.v_eci_mps, out / "eci_state.png", burnout_t=tb),
        plots.plot_kepler(t, result.kepler_history(), out / "kepler_elements.png", burnout_t=tb),
        plots.plot_ground_track(
            view.lat_deg, view.lon_deg, h.powered, out / "ground_track.png",
            launch=(view.lat_deg[0], view.lon_deg[0]),
            landing=(view.landing_lat_deg, view.landing_lon_deg) if _ends_on_ground(result)
            else None,
            station=(gs["latitude_deg"], gs["longitude_deg"]),
            title=f"Ground track ({frame_word}); " + (f"range {view.range_km:.1f} km"
                                                        if _ends_on_ground(result)
                                                        else f"no landing ({doc['status']})"),
            latitude="geodetic" if earth == "wgs84" else "geocentric",
            bodies=[(tr[0], tr[2], tr[3], None if tr[5] is None else tr[5][:2])
                    for tr in tracks]),
        plots.plot_trajectory_3d(view.r_ecef_m, h.powered, out / "trajectory_3d.png",
                                 title=f"Trajectory in ECEF ({frame_word})",
                                 end_label="landing" if _ends_on_ground(result)
                                 else "end of flight",
                                 bodies=[(tr[0], tr[6]) for tr in tracks]),
        plots.plot_tracking(t, view.az_deg, view.el_deg, out / "tracking.png", view.windows,
                            title=("Azimuth, elevation and slant range of the tracking antenna "
                                   f"({frame_word})"), slant_range_m=view.slant_range_m),
        plots.plot_dynamic_pressure(t, h.q_pa, out / "dynamic_pressure.png",
                                    max_q=(doc["max_q_time_s"], doc["max_q_pa"]), burnout_t=tb,
                                    apogee_time_s=doc["apogee_time_s"]),
        plots.plot_altitude(t, alt, out / "altitude.png",
                            apogee=(doc["apogee_time_s"], doc["apogee_km"]), burnout_t=tb,
                            dense=result.dense_altitude(),
                            bodies=[(tr[0], tr[1], tr[4]) for tr in tracks]),
        plots.plot_density(t, alt, h.density_kgpm3, out / "density.png", burnout_t=tb,
                           model=scenario.solver.model.atmosphere),
        plots.plot_mach(t, h.mach, out / "mach.png", burnout_t=tb),
    ]
    vh = result.vehicle_history()
    paths.append(plots.plot_thrust(*vh.thrust_curve(), *vh.mass_curve(), out / "thrust.png",
                                   events=doc.get("events", ())))
    paths += _physics_figures(result, out)
    paths = [Path(p) for p in paths]
    powered = np.asarray(h.powered, bool)
    write_table(out / "trajectory.csv", TRAJECTORY_COLUMNS, [
        t, *h.r_eci_m.T, *h.v_eci_mps.T, *view.r_ecef_m.T, view.lat_deg,
        view.lon_deg, alt, h.q_pa, powered.astype(int), np.asarray(h.layer, int), view.az_deg,
        view.el_deg, view.slant_range_m, *view.v_ecef_mps.T])
    write_table(out / "ground_track.csv", GROUND_TRACK_COLUMNS,
                [t, view.lat_deg, view.lon_deg, alt, powered.astype(int)])
    track = ground_track_document(result)
    write_kml(out / "ground_track.kml", track)
    write_geojson(out / "ground_track.geojson", track)
    write_json(out / "nominal.json", result.doc)
    return paths + [out / n for n in ("trajectory.csv", "ground_track.csv", "ground_track.kml",
                                      "ground_track.geojson", "nominal.json")]


# ---------------------------------------------------------------------------------------------
# rocketjax footprint
# ---------------------------------------------------------------------------------------------

_KML_COLORS = {("mc", 1): "ff0000ff", ("mc", 2): "ff00a5ff", ("mc", 3): "ff00ffff",
               ("linear", 1): "ffff0000", ("linear", 2): "ffff8000", ("linear", 3): "ffffff00"}
_KML_P_COLORS = {"mc": "ff800080", "linear": "ff808000"}  # ellipses of a given probability


_KML_ZONE_COLOR = "ff2a2aa5"  # the brown of the zones on footprint.png (aabbggrr)


def _body_color(i: int) -> str:
    return _KML_BODY_COLORS[i % len(_KML_BODY_COLORS)]


def _body_layer(result, entry, i: int, with_points: bool) -> Folder:
    """A spent stage's layer of the footprint map: its Monte Carlo and linear ellipses, its
    nominal and mean impact points and (``with_points``) every sample's impact point, each with
    the property ``body``; KML style ``body<i>`` (``i`` from 0 for the first spent stage)."""
    from rocketjax.io.maps import ellipse_label

    name = entry["name"]
    feats = []
    for method, k, p, la, lo in result.body_rings(entry):
        label = f"{name} {ellipse_label(method, k, p)}"
        feats.append(Feature(label, "Polygon", np.stack([lo, la], axis=1),
                             {"name": label, "body": name, "method": method, "sigma": k,
                              "probability": p}, f"body{i}", kml=(("tessellate", "1"),)))
    nom = entry.get("nominal") or {}
    if nom.get("landing_lat_deg") is not None:
        feats.append(Feature(f"{name} nominal impact", "Point",
                             (nom["landing_lon_deg"], nom["landing_lat_deg"]),
                             {"name": f"{name} nominal impact", "body": name}, f"body{i}pt"))
    if entry.get("mean_lat_deg") is not None:
        feats.append(Feature(f"{name} mean impact (Monte Carlo)", "Point",
                             (entry["mean_lon_deg"], entry["mean_lat_deg"]),
                             {"name": f"{name} mean impact (Monte Carlo)", "body": name},
                             f"body{i}pt"))
    pts = result.body_points(name) if with_points else None
    if pts is not None:
        feats += [Feature(f"{name} {int(j)}", "Point", (float(lo), float(la)),
                          {"name": f"{name} sample {int(j)}", "body": name, "sample": int(j)},
                          f"body{i}pt")
                  for la, lo, j in zip(*pts)]
    return Folder(name, feats)


def _zone_feature(zone, row, others=None) -> Feature:
    """A hazard zone (``zones.Zone``) as a map feature, as given (holes kept, already split at
    the antimeridian), with its (the payload's) row of the JSON ``zones`` table as properties;
    ``others``: the zone's ``p_inside`` of the other bodies and ``any`` (body -> value), added as
    ``p_inside_by_body`` when given."""
    polys = [[list(p.exterior.coords), *[list(r.coords) for r in p.interiors]]
             for p in getattr(zone.geometry, "geoms", [zone.geometry])]
    props = {"name": zone.name, **{k: v for k, v in row.items() if k != "name"}}
    if others:
        props["p_inside_by_body"] = {"payload": row["p_inside"], **others}

    def fmt(v):
        return "n/a" if v is None else f"{v:.4g}"

    desc = (f"P(impact inside) {fmt(row['p_inside'])}, 95 % interval {fmt(row['ci95_low'])} to "
            f"{fmt(row['ci95_high'])} ({row['n_inside']:,} impacts inside, {row['n_unknown']:,} "
            f"samples without a trustworthy impact point); linear Gaussian "
            f"{fmt(row['p_inside_linear'])}")
    if row.get("method") == "importance_sampling":  # --rare (cli.risk)
        desc = (f"P(impact inside) by importance sampling {fmt(row['p_inside'])}, 95 % interval "
                f"{fmt(row['ci95_low'])} to {fmt(row['ci95_high'])} ({row['n_rare_samples']:,} "
                f"flights about the design point, beta {row['beta']:.3f}); plain Monte Carlo "
                f"{row['mc']['n_inside']:,} impacts inside; linear Gaussian "
                f"{fmt(row['p_inside_linear'])}")
    if others:
        desc += "; P(impact inside) of " + ", ".join(
            f"{'any body' if b == 'any' else b} {fmt(v)}" for b, v in others.items())
    return Feature(zone.name, "Polygons", polys, props, "zone", desc, kml=(("tessellate", "1"),))


def footprint_document(result, with_points: bool = True, zones=None, zone_rows=None) -> Document:
    """The ellipses (polygons), the nominal and mean landing points and, with ``with_points``,
    the landed samples of a ``footprint.MonteCarloResult`` as a map document; with ``zones``
    (``zones.Zone``s) and their ``zone_rows`` (the JSON ``zones`` table: the payload's rows in
    zone order, then any other body's) also the hazard zones, each with its impact probability
    (the payload's, and with spent stages each body's and any body's under
    ``p_inside_by_body``)."""
    from rocketjax.io.maps import ellipse_label

    spent = (result.bodies or [])[1:]

    def props(d):  # with spent stages, every payload feature says its body too
        return {**d, "body": "payload"} if spent else d

    rings = []
    for method, k, p, la, lo in result.ellipse_rings():
        label = ellipse_label(method, k, p)
        rings.append(Feature(label, "Polygon", np.stack([lo, la], axis=1),
                             props({"name": label, "method": method, "sigma": k,
                                    "probability": p}),
                             f"{method}{k}" if (method, k) in _KML_COLORS else f"{method}p",
                             kml=(("tessellate", "1"),)))
    items = [Folder("ellipses", rings)]
    if zones:
        own = [r for r in zone_rows if r.get("body", "payload") == "payload"]
        others = [{r["body"]: r["p_inside"] for r in zone_rows
                   if r["name"] == z.name and r.get("body", "payload") != "payload"}
                  for z in zones]
        items.append(Folder("hazard zones", [_zone_feature(z, r, o) for z, r, o
                                             in zip(zones, own, others, strict=True)]))
    nom, stats = result.nominal, result.statistics
    if nom.get("landing_lat_deg") is not None:
        items.append(Feature("nominal landing", "Point",
                             (nom["landing_lon_deg"], nom["landing_lat_deg"]),
                             props({"name": "nominal landing"}) if spent else None))
    if stats.get("mean_lat_deg") is not None:
        items.append(Feature("mean landing (Monte Carlo)", "Point",
                             (stats["mean_lon_deg"], stats["mean_lat_deg"]),
                             props({"name": "mean landing (Monte Carlo)"}) if spent else None))
    pts = result.landed_points() if with_points else None
    if pts is not None:
        items.append(Folder("samples", [
            Feature(str(int(i)), "Point", (float(lo), float(la)),
                    props({"name": f"sample {int(i)}", "sample": int(i)}), "pt")
            for la, lo, i in zip(*pts)]))
    items += [_body_layer(result, entry, i, with_points) for i, entry in enumerate(spent)]
    styles = tuple(Style(f"{m}{k}", c, "2", poly_fill="0") for (m, k), c in _KML_COLORS.items())
    styles += tuple(Style(f"{m}p", c, "2", poly_fill="0") for m, c in _KML_P_COLORS.items())
    if zones:
        styles += (Style("zone", _KML_ZONE_COLOR, "2", poly_fill="0"),)
    for i in range(len(spent)):
        styles += (Style(f"body{i}", _body_color(i), "2", poly_fill="0"),
                   Style(f"body{i}pt", icon_color=_body_color(i), icon_scale="0.4"))
    n = result.samples.n if result.samples is not None else 0
    if pts is not None:
        note = f"every landed sample of the {n:,} as a point"
    elif n:
        note = (f"the landed samples are left out: points are written for runs of at most "
                f"{MAX_MAP_POINTS:,} samples, and this one has {n:,} (samples.csv has them all)")
    else:
        note = "no Monte Carlo samples (linear covariance)"
    layers = ("; the payload's layer (ellipses, samples), then one folder per spent stage "
              f"({', '.join(e['name'] for e in spent)}): its ellipses and impact points, each "
              "feature with the property body") if spent else ""
    return Document("rocketjax landing footprint", items,
                    styles + (Style("pt", icon_scale="0.4"),),
                    f"Ellipses, nominal and mean landing; {note}{layers}; "
                    f"{earth_note(result.scenario.solver.model.earth)}")


def write_footprint_files(result, out_dir, zones=None, zone_rows=None) -> list:
    """Write ``samples.csv`` (with samples), ``footprint.png``, ``histograms.png`` (with
    samples), ``footprint.kml`` and ``footprint.geojson`` of a ``footprint.MonteCarloResult``
    into ``out_dir``; ``zones`` (``zones.Zone``s) are outlined on ``footprint.png``, and with
    their ``zone_rows`` (the JSON ``zones`` table) written into the KML and GeoJSON with their
    probabilities. Returns the file names in that order."""
    from rocketjax.io.maps import plot_footprint, plot_histograms

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    files = []
    if result.samples is not None:
        write_samples_csv(out / "samples.csv", result.samples)
        files.append("samples.csv")
    plot_footprint(out / "footprint.png", result, zones=zones)
    files.append("footprint.png")
    if result.samples is not None:
        sm = result.samples
        m = min(sm.n_kept, MAX_HISTOGRAM_INPUTS)
        dispersed = [k for k in result.scenario.dispersion.names() if k in sm.names]
        inputs = ({k: v for k, v in sm.rows(np.arange(m)).items() if k in dispersed}
                  if dispersed and m else {})
        note = f" (the first {m:,} samples)" if m < sm.n else ""
        plot_histograms(out / "histograms.png", sm.outputs, nominal=result.nominal,
                        inputs=inputs,
                        input_nominal={k: result.scenario.input_value(sm.base, k)
                                       for k in inputs}, inputs_note=note)
        files.append("histograms.png")
    doc = footprint_document(result, result.samples is not None
                             and result.samples.n <= MAX_MAP_POINTS,
                             zones if zone_rows is not None else None, zone_rows)
    write_kml(out / "footprint.kml", doc)
    write_geojson(out / "footprint.geojson", doc)
    return files + ["footprint.kml", "footprint.geojson"]


# ---------------------------------------------------------------------------------------------
# rocketjax sweep
# ---------------------------------------------------------------------------------------------


def write_sweep_files(result, out_dir) -> list:
    """Write ``samples.csv`` and ``sweep.png`` of a ``sweep.SweepResult`` into ``out_dir``.
    Returns the file names."""
    from rocketjax.io.maps import plot_sweep

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    write_samples_csv(out / "samples.csv", result.samples)
    plot_sweep(out / "sweep.png", result)
    return ["samples.csv", "sweep.png"]


# ---------------------------------------------------------------------------------------------
# rocketjax iip
# ---------------------------------------------------------------------------------------------

IIP_COLUMNS = ("cut_time_s", "landing_lat_deg", "landing_lon_deg", "range_km", "flight_time_s",
               "status")


def _finite_runs(ok):
    """Index arrays of the runs of consecutive True values of a bool array."""
    idx = np.flatnonzero(ok)
    if not idx.size:
        return []
    breaks = np.flatnonzero(np.diff(idx) > 1) + 1
    return np.split(idx, breaks)


def iip_document(trace, launch=None) -> Document:
    """An IIP trace (``corridor.IIPTrace``) as a map document: the trace as a line (one per run
    of consecutive cut times with an impact point; cut at the antimeridian by the writers), each
    impact point with its cut time, and the launch site ``(lat, lon)`` when given."""
    from rocketjax.solver.flight import status_name

    lat, lon = np.asarray(trace.landing_lat_deg, float), np.asarray(trace.landing_lon_deg, float)
    t = np.asarray(trace.cut_time_s, float)
    ok = np.isfinite(lat) & np.isfinite(lon)
    kind = "with drag" if trace.drag else "vacuum"
    lines = []
    for run in _finite_runs(ok):
        if len(run) < 2:
            continue
        lines.append(Feature("IIP trace", "LineString", np.stack([lon[run], lat[run]], axis=1),
                             {"name": "IIP trace", "model": kind,
                              "cut_time_start_s": float(t[run[0]]),
                              "cut_time_end_s": float(t[run[-1]])}, "trace",
                             f"impact points of thrust cuts at t = {t[run[0]]:.3f} .. "
                             f"{t[run[-1]]:.3f} s ({kind})", (("tessellate", "1"),)))
    points = [Feature(f"t = {t[i]:.3f} s", "Point", (float(lon[i]), float(lat[i])),
                      {"name": f"cut at {t[i]:.3f} s", "cut_time_s": float(t[i]),
                       "range_km": float(trace.range_km[i]),
                       "flight_time_s": float(trace.flight_time_s[i]),
                       "status": status_name(trace.status[i])}, "iip",
                      f"impact {trace.flight_time_s[i]:.3f} s after launch, range "
                      f"{trace.range_km[i]:.3f} km")
              for i in np.flatnonzero(ok)]
    items = list(lines) + [Folder("impact points", points)]
    if launch is not None:
        items.append(Feature("launch", "Point", (float(launch[1]), float(launch[0])),
                             {"name": "launch"}, "launch"))
    n_out = int((~ok).sum())
    note = f"; {n_out} cut time(s) without an impact point left out" if n_out else ""
    return Document("rocketjax instantaneous impact points", items,
                    (Style("trace", "ff0000ff", "3"), Style("iip", icon_scale="0.5"),
                     Style("launch", icon_color="ff00a000")),
                    f"IIP trace ({kind}): where the vehicle comes down for a thrust cut at each "
                    f"cut time{note}")


def corridor_document(corridor) -> Document:
    """A dispersed IIP corridor (``corridor.IIPCorridor``) as a map document: the envelope
    (polygons), the 3-sigma ellipse of each cut time (polygons) and the mean IIP trace."""
    env = [Feature("corridor", "Polygon", np.stack([lon, lat], axis=1),
                   {"name": "corridor", "sigma": corridor.ellipses[0]["sigma"]
                    if corridor.ellipses and corridor.ellipses[0] else None,
                    "n_samples": corridor.n_samples},
                   "envelope", kml=(("tessellate", "1"),))
           for lat, lon in corridor.envelope]
    ells = []
    for t, n, e in zip(corridor.cut_time_s, corridor.n_impact, corridor.ellipses):
        if not e:
            continue
        rlat, rlon = (np.asarray(a, float) for a in e["ring"])
        ells.append(Feature(f"t = {t:.3f} s", "Polygon", np.stack([rlon, rlat], axis=1),
                            {"name": f"cut at {t:.3f} s", "cut_time_s": float(t),
                             "n_impact": int(n), "sigma": e["sigma"],
                             "semi_major_km": e["semi_major_km"],
                             "semi_minor_km": e["semi_minor_km"],
                             "orientation_deg": e["orientation_deg"]}, "ellipse",
                            kml=(("tessellate", "1"),)))
    mlat, mlon = np.asarray(corridor.mean_lat_deg), np.asarray(corridor.mean_lon_deg)
    ok = np.isfinite(mlat) & np.isfinite(mlon)
    mean = [Feature("mean IIP trace", "LineString", np.stack([mlon[r], mlat[r]], axis=1),
                    {"name": "mean IIP trace"}, "mean", kml=(("tessellate", "1"),))
            for r in _finite_runs(ok) if len(r) > 1]
    items = [Folder("corridor", env), Folder("3-sigma ellipses", ells)] + mean
    kind = "with drag" if corridor.drag else "vacuum"
    return Document("rocketjax IIP corridor", items,
                    (Style("envelope", "ff0080ff", "2", poly_fill="0"),
                     Style("ellipse", "800080ff", "1", poly_fill="0"),
                     Style("mean", "ff000000", "2")),
                    f"Dispersed IIP corridor ({kind}) of {corridor.n_samples:,} Monte Carlo "
                    f"samples (seed {corridor.seed}): the 3-sigma ellipse of the IIP at each cut "
                    "time and the area they sweep")


def write_iip_files(out_dir, trace, track=None, corridor=None, launch=None) -> list:
    """Write ``iip.csv``, ``iip.kml``, ``iip.geojson``, ``iip.png`` of a ``corridor.IIPTrace``
    and, with ``corridor`` (``corridor.IIPCorridor``), ``corridor.geojson`` and ``corridor.kml``
    into ``out_dir``. ``track``: the nominal ground track ``(lat, lon, powered)`` for the figure;
    ``launch``: ``(lat, lon)`` [deg]. Returns the file names."""
    from rocketjax.io.maps import plot_iip
    from rocketjax.solver.flight import status_name

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    write_table(out / "iip.csv", IIP_COLUMNS, [
        np.asarray(trace.cut_time_s, float), np.asarray(trace.landing_lat_deg, float),
        np.asarray(trace.landing_lon_deg, float), np.asarray(trace.range_km, float),
        np.asarray(trace.flight_time_s, float), [status_name(s) for s in trace.status]])
    doc = iip_document(trace, launch)
    write_kml(out / "iip.kml", doc)
    write_geojson(out / "iip.geojson", doc)
    plot_iip(out / "iip.png", trace, track, corridor, launch)
    files = ["iip.csv", "iip.kml", "iip.geojson", "iip.png"]
    if corridor is not None:
        cdoc = corridor_document(corridor)
        write_geojson(out / "corridor.geojson", cdoc)
        write_kml(out / "corridor.kml", cdoc)
        files += ["corridor.geojson", "corridor.kml"]
    return files
