"""A grid of targets around the seed case's nominal landing point, solved in one batch.

    python3 studies/targeting.py [--n 5] [--half-width-km 500] [--branch lofted|depressed]
                                 [--out studies/out/targeting]

Targets: an n x n grid in local east/north kilometres about the nominal landing point (default
5 x 5, +-500 km), mapped onto the sphere by the azimuthal-equidistant projection. All are solved
at once by ``rocketjax.targeting.solve_targets`` (trust-region Levenberg-Marquardt, vmapped, at
most 10 iterations), starting from the scenario's azimuth 90 deg / elevation 60 deg, with the
default ``SolverConfig``. Then each solution is re-flown through the independent reference path
(``rocketjax.reference.reference_flight``, DOP853 at rtol 1e-13) to measure how far it really lands
from its target, and the same targets are solved one at a time with ``solve_target`` for timing.

Writes ``targeting.png`` (azimuth and elevation of the solutions over the map), ``targeting.csv``
(one row per target) and ``targeting.json`` (timings and summary) under ``--out``. Timings: first
call (compile + solve) and the best of repeated calls (solve only), per target.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import platform
import sys
import time
from pathlib import Path

try:
    import rocketjax  # noqa: F401
except ModuleNotFoundError:  # run from a checkout without installing
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np  # noqa: E402

import rocketjax as rj  # noqa: E402
from rocketjax.analysis import targeting  # noqa: E402
from rocketjax.core.common import from_east_north_km, surface_distance_km  # noqa: E402
from rocketjax.reference.flight import reference_flight  # noqa: E402


def best_of(fn, repeats):
    best, out = math.inf, None
    for _ in range(repeats):
        t = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t)
    return best, out


def plot(path, lats, lons, res, site, nominal):
    from rocketjax.io.plots import new_figure, save_figure

    fig = new_figure((13, 6.2), layout="constrained")
    axes = fig.subplots(1, 2)
    ok = res.status == "converged"
    for ax, values, label, cmap in ((axes[0], res.azimuth_deg, "azimuth [deg]", "plasma"),
                                    (axes[1], res.elevation_deg, "elevation [deg]", "viridis")):
        sc = ax.scatter(lons[ok], lats[ok], c=values[ok], cmap=cmap, s=160, edgecolors="k",
                        zorder=3)
        if (~ok).any():
            ax.scatter(lons[~ok], lats[~ok], marker="x", c="r", s=80, zorder=3,
                       label="not converged")
        for la, lo, v, good in zip(lats, lons, values, ok):
            if good:
                ax.annotate(f"{v:.3f}", (lo, la), textcoords="offset points", xytext=(0, 10),
                            ha="center", fontsize=7)
        ax.plot(nominal[1], nominal[0], marker="*", c="orange", ms=16, mec="k", zorder=4,
                label="nominal landing (az 90, el 60)")
        ax.set_xlabel("longitude [deg E]")
        ax.set_ylabel("latitude [deg N]")
        ax.set_title(f"solution {label}")
        ax.grid(alpha=0.3)
        ax.set_aspect(1.0 / math.cos(math.radians(nominal[0])))
        fig.colorbar(sc, ax=ax, label=label, shrink=0.85)
        ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.1), fontsize=8, ncol=2)
    fig.suptitle(f"Launch angles landing on each target (site {site[0]:.4f} N {site[1]:.4f} E; "
                 f"{int(ok.sum())}/{ok.size} converged below 1 m)")
    save_figure(fig, path)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=5, help="grid points per side")
    ap.add_argument("--half-width-km", type=float, default=500.0)
    ap.add_argument("--branch", choices=("lofted", "depressed"), default=None)
    ap.add_argument("--max-iter", type=int, default=10)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--out", default=str(Path(__file__).resolve().parent / "out" / "targeting"))
    args = ap.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)

    scen = rj.default_scenario()
    p, cfg = scen.params(), scen.solver
    s = rj.fly_jit(rj.as_params(p), cfg)
    nominal = (float(s.landing_lat_deg), float(s.landing_lon_deg))
    offsets = np.linspace(-args.half_width_km, args.half_width_km, args.n)
    grid = [(e, n) for n in offsets[::-1] for e in offsets]
    east, north = np.array(grid).T
    lats, lons = from_east_north_km(east, north, *nominal)

    def batch():
        return targeting.solve_targets(p, cfg, lats, lons, max_iter=args.max_iter,
                                       branch=args.branch)

    t0 = time.perf_counter()
    res = batch()
    t_batch_first = time.perf_counter() - t0
    t_batch, res = best_of(batch, args.repeats)

    def singles():
        return [targeting.solve_target(p, cfg, la, lo, max_iter=args.max_iter,
                                       branch=args.branch) for la, lo in zip(lats, lons)]

    t0 = time.perf_counter()
    targeting.solve_target(p, cfg, lats[0], lons[0], max_iter=args.max_iter, branch=args.branch)
    t_single_first = time.perf_counter() - t0
    t_single, single = best_of(singles, args.repeats)

    ref_miss = []
    for k in range(len(lats)):
        if res.status[k] != "converged":
            ref_miss.append(math.nan)
            continue
        ref = reference_flight(p._replace(azimuth_deg=float(res.azimuth_deg[k]),
                                          elevation_deg=float(res.elevation_deg[k])))
        ref_miss.append(1e3 * float(surface_distance_km(ref["landing_lat_deg"],
                                                        ref["landing_lon_deg"], lats[k], lons[k])))
    ref_miss = np.array(ref_miss)

    n = len(lats)
    agree = max(max(abs(a.azimuth_deg - b), abs(a.elevation_deg - c))
                for a, b, c in zip(single, res.azimuth_deg, res.elevation_deg))
    summary = {
        "n_targets": n,
        "grid": f"{args.n} x {args.n}, +-{args.half_width_km:g} km east/north about the nominal "
                "landing point",
        "nominal_landing": nominal,
        "n_converged": int((res.status == "converged").sum()),
        "iterations_max": int(res.iterations.max()),
        "iterations_mean": float(res.iterations.mean()),
        "miss_m_max": float(np.nanmax(res.miss_m)),
        "reference_miss_m_max": float(np.nanmax(ref_miss)),
        "batch_first_call_s": t_batch_first,
        "batch_s": t_batch,
        "batch_s_per_target": t_batch / n,
        "single_first_call_s": t_single_first,
        "single_s_per_target": t_single / n,
        "batch_vs_single_max_angle_difference_deg": float(agree),
        "machine": f"{platform.machine()} {platform.processor() or ''}".strip(),
    }
    with open(out / "targeting.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["east_km", "north_km", "target_lat_deg", "target_lon_deg", "status",
                    "azimuth_deg", "elevation_deg", "iterations", "miss_m", "reference_miss_m",
                    "branch"])
        for k, (e, nn) in enumerate(grid):
            w.writerow([e, nn, lats[k], lons[k], res.status[k], res.azimuth_deg[k],
                        res.elevation_deg[k], res.iterations[k], res.miss_m[k], ref_miss[k],
                        res.branch[k]])
    (out / "targeting.json").write_text(json.dumps(summary, indent=2) + "\n")
    plot(out / "targeting.png", lats, lons, res, (p.latitude_deg, p.longitude_deg), nominal)

    print(f"{n} targets ({summary['grid']}): {summary['n_converged']} converged, iterations "
          f"max {summary['iterations_max']} mean {summary['iterations_mean']:.1f}, miss max "
          f"{summary['miss_m_max']:.3g} m (reference re-flight max "
          f"{summary['reference_miss_m_max']:.3g} m)")
    print(f"batch: first call {t_batch_first:.2f} s (compile + solve), then {t_batch:.3f} s = "
          f"{1e3 * t_batch / n:.1f} ms per target")
    print(f"single: first call {t_single_first:.2f} s, then {1e3 * t_single / n:.1f} ms per "
          f"target; batch and single agree to {agree:.1e} deg")
    print(f"wrote {out / 'targeting.png'}, targeting.csv, targeting.json")


if __name__ == "__main__":
    main()
