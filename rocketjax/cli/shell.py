"""What every command shares: exit statuses, the bad-input error, the result a command hands back,
JSON output, option types, the help formatter and the compilation cache."""

from __future__ import annotations

import argparse
import math
import re
from dataclasses import dataclass, field

from rocketjax.io.jsonfile import dumps
from rocketjax.solver.cache import enable_compilation_cache

__all__ = [
    "EXIT_OK",
    "EXIT_BAD_INPUT",
    "EXIT_UNREACHABLE",
    "EXIT_NOT_CONVERGED",
    "EXIT_TERMINATED",
    "EXIT_PROCESS_LOST",
    "EXIT_UNTRUSTED",
    "UNTRUSTED_STATUSES",
    "PHYSICAL_STATUSES",
    "flight_exit_code",
    "flight_status_note",
    "UsageError",
    "RunFailed",
    "HelpFormatter",
    "CommandResult",
    "Parser",
    "dumps",
    "positive_int",
    "finite_float",
    "positive_float",
    "open_probability",
    "enable_compilation_cache",
]

EXIT_OK, EXIT_BAD_INPUT, EXIT_UNREACHABLE, EXIT_NOT_CONVERGED = 0, 2, 3, 4
EXIT_INTERRUPTED, EXIT_TERMINATED = 130, 143  # Ctrl-C (SIGINT), SIGTERM: 128 + the signal
EXIT_PROCESS_LOST = 5  # a multi-process run: a process stopped or the coordinator is out of reach
EXIT_UNTRUSTED = 6  # the one flight a command reports is not to be trusted (UNTRUSTED_STATUSES)

# The statuses of a flight whose numbers must not be used (exit status 6 where a command reports
# one flight), and the physical outcomes that are not a landing (exit 0, said on stderr).
UNTRUSTED_STATUSES = ("nonfinite", "inaccurate", "step_limit")
PHYSICAL_STATUSES = ("landed", "no_impact", "impact_powered")


def flight_exit_code(status: str | None) -> int:
    """The exit status of a command that reports one flight of status ``status``: 6
    (``EXIT_UNTRUSTED``) for a result that is not to be trusted, else 0."""
    return EXIT_UNTRUSTED if status in UNTRUSTED_STATUSES else EXIT_OK


_STATUS_NOTES = {
    "no_impact": "the flight does not come down within max_flight_time_s (status no_impact): "
                 "no landing point",
    "impact_powered": "the vehicle hits the ground under thrust (status impact_powered): the "
                      "point given is an impact, not a landing",
    "nonfinite": "the state stopped being finite (status nonfinite): the result is not to be "
                 "used (exit status 6)",
    "step_limit": "the integrator's iteration budget ran out (status step_limit): the result is "
                  "not to be used (exit status 6)",
    "inaccurate": "the flight misses the integrator's accuracy goals (status inaccurate): the "
                  "result is not to be trusted (exit status 6)",
    "orbit": "the vehicle reaches a lasting orbit at its last burnout (status orbit, perigee "
             "above 150 km): no landing point",
    "no_liftoff": "the vehicle never leaves the rail (status no_liftoff): no flight",
}


def flight_status_note(status: str | None) -> str | None:
    """The one-line stderr note of a flight that did not simply land (None after a landing)."""
    return _STATUS_NOTES.get(status)


class UsageError(ValueError):
    """Bad command-line input; its message is one line naming the option."""


class RunFailed(RuntimeError):
    """A run that cannot go on (a process of a multi-process run stopped or is out of reach).

    Its message is one line (empty: the line was printed already); ``exit_code`` the status."""

    def __init__(self, message: str = "", exit_code: int = EXIT_PROCESS_LOST):
        super().__init__(message)
        self.exit_code = int(exit_code)


@dataclass
class CommandResult:
    """What a command hands back to the shell: a JSON document, a text report, an exit status."""

    json: dict
    text: str
    exit_code: int = EXIT_OK
    files: list = field(default_factory=list)
    warnings: list = field(default_factory=list)  # one-line warnings, printed on stderr


class HelpFormatter(argparse.ArgumentDefaultsHelpFormatter):
    """Help texts that keep their line breaks out and say every default once."""

    def _get_help_string(self, action):
        text = action.help or ""
        if ("(default" in text or action.default is None or action.default is False
                or action.default is argparse.SUPPRESS):
            return text
        return text + " (default: %(default)s)"


def _one_line(message: str) -> str:
    """argparse's message without its "argument --x: " prefix where the rest names --x itself."""
    m = re.match(r"argument ([^:]+): (.*)$", message, re.S)
    if m and any(name in m.group(2) for name in m.group(1).split("/")):
        message = m.group(2)
    return " ".join(message.split())


class Parser(argparse.ArgumentParser):
    """An ``ArgumentParser`` whose errors are one-line :class:`UsageError` (exit 2, no usage)."""

    def error(self, message):
        raise UsageError(_one_line(message))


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


def positive_float(name):
    """An argparse type: a finite number > 0, else an error naming the option ``name``."""
    return _checked(name, float, "a number", lambda v: math.isfinite(v) and v > 0.0,
                    "a finite number > 0", lambda text, v: repr(text))


def open_probability(name):
    """An argparse type: a probability strictly between 0 and 1, else an error naming ``name``."""
    return _checked(name, float, "a number", lambda v: 0.0 < v < 1.0,
                    "strictly between 0 and 1", lambda text, v: repr(text))


CHECK_HELP = ("how every flight is checked: estimate (default; each flown again at half the "
              "steps and judged by that error estimate, about 3 times the flights' cost), "
              "indicator (each flown again at twice the steps, and at half the steps only those "
              "whose indicator exceeds a third of a goal: about 1.5 times, but it can miss a "
              "flight whose doubled steps happen to land near its own), or off (the "
              "integrator's own checks only)")


def add_check_argument(p) -> None:
    """``--check estimate|indicator|off`` of the batch commands (``runner.run_batches``)."""
    from rocketjax.solver.checks import RUN_CHECKS

    p.add_argument("--check", choices=RUN_CHECKS, default="estimate", help=CHECK_HELP)


def check_lines(check: dict | None, what: str = "flights") -> list[str]:
    """The text report's line on a run's ``check`` block (none when it was off)."""
    if not check or check["mode"] == "off":
        return []
    how = ("each flown again at half the steps" if check["mode"] == "estimate" else
           "each flown again at twice the steps, above a third of a goal at half the steps")
    return [f"  error check            {check['mode']} ({how}): {check['n_inaccurate']:,} "
            f"{what} inaccurate"]


def check_warnings(check: dict | None, n: int, what: str = "flights") -> list[str]:
    """The one-line warning naming how many flights the run's check flagged."""
    if not check or not check["n_inaccurate"]:
        return []
    return [f"{check['n_inaccurate']:,} of {n:,} {what} flagged inaccurate by the error check "
            "(their error estimate misses an accuracy goal: landing 3 m, flight time 0.01 s, "
            "apogee 2 m); they are left out of the statistics; finer [solver] settings (e.g. a "
            "smaller time_scale_fraction or coast_step_s) bring them in"]
