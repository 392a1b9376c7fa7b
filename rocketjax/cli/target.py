"""``rocketjax target``: launch angles that land on ``--lat/--lon`` or at ``--range-km``."""

from __future__ import annotations

import math

from ..io.jsonfile import write_json
from ..targeting import aim
from .shell import EXIT_OK, EXIT_UNREACHABLE, CommandResult, UsageError, finite_float, positive_int

__all__ = ["NAME", "HELP", "DESCRIPTION", "add_arguments", "run"]

NAME = "target"
HELP = "launch angles that land on a target"
DESCRIPTION = ("Launch azimuth and elevation that land on a target (or the elevation for a range "
               "along the scenario's azimuth), by trust-region iteration with exact Jacobians "
               "from the scenario's angles. A solution is a flight that coasts down onto the "
               "target (status landed). Exit status 0 converged, 3 unreachable (no coasting "
               "landing on the target on either branch; the reason is given), 4 not converged "
               "within --max-iter. --out DIR writes target.json.")


def add_arguments(p) -> None:
    p.add_argument("--lat", metavar="LAT", type=finite_float("--lat"), default=None,
                   help="target latitude [deg] in [-90, 90], with --lon")
    p.add_argument("--lon", metavar="LON", type=finite_float("--lon"), default=None,
                   help="target longitude [deg] in [-180, 360], with --lat")
    p.add_argument("--range-km", metavar="R", dest="range_km", type=finite_float("--range-km"),
                   default=None,
                   help="instead of --lat/--lon: a great-circle range [km] along the scenario's "
                        "azimuth, solved with the elevation alone")
    p.add_argument("--branch", choices=("lofted", "depressed"), default=None,
                   help="keep the elevation above (lofted) or below (depressed) the elevation of "
                        "maximum range along the azimuth (default: the branch reached from the "
                        "scenario's angles, then the other one)")
    p.add_argument("--tol-m", metavar="M", dest="tol_m", type=finite_float("--tol-m"),
                   default=1.0, help="converged when the miss is below M metres")
    p.add_argument("--max-iter", metavar="K", dest="max_iter", type=positive_int("--max-iter"),
                   default=10, help="most trial flights of the iteration, 1 to 64")


def _fmt_miss(m):
    if not math.isfinite(m):
        return "no landing"
    if m >= 1e4:
        return f"{m / 1e3:.3f} km"
    return f"{m:.4g} m"


def _fmt_latlon(lat, lon):
    if not (math.isfinite(lat) and math.isfinite(lon)):
        return "nowhere (no landing)"
    return (f"{abs(lat):.6f} {'N' if lat >= 0 else 'S'} "
            f"{abs(lon):.6f} {'E' if lon >= 0 else 'W'}")


def run(scenario, args) -> CommandResult:
    """The command on parsed arguments (``lat``, ``lon``, ``range_km``, ``branch``, ``tol_m``,
    ``max_iter``, ``out``); exit status 3 when the target is unreachable."""
    lat, lon, rng = args.lat, args.lon, args.range_km
    if rng is not None and (lat is not None or lon is not None):
        raise UsageError("target: give either --lat/--lon or --range-km, not both")
    if rng is None:
        if lat is None or lon is None:
            raise UsageError("target: --lat and --lon go together (or give --range-km)")
        if not -90.0 <= lat <= 90.0:
            raise UsageError(f"target: --lat must be in [-90, 90], got {lat:g}")
        if not -180.0 <= lon <= 360.0:
            raise UsageError(f"target: --lon must be in [-180, 360], got {lon:g}")
    elif rng <= 0:
        raise UsageError(f"target: --range-km must be positive, got {rng:g}")
    tol_m = float(getattr(args, "tol_m", 1.0))
    if not tol_m > 0:
        raise UsageError(f"target: --tol-m must be positive, got {tol_m:g}")
    result = aim(scenario, lat_deg=lat, lon_deg=lon, range_km=rng,
                 branch=getattr(args, "branch", None), tol_m=tol_m,
                 max_iter=int(getattr(args, "max_iter", 10)))
    res, doc, p = result.solution, result.to_dict(), scenario.params()
    if rng is None:
        what = f"target {_fmt_latlon(lat, result.target['target_lon_deg'])}"
    else:
        what = f"range {rng:.3f} km along azimuth {float(p.azimuth_deg):.4f} deg"
    lines = [f"Targeting {what} ({scenario.source})",
             f"  start: azimuth {float(p.azimuth_deg):.6f} deg, elevation "
             f"{float(p.elevation_deg):.6f} deg, miss {_fmt_miss(res.history[0])}"]
    for k, (a, e, m, acc) in enumerate(res.trials, 1):
        lines.append(f"  iteration {k:2d}: azimuth {a:11.6f}  elevation {e:10.6f}  trial miss "
                     f"{_fmt_miss(m):>14}  {'accepted' if acc else 'rejected'}; "
                     f"miss {_fmt_miss(res.history[k])}")
    lines.append(f"{res.status}: azimuth {res.azimuth_deg:.8f} deg, elevation "
                 f"{res.elevation_deg:.8f} deg ({res.branch or 'no'} branch)")
    lines.append(f"  lands at {_fmt_latlon(res.landing_lat_deg, res.landing_lon_deg)}, range "
                 f"{res.range_km:.3f} km, miss {_fmt_miss(res.miss_m)} after {res.iterations} "
                 f"iterations ({res.evaluations} flights, {result.elapsed_s:.2f} s)")
    if res.max_range_elevation_deg is not None:
        lines.append(f"  maximum-range elevation along this azimuth: "
                     f"{res.max_range_elevation_deg:.6f} deg")
    if res.status != "converged":
        lines.append("  the target is unreachable from this scenario: the closest landing found "
                     "is shown")
    code = EXIT_OK if res.status == "converged" else EXIT_UNREACHABLE
    files = []
    if getattr(args, "out", None) is not None:
        path = args.out / "target.json"
        write_json(path, doc)
        files.append(str(path))
    return CommandResult(json=doc, text="\n".join(lines), exit_code=code, files=files)
