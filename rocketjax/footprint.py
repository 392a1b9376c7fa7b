"""Landing footprints: the ``rocketjax footprint`` command (Monte Carlo and linear covariance).

:func:`run_footprint` runs the command: it validates the arguments, keeps ``run.json`` and the
chunk store of a resumable run (:func:`scenario_hash`), flies the Monte Carlo samples and the
nominal, computes the statistics and the linear footprint, writes the files and the text report.

The machinery lives in three modules; every public name this module had is still importable from it:

* ``rocketjax.runner``: the chunked, sharded batch running (``run_batches``, ``run_samples``,
  ``BatchFlyer``, ``ChunkStore``, ``RunStats``, ``LANES_PER_DEVICE`` ...) and ``samples.csv``
  (``SamplesCsv``, ``read_samples_csv``, ``OUTPUT_FIELDS``, the ``CSV_*`` columns);
* ``rocketjax.footprint_stats``: the Monte Carlo statistics (``mc_statistics``, ellipses, radial
  quantiles, bootstrap, the east/north projection) and the linear-covariance footprint
  (``linear_footprint``, ``variance_budget``, ``linear_vs_mc``);
* ``rocketjax.footprint_files``: GeoJSON, KML, ``footprint.png`` and ``histograms.png``, and the
  map axes shared with ``rocketjax sweep`` (``is_wide``, ``set_map_axes``).
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import time
from pathlib import Path

import jax
import numpy as np

from .dispersion import STATUS_NAMES
from .footprint_files import (
    MAX_KML_POINTS,
    MAX_PLOT_POINTS,
    add_scale_bar,
    is_wide,
    plot_footprint,
    plot_histograms,
    set_map_axes,
    write_geojson,
    write_kml,
)
from .footprint_stats import (
    BOOTSTRAP_RESAMPLES,
    BOOTSTRAP_SEED,
    CHI2_PROBABILITIES,
    PERCENTILES,
    SIGMAS,
    bootstrap_axes,
    ellipse_axes,
    ellipses,
    gaussian_radial_quantiles,
    linear_vs_mc,
    mc_statistics,
    mean_point,
    radial_quantiles,
    status_counts,
)
from .dispatch import block_size
from .linear import linear_footprint, variance_budget
from .common import (
    DEG,
    R_EARTH_KM,
    from_east_north_km,
    is_landed,
    surface_distance_km,
    to_east_north_km,
)
from .runner import (
    CSV_COLUMNS,
    CSV_INPUT_COLUMNS,
    CSV_OUTPUT_COLUMNS,
    OUTPUT_FIELDS,
    Chunk,
    ChunkStore,
    RunStats,
    SamplesCsv,
    collect_chunks,
    default_chunk,
    fly_rows,
    read_samples_csv,
    run_batches,
    run_samples,
    sample_names,
)

__all__ = [
    "OUTPUT_FIELDS",
    "CSV_INPUT_COLUMNS",
    "CSV_OUTPUT_COLUMNS",
    "CHI2_PROBABILITIES",
    "Chunk",
    "RunStats",
    "ChunkStore",
    "default_chunk",
    "run_batches",
    "run_samples",
    "SamplesCsv",
    "status_counts",
    "mean_point",
    "to_east_north_km",
    "from_east_north_km",
    "ellipse_axes",
    "ellipses",
    "radial_quantiles",
    "gaussian_radial_quantiles",
    "bootstrap_axes",
    "mc_statistics",
    "linear_footprint",
    "variance_budget",
    "scenario_hash",
    "run_footprint",
]

# The public names this module had before the split that are not in ``__all__``: they stay
# importable from here (``rocketjax sweep`` and the tests use some). Listed so that pyflakes counts
# them as used.
_REEXPORTED = (
    CSV_COLUMNS, collect_chunks,
    sample_names, fly_rows, read_samples_csv,
    SIGMAS, BOOTSTRAP_RESAMPLES, BOOTSTRAP_SEED, PERCENTILES, DEG, R_EARTH_KM, linear_vs_mc,
    surface_distance_km,
    MAX_KML_POINTS, MAX_PLOT_POINTS, write_geojson, write_kml, add_scale_bar, is_wide,
    set_map_axes, plot_footprint, plot_histograms,
)


# ---------------------------------------------------------------------------------------------
# The command
# ---------------------------------------------------------------------------------------------


def scenario_hash(scenario) -> str:
    """SHA-256 of the scenario's canonical JSON (``Scenario.to_dict``)."""
    text = json.dumps(scenario.to_dict(), sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()


def _usage(msg):
    from .cli import UsageError
    return UsageError(msg)


def _atomic_write_text(path: Path, text: str) -> None:
    tmp = path.with_name(f".{path.name}.tmp{os.getpid()}")
    with open(tmp, "w") as f:
        f.write(text)
    os.replace(tmp, path)


def _prepare_store(out: Path, scenario, n, seed, chunk_arg, resume, devices):
    """Validate or start ``run.json`` and the chunk store. Returns (store, chunk)."""
    run_path = out / "run.json"
    record = {"command": "footprint", "format": 1, "n_samples": int(n), "seed": int(seed),
              "scenario_sha256": scenario_hash(scenario), "scenario_source": scenario.source,
              "dispersed": list(sample_names(scenario.dispersion))}
    if resume:
        if not run_path.exists():
            raise _usage(f"--resume: no run to resume in {out} (no run.json)")
        try:
            old = json.loads(run_path.read_text())
        except (OSError, ValueError):
            raise _usage(f"--resume: {run_path} is unreadable") from None
        if old.get("command") != "footprint" or old.get("format") != 1:
            raise _usage(f"--resume: {run_path} is not a footprint run")
        for key, opt in (("n_samples", "--samples"), ("seed", "--seed")):
            if old.get(key) != record[key]:
                raise _usage(f"--resume: {opt} {record[key]} differs from the run in {out} "
                             f"({opt} {old.get(key)})")
        if old.get("scenario_sha256") != record["scenario_sha256"]:
            raise _usage(f"--resume: the scenario differs from the one of the run in {out}")
        chunk = old.get("chunk")
        if chunk_arg is not None and chunk_arg != chunk:
            raise _usage(f"--resume: --chunk {chunk_arg} differs from the run in {out} "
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
    _atomic_write_text(run_path, json.dumps(record, indent=2) + "\n")
    return store, chunk, record


def _nominal(scenario, cfg, devices, batch=None):
    """The nominal flight, through the batch function of the Monte Carlo run (no new compile)."""
    base = scenario.params()
    names = sample_names(scenario.dispersion)
    batch = block_size(1, len(devices), fixed=True) if batch is None else batch
    out = fly_rows(base, {k: np.array([float(getattr(base, k))]) for k in names}, cfg,
                   chunk=1, devices=devices, pad_to=batch)
    st = int(out["status"][0])
    return {"status": STATUS_NAMES[st],
            "landing_lat_deg": float(out["landing_lat_deg"][0]) if is_landed(st) else None,
            "landing_lon_deg": float(out["landing_lon_deg"][0]) if is_landed(st) else None,
            "range_km": float(out["range_km"][0]) if is_landed(st) else None,
            "flight_time_s": float(out["flight_time_s"][0]),
            "apogee_km": float(out["apogee_km"][0])}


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


def run_footprint(scenario, args):
    """The ``rocketjax footprint`` command (INTERFACE.md). Returns a ``cli.CommandResult``."""
    from .cli import CommandResult

    t_start = time.perf_counter()
    method = getattr(args, "method", "mc") or "mc"
    n = int(getattr(args, "samples", 10000))
    seed = int(getattr(args, "seed", 0))
    chunk_arg = getattr(args, "chunk", None)
    resume = bool(getattr(args, "resume", False))
    out = getattr(args, "out", None)
    out = Path(out) if out is not None else None
    progress = getattr(args, "progress", None)
    if n <= 0:
        raise _usage(f"--samples must be positive, got {n}")
    if chunk_arg is not None and int(chunk_arg) <= 0:
        raise _usage(f"--chunk must be positive, got {chunk_arg}")
    if not 0 <= seed < 2**63:
        raise _usage(f"--seed must be in [0, 2**63), got {seed}")
    if method not in ("mc", "linear", "both"):
        raise _usage(f"--method must be mc, linear or both, got {method}")
    if resume and out is None:
        raise _usage("--resume needs --out DIR (the directory of the interrupted run)")
    if resume and method == "linear":
        raise _usage("--resume: --method linear has no Monte Carlo run to resume")
    if out is not None:
        out.mkdir(parents=True, exist_ok=True)
    cfg = scenario.solver
    devices = jax.devices()

    doc: dict = {"scenario": scenario.source, "method": method, "seed": seed}
    stats = RunStats(n_devices=len(devices))
    files = []
    outputs = None
    lat_l = lon_l = ids_l = None
    n_mc = n if method in ("mc", "both") else 0
    if n_mc:
        store, chunk = None, chunk_arg
        if out is not None:
            store, chunk, record = _prepare_store(out, scenario, n, seed, chunk_arg, resume,
                                                  devices)
        writer = SamplesCsv(out / "samples.csv", scenario.params()) if out is not None else None
        outputs = collect_chunks(run_samples(scenario, n, seed, chunk, cfg=cfg, store=store,
                                             progress=progress, stats=stats, devices=devices),
                                 writer)
        if writer is not None:
            files.append("samples.csv")
            record["complete"] = True
            _atomic_write_text(out / "run.json", json.dumps(record, indent=2) + "\n")
        mc = mc_statistics(outputs)
    else:
        mc = mc_statistics({k: np.zeros(0, np.int32 if k == "status" else np.float64)
                            for k in OUTPUT_FIELDS}, bootstrap=False)
    for private in ("_east_km", "_north_km"):
        mc.pop(private, None)
    doc.update(mc)
    lin = linear_footprint(scenario, cfg) if method in ("linear", "both") else None
    if (method == "linear" and lin.get("mean_lat_deg") is not None
            and all(e.kind == "normal" for e in scenario.dispersion.entries)):
        # the mean-input flight of the Jacobian is the nominal: no batch function to compile
        doc["nominal"] = {"status": lin["status"], "landing_lat_deg": lin["mean_lat_deg"],
                          "landing_lon_deg": lin["mean_lon_deg"], "range_km": lin["range_km"],
                          "flight_time_s": lin["flight_time_s"], "apogee_km": lin["apogee_km"]}
    else:
        doc["nominal"] = _nominal(scenario, cfg, devices, stats.batch or None)
    if doc.get("mean_lat_deg") is not None and doc["nominal"]["landing_lat_deg"] is not None:
        e, nn = to_east_north_km(doc["mean_lat_deg"], doc["mean_lon_deg"],
                                 doc["nominal"]["landing_lat_deg"],
                                 doc["nominal"]["landing_lon_deg"])
        doc["mean_offset_from_nominal_en_km"] = [float(e), float(nn)]
    if lin is not None:
        budget = lin.pop("variance_budget", None)
        doc["linear"] = lin
        if budget is not None:
            doc["variance_budget"] = budget
        if method == "both":
            doc["linear_vs_mc"] = linear_vs_mc(lin, mc)
    doc.update(n_devices=len(devices), chunk=stats.chunk or None, compile_s=stats.compile_s,
               flights_per_s=stats.flights_per_s, n_flown=stats.n_flown,
               n_resumed=stats.n_loaded)

    if out is not None:
        if outputs is not None:
            landed = is_landed(outputs["status"])
            lat_l = outputs["landing_lat_deg"][landed]
            lon_l = outputs["landing_lon_deg"][landed]
            ids_l = np.flatnonzero(landed)
        plot_footprint(out / "footprint.png", doc, lat_l, lon_l)
        files.append("footprint.png")
        if outputs is not None:
            plot_histograms(out / "histograms.png", outputs)
            files.append("histograms.png")
        with_pts = lat_l is not None and n <= MAX_KML_POINTS
        write_kml(out / "footprint.kml", doc, *((lat_l, lon_l, ids_l) if with_pts else ()))
        write_geojson(out / "footprint.geojson", doc, *((lat_l, lon_l, ids_l) if with_pts else ()))
        files += ["footprint.kml", "footprint.geojson", "summary.json"]
        doc["files"] = files
    doc["elapsed_s"] = time.perf_counter() - t_start
    if out is not None:
        from .cli import dumps
        _atomic_write_text(out / "summary.json", dumps(doc) + "\n")
    return CommandResult(json=doc, text=_text_report(doc), exit_code=0,
                         files=[str(out / f) for f in files] if out is not None else [])
