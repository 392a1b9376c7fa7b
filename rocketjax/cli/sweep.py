"""``rocketjax sweep``: every combination of one or two ``--grid KEY=START:STOP:COUNT``."""

from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np

from rocketjax.analysis.dispersion import STATUS_NAMES
from rocketjax.analysis.sweep import (
    MAX_GRIDS,
    MAX_POINTS,
    check_grid_key,
    check_grid_values,
    grid_sweep,
)
from rocketjax.cli.latlon import lat_text, lon_text
from rocketjax.cli.shell import (
    CommandResult,
    UsageError,
    add_check_argument,
    check_lines,
    check_warnings,
)
from rocketjax.io.jsonfile import remove_stale_temporaries, write_json
from rocketjax.io.products import write_sweep_files

__all__ = ["NAME", "HELP", "DESCRIPTION", "add_arguments", "parse_grid", "grid_table", "run"]

NAME = "sweep"
HELP = "deterministic grid over one or two parameters"
DESCRIPTION = ("A deterministic sweep: every combination of the grid values of one or two numeric "
               "[launch]/[vehicle] keys, flown through the Monte Carlo machinery; the text lists "
               "each grid point. --out DIR writes samples.csv, sweep.png and summary.json.")


def add_arguments(p) -> None:
    p.add_argument("--grid", action="append", required=True, metavar="KEY=START:STOP:COUNT",
                   help="COUNT values from START to STOP (numpy.linspace; COUNT 1 needs "
                        "START = STOP) of a numeric [launch]/[vehicle] key, e.g. "
                        "elevation_deg=50:80:31; give it once or twice (every combination is "
                        "flown, the first key varying slowest)")
    add_check_argument(p)


def parse_grid(text: str, scenario=None) -> tuple[str, np.ndarray]:
    """``KEY=START:STOP:COUNT`` -> (key, ``numpy.linspace`` values); KEY a numeric input of
    ``scenario`` (``Scenario.input_names``; without one, a ``[launch]``/``[vehicle]`` key).
    Raises ``UsageError``."""
    where = f"--grid {text}"
    if "=" not in text:
        raise UsageError(f"{where}: expected KEY=START:STOP:COUNT")
    key, _, spec = text.partition("=")
    key = key.strip()
    try:
        check_grid_key(key, scenario)
    except ValueError as e:
        raise UsageError(f"{where}: {e}") from None
    parts = spec.split(":")
    if len(parts) != 3:
        raise UsageError(f"{where}: expected KEY=START:STOP:COUNT")
    try:
        start, stop = float(parts[0]), float(parts[1])
    except ValueError:
        raise UsageError(f"{where}: START and STOP must be numbers") from None
    if not (math.isfinite(start) and math.isfinite(stop)):
        raise UsageError(f"{where}: START and STOP must be finite")
    try:
        count = int(parts[2])
    except ValueError:
        raise UsageError(f"{where}: COUNT must be a positive integer, got {parts[2]!r}") from None
    if count <= 0:
        raise UsageError(f"{where}: COUNT must be a positive integer, got {count}")
    if count == 1 and start != stop:
        raise UsageError(f"{where}: COUNT 1 flies START alone and would drop STOP; give "
                         f"{key}={parts[0]}:{parts[0]}:1, or COUNT 2 or more")
    values = np.linspace(start, stop, count)
    try:
        check_grid_values(key, values, scenario)
    except ValueError as e:
        raise UsageError(f"{where}: {e}") from None
    return key, values


MAX_TABLE_ROWS = 200  # the text lists at most this many grid points (evenly spread)


def _cell(x, spec, width):
    return ("n/a" if not math.isfinite(x) else format(x, spec)).rjust(width)


def grid_table(result, max_rows: int | None = None) -> list[str]:
    """The text table of a sweep: one row per grid point (every k-th when there are more than
    ``max_rows``): the swept values, the status, the landing point, range, flight time, apogee."""
    max_rows = MAX_TABLE_ROWS if max_rows is None else max_rows
    keys, out = list(result.values), result.samples.outputs
    n = result.samples.n
    step = max(1, -(-n // max_rows))
    widths = [max(14, len(k) + 2) for k in keys]
    head = "".join(k.rjust(w) for k, w in zip(keys, widths))
    head += f"{'status':>16}{'latitude':>14}{'longitude':>15}{'range_km':>12}{'flight_time_s':>15}"
    head += f"{'apogee_km':>12}"
    lines = ["  " + head]
    for i in range(0, n, step):
        row = "".join(_cell(float(result.values[k][i]), ".6g", w) for k, w in zip(keys, widths))
        row += STATUS_NAMES.get(int(out["status"][i]), str(out["status"][i])).rjust(16)
        row += lat_text(float(out["landing_lat_deg"][i])).rjust(14)
        row += lon_text(float(out["landing_lon_deg"][i])).rjust(15)
        row += _cell(float(out["range_km"][i]), ".3f", 12)
        row += _cell(float(out["flight_time_s"][i]), ".2f", 15)
        row += _cell(float(out["apogee_km"][i]), ".3f", 12)
        lines.append("  " + row)
    if step > 1:
        lines.append(f"  (one grid point in every {step} of {n:,}; all of them in samples.csv with "
                     "--out DIR)")
    return lines


def run(scenario, args) -> CommandResult:
    """The command on parsed arguments (``grid``, ``out``)."""
    t0 = time.perf_counter()
    texts = list(getattr(args, "grid", None) or [])
    if not texts:
        raise UsageError("--grid: give at least one KEY=START:STOP:COUNT")
    if len(texts) > MAX_GRIDS:
        raise UsageError(f"--grid: at most {MAX_GRIDS} grids, got {len(texts)}")
    grids = [parse_grid(t, scenario) for t in texts]
    if len(grids) == 2 and grids[0][0] == grids[1][0]:
        raise UsageError(f"--grid {texts[1]}: {grids[0][0]} is already swept")
    n = int(np.prod([len(v) for _, v in grids]))
    if n > MAX_POINTS:
        raise UsageError(f"--grid: {n} combinations, more than {MAX_POINTS}")
    result = grid_sweep(scenario, grids, chunk=getattr(args, "chunk", None),
                        progress=getattr(args, "progress", None),
                        check=getattr(args, "check", None))
    out = Path(args.out) if getattr(args, "out", None) is not None else None
    if out is not None:
        remove_stale_temporaries(out, ("samples.csv", "summary.json"))
    files = write_sweep_files(result, out) if out is not None else []
    doc = result.to_dict()
    if out is not None:
        doc["files"] = files + ["summary.json"]
    doc["elapsed_s"] = time.perf_counter() - t0
    if out is not None:
        write_json(out / "summary.json", doc)
    counts, stats = result.counts, result.run
    axes_text = " x ".join(f"{k} {v[0]:g}..{v[-1]:g} ({len(v)})" for k, v in grids)
    lines = [f"Sweep: {scenario.source}, {axes_text}",
             f"  flights {n:,}: " + ", ".join(f"{k} {v}" for k, v in counts.items() if v)]
    if "range_km_min" in doc:
        lines.append(f"  range of landed flights {doc['range_km_min']:.3f} .. "
                     f"{doc['range_km_max']:.3f} km")
    lines += check_lines(doc.get("check"))
    lines += grid_table(result)
    if stats.flights_per_s:
        lines.append(f"  {stats.flights_per_s:.0f} flights/s (compilation {stats.compile_s:.2f} s "
                     "excluded)")
    lines.append(f"  elapsed {doc['elapsed_s']:.2f} s")
    if files:
        lines.append(f"  files: {', '.join(doc['files'])}")
    return CommandResult(json=doc, text="\n".join(lines) + "\n", exit_code=0,
                         warnings=check_warnings(doc.get("check"), n))
