"""A flight's status codes: what happened to one trajectory of a batch.

Failures are values, not exceptions: every flight of a vmapped batch ends with one of these codes
(``FlightSummary.status``), and ``STATUS_NAMES`` gives the names the command line, the JSON and
``samples.csv`` print.
"""

FLYING, LANDED, NO_IMPACT, IMPACT_POWERED, NONFINITE, STEP_LIMIT, INACCURATE = range(7)
STATUS_NAMES = {FLYING: "flying", LANDED: "landed", NO_IMPACT: "no_impact",
                IMPACT_POWERED: "impact_powered", NONFINITE: "nonfinite",
                STEP_LIMIT: "step_limit", INACCURATE: "inaccurate"}

__all__ = ["FLYING", "LANDED", "NO_IMPACT", "IMPACT_POWERED", "NONFINITE", "STEP_LIMIT",
           "INACCURATE", "STATUS_NAMES"]
