"""Independent reference flight of real vehicles: stages, thrust curves, pressure thrust,
guidance, the launch rail, ground height (NumPy + SciPy).

Reads the vehicle sections of a scenario itself (the raw TOML tables: ``[[stage]]``,
``[payload]``, ``[guidance]``, ``[launch] rail_length_m``, ``[earth] ground_height_m``, and the
motor files through :mod:`rocketjax.reference.motors`), so it shares no parsing with the
scenario package; the launch site, epoch angle, atmosphere, wind and Earth model come from the
``FlightParams``/``ModelConfig`` as for :func:`rocketjax.reference.reference_flight` (the air and
Earth through its ``_FullModel``). The physics, as docs/scenario.md states it:

* schedule: stage k ignites at the previous separation (0 for stage 1) plus its ignition delay,
  burns out after its burn time (a curve: its last time / thrust_scale; constant: propellant /
  (mass flow x thrust_scale)), separates after its separation delay (the last stage only when it
  separates); at a separation the stack loses the stage's dry mass and unburnt propellant, and
  its drag becomes the next stage's (the payload's when none is left);
* thrust: k s F(s tau) on a curve (linear between points), k mdot s c constant, plus
  (p_ref - p) A_e from ignition to burnout with p = rho R T of the atmosphere, delivered as
  max(., 0); mass flow s F(s tau) m_prop / I (curve) or mdot s (constant), so the propellant
  burns exactly;
* direction: along the rail while on it, else the guidance table's elevation/azimuth (plus the
  launch angles' offsets from the scenario's) in the local east-north-up frame while the table
  covers t, else along the air-relative velocity;
* rail: in the Earth-fixed frame s' = v, v' = a . u with gravity and the centrifugal term, at rest
  while a . u <= 0; free flight from s = L with the velocity v u;
* statuses: ``landed``/``impact_powered`` (impact at ``ground_height_m`` after/before the last
  burnout), ``no_impact``, ``no_liftoff`` (still at rest on the rail after the last burnout),
  ``orbit`` (osculating perigee more than 150 km above the Earth's radius at the last burnout).

DOP853 is restarted at every event: each ignition, burnout and separation, every thrust-curve
point, every guidance point, the lift-off, the rail exit, a stop on the rail, the delivered thrust
through 0, every altitude where the air's formulas change, every Mach node of the stack's cd
table, and the impact; the apogee is the located event dh/dt = 0.
"""

from __future__ import annotations

import bisect
import csv
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from scipy.integrate import solve_ivp
from scipy.optimize import brentq, minimize_scalar

from rocketjax.core.constants import (
    MU_EARTH_M3_S2,
    OMEGA_EARTH_RAD_S,
    R_EARTH_M,
    WGS84_A_M,
    WGS84_GM_M3_S2,
)
from rocketjax.core.params import FlightParams, ModelConfig
from rocketjax.reference import bodies, motors
from rocketjax.reference import earth as rearth
from rocketjax.reference.flight import _FullModel, _rot_z

_DEG = math.pi / 180.0
W = OMEGA_EARTH_RAD_S
ORBIT_PERIGEE_M = 150000.0


# ---------------------------------------------------------------------------------------------
# The vehicle, read from the raw tables
# ---------------------------------------------------------------------------------------------


@dataclass
class RefStage:
    name: str
    dry: float
    prop: float
    area: float
    cd: float | None  # constant cd, or None with a table
    mach: list = field(default_factory=list)  # cd table nodes
    cd_table: list = field(default_factory=list)
    form: str = "constant"  # "constant" | "curve"
    mdot: float = 0.0
    ve: float = 0.0
    t_curve: list = field(default_factory=list)
    f_curve: list = field(default_factory=list)
    thrust_scale: float = 1.0
    isp_scale: float = 1.0
    cd_scale: float = 1.0
    exit_area: float = 0.0
    p_ref: float = 0.0
    ign_delay: float = 0.0
    sep_delay: float = 0.0
    separates: bool = True
    spent_cd: float = 1.0  # the spent body's drag (spent_cd x spent_area)
    spent_area: float = math.nan  # default: area
    impact_h: float | None = None  # the spent body's ground (None: ground_height_m)

    def impulse(self) -> float:
        t, f = self.t_curve, self.f_curve
        return sum(0.5 * (f[j] + f[j + 1]) * (t[j + 1] - t[j]) for j in range(len(t) - 1))

    def burn_time(self) -> float:
        if self.form == "curve":
            return self.t_curve[-1] / self.thrust_scale
        return self.prop / (self.mdot * self.thrust_scale)

    def curve_times(self) -> list[float]:
        """Times of the curve points from ignition (scaled)."""
        if self.form == "curve":
            return [t / self.thrust_scale for t in self.t_curve]
        return [0.0, self.burn_time()]

    def raw_thrust(self, tau: float) -> float:
        """k s F(s tau) (or k mdot s c) without the pressure term, tau from ignition clipped into
        the burn (whether the stage burns is the segment's state, so a segment ending at burnout
        sees the curve's last value there)."""
        tau = min(max(tau, 0.0), self.burn_time())
        if self.form == "curve":
            x = self.thrust_scale * tau
            return self.isp_scale * self.thrust_scale * float(np.interp(x, self.t_curve,
                                                                          self.f_curve))
        return self.isp_scale * self.mdot * self.thrust_scale * self.ve

    def burned(self, tau: float) -> float:
        """Propellant burnt by tau after ignition [kg]."""
        if tau <= 0.0:
            return 0.0
        if tau >= self.burn_time():
            return self.prop
        if self.form == "constant":
            return self.mdot * self.thrust_scale * tau
        x = self.thrust_scale * tau
        t, f = self.t_curve, self.f_curve
        j = max(bisect.bisect_right(t, x) - 1, 0)
        acc = sum(0.5 * (f[i] + f[i + 1]) * (t[i + 1] - t[i]) for i in range(j))
        slope = (f[j + 1] - f[j]) / (t[j + 1] - t[j])
        d = x - t[j]
        acc += f[j] * d + 0.5 * slope * d * d
        return self.prop * acc / self.impulse()

    def cd_at(self, mach: float, piece: int) -> float:
        if self.cd is not None:
            return self.cd
        n = len(self.mach)
        if piece <= 0:
            return self.cd_table[0]
        if piece >= n:
            return self.cd_table[-1]
        x0, x1 = self.mach[piece - 1], self.mach[piece]
        c0, c1 = self.cd_table[piece - 1], self.cd_table[piece]
        return c0 + (c1 - c0) * (mach - x0) / (x1 - x0)


@dataclass
class RefVehicle:
    stages: list
    payload_mass: float
    payload_cd: float
    payload_area: float
    guidance: tuple | None  # (t, el, az) lists
    ref_az: float
    ref_el: float
    rail: float  # 0: no rail
    ground: float
    names: tuple = ()
    payload_impact_h: float | None = None  # None: ground
    canopies: list = field(default_factory=list)  # bodies.RefCanopy, file order


def _csv_table(path, cols):
    out = {c: [] for c in cols}
    with open(path, newline="", encoding="utf-8-sig") as f:
        rows = [r for r in csv.reader(f) if r and not r[0].strip().startswith("#")]
    head = [h.strip() for h in rows[0]]
    for r in rows[1:]:
        for c in cols:
            out[c].append(float(r[head.index(c)]))
    return out


def _stage_from_table(t: dict, last: bool, base: Path) -> RefStage:
    st = RefStage(name=t["name"], dry=float(t["dry_mass_kg"]), prop=math.nan,
                  area=float(t["reference_area_m2"]), cd=None)
    if "aerodynamics" in t:
        a = t["aerodynamics"]
        if "file" in a:
            tab = _csv_table(base / a["file"], ("mach", "cd"))
            st.mach, st.cd_table = tab["mach"], tab["cd"]
        else:
            st.mach, st.cd_table = [float(x) for x in a["mach"]], [float(x) for x in a["cd"]]
    else:
        st.cd = float(t["cd"])
    prop = t.get("propellant_mass_kg")
    if "mass_flow_kgps" in t:
        st.form, st.mdot, st.ve = "constant", float(t["mass_flow_kgps"]), float(
            t["exhaust_velocity_mps"])
        st.prop = float(prop)
    else:
        st.form = "curve"
        if "motor_file" in t:
            times, thrusts, mprop, _ = motors.read_curve(base / t["motor_file"])
            st.p_ref = 101325.0
        else:
            times, thrusts, mprop = ([float(x) for x in t["thrust_time_s"]],
                                     [float(x) for x in t["thrust_n"]], None)
        st.t_curve, st.f_curve = [float(x) for x in times], [float(x) for x in thrusts]
        if prop is not None:
            st.prop = float(prop)
        elif mprop is not None:
            st.prop = mprop
        else:
            st.prop = st.impulse() / float(t["exhaust_velocity_mps"])
    st.exit_area = float(t.get("nozzle_exit_area_m2", 0.0))
    st.p_ref = float(t.get("reference_pressure_pa", st.p_ref))
    st.ign_delay = float(t.get("ignition_delay_s", 0.0))
    st.sep_delay = float(t.get("separation_delay_s", 0.0))
    st.separates = bool(t.get("separates", not last))
    st.spent_cd = float(t.get("spent_cd", 1.0))
    st.spent_area = float(t.get("spent_reference_area_m2", st.area))
    if "impact_height_m" in t:
        st.impact_h = float(t["impact_height_m"])
    return st


def read_vehicle(data: dict, params: FlightParams, base_dir=".", overrides=None) -> RefVehicle:
    """The vehicle of a scenario dict (as ``tomllib`` reads it). ``overrides``: values by their
    input names (``"stage.NAME.KEY"``, ``"payload.mass_kg"``, ``"payload.cd"``,
    ``"rail_length_m"``, ``"parachute.NAME.cd_area_m2"``, ``"parachute.NAME.lag_s"``) that
    replace the file's (a dispersed sample). With ``[vehicle]`` the single non-separating stage
    ``vehicle`` takes its values from ``params`` (the leaves). The ``[[parachute]]`` tables are
    read by :func:`rocketjax.reference.bodies.read_parachutes`."""
    base = Path(base_dir)
    launch = data.get("launch", {})
    earth = data.get("earth", {})
    if "stage" in data:
        tables = data["stage"]
        stages = [_stage_from_table(t, i == len(tables) - 1, base) for i, t in enumerate(tables)]
        pay = data.get("payload", {})
        pm, pcd, pa = (float(pay.get("mass_kg", 0.0)), float(pay.get("cd", 0.0)),
                       float(pay.get("reference_area_m2", 0.0)))
    else:
        p = params
        st = RefStage(name="vehicle", dry=float(p.initial_mass_kg) - float(p.fuel_mass_kg),
                      prop=float(p.fuel_mass_kg), area=float(p.reference_area_m2),
                      cd=None if np.size(p.aero_mach) else float(p.cd), form="constant",
                      mdot=float(p.mass_flow_kgps), ve=float(p.exhaust_velocity_mps),
                      separates=False)
        if np.size(p.aero_mach):
            st.mach = [float(x) for x in np.asarray(p.aero_mach) if math.isfinite(x)]
            st.cd_table = [float(x) for x in np.asarray(p.aero_cd)[:len(st.mach)]]
        stages, pm, pcd, pa = [st], 0.0, 0.0, 0.0
    g = data.get("guidance")
    guidance = None
    if g is not None:
        guidance = ([float(x) for x in g["time_s"]], [float(x) for x in g["elevation_deg"]],
                    [float(x) for x in g["azimuth_deg"]])
    veh = RefVehicle(stages=stages, payload_mass=pm, payload_cd=pcd, payload_area=pa,
                     guidance=guidance, ref_az=float(launch.get("azimuth_deg", 90.0)),
                     ref_el=float(launch.get("elevation_deg", 60.0)),
                     rail=float(launch.get("rail_length_m", 0.0)),
                     ground=float(earth.get("ground_height_m", 0.0)),
                     names=tuple(s.name for s in stages))
    pay_h = data.get("payload", {}).get("impact_height_m")
    veh.payload_impact_h = None if pay_h is None else float(pay_h)
    veh.canopies = bodies.read_parachutes(data, overrides)
    bodies_known = ("payload",) + tuple(s.name for s in stages if s.separates)
    for c in veh.canopies:
        if c.body not in bodies_known:
            raise ValueError(f"parachute {c.name!r}: body {c.body!r} is not one of "
                             f"{', '.join(bodies_known)}")
    keymap = {"dry_mass_kg": "dry", "propellant_mass_kg": "prop", "ignition_delay_s": "ign_delay",
              "separation_delay_s": "sep_delay", "cd": "cd", "cd_scale": "cd_scale",
              "thrust_scale": "thrust_scale", "isp_scale": "isp_scale", "spent_cd": "spent_cd"}
    for name, value in (overrides or {}).items():
        parts = name.split(".")
        if parts[0] == "parachute":
            continue  # read_parachutes took it
        if parts[0] == "stage":
            st = stages[veh.names.index(parts[1])]
            setattr(st, keymap[parts[2]], float(value))
        elif name == "payload.mass_kg":
            veh.payload_mass = float(value)
        elif name == "payload.cd":
            veh.payload_cd = float(value)
        elif name == "rail_length_m":
            veh.rail = float(value)
        else:
            raise ValueError(f"unknown override {name}")
    return veh


# ---------------------------------------------------------------------------------------------
# Schedule and mass
# ---------------------------------------------------------------------------------------------


class Schedule:
    """Ignition, burnout and separation times of the stages, and the stack's mass and drag."""

    def __init__(self, veh: RefVehicle):
        self.veh = veh
        self.ign, self.bo, self.sep = [], [], []
        t = 0.0
        for st in veh.stages:
            ign = t + st.ign_delay
            bo = ign + st.burn_time()
            sep = bo + st.sep_delay if st.separates else math.inf
            self.ign.append(ign)
            self.bo.append(bo)
            self.sep.append(sep)
            t = sep
        self.last_burnout = self.bo[-1]

    def times(self) -> list[float]:
        """Every scheduled segment boundary: ignitions, curve points, burnouts, separations."""
        out = set()
        for st, ign, sep in zip(self.veh.stages, self.ign, self.sep):
            out.update(ign + tc for tc in st.curve_times())
            if math.isfinite(sep):
                out.add(sep)
        g = self.veh.guidance
        if g is not None:
            out.update(g[0])
        return sorted(out)

    def n_separated(self, t: float) -> int:
        """Stages gone at time t (a separation at t counts as done)."""
        return sum(1 for s in self.sep if s <= t)

    def mass(self, t: float, n_sep: int) -> float:
        m = self.veh.payload_mass
        for i, st in enumerate(self.veh.stages):
            if i >= n_sep:
                m += st.dry + st.prop - st.burned(t - self.ign[i])
        return m

    def burning(self, t: float):
        """Index of the stage burning over [t, next boundary), or None."""
        for i in range(len(self.ign)):
            if self.ign[i] <= t < self.bo[i]:
                return i
        return None

    def drag_of(self, n_sep: int):
        """(stage or None, area, cd scale of the stage) of the stack's lowest body."""
        if n_sep < len(self.veh.stages):
            st = self.veh.stages[n_sep]
            return st, st.area
        return None, self.veh.payload_area


# ---------------------------------------------------------------------------------------------
# The flight
# ---------------------------------------------------------------------------------------------


class _Seg:
    """One restart interval with a 6-state ECI dense output."""

    def __init__(self, t, y, state, piece, n_sep, rail):
        self.t = np.asarray(t, float)
        self.y = np.asarray(y, float)
        self.state = state
        self.piece = piece
        self.n_sep = n_sep
        self.rail = rail
        self.t0, self.t1 = float(self.t[0]), float(self.t[-1])


class VehicleFlight:
    """The reference flight of one vehicle (see the module docstring)."""

    def __init__(self, params: FlightParams, model: ModelConfig, veh: RefVehicle,
                 rtol: float = 1e-12, max_time_s: float = 7200.0):
        self.p = params
        self.model = model
        self.veh = veh
        self.air_model = _FullModel(params, model)
        self.sched = Schedule(veh)
        self.rtol = rtol
        self.max_time = max_time_s
        self.cd_scale = float(params.cd_scale)
        self.gas = self.air_model.atm.gas_constant
        self.d_az = float(params.azimuth_deg) - veh.ref_az
        self.d_el = float(params.elevation_deg) - veh.ref_el
        self.gmst0 = float(params.gmst0_deg) * _DEG
        self.events = []
        self.apogees = []
        self.segments = []
        # the payload's ground, its canopies and the stack's state at each separation
        self.impact_h = veh.ground if veh.payload_impact_h is None else veh.payload_impact_h
        seps = [s for s in self.sched.sep if math.isfinite(s)]
        self.arm = max(seps + [self.sched.last_burnout])
        chutes = [c for c in veh.canopies if c.body == "payload"]
        self.canopies = (bodies.Canopies(chutes, self.arm, self.sched.last_burnout, veh.ground,
                                         self._event) if chutes else None)
        self._canopy_cda = None  # Cd x S of the canopy that counts, None: the stack's own drag
        self.sep_states = {}

    # --- pieces ---------------------------------------------------------------------------

    def mach_nodes(self, n_sep):
        if self._canopy_cda is not None:
            return []
        st, _ = self.sched.drag_of(n_sep)
        return st.mach if st is not None and st.cd is None else []

    def piece_at(self, s6, n_sep):
        am = self.air_model
        h = am._frame(s6[0], s6[1], s6[2])[0]
        j = bisect.bisect_right(am.breaks, h)
        mach = am.air(list(s6), am.atm_piece[j], am.wind_piece[j])[5]
        return j, bisect.bisect_right(self.mach_nodes(n_sep), mach)

    # --- forces ---------------------------------------------------------------------------

    def thrust(self, t, i, rho, temp):
        """Delivered thrust of stage i at t (before the clamp) [N]."""
        if i is None:
            return 0.0
        st = self.veh.stages[i]
        f = st.raw_thrust(t - self.sched.ign[i])
        if st.exit_area > 0.0:
            f += (st.p_ref - rho * self.gas * temp) * st.exit_area
        return f

    def cd_area(self, n_sep, mach, p):
        if self._canopy_cda is not None:
            return self._canopy_cda
        st, area = self.sched.drag_of(n_sep)
        if st is None:
            return self.veh.payload_cd * self.cd_scale * area
        return st.cd_at(mach, p) * st.cd_scale * self.cd_scale * area

    def guidance_dir(self, t, x, y, z):
        """Unit thrust direction from the table in ECI at t, or None outside the table."""
        g = self.veh.guidance
        if g is None or not g[0][0] <= t < g[0][-1]:
            return None
        el = (float(np.interp(t, g[0], g[1])) + self.d_el) * _DEG
        az = (float(np.interp(t, g[0], g[2])) + self.d_az) * _DEG
        _, sp, cp = self.air_model._frame(x, y, z)
        rxy = math.hypot(x, y)
        cl, sl = (x / rxy, y / rxy) if rxy > 0.0 else (1.0, 0.0)
        e = (-sl, cl, 0.0)
        n = (-sp * cl, -sp * sl, cp)
        u = (cp * cl, cp * sl, sp)
        ce, se, ca, sa = math.cos(el), math.sin(el), math.cos(az), math.sin(az)
        return tuple(ce * sa * e[k] + ce * ca * n[k] + se * u[k] for k in range(3))

    def free_rhs(self, piece, n_sep, burning, clamped, guided):
        am = self.air_model
        j, p = piece
        a_p, w_p = am.atm_piece[j], am.wind_piece[j]
        sched = self.sched

        def rhs(t, y):
            s = y.tolist()
            _, rho, temp, (ux, uy, uz), u, mach, _, _ = am.air(s, a_p, w_p)
            gx, gy, gz = am._gravity(s[0], s[1], s[2])
            m = sched.mass(t, n_sep)
            f = 0.0 if clamped else max(self.thrust(t, burning, rho, temp), 0.0)
            d = 0.5 * rho * u * self.cd_area(n_sep, mach, p) / m
            ax, ay, az = gx - d * ux, gy - d * uy, gz - d * uz
            if f > 0.0:
                dirn = self.guidance_dir(t, s[0], s[1], s[2]) if guided else None
                if dirn is None:
                    if u > 0.0:
                        ax, ay, az = ax + f / m * ux / u, ay + f / m * uy / u, az + f / m * uz / u
                else:
                    ax, ay, az = ax + f / m * dirn[0], ay + f / m * dirn[1], az + f / m * dirn[2]
            return [s[3], s[4], s[5], ax, ay, az]

        return rhs

    # --- rail -------------------------------------------------------------------------------

    def rail_geometry(self):
        p = self.p
        lat, lon = float(p.latitude_deg) * _DEG, float(p.longitude_deg) * _DEG
        if self.model.earth == "wgs84":
            r0 = np.array(rearth.geodetic_to_ecef(lat, lon, float(p.altitude_m)))
            e, n, up = (np.array(v) for v in rearth.enu_basis(lat, lon))
        else:
            r = R_EARTH_M + float(p.altitude_m)
            r0 = np.array([r * math.cos(lat) * math.cos(lon), r * math.cos(lat) * math.sin(lon),
                           r * math.sin(lat)])
            sl, cl, so, co = math.sin(lat), math.cos(lat), math.sin(lon), math.cos(lon)
            e, n, up = np.array([-so, co, 0.0]), np.array([-sl * co, -sl * so, cl]), np.array(
                [cl * co, cl * so, sl])
        az, el = float(p.azimuth_deg) * _DEG, float(p.elevation_deg) * _DEG
        u = math.cos(el) * math.sin(az) * e + math.cos(el) * math.cos(az) * n + math.sin(el) * up
        return r0, u

    def rail_accel(self, t, s, v, piece, burning, clamped):
        """(a . u, ECEF position, air-relative velocity (ECEF), thrust) on the rail."""
        am = self.air_model
        j, p = piece
        r = self.r0 + s * self.u
        x, y, z = float(r[0]), float(r[1]), float(r[2])
        h, sp, cp = am._frame(x, y, z)
        rho, temp = am.atm.in_piece(h, am.atm_piece[j])
        we = wn = 0.0
        if am.wind is not None:
            we, wn = am.wind.in_piece(h, am.wind_piece[j])
        rxy = math.hypot(x, y)
        cl, sl = (x / rxy, y / rxy) if rxy > 0.0 else (1.0, 0.0)
        wvec = we * np.array([-sl, cl, 0.0]) + wn * np.array([-sp * cl, -sp * sl, cp])
        vair = v * self.u - wvec
        ua = float(np.linalg.norm(vair))
        mach = ua / am.atm.speed_of_sound_mps(max(temp, 1e-3))
        m = self.sched.mass(t, 0)
        f = 0.0 if clamped else max(self.thrust(t, burning, rho, temp), 0.0)
        # the cd table's piece at the current Mach number (Mach nodes are not located on the
        # rail: the table is continuous, and the step control takes its kinks)
        p = bisect.bisect_right(self.mach_nodes(0), mach)
        drag = -0.5 * rho * ua * self.cd_area(0, mach, p) * vair
        g = np.array(am._gravity(x, y, z))
        cent = W * W * np.array([x, y, 0.0])
        a = (f * self.u + drag) / m + g + cent
        return float(a @ self.u), r, vair, f, mach, h

    def rail_state_eci(self, t, s, v):
        th = self.gmst0 + W * t
        r = self.r0 + s * self.u
        r_eci = _rot_z(th, r)
        v_eci = _rot_z(th, v * self.u) + W * np.array([-r_eci[1], r_eci[0], 0.0])
        return np.concatenate([r_eci, v_eci])

    # --- the loop ---------------------------------------------------------------------------

    def _event(self, name, t, y6, body="payload"):
        h = self.air_model.height_m(y6[:3])
        vg = np.asarray(y6[3:]) - W * np.array([-y6[1], y6[0], 0.0])
        self.events.append({"name": name, "body": body, "time_s": float(t),
                            "altitude_m": float(h), "speed_mps": float(np.linalg.norm(vg))})

    def _clamped_at(self, t, burning, rho, temp, t_next):
        if burning is None:
            return False
        f0 = self.thrust(t, burning, rho, temp)
        if f0 == 0.0:
            f0 = self.thrust(t + 1e-9 * max(1.0, t_next - t), burning, rho, temp)
        return f0 < 0.0

    def fly(self):
        sched, veh, am = self.sched, self.veh, self.air_model
        bounds = sorted(set(min(b, self.max_time) for b in sched.times() if b > 0.0)
                        | {self.max_time})
        on_rail = veh.rail > 0.0
        t = 0.0
        status = None
        atol6 = self.rtol * np.array([R_EARTH_M] * 3 + [1.0e4] * 3)
        self.rail_exit = None
        self.liftoff_t = None
        self.burnout_state = None
        if on_rail:
            self.r0, self.u = self.rail_geometry()
            s, v = 0.0, 0.0
            y = self.rail_state_eci(0.0, 0.0, 0.0)
        else:
            r0, v0 = am.initial_state()
            y = np.concatenate([r0, v0])
        self._emit_schedule(0.0, y)
        liftoff_grid = self._liftoff_grid() if not on_rail else []
        fresh = True  # piece and clamp to be taken afresh (a schedule boundary, a rail exit)
        piece = clamped = None
        while status is None:
            if t >= self.max_time:
                status = "no_impact"
                break
            t_next = min(b for b in bounds if b > t)
            burning = sched.burning(t)
            n_sep = sched.n_separated(t)
            if on_rail:
                piece = self.piece_at(y, 0)
                status, t, y, s, v, on_rail = self._rail_segment(t, t_next, s, v, piece,
                                                                 burning, status)
                if status is None and on_rail and t >= t_next:
                    self._emit_schedule(t, y)
                    if t >= sched.last_burnout and v <= 0.0:
                        status = "no_liftoff"
                fresh = True
                continue
            if self.canopies is not None and t >= self.arm:
                # triggers due now fire, canopies due full now open; then their next times
                self.canopies.at(t, y, am.height_m(y[:3]), bodies.height_rate(am, y))
                cda = self.canopies.counting_cd_area()
                if cda != self._canopy_cda:
                    self._canopy_cda = cda  # no Mach table under a canopy: Mach piece 0
                    if piece is not None:
                        piece = (piece[0], 0)
                t_next = min([t_next] + [b for b in self.canopies.bounds() if t < b < t_next])
            later = [tk for tk in liftoff_grid if tk > t * (1 + 1e-12)]
            t_end = min([t_next] + later[:1])
            max_step = (later[0] - t) / 40.0 if later else math.inf
            if fresh:
                piece = self.piece_at(y, n_sep)
                j = piece[0]
                _, rho, temp, *_ = am.air(y.tolist(), am.atm_piece[j], am.wind_piece[j])
                clamped = self._clamped_at(t, burning, rho, temp, t_end)
                fresh = False
            guided = veh.guidance is not None and veh.guidance[0][0] <= t < veh.guidance[0][-1]
            rhs = self.free_rhs(piece, n_sep, burning, clamped, guided)
            evs, kinds = self._free_events(piece, n_sep, burning, clamped)
            if self.canopies is not None:
                chute_evs, chute_kinds = self.canopies.state_events(t, am)
                evs, kinds = evs + chute_evs, kinds + chute_kinds
            sol = solve_ivp(rhs, (t, t_end), y, method="DOP853", rtol=self.rtol, atol=atol6,
                            events=evs, dense_output=True, max_step=max_step)
            if sol.status < 0:
                raise RuntimeError(f"reference integration failed at t={t}: {sol.message}")
            hit = None
            for k, kind in enumerate(kinds):
                if kind not in ("apogee", "lowest") and len(sol.t_events[k]):
                    hit = kind
                    break
            t_dip = self._missed_impact(sol, kinds.index("lowest"))
            if t_dip is not None:  # a dip through the ground inside one step: the impact
                keep = sol.t < t_dip
                sol.t = np.append(sol.t[keep], t_dip)
                sol.y = np.column_stack([sol.y[:, keep], sol.sol(t_dip)])
                hit = "impact"
            k_apo = kinds.index("apogee")
            for te, ye in zip(sol.t_events[k_apo], sol.y_events[k_apo]):
                if t_dip is None or te < t_dip:
                    self.apogees.append((float(te), np.array(ye)))
            self.segments.append(_Seg(sol.t, sol.y, sol.sol, piece, n_sep, False))
            t = float(sol.t[-1])
            y = np.array(sol.y[:, -1])
            if hit == "impact":
                status = "impact_powered" if t < sched.last_burnout else "landed"
                self._event("payload.impact", t, y)
                break
            if hit is not None and hit.startswith("chute_"):
                if hit == "chute_apogee":
                    self.apogees.append((t, np.array(y)))
                self.canopies.on_event(hit, t, y, am.height_m(y[:3]))
                j = piece[0]
                if (hit != "chute_apogee" and j > 0
                        and abs(am.height_m(y[:3]) - am.breaks[j - 1]) < 1e-6):
                    # a trigger level on an air break: the crossing scipy dropped with it
                    piece, clamped = self._next_piece(piece, "down", y, n_sep, clamped)
            elif hit is not None:
                piece, clamped = self._next_piece(piece, hit, y, n_sep, clamped)
            if t >= t_next:
                self._emit_schedule(t, y)
                fresh = True
                if self._orbit_check(t, y):
                    status = "orbit"
        self.status = status
        self.t_end = t
        self.y_end = y
        return self

    def _next_piece(self, piece, kind, y, n_sep, clamped):
        """(piece, clamp) after a located crossing, by its direction."""
        j, p = piece
        if kind == "thrust0":
            return piece, not clamped
        if kind == "mach_up":
            return (j, p + 1), clamped
        if kind == "mach_down":
            return (j, p - 1), clamped
        am = self.air_model
        j = j + 1 if kind == "up" else j - 1
        mach = am.air(y.tolist(), am.atm_piece[j], am.wind_piece[j])[5]
        return (j, bisect.bisect_right(self.mach_nodes(n_sep), mach)), clamped

    def _liftoff_grid(self):
        """Capped steps through the lift-off turn-over (launch speed / thrust acceleration)."""
        speed = float(self.p.speed_mps)
        if speed <= 0.0 or self.sched.ign[0] > 0.0:
            return []
        st = self.veh.stages[0]
        m0 = self.sched.mass(0.0, 0)
        f0 = max(st.raw_thrust(1e-9), 1e-9 * m0)
        tau = max(speed / (f0 / m0), 1e-7)
        end = min(self.sched.bo[0], 30.0)
        grid, t = [], tau
        while t < end:
            grid.append(t)
            t *= 4.0
        return grid + [end]

    def _emit_schedule(self, t, y):
        """Events of the schedule at time t (ignitions, burnouts, separations)."""
        sched = self.sched
        close = 1e-9 * max(1.0, t)
        for i, st in enumerate(self.veh.stages):
            for kind, times in (("ignition", sched.ign), ("burnout", sched.bo),
                                ("separation", sched.sep)):
                if math.isfinite(times[i]) and abs(times[i] - t) <= close:
                    self._event(f"{st.name}.{kind}", t, y)
                    if kind == "separation" and i not in self.sep_states:
                        self.sep_states[i] = (t, np.array(y, float))
        if abs(t - sched.last_burnout) <= close and self.burnout_state is None:
            self.burnout_state = (t, np.array(y, float))

    def _orbit_check(self, t, y):
        if abs(t - self.sched.last_burnout) > 1e-9 * max(1.0, t):
            return False
        mu = WGS84_GM_M3_S2 if self.model.earth == "wgs84" else MU_EARTH_M3_S2
        r, v = np.asarray(y[:3]), np.asarray(y[3:])
        rn, v2 = float(np.linalg.norm(r)), float(v @ v)
        energy = 0.5 * v2 - mu / rn
        if energy >= 0.0:
            return False
        a = -mu / (2.0 * energy)
        hvec = np.cross(r, v)
        e = math.sqrt(max(0.0, 1.0 - float(hvec @ hvec) / (mu * a)))
        radius = WGS84_A_M if self.model.earth == "wgs84" else R_EARTH_M
        perigee = a * (1.0 - e) - radius
        self.orbit = {"semi_major_axis_km": a / 1e3, "eccentricity": e,
                      "perigee_km": perigee / 1e3, "apogee_km": (a * (1.0 + e) - radius) / 1e3,
                      "inclination_deg": math.degrees(math.acos(hvec[2] / np.linalg.norm(hvec)))}
        return perigee > ORBIT_PERIGEE_M

    def _missed_impact(self, sol, k_low):
        """The first descent through the ground inside one step of ``sol`` (below it and back
        above before the step's end, so the impact event, which compares the steps' ends, does
        not see it): its time, or None. Found at a located lowest point below the ground, the
        crossing between the last step end before it and it."""
        frame = self.air_model._frame

        def above(t):
            y = sol.sol(t)
            return frame(float(y[0]), float(y[1]), float(y[2]))[0] - self.impact_h

        for t_low in sol.t_events[k_low]:
            if above(t_low) < 0.0:
                t_a = float(sol.t[sol.t <= t_low][-1])
                if above(t_a) < 0.0:  # (the impact event has it)
                    return None
                return brentq(above, t_a, float(t_low), xtol=1e-13, rtol=1e-15)
        return None

    def _free_events(self, piece, n_sep, burning, clamped=False):
        am = self.air_model
        j, p = piece
        frame, air = am._frame, am.air
        a_p, w_p = am.atm_piece[j], am.wind_piece[j]
        ground = self.impact_h

        def height(t, y):
            return frame(float(y[0]), float(y[1]), float(y[2]))[0]

        def impact(t, y):
            return height(t, y) - ground

        impact.terminal, impact.direction = True, -1
        apogee = bodies.apogee_function(am)
        apogee.terminal, apogee.direction = False, -1
        # the lowest points (dh/dt from - to +): where one lies below the ground, the flight
        # passed through it inside a step, whose ends the impact event alone sees
        lowest = bodies.apogee_function(am)
        lowest.terminal, lowest.direction = False, 1
        evs, kinds = [impact, apogee, lowest], ["impact", "apogee", "lowest"]

        def crossing(fun, level, direction, kind):
            def ev(t, y):
                return fun(t, y) - level
            ev.terminal, ev.direction = True, direction
            evs.append(ev)
            kinds.append(kind)

        if j > 0 and am.breaks[j - 1] > ground:
            crossing(height, am.breaks[j - 1], -1, "down")
        if j < len(am.breaks):
            crossing(height, am.breaks[j], 1, "up")
        nodes = self.mach_nodes(n_sep)

        def mach(t, y):
            return air(y.tolist(), a_p, w_p)[5]
        if p > 0:
            crossing(mach, nodes[p - 1], -1, "mach_down")
        if p < len(nodes):
            crossing(mach, nodes[p], 1, "mach_up")
        if burning is not None and self.veh.stages[burning].exit_area > 0.0:
            def thrust0(t, y):
                _, rho, temp, *_ = air(y.tolist(), a_p, w_p)
                return self.thrust(t, burning, rho, temp)
            # the crossing that ends this clamp state (not the one it started on)
            thrust0.terminal, thrust0.direction = True, (1 if clamped else -1)
            evs.append(thrust0)
            kinds.append("thrust0")
        return evs, kinds

    def _rail_segment(self, t, t_next, s, v, piece, burning, status):
        """Advance on the rail to t_next or the first rail event. Returns (status, t, y6, s, v,
        on_rail)."""
        veh = self.veh
        clamped = self._rail_clamped(t, s, v, piece, burning, t_next)
        if v <= 0.0 and t >= self.sched.last_burnout:  # at rest with no thrust to come
            return "no_liftoff", t, self.rail_state_eci(t, s, 0.0), s, 0.0, True
        if v <= 0.0:
            # at rest: the first time a . u > 0 in [t, t_next)
            def f(tt):
                return self.rail_accel(tt, s, 0.0, piece, burning, clamped)[0]
            ts = np.linspace(t, t_next, 65)
            vals = [f(tt) for tt in ts]
            k = next((i for i, val in enumerate(vals) if val > 0.0), None)
            if k is None:
                y6 = self.rail_state_eci(t_next, s, 0.0)
                self.segments.append(_Seg([t, t_next], np.stack([self.rail_state_eci(t, s, 0.0),
                                                                  y6], 1),
                                          lambda tt, s=s: self.rail_state_eci(tt, s, 0.0),
                                          piece, 0, True))
                return status, t_next, y6, s, 0.0, True
            if k == 0:
                t_lift = t
            else:
                t_lift = brentq(f, ts[k - 1], ts[k], xtol=1e-14, rtol=4 * np.finfo(float).eps)
                if f(t_lift) <= 0.0:
                    t_lift = float(np.nextafter(t_lift, math.inf))
            if t_lift > t:
                y6 = self.rail_state_eci(t_lift, s, 0.0)
                self.segments.append(_Seg([t, t_lift], np.stack([self.rail_state_eci(t, s, 0.0),
                                                                  y6], 1),
                                          lambda tt, s=s: self.rail_state_eci(tt, s, 0.0),
                                          piece, 0, True))
            if self.liftoff_t is None:
                self.liftoff_t = t_lift
                y6 = self.rail_state_eci(t_lift, s, 0.0)
                m = self.sched.mass(t_lift, 0)
                _, r, _, fthr, _, _ = self.rail_accel(t_lift, s, 0.0, piece, burning, clamped)
                self.liftoff_tw = fthr / (m * 9.80665)
                self._event("liftoff", t_lift, y6)
            t = t_lift
        # moving: integrate (s, v)
        L = veh.rail

        def rhs(tt, z):
            acc = self.rail_accel(tt, z[0], z[1], piece, burning, clamped)[0]
            if z[1] <= 0.0 and acc <= 0.0:
                acc = 0.0
            return [z[1], acc]

        def exit_ev(tt, z):
            return z[0] - L
        exit_ev.terminal, exit_ev.direction = True, 1

        def stop_ev(tt, z):
            return z[1]
        stop_ev.terminal, stop_ev.direction = True, -1
        evs = [exit_ev, stop_ev]
        kinds = ["exit", "stop"]
        if burning is not None and veh.stages[burning].exit_area > 0.0:
            def thrust0(tt, z):
                r = self.r0 + z[0] * self.u
                h = self.air_model.height_m(r)
                rho, temp = self.air_model.atm.in_piece(h, self.air_model.atm_piece[piece[0]])
                return self.thrust(tt, burning, rho, temp)
            thrust0.terminal, thrust0.direction = True, (1 if clamped else -1)
            evs.append(thrust0)
            kinds.append("thrust0")
        sol = solve_ivp(rhs, (t, t_next), [s, max(v, 0.0)], method="DOP853", rtol=self.rtol,
                        atol=[self.rtol * 1e3, self.rtol * 1e3], events=evs, dense_output=True)
        ts = sol.t
        ys = np.stack([self.rail_state_eci(tt, zz[0], zz[1]) for tt, zz in zip(ts, sol.y.T)], 1)
        dense = sol.sol
        self.segments.append(_Seg(ts, ys, lambda tt, d=dense: self.rail_state_eci(
            tt, *d(tt)), piece, 0, True))
        t = float(ts[-1])
        s, v = float(sol.y[0, -1]), float(sol.y[1, -1])
        y6 = self.rail_state_eci(t, s, v)
        if len(sol.t_events[0]):
            s = L
            y6 = self.rail_state_eci(t, s, v)
            _, _, vair, fthr, _, _ = self.rail_accel(t, s, v, piece, burning, clamped)
            self.rail_exit = {"time_s": t, "speed_mps": v,
                              "air_speed_mps": float(np.linalg.norm(vair)),
                              "thrust_to_weight": fthr / (self.sched.mass(t, 0) * 9.80665)}
            self._event("rail.exit", t, y6)
            return status, t, y6, s, v, False
        if len(sol.t_events[1]):
            v = 0.0
        return status, t, y6, s, v, True

    def _rail_clamped(self, t, s, v, piece, burning, t_next):
        if burning is None:
            return False
        r = self.r0 + s * self.u
        h = self.air_model.height_m(r)
        rho, temp = self.air_model.atm.in_piece(h, self.air_model.atm_piece[piece[0]])
        return self._clamped_at(t, burning, rho, temp, t_next)

    # --- results ----------------------------------------------------------------------------

    def summary(self) -> dict:
        am, p = self.air_model, self.p
        t_f, y_f = self.t_end, self.y_end
        gmst0 = self.gmst0
        hmax = None
        if self.apogees:
            t_apo, y_apo = max(self.apogees, key=lambda e: am.height_m(e[1][:3]))
            hmax = am.height_m(y_apo[:3])
        cands = [(s.t1, am.height_m(s.y[:3, -1])) for s in self.segments]
        cands += [(s.t0, am.height_m(s.y[:3, 0])) for s in self.segments]
        t_c, h_c = max(cands, key=lambda e: e[1])
        if hmax is None or h_c > hmax:
            t_apo, hmax = t_c, h_c
            y_apo = next(seg.state(t_c) for seg in self.segments if seg.t0 <= t_c <= seg.t1)
        if self.apogees or self.status in ("landed", "impact_powered"):
            self._event("payload.apogee", t_apo, np.asarray(y_apo, float))
        if self.status in ("landed", "impact_powered"):
            lat, lon, rng, impact_speed = bodies.landing_point(am, p, gmst0, t_f, y_f)
        else:
            lat = lon = rng = impact_speed = math.nan

        def speed2(y, seg):
            y = np.asarray(y)
            return y[3] ** 2 + y[4] ** 2 + y[5] ** 2

        t_v, v2 = self._refined_max(speed2)

        def air_of(y, seg):
            j = seg.piece[0]
            return am.air([float(c) for c in np.asarray(y)[:6]], am.atm_piece[j],
                          am.wind_piece[j])

        def q_pa(y, seg):
            air = air_of(y, seg)
            return 0.5 * air[1] * air[4] * air[4]

        t_q, q_max = self._refined_max(q_pa)
        t_m, mach_max = self._refined_max(lambda y, seg: air_of(y, seg)[5])
        out = {
            "status": self.status,
            "flight_time_s": t_f,
            "burnout_time_s": self.sched.last_burnout,
            "apogee_km": hmax / 1e3,
            "apogee_time_s": float(t_apo),
            "apogee_above_ground_m": hmax - self.veh.ground,
            "max_speed_mps": math.sqrt(v2),
            "max_speed_time_s": t_v,
            "max_q_pa": q_max,
            "max_q_time_s": t_q,
            "max_mach": mach_max,
            "max_mach_time_s": t_m,
            "landing_lat_deg": lat,
            "landing_lon_deg": lon,
            "range_km": rng,
            "impact_speed_mps": impact_speed,
            "events": sorted(self.events, key=_event_rank),
            "schedule": {"ignition_s": list(self.sched.ign), "burnout_s": list(self.sched.bo),
                         "separation_s": list(self.sched.sep)},
            "rail_exit_time_s": self.rail_exit["time_s"] if self.rail_exit else math.nan,
            "rail_exit_speed_mps": self.rail_exit["speed_mps"] if self.rail_exit else math.nan,
            "rail_exit_air_speed_mps": (self.rail_exit["air_speed_mps"] if self.rail_exit
                                        else math.nan),
            "liftoff_time_s": self.liftoff_t if self.liftoff_t is not None else math.nan,
            # with a rail, at its exit (at the lift-off itself the thrust just beats the weight's
            # component along the rail)
            "liftoff_thrust_to_weight": (self.rail_exit["thrust_to_weight"] if self.rail_exit
                                         else math.nan),
            "r_eci_end_m": y_f[:3],
            "v_eci_end_mps": y_f[3:],
            "n_segments": len(self.segments),
        }
        if self.burnout_state is not None:
            tb, yb = self.burnout_state
            out["burnout_speed_mps"] = float(np.linalg.norm(yb[3:]))
            out["burnout_altitude_km"] = am.height_m(yb[:3]) / 1e3
        if self.status == "orbit":
            out["orbit"] = self.orbit
        return out

    def _launch_ecef(self):
        return bodies.launch_ecef_sphere(self.p)

    # --- the bodies -------------------------------------------------------------------------

    def payload_body(self, out: dict) -> dict:
        """The payload's entry of ``bodies`` from the flight's summary ``out``."""
        am = self.air_model
        last = len(self.veh.stages) - 1
        sep = self.sep_states[last][0] if last in self.sep_states else math.nan
        y_sep = self.sep_states[last][1] if last in self.sep_states else np.full(6, math.nan)
        landed = self.status in ("landed", "impact_powered")
        cans = self.canopies
        descent = math.nan
        if landed and cans is not None and cans.counting() is not None:
            descent = -bodies.height_rate(am, self.y_end)
        table = cans.table() if cans is not None else []
        return {
            "name": "payload", "status": self.status, "separation_time_s": sep,
            "r_eci_sep_m": np.array(y_sep[:3]), "v_eci_sep_mps": np.array(y_sep[3:]),
            "flight_time_s": self.t_end, "landing_lat_deg": out["landing_lat_deg"],
            "landing_lon_deg": out["landing_lon_deg"], "range_km": out["range_km"],
            "impact_speed_mps": out["impact_speed_mps"], "descent_rate_mps": descent,
            "apogee_km": out["apogee_km"], "apogee_time_s": out["apogee_time_s"],
            "r_eci_land_m": np.array(self.y_end[:3]), "v_eci_land_mps": np.array(self.y_end[3:]),
            "chutes": table, "chute_trigger_s": [c["trigger_s"] for c in table],
            "chute_full_s": [c["full_s"] for c in table],
            "events": [e for e in out["events"]
                       if e["name"].rsplit(".", 1)[-1] in ("trigger", "full", "apogee", "impact")],
            "n_segments": len(self.segments),
        }

    def stage_bodies(self, payload: dict) -> list[dict]:
        """Each separating stage flown as a body of its own from the stack's state at its
        separation (bottom first); a stage that the flight's end kept from separating shares
        the payload's end (its status, landing and apogee; no separation, no canopy)."""
        veh, sched, am = self.veh, self.sched, self.air_model
        out = []
        for i, st in enumerate(veh.stages):
            if not st.separates:
                continue
            chutes = [c for c in veh.canopies if c.body == st.name]
            impact_h = veh.ground if st.impact_h is None else st.impact_h
            if i not in self.sep_states:
                shared = {k: payload[k] for k in (
                    "status", "flight_time_s", "landing_lat_deg", "landing_lon_deg", "range_km",
                    "impact_speed_mps", "apogee_km", "apogee_time_s", "r_eci_land_m",
                    "v_eci_land_mps")}
                evs = [{**e, "name": f"{st.name}.{e['name'].rsplit('.', 1)[-1]}",
                        "body": st.name} for e in payload["events"]
                       if e["name"] in ("payload.apogee", "payload.impact")]
                nan_c = [math.nan] * len(chutes)
                out.append({"name": st.name, **shared, "separation_time_s": math.nan,
                            "r_eci_sep_m": np.full(3, math.nan),
                            "v_eci_sep_mps": np.full(3, math.nan),
                            "descent_rate_mps": math.nan,
                            "chutes": [{"name": c.name, "trigger_s": math.nan,
                                        "full_s": math.nan} for c in chutes],
                            "chute_trigger_s": nan_c, "chute_full_s": list(nan_c),
                            "events": evs, "n_segments": 0})
                continue
            t0, y0 = self.sep_states[i]
            mass = st.dry + st.prop - st.burned(t0 - sched.ign[i])
            body = bodies.BodyFlight(am, self.p, st.name, t0, y0, mass,
                                     st.spent_cd * st.spent_area, impact_h, chutes, arm=t0,
                                     burnout=sched.bo[i], ground=veh.ground,
                                     max_time_s=self.max_time, rtol=self.rtol)
            out.append(body.fly().summary())
        return out

    def _refined_max(self, func):
        best_t, best_f = math.nan, -math.inf
        for seg in self.segments:
            fs = np.array([func(seg.y[:, i], seg) for i in range(seg.y.shape[1])])
            i = int(np.argmax(fs))
            cand_t, cand_f = float(seg.t[i]), float(fs[i])
            lo, hi = float(seg.t[max(i - 1, 0)]), float(seg.t[min(i + 1, len(seg.t) - 1)])
            if hi > lo:
                res = minimize_scalar(lambda s, g=seg: -float(func(g.state(s), g)),
                                      bounds=(lo, hi), method="bounded",
                                      options={"xatol": 1e-10 * max(1.0, hi)})
                if -res.fun > cand_f:
                    cand_t, cand_f = float(res.x), float(-res.fun)
            if cand_f > best_f:
                best_t, best_f = cand_t, cand_f
        return best_t, best_f


_EVENT_ORDER = bodies.EVENT_ORDER
_event_rank = bodies.event_rank


def reference_vehicle_flight(params: FlightParams, data: dict, *, model: ModelConfig | None = None,
                             base_dir=".", overrides=None, rtol: float = 1e-12,
                             max_time_s: float = 7200.0) -> dict:
    """Fly a vehicle scenario to impact (or orbit, or the horizon) and summarise it.

    Args:
      params: the flight's ``FlightParams`` (launch site, angles, speed, epoch angle, air
        tables and scales; with ``[vehicle]`` its vehicle leaves); the stage leaves are not read.
      data: the scenario as ``tomllib`` reads it (the vehicle sections are read from here).
      model: Earth and atmosphere (``ModelConfig``).
      base_dir: folder of relative motor/CSV paths (the scenario file's folder).
      overrides: input values by their dotted names (see :func:`read_vehicle`).
    Returns:
      dict: ``status``, ``flight_time_s``, ``apogee_km``, ``apogee_time_s``,
      ``apogee_above_ground_m``, ``max_speed_mps`` (inertial), ``max_q_pa``, ``max_mach`` (and
      their times), ``landing_lat_deg``, ``landing_lon_deg``,
      ``range_km``, ``impact_speed_mps``, ``burnout_time_s`` (the last stage's), ``events``
      (``{name, body, time_s, altitude_m, speed_mps}`` in time order), ``schedule``,
      ``rail_exit_time_s``, ``rail_exit_speed_mps``, ``rail_exit_air_speed_mps``,
      ``liftoff_time_s``, ``liftoff_thrust_to_weight``, ``orbit`` (with status ``orbit``);
      ``events`` are the payload's flight's (the schedule's, the payload's canopies', its
      apogee and impact). ``bodies``: a list, the payload first, then each separating stage
      (bottom first), each ``{name, status, separation_time_s (NaN for the payload without a
      separation), r_eci_sep_m, v_eci_sep_mps (the stack's state there), flight_time_s (from
      t = 0), landing_lat_deg, landing_lon_deg, range_km (from the launch point),
      impact_speed_mps (relative to the ground), descent_rate_mps
      (-dh/dt at the impact under a canopy at full drag, else NaN), apogee_km, apogee_time_s
      (the body's own after its separation; the payload: the flight's), r_eci_land_m,
      v_eci_land_mps, chutes ([{name, trigger_s, full_s}] of its canopies in file order, NaN
      where never reached), chute_trigger_s, chute_full_s, events, n_segments}``.
      ``all_events``: every body's events in time order (simultaneous ones in the order
      liftoff, rail.exit, ignition, burnout, separation, trigger, full, apogee, impact).
    """
    model = ModelConfig() if model is None else model
    veh = read_vehicle(data, params, base_dir, overrides)
    flight = VehicleFlight(params, model, veh, rtol=rtol, max_time_s=max_time_s)
    out = flight.fly().summary()
    payload = flight.payload_body(out)
    out["bodies"] = [payload] + flight.stage_bodies(payload)
    out["all_events"] = sorted(out["events"] + [e for b in out["bodies"][1:]
                                                for e in b["events"]], key=_event_rank)
    return out
