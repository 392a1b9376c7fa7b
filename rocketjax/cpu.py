"""One XLA host device per CPU core, for the sharded batch functions.

XLA runs one CPU execution at a time per device, so ``run_batches`` / ``run_samples`` /
``batch_jacobian``, which shard every compiled block over ``jax.devices()``, use every core only
when there is one host device per core. The device count is read once, when JAX creates its CPU
backend (the first computation), from ``XLA_FLAGS``; ``use_all_cpu_cores`` sets it there. The
command line calls it first thing. Results do not depend on the device count.
"""

from __future__ import annotations

import os

DEVICE_FLAG = "--xla_force_host_platform_device_count"


def cpu_cores() -> int:
    """CPU cores this process may run on."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:
        return os.cpu_count() or 1


def _backend_started() -> bool:
    try:
        from jax._src import xla_bridge
    except ImportError:  # pragma: no cover - a JAX without the module: assume not started
        return False
    started = getattr(xla_bridge, "backends_are_initialized", None)
    return bool(started and started())


def use_all_cpu_cores(n: int | None = None) -> int:
    """Ask for ``n`` (default: one per usable core) XLA host devices; returns the count asked for.

    Call it before the first JAX computation of the process. An explicit device count already in
    ``XLA_FLAGS`` wins (and is returned), and ``ROCKETJAX_CPU_DEVICES`` (a number) overrides the
    default ``n``.

    Raises:
      RuntimeError: JAX's backend has already started with another device count.
    """
    flags = os.environ.get("XLA_FLAGS", "")
    for tok in flags.split():
        if tok.startswith(DEVICE_FLAG + "="):
            try:
                return int(tok.split("=", 1)[1])
            except ValueError:
                return 1
    if n is None:
        try:
            n = int(os.environ.get("ROCKETJAX_CPU_DEVICES", "0")) or cpu_cores()
        except ValueError:
            n = cpu_cores()
    n = max(1, int(n))
    if _backend_started():
        import jax

        have = len(jax.devices("cpu"))
        if have != n:
            raise RuntimeError(
                f"use_all_cpu_cores: JAX has already started with {have} CPU device(s); call it "
                f"before the first computation (or set XLA_FLAGS={DEVICE_FLAG}={n})")
        return n
    if n > 1:
        os.environ["XLA_FLAGS"] = f"{flags} {DEVICE_FLAG}={n}".strip()
    return n
