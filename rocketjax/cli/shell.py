"""What every command shares: exit statuses, the bad-input error, the result a command hands back,
JSON output, option types and the compilation cache."""

from __future__ import annotations

import argparse
import math
import os
from dataclasses import dataclass, field

from ..io.jsonfile import dumps

__all__ = [
    "EXIT_OK",
    "EXIT_BAD_INPUT",
    "EXIT_UNREACHABLE",
    "UsageError",
    "CommandResult",
    "Parser",
    "dumps",
    "positive_int",
    "finite_float",
    "enable_compilation_cache",
]

EXIT_OK, EXIT_BAD_INPUT, EXIT_UNREACHABLE = 0, 2, 3


class UsageError(ValueError):
    """Bad command-line input; its message is one line naming the option."""


@dataclass
class CommandResult:
    """What a command hands back to the shell: a JSON document, a text report, an exit status."""

    json: dict
    text: str
    exit_code: int = EXIT_OK
    files: list = field(default_factory=list)


class Parser(argparse.ArgumentParser):
    """An ``ArgumentParser`` whose errors are one-line :class:`UsageError` (exit 2, no usage)."""

    def error(self, message):
        raise UsageError(f"{self.prog}: {message}")


def _checked(name, convert, what, ok, must, shown):
    """An argparse type: ``convert(text)`` that must satisfy ``ok``, else an error naming the
    option ``name`` ("must be {what}" when it does not convert, "must be {must}" otherwise)."""
    def parse(text):
        try:
            v = convert(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{name} must be {what}, got {text!r}") from None
        if not ok(v):
            raise argparse.ArgumentTypeError(f"{name} must be {must}, got {shown(text, v)}")
        return v
    return parse


def positive_int(name):
    """An argparse type: a positive integer, else an error naming the option ``name``."""
    return _checked(name, int, "an integer", lambda v: v > 0, "positive", lambda text, v: v)


def finite_float(name):
    """An argparse type: a finite number, else an error naming the option ``name``."""
    return _checked(name, float, "a number", math.isfinite, "finite",
                    lambda text, v: repr(text))


def enable_compilation_cache():
    """JAX's persistent compilation cache, so a second run starts without recompiling
    (``ROCKETJAX_CACHE_DIR``, default ``~/.cache/rocketjax/jax``)."""
    import jax

    cache = os.environ.get("ROCKETJAX_CACHE_DIR",
                           os.path.join(os.path.expanduser("~"), ".cache", "rocketjax", "jax"))
    try:
        os.makedirs(cache, exist_ok=True)
        jax.config.update("jax_compilation_cache_dir", cache)
        jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.0)
        jax.config.update("jax_persistent_cache_min_entry_size_bytes", 0)
    except OSError:
        pass  # a read-only home: run without the cache
