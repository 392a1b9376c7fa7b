"""Monte Carlo flights in chunked, sharded batches, resumable from a store of finished chunks.

:func:`run_batches` flies a stream of input chunks through one compiled batch function (``fly``
vmapped over the chosen leaves, summary mode only; ``dispatch.BlockedBatch``, in blocks whose size
depends on the run's number of flights only, ``dispatch.run_block_size``, the last one padded with
the nominal), so the results are bit-identical whatever the chunk size or the device count. Memory
is bounded by the chunk: only the per-sample summary values are kept. :func:`run_samples` feeds it
the draws of ``rocketjax.dispersion`` (sample i depends only on (seed, i)). With a
:class:`ChunkStore` every finished chunk is written atomically to ``DIR/chunks/chunk_XXXXXX.npz``
and loaded instead of flown when the run is resumed.
"""

from __future__ import annotations

import os
import sys
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from functools import partial
from pathlib import Path
from typing import NamedTuple

import jax
import numpy as np

from rocketjax.analysis import dispersion, footprint_stats
from rocketjax.analysis.dispersion import INVALID_INPUT
from rocketjax.core.common import has_impact_point, is_landed
from rocketjax.core.inputs import with_inputs
from rocketjax.core.params import (
    FlightParams,
    SolverConfig,
    body_names,
    host_params,
    input_value,
)
from rocketjax.core.status import INACCURATE
from rocketjax.model import stages
from rocketjax.solver import checks
from rocketjax.solver.dispatch import (
    LANE_QUANTUM,
    LANES_PER_DEVICE,
    BlockedBatch,
    run_block_size,
    shared_batch,
)
from rocketjax.solver.flight import batch_axes, fly
from rocketjax.solver.integrator import max_steps

__all__ = [
    "OUTPUT_FIELDS",
    "BODY_FIELDS",
    "output_fields",
    "body_field",
    "Chunk",
    "RunStats",
    "ChunkStore",
    "flyer",
    "default_chunk",
    "run_batches",
    "sample_names",
    "run_samples",
    "fly_rows",
    "Samples",
    "collect_samples",
]

OUTPUT_FIELDS = (
    "status",
    "landing_lat_deg",
    "landing_lon_deg",
    "range_km",
    "flight_time_s",
    "apogee_km",
    "apogee_time_s",
    "max_q_pa",
    "max_q_time_s",
    "max_speed_mps",
    "max_speed_time_s",
    "burnout_time_s",
    "n_steps",
)
# Each spent stage's per-sample outputs, as ``<body>_<field>`` (``body_field``); the payload's
# own are ``OUTPUT_FIELDS`` plus ``impact_speed_mps`` (models with a vehicle section).
BODY_FIELDS = (
    "status",
    "landing_lat_deg",
    "landing_lon_deg",
    "range_km",
    "flight_time_s",
    "impact_speed_mps",
)


def body_field(body: str, field: str) -> str:
    """The output name of a body's field: the payload's own name, ``<body>_<field>`` for a spent
    stage."""
    return field if body == "payload" else f"{body}_{field}"


def output_fields(model, bodies: bool = True) -> tuple:
    """The per-sample outputs of a run of ``model`` (a ``ModelConfig``): ``OUTPUT_FIELDS``; with
    spent stages (``params.body_names`` past the payload) or canopies also the payload's
    ``impact_speed_mps``; and (``bodies``) each spent stage's ``BODY_FIELDS`` as
    ``<body>_<field>``, in ``body_names`` order. A model without either (the seed's, or a
    ``[vehicle]`` with a rail, guidance or ground height) has the outputs it had before bodies.
    Last, each body's landing error indicator (``checks.indicator_field``: the payload's
    ``landing_error_indicator_m``, then ``<body>_landing_error_indicator_m``; NaN where a run
    was not checked, see :func:`run_batches`)."""
    return _flown_fields(model, bodies) + tuple(
        checks.indicator_field(b) for b in _bodies_flown(model, bodies))


def _bodies_flown(model, bodies: bool = True) -> tuple:
    """The bodies whose outputs a run carries: the payload, and (``bodies``) each spent stage."""
    names = body_names(model)
    return ("payload",) + (tuple(names[1:]) if bodies else ())


def _flown_fields(model, bodies: bool = True) -> tuple:
    """The outputs of the batch function: ``output_fields`` less the error indicators."""
    names = body_names(model)
    speed = len(names) > 1 or bool(getattr(model, "parachutes", ()))
    out = OUTPUT_FIELDS + (("impact_speed_mps",) if speed else ())
    if bodies:
        out += tuple(body_field(b, f) for b in names[1:] for f in BODY_FIELDS)
    return out


class Chunk(NamedTuple):
    """One finished chunk: samples ``start .. start + count - 1``.

    ``inputs``: name -> (count,) values flown of the batched keys (invalid samples: the values
    drawn, not flown). ``outputs``: ``OUTPUT_FIELDS`` name -> (count,) NumPy arrays (``status``
    int32 with ``dispersion.INVALID_INPUT`` for invalid inputs, whose other outputs are NaN).
    """

    index: int
    start: int
    count: int
    inputs: dict
    outputs: dict
    from_store: bool = False


@dataclass
class RunStats:
    """Timings of a run, filled in by :func:`run_batches`."""

    compile_s: float = 0.0  # lowering + compilation of the batch function (0 when cached)
    loop_s: float = 0.0  # wall time of the chunk loop, compilation excluded
    n_flown: int = 0  # samples flown in this process (not loaded from the store)
    n_loaded: int = 0  # samples loaded from finished chunks
    n_remote: int = 0  # samples flown by other processes (``run_batches(remote=...)``)
    n_chunks: int = 0
    chunk: int = 0
    batch: int = 0  # compiled batch size (chunk rounded to the device count)
    check: str = "off"  # how the flights were checked (run_batches' ``check``)
    n_rechecked: int = 0  # flights flown again at half the steps by the check
    n_flagged: int = 0  # ... and judged inaccurate by it (not by the integrator itself)
    n_devices: int = 1

    @property
    def flights_per_s(self) -> float | None:
        flown = self.n_flown + self.n_remote
        return flown / self.loop_s if flown and self.loop_s > 0 else None


def default_chunk(n: int, devices=None) -> int:
    """Automatic chunk size: 4 x ``LANES_PER_DEVICE`` (4,096) flights per device, at most n.

    The chunk is the unit of resuming and of the progress bar; it flies as blocks of
    ``dispatch.run_block_size``, so it does not change the results."""
    devices = list(devices or jax.devices())
    per = 4 * LANES_PER_DEVICE
    return max(1, min(int(n), per * len(devices)))


def _kernel(base, vals, names, cfg, bodies=True):
    """The batch function: ``vals`` holds the columns of ``names`` and, last, each lane's
    ``step_scale`` (1 for the Monte Carlo flights, 0.5 for the error estimate's re-flights), so
    both fly through one compiled function; the iteration budget is the half steps' for every
    lane, as in ``flight.fly_with_estimate``."""
    *cols, scale = vals
    # a stage's input ("stage.NAME.KEY") sets its column of the whole stage_* leaf
    p, fields = with_inputs(base, dict(zip(names, cols)), cfg.model)
    n_max = max_steps(cfg, 0.5)

    def one(q, sc):
        return fly(q, cfg, early_exit=True, step_scale=sc, n_max=n_max, bodies=bodies)

    # a batch that draws stage inputs gathers its pieces' rows (``stages.gathered_pieces``)
    with stages.gathered_pieces(stages.per_flight_tables(fields)):
        s = jax.vmap(one, in_axes=(batch_axes(fields), 0))(p, scale)
    out = tuple(getattr(s, f) for f in OUTPUT_FIELDS)
    if "impact_speed_mps" in _flown_fields(cfg.model, bodies):  # the payload's
        out += (s.bodies[0].impact_speed_mps,)
    if bodies:  # every spent stage's BODY_FIELDS
        out += tuple(getattr(b, f) for b in s.bodies[1:] for f in BODY_FIELDS)
    return out


def flyer(names: tuple, cfg: SolverConfig, batch: int, devices=None,
          base: FlightParams | None = None, bodies: bool = True) -> tuple[BlockedBatch, bool]:
    """``fly`` over blocks of ``batch`` flights in which the leaves ``names`` vary, compiled once
    per process and shape of the unbatched leaves ``base`` (its tables; default: scalars and no
    tables) (summary mode; outputs ``output_fields(cfg.model, bodies)``: ``bodies`` False flies
    no spent stage). Returns (batch function, fresh)."""
    names = tuple(names)
    if base is None:
        base = FlightParams(*(0.0 for f in FlightParams._fields
                              if f not in FlightParams._field_defaults))
    base = FlightParams(*(np.asarray(v, np.float64) for v in base))
    shapes = tuple(np.shape(v) for v in base)
    bodies = bool(bodies) or len(body_names(cfg.model)) <= 1  # no spent stage: one function
    key = ("fly", names, cfg, shapes) + (() if bodies else ("payload only",))
    fl, fresh = shared_batch(key, lambda: partial(_kernel, names=names, cfg=cfg, bodies=bodies),
                             batch, devices)
    if fresh:
        fl.compile(base, tuple(np.zeros(batch) for _ in names) + (np.ones(batch),))
    return fl, fresh


class ChunkStore:
    """Finished chunks of a run, one ``.npz`` per chunk under ``DIR/chunks`` (atomic writes)."""

    def __init__(self, out_dir: Path | str):
        self.dir = Path(out_dir) / "chunks"
        self.dir.mkdir(parents=True, exist_ok=True)

    def path(self, index: int) -> Path:
        return self.dir / f"chunk_{index:06d}.npz"

    def clear(self) -> None:
        """Remove every chunk file (and temporary leftovers) of an earlier run."""
        for pattern in ("chunk_*.npz", ".chunk_*.npz.tmp*"):
            for p in self.dir.glob(pattern):
                p.unlink()

    def save(self, chunk: Chunk) -> None:
        tmp = self.dir / f".chunk_{chunk.index:06d}.npz.tmp{os.getpid()}"
        arrays = {"start": np.int64(chunk.start), "count": np.int64(chunk.count),
                  "names": np.array(sorted(chunk.inputs), dtype="U64")}
        arrays.update({"in_" + k: v for k, v in chunk.inputs.items()})
        arrays.update({"out_" + k: v for k, v in chunk.outputs.items()})
        with open(tmp, "wb") as f:
            np.savez(f, **arrays)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, self.path(chunk.index))

    def has(self, index: int, start: int, count: int, names) -> bool:
        """Whether a finished chunk matching (start, count, names) is stored (reads only the
        file's small header arrays, not its samples)."""
        p = self.path(index)
        if not p.exists():
            return False
        try:
            with np.load(p) as z:
                return (int(z["start"]) == start and int(z["count"]) == count
                        and list(z["names"]) == sorted(names))
        except Exception:  # a truncated or foreign file: not finished
            return False

    def load(self, index: int, start: int, count: int, names,
             fields=OUTPUT_FIELDS) -> Chunk | None:
        """The stored chunk if it exists and matches (start, count, names) and holds the outputs
        ``fields`` (``output_fields`` of the run's model), else None."""
        p = self.path(index)
        if not p.exists():
            return None
        try:
            with np.load(p) as z:
                if (int(z["start"]) != start or int(z["count"]) != count
                        or list(z["names"]) != sorted(names)):
                    return None
                inputs = {k: z["in_" + k] for k in names}
                outputs = {k: z["out_" + k] for k in fields}
        except Exception:  # a truncated or foreign file: fly the chunk again
            return None
        return Chunk(index, start, count, inputs, outputs, from_store=True)


PROGRESS_EVERY_S = 5.0  # progress lines (stderr not a terminal): at most one every this long


def _duration(seconds: float) -> str:
    """A duration in words: 42 s, 3 min 20 s, 5 h 12 min, 3 d 4 h."""
    s = int(round(seconds))
    if s < 60:
        return f"{s} s"
    if s < 3600:
        return f"{s // 60} min {s % 60} s"
    if s < 86400:
        return f"{s // 3600} h {s % 3600 // 60} min"
    return f"{s // 86400} d {s % 86400 // 3600} h"


class LineProgress:
    """Progress as lines on stderr, for runs whose stderr is not a terminal (a log, a pipe).

    The first line comes as soon as a rate is known (after the second chunk: the first carries
    the compilation) when the rest of the run will take longer than ``PROGRESS_EVERY_S``: the
    flights per second and an estimate of the time left; then at most one line every
    ``PROGRESS_EVERY_S`` seconds, and a last one at the end of a run that printed any.
    """

    def __init__(self, total: int, unit: str = "flights", stream=None):
        self.total, self.unit = int(total), unit
        self.stream = stream if stream is not None else sys.stderr
        self.done = 0
        self.flown = 0  # of ``done``: flown in this run (not loaded from a resumed run's chunks)
        self.t0 = time.perf_counter()
        self.t_first = None  # after the first flown chunk (compilation excluded from the rate)
        self.n_first = 0
        self.last = None

    def _rate(self, now):
        if self.t_first is None or now <= self.t_first or self.flown <= self.n_first:
            return None
        return (self.flown - self.n_first) / (now - self.t_first)

    def _line(self, now, final=False):
        rate = self._rate(now)
        pct = 100.0 * self.done / self.total if self.total else 100.0
        text = f"rocketjax: {self.done:,} of {self.total:,} {self.unit} ({pct:.1f} %)"
        if final:
            text += f", done in {_duration(now - self.t0)}"
        elif rate:
            text += (f", {rate:,.0f} {self.unit}/s, about "
                     f"{_duration((self.total - self.done) / rate)} left")
        print(text, file=self.stream, flush=True)
        self.last = now

    def update(self, n: int, flown: bool = True) -> None:
        """``n`` more flights done: flown here, or (``flown=False``) loaded from the finished
        chunks of a resumed run, which count as done but not in the rate."""
        now = time.perf_counter()
        self.done += int(n)
        if not flown:
            return
        self.flown += int(n)
        if self.done >= self.total:
            return
        if self.t_first is None:  # the first chunk carries the compilation: no rate yet
            self.t_first, self.n_first = now, self.flown
            if now - self.t0 >= PROGRESS_EVERY_S:
                self._line(now)
            return
        if self.last is None:  # the estimate, as soon as a rate is known, for a long run
            rate = self._rate(now)
            if (rate and (self.total - self.done) / rate > PROGRESS_EVERY_S) \
                    or now - self.t0 >= PROGRESS_EVERY_S:
                self._line(now)
        elif now - self.last >= PROGRESS_EVERY_S:
            self._line(now)

    def close(self, completed: bool = True) -> None:
        """The last line ("done in ...") of a run that printed any; none for a run that stopped
        before its end (an interrupt, an error: the command says what happened)."""
        if self.last is not None and completed:
            self._line(time.perf_counter(), final=True)


class _NoProgress:
    def update(self, n, flown=True):
        pass

    def close(self, completed=True):
        pass


class _Bar:
    """The tqdm bar, with the interface of :class:`LineProgress`."""

    def __init__(self, total):
        from tqdm import tqdm

        self.bar = tqdm(total=total, file=sys.stderr, unit="flight", dynamic_ncols=True,
                        leave=False)

    def update(self, n, flown=True):
        if flown:
            self.bar.update(n)
        else:  # loaded from a resumed run's chunks: done, but not in the rate
            self.bar.n += n  # shown with the next flown chunk
            self.bar.last_print_n = self.bar.n

    def close(self, completed=True):
        self.bar.close()


def _progress(total, enabled):
    """The progress display: ``True`` a tqdm bar, ``"lines"`` :class:`LineProgress`, ``False``
    none; None: the bar when stderr is a terminal, else the lines."""
    if enabled is None:
        enabled = True if sys.stderr.isatty() else "lines"
    if enabled == "lines":
        return LineProgress(total)
    if not enabled:
        return _NoProgress()
    return _Bar(total)


def run_batches(base: FlightParams, names: tuple, values_fn: Callable[[int, int], dict], n: int,
                chunk: int, cfg: SolverConfig, *, store: ChunkStore | None = None,
                progress: bool | str | None = None, stats: RunStats | None = None,
                devices=None, pad_to: int | None = None,
                step_scales=None, indices=None, remote=None,
                guard: Callable[[int, float], None] | None = None,
                bodies: bool = True, check: bool | None = None) -> Iterator[Chunk]:
    """Fly ``n`` flights in chunks of ``chunk``, yielding each finished :class:`Chunk` in order.

    Args:
      base: the unbatched parameters.
      names: the batched ``FlightParams`` leaves (at least one).
      values_fn: ``(start, count) -> {name: (count,) values}``; must be a pure function of its
        arguments (resumed runs call it only for the chunks they fly).
      n: number of flights; ``chunk``: flights per chunk (a chunk flies as blocks of
        ``dispatch.run_block_size(n, devices)`` flights, the last one padded with the nominal).
      cfg: static solver settings.
      store: finished chunks are saved there, and loaded instead of flown when present.
      progress: True: a tqdm bar on stderr; "lines": :class:`LineProgress`; False: none; None:
        the bar when stderr is a terminal, else the lines.
      stats: a :class:`RunStats` to fill in.
      pad_to: compile for this batch size instead (>= the chunk; a multiple of the device count
        times ``LANE_QUANTUM``), e.g. to reuse the compiled function of another run.
      step_scales: (n,) step scale of each flight (default 1; 0.5 flies it at half the step
        sizes, for an error estimate), through the same compiled function.
      indices: the chunks to fly and yield, in this order (default all of them); chunk i holds
        the samples ``i * chunk .. min((i + 1) * chunk, n) - 1`` whatever the others.
      remote: ``(index, start, count) -> Chunk | None``, asked for every chunk the store does
        not hold before it is flown: a chunk flown by another process (the command line's
        ``cli.distributed``), used as it is (and saved to the store), or None to fly it here.
      bodies: False flies the payload only (no spent stage: their outputs left out), e.g. to
        measure what the spent stages cost.
      check: how every flight is checked (``checks.RUN_CHECKS``; default ``"estimate"``, or
        ``"off"`` when ``step_scales`` is given), through the same compiled function:
        ``"estimate"`` flies it again at half the steps and judges it by that error estimate
        (``checks.judge``: its status, each body's, ``inaccurate`` where a goal is missed; about
        3 times the cost of the run alone); ``"indicator"`` flies it again at
        ``checks.COARSE_STEP_SCALE`` times the steps (about 1.5 times), and only the flights
        that screen picks (``checks.screen``) at half the steps, judged so (in blocks of
        ``LANE_QUANTUM`` rows per device: one more compilation when any is picked); ``"off"``:
        the integrator's own statuses. The landing error indicator of each body
        (``landing_error_indicator_m``, ``<body>_landing_error_indicator_m``) is the estimate
        that judged it: the half-step one, else the coarse indicator; NaN with ``"off"``.
    The outputs are ``output_fields(cfg.model)`` (each spent stage's too). Samples without a
    ground impact point (``common.has_impact_point``: status no_impact, nonfinite or step_limit)
    get NaN landing latitude, longitude and range, and so does each spent stage without one (by
    its own status). Invalid inputs (``dispersion.valid_mask``) are not flown: their lanes fly the
    nominal, their status (every body's) becomes ``INVALID_INPUT`` and every other output NaN
    (``n_steps`` 0).
    """
    names = tuple(names)
    if not names:
        raise ValueError("run_batches needs at least one batched leaf")
    devices = list(devices or jax.devices())
    nd = len(devices)
    n, chunk = int(n), int(chunk)
    chunk = max(1, min(chunk, n)) if n else max(1, chunk)
    # Every chunk flies as blocks of one size per run, whatever the chunk (dispatch.run_block_size:
    # small runs in small blocks): one compiled shape per run keeps the results identical whatever
    # the chunk size or the device count.
    batch = run_block_size(n, nd)
    if pad_to is not None:
        if pad_to % (nd * LANE_QUANTUM):
            raise ValueError("pad_to must be a multiple of the device count times LANE_QUANTUM")
        batch = int(pad_to)
    stats = stats if stats is not None else RunStats()
    stats.chunk, stats.batch, stats.n_devices = chunk, batch, nd
    n_chunks = -(-n // chunk) if n else 0
    order = list(range(n_chunks)) if indices is None else [int(i) for i in indices]
    base = FlightParams(*(np.asarray(v, np.float64) for v in base))
    base_vals = {k: input_value(base, k, cfg.model) for k in names}
    fields = output_fields(cfg.model, bodies)
    flown_fields = _flown_fields(cfg.model, bodies)
    checked_bodies = _bodies_flown(cfg.model, bodies)
    check = checks.run_check(check, step_scales is None)
    stats.check = check
    with_bodies = bodies
    bodies = body_names(cfg.model) if bodies else ()
    refly = None  # the half-step flights' block function, compiled when first needed

    t_loop = time.perf_counter()
    compile_s = 0.0
    fl = None
    bar = _progress(sum(min(chunk, n - i * chunk) for i in order), progress)
    pending = None  # (index, start, count, inputs, valid, device outputs)

    def start_chunk(i):
        nonlocal fl, compile_s
        s = i * chunk
        c = min(chunk, n - s)
        if store is not None:
            got = store.load(i, s, c, names, fields)
            if got is not None:
                return got
        if remote is not None:
            got = remote(i, s, c)
            if got is not None:
                return got
        inputs = {k: np.asarray(v, np.float64) for k, v in values_fn(s, c).items()}
        valid = dispersion.valid_mask(inputs, base)
        flown = tuple(np.where(valid, inputs[k], base_vals[k]) for k in names)
        flown += (np.ones(c) if step_scales is None
                  else np.asarray(step_scales, np.float64)[s:s + c],)
        if fl is None:
            fl, fresh = flyer(names, cfg, batch, devices, base, with_bodies)
            if fresh:
                compile_s += fl.compile_s
                stats.compile_s += fl.compile_s
        fill = tuple(base_vals[k] for k in names)
        pending = fl.dispatch(base, flown, fill=fill + (1.0,))
        other = None
        if check != "off":
            sc = checks.HALF_STEP_SCALE if check == "estimate" else checks.COARSE_STEP_SCALE
            other = fl.dispatch(base, flown[:-1] + (flown[-1] * sc,), fill=fill + (sc,))
        return (i, s, c, inputs, valid, (flown, pending, other))

    def checked(res, flown, other):
        """``res`` with the check's indicators and judged statuses (``check`` above)."""
        nonlocal refly, compile_s
        other = dict(zip(flown_fields, BlockedBatch.fetch(other)))
        out = dict(res)
        if check == "estimate":
            est, judged = checks.judge(res, other, checked_bodies)
            for b in checked_bodies:
                out[body_field(b, "status")] = judged[b]
                out[checks.indicator_field(b)] = est[body_field(b, "landing_m")]
            stats.n_rechecked += len(judged["payload"])
            stats.n_flagged += int(np.sum((judged["payload"] == INACCURATE)
                                          & (res["status"] != INACCURATE)))
            return out
        ind, again = checks.screen(res, other, checked_bodies)
        for b in checked_bodies:
            out[checks.indicator_field(b)] = ind[body_field(b, "landing_m")]
        idx = np.flatnonzero(again)
        if not idx.size:
            return out
        if refly is None:
            refly, fresh = flyer(names, cfg, LANE_QUANTUM * nd, devices, base, with_bodies)
            if fresh:
                compile_s += refly.compile_s
                stats.compile_s += refly.compile_s
        rows = tuple(col[idx] for col in flown[:-1]) + (flown[-1][idx] * checks.HALF_STEP_SCALE,)
        half = dict(zip(flown_fields, refly(base, rows)))
        est, judged = checks.judge({k: v[idx] for k, v in res.items()}, half, checked_bodies)
        for b in checked_bodies:
            st = out[body_field(b, "status")] = out[body_field(b, "status")].copy()
            st[idx] = judged[b]
            col = out[checks.indicator_field(b)] = out[checks.indicator_field(b)].copy()
            col[idx] = est[body_field(b, "landing_m")]
        stats.n_rechecked += idx.size
        stats.n_flagged += int(np.sum((judged["payload"] == INACCURATE)
                                      & (res["status"][idx] != INACCURATE)))
        return out

    def finish_chunk(item):
        if isinstance(item, Chunk):
            if item.from_store:
                stats.n_loaded += item.count
            else:  # flown by another process
                if store is not None:
                    store.save(item)
                stats.n_remote += item.count
            return item
        i, s, c, inputs, valid, (flown, pending, other) = item
        res = dict(zip(flown_fields, (np.asarray(v) for v in BlockedBatch.fetch(pending))))
        if other is not None:
            res = checked(res, flown, other)
        else:
            res.update({checks.indicator_field(b): np.full(c, np.nan) for b in checked_bodies})
        for b in bodies or ("payload",):
            gone = ~has_impact_point(res[body_field(b, "status")])
            if gone.any():  # no landing point: the state at the horizon is not one
                for k in ("landing_lat_deg", "landing_lon_deg", "range_km"):
                    k = body_field(b, k)
                    res[k] = np.where(gone, np.nan, res[k])
        bad = ~valid
        if bad.any():
            for k, v in res.items():
                v = v.copy()
                if k == "status" or k.endswith("_status"):
                    v[bad] = INVALID_INPUT
                elif k == "n_steps":
                    v[bad] = 0
                else:
                    v[bad] = np.nan
                res[k] = v
        ch = Chunk(i, s, c, inputs, res)
        if store is not None:
            store.save(ch)
        stats.n_flown += c
        return ch

    completed = False
    total = sum(min(chunk, n - i * chunk) for i in order)
    done = flown = 0
    t_first = None  # after the first chunk flown here (it carries the compilation)
    n_first = 0
    try:
        if order:
            pending = start_chunk(order[0])
        for k in range(len(order)):
            nxt = start_chunk(order[k + 1]) if k + 1 < len(order) else None
            ch = finish_chunk(pending)
            pending = nxt
            stats.n_chunks += 1
            done += ch.count
            bar.update(ch.count, flown=not ch.from_store)
            if not ch.from_store:
                flown += ch.count
                now = time.perf_counter()
                if t_first is None:
                    t_first, n_first = now, flown
                elif guard is not None and done < total and now > t_first:
                    guard(total - done, (flown - n_first) / (now - t_first))
            yield ch
        completed = True
    finally:
        bar.close(completed)
        stats.loop_s += time.perf_counter() - t_loop - compile_s


def sample_names(spec) -> tuple:
    """The batched leaves of a Monte Carlo run: the dispersed keys (``cd`` when there are none)."""
    return spec.names() or ("cd",)


def run_samples(scenario, n: int, seed: int, chunk: int | None = None, *,
                cfg: SolverConfig | None = None, store: ChunkStore | None = None,
                progress: bool | None = None, stats: RunStats | None = None,
                devices=None, indices=None, remote=None, guard=None,
                check=None) -> Iterator[Chunk]:
    """Monte Carlo flights of ``scenario`` under its dispersion, chunk by chunk (see module doc).

    Args:
      scenario: a ``Scenario``.
      n: number of samples; ``seed``: the run's seed; ``chunk``: flights per chunk (None: auto).
      cfg: solver settings (default ``scenario.solver``).
      indices, remote, guard, check: as :func:`run_batches` (a share of the chunks; chunks
        flown elsewhere; a check of the projected time; how every flight is checked).
    Yields:
      :class:`Chunk` with ``inputs`` the values flown of every dispersed key.
    """
    spec = scenario.dispersion
    base = scenario.params()
    cfg = scenario.solver if cfg is None else cfg
    names = sample_names(spec)
    chunk = default_chunk(n, devices) if chunk is None else chunk

    if spec.entries:
        def values_fn(s, c):
            return dispersion.sample_inputs(spec, base, seed, s, c)

        # compile the sampler outside the timed loop (its compile counts as compilation)
        stats = stats if stats is not None else RunStats()
        t0 = time.perf_counter()
        dispersion.sample_inputs(spec, base, seed, 0, 1)
        stats.compile_s += time.perf_counter() - t0
    else:
        def values_fn(s, c):
            return {"cd": np.full(c, float(base.cd))}
    return run_batches(base, names, values_fn, n, chunk, cfg, store=store, progress=progress,
                       stats=stats, devices=devices, indices=indices, remote=remote, guard=guard,
                       check=check)


def fly_rows(base: FlightParams, rows: dict, cfg: SolverConfig, chunk: int = 1024,
             devices=None, pad_to: int | None = None, step_scales=None) -> dict:
    """Fly a handful of explicit rows (name -> (m,) values) through the batch machinery
    (``step_scales``: (m,) step scale of each row, default 1).

    Returns the concatenated ``output_fields(cfg.model)`` arrays.
    """
    names = tuple(rows)
    m = len(next(iter(rows.values())))
    parts = list(run_batches(base, names, lambda s, c: {k: np.asarray(v)[s:s + c]
                                                        for k, v in rows.items()},
                             m, min(chunk, m), cfg, progress=False, devices=devices,
                             pad_to=pad_to, step_scales=step_scales))
    return {k: np.concatenate([p.outputs[k] for p in parts]) for k in output_fields(cfg.model)}


@dataclass(frozen=True)
class Samples:
    """The per-sample values of a batch run: arrays in memory, or a handle on its chunk files.

    ``outputs`` (``OUTPUT_FIELDS`` -> arrays) are in memory for the first ``n_kept`` samples (all
    of them up to ``footprint_stats.SUBSAMPLE_MAX``; beyond, only the sums of ``beyond`` are
    kept, so memory stays bounded for any number of samples). The inputs flown (batched keys ->
    values) are arrays when the run kept them (``inputs_in_memory``, the same first samples),
    else read back from the run's :class:`ChunkStore` chunk by chunk, as are the chunks past
    ``n_kept``.
    """

    n: int
    base: FlightParams  # the values of every key that is not batched
    names: tuple  # the batched keys
    chunk: int  # samples per chunk
    outputs: dict
    inputs_in_memory: dict | None = None
    store: ChunkStore | None = None
    beyond: object = None  # footprint_stats.BeyondSubsample of the samples past n_kept, or None
    # each spent stage's BeyondSubsample (body name -> it), or None
    beyond_bodies: dict | None = None

    @property
    def fields(self) -> tuple:
        """The per-sample outputs (``output_fields`` of the run's model)."""
        return tuple(self.outputs)

    @property
    def n_kept(self) -> int:
        """Samples whose outputs are in memory."""
        return len(self.outputs["status"]) if "status" in self.outputs else self.n

    def chunks(self) -> Iterator[Chunk]:
        """Every chunk in order (from memory, or loaded from the store's files)."""
        n_chunks = -(-self.n // self.chunk) if self.n else 0
        for i in range(n_chunks):
            s = i * self.chunk
            c = min(self.chunk, self.n - s)
            if self.inputs_in_memory is not None and s + c <= self.n_kept:
                yield Chunk(i, s, c, {k: v[s:s + c] for k, v in self.inputs_in_memory.items()},
                            {k: v[s:s + c] for k, v in self.outputs.items()})
                continue
            if self.store is None:
                raise ValueError(f"samples past the first {self.n_kept:,} were not kept: run "
                                 "with a ChunkStore to read them back")
            ch = self.store.load(i, s, c, self.names, self.fields)
            if ch is None:
                raise FileNotFoundError(f"chunk {i} of the run is missing from {self.store.dir}")
            yield ch

    def inputs(self) -> dict:
        """The inputs flown, name -> (n,) arrays (read from the chunk files when not in memory)."""
        if self.inputs_in_memory is not None and self.n_kept == self.n:
            return self.inputs_in_memory
        parts = list(self.chunks())
        return {k: np.concatenate([p.inputs[k] for p in parts]) for k in self.names}

    def rows(self, indices) -> dict:
        """The inputs flown of the samples ``indices`` (name -> (m,) arrays, in that order),
        reading only the chunks that hold them."""
        indices = np.asarray(indices, np.int64)
        if self.inputs_in_memory is not None and (not indices.size
                                                  or indices.max() < self.n_kept):
            return {k: np.asarray(v)[indices] for k, v in self.inputs_in_memory.items()}
        out = {k: np.empty(len(indices)) for k in self.names}
        for ci in np.unique(indices // self.chunk):
            s = int(ci) * self.chunk
            c = min(self.chunk, self.n - s)
            ch = self.store.load(int(ci), s, c, self.names) if self.store is not None else None
            if ch is None:
                raise FileNotFoundError(f"chunk {int(ci)} of the run is not available")
            sel = indices // self.chunk == ci
            for k in self.names:
                out[k][sel] = ch.inputs[k][indices[sel] - s]
        return out


def collect_samples(chunks, n: int, base: FlightParams, names: tuple, chunk: int, *,
                    store: ChunkStore | None = None, max_kept: int | None = None,
                    earth: str = "sphere", fields=None) -> Samples:
    """Gather a run's chunks into :class:`Samples`: the outputs of the first ``max_kept``
    samples (default ``footprint_stats.SUBSAMPLE_MAX``) in memory, the inputs too unless the run
    has a ``store``, whose chunk files then hold them; the samples past them only as the running
    sums of a ``footprint_stats.BeyondSubsample`` (about the first samples' mean landing, in the
    map of ``earth``), one per body. ``fields``: the outputs (default: the first chunk's, else
    ``OUTPUT_FIELDS``)."""
    max_kept = footprint_stats.SUBSAMPLE_MAX if max_kept is None else int(max_kept)
    keep = store is None
    ins = {k: [] for k in names}
    outs = None if fields is None else {k: [] for k in fields}
    kept = 0
    beyond = None
    for ch in chunks:
        if outs is None:
            outs = {k: [] for k in ch.outputs}
        take = max(0, min(ch.count, max_kept - kept))
        if take:
            for k in outs:
                outs[k].append(ch.outputs[k][:take])
            if keep:
                for k in names:
                    ins[k].append(ch.inputs[k][:take])
            kept += take
        if take < ch.count:
            if beyond is None:
                beyond = {b: _beyond(outs, b, earth) for b in _bodies_of(outs)}
            for b, acc in beyond.items():
                acc.add({f: ch.outputs[body_field(b, f)][take:]
                         for f in ("status", "landing_lat_deg", "landing_lon_deg")})
    if outs is None:
        outs = {k: [] for k in OUTPUT_FIELDS}
    cat = {k: np.concatenate(v) if v else np.zeros(0) for k, v in outs.items()}
    inputs = ({k: np.concatenate(v) if v else np.zeros(0) for k, v in ins.items()}
              if keep else None)
    payload = beyond.pop("payload") if beyond else None
    return Samples(int(n), host_params(base), tuple(names), int(chunk), cat, inputs, store,
                   payload, beyond or None)


def _bodies_of(outputs) -> list:
    """The bodies whose outputs a run carries: the payload, then each ``<body>_status``."""
    return ["payload"] + [k[:-len("_status")] for k in outputs if k.endswith("_status")]


def _beyond(outs, body, earth):
    """A body's ``BeyondSubsample`` about the mean landing of its samples kept so far."""
    st = np.concatenate(outs[body_field(body, "status")]) if outs["status"] else np.zeros(0, int)
    landed = is_landed(st)
    centre = (0.0, 0.0)
    if landed.any():
        centre = footprint_stats.mean_point(
            np.concatenate(outs[body_field(body, "landing_lat_deg")])[landed],
            np.concatenate(outs[body_field(body, "landing_lon_deg")])[landed])
    return footprint_stats.BeyondSubsample(centre, earth)
