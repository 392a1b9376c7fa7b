"""What the spent stages cost a footprint, side by side in one run: the Monte Carlo runner on the
two-stage dart (studies/scenarios/two_stage_dart.toml: booster and sustainer separate, 3 bodies)
flying every body (the footprint's default: each spent stage's outputs per sample) against the
payload only (``runner.run_batches(bodies=False)``), the same samples, the same devices.

    python3 studies/footprint_bodies.py [--samples 1024] [--reps 2] [--scenario FILE]

Each side compiles once (reported), then flies the samples ``--reps`` times, interleaved
(A, B, A, B, ...) so that the machine's load hits both alike; the best loop time counts. Also
the time of the per-body statistics (``footprint.footprint_bodies`` over the flown samples).
Prints a markdown table.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from rocketjax.analysis import dispersion, runner
from rocketjax.analysis.footprint_stats import BODY_PERCENTILE_KEYS, mc_statistics
from rocketjax.core.params import body_names
from rocketjax.scenario.loader import load_scenario

HERE = Path(__file__).resolve().parent


def run(scenario, n, bodies, stats):
    base = scenario.params()
    names = runner.sample_names(scenario.dispersion)

    def values_fn(s, c):
        return dispersion.sample_inputs(scenario.dispersion, base, 0, s, c)

    chunks = list(runner.run_batches(base, names, values_fn, n, n, scenario.solver,
                                     progress=False, stats=stats, bodies=bodies))
    return {k: np.concatenate([c.outputs[k] for c in chunks]) for k in chunks[0].outputs}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=int, default=1024)
    ap.add_argument("--reps", type=int, default=2)
    ap.add_argument("--scenario", default=str(HERE / "scenarios" / "two_stage_dart.toml"))
    a = ap.parse_args(argv)
    sc = load_scenario(a.scenario)
    best = {True: np.inf, False: np.inf}
    compile_s = {}
    outs = {}
    for rep in range(a.reps + 1):
        for bodies in (True, False):
            st = runner.RunStats()
            outs[bodies] = run(sc, a.samples, bodies, st)
            if rep == 0:
                compile_s[bodies] = st.compile_s
            else:
                best[bodies] = min(best[bodies], st.loop_s)
    names = body_names(sc.solver.model)
    t0 = time.perf_counter()
    for b in names[1:]:
        mc_statistics({f: outs[True][runner.body_field(b, f)] for f in runner.BODY_FIELDS},
                      earth=sc.solver.model.earth, percentile_keys=BODY_PERCENTILE_KEYS)
    t_stats = time.perf_counter() - t0
    same = all(np.array_equal(outs[True][k], outs[False][k], equal_nan=True)
               for k in runner.OUTPUT_FIELDS)
    n = a.samples
    print(f"## Footprint cost of the spent stages: {Path(a.scenario).name}, {n:,} samples, "
          f"bodies {', '.join(names)}\n")
    print(f"| run | compile [s] | loop [s] (best of {a.reps}) | flights/s |")
    print("|---|---:|---:|---:|")
    for bodies, label in ((True, "every body"), (False, "payload only")):
        print(f"| {label} | {compile_s[bodies]:.1f} | {best[bodies]:.2f} | "
              f"{n / best[bodies]:.0f} |")
    print(f"\nevery body / payload only: {best[True] / best[False]:.3f} x the loop time; "
          f"per-body statistics of the {len(names) - 1} spent stage(s): {t_stats:.3f} s; the "
          f"payload's outputs {'bit-identical' if same else 'DIFFER'} between the two runs")


if __name__ == "__main__":
    main()
