"""Accuracy campaign: random vehicles and launches over the whole input range, rocketjax against
the independent reference path.

Draws random scenarios over wide, physical ranges (``RANGES`` below), flies them all with
rocketjax's default solver in one batch and each with the SciPy reference (DOP853, restarted at
every discontinuity), and sorts every flight into one of three classes:

* ``within``: rocketjax reports a trustworthy status (``landed``, ``impact_powered`` or
  ``no_impact``) equal to the reference's, and meets the accuracy goals (``TOLERANCES``: landing
  point 3 m, flight time 0.01 s, apogee 2 m);
* ``flagged``: rocketjax says it could not integrate the flight to the goals (a status other than
  those three: ``inaccurate`` where its error estimate, the same flight at half the steps, or its
  energy check says so, ``nonfinite``, ``step_limit``);
* ``false``: a trustworthy status with a wrong status or values outside the goals. The goal is none.

Three modes: ``estimate`` (default) flies every flight with its error estimate (the same flight at
half the steps, as ``rocketjax nominal`` does: ``fly_batch(..., error_estimate=True)``), ``batch``
flies them as a footprint or a sweep flies its samples (``fly_batch`` with its default check: the
half-step estimate judges every flight, so the statuses are those of ``estimate``), and
``unchecked`` as they flew before batches were checked (``check="off"``), so that ``flagged``
only comes from the statuses the integrator gives by itself: what the step control alone
achieves. ``--near-orbital N`` adds N flights of the near-orbital class
(``NEAR_ORBITAL``: exhaust velocity 4,000-4,500 m/s, propellant fraction 0.86-0.92, elevation 5-45
deg, the rest over ``RANGES``; hypersonic low in the air after burnout, long coasts, re-entry at
6-7 km/s), where the step control is hardest. ``--staged N`` adds N random staged vehicles
(``vehicle_accuracy.random_vehicles`` over its ``CAMPAIGN_STRUCTURES``, a quarter of them each:
1-3 stages, constant thrust and random thrust curves, rails, launches at speed and at rest under
random guidance tables, nozzle exit areas, ground heights, WGS84 + 1976 + winds), each structure
one padded batch, against the reference's ``reference_vehicle_flight``; for them ``orbit`` and
``no_liftoff`` are trustworthy statuses too (``vehicle_accuracy.TRUSTED``).

Prints the classes, the landing-miss median / 90th / 99th percentile / maximum, steps per flight and
the time of each path, and writes every flight to ``studies/out/accuracy_campaign/flights.csv``
(its ``kind``: ``general``, ``near_orbital`` or ``staged``, and a staged vehicle's structure in
``group``).

    python3 studies/accuracy_campaign.py [--n 500] [--seed 2] [--workers 2]
                                         [--near-orbital 500] [--staged 100]
                                         [--mode estimate|batch|unchecked]
"""

from __future__ import annotations

import argparse
import csv
import datetime as _dt
import math
import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import vehicle_accuracy  # noqa: E402

# The input ranges of the campaign. Masses, burn times and areas log-uniform (they span decades),
# the launch speed log-uniform from 0.1 m/s (any speed above 0 is accepted), the rest uniform.
RANGES = {
    "initial_mass_kg": ("log", 50.0, 20000.0),
    "fuel_fraction": ("lin", 0.05, 0.92),
    "burn_time_s": ("log", 2.0, 200.0),
    "cd": ("lin", 0.0, 1.5),
    "reference_area_m2": ("log", 0.01, 3.0),
    "exhaust_velocity_mps": ("lin", 1500.0, 5000.0),
    "speed_mps": ("log", 0.1, 300.0),
    "elevation_deg": ("lin", 5.0, 90.0),
    "azimuth_deg": ("lin", 0.0, 360.0),
    "latitude_deg": ("asin", -90.0, 90.0),  # uniform over the sphere
    "longitude_deg": ("lin", -180.0, 180.0),
    "altitude_m": ("log", 0.001, 3000.0),
    "epoch_year": ("lin", 1901.0, 2099.0),
}
# The near-orbital class: these ranges replace RANGES' own for its draws.
NEAR_ORBITAL = {
    "exhaust_velocity_mps": ("lin", 4000.0, 4500.0),
    "fuel_fraction": ("lin", 0.86, 0.92),
    "elevation_deg": ("lin", 5.0, 45.0),
}
TRUSTED = ("landed", "impact_powered", "no_impact")
TOLERANCES = {"landing_m": 3.0, "flight_time_s": 0.01, "apogee_m": 2.0}


# With --physics each scenario also draws its Earth (sphere / WGS84), atmosphere (glenn /
# ussa1976 / an 8-row table: the standard's densities at random altitudes times random factors
# 0.5-2, random temperatures 180-320 K), density_scale 0.8-1.2, with probability 1/2 a cd(Mach)
# table (6 nodes, cd times 0.7-1.6 of the vehicle's) with cd_scale 0.8-1.2, and with probability
# 1/2 a wind profile (6 nodes from 0 to 0-30 km, components normal with 5-40 m/s spread, scale
# 0.5-1.5, any direction). Table sizes are fixed so that flights batch by model.
ATM_ROWS, AERO_NODES, WIND_NODES = 8, 6, 6


def _physics(rng, vehicle, launch):
    """Random sections beyond the seed, and the nominal scale factors to fly (``_params``)."""
    from rocketjax.reference.air import ReferenceAtmosphere

    d, extra = {}, {}
    d["earth"] = {"model": "wgs84" if rng.uniform() < 0.5 else "sphere"}
    kind = rng.choice(["glenn", "ussa1976", "table"])
    atm = {"model": str(kind), "density_scale": float(rng.uniform(0.8, 1.2))}
    if kind == "table":
        z = np.sort(rng.uniform(0.0, 120000.0, ATM_ROWS))
        z[0] = 0.0
        std = ReferenceAtmosphere("ussa1976")
        rho = np.array([float(std(h)[0]) for h in z]) * np.exp(rng.uniform(-0.7, 0.7, ATM_ROWS))
        atm.update(altitude_m=z.tolist(), density_kgpm3=rho.tolist(),
                   temperature_k=rng.uniform(180.0, 320.0, ATM_ROWS).tolist())
    d["atmosphere"] = atm
    if rng.uniform() < 0.5:
        cd = vehicle.pop("cd")
        d["aerodynamics"] = {"mach": [0.0, 0.8, 1.0, 1.2, 2.0, 5.0],
                             "cd": (cd * rng.uniform(0.7, 1.6, AERO_NODES)).tolist()}
        extra["cd_scale"] = float(rng.uniform(0.8, 1.2))
    if rng.uniform() < 0.5:
        top = rng.uniform(1000.0, 30000.0)
        z = np.concatenate([[0.0], np.sort(rng.uniform(0.0, top, WIND_NODES - 1))])
        spread = rng.uniform(5.0, 40.0)
        d["wind"] = {"altitude_m": z.tolist(),
                     "east_mps": (spread * rng.standard_normal(WIND_NODES)).tolist(),
                     "north_mps": (spread * rng.standard_normal(WIND_NODES)).tolist()}
        extra["wind_scale"] = float(rng.uniform(0.5, 1.5))
        extra["wind_direction_deg"] = float(rng.uniform(0.0, 360.0))
    return d, extra


def draw_scenarios(n: int, seed: int, physics: bool = False,
                   ranges: dict | None = None) -> list[dict]:
    """``n`` random scenarios as ``scenario_from_dict`` dicts (``[vehicle]`` and ``[launch]``;
    with ``physics`` the sections beyond the seed too, and under ``_params`` the nominal scale
    factors to fly). ``ranges`` replace entries of ``RANGES`` (e.g. ``NEAR_ORBITAL``). A draw
    whose wind breaks the lift-off rule is drawn again."""
    from rocketjax.scenario.loader import ScenarioError, scenario_from_dict

    rng = np.random.default_rng(seed)
    all_ranges = {**RANGES, **(ranges or {})}
    out = []
    while len(out) < n:
        u = {}
        for k, (kind, lo, hi) in all_ranges.items():
            x = rng.uniform()
            if kind == "log":
                u[k] = math.exp(math.log(lo) + x * (math.log(hi) - math.log(lo)))
            elif kind == "asin":
                u[k] = math.degrees(math.asin(2.0 * x - 1.0))
            else:
                u[k] = lo + x * (hi - lo)
        m0 = u["initial_mass_kg"]
        fuel = m0 * u["fuel_fraction"]
        year = int(u["epoch_year"])
        start = _dt.datetime(year, 1, 1)
        epoch = start + _dt.timedelta(seconds=float(rng.uniform(0.0, 365.0 * 86400.0 - 1.0)))
        d = {
            "vehicle": {"cd": u["cd"], "reference_area_m2": u["reference_area_m2"],
                        "exhaust_velocity_mps": u["exhaust_velocity_mps"],
                        "initial_mass_kg": m0, "fuel_mass_kg": fuel,
                        "mass_flow_kgps": fuel / u["burn_time_s"]},
            "launch": {"epoch": epoch.replace(microsecond=0).isoformat(),
                       "latitude_deg": u["latitude_deg"], "longitude_deg": u["longitude_deg"],
                       "altitude_m": u["altitude_m"], "speed_mps": u["speed_mps"],
                       "azimuth_deg": u["azimuth_deg"], "elevation_deg": u["elevation_deg"]},
        }
        if physics:
            sec, extra = _physics(rng, d["vehicle"], d["launch"])
            d.update(sec)
            d["_params"] = extra
            try:
                scenario_from_dict({k: v for k, v in d.items() if k != "_params"})
            except ScenarioError:  # a wind that breaks the lift-off rule
                continue
        out.append(d)
    return out


def scenario_and_params(data: dict):
    """(Scenario, FlightParams to fly) of a drawn scenario dict."""
    from rocketjax.scenario.loader import scenario_from_dict

    s = scenario_from_dict({k: v for k, v in data.items() if k != "_params"})
    return s, s.params()._replace(**data.get("_params", {}))


def _reference_one(data: dict) -> dict:
    from rocketjax.reference.flight import reference_flight
    from rocketjax.reference.vehicle import reference_vehicle_flight

    t0 = time.perf_counter()
    s, p = scenario_and_params(data)
    if "stage" in data:  # a staged vehicle: the reference's own reading of its sections
        ref = reference_vehicle_flight(p, data, model=s.solver.model,
                                       max_time_s=s.solver.max_flight_time_s)
    else:
        ref = reference_flight(p, model=s.solver.model)
    keep = ("status", "landing_lat_deg", "landing_lon_deg", "flight_time_s", "apogee_km",
            "max_q_pa", "max_speed_mps")
    return {**{k: ref[k] for k in keep}, "earth": s.earth,
            "elapsed_s": time.perf_counter() - t0}


def _reference_key() -> str:
    """A hash of the reference path's sources (and the scenario layer it reads through): cached
    reference flights are reused only while these are unchanged."""
    import hashlib

    root = Path(__file__).resolve().parents[1] / "rocketjax"
    h = hashlib.sha256()
    for p in sorted(list((root / "reference").glob("*.py")) + list((root / "scenario").glob("*.py"))
                    + list((root / "core").glob("*.py"))):
        h.update(p.read_bytes())
    return h.hexdigest()[:16]


def reference_flights(scenarios: list[dict], workers: int = 1, cache: Path | None = None
                      ) -> list[dict]:
    """The reference flight of every scenario (in ``workers`` processes). ``cache``: a folder
    where they are kept (one JSON file per reference-source hash, keyed by the scenario), so a
    second mode or study over the same draws flies none of them again."""
    import json

    store, path = {}, None
    if cache is not None:
        path = Path(cache) / f"reference_{_reference_key()}.json"
        if path.exists():
            store = json.loads(path.read_text())
    todo = [d for d in scenarios if repr(d) not in store]
    if workers <= 1 or len(todo) < 2:
        got = [_reference_one(d) for d in todo]
    else:
        import multiprocessing

        with ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("spawn")) as ex:
            got = list(ex.map(_reference_one, todo, chunksize=4))
    store.update({repr(d): r for d, r in zip(todo, got)})
    if path is not None and todo:
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(store))
    return [store[repr(d)] for d in scenarios]


def near_orbital_scenarios(n: int, seed: int) -> list[dict]:
    """``n`` draws of the near-orbital class (another stream than ``draw_scenarios(n, seed)``)."""
    return draw_scenarios(n, seed + 7919, ranges=NEAR_ORBITAL)


# The staged vehicles' stream: another than the general and near-orbital draws of the same seed.
STAGED_SEED_OFFSET = 104729


def _staged_counts(n: int) -> list[int]:
    k = len(vehicle_accuracy.CAMPAIGN_STRUCTURES)
    return [n // k + (j < n % k) for j in range(k)]


def staged_scenarios(n: int, seed: int) -> list[dict]:
    """``n`` random staged vehicles (``vehicle_accuracy.random_vehicles``), spread evenly over
    ``vehicle_accuracy.CAMPAIGN_STRUCTURES`` (the first structures take the remainder), each
    structure its own stream, so a smaller ``n`` draws the first vehicles of a larger one."""
    out = []
    for j, (structure, k) in enumerate(zip(vehicle_accuracy.CAMPAIGN_STRUCTURES,
                                           _staged_counts(n))):
        out += vehicle_accuracy.random_vehicles(k, seed + STAGED_SEED_OFFSET + 1000 * j,
                                                structure)
    return out


def staged_groups(n: int) -> list[str]:
    """The structure (``vehicle_accuracy.structure_label``) of each vehicle of
    ``staged_scenarios(n, seed)``."""
    return [vehicle_accuracy.structure_label(structure)
            for structure, k in zip(vehicle_accuracy.CAMPAIGN_STRUCTURES, _staged_counts(n))
            for _ in range(k)]


MODES = ("estimate", "batch", "unchecked")
# a staged vehicle's tables padded to the batch's sizes (only their presence is static)
PADDED = ("stage_thrust_time_s", "stage_thrust_n", "guidance_time_s", "guidance_elevation_deg",
          "guidance_azimuth_deg")


def _batch_key(sc, p):
    """The static choices of a flight: one batch per key."""
    model = sc.solver.model
    if model.vehicle != "stages":
        return (model, tuple(np.shape(v) for v in p))
    shapes = tuple((np.shape(v)[:-1], np.size(v) > 0) if f in PADDED else np.shape(v)
                   for f, v in zip(p._fields, p))
    return (model._replace(pressure_thrust=False), shapes)


def jax_flights(scenarios: list[dict], cfg=None, mode: str = "estimate",
                step_scale: float = 1.0) -> dict:
    """rocketjax flights of every scenario in one batch: with ``mode="estimate"`` each with its
    error estimate (the same flight at half the steps, ``fly_batch(..., error_estimate=True)``;
    the status is ``inaccurate`` where the estimate misses the accuracy goals), with
    ``mode="batch"`` as a footprint or sweep flies them (``fly_batch`` with its default check),
    with ``mode="unchecked"`` without the check (``check="off"``; the ``est_*`` values NaN in
    both); ``step_scale`` multiplies every step. Staged vehicles batch by structure, their
    tables padded (``vehicle_accuracy.padded_batch``). A dict of NumPy arrays."""
    if mode not in MODES:
        raise ValueError(f"mode must be one of {', '.join(MODES)}, not {mode!r}")
    import jax

    import rocketjax as rj
    from rocketjax.solver.flight import ErrorEstimate

    cfg = cfg or rj.SolverConfig()
    drawn = [scenario_and_params(d) for d in scenarios]
    # one batch per model and table shapes (a static choice); without --physics a single batch
    # (and one per structure of the staged vehicles)
    groups: dict = {}
    for i, (sc, p) in enumerate(drawn):
        groups.setdefault(_batch_key(sc, p), []).append(i)
    out: dict = {}
    elapsed = 0.0
    for (model, _), idx in groups.items():
        ps = [drawn[i][1] for i in idx]
        if model.vehicle == "stages":
            c, ps, batched = vehicle_accuracy.padded_batch(
                [cfg._replace(model=drawn[i][0].solver.model) for i in idx], ps)
        else:
            c = cfg._replace(model=model)
            batched = {f: np.array([np.asarray(getattr(p, f), np.float64) for p in ps])
                       for f in rj.FlightParams._fields}
        with_est = mode == "estimate"
        kw = {"error_estimate": with_est, "check": "off" if mode == "unchecked" else "estimate",
              "step_scale": step_scale}
        jax.block_until_ready(rj.fly_batch(ps[0], batched, c, **kw))
        t0 = time.perf_counter()
        out_b = jax.device_get(rj.fly_batch(ps[0], batched, c, **kw))
        elapsed += time.perf_counter() - t0
        s, est = out_b if with_est else (out_b, None)
        res = {k: np.asarray(v) for k, v in s._asdict().items() if k != "bodies"}
        for k in ErrorEstimate._fields[:5]:  # the payload's (not each body's)
            res["est_" + k] = (np.asarray(getattr(est, k)) if with_est
                               else np.full(len(idx), np.nan))
        for k, v in res.items():
            if k not in out:
                out[k] = np.zeros((len(drawn),) + v.shape[1:], v.dtype)
            out[k][idx] = v
    out["elapsed_s"] = elapsed
    out["n_batches"] = len(groups)
    return out


def surface_distance_m(lat0, lon0, lat1, lon1, radius_m=6378136.6):
    """Haversine distance on the sphere [m] (NumPy; NaN where an input is NaN)."""
    lat0, lon0, lat1, lon1 = map(np.radians, (lat0, lon0, lat1, lon1))
    a = (np.sin((lat1 - lat0) / 2) ** 2
         + np.cos(lat0) * np.cos(lat1) * np.sin((lon1 - lon0) / 2) ** 2)
    return 2 * radius_m * np.arcsin(np.sqrt(np.clip(a, 0.0, 1.0)))


def landing_distance_m(lat0, lon0, lat1, lon1, earth="sphere"):
    """Distance between two landing points [m]: on the sphere, or the WGS84 geodesic."""
    if earth == "wgs84":
        if not all(map(math.isfinite, (lat0, lon0, lat1, lon1))):
            return math.nan
        from geographiclib.geodesic import Geodesic

        return Geodesic.WGS84.Inverse(lat0, lon0, lat1, lon1)["s12"]
    return surface_distance_m(lat0, lon0, lat1, lon1)


def classify(jx: dict, refs: list[dict], kinds: list[str] | None = None,
             groups: list[str] | None = None) -> list[dict]:
    """One row per flight: both paths' values, the differences and the class. ``kinds``: each
    flight's draw (``general`` where not given; ``staged`` ones trust ``orbit`` and
    ``no_liftoff`` too, compared by flight time and apogee), ``groups`` a staged one's
    structure."""
    import rocketjax as rj

    rows = []
    for i, ref in enumerate(refs):
        kind = kinds[i] if kinds else "general"
        trusted = vehicle_accuracy.TRUSTED if kind == "staged" else TRUSTED
        status = rj.status_name(jx["status"][i])
        miss = float(landing_distance_m(ref["landing_lat_deg"], ref["landing_lon_deg"],
                                        jx["landing_lat_deg"][i], jx["landing_lon_deg"][i],
                                        ref.get("earth", "sphere")))
        dt = abs(float(jx["flight_time_s"][i]) - ref["flight_time_s"])
        dapo = abs(float(jx["apogee_km"][i]) - ref["apogee_km"]) * 1e3
        if status not in trusted:
            cls = "flagged"
        elif status != ref["status"]:
            cls = "false"
        elif status == "no_impact":
            cls = "within" if dapo <= TOLERANCES["apogee_m"] else "false"
        elif status in ("orbit", "no_liftoff"):  # no landing point
            ok = dt <= TOLERANCES["flight_time_s"] and dapo <= TOLERANCES["apogee_m"]
            cls = "within" if ok else "false"
        else:
            ok = (miss <= TOLERANCES["landing_m"] and dt <= TOLERANCES["flight_time_s"]
                  and dapo <= TOLERANCES["apogee_m"])
            cls = "within" if ok else "false"
        rows.append({"index": i, "kind": kind, "group": groups[i] if groups else "",
                     "class": cls, "status": status, "ref_status": ref["status"],
                     "miss_m": miss, "d_flight_time_s": dt, "d_apogee_m": dapo,
                     "n_steps": int(jx["n_steps"][i]), "est_landing_m": jx["est_landing_m"][i],
                     "est_apogee_m": jx["est_apogee_m"][i],
                     "ref_flight_time_s": ref["flight_time_s"], "ref_apogee_km": ref["apogee_km"]})
    return rows


def summarise(rows: list[dict]) -> dict:
    classes = {c: sum(r["class"] == c for r in rows) for c in ("within", "flagged", "false")}
    miss = np.array([r["miss_m"] for r in rows if r["status"] in ("landed", "impact_powered")
                     and r["status"] == r["ref_status"]])
    steps = np.array([r["n_steps"] for r in rows])
    pct = (lambda q: float(np.percentile(miss, q))) if miss.size else (lambda q: math.nan)
    return {"n": len(rows), **classes,
            "miss_median_m": pct(50), "miss_p90_m": pct(90), "miss_p99_m": pct(99),
            "miss_max_m": float(miss.max()) if miss.size else math.nan,
            "steps_mean": float(steps.mean()), "steps_max": int(steps.max())}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=500, help="number of random scenarios (default 500)")
    ap.add_argument("--seed", type=int, default=2, help="random seed of the draw (default 2)")
    ap.add_argument("--workers", type=int, default=os.cpu_count() or 1,
                    help="processes for the reference flights (default: one per core)")
    ap.add_argument("--near-orbital", type=int, default=0, metavar="N",
                    help="also N flights of the near-orbital class (default 0)")
    ap.add_argument("--staged", type=int, default=100, metavar="N",
                    help="also N random staged vehicles, a quarter of each structure of "
                         "vehicle_accuracy.CAMPAIGN_STRUCTURES (default 100; 0: none)")
    ap.add_argument("--mode", choices=MODES, default="estimate",
                    help="estimate: every flight with its half-step error estimate (default); "
                         "batch: as footprints and sweeps fly them (checked by that estimate); "
                         "unchecked: without the check, the step control alone")
    ap.add_argument("--physics", action="store_true",
                    help="also draw the Earth, atmosphere, cd(Mach) table and wind")
    ap.add_argument("--solver", action="append", default=[], metavar="KEY=VALUE",
                    help="a [solver] setting to fly instead of the default (repeatable)")
    ap.add_argument("--out", default=str(Path(__file__).parent / "out" / "accuracy_campaign"))
    ap.add_argument("--no-cache", action="store_true",
                    help="fly every reference flight again (default: reuse those of the same "
                         "draws under studies/out/reference_cache while the reference path's "
                         "sources are unchanged)")
    args = ap.parse_args(argv)

    import rocketjax as rj

    solver = {}
    for item in args.solver:
        key, _, value = item.partition("=")
        solver[key] = type(getattr(rj.SolverConfig(), key))(value)
    cfg = rj.SolverConfig(**solver)
    if min(args.n, args.near_orbital, args.staged) < 0 or not (args.n + args.near_orbital
                                                                + args.staged):
        print("error: --n, --near-orbital and --staged must be >= 0, not all 0", file=sys.stderr)
        return 2
    scenarios = draw_scenarios(args.n, args.seed, args.physics)
    scenarios += near_orbital_scenarios(args.near_orbital, args.seed)
    scenarios += staged_scenarios(args.staged, args.seed)
    kinds = (["general"] * args.n + ["near_orbital"] * args.near_orbital
             + ["staged"] * args.staged)
    groups = [""] * (args.n + args.near_orbital) + staged_groups(args.staged)
    t0 = time.perf_counter()
    jx = jax_flights(scenarios, cfg, args.mode)
    t_jax_total = time.perf_counter() - t0
    t0 = time.perf_counter()
    refs = reference_flights(scenarios, args.workers, None if args.no_cache else
                             Path(args.out).parent / "reference_cache")
    t_ref = time.perf_counter() - t0
    rows = classify(jx, refs, kinds, groups)
    s = summarise(rows)

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    with open(out / "flights.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]) + ["scenario"])
        w.writeheader()
        for r, d in zip(rows, scenarios):
            w.writerow({**r, "scenario": repr(d)})

    print(f"accuracy campaign: {s['n']} random scenarios (seed {args.seed}"
          f"{', random physics beyond the seed' if args.physics else ''}"
          f"{f', {args.near_orbital} of them near-orbital' if args.near_orbital else ''}"
          f"{f', {args.staged} staged vehicles' if args.staged else ''}), "
          f"rocketjax {rj.__version__} default solver, {args.mode} mode, vs the reference path")
    print(f"  within tolerance  {s['within']:5d}  ({100 * s['within'] / s['n']:.1f} %)")
    print(f"  flagged           {s['flagged']:5d}  ({100 * s['flagged'] / s['n']:.1f} %)")
    print(f"  false             {s['false']:5d}  ({100 * s['false'] / s['n']:.1f} %)")
    print(f"  landing miss (both landed): median {s['miss_median_m']:.3g} m, 90th "
          f"{s['miss_p90_m']:.3g} m, 99th {s['miss_p99_m']:.3g} m, max {s['miss_max_m']:.3g} m")
    print(f"  RK4 steps per flight: mean {s['steps_mean']:.0f}, max {s['steps_max']}")
    if len(set(kinds)) > 1 or args.staged:
        labels = [(k, "") for k in ("general", "near_orbital", "staged") if k in kinds]
        labels += [("staged", g) for g in dict.fromkeys(groups) if g]
        for kind, group in labels:
            k = summarise([r for r in rows if r["kind"] == kind
                           and (not group or r["group"] == group)])
            print(f"  {kind + (f' ({group})' if group else ''):38s} {k['n']:5d}: within "
                  f"{k['within']} ({100 * k['within'] / k['n']:.1f} %), flagged {k['flagged']}"
                  f", false {k['false']}; miss median {k['miss_median_m']:.3g} m, 99th "
                  f"{k['miss_p99_m']:.3g} m, max {k['miss_max_m']:.3g} m; steps mean "
                  f"{k['steps_mean']:.0f}, max {k['steps_max']}")
    print(f"  time: rocketjax ({args.mode} mode) {jx['elapsed_s']:.2f} s in {jx['n_batches']} "
          f"batch(es) (with compilation {t_jax_total:.1f} s); reference {t_ref:.1f} s on "
          f"{args.workers} workers")
    statuses = {}
    for r in rows:
        statuses[r["status"]] = statuses.get(r["status"], 0) + 1
    print("  rocketjax statuses: " + ", ".join(f"{k} {v}" for k, v in sorted(statuses.items())))
    for r in rows:
        if r["class"] == "false":
            where = r["kind"] + (f", {r['group']}" if r["group"] else "")
            print(f"  false #{r['index']} ({where}): {r['status']} (reference "
                  f"{r['ref_status']}), miss {r['miss_m']:.3g} m, dt "
                  f"{r['d_flight_time_s']:.3g} s, apogee {r['d_apogee_m']:.3g} m, estimate "
                  f"{r['est_landing_m']:.3g} m")
        elif r["class"] == "flagged" and r["kind"] == "staged":
            print(f"  flagged #{r['index']} (staged, {r['group']}): {r['status']} (reference "
                  f"{r['ref_status']}), miss {r['miss_m']:.3g} m, estimate "
                  f"{r['est_landing_m']:.3g} m")
    return 0


if __name__ == "__main__":
    sys.exit(main())
