"""XLA's CPU backend set up for rocketjax: one host device per core, 512-bit vectors on AVX-512.

* Devices. XLA runs one CPU execution at a time per device, so ``run_batches`` / ``run_samples`` /
  ``batch_jacobian``, which shard every compiled block over ``jax.devices()``, use every core only
  when there is one host device per core.
* Vector width. XLA's CPU code generator prefers 256-bit vectors by default; on a CPU with AVX-512
  asking for 512-bit ones makes the flight kernel and its Jacobians faster, with bit-identical
  landings (measured side by side by studies/benchmark.py; figures in the README and
  studies/benchmark_results.md).

Both are read once, when JAX creates its CPU backend (the first computation), from ``XLA_FLAGS``:
``configure_cpu`` writes them there. The command line calls it first thing. Results do not depend
on the device count.
"""

from __future__ import annotations

import os

DEVICE_FLAG = "--xla_force_host_platform_device_count"
VECTOR_FLAG = "--xla_cpu_prefer_vector_width"


def cpu_cores() -> int:
    """CPU cores this process may run on."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:
        return os.cpu_count() or 1


def has_avx512() -> bool:
    """Whether the CPU has AVX-512F (Linux ``/proc/cpuinfo``; False where it cannot tell)."""
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("flags"):
                    return "avx512f" in line.split()
    except OSError:
        pass
    return False


def _backend_started() -> bool:
    try:
        from jax._src import xla_bridge
    except ImportError:  # pragma: no cover - a JAX without the module: assume not started
        return False
    started = getattr(xla_bridge, "backends_are_initialized", None)
    return bool(started and started())


def _flag_value(flags: str, flag: str) -> str | None:
    for tok in flags.split():
        if tok.startswith(flag + "="):
            return tok.split("=", 1)[1]
    return None


def _env_int(name: str) -> int:
    try:
        return int(os.environ.get(name, "0"))
    except ValueError:
        return 0


def configure_cpu(devices: int | None = None, vector_width: int | None = None, *,
                  strict: bool = True) -> dict:
    """Ask XLA for ``devices`` CPU host devices and ``vector_width``-bit vectors.

    Call it before the first JAX computation of the process. Defaults: one device per usable
    core (``ROCKETJAX_CPU_DEVICES`` overrides), and 512-bit vectors where the CPU has AVX-512
    (``ROCKETJAX_VECTOR_WIDTH`` overrides; 0 or 256 leaves XLA's default). A value already in
    ``XLA_FLAGS`` wins and is what is returned.

    Returns:
      {"devices": the device count asked for (or, once JAX has started, the one it has),
      "vector_width": bits, or None for XLA's default}.
    Raises:
      RuntimeError: JAX's backend has already started with another device count (``strict``;
        otherwise the running setup is kept, as the command line does when called in-process).
    """
    flags = os.environ.get("XLA_FLAGS", "")
    add = []
    have = _flag_value(flags, DEVICE_FLAG)
    if have is not None:
        n = int(have) if have.isdigit() else 1
    else:
        n = devices if devices is not None else (_env_int("ROCKETJAX_CPU_DEVICES") or cpu_cores())
        n = max(1, int(n))
        if n > 1:
            add.append(f"{DEVICE_FLAG}={n}")
    width = _flag_value(flags, VECTOR_FLAG)
    if width is not None:
        w = int(width) if width.isdigit() else None
    else:
        w = vector_width if vector_width is not None else (
            _env_int("ROCKETJAX_VECTOR_WIDTH") or (512 if has_avx512() else 0))
        w = int(w) if w and int(w) != 256 else None
        if w:
            add.append(f"{VECTOR_FLAG}={w}")
    if _backend_started():
        import jax

        count = len(jax.devices("cpu"))
        if count != n and not strict:
            return {"devices": count, "vector_width": w if width is not None else None}
        if count != n:
            raise RuntimeError(
                f"configure_cpu: JAX has already started with {count} CPU device(s); call it "
                f"before the first computation (or set XLA_FLAGS={DEVICE_FLAG}={n})")
        return {"devices": n, "vector_width": w if width is not None else None}
    if add:
        os.environ["XLA_FLAGS"] = " ".join([flags] + add).strip()
    return {"devices": n, "vector_width": w}
