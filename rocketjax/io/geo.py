"""Maps as files: one KML 2.2 writer and one GeoJSON (RFC 7946) writer for the same features.

A :class:`Document` holds named styles and features (points, polylines and polygons in longitude,
latitude [deg] and optionally altitude [m]), grouped in folders or not. Both writers cut lines
and polygons where they cross the antimeridian (RFC 7946 section 3.1.9): a polyline becomes a
MultiLineString (KML: a MultiGeometry of LineStrings) whose parts end exactly on +-180, a polygon
becomes a MultiPolygon (KML: a MultiGeometry of Polygons) closed along the meridian. Edges are
straight lines in longitude and latitude, as RFC 7946 defines them, so crossings are interpolated
linearly. Areas that come already split (``"Polygons"`` features, with holes: hazard zones) are
written as given.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import NamedTuple
from xml.etree import ElementTree as ET

import numpy as np

from rocketjax.core.common import wrap_180_deg

__all__ = [
    "KML_NS",
    "Style",
    "Feature",
    "Folder",
    "Document",
    "split_antimeridian",
    "split_ring_antimeridian",
    "write_geojson",
    "write_kml",
]

KML_NS = "http://www.opengis.net/kml/2.2"
KML_DIGITS = 8  # decimals of longitude and latitude in KML when a feature sets none (~1 mm)


class Style(NamedTuple):
    """A KML style (colours as KML's aabbggrr hex); unset parts are left out."""

    id: str
    line_color: str | None = None
    line_width: str | None = None
    poly_fill: str | None = None
    icon_color: str | None = None
    icon_scale: str | None = None


class Feature(NamedTuple):
    """One point, polyline or polygon.

    Attributes:
      name: its name (KML ``name``; GeoJSON ``properties.name`` unless ``properties`` is given).
      kind: ``"Point"``, ``"LineString"``, ``"Polygon"`` or ``"Polygons"``.
      coords: a point ``(lon, lat[, alt])``, a polyline's points, a polygon's closed outer ring,
        or for ``"Polygons"`` a list of polygons, each a list of closed rings (the outer ring,
        then its holes) as GeoJSON writes them. ``"Polygons"`` are written as given, without the
        antimeridian cut (for areas that come already split at +-180 deg, such as hazard zones):
        GeoJSON Polygon or MultiPolygon, KML Polygon(s) with inner boundaries.
      properties: GeoJSON properties (default ``{"name": name}``).
      style: KML style id.
      description: KML description.
      kml: ``(tag, text)`` pairs inside the KML geometry, before the coordinates (e.g.
        ``("altitudeMode", "absolute")``).
      digits: decimals of longitude and latitude in both files (altitudes then 2); None: full
        precision in GeoJSON, ``KML_DIGITS`` in KML.
    """

    name: str
    kind: str
    coords: object
    properties: dict | None = None
    style: str | None = None
    description: str | None = None
    kml: tuple = ()
    digits: int | None = None


class Folder(NamedTuple):
    """A named group of features (a KML Folder; flattened in GeoJSON)."""

    name: str
    features: list


class Document(NamedTuple):
    """What both writers write: a name, a description, styles, and features or folders."""

    name: str
    items: list
    styles: tuple = ()
    description: str | None = None


# ---------------------------------------------------------------------------------------------
# The antimeridian
# ---------------------------------------------------------------------------------------------


def split_antimeridian(lon_deg, lat_deg, alt_m=None):
    """Cut a polyline where it crosses the antimeridian (RFC 7946 section 3.1.9).

    Consecutive points whose longitudes (in [-180, 180]) differ by more than 180 deg cross the
    antimeridian; the crossing latitude (and altitude) is interpolated and each part ends or starts
    exactly on +-180.

    Returns:
      list of parts, each a list of ``[lon, lat]`` (or ``[lon, lat, alt]``) positions.
    """
    lon = wrap_180_deg(np.asarray(lon_deg, float))
    lon = np.where((lon == -180.0) & (np.asarray(lon_deg, float) > 0), 180.0, lon)
    lat = np.asarray(lat_deg, float)
    alt = None if alt_m is None else np.asarray(alt_m, float)

    def pos(lo, la, al):
        return [lo, la] if alt is None else [lo, la, al]

    parts, cur = [], []
    for i in range(len(lon)):
        a = None if alt is None else float(alt[i])
        if i > 0 and abs(lon[i] - lon[i - 1]) > 180.0:
            lo0, lo1 = lon[i - 1], lon[i]
            east = lo0 > 0  # eastward crossing +180 -> -180
            edge0, edge1 = (180.0, -180.0) if east else (-180.0, 180.0)
            lo1u = lo1 + 360.0 if east else lo1 - 360.0
            f = (edge0 - lo0) / (lo1u - lo0) if lo1u != lo0 else 0.0
            la_c = float(lat[i - 1] + f * (lat[i] - lat[i - 1]))
            al_c = None if alt is None else float(alt[i - 1] + f * (alt[i] - alt[i - 1]))
            cur.append(pos(edge0, la_c, al_c))
            parts.append(cur)
            cur = [pos(edge1, la_c, al_c)]
        cur.append(pos(float(lon[i]), float(lat[i]), a))
    if cur:
        parts.append(cur)
    return parts


def _clip(ring, x, keep_below):
    """Sutherland-Hodgman: the part of a closed ring [(u, lat), ...] with u <= x (or u >= x)."""
    def inside(p):
        return p[0] <= x if keep_below else p[0] >= x

    out = []
    for p, q in zip(ring[:-1], ring[1:]):
        if inside(p):
            out.append(p)
        if inside(p) != inside(q):
            f = (x - p[0]) / (q[0] - p[0])
            out.append((x, p[1] + f * (q[1] - p[1])))
    if out and out[0] != out[-1]:
        out.append(out[0])
    return out


def split_ring_antimeridian(lon_deg, lat_deg):
    """Cut a closed polygon ring where it crosses the antimeridian.

    The ring's longitudes are unwrapped along its edges; each part between two meridians
    180 + 360 k is closed along them and shifted back into [-180, 180]. A ring that does not
    cross comes back unchanged; one that encircles a pole (its unwrapped longitude does not close)
    is returned as it is.

    Returns:
      list of closed rings, each a list of ``[lon, lat]`` positions.
    """
    lon, lat = np.asarray(lon_deg, float), np.asarray(lat_deg, float)
    unchanged = [[[float(a), float(b)] for a, b in zip(lon, lat)]]
    if len(lon) < 2:
        return unchanged
    u = lon[0] + np.concatenate([[0.0], np.cumsum(wrap_180_deg(np.diff(lon)))])
    if abs(u[-1] - u[0]) > 1e-9:
        return unchanged
    k_lo, k_hi = math.ceil((u.min() - 180.0) / 360.0), math.floor((u.max() - 180.0) / 360.0)
    cuts = [180.0 + 360.0 * k for k in range(k_lo, k_hi + 1) if u.min() < 180.0 + 360.0 * k
            < u.max()]
    if not cuts:
        return unchanged
    ring = list(zip(u.tolist(), lat.tolist()))
    edges = [-math.inf] + cuts + [math.inf]
    parts = []
    for a, b in zip(edges[:-1], edges[1:]):
        part = ring
        if a > -math.inf:
            part = _clip(part, a, keep_below=False)
        if b < math.inf and part:
            part = _clip(part, b, keep_below=True)
        if len(part) >= 4:
            shift = 360.0 * math.floor((0.5 * (max(a, u.min()) + min(b, u.max())) + 180.0) / 360.0)
            parts.append([[p[0] - shift, p[1]] for p in part])
    return parts


def _parts(f: Feature):
    """The geometry of a feature after the antimeridian cut: (kind, [coords of each part])."""
    if f.kind == "Point":
        return "Point", [list(f.coords)]
    pts = np.asarray(f.coords, float)
    if f.kind == "LineString":
        return "LineString", split_antimeridian(pts[:, 0], pts[:, 1],
                                                pts[:, 2] if pts.shape[1] > 2 else None)
    if f.kind == "Polygon":
        return "Polygon", split_ring_antimeridian(pts[:, 0], pts[:, 1])
    raise ValueError(f"unknown feature kind {f.kind!r}")


def _polygons(f: Feature):
    """The polygons of a ``"Polygons"`` feature: lists of rings (outer first) of positions."""
    return [[[list(map(float, p)) for p in ring] for ring in poly] for poly in f.coords]


def _features(items):
    for it in items:
        if isinstance(it, Folder):
            yield from it.features
        else:
            yield it


# ---------------------------------------------------------------------------------------------
# GeoJSON
# ---------------------------------------------------------------------------------------------


def _round(p, digits):
    if digits is None:
        return [float(x) for x in p]
    out = [round(float(p[0]), digits), round(float(p[1]), digits)]
    if len(p) > 2:
        out.append(round(float(p[2]), 2))
    return out


def _geojson_geometry(f: Feature) -> dict:
    if f.kind == "Polygons":
        polys = [[[_round(p, f.digits) for p in ring] for ring in poly] for poly in _polygons(f)]
        return ({"type": "Polygon", "coordinates": polys[0]} if len(polys) == 1
                else {"type": "MultiPolygon", "coordinates": polys})
    kind, parts = _parts(f)
    if kind == "Point":
        return {"type": "Point", "coordinates": _round(parts[0], f.digits)}
    parts = [[_round(p, f.digits) for p in part] for part in parts]
    if kind == "LineString":
        return ({"type": "LineString", "coordinates": parts[0]} if len(parts) == 1
                else {"type": "MultiLineString", "coordinates": parts})
    return ({"type": "Polygon", "coordinates": [parts[0]]} if len(parts) == 1
            else {"type": "MultiPolygon", "coordinates": [[p] for p in parts]})


def write_geojson(path, doc: Document) -> None:
    """``doc`` as a GeoJSON FeatureCollection (folders flattened, styles not written; the
    document's name and description as foreign members)."""
    feats = [{"type": "Feature",
              "properties": f.properties if f.properties is not None else {"name": f.name},
              "geometry": _geojson_geometry(f)} for f in _features(doc.items)]
    collection = {"type": "FeatureCollection", "name": doc.name}
    if doc.description is not None:
        collection["description"] = doc.description  # a foreign member (RFC 7946, 6.1)
    collection["features"] = feats
    text = json.dumps(collection, allow_nan=False)
    Path(path).write_text(text + "\n")


# ---------------------------------------------------------------------------------------------
# KML
# ---------------------------------------------------------------------------------------------


def _sub(parent, tag, text=None, **attrib):
    el = ET.SubElement(parent, f"{{{KML_NS}}}{tag}", attrib)
    if text is not None:
        el.text = text
    return el


def _kml_coords(points, digits) -> str:
    d = KML_DIGITS if digits is None else digits
    return " ".join(f"{p[0]:.{d}f},{p[1]:.{d}f}," + (f"{p[2]:.2f}" if len(p) > 2 else "0")
                    for p in points)


def _kml_geometry(parent, f: Feature):
    if f.kind == "Polygons":
        polys = _polygons(f)
        if len(polys) > 1:
            parent = _sub(parent, "MultiGeometry")
        for poly in polys:
            g = _sub(parent, "Polygon")
            for tag, text in f.kml:
                _sub(g, tag, text)
            for i, ring in enumerate(poly):
                b = _sub(g, "outerBoundaryIs" if i == 0 else "innerBoundaryIs")
                _sub(_sub(b, "LinearRing"), "coordinates", _kml_coords(ring, f.digits))
        return
    kind, parts = _parts(f)
    if len(parts) > 1:
        parent = _sub(parent, "MultiGeometry")
    for part in parts:
        g = _sub(parent, kind)
        for tag, text in f.kml:
            _sub(g, tag, text)
        if kind == "Polygon":
            ring = _sub(_sub(g, "outerBoundaryIs"), "LinearRing")
            _sub(ring, "coordinates", _kml_coords(part, f.digits))
        else:
            _sub(g, "coordinates", _kml_coords(part if kind != "Point" else [part], f.digits))


def _kml_style(parent, s: Style):
    st = _sub(parent, "Style", id=s.id)
    for element, children in (("LineStyle", (("color", s.line_color), ("width", s.line_width))),
                              ("PolyStyle", (("fill", s.poly_fill),)),
                              ("IconStyle", (("color", s.icon_color), ("scale", s.icon_scale)))):
        given = [(tag, text) for tag, text in children if text is not None]
        if given:
            el = _sub(st, element)
            for tag, text in given:
                _sub(el, tag, text)


def _kml_placemark(parent, f: Feature):
    pm = _sub(parent, "Placemark")
    _sub(pm, "name", f.name)
    if f.description is not None:
        _sub(pm, "description", f.description)
    if f.style is not None:
        _sub(pm, "styleUrl", f"#{f.style}")
    _kml_geometry(pm, f)


def write_kml(path, doc: Document) -> None:
    """``doc`` as a KML 2.2 document (UTF-8, indented)."""
    ET.register_namespace("", KML_NS)
    root = ET.Element(f"{{{KML_NS}}}kml")
    d = _sub(root, "Document")
    _sub(d, "name", doc.name)
    if doc.description is not None:
        _sub(d, "description", doc.description)
    for s in doc.styles:
        _kml_style(d, s)
    for it in doc.items:
        if isinstance(it, Folder):
            folder = _sub(d, "Folder")
            _sub(folder, "name", it.name)
            for f in it.features:
                _kml_placemark(folder, f)
        else:
            _kml_placemark(d, it)
    tree = ET.ElementTree(root)
    ET.indent(tree, space=" ")
    tree.write(path, encoding="UTF-8", xml_declaration=True)
