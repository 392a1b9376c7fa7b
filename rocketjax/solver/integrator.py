"""Fixed-step RK4 with located events, one RK4 step per iteration, in ``lax.scan``/``while_loop``.

Written for one trajectory; vmap it at the outside. Every step size is a deterministic function of
the flight's own state (no rejected steps), so a batch stays in lockstep and every flight's result
is the same whatever batch it flies in. The step is the shortest of:

* the schedule: while powered, ``powered_steps`` grid points graded as t_k = t_b (k / n)^p, so
  burnout t_b lies on the grid exactly and the first steps resolve the turn-over at lift-off; in
  coast, ``coast_step_s``, or ``upper_coast_step_s`` where the step stays above
  ``upper_altitude_m``;
* the time-scale cap (``_time_scale_step``): a fraction of the flight's shortest time scale, from
  the drag relaxation rate rho u cd A / m, the rate at which the density changes along the climb or
  sink, and (powered) the rate at which the propellant burns; it shrinks further where the drag
  acceleration is large. A powered step cut short leaves its grid point to the next step;
* the next event: before each step the time to the next layer boundary (11 km, 25 km, up or down)
  or to the ground is predicted from h, h', h'' and h''' (the cubic solved by Newton) and a step
  that would cross is cut to end on it. The atmosphere layer and the thrust switch are carried as
  modes and change only at step ends, so no RK4 stage ever sees the other side of a discontinuity,
  and an aim that falls a little short or long only extends one smooth layer formula over that
  sliver. Impact ends the flight; the landing state is moved onto h = 0 by a last linear
  correction.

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
from rocketjax.core.constants import OMEGA_EARTH_RAD_S, R_EARTH_M
from rocketjax.core.status import (  # noqa: F401  (re-exported: integrator.LANDED etc.)
    FLYING,
    IMPACT_POWERED,
    INACCURATE,
    LANDED,
    NO_IMPACT,
    NONFINITE,
    STATUS_NAMES,
    STEP_LIMIT,
)
from rocketjax.model import geodesy
from rocketjax.model.atmosphere import log_density_rate as glenn_log_density_rate
from rocketjax.model.dynamics import (
    atm_piece_bounds,
    atm_piece_of,
    atm_temperature_rate,
    has_mach_table,
    has_wind,
    mach_bounds_at,
    mode,
    rhs_mode,
    rotating_energy,
    wind_piece_bounds,
    wind_piece_of,
)

MAX_AIMS = 4  # consecutive event-cut steps after which the scheduled step is taken instead

EVENT_TOL_M = 1e-3  # an aimed step ending this close to its level counts as on it [m]
MACH_TOL = 1e-6  # the same for a cd(Mach) node [-]
WIND_AIM_TOL_S = 1e-4  # the same for a wind node, in time: EVENT_TOL_M or |h'| times this
EVENT_SLACK_STEPS = 48  # iterations reserved for event steps beyond the schedule
BUDGET_STEP_S = 1.0  # the iteration budget allows coast steps this short on average [s]
# Early-exit granularity of the while-loop driver (see run): a batch flies until its last flight
# ends, rounded up to whole blocks. 64 rounded the seed footprint's 645 steps up to 704; 16 costs
# no measurable overhead per step on one device and is the fastest on two (8 was slower there).
BLOCK_STEPS = 16
NO_BURN_K = 2**30  # powered-step counter of a flight without a burn (never below the grid size)
# Fractions of the drag relaxation, density-change and burn time scales that one step may span
# (see _time_scale_step), and the drag acceleration above which steps shrink further [m/s^2].
STEP_FRACTIONS = (0.125, 0.25, 0.05)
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
# In an unpowered coast through still air the rotating-frame energy |v_rel|^2/2 - mu/r -
# (omega rho_axis)^2/2 can only fall (drag does negative work, Coriolis none). A rise above its
# lowest value since burnout by more than this means the integration has failed: the flight
# stops with status INACCURATE [J/kg].
ENERGY_GAIN_TOL_JPKG = 1.0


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
    layer: jax.Array  # int32 atmosphere mode (its piece: layer or row interval)
    wpiece: jax.Array  # int32 wind mode (its piece between nodes), or None without wind
    mlo: jax.Array  # the lower Mach bound of the last step's cd(Mach) piece (which identifies
    #                 the piece: -inf below the first node), or None without a cd(Mach) table
    maim: jax.Array  # int32 +1 / -1: the last step aimed at its upper / lower Mach node; else 0
    mach_last: float  # Mach number at the last step start (None without a table)
    k: jax.Array  # int32 powered steps done; powered while k < powered_steps
    status: jax.Array  # int32
    n_steps: jax.Array  # int32 RK4 steps taken
    smooth: jax.Array  # bool: no mode change at the last step end
    hsmooth: jax.Array  # bool: no atmosphere or thrust change at the last step end (h'' is
    #                     continuous across a wind node); None without wind (then = smooth)
    aims: jax.Array  # int32 consecutive event-cut steps (a guard against Zeno stepping)
    prev: Point
    ext: Extrema
    burnout_y: tuple  # state at burnout, captured at the start of the step after it
    burn_pending: jax.Array  # bool: the last step ended at burnout
    energy_min: float  # lowest rotating-frame energy since burnout (inf while powered) [J/kg]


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


def _mach_rate(y, dy, aux, hdot, m, model):
    """dM/dt at a step start, gradient-stopped (it only places the step's end). With M = u / a,
    u' = (u . du/dt) / u and a' / a = T' / (2 T) (a = sqrt(1.4 R T), T' = dT/dh h'):
    M' = M (u . du/dt / u^2 - T' / (2 T)) = M (2 T u . du/dt - T' u^2) / (2 T u^2), one
    division."""
    ux, uy, uz = aux.u_vec
    arx, ary, arz = _air_acceleration(y, dy, aux, hdot)
    u_dot_a = ux * arx + uy * ary + uz * arz
    u2 = ux * ux + uy * uy + uz * uz
    temp = aux.temperature_k
    tdot = atm_temperature_rate(aux.alt_m, m.atm, model) * hdot
    return lax.stop_gradient(aux.mach * (2.0 * temp * u_dot_a - tdot * u2)
                             / _safe(2.0 * temp * u2))


def _time_to_quadratic_level(d, v, a, dt):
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


def _height(y, model):
    """Height of the position of state ``y`` [m] (above the sphere, or the ellipsoid)."""
    x, yy, z = y[0], y[1], y[2]
    if model.earth == "wgs84":
        return geodesy.geodetic_height_m((x, yy, z))
    return jnp.sqrt(x * x + yy * yy + z * z) - R_EARTH_M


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


def _time_to_level(d, v, a, j, dt):
    """First tau in (0, dt] with v tau + a tau^2 / 2 + j tau^3 / 6 = d (a crossing predicted
    within the step from the altitude's first three time derivatives).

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
    root = (-v_ + jnp.sign(d_) * jnp.sqrt(jnp.where(away, disc, 0.0))) / _safe(a_)
    tau = jnp.where(away, jnp.clip(root, 0.0, dt_), tau)
    for _ in range(3):
        tau = newton(tau, d_, v_, a_, j_, dt_)
    return newton(tau, d, v, a, j, dt)


def _time_scale_step(t, cur, aux, m, fraction, model):
    """The largest step the flight's own time scales allow [s] (inf in vacuum without thrust).

    The rates (1/s) are: the drag relaxation rate lambda = rho u cd A / m (how fast the drag
    pulls the air speed to its equilibrium; RK4 is unstable beyond lambda dt = 2.785), the rate
    at which the density changes along the climb or sink, |h'| |d ln rho / dh|, and the rate at
    which the thrust acceleration grows as the propellant burns, mdot / m. Each over its own
    fraction (``STEP_FRACTIONS``), summed; and where the drag acceleration D exceeds
    ``DRAG_REF_MPS2`` the rate grows as (D / DRAG_REF_MPS2)^(1/4), so that the local error per
    unit time (about D (rate dt)^4 for RK4) stays bounded as the drag grows. Below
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
    dens = jnp.abs(lax.stop_gradient(cur.hdot) * drho) / jnp.where(rho > 0, rho, 1.0)
    burn = lax.stop_gradient(m.mass_rate_kgps) / mass
    f_drag, f_dens, f_burn = STEP_FRACTIONS
    drag_4 = jnp.sqrt(jnp.sqrt(0.5 * lam * u))  # D^(1/4)
    # the floor's rate: the Glenn fit's at this height and climb rate (flying the Glenn fit, its
    # own rate, already at hand)
    glenn = (dens if model.atmosphere == "glenn" else jnp.abs(
        lax.stop_gradient(cur.hdot) * glenn_log_density_rate(lax.stop_gradient(cur.h))))
    dens = jnp.maximum(dens * jnp.clip(drag_4 * DRAG_LOW_MPS2 ** -0.25, 0.0, 1.0),
                       DRAG_LOW_FLOOR * glenn)
    rate = lam / f_drag + dens / f_dens + burn / f_burn
    rate = lax.stop_gradient(rate * jnp.maximum(1.0, drag_4 * DRAG_REF_MPS2 ** -0.25))
    return jnp.where(rate > 0, fraction / jnp.where(rate > 0, rate, 1.0), jnp.inf)


# RK4's stages after k1: k_i at t + c_i dt, y + c_i dt k_(i-1); step dt (k1 + sum w_i k_i) / 6.
_STAGE_C = (0.5, 0.5, 1.0)
_STAGE_W = (2.0, 2.0, 1.0)


def _rk4(t, y, k1, dt, m, ph, model, stage_loop=False):
    """One RK4 step from k1. ``stage_loop`` (static) runs the three later stages as a rolled
    loop: the same arithmetic in the same order (bit-identical results), but XLA then keeps each
    stage's derivative in memory instead of fusing the whole step into every state component.
    Without tangents that costs time; under forward-mode differentiation it saves much more, as
    the fused tangent of the step is no longer recomputed for each of the six components."""
    def stage(c, w, k, acc):
        cdt = c * dt
        k = rhs_mode(t + cdt, _add(y, k, cdt), m, ph, model)[0]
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


def _piece_update(piece, lo_p, hi_p, lo, hi, h_new, event, ev_lo, ev_hi, aim_tol=EVENT_TOL_M):
    """A piece index after a step: up or down by one where the new height is past one of its
    bounds (within ``aim_tol`` of it for a step aimed at that bound, beyond it by EVENT_TOL_M
    else)."""
    tol = EVENT_TOL_M
    go_up = jnp.where(event & ev_hi & (hi_p == hi), h_new > hi_p - aim_tol, h_new > hi_p + tol)
    go_down = jnp.where(event & ev_lo & (lo_p == lo), h_new < lo_p + aim_tol,
                        h_new < lo_p - tol)
    return (piece + go_up.astype(jnp.int32) - go_down.astype(jnp.int32)).astype(jnp.int32)


def _captured_burnout(c):
    """``c.burnout_y`` with the current state taken in when the last step ended at burnout."""
    return tuple(jnp.where(c.burn_pending, a, b) for a, b in zip(c.y, c.burnout_y))


def step(c, ph, cfg, extrema=True, step_scale=1.0, stage_loop=False):
    """One RK4 step (cut on an event when one is predicted inside it). A no-op once landed.

    ``extrema=False`` (static) skips the tracking of apogee, speed and dynamic pressure maxima:
    the carry's ``ext`` then stays at its launch values (for landing-point-only uses such as
    targeting, where it saves the work and, under ``jacfwd``, the tangents of the extrema).
    ``stage_loop`` (static): the RK4 stages as a rolled loop (see ``_rk4``; for forward-mode
    derivatives).
    """
    active = c.status == FLYING
    n_pow = cfg.powered_steps
    # Capture the burnout state one iteration late, so the select reads only carry values.
    burnout_y = _captured_burnout(c)
    powered = c.k < n_pow / step_scale
    model = cfg.model
    wind = has_wind(ph)
    mach = has_mach_table(ph)
    # cd(Mach) comes from the whole table at k1 and at every stage; its piece (decided here)
    # only places the next node crossing, so that a step ends on every node it crosses.
    m = mode(c.layer, powered, ph, model, c.wpiece)
    k1, aux = rhs_mode(c.t, c.y, m, ph, model)
    aims = c.aims
    if mach:
        # the node the last step aimed at counts as crossed within MACH_TOL
        mlo, mhi = mach_bounds_at(aux.mach + c.maim.astype(aux.mach.dtype) * MACH_TOL, ph)
        aims = jnp.where((c.maim != 0) & (mlo != c.mlo), 0, aims)  # that aim succeeded
    # h'' at the step start, for the event and schedule predictions h + h' tau + h'' tau^2 / 2.
    cur, hddot = _point(c.t, c.y, k1, aux, model)
    ext = _update_extrema(c.ext, c.prev, cur, c.smooth, active) if extrema else c.ext
    # The energy check holds in still air only (a wind can do work on the vehicle).
    energy = None if wind else rotating_energy(c.y, aux, model)
    energy_rose = False if wind else ~powered & (energy - c.energy_min > ENERGY_GAIN_TOL_JPKG)

    # The third derivative, from h' at the last step start (the quadratic in time through h' and
    # h'' here and h' there), for a cubic crossing prediction: the quadratic alone misplaced
    # re-entry crossings by centimetres. Zero across an atmosphere piece's bound (the density
    # may jump there) and burnout; a wind node or a cd(Mach) node is a kink in the drag's rate,
    # not a jump in the drag, so h'' is continuous across it and the estimate holds
    # (``hsmooth``). Without it, every step that followed a node crossing predicted the next
    # node from the quadratic, fell centimetres short, and took a second step of microseconds.
    dt_last = c.t - c.prev.t
    smooth_last = c.smooth & (dt_last > 0)
    h_last = smooth_last if c.hsmooth is None else c.hsmooth & (dt_last > 0)
    dth = jnp.where(h_last, dt_last, 1.0)
    hjerk = lax.stop_gradient(jnp.where(
        h_last, 2.0 * (c.prev.hdot - cur.hdot + hddot * dth) / (dth * dth), 0.0))
    if mach:  # M' jumps where the wind's shear or the temperature's lapse does
        smooth_last = smooth_last & (mlo == c.mlo)
    dtl = jnp.where(smooth_last, dt_last, 1.0)

    # The scheduled step: graded while powered; in coast the long step where it stays high.
    n_eff = n_pow / step_scale  # powered grid points (800 at half steps)
    frac = jnp.minimum(c.k + 1, n_eff).astype(c.t.dtype) / n_eff
    du = cfg.upper_coast_step_s * step_scale
    upper = ((cur.h > cfg.upper_altitude_m)
             & (cur.h + cur.hdot * du + 0.5 * hddot * du * du > cfg.upper_altitude_m))
    dt_coast = jnp.where(upper, du, cfg.coast_step_s * step_scale)
    graded = vecmath.pow_positive(frac, cfg.grading_exponent)  # (k / n)^p, exactly 1 at n
    t_target = jnp.where(powered, ph.veh.burnout_time_s * graded, c.t + dt_coast)
    t_target = jnp.minimum(t_target, cfg.max_flight_time_s)  # the horizon is a step end too
    dt_sched = t_target - c.t

    # The flight's own time scales cap the step: the drag relaxation rate lambda = rho u cd A / m
    # (how fast the drag pulls the air speed to its equilibrium; RK4 is unstable beyond
    # lambda dt = 2.785) plus the rate at which the density changes along the climb or sink,
    # |h'| |d ln rho / dh|. The cap is a function of the state alone, with its derivative
    # stopped (the tangents are those of the frozen step sizes).
    dt_cap = _time_scale_step(c.t, cur, aux, m, cfg.time_scale_fraction * step_scale, model)
    cut = dt_cap < dt_sched
    dt_free = jnp.where(cut, dt_cap, dt_sched)

    # The next event levels: the bounds of the atmosphere's and the wind's pieces, and the ground.
    lo_a, hi_a = atm_piece_bounds(c.layer, ph, model)
    lo, hi = jnp.maximum(lo_a, 0.0), hi_a
    if wind:
        lo_w, hi_w = wind_piece_bounds(c.wpiece, ph)
        lo, hi = jnp.maximum(lo, lo_w), jnp.minimum(hi, hi_w)
    h_pred = cur.h + dt_free * (cur.hdot + dt_free * (0.5 * hddot + dt_free * hjerk / 6.0))
    ev_lo = (h_pred < lo) & ((cur.h > lo) | (cur.hdot < 0))
    ev_hi = (h_pred > hi) & ((cur.h < hi) | (cur.hdot > 0))
    event = (ev_lo | ev_hi) & cfg.locate_events & (aims < MAX_AIMS)
    level = jnp.where(ev_lo, lo, jnp.where(ev_hi, hi, 0.0))
    tau = _time_to_level(level - cur.h, cur.hdot, hddot, hjerk, dt_free)
    if mach:
        # The next cd(Mach) node, predicted from M, M' and M'' (from M at the last step start).
        mdot = _mach_rate(c.y, k1, aux, cur.hdot, m, model)
        mach0 = lax.stop_gradient(aux.mach)
        mddot = lax.stop_gradient(jnp.where(
            smooth_last, 2.0 * (c.mach_last - mach0 + mdot * dtl) / (dtl * dtl), 0.0))
        m_pred = mach0 + dt_free * (mdot + 0.5 * mddot * dt_free)
        ev_mlo = (m_pred < mlo) & ((mach0 > mlo) | (mdot < 0))
        ev_mhi = (m_pred > mhi) & ((mach0 < mhi) | (mdot > 0))
        m_event = (ev_mlo | ev_mhi) & cfg.locate_events & (aims < MAX_AIMS)
        m_level = jnp.where(ev_mlo, mlo, jnp.where(ev_mhi, mhi, 0.0))
        tau_m = _time_to_quadratic_level(m_level - mach0, mdot, mddot, dt_free)
        take_m = m_event & (~event | (tau_m < tau))
        event = event & ~take_m  # a height event only where it comes first
        ev_lo, ev_hi = ev_lo & event, ev_hi & event
        tau = jnp.where(take_m, tau_m, tau)
        dt = jnp.where(event | take_m, tau, dt_free)
        maim_new = jnp.where(take_m & ev_mhi, 1, jnp.where(take_m & ev_mlo, -1, 0))
    else:
        take_m = False
        dt = jnp.where(event, tau, dt_free)

    y_new = _rk4(c.t, c.y, k1, dt, m, ph, model, stage_loop)
    t_new = jnp.where(event | take_m | cut, c.t + dt, t_target)
    k_new = jnp.where(powered & ~event & ~take_m & ~cut, c.k + 1, c.k)

    h_new = _height(y_new, model)
    hit_ground = h_new < jnp.where(event & ev_lo & (lo == 0.0), EVENT_TOL_M, 0.0)
    layer_new = _piece_update(c.layer, lo_a, hi_a, lo, hi, h_new, event, ev_lo, ev_hi)
    # A wind node is a kink in the drag's rate only: an aimed step that ends within
    # WIND_AIM_TOL_S of it in time counts as on it (the formula of the wrong side over that
    # time changes the velocity by J dt^2 / 2, J the kink's jump in the acceleration's rate:
    # 2e-8 m/s for a jet-stream node under thrust, J ~ 4 m/s^3), where the cubic prediction
    # would otherwise leave a step of microseconds to the node.
    wpiece_new = (_piece_update(c.wpiece, lo_w, hi_w, lo, hi, h_new, event, ev_lo, ev_hi,
                                jnp.maximum(EVENT_TOL_M, WIND_AIM_TOL_S * jnp.abs(cur.hdot)))
                  if wind else None)
    # An aim that reached its level resets the count of consecutive aims (a guard against
    # Zeno stepping at one level, not a limit on crossing many levels in a row).
    crossed = hit_ground | (layer_new != c.layer)
    if wind:
        crossed = crossed | (wpiece_new != c.wpiece)

    # One reduction over the new state (finite iff every component is; no overflow at these scales).
    finite = jnp.isfinite(sum(y_new))
    status = jnp.where(hit_ground, jnp.where(powered, IMPACT_POWERED, LANDED), FLYING)
    status = jnp.where((status == FLYING) & (t_new >= cfg.max_flight_time_s), NO_IMPACT, status)
    status = jnp.where(energy_rose, INACCURATE, status)
    status = jnp.where(finite, status, NONFINITE)
    burn = powered & (k_new >= n_eff)

    # Each output is selected with ``active`` alone (a carry value), so XLA's fusions of the
    # selects read only their own new and old arrays instead of re-deriving shared decisions.
    def sel(new, old):
        return jnp.where(active, new, old)

    return Carry(
        t=sel(t_new, c.t),
        y=tuple(sel(a, b) for a, b in zip(y_new, c.y)),
        layer=sel(layer_new, c.layer),
        k=sel(k_new, c.k),
        status=sel(status, c.status).astype(jnp.int32),
        n_steps=c.n_steps + active.astype(jnp.int32),
        aims=sel(jnp.where((event & ~crossed) | take_m, aims + 1, 0), c.aims).astype(jnp.int32),
        wpiece=sel(wpiece_new, c.wpiece) if wind else None,
        mlo=sel(mlo, c.mlo) if mach else None,
        maim=sel(maim_new, c.maim).astype(jnp.int32) if mach else None,
        mach_last=sel(aux.mach, c.mach_last) if mach else None,
        smooth=sel((layer_new == c.layer) & ~burn & (True if not wind else wpiece_new == c.wpiece),
                   c.smooth),
        hsmooth=sel((layer_new == c.layer) & ~burn, c.hsmooth) if wind else None,
        prev=(Point(*(sel(a, b) for a, b in zip(cur, c.prev))) if extrema
              else c.prev._replace(t=sel(cur.t, c.prev.t), hdot=sel(cur.hdot, c.prev.hdot))),
        ext=ext,
        burnout_y=burnout_y,
        burn_pending=active & burn,
        energy_min=(c.energy_min if wind else sel(
            jnp.where(powered, jnp.inf, jnp.minimum(c.energy_min, energy)), c.energy_min)),
    )


def initial_carry(y0, ph, cfg):
    """Carry at lift-off for the ECI state ``y0`` (6-tuple)."""
    model = cfg.model
    dtype = jnp.result_type(*y0)
    y0 = tuple(jnp.asarray(v, dtype) for v in y0)
    t0 = jnp.zeros((), dtype)
    h0 = _height(y0, model)
    layer0 = atm_piece_of(h0, ph, model)
    wpiece0 = wind_piece_of(h0, ph) if has_wind(ph) else None
    k0 = jnp.where(ph.veh.burnout_time_s > 0, 0, NO_BURN_K).astype(jnp.int32)
    k1, aux = rhs_mode(t0, y0, mode(layer0, k0 < NO_BURN_K, ph, model, wpiece0), ph, model)
    p0, _ = _point(t0, y0, k1, aux, model)
    ext = Extrema(p0.h, t0, p0.s, t0, p0.q, t0)
    mach = has_mach_table(ph)
    return Carry(t=t0, y=y0, layer=layer0, wpiece=wpiece0, k=k0,
                 mlo=mach_bounds_at(aux.mach, ph)[0] if mach else None,
                 maim=jnp.asarray(0, jnp.int32) if mach else None,
                 mach_last=aux.mach if mach else None,
                 status=jnp.asarray(FLYING, jnp.int32),
                 n_steps=jnp.asarray(0, jnp.int32), smooth=jnp.asarray(True),
                 hsmooth=jnp.asarray(True) if has_wind(ph) else None,
                 aims=jnp.asarray(0, jnp.int32), prev=p0, ext=ext,
                 burnout_y=y0, burn_pending=jnp.asarray(False),
                 energy_min=jnp.asarray(jnp.inf, dtype))


def run(y0, ph, cfg, *, early_exit=True, history=False, n_max=None, extrema=True,
        step_scale=1.0, stage_loop=False):
    """Integrate to impact or the horizon.

    Args:
      y0: initial ECI state, 6-tuple [m, m/s].
      ph: ``dynamics.Physics`` of the flight.
      cfg: ``params.SolverConfig`` (static; ``cfg.model`` the models).
      early_exit: stop as soon as the flight (under vmap: every flight) has ended, in blocks of
        ``BLOCK_STEPS`` (a ``while_loop``; forward-mode differentiable). False runs the full
        static length in ``lax.scan``, which reverse mode (``jax.grad``) needs.
      history: also return per-step (t, y, layer, wpiece, powered, status, n_steps) arrays of
        length ``n_max``: the state after each step, its modes, and whether that step was
        powered.
      n_max: static number of iterations; default ``max_steps(cfg)``.
      extrema: track the maxima (see ``step``).
      stage_loop: the RK4 stages as a rolled loop (see ``step``): the same results, cheaper
        forward-mode derivatives, a dearer plain flight.
    Returns:
      (final Carry, history or None).
    """
    n_max = max_steps(cfg) if n_max is None else int(n_max)
    c0 = initial_carry(y0, ph, cfg)

    def body(c, _):
        was_powered = c.k < cfg.powered_steps / step_scale
        c = step(c, ph, cfg, extrema, step_scale, stage_loop)
        out = None
        if history:
            out = (c.t, c.y, c.layer, c.wpiece, was_powered, c.status, c.n_steps)
        return c, out

    if history or not early_exit:
        return lax.scan(body, c0, None, length=n_max)

    n_blocks = -(-n_max // BLOCK_STEPS)

    def cond(state):
        i, c = state
        return (i < n_blocks) & (c.status == FLYING)

    def block(state):
        i, c = state
        c, _ = lax.scan(body, c, None, length=BLOCK_STEPS)
        return i + 1, c

    _, c = lax.while_loop(cond, block, (jnp.asarray(0), c0))
    return c, None


def finish(c, ph, cfg, extrema=True, step_scale=1.0):
    """Close the last interval of the extrema and put the landing state on h = 0.

    Returns (carry with final extrema, t_land, r_land (3-tuple), v_land (3-tuple)).
    """
    model = cfg.model
    powered = c.k < cfg.powered_steps / step_scale
    k1, aux = rhs_mode(c.t, c.y, mode(c.layer, powered, ph, model, c.wpiece), ph, model)
    cur, _ = _point(c.t, c.y, k1, aux, model)
    ext = _update_extrema(c.ext, c.prev, cur, c.smooth, True) if extrema else c.ext
    burnout_y = _captured_burnout(c)
    # The energy check over the last step too (it ended on the ground or at the horizon).
    rose = (False if has_wind(ph) else
            ~powered & (rotating_energy(c.y, aux, model) - c.energy_min > ENERGY_GAIN_TOL_JPKG))
    impact = (c.status == LANDED) | (c.status == IMPACT_POWERED)
    dt = jnp.where(impact & (cur.hdot < 0), -cur.h / _safe(cur.hdot), 0.0)
    r_land = tuple(c.y[i] + dt * c.y[i + 3] for i in range(3))
    v_land = tuple(c.y[i + 3] + dt * k1[i + 3] for i in range(3))
    status = jnp.where(c.status == FLYING, STEP_LIMIT, c.status)
    status = jnp.where(rose & (status != NONFINITE), INACCURATE, status)
    c = c._replace(ext=ext, burnout_y=burnout_y, burn_pending=jnp.zeros_like(c.burn_pending),
                   status=status.astype(jnp.int32))
    return c, c.t + dt, r_land, v_land
