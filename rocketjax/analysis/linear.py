"""Linear covariance of the landing point: Sigma_landing = J Sigma J^T.

J (2 x k) holds the derivatives of the landing point's local (east, north) [km] with respect to the
k dispersed inputs (exact, forward mode through ``flight.fly``), taken in the tangent plane of the
landing point, where it agrees with the azimuthal equidistant map to first order. Sigma is the
covariance of the inputs as the Monte Carlo sampler draws them (``dispersion.input_covariance``:
the Pearson covariance of the Gaussian-copula draws, uniform inputs included), so the linear and
Monte Carlo footprints describe the same input distribution.

The variance budget splits trace(Sigma_landing) = sum_ij Sigma_ij (J_i . J_j) by input: input i gets
its own term Sigma_ii |J_i|^2 plus half of every cross term with another input (the pair's two
symmetric terms are split evenly), so the shares sum to 1 and a negatively correlated pair can give
a negative share. The formulas are written out in docs/numerics.md.
"""

from __future__ import annotations

import math
import time
from functools import cache
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from rocketjax.analysis import dispersion
from rocketjax.analysis.dispersion import STATUS_NAMES
from rocketjax.analysis.footprint_stats import ellipses, gaussian_radial_quantiles
from rocketjax.core.common import DEG, R_EARTH_KM, is_landed
from rocketjax.core.inputs import with_inputs
from rocketjax.core.params import SolverConfig, body_names
from rocketjax.solver.flight import as_params, fly

__all__ = [
    "LandingCovariance",
    "east_north_jacobian_km",
    "landing_covariance",
    "variance_budget",
    "budget_summary",
    "linear_footprint",
]


class LandingCovariance(NamedTuple):
    """The linear landing covariance of k dispersed inputs (NumPy arrays, km and input units)."""

    names: tuple  # the k dispersed inputs, in the scenario's order
    jacobian_en_km: np.ndarray  # (2, k) d(east, north) / d input [km per input unit]
    input_std: np.ndarray  # (k,) standard deviations of the inputs as drawn
    input_covariance: np.ndarray  # (k, k) covariance of the inputs as drawn
    cov_en_km2: np.ndarray  # (2, 2) J Sigma J^T [km^2]
    contribution_km2: np.ndarray  # (k,) each input's part of trace(cov_en_km2) [km^2]


def east_north_jacobian_km(jac, outputs, landing_lat_deg, earth: str = "sphere") -> np.ndarray:
    """(2, n) derivatives of the landing point in local east/north [km] from the landing
    latitude and longitude rows of ``jac`` (rows named by ``outputs``, per input unit).

    The tangent plane at the landing point, where the azimuthal equidistant map about it is an
    isometry: the sphere's radius on "sphere"; on "wgs84" the ellipsoid's radii of curvature at
    the geodetic latitude (east = N cos(lat) dlon, north = M dlat), the metric of the footprint
    statistics' map on the ellipsoid.
    """
    outputs = tuple(outputs)
    jac = np.asarray(jac)
    dlat = jac[outputs.index("landing_lat_deg")]
    dlon = jac[outputs.index("landing_lon_deg")]
    if earth == "wgs84":
        from rocketjax.model.geodesy import radii_of_curvature_m
        m_m, n_m = radii_of_curvature_m(landing_lat_deg, "wgs84")
        return np.stack([dlon * n_m / 1e3 * DEG * math.cos(landing_lat_deg * DEG),
                         dlat * m_m / 1e3 * DEG])
    km_per_deg = R_EARTH_KM * DEG
    return np.stack([dlon * km_per_deg * math.cos(landing_lat_deg * DEG), dlat * km_per_deg])


def landing_covariance(jac_en_km, spec, names=None) -> LandingCovariance:
    """J Sigma J^T for the dispersion ``spec`` and the (2, k) east/north Jacobian ``jac_en_km``.

    Args:
      jac_en_km: (2, k) columns in the order of ``names``.
      spec: the scenario's ``DispersionSpec``.
      names: the dispersed inputs of the columns (default: all of ``spec``, in its order).
    """
    all_names = spec.names()
    names = all_names if names is None else tuple(names)
    idx = [all_names.index(n) for n in names]
    j = np.asarray(jac_en_km, np.float64)
    sig = dispersion.input_covariance(spec)[np.ix_(idx, idx)]
    std = dispersion.input_std(spec)[idx]
    return LandingCovariance(tuple(names), j, std, sig, j @ sig @ j.T, _contributions(j, sig)[0])


def _contributions(jac_en, sigma):
    """(k,) parts of trace(J Sigma J^T): row i of sum_j Sigma_ij J_i . J_j; and J^T J."""
    g = jac_en.T @ jac_en  # (k, k): J_i . J_j
    return np.sum(sigma * g, axis=1), g


def variance_budget(jac_en, sigma, names) -> list[dict]:
    """Per-input share of trace(J Sigma J^T); cross terms split evenly (module docstring).

    Returns a list of ``{input, share, variance_km2, sigma_alone_km}`` in input order:
    ``variance_km2`` the input's part of the trace, ``sigma_alone_km`` the landing one-sigma
    (root trace) that the input alone would cause.
    """
    sigma = np.asarray(sigma)
    parts, g = _contributions(np.asarray(jac_en), sigma)
    total = float(parts.sum())
    return [{"input": name, "share": float(parts[i] / total) if total > 0 else None,
             "variance_km2": float(parts[i]),
             "sigma_alone_km": float(math.sqrt(max(sigma[i, i] * g[i, i], 0.0)))}
            for i, name in enumerate(names)]


def budget_summary(lc: LandingCovariance) -> dict:
    """The variance budget of ``rocketjax sensitivity``: the landing covariance and, per input,
    its one-sigma shift of the landing point and its share of the trace.

    Returns:
      dict: ``cov_en_km2`` (2x2), ``sigma_east_km``, ``sigma_north_km``, ``total_variance_km2``,
      and ``inputs``: a list of ``{name, sigma, east_km, north_km, variance_km2, share}``
      (east_km/north_km: the landing shift of a one-sigma change of that input alone).
    """
    cov, j, std = lc.cov_en_km2, lc.jacobian_en_km, lc.input_std
    total = float(np.trace(cov))
    rows = [{"name": name,
             "sigma": float(std[i]),
             "east_km": float(j[0, i] * std[i]),
             "north_km": float(j[1, i] * std[i]),
             "variance_km2": float(lc.contribution_km2[i]),
             "share": float(lc.contribution_km2[i] / total) if total > 0 else math.nan}
            for i, name in enumerate(lc.names)]
    return {
        "cov_en_km2": cov.tolist(),
        "sigma_east_km": math.sqrt(max(cov[0, 0], 0.0)),
        "sigma_north_km": math.sqrt(max(cov[1, 1], 0.0)),
        "total_variance_km2": total,
        "inputs": rows,
    }


@cache
def _landing_jacobian_fn(names: tuple, cfg: SolverConfig, bodies: bool = False):
    """jacfwd of the landing (lat, lon) at the inputs ``names``; with ``bodies`` each spent
    stage's landing (lat, lon) follows as rows 2 b, 2 b + 1 (b from 1: the derivatives flow
    through its separation state)."""
    def f(x, base):
        p, _ = with_inputs(base, {k: x[i] for i, k in enumerate(names)}, cfg.model)
        s = fly(p, cfg, early_exit=True, stage_loop=True, bodies=bodies)
        rows = [s.landing_lat_deg, s.landing_lon_deg]
        if bodies:
            for b in s.bodies[1:]:
                rows += [b.landing_lat_deg, b.landing_lon_deg]
        return jnp.stack(rows), s

    return jax.jit(jax.jacfwd(f, has_aux=True))


def _gaussian(jac_lat_lon, lat0, lon0, spec, earth) -> dict:
    """The linear footprint's Gaussian from the (2, k) landing (lat, lon) Jacobian at (lat0,
    lon0): ``cov_en_km2``, ``ellipses``, ``cep50_km``/``r90_km``/``r95_km``, the east/north
    Jacobian and the variance budget."""
    lc = landing_covariance(east_north_jacobian_km(jac_lat_lon, ("landing_lat_deg",
                                                                 "landing_lon_deg"),
                                                   lat0, earth), spec)
    cov = lc.cov_en_km2
    cep = gaussian_radial_quantiles(cov)
    return {"cov_en_km2": cov.tolist(), "ellipses": ellipses(cov), "cep50_km": cep[0],
            "r90_km": cep[1], "r95_km": cep[2], "jacobian_en_km": lc.jacobian_en_km.tolist(),
            "variance_budget": variance_budget(lc.jacobian_en_km, lc.input_covariance,
                                               spec.names())}


def _body_linear(jac, s, b, spec, earth) -> dict:
    """Spent body ``b``'s (>= 1) linear footprint from rows 2 b, 2 b + 1 of ``jac``."""
    body = s.bodies[b]
    st = int(body.status)
    j = jac[2 * b:2 * b + 2]
    if not is_landed(st) or not np.all(np.isfinite(j)):
        return {"status": STATUS_NAMES[st], "error": "the mean-input flight of this body did "
                "not land; no linear footprint"}
    lat0, lon0 = float(body.landing_lat_deg), float(body.landing_lon_deg)
    return {"status": STATUS_NAMES[st], "mean_lat_deg": lat0, "mean_lon_deg": lon0,
            "range_km": float(body.range_km), "flight_time_s": float(body.flight_time_s),
            "impact_speed_mps": float(body.impact_speed_mps),
            **_gaussian(j, lat0, lon0, spec, earth)}


def linear_footprint(scenario, cfg: SolverConfig | None = None, bodies: bool = False) -> dict:
    """Linear-covariance footprint: one forward-mode Jacobian at the mean inputs.

    The mean inputs are the nominal values of the normal inputs and the midpoints of the uniform
    ones; the footprint exists when that flight lands (:func:`common.is_landed`). Only the
    differentiable entries count (``dispersion.linear_entries``): an ensemble member drawn by
    ``wind_member`` is left out and the flight flies member 0 (named in ``excluded_inputs``).

    Returns:
      dict with ``status`` (of the mean-input flight), ``mean_lat_deg``, ``mean_lon_deg`` (its
      landing point), ``range_km``, ``flight_time_s``, ``apogee_km``, ``cov_en_km2``,
      ``ellipses``, ``cep50_km``/``r90_km``/``r95_km`` (of the Gaussian), ``inputs``,
      ``excluded_inputs``, ``input_mean``, ``input_covariance``, ``jacobian_en_km`` (2 x k, km
      per input unit; rows east, north), ``variance_budget``, ``seconds``. When the flight does
      not land (or nothing differentiable is dispersed), only ``status``, ``error`` and
      ``excluded_inputs``. With ``bodies`` (and spent stages in the model) also a private
      ``_bodies``: each spent stage's linear footprint in ``params.body_names`` order (the
      Jacobian of its own landing point: ``status``, ``mean_lat_deg``, ``mean_lon_deg``,
      ``range_km``, ``flight_time_s``, ``impact_speed_mps``, ``cov_en_km2``, ``ellipses``,
      ``cep50_km``/``r90_km``/``r95_km``, ``jacobian_en_km``, ``variance_budget``; or ``status``
      and ``error``), whatever the payload's flight did; the caller pops it.
    """
    spec = dispersion.linear_entries(scenario.dispersion)
    excluded = [n for n in scenario.dispersion.names() if n not in spec.names()]
    cfg = scenario.solver if cfg is None else cfg
    names = spec.names()
    if not names:
        return {"status": None, "error": "no differentiable dispersed inputs" + (
            f" ({', '.join(excluded)} left out)" if excluded else ""),
            "excluded_inputs": excluded}
    mean = dispersion.input_mean(spec, scenario.params())
    base = as_params(with_inputs(scenario.params(), mean, scenario.solver.model)[0])
    x0 = jnp.array([mean[k] for k in names], jnp.float64)
    t0 = time.perf_counter()
    spent = bool(bodies) and len(body_names(cfg.model)) > 1
    jac, s = _landing_jacobian_fn(tuple(names), cfg, spent)(x0, base)
    jac = np.asarray(jac)
    dt = time.perf_counter() - t0
    extra = ({"_bodies": [_body_linear(jac, s, b, spec, cfg.model.earth)
                          for b in range(1, len(s.bodies))]} if spent else {})
    jac = jac[:2]
    st = int(s.status)
    if not is_landed(st) or not np.all(np.isfinite(jac)):
        return {"status": STATUS_NAMES[st], "error": "the mean-input flight did not land; "
                "no linear footprint", "excluded_inputs": excluded, **extra}
    lat0, lon0 = float(s.landing_lat_deg), float(s.landing_lon_deg)
    lc = landing_covariance(east_north_jacobian_km(jac, ("landing_lat_deg", "landing_lon_deg"),
                                                   lat0, cfg.model.earth), spec)
    cov = lc.cov_en_km2
    cep = gaussian_radial_quantiles(cov)
    return {
        "status": STATUS_NAMES[st],
        "mean_lat_deg": lat0,
        "mean_lon_deg": lon0,
        "range_km": float(s.range_km),
        "flight_time_s": float(s.flight_time_s),
        "apogee_km": float(s.apogee_km),
        "cov_en_km2": cov.tolist(),
        "ellipses": ellipses(cov),
        "cep50_km": cep[0],
        "r90_km": cep[1],
        "r95_km": cep[2],
        "inputs": list(names),
        "excluded_inputs": excluded,
        "input_mean": [mean[k] for k in names],
        "input_covariance": lc.input_covariance.tolist(),
        "jacobian_en_km": lc.jacobian_en_km.tolist(),
        "variance_budget": variance_budget(lc.jacobian_en_km, lc.input_covariance, names),
        "seconds": dt,
        **extra,
    }
