"""Winds: a sounding rocket's landing footprint with and without wind dispersion, and its exact
wind-weighting factors.

    python3 studies/weather.py [--samples 2000] [--seed 0] [--out studies/out/weather]

Flies studies/scenarios/sounding_rocket.toml (WGS84, the 1976 atmosphere, cd(Mach), a jet-stream
profile) twice through ``rocketjax.monte_carlo``: under its own dispersion (vehicle and launch
only: the wind is the measured profile) and with the wind dispersed too (``wind_scale`` 0.25,
``wind_direction_deg`` 15, one-sigma). Prints both 1-sigma ellipses and the wind-weighting table
(``rocketjax.weighting``: d landing / d node wind, exact, and the classical fractions), and writes
weather.png (both footprints and the weighting factors) and weather.json.
"""

import argparse
import dataclasses
import json
import time
from pathlib import Path

import numpy as np

import rocketjax as rj
from rocketjax.analysis.weighting import wind_weighting
from rocketjax.scenario.ranges import DispersionEntry

HERE = Path(__file__).parent


def with_wind_dispersion(scenario):
    spec = scenario.dispersion
    extra = (DispersionEntry("wind_scale", "normal", sigma=0.25),
             DispersionEntry("wind_direction_deg", "normal", sigma=15.0))
    return dataclasses.replace(scenario, dispersion=dataclasses.replace(
        spec, entries=spec.entries + extra))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=int, default=2000)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--scenario", default=str(HERE / "scenarios" / "sounding_rocket.toml"))
    ap.add_argument("--out", default=str(HERE / "out" / "weather"))
    a = ap.parse_args(argv)
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    sc = rj.load_scenario(a.scenario)
    runs = {}
    for label, s in (("measured wind", sc), ("wind dispersed", with_wind_dispersion(sc))):
        t0 = time.perf_counter()
        r = rj.monte_carlo(s, a.samples, a.seed)
        st = r.statistics
        el = st["ellipses"][0]
        runs[label] = r
        print(f"{label:15s} mean {st['mean_lat_deg']:.5f} N {st['mean_lon_deg']:.5f} E, 1-sigma "
              f"{el['semi_major_km']:.3f} x {el['semi_minor_km']:.3f} km at "
              f"{el['orientation_deg']:.1f} deg, CEP50 {st['cep50_km']:.3f} km "
              f"({time.perf_counter() - t0:.1f} s)")
    t0 = time.perf_counter()
    table = wind_weighting(sc.params(), sc.solver)
    print(f"wind weighting ({time.perf_counter() - t0:.1f} s, compilation included):")
    print(f"  {'altitude_m':>10s} {'dE/dE':>9s} {'dN/dE':>9s} {'dE/dN':>9s} {'dN/dN':>9s}"
          f" {'fraction':>9s}   [km per m/s]")
    for row in table:
        print(f"  {row['altitude_m']:10.0f} {row['d_east_km_per_east_mps']:9.4f} "
              f"{row['d_north_km_per_east_mps']:9.4f} {row['d_east_km_per_north_mps']:9.4f} "
              f"{row['d_north_km_per_north_mps']:9.4f} {row['fraction']:9.4f}")

    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from rocketjax.analysis.geodesy_host import to_east_north_km
    from rocketjax.core.common import is_landed

    fig, (ax, bx) = plt.subplots(1, 2, figsize=(12, 5.5))
    lat0, lon0 = (runs["measured wind"].statistics[k] for k in ("mean_lat_deg", "mean_lon_deg"))
    for (label, r), colour in zip(runs.items(), ("tab:blue", "tab:orange")):
        o = r.samples.outputs
        ok = is_landed(o["status"])
        e, n = to_east_north_km(o["landing_lat_deg"][ok], o["landing_lon_deg"][ok], lat0, lon0)
        ax.scatter(e, n, s=3, alpha=0.4, color=colour, label=label)
    ax.set_xlabel("east of the measured-wind mean [km]")
    ax.set_ylabel("north [km]")
    ax.set_aspect("equal", adjustable="datalim")
    ax.legend(markerscale=4)
    ax.set_title("Sounding rocket landing footprint")
    z = np.array([r["altitude_m"] for r in table]) / 1e3
    bx.barh(z, [r["fraction"] for r in table], height=0.6)
    bx.set_xlabel("wind-weighting fraction")
    bx.set_ylabel("node altitude [km]")
    bx.set_title("Wind weighting (exact derivatives)")
    fig.tight_layout()
    fig.savefig(out / "weather.png", dpi=110)
    doc = {label: {k: r.statistics[k] for k in ("mean_lat_deg", "mean_lon_deg", "ellipses",
                                               "cep50_km", "n_landed")}
           for label, r in runs.items()}
    doc["wind_weighting"] = table
    (out / "weather.json").write_text(json.dumps(doc, indent=2))
    print(f"wrote {out / 'weather.png'} and weather.json")


if __name__ == "__main__":
    main()
