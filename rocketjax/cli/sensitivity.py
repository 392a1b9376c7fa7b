"""``rocketjax sensitivity``: exact derivatives at the nominal flight, and the linear budget."""

from __future__ import annotations

import math

import numpy as np

from rocketjax.analysis.sensitivity import OUTPUTS, sensitivities, unit_of
from rocketjax.cli.latlon import latlon_text
from rocketjax.cli.shell import CommandResult, flight_exit_code, flight_status_note
from rocketjax.io.jsonfile import write_json

__all__ = ["NAME", "HELP", "DESCRIPTION", "add_arguments", "format_table",
           "format_wind_weighting", "run"]

NAME = "sensitivity"
HELP = "exact derivatives at the nominal flight"
DESCRIPTION = ("Exact derivatives (forward mode through the located events) of the landing point, "
               "range, flight time, apogee, maximum dynamic pressure and speed with respect to "
               "every numeric [launch]/[vehicle] key at the nominal flight (cd_scale in place of "
               "cd with an [aerodynamics] table, and every dispersed scale factor), with a "
               "[dispersion] the linear variance budget of the landing point (an ensemble member "
               "drawn by wind_member has no derivative and is left out), and with a [wind] "
               "profile the wind-weighting table: the landing point's derivatives with respect "
               "to every wind node and the classical wind-weighting fractions. --out DIR writes "
               "sensitivity.json.")


def add_arguments(p) -> None:
    pass


def _fmt(v):
    if not math.isfinite(v):
        return "nan"
    if v == 0.0:
        return "0"
    a = abs(v)
    if 1e-3 <= a < 1e6:
        return f"{v:.6g}"
    return f"{v:.4e}"


def format_table(jac, inputs, outputs, columns_per_block=6):
    """Rows outputs, columns inputs, units in the headers, in blocks of a few columns."""
    jac = np.asarray(jac)
    row_labels = [f"{o} [{unit_of(o)}]" for o in outputs]
    w0 = max(len(s) for s in row_labels) + 2
    lines = []
    for start in range(0, len(inputs), columns_per_block):
        cols = list(range(start, min(start + columns_per_block, len(inputs))))
        heads = [inputs[c] for c in cols]
        units = [f"per {unit_of(inputs[c])}" for c in cols]
        ws = [max(13, len(h) + 2, len(u) + 2) for h, u in zip(heads, units)]
        lines.append("d output / d".ljust(w0) + "".join(h.rjust(w) for h, w in zip(heads, ws)))
        lines.append("".ljust(w0) + "".join(u.rjust(w) for u, w in zip(units, ws)))
        for r, label in enumerate(row_labels):
            lines.append(label.ljust(w0) + "".join(_fmt(float(jac[r, c])).rjust(w)
                                                   for c, w in zip(cols, ws)))
        lines.append("")
    return "\n".join(lines)


def format_wind_weighting(rows) -> str:
    """The wind-weighting table: per wind node, the landing shift [km] per m/s of its east and
    north wind, and the classical wind-weighting fraction."""
    lines = ["Wind weighting (exact; landing shift per m/s of wind at each node, member 0):",
             f"  {'altitude m':>11}{'dE/dE_w':>12}{'dN/dE_w':>12}{'dE/dN_w':>12}{'dN/dN_w':>12}"
             f"{'fraction':>10}",
             f"  {'':>11}{'km per m/s':>12}{'km per m/s':>12}{'km per m/s':>12}"
             f"{'km per m/s':>12}{'':>10}"]
    for r in rows:
        f = r["fraction"]
        lines.append(f"  {r['altitude_m']:>11.1f}{_fmt(r['d_east_km_per_east_mps']):>12}"
                     f"{_fmt(r['d_north_km_per_east_mps']):>12}"
                     f"{_fmt(r['d_east_km_per_north_mps']):>12}"
                     f"{_fmt(r['d_north_km_per_north_mps']):>12}"
                     + (f"{100 * f:>9.2f}%" if f is not None else f"{'n/a':>10}"))
    lines.append("  fraction: the node's share of the down-range shift per m/s of wind toward the "
                 "launch azimuth (the fractions sum to 1)")
    return "\n".join(lines)


def run(scenario, args) -> CommandResult:
    """The Jacobian at the scenario's nominal flight and the variance budget of its dispersion."""
    result = sensitivities(scenario)
    doc, status, nominal, jac = result.to_dict(), result.status, result.nominal, result.jacobian
    text = [f"Sensitivity at the nominal flight ({status}; {scenario.source})",
            "  landing {}, range {:.3f} km, flight time {:.2f} s".format(
                latlon_text(nominal["landing_lat_deg"], nominal["landing_lon_deg"]),
                nominal["range_km"], nominal["flight_time_s"]),
            "", "Jacobian (exact, jax.jacfwd through the located events):", ""]
    if status == "inaccurate":
        text.insert(2, "  note: the flight misses the integrator's accuracy goals (landing error "
                       f"estimate {result.landing_error_estimate_m:.3g} m): its derivatives are "
                       "not to be trusted either; refine [solver]")
    elif status != "landed":
        text.insert(2, f"  note: the flight ends {status}, not landed: the landing rows are "
                       "derivatives of its final state")
    text.append(format_table(jac, result.inputs, OUTPUTS))
    budget = result.variance_budget
    if budget is not None:
        text.append("Landing-point variance budget (linear, J Sigma J^T, east/north km):")
        text.append(f"  sigma east {budget['sigma_east_km']:.4g} km, sigma north "
                    f"{budget['sigma_north_km']:.4g} km, total variance "
                    f"{budget['total_variance_km2']:.4g} km^2")
        text.append(f"  {'input':<22}{'1-sigma':>12}{'east km':>12}{'north km':>12}"
                    f"{'var km^2':>12}{'share':>9}")
        for r in budget["inputs"]:
            text.append(f"  {r['name']:<22}{_fmt(r['sigma']):>12}{_fmt(r['east_km']):>12}"
                        f"{_fmt(r['north_km']):>12}{_fmt(r['variance_km2']):>12}"
                        f"{100 * r['share']:>8.2f}%")
        if budget.get("excluded_inputs"):
            text.append(f"  left out: {', '.join(budget['excluded_inputs'])} (an ensemble member "
                        "has no derivative; the nominal flies member 0)")
    if result.wind_weighting is not None:
        text += ["", format_wind_weighting(result.wind_weighting)]
    files = []
    if getattr(args, "out", None) is not None:
        path = args.out / "sensitivity.json"
        write_json(path, doc)
        files.append(str(path))
        text.append(f"Wrote {path}")
    warnings = ([f"the nominal flight misses the integrator's accuracy goals (landing error "
                 f"estimate {result.landing_error_estimate_m:.3g} m; exit status 6): finer "
                 "[solver] settings "
                 "(e.g. a smaller time_scale_fraction or more powered_steps) bring it down"]
                if status == "inaccurate" else [])
    if status != "inaccurate":
        note = flight_status_note(status)
        if note:
            warnings.append(note)
    return CommandResult(json=doc, text="\n".join(text), files=files, warnings=warnings,
                         exit_code=flight_exit_code(status))
