"""``rocketjax target``: launch angles that land on ``--lat/--lon`` or at ``--range-km``."""

from __future__ import annotations

import math
import time

import jax

from rocketjax.analysis.aiming import AimInputError, robust_aim, wind_correction
from rocketjax.analysis.targeting import MAX_RANGE_KM, aim
from rocketjax.cli.shell import (
    EXIT_NOT_CONVERGED,
    EXIT_OK,
    EXIT_UNREACHABLE,
    EXIT_UNTRUSTED,
    UNTRUSTED_STATUSES,
    CommandResult,
    UsageError,
    finite_float,
    positive_int,
)
from rocketjax.core.common import from_east_north_km, surface_distance_km, wrap_180_deg
from rocketjax.io.jsonfile import write_json
from rocketjax.solver.flight import as_params, fly_with_estimate_jit
from rocketjax.solver.integrator import STATUS_NAMES

__all__ = ["NAME", "HELP", "DESCRIPTION", "add_arguments", "run"]

NAME = "target"
HELP = "launch angles that land on a target"
DESCRIPTION = ("Launch azimuth and elevation that land on a target (or the elevation for a range "
               "along the scenario's azimuth), by trust-region iteration with exact Jacobians "
               "from the scenario's angles. A solution is a flight that coasts down onto the "
               "target (status landed). Exit status 0 converged, 3 unreachable (no coasting "
               "landing on the target on either branch; the reason is given), 4 not converged "
               "within --max-iter. --robust aims the Monte Carlo mean landing point of "
               "--samples draws of the [dispersion] instead of the nominal flight (reported: "
               "the mean miss, the landed count, the 1/2/3-sigma ellipses at the answer; miss "
               "and landing point stay those of the nominal flight at the answer). "
               "--wind-correction adds the change of launch angles the [wind] profile requires. "
               "--out DIR writes target.json.")


MAX_ITER = 64  # --max-iter at most
MAX_TOL_M = 10_000.0  # --tol-m at most [m]: a larger tolerance is no aim
MAX_ROBUST_SAMPLES = 1_000_000  # --robust --samples at most (all held in memory, every iteration)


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
                   default=1.0, help=f"converged when the miss is below M metres, 0 < M <= "
                   f"{MAX_TOL_M:g}")
    p.add_argument("--max-iter", metavar="K", dest="max_iter", type=positive_int("--max-iter"),
                   default=None, help=f"most iterations in all, 1 to {MAX_ITER}, each one trial "
                   "flight (the trust-region steps, and when they do not converge the search "
                   "along the azimuth that points at the target and the steps from there; the "
                   "survey of that azimuth that decides reachability is not counted) (default: "
                   "10); with --robust, most Levenberg-Marquardt iterations (default: 20)")
    p.add_argument("--robust", action="store_true",
                   help="aim the Monte Carlo MEAN landing point of --samples draws of the "
                        "scenario's [dispersion] (seed --seed, the same draws at every "
                        "iteration) at the target, as footprint computes it for the same N and "
                        "S; the aimed angles' dispersion must be normal; with --range-km the "
                        "target is the point R km along the scenario's azimuth")
    p.add_argument("--samples", metavar="N", type=positive_int("--samples"), default=None,
                   help=f"with --robust: Monte Carlo samples, at most {MAX_ROBUST_SAMPLES:,} "
                        "(default: 1000)")
    p.add_argument("--seed", metavar="S", type=int, default=None,
                   help="with --robust: seed of the draws, 0 <= S < 2**63 (default: 0)")
    p.add_argument("--wind-correction", dest="wind_correction", action="store_true",
                   help="with --lat/--lon and a [wind] section: also the change of launch "
                        "azimuth and elevation the wind requires (the nominal aim with the "
                        "profile minus the nominal aim in still air)")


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
    ``max_iter``, ``robust``, ``samples``, ``seed``, ``wind_correction``, ``out``); exit status
    3 when the target is unreachable, 4 when not converged."""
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
    if not 0 < tol_m <= MAX_TOL_M:
        raise UsageError(f"target: --tol-m must be in (0, {MAX_TOL_M:g}] metres, got {tol_m:g}")
    max_iter = getattr(args, "max_iter", None)
    if max_iter is not None and not 1 <= max_iter <= MAX_ITER:
        raise UsageError(f"target: --max-iter must be in [1, {MAX_ITER}], got {max_iter}")
    robust, wind_corr = getattr(args, "robust", False), getattr(args, "wind_correction", False)
    _check_aiming_options(scenario, args, robust, wind_corr, rng)
    if robust:
        result = _robust(scenario, args, lat, lon, rng, tol_m, max_iter or 20)
    else:
        result = _plain(scenario, args, lat, lon, rng, tol_m, max_iter or 10)
    if wind_corr:
        _add_wind_correction(result, scenario, lat, lon, tol_m, max_iter)
    files = []
    if getattr(args, "out", None) is not None:
        path = args.out / "target.json"
        write_json(path, result.json)
        files.append(str(path))
        result.text += f"\nWrote {path}"
    result.files = files
    return result


def _plain(scenario, args, lat, lon, rng, tol_m, max_iter) -> CommandResult:
    """The nominal aim (``targeting.aim``)."""
    result = aim(scenario, lat_deg=lat, lon_deg=lon, range_km=rng,
                 branch=getattr(args, "branch", None), tol_m=tol_m, max_iter=int(max_iter))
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
                 f"iteration{'' if res.iterations == 1 else 's'} (one trial flight each; "
                 f"{res.evaluations} flights in all, {result.elapsed_s:.2f} s)")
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
    hit = math.isfinite(res.miss_m) and res.miss_m < tol_m
    return _result(doc, lines, res.status, res.flight_status, hit)


def _exit_code(status, flight_status=None, hit=False):
    """0 converged, 3 unreachable, 4 not converged; 6 where the miss is within the tolerance
    but the flight at the answer is not to be trusted (6 wins over 0)."""
    if hit and flight_status in UNTRUSTED_STATUSES:
        return EXIT_UNTRUSTED
    return {"converged": EXIT_OK, "unreachable": EXIT_UNREACHABLE}.get(status,
                                                                       EXIT_NOT_CONVERGED)


def _result(doc, lines, status, flight_status, hit) -> CommandResult:
    code = _exit_code(status, flight_status, hit)
    warnings = []
    if code == EXIT_UNTRUSTED:
        warnings.append(f"the flight at the answer is {flight_status}: its miss is within "
                        "--tol-m but the answer is not to be trusted (exit status 6); finer "
                        "[solver] settings are needed")
    return CommandResult(json=doc, text="\n".join(lines), exit_code=code, warnings=warnings)


def _check_aiming_options(scenario, args, robust, wind_corr, rng) -> None:
    """Bad combinations of --robust, --samples, --seed, --branch and --wind-correction."""
    if not robust:
        for opt, v in (("--samples", getattr(args, "samples", None)),
                       ("--seed", getattr(args, "seed", None))):
            if v is not None:
                raise UsageError(f"target: {opt} goes with --robust")
    else:
        if getattr(args, "branch", None):
            raise UsageError("target: --branch does not go with --robust (the robust iteration "
                             "starts from the nominal aim)")
        n = getattr(args, "samples", None)
        if n is not None and n > MAX_ROBUST_SAMPLES:
            raise UsageError(f"target: --samples must be at most {MAX_ROBUST_SAMPLES:,} with "
                             f"--robust (every iteration flies them all at once), got {n:,}")
        seed = getattr(args, "seed", None)
        if seed is not None and not 0 <= seed < 2 ** 63:
            raise UsageError(f"target: --seed must be in [0, 2**63), got {seed}")
        for e in scenario.dispersion.entries:  # the robust aim moves normal perturbations only
            if e.name in ("azimuth_deg", "elevation_deg") and e.kind != "normal":
                raise UsageError(f"[dispersion] {e.name}: --robust needs normal perturbations "
                                 f"of the aimed angles, got {e.kind} bounds ({scenario.source})")
    if wind_corr:
        if rng is not None:
            raise UsageError("target: --wind-correction needs --lat/--lon, not --range-km")
        if scenario.wind is None:
            raise UsageError(f"target: --wind-correction needs a [wind] section in the scenario "
                             f"({scenario.source})")


def _point_along_azimuth(scenario, range_km):
    """(lat, lon) [deg] of the point ``range_km`` along the scenario's azimuth from its launch
    site: the great circle on "sphere", the geodesic on "wgs84"."""
    p = scenario.params()
    lat0, lon0, az = float(p.latitude_deg), float(p.longitude_deg), float(p.azimuth_deg)
    if scenario.solver.model.earth == "wgs84":
        from rocketjax.analysis.geodesy_host import geodesic_direct_deg
        lat, lon = geodesic_direct_deg(lat0, lon0, az, range_km * 1e3)
    else:
        a = math.radians(az)
        lat, lon = from_east_north_km(range_km * math.sin(a), range_km * math.cos(a), lat0, lon0)
    return float(lat), float(lon)


def _fmt_ellipses(ells):
    rows = [f"  {'sigma':>7}{'probability':>13}{'semi-major':>14}{'semi-minor':>14}"
            f"{'orientation':>14}"]
    for e in ells:
        rows.append(f"  {e['sigma']:>7.4g}{e['probability']:>13.4f}{e['semi_major_km']:>11.3f} km"
                    f"{e['semi_minor_km']:>11.3f} km{e['orientation_deg']:>10.2f} deg")
    return rows


def _robust(scenario, args, lat, lon, rng, tol_m, max_iter) -> CommandResult:
    """The robust aim (``aiming.robust_aim``) and the nominal flight at its answer."""
    n = int(getattr(args, "samples", None) or 1000)
    seed = int(getattr(args, "seed", None) or 0)
    if rng is not None:
        lat, lon = _point_along_azimuth(scenario, rng)
        target = {"target_range_km": rng, "target_lat_deg": lat, "target_lon_deg": lon}
    else:
        lon = float(wrap_180_deg(lon))
        target = {"target_lat_deg": lat, "target_lon_deg": lon}
    t0 = time.perf_counter()
    try:
        r = robust_aim(scenario, lat, lon, n_samples=n, seed=seed, tol_m=tol_m,
                       max_iter=int(max_iter))
    except AimInputError as e:
        raise UsageError(f"{e} ({scenario.source})") from None
    # the nominal (undispersed) flight at the answer, judged by its error estimate
    p = scenario.params()._replace(azimuth_deg=r.azimuth_deg, elevation_deg=r.elevation_deg)
    s, est = jax.device_get(fly_with_estimate_jit(as_params(p), scenario.solver))
    flight_status = STATUS_NAMES[int(s.status)]
    land_lat, land_lon = float(s.landing_lat_deg), float(s.landing_lon_deg)
    miss = (float(1e3 * surface_distance_km(lat, lon, land_lat, land_lon))
            if math.isfinite(land_lat) else math.nan)
    elapsed = time.perf_counter() - t0
    status, reason, nom = r.status, None, r.nominal
    if status == "converged" and flight_status != "landed":
        status = "not_converged"
        reason = (f"the mean is on the target but the nominal flight at the answer is "
                  f"{flight_status} (landing error estimate {float(est.landing_m):.3g} m)")
    elif status == "unreachable":
        reason = "no sample of the batch lands"
    elif status == "not_converged" and nom.status == "unreachable":
        status = "unreachable"
        reason = (f"the nominal aim is unreachable ({nom.reason}) and the mean did not reach "
                  "the target either")
    elif status == "not_converged":
        reason = (f"the iteration limit (--max-iter {max_iter}) came first"
                  if r.iterations >= max_iter else "no step reduced the mean miss further")
    batches = (r.elapsed_s / r.forward_batch_s if r.forward_batch_s > 0 else math.nan)
    doc = {
        "status": status, "flight_status": flight_status, "reason": reason, "method": "robust",
        "azimuth_deg": r.azimuth_deg, "elevation_deg": r.elevation_deg,
        "landing_lat_deg": land_lat, "landing_lon_deg": land_lon, "miss_m": miss,
        "range_km": float(s.range_km), "landing_error_estimate_m": float(est.landing_m),
        "iterations": r.iterations,
        "mean_lat_deg": r.mean_lat_deg, "mean_lon_deg": r.mean_lon_deg,
        "mean_miss_m": r.mean_miss_m, "n_samples": r.n_samples, "n_landed": r.n_landed,
        "n_flagged": r.n_flagged, "seed": seed, "ellipses": r.ellipses, "cov_en_km2": r.cov_en_km2,
        "history": list(r.history), "landing_set_changes": r.set_changes,
        "start_azimuth_deg": nom.azimuth_deg, "start_elevation_deg": nom.elevation_deg,
        "nominal_aim": {"status": nom.status, "azimuth_deg": nom.azimuth_deg,
                        "elevation_deg": nom.elevation_deg, "miss_m": nom.miss_m,
                        "mean_miss_m": r.history[0]},
        **target,
        "iteration_s": r.elapsed_s, "compile_s": r.compile_s,
        "forward_batch_s": r.forward_batch_s, "forward_batches": batches,
        "elapsed_s": elapsed,
    }
    if rng is None:
        what = f"target {_fmt_latlon(lat, lon)}"
    else:
        what = (f"the point {_fmt_latlon(lat, lon)}, {rng:.3f} km along azimuth "
                f"{float(scenario.params().azimuth_deg):.4f} deg")
    lines = [f"Robust targeting of {what} ({scenario.source})",
             f"  the Monte Carlo mean of {n:,} samples (seed {seed}, the same draws at every "
             "iteration), as footprint computes it for the same N and S",
             f"  start (the nominal aim, {nom.status}): azimuth {nom.azimuth_deg:.6f} deg, "
             f"elevation {nom.elevation_deg:.6f} deg, mean miss {_fmt_miss(r.history[0])}"]
    for k, m in enumerate(r.history[1:], 1):
        lines.append(f"  accepted step {k:2d}: mean miss {_fmt_miss(m)}")
    lines.append(f"{status}: azimuth {r.azimuth_deg:.8f} deg, elevation {r.elevation_deg:.8f} deg")
    lines.append(f"  mean landing {_fmt_latlon(r.mean_lat_deg, r.mean_lon_deg)}, mean miss "
                 f"{_fmt_miss(r.mean_miss_m)} after {r.iterations} iterations "
                 f"({len(r.history) - 1} steps accepted); {r.n_landed:,} "
                 f"of {n:,} samples landed (" + (
                     f"the set of landing samples changed at {r.set_changes} iteration(s); a "
                     "step that did not reduce the mean miss was rejected)" if r.set_changes
                     else "the same samples landed at every iteration)"))
    if r.n_flagged:
        lines.append(f"  {r.n_flagged:,} sample(s) flagged inaccurate at the start (their "
                     "half-step error estimate misses a goal) are left out of every iteration")
    lines.append(f"  the nominal flight at these angles lands at "
                 f"{_fmt_latlon(land_lat, land_lon)}, miss {_fmt_miss(miss)}, flight status "
                 f"{flight_status}")
    if r.ellipses:
        lines.append("  landing scatter at the answer (about the mean):")
        lines += _fmt_ellipses(r.ellipses)
    lines.append(f"  time: {r.elapsed_s:.2f} s of iterations ({batches:.1f} forward batches of "
                 f"{n:,} samples at {r.forward_batch_s:.3f} s each; compilation "
                 f"{r.compile_s:.1f} s excluded), {elapsed:.2f} s in all")
    if reason:
        lines.append(f"  {status.replace('_', ' ')}: {reason}")
    return _result(doc, lines, status, flight_status, r.status == "converged")


def _add_wind_correction(result, scenario, lat, lon, tol_m, max_iter) -> None:
    """Add the wind correction (``aiming.wind_correction``) to the JSON and the text."""
    kw = {} if max_iter is None else {"max_iter": int(max_iter)}
    w = wind_correction(scenario, lat, float(wrap_180_deg(lon)), tol_m=tol_m, **kw)
    a, b = w["with_wind"], w["still_air"]
    ok = a.status == "converged" and b.status == "converged"

    def aim_doc(t):
        return {"status": t.status, "azimuth_deg": t.azimuth_deg,
                "elevation_deg": t.elevation_deg, "miss_m": t.miss_m}

    result.json["wind_correction"] = {
        "azimuth_deg": w["azimuth_deg"], "elevation_deg": w["elevation_deg"],
        "status": "converged" if ok else "not_converged",
        "with_wind": aim_doc(a), "still_air": aim_doc(b)}
    result.text += (f"\nWind correction (nominal aim with the [wind] profile minus the nominal "
                    f"aim in still air): azimuth {w['azimuth_deg']:+.6f} deg, elevation "
                    f"{w['elevation_deg']:+.6f} deg"
                    f"\n  with wind: azimuth {a.azimuth_deg:.6f} deg, elevation "
                    f"{a.elevation_deg:.6f} deg ({a.status}); still air: azimuth "
                    f"{b.azimuth_deg:.6f} deg, elevation {b.elevation_deg:.6f} deg ({b.status})")
    if not ok:
        result.warnings.append("the wind correction is not trustworthy: a nominal aim did not "
                               f"converge (with wind {a.status}, still air {b.status})")
