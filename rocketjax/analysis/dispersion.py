"""Dispersed inputs for Monte Carlo runs: per-sample draws, validity, and the input covariance.

Each dispersed key of the scenario's ``[dispersion]`` (``inputs.DispersionSpec``) is normal or
uniform, correlated through a Gaussian copula. Sample ``i`` depends only on ``(seed, i)`` (its
normals come from ``jax.random.fold_in(PRNGKey(seed), i)``, drawn by one compiled function in
aligned blocks of ``SAMPLE_BLOCK``), so the values are bit-identical whatever the chunking or the
device count. Periodic angles are wrapped; a sample outside a key's physical range, or with
``fuel_mass_kg >= initial_mass_kg``, is flagged by :func:`valid_mask` and keeps its row with
status ``INVALID_INPUT``. The model: docs/numerics.md, "Monte Carlo draws".
"""


from __future__ import annotations

import dataclasses
import math
from functools import cache

import jax
import jax.numpy as jnp
import numpy as np
from jax.scipy.special import ndtr

from rocketjax.core.common import wrap_180_deg, wrap_360_deg
from rocketjax.core.params import FlightParams, input_value
from rocketjax.scenario.ranges import DispersionSpec, drawn_range
from rocketjax.solver import integrator

__all__ = [
    "INVALID_INPUT",
    "STATUS_NAMES",
    "SAMPLE_BLOCK",
    "sample_inputs",
    "valid_mask",
    "input_mean",
    "input_std",
    "input_covariance",
    "copula_correlation",
]

INVALID_INPUT = -1  # status of a sample whose drawn inputs are outside their physical range
STATUS_NAMES = {**integrator.STATUS_NAMES, INVALID_INPUT: "invalid_input"}

# Draws are computed in aligned blocks of this many samples (one compiled shape). Part of what
# fixes the sample values, so not a performance setting like dispatch.LANES_PER_DEVICE.
SAMPLE_BLOCK = 1024


def _wrap_codes(names):
    """Per key: 0 no wrapping, 1 azimuth (mod 360), 2 longitude (into [-180, 180))."""
    return tuple(1 if n == "azimuth_deg" else 2 if n == "longitude_deg" else 0 for n in names)


@cache
def _block_fn(kinds, wraps):
    """Jitted (seed key, block index, loc, scale, chol) -> (SAMPLE_BLOCK, k) values flown."""
    k = len(kinds)

    def draw(key, block, loc, scale, chol):
        idx = block * SAMPLE_BLOCK + jnp.arange(SAMPLE_BLOCK, dtype=jnp.uint32)

        def one(i):
            return jax.random.normal(jax.random.fold_in(key, i), (k,), dtype=jnp.float64)

        eps = jax.vmap(one)(idx)  # (B, k)
        z = eps @ chol.T  # row i: L eps_i
        cols = []
        for j, (kind, wrap) in enumerate(zip(kinds, wraps)):
            if kind == "normal":
                x = loc[j] + scale[j] * z[:, j]
            elif kind == "uniform":  # loc = low, scale = high - low
                x = loc[j] + scale[j] * ndtr(z[:, j])
            else:  # an ensemble member: loc = 0, scale = the number of members
                x = jnp.clip(jnp.floor(scale[j] * ndtr(z[:, j])), 0.0, scale[j] - 1.0)
            if wrap == 1:
                x = jnp.where((x < 0.0) | (x > 360.0), wrap_360_deg(x), x)
            elif wrap == 2:
                x = jnp.where((x < -180.0) | (x > 360.0), wrap_180_deg(x), x)
            cols.append(x)
        return jnp.stack(cols, axis=1)

    return jax.jit(draw)


def _spec_arrays(spec: DispersionSpec, base: FlightParams):
    loc, scale = [], []
    for e in spec.entries:
        if e.kind == "normal":
            loc.append(input_value(base, e.name, spec.stage_names, spec.parachute_names))
            scale.append(float(e.sigma))
        else:
            loc.append(float(e.low))
            scale.append(float(e.high) - float(e.low))
    chol = np.linalg.cholesky(spec.correlation_matrix()) if spec.entries else np.zeros((0, 0))
    return np.array(loc, np.float64), np.array(scale, np.float64), np.asarray(chol, np.float64)


def sample_inputs(spec: DispersionSpec, base: FlightParams, key_seed: int, start: int,
                  count: int) -> dict[str, np.ndarray]:
    """Values flown of every dispersed key for samples ``start .. start + count - 1``.

    Args:
      spec: the scenario's dispersion.
      base: nominal ``FlightParams`` (the means of the normal entries).
      key_seed: the run's seed (``jax.random.PRNGKey(key_seed)``), a non-negative int.
      start: first sample index (>= 0).
      count: number of samples (>= 0).
    Returns:
      dict name -> (count,) float64 NumPy array, in ``spec.entries`` order; absolute values, angles
      wrapped (module docstring). Values may be outside their physical range (see
      :func:`valid_mask`).
    """
    start, count = int(start), int(count)
    if start < 0 or count < 0:
        raise ValueError("start and count must be non-negative")
    if start + count > 2**32:
        raise ValueError("sample indices must be below 2**32")
    names = spec.names()
    if count == 0:
        return {n: np.zeros(0, np.float64) for n in names}
    if not names:
        return {}
    kinds = tuple(e.kind for e in spec.entries)
    fn = _block_fn(kinds, _wrap_codes(names))
    loc, scale, chol = _spec_arrays(spec, base)
    key = jax.random.PRNGKey(key_seed)
    b0, b1 = start // SAMPLE_BLOCK, (start + count - 1) // SAMPLE_BLOCK
    blocks = [np.asarray(fn(key, np.uint32(b), loc, scale, chol)) for b in range(b0, b1 + 1)]
    vals = np.concatenate(blocks, axis=0)
    off = start - b0 * SAMPLE_BLOCK
    vals = vals[off:off + count]
    return {n: np.ascontiguousarray(vals[:, j]) for j, n in enumerate(names)}


def valid_mask(values: dict[str, np.ndarray], base: FlightParams) -> np.ndarray:
    """True where a sample's inputs are all finite and inside their physical ranges.

    Checks every key in ``values`` against its range (``ranges.drawn_range``: the scenario
    ranges, and for the vehicle inputs a mass >= 0, a propellant mass, scale or rail length > 0,
    a delay >= 0), when either mass is in ``values``, ``fuel_mass_kg < initial_mass_kg``, and
    with a wind profile the lift-off rule (the launch velocity relative to the wind at the launch
    altitude at least 1 m/s and not below the horizontal) where the thrust follows the
    air-relative velocity at t = 0 (no rail, no guidance table covering t = 0). Keys not in
    ``values`` take ``base``.

    Returns:
      (n,) bool array (n from the first array of ``values``; ``values`` must not be empty).
    """
    n = len(next(iter(values.values())))
    ok = np.ones(n, bool)
    for name, x in values.items():
        x = np.asarray(x, np.float64)
        ok &= np.isfinite(x)
        rng = drawn_range(name)
        with np.errstate(invalid="ignore"):
            if rng.low is not None:
                ok &= (x >= rng.low) if rng.low_closed else (x > rng.low)
            if rng.high is not None:
                ok &= (x <= rng.high) if rng.high_closed else (x < rng.high)
    if "fuel_mass_kg" in values or "initial_mass_kg" in values:
        fuel = np.asarray(values.get("fuel_mass_kg", base.fuel_mass_kg), np.float64)
        m0 = np.asarray(values.get("initial_mass_kg", base.initial_mass_kg), np.float64)
        with np.errstate(invalid="ignore"):
            ok &= fuel < m0
    if (np.size(base.wind_altitude_m) and any(k in values for k in _LIFTOFF_KEYS)
            and _thrust_follows_air_at_launch(base)):
        ok &= ~_liftoff_invalid(values, base, n)
    return ok


def _thrust_follows_air_at_launch(base) -> bool:
    """No rail and no guidance table covering t = 0 (then the lift-off rule applies)."""
    if float(base.rail_length_m) > 0.0:
        return False
    g = np.asarray(base.guidance_time_s, np.float64)
    return not (g.size and g[0] <= 0.0 < g[-1])


_LIFTOFF_KEYS = ("speed_mps", "azimuth_deg", "elevation_deg", "altitude_m", "wind_scale",
                 "wind_direction_deg", "wind_member")


def _liftoff_invalid(values, base, n):
    """True where a sample's launch velocity relative to the wind breaks the lift-off rule."""
    from rocketjax.scenario.sections import liftoff_invalid

    def col(k):
        return np.broadcast_to(np.asarray(values.get(k, getattr(base, k)), np.float64), (n,))

    z = np.asarray(base.wind_altitude_m, np.float64)
    east = np.asarray(base.wind_east_mps, np.float64).reshape(-1, z.shape[-1])
    north = np.asarray(base.wind_north_mps, np.float64).reshape(-1, z.shape[-1])
    member = np.clip(np.nan_to_num(col("wind_member")).astype(int), 0, east.shape[0] - 1)
    alt = col("altitude_m")
    we, wn = np.empty(n), np.empty(n)
    for k in np.unique(member):  # one interpolation per member flown, not per sample
        sel = member == k
        we[sel] = np.interp(alt[sel], z, east[k])
        wn[sel] = np.interp(alt[sel], z, north[k])
    th = np.radians(col("wind_direction_deg"))
    sc = col("wind_scale")
    we, wn = sc * (we * np.cos(th) + wn * np.sin(th)), sc * (wn * np.cos(th) - we * np.sin(th))
    return liftoff_invalid(col("speed_mps"), col("azimuth_deg"), col("elevation_deg"), we, wn)


def input_mean(spec: DispersionSpec, base: FlightParams) -> dict[str, float]:
    """The mean of each dispersed input: the nominal value (normal) or the midpoint (uniform).
    An ensemble member (kind "member") has no mean: linear-covariance results fly member 0 and
    leave it out (``linear_entries``)."""
    names = (spec.stage_names, spec.parachute_names)
    return {e.name: input_value(base, e.name, *names) if e.kind == "normal"
            else 0.5 * (float(e.low) + float(e.high)) for e in linear_entries(spec).entries}


def linear_entries(spec: DispersionSpec) -> DispersionSpec:
    """The dispersion without its ensemble-member entry: what a linear-covariance result can use
    (a member index has no derivative; those results fly member 0)."""
    keep = tuple(e for e in spec.entries if e.kind != "member")
    names = {e.name for e in keep}
    return dataclasses.replace(spec, entries=keep, correlation=tuple(
        c for c in spec.correlation if c[0] in names and c[1] in names))


def copula_correlation(kind_a: str, kind_b: str, rho: float) -> float:
    """Pearson correlation of two inputs whose latent Gaussian-copula correlation is ``rho``.

    normal-normal: rho; normal-uniform: rho sqrt(3 / pi); uniform-uniform: (6 / pi) asin(rho / 2).
    """
    if kind_a == "normal" and kind_b == "normal":
        return float(rho)
    if kind_a == "uniform" and kind_b == "uniform":
        return 6.0 / math.pi * math.asin(rho / 2.0)
    return float(rho) * math.sqrt(3.0 / math.pi)


def input_std(spec: DispersionSpec) -> np.ndarray:
    """(k,) standard deviations of the dispersed inputs in ``spec.entries`` order: a normal's
    ``sigma``, a uniform's ``(high - low) / sqrt(12)``."""
    return np.array([e.sigma if e.kind == "normal" else (e.high - e.low) / math.sqrt(12.0)
                     for e in spec.entries], np.float64)


def input_covariance(spec: DispersionSpec) -> np.ndarray:
    """Covariance of the dispersed inputs as drawn, Sigma = D C D, in ``spec.entries`` order.

    D holds the standard deviations (:func:`input_std`). C is the Pearson correlation matrix the
    copula actually produces (:func:`copula_correlation`): equal to the scenario's correlation for
    normal pairs, slightly smaller in magnitude when a uniform is involved. This is the input
    covariance of every linear-covariance result (``rocketjax.linear``). Units: those of the keys,
    squared.
    """
    entries = spec.entries
    d = input_std(spec)
    c = np.eye(len(entries))
    index = {e.name: i for i, e in enumerate(entries)}
    for a, b, rho in spec.correlation:
        i, j = index[a], index[b]
        c[i, j] = c[j, i] = copula_correlation(entries[i].kind, entries[j].kind, rho)
    return d[:, None] * c * d[None, :]
