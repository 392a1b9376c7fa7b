"""Risk products of a two-stage vehicle, per body: the casualty expectation over a synthetic town
and the probability of a synthetic shipping lane for the payload and each spent stage, by plain
Monte Carlo beside importance sampling (``--rare``), with the cost of each at the same interval.

    python3 studies/risk_two_stage.py [--mc-samples 300000] [--rare-samples 4000] [--seed 0]
                                      [--check off] [--out studies/out/risk_two_stage]
                                      [--regenerate]

The vehicle is studies/scenarios/two_stage_dart.toml with its own [dispersion] (azimuth,
elevation, the booster's thrust scale, both stages' drag scales, the sustainer's uniform ignition
delay): three bodies, the dart payload (about 125 km downrange), the sustainer (about 82 km) and
the booster (about 3 km). The population (studies/scenarios/dart_town.asc) and the lane
(studies/scenarios/dart_lane.geojson) are synthetic, placed from the linear footprint of every
body (``--regenerate`` writes them again): 0.01 deg cells from 67.70 to 69.50 N and 19.50 to
21.70 E, a rural floor of 3 people per cell, a town of a few ten thousand people 2.5 km west of
the sustainer's mean impact; the lane a 10 km wide band east of the ground track whose west edge
runs beside each body's footprint, parallel to its major axis, at the distance along its minor
axis of a linear probability of 1e-6 (payload), 1e-4 (sustainer) and 1e-5 (booster).

It prints, side by side in one run:
* plain Monte Carlo of ``--mc-samples`` flights (every body flown): Ec per body with its 95 %
  interval, and per body the lane's impacts with the exact (Clopper-Pearson) interval; the
  flights per second;
* per body, importance sampling of ``--rare-samples`` flights about its lane design point (found
  on its own landing's exact Jacobian): P, its 95 % interval, the effective sample size, beta,
  the seconds of the design-point search and of the flights (compilation excluded);
* per body the cost of plain Monte Carlo at the interval width of importance sampling
  (P (1 - P) / se^2 flights, in seconds at the plain run's flights per second) against the
  importance sampling's flights (the design-point search counted as flights) and seconds.

Every flight is checked as ``--check`` says (default ``off``: the integrator's own statuses; the
command line's default ``estimate`` flies every flight again at half the steps, about 3 times the
cost, plain Monte Carlo and importance sampling alike, so the cost ratios stay about the same).
The default sizes keep the run to a few minutes on a shared 2-core machine: 312 s with an empty
compilation cache (each of the two landing Jacobians, every body's and the payload's alone, about
70 s to compile), 113 to 193 s with a warm one.
Writes risk_two_stage.json under ``--out``.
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
from scipy.stats import norm  # noqa: E402

import rocketjax as rj  # noqa: E402
from rocketjax.analysis.linear import linear_footprint  # noqa: E402
from rocketjax.analysis.rare import rare_zone_probability, zone_contains  # noqa: E402
from rocketjax.analysis.risk import casualty_expectation, load_population  # noqa: E402
from rocketjax.analysis.zones import (  # noqa: E402
    clopper_pearson,
    gaussian_zone_probability,
    load_zones,
)
from rocketjax.cli.risk import _bodies  # noqa: E402
from rocketjax.core import common  # noqa: E402
from rocketjax.core.params import body_names  # noqa: E402

HERE = Path(__file__).parent
SCENARIO = HERE / "scenarios" / "two_stage_dart.toml"
TOWN = HERE / "scenarios" / "dart_town.asc"
LANE = HERE / "scenarios" / "dart_lane.geojson"
Z95 = 1.959963984540054
LANE_P = {"payload": 1e-6, "sustainer": 1e-4, "booster": 1e-5}  # linear P of each edge segment
AREAS_M2 = {"payload": 3.0, "booster": 12.0, "sustainer": 6.0}  # casualty areas (debris + person)


def _en_fns(earth):
    from rocketjax.analysis import geodesy_host

    if earth == "wgs84":
        return geodesy_host.to_east_north_km, geodesy_host.from_east_north_km
    return common.to_east_north_km, common.from_east_north_km


def _axes(cov):
    """(sigma major, sigma minor, major unit vector pointing north, minor unit vector pointing
    east) of a 2x2 (east, north) covariance."""
    w, v = np.linalg.eigh(np.asarray(cov))
    major, minor = v[:, 1], v[:, 0]
    major = major if major[1] >= 0 else -major
    minor = minor if minor[0] >= 0 else -minor
    return math.sqrt(w[1]), math.sqrt(w[0]), major, minor


def synthetic_files(lin_bodies, earth, town_path=TOWN, lane_path=LANE):
    """Write the population grid and the lane (module docstring) from each body's linear
    footprint (name -> dict with mean_lat_deg, mean_lon_deg, cov_en_km2)."""
    to_en, from_en = _en_fns(earth)
    # the lane's west edge: south to north, beside each body's footprint (its major axis, at
    # the minor-axis distance of LANE_P), 3 major sigmas either side of the mean
    order = sorted(lin_bodies, key=lambda b: lin_bodies[b]["mean_lat_deg"])
    west = []
    for k, name in enumerate(order):
        b = lin_bodies[name]
        s_maj, s_min, major, minor = _axes(b["cov_en_km2"])
        d = float(norm.isf(LANE_P[name])) * s_min
        ends = (-3.0, 3.0) if 0 < k < len(order) - 1 else ((-3.0 - 30.0 / s_maj, 3.0) if k == 0
                                                            else (-3.0, 3.0 + 30.0 / s_maj))
        if len(order) == 1:
            ends = (-3.0 - 30.0 / s_maj, 3.0 + 30.0 / s_maj)
        for t in ends:
            e, n = d * minor + t * s_maj * major
            la, lo = from_en(e, n, b["mean_lat_deg"], b["mean_lon_deg"])
            west.append((float(lo), float(la), name))
    east = []
    for lo, la, _ in west:  # 10 km east of the west edge, along the local east
        la2, lo2 = from_en(10.0, 0.0, la, lo)
        east.append((float(lo2), float(la2)))
    ring = [(lo, la) for lo, la, _ in west] + east[::-1]
    ring.append(ring[0])
    lane_path.write_text(json.dumps({"type": "FeatureCollection", "features": [
        {"type": "Feature", "properties": {"name": "shipping lane"},
         "geometry": {"type": "Polygon", "coordinates": [[list(c) for c in ring]]}}]}, indent=1))
    # the population: a rural floor and a Gaussian town 2.5 km west of the sustainer's mean
    lat_lo, lat_hi, lon_lo, lon_hi, cell = 67.70, 69.50, 19.50, 21.70, 0.01
    nr, nc = int(round((lat_hi - lat_lo) / cell)), int(round((lon_hi - lon_lo) / cell))
    lat = lat_hi - (np.arange(nr) + 0.5) * cell
    lon = lon_lo + (np.arange(nc) + 0.5) * cell
    la, lo = np.meshgrid(lat, lon, indexing="ij")
    s = lin_bodies["sustainer"]
    tla, tlo = from_en(-2.5, 0.0, s["mean_lat_deg"], s["mean_lon_deg"])
    e, n = to_en(la.ravel(), lo.ravel(), float(tla), float(tlo))
    d2 = (np.asarray(e) ** 2 + np.asarray(n) ** 2).reshape(la.shape)
    people = np.round(3.0 + 1500.0 * np.exp(-0.5 * d2 / 1.5 ** 2), 1)
    with open(town_path, "w") as f:
        f.write(f"ncols {nc}\nnrows {nr}\nxllcorner {lon_lo}\nyllcorner {lat_lo}\n"
                f"cellsize {cell}\nNODATA_value -9999\n")
        for row in people:
            f.write(" ".join(f"{v:g}" for v in row) + "\n")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--mc-samples", type=int, default=300_000)
    ap.add_argument("--rare-samples", type=int, default=4000)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--check", choices=("off", "estimate", "indicator"), default="off")
    ap.add_argument("--out", default=str(HERE / "out" / "risk_two_stage"))
    ap.add_argument("--regenerate", action="store_true",
                    help="write studies/scenarios/dart_town.asc and dart_lane.geojson again")
    a = ap.parse_args(argv)
    t_all = time.perf_counter()
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    sc = rj.load_scenario(SCENARIO)
    names = body_names(sc.solver.model)
    print(f"scenario {SCENARIO.name}: bodies {', '.join(names)}; {jax.device_count()} XLA CPU "
          f"device(s); every flight checked: {a.check}")
    t0 = time.perf_counter()
    lin = linear_footprint(sc, bodies=True)  # compiles every body's landing Jacobian
    t_lin = time.perf_counter() - t0
    lin_b = {"payload": lin, **{n: b for n, b in zip(names[1:], lin.pop("_bodies"))}}
    t0 = time.perf_counter()
    linear_footprint(sc)  # compiles the payload-only Jacobian of the payload's design point
    t_lin_payload = time.perf_counter() - t0
    if a.regenerate or not (TOWN.exists() and LANE.exists()):
        synthetic_files(lin_b, sc.earth)
        print(f"wrote {TOWN} and {LANE}")
    grid = load_population(TOWN)
    lane, = load_zones(LANE)
    p_lin = {n: gaussian_zone_probability(lane.geometry, b["mean_lat_deg"], b["mean_lon_deg"],
                                          b["cov_en_km2"], earth=sc.earth)
             for n, b in lin_b.items()}
    print(f"linear footprint of every body {t_lin:.1f} s, of the payload alone "
          f"{t_lin_payload:.1f} s (their compilations: the design-point searches' Jacobians)")

    # plain Monte Carlo
    t0 = time.perf_counter()
    fp = rj.monte_carlo(sc, a.mc_samples, a.seed, "mc", progress=False, check=a.check)
    t_mc = time.perf_counter() - t0
    o = fp.samples.outputs
    n = len(o["status"])
    rate = fp.run.flights_per_s
    print(f"plain Monte Carlo: {n:,} flights in {t_mc:.1f} s ({rate:,.0f} flights/s, "
          f"compilation {fp.run.compile_s:.1f} s excluded)")
    t0 = time.perf_counter()
    ce = casualty_expectation(grid, _bodies(o, AREAS_M2), n, sc.earth).doc
    print(f"  Ec {ce['ec']:.4g}  95 % [{ce['ec_ci95_low']:.4g}, {ce['ec_ci95_high']:.4g}]  "
          f"({ce['n_outside']:,} impact(s) off the grid, {ce['n_untrustworthy']} untrustworthy; "
          f"{time.perf_counter() - t0:.2f} s)")
    for name, b in ce["by_body"].items():
        print(f"    {name:<10} casualty area {b['casualty_area_m2']:>4g} m^2  Ec {b['ec']:.4g}  "
              f"95 % [{b['ec_ci95_low']:.4g}, {b['ec_ci95_high']:.4g}]")
    mc = {}
    for name in names:
        pre = "" if name == "payload" else f"{name}_"
        st = np.asarray(o[pre + "status"])
        inside = common.has_impact_point(st) & zone_contains(
            lane.geometry, o[pre + "landing_lat_deg"], o[pre + "landing_lon_deg"])
        unk = common.untrustworthy(st)
        k, u = int(inside.sum()), int(unk.sum())
        cp = (clopper_pearson(k, n)[0], clopper_pearson(k + u, n)[1])
        p = k / n
        mc[name] = {"inside": k, "unknown": u, "p": p, "clopper_pearson": cp,
                    "se": math.sqrt(p * (1 - p) / n)}

    # importance sampling, per body
    rare = {}
    for name in names:
        rr = rare_zone_probability(sc, lane, a.rare_samples, a.seed, body=name, check=a.check)
        r, s = rr.row, rr.seconds
        n_dp = s["design_evaluations"] * (1 + len(r["design_point"]))
        is_s = s["design_s"] + s["flights_s"] - s["compile_s"]
        rare[name] = {"row": r, "seconds": s, "design_flights": n_dp, "is_s": is_s}

    print(f"shipping lane, per body: plain Monte Carlo ({n:,} flights) beside importance "
          f"sampling ({a.rare_samples:,} flights per body about its design point)")
    print(f"    {'body':<10} {'linear':>9} | {'MC in':>5} {'MC P':>9} {'Clopper-Pearson 95 %':>22}"
          f" | {'IS P':>9} {'IS 95 %':>22} {'beta':>6} {'ESS':>5} | overlap")
    summary = {}
    for name in names:
        m, r = mc[name], rare[name]["row"]
        overlap = r["ci95_low"] <= m["clopper_pearson"][1] and m["clopper_pearson"][0] <= r[
            "ci95_high"]
        print(f"    {name:<10} {p_lin[name]:9.3g} | {m['inside']:>5} {m['p']:9.3g} "
              f"[{m['clopper_pearson'][0]:9.3g}, {m['clopper_pearson'][1]:9.3g}] | "
              f"{r['p_inside']:9.3g} [{r['ci95_low']:9.3g}, {r['ci95_high']:9.3g}] "
              f"{r['beta']:6.3f} {r['effective_samples']:5.0f} | {overlap}")
        summary[name] = {"overlap": overlap}
    print("cost at the interval width of importance sampling (check "
          f"{a.check} for both): plain Monte Carlo P (1 - P) / se^2 flights at {rate:,.0f} "
          "flights/s, against importance sampling's flights (the design-point search as one "
          "primal and one tangent per input per evaluation) and seconds (compilation excluded)")
    for name in names:
        r, x = rare[name]["row"], rare[name]
        n_eq = r["plain_mc_equivalent"]
        is_f = a.rare_samples + x["design_flights"]
        if n_eq is None:
            print(f"    {name:<10} no flight inside: no interval width to compare")
            continue
        t_eq = n_eq / rate
        print(f"    {name:<10} +- {Z95 * r['standard_error']:.3g}: plain {n_eq:,.0f} flights "
              f"({t_eq:,.0f} s = {t_eq / 3600:,.1f} h); importance sampling {is_f:,} flights "
              f"({x['seconds']['design_evaluations']} gradient evaluations), {x['is_s']:.1f} s "
              f"(design point {x['seconds']['design_s']:.1f} s): {n_eq / is_f:,.0f}x fewer "
              f"flights, {t_eq / x['is_s']:,.0f}x less time")
        summary[name].update(plain_mc_equivalent_flights=n_eq, plain_mc_equivalent_s=t_eq,
                             is_flights=is_f, is_s=x["is_s"], ratio_flights=n_eq / is_f,
                             ratio_seconds=t_eq / x["is_s"])
    total = time.perf_counter() - t_all
    print(f"whole run {total:.1f} s")
    doc = {"scenario": SCENARIO.name, "check": a.check, "mc_samples": n,
           "rare_samples": a.rare_samples, "mc_seconds": t_mc, "mc_flights_per_s": rate,
           "linear_s": t_lin, "linear_payload_s": t_lin_payload, "risk": ce, "p_linear": p_lin,
           "mc": mc,
           "rare": {k: {"row": v["row"], "seconds": v["seconds"], "is_s": v["is_s"],
                        "design_flights": v["design_flights"]} for k, v in rare.items()},
           "summary": summary, "total_s": total}
    (out / "risk_two_stage.json").write_text(json.dumps(doc, indent=1, default=float))
    print(f"wrote {out / 'risk_two_stage.json'}")


if __name__ == "__main__":
    main()
