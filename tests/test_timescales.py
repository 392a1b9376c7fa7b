"""Tests of rocketjax.timescales: the seed's Julian day, Koblick's GMST and GAST."""

import datetime as dt

import numpy as np
import pytest

from rocketjax.core import timescales as ts

SEED_EPOCH = "2021-01-11T09:15:30"


def test_julian_day_of_seed_epoch_matches_report_formula():
    # J0(2021, 1, 11) = 2459225.5 (Curtis Eq. 5.48), plus (9 + 15/60 + 30/3600) / 24.
    assert ts.j0(2021, 1, 11) == 2459225.5
    assert ts.julian_day(SEED_EPOCH) == pytest.approx(2459225.8857638887, abs=1e-9)


def test_julian_day_curtis_example_5_4():
    # Curtis, Orbital Mechanics for Engineering Students, Example 5.4: 12 May 2004 14:45:30 UT,
    # J0 = 2453137.5, JD = 2453138.115 (printed to 3 decimals).
    assert ts.j0(2004, 5, 12) == 2453137.5
    assert ts.julian_day("2004-05-12T14:45:30") == pytest.approx(2453138.115, abs=5e-4)


def test_string_and_datetime_inputs_agree():
    jd = ts.julian_day(SEED_EPOCH)
    assert ts.julian_day(dt.datetime(2021, 1, 11, 9, 15, 30)) == jd
    assert ts.julian_day(SEED_EPOCH + "Z") == jd
    assert ts.julian_day("2021-01-11 09:15:30") == jd
    # an aware epoch is converted to UTC (Istanbul is UTC+3)
    assert ts.julian_day("2021-01-11T12:15:30+03:00") == jd
    tz = dt.timezone(dt.timedelta(hours=3))
    assert ts.julian_day(dt.datetime(2021, 1, 11, 12, 15, 30, tzinfo=tz)) == jd
    # fractional seconds are kept
    assert ts.julian_day("2021-01-11T09:15:30.5") == pytest.approx(jd + 0.5 / 86400, abs=1e-9)


def test_gmst_published_examples():
    # Koblick's JD2GMST is the USNO approximation (about 1e-6 deg from IAU 1982 near 2000).
    # Curtis Example 5.6: 3 March 2004 04:30:00 UT, theta_G = 228.79354 deg.
    assert ts.gmst_deg(ts.julian_day("2004-03-03T04:30:00")) == pytest.approx(228.79354, abs=1e-5)
    # Vallado, Fundamentals of Astrodynamics and Applications, Example 3-5:
    # 20 August 1992 12:14:00 UT1, GMST = 152.578787886 deg.
    assert ts.gmst_deg(ts.julian_day("1992-08-20T12:14:00")) == pytest.approx(152.578787886,
                                                                             abs=1e-5)


def test_gmst_is_continuous_across_midnight_and_rotates_sidereally():
    jd_mid = ts.julian_day("2021-01-12T00:00:00")
    eps = 1e-6  # days
    before, after = ts.gmst_deg(jd_mid - eps), ts.gmst_deg(jd_mid + eps)
    rate_deg_per_day = 360.98564736629
    assert (after - before) % 360.0 == pytest.approx(2 * eps * rate_deg_per_day, abs=1e-6)
    # one hour later, the sidereal angle advances by 15.041 deg
    jd = ts.julian_day(SEED_EPOCH)
    step = (ts.gmst_deg(jd + 1 / 24) - ts.gmst_deg(jd)) % 360.0
    assert step == pytest.approx(rate_deg_per_day / 24, abs=1e-7)


def test_gmst_vectorised_matches_scalar():
    jds = ts.julian_day(SEED_EPOCH) + np.linspace(-3.0, 3.0, 13)
    vec = ts.gmst_deg(jds)
    assert vec.shape == jds.shape
    np.testing.assert_allclose(vec, [ts.gmst_deg(float(j)) for j in jds], rtol=0, atol=1e-12)


@pytest.mark.parametrize("variant, expected", [("koblick2010", -0.00329), ("corrected", -0.00406)])
def test_gast_minus_gmst_at_seed_epoch(variant, expected):
    jd = ts.julian_day(SEED_EPOCH)
    diff = ts.gast_minus_gmst_deg(SEED_EPOCH, variant)
    assert diff == pytest.approx(expected, abs=1e-5)
    assert diff == pytest.approx(ts.equation_of_equinoxes_deg(jd, variant), abs=1e-12)
    assert ts.gast_deg(jd, variant) == pytest.approx((ts.gmst_deg(jd) + diff) % 360.0, abs=1e-10)
    assert ts.gast_minus_gmst_deg(jd, variant) == diff  # a Julian day works as well


def test_corrected_equation_of_equinoxes_is_physical():
    # |Delta psi cos eps| stays below about 1.2 s of time (0.005 deg) in any epoch.
    jds = ts.J2000_JD + np.linspace(-20 * 365.25, 50 * 365.25, 2001)
    eqeq = ts.equation_of_equinoxes_deg(jds, "corrected")
    assert np.max(np.abs(eqeq)) < 0.0050
    assert np.max(np.abs(eqeq)) > 0.0040  # the 18.6-year nutation term is there


def test_unknown_variant_rejected():
    with pytest.raises(ValueError):
        ts.gast_deg(2459225.9, variant="iau2006")
    assert ts.DEFAULT_GAST_VARIANT in ts.GAST_VARIANTS
