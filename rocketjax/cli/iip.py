"""``rocketjax iip``: instantaneous impact points along the powered flight, and their corridor.

For a thrust cut at each cut time (every ``--every-s`` seconds from 0, and burnout), where the
vehicle comes down (``rocketjax.corridor.iip_trace``: the classical vacuum IIP, or with ``--drag``
the model flown on with the thrust off); with ``--samples N`` the dispersed corridor of N Monte
Carlo samples (``rocketjax.corridor.iip_corridor``: the 3-sigma ellipse at each cut time and the
area they sweep).
"""

from __future__ import annotations

import math
import sys
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from rocketjax.analysis.corridor import CORRIDOR_SIGMA, iip_corridor, iip_trace, stage_burnouts_s
from rocketjax.cli import runstore
from rocketjax.cli.latlon import lat_text, lon_text
from rocketjax.cli.shell import (
    CommandResult,
    UsageError,
    add_check_argument,
    check_lines,
    check_warnings,
    positive_float,
    positive_int,
)
from rocketjax.core.common import DEG
from rocketjax.io.jsonfile import write_json
from rocketjax.io.products import write_iip_files
from rocketjax.solver.checks import check_block, run_check

__all__ = ["NAME", "HELP", "DESCRIPTION", "add_arguments", "run", "corridor_dict"]

NAME = "iip"
HELP = "instantaneous impact points along the powered flight, and their dispersed corridor"
DESCRIPTION = ("Instantaneous impact points (IIP): for a thrust cut at each cut time from 0 to "
               "burnout, where the vehicle would come down. Default: the classical vacuum IIP "
               "(free fall from the state at the cut under the [earth] model's gravity, no "
               "drag, to height 0 on the rotating Earth); --drag: the model flown on with the "
               "thrust off and the unburnt propellant on board. --samples N adds the dispersed "
               "corridor of N Monte Carlo samples of the scenario's [dispersion] (the 3-sigma "
               "ellipse of the IIP at each cut time and the area they sweep). --out DIR writes "
               "iip.csv, iip.kml, iip.geojson, iip.png, iip.json and, with --samples, "
               "corridor.geojson and corridor.kml.")
MAX_CORRIDOR_FLIGHTS = 100_000_000  # --samples x cut times at most (16 bytes each in memory)
TEXT_ROWS_MAX = 200  # the text lists at most this many cut times (evenly spread); JSON has all


def add_arguments(p) -> None:
    p.add_argument("--every-s", metavar="DT", type=positive_float("--every-s"), default=1.0,
                   help="seconds between cut times, from 0 (burnout is always a cut time)")
    p.add_argument("--drag", action="store_true",
                   help="fly on from each cut with the thrust off under the full model "
                        "(atmosphere, drag, wind) instead of the vacuum free fall")
    p.add_argument("--samples", metavar="N", type=positive_int("--samples"), default=None,
                   help="Monte Carlo samples of the scenario's [dispersion] for the dispersed "
                        "corridor (default: none, the nominal trace only)")
    p.add_argument("--seed", metavar="S", type=int, default=None,
                   help="with --samples: seed of the draws, 0 <= S < 2**63; the same draws as "
                        "footprint's (default: 0)")
    p.add_argument("--chunk", metavar="C", type=positive_int("--chunk"), default=None,
                   help="flights (sample x cut time) per batch of the corridor, the unit of "
                        "--resume; the results do not depend on it (default: at most 8,192)")
    add_check_argument(p)
    p.add_argument("--resume", action="store_true",
                   help="with --samples and --out DIR: continue an interrupted corridor run in "
                        "DIR with the same arguments (finished chunks are loaded, the rest "
                        "flown)")
    runstore.add_arguments(p)


@jax.jit
def _track_lla(theta_rad, r_eci_m, geodetic):
    from rocketjax.model import frames, geodesy

    r = frames.eci_to_ecef(theta_rad, r_eci_m)
    lat_c, lon, _ = frames.ecef_to_lla(r)
    lat_g = geodesy.ecef_to_geodetic(r)[0]
    return jnp.where(geodetic, lat_g, lat_c), lon


def _ground_track(scenario):
    """(lat [deg], lon [deg], powered) of the nominal flight's ground track in the rotating
    frame (geodetic latitude on WGS 84, as the impact points)."""
    from rocketjax.solver.flight import as_params, fly_history

    h = fly_history(as_params(scenario.params()), scenario.solver)
    lat, lon = jax.device_get(_track_lla(jnp.asarray(h.theta_rad), jnp.asarray(h.r_eci_m),
                                         scenario.earth == "wgs84"))
    return np.asarray(lat) / DEG, np.asarray(lon) / DEG, np.asarray(h.powered, bool)


def corridor_dict(cor) -> dict:
    """The JSON ``corridor`` of an ``IIPCorridor``: the run, and per cut time the Monte Carlo
    IIP statistics and 3-sigma ellipse (``null`` values where fewer than 3 samples impact)."""
    rows = []
    for j, t in enumerate(cor.cut_time_s):
        e = cor.ellipses[j]
        rows.append({"cut_time_s": float(t), "n_impact": int(cor.n_impact[j]),
                     "mean_lat_deg": float(cor.mean_lat_deg[j]),
                     "mean_lon_deg": float(cor.mean_lon_deg[j]),
                     "cov_en_km2": cor.cov_en_km2[j].tolist(),
                     "semi_major_km": e["semi_major_km"] if e else None,
                     "semi_minor_km": e["semi_minor_km"] if e else None,
                     "orientation_deg": e["orientation_deg"] if e else None})
    return {"n_samples": cor.n_samples, "seed": cor.seed, "n_resumed": cor.n_resumed,
            "check": cor.check, "sigma": CORRIDOR_SIGMA,
            "probability": 1.0 - math.exp(-0.5 * CORRIDOR_SIGMA ** 2),
            "envelope_parts": len(cor.envelope), "ellipses": rows}


def _fmt(x, spec):
    return "n/a" if x is None or not math.isfinite(x) else format(x, spec)


def _text_report(doc) -> str:
    kind = "with drag (thrust off, full model)" if doc["drag"] else "vacuum"
    L = [f"Instantaneous impact points: {doc['scenario']}  ({kind}, every {doc['every_s']:g} s "
         f"and burnout at {doc['burnout_time_s']:.3f} s; {doc['earth']} Earth)"]
    counts = ", ".join(f"{k} {v}" for k, v in doc["status_counts"].items())
    L.append(f"  cut times              {len(doc['points'])} ({counts})")
    L += check_lines(doc.get("check"), "nominal cut flights")
    pts = doc["points"]
    cor = doc.get("corridor")
    rows = range(len(pts))
    if len(pts) > TEXT_ROWS_MAX:
        rows = sorted(set(np.linspace(0, len(pts) - 1, TEXT_ROWS_MAX).round().astype(int)))
        L.append(f"  ({len(rows)} of {len(pts)} cut times shown, evenly spread; the JSON and "
                 "iip.csv have them all)")
    head = (f"  {'cut_s':>9} {'IIP lat':>12} {'IIP lon':>13} {'range_km':>10} "
            f"{'flight_s':>10}  {'status':<15}")
    if cor:
        head += f"{'3-sigma a x b [km]':>21} {'orient':>7}"
    L.append(head)
    for i in rows:
        p = pts[i]
        line = (f"  {p['cut_time_s']:9.3f} {lat_text(p['landing_lat_deg']):>12} "
                f"{lon_text(p['landing_lon_deg']):>13} {_fmt(p['range_km'], '10.3f'):>10} "
                f"{_fmt(p['flight_time_s'], '10.2f'):>10}  {p['status']:<15}")
        if cor:
            e = cor["ellipses"][i]
            ab = ("-" if e["semi_major_km"] is None else
                  f"{e['semi_major_km']:.3f} x {e['semi_minor_km']:.3f}")
            line += f"{ab:>21} {_fmt(e['orientation_deg'], '7.2f'):>7}"
        L.append(line)
    if cor:
        L.append(f"  corridor: {cor['n_samples']:,} Monte Carlo samples (seed {cor['seed']}), "
                 f"{cor['sigma']:g}-sigma ellipses ({100 * cor['probability']:.1f} %) of the IIP "
                 f"at each cut time; their envelope has {cor['envelope_parts']} part(s)")
        L += check_lines(cor.get("check"), "corridor flights")
        if cor.get("n_resumed"):
            L.append(f"  resumed: {cor['n_resumed']:,} flights (sample x cut time) loaded from "
                     "the run's finished chunks")
        few = [e["cut_time_s"] for e in cor["ellipses"] if e["semi_major_km"] is None]
        if few:
            L.append(f"  fewer than 3 samples impact for the cut(s) at {few} s: no ellipse there")
    L.append(f"  elapsed {doc['elapsed_s']:.2f} s")
    if doc.get("files"):
        L.append(f"  files: {', '.join(doc['files'])}")
    return "\n".join(L) + "\n"


def _check_options(args) -> None:
    """Options that do nothing without --samples (or --out) are bad input; ``seed`` defaults
    to 0."""
    samples, out = getattr(args, "samples", None), getattr(args, "out", None)
    resume = bool(getattr(args, "resume", False))
    overwrite = bool(getattr(args, "overwrite", False))
    if resume and (out is None or samples is None):
        raise UsageError("--resume needs --samples N and --out DIR (the directory of the "
                         "interrupted corridor run)")
    if samples is None:
        for opt, on in (("--seed", getattr(args, "seed", None) is not None),
                        ("--chunk", getattr(args, "chunk", None) is not None),
                        ("--overwrite", overwrite), ("--yes", bool(getattr(args, "yes", False)))):
            if on:
                raise UsageError(f"{opt} does nothing without --samples N (the nominal trace "
                                 "flies no Monte Carlo samples)")
    else:
        runstore.check_samples(int(samples))
    if overwrite and out is None:
        raise UsageError("--overwrite needs --out DIR (the folder whose run it replaces)")
    if overwrite and resume:
        raise UsageError("--overwrite and --resume: give one (replace the run in --out DIR, or "
                         "continue it)")
    if getattr(args, "seed", None) is None:
        args.seed = 0


def run(scenario, args) -> CommandResult:
    """The command on parsed arguments (``every_s``, ``drag``, ``samples``, ``seed``, ``chunk``,
    ``out``)."""
    t_start = time.perf_counter()
    _check_options(args)
    seed = int(args.seed)
    if not 0 <= seed < 2**63:
        raise UsageError(f"--seed must be in [0, 2**63), got {seed}")
    every_s, drag = float(args.every_s), bool(args.drag)
    p = scenario.params()
    staged = scenario.solver.model.vehicle != "seed"
    if staged:
        if getattr(args, "resume", False):
            raise UsageError("--resume: a staged vehicle's corridor keeps no chunks to resume "
                             "(run it again)")
        burnout_s = float(stage_burnouts_s(scenario)[-1])
    else:
        burnout_s = float(p.fuel_mass_kg) / float(p.mass_flow_kgps)
    if burnout_s / every_s > 1e6:
        raise UsageError(f"--every-s {every_s:g} gives more than a million cut times before "
                         f"burnout at {burnout_s:.3f} s")
    out = Path(args.out) if args.out is not None else None
    resume = bool(getattr(args, "resume", False))
    check = run_check(getattr(args, "check", None))
    trace_check = "off" if check == "off" else "estimate"  # one small batch: always the estimate
    trace = iip_trace(scenario, every_s, drag, check=trace_check)
    points = trace.points()
    counts: dict = {}
    for q in points:
        counts[q["status"]] = counts.get(q["status"], 0) + 1
    doc = {"scenario": scenario.source, "every_s": every_s, "drag": drag,
           "earth": scenario.earth, "burnout_time_s": burnout_s,
           "n_points": len(points), "status_counts": counts,
           "check": check_block(trace_check, counts.get("inaccurate", 0)), "points": points}
    cor = record = None
    if args.samples is not None:
        n = int(args.samples)
        if n * len(points) > MAX_CORRIDOR_FLIGHTS:
            raise UsageError(f"--samples {n:,}: {n * len(points):,} flights ({n:,} samples x "
                             f"{len(points)} cut times), more than {MAX_CORRIDOR_FLIGHTS:,} (the "
                             "corridor holds every impact point in memory): fewer samples or a "
                             "larger --every-s")
        store, chunk = None, args.chunk
        if out is not None and not staged:  # the chunks are kept, for --resume
            rows = n * len(points)
            store, chunk, record = runstore.prepare_run_store(
                out, scenario, n, seed, args.chunk, resume, min(rows, 8192), command="iip",
                outputs=("iip.json",), extra={"every_s": (every_s, "--every-s"),
                                              "drag": (drag, "--drag"),
                                              "check": (getattr(args, "check", "estimate"),
                                                        "--check")}, rows=rows,
                overwrite=bool(getattr(args, "overwrite", False)),
                arguments=runstore.run_arguments(args))
            if resume:
                print(runstore.resume_line(out, runstore.finished_count(out, rows, chunk), rows,
                                           "flights (sample x cut time)"),
                      file=sys.stderr, flush=True)
        guard = runstore.long_run_guard(n, "flights", out, bool(getattr(args, "yes", False)))
        cor = iip_corridor(scenario, n, seed, every_s, drag, chunk=None if staged else chunk,
                           store=store, guard=guard, check=check)
        doc["corridor"] = corridor_dict(cor)
        if record is not None:
            record["complete"] = True
            write_json(out / "run.json", record)
    files = []
    if out is not None:
        launch = (float(p.latitude_deg), float(p.longitude_deg))
        files = write_iip_files(out, trace, _ground_track(scenario), cor, launch) + ["iip.json"]
        doc["files"] = files
    doc["elapsed_s"] = time.perf_counter() - t_start
    if out is not None:
        write_json(out / "iip.json", doc)
    cor_doc = doc.get("corridor") or {}
    n_flights = int(cor_doc.get("n_samples") or 0) * len(points)
    return CommandResult(json=doc, text=_text_report(doc), exit_code=0,
                         files=[str(out / f) for f in files] if out is not None else [],
                         warnings=check_warnings(doc["check"], len(points), "nominal cut flights")
                         + check_warnings(cor_doc.get("check"), n_flights,
                                          "corridor flights (sample x cut time)"))
