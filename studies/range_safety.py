"""Range-safety products of the seed's flight: the instantaneous-impact-point trace of the powered
flight with its 3-sigma corridor, and impact probabilities of zones.

    python3 studies/range_safety.py [--samples 1000] [--seed 0] [--every-s 2] [--out ...]

The vacuum IIP trace at every cut time (``rocketjax.corridor.iip_trace``), the trace with drag,
the dispersed corridor of ``--samples`` Monte Carlo samples (3-sigma ellipse per cut time and
their envelope), and, for two example zones about the nominal landing area (a sea box to clear
and a smaller box off its axis), the Monte Carlo impact fraction with its exact Clopper-Pearson
95 % interval beside the linear-covariance probability (``rocketjax.zones.zone_table``). Prints
the tables and timings; writes range_safety.png and range_safety.json.
"""

import argparse
import json
import time
from pathlib import Path

import numpy as np

import rocketjax as rj
from rocketjax.analysis.corridor import iip_corridor, iip_trace
from rocketjax.analysis.zones import zone_table, zones_from_geojson
from rocketjax.core.common import has_impact_point

HERE = Path(__file__).parent


def example_zones(lat0, lon0):
    """Two boxes about (lat0, lon0): a 4 x 1 deg sea box to clear, and a small box north of it."""
    def box(name, la, lo, dla, dlo):
        ring = [[lo - dlo, la - dla], [lo + dlo, la - dla], [lo + dlo, la + dla],
                [lo - dlo, la + dla], [lo - dlo, la - dla]]
        return {"type": "Feature", "properties": {"name": name},
                "geometry": {"type": "Polygon", "coordinates": [ring]}}
    return {"type": "FeatureCollection", "features": [
        box("sea box", lat0, lon0, 0.5, 2.0), box("north box", lat0 + 0.9, lon0 - 0.5, 0.3, 0.5)]}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=int, default=1000)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--every-s", type=float, default=2.0)
    ap.add_argument("--out", default=str(HERE / "out" / "range_safety"))
    a = ap.parse_args(argv)
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    sc = rj.default_scenario()

    t0 = time.perf_counter()
    vac = iip_trace(sc, a.every_s)
    t_vac = time.perf_counter() - t0
    t0 = time.perf_counter()
    drag = iip_trace(sc, a.every_s, drag=True)
    t_drag = time.perf_counter() - t0
    t0 = time.perf_counter()
    cor = iip_corridor(sc, a.samples, a.seed, a.every_s)
    t_cor = time.perf_counter() - t0
    print(f"IIP trace: {len(vac.cut_time_s)} cut times, vacuum {t_vac:.1f} s, with drag "
          f"{t_drag:.1f} s, corridor of {a.samples} samples {t_cor:.1f} s (compilation included)")
    print(f"  {'cut_s':>6s} {'vacuum lat':>11s} {'lon':>11s} {'range_km':>10s}  "
          f"{'drag range_km':>13s}  {'3-sigma a x b [km]':>20s}")
    for i in range(0, len(vac.cut_time_s), max(1, len(vac.cut_time_s) // 12)):
        e = cor.ellipses[i]
        ab = f"{e['semi_major_km']:.2f} x {e['semi_minor_km']:.2f}" if e else "-"
        print(f"  {vac.cut_time_s[i]:6.1f} {vac.landing_lat_deg[i]:11.5f} "
              f"{vac.landing_lon_deg[i]:11.5f} {vac.range_km[i]:10.2f}  "
              f"{drag.range_km[i]:13.2f}  {ab:>20s}")

    t0 = time.perf_counter()
    fp = rj.monte_carlo(sc, a.samples * 10, a.seed, "both")
    st = fp.statistics
    zones = zones_from_geojson(example_zones(st["mean_lat_deg"], st["mean_lon_deg"]),
                               "example zones")
    o = fp.samples.outputs
    impact = has_impact_point(o["status"])
    unknown = ~impact & (o["status"] != rj.integrator.NO_IMPACT)
    table = zone_table(zones, o["landing_lat_deg"], o["landing_lon_deg"], impact, unknown,
                       len(impact), fp.linear)
    print(f"zones ({a.samples * 10} samples, {time.perf_counter() - t0:.1f} s):")
    for z in table:
        print(f"  {z['name']:10s} inside {z['n_inside']:6d}  p {z['p_inside']:.4f}  95 % "
              f"[{z['ci95_low']:.4f}, {z['ci95_high']:.4f}]  linear {z['p_inside_linear']:.4f}")

    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(10, 6))
    sc_ = ax.scatter(vac.landing_lon_deg, vac.landing_lat_deg, c=vac.cut_time_s, s=12,
                     cmap="viridis", zorder=3, label="vacuum IIP")
    ax.plot(drag.landing_lon_deg, drag.landing_lat_deg, "k--", lw=0.8, label="IIP with drag")
    for lat, lon in cor.envelope:
        ax.fill(lon, lat, color="tab:orange", alpha=0.25, lw=0)
    ax.plot([], [], color="tab:orange", lw=6, alpha=0.3, label="3-sigma corridor")
    for z in zones:
        x, y = z.geometry.exterior.xy
        ax.plot(x, y, color="tab:red", lw=1)
        ax.annotate(z.name, (max(x) + 0.3, np.mean(y)), color="tab:red", ha="left", va="center")
    ax.plot(sc.launch["longitude_deg"], sc.launch["latitude_deg"], "k^", label="launch")
    fig.colorbar(sc_, ax=ax, label="cut time [s]")
    ax.set_xlabel("longitude [deg]")
    ax.set_ylabel("latitude [deg]")
    ax.set_title("Seed flight: instantaneous impact points, 3-sigma corridor, zones")
    ax.legend(loc="lower left")
    fig.tight_layout()
    fig.savefig(out / "range_safety.png", dpi=110)
    doc = {"iip": vac.points(), "iip_drag": drag.points(),
           "corridor": [{"cut_time_s": float(t), "n_impact": int(n),
                         **({k: e[k] for k in ("semi_major_km", "semi_minor_km",
                                                "orientation_deg")} if e else {})}
                        for t, n, e in zip(cor.cut_time_s, cor.n_impact, cor.ellipses)],
           "zones": table}
    (out / "range_safety.json").write_text(json.dumps(doc, indent=2, default=float))
    print(f"wrote {out / 'range_safety.png'} and range_safety.json")


if __name__ == "__main__":
    main()
