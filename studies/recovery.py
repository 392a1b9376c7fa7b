"""What comes down, and where: a recovered sounding rocket's payload and booster footprints, the
wind's share of the payload's scatter, and a two-stage vehicle's stage drop zones.

    python3 studies/recovery.py [--samples 2000] [--seed 0] [--out studies/out/recovery]

Part 1, studies/scenarios/recovery_rocket.toml: a two-stage solid sounding rocket whose booster
separates and falls under a drogue of its own, and whose payload (with the sustainer) comes down
under a drogue opened at apogee and a main opened 450 m above the ground, through a sounding's
wind profile. It prints:
* the nominal flight of every body: impact point, range, flight time, descent rate under its
  last canopy, impact speed, the landing error estimate, and the steps per minute of descent
  under each canopy;
* the Monte Carlo footprint of every body (``--samples`` flights of the scenario's dispersion):
  the mean point, the covariance's ellipse axes, CEP50/R90, the status counts;
* the wind's share of the payload's scatter: the same drawn samples flown again with the wind's
  dispersion (``wind_scale``, ``wind_direction_deg``) at its nominal values (common random
  numbers), and 1 - (the trace of that covariance) / (the trace of the full one), per axis too.

Part 2, studies/scenarios/two_stage_dart.toml: both spent stages and the payload flown to impact
from one batch; a drop zone for each stage (a square of 2 sigma of its own scatter's major axis
about its nominal impact) and a coastal strip east of the sustainer's scatter (2.5 to 7.5 sigma
out, 10 sigma long);
each zone's probability of each body and of "any body" with Clopper-Pearson 95 % intervals.

Writes recovery_study.json under ``--out``.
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
import shapely  # noqa: E402

import rocketjax as rj  # noqa: E402
from rocketjax.analysis import dispersion  # noqa: E402
from rocketjax.analysis.footprint_stats import (  # noqa: E402
    ellipse_axes,
    local_map,
    radial_quantiles,
    status_counts,
)
from rocketjax.analysis.zones import (  # noqa: E402
    clopper_pearson,
    zone_table,
    zones_from_geojson,
)
from rocketjax.core.common import has_impact_point, is_landed  # noqa: E402
from rocketjax.core.params import body_names  # noqa: E402
from rocketjax.core.status import NO_IMPACT  # noqa: E402
from rocketjax.solver.flight import fly_history, fly_with_estimate_jit  # noqa: E402

HERE = Path(__file__).parent
RECOVERY = HERE / "scenarios" / "recovery_rocket.toml"
DART = HERE / "scenarios" / "two_stage_dart.toml"
WIND_KEYS = ("wind_scale", "wind_direction_deg")


def fly_samples(sc, values, chunk=512):
    """Every body's (status, lat, lon) arrays of the flights of ``values`` (input name -> (n,)),
    in chunks; and the flights per second."""
    base = sc.params()
    n = len(next(iter(values.values())))
    chunk = min(chunk, n)
    names = body_names(sc.solver.model)
    out = {b: {"status": [], "landing_lat_deg": [], "landing_lon_deg": []} for b in names}
    leaves = sc.batch_leaves(values)
    # compile once outside the timing
    first = {k: np.asarray(v)[:chunk] for k, v in leaves.items()}
    jax.block_until_ready(rj.fly_batch(base, first, sc.solver))
    t0 = time.perf_counter()
    for s0 in range(0, n, chunk):
        rows = {k: np.asarray(v)[s0:s0 + chunk] for k, v in leaves.items()}
        m = len(next(iter(rows.values())))
        if m < chunk:  # pad to the compiled size
            rows = {k: np.concatenate([v, np.repeat(v[-1:], chunk - m, axis=0)])
                    for k, v in rows.items()}
        s = jax.device_get(rj.fly_batch(base, rows, sc.solver))
        for name, b in zip(names, s.bodies):
            for k in out[name]:
                out[name][k].append(np.asarray(getattr(b, k))[:m])
    rate = n / (time.perf_counter() - t0)
    return {b: {k: np.concatenate(v) for k, v in d.items()} for b, d in out.items()}, rate


def footprint(body, earth):
    """Mean point, covariance [km^2] east/north, ellipse axes, CEP50/R90, status counts."""
    landed = is_landed(body["status"])
    lat, lon = body["landing_lat_deg"][landed], body["landing_lon_deg"][landed]
    to_en, _, mean = local_map(earth)
    lat0, lon0 = mean(lat, lon)
    e, n = to_en(lat, lon, lat0, lon0)
    cov = np.cov(np.stack([e, n]))
    a, b, az = ellipse_axes(cov)
    rq = radial_quantiles(e - e.mean(), n - n.mean())
    return {"n_landed": int(landed.sum()), "status_counts": status_counts(body["status"]),
            "mean_lat_deg": lat0, "mean_lon_deg": lon0, "cov_en_km2": cov.tolist(),
            "sigma_major_km": a, "sigma_minor_km": b, "major_azimuth_deg": az, **rq}


def nominal_bodies(sc):
    p = rj.as_params(sc.params())
    s, est = jax.device_get(fly_with_estimate_jit(p, sc.solver))
    out = []
    for name, b, e in zip(body_names(sc.solver.model), s.bodies, est.bodies_landing_m):
        out.append({"name": name, "status": rj.status_name(b.status),
                    "landing_lat_deg": float(b.landing_lat_deg),
                    "landing_lon_deg": float(b.landing_lon_deg), "range_km": float(b.range_km),
                    "flight_time_s": float(b.flight_time_s),
                    "descent_rate_mps": float(b.descent_rate_mps),
                    "impact_speed_mps": float(b.impact_speed_mps),
                    "landing_error_estimate_m": float(e),
                    "chute_full_s": [float(x) for x in np.asarray(b.chute_full_s)]})
    return p, s, out


def steps_per_minute(sc, p, s):
    """The payload's RK4 steps per minute of descent under each of its canopies, from its
    history (the opening transients included: from each canopy's full drag to the next's, or to
    the impact)."""
    h = fly_history(p, sc.solver)
    t = np.asarray(h.t_s)
    full = [float(x) for x in np.asarray(s.bodies[0].chute_full_s)]
    ends = full[1:] + [float(s.bodies[0].flight_time_s)]
    chutes = [c[0] for c in sc.solver.model.parachutes if c[1] == "payload"]
    rows = []
    for name, a, b in zip(chutes, full, ends):
        n = int(np.sum((t > a) & (t <= b)))
        rows.append({"canopy": name, "from_s": a, "to_s": b, "steps": n,
                     "steps_per_minute": 60.0 * n / (b - a)})
    return rows


def part1(n, seed):
    sc = rj.load_scenario(str(RECOVERY))
    earth = sc.solver.model.earth
    p, s, nom = nominal_bodies(sc)
    print(f"== {RECOVERY.name}: nominal bodies")
    for b in nom:
        print(f"  {b['name']:8s} {b['status']}: {b['landing_lat_deg']:.5f} N "
              f"{b['landing_lon_deg']:.5f} E, range {b['range_km']:.3f} km, "
              f"{b['flight_time_s']:.1f} s, descent {b['descent_rate_mps']:.2f} m/s, impact "
              f"{b['impact_speed_mps']:.2f} m/s, error estimate "
              f"{b['landing_error_estimate_m']:.3f} m")
    spm = steps_per_minute(sc, p, s)
    for r in spm:
        span = r["to_s"] - r["from_s"]
        print(f"  payload under {r['canopy']}: {r['steps']} steps over {span:.1f} s = "
              f"{r['steps_per_minute']:.0f} per minute")
    values = dispersion.sample_inputs(sc.dispersion, sc.params(), seed, 0, n)
    bodies, rate = fly_samples(sc, values)
    calm = dict(values)
    base = sc.params()
    for k in WIND_KEYS:
        calm[k] = np.full(n, float(getattr(base, k)))
    bodies_calm, _ = fly_samples(sc, calm)
    print(f"  Monte Carlo: {n} samples, {rate:.0f} flights per second (every body), seed {seed}")
    fps = {}
    for name in bodies:
        fps[name] = footprint(bodies[name], earth)
        f = fps[name]
        print(f"  {name:8s} landed {f['n_landed']}/{n}: mean {f['mean_lat_deg']:.5f} N "
              f"{f['mean_lon_deg']:.5f} E, 1-sigma ellipse {f['sigma_major_km']:.3f} x "
              f"{f['sigma_minor_km']:.3f} km (major axis {f['major_azimuth_deg']:.1f} deg), "
              f"CEP50 {f['cep50_km']:.3f} km, R90 {f['r90_km']:.3f} km")
    calm_fp = footprint(bodies_calm["payload"], earth)
    cov, cov0 = np.asarray(fps["payload"]["cov_en_km2"]), np.asarray(calm_fp["cov_en_km2"])
    share = 1.0 - np.trace(cov0) / np.trace(cov)
    share_e, share_n = 1.0 - cov0[0, 0] / cov[0, 0], 1.0 - cov0[1, 1] / cov[1, 1]
    print(f"  the wind's share of the payload's scatter (variance, common random numbers): "
          f"{100 * share:.1f} % (east {100 * share_e:.1f} %, north {100 * share_n:.1f} %); "
          f"without the wind's dispersion CEP50 {calm_fp['cep50_km']:.3f} km against "
          f"{fps['payload']['cep50_km']:.3f} km")
    return {"scenario": RECOVERY.name, "nominal": nom, "steps_under_canopy": spm,
            "samples": n, "seed": seed, "flights_per_second": rate, "footprints": fps,
            "payload_without_wind_dispersion": calm_fp,
            "wind_share_of_payload_variance": {"total": share, "east": share_e,
                                               "north": share_n}}


def _box(name, lat0, lon0, half_e_km, half_n_km):
    dlat = half_n_km / 111.2
    dlon = half_e_km / (111.2 * math.cos(math.radians(lat0)))
    ring = [[lon0 - dlon, lat0 - dlat], [lon0 + dlon, lat0 - dlat], [lon0 + dlon, lat0 + dlat],
            [lon0 - dlon, lat0 + dlat], [lon0 - dlon, lat0 - dlat]]
    return {"type": "Feature", "properties": {"name": name},
            "geometry": {"type": "Polygon", "coordinates": [ring]}}


def part2(n, seed):
    sc = rj.load_scenario(str(DART))
    earth = sc.solver.model.earth
    _, _, nom = nominal_bodies(sc)
    values = dispersion.sample_inputs(sc.dispersion, sc.params(), seed, 0, n)
    bodies, rate = fly_samples(sc, values)
    fps = {name: footprint(b, earth) for name, b in bodies.items()}
    feats = []
    for b in nom[1:]:  # a square of 2 sigma (the major axis) about each stage's nominal impact
        half = 2.0 * fps[b["name"]]["sigma_major_km"]
        feats.append(_box(f"{b['name']}_drop_zone", b["landing_lat_deg"], b["landing_lon_deg"],
                          half, half))
    # a coastal strip east of the sustainer's mean, 2.5 to 7.5 sigma (its major axis) out
    sus = fps[nom[-1]["name"]]
    sig = sus["sigma_major_km"]
    lat0, lon0 = sus["mean_lat_deg"], sus["mean_lon_deg"]
    east = (2.5 + 2.5) * sig / (111.2 * math.cos(math.radians(lat0)))
    feats.append(_box("coast_strip", lat0, lon0 + east, 2.5 * sig, 5.0 * sig))
    zones = zones_from_geojson({"type": "FeatureCollection", "features": feats})
    print(f"== {DART.name}: stage drop zones, {n} samples, {rate:.0f} flights per second")
    rows = []
    inside_any = {z.name: np.zeros(n, bool) for z in zones}
    unknown_any = np.zeros(n, bool)
    for name, b in bodies.items():
        imp = has_impact_point(b["status"]) & np.isfinite(b["landing_lat_deg"])
        unk = ~imp & (b["status"] != NO_IMPACT)
        unknown_any |= unk
        for z, row in zip(zones, zone_table(zones, b["landing_lat_deg"], b["landing_lon_deg"],
                                            imp, unk, n, earth=earth)):
            inside = imp & shapely.intersects_xy(z.geometry, b["landing_lon_deg"],
                                                 b["landing_lat_deg"])
            assert int(inside.sum()) == row["n_inside"]
            inside_any[z.name] |= inside
            rows.append({"body": name, **row})
    for z in zones:  # any body inside; unknown where none is and some body is untrustworthy
        k = int(inside_any[z.name].sum())
        u = int((unknown_any & ~inside_any[z.name]).sum())
        rows.append({"body": "any", "name": z.name, "n_inside": k, "n_unknown": u,
                     "p_inside": k / n, "ci95_low": clopper_pearson(k, n)[0],
                     "ci95_high": clopper_pearson(k + u, n)[1], "p_inside_linear": None})
    for r in rows:
        print(f"  {r['name']:22s} {r['body']:10s} P = {r['p_inside']:.4f} "
              f"[{r['ci95_low']:.4f}, {r['ci95_high']:.4f}] ({r['n_inside']} of {n})")
    return {"scenario": DART.name, "samples": n, "flights_per_second": rate, "nominal": nom,
            "footprints": fps, "zones": feats, "zone_rows": rows}


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=int, default=2000)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", default=str(HERE / "out" / "recovery"))
    args = ap.parse_args()
    doc = {"recovery": part1(args.samples, args.seed), "drop_zones": part2(args.samples,
                                                                           args.seed)}
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "recovery_study.json").write_text(json.dumps(doc, indent=1, default=float))
    print(f"wrote {out / 'recovery_study.json'}")


if __name__ == "__main__":
    main()
