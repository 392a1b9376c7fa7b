"""The ``rocketjax`` command line: a thin shell over the library (see INTERFACE.md).

Every command takes an optional scenario path first, ``--json`` (exactly one JSON document on
stdout, nothing else there) and ``--out DIR``. Exit status: 0 success, 2 bad input (one line on
stderr naming what is wrong, never a traceback), 3 target unreachable.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .cpu import configure_cpu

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


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, exit 2, no usage dump
        raise UsageError(f"{self.prog}: {message}")


def _to_jsonable(x):
    if isinstance(x, dict):
        return {str(k): _to_jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_to_jsonable(v) for v in x]
    if isinstance(x, np.ndarray):
        return _to_jsonable(x.tolist())
    if isinstance(x, (np.integer,)):
        return int(x)
    if isinstance(x, (np.floating, float)):
        x = float(x)
        return x if math.isfinite(x) else None
    if isinstance(x, np.bool_):
        return bool(x)
    if hasattr(x, "shape") and hasattr(x, "tolist"):  # jax arrays
        return _to_jsonable(np.asarray(x))
    return x


def dumps(doc) -> str:
    """JSON text of a result document (NaN/inf become null, arrays become lists)."""
    return json.dumps(_to_jsonable(doc), indent=2, allow_nan=False)


def _positive_int(name):
    def parse(s):
        try:
            v = int(s)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{name} must be an integer, got {s!r}") from None
        if v <= 0:
            raise argparse.ArgumentTypeError(f"{name} must be positive, got {v}")
        return v
    return parse


def _finite_float(name):
    def parse(s):
        try:
            v = float(s)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{name} must be a number, got {s!r}") from None
        if not math.isfinite(v):
            raise argparse.ArgumentTypeError(f"{name} must be finite, got {s!r}")
        return v
    return parse


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="rocketjax", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    sub.required = True

    def common(p):
        p.add_argument("scenario", nargs="?", default=None,
                       help="scenario TOML file (default: the seed report's example)")
        p.add_argument("--json", action="store_true", help="print one JSON document on stdout")
        p.add_argument("--out", metavar="DIR", default=None, help="write files into DIR")

    p = sub.add_parser("nominal", help="one flight to impact, reported like the seed report")
    common(p)
    p.add_argument("--frame", choices=("rotating", "seed"), default="rotating",
                   help="Earth-fixed output frame: true rotating (default) or the report's frozen")

    p = sub.add_parser("footprint", help="Monte Carlo / linear-covariance landing footprint")
    common(p)
    p.add_argument("--samples", type=_positive_int("--samples"), default=10000)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--chunk", type=_positive_int("--chunk"), default=None)
    p.add_argument("--method", choices=("mc", "linear", "both"), default="mc")
    p.add_argument("--resume", action="store_true",
                   help="continue an interrupted run in --out with the same arguments")

    p = sub.add_parser("sweep", help="deterministic grid over one or two parameters")
    common(p)
    p.add_argument("--grid", action="append", required=True, metavar="KEY=START:STOP:COUNT")

    p = sub.add_parser("target", help="launch angles that land on a target")
    common(p)
    p.add_argument("--lat", type=_finite_float("--lat"), default=None)
    p.add_argument("--lon", type=_finite_float("--lon"), default=None)
    p.add_argument("--range-km", dest="range_km", type=_finite_float("--range-km"), default=None)
    p.add_argument("--branch", choices=("lofted", "depressed"), default=None)
    p.add_argument("--tol-m", dest="tol_m", type=_finite_float("--tol-m"), default=1.0)
    p.add_argument("--max-iter", dest="max_iter", type=_positive_int("--max-iter"), default=10)

    p = sub.add_parser("sensitivity", help="exact derivatives at the nominal flight")
    common(p)
    return parser


def _dispatch(command):
    if command == "nominal":
        from .report import run_nominal as fn
    elif command == "footprint":
        from .footprint import run_footprint as fn
    elif command == "sweep":
        from .sweep import run_sweep as fn
    elif command == "target":
        from .targeting import run_target as fn
    else:
        from .sensitivity import run_sensitivity as fn
    return fn


def _enable_compilation_cache():
    """JAX's persistent compilation cache, so a second run starts without recompiling."""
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


def main(argv=None) -> int:
    configure_cpu(strict=False)  # in-process calls (tests, scripts) keep JAX's running setup
    from .scenario import ScenarioError, load_scenario

    try:
        args = build_parser().parse_args(argv)
        if args.out is not None:
            out = Path(args.out)
            try:
                out.mkdir(parents=True, exist_ok=True)
            except OSError as e:
                raise UsageError(f"--out {args.out}: cannot create directory ({e.strerror})") from None
            args.out = out
        scenario = load_scenario(args.scenario)
        _enable_compilation_cache()
        result = _dispatch(args.command)(scenario, args)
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


if __name__ == "__main__":
    sys.exit(main())
