"""Every flight of a batch checked: the error indicator, the screen, and the half-step judgement.

A batch (``fly_batch``, the runner behind ``footprint``, ``sweep``, ``iip --samples`` and
``--rare``) flies each flight twice through one compiled function: at its step sizes and at
``COARSE_STEP_SCALE`` (2) times them. For a fourth-order method the error of the first is
about the difference of the two over 2^4 - 1 = 15 (Richardson): that is the flight's error
indicator (landing point, flight time, apogee; each spent stage's landing point). Where the
fixed steps are not yet in RK4's asymptotic range the doubled steps gain less than 16 times the
error and the indicator reads low: on the accuracy campaign's random flights it lies between
0.68 and 1.04 times the half-step estimate (docs/numerics.md). So the indicator alone does not
decide: every flight whose indicator exceeds ``SCREEN_FRACTION`` (a third) of an accuracy goal,
or whose coarse flight ends with another status, is flown again at half the steps and judged by
the half-step estimate (16/15 of the difference), which lies within 0.993-1.000 times the true
miss. A flight is then reported ``inaccurate`` only by that judgement, and a wrong result would
need the indicator to read three times low.

The functions work on host outputs: dicts of NumPy arrays named as the runner's outputs
(``status``, ``landing_lat_deg``, ``landing_lon_deg``, ``flight_time_s``, ``apogee_km``, and
``<body>_status`` / ``<body>_landing_lat_deg`` / ``<body>_landing_lon_deg`` for each spent stage
``<body>``).
"""

from __future__ import annotations

import numpy as np

from rocketjax.core.common import has_impact_point, surface_distance_km
from rocketjax.core.status import IMPACT_POWERED, INACCURATE, LANDED, NO_IMPACT

__all__ = ["RUN_CHECKS", "run_check", "ACCURACY_GOALS", "COARSE_STEP_SCALE",
           "HALF_STEP_SCALE", "SCREEN_FRACTION", "RICHARDSON_RK4", "RICHARDSON_COARSE",
           "INDICATOR_FIELD", "indicator_field", "check_block",
           "estimates", "screen", "judge"]

ACCURACY_GOALS = {"landing_m": 3.0, "flight_time_s": 0.01, "apogee_m": 2.0}
COARSE_STEP_SCALE = 2.0  # the indicator's second flight: every step size doubled
HALF_STEP_SCALE = 0.5  # the error estimate's second flight
SCREEN_FRACTION = 1.0 / 3.0  # re-fly at half the steps above this fraction of a goal
RICHARDSON_RK4 = 16.0 / 15.0  # error of the full-step result from the half-step difference
RICHARDSON_COARSE = 1.0 / 15.0  # ... from the difference to the doubled steps
INDICATOR_FIELD = "landing_error_indicator_m"
RUN_CHECKS = ("estimate", "indicator", "off")  # how a batch run checks its flights


def run_check(check, default_on: bool = True) -> str:
    """A run's check by name (``RUN_CHECKS``; True is ``"estimate"``, False ``"off"``; None the
    default: ``"estimate"``, or ``"off"`` where ``default_on`` is false)."""
    if check is None:
        return "estimate" if default_on else "off"
    if check is True or check is False:
        return "estimate" if check else "off"
    if check not in RUN_CHECKS:
        raise ValueError(f"check must be one of {', '.join(RUN_CHECKS)}, not {check!r}")
    return check


def indicator_field(body: str = "payload") -> str:
    """The output name of a body's landing error indicator (``<body>_...`` for a spent stage)."""
    return INDICATOR_FIELD if body == "payload" else f"{body}_{INDICATOR_FIELD}"


def check_block(mode: str, n_inaccurate) -> dict:
    """The JSON ``check`` block of a batch run: how its flights were checked (``mode``) and how
    many have the status ``inaccurate`` (flagged by the check or by the energy check)."""
    return {"mode": mode, "n_inaccurate": int(n_inaccurate)}


def _name(body, field):
    return field if body == "payload" else f"{body}_{field}"


def _trusted(status):
    return (status == LANDED) | (status == IMPACT_POWERED) | (status == NO_IMPACT)


def estimates(full: dict, other: dict, factor: float, bodies=("payload",)) -> dict:
    """Error estimates of the flights ``full`` from the same flights ``other`` at other step
    sizes: ``factor`` times each difference (``RICHARDSON_RK4`` against half the steps,
    ``RICHARDSON_COARSE`` against doubled ones). Returns ``landing_m`` (NaN where either has no
    impact point or the statuses differ), ``flight_time_s``, ``apogee_m``, ``same`` (the
    statuses agree), and per spent stage ``<body>_landing_m`` and ``<body>_same``."""
    out = {}
    for b in bodies:
        fs = np.asarray(full[_name(b, "status")])
        os_ = np.asarray(other[_name(b, "status")])
        same = fs == os_
        impact = has_impact_point(fs) & same
        with np.errstate(invalid="ignore"):
            d = 1e3 * surface_distance_km(
                np.asarray(full[_name(b, "landing_lat_deg")], float),
                np.asarray(full[_name(b, "landing_lon_deg")], float),
                np.asarray(other[_name(b, "landing_lat_deg")], float),
                np.asarray(other[_name(b, "landing_lon_deg")], float))
        out[_name(b, "landing_m")] = np.where(impact, factor * d, np.nan)
        out[_name(b, "same")] = same
    with np.errstate(invalid="ignore"):
        out["flight_time_s"] = factor * np.abs(np.asarray(full["flight_time_s"], float)
                                               - np.asarray(other["flight_time_s"], float))
        out["apogee_m"] = factor * 1e3 * np.abs(np.asarray(full["apogee_km"], float)
                                                - np.asarray(other["apogee_km"], float))
    return out


def _misses(full: dict, est: dict, bodies, fraction: float) -> dict:
    """Per body: a trusted outcome whose estimate exceeds ``fraction`` of a goal (the payload's
    landing, flight time and apogee; a spent stage's landing) or whose other flight ends with
    another status."""
    g = ACCURACY_GOALS
    out = {}
    for b in bodies:
        fs = np.asarray(full[_name(b, "status")])
        with np.errstate(invalid="ignore"):
            miss = (est[_name(b, "landing_m")] > fraction * g["landing_m"]) | ~est[_name(b, "same")]
            if b == "payload":
                miss |= ((est["flight_time_s"] > fraction * g["flight_time_s"])
                         | (est["apogee_m"] > fraction * g["apogee_m"]))
        out[b] = _trusted(fs) & miss
    return out


def screen(full: dict, coarse: dict, bodies=("payload",)) -> tuple[dict, np.ndarray]:
    """The error indicator of the flights ``full`` from the same flights ``coarse`` at
    ``COARSE_STEP_SCALE`` times the steps, and the flights to fly again at half the steps.
    Returns (``estimates(full, coarse, RICHARDSON_COARSE)``, (n,) bool: some body's trusted
    outcome has an indicator above ``SCREEN_FRACTION`` of a goal, or a coarse flight that ends
    otherwise)."""
    ind = estimates(full, coarse, RICHARDSON_COARSE, bodies)
    miss = _misses(full, ind, bodies, SCREEN_FRACTION)
    return ind, np.logical_or.reduce([miss[b] for b in bodies])


def judge(full: dict, half: dict, bodies=("payload",)) -> tuple[dict, dict]:
    """The half-step judgement of the flights ``full`` (``half``: the same flights at half the
    steps): (``estimates(full, half, RICHARDSON_RK4)``, body -> judged status: INACCURATE where
    a trusted outcome misses a goal by its estimate or its half-step flight ends otherwise, else
    the flight's own status)."""
    est = estimates(full, half, RICHARDSON_RK4, bodies)
    miss = _misses(full, est, bodies, 1.0)
    return est, {b: np.where(miss[b], INACCURATE, np.asarray(full[_name(b, "status")]))
                 .astype(np.int32) for b in bodies}
