"""Every body that comes down, against the independent reference path: a random campaign.

Random vehicles (studies/vehicle_accuracy.py's ``random_vehicle``, each group one static
structure so that its vehicles batch together) given parachutes: the payload a drogue at apogee
and a main at an altitude, each spent stage a canopy a few seconds after its separation; the
canopies' sizes drawn for terminal speeds of 4 to 40 m/s at sea level, their lags 0 to 3 s, the
main's altitude 100 to 1500 m above the ground. rocketjax flies each group as one batch with its
error estimate (``fly_batch(..., error_estimate=True)``: every body judged by its own landing
estimate), the reference path each vehicle on its own (``reference_vehicle_flight``, DOP853 at
rtol 1e-12 restarted at every event, every spent body flown separately from its separation
state). Per body the class: ``within`` (a trusted status equal to the reference's, the landing
within 3 m and the flight time within 0.01 s), ``flagged`` (rocketjax says it could not:
inaccurate, nonfinite, step_limit) or ``false``.

    python3 studies/bodies_accuracy.py [--per-group 24] [--seed 11]
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

from vehicle_accuracy import (  # noqa: E402
    TOLERANCES,
    TRUSTED,
    batched_leaves,
    landing_distance_m,
    random_vehicles,
)

GROUPS = (
    {"n_stages": 2, "forms": ("curve", "curve"), "separates": False, "launch": "rail",
     "guidance": False, "nozzle": False, "ground": True, "earth": "sphere", "wind": True},
    {"n_stages": 2, "forms": ("curve", "constant"), "separates": True, "launch": "speed",
     "guidance": False, "nozzle": False, "ground": False, "earth": "wgs84", "wind": True},
    {"n_stages": 1, "forms": ("curve",), "separates": False, "launch": "rail",
     "guidance": False, "nozzle": False, "ground": True, "earth": "wgs84", "wind": True},
)
RHO0, G0 = 1.225, 9.81


def with_canopies(rng, data):
    """``data`` with a drogue and a main on the payload and a canopy on each spent stage."""
    stages = data["stage"]
    n = len(stages)
    sep = [i < n - 1 or stages[i].get("separates", False) for i in range(n)]
    # the payload's body: the payload and every stage above the last that separates
    last_sep = max([i for i in range(n) if sep[i]], default=-1)
    m_pay = data["payload"]["mass_kg"] + sum(s["dry_mass_kg"] for s in stages[last_sep + 1:])

    def cd_area(mass, v_t):
        return round(2.0 * mass * G0 / (RHO0 * v_t * v_t), 5)

    chutes = [{"name": "drogue", "body": "payload", "trigger": "apogee",
               "cd_area_m2": cd_area(m_pay, rng.uniform(20.0, 40.0)),
               "lag_s": round(float(rng.uniform(0.0, 3.0)), 3)},
              {"name": "main", "body": "payload",
               "trigger": {"altitude_m": round(float(rng.uniform(100.0, 1500.0)), 2)},
               "cd_area_m2": cd_area(m_pay, rng.uniform(4.0, 9.0)),
               "lag_s": round(float(rng.uniform(0.0, 3.0)), 3)}]
    for i, st in enumerate(stages):
        if sep[i]:
            chutes.append({"name": f"{st['name']}_chute", "body": st["name"],
                           "trigger": {"after_s": round(float(rng.uniform(1.0, 10.0)), 3)},
                           "cd_area_m2": cd_area(st["dry_mass_kg"], rng.uniform(8.0, 30.0)),
                           "lag_s": round(float(rng.uniform(0.0, 3.0)), 3)})
    return {**data, "parachute": chutes}


def group(structure, n, seed):
    from rocketjax.core.params import body_names, pad_vehicle_leaves
    from rocketjax.reference import reference_vehicle_flight
    from rocketjax.scenario.loader import scenario_from_dict
    from rocketjax.solver.flight import fly_batch, status_name

    rng = np.random.default_rng(seed + 7)
    drawn = [with_canopies(rng, d) for d in random_vehicles(n, seed, structure)]
    scen = [scenario_from_dict(d) for d in drawn]
    params = [s.params() for s in scen]
    k = max(np.shape(p.stage_thrust_time_s)[-1] for p in params)
    params = [pad_vehicle_leaves(p, curve_points=k) for p in params]
    cfg = scen[0].solver
    assert all(s.solver == cfg for s in scen)
    batched = batched_leaves(params)
    t0 = time.perf_counter()
    jx, est = fly_batch(params[0], batched, cfg, error_estimate=True)
    jax_s = time.perf_counter() - t0
    rows = []
    names = body_names(cfg.model)
    for i, (data, s) in enumerate(zip(drawn, scen)):
        ref = reference_vehicle_flight(s.params(), data, model=s.solver.model,
                                       max_time_s=cfg.max_flight_time_s)
        for b, name in enumerate(names):
            jb, rb = jx.bodies[b], ref["bodies"][b]
            st = status_name(int(jb.status[i]))
            row = {"group": "+".join(structure["forms"]) + f" {structure['earth']}",
                   "index": i, "body": name, "status": st, "ref_status": rb["status"],
                   "landing_m": math.nan, "estimate_m": float(est.bodies_landing_m[b][i]),
                   "flight_time_s": abs(float(jb.flight_time_s[i]) - rb["flight_time_s"]),
                   "n_steps": int(jb.n_steps[i]), "jax_s": jax_s / n}
            if rb["status"] in ("landed", "impact_powered") and st == rb["status"]:
                row["landing_m"] = landing_distance_m(
                    (float(jb.landing_lat_deg[i]), float(jb.landing_lon_deg[i])),
                    (rb["landing_lat_deg"], rb["landing_lon_deg"]), s.earth)
            if st not in TRUSTED:
                row["class"] = "flagged"
            else:
                ok = (st == rb["status"] and not row["landing_m"] > TOLERANCES["landing_m"]
                      and not row["flight_time_s"] > TOLERANCES["flight_time_s"])
                row["class"] = "within" if ok else "false"
            rows.append(row)
    return rows


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--per-group", type=int, default=24)
    ap.add_argument("--seed", type=int, default=11)
    args = ap.parse_args(argv)
    rows = []
    for j, structure in enumerate(GROUPS):
        rows += group(structure, args.per_group, args.seed + 1000 * j)
    print("| group | body | n | within | flagged | false | median miss [m] | max miss [m] | "
          "max dt [s] | mean steps |")
    print("|---|---|---:|---:|---:|---:|---:|---:|---:|---:|")
    keys = sorted({(r["group"], r["body"]) for r in rows}, key=lambda k: (k[0], k[1] != "payload"))
    for g, b in keys:
        rs = [r for r in rows if r["group"] == g and r["body"] == b]
        miss = np.array([r["landing_m"] for r in rs], float)
        dt = np.array([r["flight_time_s"] for r in rs], float)
        c = {k: sum(r["class"] == k for r in rs) for k in ("within", "flagged", "false")}
        print(f"| {g} | {b} | {len(rs)} | {c['within']} | {c['flagged']} | {c['false']} | "
              f"{np.nanmedian(miss):.3f} | {np.nanmax(miss):.3f} | {np.nanmax(dt):.2e} | "
              f"{np.mean([r['n_steps'] for r in rs]):.0f} |")
    for r in rows:
        if r["class"] != "within":
            print(f"  {r['class']}: {r['group']} #{r['index']} {r['body']}: {r['status']} "
                  f"(reference {r['ref_status']}), miss {r['landing_m']:.3f} m, estimate "
                  f"{r['estimate_m']:.3f} m, dt {r['flight_time_s']:.2e} s")
    n = len(rows)
    within = sum(r["class"] == "within" for r in rows)
    false = sum(r["class"] == "false" for r in rows)
    print(f"bodies: {n}; within {within} ({100 * within / n:.1f} %), false {false}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
