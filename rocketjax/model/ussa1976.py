"""The U.S. Standard Atmosphere 1976 (NOAA-S/T 76-1562, NASA-TM-X-74335), density and temperature
to 1000 km, in JAX, evaluated inside a given piece for the integrator.

Below 86 km geometric altitude: the standard's seven layers, linear in the molecular-scale
temperature against geopotential height H = r0 z / (r0 + z) (r0 = 6356766 m), in hydrostatic
equilibrium with g0 = 9.80665 m/s^2, R* = 8314.32 J/(kmol K), M0 = 28.9644 kg/kmol, from 288.15 K
and 101325 Pa at sea level:

| layer | base H [km] | base z [m] | dT/dH [K/km] |
|---|---|---|---|
| 0 | 0 | 0 | -6.5 |
| 1 | 11 | 11019.07 | 0 |
| 2 | 20 | 20063.12 | +1.0 |
| 3 | 32 | 32161.90 | +2.8 |
| 4 | 47 | 47350.09 | 0 |
| 5 | 51 | 51412.48 | -2.8 |
| 6 | 71 | 71801.97 | -2.0 (to H = 84.852 km, z = 86 km) |

with rho = p M0 / (R* T_M). The temperature returned there is the molecular-scale temperature T_M,
the one the standard's speed of sound sqrt(gamma R* T_M / M0) uses (it differs from the kinetic
temperature only between 80 and 86 km, by at most 0.04 %).

From 86 to 1000 km: the density and kinetic temperature of the standard's upper region at every
whole kilometre, as the ``ussa1976`` package (0.3.x) computes them (the committed table
``rocketjax/data/ussa1976_86_1000km.csv``, made by ``studies/make_ussa1976_table.py``),
log-linear in density and linear in temperature between rows. Above 1000 km there is no air (the
temperature is held at its 1000 km value so that a speed of sound stays defined).

Pieces. The altitude axis is cut at ``BREAKPOINTS_M`` (the six layer bases above the ground,
86 km, 1000 km) into ``N_PIECES`` = 9 pieces: 0-6 the seven layers, 7 the upper region
86-1000 km, 8 above 1000 km. Piece k spans ``[PIECE_BOUNDS_M[k][0], PIECE_BOUNDS_M[k][1])``; piece
0 extends to -inf (the ground is not a breakpoint of the model) and piece 8 to +inf. Each piece's
formula is smooth and is extended analytically past its bounds, so an integrator that switches
the piece only at located crossings never lets a step straddle a jump or kink: the 86 km join is
a small jump, the layer bases are kinks, 1000 km is the jump to vacuum. Inside piece 7 the
1 km rows are found by index arithmetic on the uniform grid (O(1)), not located: their kinks are
left to the step.

Use: ``consts = piece_constants(piece, density_scale)`` once per step, then
``density_from_constants(alt_m, consts)`` at each stage (one division, one log, one exp and one
row gather per evaluation), or ``density_in_piece(alt_m, piece)`` for both at once, or
``density(alt_m)`` for the piece the altitude is in.
"""

import math
from importlib import resources
from typing import NamedTuple

import jax.numpy as jnp
import numpy as np

from rocketjax.core import vecmath

# The standard's constants (U.S. Standard Atmosphere 1976, Part 1, Tables 1-4).
R0_M = 6356766.0  # effective Earth radius for geopotential height [m]
G0_MPS2 = 9.80665  # sea-level gravity [m/s^2]
RSTAR_J_PER_KMOL_K = 8314.32  # universal gas constant [J/(kmol K)]
M0_KG_PER_KMOL = 28.9644  # sea-level mean molar mass [kg/kmol]
T_SEA_LEVEL_K = 288.15
P_SEA_LEVEL_PA = 101325.0
GAS_CONSTANT_J_PER_KG_K = 287.0531  # R* / M0 rounded as the speed of sound uses it [J/(kg K)]
GAMMA = 1.4

LAYER_BASE_GEOPOTENTIAL_M = (0.0, 11000.0, 20000.0, 32000.0, 47000.0, 51000.0, 71000.0)
LAYER_LAPSE_K_PER_M = (-6.5e-3, 0.0, 1.0e-3, 2.8e-3, 0.0, -2.8e-3, -2.0e-3)
LOWER_TOP_M = 86000.0  # geometric top of the seven layers (H = 84.852 km)
UPPER_TOP_M = 1000000.0  # no air above [m]
TABLE_FILE = "ussa1976_86_1000km.csv"
TABLE_STEP_M = 1000.0

N_LAYERS = 7
N_PIECES = 9  # 7 layers, 86-1000 km, vacuum
UPPER_PIECE = 7
VACUUM_PIECE = 8


def geometric_from_geopotential_m(h_m):
    """Geometric altitude z = r0 H / (r0 - H) [m] of a geopotential height H [m]."""
    return R0_M * h_m / (R0_M - h_m)


def load_upper_table():
    """The committed 86-1000 km table: (altitude_m, density_kgpm3, temperature_k), each (915,)."""
    text = resources.files("rocketjax").joinpath("data", TABLE_FILE).read_text(encoding="ascii")
    rows = [line for line in text.splitlines() if line and not line.startswith("#")]
    if rows[0] != "altitude_m,density_kgpm3,temperature_k":
        raise RuntimeError(f"{TABLE_FILE}: unexpected header {rows[0]!r}")
    data = np.array([[float(v) for v in r.split(",")] for r in rows[1:]], dtype=np.float64)
    return data[:, 0].copy(), data[:, 1].copy(), data[:, 2].copy()


def _layer_rows():
    """Per layer (x_ref, c, b, n, t_ref, lapse): ln rho = c + b (H - H_b) + n ln T_M."""
    k_hydro = G0_MPS2 * M0_KG_PER_KMOL / RSTAR_J_PER_KMOL_K  # g0 M0 / R* [K/m]
    rows = []
    t_b, p_b = T_SEA_LEVEL_K, P_SEA_LEVEL_PA
    for i in range(N_LAYERS):
        h_b, lapse = LAYER_BASE_GEOPOTENTIAL_M[i], LAYER_LAPSE_K_PER_M[i]
        ln_rho_b = math.log(p_b * M0_KG_PER_KMOL / (RSTAR_J_PER_KMOL_K * t_b))
        if lapse == 0.0:
            rows.append((h_b, ln_rho_b, -k_hydro / t_b, 0.0, t_b, 0.0))
        else:
            n = -(k_hydro / lapse + 1.0)
            rows.append((h_b, ln_rho_b - n * math.log(t_b), 0.0, n, t_b, lapse))
        if i + 1 < N_LAYERS:  # base of the next layer
            dh = LAYER_BASE_GEOPOTENTIAL_M[i + 1] - h_b
            t_next = t_b + lapse * dh
            if lapse == 0.0:
                p_b = p_b * math.exp(-k_hydro * dh / t_b)
            else:
                p_b = p_b * (t_b / t_next) ** (k_hydro / lapse)
            t_b = t_next
    return rows


def _build_rows():
    """(N_ROWS, 7) float64 rows (x_ref, c, b, n, t_ref, lapse, geopotential): 7 layers, then the
    914 intervals of the upper table, then the vacuum row."""
    rows = [r + (1.0,) for r in _layer_rows()]
    z, rho, temp = load_upper_table()
    ln_rho = np.log(rho)
    for i in range(len(z) - 1):
        dz = z[i + 1] - z[i]
        rows.append((z[i], ln_rho[i], (ln_rho[i + 1] - ln_rho[i]) / dz, 0.0, temp[i],
                     (temp[i + 1] - temp[i]) / dz, 0.0))
    rows.append((z[-1], 0.0, 0.0, 0.0, temp[-1], 0.0, 0.0))  # vacuum: scale 0 in its constants
    return np.array(rows, dtype=np.float64), len(z)


_ROWS_NP, _N_TABLE = _build_rows()
# Per-column NumPy tables: the seven layers' (x_ref, c, b, n, t_ref, lapse), and the upper rows'
# (ln rho, d ln rho / dz, T, dT / dz) at 86, 87, ... 999 km.
_LAYER_COLS = tuple(np.ascontiguousarray(_ROWS_NP[:7, j]) for j in range(6))
_UPPER_COLS = tuple(np.ascontiguousarray(_ROWS_NP[7:7 + _N_TABLE - 1, j]) for j in (1, 2, 4, 5))
N_UPPER_INTERVALS = _N_TABLE - 1  # 914
_VACUUM_ROW = N_LAYERS + N_UPPER_INTERVALS

BREAKPOINTS_M = tuple(geometric_from_geopotential_m(h) for h in LAYER_BASE_GEOPOTENTIAL_M[1:]) + (
    LOWER_TOP_M, UPPER_TOP_M)
_EDGES = (-math.inf,) + BREAKPOINTS_M + (math.inf,)
PIECE_BOUNDS_M = tuple((_EDGES[k], _EDGES[k + 1]) for k in range(N_PIECES))
# NumPy here (importing must not start JAX's backend); turned into constants where traced.
_LO = np.array([b[0] for b in PIECE_BOUNDS_M])
_HI = np.array([b[1] for b in PIECE_BOUNDS_M])


class PieceConstants(NamedTuple):
    """What ``density_from_constants`` needs of a piece, selected once per step: the layer
    formula's constants (pieces 0-6; those of the nearest layer otherwise, unused), whether the
    piece is the upper region (piece 7, its 1 km row found from the altitude) and the scale."""

    x_ref: object  # base geopotential height of the layer [m]
    c: object  # ln rho = c + b (H - x_ref) + n ln T_M
    b: object
    n: object
    t_ref: object  # T_M at the base [K]
    lapse: object  # dT_M / dH [K/m]
    upper: object  # bool: piece 7
    scale: object  # density multiplier: density_scale, 0 in the vacuum piece


def piece_of(alt_m):
    """Index of the piece that contains ``alt_m`` [m] (int32, 0..8; a breakpoint starts a piece)."""
    alt_m = jnp.asarray(alt_m)
    count = sum(jnp.asarray(alt_m >= b, jnp.int32) for b in BREAKPOINTS_M)
    return jnp.asarray(count, jnp.int32)


def piece_bounds(piece):
    """(lower, upper) altitude bounds [m] of ``piece`` (-inf below piece 0, +inf above piece 8)."""
    piece = jnp.asarray(piece, jnp.int32)
    return vecmath.pick(piece, _LO), vecmath.pick(piece, _HI)


def piece_constants(piece, density_scale=1.0):
    """``PieceConstants`` of ``piece`` (an int, traced or not) with the ``density_scale``
    multiplier."""
    piece = jnp.asarray(piece, jnp.int32)
    layer = jnp.clip(piece, 0, N_LAYERS - 1)
    vac = piece == VACUUM_PIECE  # no air; the temperature held at its 1000 km value
    cols = [jnp.where(vac, v, vecmath.pick(layer, _LAYER_COLS[j]))
            for j, v in enumerate((0.0, 0.0, 0.0, 0.0, float(_ROWS_NP[-1, 4]), 0.0))]
    scale = jnp.where(vac, 0.0, 1.0) * density_scale
    return PieceConstants(*cols, upper=piece == UPPER_PIECE, scale=scale)


def density_from_constants(alt_m, consts):
    """Density, its altitude derivative and temperature from the constants of one piece.

    The piece's formula at any altitude (analytic extension beyond its bounds; in piece 7 the
    first or last 1 km interval is extended below 86 km or above 1000 km).

    Args:
      alt_m: geometric altitude [m], scalar (vmap for batches).
      consts: ``PieceConstants`` from ``piece_constants``.
    Returns:
      (rho [kg/m^3], d rho / d alt [kg/m^4], temperature [K]).
    """
    alt_m = jnp.asarray(alt_m)
    # the layers: linear in T_M against geopotential height H = r0 z / (r0 + z)
    s = R0_M / (R0_M + alt_m)
    dx = alt_m * s - consts.x_ref
    t_layer = consts.t_ref + consts.lapse * dx
    ln_layer = consts.c + consts.b * dx + consts.n * vecmath.log(t_layer)
    dln_layer = (consts.b + consts.n * consts.lapse / t_layer) * (s * s)
    # the upper region: log-linear in density and linear in temperature between 1 km rows
    k = jnp.clip(jnp.floor((alt_m - LOWER_TOP_M) * (1.0 / TABLE_STEP_M)), 0,
                 N_UPPER_INTERVALS - 1).astype(jnp.int32)
    dz = alt_m - (LOWER_TOP_M + TABLE_STEP_M * k.astype(alt_m.dtype))
    ln0, dln, t0, dt = (jnp.asarray(col)[k] for col in _UPPER_COLS)
    up = consts.upper
    ln_rho = jnp.where(up, ln0 + dln * dz, ln_layer)
    temp_k = jnp.where(up, t0 + dt * dz, t_layer)
    rho = consts.scale * jnp.exp(ln_rho)
    return rho, rho * jnp.where(up, dln, dln_layer), temp_k


def density_in_piece(alt_m, piece, density_scale=1.0):
    """(rho [kg/m^3], d rho / d alt [kg/m^4], temperature [K]) from the formula of ``piece``.

    Args:
      alt_m: geometric altitude [m] (any: the formula is extended past the piece's bounds).
      piece: int piece index 0..8 (see the module docstring).
      density_scale: multiplies the density (and its derivative).
    """
    return density_from_constants(alt_m, piece_constants(piece, density_scale))


def density(alt_m, density_scale=1.0):
    """(rho, d rho / d alt, temperature) of the standard at ``alt_m`` (the piece it is in)."""
    return density_in_piece(alt_m, piece_of(alt_m), density_scale)


def upper_temperature_slopes():
    """(914,) dT/dz [K/m] of the 1 km intervals of the upper region (86-1000 km), NumPy."""
    return _UPPER_COLS[3]


def speed_of_sound_mps(temperature_k):
    """sqrt(1.4 * 287.0531 * T) [m/s]."""
    return jnp.sqrt(GAMMA * GAS_CONSTANT_J_PER_KG_K * temperature_k)
