"""Tabulated air in JAX: a user's atmosphere table, the drag coefficient against Mach, and wind
profiles, each evaluated inside a given piece for the integrator or at any abscissa.

Three node tables, one convention. Nodes x_0 < x_1 < ... < x_{n-1} (altitudes [m], or Mach
numbers) cut the axis into n + 1 pieces: piece 0 is (-inf, x_0), piece k (1 <= k <= n-1) is
[x_{k-1}, x_k), piece n is [x_{n-1}, +inf); a node starts the piece above it.
``*_piece_of(x, nodes)`` counts the nodes at or below x (an O(n) comparison over the static-size
array, no search loop); ``*_piece_bounds`` gives the piece's bounds; ``*_piece_constants`` takes
what the piece's formula needs from the tables (select once per step), and ``*_from_constants``
evaluates that formula at any x, extended analytically past the piece's bounds (so an integrator
that switches pieces only at located crossings never lets a step straddle a kink or a jump).
``*_in_piece`` does both; the plain variants (``table_density``, ``cd_at_mach``, ``wind``) take
the piece x is in: per evaluation n comparisons and a sum, a handful of gathers and the formula.

Padding: a table may be padded to a static length with nodes at +inf and values repeating the
last real row (``pad_nodes``); the functions give the same results as on the unpadded table (the
top piece is then the one whose upper node is +inf).

* Atmosphere table (``altitude_m``, ``density_kgpm3``, ``temperature_k``; density and temperature
  positive): log-linear in density and linear in temperature between rows; below the first row
  that row's values; above the last row no air (density 0, a jump; the temperature is held at
  the last row's so that the speed of sound stays defined). ``density_scale`` multiplies the
  density.
* Drag coefficient against Mach (``mach_nodes``, ``cd_nodes``): linear between nodes, end values
  held; ``cd_scale`` multiplies it.
* Wind profile (``altitude_m``, ``east_mps``, ``north_mps``: the air's velocity toward the east
  and the north relative to the ground): linear in altitude between nodes, end values held.
  ``scale`` multiplies both components; ``direction_rad`` turns the vector clockwise seen from
  above by theta: east' = east cos(theta) + north sin(theta),
  north' = -east sin(theta) + north cos(theta).

All functions are written for one scalar abscissa and vmap; every table array may be traced (a
leaf of the flight's parameters), and derivatives with respect to the table values are exact.
"""

from typing import NamedTuple

import jax.numpy as jnp
import numpy as np

from rocketjax.core import vecmath
from rocketjax.model import atmosphere as _glenn

GLENN_GAS_CONSTANT_J_PER_KG_K = 286.9  # the seed report's R for the NASA Glenn fit
STANDARD_GAS_CONSTANT_J_PER_KG_K = 287.0531  # R* / M0 of the 1976 standard ("ussa1976", "table")


def speed_of_sound_mps(temperature_k, gas_constant_j_per_kg_k=STANDARD_GAS_CONSTANT_J_PER_KG_K):
    """sqrt(1.4 R T) [m/s]; R = ``GLENN_GAS_CONSTANT_J_PER_KG_K`` for "glenn"."""
    return jnp.sqrt(1.4 * gas_constant_j_per_kg_k * temperature_k)


def glenn_in_layer(alt_m, layer, density_scale=1.0):
    """(rho [kg/m^3], d rho / d alt [kg/m^4], temperature [K]) of the seed's NASA Glenn fit from
    the formula of ``layer`` (``atmosphere.layer_constants``), the same triple as the other
    models; the temperature is the fit's T_C + 273.1."""
    consts = _glenn.layer_constants(layer)
    rho, drho = _glenn.density_from_constants(alt_m, consts)
    return density_scale * rho, density_scale * drho, consts[3] + consts[4] * alt_m

# --------------------------------------------------------------------------------------------
# The node-interval convention
# --------------------------------------------------------------------------------------------


# Tables up to this many nodes are searched and indexed by unrolled scalar code, which
# vectorises across a batch of flights (an array reduction or a gather per flight does not).
UNROLL_NODES = 8


def node_piece_of(x, nodes):
    """Piece of ``x`` among ``nodes`` (n,): the number of nodes <= x, int32 in 0..n."""
    n = nodes.shape[-1]
    if n <= UNROLL_NODES and nodes.ndim == 1:
        count = jnp.zeros(jnp.shape(x), jnp.int32)
        for j in range(n):
            count = count + jnp.asarray(x >= nodes[j], jnp.int32)
        return count
    return jnp.sum(jnp.asarray(x >= nodes, jnp.int32), axis=-1).astype(jnp.int32)


def take(values, i):
    """``values[i]`` for a (n,) table and a scalar index: an unrolled select for small tables."""
    n = values.shape[-1]
    if n <= UNROLL_NODES and values.ndim == 1:
        out = values[0] + 0.0 * jnp.asarray(i, values.dtype)
        for j in range(1, n):
            out = jnp.where(i == j, values[j], out)
        return out
    return values[i]


class _Interval(NamedTuple):
    i0: object  # index of the lower node (clipped)
    i1: object  # index of the upper node (clipped)
    x_ref: object  # lower node of the piece (node 0 for piece 0) [finite]
    interior: object  # bool: a piece between two real nodes
    top: object  # bool: the piece above the last real node
    width: object  # x_{k} - x_{k-1} in an interior piece, else 1


def _interval(piece, nodes):
    n = nodes.shape[-1]
    piece = jnp.asarray(piece, jnp.int32)
    i0 = jnp.clip(piece - 1, 0, n - 1)
    i1 = jnp.clip(piece, 0, n - 1)
    x0, x1 = take(nodes, i0), take(nodes, i1)
    top = (piece >= n) | ~jnp.isfinite(x1)
    interior = (piece >= 1) & ~top
    width = jnp.where(interior, x1 - jnp.where(jnp.isfinite(x0), x0, 0.0), 1.0)
    x_ref = jnp.where(jnp.isfinite(x0), x0, 0.0)
    return _Interval(i0, i1, x_ref, interior, top, width)


def node_piece_bounds(piece, nodes):
    """(lower, upper) bounds of ``piece`` among ``nodes`` (n,): -inf below node 0, +inf above
    the last real node."""
    iv = _interval(piece, nodes)
    lo = jnp.where(jnp.asarray(piece) <= 0, -jnp.inf, take(nodes, iv.i0))
    hi = jnp.where(iv.top, jnp.inf, take(nodes, iv.i1))
    return lo, hi


def node_bounds_at(x, nodes):
    """(lower, upper) bounds of the piece that ``x`` lies in among ``nodes`` (n,): the largest
    node <= x (-inf below node 0) and the smallest node > x (+inf above the last real node),
    the same as ``node_piece_bounds(node_piece_of(x, nodes), nodes)`` without the index."""
    n = nodes.shape[-1]
    if n <= UNROLL_NODES and nodes.ndim == 1:
        lo = jnp.full(jnp.shape(x), -jnp.inf, nodes.dtype)
        hi = jnp.full(jnp.shape(x), jnp.inf, nodes.dtype)
        for j in range(n):
            below = x >= nodes[j]
            lo = jnp.where(below, nodes[j], lo)  # the nodes increase: the last one below wins
            hi = jnp.where(below, hi, jnp.minimum(hi, nodes[j]))
        return lo, hi
    return node_piece_bounds(node_piece_of(x, nodes), nodes)


def _linear(iv, values):
    """(value at x_ref, slope) of the piecewise-linear, end-held interpolant in piece ``iv``."""
    v0, v1 = take(values, iv.i0), take(values, iv.i1)
    slope = jnp.where(iv.interior, (v1 - v0) / iv.width, 0.0)
    return v0, slope


def pad_nodes(size, nodes, *values):
    """NumPy copies of ``nodes`` and ``values`` padded to ``size`` entries along the last axis:
    nodes +inf, values repeating their last entry. Returns (nodes, *values)."""
    nodes = np.asarray(nodes, dtype=np.float64)
    n = nodes.shape[-1]
    if size < n:
        raise ValueError(f"cannot pad {n} nodes to {size}")
    out = [np.concatenate([nodes, np.full(nodes.shape[:-1] + (size - n,), np.inf)], axis=-1)]
    for v in values:
        v = np.asarray(v, dtype=np.float64)
        out.append(np.concatenate([v, np.repeat(v[..., -1:], size - n, axis=-1)], axis=-1))
    return tuple(out)


# --------------------------------------------------------------------------------------------
# Atmosphere table
# --------------------------------------------------------------------------------------------


class TablePieceConstants(NamedTuple):
    """One piece of a tabulated atmosphere: rho = scale exp(ln_rho_ref + b (z - z_ref)),
    T = t_ref + lapse (z - z_ref)."""

    z_ref: object  # [m]
    ln_rho_ref: object  # ln([kg/m^3])
    b: object  # d ln rho / dz [1/m]
    t_ref: object  # [K]
    lapse: object  # dT/dz [K/m]
    scale: object  # density_scale, 0 above the last row


def table_piece_of(alt_m, altitude_m):
    """Piece of ``alt_m`` [m] in a table with rows at ``altitude_m`` (n,): int32 0..n."""
    return node_piece_of(alt_m, altitude_m)


def table_piece_bounds(piece, altitude_m):
    """(lower, upper) altitude bounds [m] of ``piece`` of the table."""
    return node_piece_bounds(piece, altitude_m)


def table_piece_constants(piece, altitude_m, density_kgpm3, temperature_k, density_scale=1.0):
    """``TablePieceConstants`` of ``piece`` (0..n) of the table (three (n,) arrays)."""
    iv = _interval(piece, altitude_m)
    ln0, ln1 = vecmath.log(take(density_kgpm3, iv.i0)), vecmath.log(take(density_kgpm3, iv.i1))
    b = jnp.where(iv.interior, (ln1 - ln0) / iv.width, 0.0)
    t_ref, lapse = _linear(iv, temperature_k)
    scale = jnp.where(iv.top, 0.0, 1.0) * density_scale
    return TablePieceConstants(iv.x_ref, ln0, b, t_ref, lapse, scale)


def table_density_from_constants(alt_m, consts):
    """(rho [kg/m^3], d rho / d alt [kg/m^4], temperature [K]) from one piece's constants, at
    any altitude ``alt_m`` [m] (one exp)."""
    dz = alt_m - consts.z_ref
    rho = consts.scale * jnp.exp(consts.ln_rho_ref + consts.b * dz)
    return rho, rho * consts.b, consts.t_ref + consts.lapse * dz


def table_density_in_piece(alt_m, piece, altitude_m, density_kgpm3, temperature_k,
                           density_scale=1.0):
    """(rho, d rho / d alt, temperature) of the table, from the formula of ``piece``."""
    return table_density_from_constants(
        alt_m, table_piece_constants(piece, altitude_m, density_kgpm3, temperature_k,
                                     density_scale))


def table_density(alt_m, altitude_m, density_kgpm3, temperature_k, density_scale=1.0):
    """(rho [kg/m^3], d rho / d alt [kg/m^4], temperature [K]) of the table at ``alt_m`` [m].

    Args:
      alt_m: altitude [m], scalar.
      altitude_m, density_kgpm3, temperature_k: (n,) rows, altitudes strictly increasing
        (padding with +inf altitudes allowed), density and temperature > 0.
      density_scale: multiplies the density.
    """
    return table_density_in_piece(alt_m, table_piece_of(alt_m, altitude_m), altitude_m,
                                  density_kgpm3, temperature_k, density_scale)


# --------------------------------------------------------------------------------------------
# Drag coefficient against Mach
# --------------------------------------------------------------------------------------------


class DragPieceConstants(NamedTuple):
    """One piece of cd(Mach): cd = cd_ref + slope (mach - mach_ref), cd_scale folded in."""

    mach_ref: object
    cd_ref: object
    slope: object  # d cd / d mach


def drag_piece_of(mach, mach_nodes):
    """Piece of ``mach`` among ``mach_nodes`` (n,): int32 0..n."""
    return node_piece_of(mach, mach_nodes)


def drag_piece_bounds(piece, mach_nodes):
    """(lower, upper) Mach bounds of ``piece``."""
    return node_piece_bounds(piece, mach_nodes)


def drag_piece_constants(piece, mach_nodes, cd_nodes, cd_scale=1.0):
    """``DragPieceConstants`` of ``piece`` (0..n)."""
    iv = _interval(piece, mach_nodes)
    cd_ref, slope = _linear(iv, cd_nodes)
    return DragPieceConstants(iv.x_ref, cd_scale * cd_ref, cd_scale * slope)


def drag_from_constants(mach, consts):
    """(cd, d cd / d mach) from one piece's constants, at any Mach number."""
    return consts.cd_ref + consts.slope * (mach - consts.mach_ref), consts.slope


def cd_at_mach(mach, mach_nodes, cd_nodes, cd_scale=1.0):
    """(cd, d cd / d mach): linear between nodes, end values held, times ``cd_scale``.

    Args:
      mach: Mach number, scalar.
      mach_nodes: (n,) strictly increasing Mach numbers (padding with +inf allowed).
      cd_nodes: (n,) drag coefficients at the nodes.
      cd_scale: multiplies cd (and its derivative).
    """
    piece = drag_piece_of(mach, mach_nodes)
    return drag_from_constants(mach, drag_piece_constants(piece, mach_nodes, cd_nodes, cd_scale))


# --------------------------------------------------------------------------------------------
# Wind profiles
# --------------------------------------------------------------------------------------------


class WindPieceConstants(NamedTuple):
    """One piece of a wind profile, scale and direction folded in:
    east = east_ref + east_slope (z - z_ref), north likewise."""

    z_ref: object  # [m]
    east_ref: object  # [m/s]
    east_slope: object  # [1/s]
    north_ref: object
    north_slope: object


def rotate_wind(east_mps, north_mps, scale=1.0, direction_rad=0.0):
    """(east', north') = scale times the vector turned clockwise (seen from above) by
    ``direction_rad``."""
    c, s = jnp.cos(direction_rad), jnp.sin(direction_rad)
    return scale * (east_mps * c + north_mps * s), scale * (north_mps * c - east_mps * s)


def wind_piece_of(alt_m, altitude_m):
    """Piece of ``alt_m`` [m] among the wind nodes ``altitude_m`` (n,): int32 0..n."""
    return node_piece_of(alt_m, altitude_m)


def wind_piece_bounds(piece, altitude_m):
    """(lower, upper) altitude bounds [m] of ``piece`` of the profile."""
    return node_piece_bounds(piece, altitude_m)


def wind_piece_constants(piece, altitude_m, east_mps, north_mps, scale=None, direction_rad=0.0):
    """``WindPieceConstants`` of ``piece`` (0..n) of the profile (three (n,) arrays), scaled and
    turned by ``scale`` and ``direction_rad``; ``scale`` None: the profile as it is."""
    iv = _interval(piece, altitude_m)
    e0, de = _linear(iv, east_mps)
    n0, dn = _linear(iv, north_mps)
    if scale is not None:
        e0, n0 = rotate_wind(e0, n0, scale, direction_rad)
        de, dn = rotate_wind(de, dn, scale, direction_rad)
    return WindPieceConstants(iv.x_ref, e0, de, n0, dn)


def wind_from_constants(alt_m, consts):
    """(east [m/s], north [m/s], d east / d alt [1/s], d north / d alt [1/s]) from one piece's
    constants, at any altitude ``alt_m`` [m]."""
    dz = alt_m - consts.z_ref
    return (consts.east_ref + consts.east_slope * dz, consts.north_ref + consts.north_slope * dz,
            consts.east_slope, consts.north_slope)


def wind_in_piece(alt_m, piece, altitude_m, east_mps, north_mps, scale=1.0, direction_rad=0.0):
    """(east, north, d east / d alt, d north / d alt) from the formula of ``piece``."""
    return wind_from_constants(alt_m, wind_piece_constants(piece, altitude_m, east_mps, north_mps,
                                                           scale, direction_rad))


def wind(alt_m, altitude_m, east_mps, north_mps, scale=1.0, direction_rad=0.0):
    """(east [m/s], north [m/s], d east / d alt [1/s], d north / d alt [1/s]) at ``alt_m`` [m].

    Args:
      alt_m: altitude [m], scalar.
      altitude_m: (n,) strictly increasing node altitudes (padding with +inf allowed).
      east_mps, north_mps: (n,) wind toward the east / north at the nodes [m/s].
      scale: multiplies both components.
      direction_rad: turns the wind vector clockwise seen from above [rad].
    """
    return wind_in_piece(alt_m, wind_piece_of(alt_m, altitude_m), altitude_m, east_mps,
                         north_mps, scale, direction_rad)


def member_profile(east_mps, north_mps, member):
    """(east (n,), north (n,)) of ensemble ``member`` (int, traced or not) from (m, n) arrays."""
    return east_mps[member], north_mps[member]
