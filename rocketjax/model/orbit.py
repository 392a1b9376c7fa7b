"""Classical (Keplerian) orbital elements from an inertial state vector, two-body model.

Source: Curtis, *Orbital Mechanics for Engineering Students*, Algorithm 4.2 (``coe_from_sv``),
which the seed report uses for its time-vs-elements plots (seed A.8 and section 7). Rewritten for
JAX so that every element is finite, and its gradient finite, for every state with r > 0:

- angles come from ``arctan2`` forms (no ``acos`` quadrant fixes, full accuracy near 0 and pi);
- eccentricity and true anomaly come from ``e sin(nu) = h v_r / mu`` and
  ``e cos(nu) = h^2 / (mu r) - 1``, so ``e`` and ``nu`` are mutually consistent;
- equatorial orbits (``sin(inc) <= INC_TOL``): ``raan = 0`` and the node line is replaced by the
  ECI x-axis, so ``argp`` is the longitude of periapsis, measured in the orbit plane (in the
  direction of motion) from x;
- circular orbits (``e <= ECC_TOL``, Curtis's ``eps``): ``argp = 0`` and the true anomaly is the
  argument of latitude (the true longitude if also equatorial);
- rectilinear states (h = 0) fall back to the z-axis as orbit normal; values are finite but
  the angles other than the true anomaly carry no meaning;
- every guard is a "double where", so reverse- and forward-mode derivatives stay NaN-free on the
  degenerate branches as well.

Semi-major axis from the vis-viva energy, ``a = mu r / (2 mu - r v^2)``, which equals Curtis's
``h^2 / mu / (1 - e^2)`` and is negative for hyperbolic orbits (+inf for an exactly parabolic
state). ``period_s = 2 pi sqrt(a^3 / mu)`` for bound orbits (negative energy, e < 1) and ``+inf``
otherwise. All angles are in [0, 2 pi). Functions are written for one state; vmap for many.
"""

from typing import NamedTuple

import jax
import jax.numpy as jnp

from rocketjax.core.constants import MU_EARTH_M3_S2
from rocketjax.model.frames import guarded_atan2 as _guarded_atan2
from rocketjax.model.frames import safe_norm as _safe_norm

ECC_TOL = 1e-10  # eccentricity at or below which the orbit is circular (Curtis's eps)
INC_TOL = 1e-10  # |sin(inc)| at or below which the orbit is equatorial (prograde or retrograde)
_PLANE_TOL = 1e-15  # h / (r v) at or below which the state is rectilinear (no orbit plane)
_TWO_PI = 2.0 * jnp.pi


class KeplerElements(NamedTuple):
    """Classical elements of one state (scalars) or of a history (each (N,))."""

    h_m2ps: jax.Array  # specific angular momentum [m^2/s]
    e: jax.Array  # eccentricity [-]
    raan_rad: jax.Array  # right ascension of the ascending node [rad], [0, 2pi); 0 if equatorial
    inc_rad: jax.Array  # inclination [rad], [0, pi]
    argp_rad: jax.Array  # argument of periapsis [rad], [0, 2pi); 0 if circular
    true_anomaly_rad: jax.Array  # true anomaly [rad], [0, 2pi); argument of latitude if circular
    a_m: jax.Array  # semi-major axis [m]; negative if hyperbolic
    period_s: jax.Array  # orbital period [s]; +inf if unbound (e >= 1)


def _wrap_2pi(angle_rad):
    """Wrap to [0, 2 pi); ``mod`` of a tiny negative angle can round to exactly 2 pi."""
    w = jnp.mod(angle_rad, _TWO_PI)
    return jnp.where(w >= _TWO_PI, w - _TWO_PI, w)


def _unit_or(vec, norm, ok, fallback):
    """``vec / norm`` where ``ok``, else the constant unit vector ``fallback`` (double where)."""
    return jnp.where(ok, vec / jnp.where(ok, norm, 1.0), jnp.asarray(fallback, dtype=vec.dtype))


def kepler_elements(r_eci_m, v_eci_mps, mu=MU_EARTH_M3_S2) -> KeplerElements:
    """Classical orbital elements of one inertial state (Curtis Algorithm 4.2, made robust).

    Args:
      r_eci_m: (3,) position in ECI [m], nonzero.
      v_eci_mps: (3,) inertial velocity in ECI [m/s].
      mu: gravitational parameter [m^3/s^2].

    Returns:
      KeplerElements of scalars; conventions for circular, equatorial and unbound orbits in the
      module docstring.
    """
    r_vec = jnp.asarray(r_eci_m) + 0.0  # integer input -> float
    v_vec = jnp.asarray(v_eci_mps) + 0.0

    r = _safe_norm(r_vec)
    v2 = jnp.dot(v_vec, v_vec)
    rv = jnp.dot(r_vec, v_vec)  # r * v_r
    h_vec = jnp.cross(r_vec, v_vec)
    h = _safe_norm(h_vec)

    # Orbit normal; z-axis if the state is rectilinear.
    has_plane = h * h > (_PLANE_TOL * _PLANE_TOL) * (r * r) * v2
    h_hat = _unit_or(h_vec, h, has_plane, [0.0, 0.0, 1.0])
    inc = _guarded_atan2(_safe_norm(h_vec[:2]), h_vec[2], has_plane)

    # Node line z x H; ECI x-axis if equatorial.
    n_vec = jnp.stack([-h_vec[1], h_vec[0], 0.0 * h_vec[2]])
    n = _safe_norm(n_vec)
    inclined = has_plane & (n > INC_TOL * h)
    n_hat = _unit_or(n_vec, n, inclined, [1.0, 0.0, 0.0])
    raan = _wrap_2pi(jnp.arctan2(n_hat[1], n_hat[0]))

    # Argument of latitude: angle in the orbit plane from the node line to r.
    u = _guarded_atan2(jnp.dot(h_hat, jnp.cross(n_hat, r_vec)), jnp.dot(n_hat, r_vec), has_plane)

    # Eccentricity and true anomaly: (e sin nu, e cos nu).
    e_sin = h * rv / (mu * r)
    e_cos = h * h / (mu * r) - 1.0
    e = _safe_norm(jnp.stack([e_sin, e_cos]))
    eccentric = e > ECC_TOL
    nu_peri = _guarded_atan2(e_sin, e_cos, eccentric)
    nu = jnp.where(eccentric, _wrap_2pi(nu_peri), _wrap_2pi(u))
    argp = jnp.where(eccentric, _wrap_2pi(u - nu_peri), 0.0)

    # Semi-major axis (vis-viva) and period.
    denom = 2.0 * mu - r * v2  # = -2 r * (specific energy)
    not_parabolic = denom != 0.0
    a = jnp.where(not_parabolic, mu * r / jnp.where(not_parabolic, denom, 1.0), jnp.inf)
    bound = denom > 0.0
    a_bound = jnp.where(bound, a, 1.0)
    period = jnp.where(bound, _TWO_PI * jnp.sqrt(a_bound**3 / mu), jnp.inf)

    return KeplerElements(h, e, raan, inc, argp, nu, a, period)


def kepler_elements_history(r_eci_m, v_eci_mps, mu=MU_EARTH_M3_S2) -> KeplerElements:
    """Elements along a trajectory: ``kepler_elements`` vmapped over states.

    Args:
      r_eci_m: (N, 3) positions in ECI [m].
      v_eci_mps: (N, 3) inertial velocities in ECI [m/s].
      mu: gravitational parameter [m^3/s^2].

    Returns:
      KeplerElements whose fields are (N,).
    """
    return jax.vmap(kepler_elements, in_axes=(0, 0, None))(r_eci_m, v_eci_mps, mu)
