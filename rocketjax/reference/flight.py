"""Independent high-accuracy reference integrator of the flight (NumPy + SciPy).

This module shares no physics or integration code with the JAX path: it imports only the constants,
the ``FlightParams`` and ``ModelConfig`` containers, the host-side time scales and the other
reference modules (``reference_earth``, ``reference_air``: plain-Python WGS 84 and air models),
and writes the model again in plain Python. The seed's model, straight from the report's equations
(UUM517E project report, sections 2-7 and Appendix A):

* spherical Earth of radius ``R_EARTH_M``, point-mass gravity ``-mu r / |r|^3`` (Eq. 8);
* ECI equations of motion ``r'' = (F_g + F_t + F_d) / m`` (Eq. 16);
* air-relative velocity ``v_rel = v - omega x r`` (Eq. 9), Earth rotation about z at
  ``OMEGA_EARTH_RAD_S``;
* thrust ``mdot c v_rel / |v_rel|`` while ``t < t_b = m_fuel / mdot`` (Eq. 11), mass
  ``m0 - mdot t`` then constant ``m0 - m_fuel`` (Eqs. 6, 7, with the sign of mass loss);
* drag ``-0.5 rho |v_rel| v_rel cd A`` (Eq. 12), dynamic pressure ``0.5 rho |v_rel|^2`` (Eq. 13);
* the three-layer NASA Glenn atmosphere in the report's literal form (Eqs. 3-5: T in Celsius,
  p in kPa, ``rho = p / (0.2869 (T + 273.1))`` kg/m^3), layers ``h < 11000``,
  ``11000 <= h < 25000``, ``h >= 25000`` m;
* initial state: LLA on the sphere to ECEF (A.1), speed/azimuth/elevation in east-north-up to
  ECEF through Eq. (2) (A.2; Earth-relative velocity), ECEF to ECI at ``theta = gmst0_deg``
  (A.4): ``r_eci = Rz(theta) r_ecef``, ``v_eci = Rz(theta) v_ecef + omega x r_eci``.

The physics beyond the seed (``ModelConfig`` and the scale and table fields of ``FlightParams``):

* ``earth = "wgs84"``: the ellipsoid a = 6378137 m, f = 1/298.257223563; gravity
  ``mu = 3.986004418e14`` with the J2 zonal term (``reference_earth.gravity_j2``); launch
  latitude, longitude and height geodetic (height above the ellipsoid), azimuth and elevation in
  the local geodetic east-north-up frame; the height of the atmosphere, the wind, the events
  (impact at height 0) and the apogee geodetic (Newton's method, ``reference_earth``); the landing
  point geodetic and ``range_km`` the WGS 84 geodesic from the launch point (geographiclib). The
  report's frozen output frame is not defined there (``seed_*`` outputs NaN).
* ``atmosphere = "ussa1976"`` or ``"table"`` (``reference_air.ReferenceAtmosphere``), and
  ``density_scale`` on every model, the NASA Glenn one included. Speed of sound
  ``sqrt(1.4 R T)``: R = 286.9 J/(kg K) and T = T_C + 273.1 for "glenn", R = 287.0531 otherwise.
* ``aero_mach``/``aero_cd``: cd(Mach) linear between the nodes, end values held, times
  ``cd_scale`` (which also multiplies a constant ``cd``).
* ``wind_*``: the profile of ensemble member ``int(wind_member)``, east/north components linear
  in height between nodes, end values held, times ``wind_scale`` and turned clockwise seen from
  above by ``wind_direction_deg``, in the local east/north (geodetic on WGS 84, geocentric on the
  sphere) at the vehicle; the air moves at ``omega x r + w_east e + w_north n``, thrust acts
  along and drag against the velocity relative to it, and q uses that speed. The launch speed
  stays relative to the ground.

Every kink or jump of the right-hand side is a segment boundary: the integration (DOP853) is
restarted at burnout, at every crossing of an altitude where a formula changes (the Glenn layers
at 11 and 25 km; the 1976 layer bases, its 86 km join, each of its kilometre rows and its 1000 km
top; a table's rows and top; every wind node) and at every crossing of a Mach node, each segment
using one fixed formula of each (atmosphere piece, wind piece, cd piece) and thrust state; impact
(height 0 descending) ends the flight. A bound crossed and recrossed within one step (a grazing
apogee, a Mach peak just past a node) is found from the located extremum of the height or the
Mach number and restarted at too. During the first seconds of powered flight the steps are
capped (the lift-off turn-over). Apogee is located as the event ``dh/dt = 0``; maximum speed and
maximum dynamic pressure are refined on the dense output between steps, segment ends included.

Two Earth-fixed output frames are reported on the sphere: the physically correct rotating frame
(ECEF at time t uses ``theta = gmst0 + omega t``) and the report's frozen frame (every Earth-fixed
output taken at the fixed angle ``GAST(jd0)``; docs/numerics.md, "Output frames"), which
reproduces the report's printed landing point and range.

Without any physics beyond the seed (the default ``ModelConfig``, no tables, ``density_scale`` and
``cd_scale`` 1) the seed's own right-hand side, events and initial state are used, exactly as
before the other models existed.
"""

from __future__ import annotations

import bisect
import math

import numpy as np
from scipy.integrate import solve_ivp
from scipy.optimize import brentq, minimize_scalar

from rocketjax.core import timescales
from rocketjax.core.constants import (
    MU_EARTH_M3_S2,
    OMEGA_EARTH_RAD_S,
    R_EARTH_M,
    STRATOPAUSE_M,
    TROPOPAUSE_M,
)
from rocketjax.core.params import FlightParams, ModelConfig
from rocketjax.reference.glenn import atmosphere_density_kgpm3, layer_of_altitude

_DEG = math.pi / 180.0
_MACH_RATE_STEP_S = 1e-3  # time step of the Mach rate's central difference along the flow [s]

# ---------------------------------------------------------------------------------------------
# Model, in plain Python scalars (faster than NumPy on 3-vectors inside solve_ivp).
# ---------------------------------------------------------------------------------------------


def _burn_time_s(params: FlightParams) -> float:
    mdot = float(params.mass_flow_kgps)
    fuel = float(params.fuel_mass_kg)
    if mdot <= 0.0 or fuel <= 0.0:
        return 0.0
    return fuel / mdot


def _make_rhs(params: FlightParams, powered: bool, layer: int):
    """Right-hand side of one segment: fixed thrust state and atmosphere layer."""
    w = OMEGA_EARTH_RAD_S
    mu = MU_EARTH_M3_S2
    cda = float(params.cd) * float(params.reference_area_m2)
    m0 = float(params.initial_mass_kg)
    mdot = float(params.mass_flow_kgps)
    thrust_n = mdot * float(params.exhaust_velocity_mps) if powered else 0.0
    m_dry = m0 - float(params.fuel_mass_kg)

    def rhs(t, y):
        x, yy, z, vx, vy, vz = y
        r2 = x * x + yy * yy + z * z
        r = math.sqrt(r2)
        g = -mu / (r2 * r)
        # air-relative velocity v - omega x r, omega = (0, 0, w)
        ux = vx + w * yy
        uy = vy - w * x
        uz = vz
        u = math.sqrt(ux * ux + uy * uy + uz * uz)
        rho = atmosphere_density_kgpm3(r - R_EARTH_M, layer)
        mass = m0 - mdot * t if powered else m_dry
        # thrust along +v_rel, drag along -v_rel: one scalar factor on the unit vector
        f = (thrust_n - 0.5 * rho * u * u * cda) / (mass * u) if u > 0.0 else 0.0
        return [vx, vy, vz, g * x + f * ux, g * yy + f * uy, g * z + f * uz]

    return rhs


def initial_state_eci(params: FlightParams) -> tuple[np.ndarray, np.ndarray]:
    """Seed A.1, A.2, A.4: launch LLA and speed/azimuth/elevation to ECI at ``gmst0_deg``.

    Returns:
      ``(r_eci_m, v_eci_mps)``, each (3,).
    """
    lat = float(params.latitude_deg) * _DEG
    lon = float(params.longitude_deg) * _DEG
    r = R_EARTH_M + float(params.altitude_m)
    r_ecef = np.array([r * math.cos(lat) * math.cos(lon), r * math.cos(lat) * math.sin(lon),
                       r * math.sin(lat)])
    speed = float(params.speed_mps)
    az = float(params.azimuth_deg) * _DEG
    el = float(params.elevation_deg) * _DEG
    v_topo = np.array([speed * math.cos(el) * math.sin(az), speed * math.cos(el) * math.cos(az),
                       speed * math.sin(el)])
    sl, cl, so, co = math.sin(lat), math.cos(lat), math.sin(lon), math.cos(lon)
    q = np.array([[-so, -sl * co, cl * co],
                  [co, -sl * so, cl * so],
                  [0.0, cl, sl]])
    v_ecef = q @ v_topo
    theta = float(params.gmst0_deg) * _DEG
    r_eci = _rot_z(theta, r_ecef)
    v_eci = _rot_z(theta, v_ecef) + OMEGA_EARTH_RAD_S * np.array([-r_eci[1], r_eci[0], 0.0])
    return r_eci, v_eci


def _rot_z(theta_rad: float, vec: np.ndarray) -> np.ndarray:
    """Rotate (..., 3) vectors by +theta about z."""
    c, s = math.cos(theta_rad), math.sin(theta_rad)
    vec = np.asarray(vec, dtype=np.float64)
    out = np.empty_like(vec)
    out[..., 0] = c * vec[..., 0] - s * vec[..., 1]
    out[..., 1] = s * vec[..., 0] + c * vec[..., 1]
    out[..., 2] = vec[..., 2]
    return out


def _lat_lon_deg(r_ecef: np.ndarray) -> tuple[float, float]:
    """Geocentric latitude and longitude in (-180, 180] of an Earth-fixed position [deg]."""
    x, y, z = (float(c) for c in r_ecef)
    return math.degrees(math.atan2(z, math.hypot(x, y))), math.degrees(math.atan2(y, x))


def _central_angle_rad(r1: np.ndarray, r2: np.ndarray) -> float:
    return math.atan2(float(np.linalg.norm(np.cross(r1, r2))), float(np.dot(r1, r2)))


def _dynamic_pressure_pa(y: np.ndarray, layer: int) -> np.ndarray:
    """0.5 rho |v_rel|^2 for states y (6,) or (6, n), with one layer's density formula."""
    y = np.asarray(y, dtype=np.float64)
    x, yy, z, vx, vy, vz = y
    r = np.sqrt(x * x + yy * yy + z * z)
    u2 = (vx + OMEGA_EARTH_RAD_S * yy) ** 2 + (vy - OMEGA_EARTH_RAD_S * x) ** 2 + vz**2
    rho = np.vectorize(lambda h: atmosphere_density_kgpm3(h, layer), otypes=[float])(
        r - R_EARTH_M)
    return 0.5 * rho * u2


# ---------------------------------------------------------------------------------------------
# The seed's events and the lift-off steps
# ---------------------------------------------------------------------------------------------


def _events_for(layer: int):
    """Terminal events of a segment in ``layer`` plus the (non-terminal) apogee event."""

    def impact(t, y):
        return math.sqrt(y[0] ** 2 + y[1] ** 2 + y[2] ** 2) - R_EARTH_M

    impact.terminal = True
    impact.direction = -1

    def apogee(t, y):
        return y[0] * y[3] + y[1] * y[4] + y[2] * y[5]

    apogee.terminal = False
    apogee.direction = -1

    events = [impact, apogee]
    kinds = ["impact", "apogee"]
    # Only the boundaries of this layer can be crossed; the direction excludes the boundary the
    # segment has just started on (it is left in the opposite direction).
    if layer > 0:
        lower = TROPOPAUSE_M if layer == 1 else STRATOPAUSE_M

        def down(t, y, _b=lower):
            return math.sqrt(y[0] ** 2 + y[1] ** 2 + y[2] ** 2) - R_EARTH_M - _b

        down.terminal = True
        down.direction = -1
        events.append(down)
        kinds.append("down")
    if layer < 2:
        upper = TROPOPAUSE_M if layer == 0 else STRATOPAUSE_M

        def up(t, y, _b=upper):
            return math.sqrt(y[0] ** 2 + y[1] ** 2 + y[2] ** 2) - R_EARTH_M - _b

        up.terminal = True
        up.direction = 1
        events.append(up)
        kinds.append("up")
    return events, kinds


LIFTOFF_STEPS = 40  # capped DOP853 steps per lift-off segment


def _liftoff_grid(params: FlightParams, t_b: float, speed_mps: float | None = None) -> list[float]:
    """Segment ends for the lift-off turn-over: geometric from the time scale u0 / a0 (launch
    speed over the thrust acceleration) up to 30 s or burnout, each segment in capped steps.

    With a low launch speed and a high thrust the air-relative velocity turns over within
    fractions of a second (the flight-path angle changes as ln(1 + a t / u0)); DOP853's own step
    control at the tightest tolerances still left mm/s at burnout there. ``speed_mps`` overrides
    the launch speed ``params.speed_mps`` as u0 (the air-relative launch speed under a wind)."""
    if t_b <= 0.0:
        return []
    a0 = (float(params.mass_flow_kgps) * float(params.exhaust_velocity_mps)
          / float(params.initial_mass_kg))
    u0 = float(params.speed_mps) if speed_mps is None else float(speed_mps)
    tau = max(u0 / a0, 1e-7)
    grid, t = [], tau
    while t < min(t_b, 30.0):
        grid.append(t)
        t *= 4.0
    return grid + [min(t_b, 30.0)]


# ---------------------------------------------------------------------------------------------
# The two models behind one segmented integration: the seed's (its original functions above)
# and the full one (WGS 84, other atmospheres, cd(Mach), winds, scales).
# ---------------------------------------------------------------------------------------------


class _SeedModel:
    """The seed's model through its original functions; a piece is the Glenn layer (0, 1, 2)."""

    wgs84 = False

    def __init__(self, params: FlightParams):
        self.params = params

    def initial_state(self):
        return initial_state_eci(self.params)

    def liftoff_speed_mps(self, r0, v0) -> float:
        return float(self.params.speed_mps)

    def start_piece(self, r0, v0):
        return layer_of_altitude(float(np.linalg.norm(r0)) - R_EARTH_M)

    def rhs(self, powered: bool, piece):
        return _make_rhs(self.params, powered, piece)

    def events(self, piece, powered: bool):
        events, kinds = _events_for(piece)
        lower = {1: TROPOPAUSE_M, 2: STRATOPAUSE_M}.get(piece, math.nan)
        upper = {0: TROPOPAUSE_M, 1: STRATOPAUSE_M}.get(piece, math.nan)
        values = [0.0, math.nan] + [lower if k == "down" else upper for k in kinds[2:]]
        return events, kinds, values

    def next_piece(self, piece, kind: str, y):
        return piece + 1 if kind == "up" else piece - 1

    def height_m(self, r) -> float:
        return float(np.linalg.norm(r)) - R_EARTH_M

    def q_pa(self, y, piece):
        return _dynamic_pressure_pa(y, piece)

    def missed_crossing(self, sol, events, kinds, values):
        return _missed_crossing(sol, events, kinds, values)  # an apogee just above a layer

    def full(self):
        """The same physics as a full model (for the extra history columns)."""
        return _FullModel(self.params, None)

    def full_piece(self, piece):
        return (piece, 0)


def _finite_nodes(nodes, *values):
    """Drop padding (non-finite nodes, e.g. +inf) from a node table: (nodes, values...) as
    float arrays, values cut along their last axis."""
    nodes = np.asarray(nodes, dtype=np.float64).reshape(-1)
    keep = np.isfinite(nodes)
    out = [nodes[keep]]
    for v in values:
        v = np.asarray(v, dtype=np.float64)
        out.append(v[..., keep] if v.size else v)
    return out


def _missed_crossing(sol, events, kinds, values):
    """The earliest bound of the piece that the solution crossed and recrossed within one
    step (so no step end saw it): at a located extremum of the height or the Mach number
    beyond the bound. Returns ``(time, kind, value)`` of its first crossing, found on the
    dense output, or None."""
    checks = (("apogee", ("up", "down")), ("h_min", ("up", "down")),
              ("mach_extremum", ("mach_up", "mach_down")))
    best = None
    for ext, bounds in checks:
        if ext not in kinds:
            continue
        k_ext = kinds.index(ext)
        for t_x, y_x in zip(sol.t_events[k_ext], sol.y_events[k_ext]):
            for bound in bounds:
                if bound not in kinds:
                    continue
                k = kinds.index(bound)
                g, direction = events[k], events[k].direction
                if direction * g(t_x, y_x) <= 0.0:
                    continue
                t_i = float(sol.t[max(np.searchsorted(sol.t, t_x, side="right") - 1, 0)])
                if direction * g(t_i, sol.sol(t_i)) >= 0.0:
                    t_c = t_i
                else:
                    t_c = brentq(lambda s: g(s, sol.sol(s)), t_i, float(t_x),
                                 xtol=4 * np.finfo(float).eps, rtol=4 * np.finfo(float).eps)
                if best is None or t_c < best[0]:
                    best = (float(t_c), bound, values[k])
    return best


class _FullModel:
    """Every model choice and table of a flight; a piece is (altitude piece, Mach piece).

    The altitude pieces are cut by the union of the atmosphere's breakpoints and the wind nodes
    (``reference_air.breakpoints_m``); altitude piece j spans [b_{j-1}, b_j) and fixes the
    atmosphere piece and the wind piece. Mach piece p spans [M_{p-1}, M_p) of the cd(Mach) nodes.
    """

    def __init__(self, params: FlightParams, model):
        from rocketjax.reference import air as ra
        from rocketjax.reference import earth as rearth

        model = ModelConfig() if model is None else model
        if model.earth not in ("sphere", "wgs84"):
            raise ValueError(f"earth model must be 'sphere' or 'wgs84', not {model.earth!r}")
        if model.atmosphere not in ("glenn", "ussa1976", "table"):
            raise ValueError("atmosphere model must be 'glenn', 'ussa1976' or 'table', not "
                             f"{model.atmosphere!r}")
        self.params = params
        self.wgs84 = model.earth == "wgs84"
        self._geodetic = rearth.ecef_to_geodetic
        self._gravity_j2 = rearth.gravity_j2
        self._earth = rearth
        density_scale = float(params.density_scale)
        if model.atmosphere == "table":
            z, rho, temp = _finite_nodes(params.atm_altitude_m, params.atm_density_kgpm3,
                                         params.atm_temperature_k)
            if z.size < 2 or rho.shape != z.shape or temp.shape != z.shape:
                raise ValueError("atmosphere table: atm_altitude_m, atm_density_kgpm3 and "
                                 "atm_temperature_k need at least two rows of equal length")
            if np.any(np.diff(z) <= 0.0) or np.any(rho <= 0.0) or np.any(temp <= 0.0):
                raise ValueError("atmosphere table: altitudes must increase strictly, density "
                                 "and temperature be positive")
            self.atm = ra.ReferenceAtmosphere("table", density_scale, z.tolist(), rho.tolist(),
                                              temp.tolist())
        else:
            self.atm = ra.ReferenceAtmosphere(model.atmosphere, density_scale)
        cd_scale = float(params.cd_scale)
        mach, cd = _finite_nodes(params.aero_mach, params.aero_cd)
        if mach.size:
            if mach.size < 2 or cd.shape != mach.shape or np.any(np.diff(mach) <= 0.0):
                raise ValueError("cd table: aero_mach must increase strictly, with aero_cd of "
                                 "equal length, at least two nodes")
            self.drag = ra.ReferenceDrag(mach.tolist(), cd.tolist(), cd_scale)
            self.mach_nodes = tuple(mach.tolist())
        else:
            self.drag = ra.ReferenceDrag(constant_cd=float(params.cd), cd_scale=cd_scale)
            self.mach_nodes = ()
        wz, we, wn = _finite_nodes(params.wind_altitude_m, params.wind_east_mps,
                                   params.wind_north_mps)
        if wz.size:
            if we.ndim == 1:
                we, wn = we[None, :], wn[None, :]
            member = int(params.wind_member)
            if we.shape != wn.shape or we.shape[-1] != wz.size or np.any(np.diff(wz) <= 0.0):
                raise ValueError("wind profile: wind_altitude_m must increase strictly, with "
                                 "wind_east_mps and wind_north_mps of its length")
            if not 0 <= member < we.shape[0]:
                raise ValueError(f"wind_member {member} is not a member of the ensemble "
                                 f"(0..{we.shape[0] - 1})")
            self.wind = ra.ReferenceWind(wz.tolist(), we[member].tolist(), wn[member].tolist(),
                                         0, float(params.wind_scale),
                                         float(params.wind_direction_deg))
        else:
            self.wind = None
        self.breaks = ra.breakpoints_m(self.atm, self.wind)
        lows = [-math.inf] + list(self.breaks)
        self.atm_piece = [self.atm.piece_of(b) for b in lows]
        self.wind_piece = [self.wind.piece_of(b) if self.wind else 0 for b in lows]
        m0 = float(params.initial_mass_kg)
        self._mass = (m0, float(params.mass_flow_kgps), m0 - float(params.fuel_mass_kg))
        self._thrust_n = float(params.mass_flow_kgps) * float(params.exhaust_velocity_mps)
        self._area = float(params.reference_area_m2)
        self._frame_key = None
        self._frame_val = None

    # --- geometry -------------------------------------------------------------------------

    def _frame(self, x: float, y: float, z: float):
        """(height [m], sin, cos of the latitude of the local vertical) at a position (ECI or
        ECEF): geodetic on WGS 84 (cached for the last point), geocentric on the sphere."""
        if self.wgs84:
            if self._frame_key == (x, y, z):
                return self._frame_val
            lat, _, h = self._geodetic(x, y, z)
            val = (h, math.sin(lat), math.cos(lat))
            self._frame_key, self._frame_val = (x, y, z), val
            return val
        r = math.sqrt(x * x + y * y + z * z)
        return r - R_EARTH_M, z / r, math.hypot(x, y) / r

    def height_m(self, r) -> float:
        return self._frame(float(r[0]), float(r[1]), float(r[2]))[0]

    def _up(self, x: float, y: float, z: float):
        _, sp, cp = self._frame(x, y, z)
        rxy = math.hypot(x, y)
        cl, sl = (x / rxy, y / rxy) if rxy > 0.0 else (1.0, 0.0)
        return cp * cl, cp * sl, sp

    def _gravity(self, x: float, y: float, z: float):
        if self.wgs84:
            return self._gravity_j2(x, y, z)
        r2 = x * x + y * y + z * z
        g = -MU_EARTH_M3_S2 / (r2 * math.sqrt(r2))
        return g * x, g * y, g * z

    def initial_state(self):
        """Launch state in ECI (geodetic site and local geodetic frame on WGS 84)."""
        if not self.wgs84:
            return initial_state_eci(self.params)
        p = self.params
        lat, lon = float(p.latitude_deg) * _DEG, float(p.longitude_deg) * _DEG
        r_ecef = np.array(self._earth.geodetic_to_ecef(lat, lon, float(p.altitude_m)))
        east, north, up = (np.array(e) for e in self._earth.enu_basis(lat, lon))
        speed = float(p.speed_mps)
        az, el = float(p.azimuth_deg) * _DEG, float(p.elevation_deg) * _DEG
        v_ecef = speed * (math.cos(el) * math.sin(az) * east + math.cos(el) * math.cos(az) * north
                          + math.sin(el) * up)
        theta = float(p.gmst0_deg) * _DEG
        r_eci = _rot_z(theta, r_ecef)
        v_eci = _rot_z(theta, v_ecef) + OMEGA_EARTH_RAD_S * np.array([-r_eci[1], r_eci[0], 0.0])
        return r_eci, v_eci

    # --- the air --------------------------------------------------------------------------

    def air(self, s, a: int, w: int):
        """The air at state ``s`` (6 floats, ECI) with atmosphere piece ``a`` and wind piece
        ``w``: (height, rho, temperature, (ux, uy, uz) air-relative velocity, |u|, Mach,
        wind east, wind north). The wind's east and north are those of the local vertical
        (geodetic on WGS 84, geocentric on the sphere); on the axis east is taken as at
        longitude 0."""
        x, y, z, vx, vy, vz = s
        h, sp, cp = self._frame(x, y, z)
        rho, temp = self.atm.in_piece(h, a)
        ux = vx + OMEGA_EARTH_RAD_S * y
        uy = vy - OMEGA_EARTH_RAD_S * x
        uz = vz
        we = wn = 0.0
        if self.wind is not None:
            we, wn = self.wind.in_piece(h, w)
            rxy = math.hypot(x, y)
            cl, sl = (x / rxy, y / rxy) if rxy > 0.0 else (1.0, 0.0)
            # minus the wind we * east + wn * north; east = (-sl, cl, 0),
            # north = (-sp cl, -sp sl, cp)
            ux += we * sl + wn * sp * cl
            uy += -we * cl + wn * sp * sl
            uz -= wn * cp
        u = math.sqrt(ux * ux + uy * uy + uz * uz)
        mach = u / self.atm.speed_of_sound_mps(max(temp, 1e-3))
        return h, rho, temp, (ux, uy, uz), u, mach, we, wn

    def _pieces(self, piece):
        j, p = piece
        return self.atm_piece[j], self.wind_piece[j], p

    def rhs(self, powered: bool, piece):
        a, w, p = self._pieces(piece)
        air, gravity, cd_of = self.air, self._gravity, self.drag.in_piece
        m0, mdot, m_dry = self._mass
        thrust_n = self._thrust_n if powered else 0.0
        area = self._area

        def rhs(t, y):
            s = y.tolist()
            _, rho, _, (ux, uy, uz), u, mach, _, _ = air(s, a, w)
            gx, gy, gz = gravity(s[0], s[1], s[2])
            mass = m0 - mdot * t if powered else m_dry
            f = ((thrust_n - 0.5 * rho * u * u * cd_of(mach, p) * area) / (mass * u)
                 if u > 0.0 else 0.0)
            return [s[3], s[4], s[5], gx + f * ux, gy + f * uy, gz + f * uz]

        return rhs

    def piece_at(self, y):
        """(altitude piece, Mach piece) of a state from its height and Mach number."""
        s = [float(c) for c in y]
        h = self._frame(s[0], s[1], s[2])[0]
        j = bisect.bisect_right(self.breaks, h)
        mach = self.air(s, self.atm_piece[j], self.wind_piece[j])[5]
        return j, bisect.bisect_right(self.mach_nodes, mach)

    def liftoff_speed_mps(self, r0, v0) -> float:
        speed = float(self.params.speed_mps)
        if self.wind is None:
            return speed
        return min(speed, self.air(list(r0) + list(v0), *self._pieces(self.start_piece(r0, v0))
                                   [:2])[4])

    def start_piece(self, r0, v0):
        return self.piece_at(np.concatenate([r0, v0]))

    def events(self, piece, powered: bool):
        """Terminal events of a segment in ``piece`` (impact, the piece's altitude bounds and Mach
        nodes), the (non-terminal) apogee event, and the extrema of the height (minimum) and of
        the Mach number that ``missed_crossing`` checks against the bounds."""
        j, p = piece
        a, w, _ = self._pieces(piece)
        frame, air = self._frame, self.air

        def height(t, y):
            return frame(float(y[0]), float(y[1]), float(y[2]))[0]

        def impact(t, y):
            return height(t, y)

        impact.terminal = True
        impact.direction = -1

        if self.wgs84:
            up_of = self._up

            def apogee(t, y):  # dh/dt: the geodetic vertical (the height's gradient) times v
                ex, ey, ez = up_of(float(y[0]), float(y[1]), float(y[2]))
                return ex * y[3] + ey * y[4] + ez * y[5]
        else:
            def apogee(t, y):
                return y[0] * y[3] + y[1] * y[4] + y[2] * y[5]

        apogee.terminal = False
        apogee.direction = -1
        events, kinds, values = [impact, apogee], ["impact", "apogee"], [0.0, math.nan]

        def crossing(fun, level, direction):
            def ev(t, y):
                return fun(t, y) - level

            ev.terminal = True
            ev.direction = direction
            return ev

        def mach(t, y):
            return air(y.tolist(), a, w)[5]

        # the bounds of this piece: the one it started on is left in the other direction
        if j > 0 and self.breaks[j - 1] > 0.0:  # below height 0 the impact comes first
            events.append(crossing(height, self.breaks[j - 1], -1))
            kinds.append("down")
            values.append(self.breaks[j - 1])
        if j < len(self.breaks):
            events.append(crossing(height, self.breaks[j], 1))
            kinds.append("up")
            values.append(self.breaks[j])
        if p > 0:
            events.append(crossing(mach, self.mach_nodes[p - 1], -1))
            kinds.append("mach_down")
            values.append(self.mach_nodes[p - 1])
        if p < len(self.mach_nodes):
            events.append(crossing(mach, self.mach_nodes[p], 1))
            kinds.append("mach_up")
            values.append(self.mach_nodes[p])
        # extrema, not terminal: a lowest point (above a bound > 0) and the Mach number's
        if "down" in kinds:
            def h_min(t, y):
                return apogee(t, y)

            h_min.terminal = False
            h_min.direction = 1
            events.append(h_min)
            kinds.append("h_min")
            values.append(math.nan)
        if self.mach_nodes:
            rhs = self.rhs(powered, piece)

            def mach_rate(t, y):  # d Mach / dt: central difference along the flow (no explicit t)
                f = np.asarray(rhs(t, y)) * _MACH_RATE_STEP_S
                return (air((y + f).tolist(), a, w)[5]
                        - air((y - f).tolist(), a, w)[5]) / (2.0 * _MACH_RATE_STEP_S)

            mach_rate.terminal = False
            mach_rate.direction = 0
            events.append(mach_rate)
            kinds.append("mach_extremum")
            values.append(math.nan)
        return events, kinds, values

    def missed_crossing(self, sol, events, kinds, values):
        return _missed_crossing(sol, events, kinds, values)

    def next_piece(self, piece, kind: str, y):
        """The piece after crossing ``kind`` at state ``y``: the crossed bound by its direction;
        after an altitude crossing the Mach piece is taken afresh from the state (the
        temperature, so the Mach number, may jump there: the 1976 join, the Glenn tropopause)."""
        j, p = piece
        if kind == "mach_up":
            return j, p + 1
        if kind == "mach_down":
            return j, p - 1
        j = j + 1 if kind == "up" else j - 1
        if not self.mach_nodes:
            return j, p
        mach = self.air(y.tolist(), self.atm_piece[j], self.wind_piece[j])[5]
        return j, bisect.bisect_right(self.mach_nodes, mach)

    def columns(self, y, piece) -> dict:
        """Air along states y (6, n) of one segment: height, density, temperature, Mach, cd,
        wind east/north, q."""
        a, w, p = self._pieces(piece)
        y = np.asarray(y, dtype=np.float64).reshape(6, -1)
        rows = []
        for s in y.T.tolist():
            h, rho, temp, _, u, mach, we, wn = self.air(s, a, w)
            rows.append((h, rho, temp, mach, self.drag.in_piece(mach, p), we, wn,
                         0.5 * rho * u * u))
        cols = np.array(rows, dtype=np.float64).reshape(-1, 8).T
        names = ("alt_m", "density_kgpm3", "temperature_k", "mach", "cd", "wind_east_mps",
                 "wind_north_mps", "q_pa")
        return dict(zip(names, cols))

    def q_pa(self, y, piece):
        """0.5 rho |u|^2 [Pa] at states y (6,) or (6, n) of one segment."""
        a, w, _ = self._pieces(piece)
        y = np.asarray(y, dtype=np.float64)
        if y.ndim == 1:
            air = self.air(y.tolist(), a, w)
            return 0.5 * air[1] * air[4] * air[4]
        qs = []
        for s in y.T.tolist():
            air = self.air(s, a, w)
            qs.append(0.5 * air[1] * air[4] * air[4])
        return np.array(qs, dtype=np.float64)

    def vertical_and_relative(self, r, v, piece):
        """(local up (3,), air-relative velocity (3,)) at ECI r, v."""
        a, w, _ = self._pieces(piece)
        s = [float(c) for c in r] + [float(c) for c in v]
        up = np.array(self._up(s[0], s[1], s[2]))
        return up, np.array(self.air(s, a, w)[3])


def _is_seed_model(params: FlightParams, model) -> bool:
    """True when nothing beyond the seed's model is asked for."""
    return (model == ModelConfig() and np.size(params.aero_mach) == 0
            and np.size(params.wind_altitude_m) == 0 and float(params.density_scale) == 1.0
            and float(params.cd_scale) == 1.0)


# ---------------------------------------------------------------------------------------------
# Segmented integration
# ---------------------------------------------------------------------------------------------


class _Segment:
    """One restart interval: a solve_ivp solution with fixed thrust state and pieces, its step
    points ``t`` (n,) and states ``y`` (6, n), ending at ``t1`` (the solution's end, or earlier
    where a crossing that a step stepped over was found on the dense output)."""

    def __init__(self, sol, powered: bool, piece, t1: float | None = None):
        self.sol = sol
        self.powered = powered
        self.piece = piece
        self.layer = piece  # the seed model's piece is its layer
        if t1 is None or t1 >= float(sol.t[-1]):
            self.t, self.y = sol.t, sol.y
        else:
            keep = sol.t < t1
            self.t = np.append(sol.t[keep], t1)
            self.y = np.concatenate([sol.y[:, keep], sol.sol(t1)[:, None]], axis=1)
        self.t0 = float(self.t[0])
        self.t1 = float(self.t[-1])

    def state(self, t):
        return self.sol.sol(t)


def _integrate(model, params: FlightParams, rtol: float, max_time_s: float):
    """Run the segmented flight. Returns (segments, status, apogee events, burnout state,
    launch state, burn time, segment ends)."""
    r0, v0 = model.initial_state()
    y = np.concatenate([r0, v0])
    t = 0.0
    t_b = _burn_time_s(params)
    piece = model.start_piece(r0, v0)
    # absolute tolerance scaled with rtol: ~ rtol * |r| in position, rtol * 1e4 m/s in velocity
    atol = rtol * np.array([R_EARTH_M] * 3 + [1.0e4] * 3)
    segments: list[_Segment] = []
    ends: list[tuple[float, str, float]] = []
    apogees: list[tuple[float, np.ndarray]] = []
    burnout_state = None
    status = None
    liftoff = _liftoff_grid(params, t_b, model.liftoff_speed_mps(r0, v0))
    while status is None:
        powered = t < t_b
        t_end = min(t_b, max_time_s) if powered else max_time_s
        if t_end <= t:
            status = "no_impact"
            break
        events, kinds, values = model.events(piece, powered)
        max_step = math.inf
        later = [tk for tk in liftoff if tk > t * (1 + 1e-12)]
        if powered and later:  # the turn-over at lift-off: short segments of capped steps
            t_end = min(t_end, later[0])
            max_step = (later[0] - t) / LIFTOFF_STEPS
        sol = solve_ivp(model.rhs(powered, piece), (t, t_end), y, method="DOP853",
                        rtol=rtol, atol=atol, events=events, dense_output=True,
                        max_step=max_step)
        if sol.status < 0:
            raise RuntimeError(f"reference integration failed at t={t}: {sol.message}")
        hit = None
        for k, kind in enumerate(kinds):
            if len(sol.t_events[k]) and events[k].terminal:
                hit = kind
                break
        value = values[kinds.index(hit)] if hit is not None else math.nan
        # a bound crossed and recrossed within one step (out at an extremum and back)
        missed = model.missed_crossing(sol, events, kinds, values)
        t_cut = None
        if missed is not None:
            t_cut, hit, value = missed
        segments.append(_Segment(sol, powered, piece, t_cut))
        for te, ye in zip(sol.t_events[kinds.index("apogee")],
                          sol.y_events[kinds.index("apogee")]):
            if t_cut is None or te < t_cut:
                apogees.append((float(te), np.array(ye)))
        t = segments[-1].t1
        y = np.array(segments[-1].y[:, -1])
        if hit is not None:
            ends.append((t, hit, value))
        if hit == "impact":
            status = "impact_powered" if powered else "landed"
            break
        if hit is not None:
            piece = model.next_piece(piece, hit, y)
        if powered and t >= t_b:
            burnout_state = (t, y.copy(), piece)
        if hit is None:
            ends.append((t, "burnout" if powered and t >= t_b else
                         "max_time" if t >= max_time_s else "liftoff", math.nan))
        if t >= max_time_s:
            status = "no_impact"
    return segments, status, apogees, burnout_state, (r0, v0), t_b, ends


def _refined_max(segments: list[_Segment], func,
                 floor_fraction: float = -math.inf) -> tuple[float, float]:
    """Maximum of ``func(y, segment)`` over the flight, refined between steps on the dense output.

    On each segment the largest value at the step points is bracketed by its neighbours and
    refined with bounded Brent on the dense output; segment ends count as candidates (so a kink
    at a segment boundary, e.g. speed at burnout, is found exactly). Segments whose largest
    step-point value is below ``floor_fraction`` times the flight's largest are not refined (a
    maximum between two steps exceeds them by far less than that).
    """
    sampled = []
    for seg in segments:
        fs = np.asarray(func(seg.y, seg), dtype=np.float64)
        i = int(np.argmax(fs))
        sampled.append((i, float(fs[i])))
    floor = floor_fraction * max(f for _, f in sampled)
    best_t, best_f = math.nan, -math.inf
    for seg, (i, f_i) in zip(segments, sampled):
        ts = seg.t
        cand_t, cand_f = float(ts[i]), f_i
        lo, hi = float(ts[max(i - 1, 0)]), float(ts[min(i + 1, len(ts) - 1)])
        if hi > lo and f_i >= floor:
            res = minimize_scalar(lambda s: -float(func(seg.state(s), seg)), bounds=(lo, hi),
                                  method="bounded",
                                  options={"xatol": 1e-10 * max(1.0, abs(hi)), "maxiter": 500})
            if -res.fun > cand_f:
                cand_t, cand_f = float(res.x), float(-res.fun)
        if cand_f > best_f:
            best_t, best_f = cand_t, cand_f
    return best_t, best_f


def _speed2(y, seg):
    y = np.asarray(y)
    return y[3] ** 2 + y[4] ** 2 + y[5] ** 2


def reference_flight(params: FlightParams, *, model: ModelConfig | None = None,
                     rtol: float = 1e-13, max_time_s: float = 7200.0,
                     epoch=None, gast_minus_gmst_deg: float | None = None,
                     gast_variant: str = timescales.DEFAULT_GAST_VARIANT,
                     n_dense: int = 0) -> dict:
    """Integrate one flight to high accuracy and summarise it.

    Args:
      params: the flight (``gmst0_deg`` fixes the ECEF->ECI angle at t = 0); its scale fields
        (``density_scale``, ``cd_scale``, ``wind_scale``, ``wind_direction_deg``,
        ``wind_member``) and tables (``atm_*`` for ``atmosphere = "table"``, ``aero_mach`` and
        ``aero_cd`` for cd(Mach), ``wind_altitude_m`` with ``wind_east_mps`` and
        ``wind_north_mps`` of shape (w,) or (members, w)) are flown; an empty table is an absent
        section, and padding nodes at +inf are ignored.
      model: the Earth and atmosphere models (``ModelConfig``; default the seed's sphere and
        NASA Glenn atmosphere).
      rtol: DOP853 relative tolerance (absolute tolerance is ``rtol`` times 6.4e6 m / 1e4 m/s).
      max_time_s: end of the integration if the flight has not come down [s].
      epoch: launch epoch (``datetime``, naive = UTC, or ISO-8601 string); only used for the
        report's frozen output frame, whose angle is ``GAST(jd0)``.
      gast_minus_gmst_deg: GAST - GMST of the frozen frame [deg]; overrides ``epoch``. When both
        are absent the offset is 0 (the frozen frame then sits at ``gmst0_deg``).
      gast_variant: ``timescales.gast_deg`` variant used with ``epoch``.
      n_dense: if > 0, also return ``history`` on a uniform grid of this many times.

    Returns:
      A dict with

      * ``status``: ``"landed"``, ``"impact_powered"`` (hit the ground before burnout) or
        ``"no_impact"`` (still flying at ``max_time_s``; landing fields are NaN);
      * ``flight_time_s`` (time of impact, or ``max_time_s``), ``burnout_time_s`` (scheduled
        ``m_fuel / mdot``);
      * ``apogee_km``, ``apogee_time_s`` (event ``dh/dt = 0``; the highest one; height above the
        sphere, or geodetic on WGS 84);
      * ``max_speed_mps`` (inertial ``|v_eci|``), ``max_speed_time_s``, ``max_q_pa``,
        ``max_q_time_s``;
      * ``landing_lat_deg``, ``landing_lon_deg``, ``range_km``: rotating Earth-fixed frame; on the
        sphere geocentric, range the central angle between launch and landing points times
        ``R_EARTH_M``; on WGS 84 geodetic, range the geodesic (geographiclib);
      * ``seed_landing_lat_deg``, ``seed_landing_lon_deg``, ``seed_range_km``: the report's frozen
        frame at ``theta = gmst0 + (GAST - GMST)``, launch and landing alike (NaN on WGS 84);
      * ``gast_minus_gmst_deg``: the offset used;
      * ``r_eci_land_m``, ``v_eci_land_mps``: (3,) arrays at the end of the flight;
      * ``burnout``: dict ``time_s``, ``altitude_km``, ``speed_inertial_mps``,
        ``speed_relative_mps`` (relative to the air, wind included), ``flight_path_angle_deg``
        (air-relative velocity above the local horizontal, geodetic on WGS 84),
        ``inertial_flight_path_angle_deg``; None if burnout was not reached;
      * ``n_segments``, ``n_rhs_evals``;
      * ``segment_ends``: one ``(time_s, kind, value)`` per segment, kind ``"up"``/``"down"``
        (value the altitude crossed [m]), ``"mach_up"``/``"mach_down"`` (the Mach node),
        ``"impact"`` (0), ``"burnout"``, ``"liftoff"`` (an end of the capped lift-off steps) or
        ``"max_time"`` (value NaN);
      * ``history`` (only when ``n_dense > 0``): dict of ``t_s`` (n,), ``r_eci_m`` (n, 3),
        ``v_eci_mps`` (n, 3), ``alt_m`` (n,), ``q_pa`` (n,), and the air along the flight:
        ``density_kgpm3``, ``temperature_k``, ``mach``, ``cd``, ``wind_east_mps``,
        ``wind_north_mps`` (n,).
    """
    if model is None:
        model = ModelConfig()
    seed_model = _is_seed_model(params, model)
    flight_model = _SeedModel(params) if seed_model else _FullModel(params, model)
    segments, status, apogees, burnout_state, (r0, v0), t_b, ends = _integrate(
        flight_model, params, rtol, max_time_s)
    t_f = segments[-1].t1
    y_f = np.array(segments[-1].y[:, -1])
    r_f, v_f = y_f[:3], y_f[3:]
    height_m = flight_model.height_m

    if gast_minus_gmst_deg is None:
        gast_minus_gmst_deg = (0.0 if epoch is None
                               else timescales.gast_minus_gmst_deg(epoch, gast_variant))
    gmst0 = float(params.gmst0_deg) * _DEG

    # apogee: highest dh/dt = 0 event; fall back to the highest segment end (the seed's model
    # ranks by |r|, the others by height)
    rank = (lambda r: float(np.linalg.norm(r))) if seed_model else height_m
    if apogees:
        t_apo, y_apo = max(apogees, key=lambda e: rank(e[1][:3]))
        h_apo = rank(y_apo[:3])
    else:
        ends_h = [(s.t1, rank(s.y[:3, -1])) for s in segments]
        ends_h.insert(0, (0.0, rank(r0)))
        t_apo, h_apo = max(ends_h, key=lambda e: e[1])
    if seed_model:
        h_apo = h_apo - R_EARTH_M

    # the full model's many short segments (the 1976 kilometre rows, wind nodes): refine only
    # those sampled within a factor 2 of the maximum
    floor = -math.inf if seed_model else 0.5
    t_vmax, v2max = _refined_max(segments, _speed2, floor)
    t_qmax, qmax = _refined_max(segments, lambda y, seg: flight_model.q_pa(y, seg.piece), floor)

    r_launch_rot = _rot_z(-gmst0, r0)
    theta_out = gmst0 + gast_minus_gmst_deg * _DEG
    r_launch_seed = _rot_z(-theta_out, r0)
    if status == "no_impact":
        lat = lon = rng = seed_lat = seed_lon = seed_rng = math.nan
    elif flight_model.wgs84:
        from rocketjax.reference import earth as rearth

        r_land_rot = _rot_z(-(gmst0 + OMEGA_EARTH_RAD_S * t_f), r_f)
        lat_rad, lon_rad, _ = rearth.ecef_to_geodetic(*(float(c) for c in r_land_rot))
        lat, lon = math.degrees(lat_rad), math.degrees(lon_rad)
        rng = rearth.geodesic_range_m(float(params.latitude_deg) * _DEG,
                                      float(params.longitude_deg) * _DEG, lat_rad, lon_rad) / 1e3
        seed_lat = seed_lon = seed_rng = math.nan
    else:
        r_land_rot = _rot_z(-(gmst0 + OMEGA_EARTH_RAD_S * t_f), r_f)
        lat, lon = _lat_lon_deg(r_land_rot)
        rng = R_EARTH_M * _central_angle_rad(r_launch_rot, r_land_rot) / 1e3
        r_land_seed = _rot_z(-theta_out, r_f)
        seed_lat, seed_lon = _lat_lon_deg(r_land_seed)
        seed_rng = R_EARTH_M * _central_angle_rad(r_launch_seed, r_land_seed) / 1e3

    burnout = None
    if burnout_state is not None:
        tb, yb, piece = burnout_state
        rb, vb = yb[:3], yb[3:]
        if seed_model:
            vrel = vb - OMEGA_EARTH_RAD_S * np.array([-rb[1], rb[0], 0.0])
            rn = float(np.linalg.norm(rb))
            alt_b = rn - R_EARTH_M
            sin_rel = float(np.dot(rb, vrel)) / (rn * float(np.linalg.norm(vrel)))
            sin_inertial = float(np.dot(rb, vb)) / (rn * float(np.linalg.norm(vb)))
        else:
            up, vrel = flight_model.vertical_and_relative(rb, vb, piece)
            alt_b = height_m(rb)
            sin_rel = float(np.dot(up, vrel)) / float(np.linalg.norm(vrel))
            sin_inertial = float(np.dot(up, vb)) / float(np.linalg.norm(vb))
        burnout = {
            "time_s": tb,
            "altitude_km": alt_b / 1e3,
            "speed_inertial_mps": float(np.linalg.norm(vb)),
            "speed_relative_mps": float(np.linalg.norm(vrel)),
            "flight_path_angle_deg": math.degrees(math.asin(sin_rel)),
            "inertial_flight_path_angle_deg": math.degrees(math.asin(sin_inertial)),
        }

    out = {
        "status": status,
        "flight_time_s": t_f,
        "burnout_time_s": t_b,
        "apogee_km": h_apo / 1e3,
        "apogee_time_s": float(t_apo),
        "max_speed_mps": math.sqrt(v2max),
        "max_speed_time_s": t_vmax,
        "max_q_pa": qmax,
        "max_q_time_s": t_qmax,
        "landing_lat_deg": lat,
        "landing_lon_deg": lon,
        "range_km": rng,
        "seed_landing_lat_deg": seed_lat,
        "seed_landing_lon_deg": seed_lon,
        "seed_range_km": seed_rng,
        "gast_minus_gmst_deg": float(gast_minus_gmst_deg),
        "r_eci_land_m": r_f,
        "v_eci_land_mps": v_f,
        "burnout": burnout,
        "n_segments": len(segments),
        "n_rhs_evals": int(sum(s.sol.nfev for s in segments)),
        "segment_ends": ends,
    }
    if n_dense > 0:
        out["history"] = _history(flight_model, segments, t_f, int(n_dense))
    return out


def _history(flight_model, segments: list[_Segment], t_f: float, n: int) -> dict:
    """Dense output on a uniform grid of ``n`` times over [0, t_f]."""
    ts = np.linspace(0.0, t_f, n)
    starts = np.array([s.t0 for s in segments])
    idx = np.clip(np.searchsorted(starts, ts, side="right") - 1, 0, len(segments) - 1)
    ys = np.empty((6, n))
    q = np.empty(n)
    names = ("alt_m", "density_kgpm3", "temperature_k", "mach", "cd", "wind_east_mps",
             "wind_north_mps")
    air = {k: np.empty(n) for k in names}
    full = flight_model.full() if isinstance(flight_model, _SeedModel) else flight_model
    for k in np.unique(idx):
        sel = idx == k
        seg = segments[k]
        yk = seg.state(np.clip(ts[sel], seg.t0, seg.t1))
        ys[:, sel] = yk
        q[sel] = flight_model.q_pa(yk, seg.piece)
        piece = (flight_model.full_piece(seg.piece) if isinstance(flight_model, _SeedModel)
                 else seg.piece)
        cols = full.columns(yk, piece)
        for name in names:
            air[name][sel] = cols[name]
    r = ys[:3].T.copy()
    out = {
        "t_s": ts,
        "r_eci_m": r,
        "v_eci_mps": ys[3:].T.copy(),
        "alt_m": (np.linalg.norm(r, axis=1) - R_EARTH_M if isinstance(flight_model, _SeedModel)
                  else air["alt_m"]),
        "q_pa": q,
    }
    out.update({name: air[name] for name in names[1:]})
    return out
