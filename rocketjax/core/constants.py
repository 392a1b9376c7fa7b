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

# The WGS 84 Earth ([earth] model = "wgs84"). Defining constants of WGS 84 (NIMA TR8350.2, third
# edition, 2000, Table 3.1): semi-major axis, flattening, GM with the atmosphere; the rotation rate
# there is 7.292115e-5 rad/s, the value of OMEGA_EARTH_RAD_S above.
WGS84_A_M = 6378137.0  # semi-major (equatorial) axis [m]
WGS84_F = 1.0 / 298.257223563  # flattening [-]
WGS84_GM_M3_S2 = 3.986004418e14  # gravitational parameter [m^3/s^2]
# Second zonal harmonic, reference radius WGS84_A_M: J2 = -sqrt(5) C20bar with the EGM96 tide-free
# C20bar = -0.484165371736e-3 (Lemoine et al. 1998, NASA/TP-1998-206861), rounded to 9 figures.
WGS84_J2 = 1.08262668e-3  # [-]
# Derived (exact functions of the two above).
WGS84_B_M = WGS84_A_M * (1.0 - WGS84_F)  # semi-minor (polar) axis [m]
WGS84_E2 = WGS84_F * (2.0 - WGS84_F)  # first eccentricity squared [-]
