"""One flight of the seed's rocket, to impact: the entry point of the simulator.

``fly`` integrates one trajectory and returns a ``FlightSummary`` (what the report prints); it is a
pure function of ``FlightParams`` and a static ``SolverConfig``, so it jits, vmaps and
differentiates. ``fly_batch`` vmaps it over any chosen subset of the parameters. ``fly_history``
returns the full per-step history for plots and files.
"""

from functools import partial
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from rocketjax.core import params
from rocketjax.core.common import DEG, wrap_180_deg
from rocketjax.core.constants import OMEGA_EARTH_RAD_S, R_EARTH_M
from rocketjax.core.params import FlightParams, ModelConfig, SolverConfig
from rocketjax.model import dynamics, frames, geodesy, stages
from rocketjax.model.dynamics import flight_physics
from rocketjax.solver import bodies as body_summaries
from rocketjax.solver import integrator
from rocketjax.solver.checks import ACCURACY_GOALS, RICHARDSON_RK4


class FlightSummary(NamedTuple):
    """What one flight reports. Earth-fixed quantities in the rotating frame; scalars unless
    noted."""

    status: jax.Array  # int32, integrator.STATUS_NAMES
    flight_time_s: jax.Array
    landing_lat_deg: jax.Array
    landing_lon_deg: jax.Array  # (-180, 180]
    range_km: jax.Array  # launch point to landing point: great circle (sphere), geodesic (WGS84)
    apogee_km: jax.Array  # maximum altitude
    apogee_time_s: jax.Array
    max_speed_mps: jax.Array  # maximum inertial speed
    max_speed_time_s: jax.Array
    max_q_pa: jax.Array  # maximum dynamic pressure
    max_q_time_s: jax.Array
    burnout_time_s: jax.Array
    r_eci_land_m: jax.Array  # (3,)
    v_eci_land_mps: jax.Array  # (3,)
    r_eci_burnout_m: jax.Array  # (3,)
    v_eci_burnout_mps: jax.Array  # (3,)
    n_steps: jax.Array  # int32, RK4 steps taken
    # every body's ``bodies.BodySummary`` with a vehicle section (the payload first, then each
    # separating stage, bottom first); () on the seed's model or with ``bodies=False``
    bodies: tuple = ()


def as_params(p, dtype=None):
    """``FlightParams`` with every leaf a JAX array (float64 when x64 is on)."""
    dtype = dtype or jnp.result_type(float)
    return FlightParams(*(jnp.asarray(v, dtype) for v in p))


def _site_ecef(p, model):
    """The launch site in ECEF and its local east/north/up frame (3, 3): geocentric on the sphere
    (seed A.1, A.2), geodetic on the ellipsoid."""
    lat, lon = p.latitude_deg * DEG, p.longitude_deg * DEG
    if model.earth == "wgs84":
        return (geodesy.geodetic_to_ecef(lat, lon, p.altitude_m),
                geodesy.enu_to_ecef_matrix(lat, lon))
    return frames.lla_to_ecef(lat, lon, p.altitude_m), frames.enu_to_ecef_matrix(lat, lon)


def initial_state(p, model=ModelConfig()):
    """ECI state at lift-off from the launch site, speed, azimuth and elevation (seed section 2;
    the local geodetic frame on the WGS84 ellipsoid).

    Returns:
      6-tuple (x, y, z, vx, vy, vz) in ECI [m, m/s].
    """
    r_ecef, enu = _site_ecef(p, model)
    v_enu = frames.topocentric_vector(p.speed_mps, p.azimuth_deg * DEG, p.elevation_deg * DEG)
    v_ecef = enu @ v_enu
    r_eci, v_eci = frames.ecef_to_eci(p.gmst0_deg * DEG, r_ecef, v_ecef)
    return tuple(r_eci) + tuple(v_eci)


def sidereal_angle_rad(p, t_s):
    """Rotating-frame sidereal angle at time ``t_s`` after launch [rad]."""
    return p.gmst0_deg * DEG + OMEGA_EARTH_RAD_S * t_s


def landing_in_frame(p, r_eci_land_m, t_land_s, theta_out_rad=None, model=ModelConfig()):
    """(lat [deg], lon [deg], range [km]) of a landing ECI position.

    ``theta_out_rad=None`` is the true rotating frame (the sidereal angle advances to ``t_land_s``).
    A fixed ``theta_out_rad`` is the seed report's frozen output frame: launch and landing points
    both rotated by that one angle (the report's GAST of the launch epoch; sphere only).
    On "wgs84" the latitude is geodetic and the range the WGS84 geodesic (Karney's method).
    """
    if model.earth == "wgs84":
        if theta_out_rad is not None:
            raise ValueError("the seed's frozen output frame is defined on the sphere only")
        r_ecef = frames.eci_to_ecef(sidereal_angle_rad(p, t_land_s), r_eci_land_m)
        lat, lon, _ = geodesy.ecef_to_geodetic(r_ecef)
        s12 = geodesy.geodesic_inverse(p.latitude_deg * DEG, p.longitude_deg * DEG, lat, lon)[0]
        return lat / DEG, lon / DEG, s12 / 1e3
    if theta_out_rad is None:
        r_ecef = frames.eci_to_ecef(sidereal_angle_rad(p, t_land_s), r_eci_land_m)
        r0 = _site_ecef(p, model)[0]
    else:
        r_ecef = frames.eci_to_ecef(theta_out_rad, r_eci_land_m)
        r0_eci = jnp.stack(initial_state(p)[:3])
        r0 = frames.eci_to_ecef(theta_out_rad, r0_eci)
    lat, lon, _ = frames.ecef_to_lla(r_ecef)
    rng = R_EARTH_M * frames.central_angle_rad(r0, r_ecef) / 1e3
    return lat / DEG, lon / DEG, rng


def fly(p, cfg=SolverConfig(), *, early_exit=True, n_max=None, extrema=True, step_scale=1.0,
        stage_loop=False, bodies=True):
    """Fly one trajectory to impact (or the horizon) and summarise it.

    Args:
      p: ``FlightParams`` (scalar leaves).
      cfg: ``SolverConfig``, static.
      early_exit: stop as soon as the flight ends (``while_loop``; jit, vmap, jvp/jacfwd). Use
        ``early_exit=False`` under ``jax.grad``/``jax.vjp``: reverse mode needs the fixed-length
        ``lax.scan``.
      n_max: static iteration budget (default ``integrator.max_steps(cfg, step_scale)`` for a
        Python-number ``step_scale``, else the budget of half steps).
      extrema: static; False skips the maxima (apogee, max speed, max q and their times are then
        NaN): cheaper landing-point-only flights, e.g. for targeting and landing Jacobians.
      step_scale: multiplies every step size (0.5: the same flight at half the steps, for the
        error estimate); may be traced, so one compiled function serves both.
      stage_loop: static; True runs the RK4 stages as a rolled loop: the same results, about
        15 % slower on its own, but forward-mode derivatives (``jacfwd``, ``jvp``) through it
        cost a fifth to a third less and compile faster. rocketjax's forward-mode derivatives
        fly it: ``batch_jacobian``, ``jacobian(mode="fwd")``, targeting, robust aiming, wind
        weighting and the linear covariance.
      bodies: static; with a vehicle section, also fly every spent stage to its impact
        (``FlightSummary.bodies``); False leaves them out (``bodies`` then only the payload's).
    Returns:
      ``FlightSummary``.
    """
    ph = flight_physics(p, cfg.model)
    # without the spent stages' flights, no state is kept at their separations
    fm = dynamics.flight_model(ph, cfg.model, captures=bodies)
    if n_max is None:
        concrete = isinstance(step_scale, (int, float))
        n_max = integrator.max_steps(cfg, step_scale if concrete else 0.5)
    c, _ = integrator.run(initial_state(p, cfg.model), ph, cfg, early_exit=early_exit,
                          n_max=n_max, extrema=extrema, step_scale=step_scale,
                          stage_loop=stage_loop, fm=fm)
    c, t_land, r_land, v_land = integrator.finish(c, ph, cfg, extrema, step_scale, fm=fm)
    r_land = jnp.stack(r_land)
    lat, lon, rng = landing_in_frame(p, r_land, t_land, model=cfg.model)
    e = c.ext if extrema else integrator.Extrema(*(jnp.full_like(v, jnp.nan) for v in c.ext))
    body_list = ()
    if cfg.model.vehicle != "seed":
        # the payload separates when the last stage does
        sep = (ph.veh.separation_s[-1] if cfg.model.last_stage_separates
               and cfg.model.vehicle == "stages" else jnp.full_like(t_land, jnp.nan))
        payload = body_summaries.body_summary(p, cfg, fm, c._replace(ext=e), t_land, r_land,
                                              jnp.stack(v_land), sep, landing_in_frame)
        body_list = (payload,)
        if bodies:
            body_list += body_summaries.fly_bodies(
                p, cfg, ph, fm, c, payload, landing_in_frame, early_exit=early_exit,
                n_max=n_max, extrema=extrema, step_scale=step_scale)
    return FlightSummary(
        status=c.status,
        flight_time_s=t_land,
        landing_lat_deg=lat,
        landing_lon_deg=lon,
        range_km=rng,
        apogee_km=e.apogee_m / 1e3,
        apogee_time_s=e.apogee_time_s,
        max_speed_mps=e.max_speed_mps,
        max_speed_time_s=e.max_speed_time_s,
        max_q_pa=e.max_q_pa,
        max_q_time_s=e.max_q_time_s,
        burnout_time_s=dynamics.flight_model(ph, cfg.model).burnout_time(),
        r_eci_land_m=r_land,
        v_eci_land_mps=jnp.stack(v_land),
        r_eci_burnout_m=jnp.stack(c.burnout_y[:3]),
        v_eci_burnout_mps=jnp.stack(c.burnout_y[3:]),
        n_steps=c.n_steps,
        bodies=body_list,
    )


fly_jit = jax.jit(fly, static_argnames=("cfg", "early_exit", "n_max", "extrema", "stage_loop",
                                        "bodies"))


def fly_cut(p, cfg, cut_s, drag=False, step_scale=1.0, n_max=None):
    """The instantaneous impact point of a staged vehicle's thrust cut at ``cut_s``: the flight
    to the cut, then the stack as it is there (its mass, no thrust, no later ignition,
    separation or canopy trigger) flown to the ground, without drag (the vacuum IIP) or with
    the stack's drag at the cut (``drag``). An impact before the cut is its own IIP.
    ``step_scale`` multiplies every step size of both flights (0.5: the same cut at half the
    steps, for its error estimate); it may be traced, so one compiled function serves both
    (``n_max``, static: the iteration budget of each flight, default as ``fly``'s).

    Returns:
      (status, landing lat [deg], landing lon [deg], range [km], impact time [s]).
    """
    model = cfg.model
    if n_max is None:
        concrete = isinstance(step_scale, (int, float))
        n_max = integrator.max_steps(cfg, step_scale if concrete else 0.5)
    ph = flight_physics(p, model)
    fm = dynamics.StackFlightModel(ph, model, cut_s=cut_s)
    started = cut_s > 0  # a cut at lift-off: the stack as it stands
    c, _ = integrator.run(initial_state(p, model), ph, cfg, fm=fm, extrema=False, alive=started,
                          step_scale=step_scale, n_max=n_max)
    cph = dynamics.coast_physics(ph, c.t, drag)
    cmodel = model._replace(rail=False, pressure_thrust=False, stage_thrust=(), parachutes=())
    ccfg = cfg._replace(model=cmodel)
    cfm = dynamics.flight_model(cph, cmodel)
    cut = (c.status == integrator.NO_IMPACT) | ~started
    cc, _ = integrator.run(c.y, cph, ccfg, fm=cfm, extrema=False, t0=c.t, alive=cut,
                           step_scale=step_scale, n_max=n_max)
    c, t_main, r_main, _ = integrator.finish(c, ph, cfg, False, step_scale, fm=fm)
    cc, t_coast, r_coast, _ = integrator.finish(cc, cph, ccfg, False, step_scale, fm=cfm)
    status = jnp.where(cut, cc.status, c.status)
    t_land = jnp.where(cut, t_coast, t_main)
    r_land = jnp.stack([jnp.where(cut, a, b) for a, b in zip(r_coast, r_main)])
    lat, lon, rng = landing_in_frame(p, r_land, t_land, model=model)
    return status, lat, lon, rng, t_land


@partial(jax.jit, static_argnames=("cfg", "drag"))
def fly_cuts(p, cfg, cut_s, drag=False, step_scale=None):
    """``fly_cut`` of every cut time of ``cut_s`` (n,) (vmapped). ``step_scale``: None flies
    them at the solver's steps; else an (n,) array (traced) of each cut's step scale, e.g. the
    cut times twice, at 1 and at 0.5, for their error estimates in one compiled function."""
    if step_scale is None:
        return jax.vmap(lambda t: fly_cut(p, cfg, t, drag))(cut_s)
    n_max = integrator.max_steps(cfg, 0.5)
    return jax.vmap(lambda t, sc: fly_cut(p, cfg, t, drag, sc, n_max))(cut_s, step_scale)


# The accuracy goals a flight's error estimate is held against (landing point [m], flight time
# [s], apogee [m]; ``checks.ACCURACY_GOALS``): a flight whose estimate exceeds any of them is
# reported INACCURATE.


class ErrorEstimate(NamedTuple):
    """The integrator's estimate of its own errors on one flight: the same flight at half the step
    sizes, 16/15 of the difference (Richardson, fourth order). NaN where it does not apply."""

    landing_m: jax.Array  # landing-point distance (NaN unless both flights hit the ground)
    flight_time_s: jax.Array
    apogee_m: jax.Array
    max_speed_mps: jax.Array
    max_q_pa: jax.Array
    bodies_landing_m: tuple = ()  # each body's landing-point estimate (``FlightSummary.bodies``)


def _surface_distance_m(lat0_deg, lon0_deg, lat1_deg, lon1_deg):
    r0 = frames.lla_to_ecef(lat0_deg * DEG, lon0_deg * DEG, 0.0)
    r1 = frames.lla_to_ecef(lat1_deg * DEG, lon1_deg * DEG, 0.0)
    return R_EARTH_M * frames.central_angle_rad(r0, r1)


def error_estimate(full, half):
    """``ErrorEstimate`` of the flight ``full`` from the same flight at half the steps ``half``
    (both ``FlightSummary``)."""
    impact = ((full.status == integrator.LANDED) | (full.status == integrator.IMPACT_POWERED)) & (
        full.status == half.status)
    dist = _surface_distance_m(full.landing_lat_deg, full.landing_lon_deg, half.landing_lat_deg,
                               half.landing_lon_deg)
    k = RICHARDSON_RK4
    return ErrorEstimate(
        landing_m=jnp.where(impact, k * dist, jnp.nan),
        flight_time_s=k * jnp.abs(full.flight_time_s - half.flight_time_s),
        apogee_m=k * 1e3 * jnp.abs(full.apogee_km - half.apogee_km),
        max_speed_mps=k * jnp.abs(full.max_speed_mps - half.max_speed_mps),
        max_q_pa=k * jnp.abs(full.max_q_pa - half.max_q_pa),
    )


def judged_status(full, half, est):
    """``full.status``, or INACCURATE where a trusted outcome (landed, impact_powered, no_impact)
    misses an accuracy goal by the estimate, or the half-step flight ends otherwise."""
    trusted = ((full.status == integrator.LANDED) | (full.status == integrator.IMPACT_POWERED)
               | (full.status == integrator.NO_IMPACT))
    g = ACCURACY_GOALS
    miss = ((est.landing_m > g["landing_m"]) | (est.flight_time_s > g["flight_time_s"])
            | (est.apogee_m > g["apogee_m"]) | (half.status != full.status))
    return jnp.where(trusted & miss, integrator.INACCURATE, full.status).astype(jnp.int32)


def fly_with_estimate(p, cfg=SolverConfig(), *, extrema=True, n_max=None, bodies=True):
    """``fly`` with the integrator's own error estimate: the flight and the same flight at half
    the step sizes, as one vmapped pair (a third more work than the half-step flight alone).

    Returns:
      (``FlightSummary`` of the full-step flight, whose status is INACCURATE where the estimate
      misses ``ACCURACY_GOALS``; ``ErrorEstimate``).
    """
    n_max = integrator.max_steps(cfg, 0.5) if n_max is None else n_max
    pair = jax.vmap(lambda sc: fly(p, cfg, extrema=extrema, step_scale=sc, n_max=n_max,
                                   bodies=bodies))(
        jnp.array([1.0, 0.5], jnp.result_type(float)))
    full = jax.tree_util.tree_map(lambda x: x[0], pair)
    half = jax.tree_util.tree_map(lambda x: x[1], pair)
    return judged(full, half)


def judged(full, half):
    """(``full`` with its status judged by its error estimate, ``ErrorEstimate``) from the same
    flight(s) at half the steps ``half`` (``FlightSummary``; any batch shape): the payload's
    status by ``judged_status``, each spent stage's by its own landing estimate."""
    est = error_estimate(full, half)
    status = judged_status(full, half, est)
    if not full.bodies:
        return full._replace(status=status), est
    # each body judged by its own landing estimate; the payload's status is the flight's
    dists, bodies = [], []
    for b, (fb, hb) in enumerate(zip(full.bodies, half.bodies)):
        impact = (((fb.status == integrator.LANDED) | (fb.status == integrator.IMPACT_POWERED))
                  & (fb.status == hb.status))
        d = jnp.where(impact, RICHARDSON_RK4 * _surface_distance_m(
            fb.landing_lat_deg, fb.landing_lon_deg, hb.landing_lat_deg, hb.landing_lon_deg),
            jnp.nan)
        dists.append(d)
        trusted = ((fb.status == integrator.LANDED) | (fb.status == integrator.IMPACT_POWERED)
                   | (fb.status == integrator.NO_IMPACT))
        miss = (d > ACCURACY_GOALS["landing_m"]) | (hb.status != fb.status)
        st = status if b == 0 else jnp.where(trusted & miss, integrator.INACCURATE, fb.status)
        bodies.append(fb._replace(status=st.astype(jnp.int32)))
    return (full._replace(status=status, bodies=tuple(bodies)),
            est._replace(bodies_landing_m=tuple(dists)))


_judged_batch = jax.jit(jax.vmap(judged))  # over a batch's leading axis


fly_with_estimate_jit = jax.jit(fly_with_estimate, static_argnames=("cfg", "extrema", "n_max",
                                                                    "bodies"))


def batch_axes(names):
    """``in_axes`` tree for ``vmap``: 0 on the named ``FlightParams`` leaves, None elsewhere."""
    unknown = set(names) - set(FlightParams._fields)
    if unknown:
        raise ValueError(f"not a FlightParams field: {sorted(unknown)}")
    return FlightParams(*(0 if f in names else None for f in FlightParams._fields))


@partial(jax.jit, static_argnames=("names", "cfg", "early_exit", "extrema", "bodies"))
def _fly_batch(p, names, cfg, early_exit, extrema=True, step_scale=1.0, bodies=True):
    fn = partial(fly, cfg=cfg, early_exit=early_exit, extrema=extrema, step_scale=step_scale,
                 bodies=bodies)
    with stages.gathered_pieces(stages.per_flight_tables(names)):
        return jax.vmap(fn, in_axes=(batch_axes(names),))(p)


BATCH_CHECKS = ("estimate", "off")  # fly_batch's ``check``


def fly_batch(base, batched, cfg=SolverConfig(), *, early_exit=True, extrema=True,
              step_scale=1.0, error_estimate=False, bodies=True, check="estimate"):
    """Fly many trajectories at once: ``vmap`` over the leaves named in ``batched``.

    Every flight is checked by default: the batch is flown again at half the step sizes
    (through the same compiled function) and each flight whose error estimate (16/15 of the
    difference) misses an accuracy goal gets the status ``inaccurate``, as ``rocketjax nominal``
    judges its flight. That costs about three times the batch alone; ``check="off"`` flies the
    batch once, its statuses the integrator's own (its energy check only).

    Args:
      base: ``FlightParams`` giving the unbatched values.
      batched: mapping of field name -> (n,) array of values; the other fields come from ``base``.
      cfg: ``SolverConfig``.
      step_scale: multiplies every step size (see ``fly``).
      error_estimate: also return each flight's ``ErrorEstimate``.
      bodies: also fly every spent stage (``FlightSummary.bodies``; see ``fly``).
      check: ``"estimate"`` (default) or ``"off"`` (ignored with ``error_estimate``).
    Returns:
      ``FlightSummary`` whose leaves have a leading (n,) axis; with ``error_estimate``, the pair
      (``FlightSummary``, ``ErrorEstimate``).
    """
    if check not in BATCH_CHECKS:
        raise ValueError(f"check must be one of {', '.join(BATCH_CHECKS)}, not {check!r}")
    base = as_params(base)
    names = tuple(sorted(batched))
    p = base._replace(**{k: jnp.asarray(v, base.cd.dtype) for k, v in batched.items()})
    sc = jnp.asarray(step_scale, base.cd.dtype)  # traced: one compilation for both
    full = _fly_batch(p, names, cfg, early_exit, extrema, sc, bool(bodies))
    if check == "off" and not error_estimate:
        return full
    half = _fly_batch(p, names, cfg, early_exit, extrema, 0.5 * sc, bool(bodies))
    out, est = _judged_batch(full, half)
    return (out, est) if error_estimate else out


class FlightHistory(NamedTuple):
    """Per-step history of one flight (NumPy arrays of length n, launch to landing)."""

    t_s: np.ndarray
    r_eci_m: np.ndarray  # (n, 3)
    v_eci_mps: np.ndarray  # (n, 3)
    layer: np.ndarray  # atmosphere piece (the seed's layer: 0, 1, 2)
    powered: np.ndarray  # bool: thrust on during the step that ends here (and at t = 0)
    alt_m: np.ndarray  # height above the sphere (or the ellipsoid)
    q_pa: np.ndarray
    theta_rad: np.ndarray  # rotating-frame sidereal angle at each t
    density_kgpm3: np.ndarray
    air_speed_mps: np.ndarray  # speed relative to the air (the wind included)
    mach: np.ndarray  # air speed over the atmosphere model's speed of sound
    cd: np.ndarray  # drag coefficient in force (cd(Mach) with a table, times cd_scale)


def _along(fm, ti, yi, pieces, pi):
    """(height, q, density, air speed, Mach, 0.5 cd A) at a history point, in its modes."""
    _, aux = fm.rhs(ti, yi, fm.mode(pieces, pi, ti))
    u = aux.u_mps
    return (aux.alt_m, 0.5 * aux.rho_kgpm3 * u * u, aux.rho_kgpm3, u,
            u / dynamics.speed_of_sound_mps(aux.temperature_k, fm.model), aux.half_cd_area_m2)


def _history_arrays(y0, ph, fm, cfg, n_max, t0=0.0, alive=None):
    """One flight's per-step arrays from ``y0`` at ``t0`` (see ``fly_history``), and its final
    carry (with the states at its capture times)."""
    model = cfg.model
    c, hist = integrator.run(y0, ph, cfg, history=True, n_max=n_max, fm=fm,
                             t0=None if alive is None else t0, alive=alive)
    c_fin, t_land, r_land, v_land = integrator.finish(c, ph, cfg, fm=fm)
    t, y, pieces, powered, status, n_steps, mstates = hist
    along = jax.vmap(lambda ti, yi, pc, pi, ms: _along(fm.bind(ms), ti, yi, pc, pi))(
        t, y, pieces, powered, mstates)
    alt0 = integrator._height(y0, model)
    pieces0 = tuple(e.piece_of(alt0) if e.piece_of is not None else None for e in fm.events)
    along0 = _along(fm, t0, y0, pieces0, alive is None)
    layer = pieces[fm.index["atmosphere"]]
    alt_end = integrator._height(tuple(r_land) + tuple(v_land), model)
    return (t, y, layer, powered, n_steps, along, y0, along0,
            t_land, jnp.stack(r_land), jnp.stack(v_land), c_fin.n_steps, alt_end), c_fin


@partial(jax.jit, static_argnames=("cfg", "n_max", "bodies"))
def _history(p, cfg, n_max, bodies=False):
    """The main flight's history arrays and, with ``bodies``, each spent stage's (bottom first:
    whether it separated, its separation time, its arrays), flown from the states the main
    flight kept at its separations."""
    model = cfg.model
    ph = flight_physics(p, model)
    main, c = _history_arrays(initial_state(p, model), ph, dynamics.flight_model(ph, model),
                              cfg, n_max)
    out = []
    for b in range(1, len(params.body_names(model)) if bodies else 1):
        bph, bmodel = dynamics.spent_physics(p, model, ph, b)
        got, y_sep = c.captured[b - 1]
        t_sep = ph.veh.separation_s[b - 1]
        arrays, _ = _history_arrays(y_sep, bph, dynamics.flight_model(bph, bmodel),
                                    cfg._replace(model=bmodel), n_max, t0=t_sep, alive=got)
        out.append((got, t_sep, arrays))
    return main, tuple(out)


def _as_history(arrays, p, cfg, area_m2, t0=0.0):
    (t, y, layer, powered, n_steps, along, y0, along0, t_land, r_land, v_land, n_done,
     alt_end) = arrays
    n = int(n_done)
    t = np.concatenate([[t0], t[:n - 1], [t_land]])
    r = np.concatenate([np.array(y0[:3])[None], np.stack(y[:3], -1)[:n - 1], r_land[None]])
    v = np.concatenate([np.array(y0[3:])[None], np.stack(y[3:], -1)[:n - 1], v_land[None]])
    layer = np.concatenate([[layer[0]], layer[:n]])
    powered = np.concatenate([[t0 == 0.0], powered[:n]])
    # each quantity at launch, at every step end, the last one moved onto the landing point's
    # height (0 after a landing) for the altitude
    alt, q, rho, u, mach, half_cda = (np.concatenate([[a0], a[:n]])
                                      for a0, a in zip(along0, along))
    if cfg.model.earth == "sphere":  # as the seed's history always had it
        alt_end = float(np.linalg.norm(r_land)) - R_EARTH_M
    alt = np.concatenate([alt[:n], [float(alt_end)]])
    theta = np.asarray(p.gmst0_deg) * np.pi / 180 + OMEGA_EARTH_RAD_S * t
    cd = 2.0 * half_cda / float(area_m2)
    return FlightHistory(t, r, v, layer, powered, alt, q, theta, rho, u, mach, cd)


def fly_history(p, cfg=SolverConfig(), n_max=None):
    """Full history of one flight, with the landing point (on h = 0) as its last sample.

    Returns:
      ``FlightHistory`` of NumPy arrays.
    """
    p = as_params(p)
    n_max = integrator.max_steps(cfg) if n_max is None else n_max
    main, _ = jax.device_get(_history(p, cfg, n_max))
    return _as_history(main, p, cfg, p.reference_area_m2)


def fly_histories(p, cfg=SolverConfig(), n_max=None):
    """``fly_history`` of the flight and every spent stage's history from its separation to its
    impact, in one compiled function: (``FlightHistory``, tuple of a ``FlightHistory`` per
    spent stage, bottom first as ``FlightSummary.bodies[1:]``, its cd over its spent reference
    area, or None for a stage the flight never separated; () without spent stages)."""
    p = as_params(p)
    n_max = integrator.max_steps(cfg) if n_max is None else n_max
    names = params.body_names(cfg.model)[1:]
    main, bodies = jax.device_get(_history(p, cfg, n_max, bool(names)))
    out = []
    for name, (got, t_sep, arrays) in zip(names, bodies):
        area = np.asarray(p.stage_spent_reference_area_m2)[cfg.model.stage_names.index(name)]
        out.append(_as_history(arrays, p, cfg, area, float(t_sep)) if bool(got) else None)
    return _as_history(main, p, cfg, p.reference_area_m2), tuple(out)


def fly_body_histories(p, cfg=SolverConfig(), n_max=None):
    """Every spent stage's history (``fly_histories``'s second part)."""
    if len(params.body_names(cfg.model)) < 2:
        return ()
    return fly_histories(p, cfg, n_max)[1]


def status_name(code):
    """Name of an integer status code ("landed", "no_impact", ...)."""
    return integrator.STATUS_NAMES[int(code)]


def summary_outputs(s, outputs):
    """The named outputs of a ``FlightSummary`` as one (len(outputs),) vector.

    ``landing_lon_deg`` is taken in its wrap-safe form (same value, no +-180 jump in the path).
    """
    vals = []
    for name in outputs:
        v = getattr(s, name)
        if name == "landing_lon_deg":
            v0 = jax.lax.stop_gradient(v)
            v = v0 + wrap_180_deg(v - v0)
        vals.append(v)
    return jnp.stack(vals)


__all__ = ["FlightSummary", "FlightHistory", "ErrorEstimate", "ACCURACY_GOALS", "fly", "fly_jit",
           "fly_with_estimate", "fly_with_estimate_jit", "fly_batch", "fly_history",
           "fly_histories", "fly_body_histories", "initial_state", "landing_in_frame",
           "batch_axes", "as_params", "status_name", "summary_outputs"]
