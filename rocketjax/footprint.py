"""Landing footprints: Monte Carlo at scale and linear covariance, with statistics and files.

Running. :func:`run_batches` flies a stream of input chunks through one compiled, sharded batch
function (``fly`` vmapped over the chosen leaves, summary mode only): the chunk size is fixed for a
run and the last chunk is padded, so there is one compilation; each chunk is split over
``jax.devices()`` with ``NamedSharding(Mesh(devices, ('batch',)), PartitionSpec('batch'))``.
Memory is bounded by the chunk: only the per-sample summary values are kept. Each device's share
of the batch is a multiple of ``LANE_QUANTUM`` lanes (:func:`padded_batch`), so results are
bit-identical whatever the chunk size or device count. :func:`run_samples` feeds it the draws of
``rocketjax.dispersion`` (sample i depends only on (seed, i)). With a :class:`ChunkStore` every
finished chunk is written atomically to ``DIR/chunks/chunk_XXXXXX.npz`` and skipped when resumed.

Statistics (:func:`mc_statistics`), on the landed samples only:

* mean landing point: the normalised mean of the landing unit vectors;
* local east/north coordinates [km] about it: the azimuthal equidistant projection (east = R c sin
  b, north = R c cos b for central angle c and bearing b from the mean), exact distances from the
  centre at any footprint size; ``cov_en_km2`` is the sample covariance (ddof 1) of those;
* ellipses for 1, 2, 3 sigma: semi-axes k sqrt(eigenvalue) with 2-D chi-square probability
  1 - exp(-k^2 / 2) (0.393469, 0.864665, 0.988891); orientation of the major axis clockwise from
  north in [0, 180);
* ``cep50_km``, ``r90_km``, ``r95_km``: empirical 50/90/95 % quantiles of the great-circle miss
  distance from the mean landing point;
* bootstrap 95 % intervals of the 1-sigma semi-axes (200 resamples, fixed seed);
* 5/50/95 % percentiles of apogee, maximum dynamic pressure, flight time and range.

Linear covariance (:func:`linear_footprint`): the Jacobian J (2 x k) of (east, north) [km] of the
landing point with respect to the k dispersed inputs, by ``jax.jacfwd`` of ``fly`` at the mean
inputs (the nominal values; a uniform's midpoint), in the tangent plane of that landing point
(where it coincides with the azimuthal equidistant projection to first order); the input
covariance Sigma = D C D (``dispersion.input_covariance``); Sigma_landing = J Sigma J^T. The
per-input variance budget splits trace(Sigma_landing) = sum_ij Sigma_ij (J_i . J_j) by input: input
i gets its own term Sigma_ii |J_i|^2 plus half of every cross term with another input (the pair's
two symmetric terms are split evenly), so the shares sum to 1 and a negatively correlated pair can
give a negative share.
"""

from __future__ import annotations

import csv
import hashlib
import json
import math
import os
import sys
import time
from dataclasses import dataclass
from functools import lru_cache, partial
from pathlib import Path
from typing import Callable, Iterator, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from jax.sharding import Mesh, NamedSharding, PartitionSpec

from . import dispersion
from .constants import R_EARTH_M
from .dispersion import INVALID_INPUT, STATUS_NAMES
from .flight import as_params, batch_axes, fly
from .integrator import FLYING, IMPACT_POWERED, LANDED
from .params import LAUNCH_KEYS, VEHICLE_KEYS, FlightParams, SolverConfig

__all__ = [
    "OUTPUT_FIELDS",
    "CSV_INPUT_COLUMNS",
    "CSV_OUTPUT_COLUMNS",
    "CHI2_PROBABILITIES",
    "Chunk",
    "RunStats",
    "ChunkStore",
    "BatchFlyer",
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
CSV_INPUT_COLUMNS = LAUNCH_KEYS + VEHICLE_KEYS
CSV_OUTPUT_COLUMNS = ("landing_lat_deg", "landing_lon_deg", "range_km", "flight_time_s",
                      "apogee_km", "max_q_pa", "max_speed_mps")
CSV_COLUMNS = ("sample",) + CSV_INPUT_COLUMNS + ("status",) + CSV_OUTPUT_COLUMNS

SIGMAS = (1, 2, 3)
# 2-D chi-square: P(r^2 <= k^2) = 1 - exp(-k^2 / 2)
CHI2_PROBABILITIES = {k: round(1.0 - math.exp(-0.5 * k * k), 6) for k in SIGMAS}
BOOTSTRAP_RESAMPLES = 200
BOOTSTRAP_SEED = 20240611
PERCENTILES = (5, 50, 95)
MAX_KML_POINTS = 5000
MAX_PLOT_POINTS = 20000
LANE_QUANTUM = 64  # lanes per device: a multiple of this (bit-identical results; padded_batch)
DEG = math.pi / 180.0
R_EARTH_KM = R_EARTH_M / 1e3


# ---------------------------------------------------------------------------------------------
# Running
# ---------------------------------------------------------------------------------------------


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


LANES_PER_DEVICE = 1024  # the one compiled batch per device (see run_batches)


def padded_batch(chunk: int, n_devices: int) -> int:
    """Compiled batch of a chunk: rounded up to ``n_devices * LANE_QUANTUM`` lanes.

    Every device then holds a multiple of ``LANE_QUANTUM`` lanes, so every lane goes through the
    same (vectorised) machine code whatever the chunk size or device count: XLA's CPU code takes
    another path (a scalar remainder loop, with e.g. a different ``atan2``) for lanes past the last
    full SIMD block, which changed the last bits of a range when a device held only 4 lanes.
    """
    q = n_devices * LANE_QUANTUM
    return -(-int(chunk) // q) * q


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


class BatchFlyer:
    """``fly`` over a batch of ``batch`` flights in which the leaves ``names`` vary, compiled once.

    The batch axis is sharded over ``devices`` (``batch`` must be a multiple of their number).
    Use :func:`get_flyer` to share compiled instances.
    """

    def __init__(self, names: tuple, cfg: SolverConfig, batch: int, devices=None):
        self.names, self.cfg, self.batch = tuple(names), cfg, int(batch)
        self.devices = list(devices or jax.devices())
        if self.batch % len(self.devices):
            raise ValueError("batch must be a multiple of the device count")
        mesh = Mesh(np.array(self.devices), ("batch",))
        self.sharding = NamedSharding(mesh, PartitionSpec("batch"))
        repl = NamedSharding(mesh, PartitionSpec())
        fn = jax.jit(partial(_kernel, names=self.names, cfg=cfg),
                     in_shardings=(repl, self.sharding), out_shardings=self.sharding)
        f64 = jnp.float64
        base_spec = FlightParams(*(jax.ShapeDtypeStruct((), f64, sharding=repl)
                                   for _ in FlightParams._fields))
        vals_spec = tuple(jax.ShapeDtypeStruct((self.batch,), f64, sharding=self.sharding)
                          for _ in self.names)
        t0 = time.perf_counter()
        self._compiled = fn.lower(base_spec, vals_spec).compile()
        self.compile_s = time.perf_counter() - t0
        self._repl = repl

    def dispatch(self, base: FlightParams, values: dict):
        """Start the batch (asynchronously). ``values``: name -> (batch,) float64 arrays."""
        arrs = []
        for n in self.names:
            host = np.ascontiguousarray(values[n], np.float64)
            arrs.append(jax.make_array_from_callback((self.batch,), self.sharding,
                                                     lambda idx, h=host: h[idx]))
        base_arr = FlightParams(*(jax.make_array_from_callback(
            (), self._repl, lambda idx, v=np.float64(v): np.asarray(v)) for v in base))
        return self._compiled(base_arr, tuple(arrs))

    @staticmethod
    def fetch(out) -> dict:
        """NumPy copies of a dispatched batch's outputs (gathered over hosts when needed)."""
        res = {}
        for name, x in zip(OUTPUT_FIELDS, out):
            if x.is_fully_addressable:
                res[name] = np.asarray(x)
            else:  # multi-host (jax.distributed): gather the global array on every process
                from jax.experimental import multihost_utils
                res[name] = np.asarray(multihost_utils.process_allgather(x, tiled=True))
        return res


_FLYERS: dict = {}


def get_flyer(names, cfg, batch, devices=None) -> tuple[BatchFlyer, bool]:
    """A compiled :class:`BatchFlyer`, shared per (names, cfg, batch, devices). (flyer, fresh)."""
    devices = list(devices or jax.devices())
    key = (tuple(names), cfg, int(batch), tuple(d.id for d in devices), devices[0].platform)
    if key in _FLYERS:
        return _FLYERS[key], False
    fl = BatchFlyer(names, cfg, batch, devices)
    _FLYERS[key] = fl
    return fl, True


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
      n: number of flights; ``chunk``: flights per chunk (the compiled batch is
        :func:`padded_batch`; short chunks are padded with the nominal).
      cfg: static solver settings.
      store: finished chunks are saved there, and loaded instead of flown when present.
      progress: tqdm bar on stderr; None: only when stderr is a terminal.
      stats: a :class:`RunStats` to fill in.
      pad_to: compile for this batch size instead (>= the chunk; a multiple of the device count
        times ``LANE_QUANTUM``), e.g. to reuse the compiled function of another run.

    Samples with status no_impact, nonfinite or step_limit (iteration budget used up) get NaN landing
    latitude, longitude and range (the state at the horizon is no landing point). Invalid inputs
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
    # Every chunk flies as batches of exactly LANES_PER_DEVICE lanes per device, whatever its
    # size: XLA compiles other batch sizes differently (remainder loops, multi-threaded loop
    # splits) and that changes the last bits of some flights, so one compiled shape is what
    # keeps results identical whatever --chunk or the device count.
    batch = LANES_PER_DEVICE * nd
    if pad_to is not None:
        if pad_to % (nd * LANE_QUANTUM):
            raise ValueError("pad_to must be a multiple of the device count times LANE_QUANTUM")
        batch = int(pad_to)
    stats = stats if stats is not None else RunStats()
    stats.chunk, stats.batch, stats.n_devices = chunk, batch, nd
    n_chunks = -(-n // chunk) if n else 0
    base = FlightParams(*(float(v) for v in base))
    base_vals = {k: float(getattr(base, k)) for k in names}

    t_loop = time.perf_counter()
    compile_s = 0.0
    flyer = None
    bar = _progress(n, progress)
    pending = None  # (index, start, count, inputs, valid, device outputs)

    def start_chunk(i):
        nonlocal flyer, compile_s
        s = i * chunk
        c = min(chunk, n - s)
        if store is not None:
            got = store.load(i, s, c, names)
            if got is not None:
                return got
        inputs = {k: np.asarray(v, np.float64) for k, v in values_fn(s, c).items()}
        valid = dispersion.valid_mask(inputs, base)
        n_sub = -(-c // batch)
        flown = {}
        for k in names:
            x = np.full(n_sub * batch, base_vals[k])
            x[:c] = np.where(valid, inputs[k], base_vals[k])
            flown[k] = x
        if flyer is None:
            flyer, fresh = get_flyer(names, cfg, batch, devices)
            if fresh:
                compile_s += flyer.compile_s
                stats.compile_s += flyer.compile_s
        outs = [flyer.dispatch(base, {k: v[j * batch:(j + 1) * batch] for k, v in flown.items()})
                for j in range(n_sub)]
        return (i, s, c, inputs, valid, outs)

    def finish_chunk(item):
        if isinstance(item, Chunk):
            stats.n_loaded += item.count
            return item
        i, s, c, inputs, valid, outs = item
        got = [BatchFlyer.fetch(o) for o in outs]
        res = {k: np.concatenate([g[k] for g in got])[:c] for k in got[0]}
        gone = ~np.isin(res["status"], (LANDED, IMPACT_POWERED))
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


def collect_chunks(chunks, writer=None) -> dict:
    """Concatenate the outputs of finished chunks, streaming each to ``writer`` (a
    ``SamplesCsv``, closed at the end, aborted if the run stops on an exception)."""
    parts = {k: [] for k in OUTPUT_FIELDS}
    try:
        for ch in chunks:
            for k in OUTPUT_FIELDS:
                parts[k].append(ch.outputs[k])
            if writer is not None:
                writer.write(ch)
    except BaseException:
        if writer is not None:
            writer.abort()
        raise
    if writer is not None:
        writer.close()
    return {k: np.concatenate(v) if v else np.zeros(0) for k, v in parts.items()}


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


# ---------------------------------------------------------------------------------------------
# samples.csv
# ---------------------------------------------------------------------------------------------


class SamplesCsv:
    """Streaming writer of ``samples.csv`` (``CSV_COLUMNS``); values as ``repr(float)``.

    Written to a temporary file and moved into place by :meth:`close` (so an interrupted run never
    leaves a partial ``samples.csv``); :meth:`abort` removes the temporary file.
    """

    def __init__(self, path: Path | str, base: FlightParams):
        self.path = Path(path)
        self.tmp = self.path.with_name(f".{self.path.name}.tmp{os.getpid()}")
        self._f = open(self.tmp, "w", newline="")
        self._f.write(",".join(CSV_COLUMNS) + "\n")
        self._base = {k: repr(float(getattr(base, k))) for k in CSV_INPUT_COLUMNS}

    def write(self, chunk: Chunk) -> None:
        c = chunk.count
        cols = [[str(i) for i in range(chunk.start, chunk.start + c)]]
        for k in CSV_INPUT_COLUMNS:
            if k in chunk.inputs:
                cols.append(list(map(repr, np.asarray(chunk.inputs[k], np.float64).tolist())))
            else:
                cols.append([self._base[k]] * c)
        cols.append([STATUS_NAMES.get(s, f"status_{s}") for s in chunk.outputs["status"].tolist()])
        for k in CSV_OUTPUT_COLUMNS:
            cols.append(list(map(repr, np.asarray(chunk.outputs[k], np.float64).tolist())))
        self._f.write("".join(",".join(r) + "\n" for r in zip(*cols)))

    def close(self) -> None:
        self._f.close()
        os.replace(self.tmp, self.path)

    def abort(self) -> None:
        self._f.close()
        try:
            self.tmp.unlink()
        except FileNotFoundError:
            pass


def read_samples_csv(path) -> list[dict]:
    """Rows of a ``samples.csv`` as dicts (floats exact; ``sample`` int; ``status`` str)."""
    rows = []
    with open(path, newline="") as f:
        for r in csv.DictReader(f):
            rows.append({k: (int(v) if k == "sample" else v if k == "status" else float(v))
                         for k, v in r.items()})
    return rows


# ---------------------------------------------------------------------------------------------
# Statistics
# ---------------------------------------------------------------------------------------------


def status_counts(status: np.ndarray) -> dict[str, int]:
    """Count of every final status name, zeros included ("flying" never ends a flight: a flight
    that uses up the integrator's iteration budget ends as "step_limit")."""
    status = np.asarray(status)
    return {name: int(np.count_nonzero(status == code)) for code, name in STATUS_NAMES.items()
            if code != FLYING}


def mean_point(lat_deg, lon_deg) -> tuple[float, float]:
    """Mean point on the sphere: the normalised mean of the unit vectors (lat, lon) [deg]."""
    lat, lon = np.asarray(lat_deg) * DEG, np.asarray(lon_deg) * DEG
    x = np.mean(np.cos(lat) * np.cos(lon))
    y = np.mean(np.cos(lat) * np.sin(lon))
    z = np.mean(np.sin(lat))
    lat0 = math.degrees(math.atan2(z, math.hypot(x, y)))
    return float(lat0), float(math.degrees(math.atan2(y, x)))


def to_east_north_km(lat_deg, lon_deg, lat0_deg, lon0_deg):
    """Azimuthal equidistant (east, north) [km] of points about the centre (lat0, lon0)."""
    la, lo = np.asarray(lat_deg) * DEG, np.asarray(lon_deg) * DEG
    la0, lo0 = lat0_deg * DEG, lon0_deg * DEG
    dlo = lo - lo0
    # central angle by atan2 of |cross| and dot of the unit vectors (accurate at all distances)
    sx = np.cos(la) * np.sin(dlo)
    sy = math.cos(la0) * np.sin(la) - math.sin(la0) * np.cos(la) * np.cos(dlo)
    cz = math.sin(la0) * np.sin(la) + math.cos(la0) * np.cos(la) * np.cos(dlo)
    c = np.arctan2(np.hypot(sx, sy), cz)
    b = np.arctan2(sx, sy)  # bearing clockwise from north
    return R_EARTH_KM * c * np.sin(b), R_EARTH_KM * c * np.cos(b)


def from_east_north_km(east_km, north_km, lat0_deg, lon0_deg):
    """Inverse of :func:`to_east_north_km`: (lat, lon) [deg], lon in (-180, 180]."""
    e, n = np.asarray(east_km, np.float64), np.asarray(north_km, np.float64)
    c = np.hypot(e, n) / R_EARTH_KM
    b = np.arctan2(e, n)
    la0, lo0 = lat0_deg * DEG, lon0_deg * DEG
    sin_la = math.sin(la0) * np.cos(c) + math.cos(la0) * np.sin(c) * np.cos(b)
    la = np.arcsin(np.clip(sin_la, -1.0, 1.0))
    lo = lo0 + np.arctan2(np.sin(b) * np.sin(c) * math.cos(la0),
                          np.cos(c) - math.sin(la0) * np.sin(la))
    lo = (lo + math.pi) % (2 * math.pi) - math.pi
    return la / DEG, lo / DEG


def ellipse_axes(cov) -> tuple[float, float, float]:
    """(1-sigma semi-major [km], semi-minor [km], orientation [deg]) of a 2x2 (east, north) cov.

    Orientation: the major axis, clockwise from north, in [0, 180).
    """
    cov = np.asarray(cov, np.float64)
    w, v = np.linalg.eigh(0.5 * (cov + cov.T))
    w = np.clip(w, 0.0, None)
    e, n = v[0, 1], v[1, 1]  # eigenvector of the largest eigenvalue
    orient = math.degrees(math.atan2(e, n)) % 180.0
    if orient >= 180.0 - 1e-12:
        orient = 0.0
    return float(math.sqrt(w[1])), float(math.sqrt(w[0])), float(orient)


def ellipses(cov) -> list[dict]:
    """The 1, 2, 3-sigma ellipses of a 2x2 (east, north) covariance [km^2]."""
    a, b, o = ellipse_axes(cov)
    return [{"sigma": k, "probability": CHI2_PROBABILITIES[k], "semi_major_km": k * a,
             "semi_minor_km": k * b, "orientation_deg": o} for k in SIGMAS]


def radial_quantiles(east_km, north_km) -> dict:
    """Empirical ``cep50_km``, ``r90_km``, ``r95_km`` of the distances from the origin."""
    r = np.hypot(np.asarray(east_km), np.asarray(north_km))
    q = np.quantile(r, [0.5, 0.9, 0.95])
    return {"cep50_km": float(q[0]), "r90_km": float(q[1]), "r95_km": float(q[2])}


def gaussian_radial_quantiles(cov, probs=(0.5, 0.9, 0.95)) -> list[float]:
    """Radii [km] holding the probabilities ``probs`` of a zero-mean 2-D Gaussian of ``cov``.

    P(|x| <= R) = 1/(2 pi sqrt(det)) * integral over theta of (1 - exp(-R^2 q / 2)) / q, with
    q(theta) = u^T cov^-1 u (spectral trapezoid rule), solved for R by bisection. A degenerate
    (rank-1) covariance uses the 1-D normal.
    """
    a, b, _ = ellipse_axes(cov)
    if a == 0.0:
        return [0.0 for _ in probs]
    if b < 1e-9 * a:
        from scipy.special import ndtri
        return [float(a * ndtri(0.5 * (1.0 + p))) for p in probs]
    th = np.linspace(0.0, 2 * math.pi, 1024, endpoint=False)
    q = (np.cos(th) / a) ** 2 + (np.sin(th) / b) ** 2

    def prob(r):
        return float(np.mean((1.0 - np.exp(-0.5 * r * r * q)) / q) / (a * b))

    out = []
    for p in probs:
        lo, hi = 0.0, 10.0 * a
        for _ in range(100):
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if prob(mid) < p else (lo, mid)
        out.append(0.5 * (lo + hi))
    return out


def bootstrap_axes(east_km, north_km, n_resamples: int = BOOTSTRAP_RESAMPLES,
                   seed: int = BOOTSTRAP_SEED) -> dict:
    """Bootstrap 95 % intervals of the 1-sigma semi-axes (percentile method, fixed seed)."""
    e, n = np.asarray(east_km, np.float64), np.asarray(north_km, np.float64)
    m = len(e)
    rng = np.random.default_rng(seed)
    e0, n0 = e - e.mean(), n - n.mean()  # centred: the moment formula below stays accurate
    x = np.stack([e0, n0, e0 * e0, n0 * n0, e0 * n0], axis=0)  # (5, m)
    majors, minors = np.empty(n_resamples), np.empty(n_resamples)
    s = m / (m - 1.0)
    for j in range(n_resamples):
        w = np.bincount(rng.integers(0, m, m), minlength=m).astype(np.float64)
        me, mn, mee, mnn, men = x @ w / m  # resampled first and second moments
        cov = np.array([[mee - me * me, men - me * mn], [men - me * mn, mnn - mn * mn]]) * s
        majors[j], minors[j], _ = ellipse_axes(cov)
    return {"n_resamples": int(n_resamples), "seed": int(seed),
            "semi_major_km_95": [float(x) for x in np.percentile(majors, [2.5, 97.5])],
            "semi_minor_km_95": [float(x) for x in np.percentile(minors, [2.5, 97.5])]}


def _percentiles(x) -> dict:
    x = np.asarray(x, np.float64)
    x = x[np.isfinite(x)]
    if not len(x):
        return {str(p): None for p in PERCENTILES}
    return {str(p): float(v) for p, v in zip(PERCENTILES, np.percentile(x, PERCENTILES))}


def mc_statistics(outputs: dict, *, bootstrap: bool = True) -> dict:
    """Footprint statistics of the landed samples (module docstring).

    Args:
      outputs: ``OUTPUT_FIELDS`` name -> (n,) arrays (status and the landing/summary values).
    Returns:
      dict of the INTERFACE.md keys (``mean_lat_deg`` ... ``r95_km``; None when fewer than 3
      samples landed) plus ``percentiles`` and ``bootstrap``; and private ``_east_km``,
      ``_north_km`` arrays of the landed points (for plots).
    """
    status = np.asarray(outputs["status"])
    landed = status == LANDED
    doc: dict = {"n_samples": int(len(status)), "n_landed": int(landed.sum()),
                 "status_counts": status_counts(status)}
    lat = np.asarray(outputs["landing_lat_deg"])[landed]
    lon = np.asarray(outputs["landing_lon_deg"])[landed]
    if landed.sum() < 3:
        doc.update(mean_lat_deg=None, mean_lon_deg=None, cov_en_km2=None, ellipses=None,
                   cep50_km=None, r90_km=None, r95_km=None, percentiles=None, bootstrap=None)
        return doc
    lat0, lon0 = mean_point(lat, lon)
    e, n = to_east_north_km(lat, lon, lat0, lon0)
    cov = np.cov(np.stack([e, n]), ddof=1)
    doc.update(mean_lat_deg=lat0, mean_lon_deg=lon0, cov_en_km2=cov.tolist(),
               ellipses=ellipses(cov))
    doc.update(radial_quantiles(e, n))
    doc["percentiles"] = {k: _percentiles(np.asarray(outputs[k])[landed])
                          for k in ("apogee_km", "max_q_pa", "flight_time_s", "range_km")}
    doc["bootstrap"] = bootstrap_axes(e, n) if bootstrap else None
    doc["_east_km"], doc["_north_km"] = e, n
    return doc


@lru_cache(maxsize=None)
def _landing_jacobian_fn(names: tuple, cfg: SolverConfig):
    def f(x, base):
        p = base._replace(**{k: x[i] for i, k in enumerate(names)})
        s = fly(p, cfg, early_exit=True)
        return jnp.stack([s.landing_lat_deg, s.landing_lon_deg]), s

    return jax.jit(jax.jacfwd(f, has_aux=True))


def variance_budget(jac_en, sigma, names) -> list[dict]:
    """Per-input share of trace(J Sigma J^T); cross terms split evenly (module docstring).

    Returns a list of ``{input, share, variance_km2, sigma_alone_km}`` in input order:
    ``variance_km2`` the input's part of the trace, ``sigma_alone_km`` the landing one-sigma
    (root trace) that the input alone would cause.
    """
    jac_en, sigma = np.asarray(jac_en), np.asarray(sigma)
    g = jac_en.T @ jac_en  # (k, k): J_i . J_j
    parts = np.sum(sigma * g, axis=1)  # row i: sum_j Sigma_ij J_i.J_j
    total = float(parts.sum())
    return [{"input": name, "share": float(parts[i] / total) if total > 0 else None,
             "variance_km2": float(parts[i]),
             "sigma_alone_km": float(math.sqrt(max(sigma[i, i] * g[i, i], 0.0)))}
            for i, name in enumerate(names)]


def linear_footprint(scenario, cfg: SolverConfig | None = None) -> dict:
    """Linear-covariance footprint: one forward-mode Jacobian at the mean inputs.

    Returns:
      dict with ``status`` (of the mean-input flight), ``mean_lat_deg``, ``mean_lon_deg`` (its
      landing point), ``cov_en_km2``, ``ellipses``, ``cep50_km``/``r90_km``/``r95_km`` (of the
      Gaussian), ``inputs``, ``input_mean``, ``input_covariance``, ``jacobian_en_km`` (2 x k, km
      per input unit; rows east, north), ``variance_budget``, ``compile_s``. When the flight does
      not land, only ``status`` and ``error``.
    """
    spec = scenario.dispersion
    cfg = scenario.solver if cfg is None else cfg
    names = spec.names()
    if not names:
        return {"status": None, "error": "no dispersed inputs"}
    mean = dispersion.input_mean(spec, scenario.params())
    base = as_params(scenario.params()._replace(**mean))
    x0 = jnp.array([mean[k] for k in names], jnp.float64)
    t0 = time.perf_counter()
    fn = _landing_jacobian_fn(tuple(names), cfg)
    jac, s = fn(x0, base)
    jac = np.asarray(jac)
    dt = time.perf_counter() - t0
    st = int(s.status)
    if st != LANDED or not np.all(np.isfinite(jac)):
        return {"status": STATUS_NAMES[st], "error": "the mean-input flight did not land; "
                "no linear footprint"}
    lat0, lon0 = float(s.landing_lat_deg), float(s.landing_lon_deg)
    k_n = R_EARTH_KM * DEG  # km per degree of latitude
    j_en = np.stack([jac[1] * k_n * math.cos(lat0 * DEG), jac[0] * k_n])
    sig = dispersion.input_covariance(spec)
    cov = j_en @ sig @ j_en.T
    cep = gaussian_radial_quantiles(cov)
    return {
        "status": STATUS_NAMES[st],
        "mean_lat_deg": lat0,
        "mean_lon_deg": lon0,
        "range_km": float(s.range_km),
        "flight_time_s": float(s.flight_time_s),
        "apogee_km": float(s.apogee_km),
        "cov_en_km2": cov.tolist(),
        "ellipses": ellipses(cov),
        "cep50_km": cep[0],
        "r90_km": cep[1],
        "r95_km": cep[2],
        "inputs": list(names),
        "input_mean": [mean[k] for k in names],
        "input_covariance": sig.tolist(),
        "jacobian_en_km": j_en.tolist(),
        "variance_budget": variance_budget(j_en, sig, names),
        "seconds": dt,
    }


def linear_vs_mc(lin: dict, mc: dict) -> dict:
    """Differences of the linear footprint to the Monte Carlo one (relative semi-axes, angles)."""
    if not lin.get("ellipses") or not mc.get("ellipses"):
        return None
    a_l, b_l = lin["ellipses"][0]["semi_major_km"], lin["ellipses"][0]["semi_minor_km"]
    a_m, b_m = mc["ellipses"][0]["semi_major_km"], mc["ellipses"][0]["semi_minor_km"]
    d_o = (lin["ellipses"][0]["orientation_deg"] - mc["ellipses"][0]["orientation_deg"] + 90.0) \
        % 180.0 - 90.0
    e, n = to_east_north_km(lin["mean_lat_deg"], lin["mean_lon_deg"], mc["mean_lat_deg"],
                            mc["mean_lon_deg"])
    return {
        "semi_major_rel": a_l / a_m - 1.0 if a_m > 0 else None,
        "semi_minor_rel": b_l / b_m - 1.0 if b_m > 0 else None,
        "orientation_deg": d_o,
        "cep50_rel": lin["cep50_km"] / mc["cep50_km"] - 1.0 if mc["cep50_km"] else None,
        "centre_offset_en_km": [float(e), float(n)],
        "centre_offset_in_sigma": float(math.hypot(e, n) / a_m) if a_m > 0 else None,
    }


# ---------------------------------------------------------------------------------------------
# Files
# ---------------------------------------------------------------------------------------------


def _ellipse_ring(cov, k, lat0, lon0, n_pts=145):
    """Closed (lat, lon) ring [deg] of the k-sigma ellipse of ``cov`` about (lat0, lon0)."""
    cov = np.asarray(cov, np.float64)
    w, v = np.linalg.eigh(0.5 * (cov + cov.T))
    w = np.sqrt(np.clip(w, 0.0, None))
    t = np.linspace(0.0, 2 * math.pi, n_pts)
    pts = k * (np.outer(np.cos(t), w[1] * v[:, 1]) + np.outer(np.sin(t), w[0] * v[:, 0]))
    return from_east_north_km(pts[:, 0], pts[:, 1], lat0, lon0)


def _rings(doc):
    """(label, method, sigma, probability, lat, lon) of every ellipse polygon of a result."""
    out = []
    for method, d in (("mc", doc), ("linear", doc.get("linear") or {})):
        if d.get("cov_en_km2") is None or d.get("mean_lat_deg") is None:
            continue
        for el in d["ellipses"]:
            lat, lon = _ellipse_ring(d["cov_en_km2"], el["sigma"], d["mean_lat_deg"],
                                     d["mean_lon_deg"])
            out.append((f"{method} {el['sigma']}-sigma ({100 * el['probability']:.1f} %)", method,
                        el["sigma"], el["probability"], lat, lon))
    return out


def write_geojson(path, doc, lat=None, lon=None, sample_ids=None) -> None:
    """Ellipses as polygons, the nominal point, and the landed points when given."""
    feats = []
    for label, method, k, p, la, lo in _rings(doc):
        feats.append({"type": "Feature",
                      "properties": {"name": label, "method": method, "sigma": k, "probability": p},
                      "geometry": {"type": "Polygon",
                                   "coordinates": [[[float(x), float(y)]
                                                    for x, y in zip(lo, la)]]}})
    nom = doc.get("nominal") or {}
    if nom.get("landing_lat_deg") is not None:
        feats.append({"type": "Feature", "properties": {"name": "nominal landing"},
                      "geometry": {"type": "Point", "coordinates": [nom["landing_lon_deg"],
                                                                    nom["landing_lat_deg"]]}})
    if doc.get("mean_lat_deg") is not None:
        feats.append({"type": "Feature", "properties": {"name": "mean landing (Monte Carlo)"},
                      "geometry": {"type": "Point", "coordinates": [doc["mean_lon_deg"],
                                                                    doc["mean_lat_deg"]]}})
    if lat is not None:
        for i, la, lo in zip(sample_ids, lat, lon):
            feats.append({"type": "Feature", "properties": {"name": f"sample {int(i)}",
                                                            "sample": int(i)},
                          "geometry": {"type": "Point", "coordinates": [float(lo), float(la)]}})
    with open(path, "w") as f:
        json.dump({"type": "FeatureCollection", "features": feats}, f)


def write_kml(path, doc, lat=None, lon=None, sample_ids=None) -> None:
    """KML 2.2: ellipse polygons (MC solid, linear dashed-style colours), nominal, samples."""
    from xml.sax.saxutils import escape

    colors = {("mc", 1): "ff0000ff", ("mc", 2): "ff00a5ff", ("mc", 3): "ff00ffff",
              ("linear", 1): "ffff0000", ("linear", 2): "ffff8000", ("linear", 3): "ffffff00"}
    lines = ['<?xml version="1.0" encoding="UTF-8"?>',
             '<kml xmlns="http://www.opengis.net/kml/2.2">', "<Document>",
             "<name>rocketjax landing footprint</name>"]
    for (m, k), c in colors.items():
        lines.append(f'<Style id="{m}{k}"><LineStyle><color>{c}</color><width>2</width>'
                     f"</LineStyle><PolyStyle><fill>0</fill></PolyStyle></Style>")
    lines.append('<Style id="pt"><IconStyle><scale>0.4</scale></IconStyle></Style>')
    lines.append("<Folder><name>ellipses</name>")
    for label, method, k, _, la, lo in _rings(doc):
        coords = " ".join(f"{x:.8f},{y:.8f},0" for x, y in zip(lo, la))
        lines.append(f"<Placemark><name>{escape(label)}</name><styleUrl>#{method}{k}</styleUrl>"
                     "<Polygon><tessellate>1</tessellate><outerBoundaryIs><LinearRing>"
                     f"<coordinates>{coords}</coordinates></LinearRing></outerBoundaryIs>"
                     "</Polygon></Placemark>")
    lines.append("</Folder>")
    nom = doc.get("nominal") or {}
    if nom.get("landing_lat_deg") is not None:
        lines.append("<Placemark><name>nominal landing</name><Point><coordinates>"
                     f"{nom['landing_lon_deg']:.8f},{nom['landing_lat_deg']:.8f},0"
                     "</coordinates></Point></Placemark>")
    if doc.get("mean_lat_deg") is not None:
        lines.append("<Placemark><name>mean landing (Monte Carlo)</name><Point><coordinates>"
                     f"{doc['mean_lon_deg']:.8f},{doc['mean_lat_deg']:.8f},0"
                     "</coordinates></Point></Placemark>")
    if lat is not None:
        lines.append("<Folder><name>samples</name>")
        for i, la, lo in zip(sample_ids, lat, lon):
            lines.append(f"<Placemark><name>{int(i)}</name><styleUrl>#pt</styleUrl><Point>"
                         f"<coordinates>{lo:.8f},{la:.8f},0</coordinates></Point></Placemark>")
        lines.append("</Folder>")
    lines += ["</Document>", "</kml>"]
    with open(path, "w") as f:
        f.write("\n".join(lines) + "\n")


def _nice_length(x):
    """A 1-2-5 number close below ``x``."""
    if x <= 0:
        return 1.0
    p = 10 ** math.floor(math.log10(x))
    for m in (5, 2, 1):
        if m * p <= x:
            return m * p
    return p


def add_scale_bar(ax, lat0_deg):
    """A km scale bar in the lower left of a lon/lat axes (degrees)."""
    x0, x1 = ax.get_xlim()
    y0, y1 = ax.get_ylim()
    km_per_deg = R_EARTH_KM * DEG * max(math.cos(lat0_deg * DEG), 1e-6)
    length_km = _nice_length(0.25 * (x1 - x0) * km_per_deg)
    length_deg = length_km / km_per_deg
    xs, ys = x0 + 0.05 * (x1 - x0), y0 + 0.06 * (y1 - y0)
    ax.plot([xs, xs + length_deg], [ys, ys], color="k", lw=3, solid_capstyle="butt", zorder=5)
    ax.text(xs + 0.5 * length_deg, ys + 0.02 * (y1 - y0), f"{length_km:g} km", ha="center",
            va="bottom", fontsize=9, zorder=5,
            bbox={"facecolor": "white", "alpha": 0.7, "edgecolor": "none", "pad": 1})


def is_wide(lat_deg, lon_deg) -> bool:
    """Whether points span more than 60 deg of longitude or 40 deg of latitude."""
    lat_deg, lon_deg = np.asarray(lat_deg, float), np.asarray(lon_deg, float)
    ok = np.isfinite(lat_deg) & np.isfinite(lon_deg)
    return bool(ok.any() and (np.ptp(lon_deg[ok]) > 60.0 or np.ptp(lat_deg[ok]) > 40.0))


def set_map_axes(ax, lat_deg, lon_deg, lat_c):
    """Degrees axes for a set of points: local (aspect 1/cos(lat), km scale bar) or, when the
    points span more than 60 deg of longitude or 40 of latitude, the whole plate carree world."""
    wide = is_wide(lat_deg, lon_deg)
    ax.set_xlabel("longitude [deg E]")
    ax.set_ylabel("latitude [deg N]")
    ax.grid(alpha=0.3)
    if wide:
        ax.set_xlim(-180.0, 180.0)
        ax.set_ylim(-90.0, 90.0)
        ax.set_xticks(np.arange(-180, 181, 60))
        ax.set_yticks(np.arange(-90, 91, 30))
        ax.set_aspect(1.0)
        ax.figure.canvas.draw()
        ax.text(0.01, 0.01, "plate carree; 10 deg = 1113 km along the equator and meridians",
                transform=ax.transAxes, fontsize=8, va="bottom")
        return
    ax.ticklabel_format(useOffset=False)
    ax.set_aspect(1.0 / max(math.cos(lat_c * DEG), 1e-3), adjustable="datalim")
    ax.figure.canvas.draw()
    add_scale_bar(ax, lat_c)


def _frame(doc):
    """(lat0, lon0, orientation_deg) of the local along/cross-track frame: the MC mean and
    major axis, else the linear ones; None without either."""
    for d in (doc, doc.get("linear") or {}):
        if d.get("cov_en_km2") is not None and d.get("mean_lat_deg") is not None:
            return d["mean_lat_deg"], d["mean_lon_deg"], d["ellipses"][0]["orientation_deg"]
    return None


def _plot_local(ax, doc, lat, lon, idx, colors):
    """Right panel: along-track (major axis) vs cross-track [km] about the centre, not to scale."""
    lat0, lon0, orient = _frame(doc)
    t = math.radians(orient)
    rot = np.array([[math.sin(t), math.cos(t)], [math.cos(t), -math.sin(t)]])  # (e,n)->(u,v)
    if lat is not None and len(idx):
        e, n = to_east_north_km(lat[idx], lon[idx], lat0, lon0)
        u, v = rot @ np.stack([e, n])
        ax.scatter(u, v, s=5, c="0.3", alpha=0.5, lw=0, zorder=2)
    tt = np.linspace(0.0, 2 * math.pi, 241)
    for method, d in (("mc", doc), ("linear", doc.get("linear") or {})):
        if d.get("cov_en_km2") is None or d.get("mean_lat_deg") is None:
            continue
        c = rot @ np.asarray(d["cov_en_km2"]) @ rot.T
        w, vec = np.linalg.eigh(0.5 * (c + c.T))
        w = np.sqrt(np.clip(w, 0.0, None))
        off = rot @ np.array(to_east_north_km(d["mean_lat_deg"], d["mean_lon_deg"], lat0, lon0))
        for el in d["ellipses"]:
            k = el["sigma"]
            ring = k * (np.outer(np.cos(tt), w[1] * vec[:, 1])
                        + np.outer(np.sin(tt), w[0] * vec[:, 0]))
            mc = method == "mc"
            ax.plot(ring[:, 0] + off[0], ring[:, 1] + off[1], color=colors[method, k],
                    lw=2.2 if mc else 1.4, ls="-" if mc else "--", zorder=3 if mc else 4)
    nom = doc.get("nominal") or {}
    if nom.get("landing_lat_deg") is not None:
        u, v = rot @ np.array(to_east_north_km(nom["landing_lat_deg"], nom["landing_lon_deg"],
                                               lat0, lon0))
        ax.plot(u, v, marker="*", ms=16, color="tab:blue", mec="k", ls="none", zorder=6)
    ax.plot(0.0, 0.0, marker="+", ms=14, mew=2, color="k", ls="none", zorder=6)
    ax.set_xlabel(f"along the major axis [km] (bearing {orient:.1f} deg)")
    ax.set_ylabel(f"across [km] (bearing {(orient + 90.0) % 360.0:.1f} deg)")
    ax.set_title("Local frame about the mean, axes not to scale", fontsize=10)
    ax.grid(alpha=0.3)


def plot_footprint(path, doc, lat, lon):
    """``footprint.png``: landed points, MC (solid) and linear (dashed) ellipses, nominal point.

    Left: the map in degrees (true shape, km scale bar). Right: along/cross-track km about the
    mean with independent axis scales, so a thin footprint's width stays visible.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    local = _frame(doc) is not None
    fig, axes = plt.subplots(1, 2 if local else 1, figsize=(15.5 if local else 8.5, 7.2),
                             dpi=110, squeeze=False,
                             gridspec_kw={"width_ratios": [1.15, 1]} if local else None)
    ax = axes[0, 0]
    n_pts = 0 if lat is None else len(lat)
    idx = np.arange(n_pts)
    if n_pts > MAX_PLOT_POINTS:
        idx = np.sort(np.random.default_rng(0).choice(n_pts, MAX_PLOT_POINTS, replace=False))
    if n_pts:
        ax.scatter(lon[idx], lat[idx], s=5, c="0.3", alpha=0.5, lw=0, zorder=2,
                   label=f"landed samples ({len(idx):,}" + (f" of {n_pts:,})" if len(idx) < n_pts
                                                             else ")"))
    colors = {("mc", 1): "tab:red", ("mc", 2): "tab:orange", ("mc", 3): "goldenrod",
              ("linear", 1): "navy", ("linear", 2): "royalblue", ("linear", 3): "deepskyblue"}
    for label, method, k, _, la, lo in _rings(doc):
        mc = method == "mc"
        ax.plot(lo, la, color=colors[method, k], lw=2.2 if mc else 1.4, ls="-" if mc else "--",
                label=label, zorder=3 if mc else 4)
    nom = doc.get("nominal") or {}
    if nom.get("landing_lat_deg") is not None:
        ax.plot(nom["landing_lon_deg"], nom["landing_lat_deg"], marker="*", ms=16, color="tab:blue",
                mec="k", ls="none", label="nominal landing", zorder=6)
    if doc.get("mean_lat_deg") is not None:
        ax.plot(doc["mean_lon_deg"], doc["mean_lat_deg"], marker="+", ms=14, mew=2, color="k",
                ls="none", label="mean landing (MC)", zorder=6)
    lat_c = doc.get("mean_lat_deg")
    if lat_c is None:
        lat_c = nom.get("landing_lat_deg") or 0.0
    title = "Landing footprint"
    if doc.get("n_samples"):
        title += f": {doc['n_landed']:,} of {doc['n_samples']:,} samples landed"
    if doc.get("cep50_km") is not None:
        title += f"\nCEP50 {doc['cep50_km']:.2f} km, R95 {doc['r95_km']:.2f} km"
    elif (doc.get("linear") or {}).get("cep50_km") is not None:
        title += f"\nlinear CEP50 {doc['linear']['cep50_km']:.2f} km"
    ax.set_title(title, fontsize=11)
    ax.legend(fontsize=8, loc="upper right", framealpha=0.85)
    pts_lat = [] if lat is None else list(lat[idx])
    pts_lon = [] if lon is None else list(lon[idx])
    for *_, la, lo in _rings(doc):
        pts_lat += list(la)
        pts_lon += list(lo)
    if nom.get("landing_lat_deg") is not None:
        pts_lat.append(nom["landing_lat_deg"])
        pts_lon.append(nom["landing_lon_deg"])
    set_map_axes(ax, pts_lat, pts_lon, lat_c)
    if local:
        _plot_local(axes[0, 1], doc, lat, lon, idx, colors)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def plot_histograms(path, outputs):
    """``histograms.png``: range, flight time, apogee and max q of the landed samples."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    landed = np.asarray(outputs["status"]) == LANDED
    items = [("range_km", 1.0, "range [km]"), ("flight_time_s", 1.0, "flight time [s]"),
             ("apogee_km", 1.0, "apogee [km]"), ("max_q_pa", 1e-3, "max dynamic pressure [kPa]")]
    fig, axes = plt.subplots(2, 2, figsize=(10, 7), dpi=110)
    for ax, (k, scale, label) in zip(axes.ravel(), items):
        x = np.asarray(outputs[k])[landed] * scale
        x = x[np.isfinite(x)]
        if len(x):
            ax.hist(x, bins=min(80, max(10, int(math.sqrt(len(x))))), color="tab:blue", alpha=0.8)
            for p, ls in zip(np.percentile(x, PERCENTILES), (":", "-", ":")):
                ax.axvline(p, color="k", ls=ls, lw=1)
        ax.set_xlabel(label)
        ax.set_ylabel("samples")
        ax.ticklabel_format(useOffset=False, axis="x")
        ax.grid(alpha=0.3)
    fig.suptitle(f"Landed samples: {int(landed.sum()):,} (lines: 5, 50, 95 % percentiles)")
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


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
    batch = LANES_PER_DEVICE * len(devices) if batch is None else batch
    out = fly_rows(base, {k: np.array([float(getattr(base, k))]) for k in names}, cfg,
                   chunk=1, devices=devices, pad_to=batch)
    st = int(out["status"][0])
    return {"status": STATUS_NAMES[st],
            "landing_lat_deg": float(out["landing_lat_deg"][0]) if st == LANDED else None,
            "landing_lon_deg": float(out["landing_lon_deg"][0]) if st == LANDED else None,
            "range_km": float(out["range_km"][0]) if st == LANDED else None,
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
            landed = outputs["status"] == LANDED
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
