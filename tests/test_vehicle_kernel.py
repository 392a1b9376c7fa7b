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
@pytest.fixture(autouse=True)
def _kernel_flies(monkeypatch):
    monkeypatch.setattr(vehicle_sections, "KERNEL_FLIES", True)


def _params():
    out = []
    for label, data in CASES:
        marks = [] if label in FAST else [pytest.mark.slow]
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


@pytest.mark.slow
def test_footprint_sensitivity_and_sweep_by_dotted_names(tmp_path, capsys):
    """The batch commands on a two-stage scenario: dispersion keys "stage.NAME.KEY" in the
    Monte Carlo and linear footprints and samples.csv, sensitivity's stage inputs, a sweep of a
    stage's thrust_scale."""
    import csv
    import json

    from rocketjax.cli import main

    src = (vehicle_accuracy.SCENARIOS / "two_stage_dart.toml").read_text()
    path = tmp_path / "dart.toml"
    path.write_text(src.replace("rail_length_m = 8.0\n", "speed_mps = 40.0\n"))
    assert main(["footprint", str(path), "--samples", "64", "--method", "both", "--json",
                 "--out", str(tmp_path / "fp")]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["n_landed"] == 64 and doc["linear"]["ellipses"][0]["semi_major_km"] > 0
    with open(tmp_path / "fp" / "samples.csv") as f:
        head = next(csv.reader(f))
    assert "stage.booster.thrust_scale" in head and "cd" not in head
    assert main(["sensitivity", str(path), "--json"]) == 0
    sens = json.loads(capsys.readouterr().out)
    assert "stage.sustainer.propellant_mass_kg" in sens["inputs"]
    assert main(["sweep", str(path), "--grid", "stage.booster.thrust_scale=0.95:1.05:3",
                 "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["n_landed"] == 3
