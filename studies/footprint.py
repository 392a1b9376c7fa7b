"""The seed case's landing footprint: Monte Carlo beside the linear-covariance footprint.

    python3 studies/footprint.py [--samples 10000] [--seed 0] [--chunk C] [--method both]
                                 [--out studies/out/footprint]

Runs ``rocketjax.footprint.run_footprint`` on the embedded default scenario (the seed report's
flight under the default dispersion: azimuth 0.05 deg, elevation 0.01 deg, cd 0.003, one-sigma) at
the default ``SolverConfig`` and writes footprint.png, histograms.png, samples.csv, summary.json,
footprint.kml and footprint.geojson under ``--out``. Prints the text summary, then the flights per
second of the Monte Carlo loop (compilation excluded), the compile time of the batch function
(JAX's persistent compilation cache is not used here, so it is a real compile), the time of the
linear footprint (its jacfwd compile included) and the peak resident memory of the process.
"""

import argparse
import resource
import sys
import time
from pathlib import Path
from types import SimpleNamespace

from rocketjax import footprint  # importing rocketjax turns float64 on
from rocketjax.scenario import default_scenario, load_scenario


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=int, default=10000)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--chunk", type=int, default=None)
    ap.add_argument("--method", choices=("mc", "linear", "both"), default="both")
    ap.add_argument("--scenario", default=None, help="scenario TOML (default: the seed case)")
    ap.add_argument("--out", default="studies/out/footprint")
    a = ap.parse_args(argv)
    scenario = load_scenario(a.scenario) if a.scenario else default_scenario()
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    args = SimpleNamespace(samples=a.samples, seed=a.seed, chunk=a.chunk, method=a.method,
                           resume=False, out=out, json=False)
    t0 = time.perf_counter()
    res = footprint.run_footprint(scenario, args)
    wall = time.perf_counter() - t0
    doc = res.json
    sys.stdout.write(res.text)
    print()
    if doc.get("flights_per_s"):
        print(f"Monte Carlo: {doc['n_flown']:,} flights, {doc['flights_per_s']:.0f} flights/s "
              f"excluding compilation ({doc['n_devices']} device(s), chunk {doc['chunk']})")
    print(f"compile time of the batch function: {doc['compile_s']:.2f} s")
    lin = doc.get("linear")
    if lin and lin.get("seconds") is not None:
        print(f"linear footprint (jacfwd at the nominal, compile included): {lin['seconds']:.2f} s")
    rss_mib = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    print(f"peak RSS {rss_mib:.0f} MiB; wall {wall:.1f} s; files in {out}")


if __name__ == "__main__":
    main()
