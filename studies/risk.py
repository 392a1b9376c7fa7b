"""Risk products of a sounding rocket: the casualty expectation over a synthetic town, and the
probability of a shipping lane by plain Monte Carlo beside importance sampling (``--rare``).

    python3 studies/risk.py [--mc-samples 2000000] [--rare-samples 10000] [--seed 0]
                            [--casualty-area-m2 10] [--out studies/out/risk] [--regenerate]

The vehicle is the single-stage sounding rocket of studies/scenarios/sounding_rocket.toml (the
payload is its only body; spent stages join ``by_body`` when a multi-stage scenario exists). The
population is synthetic (studies/scenarios/town.asc, written by :func:`synthetic_population`;
``--regenerate`` writes it and studies/scenarios/lanes.geojson again): a town of
a few ten thousand people north-east of the footprint on 0.01 deg cells, a rural floor of 5
people per cell, NODATA (sea) east of 75.80 W. The lane is a 0.03 deg wide north-south band east
of the footprint, about 3.7 sigma out (P about 1e-4); a far lane of the same width about 5.3
sigma out (P about 1e-7) has importance sampling only (plain Monte Carlo sees nothing there).

It prints, side by side in one run:
* plain Monte Carlo of ``--mc-samples`` flights: Ec with its 95 % interval, the lane's P with
  its exact (Clopper-Pearson) and normal intervals, flights per second;
* importance sampling of ``--rare-samples`` flights about the lane's design point: P, its
  interval, the effective sample size, the design point, the seconds of the design-point search
  (compilation excluded: the landing Jacobian is compiled by the linear footprint first) and of
  the flights;
* whether the two intervals overlap, and the cost of plain Monte Carlo at the interval width of
  importance sampling (P (1 - P) / se^2 flights, at the plain run's flights per second) against
  the importance sampling's flights and seconds; and for Ec the flights plain Monte Carlo needs
  for a 10 % half-width.
Writes risk_study.json under ``--out``.
"""

import argparse
import json
import math
import time
from pathlib import Path

from rocketjax.solver.cpu import configure_cpu

configure_cpu()  # as the command line: every core a device

import jax  # noqa: E402
import numpy as np  # noqa: E402

import rocketjax as rj  # noqa: E402
from rocketjax.analysis.linear import linear_footprint  # noqa: E402
from rocketjax.analysis.rare import rare_zone_probability, zone_contains  # noqa: E402
from rocketjax.analysis.risk import RiskBody, casualty_expectation, load_population  # noqa: E402
from rocketjax.analysis.zones import (  # noqa: E402
    clopper_pearson,
    gaussian_zone_probability,
    load_zones,
)
from rocketjax.core.common import has_impact_point  # noqa: E402
from rocketjax.core.status import NO_IMPACT  # noqa: E402

HERE = Path(__file__).parent
SCENARIO = HERE / "scenarios" / "sounding_rocket.toml"
TOWN = HERE / "scenarios" / "town.asc"
LANES = HERE / "scenarios" / "lanes.geojson"
Z95 = 1.959963984540054
LANE = (-75.8267, -75.7967, 36.0, 37.0)  # lon west, lon east, lat south, lat north [deg]
FAR_LANE = (-75.7460, -75.7160, 36.0, 37.0)  # about 5.3 sigma out: P about 1e-7


def synthetic_population(path, lat_lo=36.25, lat_hi=36.65, lon_lo=-76.30, lon_hi=-75.70,
                         cell_deg=0.01, town=(36.50, -75.97, 1.5, 3000.0), rural=5.0,
                         sea_east_of=-75.80):
    """Write an ESRI ASCII grid of people per cell: a Gaussian town (centre lat, lon [deg],
    radius [km], peak people per cell) on a rural floor, NODATA east of ``sea_east_of``."""
    nr = int(round((lat_hi - lat_lo) / cell_deg))
    nc = int(round((lon_hi - lon_lo) / cell_deg))
    lat = lat_hi - (np.arange(nr) + 0.5) * cell_deg
    lon = lon_lo + (np.arange(nc) + 0.5) * cell_deg
    la, lo = np.meshgrid(lat, lon, indexing="ij")
    la0, lo0, r_km, peak = town
    d2 = ((la - la0) * 111.0) ** 2 + ((lo - lo0) * 111.0 * math.cos(math.radians(la0))) ** 2
    people = np.round(rural + peak * np.exp(-0.5 * d2 / r_km ** 2), 1)
    people[lo > sea_east_of] = -9999.0
    with open(path, "w") as f:
        f.write(f"ncols {nc}\nnrows {nr}\nxllcorner {lon_lo}\nyllcorner {lat_lo}\n"
                f"cellsize {cell_deg}\nNODATA_value -9999\n")
        for row in people:
            f.write(" ".join(f"{v:g}" for v in row) + "\n")
    return path


def lane_zones():
    feats = []
    for name, (w, e, s, n) in (("shipping lane", LANE), ("far lane", FAR_LANE)):
        ring = [[w, s], [e, s], [e, n], [w, n], [w, s]]
        feats.append({"type": "Feature", "properties": {"name": name},
                      "geometry": {"type": "Polygon", "coordinates": [ring]}})
    return {"type": "FeatureCollection", "features": feats}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--mc-samples", type=int, default=2_000_000)
    ap.add_argument("--rare-samples", type=int, default=10_000)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--casualty-area-m2", type=float, default=10.0)
    ap.add_argument("--out", default=str(HERE / "out" / "risk"))
    ap.add_argument("--regenerate", action="store_true",
                    help="write studies/scenarios/town.asc and lanes.geojson again first")
    a = ap.parse_args(argv)
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    sc = rj.load_scenario(SCENARIO)
    if a.regenerate:
        synthetic_population(TOWN)
        LANES.write_text(json.dumps(lane_zones(), indent=1))
    grid = load_population(TOWN)
    lane, far = load_zones(LANES)
    print(f"scenario {SCENARIO.name} (single stage; the payload is its only body), "
          f"{jax.device_count()} XLA CPU device(s)")

    # plain Monte Carlo
    t0 = time.perf_counter()
    fp = rj.monte_carlo(sc, a.mc_samples, a.seed, "mc", progress=False)
    t_mc = time.perf_counter() - t0
    o = fp.samples.outputs
    st = np.asarray(o["status"])
    imp = has_impact_point(st)
    unk = ~imp & (st != NO_IMPACT)
    n = len(st)
    body = RiskBody("payload", a.casualty_area_m2, o["landing_lat_deg"], o["landing_lon_deg"],
                    imp, unk)
    t0 = time.perf_counter()
    ce = casualty_expectation(grid, [body], n, sc.earth).doc
    t_ec = time.perf_counter() - t0
    inside = imp & zone_contains(lane.geometry, o["landing_lat_deg"], o["landing_lon_deg"])
    k = int(inside.sum())
    p_mc = k / n
    se_mc = math.sqrt(p_mc * (1 - p_mc) / n)
    cp = clopper_pearson(k, n)
    rate = fp.run.flights_per_s
    print(f"plain Monte Carlo: {n:,} flights in {t_mc:.1f} s ({rate:,.0f} flights/s, "
          f"compilation {fp.run.compile_s:.1f} s excluded)")
    print(f"  Ec {ce['ec']:.4g}  95 % [{ce['ec_ci95_low']:.4g}, {ce['ec_ci95_high']:.4g}]  "
          f"(casualty area {a.casualty_area_m2:g} m^2; {ce['n_outside']:,} off the grid or "
          f"NODATA; {ce['n_untrustworthy']} untrustworthy; {t_ec:.2f} s)")
    print(f"  lane: {k} of {n:,} inside, P {p_mc:.4g}, Clopper-Pearson [{cp[0]:.4g}, "
          f"{cp[1]:.4g}], normal +- {Z95 * se_mc:.3g}")

    # importance sampling about the design point
    t0 = time.perf_counter()
    lin = linear_footprint(sc)  # compiles the landing Jacobian the design-point search uses
    t_lin = time.perf_counter() - t0
    p_lin = gaussian_zone_probability(lane.geometry, lin["mean_lat_deg"], lin["mean_lon_deg"],
                                      lin["cov_en_km2"], earth=sc.earth)
    t0 = time.perf_counter()
    rr = rare_zone_probability(sc, lane, a.rare_samples, a.seed)
    t_rare = time.perf_counter() - t0
    r = rr.row
    dp = r["design_points"]
    n_dp_flights = rr.seconds["design_evaluations"] * (1 + len(r["design_point"]))
    print(f"importance sampling: {a.rare_samples:,} flights, design points "
          f"{[round(d['beta'], 3) for d in dp]} (beta) after "
          f"{rr.seconds['design_evaluations']} gradient evaluations "
          f"({rr.seconds['design_s']:.2f} s), flights {rr.seconds['flights_s']:.1f} s "
          f"(compilation {rr.seconds['compile_s']:.1f} s of it), "
          f"total {t_rare:.1f} s (linear footprint {t_lin:.1f} s before, its compilation)")
    print(f"  lane: P {r['p_inside']:.4g}  95 % [{r['ci95_low']:.4g}, {r['ci95_high']:.4g}]  "
          f"se {r['standard_error']:.3g}  ESS {r['effective_samples']:.0f}  "
          f"({r['n_inside_rare']:,} inside)")
    print("  design point: " + ", ".join(f"{k_} {v:.6g}" for k_, v in r["design_point"].items()))
    print(f"  linear Gaussian: {p_lin:.4g}")
    diff = abs(r["p_inside"] - p_mc)
    both = math.hypot(r["standard_error"], se_mc)
    overlap = r["ci95_low"] <= cp[1] and cp[0] <= r["ci95_high"]
    print(f"agreement: |P_is - P_mc| = {diff:.3g} = {diff / both:.2f} combined sigma; "
          f"intervals overlap: {overlap}")
    n_eq = r["plain_mc_equivalent"]
    t_eq = n_eq / rate
    is_flights = a.rare_samples + n_dp_flights
    is_s = rr.seconds["design_s"] + rr.seconds["flights_s"] - rr.seconds["compile_s"]
    print(f"cost at the interval width of importance sampling (+- {Z95 * r['standard_error']:.3g}"
          f"): plain Monte Carlo {n_eq:,.0f} flights, {t_eq:,.0f} s at {rate:,.0f} flights/s; "
          f"importance sampling {is_flights:,} flight equivalents (the design-point search as "
          f"{n_dp_flights} flights: one primal and one tangent per input per evaluation), "
          f"{is_s:.1f} s without compilation: {n_eq / is_flights:,.0f}x fewer flights, "
          f"{t_eq / is_s:,.0f}x less time")
    # a lane far out, where plain Monte Carlo sees nothing
    k_far = int(np.count_nonzero(imp & zone_contains(far.geometry, o["landing_lat_deg"],
                                                     o["landing_lon_deg"])))
    p_lin_far = gaussian_zone_probability(far.geometry, lin["mean_lat_deg"],
                                          lin["mean_lon_deg"], lin["cov_en_km2"], earth=sc.earth)
    rf = rare_zone_probability(sc, far, a.rare_samples, a.seed, zone_index=1)
    f = rf.row
    print(f"far lane: plain Monte Carlo {k_far} of {n:,} inside (Clopper-Pearson high "
          f"{clopper_pearson(k_far, n)[1]:.3g}); importance sampling P {f['p_inside']:.4g}  95 % "
          f"[{f['ci95_low']:.4g}, {f['ci95_high']:.4g}]  beta {f['beta']:.3f}  ESS "
          f"{f['effective_samples']:.0f}  ({rf.seconds['design_s'] + rf.seconds['flights_s']:.1f}"
          f" s); linear Gaussian {p_lin_far:.4g}; plain Monte Carlo would need "
          f"{f['plain_mc_equivalent']:,.0f} flights ({f['plain_mc_equivalent'] / rate / 86400:,.1f}"
          " days at this rate) for that interval")
    s_ec = (ce["ec_ci95_high"] - ce["ec"]) / Z95 * math.sqrt(n)
    n10 = (Z95 * s_ec / (0.1 * ce["ec"])) ** 2 if ce["ec"] > 0 else None
    if n10:
        print(f"Ec by plain Monte Carlo: a 10 % half-width needs {n10:,.0f} flights "
              f"({n10 / rate:,.1f} s)")
    doc = {"scenario": str(SCENARIO.name), "mc": {"n": n, "seconds": t_mc,
                                                  "flights_per_s": rate, "lane_inside": k,
                                                  "lane_p": p_mc, "lane_clopper_pearson": cp,
                                                  "lane_se": se_mc, "risk": ce},
           "rare": {**{k_: v for k_, v in r.items()}, "seconds": rr.seconds, "total_s": t_rare},
           "p_linear": p_lin, "overlap": overlap, "combined_sigma": diff / both,
           "plain_mc_equivalent_flights": n_eq, "plain_mc_equivalent_s": t_eq,
           "ratio_flights": n_eq / is_flights, "ratio_seconds": t_eq / is_s,
           "ec_flights_for_10_percent": n10,
           "far_lane": {"mc_inside": k_far, "p_linear": p_lin_far, "rare": f,
                        "seconds": rf.seconds}}
    (out / "risk_study.json").write_text(json.dumps(doc, indent=1, default=float))
    print(f"wrote {out / 'risk_study.json'}")


if __name__ == "__main__":
    main()
