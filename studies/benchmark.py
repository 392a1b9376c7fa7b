"""Side-by-side benchmark of rocketjax on the seed case (issue 5).

    python3 studies/benchmark.py [--quick] [--out studies/out/benchmark] [--results PATH]

One run, the same flights for every method: the default scenario with the elevation dispersed as
60 deg + 0.001 deg * N(0, 1) (fixed seed), so the flights differ but all land, at the default
``SolverConfig``. Measured:

* rocketjax in two configurations, each in fresh worker processes (the XLA device count is fixed
  when JAX starts): one CPU device (``XLA_FLAGS`` without a device count), and one host device per
  core (``--xla_force_host_platform_device_count=<cores>``, what ``rocketjax footprint`` sets up).
  In each, at 1,000, 10,000 and 100,000 flights: ``fly_batch`` (one vmap call; it runs on one
  device, it does not shard) and the footprint runner ``rocketjax.runner.run_batches`` (default
  chunk, every chunk sharded over all devices): flights per second, nanoseconds per right-hand-side
  evaluation (wall / (4 * sum of RK4 steps), so with several devices it is wall clock, not per
  core), compile time, nominal landing error against ``reference_flight`` at rtol 1e-13;
* every rocketjax worker calls ``rocketjax.configure_cpu()`` first, as the command line does
  (one device per core where asked, 512-bit XLA vectors on AVX-512);
* the kernel's speed per core: one device, the worker pinned to one CPU (``sched_setaffinity``;
  unpinned, XLA spreads independent parts of one device's step over both cores at a loss), the
  runner and batch_jacobian at 10,000, and the same with XLA's default 256-bit vectors;
* compilation and JAX's persistent compilation cache: both worker processes of a configuration
  share a fresh ``jax_compilation_cache_dir``; the first process's first runner call (10,000
  flights) compiles cold, and a second process times the same first call (a cache hit loads the
  executable instead of compiling it);
* the SciPy path users have today, ``reference_flight`` (DOP853 ``solve_ivp`` restarted at every
  discontinuity) in a Python loop, at the loosest rtol of 1e-9 ... 1e-11 whose nominal landing
  error is within 2 m of the rtol 1e-13 reference; also its integration alone (no extrema
  refinement);
* the same RK4 scheme as rocketjax, vectorised over the batch in NumPy (``studies/numpy_rk4.py``;
  one core, no extrema tracking);
* gradient cost, in both configurations: ``rocketjax.sensitivity.batch_jacobian`` of the landing
  (lat, lon) with respect to (azimuth, elevation) (forward mode, tangent-major, 1,024-lane blocks
  sharded over the devices) as a ratio to the forward footprint runner of the same N in the same
  process; and on one device the naive ``jit(vmap(jacfwd(f)))`` in one call, with ``fly`` tracking
  the extrema (the default) and with ``fly(..., extrema=False)``, as ratios to the forward
  ``fly_batch`` (extrema on) of the same size;
* memory: peak resident set size against N for the footprint runner on all cores (fresh process
  per N, up to 1,000,000 when it is predicted to take under ~4 minutes);
* the physics beyond the seed: ``studies/speed.py``'s variants (the 1976 atmosphere with a
  cd(Mach) table, WGS84, a 50-level wind, all together) in the footprint runner, each against the
  same vehicle in the seed's model, in one worker pinned to one core (4,096 flights, best of 8;
  1,024 and 4 with ``--quick``);
* ratios of throughput.

Every timing is the best of several repetitions (3 by default; 1-2 with ``--quick``), the first
call (compilation) excluded. Writes ``benchmark.md`` and ``benchmark.json`` under ``--out``, and
(full runs; ``--results`` to choose) a copy of the markdown report, date and machine first, to
``studies/benchmark_results.md``.
"""

from __future__ import annotations

import argparse
import datetime
import functools
import hashlib
import json
import os
import platform
import re
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
for _p in (str(ROOT), str(HERE)):
    if _p not in sys.path:
        sys.path.insert(0, _p)

import jax  # noqa: E402  (the XLA device count is read when the backend starts, not here)
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402
import numpy_rk4  # noqa: E402

import rocketjax as rj  # noqa: E402
from rocketjax.analysis.runner import RunStats, default_chunk, run_batches  # noqa: E402
from rocketjax.reference.flight import _integrate, _SeedModel, reference_flight  # noqa: E402
from rocketjax.solver.cpu import DEVICE_FLAG, configure_cpu, cpu_cores, has_avx512  # noqa: E402

SEED = 20250105
ELEV_DEG, ELEV_SIGMA_DEG = 60.0, 0.001
HEADLINE_N = 10_000
RTOL_CANDIDATES = (1e-9, 3e-10, 1e-10, 3e-11, 1e-11)
LANDING_TOL_M = 2.0
MEMORY_BUDGET_S = 240.0  # run N = 1,000,000 only if it is predicted to take less than this
RESULTS_MD = HERE / "benchmark_results.md"


def n_cores() -> int:
    """CPU cores this process may run on (as ``rocketjax.cli`` counts them)."""
    return cpu_cores()


def worker_env(n_devices: int, base_env=None) -> dict:
    """The environment of a worker with ``n_devices`` XLA host devices: any device count in
    ``XLA_FLAGS`` is removed, then set when ``n_devices > 1`` (other flags are kept)."""
    env = dict(os.environ if base_env is None else base_env)
    flags = re.sub(DEVICE_FLAG + r"=\S*", "", env.get("XLA_FLAGS", "")).split()
    if n_devices > 1:
        flags.append(f"{DEVICE_FLAG}={int(n_devices)}")
    if flags:
        env["XLA_FLAGS"] = " ".join(flags)
    else:
        env.pop("XLA_FLAGS", None)
    env["ROCKETJAX_CPU_DEVICES"] = str(int(n_devices))
    return env


def run_chunked(base, elev, cfg, chunk=None, stats=None):
    """Fly ``elev`` through ``runner.run_batches`` (summary mode, ``chunk`` None: the runner's
    default chunk, sharded over ``jax.devices()``); every summary kept as NumPy. (outputs, how)."""
    n = len(elev)
    chunk = default_chunk(n) if chunk is None else chunk
    stats = RunStats() if stats is None else stats
    parts = [ch.outputs for ch in run_batches(
        base, ("elevation_deg",), lambda s, c: {"elevation_deg": elev[s:s + c]}, n, chunk,
        cfg, progress=False, stats=stats)]
    how = (f"run_batches, chunk {min(chunk, n):,} (default), batch {stats.batch:,} over "
           f"{stats.n_devices} device(s)")
    return {k: np.concatenate([np.asarray(p[k]) for p in parts]) for k in parts[0]}, how


def elevations(n):
    """The benchmark's batch: the first n of one fixed stream (so every N shares its prefix)."""
    return ELEV_DEG + ELEV_SIGMA_DEG * np.random.default_rng(SEED).standard_normal(n)


def best_of(fn, reps):
    """(best wall time [s], all times, last result) of ``reps`` calls of ``fn``."""
    times, out = [], None
    for _ in range(reps):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return min(times), times, out


def miss_m(lat0, lon0, lat1, lon1):
    return float(numpy_rk4.surface_distance_m(lat0, lon0, lat1, lon1))


def landing_digest(lat, lon):
    """A short hash of the landing latitudes and longitudes (bit-identical results compare
    equal)."""
    h = hashlib.sha256(np.ascontiguousarray(lat, np.float64).tobytes())
    h.update(np.ascontiguousarray(lon, np.float64).tobytes())
    return h.hexdigest()[:16]


def machine_info():
    cpu = "unknown"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    try:
        flags = next(line for line in Path("/proc/cpuinfo").read_text().splitlines()
                     if line.startswith("flags")).split()
        simd = [f for f in ("avx2", "avx512f", "fma") if f in flags]
    except (OSError, StopIteration):
        simd = []
    return {
        "date": datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
        "platform": platform.platform(),
        "python": platform.python_version(),
        "cpu": cpu,
        "cpu_flags": simd,
        "cores": n_cores(),
        "jax": jax.__version__,
        "jaxlib": getattr(jax.lib, "__version__", None) or jax.__version__,
        "numpy": np.__version__,
        "scipy": __import__("scipy").__version__,
        "platform_jax": jax.devices()[0].platform,
        "x64": bool(jax.config.jax_enable_x64),
        "xla_flags_env": os.environ.get("XLA_FLAGS"),
        "loadavg_start": list(os.getloadavg()),
    }


def say(msg, who=""):
    print(f"[{time.strftime('%H:%M:%S')}]{' ' + who if who else ''} {msg}", file=sys.stderr,
          flush=True)


# ------------------------------------------------------------------------------------------------
# rocketjax (worker processes)
# ------------------------------------------------------------------------------------------------

class CacheEvents:
    """Counts JAX's persistent-cache events (``jax.monitoring``) since the last ``reset``."""

    HIT, MISS = "/jax/compilation_cache/cache_hits", "/jax/compilation_cache/cache_misses"
    SAVED = "/jax/compilation_cache/compile_time_saved_sec"

    def __init__(self):
        self.reset()
        jax.monitoring.register_event_listener(self._event)
        jax.monitoring.register_event_duration_secs_listener(self._duration)

    def reset(self):
        self.hits, self.misses, self.saved_s = 0, 0, 0.0

    def _event(self, event, **_):
        if event == self.HIT:
            self.hits += 1
        elif event == self.MISS:
            self.misses += 1

    def _duration(self, event, secs, **_):
        if event == self.SAVED:
            self.saved_s += float(secs)

    def snapshot(self):
        return {"cache_hits": self.hits, "cache_misses": self.misses,
                "compile_time_saved_s": self.saved_s}


def enable_cache(cache_dir):
    """JAX's persistent compilation cache in ``cache_dir``, every executable stored (as the CLI)."""
    jax.config.update("jax_compilation_cache_dir", str(cache_dir))
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.0)
    jax.config.update("jax_persistent_cache_min_entry_size_bytes", 0)


def run_batch(base, elev, cfg):
    s = rj.fly_batch(base, {"elevation_deg": elev}, cfg)
    jax.block_until_ready(s)
    return s


def runner_first_call(base, cfg, n, events):
    """Time the first runner call of ``n`` flights in this process (compiles, or loads from the
    persistent cache)."""
    elev = elevations(n)
    stats = RunStats()
    events.reset()
    t0 = time.perf_counter()
    res, how = run_chunked(base, elev, cfg, None, stats)
    wall = time.perf_counter() - t0
    return {"n": n, "wall_s": wall, "compile_s": stats.compile_s, "loop_s": stats.loop_s,
            "batch": stats.batch, "n_devices": stats.n_devices, "how": how,
            "landing_digest": landing_digest(res["landing_lat_deg"], res["landing_lon_deg"]),
            **events.snapshot()}


def bench_runner(base, cfg, sizes, reps, first):
    """The footprint runner at each N (default chunk), after its first call; ``first``: the
    first-call record of ``HEADLINE_N`` (already compiled)."""
    out = {}
    for n in sizes:
        elev = elevations(n)
        stats = RunStats()
        if n == first["n"]:
            comp, first_wall = first["compile_s"], first["wall_s"]
        else:
            t0 = time.perf_counter()
            run_chunked(base, elev, cfg, None, stats)
            comp, first_wall = stats.compile_s, time.perf_counter() - t0
        best, times, (res, how) = best_of(lambda e=elev: run_chunked(base, e, cfg), reps)
        steps = int(np.sum(res["n_steps"]))
        out[n] = {"wall_s": best, "times_s": times, "flights_per_s": n / best,
                  "first_call_s": first_wall, "compile_s": comp,
                  "sum_steps": steps, "mean_steps": steps / n,
                  "max_steps": int(np.max(res["n_steps"])),
                  "ns_per_rhs": best / (4 * steps) * 1e9,
                  "all_landed": bool(np.all(res["status"] == 1)), "how": how,
                  "landing_digest": landing_digest(res["landing_lat_deg"], res["landing_lon_deg"])}
    return out


def bench_fly_batch(base, cfg, sizes, reps):
    out = {}
    for n in sizes:
        elev = elevations(n)
        t0 = time.perf_counter()
        run_batch(base, elev, cfg)
        first = time.perf_counter() - t0
        best, times, s = best_of(lambda e=elev: run_batch(base, e, cfg), reps)
        s = jax.device_get(s)
        steps = int(np.sum(s.n_steps))
        out[n] = {"wall_s": best, "times_s": times, "flights_per_s": n / best,
                  "first_call_s": first, "compile_s": first - best,
                  "sum_steps": steps, "mean_steps": steps / n, "max_steps": int(np.max(s.n_steps)),
                  "ns_per_rhs": best / (4 * steps) * 1e9,
                  "all_landed": bool(np.all(s.status == 1)),
                  "how": "one fly_batch call (one device)",
                  "landing_digest": landing_digest(s.landing_lat_deg, s.landing_lon_deg)}
    return out


def _jac_inputs(base, n):
    return {"azimuth_deg": np.full(n, float(base.azimuth_deg)), "elevation_deg": elevations(n)}


def bench_batch_jacobian(base, cfg, sizes, reps, runner):
    """``rocketjax.sensitivity.batch_jacobian`` of the landing (lat, lon) w.r.t. (azimuth,
    elevation) (1,024-lane blocks sharded over this process's devices, as the runner), with ratios
    to the forward footprint runner (extrema tracked) of the same N: timed interleaved with it
    (forward, Jacobian, forward, ...) so both see the same machine, and divided by the best
    forward time seen (these runs or ``runner[n]``, the runner's records). Returns (records,
    {n: Jacobians})."""
    from rocketjax.analysis.sensitivity import batch_jacobian
    from rocketjax.solver.dispatch import block_size

    out, arrays = {}, {}
    nd = len(jax.devices())
    for n in sizes:
        x = _jac_inputs(base, n)
        elev = elevations(n)
        t0 = time.perf_counter()
        batch_jacobian(base, x, cfg=cfg)
        first = time.perf_counter() - t0
        fwd_times, jac_times, j = [], [], None
        for _ in range(reps):
            t0 = time.perf_counter()
            run_chunked(base, elev, cfg)
            fwd_times.append(time.perf_counter() - t0)
            t0 = time.perf_counter()
            j = batch_jacobian(base, x, cfg=cfg)
            jac_times.append(time.perf_counter() - t0)
        # The forward cost: the best runner time seen at this N in this process (its throughput
        # record and the runs interleaved here), so the ratio is never flattered by a slow forward.
        best, fwd = min(jac_times), min(fwd_times + [runner[n]["wall_s"]])
        out[n] = {"wall_s": best, "times_s": jac_times, "flights_per_s": n / best,
                  "first_call_s": first, "compile_s": max(first - best, 0.0),
                  "forward_wall_s": fwd, "forward_times_s": fwd_times,
                  "ratio_to_forward": best / fwd, "block": block_size(n, nd),
                  "n_devices": nd, "all_finite": bool(np.all(np.isfinite(j))),
                  "mean_jacobian": j.mean(axis=0).tolist()}
        arrays[n] = j
    return out, arrays


def bench_gradient(base, cfg, sizes, reps, forward, library=None):
    """``jit(vmap(jacfwd(f)))`` of the landing (lat, lon) w.r.t. (azimuth, elevation), with ``fly``
    tracking the extrema and with ``extrema=False``; ratios to ``forward[n]['wall_s']`` (the
    ``fly_batch`` of the same N in this process). ``library``: {n: batch_jacobian arrays} to
    compare with."""
    def make(extrema):
        def f(x):
            p = rj.as_params(base)._replace(azimuth_deg=x[0], elevation_deg=x[1])
            s = rj.fly(p, cfg, extrema=extrema)
            return jnp.stack([s.landing_lat_deg, s.landing_lon_deg])
        return jax.jit(jax.vmap(jax.jacfwd(f)))

    def timed(fn, x, fwd):
        t0 = time.perf_counter()
        compiled = fn.lower(x).compile()
        comp = time.perf_counter() - t0
        best, times, j = best_of(lambda: jax.block_until_ready(compiled(x)), reps)
        return {"wall_s": best, "times_s": times, "compile_s": comp,
                "ratio_to_forward": best / fwd}, np.asarray(j)

    out = {}
    for n in sizes:
        xi = _jac_inputs(base, n)
        x = jnp.stack([jnp.asarray(xi["azimuth_deg"]), jnp.asarray(xi["elevation_deg"])], -1)
        fwd = forward[n]["wall_s"]
        with_ext, j1 = timed(make(True), x, fwd)
        no_ext, j2 = timed(make(False), x, fwd)
        out[n] = {"forward_wall_s": fwd, "extrema": with_ext, "no_extrema": no_ext,
                  "max_abs_diff": float(np.max(np.abs(j2 - j1))),
                  # rows (lat, lon), columns (azimuth, elevation), deg/deg, batch mean
                  "mean_jacobian": j1.mean(axis=0).tolist()}
        if library and n in library:
            out[n]["max_abs_diff_batch_jacobian"] = float(np.max(np.abs(library[n] - j1)))
    return out


def rj_worker(spec_path):
    """One rocketjax worker process (its device count comes from its environment)."""
    spec = json.loads(Path(spec_path).read_text())
    who = f"[{spec['label']} {spec['role']}]"
    if spec.get("pin_cpu") is not None:  # before the backend starts its threads
        os.sched_setaffinity(0, {int(spec["pin_cpu"])})
    enable_cache(spec["cache_dir"])
    events = CacheEvents()
    cfg = rj.SolverConfig()
    base = rj.default_scenario().params()
    devs = jax.devices()
    out = {"role": spec["role"], "n_devices": len(devs), "devices": [str(d) for d in devs],
           "xla_flags": os.environ.get("XLA_FLAGS")}
    say(f"{len(devs)} device(s); first runner call, {spec['headline_n']:,} flights", who)
    out["first_call"] = runner_first_call(base, cfg, spec["headline_n"], events)
    if spec["role"] in ("bench", "pinned"):
        s = jax.device_get(rj.fly_jit(rj.as_params(base), cfg))
        out["nominal_landing_error_m"] = miss_m(spec["ref_lat"], spec["ref_lon"],
                                                s.landing_lat_deg, s.landing_lon_deg)
        out["nominal_n_steps"] = int(s.n_steps)
    if spec["role"] == "pinned":
        out["cpus"] = sorted(os.sched_getaffinity(0))
        say(f"footprint runner at {spec['runner_sizes']}, pinned to CPU {out['cpus']}", who)
        out["runner"] = bench_runner(base, cfg, spec["runner_sizes"], spec["reps"],
                                     out["first_call"])
        say(f"batch_jacobian at {spec['jac_sizes']}", who)
        out["batch_jacobian"], _ = bench_batch_jacobian(base, cfg, spec["jac_sizes"],
                                                        spec["grad_reps"], out["runner"])
    if spec["role"] == "bench":
        reps = spec["reps"]
        say(f"footprint runner at {spec['runner_sizes']}", who)
        out["runner"] = bench_runner(base, cfg, spec["runner_sizes"], reps, out["first_call"])
        say(f"fly_batch at {spec['fly_sizes']}", who)
        out["fly_batch"] = bench_fly_batch(base, cfg, spec["fly_sizes"], reps)
        say(f"batch_jacobian at {spec['jac_sizes']}", who)
        out["batch_jacobian"], jacs = bench_batch_jacobian(base, cfg, spec["jac_sizes"],
                                                           spec["grad_reps"], out["runner"])
        if spec["grad_sizes"]:
            say(f"vmap(jacfwd) at {spec['grad_sizes']}", who)
            out["gradient"] = bench_gradient(base, cfg, spec["grad_sizes"], spec["grad_reps"],
                                             out["fly_batch"], jacs)
    Path(spec["out"]).write_text(json.dumps(out, indent=2, default=str) + "\n")


def run_worker(label, n_devices, spec, tmp):
    """Run one worker process with ``n_devices`` host devices; its JSON result (plus
    ``process_wall_s``, start to exit)."""
    path = Path(tmp) / f"{label}_{spec['role']}.json"
    spec = dict(spec, label=label, out=str(path.with_suffix(".out.json")))
    path.write_text(json.dumps(spec))
    cmd = [sys.executable, str(Path(__file__).resolve()), "--rj-worker", str(path)]
    env = worker_env(n_devices)
    if spec.get("vector_width"):
        env["ROCKETJAX_VECTOR_WIDTH"] = str(spec["vector_width"])
    t0 = time.perf_counter()
    p = subprocess.run(cmd, env=env, cwd=ROOT)
    wall = time.perf_counter() - t0
    if p.returncode != 0:
        raise RuntimeError(f"worker {label} {spec['role']} exited with {p.returncode}")
    res = json.loads(Path(spec["out"]).read_text())
    for part in ("runner", "fly_batch", "gradient", "batch_jacobian"):  # JSON: sizes str
        if part in res:
            res[part] = {int(k): v for k, v in res[part].items()}
    res["process_wall_s"] = wall
    return res


def dir_mib(path):
    return sum(f.stat().st_size for f in Path(path).rglob("*") if f.is_file()) / 2**20


def bench_rocketjax(ref, quick, reps):
    """Both configurations, each: a benchmark process then a second process on the same
    persistent cache directory."""
    configs = {"single": 1, "all": n_cores()}
    if quick:
        fly_sizes, runner_sizes, grad_sizes = [1000], [1000, HEADLINE_N], [1000]
        jac_sizes = [1000, HEADLINE_N]
    else:
        fly_sizes = runner_sizes = [1000, 10_000, 100_000]
        grad_sizes = jac_sizes = [1000, 10_000]
    out = {"configs": {}}
    with tempfile.TemporaryDirectory(prefix="rj_bench_") as tmp:
        for label, nd in configs.items():
            cache = Path(tmp) / f"cache_{label}"
            cache.mkdir()
            spec = {"role": "bench", "cache_dir": str(cache), "headline_n": HEADLINE_N,
                    "reps": reps, "grad_reps": 1 if quick else reps,
                    "ref_lat": ref["landing_lat_deg"], "ref_lon": ref["landing_lon_deg"],
                    "fly_sizes": fly_sizes, "runner_sizes": runner_sizes, "jac_sizes": jac_sizes,
                    "grad_sizes": grad_sizes if label == "single" else []}
            say(f"rocketjax, {nd} CPU device(s): benchmark process")
            r = run_worker(label, nd, spec, tmp)
            r["cache_dir_mib"] = dir_mib(cache)
            say(f"rocketjax, {nd} CPU device(s): second process, same compilation cache")
            r["second_process"] = run_worker(label, nd, dict(spec, role="cache"), tmp)
            r["requested_devices"] = nd
            out["configs"][label] = r
        if n_cores() > 1 and hasattr(os, "sched_setaffinity"):
            # The kernel's speed per core: one device, the process pinned to one CPU (unpinned,
            # XLA runs independent parts of one device's step on the other core too, which
            # costs more than it gains here).
            cache = Path(tmp) / "cache_core"
            cache.mkdir()
            spec = {"role": "pinned", "cache_dir": str(cache), "headline_n": HEADLINE_N,
                    "reps": reps, "grad_reps": 1 if quick else reps,
                    "pin_cpu": min(os.sched_getaffinity(0)), "runner_sizes": [HEADLINE_N],
                    "ref_lat": ref["landing_lat_deg"], "ref_lon": ref["landing_lon_deg"],
                    "jac_sizes": [HEADLINE_N]}
            say("rocketjax, 1 CPU device pinned to one core")
            out["pinned"] = run_worker("core", 1, spec, tmp)
            if has_avx512():  # the same with XLA's default 256-bit vectors, side by side
                cache = Path(tmp) / "cache_core256"
                cache.mkdir()
                say("rocketjax, 1 CPU device pinned to one core, 256-bit vectors")
                out["pinned_256"] = run_worker("core256", 1, dict(
                    spec, cache_dir=str(cache), vector_width=256), tmp)
    return out


# ------------------------------------------------------------------------------------------------
# SciPy and NumPy (this process)
# ------------------------------------------------------------------------------------------------

def bench_scipy(base, ref, n_flights, reps):
    errors, chosen = {}, None
    for rtol in RTOL_CANDIDATES:
        r = reference_flight(base, rtol=rtol)
        err = miss_m(ref["landing_lat_deg"], ref["landing_lon_deg"], r["landing_lat_deg"],
                     r["landing_lon_deg"])
        errors[rtol] = {"landing_error_m": err, "n_rhs_evals": int(r["n_rhs_evals"])}
        if err <= LANDING_TOL_M:
            chosen = rtol
            break
    if chosen is None:
        chosen = RTOL_CANDIDATES[-1]
    params = [base._replace(elevation_deg=float(e)) for e in elevations(n_flights)]

    def loop_full():
        return [reference_flight(p, rtol=chosen) for p in params]

    def loop_integrate():
        return [_integrate(_SeedModel(p), p, chosen, 7200.0) for p in params]

    best, times, res = best_of(loop_full, reps)
    best_i, times_i, _ = best_of(loop_integrate, reps)
    return {"rtol": chosen, "rtol_search": {str(k): v for k, v in errors.items()},
            "nominal_landing_error_m": errors[chosen]["landing_error_m"],
            "n_flights": n_flights, "wall_s": best, "times_s": times,
            "flights_per_s": n_flights / best,
            "all_landed": all(r["status"] == "landed" for r in res),
            "integrate_only": {"wall_s": best_i, "times_s": times_i,
                               "flights_per_s": n_flights / best_i}}


def bench_numpy(base, cfg, ref, sizes, reps):
    r = numpy_rk4.fly_numpy(base, cfg, n=1)
    s = jax.device_get(rj.fly_jit(rj.as_params(base), cfg))
    out = {"nominal_landing_error_m": miss_m(ref["landing_lat_deg"], ref["landing_lon_deg"],
                                             r.landing_lat_deg[0], r.landing_lon_deg[0]),
           "nominal_vs_rocketjax_m": miss_m(s.landing_lat_deg, s.landing_lon_deg,
                                            r.landing_lat_deg[0], r.landing_lon_deg[0]),
           "sizes": {}}
    for n in sizes:
        p = base._replace(elevation_deg=elevations(n))
        best, times, r = best_of(lambda p=p, n=n: numpy_rk4.fly_numpy(p, cfg, n=n), reps)
        steps = int(np.sum(r.n_steps))
        out["sizes"][n] = {"wall_s": best, "times_s": times, "flights_per_s": n / best,
                           "sum_steps": steps, "ns_per_rhs": best / (4 * steps) * 1e9,
                           "all_landed": bool(np.all(r.status == 1))}
    return out


# ------------------------------------------------------------------------------------------------
# Memory (fresh subprocess per N, footprint runner on all cores)
# ------------------------------------------------------------------------------------------------

def _rss_mib():
    """Peak resident set size of this process [MiB].

    ``VmHWM`` of /proc/self/status where there is one: ``getrusage(RUSAGE_SELF).ru_maxrss`` of a
    process started by fork+exec also counts the parent's pages before the exec (Linux keeps the
    larger of the two high-water marks), so from a big parent it reports the parent's size.
    """
    try:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("VmHWM:"):
                return int(line.split()[1]) / 1024.0
    except OSError:
        pass
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0  # Linux: KiB


def memory_worker(n):
    """Fly n flights through the footprint runner in this (fresh) process; print one JSON line."""
    base = rj.default_scenario().params()
    cfg = rj.SolverConfig()
    rss_import = _rss_mib()
    elev = elevations(n)
    stats = RunStats()
    t0 = time.perf_counter()
    res, how = run_chunked(base, elev, cfg, None, stats)
    wall = time.perf_counter() - t0
    kept = sum(np.asarray(x).nbytes for x in res.values())
    print(json.dumps({"n": n, "peak_rss_mib": _rss_mib(),
                      "ru_maxrss_mib": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
                      "rss_after_import_mib": rss_import, "wall_s": wall,
                      "compile_s": stats.compile_s, "n_devices": stats.n_devices,
                      "flights_per_s_incl_compile": n / wall,
                      "flights_per_s_excl_compile": n / stats.loop_s if stats.loop_s else None,
                      "all_landed": bool(np.all(res["status"] == 1)),
                      "results_mib": kept / 2**20, "how": how}))


def bench_memory(sizes, big_n, n_devices):
    """Peak RSS of a fresh worker process per N (``n_devices`` host devices); N = ``big_n`` too if
    the last run predicts it (linearly in N) to finish within ``MEMORY_BUDGET_S``."""
    out = {"runs": [], "budget_s": MEMORY_BUDGET_S, "n_devices": n_devices}

    def one(n):
        cmd = [sys.executable, str(Path(__file__).resolve()), "--memory-worker", str(n)]
        p = subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT,
                           env=worker_env(n_devices))
        if p.returncode != 0:
            out["runs"].append({"n": n, "error": " ".join(p.stderr.strip().splitlines()[-1:])})
        else:
            out["runs"].append(json.loads(p.stdout.strip().splitlines()[-1]))

    for n in sizes:
        say(f"memory: {n:,} flights, {n_devices} device(s)")
        one(n)
    ok = [r for r in out["runs"] if "peak_rss_mib" in r]
    if big_n and ok:
        out["predicted_big_s"] = ok[-1]["wall_s"] * big_n / ok[-1]["n"]
        if out["predicted_big_s"] < MEMORY_BUDGET_S:
            say(f"memory: {big_n:,} flights (predicted {out['predicted_big_s']:.0f} s)")
            one(big_n)
    ok = [r for r in out["runs"] if "peak_rss_mib" in r]
    if len(ok) >= 2:
        a, b = ok[-2], ok[-1]
        slope = (b["peak_rss_mib"] - a["peak_rss_mib"]) / (b["n"] - a["n"])
        out["slope_mib_per_flight"] = slope
        if big_n and all(r["n"] != big_n for r in ok):
            out["big_n"] = big_n
            out["extrapolated_big_peak_rss_mib"] = b["peak_rss_mib"] + slope * (big_n - b["n"])
    return out


# ------------------------------------------------------------------------------------------------
# Report
# ------------------------------------------------------------------------------------------------

@functools.cache
def _speed_study():
    """studies/speed.py as a module (its physics variants, worker and table), loaded once."""
    import importlib.util

    spec = importlib.util.spec_from_file_location("rj_speed_study", HERE / "speed.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def bench_physics(quick):
    """The footprint runner with the physics beyond the seed against the same vehicle in the
    seed's model, side by side in one worker pinned to one core (as ``studies/speed.py``)."""
    speed = _speed_study()
    n, reps = (1024, 4) if quick else (speed.PINNED_N, speed.PINNED_REPS)
    with tempfile.TemporaryDirectory(prefix="rj_bench_physics_") as tmp:
        out = speed.physics_pinned(tmp, n, reps)
    out.update(n=n, reps=reps)
    return out


def physics_rows(res):
    p = res.get("physics")
    if not p:
        return []
    return ["", f"## The physics beyond the seed (footprint runner, one pinned core, "
            f"{p['n']:,} flights with each scenario's dispersion, best of {p['reps']})", "",
            "Each variant against the same vehicle in the seed's model (the seed's flight, or a "
            "sounding rocket), timed in turn in one process; the goal is at most 1.3x per flight. "
            "The physics changes the trajectory, hence the step counts.", ""] + \
        _speed_study().physics_table(p["runs"])


def fmt(x, nd=0):
    if x is None:
        return "-"
    return f"{x:,.{nd}f}"


def dev_label(nd):
    return "1 CPU device" if nd == 1 else f"{nd} host devices (all cores)"


def headline(res):
    """The headline figures: 10,000 flights through the runner, all cores and one device."""
    out = {}
    for label, c in res["rocketjax"]["configs"].items():
        r = c["runner"].get(HEADLINE_N)
        if r is None:
            continue
        out[label] = {"n": HEADLINE_N, "n_devices": c["n_devices"], "wall_s": r["wall_s"],
                      "flights_per_s": r["flights_per_s"],
                      "first_call_s": c["first_call"]["wall_s"],
                      "compile_s": c["first_call"]["compile_s"],
                      "second_process_first_call_s": c["second_process"]["first_call"]["wall_s"],
                      "second_process_compile_s":
                          c["second_process"]["first_call"]["compile_s"],
                      "second_process_cache_hits":
                          c["second_process"]["first_call"]["cache_hits"],
                      "same_landings_both_processes":
                          c["first_call"]["landing_digest"]
                          == c["second_process"]["first_call"]["landing_digest"]}
    cf = res["rocketjax"]["configs"]
    d = [cf[k]["runner"][n]["landing_digest"] for k in ("single", "all") for n in
         cf[k]["runner"] if n == HEADLINE_N]
    out["same_landings_across_configs"] = len(d) == 2 and d[0] == d[1]
    return out


def compute_ratios(res):
    cf = res["rocketjax"]["configs"]
    one, allc = cf["single"], cf["all"]
    nd = allc["n_devices"]
    sp, npy = res["scipy"], res["numpy"]["sizes"]
    n = HEADLINE_N if HEADLINE_N in allc["runner"] else max(allc["runner"])
    r = {}
    ra, r1 = allc["runner"][n], one["runner"][n]
    r[f"rocketjax runner, {nd} devices ({n:,}) / SciPy reference_flight loop"] = (
        ra["flights_per_s"] / sp["flights_per_s"])
    r[f"rocketjax runner, {nd} devices ({n:,}) / SciPy integration-only loop"] = (
        ra["flights_per_s"] / sp["integrate_only"]["flights_per_s"])
    r[f"rocketjax runner, 1 device ({n:,}) / SciPy reference_flight loop"] = (
        r1["flights_per_s"] / sp["flights_per_s"])
    fb = one["fly_batch"]
    nf = n if n in fb else max(fb)
    r[f"rocketjax fly_batch, 1 device ({nf:,}) / SciPy reference_flight loop"] = (
        fb[nf]["flights_per_s"] / sp["flights_per_s"])
    for m in sorted(npy):
        if m in allc["runner"]:
            r[f"rocketjax runner, {nd} devices / NumPy RK4 at {m:,}"] = (
                allc["runner"][m]["flights_per_s"] / npy[m]["flights_per_s"])
        if m in fb:
            r[f"rocketjax fly_batch, 1 device / NumPy RK4 at {m:,}"] = (
                fb[m]["flights_per_s"] / npy[m]["flights_per_s"])
    for m in sorted(allc["runner"]):
        if m in one["runner"]:
            r[f"rocketjax runner, {nd} devices / 1 device at {m:,}"] = (
                allc["runner"][m]["flights_per_s"] / one["runner"][m]["flights_per_s"])
    pin = res["rocketjax"].get("pinned")
    p256 = res["rocketjax"].get("pinned_256")
    if pin and p256 and n in p256["runner"]:
        r[f"one pinned core, 512-bit / 256-bit XLA vectors, runner at {n:,}"] = (
            pin["runner"][n]["flights_per_s"] / p256["runner"][n]["flights_per_s"])
        if n in p256.get("batch_jacobian", {}):
            r[f"one pinned core, 256-bit / 512-bit XLA vectors, batch_jacobian time at {n:,}"] = (
                p256["batch_jacobian"][n]["wall_s"] / pin["batch_jacobian"][n]["wall_s"])
    if pin and n in pin["runner"]:
        key = f"rocketjax runner, 1 device pinned to one core ({n:,}) / SciPy reference_flight loop"
        r[key] = pin["runner"][n]["flights_per_s"] / sp["flights_per_s"]
        r[f"rocketjax runner, {nd} devices / 1 device pinned to one core at {n:,}"] = (
            allc["runner"][n]["flights_per_s"] / pin["runner"][n]["flights_per_s"])
    for label, c in (("1 device", one), (f"{nd} devices", allc),
                     ("1 device pinned to one core", pin or {})):
        for m, bj in sorted((c.get("batch_jacobian") or {}).items()):
            r[f"cost: batch_jacobian (az, el) / forward runner, {label}, at {m:,}"] = (
                bj["ratio_to_forward"])
    return r


def throughput_rows(res):
    rows = []  # (method, N, devices, flights/s, ns/RHS eval, nominal landing error m, note)
    cf = res["rocketjax"]["configs"]
    sizes = sorted({int(n) for c in cf.values() for part in ("fly_batch", "runner")
                    for n in c[part]})
    for n in sizes:
        for part, name in (("fly_batch", "rocketjax fly_batch (vmap)"),
                           ("runner", "rocketjax footprint runner")):
            for label in ("single", "all"):
                c = cf[label]
                r = c[part].get(n)
                if r is None:
                    continue
                note = r["how"] if part == "runner" else "one call; runs on one device"
                note += f"; mean {r['mean_steps']:.0f} steps/flight"
                if part == "fly_batch":
                    note += f"; compile {r['compile_s']:.1f} s"
                elif r["compile_s"] > 0:
                    note += f"; compile {r['compile_s']:.1f} s"
                else:
                    note += "; compiled batch shared with another N"
                other = cf["single" if label == "all" else "all"][part].get(n)
                if label == "all" and other:
                    note += f"; {r['flights_per_s'] / other['flights_per_s']:.2f}x 1 device"
                if not r["all_landed"]:
                    note += "; NOT ALL LANDED"
                rows.append((name, n, c["n_devices"], r["flights_per_s"], r["ns_per_rhs"],
                             c["nominal_landing_error_m"], note))
    sp = res["scipy"]
    rows.append((f"SciPy reference_flight loop (DOP853, rtol {sp['rtol']:g})", sp["n_flights"],
                 None, sp["flights_per_s"], None, sp["nominal_landing_error_m"],
                 "Python loop, with extrema refinement"))
    rows.append((f"SciPy integration only (rtol {sp['rtol']:g})", sp["n_flights"], None,
                 sp["integrate_only"]["flights_per_s"], None, sp["nominal_landing_error_m"],
                 "no extrema refinement"))
    npy = res["numpy"]
    for n, r in npy["sizes"].items():
        rows.append(("NumPy-vectorised RK4 (same scheme)", n, None, r["flights_per_s"],
                     r["ns_per_rhs"], npy["nominal_landing_error_m"],
                     f"no extrema; vs rocketjax nominal {npy['nominal_vs_rocketjax_m']:.1e} m"))
    return rows


def render(res):
    m = res["machine"]
    cf = res["rocketjax"]["configs"]
    nd = cf["all"]["n_devices"]
    lines = [f"# rocketjax benchmark ({'quick' if res['quick'] else 'full'})", "",
             f"- date: {m['date']}",
             f"- machine: {m['cpu']} ({', '.join(m['cpu_flags'])}), {m['cores']} cores, "
             f"{m['platform']}",
             f"- jax {m['jax']} on {m['platform_jax']}, float64: {m['x64']}; numpy {m['numpy']}, "
             f"scipy {m['scipy']}, Python {m['python']}",
             f"- load average at start {m['loadavg_start'][0]:.2f}, at end "
             f"{res['loadavg_end'][0]:.2f}; every time is the best of {res['reps']} repetitions, "
             "the first call (compilation) excluded",
             f"- rocketjax configurations, each in fresh processes: 1 CPU device (`XLA_FLAGS` "
             f"without a device count) and {nd} host devices, one per core "
             f"(`{DEVICE_FLAG}={nd}`, what `rocketjax footprint` sets up); every worker "
             "calls `rocketjax.configure_cpu()` first, as the command line does (512-bit XLA "
             "vectors on AVX-512)",
             f"- case: default scenario, elevation 60 deg + 0.001 deg N(0,1) (seed {SEED}), "
             f"default SolverConfig {dict(res['solver_config'])}",
             f"- reference: reference_flight rtol 1e-13, landing {res['reference']['lat']:.7f} N "
             f"{res['reference']['lon']:.7f} E, flight time {res['reference']['t']:.4f} s",
             "", "## Headline", ""]
    hl = res["headline"]
    for label in ("all", "single"):
        h = hl.get(label)
        if h is None:
            continue
        hit = h["second_process_cache_hits"]
        lines.append(
            f"- {h['n']:,} seed-case flights in **{h['wall_s']:.2f} s** "
            f"({h['flights_per_s']:,.0f} flights/s) with the footprint runner on "
            f"{dev_label(h['n_devices'])}, compilation excluded. First call in a fresh process "
            f"{h['first_call_s']:.2f} s (compile {h['compile_s']:.2f} s); in a second process on "
            f"the same persistent compilation cache {h['second_process_first_call_s']:.2f} s "
            f"(compile {h['second_process_compile_s']:.2f} s, "
            + (f"cache hit x{hit})" if hit else "no cache hit)"))
    lines.append(f"- landing points bit-identical between 1 and {nd} devices: "
                 f"{'yes' if hl['same_landings_across_configs'] else 'NO'}; between the two "
                 f"processes of each configuration: "
                 + ("yes" if all(hl[k]["same_landings_both_processes"]
                                 for k in ("single", "all") if k in hl) else "NO"))
    lines += ["", "## Throughput", "",
              "ns per RHS eval = wall / (4 x RK4 steps): wall clock, so on several devices it is "
              "not per core.", "",
              "| method | N | XLA devices | flights/s | ns per RHS eval "
              "| nominal landing error [m] | notes |",
              "|---|---:|---:|---:|---:|---:|---|"]
    for meth, n, d, fps, ns, err, note in throughput_rows(res):
        lines.append(f"| {meth} | {n:,} | {'-' if d is None else d} | {fmt(fps)} | {fmt(ns, 1)} "
                     f"| {err:.2f} | {note} |")
    pin = res["rocketjax"].get("pinned")
    if pin:
        lines += ["", f"### One core: 1 CPU device, the process pinned to CPU {pin['cpus']}", "",
                  "Unpinned, XLA also runs independent parts of one device's step on the other "
                  "core, which costs more than it gains for this kernel (compare the 1-device rows "
                  "above); pinned, the ns per RHS evaluation is per core. Every rocketjax worker "
                  "sets XLA up as the command line does (`rocketjax.configure_cpu`: 512-bit "
                  "vectors on AVX-512); the second row, where present, keeps XLA's default 256-bit "
                  "vectors.", "",
                  "| XLA_FLAGS | N | flights/s | ns per RHS eval | batch_jacobian [s] | ratio to "
                  "forward | nominal landing error [m] | landings identical to the row above |",
                  "|---|---:|---:|---:|---:|---:|---:|---|"]
        rows = [pin] + ([res["rocketjax"]["pinned_256"]] if "pinned_256" in res["rocketjax"]
                        else [])
        for k, pr in enumerate(rows):
            for n, r in sorted(pr["runner"].items()):
                bj = pr.get("batch_jacobian", {}).get(n)
                first = rows[0]["runner"][n]["landing_digest"]
                same = "-" if k == 0 else ("yes" if r["landing_digest"] == first else "NO")
                lines.append(f"| `{pr.get('xla_flags') or ''}` | {n:,} | {r['flights_per_s']:,.0f} "
                             f"| {r['ns_per_rhs']:.1f} | "
                             + (f"{bj['wall_s']:.3f} | {bj['ratio_to_forward']:.2f}" if bj
                                else "- | -")
                             + f" | {pr['nominal_landing_error_m']:.2f} | {same} |")
    lines += ["", "## Ratios (throughput)", ""]
    for k, v in res["ratios"].items():
        lines.append(f"- {k}: {v:,.2f}x" if v < 10 else f"- {k}: {v:,.0f}x")
    lines += ["", "## Compilation and the persistent compilation cache", "",
              "Both processes of a configuration use one fresh `jax_compilation_cache_dir` "
              "(every executable stored, as the CLI does). First call = the first "
              f"`run_batches` of {HEADLINE_N:,} flights in the process (compile + run); compile = "
              "the runner's lowering + compilation (or cache load). fly_batch compile = first "
              "call minus the best later call.", "",
              "| configuration | process 1 first call [s] | compile [s] | process 2 first call [s] "
              "| compile / load [s] | cache hits / misses | process 2 start to exit [s] "
              "| cache size [MiB] | fly_batch compile at 1,000 / 10,000 / 100,000 [s] |",
              "|---|---:|---:|---:|---:|---|---:|---:|---|"]
    for label in ("single", "all"):
        c = cf[label]
        f1, f2 = c["first_call"], c["second_process"]["first_call"]
        fbc = " / ".join(f"{c['fly_batch'][n]['compile_s']:.1f}" for n in sorted(c["fly_batch"]))
        lines.append(f"| {dev_label(c['n_devices'])} | {f1['wall_s']:.2f} | {f1['compile_s']:.2f} "
                     f"| {f2['wall_s']:.2f} | {f2['compile_s']:.2f} | {f2['cache_hits']} / "
                     f"{f2['cache_misses']} | {c['second_process']['process_wall_s']:.1f} | "
                     f"{c['cache_dir_mib']:.1f} | {fbc} |")
    lines += ["", "## Gradient cost: Jacobian of the landing (lat, lon) w.r.t. (azimuth, "
              "elevation)", "",
              "`rocketjax.sensitivity.batch_jacobian` (forward mode, the two input directions "
              "vmapped outside the flight batch, landing point only; 1,024-lane compiled blocks "
              "sharded over the process's devices, as the footprint runner). Ratio = Jacobian "
              "wall / forward wall, forward = the footprint runner (extrema tracked, the default) "
              "at the same N on the same devices in the same process: timed interleaved with the "
              "Jacobian, and the best forward time seen (those runs or the throughput row's) is "
              "the denominator.", "",
              "| configuration | N | forward runner [s] | batch_jacobian [s] | ratio | "
              "Jacobians/s | compile [s] | mean d(lat,lon)/d(az,el) [deg/deg] |",
              "|---|---:|---:|---:|---:|---:|---:|---|"]
    for label in ("single", "all"):
        c = cf[label]
        for n, r in sorted((c.get("batch_jacobian") or {}).items()):
            j = r["mean_jacobian"]
            lines.append(f"| {dev_label(c['n_devices'])} | {int(n):,} | {r['forward_wall_s']:.3f} "
                         f"| {r['wall_s']:.3f} | {r['ratio_to_forward']:.2f} | "
                         f"{r['flights_per_s']:,.0f} | {r['compile_s']:.1f} | "
                         f"[[{j[0][0]:.3f}, {j[0][1]:.3f}], [{j[1][0]:.3f}, {j[1][1]:.3f}]] |")
    g = cf["single"].get("gradient") or {}
    lines += ["", "Naive form for comparison, one CPU device: `jit(vmap(jacfwd(f)))` over the "
              "whole batch in one call. Ratio to `fly_batch` (one call, extrema tracked) at the "
              "same N in the same process. Extrema off = `fly(..., extrema=False)` inside the "
              "differentiated function (landing point only). Compile time from "
              "`jit(...).lower(x).compile()`. Max abs diff: largest difference between the "
              "Jacobians of jacfwd with and without extrema and batch_jacobian.", "",
              "| N | fly_batch [s] | jacfwd [s] | ratio | jacfwd, extrema off [s] | ratio | "
              "compile [s] (on / off) | max abs diff [deg/deg] |",
              "|---:|---:|---:|---:|---:|---:|---|---:|"]
    for n, r in g.items():
        a, b = r["extrema"], r["no_extrema"]
        diff = max(r["max_abs_diff"], r.get("max_abs_diff_batch_jacobian", 0.0))
        lines.append(f"| {int(n):,} | {r['forward_wall_s']:.3f} | {a['wall_s']:.3f} | "
                     f"{a['ratio_to_forward']:.2f} | {b['wall_s']:.3f} | "
                     f"{b['ratio_to_forward']:.2f} | {a['compile_s']:.1f} / {b['compile_s']:.1f} | "
                     f"{diff:.1e} |")
    mem = res["memory"]
    lines += ["", f"## Peak resident memory against N (footprint runner, "
              f"{dev_label(mem['n_devices'])}; fresh process per N)", "",
              "Peak RSS is `VmHWM` of the worker process (`ru_maxrss` of a child started from "
              "this process also counts the parent's pages before its exec; it is in the JSON). "
              "Each worker flies N flights through `run_batches` (default chunk, summary mode) "
              "and keeps every summary as NumPy; its wall time includes compilation.", "",
              "| N | peak RSS [MiB] | RSS after import [MiB] | results kept [MiB] | wall [s] | "
              "flights/s incl. compile | excl. compile | how |",
              "|---:|---:|---:|---:|---:|---:|---:|---|"]
    for r in mem["runs"]:
        if "peak_rss_mib" in r:
            lines.append(f"| {r['n']:,} | {r['peak_rss_mib']:.0f} | {r['rss_after_import_mib']:.0f}"
                         f" | {r['results_mib']:.1f} | {r['wall_s']:.1f} | "
                         f"{r['flights_per_s_incl_compile']:,.0f} | "
                         f"{fmt(r['flights_per_s_excl_compile'])} | {r['how']} |")
        else:
            lines.append(f"| {r['n']:,} | failed: {r['error']} | | | | | | |")
    if "slope_mib_per_flight" in mem:
        lines.append("")
        lines.append(f"Slope between the last two: {mem['slope_mib_per_flight'] * 1e6:.0f} MiB per "
                     "million flights.")
    if "extrapolated_big_peak_rss_mib" in mem:
        lines.append(f"N = {mem['big_n']:,} not run (predicted {mem['predicted_big_s']:.0f} s > "
                     f"{mem['budget_s']:.0f} s budget): extrapolated linearly from the last two, "
                     f"peak RSS {mem['extrapolated_big_peak_rss_mib']:.0f} MiB.")
    lines += physics_rows(res)
    return "\n".join(lines) + "\n"


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="small version, ~3 min")
    ap.add_argument("--out", default=str(HERE / "out" / "benchmark"), help="output folder")
    ap.add_argument("--results", default=None,
                    help=f"copy of the markdown report (default: {RESULTS_MD.relative_to(ROOT)} "
                    "for a full run, none with --quick; '' for none)")
    ap.add_argument("--memory-worker", type=int, default=None, help=argparse.SUPPRESS)
    ap.add_argument("--rj-worker", default=None, help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.memory_worker is not None or args.rj_worker is not None:
        configure_cpu()  # as the command line: the device count from the environment, vectors
    if args.memory_worker is not None:
        memory_worker(args.memory_worker)
        return 0
    if args.rj_worker is not None:
        rj_worker(args.rj_worker)
        return 0

    quick = args.quick
    reps = 2 if quick else 3
    cfg = rj.SolverConfig()
    base = rj.default_scenario().params()
    res = {"quick": quick, "reps": reps, "machine": machine_info(),
           "solver_config": cfg._asdict(), "seed": SEED}
    t_start = time.perf_counter()

    say("reference_flight rtol 1e-13")
    ref = reference_flight(base, rtol=1e-13)
    res["reference"] = {"lat": ref["landing_lat_deg"], "lon": ref["landing_lon_deg"],
                        "t": ref["flight_time_s"]}

    res["rocketjax"] = bench_rocketjax(ref, quick, reps)
    say("SciPy loop")
    res["scipy"] = bench_scipy(base, ref, 10 if quick else 50, 1 if quick else reps)
    say("NumPy RK4")
    res["numpy"] = bench_numpy(base, cfg, ref, [1000, 10_000], 1 if quick else reps)
    res["memory"] = bench_memory([1000] if quick else [1000, 10_000, 100_000],
                                 0 if quick else 1_000_000, n_cores())
    say("the physics beyond the seed, one pinned core (studies/speed.py's rows)")
    res["physics"] = bench_physics(quick)

    res["headline"] = headline(res)
    res["ratios"] = compute_ratios(res)
    res["loadavg_end"] = list(os.getloadavg())
    res["total_wall_s"] = time.perf_counter() - t_start

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    # The measurements first, so that a failure to render loses nothing (--render-only JSON).
    (out / "benchmark.json").write_text(json.dumps(res, indent=2, default=str) + "\n")
    md = render(res)
    print()
    print(md)
    (out / "benchmark.md").write_text(md)
    written = [out / "benchmark.md", out / "benchmark.json"]
    results = args.results if args.results is not None else ("" if quick else str(RESULTS_MD))
    if results:
        Path(results).write_text(md)
        written.append(Path(results))
    say(f"wrote {', '.join(map(str, written))} (total {res['total_wall_s']:.0f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
