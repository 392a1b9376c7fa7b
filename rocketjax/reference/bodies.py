"""Independent reference flight of what comes down: spent stages and parachute descents
(NumPy + SciPy).

Reads the ``[[parachute]]`` tables of a scenario itself (name, body, ``cd_area_m2``, trigger,
``lag_s``); the spent stages' keys (``spent_cd``, ``spent_reference_area_m2``,
``impact_height_m``) and ``[payload] impact_height_m`` are read with the rest of the vehicle in
:mod:`rocketjax.reference.vehicle`, which flies the payload's flight (the main flight) with the
payload's canopies through :class:`Canopies`. The physics, as docs/scenario.md states it:

* a spent stage flies from the stack's state at its separation (ECI position and velocity at
  t = separation), with its dry mass plus any propellant left, no thrust, and drag
  0.5 rho |v_air| v_air spent_cd spent_reference_area_m2 (no cd_scale, no Mach table), under the
  same gravity, atmosphere (density_scale included) and wind as the main flight, to its own
  impact height (status ``landed``; ``no_impact`` at the flight's horizon);
* a body's canopies arm at its separation (the payload's at the later of the last separation
  and the last burnout); "apogee" triggers at the first moment at or after arming when the
  height rate is <= 0; ``altitude_m`` at the first downward crossing of ground_height_m +
  altitude_m after the apogee (at the apogee when the apogee is lower; at arming when the body
  is already descending below it); ``after_s`` at arming + value; ``after_burnout_s`` at
  max(arming, the burnout of the body's own stage (the payload: the last stage's) + value);
  full drag at trigger + lag_s; triggers and full times after the impact are ignored;
* among a body's canopies at full drag the one that reached full drag last counts (ties: the
  one listed later): drag 0.5 rho |v_air| v_air cd_area_m2 (density_scale in rho, no cd_scale),
  replacing the body's own;
* h is the height above the sphere (geocentric) or the WGS 84 ellipsoid (geodetic); its rate
  is up . v (up the radial unit vector or the ellipsoid normal; up . (omega x r) = 0, so the
  ECI and Earth-fixed velocities give the same rate).

Every trigger and full time is a located event: DOP853 is restarted there, at every altitude
where the air's formulas change, and at the impact; the body's apogee is the located event
dh/dt = 0 (or its separation point when it separates descending).
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass

import numpy as np
from scipy.integrate import solve_ivp

from rocketjax.core.constants import OMEGA_EARTH_RAD_S, R_EARTH_M
from rocketjax.reference import earth as rearth
from rocketjax.reference.flight import _rot_z

_DEG = math.pi / 180.0
W = OMEGA_EARTH_RAD_S
TRIGGER_KEYS = {"altitude_m": "altitude", "after_s": "after", "after_burnout_s": "after_burnout"}


# ---------------------------------------------------------------------------------------------
# The canopies, read from the raw tables
# ---------------------------------------------------------------------------------------------


@dataclass
class RefCanopy:
    name: str
    body: str  # "payload" or a separating stage's name
    cd_area: float  # Cd x S [m^2]
    trigger: str  # "apogee" | "altitude" | "after" | "after_burnout"
    value: float  # altitude above ground_height_m [m] / seconds; 0 for "apogee"
    lag: float  # trigger to full drag [s]
    index: int = 0  # file order among every canopy


def read_parachutes(data: dict, overrides=None) -> list[RefCanopy]:
    """The ``[[parachute]]`` tables of a scenario dict, in file order (``body`` defaults to
    ``"payload"``, ``lag_s`` to 0). ``overrides``: values by
    their input names; those named ``"parachute.NAME.cd_area_m2"`` / ``"parachute.NAME.lag_s"``
    replace the file's (the others are left to the vehicle's reader)."""
    out = []
    for k, t in enumerate(data.get("parachute", [])):
        trig = t["trigger"]
        if trig == "apogee":
            kind, value = "apogee", 0.0
        elif isinstance(trig, dict) and len(trig) == 1 and next(iter(trig)) in TRIGGER_KEYS:
            key, value = next(iter(trig.items()))
            kind, value = TRIGGER_KEYS[key], float(value)
        else:
            raise ValueError(f"parachute {t.get('name')!r}: trigger must be \"apogee\" or one of "
                             f"{sorted(TRIGGER_KEYS)} in a table, not {trig!r}")
        out.append(RefCanopy(name=str(t["name"]), body=str(t.get("body", "payload")),
                             cd_area=float(t["cd_area_m2"]), trigger=kind, value=value,
                             lag=float(t.get("lag_s", 0.0)), index=k))
    by_name = {c.name: c for c in out}
    for name, value in (overrides or {}).items():
        parts = name.split(".")
        if parts[0] != "parachute":
            continue
        if len(parts) != 3 or parts[1] not in by_name or parts[2] not in ("cd_area_m2", "lag_s"):
            raise ValueError(f"unknown override {name}")
        setattr(by_name[parts[1]], "cd_area" if parts[2] == "cd_area_m2" else "lag",
                float(value))
    for c in out:
        if not c.cd_area > 0.0 or not c.lag >= 0.0:
            raise ValueError(f"parachute {c.name!r}: cd_area_m2 must be > 0 and lag_s >= 0 "
                             f"(got {c.cd_area}, {c.lag})")
    return out


# ---------------------------------------------------------------------------------------------
# Geometry shared by every body
# ---------------------------------------------------------------------------------------------


def height_rate(am, y) -> float:
    """dh/dt [m/s] at the ECI state y: up . v (the ellipsoid normal on WGS 84, r / |r| on the
    sphere)."""
    x, yy, z = float(y[0]), float(y[1]), float(y[2])
    if am.wgs84:
        ex, ey, ez = am._up(x, yy, z)
    else:
        r = math.sqrt(x * x + yy * yy + z * z)
        ex, ey, ez = x / r, yy / r, z / r
    return ex * float(y[3]) + ey * float(y[4]) + ez * float(y[5])


def apogee_function(am):
    """A function of (t, y) with the sign of dh/dt (the located apogee's event)."""
    if am.wgs84:
        up_of = am._up

        def apogee(t, y):
            ex, ey, ez = up_of(float(y[0]), float(y[1]), float(y[2]))
            return ex * y[3] + ey * y[4] + ez * y[5]
    else:
        def apogee(t, y):
            return y[0] * y[3] + y[1] * y[4] + y[2] * y[5]
    return apogee


def launch_ecef_sphere(params) -> np.ndarray:
    lat, lon = float(params.latitude_deg) * _DEG, float(params.longitude_deg) * _DEG
    r = R_EARTH_M + float(params.altitude_m)
    return np.array([r * math.cos(lat) * math.cos(lon), r * math.cos(lat) * math.sin(lon),
                     r * math.sin(lat)])


def landing_point(am, params, gmst0: float, t_f: float, y_f) -> tuple:
    """(latitude [deg], longitude [deg], range from the launch point [km], speed relative to
    the ground [m/s]) of an impact state y_f (ECI) at t_f: geodetic latitude and the WGS 84
    geodesic on "wgs84", geocentric latitude and the great circle on the sphere."""
    r_rot = _rot_z(-(gmst0 + W * t_f), y_f[:3])
    if am.wgs84:
        lat_r, lon_r, _ = rearth.ecef_to_geodetic(*(float(c) for c in r_rot))
        lat, lon = math.degrees(lat_r), math.degrees(lon_r)
        rng = rearth.geodesic_range_m(float(params.latitude_deg) * _DEG,
                                      float(params.longitude_deg) * _DEG, lat_r, lon_r) / 1e3
    else:
        x, yy, z = (float(c) for c in r_rot)
        lat = math.degrees(math.atan2(z, math.hypot(x, yy)))
        lon = math.degrees(math.atan2(yy, x))
        r0 = launch_ecef_sphere(params)
        ang = math.atan2(float(np.linalg.norm(np.cross(r0, r_rot))), float(r0 @ r_rot))
        rng = R_EARTH_M * ang / 1e3
    vg = y_f[3:] - W * np.array([-y_f[1], y_f[0], 0.0])
    return lat, lon, rng, float(np.linalg.norm(vg))


# ---------------------------------------------------------------------------------------------
# Triggers and full times of one body's canopies
# ---------------------------------------------------------------------------------------------


class Canopies:
    """The trigger state of one body's canopies (``chutes``, file order).

    ``arm``: the arming time; ``burnout``: the burnout of the body's own stage (the payload: the
    last stage's); ``ground``: [earth] ground_height_m (the altitude triggers' zero); ``emit``:
    ``emit(name, t, y)`` records an event. The flight calls :meth:`at` at the start of every
    integration interval at or after arming, adds :meth:`bounds` to its restart times and
    :meth:`state_events` to its located events, and calls :meth:`on_event` when one of those
    ends an interval.
    """

    def __init__(self, chutes, arm: float, burnout: float, ground: float, emit):
        self.chutes = list(chutes)
        self.arm = float(arm)
        self.ground = float(ground)
        self.emit = emit
        n = len(self.chutes)
        self.trig = [math.nan] * n
        self.full = [math.nan] * n
        self.planned = [None] * n
        for i, c in enumerate(self.chutes):
            if c.trigger == "after":
                self.planned[i] = self.arm + c.value
            elif c.trigger == "after_burnout":
                self.planned[i] = max(self.arm, float(burnout) + c.value)
        self.past_apogee = False

    def __len__(self):
        return len(self.chutes)

    def _pending(self, i) -> bool:
        return math.isnan(self.trig[i])

    def bounds(self) -> list[float]:
        """Future restart times: the planned triggers and the full times not yet reached."""
        out = [p for i, p in enumerate(self.planned) if p is not None and self._pending(i)]
        out += [self.trig[i] + c.lag for i, c in enumerate(self.chutes)
                if not self._pending(i) and math.isnan(self.full[i])]
        return out

    def _fire(self, i, t, y):
        self.trig[i] = float(t)
        self.emit(f"{self.chutes[i].name}.trigger", t, y)

    def _apogee(self, t, y, h):
        self.past_apogee = True
        for i, c in enumerate(self.chutes):
            if not self._pending(i):
                continue
            if c.trigger == "apogee" or (c.trigger == "altitude" and h <= self.ground + c.value):
                self._fire(i, t, y)

    def _fulls(self, t, y):
        ready = [i for i, c in enumerate(self.chutes)
                 if not self._pending(i) and math.isnan(self.full[i])
                 and self.trig[i] + c.lag <= t]
        for i in sorted(ready, key=lambda i: (self.trig[i] + self.chutes[i].lag, i)):
            self.full[i] = self.trig[i] + self.chutes[i].lag
            self.emit(f"{self.chutes[i].name}.full", t, y)

    def at(self, t, y, h, hdot):
        """The state at the start of an interval at t (triggers due now fire, canopies due full
        now open)."""
        if t < self.arm:
            return
        for i, p in enumerate(self.planned):
            if p is not None and self._pending(i) and p <= t:
                self._fire(i, t, y)
        if not self.past_apogee and hdot <= 0.0:
            self._apogee(t, y, h)
        elif self.past_apogee:  # at or below a level (one reached with an air break's crossing)
            for i, c in enumerate(self.chutes):
                if (self._pending(i) and c.trigger == "altitude"
                        and h <= self.ground + c.value):
                    self._fire(i, t, y)
        self._fulls(t, y)

    def state_events(self, t, am):
        """(event functions, kinds) to locate over an interval starting at t."""
        if t < self.arm:
            return [], []
        evs, kinds = [], []
        waiting = [i for i, c in enumerate(self.chutes)
                   if self._pending(i) and c.trigger in ("apogee", "altitude")]
        if not waiting:
            return evs, kinds
        if not self.past_apogee:
            ev = apogee_function(am)
            ev.terminal, ev.direction = True, -1
            evs.append(ev)
            kinds.append("chute_apogee")
        else:
            frame = am._frame
            for i in waiting:
                level = self.ground + self.chutes[i].value

                def ev(t, y, level=level):
                    return frame(float(y[0]), float(y[1]), float(y[2]))[0] - level
                ev.terminal, ev.direction = True, -1
                evs.append(ev)
                kinds.append(f"chute_level:{i}")
        return evs, kinds

    def on_event(self, kind, t, y, h):
        if kind == "chute_apogee":
            self._apogee(t, y, h)
        else:
            self._fire(int(kind.split(":")[1]), t, y)
        self._fulls(t, y)

    def counting(self):
        """The index of the canopy whose drag counts (at full, latest full time, ties the later
        listed), or None."""
        at_full = [i for i in range(len(self.chutes)) if not math.isnan(self.full[i])]
        if not at_full:
            return None
        return max(at_full, key=lambda i: (self.full[i], self.chutes[i].index))

    def counting_cd_area(self):
        i = self.counting()
        return None if i is None else self.chutes[i].cd_area

    def table(self) -> list[dict]:
        return [{"name": c.name, "trigger_s": self.trig[i], "full_s": self.full[i]}
                for i, c in enumerate(self.chutes)]


# ---------------------------------------------------------------------------------------------
# A spent stage's flight
# ---------------------------------------------------------------------------------------------


class BodyFlight:
    """One spent body from (t0, y0) (ECI) to its impact height: gravity, the air and the wind of
    ``am`` (a ``_FullModel``), drag ``cd_area`` (its canopies' when one is at full), no thrust."""

    def __init__(self, am, params, name: str, t0: float, y0, mass: float, cd_area: float,
                 impact_h: float, chutes, arm: float, burnout: float, ground: float,
                 max_time_s: float, rtol: float = 1e-12):
        self.am = am
        self.p = params
        self.name = name
        self.t0 = float(t0)
        self.y0 = np.array(y0, float)
        self.mass = float(mass)
        self.own_cd_area = float(cd_area)
        self.impact_h = float(impact_h)
        self.max_time = float(max_time_s)
        self.rtol = rtol
        self.gmst0 = float(params.gmst0_deg) * _DEG
        self.events = []
        self.apogees = []
        self.ends = []  # (t, y) of every interval's ends
        self.canopies = Canopies(chutes, arm, burnout, ground, self._event)
        self.n_segments = 0

    def _event(self, name, t, y6):
        h = self.am.height_m(y6[:3])
        vg = np.asarray(y6[3:]) - W * np.array([-y6[1], y6[0], 0.0])
        self.events.append({"name": name, "body": self.name, "time_s": float(t),
                            "altitude_m": float(h), "speed_mps": float(np.linalg.norm(vg))})

    def _rhs(self, j, cd_area):
        am = self.am
        a_p, w_p = am.atm_piece[j], am.wind_piece[j]
        k = 0.5 * cd_area / self.mass

        def rhs(t, y):
            s = y.tolist()
            _, rho, _, (ux, uy, uz), u, *_ = am.air(s, a_p, w_p)
            gx, gy, gz = am._gravity(s[0], s[1], s[2])
            d = k * rho * u
            return [s[3], s[4], s[5], gx - d * ux, gy - d * uy, gz - d * uz]

        return rhs

    def fly(self):
        am = self.am
        t, y = self.t0, self.y0
        atol6 = self.rtol * np.array([R_EARTH_M] * 3 + [1.0e4] * 3)
        h = am.height_m(y[:3])
        j = bisect.bisect_right(am.breaks, h)
        apogee_fn = apogee_function(am)
        frame = am._frame
        self.ends.append((t, y.copy()))
        if h <= self.impact_h and height_rate(am, y) <= 0.0:
            self.status = "landed"
            self._event(f"{self.name}.impact", t, y)
            self.t_end, self.y_end = t, y
            return self
        status = None
        while status is None:
            if t >= self.max_time:
                status = "no_impact"
                break
            self.canopies.at(t, y, am.height_m(y[:3]), height_rate(am, y))
            cda = self.canopies.counting_cd_area()
            cda = self.own_cd_area if cda is None else cda
            t_next = min([b for b in self.canopies.bounds() if b > t] + [self.max_time])

            def impact(tt, yy):
                return frame(float(yy[0]), float(yy[1]), float(yy[2]))[0] - self.impact_h
            impact.terminal, impact.direction = True, -1
            apogee_fn.terminal, apogee_fn.direction = False, -1
            evs, kinds = [impact, apogee_fn], ["impact", "apogee"]
            if j > 0 and am.breaks[j - 1] > self.impact_h:
                def down(tt, yy, lv=am.breaks[j - 1]):
                    return frame(float(yy[0]), float(yy[1]), float(yy[2]))[0] - lv
                down.terminal, down.direction = True, -1
                evs.append(down)
                kinds.append("down")
            if j < len(am.breaks):
                def up(tt, yy, lv=am.breaks[j]):
                    return frame(float(yy[0]), float(yy[1]), float(yy[2]))[0] - lv
                up.terminal, up.direction = True, 1
                evs.append(up)
                kinds.append("up")
            ce, ck = self.canopies.state_events(t, am)
            evs += ce
            kinds += ck
            sol = solve_ivp(self._rhs(j, cda), (t, t_next), y, method="DOP853", rtol=self.rtol,
                            atol=atol6, events=evs, dense_output=False)
            if sol.status < 0:
                raise RuntimeError(f"reference integration of {self.name} failed at t={t}: "
                                   f"{sol.message}")
            self.n_segments += 1
            for te, ye in zip(sol.t_events[1], sol.y_events[1]):
                self.apogees.append((float(te), np.array(ye)))
            hit = next((kind for k, kind in enumerate(kinds)
                        if kind != "apogee" and len(sol.t_events[k])), None)
            t = float(sol.t[-1])
            y = np.array(sol.y[:, -1])
            self.ends.append((t, y.copy()))
            if hit == "impact":
                status = "landed"
                self._event(f"{self.name}.impact", t, y)
                break
            if hit == "up":
                j += 1
            elif hit == "down":
                j -= 1
            elif hit is not None:  # a canopy's trigger
                if hit == "chute_apogee":
                    self.apogees.append((t, y.copy()))
                h = am.height_m(y[:3])
                self.canopies.on_event(hit, t, y, h)
                if hit != "chute_apogee" and j > 0 and abs(h - am.breaks[j - 1]) < 1e-6:
                    j -= 1  # a trigger level on an air break: the crossing scipy dropped with it
        self.status = status
        self.t_end, self.y_end = t, y
        return self

    def summary(self) -> dict:
        am = self.am
        cands = self.apogees + self.ends
        t_apo, y_apo = max(cands, key=lambda e: am.height_m(e[1][:3]))
        self._event(f"{self.name}.apogee", t_apo, y_apo)
        if self.status == "landed":
            lat, lon, rng, speed = landing_point(am, self.p, self.gmst0, self.t_end, self.y_end)
            descent = (-height_rate(am, self.y_end) if self.canopies.counting() is not None
                       else math.nan)
        else:
            lat = lon = rng = speed = descent = math.nan
        table = self.canopies.table()
        return {
            "name": self.name,
            "status": self.status,
            "separation_time_s": self.t0,
            "r_eci_sep_m": np.array(self.y0[:3]),
            "v_eci_sep_mps": np.array(self.y0[3:]),
            "flight_time_s": self.t_end,
            "landing_lat_deg": lat,
            "landing_lon_deg": lon,
            "range_km": rng,
            "impact_speed_mps": speed,
            "descent_rate_mps": descent,
            "apogee_km": am.height_m(y_apo[:3]) / 1e3,
            "apogee_time_s": float(t_apo),
            "r_eci_land_m": np.array(self.y_end[:3]),
            "v_eci_land_mps": np.array(self.y_end[3:]),
            "chutes": table,
            "chute_trigger_s": [c["trigger_s"] for c in table],
            "chute_full_s": [c["full_s"] for c in table],
            "events": sorted(self.events, key=event_rank),
            "n_segments": self.n_segments,
        }


EVENT_ORDER = ("liftoff", "rail.exit", "ignition", "burnout", "separation", "trigger", "full",
               "apogee", "impact")


def event_rank(e):
    name = e["name"]
    kind = name if name in ("liftoff", "rail.exit") else name.rsplit(".", 1)[-1]
    return (round(e["time_s"], 9), EVENT_ORDER.index(kind))
