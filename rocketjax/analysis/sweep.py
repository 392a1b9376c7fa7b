"""Deterministic sweeps: every combination of a grid over one or two numeric inputs.

:func:`grid_sweep` flies every combination of the grid values of one or two numeric
``[launch]``/``[vehicle]`` keys (the first key varying slowest: sample ``i = i1 * n2 + i2``)
through the Monte Carlo runner (``runner.run_batches``: the same compiled function, sharding and
memory bound). A combination that is invalid only jointly (``fuel_mass_kg >= initial_mass_kg``)
keeps its row with status ``invalid_input``.
"""

from __future__ import annotations

import difflib
from dataclasses import dataclass

import jax
import numpy as np

from rocketjax.analysis.footprint_stats import status_counts
from rocketjax.analysis.runner import RunStats, Samples, collect_samples, default_chunk, run_batches
from rocketjax.core.common import is_landed
from rocketjax.core.params import NUMERIC_KEYS
from rocketjax.scenario.ranges import NUMERIC_RANGES, vehicle_range
from rocketjax.solver.checks import check_block

__all__ = ["MAX_GRIDS", "MAX_POINTS", "SweepResult", "check_grid_key", "check_grid_values",
           "grid_values", "grid_sweep"]

MAX_GRIDS = 2
MAX_POINTS = 100_000_000  # combinations in one sweep


def check_grid_key(key: str, scenario=None) -> None:
    """Raise ``ValueError`` unless ``key`` is a numeric ``[launch]``/``[vehicle]`` key, or (with
    ``scenario``) one of its inputs (``Scenario.input_names``: with ``[[stage]]`` the dotted
    ``"stage.NAME.KEY"``, ``"payload.KEY"`` and ``rail_length_m``)."""
    names = NUMERIC_KEYS if scenario is None else scenario.input_names()
    if key not in names:
        close = difflib.get_close_matches(key, names, n=1)
        hint = f" (did you mean {close[0]}?)" if close else ""
        what = "a numeric [launch] or [vehicle] key" if scenario is None else (
            "a numeric input of the scenario")
        raise ValueError(f"{key!r} is not {what}{hint}")


def check_grid_values(key: str, values, scenario=None) -> None:
    """Raise ``ValueError`` unless every value of the grid lies in the key's physical range."""
    check_grid_key(key, scenario)
    values = np.asarray(values, np.float64)
    rng = vehicle_range(key) or NUMERIC_RANGES[key]
    if not values.size or not all(rng.contains(float(v)) for v in (values.min(), values.max())):
        raise ValueError(f"{key} values must be {rng.describe()}")


def grid_values(grids: list[tuple[str, np.ndarray]]) -> dict[str, np.ndarray]:
    """Every combination (first key slowest) as name -> (n,) arrays."""
    mesh = np.meshgrid(*[v for _, v in grids], indexing="ij")
    return {k: np.ascontiguousarray(m.ravel()) for (k, _), m in zip(grids, mesh)}


@dataclass(frozen=True)
class SweepResult:
    """A sweep: the grids, the values flown and the outputs of every combination.

    Attributes:
      scenario: the ``Scenario`` swept.
      grids: ``[(key, values), ...]`` as given.
      values: key -> (n,) values of every combination (:func:`grid_values`).
      samples: the outputs (``runner.Samples``, inputs and outputs in memory).
      counts: status name -> count (``footprint_stats.status_counts``).
      run: timings (``runner.RunStats``).
    """

    scenario: object
    grids: list
    values: dict
    samples: Samples
    counts: dict
    run: RunStats

    def to_dict(self) -> dict:
        """The JSON document of ``rocketjax sweep`` (without ``files`` and ``elapsed_s``)."""
        doc = {
            "scenario": self.scenario.source,
            "grid": [{"key": k, "start": float(v[0]), "stop": float(v[-1]), "count": len(v)}
                     for k, v in self.grids],
            "n_samples": self.samples.n,
            "n_landed": self.counts["landed"],
            "status_counts": self.counts,
            "compile_s": self.run.compile_s,
            "flights_per_s": self.run.flights_per_s,
            "n_devices": self.run.n_devices,
            "check": check_block(self.run.check, self.counts.get("inaccurate", 0)),
        }
        out = self.samples.outputs
        landed = is_landed(out["status"])
        if landed.any():
            rng = out["range_km"][landed]
            doc["range_km_min"], doc["range_km_max"] = float(rng.min()), float(rng.max())
        return doc


def grid_sweep(scenario, grids, *, chunk: int | None = None, progress: bool | None = None,
               devices=None, check=None) -> SweepResult:
    """Fly every combination of one or two grids of numeric inputs.

    Args:
      scenario: a ``Scenario`` (every other input as it gives it).
      grids: ``[(key, values), ...]`` (or a dict key -> values), at most ``MAX_GRIDS`` distinct
        numeric ``[launch]``/``[vehicle]`` keys whose values lie in their physical ranges.
      chunk: flights per chunk (default ``runner.default_chunk``); it does not change results.
      progress: a progress bar on stderr (None: when stderr is a terminal).
      devices: default ``jax.devices()``.
      check: how every flight is checked (``runner.run_batches``'s ``check``: ``"estimate"``,
        the default, ``"indicator"`` or ``"off"``).
    Returns:
      :class:`SweepResult`.
    Raises:
      ValueError: a bad grid.
    """
    grids = list(grids.items()) if isinstance(grids, dict) else list(grids)
    grids = [(k, np.asarray(v, np.float64).reshape(-1)) for k, v in grids]
    if not 1 <= len(grids) <= MAX_GRIDS:
        raise ValueError(f"give 1 to {MAX_GRIDS} grids, got {len(grids)}")
    for k, v in grids:
        check_grid_values(k, v, scenario)
    if len({k for k, _ in grids}) != len(grids):
        raise ValueError("a key is swept twice")
    n = int(np.prod([len(v) for _, v in grids]))
    if n > MAX_POINTS:
        raise ValueError(f"{n} combinations, more than {MAX_POINTS}")
    values = grid_values(grids)
    names = tuple(values)
    base = scenario.params()
    devices = list(devices or jax.devices())
    chunk = max(1, min(chunk or default_chunk(n, devices), n))
    stats = RunStats()
    chunks = run_batches(base, names, lambda s, c: {k: v[s:s + c] for k, v in values.items()},
                         n, chunk, scenario.solver, progress=progress, stats=stats,
                         devices=devices, check=check)
    samples = collect_samples(chunks, n, base, names, chunk, max_kept=n)  # the grid is in memory
    return SweepResult(scenario, grids, values, samples, status_counts(samples.outputs["status"]),
                       stats)
