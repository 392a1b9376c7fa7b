"""Deterministic sweeps: every combination of a grid over one or two numeric inputs.

``rocketjax sweep [SCENARIO] --grid KEY=START:STOP:COUNT [--grid ...]`` (INTERFACE.md). Each grid is
``numpy.linspace(START, STOP, COUNT)`` over a numeric ``[launch]``/``[vehicle]`` key; with two grids
every combination is flown, the first key varying slowest (sample ``i = i1 * COUNT2 + i2``). The
flights go through the footprint's chunked batch runner (``runner.run_batches``), so the same
compiled function, sharding and memory bound apply. A grid value outside the key's physical range
is bad input; a combination that is invalid only jointly (``fuel_mass_kg >= initial_mass_kg``) keeps
its row with status "invalid_input".
"""

from __future__ import annotations

import math
import time
from pathlib import Path

import jax
import numpy as np

from .footprint_files import is_wide, set_map_axes
from .footprint_stats import status_counts
from .runner import RunStats, SamplesCsv, collect_chunks, default_chunk, run_batches
from .common import is_landed
from .params import NUMERIC_KEYS
from .inputs import NUMERIC_RANGES

__all__ = ["parse_grid", "grid_values", "run_sweep", "MAX_GRIDS", "MAX_POINTS"]

MAX_GRIDS = 2
MAX_POINTS = 100_000_000  # combinations in one sweep


def _usage(msg):
    from .cli import UsageError
    return UsageError(msg)


def parse_grid(text: str) -> tuple[str, np.ndarray]:
    """``KEY=START:STOP:COUNT`` -> (key, linspace values). Raises ``cli.UsageError`` naming it."""
    where = f"--grid {text}"
    if "=" not in text:
        raise _usage(f"{where}: expected KEY=START:STOP:COUNT")
    key, _, spec = text.partition("=")
    key = key.strip()
    if key not in NUMERIC_KEYS:
        import difflib

        close = difflib.get_close_matches(key, NUMERIC_KEYS, n=1)
        hint = f" (did you mean {close[0]}?)" if close else ""
        raise _usage(f"{where}: {key!r} is not a numeric [launch] or [vehicle] key{hint}")
    parts = spec.split(":")
    if len(parts) != 3:
        raise _usage(f"{where}: expected KEY=START:STOP:COUNT")
    try:
        start, stop = float(parts[0]), float(parts[1])
    except ValueError:
        raise _usage(f"{where}: START and STOP must be numbers") from None
    if not (math.isfinite(start) and math.isfinite(stop)):
        raise _usage(f"{where}: START and STOP must be finite")
    try:
        count = int(parts[2])
    except ValueError:
        raise _usage(f"{where}: COUNT must be a positive integer, got {parts[2]!r}") from None
    if count <= 0:
        raise _usage(f"{where}: COUNT must be a positive integer, got {count}")
    values = np.linspace(start, stop, count)
    rng = NUMERIC_RANGES[key]
    bad = [v for v in (values.min(), values.max()) if not rng.contains(float(v))]
    if bad:
        raise _usage(f"{where}: {key} values must be {rng.describe()}")
    return key, values


def grid_values(grids: list[tuple[str, np.ndarray]]) -> dict[str, np.ndarray]:
    """Every combination (first key slowest) as name -> (n,) arrays."""
    mesh = np.meshgrid(*[v for _, v in grids], indexing="ij")
    return {k: np.ascontiguousarray(m.ravel()) for (k, _), m in zip(grids, mesh)}


def plot_sweep(path, values: dict, outputs: dict, scenario) -> None:
    """``sweep.png``: landing points over lon/lat, coloured by each swept key (one panel each)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    landed = is_landed(outputs["status"])
    keys = list(values)
    lat, lon = outputs["landing_lat_deg"][landed], outputs["landing_lon_deg"][landed]
    site = (scenario.launch["latitude_deg"], scenario.launch["longitude_deg"])
    wide = is_wide(lat, lon)
    site_lon = site[1] if site[1] <= 180 else site[1] - 360
    near = landed.any() and (lat.min() - 2 <= site[0] <= lat.max() + 2
                             and lon.min() - 2 <= site_lon <= lon.max() + 2)
    size = (9.0, 5.2) if wide else (7.5, 6.5)
    fig, axes = plt.subplots(1, len(keys), figsize=(size[0] * len(keys), size[1]), dpi=110,
                             squeeze=False)
    for ax, k in zip(axes[0], keys):
        if landed.any():
            sc = ax.scatter(lon, lat, c=values[k][landed], s=8, cmap="viridis", lw=0)
            fig.colorbar(sc, ax=ax, label=k, shrink=0.75 if wide else 1.0)
        if wide or near or not landed.any():
            ax.plot(site_lon, site[0], marker="^", ms=10, color="tab:red", mec="k", ls="none",
                    label="launch site")
            ax.legend(loc="upper right", fontsize=8)
        lat_c = float(np.mean(lat)) if landed.any() else site[0]
        ax.set_title(f"landing points coloured by {k}")
        set_map_axes(ax, lat, lon, lat_c)
    n, nl = len(landed), int(landed.sum())
    fig.suptitle(f"Sweep over {' x '.join(keys)}: {nl:,} of {n:,} flights landed")
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def run_sweep(scenario, args):
    """The ``rocketjax sweep`` command (INTERFACE.md). Returns a ``cli.CommandResult``."""
    from .cli import CommandResult, dumps

    t0 = time.perf_counter()
    texts = list(getattr(args, "grid", None) or [])
    if not texts:
        raise _usage("--grid: give at least one KEY=START:STOP:COUNT")
    if len(texts) > MAX_GRIDS:
        raise _usage(f"--grid: at most {MAX_GRIDS} grids, got {len(texts)}")
    grids = [parse_grid(t) for t in texts]
    if len(grids) == 2 and grids[0][0] == grids[1][0]:
        raise _usage(f"--grid {texts[1]}: {grids[0][0]} is already swept")
    n = int(np.prod([len(v) for _, v in grids]))
    if n > MAX_POINTS:
        raise _usage(f"--grid: {n} combinations, more than {MAX_POINTS}")
    values = grid_values(grids)
    names = tuple(values)
    base = scenario.params()
    cfg = scenario.solver
    devices = jax.devices()
    chunk = getattr(args, "chunk", None) or default_chunk(n, devices)
    out = getattr(args, "out", None)
    out = Path(out) if out is not None else None
    if out is not None:
        out.mkdir(parents=True, exist_ok=True)

    stats = RunStats()
    writer = SamplesCsv(out / "samples.csv", base) if out is not None else None
    outputs = collect_chunks(
        run_batches(base, names, lambda s, c: {k: v[s:s + c] for k, v in values.items()},
                    n, chunk, cfg, progress=getattr(args, "progress", None), stats=stats,
                    devices=devices),
        writer)
    files = []
    if writer is not None:
        files.append("samples.csv")
        plot_sweep(out / "sweep.png", values, outputs, scenario)
        files.append("sweep.png")
    counts = status_counts(outputs["status"])
    doc = {
        "scenario": scenario.source,
        "grid": [{"key": k, "start": float(v[0]), "stop": float(v[-1]), "count": len(v)}
                 for k, v in grids],
        "n_samples": n,
        "n_landed": counts["landed"],
        "status_counts": counts,
        "compile_s": stats.compile_s,
        "flights_per_s": stats.flights_per_s,
        "n_devices": len(devices),
    }
    landed = is_landed(outputs["status"])
    if landed.any():
        rng = outputs["range_km"][landed]
        doc["range_km_min"], doc["range_km_max"] = float(rng.min()), float(rng.max())
    if out is not None:
        doc["files"] = files + ["summary.json"]
    doc["elapsed_s"] = time.perf_counter() - t0
    if out is not None:
        (out / "summary.json").write_text(dumps(doc) + "\n")
    axes_text = " x ".join(f"{k} {v[0]:g}..{v[-1]:g} ({len(v)})" for k, v in grids)
    lines = [f"Sweep: {scenario.source}, {axes_text}",
             f"  flights {n:,}: " + ", ".join(f"{k} {v}" for k, v in counts.items() if v)]
    if landed.any():
        lines.append(f"  range of landed flights {doc['range_km_min']:.3f} .. "
                     f"{doc['range_km_max']:.3f} km")
    if stats.flights_per_s:
        lines.append(f"  {stats.flights_per_s:.0f} flights/s (compilation {stats.compile_s:.2f} s "
                     "excluded)")
    lines.append(f"  elapsed {doc['elapsed_s']:.2f} s")
    if files:
        lines.append(f"  files: {', '.join(doc['files'])}")
    text = "\n".join(lines) + "\n"
    return CommandResult(json=doc, text=text, exit_code=0)
