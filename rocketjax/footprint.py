"""Landing footprints: Monte Carlo and linear covariance of a scenario's dispersion, as one result.

:func:`monte_carlo` flies the samples of the scenario's ``[dispersion]`` through the runner
(sample i depends only on (seed, i)), flies the nominal, computes the Monte Carlo statistics
(``footprint_stats``) and the linear-covariance footprint (``linear``), and returns a
:class:`MonteCarloResult`; ``rocketjax.io`` writes its files.
"""

from __future__ import annotations

from dataclasses import dataclass

import jax
import numpy as np

from .common import is_landed, to_east_north_km
from .dispatch import block_size
from .dispersion import STATUS_NAMES
from .footprint_stats import ellipse_ring, linear_vs_mc, mc_statistics
from .linear import linear_footprint
from .runner import (
    OUTPUT_FIELDS,
    ChunkStore,
    RunStats,
    Samples,
    collect_samples,
    default_chunk,
    fly_rows,
    run_samples,
    sample_names,
)

__all__ = ["METHODS", "MonteCarloResult", "monte_carlo"]

METHODS = ("mc", "linear", "both")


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
        [deg], lon [deg])``, Monte Carlo first, then linear."""
        out = []
        for method, d in (("mc", self.statistics), ("linear", self.linear or {})):
            if d.get("cov_en_km2") is None or d.get("mean_lat_deg") is None:
                continue
            for el in d["ellipses"]:
                lat, lon = ellipse_ring(d["cov_en_km2"], el["sigma"], d["mean_lat_deg"],
                                        d["mean_lon_deg"], n_points)
                out.append((method, el["sigma"], el["probability"], lat, lon))
        return out

    def to_dict(self) -> dict:
        """The JSON document of ``rocketjax footprint`` (without ``files`` and ``elapsed_s``)."""
        doc: dict = {"scenario": self.scenario.source, "method": self.method, "seed": self.seed}
        doc.update(self.statistics)
        doc["nominal"] = self.nominal
        mean, nom = doc.get("mean_lat_deg"), self.nominal
        if mean is not None and nom["landing_lat_deg"] is not None:
            e, n = to_east_north_km(doc["mean_lat_deg"], doc["mean_lon_deg"],
                                    nom["landing_lat_deg"], nom["landing_lon_deg"])
            doc["mean_offset_from_nominal_en_km"] = [float(e), float(n)]
        if self.linear is not None:
            doc["linear"] = self.linear
            if self.variance_budget is not None:
                doc["variance_budget"] = self.variance_budget
            if self.method == "both":
                doc["linear_vs_mc"] = linear_vs_mc(self.linear, self.statistics)
        st = self.run
        doc.update(n_devices=st.n_devices, chunk=st.chunk or None, compile_s=st.compile_s,
                   flights_per_s=st.flights_per_s, n_flown=st.n_flown, n_resumed=st.n_loaded)
        return doc


def _nominal(scenario, cfg, devices, batch=None):
    """The nominal flight, through the batch function of the Monte Carlo run (no new compile)."""
    base = scenario.params()
    names = sample_names(scenario.dispersion)
    batch = block_size(1, len(devices), fixed=True) if batch is None else batch
    out = fly_rows(base, {k: np.array([float(getattr(base, k))]) for k in names}, cfg,
                   chunk=1, devices=devices, pad_to=batch)
    st = int(out["status"][0])
    landed = bool(is_landed(st))
    return {"status": STATUS_NAMES[st],
            "landing_lat_deg": float(out["landing_lat_deg"][0]) if landed else None,
            "landing_lon_deg": float(out["landing_lon_deg"][0]) if landed else None,
            "range_km": float(out["range_km"][0]) if landed else None,
            "flight_time_s": float(out["flight_time_s"][0]),
            "apogee_km": float(out["apogee_km"][0])}


def monte_carlo(scenario, n_samples: int = 10000, seed: int = 0, method: str = "mc", *,
                chunk: int | None = None, store: ChunkStore | None = None,
                progress: bool | None = None, devices=None) -> MonteCarloResult:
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
                             stats=stats, devices=devices)
        samples = collect_samples(chunks, n, scenario.params(), sample_names(scenario.dispersion),
                                  chunk, store=store)
        mc = mc_statistics(samples.outputs)
    else:
        mc = mc_statistics({k: np.zeros(0, np.int32 if k == "status" else np.float64)
                            for k in OUTPUT_FIELDS}, bootstrap=False)
    for private in ("_east_km", "_north_km"):
        mc.pop(private, None)
    lin = linear_footprint(scenario, cfg) if method in ("linear", "both") else None
    if (method == "linear" and lin.get("mean_lat_deg") is not None
            and all(e.kind == "normal" for e in scenario.dispersion.entries)):
        # the mean-input flight of the Jacobian is the nominal: no batch function to compile
        nominal = {"status": lin["status"], "landing_lat_deg": lin["mean_lat_deg"],
                   "landing_lon_deg": lin["mean_lon_deg"], "range_km": lin["range_km"],
                   "flight_time_s": lin["flight_time_s"], "apogee_km": lin["apogee_km"]}
    else:
        nominal = _nominal(scenario, cfg, devices, stats.batch or None)
    budget = lin.pop("variance_budget", None) if lin is not None else None
    return MonteCarloResult(scenario, method, seed, mc, nominal, lin, budget, samples, stats)

