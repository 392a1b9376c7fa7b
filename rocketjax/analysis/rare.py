"""Small zone probabilities by importance sampling about design points found with exact gradients.

The input distribution is the Monte Carlo sampler's own (``dispersion``): a latent vector of
independent standard normals ``u``, correlated by the Cholesky factor L of the scenario's
correlation matrix (``z = L u``), each coordinate mapped exactly to its key (a normal:
``nominal + sigma z``; a uniform: ``low + (high - low) Phi(z)``; angles wrapped as the sampler
wraps them). An ensemble member (``wind_member``, uncorrelated by construction) is not a latent
coordinate here: the members are strata, each of probability 1/M, and every member gets its share
of the flights (stratified sampling).

Per zone and member:

1. The design point: the most probable latent point whose landing lies in the zone, ``min |u|^2 /
   2`` subject to ``g(u) <= 0``, g the signed distance [km] of the landing point from the zone's
   boundary (negative inside) in the azimuthal-equidistant map about the landing of ``u = 0``.
   Method: the HL-RF iteration (Hasofer & Lind 1974, Rackwitz & Fiessler 1978) with an Armijo
   step on the merit ``|u|^2 / 2 + c |g|`` (the improved HL-RF of Zhang & Der Kiureghian 1995),
   with ``dg/du`` exact: the landing point's forward-mode Jacobian (``linear``'s compiled one)
   times the exact derivative of the input map, times the distance's gradient. It starts from the
   design point of the linearised flight (the zone whitened by the landing covariance at
   ``u = 0``; its nearest point to the origin and every other local minimum of the distance along
   its boundary within reach, one start per region that matters; each part of a MultiPolygon on
   its own).
2. Importance sampling: N flights from the mixture ``q(u) = sum_c a_c phi(u - d_c)`` of unit
   normals about the design points d_c, with the deterministic allocation ``n_c = N a_c``
   (a_c proportional to the first-order probability ``Phi(-|d_c|)`` of each region) and the
   weights ``w = phi(u) / q(u)`` (the balance heuristic of multiple importance sampling:
   unbiased whatever the design points; they only set the efficiency). Sample i's latent draw is
   ``d_c + eps_i``, ``eps_i`` from ``jax.random.fold_in`` of the run's key and i, so the numbers
   depend only on (N, seed), whatever the chunking.
3. The estimate ``P = (1/N) sum_i w_i I_i`` with a normal 95 % interval from the weighted
   indicators (per member stratum, ddof 1), the low bound with the untrustworthy flights outside
   and the high bound with them inside, clipped at 0; with no flight inside and none
   untrustworthy, the high bound is ``3 max(w) / N``. The Kish effective sample size of the
   weighted indicators, ``(sum w I)^2 / sum (w I)^2``, and the plain Monte Carlo flights that
   would give the same interval, ``P (1 - P) / se^2``.

A zone that holds the landing of ``u = 0`` (the nominal, or the uniform inputs' midpoints) has its
design point there: plain Monte Carlo is the right estimator, and the zone falls back to it.

Every body the same way (``body``): the payload, or a spent stage, whose design point is that of
its own landing point (its landing's rows of the same forward-mode Jacobian, through its
separation state: ``linear``'s compiled Jacobian of every body), its zone distance measured about
its own landing of ``u = 0``, its importance samples flown with every body (``bodies=True``) and
counted by its own status and landing. The payload's estimate is the one it was before bodies:
it flies the payload only, with the same draws; a spent stage's draws fold its body index into
the zone's key.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from functools import cache

import jax
import jax.numpy as jnp
import numpy as np
import shapely
from scipy.special import ndtr
from scipy.stats import norm
from shapely.geometry import Point, Polygon
from shapely.ops import nearest_points

from rocketjax.analysis import dispersion, geodesy_host
from rocketjax.analysis.dispersion import SAMPLE_BLOCK
from rocketjax.core.common import has_impact_point, untrustworthy, wrap_180_deg, wrap_360_deg
from rocketjax.core.inputs import with_inputs

__all__ = [
    "RARE_STREAM",
    "LatentMap",
    "DesignPoint",
    "RareResult",
    "rare_zone_probability",
    "zone_contains",
]

RARE_STREAM = 0x52415245  # "RARE": the key of the importance samples, folded into the seed's
Z95 = 1.959963984540054
_START_REACH = 2.0 * math.log(1e3)  # starts whose beta^2 exceeds the least by more: left out
MAX_STARTS = 4  # design-point searches per zone part and member


class LatentMap:
    """The sampler's input map from its latent standard normals (module docstring).

    Attributes:
      names: the continuous dispersed keys (the latent coordinates, in ``spec`` order).
      member: the ensemble member's key or None; ``n_members`` (1 without one).
    """

    def __init__(self, spec, base):
        self.spec, self.base = spec, base
        ents = spec.entries
        self.cont = [i for i, e in enumerate(ents) if e.kind != "member"]
        mem = [i for i, e in enumerate(ents) if e.kind == "member"]
        self.member = ents[mem[0]].name if mem else None
        self.n_members = int(ents[mem[0]].high) if mem else 1
        self.names = tuple(ents[i].name for i in self.cont)
        loc, scale, chol = dispersion._spec_arrays(spec, base)
        self.loc, self.scale = loc[self.cont], scale[self.cont]
        self.kinds = tuple(ents[i].kind for i in self.cont)
        self.chol = (np.asarray(chol)[np.ix_(self.cont, self.cont)] if self.cont
                     else np.zeros((0, 0)))
        self.dim = len(self.cont)

    def values(self, u, member: int = 0) -> dict:
        """The inputs flown of latent points ``u`` ((m, dim) or (dim,)): name -> arrays."""
        u = np.atleast_2d(np.asarray(u, np.float64))
        z = u @ self.chol.T
        out = {}
        for j, (name, kind) in enumerate(zip(self.names, self.kinds)):
            x = (self.loc[j] + self.scale[j] * z[:, j] if kind == "normal"
                 else self.loc[j] + self.scale[j] * ndtr(z[:, j]))
            if name == "azimuth_deg":
                x = np.where((x < 0.0) | (x > 360.0), wrap_360_deg(x), x)
            elif name == "longitude_deg":
                x = np.where((x < -180.0) | (x > 360.0), wrap_180_deg(x), x)
            out[name] = x
        if self.member is not None:
            out[self.member] = np.full(len(u), float(member))
        return out

    def dx_du(self, u) -> np.ndarray:
        """(dim, dim) derivative of the continuous inputs at the latent point ``u`` (dim,)."""
        z = self.chol @ np.asarray(u, np.float64)
        d = np.array([self.scale[j] if k == "normal" else self.scale[j] * norm.pdf(z[j])
                      for j, k in enumerate(self.kinds)])
        return d[:, None] * self.chol


@cache
def _eps_block_fn(dim: int):
    def draw(key, block):
        idx = block * SAMPLE_BLOCK + jnp.arange(SAMPLE_BLOCK, dtype=jnp.uint32)
        return jax.vmap(lambda i: jax.random.normal(jax.random.fold_in(key, i), (dim,),
                                                    dtype=jnp.float64))(idx)

    return jax.jit(draw)


def latent_draws(key, start: int, count: int, dim: int) -> np.ndarray:
    """(count, dim) standard normals of samples ``start .. start + count - 1`` (each from
    ``fold_in(key, i)``, drawn in aligned blocks: independent of the chunking)."""
    if count == 0 or dim == 0:
        return np.zeros((count, dim))
    fn = _eps_block_fn(dim)
    b0, b1 = start // SAMPLE_BLOCK, (start + count - 1) // SAMPLE_BLOCK
    vals = np.concatenate([np.asarray(fn(key, np.uint32(b))) for b in range(b0, b1 + 1)])
    off = start - b0 * SAMPLE_BLOCK
    return vals[off:off + count]


def zone_contains(geometry, lat_deg, lon_deg) -> np.ndarray:
    """Inside (boundary included) of points, as ``zones.zone_table`` counts them."""
    lat = np.asarray(lat_deg, np.float64)
    lon = wrap_180_deg(np.asarray(lon_deg, np.float64))
    ok = np.isfinite(lat) & np.isfinite(lon)
    inside = np.zeros(lat.shape, bool)
    if ok.any():
        shapely.prepare(geometry)
        inside[ok] = shapely.intersects_xy(geometry, lon[ok], lat[ok])
        am = ok & (lon == -180.0)
        if am.any():
            inside[am] |= shapely.intersects_xy(geometry, 180.0, lat[am])
    return inside


# ---------------------------------------------------------------------------------------------
# The signed distance to a zone part, in the local map about the reference landing


class _PartDistance:
    """Signed distance [km] (negative inside) of a landing point from one polygon part, and its
    gradient with respect to (lat, lon) [deg]."""

    def __init__(self, part, lat0, lon0, earth):
        from rocketjax.analysis.zones import _densify, _project, _rings

        self.lat0, self.lon0, self.earth = lat0, lon0, earth
        rings = [_project(_densify(r, 0.002), lat0, lon0, earth) for r in _rings(part)]
        self.poly = Polygon(rings[0], rings[1:])
        self.boundary = self.poly.boundary
        self.rings_en = rings

    def en(self, lat, lon):
        from rocketjax.core import common

        fn = common.to_east_north_km if self.earth == "sphere" else geodesy_host.to_east_north_km
        e, n = fn(np.asarray(lat, np.float64), np.asarray(lon, np.float64), self.lat0, self.lon0)
        return np.array([float(np.squeeze(e)), float(np.squeeze(n))])

    def __call__(self, lat, lon):
        p = self.en(lat, lon)
        h = 1e-5
        jm = np.stack([(self.en(lat + h, lon) - self.en(lat - h, lon)) / (2 * h),
                       (self.en(lat, lon + h) - self.en(lat, lon - h)) / (2 * h)], axis=1)
        pt = Point(p)
        q = np.asarray(nearest_points(self.boundary, pt)[0].coords[0])
        d = p - q
        dist = float(np.hypot(*d))
        inside = bool(self.poly.covers(pt))
        sign = -1.0 if inside else 1.0
        grad_en = sign * d / dist if dist > 0 else np.zeros(2)
        return sign * dist, grad_en @ jm


@dataclass
class DesignPoint:
    """One design point: latent ``u``, ``beta = |u|``, the member, the search's outcome."""

    u: np.ndarray
    beta: float
    member: int
    part: int
    converged: bool
    iterations: int
    g_km: float
    inputs: dict = field(default_factory=dict)
    weight: float = 0.0
    n_samples: int = 0


def _hlrf(evaluate, u0, g_tol_km, max_iter=30):
    """HL-RF with an Armijo step on the merit |u|^2/2 + c|g| (module docstring). ``evaluate(u)``
    returns (g, dg/du) or None where the flight has no landing. Returns (u, g, converged, iters)."""
    u = np.asarray(u0, np.float64)
    ev = evaluate(u)
    if ev is None:
        return u, math.inf, False, 0
    g, G = ev
    it = 0
    for it in range(1, max_iter + 1):
        nG2 = float(G @ G)
        if not nG2 > 0.0:
            return u, g, False, it
        d = (float(G @ u) - g) / nG2 * G - u
        nu = float(np.linalg.norm(u))
        align = float(np.linalg.norm(u - float(u @ G) / nG2 * G))
        if abs(g) <= g_tol_km and align <= 1e-3 * max(1.0, nu):
            return u, g, True, it
        c = 2.0 * max(nu / math.sqrt(nG2), 1e-6)
        m0 = 0.5 * nu * nu + c * abs(g)
        lam = 1.0
        accepted = False
        while lam >= 1.0 / 64:
            un = u + lam * d
            evn = evaluate(un)
            if evn is not None:
                mn = 0.5 * float(un @ un) + c * abs(evn[0])
                if mn <= m0 - 1e-4 * lam * float(d @ d) or lam == 1.0 / 64:
                    u, (g, G) = un, evn
                    accepted = True
                    break
            lam *= 0.5
        if not accepted:
            return u, g, False, it
    return u, g, abs(g) <= g_tol_km, it


def _whitened_starts(dist: _PartDistance, en0, c_lin):
    """Starts in the whitened map of the linearised landing: (w points (2,), r = |w|) of the
    local minima of |w| along the whitened zone boundary within reach of the least; the
    origin inside the whitened zone returns None."""
    lc = np.linalg.cholesky(c_lin)
    inv = np.linalg.inv(lc)
    rings = [(r - en0) @ inv.T for r in dist.rings_en]
    wpoly = Polygon(rings[0], rings[1:])
    if wpoly.covers(Point(0.0, 0.0)):
        return None, lc
    cands = []
    for r in rings:
        ring = shapely.LinearRing(r)
        step = max(0.02, ring.length / 20000.0)  # at most about 20,000 points a ring
        pts = np.asarray(shapely.segmentize(ring, step).coords)[:-1]
        rad = np.hypot(pts[:, 0], pts[:, 1])
        m = len(rad)
        prev, nxt = np.roll(rad, 1), np.roll(rad, -1)
        loc = np.flatnonzero((rad <= prev) & (rad <= nxt))
        cands += [(pts[i], rad[i]) for i in loc] if m else []
    # a minimum counts where the zone lies beyond it, seen from the origin (not the far edge of
    # a band: the region behind that edge is outside)
    cands = [(w, r) for w, r in cands if r > 0 and wpoly.covers(Point(*(w * (1.0 + 1e-3 / r))))]
    if not cands:
        return [], lc
    cands.sort(key=lambda c: c[1])
    rmin = cands[0][1]
    keep = []
    for w, r in cands:
        if r * r > rmin * rmin + _START_REACH:
            break
        if all(np.linalg.norm(w - k[0]) > 0.5 for k in keep):
            keep.append((w, r))
        if len(keep) == MAX_STARTS:
            break
    return keep, lc


@dataclass
class RareResult:
    """One zone's importance-sampling estimate (the JSON row's fields, ``row``) and the
    per-sample table of rare.csv (``samples``)."""

    row: dict
    samples: dict
    design_points: list
    seconds: dict


def _allocation(weights, n):
    """Integer counts summing to n, proportional to weights (largest remainders). A component
    that gets none is left out of the mixture (whose weights are the counts: still exact)."""
    w = np.asarray(weights, np.float64)
    w = w / w.sum()
    raw = w * n
    k = np.floor(raw).astype(np.int64)
    for i in np.argsort(-(raw - k), kind="stable")[: n - int(k.sum())]:
        k[i] += 1
    return k


def rare_zone_probability(scenario, zone, n: int, seed: int, *, zone_index: int = 0,
                          chunk: int | None = None, devices=None, cfg=None, progress=False,
                          check=None, body: str = "payload"):
    """The probability that a flight of ``scenario`` lands in ``zone`` (module docstring).

    Args:
      scenario: a ``Scenario`` (its dispersion: the input distribution).
      zone: a ``zones.Zone``.
      n: importance samples (flights), at least the number of members.
      seed: the run's seed; ``zone_index``: folded into the key (each zone its own draws).
      chunk: flights per chunk (the results do not depend on it).
      check: how every flight is checked (``runner.run_batches``'s ``check``): a flight it
        flags ``inaccurate`` counts as a weighted unknown (outside the zone for the low bound,
        inside for the high one), like every untrustworthy flight.
      body: whose landing counts: ``"payload"`` or a spent stage's name (``params.body_names``;
        module docstring).
    Returns:
      :class:`RareResult`, or None when the zone holds the landing of u = 0 (plain Monte Carlo).
    """
    from rocketjax.analysis.linear import _landing_jacobian_fn, east_north_jacobian_km
    from rocketjax.analysis.runner import RunStats, default_chunk, run_batches, sample_names
    from rocketjax.core.params import body_names
    from rocketjax.solver.flight import as_params

    t0 = time.perf_counter()
    cfg = scenario.solver if cfg is None else cfg
    earth = cfg.model.earth
    spec = scenario.dispersion
    base = scenario.params()
    lm = LatentMap(spec, base)
    if lm.dim == 0:
        raise ValueError("--rare needs at least one continuous dispersed input")
    M = lm.n_members
    n = int(n)
    if n < M:
        raise ValueError(f"--rare needs at least one flight per ensemble member ({M})")
    bodies = body_names(cfg.model) or ("payload",)
    if body not in bodies:
        raise ValueError(f"no body {body!r} (the bodies: {', '.join(bodies)})")
    b_idx = bodies.index(body)
    spent = b_idx > 0
    jac_fn = _landing_jacobian_fn(lm.names, cfg, spent)
    g_tol = 1e-4  # km: 0.1 m off the boundary

    def flight(u, member):
        vals = lm.values(u, member)
        # a stage's or canopy's input sets its column (the same as _replace for the others)
        p, _ = with_inputs(base, {k: float(v[0]) for k, v in vals.items()}, cfg.model)
        x = jnp.array([float(vals[k][0]) for k in lm.names], jnp.float64)
        jac, s = jac_fn(x, as_params(p))
        if spent:  # the spent stage's rows and its own landing
            return np.asarray(jac)[2 * b_idx:2 * b_idx + 2], s.bodies[b_idx]
        return np.asarray(jac), s

    parts = list(getattr(zone.geometry, "geoms", [zone.geometry]))
    # the reference landing: u = 0 of member 0 (the map's centre)
    jac0, s0 = flight(np.zeros(lm.dim), 0)
    if not has_impact_point(int(s0.status)):
        whose = f" of the {body}" if spent else ""
        raise ValueError(f"the flight of the latent origin has no landing point{whose}: no "
                         "design point")
    lat0, lon0 = float(s0.landing_lat_deg), float(s0.landing_lon_deg)
    dists = [_PartDistance(p, lat0, lon0, earth) for p in parts]
    dps: list[DesignPoint] = []
    n_evals = 0
    for m in range(M):
        jac_m, s_m = (jac0, s0) if m == 0 else flight(np.zeros(lm.dim), m)
        if not has_impact_point(int(s_m.status)):
            continue
        la, lo = float(s_m.landing_lat_deg), float(s_m.landing_lon_deg)
        if zone_contains(zone.geometry, la, lo):
            return None
        j_en = east_north_jacobian_km(jac_m, ("landing_lat_deg", "landing_lon_deg"), la,
                                      earth) @ lm.dx_du(np.zeros(lm.dim))
        c_lin = j_en @ j_en.T
        # one input (or inputs that move the landing along one line): a rank-1 covariance,
        # made definite so that the whitening stays finite
        c_lin = c_lin + 1e-10 * max(np.trace(c_lin), 1e-30) * np.eye(2)
        for k, dist in enumerate(dists):
            en_m = dist.en(la, lo)
            starts, lc = _whitened_starts(dist, en_m, c_lin)
            if starts is None:
                return None
            # u of a whitened point w: the least-norm u with J u = Lc w
            pinv = j_en.T @ np.linalg.solve(c_lin, lc)

            def evaluate(u, m=m, dist=dist):
                nonlocal n_evals
                n_evals += 1
                jac, s = flight(u, m)
                if not has_impact_point(int(s.status)) or not np.all(np.isfinite(jac)):
                    return None
                g, dg_dll = dist(float(s.landing_lat_deg), float(s.landing_lon_deg))
                return g, dg_dll @ jac @ lm.dx_du(u)

            for w, _ in starts:
                u, g, conv, iters = _hlrf(evaluate, pinv @ w, g_tol)
                dps.append(DesignPoint(u, float(np.linalg.norm(u)), m, k, conv, iters, float(g)))
    t_design = time.perf_counter() - t0
    if not dps:
        raise ValueError("no design point: no member's latent origin lands")
    # merge duplicates (the same point from two starts), per member
    uniq: list[DesignPoint] = []
    for d in sorted(dps, key=lambda d: (d.member, d.beta)):
        if not any(o.member == d.member and np.linalg.norm(o.u - d.u) < 0.05 * max(1.0, d.beta)
                   for o in uniq):
            uniq.append(d)
    # allocation: n / M flights per member (stratified), within a member by Phi(-beta)
    per_member = _allocation(np.ones(M), n)
    comp = []  # (member, design point, count)
    for m in range(M):
        mine = [d for d in uniq if d.member == m]
        if not mine:  # no landing at this member's origin: its flights about the origin
            mine = [DesignPoint(np.zeros(lm.dim), 0.0, m, -1, False, 0, math.nan)]
            uniq.append(mine[0])
        logw = np.array([norm.logsf(d.beta) for d in mine])
        a = np.exp(logw - logw.max())
        counts = _allocation(a, int(per_member[m]))
        for d, c in zip(mine, counts):
            d.n_samples = int(c)
            d.weight = float(c) / max(1, int(per_member[m]))
            comp.append((m, d, int(c)))
    comp = [c for c in comp if c[2] > 0]
    centres = np.stack([c[1].u for c in comp])
    stratum = np.repeat(np.arange(len(comp)), [c[2] for c in comp])
    comp_member = np.array([c[0] for c in comp])
    sample_member = comp_member[stratum]
    key = jax.random.fold_in(jax.random.fold_in(jax.random.PRNGKey(seed), RARE_STREAM),
                             zone_index)
    if spent:  # each body its own draws (the payload's as before bodies)
        key = jax.random.fold_in(key, b_idx)

    def latent(s, c):
        return centres[stratum[s:s + c]] + latent_draws(key, s, c, lm.dim)

    def values_fn(s, c):
        u = latent(s, c)
        vals = lm.values(u)
        if lm.member is not None:
            vals[lm.member] = sample_member[s:s + c].astype(np.float64)
        return vals

    names = sample_names(spec)
    t1 = time.perf_counter()
    chunk = default_chunk(n, devices) if chunk is None else int(chunk)
    outs = {"status": [], "landing_lat_deg": [], "landing_lon_deg": []}
    ins = {k: [] for k in names}
    stats = RunStats()
    pre = f"{body}_" if spent else ""  # the body's own output columns (runner.output_fields)
    for ch in run_batches(base, names, values_fn, n, chunk, cfg, progress=progress,
                          devices=devices, stats=stats, bodies=spent,  # the payload: alone
                          check=check):
        for k in outs:
            outs[k].append(ch.outputs[pre + k])
        for k in names:
            ins[k].append(np.asarray(ch.inputs[k]))
    t_fly = time.perf_counter() - t1
    outs = {k: np.concatenate(v) for k, v in outs.items()}
    ins = {k: np.concatenate(v) for k, v in ins.items()}
    u_all = latent(0, n)
    # weights phi(u) / q_m(u), q_m the member's mixture; times n / (M n_m) for the stratum
    log_phi = -0.5 * np.sum(u_all * u_all, axis=1)
    log_q = np.full(n, -np.inf)
    for m, d, c in comp:
        a = c / per_member[m]
        diff = u_all - d.u
        lq = math.log(a) - 0.5 * np.sum(diff * diff, axis=1)
        log_q = np.where(sample_member == m, np.logaddexp(log_q, lq), log_q)
    w = np.exp(log_phi - log_q) * (n / (M * per_member[sample_member]))
    status = outs["status"]
    impact = has_impact_point(status)
    unknown = untrustworthy(status)  # an orbit, a no-lift-off or no impact: outside
    inside = impact & zone_contains(zone.geometry, outs["landing_lat_deg"],
                                    outs["landing_lon_deg"])
    finite = np.isfinite(outs["landing_lat_deg"]) & np.isfinite(outs["landing_lon_deg"])
    unknown |= impact & ~finite

    def estimate(ind):
        v = w * ind
        p = float(v.sum() / n)
        var = 0.0
        for m in range(M):
            sel = sample_member == m
            nm = int(sel.sum())
            if nm > 1:
                var += float(np.var(v[sel], ddof=1)) * nm / n ** 2
        return p, math.sqrt(var)

    p, se = estimate(inside)
    pu, seu = estimate(inside | unknown)
    if inside.any():
        low = max(0.0, p - Z95 * se)
    else:
        low = 0.0
    high = pu + Z95 * seu if (inside | unknown).any() else 3.0 * float(w.max()) / n
    wi = w * inside
    ess = float(wi.sum() ** 2 / np.sum(wi * wi)) if inside.any() else 0.0
    equiv = p * (1.0 - p) / se ** 2 if se > 0 else None
    best = min(uniq, key=lambda d: d.beta if d.n_samples else math.inf)
    for d in uniq:
        d.inputs = {k: float(v[0]) for k, v in lm.values(d.u, d.member).items()}
    row = {
        "body": body,
        "method": "importance_sampling",
        "n_rare_samples": n,
        "p_inside": p,
        "ci95_low": low,
        "ci95_high": high,
        "standard_error": se,
        "effective_samples": ess,
        "n_inside_rare": int(inside.sum()),
        "n_untrustworthy": int(unknown.sum()),
        "p_untrustworthy": float(np.sum(w * unknown) / n),
        "plain_mc_equivalent": equiv,
        "design_point": best.inputs,
        "beta": best.beta,
        "design_points": [
            {"member": d.member, "part": d.part, "beta": d.beta, "converged": d.converged,
             "iterations": d.iterations, "g_km": d.g_km, "n_samples": d.n_samples,
             "inputs": d.inputs, "p_first_order": float(norm.sf(d.beta))}
            for d in uniq],
    }
    samples = {"sample": np.arange(n), **ins, "status": status,
               "landing_lat_deg": outs["landing_lat_deg"],
               "landing_lon_deg": outs["landing_lon_deg"], "inside": inside.astype(np.int64),
               "untrustworthy": unknown.astype(np.int64), "weight": w,
               "component": stratum}
    for j, name in enumerate(lm.names):
        samples[f"u_{name}"] = u_all[:, j]
    return RareResult(row, samples, uniq, {"design_s": t_design, "flights_s": t_fly,
                                           "compile_s": stats.compile_s,
                                           "flights_per_s": stats.flights_per_s,
                                           "design_evaluations": n_evals})
