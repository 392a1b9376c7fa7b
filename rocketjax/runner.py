"""Monte Carlo flights in chunked, sharded batches, resumable from a store of finished chunks.

:func:`run_batches` flies a stream of input chunks through one compiled batch function (``fly``
vmapped over the chosen leaves, summary mode only; ``dispatch.BlockedBatch``, always in blocks of
``dispatch.LANES_PER_DEVICE`` flights per device, the last one padded with the nominal), so the
results are bit-identical whatever the chunk size or the device count. Memory is bounded by the
chunk: only the per-sample summary values are kept. :func:`run_samples` feeds it the draws of
``rocketjax.dispersion`` (sample i depends only on (seed, i)). With a :class:`ChunkStore` every
finished chunk is written atomically to ``DIR/chunks/chunk_XXXXXX.npz`` and loaded instead of
flown when the run is resumed.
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

from . import dispersion
from .common import has_impact_point
from .dispatch import LANE_QUANTUM, LANES_PER_DEVICE, BlockedBatch, block_size, shared_batch
from .dispersion import INVALID_INPUT
from .flight import batch_axes, fly
from .params import FlightParams, SolverConfig, host_params

__all__ = [
    "OUTPUT_FIELDS",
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
    n_chunks: int = 0
    chunk: int = 0
    batch: int = 0  # compiled batch size (chunk rounded to the device count)
    n_devices: int = 1

    @property
    def flights_per_s(self) -> float | None:
        return self.n_flown / self.loop_s if self.n_flown and self.loop_s > 0 else None


def default_chunk(n: int, devices=None) -> int:
    """Automatic chunk size: 4 compiled batches (4 x 1,024 flights) per device, at most n.

    The chunk is the unit of resuming and of the progress bar; it flies as batches of
    ``LANES_PER_DEVICE`` per device, so it does not change the results."""
    devices = list(devices or jax.devices())
    per = 4 * LANES_PER_DEVICE
    return max(1, min(int(n), per * len(devices)))


def _kernel(base, vals, names, cfg):
    p = base._replace(**dict(zip(names, vals)))
    s = jax.vmap(partial(fly, cfg=cfg, early_exit=True), in_axes=(batch_axes(names),))(p)
    return tuple(getattr(s, f) for f in OUTPUT_FIELDS)


def flyer(names: tuple, cfg: SolverConfig, batch: int, devices=None,
          base: FlightParams | None = None) -> tuple[BlockedBatch, bool]:
    """``fly`` over blocks of ``batch`` flights in which the leaves ``names`` vary, compiled once
    per process and shape of the unbatched leaves ``base`` (its tables; default: scalars and no
    tables) (summary mode; outputs ``OUTPUT_FIELDS``). Returns (batch function, fresh)."""
    names = tuple(names)
    if base is None:
        base = FlightParams(*(0.0 for f in FlightParams._fields
                              if f not in FlightParams._field_defaults))
    base = FlightParams(*(np.asarray(v, np.float64) for v in base))
    shapes = tuple(np.shape(v) for v in base)
    fl, fresh = shared_batch(("fly", names, cfg, shapes),
                             lambda: partial(_kernel, names=names, cfg=cfg), batch, devices)
    if fresh:
        fl.compile(base, tuple(np.zeros(batch) for _ in names))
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

    def load(self, index: int, start: int, count: int, names) -> Chunk | None:
        """The stored chunk if it exists and matches (start, count, names), else None."""
        p = self.path(index)
        if not p.exists():
            return None
        try:
            with np.load(p) as z:
                if (int(z["start"]) != start or int(z["count"]) != count
                        or list(z["names"]) != sorted(names)):
                    return None
                inputs = {k: z["in_" + k] for k in names}
                outputs = {k: z["out_" + k] for k in OUTPUT_FIELDS}
        except Exception:  # a truncated or foreign file: fly the chunk again
            return None
        return Chunk(index, start, count, inputs, outputs, from_store=True)


def _progress(total, enabled):
    from tqdm import tqdm

    if enabled is None:
        enabled = sys.stderr.isatty()
    return tqdm(total=total, disable=not enabled, file=sys.stderr, unit="flight",
                dynamic_ncols=True, leave=False)


def run_batches(base: FlightParams, names: tuple, values_fn: Callable[[int, int], dict], n: int,
                chunk: int, cfg: SolverConfig, *, store: ChunkStore | None = None,
                progress: bool | None = None, stats: RunStats | None = None,
                devices=None, pad_to: int | None = None) -> Iterator[Chunk]:
    """Fly ``n`` flights in chunks of ``chunk``, yielding each finished :class:`Chunk` in order.

    Args:
      base: the unbatched parameters.
      names: the batched ``FlightParams`` leaves (at least one).
      values_fn: ``(start, count) -> {name: (count,) values}``; must be a pure function of its
        arguments (resumed runs call it only for the chunks they fly).
      n: number of flights; ``chunk``: flights per chunk (a chunk flies as blocks of
        ``dispatch.LANES_PER_DEVICE`` flights per device, the last one padded with the nominal).
      cfg: static solver settings.
      store: finished chunks are saved there, and loaded instead of flown when present.
      progress: tqdm bar on stderr; None: only when stderr is a terminal.
      stats: a :class:`RunStats` to fill in.
      pad_to: compile for this batch size instead (>= the chunk; a multiple of the device count
        times ``LANE_QUANTUM``), e.g. to reuse the compiled function of another run.

    Samples without a ground impact point (``common.has_impact_point``: status no_impact,
    nonfinite or step_limit) get NaN landing latitude, longitude and range. Invalid inputs
    (``dispersion.valid_mask``) are not flown: their lanes fly the nominal, their status becomes
    ``INVALID_INPUT`` and every other output NaN (``n_steps`` 0).
    """
    names = tuple(names)
    if not names:
        raise ValueError("run_batches needs at least one batched leaf")
    devices = list(devices or jax.devices())
    nd = len(devices)
    n, chunk = int(n), int(chunk)
    chunk = max(1, min(chunk, n)) if n else max(1, chunk)
    # Every chunk flies as blocks of exactly LANES_PER_DEVICE lanes per device, whatever its size
    # (dispatch.block_size(fixed=True)): one compiled shape keeps the results identical whatever
    # the chunk size or the device count.
    batch = block_size(n, nd, fixed=True)
    if pad_to is not None:
        if pad_to % (nd * LANE_QUANTUM):
            raise ValueError("pad_to must be a multiple of the device count times LANE_QUANTUM")
        batch = int(pad_to)
    stats = stats if stats is not None else RunStats()
    stats.chunk, stats.batch, stats.n_devices = chunk, batch, nd
    n_chunks = -(-n // chunk) if n else 0
    base = FlightParams(*(np.asarray(v, np.float64) for v in base))
    base_vals = {k: float(getattr(base, k)) for k in names}

    t_loop = time.perf_counter()
    compile_s = 0.0
    fl = None
    bar = _progress(n, progress)
    pending = None  # (index, start, count, inputs, valid, device outputs)

    def start_chunk(i):
        nonlocal fl, compile_s
        s = i * chunk
        c = min(chunk, n - s)
        if store is not None:
            got = store.load(i, s, c, names)
            if got is not None:
                return got
        inputs = {k: np.asarray(v, np.float64) for k, v in values_fn(s, c).items()}
        valid = dispersion.valid_mask(inputs, base)
        flown = tuple(np.where(valid, inputs[k], base_vals[k]) for k in names)
        if fl is None:
            fl, fresh = flyer(names, cfg, batch, devices, base)
            if fresh:
                compile_s += fl.compile_s
                stats.compile_s += fl.compile_s
        pending = fl.dispatch(base, flown, fill=tuple(base_vals[k] for k in names))
        return (i, s, c, inputs, valid, pending)

    def finish_chunk(item):
        if isinstance(item, Chunk):
            stats.n_loaded += item.count
            return item
        i, s, c, inputs, valid, pending = item
        res = dict(zip(OUTPUT_FIELDS, BlockedBatch.fetch(pending)))
        gone = ~has_impact_point(res["status"])
        if gone.any():  # no landing point: the state at the horizon is not one
            for k in ("landing_lat_deg", "landing_lon_deg", "range_km"):
                res[k] = np.where(gone, np.nan, res[k])
        bad = ~valid
        if bad.any():
            for k, v in res.items():
                v = v.copy()
                if k == "status":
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

    try:
        if n_chunks:
            pending = start_chunk(0)
        for i in range(n_chunks):
            nxt = start_chunk(i + 1) if i + 1 < n_chunks else None
            ch = finish_chunk(pending)
            pending = nxt
            stats.n_chunks += 1
            bar.update(ch.count)
            yield ch
    finally:
        bar.close()
        stats.loop_s += time.perf_counter() - t_loop - compile_s


def sample_names(spec) -> tuple:
    """The batched leaves of a Monte Carlo run: the dispersed keys (``cd`` when there are none)."""
    return spec.names() or ("cd",)


def run_samples(scenario, n: int, seed: int, chunk: int | None = None, *,
                cfg: SolverConfig | None = None, store: ChunkStore | None = None,
                progress: bool | None = None, stats: RunStats | None = None,
                devices=None) -> Iterator[Chunk]:
    """Monte Carlo flights of ``scenario`` under its dispersion, chunk by chunk (see module doc).

    Args:
      scenario: a ``Scenario``.
      n: number of samples; ``seed``: the run's seed; ``chunk``: flights per chunk (None: auto).
      cfg: solver settings (default ``scenario.solver``).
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
                       stats=stats, devices=devices)


def fly_rows(base: FlightParams, rows: dict, cfg: SolverConfig, chunk: int = 1024,
             devices=None, pad_to: int | None = None) -> dict:
    """Fly a handful of explicit rows (name -> (m,) values) through the batch machinery.

    Returns the concatenated ``OUTPUT_FIELDS`` arrays.
    """
    names = tuple(rows)
    m = len(next(iter(rows.values())))
    parts = list(run_batches(base, names, lambda s, c: {k: np.asarray(v)[s:s + c]
                                                        for k, v in rows.items()},
                             m, min(chunk, m), cfg, progress=False, devices=devices,
                             pad_to=pad_to))
    return {k: np.concatenate([p.outputs[k] for p in parts]) for k in OUTPUT_FIELDS}


@dataclass(frozen=True)
class Samples:
    """The per-sample values of a batch run: arrays in memory, or a handle on its chunk files.

    ``outputs`` (``OUTPUT_FIELDS`` -> (n,) arrays) are always in memory (the statistics need them).
    The inputs flown (batched keys -> (n,) values) are arrays when the run kept them
    (``inputs_in_memory``), else read back from the run's :class:`ChunkStore` chunk by chunk.
    """

    n: int
    base: FlightParams  # the values of every key that is not batched
    names: tuple  # the batched keys
    chunk: int  # samples per chunk
    outputs: dict
    inputs_in_memory: dict | None = None
    store: ChunkStore | None = None

    def chunks(self) -> Iterator[Chunk]:
        """Every chunk in order (from memory, or loaded from the store's files)."""
        n_chunks = -(-self.n // self.chunk) if self.n else 0
        for i in range(n_chunks):
            s = i * self.chunk
            c = min(self.chunk, self.n - s)
            if self.inputs_in_memory is not None:
                yield Chunk(i, s, c, {k: v[s:s + c] for k, v in self.inputs_in_memory.items()},
                            {k: v[s:s + c] for k, v in self.outputs.items()})
                continue
            ch = self.store.load(i, s, c, self.names)
            if ch is None:
                raise FileNotFoundError(f"chunk {i} of the run is missing from {self.store.dir}")
            yield ch

    def inputs(self) -> dict:
        """The inputs flown, name -> (n,) arrays (read from the chunk files when not in memory)."""
        if self.inputs_in_memory is not None:
            return self.inputs_in_memory
        parts = list(self.chunks())
        return {k: np.concatenate([p.inputs[k] for p in parts]) for k in self.names}


def collect_samples(chunks, n: int, base: FlightParams, names: tuple, chunk: int, *,
                    store: ChunkStore | None = None) -> Samples:
    """Gather a run's chunks into :class:`Samples`: outputs in memory; the inputs too unless the
    run has a ``store``, whose chunk files then hold them."""
    keep = store is None
    ins = {k: [] for k in names}
    outs = {k: [] for k in OUTPUT_FIELDS}
    for ch in chunks:
        for k in OUTPUT_FIELDS:
            outs[k].append(ch.outputs[k])
        if keep:
            for k in names:
                ins[k].append(ch.inputs[k])
    cat = {k: np.concatenate(v) if v else np.zeros(0) for k, v in outs.items()}
    inputs = ({k: np.concatenate(v) if v else np.zeros(0) for k, v in ins.items()}
              if keep else None)
    return Samples(int(n), host_params(base), tuple(names), int(chunk), cat, inputs, store)
