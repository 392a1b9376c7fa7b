"""Fixed-step RK4 with located events, one RK4 step per iteration, in ``lax.scan``/``while_loop``.

Written for one trajectory; vmap it at the outside. Every step size is a deterministic function of
the flight's own state (no rejected steps), so a batch stays in lockstep and every flight's result
is the same whatever batch it flies in. The step is the shortest of:

* the schedule: while powered, ``powered_steps`` grid points graded as t_k = t_b (k / n)^p, so
  burnout t_b lies on the grid exactly and the first steps resolve the turn-over at lift-off; in
  coast, ``coast_step_s``, or ``upper_coast_step_s`` where the step stays above
  ``upper_altitude_m``; on a launch rail (whose held direction has no turn-over to resolve)
  ``RAIL_STEP_S``, the rail's end approached in halves (``RAIL_APPROACH_*``);
* the time-scale cap (``_time_scale_step``): a fraction of the flight's shortest time scale, from
  the drag relaxation rate rho u cd A / m, the rate at which the density changes along the climb or
  sink, and (powered) the rate at which the propellant burns; it shrinks further where the drag
  acceleration is large, more so with a long time still to fly, and (powered) in the turn-over
  of a slow lift-off. A powered step cut short leaves its grid point to the next step;
* the next event: the model's events (``FlightModel.events``, declared through
  ``rocketjax.model.events``) and the horizon, located by ``rocketjax.solver.events``. A time
  event (burnout, the horizon) moves the scheduled end onto it; for the height levels (the
  atmosphere's pieces, the wind's nodes, the ground) the time to the nearest is predicted from h,
  h', h'' and h''' (the cubic solved by Newton), for the Mach levels (cd(Mach) nodes) from M, M'
  and M'', and a step that would cross one is cut to end on the first. The atmosphere piece, the
  wind piece and the thrust switch are modes that change only at step ends, so no RK4 stage ever
  sees the other side of a discontinuity, and an aim that falls a little short or long only
  extends one smooth formula over that sliver. Impact ends the flight; the landing state is
  moved onto h = 0 by a last linear correction.

``step_scale`` multiplies every step size (0.5 halves them all, for the error estimate of
``rocketjax.flight.fly_with_estimate``); it may be traced, so one compiled function serves both.

Extrema (apogee, inertial speed, dynamic pressure) are tracked between steps: for each step
interval a cubic Hermite interpolant through the values and time derivatives at both ends is
maximised, so their values and times are refined rather than taken at step points.

Failures are values: ``status`` is FLYING (0) while the flight goes on, then LANDED, NO_IMPACT (the
horizon came first), IMPACT_POWERED (hit the ground before burnout), NONFINITE (the state stopped
being finite), STEP_LIMIT (the iteration budget ran out first) or INACCURATE (the integration
failed its own check: in an unpowered coast through still air the rotating-frame energy rose; or,
from ``fly_with_estimate``, the error estimate misses the accuracy goals). The flight stops there,
and the values of the last three are not to be used.
"""

import math
from typing import NamedTuple

import jax
import jax.numpy as jnp
from jax import lax

from rocketjax.core import vecmath
from rocketjax.core.constants import MU_EARTH_M3_S2, OMEGA_EARTH_RAD_S, R_EARTH_M
from rocketjax.core.status import (  # noqa: F401  (re-exported: integrator.LANDED etc.)
    FLYING,
    IMPACT_POWERED,
    INACCURATE,
    LANDED,
    NO_IMPACT,
    NO_LIFTOFF,
    NONFINITE,
    STATUS_NAMES,
    STEP_LIMIT,
)
from rocketjax.model import canopies, geodesy
from rocketjax.model.atmosphere import log_density_rate as glenn_log_density_rate
from rocketjax.model.dynamics import RAIL_BACK_MPS, flight_model, height_of, height_rate
from rocketjax.model.events import (
    CLIMB,
    HEIGHT,
    JUMP_ACCELERATION,
    JUMP_AIR_RATE,
    MACH,
    SMOOTH,
    TIME,
    Event,
    fixed_levels,
)
from rocketjax.solver import events as locate
from rocketjax.solver.events import (  # noqa: F401  (re-exported: the event tolerances)
    EVENT_TOL_M,
    MACH_TOL,
    MAX_AIMS,
    WIND_AIM_TOL_S,
)
from rocketjax.solver.events import time_to_level as _time_to_level  # noqa: F401
from rocketjax.solver.events import time_to_quadratic_level as _time_to_quadratic_level  # noqa: F401

EVENT_SLACK_STEPS = 48  # iterations reserved for event steps beyond the schedule
BUDGET_STEP_S = 1.0  # the iteration budget allows coast steps this short on average [s]
# Early-exit granularity of the while-loop driver (see run): a batch flies until its last flight
# ends, rounded up to whole blocks. 64 rounded the seed footprint's 645 steps up to 704; 16 costs
# no measurable overhead per step on one device and is the fastest on two (8 was slower there).
BLOCK_STEPS = 16
# The same for a phase that ends on a condition (``FlightModel.phases``: a rail launch's phase
# on its rail): the batch's flights past its end fly on in that phase's dearer steps until the
# block's end. A rail exit takes 8-20 steps; 16 -> 4 saved 3-9 % of a rail launch's flight.
PHASE_BLOCK_STEPS = 4
# Fractions of the drag relaxation, density-change and burn time scales that one step may span
# (see _time_scale_step), and the drag acceleration above which steps shrink further [m/s^2].
STEP_FRACTIONS = (0.125, 0.25, 0.05)
# The drag relaxation rate is at least DRAG_ONSET sqrt(k G_ONSET_MPS2) (k = rho cd A / (2 m)):
# a vehicle falling from rest (an apogee of a near-vertical flight) reaches its terminal speed,
# where the rate is 2 sqrt(k g), within about 1 / sqrt(k g).
DRAG_ONSET = 0.5
G_ONSET_MPS2 = 9.80665
DRAG_REF_MPS2 = 100.0
# Below this drag acceleration [m/s^2] the density-change rate is weighed by
# (D / DRAG_LOW_MPS2)^(1/4), but it is kept at least DRAG_LOW_FLOOR times the seed's Glenn fit's
# density-change rate at that height: thin air whose density changes fast matters in proportion
# to its drag, and the floor keeps drag-free arcs as finely stepped as they need (rotating-frame
# energy to 1e-9, a two-body fall's impact to centimetres). The floor is a function of the
# height and the climb rate alone, the same whatever the atmosphere model: a drag-free arc needs
# no finer steps in air whose density falls faster (the 1976 standard's, 1.8 times the fit's
# between 80 and 120 km), nor coarser ones where a model has no air.
DRAG_LOW_MPS2 = 0.1
DRAG_LOW_FLOOR = 0.7
# A velocity error made at time t moves the landing point by about that error times the time
# still to fly, so the drag's steps shrink also where D times the time to go (``_time_to_go_s``)
# exceeds DRAG_TIME_REF_MPS [m/s]: the rates grow as (D t_go / DRAG_TIME_REF_MPS)^(1/4) when that
# is more than (D / DRAG_REF_MPS2)^(1/4). It tightens the hypersonic climb through dense air of a
# near-orbital vehicle (an hour still to fly), not a re-entry (seconds to go). The time to go is
# capped at TIME_TO_GO_MAX_S (orbital arcs).
DRAG_TIME_REF_MPS = 20000.0
TIME_TO_GO_MAX_S = 3000.0
# Under thrust, the turn of the air-relative velocity (gravity turns it at g cos(gamma) / u) is
# integrated with an error per step of about (turn dt) (sigma dt)^4, sigma = (thrust / m) / u the
# rate at which the thrust changes the air speed and with it the turn rate: large just after a
# slow lift-off, and a direction error there is a landing error thousands of km later. The step
# is held to TURN_FRACTION over the rate (turn sigma^4)^(1/5) where that is larger than the
# other rates together.
TURN_FRACTION = 0.02
# In an unpowered coast through still air the rotating-frame energy |v_rel|^2/2 - mu/r -
# (omega rho_axis)^2/2 can only fall (drag does negative work, Coriolis none). A rise above its
# lowest value since burnout by more than this means the integration has failed: the flight
# stops with status INACCURATE [J/kg].
ENERGY_GAIN_TOL_JPKG = 1.0
# On a launch rail the steps are at most RAIL_STEP_S long [s] (the graded grid's finer first
# steps resolve a turn-over that the rail's held direction does not have): the two-stage dart's
# rail exit then agrees with the reference path's to 4e-10 s (9.5e-8 s with 0.06 s steps), in 16
# steps instead of the grid's 195. A height level predicted more than RAIL_APPROACH_S ahead is
# approached in steps of RAIL_APPROACH_FRACTION of its predicted time (see step).
RAIL_STEP_S = 0.02
RAIL_APPROACH_S = 0.02
RAIL_APPROACH_FRACTION = 0.5


class Extrema(NamedTuple):
    apogee_m: float
    apogee_time_s: float
    max_speed_mps: float
    max_speed_time_s: float
    max_q_pa: float
    max_q_time_s: float


class Point(NamedTuple):
    """Values and time derivatives at a step point, for the Hermite refinement."""

    t: float
    h: float
    hdot: float
    s: float
    sdot: float
    q: float
    qdot: float


class Carry(NamedTuple):
    t: float  # [s]
    y: tuple  # (x, y, z, vx, vy, vz) ECI [m, m/s]
    pieces: tuple  # one per event of the model (``FlightModel.events``): the int32 piece of a
    #                HEIGHT event that carries one (the atmosphere's layer or row interval, the
    #                wind's interval), the lower level of a MACH event's present piece at the
    #                last step start (which identifies the piece: -inf below the first node),
    #                None for the others
    aim: dict  # quantity known at step starts (MACH, CLIMB) -> int32 +1 / -1: the last step
    #            aimed at its upper / lower level; else 0
    last: dict  # the same quantities' values at the last step start (for their second
    #             derivative)
    k: jax.Array  # int32 steps done on the powered grid
    status: jax.Array  # int32
    n_steps: jax.Array  # int32 RK4 steps taken
    smooth: tuple  # bool per class of change (locate.smooth_flags): none of that class or a
    #                stronger one at the last step end (None: the class does not occur)
    aims: jax.Array  # int32 consecutive event-cut steps (a guard against Zeno stepping)
    prev: Point
    ext: Extrema
    burnout_y: tuple  # state at burnout, captured at the start of the step after it
    burn_pending: jax.Array  # bool: the last step ended at burnout
    energy_min: float  # lowest rotating-frame energy since burnout (inf while powered) [J/kg]
    mstate: object = None  # the model's own state (``FlightModel.initial_state``), or None
    captured: tuple = ()  # per ``FlightModel.capture_times``: (reached, 6-tuple state there)
    tpiece: object = None  # the model's piece in time at t (``FlightModel.time_piece``), or None


def max_steps(cfg, step_scale=1.0):
    """Static iteration budget: the schedule of ``cfg`` refined by ``step_scale`` over
    ``cfg.max_flight_time_s``, with room for event steps. Flights whose time-scale cap keeps the
    steps shorter for long end with STEP_LIMIT when it runs out."""
    step_s = min(cfg.coast_step_s, BUDGET_STEP_S) * step_scale
    return int(math.ceil(cfg.powered_steps / step_scale)
               + math.ceil(cfg.max_flight_time_s / step_s) + EVENT_SLACK_STEPS)


def _add(y, k, c):
    return tuple(yi + c * ki for yi, ki in zip(y, k))


def _safe(x, eps=1e-300):
    return jnp.where(jnp.abs(x) > eps, x, 1.0)


def _point(t, y, dy, aux, model):
    """Altitude, inertial speed, dynamic pressure and their time derivatives at a step point, and
    the altitude's second derivative (for the crossing predictions). Returns (Point, h'')."""
    x, yy, z, vx, vy, vz = y
    ax, ay, az = dy[3], dy[4], dy[5]
    alt, rho, drho, u = aux.alt_m, aux.rho_kgpm3, aux.drho_dh, aux.u_mps
    s = jnp.sqrt(vx * vx + vy * vy + vz * vz)
    if model.earth == "wgs84":
        _, hdot, hddot = geodesy.height_derivatives((x, yy, z), (vx, vy, vz), (ax, ay, az),
                                                    steps=1)
    else:
        r = alt + R_EARTH_M
        hdot = (x * vx + yy * vy + z * vz) / r
        hddot = (x * ax + yy * ay + z * az) / r + (s * s - hdot * hdot) / r
    sdot = (vx * ax + vy * ay + vz * az) / s
    ux, uy, uz = aux.u_vec
    arx, ary, arz = _air_acceleration(y, dy, aux, hdot)
    q = 0.5 * rho * u * u
    qdot = 0.5 * drho * hdot * u * u + rho * (ux * arx + uy * ary + uz * arz)
    return Point(t, alt, hdot, s, sdot, q, qdot), hddot


def _air_acceleration(y, dy, aux, hdot):
    """d(v_rel)/dt = a - omega x v (- dw/dh h' in a wind), ECI components."""
    vx, vy = y[3], y[4]
    ax, ay, az = dy[3], dy[4], dy[5]
    arx, ary, arz = ax + OMEGA_EARTH_RAD_S * vy, ay - OMEGA_EARTH_RAD_S * vx, az
    if aux.wind_shear is not None:
        sx, sy, sz = aux.wind_shear
        arx, ary, arz = arx - sx * hdot, ary - sy * hdot, arz - sz * hdot
    return arx, ary, arz


def _mach_rate(y, dy, aux, hdot, m, fm):
    """dM/dt at a step start, gradient-stopped (it only places the step's end). With M = u / a,
    u' = (u . du/dt) / u and a' / a = T' / (2 T) (a = sqrt(1.4 R T), T' = dT/dh h'):
    M' = M (u . du/dt / u^2 - T' / (2 T)) = M (2 T u . du/dt - T' u^2) / (2 T u^2), one
    division."""
    ux, uy, uz = aux.u_vec
    arx, ary, arz = _air_acceleration(y, dy, aux, hdot)
    u_dot_a = ux * arx + uy * ary + uz * arz
    u2 = ux * ux + uy * uy + uz * uz
    temp = aux.temperature_k
    tdot = fm.temperature_rate(aux.alt_m, m) * hdot
    return lax.stop_gradient(aux.mach * (2.0 * temp * u_dot_a - tdot * u2)
                             / _safe(2.0 * temp * u2))


def _height(y, model):
    """Height of the position of state ``y`` [m] (above the sphere, or the ellipsoid)."""
    return height_of(y[:3], model)


def _hermite_max(t0, f0, d0, t1, f1, d1, smooth):
    """Interior maximum of the cubic Hermite interpolant on [t0, t1] (value, time).

    Only where the slope goes from positive to negative and the interval is smooth; else -inf.
    The maximum is at the root in (0, 1) of the interpolant's derivative a s^2 + b s + m0 (in
    the interval's unit time s), which is then the smaller root if a > 0 and the positive one if
    a < 0: in both cases s = 2 m0 / (-b + sqrt(b^2 - 4 a m0)), the form without cancellation
    (and, as a -> 0, the linear root -m0 / b). Closed form, so its derivatives are those of the
    root itself.
    """
    dt = t1 - t0
    m0, m1 = d0 * dt, d1 * dt
    a = 6.0 * (f0 - f1) + 3.0 * (m0 + m1)
    b = 6.0 * (f1 - f0) - 4.0 * m0 - 2.0 * m1
    has = smooth & (m0 > 0) & (m1 < 0) & (dt > 0)
    disc = jnp.where(has, b * b - 4.0 * a * m0, 1.0)
    den = -b + jnp.sqrt(jnp.maximum(disc, 0.0))
    s = jnp.clip(jnp.where(has, 2.0 * m0 / _safe(den), 0.5), 0.0, 1.0)
    s2, s3 = s * s, s * s * s
    val = ((2 * s3 - 3 * s2 + 1) * f0 + (s3 - 2 * s2 + s) * m0 + (-2 * s3 + 3 * s2) * f1
           + (s3 - s2) * m1)
    return jnp.where(has, val, -jnp.inf), t0 + s * dt


def _update_extrema(ext, prev, cur, smooth, active):
    """Fold the interval prev->cur (Hermite interior maximum) and the point cur into ``ext``."""
    def fold(best, best_t, f0, d0, f1, d1, smooth_q):
        v_in, t_in = _hermite_max(prev.t, f0, d0, cur.t, f1, d1, smooth_q)
        cand, cand_t = jnp.where(v_in > f1, v_in, f1), jnp.where(v_in > f1, t_in, cur.t)
        take = active & (cand > best)
        return jnp.where(take, cand, best), jnp.where(take, cand_t, best_t)

    apo, apo_t = fold(ext.apogee_m, ext.apogee_time_s, prev.h, prev.hdot, cur.h, cur.hdot, True)
    vm, vm_t = fold(ext.max_speed_mps, ext.max_speed_time_s, prev.s, prev.sdot, cur.s, cur.sdot,
                    smooth)
    qm, qm_t = fold(ext.max_q_pa, ext.max_q_time_s, prev.q, prev.qdot, cur.q, cur.qdot, smooth)
    return Extrema(apo, apo_t, vm, vm_t, qm, qm_t)


def _time_to_go_s(cur):
    """A cheap upper estimate of the time still to fly from a step point [s], gradient-stopped:
    the ballistic fall from height h with climb rate h' under gravity less the centrifugal
    acceleration of the horizontal inertial speed, g_eff = mu / r^2 - (s^2 - h'^2) / r, so that
    it grows without bound as the speed approaches the circular one; at most TIME_TO_GO_MAX_S
    (g_eff kept above 2 (|h'| + 1 m/s) / TIME_TO_GO_MAX_S for that). Drag is left out (it only
    shortens the flight)."""
    hd, s = lax.stop_gradient(cur.hdot), lax.stop_gradient(cur.s)
    h = jnp.maximum(lax.stop_gradient(cur.h), 0.0)
    r = h + R_EARTH_M
    g_eff = MU_EARTH_M3_S2 / (r * r) - jnp.maximum(s * s - hd * hd, 0.0) / r
    g_eff = jnp.maximum(g_eff, 2.0 * (jnp.abs(hd) + 1.0) / TIME_TO_GO_MAX_S)
    return jnp.minimum((hd + jnp.sqrt(hd * hd + 2.0 * g_eff * h)) / g_eff, TIME_TO_GO_MAX_S)


def _turn_rate(cur, aux, m, mass, y, dy):
    """(turn sigma^4)^(1/5) [1/s] under thrust (0 in coast), gradient-stopped: ``turn`` the
    turn rate of the air-relative velocity u, |u x du/dt| / |u|^2, and sigma = (thrust / m) / |u|
    (see ``TURN_FRACTION``)."""
    ux, uy, uz = (lax.stop_gradient(v) for v in aux.u_vec)
    arx, ary, arz = (lax.stop_gradient(v) for v in _air_acceleration(y, dy, aux, cur.hdot))
    cx, cy, cz = uy * arz - uz * ary, uz * arx - ux * arz, ux * ary - uy * arx
    u2 = _safe(ux * ux + uy * uy + uz * uz)
    turn = jnp.sqrt(cx * cx + cy * cy + cz * cz) / u2
    sigma = lax.stop_gradient(m.thrust_n) / mass / jnp.sqrt(u2)
    s2 = sigma * sigma
    x = turn * s2 * s2
    # a staged vehicle's thrust that does not follow u (on the rail: thrust_n is 0 there; under a
    # guidance table) has no turn-over: the term is left out there
    guidance = getattr(m, "guidance", None)
    if guidance is not None:
        x = jnp.where(guidance[0], 0.0, x)
    return jnp.where(x > 0, vecmath.pow_positive(jnp.where(x > 0, x, 1.0), 0.2), 0.0)


def _time_scale_step(t, cur, aux, m, fraction, model, y, dy):
    """The largest step the flight's own time scales allow [s] (inf in vacuum without thrust).

    The rates (1/s) are: the drag relaxation rate lambda = rho u cd A / m (how fast the drag
    pulls the air speed to its equilibrium; RK4 is unstable beyond lambda dt = 2.785), the rate
    at which the density changes along the climb or sink, |h'| |d ln rho / dh|, and the rate at
    which the thrust acceleration grows as the propellant burns, mdot / m. Each over its own
    fraction (``STEP_FRACTIONS``), summed; and where the drag acceleration D exceeds
    ``DRAG_REF_MPS2`` the rate grows as (D / DRAG_REF_MPS2)^(1/4), so that the local error per
    unit time (about D (rate dt)^4 for RK4) stays bounded as the drag grows; and where D times
    the time still to fly (``_time_to_go_s``) exceeds ``DRAG_TIME_REF_MPS``, as
    (D t_go / DRAG_TIME_REF_MPS)^(1/4) if that is more, so that the landing error the local
    velocity error makes (about that error times the time to go) stays bounded too. Under
    thrust, the rate is at least the turn rate ``_turn_rate`` over ``TURN_FRACTION``. Below
    ``DRAG_LOW_MPS2`` the density-change rate is weighed by (D / DRAG_LOW_MPS2)^(1/4), for the
    same reason: the density's change makes an error only through the drag, so thin air (the
    seed's arc between 120 and 290 km, D from 1e-2 down to 1e-6 m/s^2) holds the steps less
    tightly to its density's time scale; but not below ``DRAG_LOW_FLOOR`` times the Glenn fit's
    rate |h'| |d ln rho_Glenn / dh| at that height, whichever atmosphere is flown. The step is
    ``fraction`` over that rate. Gradient-stopped: the tangents are those of the frozen steps.
    """
    rho, drho, u, half_cda = (lax.stop_gradient(v) for v in (
        aux.rho_kgpm3, aux.drho_dh, aux.u_mps, aux.half_cd_area_m2))
    mass = lax.stop_gradient(m.mass0_kg - m.mass_rate_kgps * t)
    lam = 2.0 * half_cda * rho * u / mass
    # the drag's onset from (near) rest in a coast: the relaxation rate is 2 k u (D = k u^2),
    # 0 at u = 0, but within a step from rest the speed grows by g dt, and with it the rate, to
    # its terminal 2 sqrt(k g): the rates are at least DRAG_ONSET sqrt(k g) over the drag's
    # fraction (under thrust the graded schedule and the turn-over term hold the steps)
    onset = jnp.where(lax.stop_gradient(m.mass_rate_kgps) > 0, 0.0,
                      DRAG_ONSET * jnp.sqrt(half_cda * rho / mass * G_ONSET_MPS2))
    dens = jnp.abs(lax.stop_gradient(cur.hdot) * drho) / jnp.where(rho > 0, rho, 1.0)
    burn = lax.stop_gradient(m.mass_rate_kgps) / mass
    f_drag, f_dens, f_burn = STEP_FRACTIONS
    canopy = getattr(m, "canopy", None)
    if canopy is not None:  # settled under a canopy: quasi-steady, steps from RK4's stability
        half, t_full = (lax.stop_gradient(v) for v in canopy)
        settled = (half > 0) & (lam * (t - t_full) > canopies.CANOPY_SETTLE)
        f_drag = jnp.where(settled, canopies.CANOPY_STEP_FRACTION, f_drag)
    drag_4 = jnp.sqrt(jnp.sqrt(0.5 * lam * u))  # D^(1/4)
    # the floor's rate: the Glenn fit's at this height and climb rate (flying the Glenn fit, its
    # own rate, already at hand)
    glenn = (dens if model.atmosphere == "glenn" else jnp.abs(
        lax.stop_gradient(cur.hdot) * glenn_log_density_rate(lax.stop_gradient(cur.h))))
    dens = jnp.maximum(dens * jnp.clip(drag_4 * DRAG_LOW_MPS2 ** -0.25, 0.0, 1.0),
                       DRAG_LOW_FLOOR * glenn)
    rate = jnp.maximum(lam / f_drag + dens / f_dens + burn / f_burn, onset / f_drag)
    rate = jnp.maximum(rate, _turn_rate(cur, aux, m, mass, y, dy) / TURN_FRACTION)
    # D^(1/4) over the larger of DRAG_REF_MPS2^(1/4) and (DRAG_TIME_REF_MPS / t_go)^(1/4)
    weight = jnp.maximum(DRAG_REF_MPS2 ** -0.25,
                         jnp.sqrt(jnp.sqrt(_time_to_go_s(cur) / DRAG_TIME_REF_MPS)))
    rate = lax.stop_gradient(rate * jnp.maximum(1.0, drag_4 * weight))
    return jnp.where(rate > 0, fraction / jnp.where(rate > 0, rate, 1.0), jnp.inf)


# RK4's stages after k1: k_i at t + c_i dt, y + c_i dt k_(i-1); step dt (k1 + sum w_i k_i) / 6.
_STAGE_C = (0.5, 0.5, 1.0)
_STAGE_W = (2.0, 2.0, 1.0)


def _rk4(t, y, k1, dt, m, fm, stage_loop=False):
    """One RK4 step from k1. ``stage_loop`` (static) runs the three later stages as a rolled
    loop: the same arithmetic in the same order (bit-identical results), but XLA then keeps each
    stage's derivative in memory instead of fusing the whole step into every state component.
    Without tangents that costs time; under forward-mode differentiation it saves much more, as
    the fused tangent of the step is no longer recomputed for each of the six components."""
    def stage(c, w, k, acc):
        cdt = c * dt
        k = fm.rhs(t + cdt, _add(y, k, cdt), m)[0]
        return k, tuple(a + w * b for a, b in zip(acc, k))

    k, acc = k1, k1
    if stage_loop:
        c_arr, w_arr = (jnp.asarray(v, dt.dtype) for v in (_STAGE_C, _STAGE_W))
        k, acc = lax.fori_loop(0, len(_STAGE_C),
                               lambda i, ka: stage(c_arr[i], w_arr[i], *ka), (k, acc))
    else:
        for c, w in zip(_STAGE_C, _STAGE_W):
            k, acc = stage(c, w, k, acc)
    return tuple(yi + dt / 6.0 * a for yi, a in zip(y, acc))


def _captured_burnout(c):
    """``c.burnout_y`` with the current state taken in when the last step ended at burnout."""
    return tuple(jnp.where(c.burn_pending, a, b) for a, b in zip(c.y, c.burnout_y))


def _events(fm, cfg):
    """The flight's events: the model's, then the solver's own (the horizon, an end)."""
    return fm.events + (Event("horizon", TIME, SMOOTH, fixed_levels(hi=cfg.max_flight_time_s),
                              end=lambda _t, _y: NO_IMPACT),)


def _schedule(c, cur, hddot, powered, fm, cfg, step_scale, rail=None):
    """The scheduled step end: the powered grid point (graded, from the burnout time) or the
    coast step's end (the long one where the step stays high); on a rail (``rail``: the
    model's ``on_rail``) RAIL_STEP_S on.
    Returns (t_target, n_eff)."""
    n_eff = cfg.powered_steps / step_scale  # powered grid points (800 at half steps)
    frac = jnp.minimum(c.k + 1, n_eff).astype(c.t.dtype) / n_eff
    du = cfg.upper_coast_step_s * step_scale
    upper = ((cur.h > cfg.upper_altitude_m)
             & (cur.h + cur.hdot * du + 0.5 * hddot * du * du > cfg.upper_altitude_m))
    dt_coast = jnp.where(upper, du, cfg.coast_step_s * step_scale)
    graded = vecmath.pow_positive(frac, cfg.grading_exponent)  # (k / n)^p, exactly 1 at n
    origin, length = fm.grid(c.t)
    t_burn = length * graded if origin is None else origin + length * graded
    t_end = jnp.where(powered, t_burn, c.t + dt_coast)
    if rail is not None:  # on a rail: no turn-over to resolve, the grid is skipped (see step);
        # at rest before the lift-off (a TIME event) one step
        dt_rail = jnp.where(fm.at_rest(c.t), cfg.coast_step_s, RAIL_STEP_S) * step_scale
        t_end = jnp.where(rail, c.t + dt_rail, t_end)
    return t_end, n_eff


def _grid_index(t, fm, cfg, n_eff):
    """The powered grid's index k at time ``t``: its next point (k + 1) is the first after
    ``t`` (for a step that skipped points: the rail's)."""
    origin, length = fm.grid(t)
    x = jnp.clip((t - origin) / jnp.where(length > 0, length, 1.0), 0.0, 1.0)
    p = cfg.grading_exponent
    k = jnp.floor(n_eff * vecmath.pow_positive(x, 1.0 / p))
    k = jnp.where(origin + length * vecmath.pow_positive(jnp.minimum(k + 1.0, n_eff) / n_eff, p)
                  <= t, k + 1.0, k)
    return lax.stop_gradient(jnp.clip(k, 0.0, n_eff - 1.0)).astype(jnp.int32)


def _height_jerk(c, cur, hddot, smooth_h):
    """h''' at the step start, from h' at the last step start (the quadratic in time through h'
    and h'' here and h' there), for a cubic crossing prediction: the quadratic alone misplaced
    re-entry crossings by centimetres. Zero across a jump of the acceleration (an atmosphere
    piece's bound, where the density may jump, or burnout); a wind node or a cd(Mach) node is a
    kink in the drag's rate, not a jump in the drag, so h'' is continuous across it and the
    estimate holds. Without it, every step that followed a node crossing predicted the next node
    from the quadratic, fell centimetres short, and took a second step of microseconds."""
    dt_last = c.t - c.prev.t
    h_last = smooth_h & (dt_last > 0)
    dth = jnp.where(h_last, dt_last, 1.0)
    return lax.stop_gradient(jnp.where(
        h_last, 2.0 * (c.prev.hdot - cur.hdot + hddot * dth) / (dth * dth), 0.0))


def step(c, fm, cfg, extrema=True, step_scale=1.0, stage_loop=False):
    """One RK4 step (cut on an event when one is predicted inside it). A no-op once landed.

    ``fm``: the flight's ``dynamics.FlightModel``. ``extrema=False`` (static) skips the tracking
    of apogee, speed and dynamic pressure maxima: the carry's ``ext`` then stays at its launch
    values (for landing-point-only uses such as targeting, where it saves the work and, under
    ``jacfwd``, the tangents of the extrema). ``stage_loop`` (static): the RK4 stages as a rolled
    loop (see ``_rk4``; for forward-mode derivatives).
    """
    active = c.status == FLYING
    model = cfg.model
    mstate = c.mstate
    if mstate is not None:  # the model's state at the step's start (a canopy's trigger)
        mstate = fm.advance_state(mstate, c.t, c.pieces, _climb_rate(c, model))
        fm = fm.bind(mstate)
    if c.tpiece is not None:
        fm = fm.at_piece(c.tpiece, c.t)
    events = _events(fm, cfg)
    # Capture the burnout state one iteration late, so the select reads only carry values.
    burnout_y = _captured_burnout(c)
    powered = fm.powered(c.t)
    m = fm.mode(c.pieces, powered, c.t)
    k1, aux = fm.rhs(c.t, c.y, m)
    # h'' at the step start, for the event and schedule predictions h + h' tau + h'' tau^2 / 2.
    cur, hddot = _point(c.t, c.y, k1, aux, model)
    ext = _update_extrema(c.ext, c.prev, cur, c.smooth[1] if c.smooth[1] is not None
                          else c.smooth[0], active) if extrema else c.ext
    # The energy check holds in still air only (a wind can do work on the vehicle).
    energy = None if fm.wind else fm.energy(c.y, aux)
    coasting = ~fm.before_last_burnout(c.t)
    energy_rose = False if fm.wind else coasting & (energy - c.energy_min > ENERGY_GAIN_TOL_JPKG)

    # The events at the start: their levels, the start-known pieces (Mach, climb) refreshed.
    values = {MACH: aux.mach, CLIMB: cur.hdot, **fm.start_values(c.t, m, aux)}
    start = locate.at_start(events, c.pieces, c.t, values, c.aim,
                            c.aims)
    if start.ended is not None:  # a start-known end reached: this step is a no-op
        ended = jnp.where(active, start.ended, FLYING)
        active = active & (ended == FLYING)

    hjerk = _height_jerk(c, cur, hddot, locate.smooth_upto(c.smooth, JUMP_ACCELERATION))
    # Hermite maxima and the Mach prediction need no change of the air-relative acceleration.
    smooth_last = locate.smooth_upto(c.smooth, JUMP_AIR_RATE) & (c.t - c.prev.t > 0)
    if MACH in start.changed:  # M' jumps where the wind's shear or the temperature's lapse does
        smooth_last = smooth_last & ~start.changed[MACH]

    # The scheduled step, its end moved onto the next time event (burnout, the horizon): the
    # step then ends on it exactly.
    # On a rail the direction is held: the graded grid's fine first steps (which resolve the
    # turn-over of a launch at speed) are not needed there; the steps are RAIL_STEP_S, or shorter
    # where the time scales or the events (the thrust curve's points, lift-off, the rail's end)
    # bound them.
    rail = fm.on_rail(c.pieces)
    t_grid, n_eff = _schedule(c, cur, hddot, powered, fm, cfg, step_scale, rail)
    t_target = locate.next_time(events, start.levels, t_grid)
    dt_sched = t_target - c.t

    # The flight's own time scales cap the step: the drag relaxation rate lambda = rho u cd A / m
    # (how fast the drag pulls the air speed to its equilibrium; RK4 is unstable beyond
    # lambda dt = 2.785) plus the rate at which the density changes along the climb or sink,
    # |h'| |d ln rho / dh|. The cap is a function of the state alone, with its derivative
    # stopped (the tangents are those of the frozen step sizes).
    dt_cap = _time_scale_step(c.t, cur, aux, m, cfg.time_scale_fraction * step_scale, model,
                              c.y, k1)
    cut = dt_cap < dt_sched
    dt_free = jnp.where(cut, dt_cap, dt_sched)

    # Each quantity's crossing of its levels within the step; the first one cuts it.
    derivs = {HEIGHT: (cur.h, cur.hdot, hddot, hjerk)}
    if MACH in c.aim:
        derivs[MACH] = _mach_derivatives(c, k1, aux, cur, m, fm, smooth_last)
    if CLIMB in c.aim:
        # live h' and h'': the crossing time's tangent is the implicit one, -(h')' / h'' (a
        # canopy's apogee trigger moves with the flight; only canopies declare CLIMB events)
        derivs[CLIMB] = (cur.hdot, hddot, hjerk)
    derivs.update(fm.start_derivatives(c.t, m, aux, cur.hdot))
    loc = locate.locate(events, start.levels, derivs, dt_free,
                        cfg.locate_events & (start.aims < MAX_AIMS))
    if rail is not None:
        # The rail's end is approached, not aimed at from afar: a crossing predicted more than
        # RAIL_APPROACH_S ahead ends the step at RAIL_APPROACH_FRACTION of its predicted time,
        # as a cut step (no aim). Over the long steps a rail allows, the cubic (its jerk from the
        # last step) misplaced the end of a thrust curve's ramp by a fifth of the step, and a
        # step that overshoots the end flies the rail's constraint past it.
        approach = rail & loc.event & (loc.tau > RAIL_APPROACH_S)
        loc = loc._replace(event=loc.event & ~approach,
                           took={q: f & ~approach for q, f in loc.took.items()})
        dt_free = jnp.where(approach, RAIL_APPROACH_FRACTION * loc.tau, dt_free)
        cut = cut | approach
    dt = jnp.where(loc.event, loc.tau, dt_free)

    y_new = _rk4(c.t, c.y, k1, dt, m, fm, stage_loop)
    t_new = jnp.where(loc.event | cut, c.t + dt, t_target)
    k_new = jnp.where(powered & ~loc.event & ~cut & ~(t_target < t_grid), c.k + 1, c.k)
    if rail is not None:
        k_new = jnp.where(rail & powered, _grid_index(t_new, fm, cfg, n_eff), k_new)

    # What the new state has passed: the carried pieces, the ends, the changes.
    after = locate.after_step(events, start.levels, loc, start.pieces, c.t, t_new, y_new,
                              _height(y_new, model), cur.hdot)
    status = jnp.where(energy_rose, INACCURATE, after.status)
    if rail is not None:  # moving back down the rail: it comes to rest there
        stop = fm.rail_stop(t_new, y_new, after.pieces)
        status = jnp.where((status == FLYING) & rail, stop, status)
    # One reduction over the new state (finite iff every component is; no overflow at these scales).
    status = jnp.where(jnp.isfinite(sum(y_new)), status, NONFINITE)
    burn = after.time_crossed["burnout"]
    if "stages" in after.time_crossed:  # each burn's grid starts afresh
        k_new = jnp.where(after.time_crossed["stages"], 0, k_new)

    # Each output is selected with ``active`` alone (a carry value), so XLA's fusions of the
    # selects read only their own new and old arrays instead of re-deriving shared decisions.
    def sel(new, old):
        return jnp.where(active, new, old)

    status = sel(status, c.status)
    if start.ended is not None:
        status = jnp.where(ended != FLYING, ended, status)
    return Carry(
        t=sel(t_new, c.t),
        y=tuple(sel(a, b) for a, b in zip(y_new, c.y)),
        pieces=tuple(None if p is None else sel(p, q) for p, q in zip(after.pieces, c.pieces)),
        aim={q: sel(a, c.aim[q]).astype(jnp.int32)
             for q, a in locate.aims_after(loc, c.aim).items()},
        last={q: sel(aux.mach, v) for q, v in c.last.items()},
        k=sel(k_new, c.k),
        status=status.astype(jnp.int32),
        n_steps=c.n_steps + active.astype(jnp.int32),
        aims=sel(jnp.where(after.aims_open, start.aims + 1, 0), c.aims).astype(jnp.int32),
        smooth=tuple(None if f is None else sel(f, g) for f, g in zip(after.smooth, c.smooth)),
        prev=(Point(*(sel(a, b) for a, b in zip(cur, c.prev))) if extrema
              else c.prev._replace(t=sel(cur.t, c.prev.t), hdot=sel(cur.hdot, c.prev.hdot))),
        ext=ext,
        burnout_y=burnout_y,
        burn_pending=active & burn,
        energy_min=(c.energy_min if fm.wind else sel(
            jnp.where(coasting, jnp.minimum(c.energy_min, energy), jnp.inf), c.energy_min)),
        mstate=None if mstate is None else jax.tree_util.tree_map(sel, mstate, c.mstate),
        captured=_capture(c, fm),
        tpiece=None if c.tpiece is None else sel(fm.next_piece(t_new), c.tpiece),
    )


def _climb_rate(c, model):
    """The height rate at a step's start, nudged by the last step's aim at h' = 0 (as the CLIMB
    events' pieces are: ``locate.at_start``), gradient-stopped."""
    y = tuple(lax.stop_gradient(v) for v in c.y)
    hdot = height_rate(y[:3], y[3:], model)
    if CLIMB in c.aim:
        hdot = hdot + c.aim[CLIMB].astype(hdot.dtype) * locate.CLIMB_TOL_MPS
    return hdot


def _capture(c, fm):
    """``Carry.captured`` with the state at each capture time taken in: every one is a schedule
    time, so the step that reaches it ends on it, and the next step starts there (taken one
    iteration late, so that the select reads carry values only, as the burnout state is; XLA
    fused the whole step into each state component's select when it read the step's end; the
    last one is taken by ``finish``)."""
    out = []
    for t_cap, (got, y_cap) in zip(fm.capture_times(), c.captured):
        hit = ~got & (c.t >= t_cap)
        out.append((got | hit, tuple(jnp.where(hit, a, b) for a, b in zip(c.y, y_cap))))
    return tuple(out)


def _mach_derivatives(c, k1, aux, cur, m, fm, smooth_last):
    """(M, M', M'') at a step start, gradient-stopped: M'' from M at the last step start (the
    quadratic through M there and M, M' here), zero across a change of M'."""
    dt_last = c.t - c.prev.t
    dtl = jnp.where(smooth_last, dt_last, 1.0)
    mdot = _mach_rate(c.y, k1, aux, cur.hdot, m, fm)
    mach0 = lax.stop_gradient(aux.mach)
    mddot = lax.stop_gradient(jnp.where(
        smooth_last, 2.0 * (c.last[MACH] - mach0 + mdot * dtl) / (dtl * dtl), 0.0))
    return mach0, mdot, mddot


def initial_carry(y0, fm, cfg, t0=None):
    """Carry at lift-off (or at ``t0``, a body's separation) for the ECI state ``y0``
    (6-tuple)."""
    model = cfg.model
    dtype = jnp.result_type(*y0)
    y0 = tuple(jnp.asarray(v, dtype) for v in y0)
    t0 = jnp.zeros((), dtype) if t0 is None else jnp.asarray(t0, dtype)
    h0 = _height(y0, model)
    events = fm.events
    pieces = [e.piece_of(h0) if e.on == HEIGHT and e.piece_of is not None else None
              for e in events]
    m0 = fm.mode(pieces, fm.powered(t0), t0)
    k1, aux = fm.rhs(t0, y0, m0)
    p0, _ = _point(t0, y0, k1, aux, model)
    ext = Extrema(p0.h, t0, p0.s, t0, p0.q, t0)
    start_values = {MACH: aux.mach, CLIMB: p0.hdot, **fm.start_values(t0, m0, aux)}
    start_q = [q for q in locate.START_KNOWN if any(e.on == q for e in events)]
    pieces = [e.levels(start_values[e.on])[0] if e.on in start_q else p
              for p, e in zip(pieces, events)]
    smooth = locate.initial_smooth(_events(fm, cfg))
    return Carry(t=t0, y=y0, pieces=tuple(pieces),
                 aim={q: jnp.asarray(0, jnp.int32) for q in start_q},
                 last={MACH: aux.mach} if MACH in start_q else {},
                 k=jnp.asarray(0, jnp.int32),
                 status=jnp.asarray(FLYING, jnp.int32),
                 n_steps=jnp.asarray(0, jnp.int32), smooth=smooth,
                 aims=jnp.asarray(0, jnp.int32), prev=p0, ext=ext,
                 burnout_y=y0, burn_pending=jnp.asarray(False),
                 energy_min=jnp.asarray(jnp.inf, dtype), mstate=fm.initial_state(),
                 captured=tuple((jnp.asarray(False), y0) for _ in fm.capture_times()),
                 tpiece=fm.time_piece(t0))


def run(y0, ph, cfg, *, early_exit=True, history=False, n_max=None, extrema=True,
        step_scale=1.0, stage_loop=False, fm=None, t0=None, alive=None):
    """Integrate to impact or the horizon.

    Args:
      y0: initial ECI state, 6-tuple [m, m/s].
      ph: ``dynamics.Physics`` of the flight.
      cfg: ``params.SolverConfig`` (static; ``cfg.model`` the models).
      early_exit: stop as soon as the flight (under vmap: every flight) has ended, in blocks of
        ``BLOCK_STEPS`` (a ``while_loop``; forward-mode differentiable). False runs the full
        static length in ``lax.scan``, which reverse mode (``jax.grad``) needs.
      history: also return per-step (t, y, pieces, powered, status, n_steps, mstate) arrays of
        length ``n_max``: the state after each step, the carried pieces (``Carry.pieces``),
        whether that step was powered, and the model's state it flew in (``Carry.mstate``).
      n_max: static number of iterations; default ``max_steps(cfg)``.
      extrema: track the maxima (see ``step``).
      stage_loop: the RK4 stages as a rolled loop (see ``step``): the same results, cheaper
        forward-mode derivatives, a dearer plain flight.
      fm: the flight's model with its events (default ``FlightModel(ph, cfg.model)``; a
        subclass may declare more events).
      t0: the start time (default 0: lift-off; a spent stage's separation).
      alive: None, or a bool: False starts the flight as already ended (a body that never
        separated; its status then reads STEP_LIMIT and its values are not to be used).
    Returns:
      (final Carry, history or None).
    """
    n_max = max_steps(cfg) if n_max is None else int(n_max)
    fm = flight_model(ph, cfg.model) if fm is None else fm
    c0 = initial_carry(y0, fm, cfg, t0)
    if alive is not None:
        c0 = c0._replace(status=jnp.where(alive, FLYING, STEP_LIMIT).astype(jnp.int32))

    def body(c, _):
        was_powered = fm.powered(c.t)
        c = step(c, fm, cfg, extrema, step_scale, stage_loop)
        out = None
        if history:
            out = (c.t, c.y, c.pieces, was_powered, c.status, c.n_steps, c.mstate)
        return c, out

    if history or not early_exit:
        return lax.scan(body, c0, None, length=n_max)

    budget = -(-n_max // BLOCK_STEPS) * BLOCK_STEPS  # whole blocks
    # the model's phases (``FlightModel.phases``) one after the other, each in blocks until its
    # condition fails at a block's end (under vmap: for every flight), the budget shared
    state = (jnp.asarray(0), c0)
    for fm_k, in_phase in fm.phases():
        def cond(state, in_phase=in_phase):
            i, c = state
            go = (i < budget) & (c.status == FLYING)
            return go if in_phase is None else go & in_phase(c.pieces)

        def block(state, fm_k=fm_k, n=BLOCK_STEPS if in_phase is None else PHASE_BLOCK_STEPS):
            i, c = state
            c, _ = lax.scan(lambda c, _: (step(c, fm_k, cfg, extrema, step_scale, stage_loop),
                                          None), c, None, length=n)
            return i + n, c

        state = lax.while_loop(cond, block, state)
    return state[1], None


def finish(c, ph, cfg, extrema=True, step_scale=1.0, fm=None):
    """Close the last interval of the extrema and put the landing state on h = 0.

    Returns (carry with final extrema, t_land, r_land (3-tuple), v_land (3-tuple)).
    """
    model = cfg.model
    fm = flight_model(ph, model) if fm is None else fm
    fm = fm.bind(c.mstate)
    powered = fm.powered(c.t)
    k1, aux = fm.rhs(c.t, c.y, fm.mode(c.pieces, powered, c.t))
    cur, hddot = _point(c.t, c.y, k1, aux, model)
    smooth = c.smooth[1] if c.smooth[1] is not None else c.smooth[0]
    ext = _update_extrema(c.ext, c.prev, cur, smooth, True) if extrema else c.ext
    burnout_y = _captured_burnout(c)
    # The energy check over the last step too (it ended on the ground or at the horizon).
    rose = (False if fm.wind else
            ~fm.before_last_burnout(c.t)
            & (fm.energy(c.y, aux) - c.energy_min > ENERGY_GAIN_TOL_JPKG))
    impact = (c.status == LANDED) | (c.status == IMPACT_POWERED)
    g = fm.ground_height_m
    h_rel = cur.h if isinstance(g, float) and g == 0.0 else cur.h - g
    dt = jnp.where(impact & (cur.hdot < 0), -h_rel / _safe(cur.hdot), 0.0)
    if fm.on_rail(c.pieces) is not None:
        # a vehicle that came to rest on its rail after the lift-off (``rail_stop``): the end
        # moved back onto the stop, h' = 0 (a last linear correction of h')
        stopped = (c.status == NO_LIFTOFF) & (cur.hdot < -RAIL_BACK_MPS) & (hddot < 0)
        dt = jnp.where(stopped, -cur.hdot / _safe(hddot), dt)
    r_land = tuple(c.y[i] + dt * c.y[i + 3] for i in range(3))
    v_land = tuple(c.y[i + 3] + dt * k1[i + 3] for i in range(3))
    status = jnp.where(c.status == FLYING, STEP_LIMIT, c.status)
    status = jnp.where(rose & (status != NONFINITE), INACCURATE, status)
    c = c._replace(ext=ext, burnout_y=burnout_y, burn_pending=jnp.zeros_like(c.burn_pending),
                   status=status.astype(jnp.int32), captured=_capture(c, fm))
    return c, c.t + dt, r_land, v_land
