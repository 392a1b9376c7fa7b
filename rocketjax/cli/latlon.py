"""Latitudes and longitudes in the text reports: one form everywhere, ``36.441200 N 76.014400 W``
(magnitude and hemisphere letter; never a signed degree with a fixed letter)."""

from __future__ import annotations

import math

__all__ = ["lat_text", "lon_text", "latlon_text"]


def _hemisphere(x, pos, neg, digits):
    if x is None or not math.isfinite(x):
        return "n/a"
    text = f"{abs(x):.{digits}f}"
    if float(text) == 0.0:  # -0.000000 is 0.000000 N, not S
        return f"{text} {pos}"
    return f"{text} {pos if x >= 0 else neg}"


def lat_text(lat_deg, digits: int = 6) -> str:
    """A latitude [deg] as ``12.345678 N`` / ``12.345678 S`` ("n/a" if not finite)."""
    return _hemisphere(lat_deg, "N", "S", digits)


def lon_text(lon_deg, digits: int = 6) -> str:
    """A longitude [deg] as ``12.345678 E`` / ``12.345678 W``, wrapped into [-180, 180] first
    ("n/a" if not finite)."""
    if lon_deg is not None and math.isfinite(lon_deg) and not -180.0 <= lon_deg <= 180.0:
        lon_deg = (lon_deg + 180.0) % 360.0 - 180.0
    return _hemisphere(lon_deg, "E", "W", digits)


def latlon_text(lat_deg, lon_deg, sep: str = " ", digits: int = 6) -> str:
    """``lat_text`` and ``lon_text`` joined by ``sep``."""
    return f"{lat_text(lat_deg, digits)}{sep}{lon_text(lon_deg, digits)}"
