"""Equations of motion of the point-mass rocket in ECI (seed report sections 4-6, and the physics
beyond the seed).

    r'' = g(r) + (F_thrust / m - 1/2 rho |v_rel| cd A / m) v_rel,   v_rel = v - omega x r - w

Thrust F = mass_flow * exhaust_velocity along the velocity relative to the air (which co-rotates
with the Earth and moves with the wind w), while the fuel lasts, mass m = m0 - mass_flow t, then
zero thrust and constant mass. The models, chosen statically by ``params.ModelConfig`` and by the
shapes of the table leaves:

* Earth: "sphere" (the seed's: point-mass gravity, height |r| - R) or "wgs84" (J2 gravity,
  height above the ellipsoid, ``rocketjax.geodesy``);
* atmosphere: "glenn" (``rocketjax.atmosphere``), "ussa1976" (``rocketjax.ussa1976``) or "table"
  (``rocketjax.air``), times ``density_scale``;
* drag coefficient: constant ``cd``, or cd(Mach) from the ``[aerodynamics]`` table with the speed
  of sound of the atmosphere; times ``cd_scale``;
* wind: none, or the ``[wind]`` profile of the member flown (east/north against height, linear,
  scaled and turned), in the local east/north at the vehicle.

Piecewise functions of the height (the atmosphere's layers or rows, the wind's nodes) are evaluated
in the piece the integrator carries as a mode (``Mode``), so no RK4 stage straddles a kink or a
jump: each piece's formula is extended analytically past its bounds. cd(Mach) is evaluated from
the whole table at every stage (its nodes are kinks only, and the integrator ends a step on every
node it crosses). The state is a tuple of six scalars (x, y, z, vx, vy, vz) in ECI [m, m/s]:
written for one trajectory, it vmaps to six (batch,) arrays, the layout XLA vectorises best.
"""

import copy
from typing import NamedTuple

import jax
import jax.numpy as jnp

from rocketjax.core import params, vecmath
from rocketjax.core.constants import (
    MU_EARTH_M3_S2,
    OMEGA_EARTH_RAD_S,
    R_EARTH_M,
    WGS84_A_M,
    WGS84_GM_M3_S2,
)
from rocketjax.core.status import (
    FLYING,
    IMPACT_POWERED,
    INACCURATE,
    LANDED,
    NO_IMPACT,
    NO_LIFTOFF,
    ORBIT,
    ORBIT_PERIGEE_M,
)
from rocketjax.model import air, canopies, frames, geodesy, stack, stages, ussa1976
from rocketjax.model.atmosphere import (
    LAYER_BOUNDS_M,
    density_from_constants,
    layer_constants,
    layer_of,
)
from rocketjax.model.events import (
    HEIGHT,
    JUMP_ACCELERATION,
    JUMP_AIR_RATE,
    KINK,
    MACH,
    SMOOTH,
    THRUST,
    TIME,
    Event,
    fixed_levels,
)

DEG = jnp.pi / 180.0


class Vehicle(NamedTuple):
    """Derived per-flight constants of the right-hand side (SI)."""

    thrust_n: float  # mass_flow * exhaust_velocity [N]
    initial_mass_kg: float
    mass_flow_kgps: float
    dry_mass_kg: float  # initial mass - fuel [kg]
    half_cd_area_m2: float  # 0.5 * cd * reference area * cd_scale [m^2]
    burnout_time_s: float  # fuel / mass_flow [s]
    aero_mach: jax.Array  # (k,) Mach nodes of cd(Mach), or (0,) for a constant cd
    aero_cd: jax.Array  # (k,) the table's cd at the nodes (unscaled) [-]
    aero_slope: jax.Array  # (k - 1,) its slopes between nodes [per unit Mach]
    aero_width: jax.Array  # (k - 1,) node spacings [-]
    aero_half_area_m2: float  # 0.5 * area * cd_scale: 0.5 cd(Mach) A cd_scale is this times cd


class Air(NamedTuple):
    """The atmosphere and wind of one flight (tables empty when absent)."""

    density_scale: float
    atm_altitude_m: jax.Array  # (n,) "table" rows [m]
    atm_density_kgpm3: jax.Array
    atm_temperature_k: jax.Array
    wind_altitude_m: jax.Array  # (w,) nodes of the member flown [m]
    # (w,) the member flown, already times wind_scale and turned by wind_direction_deg (once
    # per flight, not per step)
    wind_east_mps: jax.Array
    wind_north_mps: jax.Array


class Physics(NamedTuple):
    """Everything the right-hand side needs of one flight besides its state and the modes."""

    veh: Vehicle
    air: Air


def has_wind(ph):
    """Static: does the flight have a wind profile."""
    return ph.air.wind_altitude_m.shape[-1] > 0


def has_mach_table(ph):
    """Static: is the drag coefficient a function of Mach."""
    return ph.veh.aero_mach.shape[-1] > 0


def physics_from_params(p):
    """``Physics`` of a flight from its ``FlightParams`` (tables as JAX arrays)."""
    mach = jnp.asarray(p.aero_mach)
    half_area = 0.5 * p.reference_area_m2 * p.cd_scale
    z = jnp.asarray(p.wind_altitude_m)
    east, north = jnp.asarray(p.wind_east_mps), jnp.asarray(p.wind_north_mps)
    if z.shape[-1] > 0:  # the member flown: one row of the (members, nodes) tables
        member = jnp.clip(jnp.asarray(p.wind_member).astype(jnp.int32), 0, east.shape[0] - 1)
        east, north = air.member_profile(east, north, member)
    cd_nodes = jnp.asarray(p.aero_cd)
    width = mach[1:] - mach[:-1]
    veh = Vehicle(
        thrust_n=p.mass_flow_kgps * p.exhaust_velocity_mps,
        initial_mass_kg=p.initial_mass_kg,
        mass_flow_kgps=p.mass_flow_kgps,
        dry_mass_kg=p.initial_mass_kg - p.fuel_mass_kg,
        half_cd_area_m2=0.5 * p.cd * p.reference_area_m2 * p.cd_scale,
        burnout_time_s=p.fuel_mass_kg / p.mass_flow_kgps,
        aero_mach=mach,
        aero_cd=cd_nodes,
        aero_slope=(cd_nodes[1:] - cd_nodes[:-1]) / jnp.where(width > 0, width, 1.0),
        # 0 past the last real node of a table padded with +inf (whose slopes there are 0), so
        # that no ramp is inf - inf
        aero_width=jnp.where(jnp.isfinite(width), width, 0.0),
        aero_half_area_m2=half_area,
    )
    atm = Air(
        density_scale=p.density_scale,
        atm_altitude_m=jnp.asarray(p.atm_altitude_m),
        atm_density_kgpm3=jnp.asarray(p.atm_density_kgpm3),
        atm_temperature_k=jnp.asarray(p.atm_temperature_k),
        wind_altitude_m=z,
        wind_east_mps=east,
        wind_north_mps=north,
    )
    if z.shape[-1] > 0:
        east, north = air.rotate_wind(east, north, p.wind_scale, p.wind_direction_deg * DEG)
        atm = atm._replace(wind_east_mps=east, wind_north_mps=north)
    return Physics(veh, atm)


def vehicle_from_params(p):
    """``Vehicle`` constants from ``FlightParams``."""
    return physics_from_params(p).veh


# ---------------------------------------------------------------------------------------------
# Pieces of the height functions: the atmosphere's layers or rows, the wind's nodes
# ---------------------------------------------------------------------------------------------

_GLENN_LO = (-jnp.inf, LAYER_BOUNDS_M[1][0], LAYER_BOUNDS_M[2][0])  # the ground is its own level
_GLENN_HI = (LAYER_BOUNDS_M[0][1], LAYER_BOUNDS_M[1][1], jnp.inf)


def atm_piece_of(alt_m, ph, model):
    """The atmosphere piece (layer, row interval) an altitude lies in (int32)."""
    if model.atmosphere == "glenn":
        return layer_of(alt_m)
    if model.atmosphere == "ussa1976":
        return ussa1976.piece_of(alt_m)
    return air.table_piece_of(alt_m, ph.air.atm_altitude_m)


def atm_piece_bounds(piece, ph, model):
    """(lower, upper) altitude bounds of an atmosphere piece [m] (the ground is not one)."""
    if model.atmosphere == "glenn":
        return vecmath.pick(piece, _GLENN_LO), vecmath.pick(piece, _GLENN_HI)
    if model.atmosphere == "ussa1976":
        return ussa1976.piece_bounds(piece)
    return air.table_piece_bounds(piece, ph.air.atm_altitude_m)


def atm_constants(piece, ph, model):
    """What the atmosphere's formula in ``piece`` needs, selected once per step."""
    if model.atmosphere == "glenn":
        return layer_constants(piece)
    if model.atmosphere == "ussa1976":
        return ussa1976.piece_constants(piece, ph.air.density_scale)
    a = ph.air
    return air.table_piece_constants(piece, a.atm_altitude_m, a.atm_density_kgpm3,
                                     a.atm_temperature_k, a.density_scale)


def atm_eval(alt_m, consts, ph, model):
    """(rho [kg/m^3], d rho / dh [kg/m^4], temperature [K]) from one piece's constants."""
    if model.atmosphere == "glenn":
        rho, drho = density_from_constants(alt_m, consts)
        s = ph.air.density_scale
        return rho * s, drho * s, consts[3] + consts[4] * alt_m
    if model.atmosphere == "ussa1976":
        return ussa1976.density_from_constants(alt_m, consts)
    return air.table_density_from_constants(alt_m, consts)


def atm_temperature_rate(alt_m, consts, model):
    """d T / dh [K/m] of one piece's formula at an altitude (no log or exp: every model's
    temperature is linear in its height variable)."""
    if model.atmosphere == "glenn":
        return consts[4] + 0.0 * alt_m
    if model.atmosphere == "table":
        return consts.lapse + 0.0 * alt_m
    s = ussa1976.R0_M / (ussa1976.R0_M + alt_m)
    k = jnp.clip(jnp.floor((alt_m - ussa1976.LOWER_TOP_M) * (1.0 / ussa1976.TABLE_STEP_M)), 0,
                 ussa1976.N_UPPER_INTERVALS - 1).astype(jnp.int32)
    return jnp.where(consts.upper, jnp.asarray(ussa1976.upper_temperature_slopes())[k],
                     consts.lapse * s * s)


def speed_of_sound_mps(temperature_k, model):
    """sqrt(1.4 R T) with the gas constant of the atmosphere model [m/s]."""
    gas = (air.GLENN_GAS_CONSTANT_J_PER_KG_K if model.atmosphere == "glenn"
           else air.STANDARD_GAS_CONSTANT_J_PER_KG_K)
    return air.speed_of_sound_mps(temperature_k, gas)


def wind_piece_of(alt_m, ph):
    return air.wind_piece_of(alt_m, ph.air.wind_altitude_m)


def wind_piece_bounds(piece, ph):
    return air.wind_piece_bounds(piece, ph.air.wind_altitude_m)


def wind_constants(piece, ph):
    a = ph.air  # the profile is already scaled and turned
    return air.wind_piece_constants(piece, a.wind_altitude_m, a.wind_east_mps, a.wind_north_mps)


# ---------------------------------------------------------------------------------------------
# Modes and the right-hand side
# ---------------------------------------------------------------------------------------------


class Mode(NamedTuple):
    """What the right-hand side needs of the discrete modes, selected once per step."""

    atm: tuple  # the atmosphere piece's constants (``atm_constants``)
    wind: tuple  # the wind piece's constants, or None without wind
    thrust_n: float  # thrust while powered, else 0 [N]
    mass0_kg: float  # mass = mass0_kg - mass_rate_kgps * t
    mass_rate_kgps: float


def mach_bounds_at(mach, ph):
    """(lower, upper) Mach bounds of the cd(Mach) piece a Mach number lies in (-inf / +inf
    beyond the end nodes)."""
    return air.node_bounds_at(mach, ph.veh.aero_mach)


def mode(layer, powered, ph, model, wpiece=None):
    """``Mode`` for an atmosphere piece, a wind piece and the thrust switch."""
    veh = ph.veh
    return Mode(
        atm=atm_constants(layer, ph, model),
        wind=wind_constants(wpiece, ph) if has_wind(ph) else None,
        thrust_n=jnp.where(powered, veh.thrust_n, 0.0),
        mass0_kg=jnp.where(powered, veh.initial_mass_kg, veh.dry_mass_kg),
        mass_rate_kgps=jnp.where(powered, veh.mass_flow_kgps, 0.0),
    )


class Aux(NamedTuple):
    """By-products of the right-hand side that the integrator uses."""

    alt_m: jax.Array  # height (above the sphere, or the ellipsoid)
    rho_kgpm3: jax.Array
    drho_dh: jax.Array  # [kg/m^4]
    u_mps: jax.Array  # air speed |v_rel|
    half_cd_area_m2: jax.Array  # 0.5 cd A in force (cd(Mach) where tabulated)
    u_vec: tuple  # v_rel (ECI components)
    wind_shear: tuple  # d w / dh (ECI components) [1/s], or None without wind
    mach: jax.Array  # air speed over the speed of sound, or None without a cd(Mach) table
    speed_of_sound_mps: jax.Array  # or None without a cd(Mach) table
    temperature_k: jax.Array = None  # the atmosphere's temperature [K]


def local_east_north(x, y, z, model):
    """Local east and north unit vectors at a position (ECI or ECEF components): the sphere's
    geocentric or the ellipsoid's geodetic ones. On the axis, east is that of longitude 0."""
    if model.earth == "wgs84":
        e, n, _ = geodesy.enu_axes((x, y, z), steps=1)
        return e, n
    rho2 = x * x + y * y
    off = rho2 > 0
    irho = jnp.where(off, jax.lax.rsqrt(jnp.where(off, rho2, 1.0)), 0.0)
    clon, slon = jnp.where(off, x * irho, 1.0), jnp.where(off, y * irho, 0.0)
    ir = jax.lax.rsqrt(rho2 + z * z)
    slat, clat = z * ir, rho2 * irho * ir
    return (-slon, clon, 0.0 * z), (-slat * clon, -slat * slon, clat)


def _wind_vector(x, y, z, alt, wind, model):
    """(w, d w / dh) in ECI components at the position (the profile piece ``wind``)."""
    e, n, de, dn = air.wind_from_constants(alt, wind)
    if model.earth == "wgs84":
        ev, nv = local_east_north(x, y, z, model)
        w = tuple(e * a + n * b for a, b in zip(ev, nv))
        dw = tuple(de * a + dn * b for a, b in zip(ev, nv))
        return w, dw
    # The sphere's east (-y, x, 0) / rho and north (-z x / rho, -z y / rho, rho) / r (rho the
    # distance from the axis, r = R + alt), the components folded in before the division by
    # rho: one reciprocal square root and one division per evaluation instead of a unit vector
    # pair (on the axis, east is that of longitude 0 as in ``local_east_north``).
    rho2 = x * x + y * y
    off = rho2 > 0
    irho = jnp.where(off, jax.lax.rsqrt(jnp.where(off, rho2, 1.0)), 0.0)
    ir = 1.0 / (alt + R_EARTH_M)

    def vec(ev, nv):
        a = nv * ir
        za = z * a
        return (jnp.where(off, -(y * ev + x * za) * irho, -za),
                jnp.where(off, (x * ev - y * za) * irho, ev),
                a * rho2 * irho)

    return vec(e, n), vec(de, dn)


def half_cd_area_at_mach(mach, veh):
    """0.5 cd(Mach) A cd_scale [m^2]: cd linear between the table's nodes, the end values held, as
    a sum of clipped ramps (c_0 + sum_j slope_j clip(M - M_j, 0, M_j+1 - M_j)), times 0.5 A
    cd_scale: no search and no gather per evaluation, and exact derivatives with respect to the
    table values. The ramps use the table alone, so that a dispersed cd_scale or area (the
    default dispersion with a table) is one multiplication, not a table per flight."""
    # unrolled over the (static) nodes: scalar arithmetic per flight, which vectorises across a
    # batch; an array reduction per flight did not
    return veh.aero_half_area_m2 * cd_ramps(mach, veh.aero_mach, veh.aero_cd, veh.aero_slope,
                                            veh.aero_width)


def cd_ramps(mach, nodes, cd, slope, width):
    """cd(Mach) of a table as its sum of clipped ramps, c_0 + sum_j slope_j clip(M - M_j, 0,
    width_j), unrolled over the (static) nodes (``half_cd_area_at_mach``)."""
    c = cd[0]
    for j in range(nodes.shape[-1] - 1):
        c = c + slope[j] * jnp.clip(mach - nodes[j], 0.0, width[j])
    return c


def gravity_and_height(x, y, z, model):
    """(gravitational acceleration (3-tuple, ECI) [m/s^2], height [m]) at a position."""
    if model.earth == "wgs84":
        return geodesy.gravity_j2((x, y, z)), geodesy.geodetic_height_m((x, y, z))
    r2 = x * x + y * y + z * z
    r = jnp.sqrt(r2)
    grav = -MU_EARTH_M3_S2 / (r2 * r)
    return (grav * x, grav * y, grav * z), r - R_EARTH_M


def height_rate(r, v, model):
    """dh/dt of a position ``r`` moving at ``v`` (3-tuples, ECI or ECEF: a rotation about the
    polar axis keeps the height), above the sphere or the ellipsoid [m/s]."""
    x, y, z = r
    if model.earth == "wgs84":
        zero = 0.0 * x
        return geodesy.height_derivatives((x, y, z), tuple(v), (zero,) * 3, steps=1)[1]
    return (x * v[0] + y * v[1] + z * v[2]) / jnp.sqrt(x * x + y * y + z * z)


def air_velocity(y):
    """Velocity relative to the co-rotating (still) air, v - omega x r (ECI components)."""
    x, yy, _, vx, vy, vz = y
    return vx + OMEGA_EARTH_RAD_S * yy, vy - OMEGA_EARTH_RAD_S * x, vz


def _local_state(y, m, ph, model):
    """What both right-hand sides read at a state in the mode ``m``: gravity (ECI), height,
    the air-relative velocity (ECI) with the wind's shear (None in still air), its magnitude,
    and the atmosphere's density, density gradient and temperature."""
    x, yy, z = y[:3]
    grav, alt = gravity_and_height(x, yy, z, model)
    ux, uy, uz = air_velocity(y)
    shear = None
    if has_wind(ph):
        (wx, wy, wz), shear = _wind_vector(x, yy, z, alt, m.wind, model)
        ux, uy, uz = ux - wx, uy - wy, uz - wz
    u = jnp.sqrt(ux * ux + uy * uy + uz * uz)
    rho, drho, temp = atm_eval(alt, m.atm, ph, model)
    return grav, alt, (ux, uy, uz), shear, u, rho, drho, temp


def rhs_mode(t, y, m, ph, model):
    """Time derivative of the state in the modes ``m`` (a ``Mode``).

    Returns:
      (dy/dt as a 6-tuple, ``Aux``).
    """
    veh = ph.veh
    vx, vy, vz = y[3:]
    (gx, gy, gz), alt, (ux, uy, uz), shear, u, rho, drho, temp = _local_state(y, m, ph, model)
    mach = sound = None
    if has_mach_table(ph):
        sound = speed_of_sound_mps(temp, model)
        mach = u / sound
        half_cda = half_cd_area_at_mach(mach, veh)
    else:
        half_cda = veh.half_cd_area_m2
    if not model.drag_after_burnout:  # the vacuum impact point: a coast without drag
        half_cda = jnp.where(m.mass_rate_kgps > 0, half_cda, 0.0)
    mass = m.mass0_kg - m.mass_rate_kgps * t
    coef = (m.thrust_n / u - half_cda * rho * u) / mass
    dy = (vx, vy, vz, gx + coef * ux, gy + coef * uy, gz + coef * uz)
    return dy, Aux(alt, rho, drho, u, half_cda, (ux, uy, uz), shear, mach, sound, temp)


def rhs(t, y, layer, powered, ph, model, wpiece=None):
    """Time derivative of the state, evaluating the atmosphere in ``layer`` (and the wind in
    ``wpiece``) and thrust iff ``powered``.

    Args:
      t: time since launch [s] (sets the mass while powered).
      y: (x, y, z, vx, vy, vz) in ECI [m, m/s].
      layer: atmosphere piece (int); ``wpiece``: wind piece (int, with a wind profile).
      powered: bool, thrust on.
      ph: ``Physics``; model: ``params.ModelConfig`` (static).
    Returns:
      (dy/dt as a 6-tuple, ``Aux``).
    """
    return rhs_mode(t, y, mode(layer, powered, ph, model, wpiece), ph, model)


def rotating_energy(y, aux, model):
    """Energy per unit mass in the Earth-fixed rotating frame [J/kg]: |v_rel|^2 / 2 - V(r) -
    (omega rho_axis)^2 / 2 with V the gravitational potential (point mass, or with J2): the
    Jacobi integral, constant in vacuum and falling under drag in still air."""
    x, yy = y[0], y[1]
    u = aux.u_mps
    w = OMEGA_EARTH_RAD_S
    if model.earth == "wgs84":
        pot = geodesy.potential_j2((y[0], y[1], y[2]))
    else:
        pot = MU_EARTH_M3_S2 / (aux.alt_m + R_EARTH_M)
    return 0.5 * u * u - pot - 0.5 * w * w * (x * x + yy * yy)


# ---------------------------------------------------------------------------------------------
# The flight's model as the integrator sees it: modes, right-hand side, events
# ---------------------------------------------------------------------------------------------


class FlightModel:
    """One flight's ``Physics`` bound to the static model choices: what the integrator asks of
    the model (its events, the right-hand side's mode for the pieces it carries, the
    right-hand side, the thrust phase, the height, the energy check). Built inside the traced
    function (not a pytree); the integrator passes it instead of (physics, model) pairs.

    Events, in this order (``events``; the integrator carries a piece for each HEIGHT event with
    ``piece_of`` and the lower level of each MACH event, in ``Carry.pieces``):

    * ``atmosphere`` (HEIGHT): the pieces of the atmosphere model (the Glenn fit's layers, the
      1976 standard's layers and 1 km rows, a table's rows); the density may jump there;
    * ``ground`` (HEIGHT, h = 0): the end of the flight, ``impact_powered`` before burnout,
      ``landed`` after;
    * ``wind`` (HEIGHT, with a profile): its nodes, where the shear (the air-relative
      acceleration) jumps;
    * ``drag`` (MACH, with a cd(Mach) table): its nodes, kinks of the drag;
    * ``burnout`` (TIME): thrust and mass flow off.
    """

    def __init__(self, ph, model):
        self.ph, self.model = ph, model
        self.wind, self.mach_table = has_wind(ph), has_mach_table(ph)
        t_b = ph.veh.burnout_time_s
        evs = [
            Event("atmosphere", HEIGHT, JUMP_ACCELERATION,
                  levels=lambda piece: atm_piece_bounds(piece, ph, model),
                  piece_of=lambda h: atm_piece_of(h, ph, model)),
            Event("ground", HEIGHT, SMOOTH, levels=fixed_levels(0.0),
                  end=lambda t, _y: jnp.where(self.powered(t), IMPACT_POWERED, LANDED)),
        ]
        if self.wind:
            evs.append(Event("wind", HEIGHT, JUMP_AIR_RATE,
                             levels=lambda piece: wind_piece_bounds(piece, ph),
                             piece_of=lambda h: wind_piece_of(h, ph)))
        if self.mach_table:
            evs.append(Event("drag", MACH, KINK, levels=lambda m: mach_bounds_at(m, ph)))
        evs.append(Event("burnout", TIME, JUMP_ACCELERATION,
                         levels=lambda t: (jnp.where(t < t_b, -jnp.inf, t_b),
                                           jnp.where(t < t_b, t_b, jnp.inf))))
        self.events = tuple(evs)
        self.index = {e.name: i for i, e in enumerate(evs)}

    ground_height_m = 0.0  # the ground's height (the seed's: 0)

    def powered(self, t):
        """Thrust on at time ``t`` (before burnout)."""
        return t < self.ph.veh.burnout_time_s

    def before_last_burnout(self, t):
        """Before the last burnout at ``t`` (an impact then is ``impact_powered``)."""
        return self.powered(t)

    def burnout_time(self):
        """The (last) burnout time [s]."""
        return self.ph.veh.burnout_time_s

    def grid(self, t):
        """(origin or None for 0, length) of the powered grid at ``t``."""
        return None, self.ph.veh.burnout_time_s

    def piece(self, pieces, name):
        """The carried piece of the event ``name`` (None where there is none)."""
        i = self.index.get(name)
        return None if i is None else pieces[i]

    def mode(self, pieces, powered, t=None):
        """``Mode`` of the right-hand side for the carried pieces and the thrust switch (a
        staged vehicle's follows from the time ``t``)."""
        return mode(pieces[0], powered, self.ph, self.model, self.piece(pieces, "wind"))

    def rhs(self, t, y, m):
        return rhs_mode(t, y, m, self.ph, self.model)

    def temperature_rate(self, alt_m, m):
        return atm_temperature_rate(alt_m, m.atm, self.model)

    def energy(self, y, aux):
        return rotating_energy(y, aux, self.model)

    def start_values(self, t, m, aux):
        """The model's own watched quantities at a step start (``events.THRUST``): none."""
        return {}

    # The model's own state, carried by the integrator (``Carry.mstate``; a staged vehicle's
    # canopies: their trigger times), and the times whose states it keeps (``Carry.captured``).
    def initial_state(self):
        """The state at the flight's start (None: the model has none)."""
        return None

    def bind(self, state):
        """The model in the state ``state`` (its right-hand side and events depend on it)."""
        return self

    def advance_state(self, state, t, pieces, hdot):
        """The state at a step's start ``t``, from the carried pieces and the height rate."""
        return state

    def time_piece(self, t):
        """The index of the model's piece in time at ``t`` that the integrator carries
        (``Carry.tpiece``; a staged vehicle's), or None."""
        return None

    def capture_times(self):
        """Times at which the integrator keeps the flight's state (a tuple of scalars)."""
        return ()

    def start_derivatives(self, t, m, aux, hdot):
        """Their (value, rate, second rate) at a step start, gradient-stopped: none."""
        return {}

    def on_rail(self, pieces):
        """Whether the flight is on its launch rail (a bool), or None where this model never
        is (no rail, or a phase after it)."""
        return None

    def rail_stop(self, t_new, y_new, pieces):
        """The status a step's end on a rail gives (FLYING: none), or None without a rail."""
        return None

    def phases(self):
        """The flight's phases for the integrator's early-exit loop: a tuple of (model, in_phase)
        pairs flown one after the other, ``in_phase(pieces)`` the condition that keeps a flight
        in its phase (None for the last). A phase's model may leave out what cannot happen after
        it (a rail's constraint once off the rail), so the later steps do not pay for it; every
        phase's model computes the same values wherever both apply. One phase here."""
        return ((self, None),)


# ---------------------------------------------------------------------------------------------
# A staged vehicle ([[stage]], or [vehicle] flown as one stage)
# ---------------------------------------------------------------------------------------------


class StackPhysics(NamedTuple):
    """Everything the right-hand side needs of a staged vehicle's flight."""

    veh: stages.StackPieces
    air: Air
    aero: tuple  # the stages' cd(Mach) ramps (``stages.aero_rows``), or None
    ground_height_m: float
    guidance: tuple  # (time_s, elevation_rad, azimuth_rad) (G,) with the launch offsets, or None
    rail: tuple = None  # (u_ecef (3,), sidereal angle at t = 0 [rad], exit height [m], lift-off
    #                     time [s], start height [m]) of a rail launch, or None
    canopies: object = None  # the body's parachutes (``canopies.Canopies``), or None


def stack_physics_from_params(p, model):
    """``StackPhysics`` of a flight from its ``FlightParams`` (``model.vehicle`` != "seed")."""
    st = stack.stack_from_params(p, model)
    guidance = None
    tg = jnp.asarray(p.guidance_time_s)
    if tg.shape[-1] > 0:  # the launch angles' offsets turn the whole programme
        el = jnp.asarray(p.guidance_elevation_deg) + (p.elevation_deg
                                                      - p.guidance_elevation_ref_deg)
        az = jnp.asarray(p.guidance_azimuth_deg) + (p.azimuth_deg - p.guidance_azimuth_ref_deg)
        guidance = (tg, el * DEG, az * DEG)
    sp = stages.stack_pieces(st, model, p.cd_scale)
    atm = physics_from_params(p).air
    ground = jnp.asarray(p.ground_height_m if model.vehicle == "vehicle"
                         else p.payload_impact_height_m)
    ph = StackPhysics(sp, atm, stages.aero_rows(st, model), ground, guidance)
    if model.parachutes:  # the payload's arm at the later of the last separation and burnout
        arm = sp.last_burnout_s
        if sp.separation_s.shape[-1] > 0:
            arm = jnp.maximum(arm, sp.separation_s[-1])
        ph = ph._replace(canopies=canopies.canopies_of(p, model, "payload", arm,
                                                         sp.last_burnout_s))
    return ph._replace(rail=_rail(p, model, ph)) if model.rail else ph


def coast_physics(ph, t_cut, drag):
    """``StackPhysics`` of the stack as it is at ``t_cut`` with its thrust cut there, for the
    rest of an instantaneous impact point's flight: one piece from ``t_cut`` on, the mass there
    held, no thrust, no later event of the schedule; with ``drag`` the drag of the piece at
    ``t_cut`` (its lowest stage's cd or cd(Mach) table, the scales), else none (the vacuum
    IIP). No canopies (a cut ends every later trigger)."""
    c = stages.constants_at(t_cut, ph.veh)
    tau = t_cut - c["t0"]
    mass = c["b0"] + tau * (c["b1"] + tau * c["b2"])
    sp = stages.one_piece(mass.dtype, t_cut, mass, c["half"] if drag else 0.0 * mass,
                          c["stage"])
    return StackPhysics(sp, ph.air, ph.aero if drag else None, ph.ground_height_m, None)


def spent_physics(p, model, ph, b):
    """``StackPhysics`` and ``ModelConfig`` of the spent stage flown as body ``b`` (1: the first
    separating stage), from the flight's leaves and the stack's physics ``ph``: its dry mass, its
    spent_cd x spent_reference_area_m2 (no cd_scale, no cd(Mach) table), no thrust, its canopies
    (armed at its separation), its impact height."""
    name = params.body_names(model)[b]
    i = model.stage_names.index(name)
    dtype = jnp.result_type(p.stage_dry_mass_kg, float)
    empty, none2 = jnp.zeros((0,), dtype), jnp.zeros((0, 0), dtype)
    tables = ("aero_mach", "aero_cd", "thrust_time_s", "thrust_n")  # (S, M) / (S, K)
    no_stage = {f: none2 if f in tables else empty for f in stack.Stack._fields[:17]}
    st = stack.Stack(**no_stage,
                     payload_mass_kg=jnp.asarray(p.stage_dry_mass_kg, dtype)[i],
                     payload_cd=jnp.asarray(p.stage_spent_cd, dtype)[i],
                     payload_reference_area_m2=jnp.asarray(p.stage_spent_reference_area_m2,
                                                           dtype)[i])
    body_model = model._replace(vehicle="stages", stage_thrust=(), last_stage_separates=False,
                                rail=False, pressure_thrust=False, stage_names=())
    sp = stages.stack_pieces(st, body_model, 1.0)
    t_sep = ph.veh.separation_s[b - 1]
    return StackPhysics(sp, ph.air, None, jnp.asarray(p.stage_impact_height_m, dtype)[i], None,
                        canopies=canopies.canopies_of(p, model, name, t_sep,
                                                      ph.veh.burnout_s[i])), body_model


def _rail(p, model, ph):
    """(u_ecef, theta0, exit height, lift-off time, start height) of the rail: its direction (the
    azimuth and elevation in the site's east-north-up frame), the height of its end, and the
    first time a . u > 0 at rest, a = F u / m + g - omega x (omega x r) at the launch point
    (F with the pressure term of the launch point's air; drag at rest left out), each thrust
    piece's quadratic F + m c solved in closed form."""
    sp = ph.veh
    lat, lon = p.latitude_deg * DEG, p.longitude_deg * DEG
    if model.earth == "wgs84":
        r0 = geodesy.geodetic_to_ecef(lat, lon, p.altitude_m)
        enu = geodesy.enu_to_ecef_matrix(lat, lon)
    else:
        r0 = frames.lla_to_ecef(lat, lon, p.altitude_m)
        enu = frames.enu_to_ecef_matrix(lat, lon)
    el, az = p.elevation_deg * DEG, p.azimuth_deg * DEG
    u = enu @ jnp.stack([jnp.cos(el) * jnp.sin(az), jnp.cos(el) * jnp.cos(az), jnp.sin(el)])
    r1 = r0 + p.rail_length_m * u
    h_exit = (geodesy.geodetic_height_m(tuple(r1)) if model.earth == "wgs84"
              else jnp.linalg.norm(r1) - R_EARTH_M)
    g0, _ = gravity_and_height(r0[0], r0[1], r0[2], model)
    w2 = OMEGA_EARTH_RAD_S * OMEGA_EARTH_RAD_S
    c = (g0[0] + w2 * r0[0]) * u[0] + (g0[1] + w2 * r0[1]) * u[1] + g0[2] * u[2]
    t_lo = jnp.inf
    p0 = 0.0
    if model.pressure_thrust:
        rho0, _, temp0 = atm_eval(p.altitude_m, atm_constants(atm_piece_of(p.altitude_m, ph, model),
                                                              ph, model), ph, model)
        gas = (air.GLENN_GAS_CONSTANT_J_PER_KG_K if model.atmosphere == "glenn"
               else air.STANDARD_GAS_CONSTANT_J_PER_KG_K)
        p0 = rho0 * gas * temp0
    ends = list(sp.breaks) + [jnp.inf]
    for j in range(len(sp.group) - 1, -1, -1):  # the first piece with a root wins
        k = stages.piece_constants(sp, j)
        t0 = k["t0"]
        c0 = k["a0"] + k["pa"] - k["ae"] * p0 + c * k["b0"]
        c1 = k["a1"] + c * k["b1"]
        c2 = c * k["b2"]
        width = ends[j] - t0
        tau = _first_rise(c0, c1, c2, width)
        t_lo = jnp.where(jnp.isfinite(tau), t0 + tau, t_lo)
    return u, p.gmst0_deg * DEG, h_exit, t_lo, height_of(tuple(r0), model)


def _first_rise(c0, c1, c2, width):
    """The first tau in [0, width) with c0 + c1 tau + c2 tau^2 > 0 rising through 0 (0 where it
    is already positive), else inf."""
    disc = c1 * c1 - 4.0 * c2 * c0
    sq = jnp.sqrt(jnp.maximum(disc, 0.0))
    lin = jnp.abs(c2) * width < 1e-12 * (jnp.abs(c1) + 1e-300)
    den = jnp.where(c1 >= 0, -c1 - sq, -c1 + sq)
    # the roots q / c2 and c0 / q (q = -(c1 + sgn(c1) sq) / 2), the smaller non-negative one
    q = 0.5 * den
    r1 = jnp.where(c2 != 0, q / jnp.where(c2 != 0, c2, 1.0), jnp.inf)
    r2 = jnp.where(q != 0, c0 / jnp.where(q != 0, q, 1.0), jnp.inf)
    r_lin = jnp.where(c1 > 0, -c0 / jnp.where(c1 != 0, c1, 1.0), jnp.inf)
    cand = []
    for r in (r1, r2):
        ok = (disc >= 0) & (r >= 0) & (r < width) & (c1 + 2.0 * c2 * r > 0)
        cand.append(jnp.where(ok, r, jnp.inf))
    root = jnp.where(lin, jnp.where((r_lin >= 0) & (r_lin < width), r_lin, jnp.inf),
                     jnp.minimum(cand[0], cand[1]))
    return jnp.where(c0 > 0, 0.0, root)


def flight_physics(p, model):
    """The physics of a flight: ``Physics`` for the seed's vehicle, else ``StackPhysics``."""
    if model.vehicle == "seed":
        return physics_from_params(p)
    return stack_physics_from_params(p, model)


def flight_model(ph, model, captures=True):
    """The ``FlightModel`` of a flight's physics; ``captures`` False: a staged vehicle's keeps no
    state at its separations (``capture_times``: none; for a flight whose spent stages are not
    flown)."""
    if isinstance(ph, StackPhysics):
        return StackFlightModel(ph, model, captures=captures)
    return FlightModel(ph, model)


class StackMode(NamedTuple):
    """What the right-hand side needs of a staged vehicle's piece in time (``stages``), selected
    once per step. ``mass0_kg - mass_rate_kgps * t`` is the mass's tangent at the step's start
    (for the time-scale cap: taken at the piece's start instead, the tangent of a long curve
    piece whose mass flow tapers to 0 reached 0 kg before the piece's end, and the steps
    shrank to nothing there); the right-hand side uses the piece's quadratic."""

    atm: tuple
    wind: tuple
    t0: float  # the piece's time origin [s]
    thrust0_n: float
    thrust1_nps: float
    mass_c0: float
    mass_c1: float
    mass_c2: float
    exit_area_m2: float
    pressure_thrust_n: float
    half_cd_area_m2: float
    aero: tuple  # the lowest stage's cd(Mach) ramps (nodes, cd, slope, width), or None
    mass0_kg: float
    mass_rate_kgps: float
    thrust_n: float  # the thrust at the step's start, before the pressure term (for the
    #                  time-scale cap's turn rate) [N]
    guidance: tuple = None  # (on, t0, el0, el rate, az0, az rate) of the guidance piece, or None
    rail: tuple = None  # (on the rail, at rest, u_ecef, theta0) of a rail launch, or None
    canopy: tuple = None  # (0.5 cd_area of the counting canopy, 0 with none at full; the time
    #                       it reached full drag) of a body with parachutes, or None


# A vehicle on its rail whose height falls faster than this [m/s] after the lift-off has come to
# rest on the rail (``StackFlightModel.rail_stop``): far above the rounding of h' at rest (1e-8
# m/s), far below any slide back (g sin(elevation) per second).
RAIL_BACK_MPS = 1e-6
RAIL_BACK_TOL_M = 1e-3  # ... and moved back below its start by this much, under thrust [m]


def height_of(r, model):
    """The height of the position ``r`` (3-tuple) [m] above the sphere or the ellipsoid."""
    if model.earth == "wgs84":
        return geodesy.geodetic_height_m(tuple(r))
    return jnp.sqrt(r[0] * r[0] + r[1] * r[1] + r[2] * r[2]) - R_EARTH_M


def _in_orbit(y, model):
    """Whether the osculating two-body orbit of the ECI state ``y`` has its perigee more than
    ``ORBIT_PERIGEE_M`` above the Earth's (equatorial) radius (bound orbits only)."""
    mu = WGS84_GM_M3_S2 if model.earth == "wgs84" else MU_EARTH_M3_S2
    radius = WGS84_A_M if model.earth == "wgs84" else R_EARTH_M
    x, yy, z, vx, vy, vz = (jax.lax.stop_gradient(v) for v in y)
    r = jnp.sqrt(x * x + yy * yy + z * z)
    energy = 0.5 * (vx * vx + vy * vy + vz * vz) - mu / r
    bound = energy < 0
    a = -mu / (2.0 * jnp.where(bound, energy, -1.0))
    hx, hy, hz = yy * vz - z * vy, z * vx - x * vz, x * vy - yy * vx
    e = jnp.sqrt(jnp.maximum(0.0, 1.0 - (hx * hx + hy * hy + hz * hz) / (mu * a)))
    return bound & (a * (1.0 - e) - radius > ORBIT_PERIGEE_M)


def _row(table, i):
    """Row ``i`` (traced) of a (R, M) table: an unrolled select over the rows."""
    out = table[0]
    for r in range(1, table.shape[0]):
        out = jnp.where(i == r, table[r], out)
    return out


def _mach_levels(m, nodes):
    """(lower, upper) Mach levels around ``m`` among any nodes (unsorted; +inf padding)."""
    lo = jnp.max(jnp.where(nodes <= m, nodes, -jnp.inf))
    hi = jnp.min(jnp.where(nodes > m, nodes, jnp.inf))
    return lo, hi


class StackFlightModel(FlightModel):
    """``FlightModel`` of a staged vehicle: thrust, mass and drag from its pieces in time
    (``stages.stack_pieces``), and their events: the schedule (``stages``: ignitions, burnouts,
    separations, where the acceleration jumps) and the thrust curves' points (``thrust_curve``:
    kinks), TIME events; ``burnout`` the last stage's burnout (a time, for the burnout state);
    the ground at ``ground_height_m``; the atmosphere's and the wind's pieces; every node of the
    stages' cd(Mach) tables."""

    def __init__(self, ph, model, cut_s=None, captures=True):
        """``cut_s``: None, or a time at which the flight ends (status NO_IMPACT; the thrust
        cut of an instantaneous impact point, the rest flown by ``coast_physics``).
        ``captures``: keep the state at each separation (``capture_times``)."""
        self.ph, self.model = ph, model
        self.captures = captures
        self.wind, self.mach_table = has_wind(ph), ph.aero is not None
        sp = ph.veh
        self.sp = sp
        g, last = ph.ground_height_m, sp.last_burnout_s
        self.ground_height_m = g
        evs = [
            Event("atmosphere", HEIGHT, JUMP_ACCELERATION,
                  levels=lambda piece: atm_piece_bounds(piece, ph, model),
                  piece_of=lambda h: atm_piece_of(h, ph, model)),
            Event("ground", HEIGHT, SMOOTH, levels=lambda _p: (g, float("inf")),
                  end=lambda t, _y: jnp.where(t < last, IMPACT_POWERED, LANDED)),
        ]
        if self.wind:
            evs.append(Event("wind", HEIGHT, JUMP_AIR_RATE,
                             levels=lambda piece: wind_piece_bounds(piece, ph),
                             piece_of=lambda h: wind_piece_of(h, ph)))
        if self.mach_table:
            nodes = jnp.ravel(ph.aero[0])
            evs.append(Event("drag", MACH, KINK, levels=lambda m: _mach_levels(m, nodes)))
        if ph.rail is not None:  # lift-off (a time, precomputed) and the rail's end (a height)
            t_lo, h_exit = ph.rail[3], ph.rail[2]
            evs.append(Event("rail", HEIGHT, JUMP_ACCELERATION,
                             levels=lambda piece: (-jnp.inf, jnp.where(piece > 0, jnp.inf,
                                                                       h_exit)),
                             piece_of=lambda h: (h >= h_exit).astype(jnp.int32)))
            evs.append(Event("liftoff", TIME, KINK,
                             levels=lambda t: (jnp.where(t < t_lo, -jnp.inf, t_lo),
                                               jnp.where(t < t_lo, t_lo, jnp.inf))))
        self._piece = None  # (piece, its time) of ``at_piece``
        stage_event, *curve_event = self._piece_events()
        evs.append(stage_event)
        if model.pressure_thrust:  # the clamp max(F + (p_ref - p) A_e, 0): a kink where it acts
            evs.append(Event("thrust_zero", THRUST, KINK,
                             levels=lambda f: (jnp.where(f >= 0, 0.0, -jnp.inf),
                                               jnp.where(f >= 0, jnp.inf, 0.0))))
        evs += curve_event  # the thrust curves' points, where there are any
        if ph.guidance is not None:  # its ends switch the direction; its points are kinks
            tg = ph.guidance[0]
            evs.append(Event("guidance_ends", TIME, JUMP_ACCELERATION,
                             levels=lambda t: stages.next_after(t, jnp.stack([tg[0], tg[-1]]))))
            if tg.shape[-1] > 2:
                evs.append(Event("guidance", TIME, KINK,
                                 levels=lambda t: stages.next_after(t, tg[1:-1])))
        # the last burnout: the flight ends in orbit where its osculating perigee is high
        evs.append(Event("burnout", TIME, SMOOTH,
                         levels=lambda t: (jnp.where(t < last, -jnp.inf, last),
                                           jnp.where(t < last, last, jnp.inf)),
                         end=lambda _t, y: self._at_last_burnout(y)))
        if cut_s is not None:
            evs.append(Event("cut", TIME, SMOOTH,
                             levels=lambda t: (jnp.where(t < cut_s, -jnp.inf, cut_s),
                                               jnp.where(t < cut_s, cut_s, jnp.inf)),
                             end=lambda _t, _y: jnp.asarray(NO_IMPACT, jnp.int32)))
        self._own_events = tuple(evs)
        self.on_rail_phase = ph.rail is not None  # mode() may select the rail's constraint
        self.state = None
        self.events = self._own_events
        if ph.canopies is not None:
            self.state = canopies.initial_state(ph.canopies, jnp.result_type(g, float))
            self.events = self._own_events + canopies.events(ph.canopies, self.state)
        self.index = {e.name: i for i, e in enumerate(self.events)}

    def _piece_events(self):
        """The TIME events of the pieces in time: the schedule's times ("stages") and the thrust
        curves' points ("thrust_curve"), the next of each from the piece's constants."""
        evs = [Event("stages", TIME, JUMP_ACCELERATION,
                     levels=lambda t: (-jnp.inf, self._consts(t)["next_s"]))]
        if self.sp.curve.shape[-1] > 0:
            evs.append(Event("thrust_curve", TIME, KINK,
                             levels=lambda t: (-jnp.inf, self._consts(t)["next_c"])))
        return evs

    def _consts(self, t):
        """The constants of the piece at ``t`` (``stages.constants_at``): of the bound piece
        (``at_piece``) at its own time, or the piece after it; else found among the breaks."""
        if self._piece is None:
            return stages.constants_at(t, self.sp)
        j, t_j = self._piece
        if t is not t_j:
            j = stages.next_piece(j, t, self.sp)
        return stages.constants_at(None, self.sp, j)

    def time_piece(self, t):
        """The index of the piece in time at ``t`` (int32), which the integrator carries from
        step to step (``at_piece``, ``next_piece``) instead of finding it among every break each
        step (a comparison with each of the dart's 62 breaks, and their copy, took a sixth of its
        step)."""
        return stages.piece_at(t, self.sp)

    def at_piece(self, j, t):
        """This model with the piece ``j`` known to hold at the time ``t`` (a step's start)."""
        fm = copy.copy(self)
        fm._piece = (j, t)
        own = list(self._own_events)
        for e in fm._piece_events():
            own[self.index[e.name]] = e
        fm._own_events = tuple(own)
        fm.events = fm._own_events + self.events[len(self._own_events):]
        return fm

    def next_piece(self, t):
        """The piece at ``t`` after the bound one (``at_piece``; ``t`` at most one break time
        later)."""
        return stages.next_piece(self._piece[0], t, self.sp)

    def initial_state(self):
        return self.state

    def bind(self, state):
        if state is None:
            return self
        fm = copy.copy(self)
        fm.state = state
        fm.events = self._own_events + canopies.events(self.ph.canopies, state)
        return fm

    def advance_state(self, state, t, pieces, hdot):
        """The canopies' trigger times at a step's start (``canopies.advance``) from the height
        rate there ``hdot`` (nudged by the last step's aim at h' = 0, as the CLIMB events are)
        and each altitude trigger's side of its level (its carried piece)."""
        if state is None:
            return state
        cn = self.ph.canopies
        below = [self.piece(pieces, f"canopy_altitude_{k}") == 0 if kind == "altitude"
                 else True for k, kind in enumerate(cn.kinds)]
        return canopies.advance(cn, state, t, jax.lax.stop_gradient(hdot) <= 0, below)

    def on_rail(self, pieces):
        if not self.on_rail_phase:
            return None
        return self.piece(pieces, "rail") == 0

    def at_rest(self, t):
        """Whether a rail launch is still at rest before its lift-off at ``t``."""
        return t < self.ph.rail[3]

    def rail_stop(self, t_new, y_new, pieces):
        """The end of a flight that moves back down its rail after the lift-off (its speed
        along the rail never falls below 0: it comes to rest there): ``no_liftoff`` after the
        last burnout (it stays at rest; ``integrator.finish`` moves its end back to the stop);
        ``inaccurate`` before it where it has moved back below its start by RAIL_BACK_TOL_M (a
        rest again under thrust is not flown; a tail wind's drag just after the lift-off, left
        out of the lift-off's time, moves it back by micrometres only); else FLYING. None
        where this model never is on a rail."""
        if not self.on_rail_phase:
            return None
        r, v = y_new[:3], y_new[3:]
        hdot = height_rate(r, v, self.model)
        back = ((self.piece(pieces, "rail") == 0) & (t_new > self.ph.rail[3])
                & (hdot < -RAIL_BACK_MPS))
        below = height_of(r, self.model) < self.ph.rail[4] - RAIL_BACK_TOL_M
        return jnp.where(back & (t_new >= self.sp.last_burnout_s), NO_LIFTOFF,
                         jnp.where(back & below, INACCURATE, FLYING))

    def phases(self):
        """A rail launch flies in two phases: on the rail (the constrained right-hand side
        selected by the rail's piece), then the free flight, whose model leaves the rail's
        branch out of its right-hand side (its trigonometry made a rail launch's every later
        step cost two and a half times a free one's). Without a rail, one phase."""
        if self.ph.rail is None:
            return ((self, None),)
        free = copy.copy(self)
        free.on_rail_phase = False
        i = self.index["rail"]
        return ((self, lambda pieces: pieces[i] == 0), (free, None))

    def capture_times(self):
        """The separations of the stages that fly on as bodies: the integrator keeps the state
        at each (none without ``captures``)."""
        if not self.captures:
            return ()
        return tuple(self.sp.separation_s[b] for b in range(self.sp.separation_s.shape[-1]))

    def _at_last_burnout(self, y):
        """The flight's end at the last burnout: still at rest on its rail (``no_liftoff``),
        in orbit (``orbit``), else none (FLYING)."""
        status = jnp.where(_in_orbit(y, self.model), ORBIT, FLYING)
        if self.ph.rail is not None:
            status = jnp.where(self.ph.rail[3] > self.sp.last_burnout_s, NO_LIFTOFF, status)
        return status

    def powered(self, t):
        return self._consts(t)["bt"] > 0

    def _gas(self):
        return (air.GLENN_GAS_CONSTANT_J_PER_KG_K if self.model.atmosphere == "glenn"
                else air.STANDARD_GAS_CONSTANT_J_PER_KG_K)

    def start_values(self, t, m, aux):
        if not self.model.pressure_thrust:
            return {}
        f = (m.thrust0_n + m.thrust1_nps * (t - m.t0) + m.pressure_thrust_n
             - m.exit_area_m2 * aux.rho_kgpm3 * self._gas() * aux.temperature_k)
        return {THRUST: f}

    def start_derivatives(self, t, m, aux, hdot):
        """The thrust before its clamp, F + p_ref A_e - A_e rho R T, and its rate F' - A_e R
        (rho' T + rho T') h' (the second rate taken as 0: a linear prediction)."""
        if not self.model.pressure_thrust:
            return {}
        f = jax.lax.stop_gradient(self.start_values(t, m, aux)[THRUST])
        dtemp = self.temperature_rate(aux.alt_m, m)
        fdot = m.thrust1_nps - m.exit_area_m2 * self._gas() * (
            aux.drho_dh * aux.temperature_k + aux.rho_kgpm3 * dtemp) * hdot
        return {THRUST: (f, jax.lax.stop_gradient(fdot), 0.0 * f)}

    def before_last_burnout(self, t):
        return t < self.sp.last_burnout_s

    def burnout_time(self):
        return self.sp.last_burnout_s

    def grid(self, t):
        c = self._consts(t)
        return c["bs"], c["bt"]

    def mode(self, pieces, powered, t=None):
        ph = self.ph
        c = self._consts(t)
        tau = t - c["t0"]
        thrust = c["a0"] + c["a1"] * tau  # at t, before the pressure term
        aero = None
        if self.mach_table:
            stage = c["stage"].astype(jnp.int32)
            aero = tuple(_row(r, stage) for r in ph.aero)
        return StackMode(
            atm=atm_constants(pieces[0], ph, self.model),
            wind=wind_constants(self.piece(pieces, "wind"), ph) if self.wind else None,
            t0=c["t0"], thrust0_n=c["a0"], thrust1_nps=c["a1"], mass_c0=c["b0"],
            mass_c1=c["b1"], mass_c2=c["b2"], exit_area_m2=c["ae"], pressure_thrust_n=c["pa"],
            half_cd_area_m2=c["half"], aero=aero,
            # the mass's tangent at t (mass0 - rate t = m(t)), written so that a piece without a
            # quadratic term (constant thrust) gives exactly b0 - b1 t0 and -b1
            mass0_kg=c["b0"] - c["b1"] * c["t0"] + c["b2"] * tau * (tau - 2.0 * t),
            mass_rate_kgps=-(c["b1"] + 2.0 * c["b2"] * tau),
            # on a rail the direction is held: no turn of the air-relative velocity to resolve
            thrust_n=(thrust if not self.on_rail_phase else
                      jnp.where(self.piece(pieces, "rail") == 0, 0.0, thrust)),
            guidance=None if ph.guidance is None else _guidance_piece(t, ph.guidance),
            rail=None if not self.on_rail_phase else (self.piece(pieces, "rail") == 0,
                                                      t < ph.rail[3], ph.rail[0], ph.rail[1]),
            canopy=(None if ph.canopies is None
                    else canopies.counting(ph.canopies, self.state, t)))

    def rhs(self, t, y, m):
        return rhs_stack(t, y, m, self.ph, self.model)


def rhs_stack(t, y, m, ph, model):
    """``rhs_mode`` of a staged vehicle in the mode ``m`` (a ``StackMode``): thrust along the
    air-relative velocity, max(F + (p_ref - p) A_e, 0) with p = rho R T of the atmosphere."""
    vx, vy, vz = y[3:]
    (gx, gy, gz), alt, (ux, uy, uz), shear, u, rho, drho, temp = _local_state(y, m, ph, model)
    mach = sound = None
    if m.aero is not None:
        sound = speed_of_sound_mps(temp, model)
        mach = u / sound
        half_cda = m.half_cd_area_m2 * cd_ramps(mach, *m.aero)
    else:
        half_cda = m.half_cd_area_m2
    if m.canopy is not None:  # the counting canopy's drag replaces the body's own
        half_cda = jnp.where(m.canopy[0] > 0, m.canopy[0], half_cda)
    tau = t - m.t0
    thrust = m.thrust0_n + m.thrust1_nps * tau
    if model.pressure_thrust:
        gas = (air.GLENN_GAS_CONSTANT_J_PER_KG_K if model.atmosphere == "glenn"
               else air.STANDARD_GAS_CONSTANT_J_PER_KG_K)
        thrust = jnp.maximum(thrust + m.pressure_thrust_n - m.exit_area_m2 * rho * gas * temp,
                             0.0)
    mass = m.mass_c0 + tau * (m.mass_c1 + tau * m.mass_c2)
    if m.rail is not None:
        dy = _rail_rhs(t, y, m, thrust, mass, half_cda, rho, u, (ux, uy, uz), (gx, gy, gz),
                       model)
    else:
        u_div = u if m.guidance is None else jnp.where(u > 0, u, 1.0)
        dy = (vx, vy, vz) + _free_acceleration(t, y, m, thrust, mass, half_cda, rho, u_div,
                                               (ux, uy, uz), (gx, gy, gz), model)
    return dy, Aux(alt, rho, drho, u, half_cda, (ux, uy, uz), shear, mach, sound, temp)


def _rail_rhs(t, y, m, thrust, mass, half_cda, rho, u, u_air, grav, model):
    """dy/dt with a rail: on it, the Earth-fixed motion along the rail's direction u (thrust
    along u, a . u of the thrust, drag, gravity and the centrifugal term; at rest until
    lift-off; Coriolis taken by the rail); off it, the free flight's (``_free_acceleration``)."""
    on, rest, u_ecef, theta0 = m.rail
    x, yy, z, vx, vy, vz = y
    w = OMEGA_EARTH_RAD_S
    th = theta0 + w * t
    ct, st = jnp.cos(th), jnp.sin(th)
    ue = (ct * u_ecef[0] - st * u_ecef[1], st * u_ecef[0] + ct * u_ecef[1], u_ecef[2])
    u_safe = jnp.where(u > 0, u, 1.0)
    f_m, d_m = thrust / mass, half_cda * rho * u / mass
    # a = F u / m + drag / m + g - omega x (omega x r), its component along the rail
    cent = (w * w * x, w * w * yy, 0.0 * z)  # -omega x (omega x r)
    a = [f_m * ue[i] - d_m * u_air[i] + grav[i] + cent[i] for i in range(3)]
    a_u = jnp.where(rest, 0.0, a[0] * ue[0] + a[1] * ue[1] + a[2] * ue[2])
    vr = (vx + w * yy, vy - w * x, vz)  # Earth-relative velocity (ECI components)
    rail_acc = (a_u * ue[0] - 2.0 * w * vr[1] - w * w * x,
                a_u * ue[1] + 2.0 * w * vr[0] - w * w * yy, a_u * ue[2])
    free = _free_acceleration(t, y, m, thrust, mass, half_cda, rho, u_safe, u_air, grav, model)
    return (vx, vy, vz) + tuple(jnp.where(on, r, f) for r, f in zip(rail_acc, free))


def _free_acceleration(t, y, m, thrust, mass, half_cda, rho, u, u_air, grav, model):
    """The free flight's acceleration: thrust along the [guidance] direction while its table
    covers the time, else along the air-relative velocity; drag against it; gravity."""
    if m.guidance is None:
        coef = (thrust / u - half_cda * rho * u) / mass
        return tuple(g + coef * ui for g, ui in zip(grav, u_air))
    x, yy, z = y[0], y[1], y[2]
    on, tg0, el0, el1, az0, az1 = m.guidance
    dtg = t - tg0
    el, az = el0 + el1 * dtg, az0 + az1 * dtg
    e, n = local_east_north(x, yy, z, model)
    up = (e[1] * n[2] - e[2] * n[1], e[2] * n[0] - e[0] * n[2], e[0] * n[1] - e[1] * n[0])
    ce, se, ca, sa = jnp.cos(el), jnp.sin(el), jnp.cos(az), jnp.sin(az)
    f_m, d_m = thrust / mass, half_cda * rho * u / mass
    return tuple(g + f_m * jnp.where(on, ce * sa * e[i] + ce * ca * n[i] + se * up[i], ui / u)
                 - d_m * ui for i, (g, ui) in enumerate(zip(grav, u_air)))


def _guidance_piece(t, guidance):
    """(on, t0, el0, el rate, az0, az rate) of the guidance table's piece at ``t``: linear in
    time between its points; on for time_s[0] <= t < time_s[-1]."""
    tg, el, az = guidance
    g = jnp.sum(jnp.asarray(t >= tg, jnp.int32))
    n = tg.shape[-1]
    i0, i1 = jnp.clip(g - 1, 0, n - 2), jnp.clip(g, 1, n - 1)
    t0, t1 = air.take(tg, i0), air.take(tg, i1)
    e0, e1 = air.take(el, i0), air.take(el, i1)
    a0, a1 = air.take(az, i0), air.take(az, i1)
    w = t1 - t0
    return ((g >= 1) & (g < n), t0, e0, (e1 - e0) / w, a0, (a1 - a0) / w)
