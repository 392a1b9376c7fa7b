"""Landing footprints, statistics: the Monte Carlo statistics of the landed samples.

:func:`mc_statistics` gives the mean landing point, the (east, north) covariance about it in the
azimuthal equidistant map, the 1, 2, 3-sigma ellipses, the CEP50/R90/R95 radii, bootstrap
intervals of the semi-axes and percentiles of apogee, maximum q, flight time and range
(docs/numerics.md, "Footprint statistics"); :func:`linear_vs_mc` compares a linear footprint
(``rocketjax.linear``) with them.

The map is the local azimuthal equidistant projection about the mean: on the sphere
(``common.to_east_north_km``, geocentric latitudes) for ``earth="sphere"``, on the WGS 84
ellipsoid (``geodesy_host``, geographiclib's geodesics, geodetic latitudes) for ``earth="wgs84"``
(:func:`local_map`).
"""


from __future__ import annotations

import math

import numpy as np

from rocketjax.analysis.dispersion import STATUS_NAMES
from rocketjax.core.common import DEG, from_east_north_km, is_landed, to_east_north_km
from rocketjax.solver.integrator import FLYING

__all__ = [
    "SIGMAS",
    "CHI2_PROBABILITIES",
    "BOOTSTRAP_RESAMPLES",
    "BOOTSTRAP_SEED",
    "PERCENTILES",
    "status_counts",
    "mean_point",
    "local_map",
    "ellipse_axes",
    "ellipses",
    "ellipse_ring",
    "radial_quantiles",
    "gaussian_radial_quantiles",
    "bootstrap_axes",
    "ellipse_containment",
    "CONTAINMENT_WARN_POINTS",
    "CONTAINMENT_WARN_SIGMA",
    "PERCENTILE_KEYS",
    "BODY_PERCENTILE_KEYS",
    "percentiles_of",
    "mc_statistics",
    "linear_vs_mc",
    "SUBSAMPLE_MAX",
    "BeyondSubsample",
]

SIGMAS = (1, 2, 3)
# 2-D chi-square: P(r^2 <= k^2) = 1 - exp(-k^2 / 2)
CHI2_PROBABILITIES = {k: round(1.0 - math.exp(-0.5 * k * k), 6) for k in SIGMAS}
# The containment report warns when an ellipse's empirical share of the landed samples differs
# from its nominal probability by more than this many percentage points.
CONTAINMENT_WARN_POINTS = 5.0
# ... and by more than this many binomial standard errors (fewer samples: not their noise).
CONTAINMENT_WARN_SIGMA = 3.0
BOOTSTRAP_RESAMPLES = 200
BOOTSTRAP_SEED = 20240611
PERCENTILES = (5, 50, 95)
# A run keeps the per-sample outputs of its first SUBSAMPLE_MAX samples in memory; beyond them only
# sums are kept (BeyondSubsample), so memory stays bounded for any number of samples.
SUBSAMPLE_MAX = 10_000_000


class BeyondSubsample:
    """Running sums over the samples after the first ``SUBSAMPLE_MAX`` (memory bounded for any
    number of samples): the status counts, and for the landed samples the sum of the landing unit
    vectors (the mean point, exactly) and the first and second moments of their (east, north) in
    the azimuthal equidistant map about ``centre`` (the covariance; ``earth`` as in
    :func:`local_map`)."""

    def __init__(self, centre, earth: str = "sphere"):
        self.centre = (float(centre[0]), float(centre[1]))
        self.earth = earth
        self.n = 0
        self.counts = np.zeros(0, np.int64)  # by status code + 1 (INVALID_INPUT is -1)
        self.xyz = np.zeros(3)
        self.n_landed = 0
        self.moments = np.zeros(5)  # sums of e, n, e e, n n, e n [km, km^2]

    def add(self, outputs: dict) -> None:
        status = np.asarray(outputs["status"])
        self.n += len(status)
        c = np.bincount(status.astype(np.int64) + 1)
        if len(c) > len(self.counts):
            self.counts = np.pad(self.counts, (0, len(c) - len(self.counts)))
        self.counts[:len(c)] += c
        landed = is_landed(status)
        lat = np.asarray(outputs["landing_lat_deg"])[landed] * DEG
        lon = np.asarray(outputs["landing_lon_deg"])[landed] * DEG
        self.n_landed += int(landed.sum())
        self.xyz += [np.sum(np.cos(lat) * np.cos(lon)), np.sum(np.cos(lat) * np.sin(lon)),
                     np.sum(np.sin(lat))]
        e, n = local_map(self.earth)[0](lat / DEG, lon / DEG, *self.centre)
        self.moments += [e.sum(), n.sum(), (e * e).sum(), (n * n).sum(), (e * n).sum()]

    def count_of(self, code: int) -> int:
        i = int(code) + 1
        return int(self.counts[i]) if 0 <= i < len(self.counts) else 0


def status_counts(status: np.ndarray) -> dict[str, int]:
    """Count of every final status name, zeros included ("flying" never ends a flight: a flight
    that uses up the integrator's iteration budget ends as "step_limit")."""
    status = np.asarray(status)
    return {name: int(np.count_nonzero(status == code)) for code, name in STATUS_NAMES.items()
            if code != FLYING}


def mean_point(lat_deg, lon_deg) -> tuple[float, float]:
    """Mean point on the sphere: the normalised mean of the unit vectors (lat, lon) [deg]."""
    lat, lon = np.asarray(lat_deg) * DEG, np.asarray(lon_deg) * DEG
    x = np.mean(np.cos(lat) * np.cos(lon))
    y = np.mean(np.cos(lat) * np.sin(lon))
    z = np.mean(np.sin(lat))
    lat0 = math.degrees(math.atan2(z, math.hypot(x, y)))
    return float(lat0), float(math.degrees(math.atan2(y, x)))


def local_map(earth: str = "sphere"):
    """(to_east_north_km, from_east_north_km, mean_point) of the footprint's local map: the
    azimuthal equidistant projection on the sphere (``common``) or, for ``"wgs84"``, on the WGS 84
    ellipsoid (``geodesy_host``: geodetic latitudes, geographiclib's geodesics). Each takes and
    returns degrees and km as :func:`common.to_east_north_km` does."""
    if earth == "wgs84":
        from rocketjax.analysis import geodesy_host
        return (geodesy_host.to_east_north_km, geodesy_host.from_east_north_km,
                geodesy_host.mean_point)
    if earth != "sphere":
        raise ValueError(f"earth must be 'sphere' or 'wgs84', got {earth!r}")
    return to_east_north_km, from_east_north_km, mean_point


def ellipse_axes(cov) -> tuple[float, float, float]:
    """(1-sigma semi-major [km], semi-minor [km], orientation [deg]) of a 2x2 (east, north) cov.

    Orientation: the major axis, clockwise from north, in [0, 180).
    """
    cov = np.asarray(cov, np.float64)
    w, v = np.linalg.eigh(0.5 * (cov + cov.T))
    w = np.clip(w, 0.0, None)
    e, n = v[0, 1], v[1, 1]  # eigenvector of the largest eigenvalue
    orient = math.degrees(math.atan2(e, n)) % 180.0
    if orient >= 180.0 - 1e-12:
        orient = 0.0
    return float(math.sqrt(w[1])), float(math.sqrt(w[0])), float(orient)


def ellipses(cov) -> list[dict]:
    """The 1, 2, 3-sigma ellipses of a 2x2 (east, north) covariance [km^2]."""
    a, b, o = ellipse_axes(cov)
    return [{"sigma": k, "probability": CHI2_PROBABILITIES[k], "semi_major_km": k * a,
             "semi_minor_km": k * b, "orientation_deg": o} for k in SIGMAS]


def ellipse_ring(cov, k, lat0_deg, lon0_deg, n_points: int = 145, earth: str = "sphere"):
    """Closed (lat, lon) ring [deg] of the k-sigma ellipse of a 2x2 (east, north) covariance
    [km^2] about (lat0, lon0), mapped back through the azimuthal equidistant projection (on the
    sphere or the WGS 84 ellipsoid: ``earth``, :func:`local_map`)."""
    cov = np.asarray(cov, np.float64)
    w, v = np.linalg.eigh(0.5 * (cov + cov.T))
    w = np.sqrt(np.clip(w, 0.0, None))
    t = np.linspace(0.0, 2 * math.pi, n_points)
    pts = k * (np.outer(np.cos(t), w[1] * v[:, 1]) + np.outer(np.sin(t), w[0] * v[:, 0]))
    return local_map(earth)[1](pts[:, 0], pts[:, 1], lat0_deg, lon0_deg)


def radial_quantiles(east_km, north_km) -> dict:
    """Empirical ``cep50_km``, ``r90_km``, ``r95_km`` of the distances from the origin."""
    r = np.hypot(np.asarray(east_km), np.asarray(north_km))
    q = np.quantile(r, [0.5, 0.9, 0.95])
    return {"cep50_km": float(q[0]), "r90_km": float(q[1]), "r95_km": float(q[2])}


def gaussian_radial_quantiles(cov, probs=(0.5, 0.9, 0.95)) -> list[float]:
    """Radii [km] holding the probabilities ``probs`` of a zero-mean 2-D Gaussian of ``cov``.

    P(|x| <= R) = 1/(2 pi sqrt(det)) * integral over theta of (1 - exp(-R^2 q / 2)) / q, with
    q(theta) = u^T cov^-1 u (spectral trapezoid rule), solved for R by bisection. A degenerate
    (rank-1) covariance uses the 1-D normal.
    """
    a, b, _ = ellipse_axes(cov)
    if a == 0.0:
        return [0.0 for _ in probs]
    if b < 1e-9 * a:
        from scipy.special import ndtri
        return [float(a * ndtri(0.5 * (1.0 + p))) for p in probs]
    th = np.linspace(0.0, 2 * math.pi, 1024, endpoint=False)
    q = (np.cos(th) / a) ** 2 + (np.sin(th) / b) ** 2

    def prob(r):
        return float(np.mean((1.0 - np.exp(-0.5 * r * r * q)) / q) / (a * b))

    out = []
    for p in probs:
        lo, hi = 0.0, 10.0 * a
        for _ in range(100):
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if prob(mid) < p else (lo, mid)
        out.append(0.5 * (lo + hi))
    return out


def bootstrap_axes(east_km, north_km, n_resamples: int = BOOTSTRAP_RESAMPLES,
                   seed: int = BOOTSTRAP_SEED) -> dict:
    """Bootstrap 95 % intervals of the 1-sigma semi-axes (percentile method, fixed seed)."""
    e, n = np.asarray(east_km, np.float64), np.asarray(north_km, np.float64)
    m = len(e)
    rng = np.random.default_rng(seed)
    e0, n0 = e - e.mean(), n - n.mean()  # centred: the moment formula below stays accurate
    x = np.stack([e0, n0, e0 * e0, n0 * n0, e0 * n0], axis=0)  # (5, m)
    majors, minors = np.empty(n_resamples), np.empty(n_resamples)
    s = m / (m - 1.0)
    for j in range(n_resamples):
        w = np.bincount(rng.integers(0, m, m), minlength=m).astype(np.float64)
        me, mn, mee, mnn, men = x @ w / m  # resampled first and second moments
        cov = np.array([[mee - me * me, men - me * mn], [men - me * mn, mnn - mn * mn]]) * s
        majors[j], minors[j], _ = ellipse_axes(cov)
    return {"n_resamples": int(n_resamples), "seed": int(seed),
            "semi_major_km_95": [float(x) for x in np.percentile(majors, [2.5, 97.5])],
            "semi_minor_km_95": [float(x) for x in np.percentile(minors, [2.5, 97.5])]}


def ellipse_containment(east_km, north_km, centre_en_km, cov) -> dict | None:
    """How well the Gaussian ellipses of ``cov`` (about ``centre_en_km``) describe landed points:
    the share of the points inside each k-sigma ellipse (Mahalanobis distance at most k) beside
    its nominal probability 1 - exp(-k^2 / 2).

    Args:
      east_km, north_km: (m,) the landed points in the map [km].
      centre_en_km: (east, north) of the ellipses' centre in the same map [km].
      cov: 2x2 (east, north) covariance of the ellipses [km^2].
    Returns:
      ``{"n_points", "rows": [{"sigma", "nominal", "empirical", "n_inside"}, ...],
      "max_deviation_points", "max_deviation_sigma", "poor"}`` (the largest |empirical -
      nominal| in percentage points and in binomial standard errors; ``poor`` when it exceeds
      both ``CONTAINMENT_WARN_POINTS`` and ``CONTAINMENT_WARN_SIGMA``), or
      None for fewer than 3 points or a degenerate covariance (its smaller axis below 1e-9 of
      the larger: the scatter lies on a line and no ellipse has an inside).
    """
    e = np.asarray(east_km, np.float64) - float(centre_en_km[0])
    n = np.asarray(north_km, np.float64) - float(centre_en_km[1])
    cov = np.asarray(cov, np.float64)
    w, v = np.linalg.eigh(0.5 * (cov + cov.T))
    if len(e) < 3 or not np.all(np.isfinite(w)) or w[1] <= 0.0 or w[0] <= 1e-18 * w[1]:
        return None
    p = np.stack([e, n], axis=1) @ v  # coordinates along the eigenvectors
    d2 = p[:, 0] ** 2 / w[0] + p[:, 1] ** 2 / w[1]
    rows = []
    for k in SIGMAS:
        inside = int(np.count_nonzero(d2 <= k * k))
        rows.append({"sigma": k, "nominal": CHI2_PROBABILITIES[k],
                     "empirical": inside / len(d2), "n_inside": inside})
    dev = max(abs(r["empirical"] - r["nominal"]) for r in rows) * 100.0
    # the deviation in binomial standard errors of n points: beyond 3, not sampling noise
    z = max(abs(r["empirical"] - r["nominal"])
            / math.sqrt(r["nominal"] * (1.0 - r["nominal"]) / len(d2)) for r in rows)
    return {"n_points": int(len(d2)), "rows": rows, "max_deviation_points": float(dev),
            "max_deviation_sigma": float(z),
            "poor": bool(dev > CONTAINMENT_WARN_POINTS and z > CONTAINMENT_WARN_SIGMA)}


def percentiles_of(x) -> dict:
    """The ``PERCENTILES`` of the finite values of ``x`` (None each without any)."""
    return _percentiles(x)


def _percentiles(x) -> dict:
    x = np.asarray(x, np.float64)
    x = x[np.isfinite(x)]
    if not len(x):
        return {str(p): None for p in PERCENTILES}
    return {str(p): float(v) for p, v in zip(PERCENTILES, np.percentile(x, PERCENTILES))}


PERCENTILE_KEYS = ("apogee_km", "max_q_pa", "flight_time_s", "range_km")
# a spent stage's (and the payload's entry under ``bodies``)
BODY_PERCENTILE_KEYS = ("flight_time_s", "range_km", "impact_speed_mps")


def mc_statistics(outputs: dict, *, bootstrap: bool = True,
                  beyond: BeyondSubsample | None = None, earth: str = "sphere",
                  percentile_keys=PERCENTILE_KEYS) -> dict:
    """Footprint statistics of the landed samples (``common.is_landed``: status landed only).

    Args:
      outputs: ``OUTPUT_FIELDS`` name -> (n,) arrays (status and the landing/summary values).
      beyond: the sums of the samples after ``outputs`` (a run of more than ``SUBSAMPLE_MAX``
        samples). The counts and the mean point are then exact over every sample, and the
        covariance (so the ellipses) too, taken in the map about ``beyond.centre`` (the first
        samples' mean point); the radial quantiles, percentiles and bootstrap come from the
        samples of ``outputs``, which ``subsample`` states.
      earth: the map (:func:`local_map`): "sphere" or "wgs84" (the landing latitudes geodetic).
      percentile_keys: the outputs whose percentiles are given (those ``outputs`` holds).
    Returns:
      dict of the footprint keys of docs/outputs.md (``mean_lat_deg`` ... ``r95_km``; None when
      fewer than 3 samples landed) plus ``percentiles``, ``bootstrap`` and ``subsample`` (None
      when every sample was used); and private ``_east_km``, ``_north_km`` arrays of the landed
      points of ``outputs`` in the map about ``_map_centre_deg`` (lat, lon) (for plots).
    """
    status = np.asarray(outputs["status"])
    landed = is_landed(status)
    doc: dict = {"n_samples": int(len(status)), "n_landed": int(landed.sum()),
                 "status_counts": status_counts(status)}
    if beyond is not None and beyond.n:
        doc["n_samples"] += beyond.n
        doc["n_landed"] += beyond.n_landed
        codes = {name: code for code, name in STATUS_NAMES.items()}
        doc["status_counts"] = {k: v + beyond.count_of(codes[k])
                                for k, v in doc["status_counts"].items()}
    lat = np.asarray(outputs["landing_lat_deg"])[landed]
    lon = np.asarray(outputs["landing_lon_deg"])[landed]
    doc["subsample"] = None
    if landed.sum() < 3:
        doc.update(mean_lat_deg=None, mean_lon_deg=None, cov_en_km2=None, ellipses=None,
                   containment=None, cep50_km=None, r90_km=None, r95_km=None, percentiles=None,
                   bootstrap=None)
        return doc
    to_en, _, mean_of = local_map(earth)
    lat0, lon0 = mean_of(lat, lon)
    e, n = to_en(lat, lon, lat0, lon0)
    map_centre = (lat0, lon0)
    cov = np.cov(np.stack([e, n]), ddof=1)
    if beyond is not None and beyond.n:
        la, lo = lat * DEG, lon * DEG
        xyz = beyond.xyz + [np.sum(np.cos(la) * np.cos(lo)), np.sum(np.cos(la) * np.sin(lo)),
                            np.sum(np.sin(la))]
        mean_all = (math.degrees(math.atan2(xyz[2], math.hypot(xyz[0], xyz[1]))),
                    math.degrees(math.atan2(xyz[1], xyz[0])))
        ec, nc = to_en(lat, lon, *beyond.centre)
        m = beyond.moments + [ec.sum(), nc.sum(), (ec * ec).sum(), (nc * nc).sum(),
                              (ec * nc).sum()]
        k = len(lat) + beyond.n_landed
        me, mn = m[0] / k, m[1] / k
        cov = np.array([[m[2] - k * me * me, m[4] - k * me * mn],
                        [m[4] - k * me * mn, m[3] - k * mn * mn]]) / (k - 1)
        lat0, lon0 = mean_all
        doc["subsample"] = {
            "n_samples": int(len(status)), "n_landed": int(len(lat)),
            "what": f"the first {len(status):,} samples",
            "used_for": ["cep50_km", "r90_km", "r95_km", "percentiles", "bootstrap",
                         "containment"],
            "covariance_map_centre_deg": list(beyond.centre),
        }
    doc.update(mean_lat_deg=lat0, mean_lon_deg=lon0, cov_en_km2=cov.tolist(),
               ellipses=ellipses(cov))
    doc.update(radial_quantiles(e, n))
    centre = (0.0, 0.0) if map_centre == (lat0, lon0) else to_en(lat0, lon0, *map_centre)
    doc["containment"] = ellipse_containment(e, n, centre, cov)
    doc["percentiles"] = {k: _percentiles(np.asarray(outputs[k])[landed])
                          for k in percentile_keys if k in outputs}
    doc["bootstrap"] = bootstrap_axes(e, n) if bootstrap else None
    doc["_east_km"], doc["_north_km"] = e, n
    doc["_map_centre_deg"] = map_centre  # the centre of that map (the first samples' mean)
    return doc


def linear_vs_mc(lin: dict, mc: dict, earth: str = "sphere") -> dict:
    """Differences of the linear footprint to the Monte Carlo one (relative semi-axes, angles;
    the centre offset in the map of ``earth``, :func:`local_map`)."""
    if not lin.get("ellipses") or not mc.get("ellipses"):
        return None
    a_l, b_l = lin["ellipses"][0]["semi_major_km"], lin["ellipses"][0]["semi_minor_km"]
    a_m, b_m = mc["ellipses"][0]["semi_major_km"], mc["ellipses"][0]["semi_minor_km"]
    d_o = (lin["ellipses"][0]["orientation_deg"] - mc["ellipses"][0]["orientation_deg"] + 90.0) \
        % 180.0 - 90.0
    e, n = local_map(earth)[0](lin["mean_lat_deg"], lin["mean_lon_deg"], mc["mean_lat_deg"],
                               mc["mean_lon_deg"])
    return {
        "semi_major_rel": a_l / a_m - 1.0 if a_m > 0 else None,
        "semi_minor_rel": b_l / b_m - 1.0 if b_m > 0 else None,
        "orientation_deg": d_o,
        "cep50_rel": lin["cep50_km"] / mc["cep50_km"] - 1.0 if mc["cep50_km"] else None,
        "centre_offset_en_km": [float(e), float(n)],
        "centre_offset_in_sigma": float(math.hypot(e, n) / a_m) if a_m > 0 else None,
    }
