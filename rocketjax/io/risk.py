"""The files of the risk products: ``risk.csv`` and ``risk.png`` (``footprint --population``),
``rare.csv`` (``footprint --zones --rare``). Columns: docs/outputs.md."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from rocketjax.io.plots import new_figure, save_figure
from rocketjax.io.tables import write_table

__all__ = ["RISK_CSV_COLUMNS", "write_risk_files", "write_rare_csv", "plot_risk"]

RISK_CSV_COLUMNS = ("row", "col", "lat_deg", "lon_deg", "people", "area_m2")


def write_risk_files(out_dir, grid, ce, zones=None) -> list:
    """risk.csv (one row per grid cell hit: its centre, row/col, people, area, per body the
    impacts and the impact probability, the individual risk and the cell's Ec) and risk.png."""
    out = Path(out_dir)
    cells = ce.cells
    order = np.argsort(-cells["ec"], kind="stable") if len(cells["ec"]) else np.zeros(0, int)
    header = list(cells)
    cols = [np.asarray(cells[k])[order] for k in header]
    cols = [c.astype(np.int64) if c.dtype.kind in "iu" else c for c in cols]
    write_table(out / "risk.csv", header, [c.tolist() if c.dtype.kind in "iu" else c
                                           for c in cols])
    plot_risk(out / "risk.png", grid, ce, zones)
    return ["risk.png", "risk.csv"]


def plot_risk(path, grid, ce, zones=None):
    """risk.png: the population density (people per km^2, log colours) about the impacts, the
    impacts of every body, the zones; the title gives Ec and its interval."""
    from matplotlib.colors import LogNorm

    from rocketjax.io.maps import draw_zones

    fig = new_figure((8.0, 6.4), layout="constrained")
    ax = fig.add_subplot(1, 1, 1)
    lats = np.concatenate([h[0] for h in ce.hits.values()] or [np.zeros(0)])
    lons = np.concatenate([h[1] for h in ce.hits.values()] or [np.zeros(0)])
    south, north = grid.row_bounds_deg()
    x_edges = grid.x0_deg + grid.dx_deg * np.arange(grid.ncols + 1)
    y_edges = np.concatenate([[north[0]], south])  # north to south
    if len(lats):
        pad_y = max(3 * grid.dy_deg, 0.25 * (np.ptp(lats) + 1e-9))
        pad_x = max(3 * grid.dx_deg, 0.1 * (np.ptp(lons) + 1e-9))
        lon_lo, lon_hi = lons.min() - pad_x, lons.max() + pad_x
        lat_lo, lat_hi = lats.min() - pad_y, lats.max() + pad_y
    else:
        lon_lo, lon_hi, lat_lo, lat_hi = x_edges[0], x_edges[-1], y_edges[-1], y_edges[0]
    # the cells in view only (a grid of millions of cells stays cheap to draw)
    c0 = int(np.clip(np.floor((lon_lo - grid.x0_deg) / grid.dx_deg), 0, grid.ncols - 1))
    c1 = int(np.clip(np.ceil((lon_hi - grid.x0_deg) / grid.dx_deg), c0 + 1, grid.ncols))
    r0 = int(np.clip(np.floor((north[0] - lat_hi) / grid.dy_deg), 0, grid.nrows - 1))
    r1 = int(np.clip(np.ceil((north[0] - lat_lo) / grid.dy_deg), r0 + 1, grid.nrows))
    dens = grid.people[r0:r1, c0:c1] / grid.row_areas_m2()[r0:r1, None] * 1e6
    shown = np.where(dens > 0, dens, np.nan)
    if np.isfinite(shown).any():
        lo = float(np.nanmin(shown))
        hi = float(np.nanmax(shown))
        mesh = ax.pcolormesh(x_edges[c0:c1 + 1], y_edges[r0:r1 + 1], shown, cmap="YlOrRd",
                             norm=LogNorm(vmin=lo, vmax=max(hi, lo * 1.0001)), shading="flat",
                             zorder=0)
        fig.colorbar(mesh, ax=ax, label="people per km$^2$", shrink=0.8)
    nod = np.isnan(grid.people[r0:r1, c0:c1])
    if nod.any():
        ax.pcolormesh(x_edges[c0:c1 + 1], y_edges[r0:r1 + 1],
                      np.where(nod, 1.0, np.nan), cmap="Greys", vmin=0, vmax=4,
                      shading="flat", zorder=0)
    colors = ("tab:blue", "tab:green", "tab:purple", "tab:cyan", "tab:olive")
    for k, (name, (la, lo_)) in enumerate(ce.hits.items()):
        ax.plot(lo_, la, ".", ms=1.5, color=colors[k % len(colors)], alpha=0.5, zorder=3,
                label=f"{name} impacts ({len(la):,})")
    if zones:
        draw_zones(ax, zones)
    ax.set_xlim(lon_lo, lon_hi)
    ax.set_ylim(lat_lo, lat_hi)
    ax.set_aspect(1.0 / max(np.cos(np.radians(0.5 * (lat_lo + lat_hi))), 1e-3))
    ax.set_xlabel("longitude [deg]")
    ax.set_ylabel("latitude [deg] (geodetic)")
    r = ce.doc
    ax.set_title(f"Casualty expectation Ec = {r['ec']:.3g} (95 % [{r['ec_ci95_low']:.3g}, "
                 f"{r['ec_ci95_high']:.3g}]), {r['n_samples']:,} samples", fontsize=10)
    ax.legend(loc="lower left", fontsize=8, markerscale=6, framealpha=0.8)
    save_figure(fig, path)
    return path


def write_rare_csv(path, tables) -> None:
    """rare.csv: every importance sample of every zone and body: ``zone``, ``body``, ``sample``,
    the inputs flown, the latent coordinates ``u_<key>``, ``component`` (its design point),
    ``status``, landing (the body's own), ``inside``, ``untrustworthy``, ``weight`` (p(u) /
    q(u)). ``tables``: (zone, body, samples) or (zone, samples) (the payload's)."""
    from rocketjax.analysis.dispersion import INVALID_INPUT
    from rocketjax.core.status import STATUS_NAMES

    names = {**STATUS_NAMES, INVALID_INPUT: "invalid_input"}
    header = None
    cols = None
    for t in tables:
        zone, body, s = t if len(t) == 3 else (t[0], "payload", t[1])
        keys = list(s)
        if header is None:
            header = ["zone", "body"] + keys
            cols = {k: [] for k in header}
        n = len(s["sample"])
        cols["zone"] += [zone] * n
        cols["body"] += [body] * n
        for k in keys:
            v = np.asarray(s[k])
            if k == "status":
                cols[k] += [names.get(int(x), str(int(x))) for x in v]
            elif v.dtype.kind in "iu":
                cols[k] += v.tolist()
            else:
                cols[k] += list(v)
    write_table(path, header, [cols[k] for k in header])
