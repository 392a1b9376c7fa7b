"""JAX's persistent compilation cache in a user cache folder, on by default.

Importing rocketjax calls :func:`enable_compilation_cache`, so compiled flights are written to disk
once and loaded by every later process (the command line and Python scripts alike) instead of
being compiled again. The folder is ``ROCKETJAX_CACHE_DIR`` when set, else the platform's user
cache folder: ``$XDG_CACHE_HOME/rocketjax/jax`` (default ``~/.cache/rocketjax/jax``) on Linux,
``~/Library/Caches/rocketjax/jax`` on macOS, ``%LOCALAPPDATA%\\rocketjax\\cache\\jax`` on Windows.
``ROCKETJAX_CACHE=0`` (or ``off``, ``false``, ``no``) turns it off; a cache folder the process
already gave JAX (``JAX_COMPILATION_CACHE_DIR`` or ``jax.config``) is left as it is. The settings
are JAX's, so they hold for the whole process: every function is cached, whatever its compile
time.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

__all__ = ["OFF_VALUES", "cache_enabled", "default_cache_dir", "enable_compilation_cache"]

OFF_VALUES = ("0", "off", "false", "no")


def cache_enabled(environ=None) -> bool:
    """False when ``ROCKETJAX_CACHE`` turns the persistent cache off."""
    environ = os.environ if environ is None else environ
    return environ.get("ROCKETJAX_CACHE", "1").strip().lower() not in OFF_VALUES


def default_cache_dir(environ=None, platform=None) -> Path:
    """The cache folder: ``ROCKETJAX_CACHE_DIR``, else the platform's user cache folder."""
    environ = os.environ if environ is None else environ
    platform = sys.platform if platform is None else platform
    if environ.get("ROCKETJAX_CACHE_DIR"):
        return Path(environ["ROCKETJAX_CACHE_DIR"]).expanduser()
    home = Path(environ.get("HOME") or os.path.expanduser("~"))
    if platform == "win32":
        base = environ.get("LOCALAPPDATA")
        return (Path(base) if base else home / "AppData" / "Local") / "rocketjax" / "cache" / "jax"
    if platform == "darwin":
        return home / "Library" / "Caches" / "rocketjax" / "jax"
    base = environ.get("XDG_CACHE_HOME")
    return (Path(base) if base and os.path.isabs(base) else home / ".cache") / "rocketjax" / "jax"


def enable_compilation_cache(path=None) -> Path | None:
    """Switch on JAX's persistent compilation cache (see the module docstring).

    Args:
      path: the folder (default :func:`default_cache_dir`); given explicitly, it is used even
        when ``ROCKETJAX_CACHE`` is off or JAX already has a folder.
    Returns:
      the folder in use, or None when the cache stays off (turned off, or the folder cannot be
      created, e.g. a read-only home).
    """
    import jax

    if path is None:
        current = jax.config.jax_compilation_cache_dir
        if current:
            return Path(current)
        if not cache_enabled():
            return None
        path = default_cache_dir()
    path = Path(path)
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError:
        return None
    jax.config.update("jax_compilation_cache_dir", str(path))
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.0)
    jax.config.update("jax_persistent_cache_min_entry_size_bytes", 0)
    return path
