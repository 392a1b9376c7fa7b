"""rocketjax's kernel against the independent reference path on the vehicle cases of
studies/vehicle_accuracy.py (each feature alone and together): the status, the landing point
within 3 m, the flight time within 0.01 s and the apogee within 2 m. Two cases in the fast suite
(each compiles its own kernel), the others marked slow."""

import sys
from pathlib import Path

import pytest

from rocketjax.scenario import vehicle as vehicle_sections

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "studies"))
import vehicle_accuracy  # noqa: E402

CASES = vehicle_accuracy.cases()
FAST = ("three stages + guidance + pressure thrust, from rest",
        "rail + M1670 curve + stage cd(Mach), WGS84, 1976, ground 1400 m",
        "M1670 curve + stage cd(Mach), WGS84, 1976, ground 1400 m, 25 m/s")
# what the kernel does not fly yet: the rail (lift-off, rail exit) and the orbit status
NOT_YET = {label: "the kernel has no rail yet" for label, data in CASES
           if "rail_length_m" in data.get("launch", {})}
NOT_YET["three-stage launcher to orbit"] = "the kernel has no orbit status yet"


@pytest.fixture(autouse=True)
def _kernel_flies(monkeypatch):
    monkeypatch.setattr(vehicle_sections, "KERNEL_FLIES", True)


def _params():
    out = []
    for label, data in CASES:
        marks = [] if label in FAST else [pytest.mark.slow]
        if label in NOT_YET:
            marks.append(pytest.mark.skip(reason=NOT_YET[label]))
        out.append(pytest.param(label, data, marks=marks, id=label[:40]))
    return out


@pytest.mark.parametrize("label, data", _params())
def test_kernel_against_the_reference(label, data):
    row = vehicle_accuracy.compare(label, data)
    assert row["status"] == row["ref_status"], row
    if row["ref_status"] in ("landed", "impact_powered"):
        assert row["landing_m"] <= 3.0, row
    assert row["flight_time_s"] <= 0.01, row
    assert row["apogee_m"] <= 2.0, row


@pytest.mark.slow
def test_exact_derivatives_against_reference_central_differences():
    """jacobian() through the stage kernel by the inputs' dotted names, against central
    differences of the reference (measured: within 4e-6 relative; the contract asks 1 %)."""
    import numpy as np

    from rocketjax.analysis.sensitivity import jacobian
    from rocketjax.scenario.loader import scenario_from_dict

    label = "two stages + delays, 40 m/s launch"
    data = dict(CASES)[label]
    s = scenario_from_dict(data, source=str(vehicle_accuracy.SCENARIOS / "case.toml"))
    steps = {"elevation_deg": 1e-3, "stage.booster.thrust_scale": 1e-4,
             "stage.sustainer.ignition_delay_s": 1e-3, "stage.booster.dry_mass_kg": 1e-2,
             "stage.sustainer.propellant_mass_kg": 1e-2}
    inputs, outputs = tuple(steps), ("range_km", "flight_time_s", "apogee_km")
    exact = np.asarray(jacobian(s.params(), s.solver, inputs=inputs, outputs=outputs))
    fd = vehicle_accuracy.reference_central_differences(data, inputs, steps, outputs=outputs)
    np.testing.assert_allclose(exact, fd, rtol=1e-4)
