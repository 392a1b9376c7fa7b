"""Aiming under uncertainty: launch angles whose Monte Carlo MEAN landing point is on a target, and
the wind correction of the launcher.

:func:`robust_aim` draws the scenario's ``[dispersion]`` once (N samples of seed S, exactly the
draws of ``footprint`` with that N and S: common random numbers across the iterations) and takes
the aimed azimuth and elevation as normal perturbations about the aim (sample i flies
``aim + (drawn_i - nominal)``). The function iterated is the mean landing point of the samples that
land (status ``landed``), as ``footprint`` reports it (the normalised mean of the unit vectors), in
east/north metres about the target; its exact Jacobian with respect to the aim comes from forward
mode through the vmapped batch (two tangent directions with the primal, one compiled function).
Levenberg-Marquardt (Gauss-Newton steps with a trust region on the angles) from the nominal aim
(``targeting.solve_target``). Samples that do not land are left out of the mean and counted
(``n_landed``); the set of landing samples may change between iterations: the mean then jumps,
and the trust region rejects a step that does not reduce the miss (the solver reports how often
the set changed). The dispersion of the aimed angles must be normal (uniform bounds would not move
with the aim).

:func:`wind_correction`: the change of launch angles that the measured wind requires, as range
crews use it: the nominal aim with the scenario's ``[wind]`` minus the nominal aim without it.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from functools import partial

import jax
import jax.numpy as jnp
import numpy as np

from rocketjax.analysis import dispersion, footprint_stats
from rocketjax.core.common import DEG, is_landed, to_east_north_km
from rocketjax.core.inputs import with_inputs
from rocketjax.core.params import host_params, input_leaf, input_value
from rocketjax.core.status import INACCURATE
from rocketjax.solver.flight import as_params, batch_axes, fly, fly_batch

__all__ = ["RobustAimResult", "robust_aim", "wind_correction", "AIMED_KEYS"]

AIMED_KEYS = ("azimuth_deg", "elevation_deg")


class AimInputError(ValueError):
    """The scenario cannot be aimed robustly (a one-line message naming the key)."""


@dataclass
class RobustAimResult:
    """Outcome of a robust aim. Angles in degrees, distances in metres unless named km."""

    status: str  # "converged" | "not_converged" | "unreachable"
    azimuth_deg: float
    elevation_deg: float
    mean_lat_deg: float  # the samples' mean landing point at the answer
    mean_lon_deg: float
    mean_miss_m: float
    n_samples: int
    n_landed: int
    n_flagged: int  # samples flagged inaccurate at the start, left out of every iteration
    iterations: int
    history: tuple  # mean miss at the start and after each accepted iteration [m]
    set_changes: int  # iterations at which the set of landing samples changed
    ellipses: list  # 1/2/3-sigma ellipses of the landing scatter at the answer
    cov_en_km2: list
    nominal: object  # targeting.TargetResult of the nominal aim (the start)
    elapsed_s: float
    forward_batch_s: float  # one forward batch of the N samples, for scale
    compile_s: float


def _mean_en(lat, lon, w, target):
    """Mean landing point (normalised mean of unit vectors, weights ``w``) in east/north [m]
    about the target, and (mean lat, mean lon)."""
    la, lo = lat * DEG, lon * DEG
    n = jnp.maximum(jnp.sum(w), 1.0)
    x = jnp.sum(w * jnp.cos(la) * jnp.cos(lo)) / n
    y = jnp.sum(w * jnp.cos(la) * jnp.sin(lo)) / n
    z = jnp.sum(w * jnp.sin(la)) / n
    mlat = jnp.arctan2(z, jnp.hypot(x, y)) / DEG
    mlon = jnp.arctan2(y, x) / DEG
    e, nn = to_east_north_km(mlat, mlon, target[0], target[1])
    return 1e3 * jnp.stack([e, nn]), mlat, mlon


@partial(jax.jit, static_argnames=("names", "cfg"))
def _batch_mean(x, base, cols, offsets, valid, target, names, cfg):
    """(residual (2,), its Jacobian (2, 2) wrt (az, el), landed mask, mean lat, lon, per-sample
    lat, lon) of the samples flown at the aim ``x``."""
    model = cfg.model  # resolves the stages' and canopies' input names
    axes = batch_axes(tuple({input_leaf(n, model)[0] for n in names}))

    def per_sample(aim):
        vals = dict(zip(names, cols))
        vals["azimuth_deg"] = aim[0] + offsets[0]
        vals["elevation_deg"] = aim[1] + offsets[1]
        p, _ = with_inputs(base, vals, model)
        s = jax.vmap(partial(fly, cfg=cfg, extrema=False, stage_loop=True, bodies=False),
                     in_axes=(axes,))(p)
        return s

    def resid(aim):
        s = per_sample(aim)
        w = (jax.lax.stop_gradient(is_landed(s.status)) & valid).astype(jnp.float64)
        lat = jnp.where(w > 0, s.landing_lat_deg, 0.0)
        lon = jnp.where(w > 0, s.landing_lon_deg, 0.0)
        r, mlat, mlon = _mean_en(lat, lon, w, target)
        return r, (r, w, mlat, mlon, s.landing_lat_deg, s.landing_lon_deg)

    jac, (r, *aux) = jax.jacfwd(resid, has_aux=True)(x)
    return r, jac, tuple(aux)


def _check_spec(spec):
    for e in spec.entries:
        if e.name in AIMED_KEYS and e.kind != "normal":
            raise AimInputError(f"[dispersion] {e.name}: a robust aim needs normal perturbations "
                                f"of the aimed angles, got {e.kind} bounds")


def robust_aim(scenario, target_lat_deg: float, target_lon_deg: float, n_samples: int = 1000,
               seed: int = 0, *, tol_m: float = 1.0, max_iter: int = 20,
               delta0_deg: float = 0.5) -> RobustAimResult:
    """Launch angles whose Monte Carlo mean landing point is on the target (module docstring).

    Raises:
      AimInputError: uniform bounds on a dispersed aimed angle.
    """
    from rocketjax.analysis.targeting import solve_target

    spec = scenario.dispersion
    _check_spec(spec)
    base = host_params(scenario.params())
    cfg = scenario.solver
    nominal = solve_target(base, cfg, target_lat_deg, target_lon_deg, tol_m=tol_m)
    names_all = spec.names()
    draws = (dispersion.sample_inputs(spec, base, seed, 0, n_samples) if names_all else {})
    valid = (dispersion.valid_mask(draws, base) if draws
             else np.ones(n_samples, bool))
    off = np.stack([np.asarray(draws.get(k, np.full(n_samples, getattr(base, k)))) -
                    getattr(base, k) for k in AIMED_KEYS])
    names = tuple(sorted(set(names_all) - set(AIMED_KEYS)) + list(AIMED_KEYS))
    cols = tuple(np.where(valid, draws[k], input_value(base, k, scenario.solver.model))
                 if k in draws else np.full(n_samples, getattr(base, k)) for k in names[:-2])
    b = as_params(base)
    target = jnp.asarray([target_lat_deg, target_lon_deg], jnp.float64)

    def evaluate(x):
        r, jac, (w, mlat, mlon, lat, lon) = jax.device_get(_batch_mean(
            jnp.asarray(x, jnp.float64), b, tuple(jnp.asarray(c) for c in cols),
            jnp.asarray(off), jnp.asarray(valid), target, names, cfg))
        return np.asarray(r), np.asarray(jac), w > 0, float(mlat), float(mlon), lat, lon

    x = np.array([nominal.azimuth_deg, nominal.elevation_deg])
    # The usable samples are fixed here, at the start: a sample the batch check flags
    # (inaccurate at the nominal aim: fly_batch's half-step estimate) is left out of every
    # iteration, so that no flag can make the objective jump between iterations.
    rows = dict(zip(names[:-2], cols)) | {"azimuth_deg": x[0] + off[0],
                                          "elevation_deg": x[1] + off[1]}
    checked = jax.device_get(fly_batch(b, rows, cfg, extrema=False, bodies=False))
    flagged = valid & (np.asarray(checked.status) == INACCURATE)
    valid = valid & ~flagged
    t0 = time.perf_counter()
    ev = evaluate(x)
    compile_s = time.perf_counter() - t0
    # one forward batch of the same samples, for the cost ratio (its compilation excluded)
    t0 = time.perf_counter()
    jax.block_until_ready(fly_batch(b, rows, cfg, extrema=False, bodies=False, check="off"))
    forward_s = time.perf_counter() - t0

    t_iter = time.perf_counter()
    r, jac, landed, mlat, mlon, lat, lon = ev
    miss = float(np.hypot(*r))
    history, changes, it, delta = [miss], 0, 0, float(delta0_deg)
    while miss > tol_m and it < max_iter:
        it += 1
        g = jac.T @ jac
        step = None
        for _ in range(8):  # Levenberg-Marquardt: shrink the trust region until a step helps
            mu = np.trace(g) * 1e-9 + 1e-30
            try:
                dx = -np.linalg.solve(g + mu * np.eye(2), jac.T @ r)
            except np.linalg.LinAlgError:
                dx = -jac.T @ r
            n = float(np.hypot(*dx))
            if n > delta:
                dx *= delta / n
            x_new = x + dx
            ev_new = evaluate(x_new)
            miss_new = float(np.hypot(*ev_new[0]))
            if np.isfinite(miss_new) and miss_new < miss:
                step = (x_new, ev_new, miss_new, n)
                break
            delta *= 0.25
        if step is None:
            break
        x, ev_new, miss_new, n = step
        if not np.array_equal(ev_new[2], landed):
            changes += 1
        r, jac, landed, mlat, mlon, lat, lon = ev_new
        miss = miss_new
        delta = max(delta, 2.0 * n)
        history.append(miss)
    elapsed = time.perf_counter() - t_iter
    if landed.sum() == 0:
        status = "unreachable"
    else:
        status = "converged" if miss <= tol_m else "not_converged"
    ok = landed
    cov = np.full((2, 2), np.nan)
    ells = []
    if ok.sum() >= 3:
        e, nn = to_east_north_km(lat[ok], lon[ok], mlat, mlon)
        cov = np.cov(np.stack([np.asarray(e), np.asarray(nn)]))
        ells = footprint_stats.ellipses(cov)
    return RobustAimResult(
        status=status, azimuth_deg=float(x[0]) % 360.0, elevation_deg=float(x[1]),
        mean_lat_deg=mlat, mean_lon_deg=mlon, mean_miss_m=miss, n_samples=int(n_samples),
        n_landed=int(landed.sum()), n_flagged=int(flagged.sum()),
        iterations=it, history=tuple(history), set_changes=changes,
        ellipses=ells, cov_en_km2=cov.tolist(), nominal=nominal, elapsed_s=elapsed,
        forward_batch_s=forward_s, compile_s=compile_s)


def wind_correction(scenario, target_lat_deg: float, target_lon_deg: float, *,
                    tol_m: float = 1.0, max_iter: int = 20) -> dict:
    """The change of launch angles the scenario's ``[wind]`` requires to hit the target: the
    nominal aim with the profile minus the nominal aim in still air (both from the scenario's
    angles). Returns ``{azimuth_deg, elevation_deg, with_wind, still_air}`` (the two
    ``TargetResult``)."""
    from rocketjax.analysis.targeting import solve_target
    from rocketjax.scenario.loader import scenario_from_dict

    if scenario.wind is None:
        raise AimInputError("--wind-correction needs a [wind] section")
    d = scenario.to_dict()
    d.pop("wind")
    disp = d.get("dispersion")
    if disp:  # the wind's dispersion keys (and their correlations) go with the profile
        wind_keys = ("wind_scale", "wind_direction_deg", "wind_member")
        d["dispersion"] = {k: v for k, v in disp.items() if k not in wind_keys}
        if isinstance(disp.get("correlation"), dict):
            d["dispersion"]["correlation"] = {
                pair: rho for pair, rho in disp["correlation"].items()
                if not any(k.strip() in wind_keys for k in pair.split(","))}
    still = scenario_from_dict(d, source=scenario.source)
    a = solve_target(scenario.params(), scenario.solver, target_lat_deg, target_lon_deg,
                     tol_m=tol_m, max_iter=max_iter)
    b = solve_target(still.params(), still.solver, target_lat_deg, target_lon_deg, tol_m=tol_m,
                     max_iter=max_iter)
    daz = (a.azimuth_deg - b.azimuth_deg + 180.0) % 360.0 - 180.0
    return {"azimuth_deg": float(daz), "elevation_deg": float(a.elevation_deg - b.elevation_deg),
            "with_wind": a, "still_air": b}
