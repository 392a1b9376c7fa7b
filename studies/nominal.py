"""Reproduce the seed report's example flight (section 7) in both output frames.

Runs the default scenario (the report's inputs), prints what rocketjax finds in the true rotating
frame and in the report's frozen output frame next to the values the report printed, and writes
the report's figures and the flight's files for both frames.

    python3 studies/nominal.py [--out studies/out/nominal]

The "difference" column is rocketjax's seed-frame value minus the report's print (the frozen
frame is the one the report used; docs/numerics.md, "Output frames"). For the landing point it
is also given
in metres on the ground.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

try:
    import rocketjax  # noqa: F401
except ModuleNotFoundError:  # run from a checkout without installing
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from rocketjax import default_scenario, nominal  # noqa: E402
from rocketjax.core.common import surface_distance_km  # noqa: E402
from rocketjax.io import write_nominal_files  # noqa: E402

# The report's printed outputs (seed report, section 7).
REPORT = {
    "flight_time_s": 1074.55,
    "apogee_km": 307.0065,
    "apogee_time_s": 532.50,
    "max_speed_mps": 7091.8105,
    "max_speed_time_s": 76.00,
    "max_q_pa": 704731.0249,
    "max_q_time_s": 1008.59,
    "landing_lat_deg": 21.595291,
    "landing_lon_deg": 91.833789,
    "range_km": 6212.1348,
}
ROWS = [  # (key, label, format)
    ("flight_time_s", "flight time (s)", ".2f"),
    ("apogee_km", "apogee (km)", ".4f"),
    ("apogee_time_s", "apogee time (s)", ".2f"),
    ("max_speed_mps", "max speed (m/s)", ".4f"),
    ("max_speed_time_s", "max speed time (s)", ".2f"),
    ("max_q_pa", "max q (Pa)", ".4f"),
    ("max_q_time_s", "max q time (s)", ".2f"),
    ("landing_lat_deg", "landing lat (deg N)", ".6f"),
    ("landing_lon_deg", "landing lon (deg E)", ".6f"),
    ("range_km", "range (km)", ".4f"),
]


def _ground_distance_m(lat1, lon1, lat2, lon2):
    return 1e3 * float(surface_distance_km(lat1, lon1, lat2, lon2))


def table(rot: dict, seed: dict) -> str:
    """The comparison table as text."""
    head = ("quantity", "rocketjax rotating", "rocketjax seed frame", "report printed",
            "seed - report")
    lines = [head]
    for key, label, fmt in ROWS:
        diff = seed[key] - REPORT[key]
        lines.append((label, format(rot[key], fmt), format(seed[key], fmt),
                      format(REPORT[key], fmt), format(diff, "+" + fmt)))
    widths = [max(len(r[i]) for r in lines) for i in range(len(head))]
    out = []
    for j, r in enumerate(lines):
        out.append(" | ".join(c.ljust(w) if i == 0 else c.rjust(w)
                              for i, (c, w) in enumerate(zip(r, widths))))
        if j == 0:
            out.append("-+-".join("-" * w for w in widths))
    miss = _ground_distance_m(seed["landing_lat_deg"], seed["landing_lon_deg"],
                              REPORT["landing_lat_deg"], REPORT["landing_lon_deg"])
    shift = _ground_distance_m(rot["landing_lat_deg"], rot["landing_lon_deg"],
                               seed["landing_lat_deg"], seed["landing_lon_deg"])
    out += [
        "",
        f"seed-frame landing point to the report's printed point: {miss:.1f} m on the ground",
        f"rotating-frame landing point to the seed-frame one: {shift / 1e3:.1f} km "
        f"(the Earth turns {math.degrees(7.292115e-5 * rot['flight_time_s']):.3f} deg during "
        "the flight)",
    ]
    return "\n".join(out)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="studies/out/nominal", help="output directory")
    args = ap.parse_args(argv)
    out = Path(args.out)

    t0 = time.perf_counter()
    sc = default_scenario()
    results = {fr: nominal(sc, fr) for fr in ("rotating", "seed")}
    docs = {fr: r.to_dict() for fr, r in results.items()}
    t_fly = time.perf_counter() - t0
    print(f"rocketjax nominal: the seed report's example ({docs['rotating']['n_steps']} RK4 steps, "
          f"status {docs['rotating']['status']}, {t_fly:.1f} s including compilation)\n")
    print(table(docs["rotating"], docs["seed"]))
    print()
    for fr, result in results.items():
        paths = write_nominal_files(result, out / fr)
        print(f"{fr}: wrote {len(paths)} files into {out / fr}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
