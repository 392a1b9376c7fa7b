"""``footprint --population FILE`` and ``footprint --zones FILE --rare``: the command line's risk
products (the casualty expectation, ``analysis.risk``; small zone probabilities by importance
sampling, ``analysis.rare``). ``cli.footprint`` calls :func:`add_arguments`, :func:`prepare`
(before any flight: bad input fails fast) and :func:`finish` (after the footprint's zones)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from rocketjax.cli.shell import UsageError, positive_int

__all__ = ["add_arguments", "prepare", "finish", "text_lines", "casualty_areas", "casualty_of",
           "body_names", "RiskRun", "ESS_WARN"]

ESS_WARN = 30  # fewer effective samples inside a zone than this: a warning


def _area(text):
    import argparse

    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"--casualty-area-m2 must be a number, got {text!r}") from None
    if not (math.isfinite(v) and v >= 0.0):
        raise argparse.ArgumentTypeError(
            f"--casualty-area-m2 must be a finite number >= 0, got {text!r}")
    return v


def add_arguments(p) -> None:
    """``--population FILE``, ``--casualty-area-m2 A``, ``--rare``, ``--rare-samples M``."""
    p.add_argument("--population", metavar="FILE", default=None,
                   help="ESRI ASCII grid (.asc) of people per cell on WGS 84 longitude/latitude: "
                        "the casualty expectation Ec of the samples' impacts (JSON 'risk'; "
                        "with --out, risk.png and risk.csv)")
    p.add_argument("--casualty-area-m2", metavar="A", type=_area, default=None,
                   help="the payload's effective casualty area [m^2] (its debris plus a "
                        "person), for --population (overrides a [payload] casualty_area_m2)")
    p.add_argument("--rare", action="store_true",
                   help="with --zones: each zone's probability by importance sampling about "
                        "its design point (exact gradients), for probabilities too small for "
                        "plain Monte Carlo, for every body (the payload and each spent stage); "
                        "with --out, rare.csv")
    p.add_argument("--rare-samples", metavar="M", type=positive_int("--rare-samples"),
                   default=None, help="importance samples per zone and body (default: "
                                      "--samples)")


@dataclass
class RiskRun:
    """What :func:`prepare` checked: the grid and casualty areas, the rare settings."""

    grid: object = None
    areas: dict | None = None
    rare: bool = False
    rare_samples: int = 0


def casualty_areas(scenario, args) -> dict:
    """Body name -> casualty area [m^2]: the payload's from ``--casualty-area-m2``, else from the
    scenario (a ``payload_casualty_area_m2`` parameter, where the scenario has one); then every
    stage of a scenario with stages whose ``stage_casualty_area_m2`` is above 0 (a spent stage is
    a body where the run's outputs carry its impacts, ``<stage>_status`` ...)."""
    area = getattr(args, "casualty_area_m2", None)
    if area is None:
        try:
            area = float(scenario.params().payload_casualty_area_m2)
        except (AttributeError, TypeError, ValueError):
            area = None
    if area is None:
        raise UsageError("--population needs the payload's casualty area: --casualty-area-m2 A "
                         "(m^2, its debris plus a person) or [payload] casualty_area_m2")
    areas = {"payload": float(area)}
    names = tuple(getattr(scenario.solver.model, "stage_names", ()) or ())
    try:
        stage_areas = np.atleast_1d(np.asarray(scenario.params().stage_casualty_area_m2, float))
    except (AttributeError, TypeError, ValueError):
        stage_areas = np.zeros(0)
    for name, a in zip(names, stage_areas):
        if a > 0:
            areas[name] = float(a)
    return areas


def prepare(args, scenario, zones) -> RiskRun | None:
    """Check the risk options before anything flies; None without any of them."""
    pop = getattr(args, "population", None)
    rare = bool(getattr(args, "rare", False))
    if getattr(args, "rare_samples", None) is not None and not rare:
        raise UsageError("--rare-samples needs --rare")
    if getattr(args, "casualty_area_m2", None) is not None and pop is None:
        raise UsageError("--casualty-area-m2 needs --population FILE")
    if rare and zones is None:
        raise UsageError("--rare needs --zones FILE (the zones whose probabilities it estimates)")
    if rare and getattr(args, "method", "mc") == "linear":
        raise UsageError("--rare: --method linear flies no samples")
    if pop is None and not rare:
        return None
    run = RiskRun(rare=rare, rare_samples=int(args.rare_samples or args.samples))
    if pop is not None:
        if getattr(args, "method", "mc") == "linear":
            raise UsageError("--population: --method linear flies no samples (the casualty "
                             "expectation counts the Monte Carlo impacts)")
        from rocketjax.analysis.risk import PopulationGridError, load_population

        run.areas = casualty_areas(scenario, args)
        if not any(a > 0 for a in run.areas.values()):
            raise UsageError("--population: every casualty area is 0 (give the payload's with "
                             "--casualty-area-m2 A or [payload] casualty_area_m2)")
        try:
            run.grid = load_population(pop)
        except PopulationGridError as e:
            raise UsageError(f"--population {e}") from None
    if rare and scenario.dispersion.names() and not any(
            e.kind != "member" for e in scenario.dispersion.entries):
        raise UsageError("--rare needs a continuous dispersed input (normal or uniform)")
    return run


def body_names(outputs, areas) -> list:
    """The bodies of ``areas`` that a run's outputs carry: the payload (the samples' own
    landing) and every other body with ``<body>_status``, ``<body>_landing_lat_deg`` and
    ``<body>_landing_lon_deg`` outputs."""
    return [k for k in areas if k == "payload" or all(
        f"{k}_{f}" in outputs for f in ("status", "landing_lat_deg", "landing_lon_deg"))]


def _bodies(outputs, areas):
    """The bodies' impacts (``analysis.risk.RiskBody``) of a run's outputs (``OUTPUT_FIELDS``
    arrays and, for spent stages, their ``<body>_...`` columns), for :func:`body_names`."""
    from rocketjax.analysis.risk import RiskBody
    from rocketjax.core.common import has_impact_point, untrustworthy

    out = []
    for name in body_names(outputs, areas):
        pre = "" if name == "payload" else f"{name}_"
        st = np.asarray(outputs[pre + "status"])
        imp = has_impact_point(st)
        out.append(RiskBody(name, areas[name], np.asarray(outputs[pre + "landing_lat_deg"]),
                            np.asarray(outputs[pre + "landing_lon_deg"]), imp,
                            untrustworthy(st)))
    return out


def casualty_of(result, grid, areas):
    """The casualty expectation of a footprint's samples (``analysis.risk``): every sample, from
    memory or, past the samples kept in memory, from the run's chunk files; without those, the
    kept ones (said under ``subsample``)."""
    from rocketjax.analysis.risk import CasualtyAccumulator

    s = result.samples
    areas = {k: areas[k] for k in body_names(s.outputs, areas)}
    acc = CasualtyAccumulator(grid, areas, result.scenario.earth)
    subsample = None
    if s.n_kept == s.n:
        acc.add(_bodies(s.outputs, areas))
    elif s.store is not None:
        for ch in s.chunks():
            acc.add(_bodies(ch.outputs, areas))
    else:
        acc.add(_bodies(s.outputs, areas))
        subsample = f"the first {s.n_kept:,} samples (the others were not kept: use --out)"
    ce = acc.result()
    if subsample:
        ce.doc["subsample"] = subsample
    return ce


def finish(run: RiskRun | None, result, doc, zones, out, *, seed, chunk, devices):
    """Add ``risk`` (and the rare zone rows) to ``doc``; write risk.csv, risk.png, rare.csv.
    Returns (files written, warnings)."""
    if run is None:
        return [], []
    files, warnings = [], []
    if run.grid is not None:
        ce = casualty_of(result, run.grid, run.areas)
        doc["risk"] = ce.doc
        r = ce.doc
        if r["n_outside"]:
            warnings.append(f"{r['n_outside']:,} impact(s) fell outside the population grid or "
                            f"on NODATA cells ({r['n_nodata']:,} of them NODATA): counted as 0 "
                            "people; the grid should cover the whole footprint")
        if out is not None:
            from rocketjax.io.risk import write_risk_files

            files += write_risk_files(out, run.grid, ce, zones)
    if run.rare:
        from rocketjax.analysis.rare import rare_zone_probability

        # every body's rows (the payload's first, then each spent stage's, each in zone order);
        # the rows of "any" body stay plain Monte Carlo
        rows = [r for r in doc.get("zones") or [] if r.get("body", "payload") != "any"]
        rare_tables = []
        seen: dict = {}  # body -> its rows so far: the zone's index
        for row in rows:
            body = row.get("body", "payload")
            i = seen[body] = seen.get(body, -1) + 1
            z = zones[i]
            who = "" if body == "payload" else f" ({body})"
            mc = {k: row[k] for k in ("n_inside", "n_unknown", "p_inside", "ci95_low",
                                      "ci95_high")}
            try:
                rr = rare_zone_probability(result.scenario, z, run.rare_samples, seed,
                                           zone_index=i, chunk=chunk, devices=devices,
                                           check=result.run.check, body=body)
            except ValueError as e:
                if body == "payload":
                    raise UsageError(f"--rare: zone {z.name!r}: {e}") from None
                # a spent stage without a design point (e.g. its origin flight does not come
                # down): its row keeps the plain Monte Carlo count, and says why
                row["rare_error"] = str(e)
                warnings.append(f"--rare: zone {z.name!r}{who}: {e}; its row keeps the plain "
                                "Monte Carlo count")
                continue
            if rr is None:  # the zone holds the nominal landing: plain Monte Carlo
                row.update(method="monte_carlo", effective_samples=float(doc["n_samples"]),
                           n_untrustworthy=row["n_unknown"], design_point=_origin_inputs(
                               result.scenario), beta=0.0, mc=mc)
                continue
            row.update(rr.row)
            row["mc"] = mc
            rare_tables.append((z.name, body, rr.samples))
            if any(d["n_samples"] and not d["converged"] for d in rr.row["design_points"]):
                warnings.append(f"zone {z.name!r}{who}: the design-point search did not "
                                "converge; "
                                "the estimate stays unbiased (its weights are exact) but its "
                                "interval may be wide")
            if rr.row["effective_samples"] < ESS_WARN:
                warnings.append(f"zone {z.name!r}{who}: only {rr.row['effective_samples']:.0f} "
                                "effective samples inside: the normal interval is rough; more "
                                "--rare-samples tighten it")
        doc["rare"] = {"n_samples_per_zone": run.rare_samples,
                       "bodies": list(dict.fromkeys(r.get("body", "payload") for r in rows)),
                       "method": "design point by HL-RF with an Armijo step on exact landing "
                                 "gradients; importance sampling from unit normals about the "
                                 "design points (balance-heuristic weights, members stratified)",
                       "interval": "normal 95 % on the weighted indicators, untrustworthy "
                                   "flights outside (low) and inside (high), clipped at 0"}
        if out is not None and rare_tables:
            from rocketjax.io.risk import write_rare_csv

            write_rare_csv(Path(out) / "rare.csv", rare_tables)
            files.append("rare.csv")
    return files, warnings


def _origin_inputs(scenario):
    from rocketjax.analysis.rare import LatentMap

    lm = LatentMap(scenario.dispersion, scenario.params())
    return {k: float(v[0]) for k, v in lm.values(np.zeros(lm.dim)).items()}


def text_lines(doc) -> list[str]:
    """The text report's risk lines."""
    L = []
    r = doc.get("risk")
    if r is not None:
        L.append(f"  casualty expectation Ec {r['ec']:.4g}  (95 % [{r['ec_ci95_low']:.4g}, "
                 f"{r['ec_ci95_high']:.4g}]; {r['n_outside']:,} impact(s) off the grid or "
                 f"NODATA, {r['n_untrustworthy']:,} untrustworthy)")
        for name, b in r["by_body"].items():
            L.append(f"    {name:<12} casualty area {b['casualty_area_m2']:g} m^2  Ec "
                     f"{b['ec']:.4g}  [{b['ec_ci95_low']:.4g}, {b['ec_ci95_high']:.4g}]")
    if doc.get("rare"):
        L.append("  zones by importance sampling (--rare)")
        rows = doc.get("zones") or []
        several = any(z.get("body", "payload") != "payload" for z in rows)
        for z in rows:
            if z.get("body", "payload") == "any":  # plain Monte Carlo only
                continue
            name = z["name"][:24] if not several else f"{z['name'][:24]} ({z['body']})"
            if z.get("method") == "monte_carlo":
                L.append(f"    {name:<24} holds the nominal landing: plain Monte "
                         f"Carlo {z['p_inside']:.6g}")
                continue
            L.append(f"    {name:<24} {z['p_inside']:.4g}  95 % [{z['ci95_low']:.4g}"
                     f", {z['ci95_high']:.4g}]  beta {z['beta']:.3f}  ESS "
                     f"{z['effective_samples']:.0f}  ({z['n_rare_samples']:,} flights)")
    return L
