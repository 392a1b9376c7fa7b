"""Per-flight error indicators against the true landing miss: the half-step estimate (the batch
check's default), the doubled-step indicator (``--check indicator``), and optionally the embedded
one from RK4's own stages.

Random flights of the accuracy campaign (``accuracy_campaign.draw_scenarios`` and its
near-orbital class), each flown by the default solver (``fly_batch(..., check="off")``) at its
steps, at half and at twice them, and by the reference path; for every flight that lands on all
of them, the true miss (against the reference) is set beside

* the half-step estimate: 16/15 of the landing distance to the same flight at half the steps
  (what ``fly_batch``, footprints and sweeps judge every flight by), which costs about twice the
  flight;
* the doubled-step indicator: 1/15 of the landing distance to the same flight at twice the steps
  (about half the flight's cost), with its screen: above a third of a goal (landing 1 m, flight
  time 0.0033 s, apogee 0.67 m) or another status at doubled steps, the flight is flown again at
  half the steps and judged by that estimate;
* with ``--embedded``, the third-order (FSAL) indicator that RK4 carries with the next step's
  first stage, h / 6 (k4 - k1_next), summed over the steps as |position error| + t_go |velocity
  error| (t_go the integrator's time-to-go estimate), recomputed from each step of
  ``fly_history`` (slow: one history per flight).

Prints each indicator's ratio to the true miss (minimum, percentiles, maximum, over the flights
that miss by more than ``--floor`` metres), how many misses above the 3 m goal each leaves
unflagged, writes the scatter figure ``indicator_vs_miss.png`` and ``flights.csv`` under
``--out``. The reference flights are cached as the accuracy campaign caches them.

    python3 studies/error_indicator.py [--n 1000] [--near-orbital 1000] [--seed 2] [--embedded]
"""

from __future__ import annotations

import argparse
import csv
import sys
import time
from functools import partial
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
import accuracy_campaign  # noqa: E402

GOAL_M = accuracy_campaign.TOLERANCES["landing_m"]


def _stage_errors_fn():
    import jax
    import jax.numpy as jnp

    from rocketjax.model import dynamics
    from rocketjax.solver import integrator
    from rocketjax.solver.integrator import Point

    @partial(jax.jit, static_argnames=("model",))
    def errors(p, t, y, dt, layer, powered, valid, model):
        """(sum of |e_r| + t_go |e_v|, sum of |e_r|) over the steps of one flight."""
        ph = dynamics.physics_from_params(p)

        def one(t, y, h, layer, powered):
            m = dynamics.mode(layer, powered, ph, model)

            def f(tt, yy):
                return dynamics.rhs_mode(tt, yy, m, ph, model)[0]

            def add(a, k, c):
                return tuple(ai + c * ki for ai, ki in zip(a, k))

            k1 = f(t, y)
            k2 = f(t + 0.5 * h, add(y, k1, 0.5 * h))
            k3 = f(t + 0.5 * h, add(y, k2, 0.5 * h))
            k4 = f(t + h, add(y, k3, h))
            y1 = tuple(a + h / 6.0 * (b + 2 * c + 2 * d + e)
                       for a, b, c, d, e in zip(y, k1, k2, k3, k4))
            k5 = f(t + h, y1)
            e = [h / 6.0 * (a - b) for a, b in zip(k4, k5)]
            e_r = jnp.sqrt(e[0] ** 2 + e[1] ** 2 + e[2] ** 2)
            e_v = jnp.sqrt(e[3] ** 2 + e[4] ** 2 + e[5] ** 2)
            r = jnp.sqrt(y[0] ** 2 + y[1] ** 2 + y[2] ** 2)
            hdot = (y[0] * y[3] + y[1] * y[4] + y[2] * y[5]) / r
            s = jnp.sqrt(y[3] ** 2 + y[4] ** 2 + y[5] ** 2)
            cur = Point(t, r - integrator.R_EARTH_M, hdot, s, 0.0, 0.0, 0.0)
            return e_r + integrator._time_to_go_s(cur) * e_v, e_r

        ind, er = jax.vmap(one)(t, y, dt, layer, powered)
        return jnp.sum(jnp.where(valid, ind, 0.0)), jnp.sum(jnp.where(valid, er, 0.0))

    return errors


def embedded_indicator(p, cfg, errors, n_pad) -> float:
    """The embedded (FSAL) indicator of one flight [m], from its history (sphere, no wind)."""
    import rocketjax as rj

    h = rj.fly_history(p, cfg)
    n = len(h.t_s) - 2  # RK4 steps whose end is a step point (the last interval is the landing)
    pad = n_pad - n
    t = np.pad(h.t_s[:n], (0, pad))
    dt = np.pad(np.diff(h.t_s)[:n], (0, pad))
    y = tuple(np.pad(np.concatenate([h.r_eci_m, h.v_eci_mps], 1)[:n, i], (0, pad))
              for i in range(6))
    layer = np.pad(h.layer[:n], (0, pad)).astype(np.int32)  # the mode at each step's start
    powered = np.pad(h.powered[1:n + 1], (0, pad))  # thrust during the step from point i
    valid = np.arange(n_pad) < n
    ind, _ = errors(rj.as_params(p), t, y, dt, layer, powered, valid, cfg.model)
    return float(ind)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=1000, help="flights of the general draw")
    ap.add_argument("--near-orbital", type=int, default=1000,
                    help="flights of the near-orbital class")
    ap.add_argument("--seed", type=int, default=2)
    ap.add_argument("--floor", type=float, default=0.3,
                    help="ratios over flights that miss by more than this [m] (default 0.3)")
    ap.add_argument("--embedded", action="store_true",
                    help="also the embedded (FSAL) indicator (one history per flight: slow)")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--out", default=str(HERE / "out" / "error_indicator"))
    args = ap.parse_args(argv)

    import rocketjax as rj
    from rocketjax.solver import checks, integrator

    cfg = rj.SolverConfig()
    scen = (accuracy_campaign.draw_scenarios(args.n, args.seed)
            + accuracy_campaign.near_orbital_scenarios(args.near_orbital, args.seed))
    kind = ["general"] * args.n + ["near-orbital"] * args.near_orbital
    t0 = time.perf_counter()
    fl = {sc: accuracy_campaign.jax_flights(scen, cfg, mode="unchecked", step_scale=sc)
          for sc in (1.0, 0.5, checks.COARSE_STEP_SCALE)}
    refs = accuracy_campaign.reference_flights(scen, args.workers, HERE / "out" /
                                               "reference_cache")
    errors = _stage_errors_fn() if args.embedded else None
    n_pad = integrator.max_steps(cfg)
    goal = checks.ACCURACY_GOALS
    full, half, coarse = fl[1.0], fl[0.5], fl[checks.COARSE_STEP_SCALE]

    def dist(a, b, i):
        return float(accuracy_campaign.surface_distance_m(
            a["landing_lat_deg"][i], a["landing_lon_deg"][i], b["landing_lat_deg"][i],
            b["landing_lon_deg"][i]))

    rows = []
    for i, ref in enumerate(refs):
        sts = {rj.status_name(x["status"][i]) for x in (full, half, coarse)}
        if ref["status"] != "landed" or sts != {"landed"}:
            continue
        miss = float(accuracy_campaign.landing_distance_m(
            ref["landing_lat_deg"], ref["landing_lon_deg"], full["landing_lat_deg"][i],
            full["landing_lon_deg"][i]))
        k = checks.RICHARDSON_COARSE
        ind = k * dist(full, coarse, i)
        screened = (ind > goal["landing_m"] / 3
                    or k * abs(full["flight_time_s"][i] - coarse["flight_time_s"][i])
                    > goal["flight_time_s"] / 3
                    or k * 1e3 * abs(full["apogee_km"][i] - coarse["apogee_km"][i])
                    > goal["apogee_m"] / 3)
        row = {"index": i, "class": kind[i], "miss_m": miss,
               "half_step_estimate_m": checks.RICHARDSON_RK4 * dist(full, half, i),
               "doubled_step_indicator_m": ind, "screened": int(screened),
               "n_steps": int(full["n_steps"][i])}
        if errors is not None:
            _, p = accuracy_campaign.scenario_and_params(scen[i])
            row["embedded_indicator_m"] = embedded_indicator(p, cfg, errors, n_pad)
        rows.append(row)
    elapsed = time.perf_counter() - t0

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    with open(out / "flights.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)

    miss = np.array([r["miss_m"] for r in rows])
    big = miss > args.floor
    print(f"error indicators: {len(rows)} flights landed on every path ({args.n} general, "
          f"{args.near_orbital} near-orbital drawn, seed {args.seed}); {big.sum()} miss by more "
          f"than {args.floor} m, {(miss > GOAL_M).sum()} by more than {GOAL_M} m; {elapsed:.0f} s")
    shown = [("half-step estimate", "half_step_estimate_m", "o"),
             ("doubled-step indicator", "doubled_step_indicator_m", "s")]
    if errors is not None:
        shown.append(("embedded (FSAL) indicator", "embedded_indicator_m", "x"))
    for name, key, _ in shown:
        ind = np.array([r[key] for r in rows])
        r = ind[big] / miss[big]
        line = (f"  {name}: indicator / true miss: min {r.min():.3g}, 1st pct "
                f"{np.percentile(r, 1):.3g}, median {np.median(r):.3g}, 99th pct "
                f"{np.percentile(r, 99):.3g}, max {r.max():.3g}")
        if key == "half_step_estimate_m":
            wrong = ((miss > GOAL_M) & (ind <= GOAL_M)).sum()
            line += f"; misses above the goal it calls within: {wrong}"
        else:
            screen = (np.array([r_["screened"] for r_ in rows], bool)
                      if key == "doubled_step_indicator_m" else ind > GOAL_M / 3)
            line += (f"; screened (flown again at half the steps): {screen.mean():.1%} of the "
                     f"flights; misses above the goal not screened: "
                     f"{((miss > GOAL_M) & ~screen).sum()}")
        print(line)

    from rocketjax.io.plots import new_figure, save_figure

    fig = new_figure((6.4, 5.2), layout="constrained")
    ax = fig.add_subplot()
    vals = np.concatenate([miss] + [np.array([r[k] for r in rows]) for _, k, _ in shown])
    lo = max(1e-4, float(np.nanmin(vals[vals > 0])) / 2)
    hi = float(np.nanmax(vals)) * 2
    for lab, key, mk in shown:
        ax.scatter(np.maximum(miss, lo), np.maximum([r[key] for r in rows], lo), s=10,
                   marker=mk, label=lab, alpha=0.7)
    xs = np.array([lo, hi])
    ax.plot(xs, xs, "k-", lw=0.8, label="indicator = miss")
    ax.plot(xs, xs / 3, "k--", lw=0.8, label="indicator = miss / 3")
    ax.axvline(GOAL_M, color="tab:red", lw=0.8)
    ax.axhline(GOAL_M / 3, color="tab:red", lw=0.8, ls=":")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlim(lo, hi)
    ax.set_ylim(lo, hi)
    ax.set_xlabel("true landing miss against the reference path [m]")
    ax.set_ylabel("indicator [m]")
    ax.set_title("Per-flight error indicators, default solver")
    ax.legend(fontsize=8, loc="upper left")
    save_figure(fig, out / "indicator_vs_miss.png")
    print(f"  wrote {out / 'indicator_vs_miss.png'} and {out / 'flights.csv'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
