"""Locating the model's events: predict each watched quantity's crossing inside a step, cut the
step to end on the first one, and apply what happens there (``rocketjax.model.events`` declares
them).

One step of ``rocketjax.solver.integrator`` goes through here three times:

1. ``levels_now``: every event's levels around its present piece; the events on one quantity
   merged into the nearest level below and above (the atmosphere's layer bound, the wind's node
   and the ground become one pair of heights);
2. ``Prediction`` (``predict_height``, ``predict_quadratic``, ``first_crossing``): the time to
   each quantity's merged level, from its derivatives at the step start, and the first of them
   (time events are exact: they bound the step's scheduled end instead);
3. ``after_step``: the carried pieces that the new state has passed (within a tolerance of the
   level a step aimed at), the ends reached, and what the changes break (``smooth_flags``).

The tolerances are the solver's policy, by the kind of change: a step aimed at a level counts as
on it within ``EVENT_TOL_M`` (``MACH_TOL``); for a change of the acceleration's rate only (a
wind's node) also within ``WIND_AIM_TOL_S`` of it in time, since the formula of the wrong side
over that sliver changes the velocity by J dt^2 / 2 only; an end (the ground) is reached as soon
as the new state is past its level.
"""

import math
from typing import NamedTuple

import jax.numpy as jnp
from jax import lax

from rocketjax.core.status import FLYING
from rocketjax.model.events import (
    CLIMB,
    HEIGHT,
    JUMP_ACCELERATION,
    JUMP_AIR_RATE,
    KINK,
    MACH,
    THRUST,
    TIME,
)

EVENT_TOL_M = 1e-3  # an aimed step ending this close to its level counts as on it [m]
MACH_TOL = 1e-6  # the same for a cd(Mach) node [-]
WIND_AIM_TOL_S = 1e-4  # the same for a wind node, in time: EVENT_TOL_M or |h'| times this
# A turning point of the height predicted this close below a level (above one), as a fraction of
# the rise to it, ends the step there (``predict_height``)
GRAZE_MARGIN = 0.05
MAX_AIMS = 4  # consecutive event-cut steps after which the scheduled step is taken instead

# Quantities known again at the next step's start (from its derivatives), not at the step's end.
START_KNOWN = (MACH, CLIMB, THRUST)
CLIMB_TOL_MPS = 1e-6  # the same for a sign change of the height rate [m/s]
THRUST_TOL_N = 1e-3  # the same for the thrust's sign change [N]
AIM_TOL = {MACH: MACH_TOL, CLIMB: CLIMB_TOL_MPS, THRUST: THRUST_TOL_N}
# A sign change of h' predicted more than CLIMB_APPROACH_S ahead is approached in a step that
# ends at CLIMB_APPROACH_FRACTION of the predicted time, and located from there: the quadratic
# in h' over a long coast step (its third derivative from the last step's) misplaces it by
# milliseconds (a canopy's apogee trigger), and a step cannot come back from an overshoot.
CLIMB_APPROACH_S = 0.02
CLIMB_APPROACH_FRACTION = 0.9


def _safe(x, eps=1e-300):
    return jnp.where(jnp.abs(x) > eps, x, 1.0)


def _is_inf(x):
    return isinstance(x, float) and math.isinf(x)


def merge(pairs):
    """The nearest (lower, upper) level of several events' (lower, upper) pairs, in order."""
    lo, hi = pairs[0]
    for lo_i, hi_i in pairs[1:]:
        lo = lo_i if _is_inf(lo) and lo < 0 else (lo if _is_inf(lo_i) else jnp.maximum(lo, lo_i))
        hi = hi_i if _is_inf(hi) else (hi if _is_inf(hi_i) else jnp.minimum(hi, hi_i))
    return lo, hi


def time_to_quadratic_level(d, v, a, dt):
    """First tau in [0, dt] with v tau + a tau^2 / 2 = d, in closed form (one square root and
    one division): moving towards the level (d v >= 0) the smaller root 2 d / (v + sgn(v) sqrt(v^2
    + 2 a d)), else (the level reached after turning back) -(v + sgn(v) sqrt(...)) / a; neither
    form cancels. Without a real root (no crossing: the caller's prediction says none) or a
    root behind, the result is clipped into [0, dt]."""
    disc = v * v + 2.0 * a * d
    pos = disc > 0
    sq = jnp.where(pos, jnp.sqrt(jnp.where(pos, disc, 1.0)), 0.0)
    w = v + jnp.where(v >= 0, sq, -sq)
    toward = d * v >= 0
    tau = jnp.where(toward, 2.0 * d, -w) / _safe(jnp.where(toward, w, a))
    return jnp.clip(tau, 0.0, dt)


def time_to_level(d, v, a, j, dt, graze=False, back=False):
    """First tau in (0, dt] with v tau + a tau^2 / 2 + j tau^3 / 6 = d (a crossing predicted
    within the step from the altitude's first three time derivatives). ``graze`` (bool): the
    level is reached and left again within the step (``predict_height``), so the first root
    lies before the turning point and Newton starts from the quadratic's first root; ``back``:
    the step starts on the level (within its tolerance) and the crossing wanted is the return
    after the turning point, so Newton starts from the step's end.

    Four Newton iterations from the secant guess: the first three on gradient-stopped values, the
    last on the live ones. The values are those of four plain iterations; the tangent is that of
    the last step alone, -dg / g' at the (converged) root, i.e. the implicit-function derivative
    of the crossing time, instead of the tangent carried through every iteration (which made the
    event logic most of a forward-mode Jacobian's cost).
    """
    def newton(tau, d, v, a, j, dt):
        g = tau * (v + tau * (0.5 * a + tau * j / 6.0)) - d
        return jnp.clip(tau - g / _safe(v + tau * (a + 0.5 * j * tau)), 0.0, dt)

    d_, v_, a_, j_, dt_ = (lax.stop_gradient(x) for x in (d, v, a, j, dt))
    g_end = dt_ * (v_ + dt_ * (0.5 * a_ + dt_ * j_ / 6.0))
    tau = jnp.clip(dt_ * d_ / _safe(g_end), 0.0, dt_)
    # Moving away from the level first (it is reached after turning back): the secant guess
    # would lead Newton to the root behind, so start from the quadratic's forward root instead.
    disc = v_ * v_ + 2.0 * a_ * d_
    away = (d_ * v_ < 0) & (disc > 0) & (a_ * d_ > 0)
    sq = jnp.sqrt(jnp.where(disc > 0, disc, 0.0))
    root = (-v_ + jnp.sign(d_) * sq) / _safe(a_)
    tau = jnp.where(away, jnp.clip(root, 0.0, dt_), tau)
    # towards the level with a turning point inside the step and the secant guess past it (the
    # level crossed shortly before the turn): Newton from there would run to the step's end, so
    # it starts from the quadratic's first root too
    t_turn = -v_ / _safe(a_)
    first = jnp.where(disc > 0, 2.0 * d_ / _safe(v_ + jnp.sign(v_) * sq), t_turn)
    past = (d_ * v_ > 0) & (v_ * a_ < 0) & (t_turn > 0) & (t_turn < dt_) & (tau > t_turn)
    tau = jnp.where(graze | past, jnp.clip(first, 0.0, dt_), tau)
    tau = jnp.where(back, dt_, tau)
    for _ in range(3):
        tau = newton(tau, d_, v_, a_, j_, dt_)
    return newton(tau, d, v, a, j, dt)


class Prediction(NamedTuple):
    """A quantity's predicted crossing within the step: towards its lower or upper merged level
    (at most one true), and the time to it."""

    lo: object  # the merged lower level
    hi: object  # the merged upper level
    down: object  # bool: the lower level is crossed within the step
    up: object  # bool
    tau: object  # time to the crossing [s] (meaningless without one)


def crossing_flags(value, rate, pred_end, lo, hi):
    """(down, up): the value predicted at the step's end is past a level it moves towards (or
    lies beyond already)."""
    down = (pred_end < lo) & ((value > lo) | (rate < 0))
    up = (pred_end > hi) & ((value < hi) | (rate > 0))
    return down, up


def _cubic(h, hdot, hddot, hjerk, tau):
    return h + tau * (hdot + tau * (0.5 * hddot + tau * hjerk / 6.0))


def predict_height(h, hdot, hddot, hjerk, dt, lo, hi):
    """``Prediction`` of the height's crossing of (lo, hi) within ``dt``: the cubic h + h' tau +
    h'' tau^2 / 2 + h''' tau^3 / 6 (``time_to_level``). Two more crossings count that the
    step's ends alone do not show:

    * a level passed and passed back within the step (an apogee just above a level, a dip just
      below one: the quadratic's extremum h - h'^2 / (2 h''), at -h' / h'', lies beyond it
      while both ends do not); the step ends on the first crossing;
    * a level the last step ended on, within its aim tolerance but on the far side (the piece
      has changed: the flight counts as on the level), left and crossed back within the step
      (the flight turns at an apogee just above it, or a dip just below it); the step ends on
      that return.

    A step over either evaluates some of its stages across the level with the formulas of the
    other side: a near-orbital flight whose apogee of 25.011 km grazes the seed atmosphere's
    25 km join landed 30 m off through the first, 4 m through the second. A turning point
    predicted within ``GRAZE_MARGIN`` of the rise short of a level ends the step there (a
    coast up a rail whose top the vehicle barely passes: predicted 6 cm short of the rail's
    end, it passed it by 30 cm). A crossing in a step with a turning point is approached
    (``CLIMB_APPROACH_*``), not aimed at from afar."""
    h_pred = _cubic(h, hdot, hddot, hjerk, dt)
    down, up = crossing_flags(h, hdot, h_pred, lo, hi)
    t_turn = -hdot / _safe(hddot)
    turns = (hdot * hddot < 0) & (t_turn < dt)  # a turning point of the quadratic in the step
    h_turn = h + 0.5 * hdot * t_turn  # the quadratic's extremum
    rise = jnp.abs(h_turn - h)
    apex = turns & (hdot > 0) & (h < hi) & ~up
    dip = turns & (hdot < 0) & (h > lo) & ~down
    graze_up = apex & (h_turn > hi)
    graze_down = dip & (h_turn < lo)
    # a turning point predicted just short of a level (within GRAZE_MARGIN of the rise): the
    # prediction over that long a time may be the wrong side of it, so the step ends at the
    # turning point, from where the next prediction is short and sure
    near_up = apex & ~graze_up & (h_turn > hi - GRAZE_MARGIN * rise)
    near_down = dip & ~graze_down & (h_turn < lo + GRAZE_MARGIN * rise)
    near = jnp.maximum(EVENT_TOL_M, WIND_AIM_TOL_S * jnp.abs(hdot))  # the widest aim tolerance
    back_down = ((h <= lo) & (h > lo - near) & (hdot > 0) & (h_pred < lo) & ~up & ~down)
    back_up = ((h >= hi) & (h < hi + near) & (hdot < 0) & (h_pred > hi) & ~up & ~down)
    # a graze comes before the turning point, so before any crossing of the other level after it
    first_up = graze_up | near_up
    first_down = graze_down | near_down
    up = ((up | back_up) & ~first_down) | first_up
    down = ((down | back_down) & ~first_up) | first_down
    level = jnp.where(down, lo, jnp.where(up, hi, 0.0))
    tau = time_to_level(level - h, hdot, hddot, hjerk, dt, graze_up | graze_down,
                        back_up | back_down)
    tau = jnp.where(near_up | near_down, t_turn, tau)
    # a crossing in a step that turns (a graze, or a level reached shortly before or after the
    # turning point) is approached like a turn of h' (CLIMB_APPROACH_*): the step ends short of
    # the crossing predicted over so long a time, and the next one, from close by, locates it
    # (aimed at directly, such a step ended centimetres past a rail's end, 0.004 s late)
    tau = jnp.where((up | down) & turns & (tau > CLIMB_APPROACH_S),
                    CLIMB_APPROACH_FRACTION * tau, tau)
    # computed once: without the barrier XLA's fusions recompute all of this in each of the
    # step's uses of the prediction (the seed's flights 12 % slower per step)
    down, up, tau = lax.optimization_barrier((down, up, tau))
    return Prediction(lo, hi, down, up, tau)


def predict_quadratic(x, xdot, xddot, dt, lo, hi):
    """``Prediction`` of a quantity's crossing of (lo, hi) within ``dt`` from the quadratic x +
    x' tau + x'' tau^2 / 2 (``time_to_quadratic_level``)."""
    x_pred = x + dt * (xdot + 0.5 * xddot * dt)
    down, up = crossing_flags(x, xdot, x_pred, lo, hi)
    level = jnp.where(down, lo, jnp.where(up, hi, 0.0))
    return Prediction(lo, hi, down, up, time_to_quadratic_level(level - x, xdot, xddot, dt))


def first_crossing(preds, allowed):
    """The first of the quantities' predicted crossings (ties: the earlier quantity).

    Args:
      preds: tuple of ``Prediction`` (in the integrator's order: height first).
      allowed: bool: event location is on and the Zeno guard has not tripped.
    Returns:
      (tuple of bool, one per quantity: its crossing ends this step; the time to it).
    """
    taken, tau = [], None
    for p in preds:
        ev = (p.down | p.up) & allowed
        if tau is None:
            taken, tau = [ev], p.tau
            continue
        take = ev & (~_any(taken) | (p.tau < tau))
        taken = [t & ~take for t in taken] + [take]
        tau = jnp.where(take, p.tau, tau)
    return tuple(taken), tau


def _any(flags):
    out = flags[0]
    for f in flags[1:]:
        out = out | f
    return out


def any_of(flags):
    """The disjunction of a tuple of bools (False for none)."""
    return _any(flags) if flags else False


def piece_update(piece, lo_p, hi_p, pred, aimed, x_new, aim_tol):
    """A carried piece after a step: up or down by one where the new value is past one of its
    levels (within ``aim_tol`` of it for a step aimed at that level, beyond it by EVENT_TOL_M
    else). ``pred``: the quantity's ``Prediction`` (merged levels); ``aimed``: its crossing
    ended this step."""
    tol = EVENT_TOL_M
    go_up = jnp.where(aimed & pred.up & (hi_p == pred.hi), x_new > hi_p - aim_tol,
                      x_new > hi_p + tol)
    go_down = jnp.where(aimed & pred.down & (lo_p == pred.lo), x_new < lo_p + aim_tol,
                        x_new < lo_p - tol)
    return (piece + go_up.astype(jnp.int32) - go_down.astype(jnp.int32)).astype(jnp.int32)


def end_reached(lo_p, hi_p, pred, aimed, x_new):
    """Whether a step's new value has reached an end level: past it, or within EVENT_TOL_M of
    the level the step aimed at."""
    hit = False
    if not _is_inf(lo_p):
        thr_aim = lo_p + EVENT_TOL_M
        hit = x_new < jnp.where(aimed & pred.down & (pred.lo == lo_p), thr_aim, lo_p)
    if not _is_inf(hi_p):
        up = x_new > jnp.where(aimed & pred.up & (pred.hi == hi_p), hi_p - EVENT_TOL_M, hi_p)
        hit = up if hit is False else hit | up
    return hit


def height_aim_tol(jump, hdot):
    """The tolerance of a height level a step aimed at [m], by what changes there."""
    if jump <= JUMP_ACCELERATION:
        return EVENT_TOL_M
    return jnp.maximum(EVENT_TOL_M, WIND_AIM_TOL_S * jnp.abs(hdot))


def smooth_flags(unchanged):
    """The carry's smoothness flags after a step, one per class of change (``JUMP_ACCELERATION``,
    ``JUMP_AIR_RATE``, ``KINK``): no event of that class or a stronger one changed at the step's
    end. None for a class that none of the end-known events has (it then reads as the next
    stronger one, ``smooth_upto``).

    Args:
      unchanged: ((jump class, bool: that event did not change), ...) of the end-known events,
        in their order.
    """
    out, acc = [], None
    for cls in (JUMP_ACCELERATION, JUMP_AIR_RATE, KINK):
        flags = [f for j, f in unchanged if j == cls]
        for f in flags:
            acc = f if acc is None else acc & f
        if cls == JUMP_ACCELERATION and acc is None:
            acc = jnp.asarray(True)
        out.append(acc if flags or cls == JUMP_ACCELERATION else None)
    return tuple(out)


def smooth_upto(flags, cls):
    """The flag "no change of class ``cls`` or stronger" from the carry's flags."""
    for c in range(cls, -1, -1):
        if flags[c] is not None:
            return flags[c]
    return True




# ------------------------------------------------------------------------------------------------
# The three passes of one step
# ------------------------------------------------------------------------------------------------


class Start(NamedTuple):
    """The events at a step's start (``at_start``)."""

    levels: list  # per event: its (lower, upper) levels around the present piece
    pieces: list  # per event: its piece (start-known events refreshed from their value)
    changed: dict  # start-known quantity -> bool: one of its pieces changed at the last step end
    ended: object  # None, or the status of an end reached at the last step end (FLYING: none)
    aims: object  # the consecutive-aims count, reset where a start-known aim succeeded


def at_start(events, pieces, t, values, aim, aims):
    """Every event's levels at a step's start, and the start-known quantities' pieces refreshed.

    Args:
      events: the flight's events; pieces: the carried pieces (``Carry.pieces``).
      t: the step's start time; values: start-known quantity -> its value now (the Mach number,
        the height rate); aim: start-known quantity -> the last step's aim (+1, -1, 0).
      aims: the consecutive-aims count.
    """
    pieces = list(pieces)
    levels = [None] * len(events)
    changed, ended = {}, None
    for q in START_KNOWN:
        if q not in aim:
            continue
        # the level the last step aimed at counts as crossed within its tolerance
        nudged = values[q] + aim[q].astype(values[q].dtype) * AIM_TOL[q]
        ch_q = False
        for i, e in enumerate(events):
            if e.on != q:
                continue
            levels[i] = e.levels(nudged)
            ch = levels[i][0] != pieces[i]
            pieces[i] = levels[i][0]
            ch_q = ch if ch_q is False else ch_q | ch
            if e.end is not None:
                ended = jnp.where(ch, e.end(t, None), FLYING if ended is None else ended)
        aims = jnp.where((aim[q] != 0) & ch_q, 0, aims)  # that aim succeeded
        changed[q] = ch_q
    for i, e in enumerate(events):
        if levels[i] is None:
            levels[i] = e.levels(pieces[i] if e.piece_of is not None else
                                 (t if e.on == TIME else None))
    return Start(levels, pieces, changed, ended, aims)


def next_time(events, levels, t_end):
    """A step's scheduled end ``t_end`` moved onto the next time event before it."""
    for i, e in enumerate(events):
        if e.on == TIME:
            t_end = jnp.minimum(t_end, levels[i][1])
    return t_end


class Located(NamedTuple):
    """The first predicted crossing within a step (``locate``)."""

    pred: dict  # quantity -> its Prediction
    took: dict  # quantity -> bool: its crossing ends this step
    event: object  # bool: some crossing ends this step
    tau: object  # the time to it [s]


def locate(events, levels, derivs, dt, allowed):
    """Each quantity's crossing of its merged levels within ``dt``, and the first one.

    Args:
      derivs: quantity -> its value and time derivatives at the step start: (h, h', h'', h''')
        for HEIGHT (a cubic), (x, x', x'') for MACH and CLIMB (a quadratic).
      allowed: bool: event location is on and the Zeno guard has not tripped.
    """
    quantities = [q for q in (HEIGHT,) + START_KNOWN if any(e.on == q for e in events)]
    preds = []
    for q in quantities:
        lo, hi = merge([levels[i] for i, e in enumerate(events) if e.on == q])
        if q == HEIGHT:
            preds.append(predict_height(*derivs[q], dt, lo, hi))
        else:
            pred = predict_quadratic(*derivs[q], dt, lo, hi)
            if q == CLIMB:
                pred = pred._replace(tau=jnp.where(pred.tau > CLIMB_APPROACH_S,
                                                   CLIMB_APPROACH_FRACTION * pred.tau, pred.tau))
            preds.append(pred)
    taken, tau = first_crossing(tuple(preds), allowed)
    return Located(dict(zip(quantities, preds)), dict(zip(quantities, taken)), any_of(taken),
                   tau)


class After(NamedTuple):
    """What a step's new state has passed (``after_step``)."""

    pieces: list  # per event: the new piece
    status: object  # FLYING, or the status of the first end reached
    crossed: object  # bool: a height piece changed or a height end was reached
    smooth: tuple  # ``smooth_flags`` of the changes
    time_crossed: dict  # TIME event name -> bool: the step ended on it
    aims_open: object  # bool: the step aimed at a level it has not reached (as far as known)


def after_step(events, levels, loc, pieces, t, t_new, y_new, h_new, hdot):
    """The end-known events after a step from ``t`` to ``t_new`` (new state ``y_new`` and height
    ``h_new``; ``hdot`` the height rate at the start, for the tolerances)."""
    pieces = list(pieces)
    ph, aimed = loc.pred[HEIGHT], loc.took[HEIGHT]
    status, crossed, unchanged, time_crossed = FLYING, False, [], {}
    for i, e in enumerate(events):
        lo_p, hi_p = levels[i]
        if e.on == HEIGHT:
            if e.end is not None:
                hit = end_reached(lo_p, hi_p, ph, aimed, h_new)
            else:
                new = piece_update(pieces[i], lo_p, hi_p, ph, aimed, h_new,
                                   height_aim_tol(e.jump, hdot))
                hit = new != pieces[i]
                pieces[i] = new
                unchanged.append((e.jump, ~hit))
            crossed = hit if crossed is False else crossed | hit
        elif e.on == TIME:
            hit = t_new >= hi_p
            time_crossed[e.name] = hit
            if e.end is None:
                unchanged.append((e.jump, ~hit))
        else:
            continue
        if e.end is not None:
            status = (jnp.where(hit, e.end(t, y_new), FLYING) if status is FLYING
                      else jnp.where((status == FLYING) & hit, e.end(t, y_new), status))
    # An aim that reached its level resets the count of consecutive aims (a guard against Zeno
    # stepping at one level, not a limit on crossing many levels in a row); one on a quantity
    # known at the next start counts until then.
    aims_open = aimed & ~crossed
    for q, took in loc.took.items():
        if q != HEIGHT:
            aims_open = aims_open | took
    return After(pieces, status, crossed, smooth_flags(unchanged), time_crossed, aims_open)


def aims_after(loc, quantities):
    """The start-known quantities' aims after a step: +1 / -1 where it aimed at the upper /
    lower level, else 0."""
    return {q: jnp.where(loc.took[q] & loc.pred[q].up, 1, jnp.where(
        loc.took[q] & loc.pred[q].down, -1, 0)) for q in quantities}


def initial_smooth(events):
    """The smoothness flags at lift-off (nothing changed), structured as ``after_step``'s."""
    return smooth_flags([(e.jump, jnp.asarray(True)) for e in events
                         if (e.on == HEIGHT and e.piece_of is not None)
                         or (e.on == TIME and e.end is None)])
