"""Vacuum instantaneous impact point (IIP) on the seed's spherical Earth, in closed form.

The classical IIP of a state (r, v) in ECI at time t after launch: where and when the vehicle
would hit the ground if its thrust (and its drag) stopped now, i.e. the two-body free fall under
point-mass gravity ``MU_EARTH_M3_S2`` down to the descending crossing of the sphere
``|r| = R_EARTH_M``, and that point on the rotating Earth (sidereal angle at the impact time).

Method (Bate, Mueller & White, "Fundamentals of Astrodynamics", 1971, sections 4.3-4.5; Curtis,
"Orbital Mechanics for Engineering Students", chapter 3, universal anomaly and Stumpff functions):

* the orbit from the state: ``alpha = 2 / r - v^2 / mu`` (1 / semi-major axis; 0 for a parabola,
  negative for a hyperbola), ``p = |r x v|^2 / mu``, eccentricity ``e`` from the eccentricity
  vector; the orbit meets the sphere iff ``D = 2 R - alpha R^2 - p >= 0`` (``mu D / R^2`` is the
  squared radial speed at ``|r| = R``), at the radial speed ``-sqrt(mu D) / R`` (descending). A
  falling state then impacts; a rising one only on a bound orbit (alpha > 0), after apoapsis;
* the half eccentric (hyperbolic) anomaly of a point from periapsis, from its radius and radial
  speed alone, written without cancellation on every branch: ``tan(E/2) = sqrt(alpha) r v_r /
  (sqrt(mu) (1 + e - alpha r))`` where ``alpha r < 1``, ``cot``-form ``tan(E/2) =
  sqrt(mu alpha) (r (1 + e) - p) / ((1 + e) r v_r)`` beyond (about apoapsis),
  ``tanh(H/2) = sqrt(-alpha) W`` with ``W = r v_r / (sqrt(mu) (1 + e - alpha r))`` on hyperbolas,
  and the power series of ``atan(x)/x``, ``atanh(x)/x`` when ``|alpha| W^2 < 0.01``, which makes
  the formulas continuous and smooth through the parabola (``alpha = 0``);
* the universal anomaly of the fall ``chi = (E_c - E_0) / sqrt(alpha)`` (E_c in (-pi, 0), plus
  ``2 pi / sqrt(alpha)`` for a rising state, whose fall passes apoapsis); the time of flight from
  the universal Kepler equation
  ``sqrt(mu) tof = sigma0 chi^2 C(z) + (1 - alpha r0) chi^3 S(z) + r0 chi``
  (``z = alpha chi^2``, ``sigma0 = r0 . v0 / sqrt(mu)``, Stumpff functions C, S), whose terms
  never cancel badly since it integrates ``r >= R`` along the arc; the impact state from the
  Lagrange f and g functions.

Every function is written for one state and is jittable, vmappable and differentiable (forward
and reverse mode) wherever the impact point is a smooth function of the state (not at a grazing
crossing, ``D = 0``). States that never come down or are already below the surface get a status
and NaN outputs (no exception). Angles in radians inside, degrees at the edges.
"""

from __future__ import annotations

from functools import partial
from typing import NamedTuple

import jax
import jax.numpy as jnp

from rocketjax.core.common import DEG
from rocketjax.core.constants import MU_EARTH_M3_S2, OMEGA_EARTH_RAD_S, R_EARTH_M
from rocketjax.model import frames

__all__ = [
    "IIP_IMPACT",
    "IIP_ORBIT",
    "IIP_ESCAPE",
    "IIP_BELOW_SURFACE",
    "IIP_INVALID",
    "IIP_STATUS_NAMES",
    "SURFACE_TOL_M",
    "IIPResult",
    "vacuum_iip",
    "vacuum_iip_batch",
    "stumpff_cs",
]

IIP_IMPACT = 0  # the free fall reaches the surface (descending crossing)
IIP_ORBIT = 1  # bound orbit whose periapsis is above the surface: never comes down
IIP_ESCAPE = 2  # unbound (parabolic or hyperbolic) and never reaching the surface
IIP_BELOW_SURFACE = 3  # |r| below the surface by more than SURFACE_TOL_M
IIP_INVALID = 4  # non-finite state, or r = 0
IIP_STATUS_NAMES = {IIP_IMPACT: "impact", IIP_ORBIT: "orbit", IIP_ESCAPE: "escape",
                    IIP_BELOW_SURFACE: "below_surface", IIP_INVALID: "invalid"}

# A state this far below the surface still counts as on it (rounding of a launch-pad state at
# altitude 0); a descending one then impacts where it is.
SURFACE_TOL_M = 1e-3

_SERIES_Q = 0.01  # |alpha W^2| below which the anomaly uses the power series
_SERIES_TERMS = 10  # q^10 / 21 < 1e-21 at q = 0.01
_STUMPFF_Z = 1.0  # |z| below which the Stumpff functions use their power series
_STUMPFF_TERMS = 12  # 1 / 27! < 1e-28


class IIPResult(NamedTuple):
    """The vacuum IIP of one state (scalars unless noted; NaN unless ``status`` is IIP_IMPACT)."""

    status: jax.Array  # int32, IIP_STATUS_NAMES
    tof_s: jax.Array  # time of the fall from the state to the impact [s]
    impact_time_s: jax.Array  # t + tof_s: impact time after launch [s]
    lat_deg: jax.Array  # geocentric latitude of the impact point on the rotating Earth [deg]
    lon_deg: jax.Array  # longitude of the impact point (-180, 180] [deg]
    r_eci_m: jax.Array  # (3,) impact position in ECI [m]
    v_eci_mps: jax.Array  # (3,) impact velocity in ECI (inertial) [m/s]


def stumpff_cs(z):
    """Stumpff functions ``C(z) = (1 - cos sqrt z) / z`` and ``S(z) = (sqrt z - sin sqrt z) /
    sqrt(z)^3`` (hyperbolic forms for z < 0), smooth through z = 0 (power series for |z| < 1).

    Args:
      z: scalar or array, any sign.
    Returns:
      (C, S) of the shape of z.
    """
    small = jnp.abs(z) < _STUMPFF_Z
    # power series: C = sum (-z)^k / (2k+2)!, S = sum (-z)^k / (2k+3)!
    zs = jnp.where(small, z, 0.0)
    c_ser, s_ser, term_c, term_s = 0.0, 0.0, 0.5, 1.0 / 6.0
    for k in range(_STUMPFF_TERMS):
        c_ser = c_ser + term_c
        s_ser = s_ser + term_s
        term_c = term_c * (-zs) / ((2 * k + 3) * (2 * k + 4))
        term_s = term_s * (-zs) / ((2 * k + 4) * (2 * k + 5))
    pos = z >= _STUMPFF_Z
    zp = jnp.where(pos, z, 1.0)
    sp = jnp.sqrt(zp)
    c_pos = 2.0 * jnp.sin(0.5 * sp) ** 2 / zp
    s_pos = (sp - jnp.sin(sp)) / (zp * sp)
    neg = z <= -_STUMPFF_Z
    zn = jnp.where(neg, -z, 1.0)
    sn = jnp.sqrt(zn)
    c_neg = 2.0 * jnp.sinh(0.5 * sn) ** 2 / zn
    s_neg = (jnp.sinh(sn) - sn) / (zn * sn)
    c = jnp.where(small, c_ser, jnp.where(pos, c_pos, c_neg))
    s = jnp.where(small, s_ser, jnp.where(pos, s_pos, s_neg))
    return c, s


def _half_anomaly_scaled(r, vr, alpha, e, p, mu):
    """(anomaly / 2) / sqrt(|alpha|) of the point of radius ``r`` and radial speed ``vr`` on the
    orbit (alpha, e, p), measured from periapsis in the direction of motion; the eccentric anomaly
    E for alpha > 0 (in (-pi, pi]), the hyperbolic H for alpha < 0, sqrt(p) tan(nu/2) / (1 + e)
    at alpha = 0. Half the universal anomaly from periapsis to the point."""
    smu = jnp.sqrt(mu)
    one_e = 1.0 + e
    den = one_e - alpha * r  # 1 + e cos E > 0 on the periapsis side
    den_ok = (den > 0.0) & (alpha * r < 1.0)  # the periapsis side (every point of a hyperbola)
    w = r * vr / (smu * jnp.where(den_ok, den, 1.0))
    q = alpha * w * w
    series = den_ok & (jnp.abs(q) < _SERIES_Q)
    qs = jnp.where(series, q, 0.0)
    acc, term = 0.0, 1.0
    for k in range(_SERIES_TERMS):
        acc = acc + term / (2 * k + 1)
        term = term * (-qs)
    k_series = w * acc
    # ellipse
    ell = alpha > 0.0
    a_e = jnp.where(ell, alpha, 1.0)
    sa = jnp.sqrt(a_e)
    tan_side = a_e * r < 1.0
    half_tan = jnp.arctan2(sa * r * vr / smu, jnp.where(tan_side, den, 1.0))
    cot_num = jnp.sqrt(mu * a_e) * (r * one_e - p) / one_e
    half_cot = jnp.arctan2(jnp.where(tan_side, 1.0, cot_num), r * vr) - jnp.where(
        vr < 0.0, jnp.pi, 0.0)
    k_ell = jnp.where(tan_side, half_tan, half_cot) / sa
    # hyperbola (and the parabola, which the series covers)
    hyp = alpha < 0.0
    a_h = jnp.where(hyp, -alpha, 1.0)
    sh = jnp.sqrt(a_h)
    x = jnp.clip(sh * jnp.where(series | ~hyp, 0.0, w), -1.0, 1.0)
    k_hyp = jnp.arctanh(x) / sh
    return jnp.where(series, k_series, jnp.where(ell, k_ell, k_hyp))


def vacuum_iip(r_eci_m, v_eci_mps, t_s=0.0, gmst0_deg=0.0, mu_m3_s2=MU_EARTH_M3_S2,
               radius_m=R_EARTH_M) -> IIPResult:
    """Vacuum instantaneous impact point of one ECI state on the rotating spherical Earth.

    Args:
      r_eci_m: (3,) position in ECI [m].
      v_eci_mps: (3,) inertial velocity in ECI [m/s].
      t_s: time of the state after launch [s] (the sidereal angle at the impact is
        ``gmst0 + OMEGA_EARTH_RAD_S (t + tof)``).
      gmst0_deg: sidereal angle at launch [deg] (``FlightParams.gmst0_deg``).
      mu_m3_s2: gravitational parameter [m^3/s^2] (default the seed's).
      radius_m: radius of the sphere the fall ends on [m] (default the seed's Earth).
    Returns:
      ``IIPResult``; NaN values where the status is not IIP_IMPACT.
    """
    r0v = jnp.asarray(r_eci_m)
    v0v = jnp.asarray(v_eci_mps)
    dtype = jnp.result_type(r0v, v0v, float)
    r0v, v0v = r0v.astype(dtype), v0v.astype(dtype)
    t_s = jnp.asarray(t_s, dtype)
    finite = jnp.all(jnp.isfinite(r0v)) & jnp.all(jnp.isfinite(v0v)) & jnp.isfinite(t_s)
    rr = jnp.sum(r0v * r0v)
    valid = finite & (rr > 0.0)
    r0v = jnp.where(valid, r0v, jnp.array([radius_m + 1.0, 0.0, 0.0], dtype))
    v0v = jnp.where(valid, v0v, jnp.array([0.0, 0.0, -1.0], dtype))
    mu, big_r = mu_m3_s2, radius_m
    smu = jnp.sqrt(mu)
    r0 = jnp.sqrt(jnp.sum(r0v * r0v))
    vv = jnp.sum(v0v * v0v)
    rdotv = jnp.sum(r0v * v0v)
    vr0 = rdotv / r0
    hvec = jnp.cross(r0v, v0v)
    p = jnp.sum(hvec * hvec) / mu
    alpha = 2.0 / r0 - vv / mu
    evec = ((vv - mu / r0) * r0v - rdotv * v0v) / mu
    e = frames.safe_norm(evec)
    disc = 2.0 * big_r - alpha * big_r * big_r - p  # (R v_r / sqrt(mu))^2 at |r| = R

    below = r0 < big_r - SURFACE_TOL_M
    rising = vr0 >= 0.0
    reaches = disc >= 0.0
    impact = valid & ~below & reaches & (~rising | (alpha > 0.0))
    status = jnp.where(
        ~valid, IIP_INVALID,
        jnp.where(below, IIP_BELOW_SURFACE,
                  jnp.where(impact, IIP_IMPACT,
                            jnp.where(alpha > 0.0, IIP_ORBIT, IIP_ESCAPE)))).astype(jnp.int32)

    disc_s = jnp.where(impact, disc, big_r)
    vrc = -jnp.sqrt(mu * disc_s) / big_r
    k0 = _half_anomaly_scaled(r0, vr0, alpha, e, p, mu)
    kc = _half_anomaly_scaled(jnp.asarray(big_r, dtype), vrc, alpha, e, p, mu)
    a_pos = jnp.where(alpha > 0.0, alpha, 1.0)
    around = rising & (alpha > 0.0)  # rising: the fall passes apoapsis first
    chi = 2.0 * (kc - k0) + jnp.where(around, 2.0 * jnp.pi / jnp.sqrt(a_pos), 0.0)
    chi = jnp.maximum(jnp.where(impact, chi, 0.0), 0.0)
    z = alpha * chi * chi
    c, s = stumpff_cs(z)
    chi2, chi3 = chi * chi, chi * chi * chi
    tof = ((rdotv / smu) * chi2 * c + (1.0 - alpha * r0) * chi3 * s + r0 * chi) / smu
    f = 1.0 - chi2 * c / r0
    g = tof - chi3 * s / smu
    rc = f * r0v + g * v0v
    rc_norm = jnp.sqrt(jnp.sum(rc * rc))
    fdot = smu / (rc_norm * r0) * (z * s - 1.0) * chi
    gdot = 1.0 - chi2 * c / rc_norm
    vc = fdot * r0v + gdot * v0v

    t_imp = t_s + tof
    theta = jnp.asarray(gmst0_deg, dtype) * DEG + OMEGA_EARTH_RAD_S * t_imp
    lat, lon, _ = frames.ecef_to_lla(frames.eci_to_ecef(theta, rc))
    nan = jnp.asarray(jnp.nan, dtype)

    def keep(x):
        return jnp.where(impact, x, nan)

    return IIPResult(status=status, tof_s=keep(tof), impact_time_s=keep(t_imp),
                     lat_deg=keep(lat / DEG), lon_deg=keep(lon / DEG), r_eci_m=keep(rc),
                     v_eci_mps=keep(vc))


@partial(jax.jit, static_argnames=("mu_m3_s2", "radius_m"))
def vacuum_iip_batch(r_eci_m, v_eci_mps, t_s, gmst0_deg=0.0, mu_m3_s2=MU_EARTH_M3_S2,
                     radius_m=R_EARTH_M) -> IIPResult:
    """``vacuum_iip`` of many states at once (jitted ``vmap``).

    Args:
      r_eci_m: (n, 3) positions in ECI [m].
      v_eci_mps: (n, 3) inertial velocities in ECI [m/s].
      t_s: (n,) times of the states after launch [s].
      gmst0_deg: sidereal angle at launch [deg], one for all.
      mu_m3_s2, radius_m: static, as in ``vacuum_iip``.
    Returns:
      ``IIPResult`` whose leaves have a leading (n,) axis.
    """
    fn = partial(vacuum_iip, gmst0_deg=gmst0_deg, mu_m3_s2=mu_m3_s2, radius_m=radius_m)
    return jax.vmap(fn)(r_eci_m, v_eci_mps, t_s)
