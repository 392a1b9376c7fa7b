"""Speed against its goals, side by side in one run: the runner now and at an earlier commit, small
runs, Jacobians, and the cost of the physics beyond the seed.

    python3 studies/speed.py [--commit c30f753] [--reps 3] [--quick] [--physics-only]
                             [--staged-only] [--bodies-only] [--out studies/out/speed]

Every figure comes from fresh worker processes started by this script (the XLA device count is
fixed when JAX starts), each timing the best of ``--reps`` repetitions after a first call that
compiles; the measurements that are compared run interleaved (A, B, A, B, ...), so a change in
the machine's load hits both sides alike. Rows:

* the default footprint (the embedded default scenario and its default dispersion, seed 0, N =
  10,000, ``runner.run_samples`` on one host device per core): this checkout against
  ``--commit`` (exported with ``git archive`` into a temporary folder and imported from there),
  flights per second, mean RK4 steps per flight, and the nominal's landing error against the
  reference path (``reference_flight``, rtol 1e-13);
* small runs: the per-flight rate of N = 1,000 over that of N = 100,000 (same runner, cores);
* ``sensitivity.batch_jacobian`` of the landing (lat, lon) with respect to (azimuth, elevation)
  over the forward runner of the same 10,000 flights (the same devices, interleaved);
* the physics beyond the seed: the same footprint with ``[atmosphere] model = "ussa1976"`` and a
  cd(Mach) table, on ``[earth] model = "wgs84"``, under a 50-level ``[wind]`` profile, and a
  sounding rocket with all of them, each against the same vehicle in the seed's model: flights per
  second (the cost ratio per flight) and per RK4 step (the flights differ in step count, since the
  physics changes the trajectory); on all cores, then again on one pinned core (one XLA device,
  4,096 flights, best of at least 8), where the machine's drift matters least: those are the
  rows to quote;
* ``--staged-only``: the staged-vehicle kernel on one pinned core, CPU time per flight and per
  RK4 step, unchecked: the sounding rocket as one constant-thrust ``[[stage]]`` (also off an 8 m
  rail with its thrust scale drawn), the two-stage dart of studies/scenarios (10- and 30-point
  thrust curves, a rail) and the M1670 solid rocket, against the sounding rocket's
  ``[vehicle]`` (the single constant-thrust stage of the seed's model);
* ``--bodies-only``: what the bodies cost, on one pinned core: the two-stage dart's batch with its
  two spent stages flown to impact against the payload's flight alone (``fly_batch(...,
  bodies=False)``), beside the bodies' share of the RK4 steps; and the recovered sounding rocket
  of studies/scenarios/recovery_rocket.toml with the step rule under a settled canopy (lambda dt
  up to ``canopies.CANOPY_STEP_FRACTION``) against the accuracy cap alone (0.125 / lambda): the
  payload's steps per minute of descent under each canopy, the batch's flights per second, and
  each body's landing against the reference path.

Prints a markdown report and writes it with the raw JSON under ``--out``.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
# The physics rows again on one pinned core (one XLA device): there the machine's drift, which
# on both cores moved these ratios by up to a fifth from one process to the next, matters least.
PINNED_N, PINNED_REPS = 4096, 8
ROOT = HERE.parent

MACH_TABLE = {"mach": [0.0, 0.8, 1.05, 1.3, 3.0, 6.0], "cd": [0.30, 0.32, 0.48, 0.42, 0.30, 0.25]}


def _wind50():
    import numpy as np

    alt = np.linspace(0.0, 24500.0, 50)
    return {"altitude_m": alt.tolist(), "east_mps": (20.0 * np.sin(alt / 4000.0)).tolist(),
            "north_mps": (5.0 * np.cos(alt / 3000.0)).tolist()}


SOUNDING = {
    "vehicle": {"initial_mass_kg": 600.0, "fuel_mass_kg": 400.0, "mass_flow_kgps": 40.0,
                "exhaust_velocity_mps": 2200.0, "reference_area_m2": 0.07, "cd": 0.3},
    "launch": {"latitude_deg": 36.85, "longitude_deg": -76.29, "speed_mps": 45.0,
               "azimuth_deg": 100.0, "elevation_deg": 82.0},
    "dispersion": {"azimuth_deg": 0.5, "elevation_deg": 0.3},
}


def variants():
    """name -> scenario dict (sections added to the default scenario or the sounding rocket)."""
    wind = _wind50()
    snd_all = {k: dict(v) for k, v in SOUNDING.items()}
    snd_all["vehicle"] = {k: v for k, v in SOUNDING["vehicle"].items() if k != "cd"}
    snd_all.update({"earth": {"model": "wgs84"}, "atmosphere": {"model": "ussa1976"},
                    "aerodynamics": MACH_TABLE, "wind": wind})
    snd_air = {k: v for k, v in snd_all.items() if k not in ("earth", "wind")}
    return {
        "seed": {},
        "seed, ussa1976 + cd(Mach)": {"atmosphere": {"model": "ussa1976"},
                                      "aerodynamics": MACH_TABLE},
        "seed, wgs84": {"earth": {"model": "wgs84"}},
        "seed, 50-level wind": {"wind": wind},
        "sounding rocket": SOUNDING,
        "sounding rocket, ussa1976 + cd(Mach)": snd_air,
        "sounding rocket, wgs84": dict(SOUNDING, earth={"model": "wgs84"}),
        "sounding rocket, 50-level wind": dict(SOUNDING, wind=wind),
        "sounding rocket, wgs84 + ussa1976 + cd(Mach) + 50-level wind": snd_all,
    }


def staged_variants():
    """name -> scenario: the staged-vehicle kernel's cost against the single constant-thrust
    stage of the seed's model (the sounding rocket's [vehicle])."""
    import tomllib

    dart = tomllib.loads((HERE / "scenarios" / "two_stage_dart.toml").read_text())
    one = {k: v for k, v in SOUNDING.items() if k != "vehicle"}
    v = SOUNDING["vehicle"]
    one["stage"] = [{"name": "motor", "dry_mass_kg": v["initial_mass_kg"] - v["fuel_mass_kg"],
                     "propellant_mass_kg": v["fuel_mass_kg"], "cd": v["cd"],
                     "reference_area_m2": v["reference_area_m2"],
                     "mass_flow_kgps": v["mass_flow_kgps"],
                     "exhaust_velocity_mps": v["exhaust_velocity_mps"]}]
    one["payload"] = {"mass_kg": 0.0}
    # the same stage off an 8 m rail from rest, its thrust scale drawn (a table per flight)
    one_rail = {k: dict(v) for k, v in one.items() if k != "stage"}
    one_rail["stage"] = one["stage"]
    one_rail["launch"].update(speed_mps=0.0, rail_length_m=8.0)
    one_rail["dispersion"]["stage.motor.thrust_scale"] = 0.02
    return {
        "sounding rocket": SOUNDING,
        "staged: the same vehicle as one constant-thrust [[stage]]": one,
        "staged: that stage off an 8 m rail, its thrust scale drawn": one_rail,
        "staged: two-stage dart (10- and 30-point curves, 8 m rail)": dart,
        "staged: solid M1670 (.eng curve, 5.2 m rail)": HERE / "scenarios" / "solid_m1670.toml",
    }


# ------------------------------------------------------------------------------------------------
# Worker (a fresh process; imports whichever rocketjax PYTHONPATH puts first)
# ------------------------------------------------------------------------------------------------

def _fps_runs(rj, tasks, reps):
    """Interleaved timing: tasks is a list of (key, fn -> (n, outputs)); returns key -> dict."""
    import numpy as np

    res = {}
    for key, fn in tasks:  # first calls: compile (or load)
        t0 = time.perf_counter()
        n, out = fn()
        res[key] = {"first_call_s": time.perf_counter() - t0, "times_s": [], "n": n,
                    "mean_steps": float(np.mean(out["n_steps"])),
                    "landed": int(np.sum(out["status"] == 1))}
    for key in res:
        res[key]["cpu_times_s"] = []
    for _ in range(reps):
        for key, fn in tasks:
            t0, c0 = time.perf_counter(), time.process_time()
            fn()
            res[key]["times_s"].append(time.perf_counter() - t0)
            res[key]["cpu_times_s"].append(time.process_time() - c0)
    for r in res.values():
        r["wall_s"] = min(r["times_s"])
        r["flights_per_s"] = r["n"] / r["wall_s"]
        steps = r["n"] * r["mean_steps"]
        r["ns_per_step"] = r["wall_s"] / steps * 1e9 if steps else None
        # the process's CPU time: on one pinned core, what the machine's other load changes least
        r["cpu_ns_per_step"] = min(r["cpu_times_s"]) / steps * 1e9 if steps else None
    return res


def _batch(rj, sc, n, seed=0):
    from rocketjax.analysis import dispersion

    return sc.batch_leaves(dispersion.sample_inputs(sc.dispersion, sc.params(), seed, 0, n))


def _bodies_runs(rj, spec):
    """The dart's batch with and without its spent stages (interleaved)."""
    import jax
    import numpy as np

    sc = rj.load_scenario(str(HERE / "scenarios" / "two_stage_dart.toml"))
    leaves = _batch(rj, sc, spec["n"])

    def fn(bodies):
        def go():
            s = jax.device_get(rj.fly_batch(sc.params(), leaves, sc.solver, bodies=bodies))
            out = {"n_steps": np.asarray(s.n_steps), "status": np.asarray(s.status)}
            for b, body in enumerate(s.bodies[1:]):
                out[f"body{b}_steps"] = np.asarray(body.n_steps)
            return spec["n"], out
        return go

    runs = _fps_runs(rj, [("payload only", fn(False)), ("every body", fn(True))], spec["reps"])
    _, every = fn(True)()
    runs["every body"]["body_mean_steps"] = {
        name: float(np.mean(every[f"body{b}_steps"])) for b, name in enumerate(
            ("booster", "sustainer"))}
    return runs


def _kernel_only(rj, sc, n):
    """``fly_batch`` of ``sc``'s dispersed batch of ``n``, the payload alone (its spent stages
    not flown: every step counted is one the batch flies), unchecked."""
    import jax
    import numpy as np

    leaves = _batch(rj, sc, n)

    def go():
        s = jax.device_get(rj.fly_batch(sc.params(), leaves, sc.solver, bodies=False,
                                        check="off"))
        return n, {"n_steps": np.asarray(s.n_steps), "status": np.asarray(s.status)}
    return go


def _every_body_steps(rj, sc, n):
    """The mean over ``sc``'s dispersed batch of ``n`` of the RK4 steps of every body a
    footprint flies (the payload and each spent stage), from one unchecked ``fly_batch``; the
    payload's alone where an earlier commit's ``FlightSummary`` has no bodies."""
    import jax
    import numpy as np

    s = jax.device_get(rj.fly_batch(sc.params(), _batch(rj, sc, n), sc.solver, check="off"))
    steps = np.asarray(s.n_steps, float)
    for body in (getattr(s, "bodies", None) or ())[1:]:
        steps = steps + np.asarray(body.n_steps)
    return float(np.mean(steps))


def _canopy_run(rj, spec):
    """The recovered sounding rocket with (``spec["boost"]``) or without the settled-canopy step
    rule: steps per minute under each canopy, flights per second, the landings' misses."""
    import jax
    import numpy as np

    from rocketjax.core.common import surface_distance_km
    from rocketjax.core.params import body_names
    from rocketjax.model import canopies
    from rocketjax.reference.vehicle import reference_vehicle_flight
    from rocketjax.solver import integrator

    if not spec["boost"]:  # the accuracy cap alone under every canopy
        canopies.CANOPY_STEP_FRACTION = integrator.STEP_FRACTIONS[0]
    path = HERE / "scenarios" / "recovery_rocket.toml"
    sc = rj.load_scenario(str(path))
    p = rj.as_params(sc.params())
    s = jax.device_get(rj.fly_jit(p, sc.solver))
    h = rj.fly_history(p, sc.solver)
    import tomllib
    ref = reference_vehicle_flight(sc.params(), tomllib.loads(path.read_text()),
                                   model=sc.solver.model, base_dir=str(path.parent))
    t = np.asarray(h.t_s)
    pay = s.bodies[0]
    full = [float(x) for x in np.asarray(pay.chute_full_s)]
    ends = full[1:] + [float(pay.flight_time_s)]
    chutes = [c[0] for c in sc.solver.model.parachutes if c[1] == "payload"]
    per_min = {c: 60.0 * int(np.sum((t > a) & (t <= b))) / (b - a)
               for c, a, b in zip(chutes, full, ends)}
    miss = {}
    for name, b, rb in zip(body_names(sc.solver.model), s.bodies, ref["bodies"]):
        miss[name] = 1e3 * surface_distance_km(float(b.landing_lat_deg),
                                               float(b.landing_lon_deg),
                                               rb["landing_lat_deg"], rb["landing_lon_deg"])
    leaves = _batch(rj, sc, spec["n"])

    def go():
        out = jax.device_get(rj.fly_batch(sc.params(), leaves, sc.solver))
        return spec["n"], {"n_steps": np.asarray(out.n_steps), "status": np.asarray(out.status)}

    runs = _fps_runs(rj, [("batch", go)], spec["reps"])
    return {"steps_per_minute": per_min, "payload_steps": int(pay.n_steps),
            "miss_m": miss, "runs": runs}


def worker(spec_path):
    spec = json.loads(Path(spec_path).read_text())
    if spec.get("pin"):  # one core for the whole process, before JAX starts its threads
        os.sched_setaffinity(0, {max(os.sched_getaffinity(0))})
    from rocketjax.solver.cpu import configure_cpu

    configure_cpu(devices=1 if spec.get("pin") else None)
    import jax
    import numpy as np

    import rocketjax as rj
    from rocketjax.analysis.runner import RunStats, run_samples

    out = {"rocketjax": str(Path(rj.__file__).parent), "n_devices": len(jax.devices())}

    def footprint(sc, n, check=None):
        kw = {} if check is None else {"check": check}  # an earlier commit has no check

        def fn():
            chunks = list(run_samples(sc, n, 0, stats=RunStats(), progress=False, **kw))
            keys = ("n_steps", "status")
            return n, {k: np.concatenate([c.outputs[k] for c in chunks]) for k in keys}
        return fn

    job = spec["job"]
    if job == "commit":  # the default footprint and the nominal's accuracy
        sc = rj.default_scenario()
        s = jax.device_get(rj.fly_jit(rj.as_params(sc.params()), sc.solver))
        out["nominal_steps"] = int(s.n_steps)
        out["nominal_landing"] = [float(s.landing_lat_deg), float(s.landing_lon_deg)]
        out["runs"] = _fps_runs(rj, [("footprint", footprint(sc, spec["n"], spec.get("check")))],
                                1)
    elif job == "small":
        sc = rj.default_scenario()
        out["runs"] = _fps_runs(rj, [(str(n), footprint(sc, n)) for n in spec["sizes"]],
                                spec["reps"])
    elif job == "jacobian":
        from rocketjax.analysis.runner import run_batches
        from rocketjax.analysis.sensitivity import batch_jacobian

        sc = rj.default_scenario()
        base, cfg, n = sc.params(), sc.solver, spec["n"]
        rng = np.random.default_rng(1)
        cols = {"azimuth_deg": float(base.azimuth_deg) + 0.05 * rng.standard_normal(n),
                "elevation_deg": float(base.elevation_deg) + 0.01 * rng.standard_normal(n)}

        def fwd():
            chunks = list(run_batches(base, tuple(cols), lambda s, c: {
                k: v[s:s + c] for k, v in cols.items()}, n, n, cfg, progress=False))
            return n, {k: np.concatenate([c.outputs[k] for c in chunks])
                       for k in ("n_steps", "status")}

        def jac():
            j = batch_jacobian(base, cols, cfg=cfg)
            return n, {"n_steps": np.zeros(n), "status": np.isfinite(j[:, 0, 0]).astype(int)}

        out["runs"] = _fps_runs(rj, [("forward", fwd), ("batch_jacobian", jac)], spec["reps"])
    elif job == "bodies":
        out["runs"] = _bodies_runs(rj, spec)
    elif job == "canopy":
        out.update(_canopy_run(rj, spec))
    elif job in ("physics", "staged"):
        tasks, scenarios = [], {}
        for name, d in (variants() if job == "physics" else staged_variants()).items():
            sc = rj.load_scenario(str(d)) if isinstance(d, Path) else rj.scenario_from_dict(d)
            scenarios[name] = sc
            # the kernel's own cost: the staged rows fly unchecked (an earlier commit's
            # physics rows had no check to turn off)
            tasks.append((name, footprint(sc, spec["n"], "off" if job == "staged" else None)))
            if job == "staged":  # the payload's kernel alone: fly_batch, no spent stage flown
                tasks.append(("kernel: " + name, _kernel_only(rj, sc, spec["n"])))
        out["runs"] = _fps_runs(rj, tasks, spec["reps"])
        if job == "staged":  # the runner's rows: every body's steps, the spent stages' too
            for name, sc in scenarios.items():
                out["runs"][name]["mean_steps_every_body"] = _every_body_steps(rj, sc,
                                                                               spec["n"])
    Path(spec["out"]).write_text(json.dumps(out, indent=2) + "\n")


def run_worker(spec, tmp, pythonpath=None, n_devices=None):
    sys.path.insert(0, str(HERE))
    from benchmark import n_cores, worker_env

    path = Path(tmp) / f"{spec['job']}_{spec.get('side', '')}_{time.time_ns()}.json"
    spec = dict(spec, out=str(path.with_suffix(".out.json")))
    path.write_text(json.dumps(spec))
    env = worker_env(n_devices or n_cores())
    env["PYTHONPATH"] = str(pythonpath or ROOT)
    env["ROCKETJAX_CACHE"] = "0"  # every worker compiles: no cache shared between the trees
    p = subprocess.run([sys.executable, str(Path(__file__).resolve()), "--worker", str(path)],
                       env=env, cwd=tmp)
    if p.returncode != 0:
        raise RuntimeError(f"worker {spec['job']} exited with {p.returncode}")
    return json.loads(Path(spec["out"]).read_text())


def export_commit(commit, dest):
    """The tree of ``commit`` of this repository, exported into ``dest`` (git archive)."""
    arch = subprocess.run(["git", "-C", str(ROOT), "archive", commit], check=True,
                          capture_output=True).stdout
    subprocess.run(["tar", "-x", "-C", str(dest)], input=arch, check=True)
    rev = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--short", commit], check=True,
                         capture_output=True, text=True).stdout.strip()
    return rev


def miss_m(a, b):
    """Great-circle distance [m] between (lat, lon) pairs in degrees, on the seed's sphere."""
    import math

    la1, lo1, la2, lo2 = (math.radians(x) for x in (*a, *b))
    h = (math.sin(0.5 * (la2 - la1)) ** 2
         + math.cos(la1) * math.cos(la2) * math.sin(0.5 * (lo2 - lo1)) ** 2)
    return 2 * 6378136.6 * math.asin(math.sqrt(h))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--commit", default="c30f753", help="the earlier commit to compare against")
    ap.add_argument("--reps", type=int, default=3, help="repetitions of each timing (best kept)")
    ap.add_argument("--quick", action="store_true", help="N = 2,000 instead of 10,000; 2 reps")
    ap.add_argument("--physics-only", action="store_true",
                    help="only the physics rows (both cores, then one pinned core)")
    ap.add_argument("--staged-only", action="store_true",
                    help="only the staged-vehicle rows (one pinned core, CPU time per step)")
    ap.add_argument("--bodies-only", action="store_true",
                    help="only what the bodies and the canopy steps cost (one pinned core)")
    ap.add_argument("--check-only", action="store_true",
                    help="only the default footprint under each --check mode against --commit")
    ap.add_argument("--out", default=str(HERE / "out" / "speed"), help="output folder")
    ap.add_argument("--worker", default=None, help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.worker:
        worker(args.worker)
        return 0
    sys.path.insert(0, str(ROOT))
    from rocketjax.reference.flight import reference_flight
    from rocketjax.scenario.loader import default_scenario

    reps = 2 if args.quick else args.reps
    n = 2000 if args.quick else 10_000
    ref = reference_flight(default_scenario().params(), rtol=1e-13)
    ref_ll = (ref["landing_lat_deg"], ref["landing_lon_deg"])
    res = {"n": n, "reps": reps, "commit": args.commit, "loadavg_start": os.getloadavg()}
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="rj_speed_") as tmp:
        if args.bodies_only:
            res["bodies_pinned"] = run_worker({"job": "bodies", "n": 1024, "pin": True,
                                               "reps": max(reps, 3)}, tmp, n_devices=1)
            res["canopy"] = {
                side: run_worker({"job": "canopy", "n": 512, "pin": True, "reps": max(reps, 2),
                                  "boost": side == "settled-canopy rule"}, tmp, n_devices=1)
                for side in ("settled-canopy rule", "accuracy cap alone")}
            _write_report(res, "\n".join(_render_bodies(res)) + "\n", args.out, "speed_bodies")
            return 0
        if args.check_only:
            _checks_against_commit(res, args, n, reps, tmp)
            _write_report(res, "\n".join(_render_checks(res)) + "\n", args.out, "speed_checks")
            return 0
        if args.staged_only:
            res["staged_pinned"] = run_worker({"job": "staged", "n": PINNED_N, "pin": True,
                                               "reps": max(reps, PINNED_REPS)}, tmp, n_devices=1)
            md = "\n".join(_render_staged(res)) + "\n"
            print(md)
            return 0
        if not args.physics_only:
            _against_commit(res, args, n, reps, tmp, ref_ll)
        print("[speed] physics", file=sys.stderr, flush=True)
        res["physics"] = run_worker({"job": "physics", "n": n, "reps": reps}, tmp)
        print("[speed] physics, one pinned core", file=sys.stderr, flush=True)
        res["physics_pinned"] = physics_pinned(tmp, reps=max(reps, PINNED_REPS))
    res["loadavg_end"] = os.getloadavg()
    res["total_s"] = time.perf_counter() - t0
    _write_report(res, render(res), args.out, "speed")
    return 0


def _against_commit(res, args, n, reps, tmp, ref_ll):
    """The default footprint against ``--commit``, small runs and batch_jacobian (into res)."""
    old = Path(tmp) / "old"
    old.mkdir()
    res["commit_rev"] = export_commit(args.commit, old)
    rows = {"now": [], "then": []}
    for _ in range(reps):  # interleaved processes: now, then, now, then, ...
        for side, pp in (("now", ROOT), ("then", old)):
            print(f"[speed] default footprint, {side}", file=sys.stderr, flush=True)
            rows[side].append(run_worker({"job": "commit", "n": n, "side": side}, tmp, pp))
    res["commit"] = {}
    for side, rs in rows.items():
        best = max(rs, key=lambda r: r["runs"]["footprint"]["flights_per_s"])
        best["all_flights_per_s"] = [r["runs"]["footprint"]["flights_per_s"] for r in rs]
        best["nominal_landing_error_m"] = miss_m(best["nominal_landing"], ref_ll)
        res["commit"][side] = best
    # The machine's speed drifts between processes: the ratio of each interleaved pair (the
    # two processes started one after the other) is steadier than the ratio of the bests.
    pairs = [a["runs"]["footprint"]["flights_per_s"] / b["runs"]["footprint"]["flights_per_s"]
             for a, b in zip(rows["now"], rows["then"])]
    res["commit"]["pair_ratios"] = pairs
    print("[speed] small runs", file=sys.stderr, flush=True)
    res["small"] = run_worker({"job": "small", "sizes": [1000, 100_000], "reps": reps}, tmp)
    print("[speed] batch_jacobian", file=sys.stderr, flush=True)
    res["jacobian"] = run_worker({"job": "jacobian", "n": n, "reps": reps}, tmp)


def _write_report(res, md, out, name):
    """The raw figures as ``name``.json and the markdown report as ``name``.md under ``out``,
    and the report on stdout."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    (out / f"{name}.json").write_text(json.dumps(res, indent=2) + "\n")
    (out / f"{name}.md").write_text(md)
    print(md)


CHECK_SIDES = ("estimate", "indicator", "off")


def _checks_against_commit(res, args, n, reps, tmp):
    """The default footprint under each ``--check`` mode and at ``--commit`` (which has no
    check), interleaved (into res["checks"]: side -> the flights/s of each process)."""
    old = Path(tmp) / "old"
    old.mkdir()
    res["commit_rev"] = export_commit(args.commit, old)
    rows = {s: [] for s in CHECK_SIDES + ("then",)}
    for _ in range(reps):
        for side in rows:
            print(f"[speed] default footprint, {side}", file=sys.stderr, flush=True)
            spec = {"job": "commit", "n": n, "side": side}
            if side != "then":
                spec["check"] = side
            r = run_worker(spec, tmp, old if side == "then" else ROOT)
            rows[side].append(r["runs"]["footprint"])
    res["checks"] = rows


def _render_checks(res):
    rows = res["checks"]
    then = rows["then"]
    lines = [f"# The default footprint under each check against commit {res['commit_rev']} "
             f"({res['n']:,} samples, best of {res['reps']} interleaved processes)", "",
             "| tree | check | flights/s (each process) | best | mean steps | ratio to the commit "
             "(interleaved pairs) |", "|---|---|---|---:|---:|---|"]
    for side, rs in rows.items():
        fps = [r["flights_per_s"] for r in rs]
        pairs = [a / b["flights_per_s"] for a, b in zip(fps, then)]
        tree, mode = (f"commit {res['commit_rev']}", "(none)") if side == "then" else (
            "this checkout", side)
        lines.append(f"| {tree} | {mode} | {', '.join(f'{x:,.0f}' for x in fps)} | "
                     f"{max(fps):,.0f} | {rs[0]['mean_steps']:.1f} | "
                     f"{', '.join(f'{x:.2f}' for x in pairs)} |")
    return lines


def render(res):
    nd = res["physics"].get("n_devices")
    lines = [f"# Speed, side by side ({res['n']:,} flights unless said; {nd} host devices; best of "
             f"{res['reps']}; load average {res['loadavg_start'][0]:.2f} at the start, "
             f"{res['loadavg_end'][0]:.2f} at the end)", ""]
    if "commit" in res and isinstance(res["commit"], dict):
        lines += _render_commit(res)
    lines += _render_physics(res, nd)
    return "\n".join(lines) + "\n"


def _render_commit(res):
    c = res["commit"]
    now, then = c["now"]["runs"]["footprint"], c["then"]["runs"]["footprint"]
    lines = ["## The default footprint against an earlier commit", "",
             "| tree | flights/s (each process) | best | mean steps | ns per flight-step | "
             "nominal steps | nominal landing error [m] |", "|---|---|---:|---:|---:|---:|---:|"]
    for side, label in (("now", "this checkout"), ("then", f"commit {res['commit_rev']}")):
        r = c[side]
        f = r["runs"]["footprint"]
        lines.append(f"| {label} | {', '.join(f'{x:,.0f}' for x in r['all_flights_per_s'])} | "
                     f"{f['flights_per_s']:,.0f} | {f['mean_steps']:.1f} | {f['ns_per_step']:.1f} "
                     f"| {r['nominal_steps']} | {r['nominal_landing_error_m']:.2f} |")
    pairs = sorted(c["pair_ratios"])
    median = (pairs[len(pairs) // 2] if len(pairs) % 2
              else 0.5 * (pairs[len(pairs) // 2 - 1] + pairs[len(pairs) // 2]))
    lines += ["", f"Ratio (flights/s, this checkout / {res['commit_rev']}): best over best "
              f"{now['flights_per_s'] / then['flights_per_s']:.2f}x; interleaved pairs "
              f"{', '.join(f'{x:.2f}' for x in c['pair_ratios'])} (median {median:.2f}x)", ""]
    s = res["small"]["runs"]
    small, big = s["1000"], s["100000"]
    lines += ["## Small runs", "",
              "| N | flights/s | mean steps |", "|---:|---:|---:|",
              f"| 1,000 | {small['flights_per_s']:,.0f} | {small['mean_steps']:.1f} |",
              f"| 100,000 | {big['flights_per_s']:,.0f} | {big['mean_steps']:.1f} |", "",
              f"Per-flight rate of 1,000 over 100,000: "
              f"{small['flights_per_s'] / big['flights_per_s']:.2f}", ""]
    j = res["jacobian"]["runs"]
    lines += ["## batch_jacobian", "",
              f"Landing (lat, lon) w.r.t. (azimuth, elevation) of {res['n']:,} flights: "
              f"{j['batch_jacobian']['wall_s']:.3f} s against {j['forward']['wall_s']:.3f} s for "
              f"the forward runner: {j['batch_jacobian']['wall_s'] / j['forward']['wall_s']:.2f}x",
              ""]
    return lines


def physics_table(runs):
    """Markdown rows of a physics worker's ``runs``: each variant against the same vehicle in the
    seed's model (the seed's flight, or the sounding rocket)."""
    lines = ["| scenario | flights/s | mean steps | ns per flight-step | cost per flight | "
             "cost per step |", "|---|---:|---:|---:|---:|---:|"]
    for name, r in runs.items():
        ref = runs["seed"] if name.startswith("seed") else runs["sounding rocket"]
        lines.append(f"| {name} | {r['flights_per_s']:,.0f} | {r['mean_steps']:.1f} | "
                     f"{r['ns_per_step']:.1f} | "
                     f"{ref['flights_per_s'] / r['flights_per_s']:.2f}x | "
                     f"{r['ns_per_step'] / ref['ns_per_step']:.2f}x |")
    return lines


def _render_staged(res):
    runs = res["staged_pinned"]["runs"]
    ref = runs["sounding rocket"]
    lines = [f"## Staged vehicles (one pinned core, {PINNED_N:,} flights, best of "
             f"{max(res['reps'], PINNED_REPS)}; per step against the sounding rocket's [vehicle])",
             "", "| scenario | mean steps | CPU us per flight | CPU ns per flight-step | "
             "wall ns per flight-step | cost per step (CPU) | mean steps, every body | "
             "CPU ns per step, every body | cost per step, every body |",
             "|---|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for name, r in runs.items():
        base = runs.get("kernel: sounding rocket", ref) if name.startswith("kernel: ") else ref
        row = (f"| {name} | {r['mean_steps']:.1f} | "
               f"{1e-3 * r['cpu_ns_per_step'] * r['mean_steps']:.1f} | "
               f"{r['cpu_ns_per_step']:.1f} | {r['ns_per_step']:.1f} | "
               f"{r['cpu_ns_per_step'] / base['cpu_ns_per_step']:.2f}x |")
        every = r.get("mean_steps_every_body")
        if every:
            ns = r["cpu_ns_per_step"] * r["mean_steps"] / every
            ns_ref = ref["cpu_ns_per_step"] * ref["mean_steps"] / ref["mean_steps_every_body"]
            row += f" {every:.1f} | {ns:.1f} | {ns / ns_ref:.2f}x |"
        else:
            row += " | | |"
        lines.append(row)
    lines += ["", "Every staged row flies with `check=\"off\"` (the kernel alone; a batch's "
              "default check flies it again at half the steps). The footprint runner's rows "
              "fly every spent stage too: their \"per step\" columns count the payload's steps "
              "alone, the \"every body\" columns every body's (the spent stages' steps from "
              "one `fly_batch` of the same batch); the `kernel:` rows are `fly_batch` of the "
              "same batch with the payload alone, against the sounding rocket's `kernel:` row."]
    return lines


def _render_bodies(res):
    runs = res["bodies_pinned"]["runs"]
    alone, every = runs["payload only"], runs["every body"]
    steps = every["body_mean_steps"]
    lines = ["## Bodies (one pinned core; the two-stage dart, 1,024 flights)", "",
             "| batch | flights/s | CPU s | mean steps (payload) | spent stages' mean steps |",
             "|---|---:|---:|---:|---|"]
    for name, r in runs.items():
        extra = (", ".join(f"{k} {v:.1f}" for k, v in steps.items()) if name == "every body"
                 else "")
        lines.append(f"| {name} | {r['flights_per_s']:.0f} | {min(r['cpu_times_s']):.3f} | "
                     f"{r['mean_steps']:.1f} | {extra} |")
    cost = min(every["cpu_times_s"]) / min(alone["cpu_times_s"]) - 1.0
    share = sum(steps.values()) / alone["mean_steps"]
    lines += ["", f"The spent stages cost {100 * cost:.0f} % more CPU time; their steps are "
              f"{100 * share:.0f} % of the payload's.", "",
              "## Under a canopy (one pinned core; recovery_rocket.toml, 512 flights)", "",
              "| step rule | drogue steps/min | main steps/min | payload steps | flights/s | "
              "landing vs reference (payload, booster) |", "|---|---:|---:|---:|---:|---|"]
    for side, r in res["canopy"].items():
        spm = r["steps_per_minute"]
        miss = ", ".join(f"{v:.3f} m" for v in r["miss_m"].values())
        lines.append(f"| {side} | {spm.get('drogue', float('nan')):.0f} | "
                     f"{spm.get('main', float('nan')):.0f} | {r['payload_steps']} | "
                     f"{r['runs']['batch']['flights_per_s']:.0f} | {miss} |")
    return lines


def physics_pinned(tmp, n=None, reps=None):
    """The physics rows on one pinned core (one XLA device): a worker's result."""
    return run_worker({"job": "physics", "n": n or PINNED_N, "pin": True,
                       "reps": reps or PINNED_REPS}, tmp, n_devices=1)


def _render_physics(res, nd):
    lines = []
    for key, title in (("physics", f"the footprint runner, {nd} host devices"),
                       ("physics_pinned", f"the footprint runner on one pinned core, "
                                          f"{PINNED_N:,} flights, best of "
                                          f"{max(res['reps'], PINNED_REPS)}")):
        if key in res:
            lines += [f"## The physics beyond the seed ({title})", ""]
            lines += physics_table(res[key]["runs"]) + [""]
    return lines + [f"Total {res['total_s']:.0f} s."]


if __name__ == "__main__":
    sys.exit(main())
