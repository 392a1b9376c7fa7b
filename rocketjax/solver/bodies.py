"""What comes down: every body of a staged flight flown to its impact.

The payload is the main flight itself (the stack, then what is left after the last separation,
with its canopies). Each separating stage flies on as a body of its own from the stack's state at
its separation (the integrator keeps that state: ``Carry.captured``), with its dry mass, its
spent drag and canopies, no thrust, to its own impact height (``dynamics.spent_physics``), in the
same traced function: a body costs its own flight's steps, and under ``vmap`` every body of
every flight flies in one loop per body. A stage the flight never separates (it ended first:
an impact, an orbit, the horizon) shares the flight's end.
"""

from typing import NamedTuple

import jax
import jax.numpy as jnp

from rocketjax.core import params
from rocketjax.core.constants import OMEGA_EARTH_RAD_S
from rocketjax.core.status import IMPACT_POWERED, LANDED
from rocketjax.model import canopies, dynamics
from rocketjax.solver import integrator


class BodySummary(NamedTuple):
    """One body's flight (scalars unless noted; the payload's landing is the flight's)."""

    status: jax.Array  # int32, integrator.STATUS_NAMES
    separation_time_s: jax.Array  # NaN for the payload without a separation
    flight_time_s: jax.Array  # from t = 0 to its impact
    landing_lat_deg: jax.Array
    landing_lon_deg: jax.Array
    range_km: jax.Array  # from the launch point
    impact_speed_mps: jax.Array  # relative to the ground
    descent_rate_mps: jax.Array  # -dh/dt at impact under a canopy at full drag; else NaN
    apogee_km: jax.Array  # the body's own highest point (a spent stage: after its separation)
    apogee_time_s: jax.Array
    r_eci_land_m: jax.Array  # (3,)
    v_eci_land_mps: jax.Array  # (3,)
    chute_trigger_s: jax.Array  # (C_b,) its canopies in file order; NaN where none fired
    chute_full_s: jax.Array  # (C_b,) NaN where none reached full drag before the impact
    n_steps: jax.Array  # int32


def ground_speed_mps(r, v):
    """|v - omega x r| of ECI (3,) arrays: the speed relative to the ground."""
    w = OMEGA_EARTH_RAD_S
    return jnp.sqrt((v[0] + w * r[1]) ** 2 + (v[1] - w * r[0]) ** 2 + v[2] ** 2)


def _canopy_times(fm, c, t_land, impact):
    """(trigger, full) times of the flight's canopies (NaN where not reached before the
    impact), and the descent rate at impact under a canopy at full (else NaN)."""
    cn = fm.ph.canopies
    if cn is None:
        empty = jnp.zeros((0,), t_land.dtype)
        return empty, empty, jnp.full_like(t_land, jnp.nan)
    trig = c.mstate
    full = canopies.full_times(cn, trig)
    ok_t = jnp.isfinite(trig) & (trig <= t_land)
    ok_f = jnp.isfinite(full) & (full <= t_land)
    under = jnp.any(ok_f) & impact
    return (jnp.where(ok_t, trig, jnp.nan), jnp.where(ok_f, full, jnp.nan), under)


def _descent_rate(r, v, model, under):
    return jnp.where(under, -dynamics.height_rate(tuple(r), tuple(v), model), jnp.nan)


def body_summary(p, cfg, fm, c, t_land, r_land, v_land, sep_s, landing_in_frame):
    """``BodySummary`` of a finished flight of ``fm`` (carry ``c`` after ``integrator.finish``,
    landing ``t_land``, ``r_land``, ``v_land`` (3,) arrays)."""
    impact = (c.status == LANDED) | (c.status == IMPACT_POWERED)
    trig, full, under = _canopy_times(fm, c, t_land, impact)
    lat, lon, rng = landing_in_frame(p, r_land, t_land, model=cfg.model)
    return BodySummary(
        status=c.status, separation_time_s=sep_s, flight_time_s=t_land, landing_lat_deg=lat,
        landing_lon_deg=lon, range_km=rng, impact_speed_mps=ground_speed_mps(r_land, v_land),
        descent_rate_mps=(jnp.full_like(t_land, jnp.nan) if fm.ph.canopies is None
                          else _descent_rate(r_land, v_land, cfg.model, under)),
        apogee_km=c.ext.apogee_m / 1e3, apogee_time_s=c.ext.apogee_time_s,
        r_eci_land_m=r_land, v_eci_land_mps=v_land, chute_trigger_s=trig, chute_full_s=full,
        n_steps=c.n_steps)


def _share(body, main):
    """A body that never separated: the flight's end (status and landing) as its own."""
    keep = ("separation_time_s", "chute_trigger_s", "chute_full_s", "descent_rate_mps")
    return body._replace(**{k: getattr(main, k) for k in BodySummary._fields if k not in keep},
                         separation_time_s=jnp.full_like(main.flight_time_s, jnp.nan))


def fly_bodies(p, cfg, ph, fm, c, payload, landing_in_frame, *, early_exit=True, n_max=None,
               extrema=True, step_scale=1.0):
    """The spent stages' ``BodySummary`` (bottom first) of a finished main flight (its physics
    ``ph``, model ``fm`` and final carry ``c``; ``payload`` its ``BodySummary``)."""
    model = cfg.model
    out = []
    names = params.body_names(model)
    for b in range(1, len(names)):
        bph, bmodel = dynamics.spent_physics(p, model, ph, b)
        bcfg = cfg._replace(model=bmodel)
        got, y_sep = c.captured[b - 1]
        t_sep = ph.veh.separation_s[b - 1]
        bfm = dynamics.flight_model(bph, bmodel)
        bc, _ = integrator.run(y_sep, bph, bcfg, early_exit=early_exit, n_max=n_max,
                               extrema=extrema, step_scale=step_scale, fm=bfm, t0=t_sep,
                               alive=got)
        bc, t_land, r_land, v_land = integrator.finish(bc, bph, bcfg, extrema, step_scale,
                                                       fm=bfm)
        body = body_summary(p, bcfg, bfm, bc, t_land, jnp.stack(r_land), jnp.stack(v_land),
                            t_sep, landing_in_frame)
        shared = _share(body, payload)
        out.append(jax.tree_util.tree_map(lambda a, s, g=got: jnp.where(g, a, s), body, shared))
    return tuple(out)


__all__ = ["BodySummary", "body_summary", "fly_bodies", "ground_speed_mps"]
