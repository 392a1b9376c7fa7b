"""Aiming under uncertainty: the nominal aim against the robust aim (the Monte Carlo mean on the
target), on the seed's flight and on a sounding rocket, and the launcher's wind correction.

    python3 studies/robust_aiming.py [--samples 1000] [--seed 0] [--out ...]

For each case a target is placed near the nominal landing point; ``targeting.solve_target`` aims
the nominal flight at it and ``rocketjax.aiming.robust_aim`` aims the mean of the N-sample
scatter (the footprint's draws for that N and seed). Both aims are flown by
``rocketjax.monte_carlo`` and their footprints drawn side by side with the target; the mean miss,
iterations, time (and its ratio to one forward batch of the N samples) are printed. The sounding
rocket's wind correction (the aim with its [wind] minus the aim in still air) is printed too.
"""

import argparse
import json
import time
from pathlib import Path

import jax

import rocketjax as rj
from rocketjax.analysis.aiming import robust_aim, wind_correction
from rocketjax.core.common import is_landed, surface_distance_km

HERE = Path(__file__).parent


def case(name, sc, dlat, dlon, n, seed):
    s = jax.device_get(rj.fly_jit(rj.as_params(sc.params()), sc.solver))
    target = (float(s.landing_lat_deg) + dlat, float(s.landing_lon_deg) + dlon)
    t0 = time.perf_counter()
    r = robust_aim(sc, *target, n_samples=n, seed=seed)
    wall = time.perf_counter() - t0
    out = {"target": target, "robust": r}
    for label, (az, el) in (("nominal aim", (r.nominal.azimuth_deg, r.nominal.elevation_deg)),
                            ("robust aim", (r.azimuth_deg, r.elevation_deg))):
        fp = rj.monte_carlo(sc.replace(azimuth_deg=az, elevation_deg=el), n, seed)
        st = fp.statistics
        miss = 1e3 * float(surface_distance_km(st["mean_lat_deg"], st["mean_lon_deg"], *target))
        out[label] = (fp, miss, az, el)
        print(f"{name:16s} {label:11s} az {az:9.5f} el {el:8.5f}: footprint mean {miss:10.2f} m "
              f"from the target ({st['n_landed']} of {n} landed)")
    print(f"{'':16s} robust solve: {r.iterations} iterations, mean miss {r.mean_miss_m:.3f} m, "
          f"{r.elapsed_s:.2f} s = {r.elapsed_s / r.forward_batch_s:.1f} forward batches of "
          f"{n} ({r.forward_batch_s:.3f} s each); landing set changed {r.set_changes} times; "
          f"{wall:.1f} s in all with the nominal aim and compilation")
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=int, default=1000)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", default=str(HERE / "out" / "robust_aiming"))
    a = ap.parse_args(argv)
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    sounding = rj.load_scenario(HERE / "scenarios" / "sounding_rocket.toml")
    cases = {"seed flight": case("seed flight", rj.default_scenario(), 0.3, -0.4, a.samples,
                                 a.seed),
             "sounding rocket": case("sounding rocket", sounding, 0.05, 0.1, a.samples, a.seed)}
    wc = wind_correction(sounding, *cases["sounding rocket"]["target"])
    print(f"sounding rocket wind correction: azimuth {wc['azimuth_deg']:+.4f} deg, elevation "
          f"{wc['elevation_deg']:+.4f} deg")

    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from rocketjax.core.common import to_east_north_km

    fig, axes = plt.subplots(1, 2, figsize=(13, 5.5))
    for ax, (name, c) in zip(axes, cases.items()):
        tl, to = c["target"]
        for label, colour in (("nominal aim", "tab:blue"), ("robust aim", "tab:orange")):
            fp, miss, _, _ = c[label]
            o = fp.samples.outputs
            ok = is_landed(o["status"])
            e, n = to_east_north_km(o["landing_lat_deg"][ok], o["landing_lon_deg"][ok], tl, to)
            ax.scatter(e, n, s=3, alpha=0.35, color=colour,
                       label=f"{label} (mean {miss / 1e3:.3f} km off)")
            me, mn = to_east_north_km(fp.statistics["mean_lat_deg"],
                                      fp.statistics["mean_lon_deg"], tl, to)
            ax.plot(me, mn, "o", color=colour, mec="k", ms=7)
        ax.plot(0, 0, "r+", ms=16, mew=2, label="target")
        ax.set_title(name)
        ax.set_xlabel("east of the target [km]")
        ax.set_ylabel("north [km]")
        ax.legend(markerscale=3, loc="best")
    fig.tight_layout()
    fig.savefig(out / "robust_aiming.png", dpi=110)
    doc = {name: {"target": c["target"], "robust_azimuth_deg": c["robust"].azimuth_deg,
                  "robust_elevation_deg": c["robust"].elevation_deg,
                  "iterations": c["robust"].iterations,
                  "mean_miss_nominal_aim_m": c["nominal aim"][1],
                  "mean_miss_robust_aim_m": c["robust aim"][1],
                  "elapsed_s": c["robust"].elapsed_s,
                  "forward_batch_s": c["robust"].forward_batch_s}
           for name, c in cases.items()}
    doc["wind_correction"] = {k: wc[k] for k in ("azimuth_deg", "elevation_deg")}
    (out / "robust_aiming.json").write_text(json.dumps(doc, indent=2))
    print(f"wrote {out / 'robust_aiming.png'} and robust_aiming.json")


if __name__ == "__main__":
    main()
