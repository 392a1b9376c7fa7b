"""``rocketjax footprint``: the Monte Carlo and/or linear-covariance landing footprint.

With ``--out DIR`` the run keeps ``DIR/run.json`` (its arguments and the scenario's hash) and its
finished chunks under ``DIR/chunks``, so ``--resume`` completes an interrupted run identically.
"""

from __future__ import annotations

import json
import math
import time
from pathlib import Path

import jax

from ..footprint import METHODS, monte_carlo
from ..io.jsonfile import remove_stale_temporaries, write_json
from ..io.products import write_footprint_files
from ..runner import ChunkStore, default_chunk, sample_names
from ..scenario import scenario_hash
from .shell import CommandResult, UsageError, positive_int

__all__ = ["NAME", "HELP", "DESCRIPTION", "add_arguments", "run"]

NAME = "footprint"
HELP = "Monte Carlo / linear-covariance landing footprint"
DESCRIPTION = ("The landing footprint under the scenario's [dispersion]: Monte Carlo samples "
               "(sample i depends only on the seed and i) and/or the linear-covariance footprint "
               "of one exact Jacobian. --out DIR writes samples.csv, summary.json, "
               "footprint.png, histograms.png, footprint.kml/.geojson, run.json and chunks/ "
               "(what --resume continues from).")


def add_arguments(p) -> None:
    p.add_argument("--samples", metavar="N", type=positive_int("--samples"), default=10000,
                   help="Monte Carlo samples")
    p.add_argument("--seed", metavar="S", type=int, default=0,
                   help="seed of the draws, 0 <= S < 2**63; sample i depends only on (S, i)")
    p.add_argument("--chunk", metavar="C", type=positive_int("--chunk"), default=None,
                   help="samples per chunk, the unit of --resume and of the progress lines; the "
                        "results do not depend on it (default: 4 x 1,024 per device, at most N)")
    p.add_argument("--method", choices=METHODS, default="mc",
                   help="mc: Monte Carlo; linear: linear covariance from one exact Jacobian at "
                        "the mean inputs; both: side by side")
    p.add_argument("--resume", action="store_true",
                   help="continue an interrupted run in --out DIR with the same arguments "
                        "(finished chunks are loaded, the rest flown)")


def _prepare_store(out: Path, scenario, n, seed, chunk_arg, resume, devices):
    """Validate or start ``run.json`` and the chunk store. Returns (store, chunk, record).

    Temporary files that a killed run left behind (``.samples.csv.tmpPID`` and the like, of
    processes no longer running) are removed first."""
    remove_stale_temporaries(out, ("samples.csv", "summary.json", "run.json"))
    remove_stale_temporaries(out / "chunks", ("chunk_*.npz",))
    run_path = out / "run.json"
    record = {"command": "footprint", "format": 1, "n_samples": int(n), "seed": int(seed),
              "scenario_sha256": scenario_hash(scenario), "scenario_source": scenario.source,
              "dispersed": list(sample_names(scenario.dispersion))}
    if resume:
        if not run_path.exists():
            raise UsageError(f"--resume: no run to resume in {out} (no run.json)")
        try:
            old = json.loads(run_path.read_text())
        except (OSError, ValueError):
            raise UsageError(f"--resume: {run_path} is unreadable") from None
        if old.get("command") != "footprint" or old.get("format") != 1:
            raise UsageError(f"--resume: {run_path} is not a footprint run")
        for key, opt in (("n_samples", "--samples"), ("seed", "--seed")):
            if old.get(key) != record[key]:
                raise UsageError(f"--resume: {opt} {record[key]} differs from the run in {out} "
                                 f"({opt} {old.get(key)})")
        if old.get("scenario_sha256") != record["scenario_sha256"]:
            raise UsageError(f"--resume: the scenario differs from the one of the run in {out}")
        chunk = old.get("chunk")
        if chunk_arg is not None and chunk_arg != chunk:
            raise UsageError(f"--resume: --chunk {chunk_arg} differs from the run in {out} "
                             f"(--chunk {chunk})")
        store = ChunkStore(out)
        record["chunk"] = chunk
    else:
        chunk = default_chunk(n, devices) if chunk_arg is None else int(chunk_arg)
        chunk = max(1, min(chunk, n))
        store = ChunkStore(out)
        store.clear()
        record["chunk"] = chunk
    record["complete"] = False
    write_json(run_path, record)
    return store, chunk, record


def _text_report(doc) -> str:
    L = []
    L.append(f"Landing footprint: {doc['scenario']}  (method {doc['method']}, seed {doc['seed']})")
    nom = doc.get("nominal") or {}
    if nom.get("landing_lat_deg") is not None:
        L.append(f"  nominal landing        {nom['landing_lat_deg']:.6f} N  "
                 f"{nom['landing_lon_deg']:.6f} E  range {nom['range_km']:.3f} km")
    if doc["n_samples"]:
        counts = ", ".join(f"{k} {v}" for k, v in doc["status_counts"].items() if v)
        L.append(f"  samples                {doc['n_samples']:,} ({counts})")
        if doc.get("mean_lat_deg") is not None:
            L.append(f"  mean landing           {doc['mean_lat_deg']:.6f} N  "
                     f"{doc['mean_lon_deg']:.6f} E")
            c = doc["cov_en_km2"]
            L.append(f"  cov east/north [km^2]  [[{c[0][0]:.6g}, {c[0][1]:.6g}], "
                     f"[{c[1][0]:.6g}, {c[1][1]:.6g}]]")
            L.append("  ellipses (Monte Carlo)  sigma  prob     semi-major   semi-minor   "
                     "orientation")
            for el in doc["ellipses"]:
                L.append(f"                          {el['sigma']}   {el['probability']:.4f}  "
                         f"{el['semi_major_km']:9.3f} km  {el['semi_minor_km']:9.3f} km  "
                         f"{el['orientation_deg']:7.2f} deg")
            b = doc["bootstrap"]
            if b:
                L.append(f"  1-sigma semi-axes, bootstrap 95 %: major "
                         f"[{b['semi_major_km_95'][0]:.3f}, {b['semi_major_km_95'][1]:.3f}] km, "
                         f"minor [{b['semi_minor_km_95'][0]:.3f}, {b['semi_minor_km_95'][1]:.3f}]"
                         " km")
            L.append(f"  CEP50 {doc['cep50_km']:.3f} km   R90 {doc['r90_km']:.3f} km   "
                     f"R95 {doc['r95_km']:.3f} km")
            pc = doc["percentiles"]
            for k, unit in (("apogee_km", "km"), ("max_q_pa", "Pa"), ("flight_time_s", "s"),
                            ("range_km", "km")):
                v = pc[k]
                L.append(f"  {k:<22} 5 % {v['5']:.6g}  50 % {v['50']:.6g}  "
                         f"95 % {v['95']:.6g} {unit}")
        else:
            L.append("  fewer than 3 samples landed: no footprint statistics")
    lin = doc.get("linear")
    if lin is not None:
        if lin.get("ellipses"):
            L.append(f"  linear covariance (Jacobian at the mean inputs), centre "
                     f"{lin['mean_lat_deg']:.6f} N {lin['mean_lon_deg']:.6f} E")
            for el in lin["ellipses"]:
                L.append(f"                          {el['sigma']}   {el['probability']:.4f}  "
                         f"{el['semi_major_km']:9.3f} km  {el['semi_minor_km']:9.3f} km  "
                         f"{el['orientation_deg']:7.2f} deg")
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
    if doc.get("flights_per_s"):
        L.append(f"  {doc['flights_per_s']:.0f} flights/s (compilation {doc['compile_s']:.2f} s "
                 f"excluded), {doc['n_devices']} device(s), chunk {doc['chunk']}")
    L.append(f"  elapsed {doc['elapsed_s']:.2f} s")
    if doc.get("files"):
        L.append(f"  files: {', '.join(doc['files'])}")
    return "\n".join(L) + "\n"


def run(scenario, args) -> CommandResult:
    """The command on parsed arguments (``samples``, ``seed``, ``chunk``, ``method``,
    ``resume``, ``out``)."""
    t_start = time.perf_counter()
    method, n, seed = args.method, int(args.samples), int(args.seed)
    chunk_arg, resume = args.chunk, bool(args.resume)
    out = Path(args.out) if args.out is not None else None
    if not 0 <= seed < 2**63:
        raise UsageError(f"--seed must be in [0, 2**63), got {seed}")
    if resume and out is None:
        raise UsageError("--resume needs --out DIR (the directory of the interrupted run)")
    if resume and method == "linear":
        raise UsageError("--resume: --method linear has no Monte Carlo run to resume")
    devices = jax.devices()
    store = record = None
    chunk = chunk_arg
    if out is not None and method != "linear":
        store, chunk, record = _prepare_store(out, scenario, n, seed, chunk_arg, resume, devices)
    result = monte_carlo(scenario, n, seed, method, chunk=chunk, store=store,
                         progress=getattr(args, "progress", None), devices=devices)
    doc = result.to_dict()
    files = []
    if out is not None:
        if record is not None:
            record["complete"] = True
            write_json(out / "run.json", record)
        files = write_footprint_files(result, out) + ["summary.json"]
        doc["files"] = files
    doc["elapsed_s"] = time.perf_counter() - t_start
    if out is not None:
        write_json(out / "summary.json", doc)
    return CommandResult(json=doc, text=_text_report(doc), exit_code=0,
                         files=[str(out / f) for f in files] if out is not None else [])
