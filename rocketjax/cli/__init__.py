"""The ``rocketjax`` command line: a thin shell over the library (docs/commands.md).

Every command takes an optional scenario path first, ``--json`` (exactly one JSON document on
stdout, nothing else there) and ``--out DIR``. Exit status: 0 success, 2 bad input (one line on
stderr naming what is wrong, never a traceback), 3 target unreachable. One module per command
(``NAME``, ``HELP``, ``add_arguments`` and ``run``); ``shell`` holds what they share.
"""

from __future__ import annotations

import sys
from pathlib import Path

from .._version import __version__
from ..cpu import configure_cpu
from . import footprint, nominal, sensitivity, sweep, target
from .shell import (
    EXIT_BAD_INPUT,
    EXIT_OK,
    EXIT_UNREACHABLE,
    CommandResult,
    Parser,
    UsageError,
    dumps,
    enable_compilation_cache,
)

__all__ = ["main", "build_parser", "UsageError", "CommandResult", "dumps", "EXIT_OK",
           "EXIT_BAD_INPUT", "EXIT_UNREACHABLE"]

COMMANDS = (nominal, footprint, sweep, target, sensitivity)
DESCRIPTION = ("Point-mass rocket flights to impact, their landing footprints, sweeps, targeting "
               "and exact sensitivities (every command and option: docs/commands.md).")


def build_parser() -> Parser:
    """The parser of every command; ``args.run(scenario, args)`` runs the chosen one."""
    parser = Parser(prog="rocketjax", description=DESCRIPTION)
    parser.add_argument("--version", action="version", version=f"rocketjax {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=Parser)
    sub.required = True

    def common(p):
        p.add_argument("scenario", nargs="?", default=None,
                       help="scenario TOML file (default: the seed report's example)")
        p.add_argument("--json", action="store_true", help="print one JSON document on stdout")
        p.add_argument("--out", metavar="DIR", default=None, help="write files into DIR")

    for command in COMMANDS:
        p = sub.add_parser(command.NAME, help=command.HELP)
        common(p)
        command.add_arguments(p)
        p.set_defaults(run=command.run)
    return parser


def main(argv=None) -> int:
    """Run one command; returns its exit status."""
    configure_cpu(strict=False)  # in-process calls (tests, scripts) keep JAX's running setup
    from ..scenario import ScenarioError, load_scenario

    try:
        args = build_parser().parse_args(argv)
        if args.out is not None:
            out = Path(args.out)
            try:
                out.mkdir(parents=True, exist_ok=True)
            except OSError as e:
                raise UsageError(
                    f"--out {args.out}: cannot create directory ({e.strerror})") from None
            args.out = out
        scenario = load_scenario(args.scenario)
        enable_compilation_cache()
        result = args.run(scenario, args)
    except (ScenarioError, UsageError) as e:
        print(f"rocketjax: error: {e}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        print("rocketjax: interrupted", file=sys.stderr)
        return 130
    if args.json:
        sys.stdout.write(dumps(result.json) + "\n")
    else:
        sys.stdout.write(result.text.rstrip("\n") + "\n")
    sys.stdout.flush()
    return result.exit_code

