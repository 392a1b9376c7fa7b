"""Real vehicles: rocketjax's kernel against the independent reference path, case by case.

Each case is a scenario with the vehicle sections (the study scenarios of studies/scenarios/ and
variants written here), covering each feature alone and together: a rail and a motor's thrust
curve; two stages with delays; three stages with a guidance table and pressure thrust; WGS84,
the 1976 atmosphere and a wind with stages; [vehicle] flown as one stage with a rail, a ground
height and guidance from rest; a launcher to orbit. Each is flown by rocketjax with its default
solver and its own error estimate (``fly_with_estimate``) and by the reference path
(``reference_vehicle_flight``: DOP853 at rtol 1e-12, restarted at every event), and the table
prints the status, the landing miss, the flight-time and apogee differences and the steps.

    python3 studies/vehicle_accuracy.py
"""

from __future__ import annotations

import copy
import math
import sys
import time
import tomllib
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = ROOT / "studies" / "scenarios"
TOLERANCES = {"landing_m": 3.0, "flight_time_s": 0.01, "apogee_m": 2.0}

WIND = {"altitude_m": [0.0, 2000.0, 6000.0, 9000.0, 11000.0, 13000.0, 16000.0, 20000.0],
        "east_mps": [4.0, 10.0, 25.0, 45.0, 60.0, 50.0, 25.0, 10.0],
        "north_mps": [1.0, 3.0, 8.0, 12.0, 15.0, 10.0, 5.0, 2.0]}

# A suborbital three-stage rocket from rest under a pitch programme, its first stage at sea level
# with a nozzle exit area (vacuum thrust given) and the upper two on thrust curves.
THREE_STAGE_SUBORBITAL = {
    "stage": [
        {"name": "first", "dry_mass_kg": 300.0, "propellant_mass_kg": 600.0, "cd": 0.35,
         "reference_area_m2": 0.2, "mass_flow_kgps": 30.0, "exhaust_velocity_mps": 2600.0,
         "nozzle_exit_area_m2": 0.12, "separation_delay_s": 1.0},
        {"name": "second", "dry_mass_kg": 80.0, "propellant_mass_kg": 125.0, "cd": 0.3,
         "reference_area_m2": 0.08, "ignition_delay_s": 2.0, "separation_delay_s": 3.0,
         "thrust_time_s": [0.0, 0.3, 8.0, 16.0, 18.0],
         "thrust_n": [0.0, 21000.0, 20000.0, 18000.0, 0.0],
         "nozzle_exit_area_m2": 0.05},
        {"name": "third", "dry_mass_kg": 25.0, "propellant_mass_kg": 60.0, "cd": 0.3,
         "reference_area_m2": 0.03, "ignition_delay_s": 5.0,
         "thrust_time_s": [0.0, 0.2, 10.0, 12.0], "thrust_n": [0.0, 15000.0, 13000.0, 0.0],
         "separates": True},
    ],
    "payload": {"mass_kg": 20.0, "cd": 0.25, "reference_area_m2": 0.02},
    "guidance": {"time_s": [0.0, 4.0, 15.0, 30.0, 45.0],
                 "elevation_deg": [88.0, 87.0, 80.0, 72.0, 68.0],
                 "azimuth_deg": [120.0, 120.0, 121.0, 122.0, 122.0]},
    "launch": {"speed_mps": 0.0, "azimuth_deg": 120.0, "elevation_deg": 88.0,
               "latitude_deg": 37.8, "longitude_deg": -75.5},
}


def _toml(name):
    return tomllib.loads((SCENARIOS / f"{name}.toml").read_text())


def cases() -> list[tuple[str, dict]]:
    """(label, scenario dict) of every case; relative files resolve in studies/scenarios/."""
    dart_air = _toml("two_stage_dart")
    dart_air["earth"] = {"model": "wgs84"}
    dart_air["atmosphere"] = {"model": "ussa1976"}
    dart_air["wind"] = WIND
    dart_air.pop("dispersion", None)
    dart_free = _toml("two_stage_dart")  # off a launcher at 40 m/s instead of the rail
    dart_free["launch"].pop("rail_length_m")
    dart_free["launch"]["speed_mps"] = 40.0
    dart_free_air = copy.deepcopy(dart_air)
    dart_free_air["launch"].pop("rail_length_m")
    dart_free_air["launch"]["speed_mps"] = 40.0
    m1670_free = _toml("solid_m1670")  # off a tower launcher at 25 m/s instead of the rail
    m1670_free["launch"].pop("rail_length_m")
    m1670_free["launch"]["speed_mps"] = 25.0
    sounding = _toml("sounding_rocket")
    sounding["launch"].pop("speed_mps")
    sounding["launch"]["rail_length_m"] = 12.0
    sounding["earth"]["ground_height_m"] = 30.0
    guided = {"launch": {"speed_mps": 0.0},
              "guidance": {"time_s": [0.0, 5.0, 40.0, 76.0], "elevation_deg": [89.0, 80.0, 45.0,
                                                                                 30.0],
                           "azimuth_deg": [90.0, 90.0, 95.0, 100.0]}}
    return [
        ("rail + M1670 curve + stage cd(Mach), WGS84, 1976, ground 1400 m", _toml("solid_m1670")),
        ("M1670 curve + stage cd(Mach), WGS84, 1976, ground 1400 m, 25 m/s", m1670_free),
        ("two stages + delays + rail", _toml("two_stage_dart")),
        ("three stages + guidance + pressure thrust, from rest", copy.deepcopy(
            THREE_STAGE_SUBORBITAL)),
        ("two stages, WGS84 + 1976 + wind", dart_air),
        ("two stages + delays, 40 m/s launch", dart_free),
        ("two stages + delays, WGS84 + 1976 + wind, 40 m/s launch", dart_free_air),
        ("[vehicle] + rail + ground height (sounding rocket)", sounding),
        ("[vehicle] + guidance, from rest (seed vehicle)", guided),
        ("three-stage launcher to orbit", _toml("three_stage_launcher")),
    ]


def landing_distance_m(a, b, earth):
    if earth == "wgs84":
        from geographiclib.geodesic import Geodesic

        return Geodesic.WGS84.Inverse(a[0], a[1], b[0], b[1])["s12"]
    la0, lo0, la1, lo1 = (math.radians(x) for x in (*a, *b))
    h = (math.sin((la1 - la0) / 2) ** 2
         + math.cos(la0) * math.cos(la1) * math.sin((lo1 - lo0) / 2) ** 2)
    return 2 * 6378136.6 * math.asin(math.sqrt(h))


def compare(label, data, base_dir=SCENARIOS) -> dict:
    """Fly one case both ways; the differences and steps."""
    from rocketjax.reference import reference_vehicle_flight
    from rocketjax.scenario.loader import scenario_from_dict
    from rocketjax.solver.flight import as_params, fly_with_estimate_jit, status_name

    s = scenario_from_dict(data, source=str(base_dir / "case.toml"))
    p = s.params()
    t0 = time.perf_counter()
    jx, est = fly_with_estimate_jit(as_params(p), s.solver)
    jx_s = time.perf_counter() - t0
    t0 = time.perf_counter()
    ref = reference_vehicle_flight(p, data, model=s.solver.model, base_dir=base_dir,
                                   max_time_s=s.solver.max_flight_time_s)
    ref_s = time.perf_counter() - t0
    status = status_name(int(jx.status))
    row = {"case": label, "status": status, "ref_status": ref["status"],
           "n_steps": int(jx.n_steps), "jax_s": jx_s, "ref_s": ref_s,
           "flight_time_s": abs(float(jx.flight_time_s) - ref["flight_time_s"]),
           "apogee_m": abs(float(jx.apogee_km) - ref["apogee_km"]) * 1e3,
           "est_landing_m": float(est.landing_m)}
    if ref["status"] in ("landed", "impact_powered"):
        row["landing_m"] = landing_distance_m(
            (float(jx.landing_lat_deg), float(jx.landing_lon_deg)),
            (ref["landing_lat_deg"], ref["landing_lon_deg"]), s.earth)
    else:
        row["landing_m"] = math.nan
    row["within"] = (status == ref["status"]
                     and not row["landing_m"] > TOLERANCES["landing_m"]
                     and row["flight_time_s"] <= TOLERANCES["flight_time_s"]
                     and row["apogee_m"] <= TOLERANCES["apogee_m"])
    return row


def main(argv=None) -> int:
    import argparse

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--campaign", type=int, default=0, metavar="N",
                    help="also fly N random vehicles of each campaign structure")
    ap.add_argument("--seed", type=int, default=3)
    args = ap.parse_args(argv)
    sys.path.insert(0, str(ROOT))
    from rocketjax.scenario import vehicle as vehicle_sections

    vehicle_sections.KERNEL_FLIES = True  # every case, also those the command line refuses
    if args.campaign:
        rows = campaign(args.campaign, args.seed)
        classes = {c: sum(r["class"] == c for r in rows) for c in ("within", "flagged", "false")}
        miss = np.array([r["landing_m"] for r in rows if r["class"] == "within"
                         and math.isfinite(r["landing_m"])])
        print(f"campaign: {len(rows)} random vehicles ({len(CAMPAIGN_STRUCTURES)} structures), "
              f"{classes}; within {100.0 * classes['within'] / len(rows):.1f} %")
        if miss.size:
            print(f"  landing miss: median {np.median(miss):.3f} m, 90 % "
                  f"{np.percentile(miss, 90):.3f} m, max {miss.max():.3f} m; statuses "
                  f"{sorted({r['ref_status'] for r in rows})}; steps median "
                  f"{int(np.median([r['n_steps'] for r in rows]))}")
        for r in rows:
            if r["class"] != "within":
                print("  ", r)
        return 0 if classes["false"] == 0 else 2
    print(f"{'case':62s} {'status':>14s} {'landing m':>10s} {'t_f s':>9s} {'apogee m':>9s} "
          f"{'steps':>6s} {'ok':>3s}")
    rows = [compare(label, data) for label, data in cases()]
    for r in rows:
        st = r["status"] if r["status"] == r["ref_status"] else f"{r['status']}/{r['ref_status']}"
        print(f"{r['case']:62s} {st:>14s} {r['landing_m']:10.3f} {r['flight_time_s']:9.2e} "
              f"{r['apogee_m']:9.3f} {r['n_steps']:6d} {'yes' if r['within'] else 'NO':>3s}")
    return 0 if all(r["within"] for r in rows) else 2




# --------------------------------------------------------------------------------------------
# Random vehicles (for the accuracy campaign): 1-3 stages, random curves, guidance, rails
# --------------------------------------------------------------------------------------------

MAX_DELTA_V_MPS = 4500.0  # ideal delta v cap: suborbital flights that come down within 2 h


def _curve(rng, burn_s, mean_n):
    """A random thrust curve from (0, 0): 4-30 points, a ramp, a random grain, a tail-off or a
    cutoff; scaled to the mean thrust."""
    k = int(rng.integers(4, 31))
    inner = np.sort(rng.uniform(0.0, burn_s, k - 2))
    t = np.concatenate([[0.0], inner, [burn_s]])
    t = np.unique(np.round(t, 6))
    f = rng.uniform(0.3, 1.0, t.size)
    f[0] = rng.choice([0.0, rng.uniform(0.2, 1.0)])
    f[-1] = 0.0 if rng.random() < 0.8 else rng.uniform(0.2, 1.0)
    mean = np.trapezoid(f, t) / burn_s
    return t.tolist(), (f * mean_n / mean).round(3).tolist()


def random_vehicle(rng, structure: dict | None = None) -> dict:
    """One random, valid vehicle scenario (a TOML-like dict).

    ``structure`` fixes the static choices (so that vehicles batch together): ``n_stages``,
    ``forms`` (per stage "constant" or "curve"), ``separates`` (the last stage), ``launch``
    ("rail", "speed" or "rest"), ``guidance``, ``nozzle`` (every stage an exit area), ``ground``,
    ``earth`` ("sphere" or "wgs84": with "wgs84" the 1976 atmosphere), ``wind``; the rest drawn.
    """
    fixed = structure or {}
    n = int(fixed.get("n_stages", rng.integers(1, 4)))
    payload = float(np.exp(rng.uniform(np.log(1.0), np.log(300.0))))
    dv_share = MAX_DELTA_V_MPS * rng.uniform(0.4, 1.0) / n
    stages, above = [], payload
    for i in reversed(range(n)):  # sized from the top down
        ve = float(rng.uniform(1800.0, 3200.0))
        ratio = math.exp(dv_share / ve)  # m0 / m1 of this stage
        dry_frac = rng.uniform(0.08, 0.2)  # dry / (dry + prop)
        # m0 = above + dry + prop, m1 = above + dry: prop = (ratio - 1) (above + dry)
        prop = (ratio - 1.0) * above / (1.0 - (ratio - 1.0) * dry_frac / (1.0 - dry_frac))
        prop = max(prop, 0.5)
        dry = dry_frac / (1.0 - dry_frac) * prop
        m0 = above + dry + prop
        tw = rng.uniform(3.0, 12.0) if i == 0 else rng.uniform(1.0, 6.0)
        thrust = tw * m0 * 9.81
        burn = ve * prop / thrust
        area = float(np.pi * (0.5 * (m0 / 2000.0) ** (1 / 3)) ** 2)
        st = {"name": f"s{i + 1}", "dry_mass_kg": round(dry, 4), "cd": round(rng.uniform(0.2,
                                                                                         0.8), 3),
              "reference_area_m2": round(area, 6)}
        form = fixed["forms"][i] if "forms" in fixed else (
            "constant" if rng.random() < 0.4 else "curve")
        if form == "constant":
            st.update(mass_flow_kgps=round(prop / burn, 6), exhaust_velocity_mps=round(ve, 3),
                      propellant_mass_kg=round(prop, 4))
        else:
            t, f = _curve(rng, burn, thrust)
            st.update(thrust_time_s=t, thrust_n=f, propellant_mass_kg=round(prop, 4))
        if fixed.get("nozzle", rng.random() < 0.3):  # sea-level loss up to a third of the thrust
            st["nozzle_exit_area_m2"] = round(rng.uniform(0.05, 0.33) * thrust / 101325.0, 6)
        if i > 0:
            st["ignition_delay_s"] = round(float(rng.uniform(0.0, 4.0)), 3)
        if i < n - 1:
            st["separation_delay_s"] = round(float(rng.uniform(0.0, 2.0)), 3)
        stages.insert(0, st)
        above = m0
    stages[-1]["separates"] = bool(fixed.get("separates", rng.random() < 0.6))
    data = {"stage": stages,
            "payload": {"mass_kg": round(payload, 4), "cd": round(rng.uniform(0.2, 0.6), 3),
                        "reference_area_m2": round(stages[-1]["reference_area_m2"] * 0.7, 6)},
            "launch": {"latitude_deg": round(float(rng.uniform(-70, 70)), 4),
                       "longitude_deg": round(float(rng.uniform(-180, 180)), 4),
                       "azimuth_deg": round(float(rng.uniform(0, 360)), 3),
                       "elevation_deg": round(float(rng.uniform(55, 89)), 3)}}
    el0, az0 = data["launch"]["elevation_deg"], data["launch"]["azimuth_deg"]
    kind = rng.random()
    launch = fixed.get("launch", "rail" if kind < 0.5 else "speed" if kind < 0.75 else "rest")
    if launch == "rail":
        data["launch"]["rail_length_m"] = round(float(rng.uniform(2.0, 20.0)), 3)
    elif launch == "speed":
        data["launch"]["speed_mps"] = round(float(rng.uniform(5.0, 60.0)), 3)
    else:  # from rest, the table covering the first ignition; released above the ground
        # (from the ground, a curve that starts at 0 thrust would fall through it at once)
        data["launch"]["speed_mps"] = 0.0
        data["launch"]["altitude_m"] = round(float(rng.uniform(20.0, 500.0)), 3)
    if fixed.get("guidance", launch == "rest" or rng.random() < 0.3):
        g = int(rng.integers(2, 7))
        t_end = float(rng.uniform(5.0, 60.0))
        times = np.concatenate([[0.0], np.sort(rng.uniform(0.5, t_end, g - 1))])
        times = np.unique(np.round(times, 4))
        els = np.clip(el0 - np.cumsum(rng.uniform(0.0, 8.0, times.size)) + 4.0, 20.0, 89.9)
        azs = az0 + np.cumsum(rng.uniform(-2.0, 2.0, times.size))
        data["guidance"] = {"time_s": times.tolist(), "elevation_deg": els.round(3).tolist(),
                            "azimuth_deg": azs.round(3).tolist()}
    if fixed.get("ground", rng.random() < 0.3):
        ground = round(float(rng.uniform(-100.0, 2000.0)), 2)
        data["earth"] = {"ground_height_m": ground}
        if "altitude_m" in data["launch"]:
            data["launch"]["altitude_m"] = round(ground + data["launch"]["altitude_m"], 3)
    if fixed.get("earth", "wgs84" if rng.random() < 0.3 else "sphere") == "wgs84":
        data.setdefault("earth", {})["model"] = "wgs84"
        data["atmosphere"] = {"model": "ussa1976"}
    if fixed.get("wind", rng.random() < 0.25):
        data["wind"] = {"altitude_m": [0.0, 3000.0, 10000.0, 20000.0],
                        "east_mps": [round(float(x), 2) for x in rng.uniform(-20, 40, 4)],
                        "north_mps": [round(float(x), 2) for x in rng.uniform(-20, 20, 4)]}
    return data


def random_vehicles(n: int, seed: int, structure: dict | None = None) -> list[dict]:
    """``n`` random vehicle scenarios (``random_vehicle``), reproducible from ``seed``."""
    rng = np.random.default_rng(seed)
    return [random_vehicle(rng, structure) for _ in range(n)]


# The campaign's vehicle kinds: each a static structure (its vehicles batch together), the
# values drawn. Together: 1-3 stages, both thrust forms, rails, launches at speed and at rest
# under guidance tables, nozzle exit areas, ground heights, WGS84 + 1976 and winds.
CAMPAIGN_STRUCTURES = (
    {"n_stages": 1, "forms": ("curve",), "separates": False, "launch": "rail", "guidance": False,
     "nozzle": False, "ground": True, "earth": "sphere", "wind": False},
    {"n_stages": 2, "forms": ("curve", "constant"), "separates": True, "launch": "speed",
     "guidance": True, "nozzle": True, "ground": False, "earth": "wgs84", "wind": True},
    {"n_stages": 3, "forms": ("constant", "curve", "curve"), "separates": True, "launch": "rest",
     "guidance": True, "nozzle": True, "ground": False, "earth": "sphere", "wind": False},
    {"n_stages": 2, "forms": ("curve", "curve"), "separates": False, "launch": "rail",
     "guidance": True, "nozzle": False, "ground": True, "earth": "wgs84", "wind": True},
)
TRUSTED = ("landed", "impact_powered", "no_impact", "orbit", "no_liftoff")


def batched_leaves(params) -> dict:
    """``fly_batch``'s ``batched`` of several ``FlightParams`` (same shapes): every leaf that
    differs between them, stacked."""
    from rocketjax.core.params import FlightParams

    fields = [f for f in FlightParams._fields
              if any(not np.array_equal(getattr(p, f), getattr(params[0], f), equal_nan=True)
                     for p in params)]
    return {f: np.stack([np.asarray(getattr(p, f), np.float64) for p in params])
            for f in fields}


def structure_label(structure: dict) -> str:
    """A campaign structure's short name: its thrust forms and launch ("curve+constant speed")."""
    return "+".join(structure["forms"]) + f" {structure['launch']}"


def padded_batch(solvers, params):
    """One batch of staged vehicles that share a structure: (``SolverConfig`` to fly them with,
    their ``FlightParams`` with the thrust curves and guidance tables padded to common sizes,
    ``fly_batch``'s ``batched``). ``solvers``: each vehicle's ``SolverConfig``; they may differ
    only in ``pressure_thrust``, flown wherever one has it (a stage without a nozzle area has no
    pressure term either way)."""
    from rocketjax.core.params import pad_vehicle_leaves

    k = max(np.shape(p.stage_thrust_time_s)[-1] for p in params)
    g = max(np.size(p.guidance_time_s) for p in params)
    params = [pad_vehicle_leaves(p, curve_points=k, guidance_points=g or None) for p in params]
    cfg = solvers[0]
    if any(s.model.pressure_thrust for s in solvers):
        cfg = cfg._replace(model=cfg.model._replace(pressure_thrust=True))
    if not all(s._replace(model=s.model._replace(pressure_thrust=cfg.model.pressure_thrust))
               == cfg for s in solvers):
        raise ValueError("the vehicles of one batch must share their structure")
    return cfg, params, batched_leaves(params)


def campaign_group(structure: dict, n: int, seed: int) -> list[dict]:
    """Fly ``n`` random vehicles of one structure: rocketjax as one batch (tables padded to
    common sizes, one compiled kernel, with its error estimate), the reference one by one; a row
    per vehicle with its class: ``within`` (a trusted status equal to the reference's, within the
    goals), ``flagged`` (rocketjax says it could not: inaccurate, nonfinite, step_limit) or
    ``false``."""
    from rocketjax.reference import reference_vehicle_flight
    from rocketjax.scenario.loader import scenario_from_dict
    from rocketjax.solver.flight import fly_batch, status_name

    drawn = random_vehicles(n, seed, structure)
    scen = [scenario_from_dict(d) for d in drawn]
    cfg, params, batched = padded_batch([s.solver for s in scen], [s.params() for s in scen])
    t0 = time.perf_counter()
    jx, est = fly_batch(params[0], batched, cfg, error_estimate=True)
    jax_s = time.perf_counter() - t0
    rows = []
    for i, (data, s) in enumerate(zip(drawn, scen)):
        ref = reference_vehicle_flight(s.params(), data, model=s.solver.model,
                                       max_time_s=cfg.max_flight_time_s)
        st = status_name(int(jx.status[i]))
        row = {"group": structure_label(structure),
               "seed": seed, "index": i,
               "status": st, "ref_status": ref["status"], "n_steps": int(jx.n_steps[i]),
               "flight_time_s": abs(float(jx.flight_time_s[i]) - ref["flight_time_s"]),
               "apogee_m": abs(float(jx.apogee_km[i]) - ref["apogee_km"]) * 1e3,
               "landing_m": math.nan, "jax_s": jax_s / n}
        if ref["status"] in ("landed", "impact_powered") and st == ref["status"]:
            row["landing_m"] = landing_distance_m(
                (float(jx.landing_lat_deg[i]), float(jx.landing_lon_deg[i])),
                (ref["landing_lat_deg"], ref["landing_lon_deg"]), s.earth)
        if st not in TRUSTED:
            row["class"] = "flagged"
        else:
            ok = (st == ref["status"] and not row["landing_m"] > TOLERANCES["landing_m"]
                  and row["flight_time_s"] <= TOLERANCES["flight_time_s"]
                  and row["apogee_m"] <= TOLERANCES["apogee_m"])
            row["class"] = "within" if ok else "false"
        rows.append(row)
    return rows


def campaign(n_per_group: int = 32, seed: int = 3) -> list[dict]:
    rows = []
    for j, structure in enumerate(CAMPAIGN_STRUCTURES):
        rows += campaign_group(structure, n_per_group, seed + 1000 * j)
    return rows


# --------------------------------------------------------------------------------------------
# Central differences of the reference (to check the kernel's exact derivatives)
# --------------------------------------------------------------------------------------------

FD_OUTPUTS = ("landing_lat_deg", "landing_lon_deg", "range_km", "flight_time_s", "apogee_km")


def reference_central_differences(data: dict, inputs, steps, base_dir=SCENARIOS,
                                  outputs=FD_OUTPUTS):
    """(len(outputs), len(inputs)) central differences of the reference flight of ``data``:
    input ``name`` moved by +-``steps[name]`` (a ``[launch]`` key in the parameters, a vehicle
    input as a reference override), in the named units."""
    from rocketjax.reference import reference_vehicle_flight
    from rocketjax.scenario.loader import scenario_from_dict

    s = scenario_from_dict(data, source=str(Path(base_dir) / "case.toml"))
    p = s.params()
    cols = []
    for name in inputs:
        h = float(steps[name])
        vals = []
        for sign in (1.0, -1.0):
            if "." in name or name == "rail_length_m":
                x = s.input_value(p, name) + sign * h
                r = reference_vehicle_flight(p, data, model=s.solver.model, base_dir=base_dir,
                                             overrides={name: x})
            else:
                q = p._replace(**{name: getattr(p, name) + sign * h})
                r = reference_vehicle_flight(q, data, model=s.solver.model, base_dir=base_dir)
            vals.append(np.array([r[k] for k in outputs], np.float64))
        cols.append((vals[0] - vals[1]) / (2.0 * h))
    return np.stack(cols, axis=1)


if __name__ == "__main__":
    sys.exit(main())
