"""Blocked, padded, asynchronous dispatch of a batch function over the devices.

A batch function ``fn(base, cols) -> outputs`` takes unbatched ``base`` values, replicated on every
device, and columns ``cols`` whose leading axis is the batch, split over the devices (a
``NamedSharding`` over a one-axis ``Mesh``); every output has the batch as its leading axis.
:class:`BlockedBatch` compiles it once for a block of rows, cuts a batch of any length into such
blocks, fills the last block up with copies of a fill row, and dispatches every block before it
fetches any result, so the host prepares the next block while the devices run. The Monte Carlo
runner, ``batch_jacobian`` and ``solve_targets`` all go through it.

The block size is :func:`block_size`: ``LANES_PER_DEVICE`` rows per device, or for a short batch the
rows rounded up to ``LANE_QUANTUM`` per device. Rows held per device matter for the results' last
bits, not only for speed: XLA's CPU code takes another path for lanes past the last full SIMD block
and splits large loops over threads, so the runner, whose results must not depend on the chunk size
or the device count, uses :func:`run_block_size`: a block of a size that depends on the run's number
of flights only (``SMALL_LANES_PER_DEVICE`` per device below ``SMALL_RUN_FLIGHTS`` flights,
``LANES_PER_DEVICE`` from there), never on the chunk or the device count. (Blocks of 256, 512 and
1,024 lanes per device, over one or two devices, give bit-identical flights; tests check it.)
"""

from __future__ import annotations

import time

import jax
import numpy as np
from jax.sharding import Mesh, NamedSharding, PartitionSpec

__all__ = [
    "LANES_PER_DEVICE",
    "LANE_QUANTUM",
    "SMALL_LANES_PER_DEVICE",
    "SMALL_RUN_FLIGHTS",
    "block_size",
    "run_block_size",
    "sharded_batch_jit",
    "BlockedBatch",
    "shared_batch",
]

LANES_PER_DEVICE = 1024  # rows per device of one compiled block: the one lane size
LANE_QUANTUM = 64  # a short block holds a multiple of this many rows per device
SMALL_LANES_PER_DEVICE = 256  # rows per device of a small run's block
SMALL_RUN_FLIGHTS = 4096  # runs of fewer flights than this fly in the small blocks


def block_size(n: int, n_devices: int, *, fixed: bool = False) -> int:
    """Rows of one compiled block for a batch of ``n`` rows over ``n_devices`` devices.

    ``LANES_PER_DEVICE`` per device; unless ``fixed``, a batch shorter than that is rounded up to
    a multiple of ``LANE_QUANTUM`` rows per device instead.
    """
    if fixed:
        return LANES_PER_DEVICE * n_devices
    per = -(-max(int(n), 1) // n_devices)
    per = min(LANES_PER_DEVICE, -(-per // LANE_QUANTUM) * LANE_QUANTUM)
    return per * n_devices


def run_block_size(n: int, n_devices: int) -> int:
    """Rows of one compiled block of a Monte Carlo run of ``n`` flights over ``n_devices``.

    ``SMALL_LANES_PER_DEVICE`` per device for runs of fewer than ``SMALL_RUN_FLIGHTS`` flights
    (so that 1,000 flights do not pay for 1,024 lanes on every device), ``LANES_PER_DEVICE``
    otherwise: a function of the run's size, not of its chunk, so a run's results do not depend
    on how it is chunked.
    """
    per = SMALL_LANES_PER_DEVICE if int(n) < SMALL_RUN_FLIGHTS else LANES_PER_DEVICE
    return per * n_devices


def sharded_batch_jit(fn, devices):
    """``jax.jit(fn)`` for ``fn(base, cols) -> outputs`` whose batch axis (the leading axis of
    ``cols`` and of every output) is split over ``devices`` and whose ``base`` is replicated.
    Returns (jitted, batch sharding, replicated sharding)."""
    mesh = Mesh(np.array(list(devices)), ("batch",))
    shard, repl = NamedSharding(mesh, PartitionSpec("batch")), NamedSharding(mesh, PartitionSpec())
    return jax.jit(fn, in_shardings=(repl, shard), out_shardings=shard), shard, repl


def _host(x):
    """A NumPy copy of a device array (gathered over hosts under ``jax.distributed``)."""
    if x.is_fully_addressable:
        return np.asarray(x)
    from jax.experimental import multihost_utils

    return np.asarray(multihost_utils.process_allgather(x, tiled=True))


class BlockedBatch:
    """``fn(base, cols)`` compiled for blocks of ``block`` rows sharded over ``devices``.

    Args:
      fn: the batch function (see the module docstring); traced once per compilation.
      block: rows per compiled block, a multiple of the device count (:func:`block_size`).
      devices: default ``jax.devices()``.
    """

    def __init__(self, fn, block: int, devices=None):
        self.devices = list(devices or jax.devices())
        self.block = int(block)
        if self.block % len(self.devices):
            raise ValueError("block must be a multiple of the device count")
        self._jit, self.sharding, self.replicated = sharded_batch_jit(fn, self.devices)
        self._compiled = None
        self.compile_s = 0.0  # lowering and compilation time, once

    def compile(self, base, cols) -> None:
        """Compile for the shapes and dtypes of ``base`` and of one block of ``cols`` (example
        values; only their leading axes' length may differ from ``block``)."""
        if self._compiled is not None:
            return

        def spec(x, sharding, lead):
            x = np.asarray(x)
            return jax.ShapeDtypeStruct(((self.block,) + x.shape[1:]) if lead else x.shape,
                                        x.dtype, sharding=sharding)

        base_spec = jax.tree.map(lambda x: spec(x, self.replicated, False), base)
        cols_spec = jax.tree.map(lambda x: spec(x, self.sharding, True), tuple(cols))
        t0 = time.perf_counter()
        self._compiled = self._jit.lower(base_spec, cols_spec).compile()
        self.compile_s = time.perf_counter() - t0

    def dispatch(self, base, cols, fill=None) -> list:
        """Start every block of a batch on the devices and return at once.

        Args:
          base: pytree of unbatched host values.
          cols: tuple of host arrays with the same leading length n.
          fill: one row per column for the padding of the last block (default: its last row).
        Returns:
          the pending blocks, for :meth:`fetch`.
        """
        cols = tuple(np.asarray(c) for c in cols)
        self.compile(base, cols)
        base_dev = jax.tree.map(lambda v: self._put(np.asarray(v), self.replicated), base)
        n = len(cols[0]) if cols else 0
        pending = []
        for s in range(0, n, self.block):
            c = min(self.block, n - s)
            blk = []
            for k, x in enumerate(cols):
                host = np.empty((self.block,) + x.shape[1:], x.dtype)
                host[:c] = x[s:s + c]
                host[c:] = x[s + c - 1] if fill is None else fill[k]
                blk.append(self._put(host, self.sharding))
            pending.append((c, self._compiled(base_dev, tuple(blk))))
        return pending

    @staticmethod
    def _put(host: np.ndarray, sharding):
        """A device array of ``host`` laid out by ``sharding`` (each device takes its slice)."""
        return jax.make_array_from_callback(host.shape, sharding, lambda idx: host[idx])

    @staticmethod
    def fetch(pending):
        """The outputs of dispatched blocks as NumPy arrays, concatenated, the padding dropped
        (None for no blocks)."""
        if not pending:
            return None
        counts = [c for c, _ in pending]
        got = [jax.tree.map(_host, out) for _, out in pending]
        return jax.tree.map(lambda *xs: np.concatenate([x[:c] for c, x in zip(counts, xs)]),
                            *got)

    def __call__(self, base, cols, fill=None):
        """:meth:`dispatch` then :meth:`fetch`."""
        return self.fetch(self.dispatch(base, cols, fill))


_SHARED: dict = {}


def shared_batch(key, make_fn, block: int, devices=None) -> tuple[BlockedBatch, bool]:
    """A :class:`BlockedBatch` of ``make_fn()`` shared per (key, block, devices): the compiled
    function of one kind of batch is built once per process. Returns (batch, fresh)."""
    devices = list(devices or jax.devices())
    k = (key, int(block), tuple(d.id for d in devices), devices[0].platform)
    if k in _SHARED:
        return _SHARED[k], False
    b = _SHARED[k] = BlockedBatch(make_fn(), block, devices)
    return b, True
