"""What checking a staged vehicle's IIP corridor costs, side by side in one run: the two-stage
dart (studies/scenarios/two_stage_dart.toml) cut every ``--every-s`` seconds, ``--samples``
Monte Carlo samples, the corridor (``corridor.iip_corridor``) with ``check="off"`` (each cut
flight flown once), ``"indicator"`` and ``"estimate"`` (the default), the same samples, the same
devices; and how many cut flights each flags, on the dart and on the dart with coarse [solver]
settings (impact not located, 20 uniform powered steps) that make some cuts miss.

    python3 studies/corridor_check.py [--samples 512] [--every-s 1] [--reps 2]

The checked corridors fly through one compiled block function (the step scale a traced input):
it compiles once, in the first checked call (reported apart), then each mode flies ``--reps``
times, interleaved, and the best time counts. The unchecked corridor flies as before the check
(the step scale not an input): its block function compiles in every call, so its time is given
with its compilation, and the unchecked flights' cost alone is measured through the checked
function (scale 1 only, warm; the difference is about the unchecked path's compilation).
Prints a markdown table.
"""

from __future__ import annotations

import argparse
import time
import tomllib
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from rocketjax.analysis import corridor, dispersion
from rocketjax.core.params import host_params
from rocketjax.scenario.loader import load_scenario, scenario_from_dict
from rocketjax.solver.flight import as_params

HERE = Path(__file__).resolve().parent
COARSE = {"powered_steps": 20, "grading_exponent": 1.0, "coast_step_s": 10.0,
          "upper_coast_step_s": 60.0, "time_scale_fraction": 2.0, "locate_events": False}


def timed(fn):
    t0 = time.perf_counter()
    out = fn()
    return time.perf_counter() - t0, out


def full_steps_only(sc, n, every_s):
    """The corridor's flights at scale 1 only, through the checked block function, in its
    blocks (warm)."""
    base = host_params(sc.params())
    t = jnp.asarray(corridor.stage_cut_times(corridor.stage_burnouts_s(sc, base), every_s))
    names = tuple(sc.dispersion.names())
    block = -(-n // -(-n // 256))  # the checked corridor's blocks
    out = None
    for s in range(0, n, block):
        c = min(block, n - s)
        draws = dispersion.sample_inputs(sc.dispersion, base, 0, s, c)
        cols = tuple(jnp.asarray(np.concatenate([draws[k], np.repeat(draws[k][-1:], block - c)]))
                     for k in names)
        one = jnp.asarray(1.0, jnp.float64)
        out = jax.device_get(corridor._scaled_block(as_params(base), cols, t, one, names,
                                                    sc.solver, False))
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=int, default=512)
    ap.add_argument("--every-s", type=float, default=1.0)
    ap.add_argument("--reps", type=int, default=2)
    ap.add_argument("--coarse-samples", type=int, default=64)
    a = ap.parse_args()
    path = HERE / "scenarios" / "two_stage_dart.toml"
    sc = load_scenario(str(path))
    n, every = a.samples, a.every_s
    k = len(corridor.stage_cut_times(corridor.stage_burnouts_s(sc), every))
    print(f"two-stage dart, {n} samples x {k} cut times = {n * k:,} cut flights, "
          f"{jax.device_count()} device(s)")

    def cor(check, scenario=sc, samples=n):
        return corridor.iip_corridor(scenario, samples, 0, every, check=check)

    warm_s, _ = timed(lambda: cor("off"))  # the first call: what every mode needs once
    first_s, _ = timed(lambda: cor("estimate"))  # compiles the checked block function
    best = {"estimate": [], "indicator": [], "off": []}
    flagged = {}
    for _ in range(a.reps):
        for mode in ("off", "indicator", "estimate"):
            dt, c = timed(lambda m=mode: cor(m))
            best[mode].append(dt)
            flagged[mode] = c.check["n_inaccurate"]
    scale1 = min(timed(lambda: full_steps_only(sc, n, every))[0] for _ in range(a.reps))
    off_compile = min(best["off"]) - scale1  # its block function is built anew in every call
    print(f"\nfirst call (off; the process's first compilations): {warm_s:.1f} s; first checked "
          f"call (compiles the checked block function): {first_s:.1f} s\n")
    print("| corridor | time [s] | x off's flights | cut flights flagged |")
    print("|---|---|---|---|")
    print(f"| off (compiles in every call) | {min(best['off']):.2f} | | {flagged['off']} |")
    print(f"| flights at scale 1 only (warm) | {scale1:.2f} | 1.00 | |")
    for mode in ("indicator", "estimate"):
        b = min(best[mode])
        print(f"| {mode} (warm) | {b:.2f} | {b / scale1:.2f} | {flagged[mode]} |")
    print(f"\n(off's compile and host work, by difference: about {off_compile:.1f} s)")

    d = tomllib.loads(path.read_text())
    d["solver"] = COARSE
    coarse = scenario_from_dict(d, source=str(path))
    m = a.coarse_samples
    print(f"\ncoarse [solver] {COARSE}: {m} samples x {k} cut times")
    print("| check | cut flights flagged |")
    print("|---|---|")
    for mode in ("off", "indicator", "estimate"):
        c = cor(mode, coarse, m)
        print(f"| {mode} | {c.check['n_inaccurate']} of {m * k} |")


if __name__ == "__main__":
    main()
