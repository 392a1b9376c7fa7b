"""Instantaneous impact points along the powered flight, and their dispersed corridor.

The IIP at a cut time t is where the vehicle comes down if its thrust stops at t. A thrust cut at
t is the same flight with ``fuel_mass_kg = mass_flow_kgps * t`` (the same thrust and mass flow up
to t, then the unburnt propellant stays on board), so the IIPs of every cut time are one vmapped
batch of flights over that fuel mass (:func:`iip_trace`):

* the classical (vacuum) IIP: the coast after the cut flown without drag
  (``ModelConfig.drag_after_burnout = False``) under the Earth model's gravity (point mass on the
  sphere, J2 on WGS84) down to height 0 on the rotating Earth; on the sphere this is the two-body
  fall of ``rocketjax.iip.vacuum_iip``, which the tests check it against;
* with ``drag=True``: the model flown on from t with the thrust off (atmosphere, cd, wind).

:func:`iip_corridor` flies the trace of every Monte Carlo sample of the scenario's
``[dispersion]`` (a cut time past a sample's burnout uses its burnout state) and gives, per cut
time, the mean IIP, its east/north covariance about the mean and its 3-sigma ellipse, and the
corridor they sweep (the union of the convex hulls of successive ellipses, ``shapely``). Cut
times: every ``every_s`` seconds from 0, and burnout.

A staged vehicle's cut is ``flight.fly_cut`` (the flight to the cut, then the stack coasting
down): the nominal's cut times flown as one batch, and in the corridor every sample cut at the
nominal's cut times. Every cut flight is checked as the other batches are (``solver.checks``):
flown again at half the step sizes through the same compiled function, a cut whose error
estimate misses a goal (landing point 3 m, impact time 0.01 s) is ``inaccurate`` and left out.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import partial

import jax
import jax.numpy as jnp
import numpy as np

from rocketjax.analysis import dispersion
from rocketjax.analysis.footprint_stats import ellipse_axes, ellipse_ring, mean_point
from rocketjax.analysis.runner import RunStats, run_batches, sample_names
from rocketjax.core.common import has_impact_point
from rocketjax.core.params import host_params, input_value
from rocketjax.core.status import INACCURATE
from rocketjax.solver.checks import (
    COARSE_STEP_SCALE,
    HALF_STEP_SCALE,
    check_block,
    judge,
    run_check,
    screen,
)
from rocketjax.solver.flight import as_params, fly_batch

__all__ = ["IIPTrace", "cut_times", "stage_cut_times", "stage_burnouts_s", "iip_trace",
           "IIPCorridor", "iip_corridor"]

CORRIDOR_SIGMA = 3.0


def cut_times(burnout_time_s: float, every_s: float = 1.0) -> np.ndarray:
    """Cut times [s]: 0, every_s, 2 every_s, ... before burnout, and burnout."""
    if not every_s > 0.0 or not math.isfinite(every_s):
        raise ValueError(f"the cut interval must be a positive number of seconds, got {every_s}")
    n = int(math.floor(burnout_time_s / every_s * (1.0 - 1e-12))) + 1
    t = np.arange(n) * every_s
    t = t[t < burnout_time_s]
    return np.concatenate([t, [burnout_time_s]])


def stage_burnouts_s(scenario, params=None) -> np.ndarray:
    """Each stage's burnout time [s] of a staged vehicle (bottom first; the last is the
    vehicle's last burnout)."""
    from rocketjax.model import dynamics
    from rocketjax.solver.flight import as_params

    model = scenario.solver.model
    p = as_params(params if params is not None else scenario.params())
    return np.asarray(jax.device_get(jax.jit(
        lambda q: dynamics.stack_physics_from_params(q, model).veh.burnout_s)(p)), float)


def stage_cut_times(burnouts_s, every_s: float = 1.0) -> np.ndarray:
    """A staged vehicle's cut times [s]: 0, every_s, ... before the last burnout, and each
    stage's burnout (sorted)."""
    t = cut_times(float(burnouts_s[-1]), every_s)
    return np.unique(np.concatenate([t, np.asarray(burnouts_s, float)]))


def _cfg(scenario, drag: bool):
    cfg = scenario.solver
    return cfg._replace(model=cfg.model._replace(drag_after_burnout=bool(drag)))


@dataclass
class IIPTrace:
    """The IIP at every cut time of one flight. Arrays of the cut times' length."""

    cut_time_s: np.ndarray
    landing_lat_deg: np.ndarray  # NaN where the status is not a ground impact
    landing_lon_deg: np.ndarray
    range_km: np.ndarray  # from the launch point
    flight_time_s: np.ndarray  # impact time after launch
    status: np.ndarray  # int32, rocketjax.STATUS_NAMES (no_impact: the cut is in orbit)
    drag: bool

    def points(self) -> list[dict]:
        """The JSON ``points``: ``{cut_time_s, landing_lat_deg, landing_lon_deg, range_km,
        flight_time_s, status}`` per cut time (status names)."""
        from rocketjax.solver.flight import status_name

        return [{"cut_time_s": float(self.cut_time_s[i]),
                 "landing_lat_deg": float(self.landing_lat_deg[i]),
                 "landing_lon_deg": float(self.landing_lon_deg[i]),
                 "range_km": float(self.range_km[i]),
                 "flight_time_s": float(self.flight_time_s[i]),
                 "status": status_name(self.status[i])} for i in range(len(self.cut_time_s))]


def iip_trace(scenario, every_s: float = 1.0, drag: bool = False, params=None,
              check: str = "estimate") -> IIPTrace:
    """The IIPs of the scenario's nominal flight (or of ``params``) at every cut time.

    One vmapped batch over the cut times' fuel masses. The status of a cut is the flight's:
    ``landed`` (came down unpowered), ``no_impact`` (in orbit at the horizon), or a failure.
    ``check``: ``"estimate"`` (default; ``"indicator"`` reads the same here) flies every cut
    again at half the step sizes through the same compiled function and gives a cut whose error
    estimate misses an accuracy goal (landing point 3 m, impact time 0.01 s) the status
    ``inaccurate`` (no impact point); ``"off"``: the integrator's own statuses.
    """
    check = run_check(check)
    if scenario.solver.model.vehicle != "seed":  # a cut of the staged vehicle's thrust
        from rocketjax.solver.flight import as_params

        q = as_params(params if params is not None else scenario.params())
        t = stage_cut_times(stage_burnouts_s(scenario, q), every_s)
        st, lat, lon, rng, tf = _nominal_cuts(q, scenario.solver, t, drag, check)
        nan = np.where(has_impact_point(st), 1.0, np.nan)
        return IIPTrace(t, lat * nan, lon * nan, rng * nan, tf * nan, st, drag)
    p = host_params(params if params is not None else scenario.params())
    tb = p.fuel_mass_kg / p.mass_flow_kgps
    t = cut_times(tb, every_s)
    fuel = np.minimum(p.mass_flow_kgps * t, p.fuel_mass_kg)
    fuel[-1] = p.fuel_mass_kg  # burnout exactly
    s = jax.device_get(fly_batch(p, {"fuel_mass_kg": fuel}, _cfg(scenario, drag), extrema=False,
                                 bodies=False, check="off" if check == "off" else "estimate"))
    st = np.asarray(s.status)
    ok = has_impact_point(st)
    nan = np.where(ok, 1.0, np.nan)
    return IIPTrace(t, np.asarray(s.landing_lat_deg) * nan, np.asarray(s.landing_lon_deg) * nan,
                    np.asarray(s.range_km) * nan, np.asarray(s.flight_time_s) * nan, st, drag)


def _nominal_cuts(q, cfg, t, drag, check):
    """(status, lat, lon, range, impact time) (K,) of one staged flight ``q`` cut at the times
    ``t`` (``fly_cuts``); unless ``check`` is ``"off"`` each cut flown again at half the steps in
    the same batch (the step scale a traced input) and judged (``checks.judge``)."""
    from rocketjax.solver.flight import fly_cuts

    if check == "off":
        return tuple(np.asarray(x) for x in jax.device_get(
            fly_cuts(q, cfg, jnp.asarray(t), bool(drag))))
    k = len(t)  # the cut times at 1 and at half the steps, as one batch
    st, lat, lon, rng, tf = (np.asarray(x) for x in jax.device_get(
        fly_cuts(q, cfg, jnp.asarray(np.tile(t, 2)), bool(drag),
                 jnp.asarray(np.repeat([1.0, HALF_STEP_SCALE], k)))))
    _, judged = judge(_cut_outputs(st[:k], lat[:k], lon[:k], tf[:k]),
                      _cut_outputs(st[k:], lat[k:], lon[k:], tf[k:]))
    return judged["payload"], lat[:k], lon[:k], rng[:k], tf[:k]


def _cut_outputs(status, lat, lon, impact_s) -> dict:
    """Cut flights' outputs as ``checks`` reads them (flattened; no apogee: NaN)."""
    status = np.asarray(status).reshape(-1)
    return {"status": status, "landing_lat_deg": np.asarray(lat, float).reshape(-1),
            "landing_lon_deg": np.asarray(lon, float).reshape(-1),
            "flight_time_s": np.asarray(impact_s, float).reshape(-1),
            "apogee_km": np.full(status.shape, np.nan)}


@dataclass
class IIPCorridor:
    """The dispersed IIP corridor: per cut time the Monte Carlo IIP statistics.

    ``mean_lat_deg``/``mean_lon_deg`` (K,), ``cov_en_km2`` (K, 2, 2) east/north about the mean,
    ``n_impact`` (K,) samples with an impact point, ``ellipses`` (K,) dicts of the 3-sigma
    ellipse (semi-major/minor km, orientation deg, and its ``ring`` of (lat, lon)), and
    ``envelope``: the corridor they sweep (the union of the convex hulls of successive ellipses)
    as a list of (lat, lon) rings (outer boundaries).
    """

    cut_time_s: np.ndarray
    n_samples: int
    seed: int
    n_impact: np.ndarray
    mean_lat_deg: np.ndarray
    mean_lon_deg: np.ndarray
    cov_en_km2: np.ndarray
    ellipses: list
    envelope: list
    drag: bool
    n_resumed: int = 0  # flights (sample x cut time) loaded from a resumed run's chunks
    check: dict | None = None  # how the flights were checked: mode, n_inaccurate (flights)


def iip_corridor(scenario, n_samples: int = 1000, seed: int = 0, every_s: float = 1.0,
                 drag: bool = False, chunk: int | None = None, devices=None,
                 store=None, guard=None, check=None) -> IIPCorridor:
    """The IIP corridor of ``n_samples`` Monte Carlo samples (the same draws as ``footprint``
    with that seed) at the nominal's cut times; see the module docstring. The flights are the
    (sample, cut time) pairs, sample-major, in chunks of ``chunk`` (default at most 8,192);
    ``store`` (``runner.ChunkStore``): finished chunks are saved there, and loaded instead of
    flown when present (a resumed run; the results do not depend on it); ``guard``: as
    ``runner.run_batches``'s (a check of the projected time); ``check``: how every flight is
    checked (``runner.run_batches``'s). A staged vehicle's corridor cuts every sample at the
    nominal's cut times (``fly_cut``, vmapped over samples and cuts, in blocks of ``chunk``
    samples, default 256; no chunks are kept), checked as the other batches are through the
    same compiled function (``_staged_cuts``): a cut flight judged ``inaccurate`` is left out
    of the statistics."""
    base = host_params(scenario.params())
    if scenario.solver.model.vehicle != "seed":
        if store is not None:
            raise ValueError("a staged vehicle's IIP corridor keeps no chunks (no --resume)")
        check = run_check(check)
        t = stage_cut_times(stage_burnouts_s(scenario, base), every_s)
        lat, lon, n_inaccurate = _staged_cuts(scenario, base, t, int(n_samples), seed, drag,
                                              chunk, check)
        return _corridor(t, lat, lon, base, int(n_samples), seed, drag, 0,
                         check_block(check, n_inaccurate))
    t = cut_times(base.fuel_mass_kg / base.mass_flow_kgps, every_s)
    k = len(t)
    spec = scenario.dispersion
    names = tuple(sorted(set(sample_names(spec)) | {"fuel_mass_kg"}))

    def values_fn(start, count):
        # rows are (sample, cut) pairs, sample-major: row = sample * K + cut
        rows = np.arange(start, start + count)
        i, j = rows // k, rows % k
        s0, s1 = int(i.min()), int(i.max()) + 1
        draws = (dispersion.sample_inputs(spec, base, seed, s0, s1 - s0) if spec.entries
                 else {})
        vals = {n: np.asarray(draws[n])[i - s0] if n in draws
                else np.full(count, float(getattr(base, n))) for n in names}
        mdot = vals.get("mass_flow_kgps", np.full(count, base.mass_flow_kgps))
        fuel_total = vals["fuel_mass_kg"]
        vals["fuel_mass_kg"] = np.where(j == k - 1, fuel_total,
                                        np.minimum(mdot * t[j], fuel_total))
        return vals

    n = int(n_samples) * k
    stats = RunStats()
    chunks = run_batches(base, names, values_fn, n, chunk or min(n, 8192), _cfg(scenario, drag),
                         devices=devices, store=store, stats=stats, guard=guard,
                         bodies=False,  # the IIPs are the payload's: no spent stage flown
                         check=check)
    lat = np.full(n, np.nan)
    lon = np.full(n, np.nan)
    n_inaccurate = 0
    for ch in chunks:
        n_inaccurate += int(np.sum(ch.outputs["status"] == INACCURATE))
        sl = slice(ch.start, ch.start + ch.count)
        ok = has_impact_point(ch.outputs["status"])
        lat[sl] = np.where(ok, ch.outputs["landing_lat_deg"], np.nan)
        lon[sl] = np.where(ok, ch.outputs["landing_lon_deg"], np.nan)
    lat, lon = lat.reshape(n_samples, k), lon.reshape(n_samples, k)
    return _corridor(t, lat, lon, base, int(n_samples), seed, drag, stats.n_loaded,
                     check_block(stats.check, n_inaccurate))


def _staged_cuts(scenario, base, t, n_samples, seed, drag, chunk=None, check="off"):
    """(lat, lon) (n_samples, K) of a staged vehicle's IIPs: every sample of the scenario's
    dispersion (the draws of ``footprint``) cut at every nominal cut time ``t`` (``fly_cut``,
    vmapped over the samples and the cut times, in blocks of ``chunk`` samples, default 256; a
    checked run in equal blocks of at most that), NaN without an impact point or for an invalid
    draw; and the number of cut flights ``inaccurate``.

    ``check`` (``checks.RUN_CHECKS``) as ``runner.run_batches``'s, each cut flight (the flight
    to the cut and its coast to impact) judged on its landing point and impact time:
    ``"estimate"`` flies every block again at half the step sizes through the same compiled
    function (the step scale is a traced input) and a cut whose half-step estimate misses a goal
    is ``inaccurate``; ``"indicator"`` flies it again at twice the steps and the samples with a
    cut that screen picks (``checks.screen``) once more at half the steps (the same function),
    judged so; ``"off"``: the integrator's own statuses (its energy check), flown as before the
    check (the step scale not an input)."""
    from rocketjax.core.inputs import with_inputs
    from rocketjax.solver.flight import fly_cuts

    cfg = scenario.solver
    spec = scenario.dispersion
    names = spec.names()
    k = len(t)
    lat = np.full((n_samples, k), np.nan)
    lon = np.full((n_samples, k), np.nan)
    ts = jnp.asarray(t)
    if not names:  # no dispersion: every sample is the nominal
        st, la, lo, _, _ = _nominal_cuts(as_params(base), cfg, t, drag, check)
        ok = has_impact_point(st)
        lat[:] = np.where(ok, la, np.nan)
        lon[:] = np.where(ok, lo, np.nan)
        return lat, lon, int(np.sum(st == INACCURATE)) * n_samples
    block = int(chunk) if chunk else 256
    if check != "off":  # equal blocks of at most that (off: the shape it always had, same bits)
        block = -(-n_samples // -(-n_samples // block))

    if check == "off":
        @partial(jax.jit, static_argnames=("drag",))
        def off(cols, ts, drag):
            def one(vals):
                q, _ = with_inputs(as_params(base), dict(zip(names, vals)), cfg.model)
                return fly_cuts(q, cfg, ts, drag)
            return jax.vmap(one)(cols)

        def cuts(cols, scale):
            return off(cols, ts, bool(drag))
    else:
        q0 = as_params(base)

        def cuts(cols, scale):
            return _scaled_block(q0, cols, ts, jnp.asarray(scale, jnp.float64), tuple(names),
                                 cfg, bool(drag))

    def padded(cols):  # one compiled shape: a block padded with its last row
        return tuple(jnp.asarray(np.concatenate([v, np.repeat(v[-1:], block - len(v))]))
                     for v in cols)

    def host(out, c):
        st, la, lo, _, tf = (np.asarray(x)[:c] for x in jax.device_get(out))
        return st, la, lo, tf

    other_scale = HALF_STEP_SCALE if check == "estimate" else COARSE_STEP_SCALE
    n_bad = 0
    for s in range(0, n_samples, block):
        c = min(block, n_samples - s)
        draws = dispersion.sample_inputs(spec, base, seed, s, c)
        valid = dispersion.valid_mask(draws, base)
        cols = [np.where(valid, draws[n], float(input_value(base, n, cfg.model)))
                for n in names]
        dev = padded(cols)
        full = cuts(dev, 1.0)
        other = cuts(dev, other_scale) if check != "off" else None
        st, la, lo, tf = host(full, c)
        if other is not None:
            f = _cut_outputs(st, la, lo, tf)
            o = _cut_outputs(*host(other, c))
            if check == "estimate":
                st = judge(f, o)[1]["payload"].reshape(c, k)
            else:
                again = screen(f, o)[1].reshape(c, k)
                rows = np.flatnonzero(again.any(axis=1))  # samples with a cut to judge
                if rows.size:
                    h = _cut_outputs(*host(cuts(padded([v[rows] for v in cols]),
                                                HALF_STEP_SCALE), rows.size))
                    pick = again[rows].reshape(-1)
                    judged = judge({key: v.reshape(c, k)[rows].reshape(-1)[pick]
                                    for key, v in f.items()},
                                   {key: v[pick] for key, v in h.items()})[1]["payload"]
                    sub = st[rows]
                    sub[again[rows]] = judged
                    st = st.copy()
                    st[rows] = sub
        ok = has_impact_point(st) & valid[:, None]
        lat[s:s + c] = np.where(ok, la, np.nan)
        lon[s:s + c] = np.where(ok, lo, np.nan)
        n_bad += int(np.sum((st == INACCURATE) & valid[:, None]))
    return lat, lon, n_bad


@partial(jax.jit, static_argnames=("names", "cfg", "drag"))
def _scaled_block(q, cols, ts, scale, names, cfg, drag):
    """``fly_cuts`` of every sample of a block (``cols``: the columns of the inputs ``names``
    set on ``q``) at the cut times ``ts``, every step size times ``scale`` (traced: the check's
    flights go through this one compiled function, shared by the runs of one scenario)."""
    from rocketjax.core.inputs import with_inputs
    from rocketjax.solver.flight import fly_cuts

    def one(vals):
        p, _ = with_inputs(q, dict(zip(names, vals)), cfg.model)
        return fly_cuts(p, cfg, ts, drag, jnp.full(ts.shape, scale))
    return jax.vmap(one)(cols)


def _corridor(t, lat, lon, base, n_samples, seed, drag, n_resumed, check) -> IIPCorridor:
    """The corridor's statistics from the IIPs (lat, lon) (n_samples, K) at the cut times t."""
    from shapely.geometry import Polygon
    from shapely.ops import unary_union

    from rocketjax.core.common import to_east_north_km

    k = len(t)
    mlat, mlon = np.full(k, np.nan), np.full(k, np.nan)
    cov = np.full((k, 2, 2), np.nan)
    n_imp = np.zeros(k, int)
    ells, polys = [], []
    for j in range(k):
        ok = np.isfinite(lat[:, j]) & np.isfinite(lon[:, j])
        n_imp[j] = int(ok.sum())
        if n_imp[j] < 3:
            ells.append(None)
            continue
        mlat[j], mlon[j] = mean_point(lat[ok, j], lon[ok, j])
        e, nn = to_east_north_km(lat[ok, j], lon[ok, j], mlat[j], mlon[j])
        cov[j] = np.cov(np.stack([e, nn]))
        a, b, o = ellipse_axes(cov[j])
        rlat, rlon = ellipse_ring(cov[j], CORRIDOR_SIGMA, mlat[j], mlon[j])
        ells.append({"sigma": CORRIDOR_SIGMA, "semi_major_km": CORRIDOR_SIGMA * a,
                     "semi_minor_km": CORRIDOR_SIGMA * b, "orientation_deg": o,
                     "ring": (np.asarray(rlat), np.asarray(rlon))})
        polys.append(Polygon(_unwrapped(np.asarray(rlon), base.longitude_deg, np.asarray(rlat))))
    envelope = []
    if polys:
        # the corridor swept between consecutive cut times: the union of the convex hulls of
        # each pair of successive ellipses
        hulls = [polys[0].buffer(0)] + [unary_union([a, b]).convex_hull
                                        for a, b in zip(polys[:-1], polys[1:])]
        u = unary_union([pg.buffer(0) for pg in hulls])
        for g in getattr(u, "geoms", [u]):
            x, y = g.exterior.coords.xy
            envelope.append((np.asarray(y), (np.asarray(x) + 180.0) % 360.0 - 180.0))
    return IIPCorridor(t, int(n_samples), int(seed), n_imp, mlat, mlon, cov, ells, envelope,
                       drag, n_resumed, check)


def _unwrapped(lon_deg, lon0_deg, lat_deg):
    """(lon, lat) pairs with the longitudes unwrapped about ``lon0_deg`` (continuous across the
    antimeridian, for the union in the plane)."""
    lon = lon0_deg + ((lon_deg - lon0_deg + 180.0) % 360.0 - 180.0)
    return list(zip(lon.tolist(), lat_deg.tolist()))
