"""What every command shares: exit statuses, the bad-input error, the result a command hands back,
JSON output, option types and the compilation cache."""

from __future__ import annotations

import argparse
import math
from dataclasses import dataclass, field

from ..cache import enable_compilation_cache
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
