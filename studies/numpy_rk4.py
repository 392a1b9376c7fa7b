"""NumPy-vectorised fixed-step RK4 of the seed's flight over a batch: the benchmark's NumPy baseline.

The same scheme as ``rocketjax.integrator``, written again in plain NumPy from the equations, with
every quantity an ``(n,)`` array (one element per trajectory):

* powered flight: ``powered_steps`` steps graded as t_k = t_b (k / n)^p (burnout on the grid);
  coast: steps of ``coast_step_s``, or ``upper_coast_step_s`` where the step is predicted (by the
  same quadratic) to stay above ``upper_altitude_m`` (when the ``SolverConfig`` has those fields);
* the time-scale cap: no step longer than 1 / (lambda / 0.125 + |h'| |d ln rho / dh| / 0.25 +
  (mdot / m) / 0.05), the rate grown by (D / 100 m/s^2)^(1/4) where the drag acceleration D is
  larger (lambda = rho u cd A / m); a powered step so cut leaves the grid point for the next step;
* events: before each step, h + h' tau + h'' tau^2 / 2 + h''' tau^3 / 6 (h''' from the quadratic
  in time through h' and h'' now and h' at the last step start; zero across a mode change)
  predicts whether the step would cross the boundary of the current atmosphere layer (11 km,
  25 km) or the ground; if so the step is cut at the predicted crossing (the cubic solved by
  Newton from a secant guess);
* the atmosphere layer and the thrust switch are modes that change only at step ends: a layer is
  left when the new altitude is past its boundary (by ``EVENT_TOL_M`` for a step aimed at it,
  beyond it by that tolerance otherwise), and the flight lands when the troposphere's new altitude
  is below the ground (within the tolerance for an aimed step);
* RK4 with the modes of the step start; finished flights are masked (their state no longer moves)
  and the loop runs until every flight has ended (landed, hit the ground powered, reached the
  horizon ``max_flight_time_s``, which is a step end, or stopped being finite);
* the landing state is moved onto h = 0 by a last linear correction (t, r along h').

No extrema are tracked and the energy check of the JAX path is left out: this returns the landing
point, flight time, status and step count only.

The model (seed report): ECI point mass, gravity -mu r / |r|^3, thrust mdot c along the air-relative
velocity v - omega x r while the fuel lasts (mass m0 - mdot t, then the dry mass), drag
-1/2 rho |v_rel| v_rel cd A, and the three-layer NASA Glenn atmosphere
(rho = p / (0.2869 (T + 273.1)), T in deg C, p in kPa).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from rocketjax.core.constants import (MU_EARTH_M3_S2, OMEGA_EARTH_RAD_S, R_EARTH_M, STRATOPAUSE_M,
                                 TROPOPAUSE_M)
from rocketjax.core.params import NUMERIC_KEYS, FlightParams, SolverConfig

FLYING, LANDED, NO_IMPACT, IMPACT_POWERED, NONFINITE = 0, 1, 2, 3, 4
EVENT_TOL_M = 1e-3  # an aimed step ending this close to its level counts as on it [m]
_DEG = math.pi / 180.0
_W = OMEGA_EARTH_RAD_S

# The seed atmosphere per layer as rho = exp(A + B h + N ln(T0 + L h)) [kg/m^3]:
#   layer 0 (h < 11 km):  T = 15.04 - 0.00649 h,  p = 101.29 ((T + 273.1) / 288.08)^5.256
#   layer 1 (11-25 km):   T = -56.46,             p = 22.65 exp(1.73 - 0.000157 h)
#   layer 2 (h >= 25 km): T = -131.21 + 0.00299 h, p = 2.488 ((T + 273.1) / 216.6)^-11.388
# with rho = p / (0.2869 (T + 273.1)); each layer's formula is used (extended) for its mode.
_LN_R = math.log(0.2869)
_ATM_A = np.array([math.log(101.29) - 5.256 * math.log(288.08) - _LN_R,
                   math.log(22.65) + 1.73 - _LN_R,
                   math.log(2.488) + 11.388 * math.log(216.6) - _LN_R])
_ATM_B = np.array([0.0, -0.000157, 0.0])
_ATM_N = np.array([5.256 - 1.0, -1.0, -11.388 - 1.0])
_ATM_T0 = np.array([15.04 + 273.1, -56.46 + 273.1, -131.21 + 273.1])
_ATM_L = np.array([-0.00649, 0.0, 0.00299])
_LO = np.array([0.0, TROPOPAUSE_M, STRATOPAUSE_M])  # lower event level of each layer [m]
_HI = np.array([TROPOPAUSE_M, STRATOPAUSE_M, np.inf])  # upper event level [m]


class NumpyResult(NamedTuple):
    """Per-flight results, each an (n,) array."""

    status: np.ndarray  # int, same codes as rocketjax.integrator
    flight_time_s: np.ndarray
    landing_lat_deg: np.ndarray  # geocentric, rotating frame
    landing_lon_deg: np.ndarray  # (-180, 180]
    r_eci_land_m: np.ndarray  # (n, 3)
    n_steps: np.ndarray  # RK4 steps taken


def _density(alt, layer):
    """(rho, d rho / dh) of the layer's formula at ``alt``."""
    temp = _ATM_T0[layer] + _ATM_L[layer] * alt
    rho = np.exp(_ATM_A[layer] + _ATM_B[layer] * alt + _ATM_N[layer] * np.log(temp))
    return rho, rho * (_ATM_B[layer] + _ATM_N[layer] * _ATM_L[layer] / temp)


# The time-scale cap (rocketjax.integrator): fractions of the drag relaxation, density-change and
# burn time scales, and the drag acceleration above which the steps shrink further [m/s^2].
_F_DRAG, _F_DENS, _F_BURN, _DRAG_REF, _DRAG_LOW, _LOW_FLOOR = 0.125, 0.25, 0.05, 100.0, 0.1, 0.7
# ... the drag's weight by the time still to fly, and the turn-over under thrust
_DRAG_TIME_REF, _TIME_TO_GO_MAX, _TURN_FRACTION = 20000.0, 3000.0, 0.02


def _safe(x, eps=1e-300):
    return np.where(np.abs(x) > eps, x, 1.0)


class _Vehicle(NamedTuple):
    thrust: np.ndarray
    m0: np.ndarray
    mdot: np.ndarray
    m_dry: np.ndarray
    half_cda: np.ndarray
    t_b: np.ndarray


def _rhs(t, y, layer, powered, v):
    """dy/dt of the six (n,) state arrays, plus (alt, rho, d rho / dh, air speed, mass)."""
    x, yy, z, vx, vy, vz = y
    r2 = x * x + yy * yy + z * z
    r = np.sqrt(r2)
    grav = -MU_EARTH_M3_S2 / (r2 * r)
    ux = vx + _W * yy
    uy = vy - _W * x
    u = np.sqrt(ux * ux + uy * uy + vz * vz)
    alt = r - R_EARTH_M
    rho, drho = _density(alt, layer)
    mass = np.where(powered, v.m0 - v.mdot * t, v.m_dry)
    coef = (np.where(powered, v.thrust, 0.0) / u - v.half_cda * rho * u) / mass
    return ((vx, vy, vz, grav * x + coef * ux, grav * yy + coef * uy, grav * z + coef * vz),
            (alt, rho, drho, u, mass))


def _rk4(t, y, k1, dt, layer, powered, v):
    h2 = 0.5 * dt
    k2 = _rhs(t + h2, tuple(a + h2 * b for a, b in zip(y, k1)), layer, powered, v)[0]
    k3 = _rhs(t + h2, tuple(a + h2 * b for a, b in zip(y, k2)), layer, powered, v)[0]
    k4 = _rhs(t + dt, tuple(a + dt * b for a, b in zip(y, k3)), layer, powered, v)[0]
    s = dt / 6.0
    return tuple(a + s * (b1 + 2.0 * b2 + 2.0 * b3 + b4)
                 for a, b1, b2, b3, b4 in zip(y, k1, k2, k3, k4))


def _time_to_level(d, hv, ha, hj, dt):
    """First tau in [0, dt] with hv tau + ha tau^2 / 2 + hj tau^3 / 6 = d: secant guess, then 4
    Newton steps."""
    disp = dt * (hv + dt * (0.5 * ha + dt * hj / 6.0))
    tau = np.clip(dt * d / _safe(disp), 0.0, dt)
    for _ in range(4):
        g = tau * (hv + tau * (0.5 * ha + tau * hj / 6.0)) - d
        tau = np.clip(tau - g / _safe(hv + tau * (ha + 0.5 * hj * tau)), 0.0, dt)
    return tau


def _time_to_go_s(alt, hdot, speed):
    """Ballistic upper estimate of the time still to fly [s] (rocketjax's ``_time_to_go_s``)."""
    h = np.maximum(alt, 0.0)
    r = h + R_EARTH_M
    g_eff = MU_EARTH_M3_S2 / (r * r) - np.maximum(speed * speed - hdot * hdot, 0.0) / r
    g_eff = np.maximum(g_eff, 2.0 * (np.abs(hdot) + 1.0) / _TIME_TO_GO_MAX)
    return np.minimum((hdot + np.sqrt(hdot * hdot + 2.0 * g_eff * h)) / g_eff, _TIME_TO_GO_MAX)


def _turn_rate(y, k1, aux, powered, v):
    """(turn sigma^4)^(1/5) [1/s]: the air-relative velocity's turn rate times the fourth power
    of (thrust / m) / u, under thrust (rocketjax's ``_turn_rate``)."""
    x, yy, _, vx, vy, vz = y
    ux, uy, uz = vx + _W * yy, vy - _W * x, vz
    ax, ay, az = k1[3] + _W * vy, k1[4] - _W * vx, k1[5]
    cx, cy, cz = uy * az - uz * ay, uz * ax - ux * az, ux * ay - uy * ax
    u2 = _safe(ux * ux + uy * uy + uz * uz)
    turn = np.sqrt(cx * cx + cy * cy + cz * cz) / u2
    sigma = np.where(powered, v.thrust, 0.0) / aux[4] / np.sqrt(u2)
    q = turn * sigma ** 4
    return np.where(q > 0, np.where(q > 0, q, 1.0) ** 0.2, 0.0)


def _time_scale_step(aux, hdot, powered, v, fraction, y, k1):
    """The largest step the flight's time scales allow (inf in vacuum without thrust) [s]."""
    alt, rho, drho, u, mass = aux
    lam = 2.0 * v.half_cda * rho * u / mass
    dens = np.abs(hdot * drho) / np.where(rho > 0, rho, 1.0)
    burn = np.where(powered, v.mdot, 0.0) / mass
    drag_4 = np.sqrt(np.sqrt(0.5 * lam * u))  # D^(1/4)
    dens = dens * np.clip(drag_4 * _DRAG_LOW ** -0.25, _LOW_FLOOR, 1.0)  # thin air: by its drag
    rate = lam / _F_DRAG + dens / _F_DENS + burn / _F_BURN
    rate = np.maximum(rate, _turn_rate(y, k1, aux, powered, v) / _TURN_FRACTION)
    speed = np.sqrt(y[3] * y[3] + y[4] * y[4] + y[5] * y[5])
    weight = np.maximum(_DRAG_REF ** -0.25,
                        np.sqrt(np.sqrt(_time_to_go_s(alt, hdot, speed) / _DRAG_TIME_REF)))
    rate = rate * np.maximum(1.0, drag_4 * weight)
    return np.where(rate > 0, fraction / np.where(rate > 0, rate, 1.0), np.inf)


# The seed model's leaves: this scheme has none of the physics beyond the seed.
_SEED_FIELDS = NUMERIC_KEYS + ("gmst0_deg",)


def initial_state(p: FlightParams, n: int):
    """ECI (x, y, z, vx, vy, vz) at lift-off, each (n,): launch LLA on the sphere to ECEF, speed at
    azimuth/elevation in east-north-up to ECEF, then ECEF -> ECI at the sidereal angle gmst0."""
    f = {k: np.broadcast_to(np.asarray(getattr(p, k), float), (n,)) for k in _SEED_FIELDS}
    lat, lon = f["latitude_deg"] * _DEG, f["longitude_deg"] * _DEG
    az, el = f["azimuth_deg"] * _DEG, f["elevation_deg"] * _DEG
    r = R_EARTH_M + f["altitude_m"]
    sl, cl, so, co = np.sin(lat), np.cos(lat), np.sin(lon), np.cos(lon)
    rx, ry, rz = r * cl * co, r * cl * so, r * sl
    e, nn, u = (f["speed_mps"] * np.cos(el) * np.sin(az), f["speed_mps"] * np.cos(el) * np.cos(az),
                f["speed_mps"] * np.sin(el))
    vx = -so * e - sl * co * nn + cl * co * u
    vy = co * e - sl * so * nn + cl * so * u
    vz = cl * nn + sl * u
    th = f["gmst0_deg"] * _DEG
    c, s = np.cos(th), np.sin(th)
    x, y = c * rx - s * ry, s * rx + c * ry
    vxi, vyi = c * vx - s * vy - _W * y, s * vx + c * vy + _W * x
    return (x, y, rz.copy(), vxi, vyi, vz.copy()), f


def fly_numpy(p: FlightParams, cfg: SolverConfig = SolverConfig(), n: int | None = None,
              step_scale: float = 1.0):
    """Fly a batch of flights to impact (or the horizon) with the NumPy scheme.

    Args:
      p: ``FlightParams`` whose leaves are scalars or (n,) arrays (broadcast together).
      cfg: ``SolverConfig`` (every field is used).
      n: batch size; default from the largest leaf.
      step_scale: multiplies every step size, as in ``rocketjax.fly``.
    Returns:
      ``NumpyResult``.
    """
    if n is None:
        n = max(np.size(getattr(p, k)) for k in _SEED_FIELDS)
    y, f = initial_state(p, n)
    veh = _Vehicle(thrust=f["mass_flow_kgps"] * f["exhaust_velocity_mps"], m0=f["initial_mass_kg"],
                   mdot=f["mass_flow_kgps"], m_dry=f["initial_mass_kg"] - f["fuel_mass_kg"],
                   half_cda=0.5 * f["cd"] * f["reference_area_m2"],
                   t_b=f["fuel_mass_kg"] / f["mass_flow_kgps"])
    n_pow = cfg.powered_steps / step_scale
    expo, coast = float(cfg.grading_exponent), float(cfg.coast_step_s) * step_scale
    t_max = float(cfg.max_flight_time_s)
    du = float(cfg.upper_coast_step_s) * step_scale
    upper_alt = float(cfg.upper_altitude_m)
    fraction = float(cfg.time_scale_fraction) * step_scale
    t = np.zeros(n)
    h0 = np.sqrt(y[0] ** 2 + y[1] ** 2 + y[2] ** 2) - R_EARTH_M
    layer = (h0 >= TROPOPAUSE_M).astype(np.intp) + (h0 >= STRATOPAUSE_M)
    k = np.where(veh.t_b > 0, 0, 2**30)
    status = np.full(n, FLYING)
    n_steps = np.zeros(n, dtype=np.int64)
    tol = EVENT_TOL_M
    smooth = np.ones(n, dtype=bool)  # no mode change at the last step end
    t_last, hdot_last = np.zeros(n), np.zeros(n)

    with np.errstate(all="ignore"):
        while np.any(status == FLYING):
            active = status == FLYING
            powered = k < n_pow
            k1, aux = _rhs(t, y, layer, powered, veh)
            alt = aux[0]
            x, yy, z, vx, vy, vz = y
            r = alt + R_EARTH_M
            hdot = (x * vx + yy * vy + z * vz) / r
            s2 = vx * vx + vy * vy + vz * vz

            hddot = (x * k1[3] + yy * k1[4] + z * k1[5]) / r + (s2 - hdot * hdot) / r
            dt_last = t - t_last
            ok = smooth & (dt_last > 0)
            dtl = np.where(ok, dt_last, 1.0)
            hjerk = np.where(ok, 2.0 * (hdot_last - hdot + hddot * dtl) / (dtl * dtl), 0.0)

            frac = np.minimum(k + 1, n_pow) / n_pow
            upper = (alt > upper_alt) & (alt + hdot * du + 0.5 * hddot * du * du > upper_alt)
            t_target = np.where(powered, veh.t_b * frac ** expo, t + np.where(upper, du, coast))
            t_target = np.minimum(t_target, t_max)  # the horizon is a step end too
            dt_sched = t_target - t
            dt_cap = _time_scale_step(aux, hdot, powered, veh, fraction, y, k1)
            cut = dt_cap < dt_sched
            dt_free = np.where(cut, dt_cap, dt_sched)

            lo, hi = _LO[layer], _HI[layer]
            h_pred = alt + dt_free * (hdot + dt_free * (0.5 * hddot + dt_free * hjerk / 6.0))
            ev_lo = (h_pred < lo) & ((alt > lo) | (hdot < 0))
            ev_hi = (h_pred > hi) & ((alt < hi) | (hdot > 0))
            event = (ev_lo | ev_hi) & bool(cfg.locate_events)
            level = np.where(ev_lo, lo, np.where(ev_hi, hi, 0.0))
            tau = _time_to_level(level - alt, hdot, hddot, hjerk, dt_free)
            dt = np.where(event, tau, dt_free)

            y_new = _rk4(t, y, k1, dt, layer, powered, veh)
            t_new = np.where(event | cut, t + dt, t_target)
            k_new = np.where(powered & ~event & ~cut, k + 1, k)

            h_new = np.sqrt(y_new[0] ** 2 + y_new[1] ** 2 + y_new[2] ** 2) - R_EARTH_M
            go_up = np.where(event & ev_hi, h_new > hi - tol, h_new > hi + tol)
            go_down = np.where(event & ev_lo, h_new < lo + tol, h_new < lo - tol)
            hit_ground = (layer == 0) & (h_new < np.where(event & ev_lo, tol, 0.0))
            layer_new = np.where(layer == 0, layer + go_up, layer + go_up - go_down)

            finite = np.logical_and.reduce([np.isfinite(c) for c in y_new])
            st = np.where(hit_ground, np.where(powered, IMPACT_POWERED, LANDED), FLYING)
            st = np.where((st == FLYING) & (t_new >= t_max), NO_IMPACT, st)
            st = np.where(finite, st, NONFINITE)
            move = active  # a non-finite flight stops too; its values are not to be used
            burn = powered & (k_new >= n_pow)
            smooth = np.where(move, (layer_new == layer) & ~burn, smooth)
            t_last = np.where(move, t, t_last)
            hdot_last = np.where(move, hdot, hdot_last)
            t = np.where(move, t_new, t)
            y = tuple(np.where(move, a, b) for a, b in zip(y_new, y))
            layer = np.where(move, layer_new, layer)
            k = np.where(move, k_new, k)
            status = np.where(active, st, status)
            n_steps += active

        # Last linear correction onto h = 0 for the flights that hit the ground.
        x, yy, z, vx, vy, vz = y
        r = np.sqrt(x * x + yy * yy + z * z)
        hdot = (x * vx + yy * vy + z * vz) / r
        impact = (status == LANDED) | (status == IMPACT_POWERED)
        dt = np.where(impact & (hdot < 0), -(r - R_EARTH_M) / _safe(hdot), 0.0)
    t_land = t + dt
    rl = np.stack([x + dt * vx, yy + dt * vy, z + dt * vz], axis=-1)
    th = f["gmst0_deg"] * _DEG + _W * t_land
    c, s = np.cos(th), np.sin(th)
    ex, ey = c * rl[:, 0] + s * rl[:, 1], -s * rl[:, 0] + c * rl[:, 1]
    lat = np.degrees(np.arctan2(rl[:, 2], np.hypot(ex, ey)))
    lon = np.degrees(np.arctan2(ey, ex))
    return NumpyResult(status, t_land, lat, lon, rl, n_steps)


def surface_distance_m(lat0, lon0, lat1, lon1):
    """Great-circle distance on the sphere between two (lat, lon) points in degrees [m]."""
    lat0, lon0, lat1, lon1 = map(np.radians, (lat0, lon0, lat1, lon1))
    a = (np.sin((lat1 - lat0) / 2) ** 2
         + np.cos(lat0) * np.cos(lat1) * np.sin((lon1 - lon0) / 2) ** 2)
    return 2 * R_EARTH_M * np.arcsin(np.sqrt(a))


if __name__ == "__main__":  # the seed case against rocketjax.fly
    import time

    import jax

    import rocketjax as rj

    base = rj.default_scenario().params()
    t0 = time.perf_counter()
    res = fly_numpy(base, n=1)
    wall = time.perf_counter() - t0
    s = jax.device_get(rj.fly_jit(rj.as_params(base)))
    miss = surface_distance_m(res.landing_lat_deg[0], res.landing_lon_deg[0], s.landing_lat_deg,
                              s.landing_lon_deg)
    print(f"numpy: {res.landing_lat_deg[0]:.9f} N {res.landing_lon_deg[0]:.9f} E "
          f"t={res.flight_time_s[0]:.6f} s, {res.n_steps[0]} steps, {wall:.2f} s")
    print(f"jax:   {float(s.landing_lat_deg):.9f} N {float(s.landing_lon_deg):.9f} E "
          f"t={float(s.flight_time_s):.6f} s, {int(s.n_steps)} steps")
    print(f"landing difference {miss:.3e} m, flight time difference "
          f"{abs(res.flight_time_s[0] - float(s.flight_time_s)):.3e} s")
