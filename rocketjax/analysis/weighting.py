"""Wind weighting: exact derivatives of the landing point with respect to every node of a wind
profile, and the classical wind-weighting factors.

For each node k of the ``[wind]`` profile (member 0, or the member of the parameters), forward-mode
derivatives (``jax.jacfwd`` through the whole flight) of the landing point's east and north
displacement [km] with respect to that node's east and north wind components [m/s]. The east and
north displacements are those of the local frame at the landing point: R_N d(lat) and
R_E cos(lat) d(lon) with the meridional and prime-vertical radii of curvature of the Earth model
(both the sphere's radius on "sphere"). The classical wind-weighting factor of a node is the
derivative of the down-range displacement (along the launch azimuth) with respect to the node's
wind toward the launch azimuth, divided by the sum of these over all nodes: the share of the
ballistic wind effect that the air between that node's neighbours carries.
"""

from __future__ import annotations

import math
from functools import partial

import jax
import jax.numpy as jnp
import numpy as np

from rocketjax.core.common import DEG
from rocketjax.core.params import FlightParams, SolverConfig
from rocketjax.model.geodesy import radii_of_curvature_m
from rocketjax.solver.flight import as_params, fly, summary_outputs

__all__ = ["wind_jacobian", "wind_weighting", "radii_of_curvature_m"]


@partial(jax.jit, static_argnames=("cfg",))
def _landing_and_jacobian(p, cfg):
    """Landing (lat, lon, status) and d(lat, lon) / d(east_k, north_k) of the member flown."""
    member = jnp.clip(p.wind_member.astype(jnp.int32), 0, p.wind_east_mps.shape[0] - 1)
    e0, n0 = p.wind_east_mps[member], p.wind_north_mps[member]

    def landing(en):
        k = e0.shape[0]
        east = p.wind_east_mps.at[member].set(en[:k])
        north = p.wind_north_mps.at[member].set(en[k:])
        s = fly(p._replace(wind_east_mps=east, wind_north_mps=north), cfg, extrema=False,
                bodies=False,
                stage_loop=True)
        # the longitude in its wrap-safe form (no +-180 jump in the derivative)
        return summary_outputs(s, ("landing_lat_deg", "landing_lon_deg")), s.status

    x = jnp.concatenate([e0, n0])
    def with_aux(v):  # the landing and status from the Jacobian's own primal flight
        out = landing(v)
        return out[0], out

    jac, (ll, status) = jax.jacfwd(with_aux, has_aux=True)(x)
    return ll, status, jac


def wind_jacobian(p: FlightParams, cfg: SolverConfig = SolverConfig()) -> dict:
    """Exact derivatives of the landing point's local east/north displacement [km] with respect
    to every wind node's east/north components [m/s] of the member flown.

    Returns:
      dict with ``status`` (int), ``landing_lat_deg``, ``landing_lon_deg`` and ``d_east_km``,
      ``d_north_km``: (2, n) arrays; row 0 with respect to the nodes' east components, row 1 to
      their north components [km per m/s].
    """
    p = as_params(p)
    if p.wind_altitude_m.shape[-1] == 0:
        raise ValueError("the flight has no wind profile ([wind] section)")
    ll, status, jac = jax.device_get(_landing_and_jacobian(p, cfg))
    lat, lon = float(ll[0]), float(ll[1])
    n = p.wind_altitude_m.shape[-1]
    m_r, n_r = radii_of_curvature_m(lat, cfg.model.earth)
    dn = np.asarray(jac[0]) * DEG * m_r / 1e3  # d north [km] per node component
    de = np.asarray(jac[1]) * DEG * n_r * math.cos(math.radians(lat)) / 1e3
    return {"status": int(status), "landing_lat_deg": lat, "landing_lon_deg": lon,
            "d_east_km": np.stack([de[:n], de[n:]]), "d_north_km": np.stack([dn[:n], dn[n:]])}


def wind_weighting(p: FlightParams, cfg: SolverConfig = SolverConfig()) -> list[dict]:
    """The wind-weighting table of a flight with a wind profile: one entry per node,
    ``{altitude_m, d_east_km_per_east_mps, d_north_km_per_east_mps, d_east_km_per_north_mps,
    d_north_km_per_north_mps, fraction}`` (module docstring); ``fraction`` None when the
    down-range derivatives sum to zero."""
    jac = wind_jacobian(p, cfg)
    az = math.radians(float(p.azimuth_deg))
    sa, ca = math.sin(az), math.cos(az)
    de, dn = jac["d_east_km"], jac["d_north_km"]
    # down-range displacement along the launch azimuth, per wind toward the launch azimuth
    downrange = [(sa * de[0, k] + ca * dn[0, k]) * sa + (sa * de[1, k] + ca * dn[1, k]) * ca
                 for k in range(de.shape[1])]
    total = float(sum(downrange))
    z = np.asarray(p.wind_altitude_m, np.float64)
    return [{"altitude_m": float(z[k]),
             "d_east_km_per_east_mps": float(de[0, k]),
             "d_north_km_per_east_mps": float(dn[0, k]),
             "d_east_km_per_north_mps": float(de[1, k]),
             "d_north_km_per_north_mps": float(dn[1, k]),
             "fraction": float(downrange[k] / total) if total != 0.0 else None}
            for k in range(de.shape[1])]
