"""The vehicle's outputs of one nominal flight: its events, the rail exit, thrust and mass.

Every value is read off the flown history (``flight.fly_history``) and the model's own pieces in
time (``rocketjax.model.stages``), host-side after the flight:

* the thrust and the mass at each sample, from the piece the step ending there flew (its left
  value) and the piece starting there (its right value): at a break (an ignition, a burnout, a
  separation) both are kept, so a figure draws the jump; the pressure term with the sample's
  air; the acceleration that is not gravity's, |thrust + drag| / m (along the rail while on it);
* the events: the schedule's times (ign_k = previous separation + ignition_delay_s, burnout =
  ign_k + the burn time, separation = burnout + separation_delay_s), the lift-off and the rail
  exit of a rail launch, the apogee and the impact, each with its altitude (above the sphere or
  the ellipsoid) and its speed relative to the ground. Every located event ends a step, so its
  values are those of the history's sample at that time; where no sample lies there (the apogee,
  a maximum between two step ends) the step's cubic Hermite interpolant gives them.
"""

from __future__ import annotations

import math
from functools import partial

import jax
import jax.numpy as jnp
import numpy as np

from rocketjax.core.constants import OMEGA_EARTH_RAD_S, R_EARTH_M
from rocketjax.model import dynamics, geodesy
from rocketjax.solver.events import EVENT_TOL_M
from rocketjax.solver.flight import status_name

__all__ = ["G0_MPS2", "EVENT_ORDER", "VehicleHistory", "vehicle_history", "flight_events",
           "vehicle_outputs"]

G0_MPS2 = 9.80665  # standard gravity, for the thrust-to-weight ratio [m/s^2]
# The order of simultaneous events (by the kind: the name's last part).
EVENT_ORDER = ("liftoff", "rail.exit", "ignition", "burnout", "separation", "trigger", "full",
               "apogee", "impact")
_TIME_TOL = 1e-9  # an event time matches a history sample this close (relative, at least 1 s)


class VehicleHistory:
    """Thrust, mass and non-gravitational acceleration at each history sample, as the left
    (the step ending there) and right (the step starting there) values: (n,) arrays."""

    def __init__(self, t_s, thrust_left, thrust_right, mass_left, mass_right, acc_left,
                 acc_right):
        self.t_s = t_s
        self.thrust_left_n, self.thrust_right_n = thrust_left, thrust_right
        self.mass_left_kg, self.mass_right_kg = mass_left, mass_right
        self.acc_left_mps2, self.acc_right_mps2 = acc_left, acc_right

    def curve(self, left, right):
        """(t, value) for a figure: each step's value from its start (right) to its end (left),
        so a jump at a break is drawn as a vertical line."""
        t = np.asarray(self.t_s, float)
        if len(t) < 2:
            return t, np.asarray(right, float)
        tt = np.empty(2 * (len(t) - 1))
        vv = np.empty_like(tt)
        tt[0::2], tt[1::2] = t[:-1], t[1:]
        vv[0::2], vv[1::2] = np.asarray(right, float)[:-1], np.asarray(left, float)[1:]
        return tt, vv

    def thrust_curve(self):
        return self.curve(self.thrust_left_n, self.thrust_right_n)

    def mass_curve(self):
        return self.curve(self.mass_left_kg, self.mass_right_kg)


@partial(jax.jit, static_argnames=("cfg",))
def _vehicle_at(p, cfg, t_piece, t_eval, r, v, powered):
    """(thrust [N], mass [kg], |non-gravitational acceleration| [m/s^2]) at (t_eval, r, v) in the
    piece of ``t_piece`` (the seed's model: the thrust switch ``powered``)."""
    model = cfg.model
    ph = dynamics.flight_physics(p, model)
    fm = dynamics.flight_model(ph, model)
    stack = isinstance(ph, dynamics.StackPhysics)

    def one(tp, te, ri, vi, pw):
        y = tuple(ri[i] for i in range(3)) + tuple(vi[i] for i in range(3))
        g, alt = dynamics.gravity_and_height(y[0], y[1], y[2], model)
        pieces = tuple(e.piece_of(alt) if e.piece_of is not None else None for e in fm.events)
        m = fm.mode(pieces, pw, tp)
        dy, aux = fm.rhs(te, y, m)
        if stack:
            tau = te - m.t0
            thrust = m.thrust0_n + m.thrust1_nps * tau
            if model.pressure_thrust:
                thrust = jnp.maximum(thrust + m.pressure_thrust_n - m.exit_area_m2
                                     * aux.rho_kgpm3 * fm._gas() * aux.temperature_k, 0.0)
            mass = m.mass_c0 + tau * (m.mass_c1 + tau * m.mass_c2)
        else:
            thrust = m.thrust_n
            mass = m.mass0_kg - m.mass_rate_kgps * te
        acc = jnp.stack([dy[3 + i] - g[i] for i in range(3)])
        if stack and m.rail is not None:  # on the rail: thrust along it, drag, over the mass
            on, _, u_ecef, theta0 = m.rail
            th = theta0 + OMEGA_EARTH_RAD_S * te
            ct, st = jnp.cos(th), jnp.sin(th)
            ue = jnp.stack([ct * u_ecef[0] - st * u_ecef[1], st * u_ecef[0] + ct * u_ecef[1],
                            u_ecef[2]])
            d = aux.half_cd_area_m2 * aux.rho_kgpm3 * aux.u_mps
            rail_acc = (thrust * ue - d * jnp.stack(aux.u_vec)) / mass
            acc = jnp.where(on, rail_acc, acc)
        return thrust, mass, jnp.sqrt(jnp.sum(acc * acc))

    return jax.vmap(one)(t_piece, t_eval, r, v, powered)


@partial(jax.jit, static_argnames=("cfg",))
def _schedule(p, cfg):
    """(schedule times (B,), lift-off time, rail exit height) of a staged flight (NaN without a
    rail)."""
    ph = dynamics.flight_physics(p, cfg.model)
    if ph.rail is None:
        return ph.veh.schedule, jnp.nan, jnp.nan
    return ph.veh.schedule, ph.rail[3], ph.rail[2]


def vehicle_history(flight) -> VehicleHistory:
    """``VehicleHistory`` of a ``report.NominalFlight``."""
    h, p, cfg = flight.history, flight.params, flight.scenario.solver
    t = np.asarray(h.t_s, float)
    r, v = np.asarray(h.r_eci_m, float), np.asarray(h.v_eci_mps, float)
    powered = np.asarray(h.powered, bool)
    n = len(t)
    mid = np.concatenate([[t[0]], 0.5 * (t[:-1] + t[1:])]) if n > 1 else t.copy()
    nxt = np.concatenate([powered[1:], [False]])
    # outside the finite samples (a flight that ended on a NaN) nothing is evaluated
    ok = np.isfinite(t) & np.isfinite(r).all(axis=1) & np.isfinite(v).all(axis=1)
    safe_t = np.where(ok, t, 0.0)
    safe_mid = np.where(ok, mid, 0.0)
    safe_r = np.where(ok[:, None], r, r[0])
    safe_v = np.where(ok[:, None], v, v[0])
    out = []
    for tp, pw in ((safe_mid, powered), (safe_t, nxt)):
        vals = jax.device_get(_vehicle_at(p, cfg, jnp.asarray(tp), jnp.asarray(safe_t),
                                          jnp.asarray(safe_r), jnp.asarray(safe_v),
                                          jnp.asarray(pw)))
        out.append([np.where(ok, np.asarray(x, float), np.nan) for x in vals])
    (fl, ml, al), (fr, mr, ar) = out
    return VehicleHistory(t, fl, fr, ml, mr, al, ar)


def _ground_speed(r, v) -> float:
    """Speed relative to the ground, |v - omega x r| (ECI) [m/s]."""
    w = OMEGA_EARTH_RAD_S
    vg = np.asarray(v, float) - w * np.array([-r[1], r[0], 0.0])
    return float(np.linalg.norm(vg))


_geodetic_jit = jax.jit(geodesy.ecef_to_geodetic)


def _height_m(r_m, earth) -> float:
    """Height of a position above the sphere or the WGS 84 ellipsoid [m] (a rotation about the
    polar axis keeps it: ECI or ECEF alike)."""
    r = np.asarray(r_m, float)
    if earth == "wgs84":
        return float(jax.device_get(_geodetic_jit(jnp.asarray(r)))[2])
    return float(np.linalg.norm(r)) - R_EARTH_M


def _sample_at(t_s, time):
    """Index of the history sample at ``time`` (None when none lies within the tolerance)."""
    t = np.asarray(t_s, float)
    ok = np.flatnonzero(np.isfinite(t))
    if not ok.size or not math.isfinite(time):
        return None
    k = int(ok[np.argmin(np.abs(t[ok] - time))])
    return k if abs(t[k] - time) <= _TIME_TOL * max(1.0, abs(time)) else None


def _state_at(flight, time, h=None):
    """(altitude [m], ground-relative speed [m/s]) at ``time`` on the history ``h`` (default
    the flight's): its sample there, else the step's cubic Hermite interpolant (position and
    its derivative); None off the history."""
    h = flight.history if h is None else h
    k = _sample_at(h.t_s, time)
    if k is not None:
        return float(h.alt_m[k]), _ground_speed(h.r_eci_m[k], h.v_eci_mps[k])
    t = np.asarray(h.t_s, float)
    j = np.flatnonzero(np.isfinite(t[1:]) & (t[:-1] <= time) & (t[1:] >= time))
    if not j.size:
        return None
    j = int(j[0])
    dt = t[j + 1] - t[j]
    s = (time - t[j]) / dt
    r0, r1 = np.asarray(h.r_eci_m[j], float), np.asarray(h.r_eci_m[j + 1], float)
    v0, v1 = np.asarray(h.v_eci_mps[j], float), np.asarray(h.v_eci_mps[j + 1], float)
    r = ((2 * s**3 - 3 * s**2 + 1) * r0 + (s**3 - 2 * s**2 + s) * dt * v0
         + (-2 * s**3 + 3 * s**2) * r1 + (s**3 - s**2) * dt * v1)
    vel = ((6 * s**2 - 6 * s) * (r0 - r1) / dt + (3 * s**2 - 4 * s + 1) * v0
           + (3 * s**2 - 2 * s) * v1)
    return _height_m(r, flight.scenario.solver.model.earth), _ground_speed(r, vel)


def _rank(e):
    name = e["name"]
    kind = name if name in ("liftoff", "rail.exit") else name.rsplit(".", 1)[-1]
    return (e["time_s"], EVENT_ORDER.index(kind))


def _rail_exit_index(flight, h_exit):
    """The first sample at the rail's end (the rail event's step end: within the solver's
    ``EVENT_TOL_M`` of its height), or None."""
    alt = np.asarray(flight.history.alt_m, float)
    k = np.flatnonzero(np.isfinite(alt) & (alt >= h_exit - EVENT_TOL_M))
    return int(k[0]) if k.size else None


def _timed_events(flight, status):
    """[(name, time)] of the flight's events (unsorted), and the rail exit's sample index."""
    sc, p, cfg = flight.scenario, flight.params, flight.scenario.solver
    model = cfg.model
    t_end = float(np.nanmax(np.asarray(flight.history.t_s, float)))
    events, k_exit = [], None
    if model.vehicle == "seed":
        events.append(("vehicle.burnout", float(flight.summary["burnout_time_s"])))
    else:
        sched, t_lo, h_exit = (np.asarray(x, float) for x in jax.device_get(_schedule(p, cfg)))
        names = sc.stage_names
        seps = [i < len(names) - 1 or model.last_stage_separates for i in range(len(names))]
        j = 0
        for i, name in enumerate(names):
            kinds = ("ignition", "burnout") + (("separation",) if seps[i] else ())
            for kind in kinds:
                if not (model.vehicle == "vehicle" and kind == "ignition"):
                    events.append((f"{name}.{kind}", float(sched[j])))
                j += 1
        if model.rail:
            events.append(("liftoff", float(t_lo)))
            k_exit = _rail_exit_index(flight, float(h_exit))
            if k_exit is not None:
                events.append(("rail.exit", float(flight.history.t_s[k_exit])))
    events = [(n, t) for n, t in events if math.isfinite(t) and t <= t_end * (1 + _TIME_TOL)]
    landed = status in ("landed", "impact_powered")
    t_apo = float(flight.summary["apogee_time_s"])
    if landed or (math.isfinite(t_apo) and t_apo < t_end * (1 - _TIME_TOL)):
        events.append(("payload.apogee", t_apo))
    if landed:
        events.append(("payload.impact", float(flight.summary["flight_time_s"])))
    return events, k_exit


def flight_events(flight, status) -> tuple[list, int | None]:
    """(the ``events`` list of the JSON, the rail exit's sample index or None): ``{name, body,
    time_s, altitude_m, speed_mps}`` in time order, simultaneous ones in ``EVENT_ORDER``."""
    h = flight.history
    out = []
    timed, k_exit = _timed_events(flight, status)
    for name, time in timed:
        if name == "payload.impact":
            alt, speed = float(h.alt_m[-1]), _ground_speed(h.r_eci_m[-1], h.v_eci_mps[-1])
        elif name == "payload.apogee":
            st = _state_at(flight, time)
            alt = float(flight.summary["apogee_km"]) * 1e3
            speed = st[1] if st is not None else None
        else:
            st = _state_at(flight, time)
            alt, speed = st if st is not None else (None, None)
        out.append({"name": name, "body": "payload", "time_s": time, "altitude_m": alt,
                    "speed_mps": speed})
    out.extend(_body_events(flight))
    out.sort(key=_rank)
    return out, k_exit


def _finite(x):
    x = float(x)
    return x if math.isfinite(x) else None


def _body_events(flight):
    """The bodies' events: each canopy's trigger and full drag (on its body's history), and
    each spent stage's apogee (after its separation) and impact."""
    model = flight.scenario.solver.model
    out = []
    for b, body in enumerate(flight.bodies):
        name = body["name"]
        h = flight.history if b == 0 else flight.body_histories[b - 1]
        if h is None:
            continue
        chutes = [c[0] for c in model.parachutes if c[1] == name]
        timed = []
        for k, chute in enumerate(chutes):
            timed += [(f"{chute}.trigger", body["chute_trigger_s"][k]),
                      (f"{chute}.full", body["chute_full_s"][k])]
        landed = status_name(body["status"]) in ("landed", "impact_powered")
        if b > 0:
            t_apo = float(body["apogee_time_s"])
            if t_apo > float(body["separation_time_s"]):
                timed.append((f"{name}.apogee", t_apo))
            if landed:
                timed.append((f"{name}.impact", float(body["flight_time_s"])))
        for ev, time in timed:
            time = float(time)
            if not math.isfinite(time):
                continue
            if ev == f"{name}.impact":
                alt, speed = float(h.alt_m[-1]), float(body["impact_speed_mps"])
            else:
                st = _state_at(flight, time, h)
                alt, speed = st if st is not None else (None, None)
                if ev == f"{name}.apogee":
                    alt = float(body["apogee_km"]) * 1e3
            out.append({"name": ev, "body": name, "time_s": time, "altitude_m": alt,
                        "speed_mps": speed})
    return out


def bodies_outputs(flight):
    """The ``bodies`` list of the JSON: the payload first, then each spent stage (docs/outputs.md);
    values that do not apply are None."""
    out = []
    for body in flight.bodies:
        status = status_name(body["status"])
        landed = status in ("landed", "impact_powered")

        def land(key, body=body, landed=landed):
            return _finite(body[key]) if landed else None

        out.append({
            "name": body["name"], "status": status,
            "separation_time_s": _finite(body["separation_time_s"]),
            "landing_lat_deg": land("landing_lat_deg"),
            "landing_lon_deg": land("landing_lon_deg"), "range_km": land("range_km"),
            "flight_time_s": land("flight_time_s"),
            "impact_speed_mps": land("impact_speed_mps"),
            "descent_rate_mps": land("descent_rate_mps"),
            "apogee_km": _finite(body["apogee_km"]),
            "apogee_time_s": _finite(body["apogee_time_s"]),
            "landing_error_estimate_m": land("landing_error_estimate_m"),
        })
    return out


def vehicle_outputs(flight, status) -> dict:
    """The vehicle's keys of ``rocketjax nominal``'s JSON (docs/outputs.md): ``events``,
    ``rail_exit_time_s``, ``rail_exit_speed_mps``, ``rail_exit_air_speed_mps`` (None without a
    rail), ``liftoff_thrust_to_weight`` (at the rail's exit, else at the first ignition),
    ``max_acceleration_mps2``, ``max_mach``, ``apogee_above_ground_m``, ``impact_speed_mps``
    (None without a ground impact point). Values that do not apply are None (JSON null), so
    a document of a flight that landed holds finite numbers only."""
    h, sc = flight.history, flight.scenario
    events, k_exit = flight_events(flight, status)
    vh = vehicle_history(flight)
    rail = sc.solver.model.rail
    ground = float(getattr(flight.params, "ground_height_m", 0.0) or 0.0)
    if rail and k_exit is not None:
        t_exit = float(h.t_s[k_exit])
        v_exit = _ground_speed(h.r_eci_m[k_exit], h.v_eci_mps[k_exit])
        u_exit = float(h.air_speed_mps[k_exit])
    else:
        t_exit = v_exit = u_exit = None
    # thrust over weight with a rail at its exit (the rail departure's: at the lift-off itself
    # the thrust just beats the weight's component along the rail), else at the first ignition
    if rail:
        k_tw = k_exit
    else:
        ign = next((e for e in events if e["name"].endswith(".ignition")), None)
        k_tw = 0 if ign is None else _sample_at(h.t_s, ign["time_s"])
    if k_tw is None:
        tw = None
    else:
        tw = float(vh.thrust_right_n[k_tw] / (vh.mass_right_kg[k_tw] * G0_MPS2))
    acc = np.concatenate([vh.acc_left_mps2, vh.acc_right_mps2])
    mach = np.asarray(h.mach, float)
    landed = status in ("landed", "impact_powered")
    return {
        "bodies": bodies_outputs(flight),
        "events": events,
        "rail_exit_time_s": t_exit,
        "rail_exit_speed_mps": v_exit,
        "rail_exit_air_speed_mps": u_exit,
        "liftoff_thrust_to_weight": tw,
        "max_acceleration_mps2": float(np.nanmax(acc)) if np.isfinite(acc).any() else None,
        "max_mach": float(np.nanmax(mach)) if np.isfinite(mach).any() else None,
        "apogee_above_ground_m": float(flight.summary["apogee_km"]) * 1e3 - ground,
        "impact_speed_mps": (_ground_speed(h.r_eci_m[-1], h.v_eci_mps[-1]) if landed
                             else None),
    }
