"""The ``rocketjax`` command line: a thin shell over the library (docs/commands.md).

Every command takes an optional scenario path first, ``--json`` (exactly one JSON document on
stdout, nothing else there) and ``--out DIR``. Exit status: 0 success, 2 bad input (one line on
stderr naming what is wrong, never a traceback), 3 target unreachable, 4 target not converged,
5 a process of a multi-process run stopped or the coordinator is out of reach, 6 the one flight
a command reports is not to be trusted (status nonfinite, inaccurate, step_limit), 130 interrupted
(Ctrl-C), 143 terminated (SIGTERM). One module per command (``NAME``, ``HELP``,
``DESCRIPTION``, ``add_arguments`` and ``run``); ``shell`` holds what they share.
"""

from __future__ import annotations

import signal
import sys
import threading
from pathlib import Path

from rocketjax._version import __version__
from rocketjax.cli import footprint, iip, nominal, sensitivity, sweep, target
from rocketjax.cli.shell import (
    EXIT_BAD_INPUT,
    EXIT_INTERRUPTED,
    EXIT_NOT_CONVERGED,
    EXIT_OK,
    EXIT_PROCESS_LOST,
    EXIT_TERMINATED,
    EXIT_UNREACHABLE,
    EXIT_UNTRUSTED,
    CommandResult,
    HelpFormatter,
    Parser,
    RunFailed,
    UsageError,
    dumps,
    enable_compilation_cache,
)
from rocketjax.solver.cpu import configure_cpu

__all__ = ["main", "build_parser", "UsageError", "CommandResult", "dumps", "EXIT_OK",
           "EXIT_BAD_INPUT", "EXIT_UNREACHABLE", "EXIT_NOT_CONVERGED", "EXIT_INTERRUPTED",
           "EXIT_TERMINATED", "EXIT_PROCESS_LOST", "EXIT_UNTRUSTED", "RunFailed", "Terminated"]

COMMANDS = (nominal, footprint, sweep, target, sensitivity, iip)
DESCRIPTION = ("Point-mass rocket flights to impact, their landing footprints, sweeps, targeting, "
               "exact sensitivities and instantaneous impact points. Every command takes an "
               "optional scenario file (TOML) first; `rocketjax COMMAND --help` lists its "
               "options. Exit status: 0 success, 2 bad input, 3 target unreachable, 4 target "
               "not converged, 5 a process of a multi-process run lost, 6 the flight reported is "
               "not to be trusted (nonfinite, inaccurate, step_limit). Every command, option "
               "and output: docs/commands.md and docs/outputs.md.")


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised in the main thread so that the cleanups of an interrupt run."""


def build_parser() -> Parser:
    """The parser of every command; ``args.run(scenario, args)`` runs the chosen one."""
    parser = Parser(prog="rocketjax", description=DESCRIPTION, formatter_class=HelpFormatter)
    parser.add_argument("--version", action="version", version=f"rocketjax {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=Parser)
    sub.required = True

    def common(p):
        p.add_argument("scenario", nargs="?", default=None,
                       help="scenario TOML file (default: the seed report's example flight)")
        p.add_argument("--json", action="store_true",
                       help="print exactly one JSON document on stdout and nothing else there")
        p.add_argument("--out", metavar="DIR", default=None,
                       help="write the command's files into DIR (created if needed)")

    for command in COMMANDS:
        p = sub.add_parser(command.NAME, help=command.HELP, description=command.DESCRIPTION,
                           formatter_class=HelpFormatter)
        common(p)
        command.add_arguments(p)
        p.set_defaults(run=command.run)
    return parser


def _make_out(out: Path) -> list[Path]:
    """Create ``out`` and its missing parents; returns the folders created (outermost first)."""
    missing = [d for d in (out, *out.parents) if not d.exists()][::-1]
    if out.exists() and not out.is_dir():
        raise UsageError(f"--out {out}: exists and is not a directory")
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise UsageError(f"--out {out}: cannot create directory ({e.strerror})") from None
    return missing


def _remove_if_empty(created: list[Path]) -> None:
    """Remove the folders a failed command created, where nothing but empty folders is in them."""
    if not created or not created[0].is_dir():
        return
    top = created[0]  # did not exist before: every folder in it is the command's own
    for d in sorted((p for p in top.rglob("*") if p.is_dir()), key=lambda p: -len(p.parts)):
        try:
            d.rmdir()
        except OSError:
            pass
    try:
        top.rmdir()
    except OSError:
        pass


def _on_sigterm(signum, frame):
    raise Terminated()


def main(argv=None) -> int:
    """Run one command; returns its exit status."""
    configure_cpu(strict=False)  # in-process calls (tests, scripts) keep JAX's running setup
    from rocketjax.scenario.loader import ScenarioError, load_scenario

    created: list[Path] = []
    previous = None
    if threading.current_thread() is threading.main_thread():
        previous = signal.signal(signal.SIGTERM, _on_sigterm)
    try:
        try:
            args = build_parser().parse_args(argv)
        except SystemExit as e:  # --help, --version
            return int(e.code or 0)
        args.argv = [str(a) for a in (sys.argv[1:] if argv is None else argv)]
        scenario = load_scenario(args.scenario)
        if args.out is not None:
            args.out = Path(args.out)
            created = _make_out(args.out)
        enable_compilation_cache()
        result = args.run(scenario, args)
    except (ScenarioError, UsageError) as e:
        _remove_if_empty(created)
        print(f"rocketjax: error: {e}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except RunFailed as e:
        _remove_if_empty(created)
        if str(e):
            print(f"rocketjax: error: {e}", file=sys.stderr)
        return e.exit_code
    except Terminated:
        _remove_if_empty(created)
        print("rocketjax: terminated", file=sys.stderr)
        return EXIT_TERMINATED
    except KeyboardInterrupt:
        _remove_if_empty(created)
        print("rocketjax: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    finally:
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)
    for w in result.warnings:
        print(f"rocketjax: warning: {w}", file=sys.stderr)
    if args.json:
        sys.stdout.write(dumps(result.json) + "\n")
    else:
        sys.stdout.write(result.text.rstrip("\n") + "\n")
    sys.stdout.flush()
    return result.exit_code
