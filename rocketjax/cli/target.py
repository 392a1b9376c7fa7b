"""``rocketjax target``: launch angles that land on ``--lat/--lon`` or at ``--range-km``."""

from __future__ import annotations

import math

from ..io.jsonfile import write_json
from ..targeting import MAX_RANGE_KM, aim
from .shell import (
    EXIT_NOT_CONVERGED,
    EXIT_OK,
    EXIT_UNREACHABLE,
    CommandResult,
    UsageError,
    finite_float,
    positive_int,
)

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


def _fmt_km(x):
    return f"{x:.3f} km" if math.isfinite(x) else "n/a"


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
    elif not 0 < rng <= MAX_RANGE_KM:
        raise UsageError(f"target: --range-km must be in (0, {MAX_RANGE_KM:.3f}] (no point on "
                         f"the Earth is farther than half its circumference), got {rng:g}")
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
             f"  start: azimuth {res.start_azimuth_deg:.6f} deg, elevation "
             f"{res.start_elevation_deg:.6f} deg, miss {_fmt_miss(res.history[0])}"
             + (f" (the {args.branch} branch)" if getattr(args, "branch", None) else "")]
    for k, (a, e, m, acc) in enumerate(res.trials, 1):
        lines.append(f"  iteration {k:2d}: azimuth {a:11.6f}  elevation {e:10.6f}  trial miss "
                     f"{_fmt_miss(m):>14}  {'accepted' if acc else 'rejected'}; "
                     f"miss {_fmt_miss(res.history[k])}")
    lines.append(f"{res.status}: azimuth {res.azimuth_deg:.8f} deg, elevation "
                 f"{res.elevation_deg:.8f} deg ({res.branch or 'no'} branch)")
    lines.append(f"  lands at {_fmt_latlon(res.landing_lat_deg, res.landing_lon_deg)}, range "
                 f"{_fmt_km(res.range_km)}, miss {_fmt_miss(res.miss_m)} after {res.iterations} "
                 f"iterations ({res.evaluations} flights, {result.elapsed_s:.2f} s)")
    est = res.landing_error_estimate_m
    lines.append(f"  flight status {res.flight_status}" + (
        f", landing error estimate {est:.3g} m" if math.isfinite(est) else ""))
    if res.max_range_elevation_deg is not None:
        lines.append(f"  maximum-range elevation along this azimuth: "
                     f"{res.max_range_elevation_deg:.6f} deg")
    if res.status == "unreachable":
        lines.append(f"  unreachable: {res.reason}; the closest landing found is shown")
    elif res.status == "not_converged":
        lines.append(f"  not converged: {res.reason}; the closest landing found is shown")
    code = {"converged": EXIT_OK, "unreachable": EXIT_UNREACHABLE}.get(res.status,
                                                                       EXIT_NOT_CONVERGED)
    files = []
    if getattr(args, "out", None) is not None:
        path = args.out / "target.json"
        write_json(path, doc)
        files.append(str(path))
        lines.append(f"Wrote {path}")
    return CommandResult(json=doc, text="\n".join(lines), exit_code=code, files=files)
