"""Physical constants of the seed report's model (SI units, unit in every name).

Source: the seed report (UUM517E course project, Appendix A.9 and A.4), which takes them from
Vallado / Curtis tables: a spherical Earth of the IERS equatorial radius, the EGM96 GM rounded to
seven figures, and the mean sidereal rotation rate.
"""

R_EARTH_M = 6378136.6  # spherical Earth radius [m] (IERS 2003 equatorial radius; seed A.1, A.9)
MU_EARTH_M3_S2 = 3.986004e14  # gravitational parameter [m^3/s^2] (seed A.9)
OMEGA_EARTH_RAD_S = 7.292115e-5  # Earth rotation rate [rad/s], constant, no nutation (seed A.4)

G0_MPS2 = 9.80665  # standard gravity [m/s^2]; only used to report loads in g
DAY_S = 86400.0  # [s]
J2000_JD = 2451545.0  # Julian day of J2000.0 [d]

# Layer boundaries of the seed's three-layer NASA Glenn atmosphere [m].
TROPOPAUSE_M = 11000.0
STRATOPAUSE_M = 25000.0
