"""Landing error against RK4 step count: uniform steps, graded steps, graded steps with located
events, and the default (graded steps, located events and the time-scale cap), each refined by
``step_scale``, on the seed's nominal flight against the reference path.

    python3 studies/convergence.py [--out studies/out/convergence]

Prints the table and the fitted order (slope of log error against log step count), and writes
convergence.png and convergence.json.
"""

import argparse
import json
from pathlib import Path

import jax
import numpy as np

import rocketjax as rj
from rocketjax.core.common import surface_distance_km
from rocketjax.reference.flight import reference_flight


def miss_m(lat0, lon0, lat1, lon1):
    return 1e3 * float(surface_distance_km(lat0, lon0, lat1, lon1))


NO_CAP = 1e9  # a time-scale fraction so large that the cap never binds


def schemes():
    """Solver settings of each scheme; every one is refined by ``step_scale = 1 / factor``."""
    d = rj.SolverConfig(max_flight_time_s=3000.0)
    return {
        "uniform": d._replace(grading_exponent=1.0, upper_coast_step_s=d.coast_step_s,
                              locate_events=False, time_scale_fraction=NO_CAP),
        "graded": d._replace(locate_events=False, time_scale_fraction=NO_CAP),
        "graded + events": d._replace(time_scale_fraction=NO_CAP),
        "default (+ time-scale cap)": d,
    }


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="studies/out/convergence")
    ap.add_argument("--factors", default="0.25,0.35,0.5,0.7,1,1.4,2,2.8,4")
    args = ap.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)

    p = rj.default_scenario().params()
    ref = reference_flight(p)
    factors = [float(f) for f in args.factors.split(",")]
    rows = {name: [] for name in schemes()}
    for f in factors:
        for name, cfg in schemes().items():
            s = jax.device_get(rj.fly_jit(rj.as_params(p), cfg, step_scale=1.0 / f))
            err = miss_m(ref["landing_lat_deg"], ref["landing_lon_deg"], s.landing_lat_deg,
                         s.landing_lon_deg)
            rows[name].append(dict(factor=f, steps=int(s.n_steps), miss_m=float(err),
                                   status=rj.status_name(s.status)))

    print(f"{'scheme':28s} {'factor':>6s} {'steps':>7s} {'landing miss [m]':>18s}")
    for name, rs in rows.items():
        for r in rs:
            print(f"{name:28s} {r['factor']:6.2f} {r['steps']:7d} {r['miss_m']:18.4f}")
    orders = {}
    for name, rs in rows.items():
        # fit where the error is above the reference's own noise (~1 cm) and the flight landed
        pts = [(r["steps"], r["miss_m"]) for r in rs
               if r["miss_m"] > 0.05 and r["status"] == "landed"]
        if len(pts) >= 3:
            n, e = np.log(np.array(pts)).T
            orders[name] = float(-np.polyfit(n, e, 1)[0])
    print("fitted order (slope of log miss vs log steps):",
          ", ".join(f"{k}: {v:.2f}" for k, v in orders.items()))

    import matplotlib.ticker

    from rocketjax.io.plots import new_figure, save_figure

    fig = new_figure((7, 5))
    ax = fig.subplots()
    for name, rs in rows.items():
        ax.loglog([r["steps"] for r in rs], [max(r["miss_m"], 1e-3) for r in rs], "o-",
                  label=f"{name} (order {orders.get(name, float('nan')):.1f})")
    ev = rows["default (+ time-scale cap)"]
    n0, e0 = ev[0]["steps"], ev[0]["miss_m"]
    nn = np.array([n0, ev[-1]["steps"]])
    ax.loglog(nn, e0 * (nn / n0) ** -4.0, "k--", lw=0.8, label="slope -4")
    ax.axhline(2.0, color="grey", lw=0.8, ls=":", label="2 m goal")
    ticks = [200, 300, 500, 1000, 2000, 3000, 5000]
    ax.set_xticks(ticks, [str(t) for t in ticks])
    ax.xaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())
    ax.set_xlabel("RK4 steps for the nominal flight")
    ax.set_ylabel("landing miss against the reference [m]")
    ax.set_title("Seed nominal flight: fixed-step RK4 convergence")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend()
    fig.tight_layout()
    save_figure(fig, out / "convergence.png")
    (out / "convergence.json").write_text(json.dumps({"rows": rows, "orders": orders}, indent=2))
    print(f"wrote {out / 'convergence.png'}")


if __name__ == "__main__":
    main()
