"""Landing footprints: Monte Carlo and linear covariance of a scenario's dispersion, as one result.

:func:`monte_carlo` flies the samples of the scenario's ``[dispersion]`` through the runner
(sample i depends only on (seed, i)), flies the nominal, computes the Monte Carlo statistics
(``footprint_stats``) and the linear-covariance footprint (``linear``), and returns a
:class:`MonteCarloResult`; ``rocketjax.io`` writes its files.

The integrator's error estimate: the first ``ESTIMATE_SAMPLES`` landed samples are flown again at
half the step sizes, in the block that flies the nominal (and the nominal at half the steps)
through the run's own compiled function, so the estimate costs no compilation and about one
block's time; the largest of their estimates (16/15 of the landing distance between the two
flights) is the footprint's ``landing_error_estimate_m``.

Memory is bounded for any number of samples: past ``footprint_stats.SUBSAMPLE_MAX`` samples only
running sums are kept (``runner.collect_samples``); the counts, the mean point and the covariance
stay exact over every sample, the quantiles, percentiles and bootstrap come from the first
``SUBSAMPLE_MAX`` (stated under ``subsample``).
"""

from __future__ import annotations

from dataclasses import dataclass

import jax
import numpy as np

from rocketjax.analysis.dispersion import STATUS_NAMES
from rocketjax.analysis.footprint_stats import (
    BODY_PERCENTILE_KEYS,
    ellipse_ring,
    linear_vs_mc,
    local_map,
    mc_statistics,
    percentiles_of,
)
from rocketjax.analysis.linear import linear_footprint
from rocketjax.analysis.runner import (
    BODY_FIELDS,
    OUTPUT_FIELDS,
    ChunkStore,
    RunStats,
    Samples,
    body_field,
    collect_samples,
    default_chunk,
    fly_rows,
    output_fields,
    run_samples,
    sample_names,
)
from rocketjax.core.common import is_landed
from rocketjax.core.params import body_names
from rocketjax.solver import checks
from rocketjax.solver.checks import ACCURACY_GOALS
from rocketjax.solver.dispatch import run_block_size

__all__ = ["METHODS", "ESTIMATE_SAMPLES", "BODY_KEYS", "MonteCarloResult", "monte_carlo",
           "run_estimate", "body_outputs", "footprint_bodies"]

METHODS = ("mc", "linear", "both")
# the Monte Carlo statistics of each body under the JSON ``bodies`` (after ``name``)
BODY_KEYS = ("n_samples", "n_landed", "status_counts", "mean_lat_deg", "mean_lon_deg",
             "cov_en_km2", "ellipses", "containment", "cep50_km", "r90_km", "r95_km",
             "percentiles", "bootstrap", "subsample")
# the keys of a body's ``linear`` (the payload's: those of the top-level ``linear``)
_BODY_LINEAR_KEYS = ("status", "error", "mean_lat_deg", "mean_lon_deg", "range_km",
                     "flight_time_s", "impact_speed_mps", "cov_en_km2", "ellipses", "cep50_km",
                     "r90_km", "r95_km", "jacobian_en_km", "variance_budget")
ESTIMATE_SAMPLES = 8  # landed samples re-flown at half the steps for the error estimate


@dataclass(frozen=True)
class MonteCarloResult:
    """A landing footprint: statistics, ellipses, the linear footprint, the samples.

    Attributes:
      scenario: the ``Scenario`` flown.
      method: ``"mc"``, ``"linear"`` or ``"both"``.
      seed: the seed of the draws.
      statistics: the Monte Carlo statistics (``footprint_stats.mc_statistics``: ``n_samples``,
        ``n_landed``, ``status_counts``, ``mean_lat_deg`` ... ``r95_km``, ``percentiles``,
        ``bootstrap``; the landing values None when fewer than 3 samples landed; no samples for
        ``method="linear"``).
      nominal: the nominal flight's status, landing point, range, flight time and apogee.
      linear: the linear footprint (``linear.linear_footprint`` without its variance budget),
        or None for ``method="mc"``.
      variance_budget: per-input shares of the linear landing variance, or None.
      samples: the samples (``runner.Samples``: inputs and outputs in memory, or a handle on the
        run's chunk files), or None for ``method="linear"``.
      run: timings and counts of the run (``runner.RunStats``).
      error_estimate: the integrator's error estimate (``landing_error_estimate_m``, the largest
        over the re-flown samples, None when none was re-flown or one of them does not land at
        half the steps; ``samples``, their indices; ``landing_m``, their estimates;
        ``not_landing_at_half_steps``; ``goal_landing_m``), or None without Monte Carlo.
      landed_map: (east [km], north [km], (lat0, lon0) [deg]) of the landed samples of
        ``samples.outputs`` (in ``landed_points`` order) in the statistics' local map about
        (lat0, lon0), kept so that the figures need not project them again (on WGS 84 one
        geodesic per sample); None when fewer than 3 landed.
      bodies: every body's footprint (the JSON ``bodies``: the payload first, then each spent
        stage, ``params.body_names`` order; ``footprint_bodies``), or None.
    """

    scenario: object
    method: str
    seed: int
    statistics: dict
    nominal: dict
    linear: dict | None
    variance_budget: list | None
    samples: Samples | None
    run: RunStats
    error_estimate: dict | None = None
    landed_map: tuple | None = None
    bodies: list | None = None

    def body_points(self, body: str):
        """(lat [deg], lon [deg], sample index) arrays of the samples in memory where ``body``
        (``"payload"`` or a spent stage's name) landed; None without samples."""
        if self.samples is None:
            return None
        out = self.samples.outputs
        landed = is_landed(out[body_field(body, "status")])
        return (out[body_field(body, "landing_lat_deg")][landed],
                out[body_field(body, "landing_lon_deg")][landed], np.flatnonzero(landed))

    def body_rings(self, body: dict, n_points: int = 145) -> list:
        """A ``bodies`` entry's ellipses as closed rings (as :meth:`ellipse_rings`)."""
        return self._rings(body, body.get("linear"), n_points)

    def _rings(self, mc: dict, linear: dict | None, n_points: int) -> list:
        earth = self.scenario.solver.model.earth
        out = []
        for method, d in (("mc", mc), ("linear", linear or {})):
            if d.get("cov_en_km2") is None or d.get("mean_lat_deg") is None:
                continue
            for el in d["ellipses"]:
                lat, lon = ellipse_ring(d["cov_en_km2"], el["sigma"], d["mean_lat_deg"],
                                        d["mean_lon_deg"], n_points, earth)
                out.append((method, el["sigma"], el["probability"], lat, lon))
        return out

    @property
    def ellipses(self):
        """The Monte Carlo 1, 2, 3-sigma ellipses (None when fewer than 3 samples landed)."""
        return self.statistics["ellipses"]

    def landed_points(self):
        """(lat [deg], lon [deg], sample index) arrays of the landed samples (``is_landed``);
        None without samples."""
        if self.samples is None:
            return None
        out = self.samples.outputs
        landed = is_landed(out["status"])
        return (out["landing_lat_deg"][landed], out["landing_lon_deg"][landed],
                np.flatnonzero(landed))

    def ellipse_rings(self, n_points: int = 145) -> list:
        """Every ellipse as a closed ring on the map: a list of ``(method, sigma, probability, lat
        [deg], lon [deg])``, Monte Carlo first, then linear (mapped back with the scenario's
        Earth, ``footprint_stats.local_map``)."""
        return self._rings(self.statistics, self.linear, n_points)

    def to_dict(self) -> dict:
        """The JSON document of ``rocketjax footprint`` (without ``files`` and ``elapsed_s``)."""
        doc: dict = {"scenario": self.scenario.source, "method": self.method, "seed": self.seed}
        doc.update(self.statistics)
        doc["nominal"] = self.nominal
        mean, nom = doc.get("mean_lat_deg"), self.nominal
        if mean is not None and nom["landing_lat_deg"] is not None:
            e, n = local_map(self.scenario.solver.model.earth)[0](
                doc["mean_lat_deg"], doc["mean_lon_deg"], nom["landing_lat_deg"],
                nom["landing_lon_deg"])
            doc["mean_offset_from_nominal_en_km"] = [float(e), float(n)]
        if self.linear is not None:
            doc["linear"] = self.linear
            if self.variance_budget is not None:
                doc["variance_budget"] = self.variance_budget
            if self.method == "both":
                doc["linear_vs_mc"] = linear_vs_mc(self.linear, self.statistics,
                                                   self.scenario.solver.model.earth)
        est = self.error_estimate or {}
        doc["landing_error_estimate_m"] = est.get("landing_error_estimate_m")
        if self.error_estimate is not None:
            doc["error_estimate"] = self.error_estimate
        if self.bodies is not None:
            doc["bodies"] = self.bodies
        st = self.run
        if self.samples is not None:
            doc["check"] = checks.check_block(
                st.check, doc.get("status_counts", {}).get("inaccurate", 0))
        doc.update(n_devices=st.n_devices, chunk=st.chunk or None, compile_s=st.compile_s,
                   flights_per_s=st.flights_per_s, n_flown=st.n_flown, n_resumed=st.n_loaded)
        return doc


def _estimate(full: dict, half: dict) -> dict:
    """The payload's half-step estimate (``checks.judge``) on runner outputs ``full`` and
    ``half`` (the same flights at full and half steps): ``landing_m``, ``flight_time_s``,
    ``apogee_m`` and the judged ``status``."""
    est, status = checks.judge(full, half)
    return {"landing_m": est["landing_m"], "flight_time_s": est["flight_time_s"],
            "apogee_m": est["apogee_m"], "status": status["payload"]}


# What a run holds, for run_estimate: an upper bound of the peak resident memory, fitted above
# the maximum resident set (`/usr/bin/time -v`, KiB converted to bytes) of `rocketjax footprint`
# on the seed case (2 XLA host devices, 2026-12-24): with --out 389 / 421 / 549 MB at 0.1 / 0.3 /
# 1 million samples with a warm compilation cache, 570 / 550 / 724 MB at 0.02 / 0.1 / 1 million
# compiling (an empty cache adds 160-175 MB); without --out 354 / 399 / 625 MB warm. Resident
# base (compilation included), bytes per sample kept in memory with a store (its chunk files
# hold the inputs) or without one (plus 8 bytes per dispersed key: the inputs flown), bytes per
# sample on disk.
_BASE_BYTES = 620e6
_KEPT_BYTES = {False: 300.0, True: 200.0}
_INPUT_BYTES = 8.0
_CSV_BYTES = 260.0
# Each spent stage's BODY_FIELDS per sample, scaled from the payload's measured figures above by
# the number of outputs (not measured on their own): in memory the kept outputs' share of
# _KEPT_BYTES[True] (13 outputs), on disk its 6 columns of samples.csv (about 120 bytes) and 6
# float64 in the chunk files.
_BODY_KEPT_BYTES = 6.0 / 13.0 * _KEPT_BYTES[True]
_BODY_DISK_BYTES = 120.0 + 6 * 8.0


def run_estimate(n_samples: int, n_dispersed: int, store: bool, n_spent: int = 0) -> dict:
    """Estimated peak memory and disk of a Monte Carlo run of ``n_samples`` (memory is bounded:
    past ``footprint_stats.SUBSAMPLE_MAX`` samples it no longer grows). ``store``: the run keeps
    its chunk files (and so writes ``samples.csv``); ``n_spent``: its spent stages (each one's
    outputs per sample). Returns ``memory_bytes``, ``disk_bytes`` (0 without a store) and
    ``kept_samples``."""
    from rocketjax.analysis.footprint_stats import SUBSAMPLE_MAX

    kept = min(int(n_samples), SUBSAMPLE_MAX)
    disk = n_samples * (_CSV_BYTES + 8.0 * (len(OUTPUT_FIELDS) + n_dispersed)
                        + n_spent * _BODY_DISK_BYTES) if store else 0.0
    per_sample = (_KEPT_BYTES[bool(store)] + (0.0 if store else _INPUT_BYTES * n_dispersed)
                  + n_spent * _BODY_KEPT_BYTES)
    return {"memory_bytes": _BASE_BYTES + kept * per_sample,
            "disk_bytes": disk, "kept_samples": kept}


def _body_estimate(full: dict, half: dict, body: str) -> dict:
    """A spent stage's landing estimate and judged status (``checks.judge``: by its own landing
    estimate) from runner outputs at full and half steps."""
    est, status = checks.judge(full, half, (body,))
    return {"landing_m": est[body_field(body, "landing_m")], "status": status[body]}


def _largest(land) -> float | None:
    """The largest of the re-flown samples' landing estimates; None when there is none or one
    of them has no impact point at both step sizes."""
    land = np.asarray(land, float)
    return float(land.max()) if len(land) and np.all(np.isfinite(land)) else None


def _nominal(scenario, cfg, devices, batch=None, samples=None):
    """The nominal flight and the error estimate, in one block of the Monte Carlo run's compiled
    function: the nominal at full and half steps (its status judged by its estimate, as
    ``flight.fly_with_estimate`` judges it) and the first ``ESTIMATE_SAMPLES`` landed samples of
    ``samples`` at half the steps, and for each spent stage the first ``ESTIMATE_SAMPLES``
    samples in which it landed (mostly the same ones). Returns (nominal dict, error_estimate dict
    or None, spent stages: list of (nominal dict, largest landing estimate over its re-flown
    samples), the payload's nominal impact speed or None)."""
    base = scenario.params()
    names = sample_names(scenario.dispersion)
    batch = run_block_size(1, len(devices)) if batch is None else batch
    spent_names = body_names(cfg.model)[1:]
    own = {}  # body -> the samples re-flown for its estimate
    idx = np.zeros(0, np.int64)
    if samples is not None:
        for b in ("payload",) + spent_names:
            own[b] = np.flatnonzero(is_landed(
                samples.outputs[body_field(b, "status")]))[:ESTIMATE_SAMPLES]
        idx = np.unique(np.concatenate(list(own.values())))
    at = {int(i): k for k, i in enumerate(idx)}  # sample -> its row among the re-flown
    picked = samples.rows(idx) if len(idx) else {k: np.zeros(0) for k in names}
    rows = {k: np.concatenate([[scenario.input_value(base, k)] * 2, picked[k]]) for k in names}
    scales = np.concatenate([[1.0, 0.5], np.full(len(idx), 0.5)])
    out = fly_rows(base, rows, cfg, chunk=len(scales), devices=devices, pad_to=batch,
                   step_scales=scales)
    nom_est = _estimate({k: v[:1] for k, v in out.items()}, {k: v[1:2] for k, v in out.items()})
    st = int(nom_est["status"][0])
    landed = bool(is_landed(st))
    nominal = {"status": STATUS_NAMES[st],
               "landing_lat_deg": float(out["landing_lat_deg"][0]) if landed else None,
               "landing_lon_deg": float(out["landing_lon_deg"][0]) if landed else None,
               "range_km": float(out["range_km"][0]) if landed else None,
               "flight_time_s": float(out["flight_time_s"][0]),
               "apogee_km": float(out["apogee_km"][0]),
               "max_q_pa": float(out["max_q_pa"][0]),
               "landing_error_estimate_m": float(nom_est["landing_m"][0])}
    spent = []
    for b in spent_names:
        be = _body_estimate({k: v[:1] for k, v in out.items()},
                            {k: v[1:2] for k, v in out.items()}, b)
        bst = int(be["status"][0])
        bl = bool(is_landed(bst))
        bnom = {"status": STATUS_NAMES[bst]}
        for f in ("landing_lat_deg", "landing_lon_deg", "range_km"):
            bnom[f] = float(out[body_field(b, f)][0]) if bl else None
        for f in ("flight_time_s", "impact_speed_mps"):
            bnom[f] = float(out[body_field(b, f)][0])
        v = float(be["landing_m"][0])
        bnom["landing_error_estimate_m"] = v if np.isfinite(v) else None
        largest = None
        if samples is not None:
            rows_b = [at[int(i)] for i in own[b]]
            largest = _largest(_body_estimate(
                {k: np.asarray(v)[own[b]] for k, v in samples.outputs.items()},
                {k: v[2:][rows_b] for k, v in out.items()}, b)["landing_m"])
        spent.append((bnom, largest))
    speed = (float(out["impact_speed_mps"][0])
             if "impact_speed_mps" in out and landed else None)
    if samples is None:
        return nominal, None, spent, speed
    idx = own["payload"]
    rows_p = [at[int(i)] for i in idx]
    est = _estimate({k: np.asarray(v)[idx] for k, v in samples.outputs.items()},
                    {k: v[2:][rows_p] for k, v in out.items()})
    land = np.asarray(est["landing_m"], float)
    failed = [int(i) for i, v in zip(idx, land) if not np.isfinite(v)]
    largest = float(land.max()) if len(land) and not failed else None
    return nominal, {"landing_error_estimate_m": largest, "samples": [int(i) for i in idx],
                     "landing_m": [float(v) if np.isfinite(v) else None for v in land],
                     "not_landing_at_half_steps": failed,
                     "goal_landing_m": ACCURACY_GOALS["landing_m"]}, spent, speed


def body_outputs(outputs: dict, body: str) -> dict:
    """A body's per-sample outputs (``runner.BODY_FIELDS`` that the run holds) under the
    payload's names: ``status``, ``landing_lat_deg``, ... of ``"payload"`` or of a spent stage
    (its ``<body>_...`` outputs)."""
    return {f: outputs[body_field(body, f)] for f in BODY_FIELDS
            if body_field(body, f) in outputs}


def _offset(earth, body, nominal):
    """The mean landing's (east, north) offset [km] from the nominal landing, or None."""
    if body.get("mean_lat_deg") is None or (nominal or {}).get("landing_lat_deg") is None:
        return None
    e, n = local_map(earth)[0](body["mean_lat_deg"], body["mean_lon_deg"],
                               nominal["landing_lat_deg"], nominal["landing_lon_deg"])
    return [float(e), float(n)]


def _linear_entry(lin) -> dict | None:
    """A ``bodies`` entry's ``linear``: the keys of ``_BODY_LINEAR_KEYS`` that ``lin`` has."""
    if lin is None:
        return None
    return {k: lin[k] for k in _BODY_LINEAR_KEYS if k in lin}


def footprint_bodies(scenario, mc: dict, samples, nominal: dict, estimate, spent, lin,
                     bodies_linear, payload_speed=None) -> list:
    """The JSON ``bodies`` of a footprint: per body (the payload first, then each spent stage,
    ``params.body_names``; just the payload on the seed's model) its ``name``, the Monte Carlo
    statistics of ``BODY_KEYS`` (the payload's are the top-level ones; a spent stage's over its
    own landings, its percentiles those of ``BODY_PERCENTILE_KEYS``), ``nominal`` (its nominal
    landing and estimate), ``mean_offset_from_nominal_en_km``, ``landing_error_estimate_m``
    (the largest over the re-flown samples) and ``linear`` (None without the linear method).
    ``spent``: each spent stage's (nominal, largest estimate); ``payload_speed``: the payload's
    nominal impact speed, if known."""
    earth = scenario.solver.model.earth
    names = body_names(scenario.solver.model) or ("payload",)
    outs = samples.outputs if samples is not None else None
    entries = []
    for b, name in enumerate(names):
        if b == 0:
            stats = {k: mc.get(k) for k in BODY_KEYS}
            if outs is not None:
                landed = is_landed(outs["status"])
                stats["percentiles"] = ({k: percentiles_of(np.asarray(outs[k])[landed])
                                         for k in BODY_PERCENTILE_KEYS if k in outs}
                                        if mc.get("percentiles") is not None else None)
            bnom = dict(nominal)
            if payload_speed is not None:
                bnom["impact_speed_mps"] = payload_speed
            largest = (estimate or {}).get("landing_error_estimate_m")
            blin = _linear_entry(lin)
        else:
            if outs is not None:
                st = mc_statistics(body_outputs(outs, name),
                                   beyond=(samples.beyond_bodies or {}).get(name), earth=earth,
                                   percentile_keys=BODY_PERCENTILE_KEYS)
            else:
                st = mc_statistics({k: np.zeros(0, np.int32 if k == "status" else np.float64)
                                    for k in BODY_FIELDS}, bootstrap=False)
            stats = {k: st.get(k) for k in BODY_KEYS}
            bnom, largest = spent[b - 1] if spent else (None, None)
            blin = (_linear_entry(bodies_linear[b - 1])
                    if bodies_linear is not None and b - 1 < len(bodies_linear) else None)
        entries.append({"name": name, **stats, "nominal": bnom,
                        "mean_offset_from_nominal_en_km": _offset(earth, stats, bnom),
                        "landing_error_estimate_m": largest, "linear": blin})
    return entries


def monte_carlo(scenario, n_samples: int = 10000, seed: int = 0, method: str = "mc", *,
                chunk: int | None = None, store: ChunkStore | None = None,
                progress: bool | None = None, devices=None, remote=None,
                guard=None, check=None) -> MonteCarloResult:
    """The landing footprint of ``scenario`` under its ``[dispersion]``.

    Args:
      scenario: a ``Scenario``.
      n_samples: Monte Carlo samples (ignored for ``method="linear"``).
      seed: the seed of the draws, in [0, 2**63).
      method: ``"mc"`` (Monte Carlo), ``"linear"`` (one Jacobian at the mean inputs) or
        ``"both"``.
      chunk: samples per chunk (default: ``runner.default_chunk``); it does not change results.
      store: a ``runner.ChunkStore``: finished chunks are written there (and loaded instead of
        flown when present, which resumes an interrupted run of the same arguments); the result's
        samples are then a handle on those files instead of arrays in memory.
      progress: a progress bar on stderr (None: when stderr is a terminal).
      devices: the devices to shard the batches over (default ``jax.devices()``).
      remote: chunks flown by other processes (``runner.run_batches``'s ``remote``; the
        command line's multi-process runs, ``rocketjax.cli.distributed``).
      guard: ``runner.run_batches``'s ``guard`` (a check of the projected time).
      check: how every sample is checked (``runner.run_batches``'s ``check``: ``"estimate"``,
        the default, ``"indicator"`` or ``"off"``).
    Returns:
      :class:`MonteCarloResult`.
    Raises:
      ValueError: an argument out of its range.
    """
    n, seed = int(n_samples), int(seed)
    if method not in METHODS:
        raise ValueError(f"method must be mc, linear or both, got {method}")
    if n <= 0:
        raise ValueError(f"n_samples must be positive, got {n}")
    if chunk is not None and int(chunk) <= 0:
        raise ValueError(f"chunk must be positive, got {chunk}")
    if not 0 <= seed < 2**63:
        raise ValueError(f"seed must be in [0, 2**63), got {seed}")
    cfg = scenario.solver
    devices = list(devices or jax.devices())
    stats = RunStats(n_devices=len(devices))
    samples = None
    if method in ("mc", "both"):
        chunk = max(1, min(default_chunk(n, devices) if chunk is None else int(chunk), n))
        chunks = run_samples(scenario, n, seed, chunk, cfg=cfg, store=store, progress=progress,
                             stats=stats, devices=devices, remote=remote, guard=guard,
                             check=check)
        samples = collect_samples(chunks, n, scenario.params(), sample_names(scenario.dispersion),
                                  chunk, store=store, earth=cfg.model.earth)
        mc = mc_statistics(samples.outputs, beyond=samples.beyond, earth=cfg.model.earth)
    else:
        mc = mc_statistics({k: np.zeros(0, np.int32 if k == "status" else np.float64)
                            for k in output_fields(cfg.model)}, bootstrap=False)
    landed_map = ((mc["_east_km"], mc["_north_km"], mc["_map_centre_deg"])
                  if "_east_km" in mc else None)
    for private in ("_east_km", "_north_km", "_map_centre_deg"):
        mc.pop(private, None)
    lin = (linear_footprint(scenario, cfg, bodies=True) if method in ("linear", "both")
           else None)
    bodies_linear = lin.pop("_bodies", None) if lin is not None else None
    if (method == "linear" and lin.get("mean_lat_deg") is not None
            and all(e.kind == "normal" for e in scenario.dispersion.entries)
            and all(b.get("mean_lat_deg") is not None for b in bodies_linear or ())):
        # the mean-input flight of the Jacobian is the nominal: no batch function to compile
        nominal = {"status": lin["status"], "landing_lat_deg": lin["mean_lat_deg"],
                   "landing_lon_deg": lin["mean_lon_deg"], "range_km": lin["range_km"],
                   "flight_time_s": lin["flight_time_s"], "apogee_km": lin["apogee_km"]}
        estimate, speed = None, None
        spent = [({"status": b["status"], "landing_lat_deg": b["mean_lat_deg"],
                   "landing_lon_deg": b["mean_lon_deg"], "range_km": b["range_km"],
                   "flight_time_s": b["flight_time_s"],
                   "impact_speed_mps": b["impact_speed_mps"]}, None)
                 for b in bodies_linear or ()]
    else:
        nominal, estimate, spent, speed = _nominal(scenario, cfg, devices,
                                                   stats.batch or None, samples)
    budget = lin.pop("variance_budget", None) if lin is not None else None
    bodies = footprint_bodies(scenario, mc, samples, nominal, estimate, spent,
                              lin if lin is None else {**lin, "variance_budget": budget},
                              bodies_linear, speed)
    return MonteCarloResult(scenario, method, seed, mc, nominal, lin, budget, samples, stats,
                            estimate, landed_map, bodies)

