"""A flight's status codes: what happened to one trajectory of a batch.

Failures are values, not exceptions: every flight of a vmapped batch ends with one of these codes
(``FlightSummary.status``), and ``STATUS_NAMES`` gives the names the command line, the JSON and
``samples.csv`` print.
"""

(FLYING, LANDED, NO_IMPACT, IMPACT_POWERED, NONFINITE, STEP_LIMIT, INACCURATE, ORBIT,
 NO_LIFTOFF) = range(9)
STATUS_NAMES = {FLYING: "flying", LANDED: "landed", NO_IMPACT: "no_impact",
                IMPACT_POWERED: "impact_powered", NONFINITE: "nonfinite",
                STEP_LIMIT: "step_limit", INACCURATE: "inaccurate", ORBIT: "orbit",
                NO_LIFTOFF: "no_liftoff"}
# A flight whose osculating orbit at the last burnout has its perigee this high above the Earth's
# (equatorial) radius ends there with status ORBIT [m].
ORBIT_PERIGEE_M = 150000.0

__all__ = ["FLYING", "LANDED", "NO_IMPACT", "IMPACT_POWERED", "NONFINITE", "STEP_LIMIT",
           "INACCURATE", "ORBIT", "NO_LIFTOFF", "ORBIT_PERIGEE_M", "STATUS_NAMES"]
