"""Independent plain-Python models of the air for the reference path: the NASA Glenn fit, the
U.S. Standard Atmosphere 1976, a user's atmosphere table, drag coefficient against Mach, and wind
profiles (ensembles, scale, direction).

Written again from the definitions, sharing no code with the JAX models (``rocketjax.ussa1976``,
``rocketjax.air``); it reads the same committed 1976 table above 86 km
(``rocketjax/data/ussa1976_86_1000km.csv``) with its own reader:

* NASA Glenn: the seed report's Eqs. (3)-(5) through ``reference.glenn.atmosphere_density_kgpm3``;
  temperature T_C + 273.1 K; speed of sound sqrt(1.4 * 286.9 * T).
* U.S. Standard Atmosphere 1976 (NOAA-S/T 76-1562, Part 1, Eqs. 18, 33a, 33b, 42): geopotential
  height H = r0 z / (r0 + z), molecular-scale temperature T_M = T_b + L_b (H - H_b), pressure
  P_b [T_b / T_M]^(g0 M0 / (R* L_b)) or P_b exp(-g0 M0 (H - H_b) / (R* T_b)), rho = P M0 / (R* T_M);
  from 86 to 1000 km the committed rows, rho_i (rho_{i+1} / rho_i)^f and T_i + f (T_{i+1} - T_i);
  no air above 1000 km. Speed of sound sqrt(1.4 * 287.0531 * T).
* Table: the same row formulas between the user's rows, the first row's values below it, no air
  above the last.
* cd(Mach) and winds: linear between nodes, end values held; wind scale and direction
  east' = east cos(theta) + north sin(theta), north' = -east sin(theta) + north cos(theta).

Every model has its breakpoints (``breakpoints_m``): the altitudes where its formula changes. A
piece is the interval between two consecutive breakpoints (piece 0 below the first, a breakpoint
starts the piece above it); ``*_in_piece`` evaluates a piece's formula at any altitude (extended
past its bounds), so the reference integrator can restart at every breakpoint crossing
(:func:`breakpoints_m` gathers them all) and integrate each segment on one smooth formula.
"""

from __future__ import annotations

import bisect
import csv
import math
from importlib import resources

from rocketjax.reference.glenn import atmosphere_density_kgpm3 as _glenn_density

# ---------------------------------------------------------------------------------------------
# U.S. Standard Atmosphere 1976 (constants as the standard gives them)
# ---------------------------------------------------------------------------------------------

_R0 = 6356766.0  # [m]
_G0 = 9.80665  # [m/s^2]
_RSTAR = 8314.32  # [J/(kmol K)]
_M0 = 28.9644  # [kg/kmol]
_GMR = _G0 * _M0 / _RSTAR  # hydrostatic constant [K/m]
_H_BASES_KM = (0.0, 11.0, 20.0, 32.0, 47.0, 51.0, 71.0)
_LAPSE_K_PER_KM = (-6.5, 0.0, 1.0, 2.8, 0.0, -2.8, -2.0)
_Z_LOWER_TOP = 86000.0
_Z_UPPER_TOP = 1000000.0
R_STANDARD_J_PER_KG_K = 287.0531
R_GLENN_J_PER_KG_K = 286.9


def _standard_bases():
    """Base geopotential [m], lapse [K/m], temperature [K] and pressure [Pa] of the 7 layers."""
    bases = []
    t, p = 288.15, 101325.0
    for i, (h_km, l_km) in enumerate(zip(_H_BASES_KM, _LAPSE_K_PER_KM)):
        h_b, lapse = 1000.0 * h_km, l_km / 1000.0
        bases.append((h_b, lapse, t, p))
        if i + 1 < len(_H_BASES_KM):
            h_next = 1000.0 * _H_BASES_KM[i + 1]
            t_next = t + lapse * (h_next - h_b)
            if l_km == 0.0:
                p = p * math.exp(-_GMR * (h_next - h_b) / t)
            else:
                p = p * (t / t_next) ** (_GMR / lapse)
            t = t_next
    return tuple(bases)


_BASES = _standard_bases()
_Z_BASES = tuple(_R0 * b[0] / (_R0 - b[0]) for b in _BASES)  # geometric, [0] = 0


def _read_upper_rows():
    path = resources.files("rocketjax").joinpath("data", "ussa1976_86_1000km.csv")
    with path.open("r", encoding="ascii", newline="") as f:
        reader = csv.reader(line for line in f if not line.startswith("#"))
        header = next(reader)
        assert header == ["altitude_m", "density_kgpm3", "temperature_k"], header
        rows = [(float(a), float(b), float(c)) for a, b, c in reader]
    return tuple(r[0] for r in rows), tuple(r[1] for r in rows), tuple(r[2] for r in rows)


_UP_Z, _UP_RHO, _UP_T = _read_upper_rows()


def standard_layer(alt_m: float, layer: int) -> tuple[float, float]:
    """(rho [kg/m^3], T_M [K]) of the 1976 standard's layer ``layer`` (0-6) at geometric
    ``alt_m`` (the layer's formula, at any altitude)."""
    h = _R0 * alt_m / (_R0 + alt_m)
    h_b, lapse, t_b, p_b = _BASES[layer]
    t_m = t_b + lapse * (h - h_b)
    if lapse == 0.0:
        p = p_b * math.exp(-_GMR * (h - h_b) / t_b)
    else:
        p = p_b * (t_b / t_m) ** (_GMR / lapse)
    return p * _M0 / (_RSTAR * t_m), t_m


def _row_formula(z: float, za: float, zb: float, ra: float, rb: float, ta: float, tb: float):
    f = (z - za) / (zb - za)
    return ra * (rb / ra) ** f, ta + f * (tb - ta)


def standard_upper_row(alt_m: float, row: int) -> tuple[float, float]:
    """(rho, T) at ``alt_m`` from the 1976 table's interval ``row`` (0..913: 86+row to 87+row km),
    extended past it."""
    return _row_formula(alt_m, _UP_Z[row], _UP_Z[row + 1], _UP_RHO[row], _UP_RHO[row + 1],
                        _UP_T[row], _UP_T[row + 1])


def standard_atmosphere(alt_m: float) -> tuple[float, float]:
    """(rho [kg/m^3], T [K]) of the 1976 standard at geometric ``alt_m`` [m]: T_M below 86 km,
    the kinetic temperature above; no air above 1000 km (T held at its 1000 km value)."""
    if alt_m < _Z_LOWER_TOP:
        return standard_layer(alt_m, max(bisect.bisect_right(_Z_BASES, alt_m) - 1, 0))
    if alt_m >= _Z_UPPER_TOP:
        return 0.0, _UP_T[-1]
    row = min(bisect.bisect_right(_UP_Z, alt_m) - 1, len(_UP_Z) - 2)
    return standard_upper_row(alt_m, row)


# ---------------------------------------------------------------------------------------------
# Node tables (shared by the atmosphere table, cd(Mach) and winds in this module)
# ---------------------------------------------------------------------------------------------


def _as_floats(values) -> tuple[float, ...]:
    return tuple(float(v) for v in values)


def _piece(x: float, nodes) -> int:
    """Number of nodes <= x (0..n)."""
    return bisect.bisect_right(nodes, x)


def _lin(x: float, piece: int, nodes, values) -> float:
    """Piecewise-linear, end-held interpolant of ``piece`` at ``x`` (extended past it)."""
    n = len(nodes)
    if piece <= 0:
        return values[0]
    if piece >= n:
        return values[-1]
    x0, x1 = nodes[piece - 1], nodes[piece]
    return values[piece - 1] + (values[piece] - values[piece - 1]) * ((x - x0) / (x1 - x0))


# ---------------------------------------------------------------------------------------------
# Atmospheres
# ---------------------------------------------------------------------------------------------


class ReferenceAtmosphere:
    """One atmosphere model with its pieces, for the reference integrator.

    Args:
      model: "glenn", "ussa1976" or "table".
      density_scale: multiplies the density.
      altitude_m, density_kgpm3, temperature_k: the rows of a "table" (sequences of floats).
      km_nodes: for "ussa1976", count the 1 km rows above 86 km as breakpoints (each row interval
        its own piece) so that a reference integration restarts at each; False makes 86-1000 km
        one piece.
    """

    def __init__(self, model: str = "glenn", density_scale: float = 1.0, altitude_m=None,
                 density_kgpm3=None, temperature_k=None, km_nodes: bool = True):
        self.model = model
        self.density_scale = float(density_scale)
        self.km_nodes = bool(km_nodes)
        if model == "glenn":
            self.gas_constant = R_GLENN_J_PER_KG_K
            self._breaks = (11000.0, 25000.0)
        elif model == "ussa1976":
            self.gas_constant = R_STANDARD_J_PER_KG_K
            top = _UP_Z if km_nodes else (_Z_LOWER_TOP, _Z_UPPER_TOP)
            self._breaks = tuple(_Z_BASES[1:]) + tuple(top)
        elif model == "table":
            self.gas_constant = R_STANDARD_J_PER_KG_K
            self.altitude_m = _as_floats(altitude_m)
            self.density_kgpm3 = _as_floats(density_kgpm3)
            self.temperature_k = _as_floats(temperature_k)
            self._breaks = self.altitude_m
        else:
            raise ValueError(f"unknown atmosphere model {model!r}")

    @classmethod
    def from_spec(cls, spec, km_nodes: bool = True) -> ReferenceAtmosphere:
        """From a ``sections.AtmosphereSpec`` (or anything with its attributes)."""
        if spec.model == "table":
            return cls("table", spec.density_scale, spec.altitude_m, spec.density_kgpm3,
                       spec.temperature_k, km_nodes)
        return cls(spec.model, spec.density_scale, km_nodes=km_nodes)

    def breakpoints_m(self) -> tuple[float, ...]:
        """Altitudes [m] where the model's formula changes, increasing."""
        return self._breaks

    def piece_of(self, alt_m: float) -> int:
        """Piece of ``alt_m``: the number of breakpoints <= alt_m."""
        return bisect.bisect_right(self._breaks, alt_m)

    def in_piece(self, alt_m: float, piece: int) -> tuple[float, float]:
        """(rho [kg/m^3], T [K]) from the formula of ``piece`` at any ``alt_m`` [m]."""
        s = self.density_scale
        if self.model == "glenn":
            layer = min(max(piece, 0), 2)
            temp_c = (15.04 - 0.00649 * alt_m, -56.46, -131.21 + 0.00299 * alt_m)[layer]
            return s * _glenn_density(alt_m, layer), temp_c + 273.1
        if self.model == "ussa1976":
            if piece < 7:
                rho, t = standard_layer(alt_m, piece)
                return s * rho, t
            last = len(self._breaks)
            if piece >= last:
                return 0.0, _UP_T[-1]
            if self.km_nodes:
                rho, t = standard_upper_row(alt_m, piece - 7)
            else:  # one piece: the row of the altitude, end rows extended
                row = min(max(bisect.bisect_right(_UP_Z, alt_m) - 1, 0), len(_UP_Z) - 2)
                rho, t = standard_upper_row(alt_m, row)
            return s * rho, t
        z, r, t = self.altitude_m, self.density_kgpm3, self.temperature_k
        if piece <= 0:
            return s * r[0], t[0]
        if piece >= len(z):
            return 0.0, t[-1]
        rho, temp = _row_formula(alt_m, z[piece - 1], z[piece], r[piece - 1], r[piece],
                                 t[piece - 1], t[piece])
        return s * rho, temp

    def __call__(self, alt_m: float) -> tuple[float, float]:
        """(rho [kg/m^3], T [K]) at ``alt_m`` [m] (the piece it is in)."""
        return self.in_piece(alt_m, self.piece_of(alt_m))

    def speed_of_sound_mps(self, temperature_k: float) -> float:
        """sqrt(1.4 R T) with the model's R."""
        return math.sqrt(1.4 * self.gas_constant * temperature_k)


# ---------------------------------------------------------------------------------------------
# Drag coefficient
# ---------------------------------------------------------------------------------------------


class ReferenceDrag:
    """cd(Mach), linear between nodes, end values held, times ``cd_scale``; or a constant cd."""

    def __init__(self, mach=None, cd=None, cd_scale: float = 1.0, constant_cd: float | None = None):
        self.cd_scale = float(cd_scale)
        self.constant_cd = None if constant_cd is None else float(constant_cd)
        self.mach = _as_floats(mach) if mach is not None else ()
        self.cd = _as_floats(cd) if cd is not None else ()
        if self.constant_cd is None and len(self.mach) < 2:
            raise ValueError("a cd table needs at least two nodes (or give constant_cd)")

    def breakpoints_mach(self) -> tuple[float, ...]:
        """Mach numbers where cd(Mach) has a kink."""
        return self.mach

    def piece_of(self, mach: float) -> int:
        return _piece(mach, self.mach)

    def in_piece(self, mach: float, piece: int) -> float:
        """cd from the formula of ``piece`` (0..n) at any Mach number."""
        if self.constant_cd is not None:
            return self.cd_scale * self.constant_cd
        return self.cd_scale * _lin(mach, piece, self.mach, self.cd)

    def __call__(self, mach: float) -> float:
        return self.in_piece(mach, self.piece_of(mach))


# ---------------------------------------------------------------------------------------------
# Winds
# ---------------------------------------------------------------------------------------------


class ReferenceWind:
    """A wind profile (one ensemble member), scaled and turned.

    Args:
      altitude_m: (n,) node altitudes [m], increasing.
      east_mps, north_mps: (n,) components of one profile, or (m, n) nested sequences of an
        ensemble [m/s].
      member: the ensemble member flown (0 for a single profile).
      scale: multiplies both components.
      direction_deg: turns the vector clockwise seen from above [deg].
    """

    def __init__(self, altitude_m, east_mps, north_mps, member: int = 0, scale: float = 1.0,
                 direction_deg: float = 0.0):
        self.altitude_m = _as_floats(altitude_m)
        east, north = list(east_mps), list(north_mps)
        if east and hasattr(east[0], "__len__"):
            east, north = east[member], north[member]
        elif member != 0:
            raise ValueError("a single profile has only member 0")
        self.east_mps = _as_floats(east)
        self.north_mps = _as_floats(north)
        self.scale = float(scale)
        th = math.radians(float(direction_deg))
        self._c, self._s = math.cos(th), math.sin(th)

    @classmethod
    def from_spec(cls, spec, member: int = 0, scale: float = 1.0,
                  direction_deg: float = 0.0) -> ReferenceWind:
        """From a ``sections.WindSpec`` (or anything with its attributes)."""
        return cls(spec.altitude_m, spec.east_mps.tolist(), spec.north_mps.tolist(), member,
                   scale, direction_deg)

    def breakpoints_m(self) -> tuple[float, ...]:
        return self.altitude_m

    def piece_of(self, alt_m: float) -> int:
        return _piece(alt_m, self.altitude_m)

    def in_piece(self, alt_m: float, piece: int) -> tuple[float, float]:
        """(east, north) [m/s] from the formula of ``piece`` (0..n) at any altitude."""
        e = _lin(alt_m, piece, self.altitude_m, self.east_mps)
        n = _lin(alt_m, piece, self.altitude_m, self.north_mps)
        return (self.scale * (e * self._c + n * self._s),
                self.scale * (-e * self._s + n * self._c))

    def __call__(self, alt_m: float) -> tuple[float, float]:
        return self.in_piece(alt_m, self.piece_of(alt_m))


def breakpoints_m(atmosphere: ReferenceAtmosphere | None = None,
                  wind: ReferenceWind | None = None) -> tuple[float, ...]:
    """Every altitude [m] where the air's formulas change: the atmosphere's breakpoints (layer
    bases, the 1976 join, its rows, a table's rows) and the wind nodes; sorted, without
    duplicates. The reference integrator restarts at each crossing."""
    out = set()
    if atmosphere is not None:
        out.update(atmosphere.breakpoints_m())
    if wind is not None:
        out.update(wind.breakpoints_m())
    return tuple(sorted(out))
