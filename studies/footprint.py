"""The seed case's landing footprint: Monte Carlo beside the linear-covariance footprint.

    python3 studies/footprint.py [--samples 10000] [--seed 0] [--chunk C] [--method both]
                                 [--out studies/out/footprint]

Runs ``rocketjax.monte_carlo`` on the embedded default scenario (the seed report's flight under
the default dispersion: azimuth 0.05 deg, elevation 0.01 deg, cd 0.003, one-sigma) at the default
``SolverConfig`` and writes the files of ``rocketjax footprint --out`` (samples.csv,
footprint.png, histograms.png, footprint.kml, footprint.geojson, summary.json) under ``--out``.
Prints the statistics, then the flights per second of the Monte Carlo loop (compilation excluded),
the compile time of the batch function (JAX's persistent compilation cache is not used here, so it
is a real compile), the time of the linear footprint (its jacfwd compile included) and the peak
resident memory of the process.
"""

import argparse
import resource
import time
from pathlib import Path

import rocketjax as rj  # importing rocketjax turns float64 on
from rocketjax.io import write_footprint_files, write_json


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=int, default=10000)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--chunk", type=int, default=None)
    ap.add_argument("--method", choices=("mc", "linear", "both"), default="both")
    ap.add_argument("--scenario", default=None, help="scenario TOML (default: the seed case)")
    ap.add_argument("--out", default="studies/out/footprint")
    a = ap.parse_args(argv)
    scenario = rj.load_scenario(a.scenario) if a.scenario else rj.default_scenario()
    out = Path(a.out)
    t0 = time.perf_counter()
    result = rj.monte_carlo(scenario, a.samples, a.seed, a.method, chunk=a.chunk)
    files = write_footprint_files(result, out)
    doc = result.to_dict()
    write_json(out / "summary.json", doc)
    wall = time.perf_counter() - t0
    st = result.statistics
    if st["mean_lat_deg"] is not None:
        el = st["ellipses"][0]
        print(f"Monte Carlo: {st['n_landed']:,} of {st['n_samples']:,} landed; mean "
              f"{st['mean_lat_deg']:.6f} N {st['mean_lon_deg']:.6f} E; 1-sigma "
              f"{el['semi_major_km']:.3f} x {el['semi_minor_km']:.3f} km at "
              f"{el['orientation_deg']:.2f} deg; CEP50 {st['cep50_km']:.3f} km")
    lin = result.linear
    if lin and lin.get("ellipses"):
        el = lin["ellipses"][0]
        print(f"linear:      centre {lin['mean_lat_deg']:.6f} N {lin['mean_lon_deg']:.6f} E; "
              f"1-sigma {el['semi_major_km']:.3f} x {el['semi_minor_km']:.3f} km at "
              f"{el['orientation_deg']:.2f} deg; CEP50 {lin['cep50_km']:.3f} km")
    run = result.run
    if run.flights_per_s:
        print(f"Monte Carlo: {run.n_flown:,} flights, {run.flights_per_s:.0f} flights/s "
              f"excluding compilation ({run.n_devices} device(s), chunk {run.chunk})")
    print(f"compile time of the batch function: {run.compile_s:.2f} s")
    if lin and lin.get("seconds") is not None:
        print(f"linear footprint (jacfwd at the nominal, compile included): {lin['seconds']:.2f} s")
    rss_mib = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    print(f"peak RSS {rss_mib:.0f} MiB; wall {wall:.1f} s; files in {out}: "
          f"{', '.join(files + ['summary.json'])}")


if __name__ == "__main__":
    main()
