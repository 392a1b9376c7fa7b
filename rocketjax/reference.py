"""Independent high-accuracy reference integrator of the seed report's flight (NumPy + SciPy).

This module shares no physics or integration code with the JAX path: it imports only the constants,
the ``FlightParams`` container and the host-side time scales, and writes the seed's model again in
plain Python, straight from the report's equations (UUM517E project report, sections 2-7 and
Appendix A):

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

Every discontinuity of the right-hand side is a segment boundary: the integration (DOP853) is
restarted at burnout and at every crossing of 11 km and 25 km, each segment using one fixed
atmosphere layer and thrust state, and impact (``h = 0`` descending) ends the flight. Apogee is
located as the event ``r . v = 0``; maximum speed and maximum dynamic pressure are refined on the
dense output between steps.

Two Earth-fixed output frames are reported: the physically correct rotating frame (ECEF at time t
uses ``theta = gmst0 + omega t``) and the report's frozen frame (every Earth-fixed output taken at
the fixed angle ``GAST(jd0)``; docs/numerics.md, "Output frames"), which reproduces the report's
printed landing point and range.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.integrate import solve_ivp
from scipy.optimize import minimize_scalar

from . import timescales
from .constants import MU_EARTH_M3_S2, OMEGA_EARTH_RAD_S, R_EARTH_M, STRATOPAUSE_M, TROPOPAUSE_M
from .params import FlightParams

_DEG = math.pi / 180.0

# ---------------------------------------------------------------------------------------------
# Model, in plain Python scalars (faster than NumPy on 3-vectors inside solve_ivp).
# ---------------------------------------------------------------------------------------------


def layer_of_altitude(alt_m: float) -> int:
    """Atmosphere layer index of an altitude: 0 troposphere, 1 lower, 2 upper stratosphere."""
    if alt_m < TROPOPAUSE_M:
        return 0
    if alt_m < STRATOPAUSE_M:
        return 1
    return 2


def atmosphere_density_kgpm3(alt_m: float, layer: int) -> float:
    """Seed Eqs. (3)-(5), literal form, evaluated with the given layer's formula.

    Args:
      alt_m: altitude above the sphere [m].
      layer: 0 (h < 11 km, Eq. 5), 1 (11-25 km, Eq. 4) or 2 (h >= 25 km, Eq. 3).

    Returns:
      Air density [kg/m^3].
    """
    if layer == 0:
        temp_c = 15.04 - 0.00649 * alt_m
        if temp_c + 273.1 <= 0.0:  # the formula far past its layer (a trial stage): no air
            return 0.0
        p_kpa = 101.29 * ((temp_c + 273.1) / 288.08) ** 5.256
    elif layer == 1:
        temp_c = -56.46
        p_kpa = 22.65 * math.exp(1.73 - 0.000157 * alt_m)
    else:
        temp_c = -131.21 + 0.00299 * alt_m
        if temp_c + 273.1 <= 0.0:
            return 0.0
        p_kpa = 2.488 * ((temp_c + 273.1) / 216.6) ** -11.388
    return p_kpa / (0.2869 * (temp_c + 273.1))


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
# Segmented integration
# ---------------------------------------------------------------------------------------------


class _Segment:
    """One restart interval: a solve_ivp solution with fixed thrust state and layer."""

    def __init__(self, sol, powered: bool, layer: int):
        self.sol = sol
        self.powered = powered
        self.layer = layer
        self.t0 = float(sol.t[0])
        self.t1 = float(sol.t[-1])

    def state(self, t):
        return self.sol.sol(t)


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


def _liftoff_grid(params: FlightParams, t_b: float) -> list[float]:
    """Segment ends for the lift-off turn-over: geometric from the time scale u0 / a0 (launch
    speed over the thrust acceleration) up to 30 s or burnout, each segment in capped steps.

    With a low launch speed and a high thrust the air-relative velocity turns over within
    fractions of a second (the flight-path angle changes as ln(1 + a t / u0)); DOP853's own step
    control at the tightest tolerances still left mm/s at burnout there."""
    if t_b <= 0.0:
        return []
    a0 = (float(params.mass_flow_kgps) * float(params.exhaust_velocity_mps)
          / float(params.initial_mass_kg))
    tau = max(float(params.speed_mps) / a0, 1e-7)
    grid, t = [], tau
    while t < min(t_b, 30.0):
        grid.append(t)
        t *= 4.0
    return grid + [min(t_b, 30.0)]


def _integrate(params: FlightParams, rtol: float, max_time_s: float):
    """Run the segmented flight. Returns (segments, status, apogee events, burnout state)."""
    r0, v0 = initial_state_eci(params)
    y = np.concatenate([r0, v0])
    t = 0.0
    t_b = _burn_time_s(params)
    layer = layer_of_altitude(float(np.linalg.norm(r0)) - R_EARTH_M)
    # absolute tolerance scaled with rtol: ~ rtol * |r| in position, rtol * 1e4 m/s in velocity
    atol = rtol * np.array([R_EARTH_M] * 3 + [1.0e4] * 3)
    segments: list[_Segment] = []
    apogees: list[tuple[float, np.ndarray]] = []
    burnout_state = None
    status = None
    liftoff = _liftoff_grid(params, t_b)
    while status is None:
        powered = t < t_b
        t_end = min(t_b, max_time_s) if powered else max_time_s
        if t_end <= t:
            status = "no_impact"
            break
        events, kinds = _events_for(layer)
        max_step = math.inf
        later = [tk for tk in liftoff if tk > t * (1 + 1e-12)]
        if powered and later:  # the turn-over at lift-off: short segments of capped steps
            t_end = min(t_end, later[0])
            max_step = (later[0] - t) / LIFTOFF_STEPS
        sol = solve_ivp(_make_rhs(params, powered, layer), (t, t_end), y, method="DOP853",
                        rtol=rtol, atol=atol, events=events, dense_output=True,
                        max_step=max_step)
        if sol.status < 0:
            raise RuntimeError(f"reference integration failed at t={t}: {sol.message}")
        segments.append(_Segment(sol, powered, layer))
        for te, ye in zip(sol.t_events[kinds.index("apogee")],
                          sol.y_events[kinds.index("apogee")]):
            apogees.append((float(te), np.array(ye)))
        hit = None
        for k, kind in enumerate(kinds):
            if kind != "apogee" and len(sol.t_events[k]):
                hit = kind
                break
        t = float(sol.t[-1])
        y = np.array(sol.y[:, -1])
        if hit == "impact":
            status = "impact_powered" if powered else "landed"
            break
        if hit == "up":
            layer += 1
        elif hit == "down":
            layer -= 1
        if powered and t >= t_b:
            burnout_state = (t, y.copy())
        if t >= max_time_s:
            status = "no_impact"
    return segments, status, apogees, burnout_state, (r0, v0), t_b


def _refined_max(segments: list[_Segment], func) -> tuple[float, float]:
    """Maximum of ``func(y, segment)`` over the flight, refined between steps on the dense output.

    On each segment the largest value at the step points is bracketed by its neighbours and
    refined with bounded Brent on the dense output; segment ends count as candidates (so a kink
    at a segment boundary, e.g. speed at burnout, is found exactly).
    """
    best_t, best_f = math.nan, -math.inf
    for seg in segments:
        ts = seg.sol.t
        fs = np.asarray(func(seg.sol.y, seg), dtype=np.float64)
        i = int(np.argmax(fs))
        cand_t, cand_f = float(ts[i]), float(fs[i])
        lo, hi = float(ts[max(i - 1, 0)]), float(ts[min(i + 1, len(ts) - 1)])
        if hi > lo:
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


def _q(y, seg):
    return _dynamic_pressure_pa(y, seg.layer)


def reference_flight(params: FlightParams, *, rtol: float = 1e-13, max_time_s: float = 7200.0,
                     epoch=None, gast_minus_gmst_deg: float | None = None,
                     gast_variant: str = timescales.DEFAULT_GAST_VARIANT,
                     n_dense: int = 0) -> dict:
    """Integrate one flight of the seed's model to high accuracy and summarise it.

    Args:
      params: the flight (``gmst0_deg`` fixes the ECEF->ECI angle at t = 0).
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
      * ``apogee_km``, ``apogee_time_s`` (event ``dh/dt = 0``; the highest one);
      * ``max_speed_mps`` (inertial ``|v_eci|``), ``max_speed_time_s``, ``max_q_pa``,
        ``max_q_time_s``;
      * ``landing_lat_deg``, ``landing_lon_deg``, ``range_km``: rotating Earth-fixed frame; range is
        the central angle between launch and landing points times ``R_EARTH_M``;
      * ``seed_landing_lat_deg``, ``seed_landing_lon_deg``, ``seed_range_km``: the report's frozen
        frame at ``theta = gmst0 + (GAST - GMST)``, launch and landing alike;
      * ``gast_minus_gmst_deg``: the offset used;
      * ``r_eci_land_m``, ``v_eci_land_mps``: (3,) arrays at the end of the flight;
      * ``burnout``: dict ``time_s``, ``altitude_km``, ``speed_inertial_mps``,
        ``speed_relative_mps``, ``flight_path_angle_deg`` (air-relative velocity above the local
        horizontal), ``inertial_flight_path_angle_deg``; None if burnout was not reached;
      * ``n_segments``, ``n_rhs_evals``;
      * ``history`` (only when ``n_dense > 0``): dict of ``t_s`` (n,), ``r_eci_m`` (n, 3),
        ``v_eci_mps`` (n, 3), ``alt_m`` (n,), ``q_pa`` (n,).
    """
    segments, status, apogees, burnout_state, (r0, v0), t_b = _integrate(
        params, rtol, max_time_s)
    t_f = segments[-1].t1
    y_f = np.array(segments[-1].sol.y[:, -1])
    r_f, v_f = y_f[:3], y_f[3:]

    if gast_minus_gmst_deg is None:
        gast_minus_gmst_deg = (0.0 if epoch is None
                               else timescales.gast_minus_gmst_deg(epoch, gast_variant))
    gmst0 = float(params.gmst0_deg) * _DEG

    # apogee: highest dh/dt = 0 event; fall back to the highest segment end
    if apogees:
        t_apo, y_apo = max(apogees, key=lambda e: float(np.linalg.norm(e[1][:3])))
        h_apo = float(np.linalg.norm(y_apo[:3])) - R_EARTH_M
    else:
        ends = [(s.t1, float(np.linalg.norm(s.sol.y[:3, -1]))) for s in segments]
        ends.insert(0, (0.0, float(np.linalg.norm(r0))))
        t_apo, r_apo = max(ends, key=lambda e: e[1])
        h_apo = r_apo - R_EARTH_M

    t_vmax, v2max = _refined_max(segments, _speed2)
    t_qmax, qmax = _refined_max(segments, _q)

    r_launch_rot = _rot_z(-gmst0, r0)
    theta_out = gmst0 + gast_minus_gmst_deg * _DEG
    r_launch_seed = _rot_z(-theta_out, r0)
    if status == "no_impact":
        lat = lon = rng = seed_lat = seed_lon = seed_rng = math.nan
    else:
        r_land_rot = _rot_z(-(gmst0 + OMEGA_EARTH_RAD_S * t_f), r_f)
        lat, lon = _lat_lon_deg(r_land_rot)
        rng = R_EARTH_M * _central_angle_rad(r_launch_rot, r_land_rot) / 1e3
        r_land_seed = _rot_z(-theta_out, r_f)
        seed_lat, seed_lon = _lat_lon_deg(r_land_seed)
        seed_rng = R_EARTH_M * _central_angle_rad(r_launch_seed, r_land_seed) / 1e3

    burnout = None
    if burnout_state is not None:
        tb, yb = burnout_state
        rb, vb = yb[:3], yb[3:]
        vrel = vb - OMEGA_EARTH_RAD_S * np.array([-rb[1], rb[0], 0.0])
        rn = float(np.linalg.norm(rb))
        burnout = {
            "time_s": tb,
            "altitude_km": (rn - R_EARTH_M) / 1e3,
            "speed_inertial_mps": float(np.linalg.norm(vb)),
            "speed_relative_mps": float(np.linalg.norm(vrel)),
            "flight_path_angle_deg": math.degrees(
                math.asin(float(np.dot(rb, vrel)) / (rn * float(np.linalg.norm(vrel))))),
            "inertial_flight_path_angle_deg": math.degrees(
                math.asin(float(np.dot(rb, vb)) / (rn * float(np.linalg.norm(vb))))),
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
    }
    if n_dense > 0:
        out["history"] = _history(segments, t_f, int(n_dense))
    return out


def _history(segments: list[_Segment], t_f: float, n: int) -> dict:
    """Dense output on a uniform grid of ``n`` times over [0, t_f]."""
    ts = np.linspace(0.0, t_f, n)
    starts = np.array([s.t0 for s in segments])
    idx = np.clip(np.searchsorted(starts, ts, side="right") - 1, 0, len(segments) - 1)
    ys = np.empty((6, n))
    q = np.empty(n)
    for k in np.unique(idx):
        sel = idx == k
        seg = segments[k]
        yk = seg.state(np.clip(ts[sel], seg.t0, seg.t1))
        ys[:, sel] = yk
        q[sel] = _dynamic_pressure_pa(yk, seg.layer)
    r = ys[:3].T.copy()
    return {
        "t_s": ts,
        "r_eci_m": r,
        "v_eci_mps": ys[3:].T.copy(),
        "alt_m": np.linalg.norm(r, axis=1) - R_EARTH_M,
        "q_pa": q,
    }
