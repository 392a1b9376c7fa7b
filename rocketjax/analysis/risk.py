"""Casualty expectation of a footprint over a population grid.

* :func:`load_population` reads an ESRI ASCII grid (``.asc``: the header keys ``ncols``,
  ``nrows``, ``xllcorner`` or ``xllcenter``, ``yllcorner`` or ``yllcenter``, ``cellsize`` (or
  ``dx`` and ``dy``), optionally ``NODATA_value``; then one line per grid row, from north to
  south) of people per cell on WGS 84 geodetic longitude/latitude. The values are parsed by
  NumPy's ``loadtxt`` (about 1 s for 4 million cells, 2 s for 10 million); any defect is a
  :class:`PopulationGridError` whose one line names the file and the line.
* :func:`cell_area_m2`: the exact area of a longitude/latitude cell on the WGS 84 ellipsoid,
  ``A = b^2 dlon / 2 [q(lat2) - q(lat1)]`` with ``q(phi) = sin(phi) / (1 - e^2 sin^2(phi)) +
  atanh(e sin(phi)) / e`` (the area from the equator to latitude phi per radian of longitude;
  e.g. J. P. Snyder, "Map projections: a working manual", USGS PP 1395, 1987, eq. 3-12), its
  difference formed without cancellation.
* :func:`casualty_expectation`: ``Ec = (1/N) sum over samples i and bodies b of A_b x
  people(cell_bi) / area(cell_bi)``, A_b the body's casualty area; impacts outside the grid or in a
  NODATA cell count 0 people (``n_outside``); untrustworthy impacts (not flown, non-finite,
  inaccurate, step limit) are excluded and counted (``n_untrustworthy``). Its 95 % interval is
  normal, ``Ec +- 1.959964 s / sqrt(N)`` with s the standard deviation (ddof 1) of the per-sample
  contributions, clipped at 0; with no contribution at all, ``[0, 3 rho_max sum(A_b) / N]``
  (rho_max the grid's largest density: the rule of three for a hit anywhere).

What this Ec covers: the flights as modelled, with their dispersions only; no failure modes, no
breakup debris. It is one input of a range's risk analysis, not the analysis.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from rocketjax.core.constants import WGS84_B_M, WGS84_E2

__all__ = [
    "PopulationGridError",
    "PopulationGrid",
    "RiskBody",
    "CasualtyExpectation",
    "load_population",
    "read_population_text",
    "cell_area_m2",
    "geocentric_to_geodetic_deg",
    "casualty_expectation",
    "CasualtyAccumulator",
    "MAX_PLOT_POINTS",
    "Z95",
]

Z95 = 1.959963984540054  # the standard normal's 97.5 % quantile

_HEADER_KEYS = ("ncols", "nrows", "xllcorner", "xllcenter", "yllcorner", "yllcenter",
                "cellsize", "dx", "dy", "nodata_value")


class PopulationGridError(ValueError):
    """Bad population grid. ``str(err)`` is one line: ``"<file>: line N: <what is wrong>"``."""

    def __init__(self, source: str, detail: str, line: int | None = None):
        self.source, self.line = str(source), line
        self.detail = " ".join(str(detail).split())
        where = f"{self.source}: line {line}: " if line is not None else f"{self.source}: "
        super().__init__(where + self.detail)


@dataclass(frozen=True)
class PopulationGrid:
    """People per cell on a WGS 84 geodetic longitude/latitude grid.

    Attributes:
      people: (nrows, ncols) float64, row 0 the northernmost; NaN where the file has NODATA.
      x0_deg, y0_deg: longitude and latitude of the grid's lower-left (south-west) corner.
      dx_deg, dy_deg: cell width and height [deg].
      source: the file it came from.
    Cell (row r, column i) is ``[x0 + i dx, x0 + (i + 1) dx) x [ytop - (r + 1) dy, ytop - r dy)``
    with ``ytop = y0 + nrows dy`` (half-open, from the west and from the south).
    """

    people: np.ndarray
    x0_deg: float
    y0_deg: float
    dx_deg: float
    dy_deg: float
    source: str = "<grid>"

    @property
    def nrows(self) -> int:
        return int(self.people.shape[0])

    @property
    def ncols(self) -> int:
        return int(self.people.shape[1])

    def row_bounds_deg(self):
        """(south, north) latitudes [deg] of every row, (nrows,) arrays, row 0 the northernmost."""
        j = self.nrows - 1 - np.arange(self.nrows)  # rows counted from the south
        return self.y0_deg + j * self.dy_deg, self.y0_deg + (j + 1) * self.dy_deg

    def row_areas_m2(self) -> np.ndarray:
        """(nrows,) area of one cell of each row on the WGS 84 ellipsoid [m^2]."""
        s, n = self.row_bounds_deg()
        return cell_area_m2(s, n, self.dx_deg)

    def cell_of(self, lat_deg, lon_deg):
        """(row, col, inside) of geodetic points: ``inside`` False off the grid (row/col then 0).
        Longitudes are wrapped into the grid's span ``[x0, x0 + 360)`` first."""
        lat = np.asarray(lat_deg, np.float64)
        lon = np.asarray(lon_deg, np.float64)
        lon_w = self.x0_deg + np.mod(lon - self.x0_deg, 360.0)
        with np.errstate(invalid="ignore"):
            ci = np.floor((lon_w - self.x0_deg) / self.dx_deg)
            rj = np.floor((lat - self.y0_deg) / self.dy_deg)  # from the south
            inside = ((ci >= 0) & (ci < self.ncols) & (rj >= 0) & (rj < self.nrows)
                      & np.isfinite(lat) & np.isfinite(lon))
        col = np.where(inside, ci, 0).astype(np.int64)
        row = np.where(inside, self.nrows - 1 - rj, 0).astype(np.int64)
        return row, col, inside

    def max_density_per_m2(self) -> float:
        """The largest people per m^2 of any cell (0 for an empty grid)."""
        areas = self.row_areas_m2()
        with np.errstate(invalid="ignore"):
            per_row = np.nanmax(np.where(np.isnan(self.people), -np.inf, self.people), axis=1)
        dens = np.where(np.isfinite(per_row), per_row, 0.0) / areas
        return float(max(0.0, dens.max())) if dens.size else 0.0


def cell_area_m2(lat1_deg, lat2_deg, dlon_deg):
    """Area [m^2] on the WGS 84 ellipsoid of the cell between the latitudes lat1 < lat2 (geodetic,
    deg) over ``dlon_deg`` degrees of longitude (exact; module docstring). Broadcasts.

    The difference q(lat2) - q(lat1) is formed without cancellation (small cells near the poles
    keep full precision): with s = sin(lat), ``ds = 2 cos(mid) sin(dlat / 2)``, the first term's
    difference is ``ds (1 + e^2 s1 s2) / ((1 - e^2 s1^2)(1 - e^2 s2^2))`` and the second's
    ``atanh(e ds / (1 - e^2 s1 s2)) / e``."""
    e2 = WGS84_E2
    e = math.sqrt(e2)
    p1 = np.radians(np.asarray(lat1_deg, np.float64))
    p2 = np.radians(np.asarray(lat2_deg, np.float64))
    s1, s2 = np.sin(p1), np.sin(p2)
    ds = 2.0 * np.cos(0.5 * (p1 + p2)) * np.sin(0.5 * (p2 - p1))
    dq = (ds * (1.0 + e2 * s1 * s2) / ((1.0 - e2 * s1 * s1) * (1.0 - e2 * s2 * s2))
          + np.arctanh(e * ds / (1.0 - e2 * s1 * s2)) / e)
    return 0.5 * WGS84_B_M ** 2 * np.radians(dlon_deg) * dq


def geocentric_to_geodetic_deg(lat_deg):
    """Geodetic latitude [deg] of the WGS 84 surface point at geocentric latitude ``lat_deg``:
    ``tan(geodetic) = tan(geocentric) / (1 - e^2)`` (the sphere's landing latitudes are
    geocentric)."""
    lat = np.radians(np.asarray(lat_deg, np.float64))
    return np.degrees(np.arctan2(np.sin(lat), (1.0 - WGS84_E2) * np.cos(lat)))


# ---------------------------------------------------------------------------------------------
# Reading


def load_population(path) -> PopulationGrid:
    """The population grid of an ESRI ASCII file (module docstring).

    Raises:
      PopulationGridError: unreadable file, a missing, repeated, unknown or non-numeric header
        key, a non-positive size, a row of the wrong length, too few or too many rows, a value
        that is not a number, negative, NaN or infinite (other than NODATA), a grid outside
        the latitudes [-90, 90] or wider than 360 deg.
    """
    src = str(path)
    try:
        with open(path, encoding="ascii", errors="strict") as fh:
            text = fh.read()
    except (OSError, UnicodeDecodeError) as err:
        raise PopulationGridError(src, f"cannot read the population grid: {err}") from None
    return read_population_text(text, src)


def _header(lines, src):
    """The header's values by lower-case key and the number of header lines."""
    head: dict[str, float] = {}
    n = 0
    for n, line in enumerate(lines):
        parts = line.split()
        if not parts:
            raise PopulationGridError(src, "empty line in the header", n + 1)
        key = parts[0].lower()
        if not key[0].isalpha():
            break  # the first data row
        if key not in _HEADER_KEYS:
            raise PopulationGridError(src, f"unknown header key {parts[0]!r} (an ESRI ASCII "
                                      "grid: ncols, nrows, xllcorner|xllcenter, "
                                      "yllcorner|yllcenter, cellsize, NODATA_value)", n + 1)
        if len(parts) != 2:
            raise PopulationGridError(src, f"header key {parts[0]} needs exactly one value", n + 1)
        if key in head:
            raise PopulationGridError(src, f"header key {parts[0]} given twice", n + 1)
        try:
            head[key] = float(parts[1])
        except ValueError:
            raise PopulationGridError(src, f"{parts[0]} {parts[1]!r} is not a number",
                                      n + 1) from None
        if not math.isfinite(head[key]):
            raise PopulationGridError(src, f"{parts[0]} {parts[1]!r} is not finite", n + 1)
    else:
        n = len(lines)
    return head, n


def read_population_text(text: str, source: str = "<grid>") -> PopulationGrid:
    """:func:`load_population` on the file's text (``source`` names it in errors)."""
    src = source
    lines = text.splitlines()
    head, n_head = _header(lines, src)
    hl = n_head + 1  # the line after the header, for messages

    def need(*keys):
        got = [k for k in keys if k in head]
        if len(got) != 1:
            names = " or ".join(keys)
            what = "missing" if not got else "both given"
            raise PopulationGridError(src, f"header: {names} {what}", min(hl, len(lines)) or None)
        return got[0], head[got[0]]

    for key in ("ncols", "nrows"):
        need(key)
        v = head[key]
        if v != int(v) or v < 1:
            raise PopulationGridError(src, f"header: {key} must be a positive integer, got "
                                      f"{v:g}")
    ncols, nrows = int(head["ncols"]), int(head["nrows"])
    if "cellsize" in head and ("dx" in head or "dy" in head):
        raise PopulationGridError(src, "header: cellsize and dx/dy both given")
    if "cellsize" in head:
        dx = dy = head["cellsize"]
    elif "dx" in head and "dy" in head:
        dx, dy = head["dx"], head["dy"]
    else:
        raise PopulationGridError(src, "header: cellsize missing")
    if not (dx > 0 and dy > 0):
        raise PopulationGridError(src, "header: the cell size must be positive")
    kx, x = need("xllcorner", "xllcenter")
    ky, y = need("yllcorner", "yllcenter")
    x0 = x - 0.5 * dx if kx == "xllcenter" else x
    y0 = y - 0.5 * dy if ky == "yllcenter" else y
    tol = 1e-9 * max(1.0, nrows * dy)
    if y0 < -90.0 - tol or y0 + nrows * dy > 90.0 + tol:
        raise PopulationGridError(src, f"header: the grid spans latitudes {y0:g} to "
                                  f"{y0 + nrows * dy:g}, outside [-90, 90] (a WGS 84 "
                                  "longitude/latitude grid is expected)")
    if ncols * dx > 360.0 + 1e-9 * max(1.0, ncols * dx):
        raise PopulationGridError(src, f"header: the grid is {ncols * dx:g} deg wide, more than "
                                  "360")
    nodata = head.get("nodata_value")
    body = lines[n_head:]
    try:
        values = np.loadtxt(body, dtype=np.float64, ndmin=2, comments=None)
    except ValueError:
        _scan(body, n_head, ncols, src)  # names the line; raises
        raise PopulationGridError(src, "unreadable grid values") from None
    if values.shape[1] != ncols if values.size else True:
        _scan(body, n_head, ncols, src)
        raise PopulationGridError(src, f"expected {ncols} values per row")
    if values.shape[0] > nrows:  # the first row too many
        raise PopulationGridError(src, f"{values.shape[0]} rows of values, the header says "
                                  f"nrows {nrows}", n_head + _data_line(body, nrows) + 1)
    if values.shape[0] < nrows:  # the file ends early: its last line
        raise PopulationGridError(src, f"the values end after {values.shape[0]} rows, the header "
                                  f"says nrows {nrows}", len(lines))
    missing = values == nodata if nodata is not None else np.zeros(values.shape, bool)
    bad = ~missing & ~(np.isfinite(values) & (values >= 0.0))
    if bad.any():
        r, c = (int(v) for v in np.argwhere(bad)[0])
        i = _data_line(body, r)
        tok = body[i].split()[c]
        raise PopulationGridError(src, f"row {r + 1}, column {c + 1}: {tok} people "
                                  "(a count must be finite and >= 0, or the NODATA_value)",
                                  n_head + i + 1)
    people = np.where(missing, np.nan, values)
    return PopulationGrid(people, float(x0), float(y0), float(dx), float(dy), src)


def _data_line(body, row):
    """Index in ``body`` of the data row ``row`` (blank lines skipped, as loadtxt skips them)."""
    k = -1
    for i, line in enumerate(body):
        if line.strip():
            k += 1
            if k == row:
                return i
    return len(body)


def _scan(body, n_head, ncols, src):
    """Find the first bad data line (slow path, after loadtxt failed) and raise its error."""
    for i, line in enumerate(body):
        parts = line.split()
        if not parts:
            continue
        if len(parts) != ncols:
            raise PopulationGridError(src, f"{len(parts)} values, the header says ncols {ncols}",
                                      n_head + i + 1)
        for k, tok in enumerate(parts):
            try:
                float(tok)
            except ValueError:
                raise PopulationGridError(src, f"value {k + 1} {tok!r} is not a number",
                                          n_head + i + 1) from None


# ---------------------------------------------------------------------------------------------
# The casualty expectation


class RiskBody(NamedTuple):
    """The impacts of one body of the samples.

    ``lat_deg``/``lon_deg``: (n,) impact points (latitudes as the Earth model gives them);
    ``impact``: (n,) bool, a trustworthy ground impact point; ``unknown``: (n,) bool, no
    trustworthy one (not flown, non-finite, inaccurate, step limit); samples in neither (no
    impact within the horizon) hit nothing.
    """

    name: str
    casualty_area_m2: float
    lat_deg: np.ndarray
    lon_deg: np.ndarray
    impact: np.ndarray
    unknown: np.ndarray


class CasualtyExpectation(NamedTuple):
    """The JSON ``risk`` block (``doc``) and the per-cell table of risk.csv (``cells``)."""

    doc: dict
    cells: dict  # column -> (m,) arrays of the cells hit (risk.csv)
    hits: dict  # body name -> (lat [deg] geodetic, lon [deg]) of its impacts on the grid


MAX_PLOT_POINTS = 200_000  # impacts per body kept for risk.png


class _Moments:
    """Count, sum, mean and sum of squared deviations of per-sample values, merged chunk by chunk
    (T. F. Chan, G. H. Golub, R. J. LeVeque, 1979: the pairwise update)."""

    def __init__(self):
        self.n, self.total, self.mean, self.m2, self.any = 0, 0.0, 0.0, 0.0, False

    def add(self, x):
        x = np.asarray(x, np.float64)
        nb = len(x)
        if not nb:
            return
        mb = float(x.mean())
        m2b = float(np.sum((x - mb) ** 2))
        n = self.n + nb
        d = mb - self.mean
        self.mean += d * nb / n
        self.m2 += m2b + d * d * self.n * nb / n
        self.n = n
        self.total += float(x.sum())
        self.any |= bool(np.any(x > 0.0))

    def interval(self, no_hit_high):
        """(ec, low, high) (module docstring)."""
        n = self.n
        ec = self.total / n if n else 0.0
        if not self.any or n < 2:
            return ec, 0.0, float(max(no_hit_high, ec))
        half = Z95 * math.sqrt(self.m2 / (n - 1)) / math.sqrt(n)
        return ec, max(0.0, ec - half), ec + half


class CasualtyAccumulator:
    """Ec over samples given chunk by chunk (memory bounded for any number of samples): per
    body and in total the moments of the per-sample contributions, the counts, the impacts per
    grid cell. :func:`casualty_expectation` is one chunk of it.

    Args:
      grid: the population.
      areas: body name -> casualty area [m^2], the payload first.
      earth: "sphere" (geocentric latitudes: converted to geodetic for the lookup) or "wgs84".
    Raises:
      ValueError: every casualty area 0 (or one negative or not finite).
    """

    def __init__(self, grid: PopulationGrid, areas: dict, earth: str = "sphere"):
        self.grid, self.earth = grid, earth
        self.areas = {k: float(v) for k, v in areas.items()}
        vals = list(self.areas.values())
        if any(not (math.isfinite(a) and a >= 0.0) for a in vals) or not any(a > 0 for a in vals):
            raise ValueError("casualty areas must be finite and >= 0, and not all 0")
        self.rho_max = grid.max_density_per_m2()
        self.row_area = grid.row_areas_m2()
        self.total = _Moments()
        self.body = {k: _Moments() for k in self.areas}
        self.counts = {k: {"n_impacts": 0, "n_outside": 0, "n_nodata": 0, "n_untrustworthy": 0}
                       for k in self.areas}
        self.hits_by_cell: dict = {}
        self.hits = {k: ([], []) for k in self.areas}
        self._kept = dict.fromkeys(self.areas, 0)

    def add(self, bodies) -> None:
        """One chunk: a :class:`RiskBody` per body (every body of ``areas``, arrays of one
        length: the chunk's samples)."""
        grid = self.grid
        bodies = list(bodies)
        if sorted(b.name for b in bodies) != sorted(self.areas):
            raise ValueError(f"bodies {[b.name for b in bodies]}, expected {list(self.areas)}")
        m = len(bodies[0].impact)
        total = np.zeros(m)
        for b in bodies:
            area = self.areas[b.name]
            imp = np.asarray(b.impact, bool)
            unk = np.asarray(b.unknown, bool)
            lat = np.asarray(b.lat_deg, np.float64)
            lon = np.asarray(b.lon_deg, np.float64)
            if not (len(imp) == len(unk) == len(lat) == len(lon) == m):
                raise ValueError(f"body {b.name}: arrays of length {len(imp)}, expected {m}")
            finite = np.isfinite(lat) & np.isfinite(lon)
            unk = unk | (imp & ~finite)
            imp = imp & finite
            glat = geocentric_to_geodetic_deg(lat) if self.earth == "sphere" else lat
            row, col, on = grid.cell_of(np.where(imp, glat, 0.0), np.where(imp, lon, 0.0))
            on &= imp
            people = np.zeros(m)
            people[on] = grid.people[row[on], col[on]]
            nodata = on & np.isnan(people)
            people = np.where(nodata, 0.0, people)
            contrib = np.where(on, area * people / self.row_area[row], 0.0)
            total += contrib
            self.body[b.name].add(contrib)
            c = self.counts[b.name]
            c["n_impacts"] += int(np.count_nonzero(imp))
            c["n_outside"] += int(np.count_nonzero(imp & ~on)) + int(np.count_nonzero(nodata))
            c["n_nodata"] += int(np.count_nonzero(nodata))
            c["n_untrustworthy"] += int(np.count_nonzero(unk))
            good = on & ~nodata
            cells, counts = np.unique(row[good] * grid.ncols + col[good], return_counts=True)
            for cell, k in zip(cells.tolist(), counts.tolist()):
                d = self.hits_by_cell.setdefault(cell, {})
                d[b.name] = d.get(b.name, 0) + k
            room = MAX_PLOT_POINTS - self._kept[b.name]
            if room > 0:
                self.hits[b.name][0].append(glat[imp][:room])
                self.hits[b.name][1].append(lon[imp][:room])
                self._kept[b.name] += min(room, int(np.count_nonzero(imp)))
        self.total.add(total)

    def result(self) -> CasualtyExpectation:
        """The ``risk`` block, risk.csv's cells and the impacts for the figure."""
        n = self.total.n
        by_body = {}
        for name, area in self.areas.items():
            ec, lo, hi = self.body[name].interval(3.0 * self.rho_max * area / n if n else 0.0)
            by_body[name] = {"casualty_area_m2": area, "ec": ec, "ec_ci95_low": lo,
                             "ec_ci95_high": hi, **self.counts[name]}
        ec, lo, hi = self.total.interval(
            3.0 * self.rho_max * sum(self.areas.values()) / n if n else 0.0)
        tot = {k: sum(c[k] for c in self.counts.values())
               for k in ("n_outside", "n_nodata", "n_untrustworthy")}
        grid = self.grid
        doc = {"ec": ec, "ec_ci95_low": lo, "ec_ci95_high": hi, **tot, "n_samples": n,
               "interval": "normal 95 % from the per-sample contributions (ddof 1), clipped at "
                           "0; no hit: [0, 3 x the largest density x the casualty areas / N]",
               "max_density_per_km2": self.rho_max * 1e6, "by_body": by_body,
               "grid": {"source": grid.source, "ncols": grid.ncols, "nrows": grid.nrows,
                        "xllcorner": grid.x0_deg, "yllcorner": grid.y0_deg,
                        "cellsize_deg": [grid.dx_deg, grid.dy_deg]}}
        hits = {k: (np.concatenate(v[0]) if v[0] else np.zeros(0),
                    np.concatenate(v[1]) if v[1] else np.zeros(0)) for k, v in self.hits.items()}
        cells = _cell_table(grid, self.row_area, self.hits_by_cell, self.areas, n)
        return CasualtyExpectation(doc, cells, hits)


def casualty_expectation(grid: PopulationGrid, bodies, n_samples: int,
                         earth: str = "sphere") -> CasualtyExpectation:
    """Ec of the samples' impacts on ``grid`` (module docstring), all in one chunk of
    :class:`CasualtyAccumulator`.

    Args:
      grid: the population.
      bodies: :class:`RiskBody` per body (the payload first), each of length ``n_samples``.
      n_samples: N, the denominator (every sample).
      earth: "sphere" (the latitudes are geocentric: converted to geodetic for the lookup) or
        "wgs84".
    Returns:
      :class:`CasualtyExpectation`.
    Raises:
      ValueError: every casualty area 0 (or one negative), or arrays of other lengths.
    """
    bodies = list(bodies)
    acc = CasualtyAccumulator(grid, {b.name: b.casualty_area_m2 for b in bodies}, earth)
    for b in bodies:
        if len(b.impact) != int(n_samples):
            raise ValueError(f"body {b.name}: arrays of length {len(b.impact)}, expected "
                             f"{int(n_samples)}")
    acc.add(bodies)
    return acc.result()


def _cell_table(grid, row_area, hits_by_cell, areas, n):
    """risk.csv's columns for every cell hit: its centre, row/col, people, area, impacts per
    body, the individual risk (sum over bodies of A_b x impact probability / area) and its Ec
    (individual risk x people)."""
    keys = sorted(hits_by_cell)
    m = len(keys)
    rows = np.array([k // grid.ncols for k in keys], np.int64)
    cols = np.array([k % grid.ncols for k in keys], np.int64)
    south, north = grid.row_bounds_deg()
    out = {"row": rows, "col": cols,
           "lat_deg": 0.5 * (south[rows] + north[rows]) if m else np.zeros(0),
           "lon_deg": grid.x0_deg + (cols + 0.5) * grid.dx_deg,
           "people": grid.people[rows, cols] if m else np.zeros(0),
           "area_m2": row_area[rows] if m else np.zeros(0)}
    ir = np.zeros(m)
    for name, a in areas.items():
        k = np.array([hits_by_cell[c].get(name, 0) for c in keys], np.int64)
        out[f"{name}_impacts"] = k
        out[f"{name}_impact_probability"] = k / n if n else k * 0.0
        ir += a * (k / n if n else 0.0)
    out["individual_risk"] = ir / out["area_m2"] if m else ir
    out["ec"] = out["individual_risk"] * out["people"]
    return out
