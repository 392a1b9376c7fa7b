"""Julian day and sidereal time exactly as the seed report computes them (host-side NumPy).

Sources:

* ``julian_day``: the seed report's ``J0`` and ``getJDay`` (Appendix A.9), i.e. Curtis, *Orbital
  Mechanics for Engineering Students*, Eq. (5.48) (Boulet's formula, valid 1901-2099) plus UT/24.
* ``gmst_deg``: Darin Koblick's ``JD2GMST`` (used by the report's ``ECEFtoECI``, A.4), the USNO
  approximate formula ``GMST = 6.697374558 + 0.06570982441908 D0 + 1.00273790935 H + 0.000026 T^2``
  hours, D0 days from J2000 to the previous midnight, H hours since that midnight.
* ``gast_deg``: Koblick's ``JD2GAST`` (used by the report's ``ECItoECEF`` and ``ECIconvLLA``,
  A.5 and A.6): GMST plus the equation of the equinoxes ``dPSI cos(EPSILONm + dEPSILON)``, with a
  four-term nutation series. Two versions of the mean obliquity ``EPSILONm`` circulate:

  - ``"koblick2010"``: ``EPSILONm = 84381448 - 46.8150 T - 0.00059 T^2 + 0.001813 T^3``, the IAU
    1976 obliquity in *milli-arcseconds* (84381.448 arcsec) with arcsecond rates, fed unconverted
    into ``cosd`` as degrees (a units slip; MATLAB's ``cosd`` reduces it mod 360 exactly);
  - ``"corrected"``: ``EPSILONm = 23.439291 - 0.0130111 T - 1.64e-7 T^2 + 5.04e-7 T^3`` degrees.

Which one the report ran is measured against the reference path in docs/numerics.md ("Output
frames"): Koblick's 2010 code, so ``DEFAULT_GAST_VARIANT`` is ``"koblick2010"``.
"""

from __future__ import annotations

import datetime as _dt
import math

import numpy as np

from rocketjax.core.constants import J2000_JD

GAST_VARIANTS = ("koblick2010", "corrected")
DEFAULT_GAST_VARIANT = "koblick2010"

_DAYS_PER_CENTURY = 36525.0


def _fix(x: float) -> int:
    """MATLAB ``fix``: truncate toward zero."""
    return int(math.trunc(x))


def _as_utc_datetime(epoch) -> _dt.datetime:
    """Normalise a ``datetime`` or ISO-8601 string to a naive UTC ``datetime``.

    Naive inputs are taken as UTC; aware ones are converted to UTC.
    """
    if isinstance(epoch, str):
        text = epoch.strip()
        if text.endswith(("Z", "z")):
            text = text[:-1] + "+00:00"
        epoch = _dt.datetime.fromisoformat(text)
    elif isinstance(epoch, _dt.date) and not isinstance(epoch, _dt.datetime):
        epoch = _dt.datetime(epoch.year, epoch.month, epoch.day)
    if not isinstance(epoch, _dt.datetime):
        raise TypeError(f"epoch must be a datetime or an ISO-8601 string, got {type(epoch)!r}")
    if epoch.tzinfo is not None:
        epoch = epoch.astimezone(_dt.UTC).replace(tzinfo=None)
    return epoch


def j0(year: int, month: int, day: int) -> float:
    """Julian day at 0 h UT, the seed's ``J0`` (Curtis Eq. 5.48), valid for 1901-2099.

    Args:
      year: calendar year, 1901..2099.
      month: 1..12.
      day: 1..31.

    Returns:
      Julian day number at 0 h UT [d].
    """
    return (367 * year - _fix(7 * (year + _fix((month + 9) / 12)) / 4)
            + _fix(275 * month / 9) + day + 1721013.5)


def julian_day(epoch) -> float:
    """Julian day of an epoch, as the seed's ``getJDay``: ``J0(y, m, d) + UT/24``.

    Args:
      epoch: ``datetime.datetime`` (naive means UTC) or ISO-8601 string such as
        ``"2021-01-11T09:15:30"`` (an offset or ``Z`` is honoured).

    Returns:
      Julian day [d] (UT taken as UTC, as the report does).
    """
    t = _as_utc_datetime(epoch)
    second = t.second + t.microsecond * 1e-6
    ut_h = t.hour + t.minute / 60 + second / 3600
    return j0(t.year, t.month, t.day) + ut_h / 24


def _sind(x):
    """``sind`` with exact reduction mod 360 first, as MATLAB does for large arguments."""
    return np.sin(np.deg2rad(np.remainder(x, 360.0)))


def _cosd(x):
    """``cosd`` with exact reduction mod 360 first, as MATLAB does for large arguments."""
    return np.cos(np.deg2rad(np.remainder(x, 360.0)))


def gmst_deg(jd):
    """Greenwich mean sidereal time, Koblick's ``JD2GMST`` (USNO approximate formula).

    Args:
      jd: Julian day (UT1, here UTC) [d], scalar or array.

    Returns:
      GMST in [0, 360) [deg], float or array like ``jd``.
    """
    jd = np.asarray(jd, dtype=np.float64)
    jd_floor = np.floor(jd)
    # MATLAB: JD0 = floor-0.5 where JD > floor-0.5 (always), then floor+0.5 where JD > floor+0.5.
    jd0 = np.where(jd > jd_floor + 0.5, jd_floor + 0.5, jd_floor - 0.5)
    hours = (jd - jd0) * 24.0
    d = jd - J2000_JD
    d0 = jd0 - J2000_JD
    t = d / _DAYS_PER_CENTURY
    gmst_h = np.mod(6.697374558 + 0.06570982441908 * d0 + 1.00273790935 * hours
                    + 0.000026 * t**2, 24.0)
    out = gmst_h * 15.0
    return float(out) if out.ndim == 0 else out


def mean_obliquity_deg(jd, variant: str = DEFAULT_GAST_VARIANT):
    """``EPSILONm`` of Koblick's ``JD2GAST`` in the chosen variant (see the module docstring).

    Args:
      jd: Julian day [d].
      variant: ``"koblick2010"`` (the unconverted milli-arcsecond number) or ``"corrected"``.

    Returns:
      The number the code passes to ``cosd`` as degrees.
    """
    t = (np.asarray(jd, dtype=np.float64) - J2000_JD) / _DAYS_PER_CENTURY
    if variant == "koblick2010":
        return 84381448 - 46.8150 * t - 0.00059 * t**2 + 0.001813 * t**3
    if variant == "corrected":
        return 23.439291 - 0.0130111 * t - 1.64e-7 * t**2 + 5.04e-7 * t**3
    raise ValueError(f"unknown GAST variant {variant!r}; expected one of {GAST_VARIANTS}")


def equation_of_equinoxes_deg(jd, variant: str = DEFAULT_GAST_VARIANT):
    """GAST - GMST of Koblick's ``JD2GAST``: ``dPSI cosd(EPSILONm + dEPSILON)`` [deg].

    Args:
      jd: Julian day [d], scalar or array.
      variant: ``"koblick2010"`` or ``"corrected"`` (see the module docstring).

    Returns:
      The equation of the equinoxes [deg] (not wrapped), float or array.
    """
    jd = np.asarray(jd, dtype=np.float64)
    t = (jd - J2000_JD) / _DAYS_PER_CENTURY
    eps_m = mean_obliquity_deg(jd, variant)
    l_sun = 280.4665 + 36000.7698 * t
    l_moon = 218.3165 + 481267.8813 * t
    omega = 125.04452 - 1934.136261 * t
    dpsi = (-17.20 * _sind(omega) - 1.32 * _sind(2 * l_sun) - 0.23 * _sind(2 * l_moon)
            + 0.21 * _sind(2 * omega)) / 3600.0
    deps = (9.20 * _cosd(omega) + 0.57 * _cosd(2 * l_sun) + 0.10 * _cosd(2 * l_moon)
            - 0.09 * _cosd(2 * omega)) / 3600.0
    out = dpsi * _cosd(eps_m + deps)
    return float(out) if out.ndim == 0 else out


def gast_deg(jd, variant: str = DEFAULT_GAST_VARIANT):
    """Greenwich apparent sidereal time, Koblick's ``JD2GAST``: ``mod(GMST + EqEq, 360)``.

    Args:
      jd: Julian day [d], scalar or array.
      variant: ``"koblick2010"`` or ``"corrected"`` mean obliquity (see the module docstring).

    Returns:
      GAST in [0, 360) [deg], float or array like ``jd``.
    """
    out = np.mod(np.asarray(gmst_deg(jd)) + np.asarray(equation_of_equinoxes_deg(jd, variant)),
                 360.0)
    return float(out) if out.ndim == 0 else out


def gast_minus_gmst_deg(epoch, variant: str = DEFAULT_GAST_VARIANT) -> float:
    """GAST - GMST at an epoch, wrapped to (-180, 180] [deg]: the seed's output-frame offset.

    Args:
      epoch: ``datetime`` (naive = UTC) or ISO-8601 string, or a Julian day as a float.
      variant: ``"koblick2010"`` or ``"corrected"``.

    Returns:
      The offset [deg].
    """
    jd = float(epoch) if isinstance(epoch, (int, float, np.floating)) else julian_day(epoch)
    diff = gast_deg(jd, variant) - gmst_deg(jd)
    return float(-(np.mod(-diff + 180.0, 360.0) - 180.0))
