"""Parachutes: a body's canopies, their triggers, and the drag of the one that counts.

Each body (the payload, or a spent stage flying on after its separation) carries the canopies
``[[parachute]]`` names for it, in file order. A canopy's trigger arms with its body (a spent
stage at its separation, the payload at the later of the last separation and the last burnout)
and fires at the first moment at or after arming when:

* ``apogee``: the height rate h' <= 0;
* ``altitude``: h' <= 0 and the height h <= ground_height_m + altitude_m (so at the apogee when
  the apogee is lower);
* ``after``: the time is arming + after_s;
* ``after_burnout``: the time is the body's own stage's burnout (the payload's: the last) +
  after_burnout_s, or arming if that is later.

It reaches full drag lag_s later. Among the canopies at full drag the one that reached it last
counts (ties: the one listed later); its drag 0.5 rho |v_air| v_air cd_area_m2 replaces the
body's own; until one is full, the body's own drag.

The trigger times are the flight's model state (``CanopyState``): +inf until fired, decided at
each step's start from the state there (every firing moment ends a step: the times are TIME
events, h' = 0 a CLIMB event, each altitude a HEIGHT level), so no step straddles a trigger or
a full drag.
"""

from typing import NamedTuple

import jax.numpy as jnp

from rocketjax.model.events import (
    CLIMB,
    HEIGHT,
    JUMP_ACCELERATION,
    SMOOTH,
    TIME,
    Event,
)

TRIGGERS = ("apogee", "altitude", "after", "after_burnout")
# Once the counting canopy has been at full drag for this many drag relaxation times (the
# rate rho u cd_area / m at the step's start), its opening transient has decayed to e^-8 and
# the body is at its quasi-steady terminal speed: the step may then span this much more of the
# drag relaxation time (lambda dt up to CANOPY_STEP_FRACTION, inside RK4's stability bound of
# 2.785 on the real axis) instead of the accuracy cap's fraction.
CANOPY_SETTLE = 8.0
CANOPY_STEP_FRACTION = 1.5


class Canopies(NamedTuple):
    """One body's canopies (C >= 1, file order) and its arming."""

    cd_area_m2: jnp.ndarray  # (C,) [m^2]
    lag_s: jnp.ndarray  # (C,) [s]
    value: jnp.ndarray  # (C,) the trigger's value: altitude_m, after_s, after_burnout_s
    kinds: tuple  # (C,) static, each in TRIGGERS
    arm_s: jnp.ndarray  # () the body's arming time [s]
    burnout_s: jnp.ndarray  # () its own stage's burnout (the payload: the last) [s]
    level_m: jnp.ndarray  # () the ground height the altitude triggers count from [m]


def canopies_of(p, model, body, arm_s, burnout_s):
    """The ``Canopies`` of the body ``body`` ("payload" or a stage's name) from the flight's
    leaves, or None when it has none."""
    idx = [i for i, c in enumerate(model.parachutes) if c[1] == body]
    if not idx:
        return None
    take = jnp.asarray(idx)
    return Canopies(jnp.asarray(p.parachute_cd_area_m2)[take], jnp.asarray(p.parachute_lag_s)[take],
                    jnp.asarray(p.parachute_trigger_value)[take],
                    tuple(model.parachutes[i][2] for i in idx), arm_s, burnout_s,
                    jnp.asarray(p.ground_height_m))


def timed_triggers(cn):
    """(C,) the fixed firing times of the ``after`` and ``after_burnout`` canopies (+inf for the
    others)."""
    out = []
    for k, kind in enumerate(cn.kinds):
        if kind == "after":
            out.append(cn.arm_s + cn.value[k])
        elif kind == "after_burnout":
            out.append(jnp.maximum(cn.arm_s, cn.burnout_s + cn.value[k]))
        else:
            out.append(jnp.inf + 0.0 * cn.value[k])
    return jnp.stack(out)


def initial_state(cn, dtype):
    """Trigger times before any has fired: (C,) +inf."""
    return jnp.full((len(cn.kinds),), jnp.inf, dtype)


def advance(cn, trig, t, descending, below):
    """The trigger times at a step's start ``t``: each unfired canopy whose condition holds fires
    now. ``descending``: h' <= 0 here; ``below``: (C,) bools, h <= its altitude level (for the
    altitude triggers; anything for the others)."""
    armed = t >= cn.arm_s
    timed = timed_triggers(cn)
    out = []
    for k, kind in enumerate(cn.kinds):
        if kind == "apogee":
            cond = descending
        elif kind == "altitude":
            cond = descending & below[k]
        else:
            cond = t >= timed[k]
        out.append(jnp.where(armed & jnp.isinf(trig[k]) & cond, t, trig[k]))
    return jnp.stack(out)


def full_times(cn, trig):
    """(C,) the times each canopy reaches full drag (+inf before its trigger)."""
    return trig + cn.lag_s


def counting(cn, trig, t):
    """(0.5 cd_area of the counting canopy at ``t``, or 0 with none at full; its full time, or
    +inf)."""
    full = full_times(cn, trig)
    half = jnp.zeros_like(cn.cd_area_m2[0])
    best = jnp.full_like(half, -jnp.inf)
    for k in range(len(cn.kinds)):
        take = (t >= full[k]) & (full[k] >= best)
        half = jnp.where(take, 0.5 * cn.cd_area_m2[k], half)
        best = jnp.where(take, full[k], best)
    return half, jnp.where(jnp.isfinite(best), best, jnp.inf)


def events(cn, trig, height_of_piece=None):
    """The canopies' events: h' through 0 (``CLIMB``, where an apogee or altitude trigger
    waits), each altitude trigger's level (``HEIGHT``, a carried piece: 1 above it, 0 at or
    below), and the timed triggers with the full-drag times (``TIME``; the drag jumps there)."""
    evs = []
    if any(k in ("apogee", "altitude") for k in cn.kinds):
        evs.append(Event("canopy_climb", CLIMB, SMOOTH,
                         levels=lambda v: (jnp.where(v > 0, 0.0, -jnp.inf), jnp.inf)))
    for k, kind in enumerate(cn.kinds):
        if kind == "altitude":
            level = cn.level_m + cn.value[k]
            evs.append(Event(f"canopy_altitude_{k}", HEIGHT, SMOOTH,
                             levels=lambda piece, lv=level: (jnp.where(piece > 0, lv, -jnp.inf),
                                                             jnp.where(piece > 0, jnp.inf, lv)),
                             piece_of=lambda h, lv=level: (h > lv).astype(jnp.int32)))
    times = jnp.concatenate([timed_triggers(cn), full_times(cn, trig)])

    def levels(t):
        return (jnp.max(jnp.where(times <= t, times, -jnp.inf)),
                jnp.min(jnp.where(times > t, times, jnp.inf)))

    evs.append(Event("canopy_times", TIME, JUMP_ACCELERATION, levels=levels))
    return tuple(evs)
