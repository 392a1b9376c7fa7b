"""Equations of motion of the seed's point-mass rocket in ECI (seed sections 4-6).

    r'' = -mu r / |r|^3 + (F_thrust / m - 1/2 rho |v_rel| cd A / m) v_rel,   v_rel = v - omega x r

Thrust F = mass_flow * exhaust_velocity along the air-relative velocity (the atmosphere co-rotates)
while the fuel lasts, mass m = m0 - mass_flow t, then zero thrust and constant mass. The state is a
tuple of six scalars (x, y, z, vx, vy, vz) in ECI [m, m/s]: written for one trajectory, it vmaps to
six (batch,) arrays, the layout XLA vectorises best.
"""

from typing import NamedTuple

import jax.numpy as jnp

from .atmosphere import density_from_constants, layer_constants
from .constants import MU_EARTH_M3_S2, OMEGA_EARTH_RAD_S, R_EARTH_M


class Vehicle(NamedTuple):
    """Derived per-flight constants of the right-hand side (SI)."""

    thrust_n: float  # mass_flow * exhaust_velocity [N]
    initial_mass_kg: float
    mass_flow_kgps: float
    dry_mass_kg: float  # initial mass - fuel [kg]
    half_cd_area_m2: float  # 0.5 * cd * reference area [m^2]
    burnout_time_s: float  # fuel / mass_flow [s]


def vehicle_from_params(p):
    """``Vehicle`` constants from ``FlightParams``."""
    return Vehicle(
        thrust_n=p.mass_flow_kgps * p.exhaust_velocity_mps,
        initial_mass_kg=p.initial_mass_kg,
        mass_flow_kgps=p.mass_flow_kgps,
        dry_mass_kg=p.initial_mass_kg - p.fuel_mass_kg,
        half_cd_area_m2=0.5 * p.cd * p.reference_area_m2,
        burnout_time_s=p.fuel_mass_kg / p.mass_flow_kgps,
    )


def air_velocity(y):
    """Air-relative velocity v - omega x r (ECI components) of state ``y``."""
    x, yy, _, vx, vy, vz = y
    return vx + OMEGA_EARTH_RAD_S * yy, vy - OMEGA_EARTH_RAD_S * x, vz


class Mode(NamedTuple):
    """What the right-hand side needs of the discrete modes, selected once per step."""

    atm: tuple  # atmosphere.layer_constants of the current layer
    thrust_n: float  # thrust while powered, else 0 [N]
    mass0_kg: float  # mass = mass0_kg - mass_rate_kgps * t
    mass_rate_kgps: float


def mode(layer, powered, veh):
    """``Mode`` for an atmosphere layer and the thrust switch."""
    return Mode(
        atm=layer_constants(layer),
        thrust_n=jnp.where(powered, veh.thrust_n, 0.0),
        mass0_kg=jnp.where(powered, veh.initial_mass_kg, veh.dry_mass_kg),
        mass_rate_kgps=jnp.where(powered, veh.mass_flow_kgps, 0.0),
    )


def rhs_mode(t, y, m, veh):
    """Time derivative of the state in the modes ``m`` (a ``Mode``).

    Returns:
      (dy/dt as a 6-tuple, aux) with aux = (alt_m, rho_kgpm3, drho_dh, air speed [m/s]).
    """
    x, yy, z, vx, vy, vz = y
    r2 = x * x + yy * yy + z * z
    r = jnp.sqrt(r2)
    grav = -MU_EARTH_M3_S2 / (r2 * r)
    ux, uy, uz = air_velocity(y)
    u = jnp.sqrt(ux * ux + uy * uy + uz * uz)
    alt = r - R_EARTH_M
    rho, drho = density_from_constants(alt, m.atm)
    mass = m.mass0_kg - m.mass_rate_kgps * t
    coef = (m.thrust_n / u - veh.half_cd_area_m2 * rho * u) / mass
    dy = (vx, vy, vz, grav * x + coef * ux, grav * yy + coef * uy, grav * z + coef * uz)
    return dy, (alt, rho, drho, u)


def rhs(t, y, layer, powered, veh):
    """Time derivative of the state, evaluating the atmosphere in ``layer`` and thrust iff ``powered``.

    Args:
      t: time since launch [s] (sets the mass while powered).
      y: (x, y, z, vx, vy, vz) in ECI [m, m/s].
      layer: atmosphere layer index (int); see ``atmosphere.density_in_layer``.
      powered: bool, thrust on.
      veh: ``Vehicle``.
    Returns:
      (dy/dt as a 6-tuple, aux) with aux = (alt_m, rho_kgpm3, drho_dh, air speed [m/s]).
    """
    return rhs_mode(t, y, mode(layer, powered, veh), veh)


def rotating_energy(y, aux):
    """Energy per unit mass in the Earth-fixed rotating frame [J/kg]: |v_rel|^2 / 2 - mu / r -
    (omega rho_axis)^2 / 2 (the Jacobi integral; constant in vacuum, falling under drag in still
    air). ``aux`` is the right-hand side's (alt_m, rho, drho_dh, air speed)."""
    x, yy = y[0], y[1]
    alt, _, _, u = aux
    r = alt + R_EARTH_M
    w = OMEGA_EARTH_RAD_S
    return 0.5 * u * u - MU_EARTH_M3_S2 / r - 0.5 * w * w * (x * x + yy * yy)
