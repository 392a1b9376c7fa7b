"""``rocketjax footprint``: the Monte Carlo and/or linear-covariance landing footprint.

With ``--out DIR`` the run keeps ``DIR/run.json`` (its arguments, the scenario's hash and the
SHA-256 of every file the scenario read) and its finished chunks under ``DIR/chunks``, so
``--resume`` completes an interrupted run identically.
"""

from __future__ import annotations

import math
import sys
import time
from pathlib import Path

import jax
import numpy as np

from rocketjax.analysis import footprint_stats
from rocketjax.analysis.footprint import METHODS, monte_carlo, run_estimate
from rocketjax.analysis.runner import default_chunk, sample_names
from rocketjax.cli import distributed, risk, runstore
from rocketjax.cli.latlon import latlon_text
from rocketjax.cli.runstore import prepare_run_store
from rocketjax.cli.shell import (
    CommandResult,
    UsageError,
    add_check_argument,
    check_lines,
    check_warnings,
    open_probability,
    positive_int,
)
from rocketjax.io import products
from rocketjax.io.jsonfile import write_json
from rocketjax.io.products import write_footprint_files

__all__ = ["NAME", "HELP", "DESCRIPTION", "add_arguments", "run", "estimate_warnings",
           "prepare_run_store"]

NAME = "footprint"
LONG_RUN_SAMPLES = 1_000_000  # runs of at least this many samples state their cost up front
DEFAULT_SAMPLES = 10_000
HELP = "Monte Carlo / linear-covariance landing footprint"
DESCRIPTION = ("The landing footprint under the scenario's [dispersion]: Monte Carlo samples "
               "(sample i depends only on the seed and i) and/or the linear-covariance footprint "
               "of one exact Jacobian. --out DIR writes samples.csv, summary.json, "
               "footprint.png, histograms.png, footprint.kml/.geojson, run.json and chunks/ "
               "(what --resume continues from). --zones FILE adds the impact probability of "
               "each hazard zone; --probability P the ellipses holding P.")


def add_arguments(p) -> None:
    p.add_argument("--samples", metavar="N", type=positive_int("--samples"), default=None,
                   help=f"Monte Carlo samples, at most {runstore.MAX_SAMPLES:,} (default: "
                        f"{DEFAULT_SAMPLES})")
    p.add_argument("--seed", metavar="S", type=int, default=None,
                   help="seed of the draws, 0 <= S < 2**63; sample i depends only on (S, i) "
                        "(default: 0)")
    p.add_argument("--chunk", metavar="C", type=positive_int("--chunk"), default=None,
                   help="samples per chunk, the unit of --resume and of the progress lines; the "
                        "results do not depend on it (default: 4 x 1,024 per device, at most N)")
    p.add_argument("--method", choices=METHODS, default="mc",
                   help="mc: Monte Carlo; linear: linear covariance from one exact Jacobian at "
                        "the mean inputs; both: side by side")
    p.add_argument("--resume", action="store_true",
                   help="continue an interrupted run in --out DIR with the same arguments "
                        "(finished chunks are loaded, the rest flown)")
    add_check_argument(p)
    runstore.add_arguments(p)
    add_range_safety_arguments(p)
    risk.add_arguments(p)  # --population, --rare (cli.risk)
    distributed.add_arguments(p)


def add_range_safety_arguments(p) -> None:
    """``--zones FILE`` and ``--probability P`` (repeatable)."""
    p.add_argument("--zones", metavar="FILE", default=None,
                   help="GeoJSON FeatureCollection of Polygon/MultiPolygon hazard zones (lon, "
                        "lat; a 'name' property each): per zone the Monte Carlo impacts inside "
                        "with their exact 95 %% interval, and the linear-covariance probability")
    p.add_argument("--probability", metavar="P", type=open_probability("--probability"),
                   action="append", default=None,
                   help="add the Gaussian ellipse holding probability P, 0 < P < 1 (repeatable, "
                        "e.g. --probability 0.99 --probability 0.999), for Monte Carlo and "
                        "linear alike (default: the 1, 2, 3-sigma ellipses only)")


def load_zone_file(args):
    """The zones of ``--zones`` (None without it); a bad file is a one-line UsageError."""
    if getattr(args, "zones", None) is None:
        return None
    from rocketjax.analysis.zones import ZoneFileError, load_zones

    try:
        return load_zones(args.zones)
    except ZoneFileError as e:
        raise UsageError(f"--zones {e}") from None


def with_probabilities(result, probabilities):
    """The result with the ellipses of ``probabilities`` appended to its Monte Carlo and linear
    ellipse lists (``zones.with_probability_ellipses``); the result itself without any."""
    if not probabilities:
        return result
    import dataclasses

    from rocketjax.analysis.zones import with_probability_ellipses

    stats = dict(result.statistics)
    stats["ellipses"] = with_probability_ellipses(stats.get("ellipses"), probabilities)
    lin = result.linear
    if lin is not None and lin.get("ellipses"):
        lin = {**lin, "ellipses": with_probability_ellipses(lin["ellipses"], probabilities)}
    bodies = None
    if result.bodies is not None:  # every body's Monte Carlo and linear ellipses alike
        bodies = []
        for b in result.bodies:
            b = {**b, "ellipses": with_probability_ellipses(b.get("ellipses"), probabilities)}
            if b.get("linear") and b["linear"].get("ellipses"):
                b["linear"] = {**b["linear"], "ellipses": with_probability_ellipses(
                    b["linear"]["ellipses"], probabilities)}
            bodies.append(b)
    return dataclasses.replace(result, statistics=stats, linear=lin, bodies=bodies)


def zone_rows(result, zones):
    """The JSON ``zones`` of a footprint (``zones.zone_table``): every sample with a ground
    impact point counts where it hit, those without a trustworthy one (not flown, non-finite,
    step limit, inaccurate: ``common.untrustworthy``; an orbit or no lift-off is outside) are
    unknown; the linear Gaussian is the result's, or computed here
    when the method had none. Runs past the samples kept in memory count the kept ones (the
    table says so in ``zones_subsample``).

    The rows come per body, each with ``body``: the payload's first (in zone order, their keys
    and values those of a scenario without spent stages), then each spent stage's (its own
    impacts and its own linear Gaussian), then, with spent stages, ``any``
    (``zones.any_body_zone_table``: inside when any body hit inside)."""
    from rocketjax.analysis.footprint import body_outputs
    from rocketjax.analysis.linear import linear_footprint
    from rocketjax.analysis.zones import any_body_zone_table, zone_table
    from rocketjax.core.common import has_impact_point, untrustworthy
    from rocketjax.core.params import body_names

    names = body_names(result.scenario.solver.model) or ("payload",)
    lin = result.linear
    bodies_lin = [(b.get("linear") if b.get("linear") is not None else None)
                  for b in (result.bodies or [])[1:]]
    if lin is None or (len(names) > 1 and any(b is None for b in bodies_lin)):
        fresh = linear_footprint(result.scenario, result.scenario.solver, bodies=True)
        bodies_lin = fresh.pop("_bodies", [None] * (len(names) - 1))
        lin = fresh if lin is None else lin
    arrays = []
    n = 0
    for name in names:
        if result.samples is not None:
            o = body_outputs(result.samples.outputs, name)
            status = np.asarray(o["status"])
            lat, lon = o["landing_lat_deg"], o["landing_lon_deg"]
            n = len(status)
        else:
            status, lat, lon, n = np.zeros(0, np.int32), np.zeros(0), np.zeros(0), 0
        impact = has_impact_point(status)
        arrays.append((lat, lon, impact, untrustworthy(status)))
    earth = result.scenario.earth
    rows = []
    for b, (name, arr) in enumerate(zip(names, arrays)):
        table = zone_table(zones, *arr, n, lin if b == 0 else bodies_lin[b - 1], earth=earth)
        rows += [{"name": r["name"], "body": name, **r} for r in table]
    if len(names) > 1:
        rows += [{"name": r["name"], "body": "any", **r}
                 for r in any_body_zone_table(zones, arrays, n)]
    return rows


def payload_zone_rows(rows):
    """The payload's rows of a JSON ``zones`` table (zone order)."""
    return None if rows is None else [r for r in rows if r.get("body", "payload") == "payload"]


def zone_lines(doc) -> list[str]:
    """The text report's lines of the zones table (none without zones); a ``body`` column when
    the rows come for several bodies."""
    rows = doc.get("zones")
    if rows is None:
        return []
    n = doc.get("zones_n_samples", doc["n_samples"])
    several = any(z.get("body", "payload") != "payload" for z in rows)
    body_head = f"{'body':<12} " if several else ""
    L = [f"  zones ({n:,} samples; 95 % Clopper-Pearson interval with the {rows[0]['n_unknown']:,}"
         " unknown impact(s) outside for the low and inside for the high bound)"
         if rows else "  zones: none",
         f"    {'zone':<24} {body_head}{'inside':>9} {'p_inside':>10} {'95 % interval':>23} "
         f"{'linear':>10}"]
    if several:
        L[0] = (f"  zones ({n:,} samples, per body and any body; 95 % Clopper-Pearson interval "
                "with each row's unknown impacts outside for the low and inside for the high "
                "bound)")
    for z in rows:
        z = {**z, **z.get("mc", {})}  # --rare: the Monte Carlo counts here (cli.risk)
        p = "n/a" if z["p_inside"] is None else f"{z['p_inside']:.6f}"
        lin = "n/a" if z["p_inside_linear"] is None else f"{z['p_inside_linear']:.6f}"
        body = f"{z.get('body', 'payload')[:12]:<12} " if several else ""
        L.append(f"    {z['name'][:24]:<24} {body}{z['n_inside']:>9,} {p:>10} "
                 f"[{z['ci95_low']:.6f}, {z['ci95_high']:.6f}] {lin:>10}")
    return L


def _prepare_store(out: Path, scenario, n, seed, chunk_arg, resume, devices, args, files):
    """Validate or start ``run.json`` and the chunk store. Returns (store, chunk, record)."""
    return prepare_run_store(out, scenario, n, seed, chunk_arg, resume,
                             default_chunk(n, devices), command="footprint",
                             outputs=("samples.csv", "summary.json"),
                             overwrite=bool(getattr(args, "overwrite", False)),
                             arguments=runstore.run_arguments(args), files=files,
                             extra={"check": (getattr(args, "check", "estimate"), "--check")})


_PERCENTILE_ROWS = (("apogee_km", "km", 1.0, "{:12.3f}"), ("max_q_pa", "kPa", 1e-3, "{:12.3f}"),
                    ("flight_time_s", "s", 1.0, "{:12.2f}"), ("range_km", "km", 1.0, "{:12.3f}"))
_ELLIPSE_HEAD = ("                          sigma  prob     semi-major   semi-minor   orientation "
                 "(major axis, clockwise from north)")


def _ellipse_rows(ellipses):
    return [f"                          {el['sigma']:<5.4g}  {el['probability']:.4f}  "
            f"{el['semi_major_km']:9.3f} km  {el['semi_minor_km']:9.3f} km  "
            f"{el['orientation_deg']:7.2f} deg" for el in ellipses]


def _text_report(doc) -> str:
    L = []
    mc = doc["method"] != "linear"
    head = f"Landing footprint: {doc['scenario']}  (method {doc['method']}"
    L.append(head + (f", seed {doc['seed']})" if mc else ": linear covariance, no samples)"))
    nom = doc.get("nominal") or {}
    if nom.get("landing_lat_deg") is not None:
        L.append(f"  nominal landing        "
                 f"{latlon_text(nom['landing_lat_deg'], nom['landing_lon_deg'], '  ')}  "
                 f"range {nom['range_km']:.3f} km")
    elif nom.get("status"):
        L.append(f"  nominal flight         {nom['status']}: no landing point")
    if doc["n_samples"]:
        counts = ", ".join(f"{k} {v:,}" for k, v in doc["status_counts"].items() if v)
        L.append(f"  samples                {doc['n_samples']:,} ({counts})")
        if doc.get("mean_lat_deg") is not None:
            L.append(f"  mean landing           "
                     f"{latlon_text(doc['mean_lat_deg'], doc['mean_lon_deg'], '  ')}")
            c = doc["cov_en_km2"]
            L.append(f"  cov east/north [km^2]  [[{c[0][0]:.6g}, {c[0][1]:.6g}], "
                     f"[{c[1][0]:.6g}, {c[1][1]:.6g}]]")
            L.append("  ellipses (Monte Carlo, about the mean)")
            L.append(_ELLIPSE_HEAD)
            L += _ellipse_rows(doc["ellipses"])
            L += containment_lines(doc)
            b = doc["bootstrap"]
            if b:
                L.append(f"  1-sigma semi-axes, bootstrap 95 %: major "
                         f"[{b['semi_major_km_95'][0]:.3f}, {b['semi_major_km_95'][1]:.3f}] km, "
                         f"minor [{b['semi_minor_km_95'][0]:.3f}, {b['semi_minor_km_95'][1]:.3f}]"
                         " km")
            L.append(f"  CEP50 {doc['cep50_km']:.3f} km   R90 {doc['r90_km']:.3f} km   "
                     f"R95 {doc['r95_km']:.3f} km  (distance from the mean landing)")
            pc = doc["percentiles"]
            L.append(f"  {'landed samples':<22}{'5 %':>12}{'50 %':>12}{'95 %':>12}")
            for k, unit, scale, spec in _PERCENTILE_ROWS:
                v = pc[k]
                cells = ["n/a".rjust(12) if v[q] is None else spec.format(v[q] * scale)
                         for q in ("5", "50", "95")]
                name = ("max_q" if k == "max_q_pa" else k.rsplit("_", 1)[0]) + f" [{unit}]"
                L.append(f"  {name:<22}" + "".join(cells))
            sub = doc.get("subsample")
            if sub:
                L.append(f"  CEP50/R90/R95, percentiles and bootstrap from {sub['what']} "
                         f"({sub['n_landed']:,} landed); counts, mean and covariance from all "
                         f"{doc['n_samples']:,}")
        else:
            L.append("  fewer than 3 samples landed: no footprint statistics")
    lin = doc.get("linear")
    if lin is not None:
        if lin.get("ellipses"):
            L.append(f"  linear covariance (Jacobian at the mean inputs), centre "
                     f"{latlon_text(lin['mean_lat_deg'], lin['mean_lon_deg'])}")
            L.append(_ELLIPSE_HEAD)
            L += _ellipse_rows(lin["ellipses"])
            L.append(f"  linear CEP50 {lin['cep50_km']:.3f} km   R90 {lin['r90_km']:.3f} km   "
                     f"R95 {lin['r95_km']:.3f} km")
            d = doc.get("linear_vs_mc")
            if d:
                L.append(f"  linear - MC: semi-major {100 * d['semi_major_rel']:+.2f} %, "
                         f"semi-minor {100 * d['semi_minor_rel']:+.2f} %, orientation "
                         f"{d['orientation_deg']:+.2f} deg, centre offset "
                         f"{math.hypot(*d['centre_offset_en_km']):.3f} km "
                         f"({d['centre_offset_in_sigma']:.3f} sigma)")
            L.append("  variance budget (share of trace of the linear landing covariance; "
                     "correlation cross terms split evenly)")
            for v in doc["variance_budget"]:
                L.append(f"    {v['input']:<22} {100 * v['share']:7.2f} %   alone "
                         f"{v['sigma_alone_km']:.4g} km (1 sigma)")
        else:
            L.append(f"  linear covariance: {lin.get('error')}")
        if lin.get("excluded_inputs"):  # an ensemble member has no derivative
            L.append(f"  linear covariance leaves out {', '.join(lin['excluded_inputs'])} (no "
                     "derivative; it flies member 0); the Monte Carlo footprint draws it")
    L += body_lines(doc)
    est = doc.get("error_estimate")
    if est is not None:
        n_est = len(est["samples"])
        if not n_est:
            L.append("  error estimate: no landed sample to re-fly at half the steps")
        elif est["landing_error_estimate_m"] is None:
            L.append(f"  error estimate: sample(s) {est['not_landing_at_half_steps']} do not "
                     "land at half the steps: the integration is not to be trusted")
        else:
            L.append(f"  error estimate (the first {n_est} landed samples at half the steps): "
                     f"largest landing {est['landing_error_estimate_m']:.3g} m "
                     f"(goal {est['goal_landing_m']:g} m)")
    L += check_lines(doc.get("check"), "samples")
    L += zone_lines(doc)
    if doc.get("map_points_left_out"):
        L.append(f"  footprint.kml/.geojson: the {doc['n_samples']:,} sample points are left out "
                 f"(written for runs of at most {doc['map_points_max']:,} samples)")
    if doc.get("n_resumed"):
        L.append(f"  resumed: {doc['n_resumed']:,} samples loaded from the run's finished chunks, "
                 f"{doc['n_samples'] - doc['n_resumed']:,} flown now")
    if doc.get("flights_per_s"):
        L.append(f"  {doc['flights_per_s']:.0f} flights/s (compilation {doc['compile_s']:.2f} s "
                 f"excluded), {doc['n_devices']} device(s), chunk {doc['chunk']}")
    L.append(f"  elapsed {doc['elapsed_s']:.2f} s")
    if doc.get("files"):
        L.append(f"  files: {', '.join(doc['files'])}")
    return "\n".join(L) + "\n"


def body_lines(doc) -> list[str]:
    """The text report's lines of the spent stages' footprints (none without spent stages)."""
    spent = (doc.get("bodies") or [])[1:]
    if not spent:
        return []
    L = ["  spent stages (each one's impact points; 1-sigma semi-axes of its Monte Carlo ellipse)"]
    for b in spent:
        counts = ", ".join(f"{k} {v:,}" for k, v in (b.get("status_counts") or {}).items() if v)
        head = f"    {b['name'][:12]:<12}"
        lines = []
        if b.get("mean_lat_deg") is not None:
            el = b["ellipses"][0]
            lines.append(f" {latlon_text(b['mean_lat_deg'], b['mean_lon_deg'])}  "
                         f"{el['semi_major_km']:.3f} x {el['semi_minor_km']:.3f} km "
                         f"({el['orientation_deg']:.1f} deg)  CEP50 {b['cep50_km']:.3f} km  R95 "
                         f"{b['r95_km']:.3f} km  ({counts})")
        elif doc.get("n_samples"):
            lines.append(f" fewer than 3 impacts: no footprint statistics ({counts})")
        lin = b.get("linear") or {}
        if lin.get("cep50_km") is not None:
            lines.append(f" linear: {latlon_text(lin['mean_lat_deg'], lin['mean_lon_deg'])}  "
                         f"{lin['ellipses'][0]['semi_major_km']:.3f} x "
                         f"{lin['ellipses'][0]['semi_minor_km']:.3f} km  CEP50 "
                         f"{lin['cep50_km']:.3f} km")
        elif lin.get("error"):
            lines.append(f" linear: {lin['error']}")
        L += [(head if i == 0 else " " * len(head)) + text for i, text in enumerate(lines)]
    return L


def _size(b: float) -> str:
    for unit, scale in (("TB", 1e12), ("GB", 1e9), ("MB", 1e6)):
        if b >= scale:
            return f"{b / scale:.1f} {unit}"
    return f"{b / 1e3:.0f} kB"


def _cost_line(n: int, n_dispersed: int, store: bool, n_spent: int = 0) -> str:
    """What a long run will hold, said before it starts (its time follows the first chunks)."""
    est = run_estimate(n, n_dispersed, store, n_spent)
    text = (f"rocketjax: footprint of {n:,} samples: memory about "
            f"{_size(est['memory_bytes'])} at most")
    if n > footprint_stats.SUBSAMPLE_MAX:
        text += (f" (past the first {footprint_stats.SUBSAMPLE_MAX:,} samples only sums are "
                 "kept: counts, mean and covariance stay exact; quantiles, percentiles and "
                 "bootstrap come from those first samples)")
    if store:
        text += f"; disk about {_size(est['disk_bytes'])} for chunks/ and samples.csv"
    return text + "; the time left follows the first chunks"


def containment_lines(doc) -> list[str]:
    """The text line of the ellipses' containment: the share of the landed samples inside the 1,
    2 and 3-sigma Monte Carlo ellipses beside their nominal probabilities."""
    c = doc.get("containment")
    if not c:
        return []
    cells = ", ".join(f"{r['sigma']:g}-sigma {100 * r['empirical']:.1f} % "
                      f"({'nominal ' if r is c['rows'][0] else ''}{100 * r['nominal']:.1f})"
                      for r in c["rows"])
    return [f"  inside the ellipses    {cells} of the landed samples"]


def containment_warnings(doc) -> list[str]:
    """The one-line warning when an ellipse's share of the landed samples is more than
    ``footprint_stats.CONTAINMENT_WARN_POINTS`` points off its nominal probability (and more
    than ``CONTAINMENT_WARN_SIGMA`` binomial standard errors: not the noise of few samples)."""
    c = doc.get("containment")
    if not c or not c.get("poor"):
        return []
    cells = ", ".join(f"{100 * r['empirical']:.1f} % inside the {r['sigma']:g}-sigma ellipse "
                      f"(nominal {100 * r['nominal']:.1f} %)" for r in c["rows"])
    return [f"the Gaussian ellipses describe the landing scatter poorly: {cells}; the scatter "
            "is not Gaussian (read CEP50/R90/R95 and the samples instead)"]


def estimate_warnings(doc) -> list[str]:
    """The one-line warning when the footprint's landing error estimate exceeds its goal."""
    est = doc.get("error_estimate")
    advice = ("finer [solver] settings (e.g. a smaller time_scale_fraction or more "
              "powered_steps) bring it down")
    if not est or not est["samples"]:
        return []
    if est["landing_error_estimate_m"] is None:
        return [f"sample(s) {est['not_landing_at_half_steps']} do not land when flown at half "
                f"the steps: the integration is not to be trusted; {advice}"]
    if est["landing_error_estimate_m"] > est["goal_landing_m"]:
        return [f"the integrator's landing error estimate is {est['landing_error_estimate_m']:.3g}"
                f" m (largest over the first {len(est['samples'])} landed samples), above the "
                f"{est['goal_landing_m']:g} m goal: {advice}"]
    return []


def check_options(args) -> None:
    """Options that do nothing in the combination given, and out-of-range ones, are bad input;
    fills in the defaults of ``samples`` (10,000) and ``seed`` (0)."""
    linear = getattr(args, "method", "mc") == "linear"
    out = getattr(args, "out", None)
    given = [("--samples", getattr(args, "samples", None) is not None),
             ("--seed", getattr(args, "seed", None) is not None),
             ("--chunk", getattr(args, "chunk", None) is not None),
             ("--resume", bool(getattr(args, "resume", False))),
             ("--overwrite", bool(getattr(args, "overwrite", False))),
             ("--yes", bool(getattr(args, "yes", False)))]
    if linear:
        for opt, on in given:
            if on:
                raise UsageError(f"{opt} does nothing with --method linear (no Monte Carlo "
                                 "samples are flown)")
    if getattr(args, "resume", False) and out is None:
        raise UsageError("--resume needs --out DIR (the directory of the interrupted run)")
    if getattr(args, "distributed_timeout", None) is not None and not distributed.requested(args):
        raise UsageError("--distributed-timeout does nothing without a multi-process run "
                         "(--num-processes N --process-id I --coordinator HOST:PORT, or "
                         "--distributed)")
    if getattr(args, "overwrite", False) and out is None:
        raise UsageError("--overwrite needs --out DIR (the folder whose run it replaces)")
    if getattr(args, "overwrite", False) and getattr(args, "resume", False):
        raise UsageError("--overwrite and --resume: give one (replace the run in --out DIR, or "
                         "continue it)")
    if getattr(args, "samples", None) is None:
        args.samples = DEFAULT_SAMPLES
    if getattr(args, "seed", None) is None:
        args.seed = 0
    runstore.check_samples(int(args.samples))


def run(scenario, args) -> CommandResult:
    """The command on parsed arguments (``samples``, ``seed``, ``chunk``, ``method``,
    ``resume``, ``overwrite``, ``yes``, ``out``; a multi-process run: ``cli.distributed``)."""
    check_options(args)
    cluster = link = None
    if distributed.requested(args):
        if not distributed.in_child():  # the command watches a child that does the work
            return distributed.supervise(args, distributed.resolve(args))
        cluster, link = distributed.join(args)
        if cluster.process_id:
            return distributed.run_worker(scenario, args, cluster, link)
    t_start = time.perf_counter()
    method, n, seed = args.method, int(args.samples), int(args.seed)
    chunk_arg, resume = args.chunk, bool(args.resume)
    out = Path(args.out) if args.out is not None else None
    if not 0 <= seed < 2**63:
        raise UsageError(f"--seed must be in [0, 2**63), got {seed}")
    zones = load_zone_file(args)
    files = [] if zones is None else [runstore.file_record("zones", args.zones)]
    risk_run = risk.prepare(args, scenario, zones)  # checked before anything flies
    if getattr(args, "population", None) is not None:
        files.append(runstore.file_record("population", args.population))
    devices = jax.local_devices()
    store = record = None
    chunk = chunk_arg
    if out is not None and method != "linear":
        store, chunk, record = _prepare_store(out, scenario, n, seed, chunk_arg, resume, devices,
                                              args, files)
        if resume:
            print(runstore.resume_line(out, runstore.finished_count(out, n, chunk), n),
                  file=sys.stderr, flush=True)
    if method != "linear" and n >= LONG_RUN_SAMPLES:
        from rocketjax.core.params import body_names

        print(_cost_line(n, len(scenario.dispersion.names()) or 1, store is not None,
                         max(len(body_names(scenario.solver.model)) - 1, 0)),
              file=sys.stderr, flush=True)
    guard = runstore.long_run_guard(n, "flights", out, bool(getattr(args, "yes", False)))
    remote = None
    if cluster is not None:  # process 0 of several: the others fly their share of the chunks
        chunk = max(1, min(chunk or default_chunk(n, devices), n))
        remote = distributed.Coordinator(cluster, link, scenario, n, seed, chunk, method,
                                         sample_names(scenario.dispersion), store, out,
                                         getattr(args, "check", "estimate"))
    result = monte_carlo(scenario, n, seed, method, chunk=chunk, store=store,
                         progress=getattr(args, "progress", None), devices=devices, remote=remote,
                         guard=guard, check=getattr(args, "check", None))
    doc_extra = {}
    if remote is not None:
        remote.finish()
        doc_extra = {"n_processes": cluster.num_processes, "n_devices": jax.device_count()}
    result = with_probabilities(result, getattr(args, "probability", None))
    doc = result.to_dict()
    doc.update(doc_extra)
    if zones is not None:
        doc["zones"] = zone_rows(result, zones)
        if result.samples is not None and result.samples.n_kept < result.samples.n:
            doc["zones_n_samples"] = result.samples.n_kept
            doc["zones_subsample"] = f"the first {result.samples.n_kept:,} samples"
    risk_files, risk_warnings = risk.finish(risk_run, result, doc, zones, out, seed=seed,
                                            chunk=chunk, devices=devices)
    files = []
    if out is not None:
        if record is not None:
            record["complete"] = True
            write_json(out / "run.json", record)
        files = write_footprint_files(result, out, zones=zones,
                                      zone_rows=doc.get("zones")) + risk_files + ["summary.json"]
        doc["files"] = files
    if result.samples is not None and out is not None:
        doc["map_points_max"] = products.MAX_MAP_POINTS
        doc["map_points_left_out"] = result.samples.n > products.MAX_MAP_POINTS
    doc["elapsed_s"] = time.perf_counter() - t_start
    if out is not None:
        write_json(out / "summary.json", doc)
    text = _text_report(doc)
    if risk_run is not None:  # the risk lines before the timing lines
        head, sep, tail = text.partition("  elapsed ")
        text = head + "".join(f"{line}\n" for line in risk.text_lines(doc)) + sep + tail
    return CommandResult(json=doc, text=text, exit_code=0,
                         files=[str(out / f) for f in files] if out is not None else [],
                         warnings=estimate_warnings(doc) + check_warnings(
                             doc.get("check"), int(doc.get("n_samples") or 0), "samples")
                         + containment_warnings(doc)
                         + risk_warnings)
