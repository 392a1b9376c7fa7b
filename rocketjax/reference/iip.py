"""Independent vacuum instantaneous impact point for the reference path: numerical two-body fall.

Shares no code with ``rocketjax.iip`` (only the constants): the ECI state is integrated under
point-mass gravity ``-mu r / |r|^3`` by SciPy's DOP853 (Hairer, Norsett & Wanner's eighth-order
Dormand-Prince pair with dense output) to the first descending crossing of ``|r| = R``, located by
the solver's event root finding on the dense output. The impact point on the rotating Earth:
the ECI impact position rotated by ``-theta`` with ``theta = gmst0 + omega (t + tof)``, geocentric
latitude and longitude by plain trigonometry.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.integrate import solve_ivp

from rocketjax.core.constants import MU_EARTH_M3_S2, OMEGA_EARTH_RAD_S, R_EARTH_M

__all__ = ["reference_vacuum_iip"]


def reference_vacuum_iip(r_eci_m, v_eci_mps, t_s=0.0, gmst0_deg=0.0, *, mu_m3_s2=MU_EARTH_M3_S2,
                         radius_m=R_EARTH_M, rtol=1e-12, atol=1e-6, max_tof_s=1e6) -> dict:
    """Vacuum IIP of one ECI state by numerical integration of the two-body fall.

    Args:
      r_eci_m, v_eci_mps: (3,) ECI position [m] and inertial velocity [m/s].
      t_s: time of the state after launch [s]; gmst0_deg: sidereal angle at launch [deg].
      rtol, atol: DOP853 tolerances (atol on metres and m/s alike).
      max_tof_s: how long to integrate before giving up ("no_impact").
    Returns:
      dict: ``status`` ("impact", "below_surface" or "no_impact"), ``tof_s``,
      ``impact_time_s``, ``lat_deg``, ``lon_deg``, ``r_eci_m``, ``v_eci_mps`` (NaN unless
      "impact").
    """
    y0 = np.concatenate([np.asarray(r_eci_m, float), np.asarray(v_eci_mps, float)])
    nan3 = np.full(3, math.nan)
    out = {"status": "no_impact", "tof_s": math.nan, "impact_time_s": math.nan,
           "lat_deg": math.nan, "lon_deg": math.nan, "r_eci_m": nan3, "v_eci_mps": nan3}
    if math.sqrt(y0[0] ** 2 + y0[1] ** 2 + y0[2] ** 2) < radius_m - 1e-3:
        out["status"] = "below_surface"
        return out

    def rhs(_t, y):
        x, yy, z = y[0], y[1], y[2]
        k = -mu_m3_s2 / (x * x + yy * yy + z * z) ** 1.5
        return [y[3], y[4], y[5], k * x, k * yy, k * z]

    def ground(_t, y):
        return math.sqrt(y[0] ** 2 + y[1] ** 2 + y[2] ** 2) - radius_m

    ground.terminal = True
    ground.direction = -1.0
    sol = solve_ivp(rhs, (0.0, max_tof_s), y0, method="DOP853", rtol=rtol, atol=atol,
                    events=ground, dense_output=False)
    if not len(sol.t_events[0]):
        return out
    tof = float(sol.t_events[0][0])
    y = sol.y_events[0][0]
    theta = math.radians(gmst0_deg) + OMEGA_EARTH_RAD_S * (t_s + tof)
    c, s = math.cos(theta), math.sin(theta)
    x, yy, z = c * y[0] + s * y[1], -s * y[0] + c * y[1], y[2]
    out.update(status="impact", tof_s=tof, impact_time_s=t_s + tof,
               lat_deg=math.degrees(math.atan2(z, math.hypot(x, yy))),
               lon_deg=math.degrees(math.atan2(yy, x)), r_eci_m=np.array(y[:3]),
               v_eci_mps=np.array(y[3:]))
    return out
