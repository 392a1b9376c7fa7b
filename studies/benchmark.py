"""Side-by-side benchmark of rocketjax on the seed case (issue 5).

    python3 studies/benchmark.py [--quick] [--out studies/out/benchmark]

One run, the same flights for every method: the default scenario with the elevation dispersed as
60 deg + 0.001 deg * N(0, 1) (fixed seed), so the flights differ but all land, at the default
``SolverConfig``. Measured:

* rocketjax ``fly_batch`` (vmap, default settings): flights per second at 1,000, 10,000 and 100,000
  (ten calls of 10,000, or the chunked runner of ``rocketjax.footprint`` when it exists),
  nanoseconds per right-hand-side evaluation (wall / (4 * sum of RK4 steps)), compile time
  (first call minus a second call, in this process), nominal landing error against
  ``reference_flight`` at rtol 1e-13;
* the SciPy path users have today, ``reference_flight`` (DOP853 ``solve_ivp`` restarted at every
  discontinuity) in a Python loop, at the loosest rtol of 1e-9 ... 1e-11 whose nominal landing
  error is within 2 m of the rtol 1e-13 reference; also its integration alone (no extrema
  refinement);
* the same RK4 scheme as rocketjax, vectorised over the batch in NumPy (``studies/numpy_rk4.py``);
* gradient cost: ``jit(vmap(jacfwd(f)))`` of the landing (lat, lon) with respect to (azimuth,
  elevation), as a ratio to the forward batch at the same size;
* memory: peak resident set size against N for a chunked run (fresh subprocess per N);
* ratios of throughput.

Every timing is the best of several repetitions (3 by default; 1-2 with ``--quick``): the machine
is shared, so the minimum is the least-disturbed figure. Writes ``benchmark.md`` and
``benchmark.json`` under ``--out`` with the date and the machine.
"""

from __future__ import annotations

import argparse
import datetime
import importlib.util
import json
import os
import platform
import resource
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
for _p in (str(ROOT), str(HERE)):
    if _p not in sys.path:
        sys.path.insert(0, _p)

import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

import rocketjax as rj  # noqa: E402
from rocketjax.reference import _integrate, reference_flight  # noqa: E402

import numpy_rk4  # noqa: E402

SEED = 20250105
ELEV_DEG, ELEV_SIGMA_DEG = 60.0, 0.001
CHUNK = 10_000
RTOL_CANDIDATES = (1e-9, 3e-10, 1e-10, 3e-11, 1e-11)
LANDING_TOL_M = 2.0
MEMORY_BUDGET_S = 240.0  # run N = 1,000,000 only if it is predicted to take less than this


def footprint_module():
    """``rocketjax.footprint`` if it is there and has the chunked runner, else None."""
    try:
        if importlib.util.find_spec("rocketjax.footprint") is None:
            return None
        from rocketjax import footprint
    except Exception:  # being written: treat a broken module as absent
        return None
    return footprint if hasattr(footprint, "run_batches") else None


def run_chunked(base, elev, cfg, chunk):
    """Fly ``elev`` through footprint.run_batches (summary mode) when it exists, else through
    ``fly_batch`` calls of ``chunk``; keep every summary as NumPy. (outputs dict, how)."""
    fp = footprint_module()
    n = len(elev)
    if fp is not None:
        chunk = fp.default_chunk(n) if chunk is None else chunk
        parts = [ch.outputs for ch in fp.run_batches(
            base, ("elevation_deg",), lambda s, c: {"elevation_deg": elev[s:s + c]}, n, chunk,
            cfg, progress=False)]
        how = f"rocketjax.footprint.run_batches, chunk {min(chunk, n):,}"
    else:
        chunk = CHUNK if chunk is None else chunk
        parts = []
        for i in range(0, n, chunk):
            s = jax.device_get(rj.fly_batch(base, {"elevation_deg": elev[i:i + chunk]}, cfg))
            parts.append(s._asdict())
        how = f"{-(-n // chunk)} calls of fly_batch({chunk:,})"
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
    dev = jax.devices()[0]
    return {
        "date": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
        "platform": platform.platform(),
        "python": platform.python_version(),
        "cpu": cpu,
        "cpu_flags": simd,
        "cores": os.cpu_count(),
        "jax": jax.__version__,
        "jaxlib": getattr(jax.lib, "__version__", None) or jax.__version__,
        "numpy": np.__version__,
        "scipy": __import__("scipy").__version__,
        "device": f"{dev.platform}: {dev.device_kind}",
        "x64": bool(jax.config.jax_enable_x64),
        "compilation_cache_dir": getattr(jax.config, "jax_compilation_cache_dir", None),
        "loadavg_start": list(os.getloadavg()),
    }


# ------------------------------------------------------------------------------------------------
# rocketjax
# ------------------------------------------------------------------------------------------------

def run_batch(base, elev, cfg):
    s = rj.fly_batch(base, {"elevation_deg": elev}, cfg)
    jax.block_until_ready(s)
    return s


def bench_rocketjax(base, cfg, ref, sizes, reps, big_reps):
    out = {"sizes": {}}
    # Nominal accuracy (single flight).
    s = jax.device_get(rj.fly_jit(rj.as_params(base), cfg))
    out["nominal_landing_error_m"] = miss_m(ref["landing_lat_deg"], ref["landing_lon_deg"],
                                            s.landing_lat_deg, s.landing_lon_deg)
    out["nominal_n_steps"] = int(s.n_steps)
    for n in sizes:
        elev = elevations(n)
        t0 = time.perf_counter()
        run_batch(base, elev, cfg)
        first = time.perf_counter() - t0
        best, times, s = best_of(lambda: run_batch(base, elev, cfg), reps)
        s = jax.device_get(s)
        steps = int(np.sum(s.n_steps))
        out["sizes"][n] = {
            "wall_s": best, "times_s": times, "flights_per_s": n / best,
            "first_call_s": first, "compile_s": first - times[0],
            "sum_steps": steps, "mean_steps": steps / n, "max_steps": int(np.max(s.n_steps)),
            "ns_per_rhs": best / (4 * steps) * 1e9,
            "all_landed": bool(np.all(s.status == 1)),
        }
    if big_reps:
        n = 10 * CHUNK
        elev = elevations(n)
        run_chunked(base, elev[:CHUNK], cfg, CHUNK)  # compile the chunk shape first
        best, times, (res, how) = best_of(lambda: run_chunked(base, elev, cfg, CHUNK), big_reps)
        steps = int(np.sum(res["n_steps"]))
        out["sizes"][n] = {"wall_s": best, "times_s": times, "flights_per_s": n / best,
                           "sum_steps": steps, "mean_steps": steps / n,
                           "ns_per_rhs": best / (4 * steps) * 1e9,
                           "all_landed": bool(np.all(res["status"] == 1)), "how": how}
        if footprint_module() is not None:  # the runner's own default chunk (what the CLI uses)
            fp = footprint_module()
            run_chunked(base, elev[:fp.default_chunk(n)], cfg, None)
            best, times, (res, how) = best_of(lambda: run_chunked(base, elev, cfg, None),
                                              big_reps)
            out["runner_default_chunk"] = {
                "n": n, "wall_s": best, "times_s": times, "flights_per_s": n / best,
                "sum_steps": steps, "mean_steps": steps / n, "ns_per_rhs": best / (4 * steps) * 1e9,
                "all_landed": bool(np.all(res["status"] == 1)), "how": how + " (default)"}
    return out


def bench_gradient(base, cfg, sizes, reps, forward, variants=True):
    """``jit(vmap(jacfwd(f)))`` as specified, and (``variants``) the same Jacobian with the tangent
    directions as the outer (major) axis: ``vmap`` over the two basis vectors of a ``jvp`` of the
    batched flight, which keeps the flight batch as the minor (vectorised) axis."""
    def f(x):
        p = rj.as_params(base)._replace(azimuth_deg=x[0], elevation_deg=x[1])
        s = rj.fly(p, cfg)
        return jnp.stack([s.landing_lat_deg, s.landing_lon_deg])

    jac = jax.jit(jax.vmap(jax.jacfwd(f)))

    @jax.jit
    def jac_tangent_major(x):
        basis = jnp.broadcast_to(jnp.eye(2)[:, None, :], (2,) + x.shape)
        d = jax.vmap(lambda v: jax.jvp(jax.vmap(f), (x,), (v,))[1])(basis)  # (in, N, out)
        return jnp.transpose(d, (1, 2, 0))  # (N, out, in)

    def timed(fn, x, fwd):
        t0 = time.perf_counter()
        compiled = fn.lower(x).compile()
        comp = time.perf_counter() - t0
        best, times, j = best_of(lambda: jax.block_until_ready(compiled(x)), reps)
        return {"wall_s": best, "times_s": times, "compile_s": comp, "forward_wall_s": fwd,
                "ratio_to_forward": best / fwd}, np.asarray(j)

    out = {}
    for n in sizes:
        x = jnp.stack([jnp.full(n, float(base.azimuth_deg)), jnp.asarray(elevations(n))], -1)
        fwd = forward["sizes"][n]["wall_s"]
        out[n], j = timed(jac, x, fwd)
        # rows (lat, lon), columns (azimuth, elevation), deg/deg, batch mean
        out[n]["mean_jacobian"] = j.mean(axis=0).tolist()
        if variants:
            tm, j2 = timed(jac_tangent_major, x, fwd)
            tm["max_abs_diff_vs_jacfwd"] = float(np.max(np.abs(j2 - j)))
            out[n]["tangent_major"] = tm
    return out


# ------------------------------------------------------------------------------------------------
# SciPy and NumPy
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
        return [_integrate(p, chosen, 7200.0) for p in params]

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
        best, times, r = best_of(lambda: numpy_rk4.fly_numpy(p, cfg, n=n), reps)
        steps = int(np.sum(r.n_steps))
        out["sizes"][n] = {"wall_s": best, "times_s": times, "flights_per_s": n / best,
                           "sum_steps": steps, "ns_per_rhs": best / (4 * steps) * 1e9,
                           "all_landed": bool(np.all(r.status == 1))}
    return out


# ------------------------------------------------------------------------------------------------
# Memory (fresh subprocess per N)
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
    """Fly n flights chunked in this (fresh) process; print one JSON line of peak RSS."""
    base = rj.default_scenario().params()
    cfg = rj.SolverConfig()
    rss_import = _rss_mib()
    elev = elevations(n)
    t0 = time.perf_counter()
    res, how = run_chunked(base, elev, cfg, None)
    wall = time.perf_counter() - t0
    kept = sum(np.asarray(x).nbytes for x in res.values())
    print(json.dumps({"n": n, "peak_rss_mib": _rss_mib(),
                      "ru_maxrss_mib": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
                      "rss_after_import_mib": rss_import, "wall_s": wall,
                      "flights_per_s_incl_compile": n / wall,
                      "all_landed": bool(np.all(res["status"] == 1)),
                      "results_mib": kept / 2**20, "how": how}))


def bench_memory(sizes, big_n):
    """Peak RSS of a fresh worker process per N; N = ``big_n`` too if the last run predicts it
    (linearly in N) to finish within ``MEMORY_BUDGET_S``."""
    out = {"runs": [], "budget_s": MEMORY_BUDGET_S}

    def one(n):
        cmd = [sys.executable, str(Path(__file__).resolve()), "--memory-worker", str(n)]
        p = subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT)
        if p.returncode != 0:
            out["runs"].append({"n": n, "error": " ".join(p.stderr.strip().splitlines()[-1:])})
        else:
            out["runs"].append(json.loads(p.stdout.strip().splitlines()[-1]))

    for n in sizes:
        one(n)
    ok = [r for r in out["runs"] if "peak_rss_mib" in r]
    if big_n and ok:
        out["predicted_big_s"] = ok[-1]["wall_s"] * big_n / ok[-1]["n"]
        if out["predicted_big_s"] < MEMORY_BUDGET_S:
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

def fmt(x, nd=0):
    if x is None:
        return "-"
    return f"{x:,.{nd}f}"


def build_rows(res):
    rows = []  # (method, N, flights/s, ns/RHS eval, nominal landing error m, note)
    jx = res["rocketjax"]
    for n, r in jx["sizes"].items():
        note = r.get("how", "one fly_batch call")
        note += f"; mean {r['mean_steps']:.0f} steps/flight"
        if "compile_s" in r:
            note += f"; compile {r['compile_s']:.1f} s"
        if not r["all_landed"]:
            note += "; NOT ALL LANDED"
        rows.append(("rocketjax fly_batch (vmap)", n, r["flights_per_s"], r["ns_per_rhs"],
                     jx["nominal_landing_error_m"], note))
    r = jx.get("runner_default_chunk")
    if r:
        rows.append(("rocketjax footprint runner", r["n"], r["flights_per_s"], r["ns_per_rhs"],
                     jx["nominal_landing_error_m"], r["how"]
                     + ("" if r["all_landed"] else "; NOT ALL LANDED")))
    sp = res["scipy"]
    rows.append((f"SciPy reference_flight loop (DOP853, rtol {sp['rtol']:g})", sp["n_flights"],
                 sp["flights_per_s"], None, sp["nominal_landing_error_m"],
                 "Python loop, with extrema refinement"))
    rows.append((f"SciPy integration only (rtol {sp['rtol']:g})", sp["n_flights"],
                 sp["integrate_only"]["flights_per_s"], None, sp["nominal_landing_error_m"],
                 "no extrema refinement"))
    npy = res["numpy"]
    for n, r in npy["sizes"].items():
        rows.append(("NumPy-vectorised RK4 (same scheme)", n, r["flights_per_s"], r["ns_per_rhs"],
                     npy["nominal_landing_error_m"],
                     f"vs rocketjax nominal {npy['nominal_vs_rocketjax_m']:.1e} m"))
    return rows


def render(res):
    m = res["machine"]
    lines = [f"# rocketjax benchmark ({'quick' if res['quick'] else 'full'})", "",
             f"- date: {m['date']}",
             f"- machine: {m['cpu']} ({', '.join(m['cpu_flags'])}), {m['cores']} cores, "
             f"{m['platform']}",
             f"- jax {m['jax']} on {m['device']}, float64: {m['x64']}; numpy {m['numpy']}, "
             f"scipy {m['scipy']}, Python {m['python']}",
             f"- load average at start {m['loadavg_start'][0]:.2f}, at end "
             f"{res['loadavg_end'][0]:.2f} (shared machine: every time is the best of "
             f"{res['reps']} repetitions)",
             f"- case: default scenario, elevation 60 deg + 0.001 deg N(0,1) (seed {SEED}), "
             f"default SolverConfig {dict(res['solver_config'])}",
             f"- reference: reference_flight rtol 1e-13, landing {res['reference']['lat']:.7f} N "
             f"{res['reference']['lon']:.7f} E, flight time {res['reference']['t']:.4f} s",
             "", "## Throughput", "",
             "| method | N | flights/s | ns per RHS eval | nominal landing error [m] | notes |",
             "|---|---:|---:|---:|---:|---|"]
    for meth, n, fps, ns, err, note in build_rows(res):
        lines.append(f"| {meth} | {n:,} | {fmt(fps)} | {fmt(ns, 1)} | {err:.2f} | {note} |")
    lines += ["", "## Ratios (throughput)", ""]
    for k, v in res["ratios"].items():
        lines.append(f"- {k}: {v:,.1f}x")
    lines += ["", "## Gradient: jit(vmap(jacfwd)) of landing (lat, lon) w.r.t. (azimuth, "
              "elevation)", "",
              "Compile time from `jit(...).lower(x).compile()`; forward = the fly_batch wall time "
              "at the same N. The tangent-major row is the same Jacobian as `vmap` over the two "
              "basis directions of a `jvp` of the batched flight (batch kept as the minor axis).",
              "",
              "| N | wall [s] | forward wall [s] | ratio | compile [s] | mean d(lat,lon)/d(az,el) [deg/deg] |",
              "|---:|---:|---:|---:|---:|---|"]
    for n, g in res["gradient"].items():
        j = g["mean_jacobian"]
        lines.append(f"| {int(n):,} | {g['wall_s']:.3f} | {g['forward_wall_s']:.3f} | "
                     f"{g['ratio_to_forward']:.2f} | {g['compile_s']:.1f} | "
                     f"[[{j[0][0]:.3f}, {j[0][1]:.3f}], [{j[1][0]:.3f}, {j[1][1]:.3f}]] |")
        if "tangent_major" in g:
            t = g["tangent_major"]
            lines.append(f"| {int(n):,} (tangent-major jvp) | {t['wall_s']:.3f} | "
                         f"{t['forward_wall_s']:.3f} | {t['ratio_to_forward']:.2f} | "
                         f"{t['compile_s']:.1f} | max diff vs jacfwd "
                         f"{t['max_abs_diff_vs_jacfwd']:.1e} |")
    mem = res["memory"]
    lines += ["", "## Peak resident memory against N (fresh process per N)", "",
              "Peak RSS is `VmHWM` of the worker process (`ru_maxrss` of a child started from "
              "this process also counts the parent's pages before its exec; it is in the JSON). "
              "Each worker flies N flights in chunks (summary mode) and keeps every summary as "
              "NumPy; its wall time includes compilation.", "",
              "| N | peak RSS [MiB] | RSS after import [MiB] | results kept [MiB] | wall [s] | flights/s incl. compile | how |",
              "|---:|---:|---:|---:|---:|---:|---|"]
    for r in mem["runs"]:
        if "peak_rss_mib" in r:
            lines.append(f"| {r['n']:,} | {r['peak_rss_mib']:.0f} | {r['rss_after_import_mib']:.0f}"
                         f" | {r['results_mib']:.1f} | {r['wall_s']:.1f} | "
                         f"{r['flights_per_s_incl_compile']:,.0f} | {r['how']} |")
        else:
            lines.append(f"| {r['n']:,} | failed: {r['error']} | | | | | |")
    if "slope_mib_per_flight" in mem:
        lines.append("")
        lines.append(f"Slope between the last two: {mem['slope_mib_per_flight'] * 1e6:.0f} MiB per "
                     "million flights.")
    if "extrapolated_big_peak_rss_mib" in mem:
        lines.append(f"N = {mem['big_n']:,} not run (predicted {mem['predicted_big_s']:.0f} s > "
                     f"{mem['budget_s']:.0f} s budget): extrapolated linearly from the last two, "
                     f"peak RSS {mem['extrapolated_big_peak_rss_mib']:.0f} MiB.")
    return "\n".join(lines) + "\n"


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="small version (1,000 samples), ~1 min")
    ap.add_argument("--out", default=str(HERE / "out" / "benchmark"), help="output folder")
    ap.add_argument("--memory-worker", type=int, default=None, help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.memory_worker is not None:
        memory_worker(args.memory_worker)
        return 0

    quick = args.quick
    reps = 2 if quick else 3
    cfg = rj.SolverConfig()
    base = rj.default_scenario().params()
    res = {"quick": quick, "reps": reps, "machine": machine_info(),
           "solver_config": cfg._asdict(), "seed": SEED}

    def say(msg):
        print(f"[{time.strftime('%H:%M:%S')}] {msg}", flush=True)

    say("reference_flight rtol 1e-13")
    ref = reference_flight(base, rtol=1e-13)
    res["reference"] = {"lat": ref["landing_lat_deg"], "lon": ref["landing_lon_deg"],
                        "t": ref["flight_time_s"]}

    say("rocketjax fly_batch")
    sizes = [1000] if quick else [1000, 10_000]
    res["rocketjax"] = bench_rocketjax(base, cfg, ref, sizes, reps, 0 if quick else reps)
    say("gradient")
    res["gradient"] = bench_gradient(base, cfg, sizes, 1 if quick else reps, res["rocketjax"],
                                     variants=not quick)
    say("SciPy loop")
    res["scipy"] = bench_scipy(base, ref, 10 if quick else 50, 1 if quick else reps)
    say("NumPy RK4")
    res["numpy"] = bench_numpy(base, cfg, ref, sizes, 1 if quick else reps)
    say("memory")
    res["memory"] = bench_memory([1000] if quick else [1000, 10_000, 100_000],
                                 0 if quick else 1_000_000)

    jx, nref = res["rocketjax"]["sizes"], max(sizes)
    res["ratios"] = {
        f"rocketjax ({nref:,}) / SciPy reference_flight loop": jx[nref]["flights_per_s"]
        / res["scipy"]["flights_per_s"],
        f"rocketjax ({nref:,}) / SciPy integration-only loop": jx[nref]["flights_per_s"]
        / res["scipy"]["integrate_only"]["flights_per_s"],
    }
    if "runner_default_chunk" in res["rocketjax"]:
        res["ratios"]["rocketjax footprint runner (100,000, default chunk) / SciPy reference_flight "
                      "loop"] = (res["rocketjax"]["runner_default_chunk"]["flights_per_s"]
                                 / res["scipy"]["flights_per_s"])
    for n in sizes:
        res["ratios"][f"rocketjax / NumPy RK4 at {n:,}"] = (
            jx[n]["flights_per_s"] / res["numpy"]["sizes"][n]["flights_per_s"])
    res["loadavg_end"] = list(os.getloadavg())

    md = render(res)
    print()
    print(md)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "benchmark.md").write_text(md)
    (out / "benchmark.json").write_text(json.dumps(res, indent=2, default=str) + "\n")
    say(f"wrote {out / 'benchmark.md'} and {out / 'benchmark.json'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
