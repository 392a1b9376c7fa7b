"""Launch azimuth and elevation that land on a target, by trust-region Levenberg-Marquardt.

The residual is the landing point in local (east, north) metres about the target
(``common.to_east_north_km``: its length is the great-circle miss, smooth at the target); every
evaluation is one flight with its exact Jacobian. :func:`solve_target` iterates the
Levenberg-Marquardt step on the boundary of a trust region in angle space; :func:`solve_range`
solves the elevation alone for a range along the azimuth (safeguarded 1-D Newton, on the lofted or
depressed branch); :func:`solve_targets` runs the iteration for many targets at once; :func:`aim`
does it for a scenario. A solution is a flight that coasts down onto the target (status
``landed``, also under the integrator's error estimate), never an impact under thrust. When the
iteration does not converge, :func:`reach_along_azimuth` examines every elevation along the
azimuth that points at the target: no coasting landing there on either branch (beyond the
maximum range, or closer than any coasting landing) is ``"unreachable"`` with the reason, else the
iteration starts again from the elevation that range calls for, and running out of iterations is
``"not_converged"``; the closest landing point found comes back, never an exception. The method:
docs/numerics.md, "Targeting".
"""


from __future__ import annotations

import math
import time
from functools import partial
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from rocketjax.core.common import (
    has_impact_point,
    is_landed,
    to_east_north_km,
    wrap_180_deg,
    wrap_360_deg,
)
from rocketjax.core.constants import R_EARTH_M
from rocketjax.core.params import FlightParams, SolverConfig
from rocketjax.solver.dispatch import block_size, shared_batch
from rocketjax.solver.flight import as_params, fly, fly_with_estimate_jit
from rocketjax.solver.integrator import IMPACT_POWERED, STATUS_NAMES

EL_MIN_DEG = 1e-3  # lowest elevation tried [deg]
EL_MAX_DEG = 90.0  # highest elevation tried [deg] (beyond the vertical the azimuth flips)
DELTA0_DEG = 1.0  # initial trust radius [deg]
DELTA_MAX_DEG = 45.0  # largest trust radius [deg]
DELTA_MIN_DEG = 1e-10  # a radius below this ends the search (no progress possible) [deg]
MAX_RANGE_KM = math.pi * R_EARTH_M / 1e3  # half the circumference: no point is farther [km]


class TargetResult(NamedTuple):
    """Outcome of one targeting solve. Angles in degrees, distances in metres."""

    status: str  # "converged" | "unreachable" | "not_converged"
    azimuth_deg: float  # the solution (or the closest found), in [0, 360)
    elevation_deg: float
    landing_lat_deg: float  # where rocketjax's flight lands with those angles
    landing_lon_deg: float
    miss_m: float  # great-circle miss (``solve_range``: |range - target range|)
    iterations: int  # trial flights after the first one (at most max_iter; searches excluded)
    history: tuple  # miss at the start and after each iteration [m]
    branch: str | None  # "lofted" | "depressed" (sign of d range / d elevation at the solution)
    range_km: float = math.nan  # range of the solution's flight
    max_range_elevation_deg: float | None = None  # when it was computed (branch=, unreachable)
    trials: tuple = ()  # per iteration: (azimuth_deg, elevation_deg, trial miss_m, accepted)
    evaluations: int = 0  # all flights flown (with their Jacobians), searches included
    flight_status: str | None = None  # of the flight at the returned angles, with its estimate
    reason: str | None = None  # why it is unreachable or did not converge
    start_azimuth_deg: float = math.nan  # where the iteration started (a --branch start is
    start_elevation_deg: float = math.nan  # the mirror image of the scenario's elevation)
    landing_error_estimate_m: float = math.nan  # of the flight at the returned angles
    coasting_ranges_km: tuple = ()  # (low, high) of coasting landings along the azimuth examined


# ---------------------------------------------------------------------------------------------
# One evaluation: landing residual about the target and its Jacobian wrt (azimuth, elevation)
# ---------------------------------------------------------------------------------------------


def residual_en_m(lat_deg, lon_deg, target_lat_deg, target_lon_deg):
    """Azimuthal-equidistant (east, north) [m] of a point about the target; norm = miss.

    ``common.to_east_north_km`` in metres, as one (2,) array: smooth at the target and everywhere
    but its antipode.
    """
    return 1e3 * jnp.stack(to_east_north_km(lat_deg, lon_deg, target_lat_deg, target_lon_deg))


class _Eval(NamedTuple):
    ok: jax.Array  # bool: a coasting landing (common.is_landed) and finite values
    r: jax.Array  # (2,) residual east/north [m]
    jac: jax.Array  # (2, 2) d r / d (azimuth, elevation) [m/deg]
    range_km: jax.Array
    drange: jax.Array  # (2,) d range / d (azimuth, elevation) [km/deg]
    lat: jax.Array
    lon: jax.Array
    status: jax.Array  # int32 flight status
    impact: jax.Array  # bool: a ground impact point (landed or impact_powered), finite values


def _evaluate(p, x, target, cfg):
    """One flight at angles x = (az, el) [deg] with the Jacobian of (r_e, r_n, range)."""
    def f(xx):
        s = fly(p._replace(azimuth_deg=xx[0], elevation_deg=xx[1]), cfg, extrema=False,
                bodies=False, stage_loop=True)
        r = residual_en_m(s.landing_lat_deg, s.landing_lon_deg, target[0], target[1])
        out = jnp.concatenate([r, s.range_km[None]])
        return out, (out, s.status, s.landing_lat_deg, s.landing_lon_deg)

    jac, (out, status, lat, lon) = jax.jacfwd(f, has_aux=True)(x)
    finite = jnp.all(jnp.isfinite(out)) & jnp.all(jnp.isfinite(jac))
    return _Eval(is_landed(status) & finite, out[:2], jac[:2], out[2], jac[2], lat, lon,
                 status, has_impact_point(status) & finite)


def _evaluate_many(p, x, targets, cfg):
    """``_evaluate`` for a batch, x and targets (n, 2): the same values, tangent-major.

    The two input directions are vmapped outside the flight batch (as in
    ``sensitivity.batch_jacobian``), much faster than ``vmap(_evaluate)``.
    """
    def f(xx):
        def one(xi, ti):
            s = fly(p._replace(azimuth_deg=xi[0], elevation_deg=xi[1]), cfg, extrema=False,
                    bodies=False, stage_loop=True)
            r = residual_en_m(s.landing_lat_deg, s.landing_lon_deg, ti[0], ti[1])
            return (jnp.concatenate([r, s.range_km[None]]),
                    (s.status, s.landing_lat_deg, s.landing_lon_deg))
        return jax.vmap(one)(xx, targets)

    def push(e):
        return jax.jvp(f, (x,), (jnp.broadcast_to(e, x.shape),), has_aux=True)

    out, tangents, (status, lat, lon) = jax.vmap(push)(jnp.eye(2, dtype=x.dtype))
    out, status, lat, lon = out[0], status[0], lat[0], lon[0]  # not batched: computed once
    jac = jnp.moveaxis(tangents, 0, -1)  # (n, 3, 2)
    finite = jnp.all(jnp.isfinite(out), axis=1) & jnp.all(jnp.isfinite(jac), axis=(1, 2))
    return _Eval(is_landed(status) & finite, out[:, :2], jac[:, :2], out[:, 2], jac[:, 2], lat,
                 lon, status, has_impact_point(status) & finite)


_evaluate_jit = jax.jit(_evaluate, static_argnames=("cfg",))


# ---------------------------------------------------------------------------------------------
# The trust-region Levenberg-Marquardt iteration (pure jnp: jitted alone, or vmapped in a loop)
# ---------------------------------------------------------------------------------------------


class _State(NamedTuple):
    x: jax.Array  # (2,) accepted (az, el) [deg]
    ev: _Eval  # evaluation at x
    miss: jax.Array  # |r| [m]
    delta: jax.Array  # trust radius [deg]
    done: jax.Array  # bool: converged
    stuck: jax.Array  # bool: the radius collapsed
    n_iter: jax.Array  # int32, iterations taken while not done


def _lm_step(jac, r, delta):
    """The step dx minimising |r + J dx| subject to |dx| <= delta (LM on the boundary)."""
    jtj = jac.T @ jac
    g = jac.T @ r
    evals, q = jnp.linalg.eigh(jtj)
    w = q.T @ g
    scale = jnp.maximum(evals[-1], 1e-300)

    def norm2(lam):
        return jnp.sum(w * w / (evals + lam) ** 2)

    lam_floor = scale * 1e-14  # keeps a singular J^T J solvable (unreachable targets)
    inside = norm2(lam_floor) <= delta * delta

    def bisect(i, bounds):
        lo, hi = bounds
        mid = 0.5 * (lo + hi)
        big = norm2(scale * 10.0 ** mid) > delta * delta
        return jnp.where(big, mid, lo), jnp.where(big, hi, mid)

    lo, hi = jax.lax.fori_loop(0, 64, bisect, (jnp.asarray(-14.0), jnp.asarray(12.0)))
    lam = jnp.where(inside, lam_floor, scale * 10.0 ** hi)
    dx = -(q @ (w / (evals + lam)))
    return dx


def _propose(state, el_bounds):
    """Trial angles from the current state: (x_trial, dx actually taken)."""
    dx = _lm_step(state.ev.jac, state.ev.r, state.delta)
    az = wrap_360_deg(state.x[0] + dx[0])
    el = jnp.clip(state.x[1] + dx[1], el_bounds[0], el_bounds[1])
    x_new = jnp.stack([az, el])
    dx_eff = jnp.stack([wrap_180_deg(az - state.x[0]), el - state.x[1]])
    return x_new, dx_eff


def _update(state, x_new, dx, ev_new, tol_m):
    """Accept or reject a trial and adapt the trust radius."""
    active = ~(state.done | state.stuck)
    r, jac = state.ev.r, state.ev.jac
    f0 = jnp.sum(r * r)
    r_pred = r + jac @ dx
    pred = f0 - jnp.sum(r_pred * r_pred)
    f1 = jnp.sum(ev_new.r * ev_new.r)
    ared = f0 - f1
    rho = jnp.where(pred > 0, ared / jnp.where(pred > 0, pred, 1.0), -1.0)
    accept = ev_new.ok & (ared > 0) & jnp.isfinite(f1) & (rho > 1e-4)
    step = jnp.sqrt(jnp.sum(dx * dx))
    delta = jnp.where(~accept | (rho < 0.25), 0.25 * step,
                      jnp.where((rho > 0.75) & (step > 0.99 * state.delta),
                                jnp.minimum(2.0 * state.delta, DELTA_MAX_DEG), state.delta))
    take = active & accept
    ev = jax.tree.map(lambda a, b: jnp.where(take, a, b), ev_new, state.ev)
    x = jnp.where(take, x_new, state.x)
    miss = jnp.sqrt(jnp.sum(ev.r * ev.r))
    delta = jnp.where(active, delta, state.delta)
    return _State(x=x, ev=ev, miss=miss, delta=delta,
                  done=state.done | (miss < tol_m),
                  stuck=state.stuck | (active & (delta < DELTA_MIN_DEG)),
                  n_iter=state.n_iter + active.astype(jnp.int32)), jnp.sqrt(f1), accept


def _init(x, ev, tol_m, delta0):
    miss = jnp.sqrt(jnp.sum(ev.r * ev.r))
    return _State(x=x, ev=ev, miss=miss, delta=jnp.asarray(delta0, miss.dtype),
                  done=ev.ok & (miss < tol_m), stuck=~ev.ok, n_iter=jnp.asarray(0, jnp.int32))


_propose_jit = jax.jit(_propose)
_update_jit = jax.jit(_update)
_init_jit = jax.jit(_init)


def _branch_of(drange_del):
    if not math.isfinite(drange_del):
        return None
    return "depressed" if drange_del > 0 else "lofted"


def _start_angles(p):
    return wrap_360_deg(float(p.azimuth_deg)), float(p.elevation_deg)


def _eval_host(p, az, el, target, cfg):
    ev = _evaluate_jit(p, jnp.array([az, el], dtype=jnp.float64), jnp.asarray(target, jnp.float64),
                       cfg)
    return jax.device_get(ev)


# ---------------------------------------------------------------------------------------------
# Maximum-range elevation along an azimuth (gradient search)
# ---------------------------------------------------------------------------------------------


def max_range_elevation(params, cfg=SolverConfig(), azimuth_deg=None, *, start_deg=None,
                        tol_deg=1e-7, max_eval=40):
    """Elevation of maximum great-circle range along an azimuth: d range / d elevation = 0.

    Brackets the sign change of the gradient (steps of 1 deg doubling from ``start_deg``), then
    a bracketed secant (Illinois) search on the gradient. A trial with a ground impact point
    (landed, or an impact under thrust, which lies on the rising side) counts with its gradient;
    one without (an orbit, a non-finite state) counts as lying beyond the maximum (the orbit
    window) and is handled by bisection.

    Returns:
      (elevation_deg, range_km, n_evaluations); elevation ``EL_MAX_DEG`` if range still grows
      there.
    """
    p = as_params(params)
    az = wrap_360_deg(float(p.azimuth_deg if azimuth_deg is None else azimuth_deg))
    e0 = float(p.elevation_deg if start_deg is None else start_deg)
    e0 = min(max(e0, EL_MIN_DEG + 1e-3), EL_MAX_DEG - 1e-3)
    dummy = (0.0, 0.0)
    n = 0
    cache = {}

    def g_of(e):
        nonlocal n
        if e not in cache:
            ev = _eval_host(p, az, e, dummy, cfg)
            n += 1
            cache[e] = (bool(ev.impact), float(ev.drange[1]), float(ev.range_km))
        return cache[e]

    ok0, g0, _ = g_of(e0)
    # Bracket [a, b] with g(a) > 0 (range grows) and g(b) < 0 or b not landing.
    if ok0 and g0 > 0:
        a, b, step = e0, None, 1.0
        while n < max_eval:
            e = min(a + step, EL_MAX_DEG)
            ok, g, _ = g_of(e)
            if ok and g > 0:
                a = e
                if e >= EL_MAX_DEG:
                    break
                step *= 2.0
            else:
                b = e
                break
        if b is None:
            return a, g_of(a)[2], n
    else:
        b, a, step = e0, None, 1.0
        while n < max_eval:
            e = max(b - step, EL_MIN_DEG)
            ok, g, _ = g_of(e)
            if ok and g > 0:
                a = e
                break
            b = e
            if e <= EL_MIN_DEG:
                return e, g_of(e)[2] if ok else math.nan, n
            step *= 2.0
        if a is None:
            return b, g_of(b)[2], n
    # Illinois on g between a (g > 0) and b (g < 0 or not landing).
    ga = g_of(a)[1]
    okb, gb, _ = g_of(b)
    side = 0
    while n < max_eval and b - a > tol_deg:
        if okb and gb < 0:
            e = (a * gb - b * ga) / (gb - ga)
            e = min(max(e, a + 0.01 * (b - a)), b - 0.01 * (b - a))
        else:
            e = 0.5 * (a + b)
        ok, g, _ = g_of(e)
        if ok and g > 0:
            a, ga = e, g
            if side == 1 and okb:
                gb *= 0.5
            side = 1
        else:
            b, okb, gb = e, ok, g
            if side == -1:
                ga *= 0.5
            side = -1
        if ok and abs(g) < 1e-9:
            return e, g_of(e)[2], n
    e = a if not (okb and gb < 0) else (a if abs(ga) < abs(gb) else b)
    return e, g_of(e)[2], n


def _branch_bounds(branch, el_max):
    if branch == "lofted":
        return (el_max, EL_MAX_DEG)
    if branch == "depressed":
        return (EL_MIN_DEG, el_max)
    return (EL_MIN_DEG, EL_MAX_DEG)


def _branch_start(el0, branch, el_max, bounds):
    """The scenario's elevation if it lies on the requested side, else its mirror image."""
    lo, hi = bounds
    if lo < el0 < hi:
        return el0
    mirrored = 2.0 * el_max - el0
    margin = 0.02 * (hi - lo)
    return min(max(mirrored, lo + margin), hi - margin)


def _check_branch(branch):
    if branch not in (None, "lofted", "depressed"):
        raise ValueError(f"branch must be 'lofted', 'depressed' or None, got {branch!r}")


# ---------------------------------------------------------------------------------------------
# Where coasting landings lie along an azimuth (scan of every elevation)
# ---------------------------------------------------------------------------------------------


class _Pt(NamedTuple):
    """One flight along an azimuth: its elevation and what it gives."""

    el: float
    ok: bool  # a coasting landing (landed, finite)
    status: int
    range_km: float
    g: float  # d range / d elevation [km/deg]
    lat: float
    lon: float


class Reach(NamedTuple):
    """Coasting landings along one azimuth (:func:`reach_along_azimuth`).

    ``points``: every flight flown, by elevation; ``runs``: the maximal runs of consecutive
    coasting landings among them; ``intervals``: per run, ``(min_range_km, max_range_km,
    el_at_min, el_at_max)``, the ranges its landings cover (a range in between is reached by a
    flight of that run, the range being continuous in the elevation); ``max_range_elevation_deg``:
    the elevation of the longest coasting landing (None without one).
    """

    azimuth_deg: float
    points: tuple
    runs: tuple
    intervals: tuple
    max_range_elevation_deg: float | None
    evaluations: int


class _Flights:
    """Flights (with their Jacobians) at elevations along one azimuth, each flown once."""

    def __init__(self, p, cfg, az):
        self.p, self.cfg, self.az = p, cfg, float(az)
        self.cache: dict = {}

    def __call__(self, el) -> _Pt:
        el = float(el)
        if el not in self.cache:
            v = _eval_host(self.p, self.az, el, (0.0, 0.0), self.cfg)
            self.cache[el] = _Pt(el, bool(v.ok), int(v.status), float(v.range_km),
                                 float(v.drange[1]), float(v.lat), float(v.lon))
        return self.cache[el]

    @property
    def n(self) -> int:
        return len(self.cache)


def _runs(points):
    runs, cur = [], []
    for q in points:
        if q.ok:
            cur.append(q)
        elif cur:
            runs.append(tuple(cur))
            cur = []
    if cur:
        runs.append(tuple(cur))
    return tuple(runs)


def _intervals(runs):
    out = []
    for run in runs:
        lo = min(run, key=lambda q: q.range_km)
        hi = max(run, key=lambda q: q.range_km)
        out.append((lo.range_km, hi.range_km, lo.el, hi.el))
    return tuple(out)


def reach_along_azimuth(params, cfg=SolverConfig(), azimuth_deg=None, *, step_deg=1.0,
                        refine=24, flights=None) -> Reach:
    """The coasting landings along an azimuth: every elevation from ``EL_MIN_DEG`` to
    ``EL_MAX_DEG`` flown at ``step_deg`` spacing, then, between neighbours, the edge of a run of
    coasting landings (next to impacts under thrust or flights that do not come down) and every
    extremum of the range (a sign change of d range / d elevation) located by ``refine``
    bisections, so each run's shortest and longest landing are known to about
    ``step_deg / 2**refine``.

    Returns:
      :class:`Reach`.
    """
    p = as_params(params)
    az = wrap_360_deg(float(p.azimuth_deg if azimuth_deg is None else azimuth_deg))
    fl = flights if flights is not None else _Flights(p, cfg, az)
    n0 = fl.n
    k_hi = int(math.floor(EL_MAX_DEG / step_deg))
    grid = sorted({EL_MIN_DEG, EL_MAX_DEG} | {k * step_deg for k in range(1, k_hi + 1)
                                               if EL_MIN_DEG < k * step_deg < EL_MAX_DEG})
    pts = [fl(e) for e in grid]
    for a, b in zip(pts[:-1], pts[1:]):
        if a.ok != b.ok:  # the edge of a run of coasting landings
            good, bad = (a.el, b.el) if a.ok else (b.el, a.el)
            for _ in range(refine):
                m = 0.5 * (good + bad)
                if fl(m).ok:
                    good = m
                else:
                    bad = m
        elif a.ok and b.ok and math.isfinite(a.g) and math.isfinite(b.g) and a.g * b.g < 0:
            lo, hi = a.el, b.el  # an extremum of the range: g changes sign
            for _ in range(refine):
                m = 0.5 * (lo + hi)
                q = fl(m)
                if not q.ok:
                    break
                if (q.g > 0) == (a.g > 0):
                    lo = m
                else:
                    hi = m
    points = tuple(sorted(fl.cache.values(), key=lambda q: q.el))
    runs = _runs(points)
    ivs = _intervals(runs)
    el_max = max(ivs, key=lambda iv: iv[1])[3] if ivs else None
    return Reach(az, points, runs, ivs, el_max, fl.n - n0)


def _branch_name(el, el_max, g):
    """"lofted" above the maximum-range elevation, "depressed" below; from the sign of
    d range / d elevation when that elevation is not known."""
    if el_max is not None and math.isfinite(el):
        return "lofted" if el > el_max else "depressed"
    return _branch_of(g)


def _restrict(reach: Reach, bounds) -> tuple:
    """The runs of ``reach`` cut to the elevations in ``bounds`` (inclusive)."""
    lo, hi = bounds
    return _runs(tuple(q if lo <= q.el <= hi else q._replace(ok=False) for q in reach.points))


def _brackets(runs, target_km, tol_km):
    """Pairs of neighbouring coasting landings whose ranges straddle ``target_km`` (or a single
    landing within ``tol_km`` of it, as (q, q)), in elevation order."""
    out = []
    for run in runs:
        for a, b in zip(run, run[1:] + (None,)):
            fa = a.range_km - target_km
            if abs(fa) <= tol_km:
                out.append((a, a))
            elif b is not None and fa * (b.range_km - target_km) < 0:
                out.append((a, b))
    return out


def _reach_at(reach, bounds, dist_km, az_deg, branch, tol_m):
    """What a search along one azimuth says of a target ``dist_km`` away: (the coasting landing
    ranges within ``bounds``, the brackets of that distance in them, the reason it is unreachable
    or None when a bracket exists)."""
    runs = _restrict(reach, bounds)
    ranges = tuple((a, b) for a, b, _, _ in _intervals(runs))
    brackets = _brackets(runs, dist_km, tol_m / 1e3)
    reason = None
    if not brackets:
        where = f"on the {branch} branch " if branch else ""
        reason = _unreachable_reason(runs, dist_km, az_deg, where)
        if branch is not None and _brackets(reach.runs, dist_km, tol_m / 1e3):
            reason += " (the other branch reaches it)"
    return ranges, brackets, reason


def _unreachable_reason(runs, target_km, az, where):
    """Why no coasting landing lies ``target_km`` from the site along azimuth ``az``."""
    if not runs:
        return f"no elevation {where}along azimuth {az:.4f} deg gives a coasting landing"
    ivs = _intervals(runs)
    lo = min(ivs, key=lambda iv: iv[0])
    hi = max(ivs, key=lambda iv: iv[1])
    if target_km > hi[1]:
        return (f"beyond the maximum range {where}along azimuth {az:.4f} deg: the longest "
                f"coasting landing lies {hi[1]:.3f} km from the site (elevation {hi[3]:.4f} deg)")
    if target_km < lo[0]:
        return (f"only powered impacts come down this close {where}along azimuth {az:.4f} deg: "
                f"the shortest coasting landing lies {lo[0]:.3f} km from the site (elevation "
                f"{lo[2]:.4f} deg)")
    spans = ", ".join(f"{a:.3f}-{b:.3f} km" for a, b, _, _ in sorted(ivs))
    return (f"no coasting landing at {target_km:.3f} km {where}along azimuth {az:.4f} deg "
            f"(coasting landings lie {spans} from the site)")


def _solve_bracket(fl, a: _Pt, b: _Pt, target_km, tol_m, max_evals, consider):
    """Safeguarded Newton on range(el) = target_km between the landings ``a`` and ``b`` (ranges
    on either side of the target). Returns the trials [(el, miss_m or nan, point)]."""
    trials = []
    if a is b:
        return trials
    lo, hi = (a, b) if a.el < b.el else (b, a)
    cur = min((a, b), key=lambda q: abs(q.range_km - target_km))
    for _ in range(int(max_evals)):
        newton = cur.ok and math.isfinite(cur.g) and cur.g != 0.0
        e = cur.el - (cur.range_km - target_km) / cur.g if newton else math.nan
        if not (newton and lo.el < e < hi.el):
            e = 0.5 * (lo.el + hi.el)
        q = fl(e)
        consider(q)
        miss = abs(q.range_km - target_km) * 1e3 if q.ok else math.nan
        trials.append((e, miss, q))
        if q.ok and miss < tol_m:
            break
        if not q.ok:  # no coasting landing inside the run's sampling: shrink toward the closer end
            if abs(lo.range_km - target_km) < abs(hi.range_km - target_km):
                hi = hi._replace(el=e)
            else:
                lo = lo._replace(el=e)
            continue
        if (q.range_km - target_km) * (lo.range_km - target_km) > 0:
            lo = q
        else:
            hi = q
        cur = q
    return trials


def _check_flight(p, az, el, cfg):
    """(status name, landing error estimate [m]) of the flight at (az, el), judged by the
    integrator's error estimate (``flight.fly_with_estimate``)."""
    if not (math.isfinite(az) and math.isfinite(el)):
        return None, math.nan
    s, est = jax.device_get(fly_with_estimate_jit(
        as_params(p._replace(azimuth_deg=az, elevation_deg=el)), cfg))
    return STATUS_NAMES[int(s.status)], float(est.landing_m)


def _verdict(p, cfg, az, el, hit, reason, unreachable):
    """(status, flight_status, estimate, reason) of a final answer: "converged" needs the miss
    below the tolerance (``hit``) and the flight, with its error estimate, to land; else
    "unreachable" (no coasting landing on the target exists) or "not_converged"."""
    flight_status, est = _check_flight(p, az, el, cfg)
    if hit and flight_status == "landed":
        return "converged", flight_status, est, None
    if hit:
        return ("not_converged", flight_status, est,
                f"the flight at the solution is {flight_status} under the integrator's error "
                f"estimate (landing {est:.3g} m): finer [solver] settings are needed")
    return ("unreachable" if unreachable else "not_converged"), flight_status, est, reason


# ---------------------------------------------------------------------------------------------
# Single target
# ---------------------------------------------------------------------------------------------


def _lm(p, x0, tgt, cfg, tol_m, max_iter, delta0_deg, eb):
    """The trust-region iteration from x0: (final state, trials, history, evaluations)."""
    ev = _evaluate_jit(p, x0, tgt, cfg)
    state = _init_jit(x0, ev, tol_m, delta0_deg)
    history, trials, n_eval = [float(state.miss) if bool(ev.ok) else math.nan], [], 1
    for _ in range(int(max_iter)):
        if bool(state.done) or bool(state.stuck):
            break
        x_new, dx = _propose_jit(state, eb)
        ev_new = _evaluate_jit(p, x_new, tgt, cfg)
        n_eval += 1
        state, trial_miss, accepted = _update_jit(state, x_new, dx, ev_new, tol_m)
        xn = np.asarray(x_new)
        tm = float(trial_miss) if bool(ev_new.ok) else math.nan
        trials.append((float(xn[0]), float(xn[1]), tm, bool(accepted)))
        history.append(float(state.miss) if bool(state.ev.ok) else math.nan)
    return jax.device_get(state), trials, history, n_eval


def _site_to(p, lat_deg, lon_deg):
    """(great-circle distance [km], bearing [deg]) from the launch site to a point."""
    e, n = to_east_north_km(float(lat_deg), float(lon_deg), float(p.latitude_deg),
                            float(p.longitude_deg))
    return float(math.hypot(e, n)), math.degrees(math.atan2(e, n))


def solve_target(params, cfg=SolverConfig(), target_lat_deg=0.0, target_lon_deg=0.0, *,
                 tol_m=1.0, max_iter=10, branch=None, delta0_deg=DELTA0_DEG):
    """Azimuth and elevation of a flight that coasts down onto (target_lat_deg, target_lon_deg).

    The trust-region iteration runs from the params' angles. If it does not converge, the
    azimuth pointing at the target (corrected by the deflection of the closest landing) is
    examined with :func:`reach_along_azimuth`: when no coasting landing lies at the target's
    distance on either branch (or on ``branch``), the target is ``"unreachable"`` (the reason
    says why); otherwise the iteration goes on, with the trials left of ``max_iter``: a
    safeguarded Newton search for the elevation of that distance along that azimuth, then the
    trust-region iteration from there; ``"not_converged"`` means it ran out of trials.

    Args:
      params: ``FlightParams``: the vehicle, site and the starting azimuth/elevation.
      cfg: ``SolverConfig`` (static; the miss is measured with this flight).
      target_lat_deg, target_lon_deg: the target [deg].
      tol_m: converged when the great-circle miss is below this [m].
      max_iter: most trial flights in all (``iterations``; the flights of the reach survey
        along the azimuth, which decides reachability, are not trials).
      branch: None (the branch the iteration reaches from the start), ``"lofted"`` or
        ``"depressed"`` (elevation kept on that side of the maximum-range elevation along the
        starting azimuth, starting from the mirror image of the start elevation if needed).
    Returns:
      ``TargetResult``; ``flight_status`` is the status of the flight at the returned angles
      under the integrator's error estimate, "landed" whenever ``status`` is "converged".
    """
    _check_branch(branch)
    p = as_params(params)
    target = (float(target_lat_deg), float(target_lon_deg))
    az0, el0 = _start_angles(p)
    el_max = None
    n_eval = 0
    bounds = (EL_MIN_DEG, EL_MAX_DEG)
    if branch is not None:
        el_max, _, n = max_range_elevation(p, cfg, az0)
        n_eval += n
        bounds = _branch_bounds(branch, el_max)
        el0 = _branch_start(el0, branch, el_max, bounds)
    el0 = min(max(el0, bounds[0]), bounds[1])
    tgt = jnp.asarray(target, jnp.float64)
    eb = jnp.asarray(bounds, jnp.float64)
    s, trials, history, n = _lm(p, jnp.array([az0, el0], dtype=jnp.float64), tgt, cfg, tol_m,
                                max_iter, delta0_deg, eb)
    n_eval += n
    reason, ranges, unreachable = None, (), False
    if not bool(s.done):
        dist_km, bearing = _site_to(p, *target)
        az_t = bearing
        if dist_km < 1e-3:  # the target is the launch site: any azimuth, the closest one's
            az_t = float(s.x[0])
        elif bool(s.ev.ok):  # the landing's deflection from its launch azimuth, at the closest
            _, b_land = _site_to(p, float(s.ev.lat), float(s.ev.lon))
            az_t = float(s.x[0]) + wrap_180_deg(bearing - b_land)
        az_t = wrap_360_deg(az_t)
        reach = reach_along_azimuth(p, cfg, az_t)
        n_eval += reach.evaluations
        ranges, brackets, reason = _reach_at(reach, bounds, dist_km, az_t, branch, tol_m)
        unreachable = not brackets
        left = int(max_iter) - len(trials)
        if brackets and left > 0:
            # the elevation of the target's distance along that azimuth, then the 2-D iteration,
            # with the trials left
            fl = _Flights(p, cfg, az_t)
            fl.cache.update({q.el: q for q in reach.points})
            near = []
            a, b = brackets[0]
            got = _solve_bracket(fl, a, b, dist_km, 1e3 * max(tol_m, 1.0), left, near.append)
            best = min(near + [a, b], key=lambda q: abs(q.range_km - dist_km) if q.ok else 1e300)
            n_eval += len(near)
            for e, miss, q in got:  # trials of the search along the azimuth (range misses)
                trials.append((az_t, e, miss, q is best))
                history.append(history[-1])
            left -= len(got)
            if left > 0:
                x1 = jnp.array([az_t, min(max(best.el, bounds[0]), bounds[1])],
                               dtype=jnp.float64)
                s2, trials2, history2, n = _lm(p, x1, tgt, cfg, tol_m, left, delta0_deg, eb)
                n_eval += n
                trials += trials2
                history += history2[1:]
                if bool(s2.done) or not bool(s.ev.ok) or (bool(s2.ev.ok) and s2.miss < s.miss):
                    s = s2
        if brackets and not bool(s.done):
            reason = (f"the iteration limit came first (--max-iter {int(max_iter)}): the "
                      "target lies within reach, start closer or allow more iterations")
    ok = bool(s.ev.ok)
    az, el = float(s.x[0]), float(s.x[1])
    status, flight_status, est, reason = _verdict(p, cfg, az, el, bool(s.done), reason,
                                                  unreachable)
    return TargetResult(
        status=status,
        azimuth_deg=az,
        elevation_deg=el,
        landing_lat_deg=float(s.ev.lat) if ok else math.nan,
        landing_lon_deg=float(s.ev.lon) if ok else math.nan,
        miss_m=float(s.miss) if ok else math.nan,
        iterations=len(trials),
        history=tuple(history),
        branch=_branch_name(el, el_max, float(s.ev.drange[1])) if ok else None,
        range_km=float(s.ev.range_km) if ok else math.nan,
        max_range_elevation_deg=el_max,
        trials=tuple(trials),
        evaluations=n_eval,
        flight_status=flight_status,
        reason=reason,
        start_azimuth_deg=az0,
        start_elevation_deg=el0,
        landing_error_estimate_m=est,
        coasting_ranges_km=ranges,
    )


# ---------------------------------------------------------------------------------------------
# Range along the scenario's azimuth (elevation alone)
# ---------------------------------------------------------------------------------------------


def solve_range(params, cfg=SolverConfig(), range_km=1000.0, *, tol_m=1.0, max_iter=10,
                branch=None):
    """Elevation of a flight that coasts down at a great-circle range along the params' azimuth.

    First a safeguarded 1-D Newton from the start elevation, with the exact d range / d
    elevation, inside a bracket on its branch (depressed: range increasing, lofted: decreasing);
    a Newton step that leaves the bracket, a wrong-signed slope or a trial that does not coast
    down gives a bisection instead. With ``branch=None`` the branch is the one the start lies
    on; a ``branch=`` on the other side starts from the mirror image about the maximum-range
    elevation. If that does not converge, :func:`reach_along_azimuth` finds where coasting
    landings lie: none at that range (on ``branch``, or on either branch) is ``"unreachable"``
    with the reason (beyond the maximum range, closer than any coasting landing); else the root
    is solved between the landings that straddle it (the start's branch first), and running
    out of trials is ``"not_converged"``.

    Returns:
      ``TargetResult`` (``miss_m`` = |range - range_km| [m]; the closest landing found when not
      converged).
    """
    _check_branch(branch)
    p = as_params(params)
    az, el = _start_angles(p)
    target_km = float(range_km)
    fl = _Flights(p, cfg, az)
    n_search = 0
    el_max = None
    if branch is not None:
        el_max, _, n_search = max_range_elevation(p, cfg, az)
        lo, hi = _branch_bounds(branch, el_max)
        el = _branch_start(el, branch, el_max, (lo, hi))
        sgn = 1.0 if branch == "depressed" else -1.0
    else:
        lo, hi = EL_MIN_DEG, EL_MAX_DEG
    bounds = (lo, hi)
    el_start = el
    cur = fl(el)
    if branch is None:
        sgn = 1.0 if (not cur.ok or cur.g > 0) else -1.0
    best = None

    def consider(q):
        nonlocal best
        if q.ok and bounds[0] <= q.el <= bounds[1]:
            miss = abs(q.range_km - target_km) * 1e3
            if best is None or miss < best[0]:
                best = (miss, q)

    consider(cur)
    history = [best[0] if best else math.nan]
    trials = []

    def record(e, q):
        trials.append((az, e, abs(q.range_km - target_km) * 1e3 if q.ok else math.nan,
                       bool(best is not None and best[1].el == e)))
        history.append(best[0] if best else math.nan)

    for _ in range(int(max_iter)):
        if best is not None and best[0] < tol_m:
            break
        e = cur.el
        # Update the bracket with the current point.
        if not cur.ok:
            if cur.status == IMPACT_POWERED:
                # down under thrust: too low on the depressed side, too high on the lofted one
                if sgn > 0:
                    lo = max(lo, e)
                else:
                    hi = min(hi, e)
            elif sgn > 0:
                # no landing (an orbit, a non-finite state): the orbit window lies beyond the
                # maximum range; the root of this branch is on the side of smaller range
                hi = min(hi, e)
            else:
                lo = max(lo, e)
        else:
            f = cur.range_km - target_km
            if cur.g * sgn <= 0:
                # The slope has the other branch's sign: on the depressed side, past the
                # maximum; on the lofted side, either below the maximum or past the range
                # minimum near the vertical (the landing swings behind the site), told
                # apart by the maximum-range elevation (or the start, which lies between).
                pivot = el_max if el_max is not None else el_start
                if sgn > 0 or e > pivot:
                    hi = min(hi, e)
                else:
                    lo = max(lo, e)
            elif f * sgn > 0:
                hi = min(hi, e)
            else:
                lo = max(lo, e)
        newton = cur.ok and cur.g * sgn > 0
        e_new = e - (cur.range_km - target_km) / cur.g if newton else math.nan
        if not (newton and lo < e_new < hi):
            e_new = 0.5 * (lo + hi)
        cur = fl(e_new)
        consider(cur)
        record(e_new, cur)

    reason, ranges, unreachable = None, (), False
    if not (best is not None and best[0] < tol_m):
        reach = reach_along_azimuth(p, cfg, az, flights=fl)
        for q in reach.points:
            consider(q)
        if el_max is None:
            el_max = reach.max_range_elevation_deg
        ranges, brackets, reason = _reach_at(reach, bounds, target_km, az, branch, tol_m)
        unreachable = not brackets
        if brackets:
            start_side = _branch_name(el_start, el_max, math.nan) if el_max is not None else None
            brackets.sort(key=lambda ab: _branch_name(ab[0].el, el_max, ab[0].g) != start_side)
            budget = int(max_iter) - len(trials)  # the trials left
            for a, b in brackets:
                if budget <= 0 or (best is not None and best[0] < tol_m):
                    break
                got = _solve_bracket(fl, a, b, target_km, tol_m, budget, consider)
                budget -= len(got)
                for e, _, q in got:
                    record(e, q)
            if not (best is not None and best[0] < tol_m):
                reason = (f"the iteration limit came first (--max-iter {int(max_iter)}): a "
                          "coasting landing at that range exists along this azimuth")
    n_eval = fl.n + n_search
    if best is None:
        status, flight_status, est, reason = _verdict(p, cfg, az, el_start, False, reason,
                                                      unreachable)
        return TargetResult(status, az, el_start, math.nan, math.nan, math.nan, len(trials),
                            tuple(history), None, math.nan, el_max, tuple(trials), n_eval,
                            flight_status, reason, az, el_start, est, ranges)
    miss, q = best
    status, flight_status, est, reason = _verdict(p, cfg, az, q.el, miss < tol_m, reason,
                                                  unreachable)
    return TargetResult(
        status=status, azimuth_deg=az, elevation_deg=q.el, landing_lat_deg=q.lat,
        landing_lon_deg=q.lon, miss_m=miss, iterations=len(trials), history=tuple(history),
        branch=_branch_name(q.el, el_max, q.g), range_km=q.range_km,
        max_range_elevation_deg=el_max, trials=tuple(trials), evaluations=n_eval,
        flight_status=flight_status, reason=reason,
        start_azimuth_deg=az, start_elevation_deg=el_start, landing_error_estimate_m=est,
        coasting_ranges_km=ranges)


# ---------------------------------------------------------------------------------------------
# Many targets at once
# ---------------------------------------------------------------------------------------------


class BatchTargetResult(NamedTuple):
    """Outcome of ``solve_targets``: NumPy arrays of shape (n,) unless noted."""

    status: np.ndarray  # str: "converged" (a coasting landing on the target) | "not_converged"
    azimuth_deg: np.ndarray
    elevation_deg: np.ndarray
    landing_lat_deg: np.ndarray
    landing_lon_deg: np.ndarray
    miss_m: np.ndarray
    iterations: np.ndarray  # int: iterations taken until converged (or all of them)
    history: np.ndarray  # (n, max_iter + 1) miss after each iteration [m]
    branch: np.ndarray  # str: "lofted" | "depressed" | ""


def _solve_block(base, cols, cfg):
    """``_solve_batch`` as a ``dispatch`` batch function: base = (params, elevation bounds, tol_m,
    max_iter, delta0), cols = (start angles (n, 2), targets (n, 2))."""
    p, el_bounds, tol_m, max_iter, delta0 = base
    x0, targets = cols
    return _solve_batch(p, x0, targets, el_bounds, tol_m, max_iter, delta0, cfg)


def _solve_batch(p, x0, targets, el_bounds, tol_m, max_iter, delta0, cfg):
    """The loop of ``solve_target`` over a batch, with one (vmapped) flight evaluation per pass.

    Pass 0 evaluates the start; pass k >= 1 evaluates the k-th trial and accepts or rejects it.
    The loop ends after ``max_iter`` trials or once every target has converged (or stalled).
    """
    n = x0.shape[0]
    evaluate = _evaluate_many
    init = jax.vmap(_init, in_axes=(0, 0, None, None))
    update = jax.vmap(_update, in_axes=(0, 0, 0, 0, None))
    propose = jax.vmap(_propose, in_axes=(0, None))

    # A placeholder state of the right structure (replaced at pass 0).
    z = jnp.zeros((n,), x0.dtype)
    ev_blank = _Eval(ok=jnp.zeros((n,), bool), r=jnp.zeros((n, 2), x0.dtype),
                     jac=jnp.zeros((n, 2, 2), x0.dtype), range_km=z,
                     drange=jnp.zeros((n, 2), x0.dtype), lat=z, lon=z,
                     status=jnp.zeros((n,), jnp.int32), impact=jnp.zeros((n,), bool))
    state0 = init(x0, ev_blank, tol_m, delta0)
    hist0 = jnp.full((n, _HIST_LEN), jnp.nan, x0.dtype)

    def cond(carry):
        i, st, _, _, _ = carry
        return (i == 0) | ((i <= max_iter) & jnp.any(~(st.done | st.stuck)))

    def body(carry):
        i, st, hist, x_try, dx = carry
        ev = evaluate(p, x_try, targets, cfg)
        first = init(x_try, ev, tol_m, delta0)
        later, _, _ = update(st, x_try, dx, ev, tol_m)
        st = jax.tree.map(lambda a, b: jnp.where(i == 0, a, b), first, later)
        hist = hist.at[:, i].set(st.miss)
        x_try, dx = propose(st, el_bounds)
        return i + 1, st, hist, x_try, dx

    carry = (jnp.asarray(0), state0, hist0, x0, jnp.zeros_like(x0))
    _, state, hist, _, _ = jax.lax.while_loop(cond, body, carry)
    return state, hist


_HIST_LEN = 65  # history columns held by the batched loop (max_iter <= 64)


def solve_targets(params, cfg=SolverConfig(), lats=(), lons=(), *, tol_m=1.0, max_iter=10,
                  branch=None, delta0_deg=DELTA0_DEG, devices=None):
    """Solve many targets at once: the iteration of ``solve_target``, vmapped, jitted.

    All targets start from the params' angles (or, with ``branch=``, from the same start as
    ``solve_target``, with the elevation kept on that side of the maximum-range elevation along
    the params' azimuth) and iterate together, in blocks of ``dispatch.block_size`` targets
    sharded over ``devices`` (default ``jax.devices()``), for at most
    ``max_iter`` iterations (a block's loop stops early once all its targets have converged); each
    target stops moving once converged.

    Args:
      lats, lons: (n,) target latitudes and longitudes [deg].
    Returns:
      ``BatchTargetResult``.
    """
    _check_branch(branch)
    if not 0 <= int(max_iter) < _HIST_LEN:
        raise ValueError(f"max_iter must be in [0, {_HIST_LEN - 1}], got {max_iter}")
    p = as_params(params)
    lats = np.atleast_1d(np.asarray(lats, float))
    lons = np.atleast_1d(np.asarray(lons, float))
    if lats.shape != lons.shape or lats.ndim != 1:
        raise ValueError("lats and lons must be 1-D arrays of the same length")
    az0, el0 = _start_angles(p)
    bounds = (EL_MIN_DEG, EL_MAX_DEG)
    if branch is not None:
        el_max, _, _ = max_range_elevation(p, cfg, az0)
        bounds = _branch_bounds(branch, el_max)
        el0 = _branch_start(el0, branch, el_max, bounds)
    el0 = min(max(el0, bounds[0]), bounds[1])
    n = lats.shape[0]
    if n == 0:
        e = np.zeros(0)
        return BatchTargetResult(np.zeros(0, "<U13"), e, e, e, e, e, np.zeros(0, int),
                                 np.zeros((0, int(max_iter) + 1)), np.zeros(0, "<U9"))
    # dispatch.BlockedBatch: blocks sharded over the devices, the last one padded by repeating
    # its last target, dispatched asynchronously; each block's loop stops when its own targets
    # have converged, and the tangent arrays of one pass stay in cache.
    devices = list(devices or jax.devices())
    fn, _ = shared_batch(("targets", cfg), lambda: partial(_solve_block, cfg=cfg),
                         block_size(n, len(devices)), devices)
    base = (FlightParams(*(np.float64(v) for v in p)), np.asarray(bounds, np.float64),
            np.float64(tol_m), np.int32(max_iter), np.float64(delta0_deg))
    cols = (np.tile(np.array([az0, el0], np.float64), (n, 1)), np.stack([lats, lons], axis=1))
    s, hist = fn(base, cols)
    hist = hist[:, : int(max_iter) + 1]
    ok = np.asarray(s.ev.ok)
    done = np.asarray(s.done)
    drange = np.asarray(s.ev.drange[:, 1])
    branch_out = np.where(~ok, "", np.where(drange > 0, "depressed", "lofted"))
    return BatchTargetResult(
        status=np.where(done, "converged", "not_converged"),
        azimuth_deg=np.asarray(s.x[:, 0]),
        elevation_deg=np.asarray(s.x[:, 1]),
        landing_lat_deg=np.where(ok, np.asarray(s.ev.lat), np.nan),
        landing_lon_deg=np.where(ok, np.asarray(s.ev.lon), np.nan),
        miss_m=np.where(ok, np.asarray(s.miss), np.nan),
        iterations=np.asarray(s.n_iter),
        history=hist,
        branch=branch_out,
    )


# ---------------------------------------------------------------------------------------------
# A scenario aimed at a target
# ---------------------------------------------------------------------------------------------


class AimResult(NamedTuple):
    """The launch angles of a scenario for one target (``solve_target`` or ``solve_range``)."""

    scenario: object  # rocketjax.scenario.Scenario
    solution: TargetResult
    target: dict  # {"target_lat_deg", "target_lon_deg"} or {"target_range_km"}
    elapsed_s: float

    def to_dict(self) -> dict:
        """The JSON document of ``rocketjax target``."""
        res = self.solution
        doc = {
            "status": res.status,
            "flight_status": res.flight_status,
            "reason": res.reason,
            "azimuth_deg": res.azimuth_deg,
            "elevation_deg": res.elevation_deg,
            "landing_lat_deg": res.landing_lat_deg,
            "landing_lon_deg": res.landing_lon_deg,
            "miss_m": res.miss_m,
            "iterations": res.iterations,
            "branch": res.branch,
            "history": list(res.history),
            "range_km": res.range_km,
            "max_range_elevation_deg": res.max_range_elevation_deg,
            "evaluations": res.evaluations,
            "landing_error_estimate_m": res.landing_error_estimate_m,
            "start_azimuth_deg": res.start_azimuth_deg,
            "start_elevation_deg": res.start_elevation_deg,
            "coasting_ranges_km": [list(r) for r in res.coasting_ranges_km],
            "trials": [{"azimuth_deg": a, "elevation_deg": e, "miss_m": m, "accepted": acc}
                       for a, e, m, acc in res.trials],
        }
        doc.update(self.target)
        doc["elapsed_s"] = self.elapsed_s
        return doc


def aim(scenario, *, lat_deg=None, lon_deg=None, range_km=None, branch=None, tol_m=1.0,
        max_iter=10) -> AimResult:
    """Launch azimuth and elevation of ``scenario`` that land on a target, from its own angles.

    Give the target as ``lat_deg`` and ``lon_deg`` (:func:`solve_target`; the longitude is
    wrapped into [-180, 180)) or as a great-circle ``range_km`` along the scenario's azimuth
    (:func:`solve_range`, elevation alone).

    Returns:
      :class:`AimResult`.
    """
    latlon = lat_deg is not None or lon_deg is not None
    if latlon == (range_km is not None) or (latlon and (lat_deg is None or lon_deg is None)):
        raise ValueError("aim: give lat_deg and lon_deg, or range_km")
    if range_km is not None and not 0.0 < float(range_km) <= MAX_RANGE_KM:
        raise ValueError(f"aim: range_km must be in (0, {MAX_RANGE_KM:.3f}] (half the "
                         f"circumference), got {range_km:g}")
    p = scenario.params()
    t0 = time.perf_counter()
    if range_km is None:
        lon_w = wrap_180_deg(lon_deg)
        res = solve_target(p, scenario.solver, lat_deg, lon_w, tol_m=tol_m, max_iter=max_iter,
                           branch=branch)
        target = {"target_lat_deg": lat_deg, "target_lon_deg": lon_w}
    else:
        res = solve_range(p, scenario.solver, range_km, tol_m=tol_m, max_iter=max_iter,
                          branch=branch)
        target = {"target_range_km": range_km}
    return AimResult(scenario, res, target, time.perf_counter() - t0)


__all__ = ["TargetResult", "BatchTargetResult", "AimResult", "Reach", "MAX_RANGE_KM",
           "solve_target", "solve_range", "solve_targets", "max_range_elevation",
           "reach_along_azimuth", "residual_en_m", "aim"]
