"""rocketjax's kernel against the independent reference path on the vehicle cases of
studies/vehicle_accuracy.py (each feature alone and together): the status, the landing point
within 3 m, the flight time within 0.01 s and the apogee within 2 m."""

import sys
from pathlib import Path

import pytest

from rocketjax.scenario import vehicle as vehicle_sections

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "studies"))
import vehicle_accuracy  # noqa: E402

CASES = vehicle_accuracy.cases()

pytestmark = pytest.mark.skipif(not vehicle_sections.KERNEL_FLIES,
                                reason="the kernel does not fly the vehicle sections yet")


@pytest.mark.parametrize("label, data", CASES, ids=[c[0][:40] for c in CASES])
def test_kernel_against_the_reference(label, data):
    row = vehicle_accuracy.compare(label, data)
    assert row["status"] == row["ref_status"], row
    if row["ref_status"] in ("landed", "impact_powered"):
        assert row["landing_m"] <= 3.0, row
    assert row["flight_time_s"] <= 0.01, row
    assert row["apogee_m"] <= 2.0, row
