"""The vehicle sections ([[stage]], [payload], [guidance], [launch] rail_length_m, [earth]
ground_height_m): parsing, validation (one line naming the key), leaves and model choices, the
interplay with [vehicle], [aerodynamics] and [dispersion], names, and the motor files."""

import copy
import math
from pathlib import Path

import numpy as np
import pytest

from rocketjax.core.params import FlightParams, ModelConfig
from rocketjax.scenario import motors
from rocketjax.scenario import vehicle as vehicle_sections
from rocketjax.scenario.loader import ScenarioError, load_scenario, scenario_from_dict

SCENARIOS = Path(__file__).resolve().parents[1] / "studies" / "scenarios"
M1670 = SCENARIOS / "motors" / "Cesaroni_M1670.eng"


@pytest.fixture(autouse=True)
def _kernel_flies(monkeypatch):
    """Validate as the loader will once the kernel flies the sections."""
    monkeypatch.setattr(vehicle_sections, "KERNEL_FLIES", True)


def two_stage():
    return {
        "stage": [
            {"name": "booster", "dry_mass_kg": 60.0, "propellant_mass_kg": 80.0, "cd": 0.45,
             "reference_area_m2": 0.025, "thrust_time_s": [0.0, 0.1, 3.0, 4.0],
             "thrust_n": [0.0, 50000.0, 50000.0, 0.0], "separation_delay_s": 0.5},
            {"name": "sustainer", "dry_mass_kg": 20.0, "propellant_mass_kg": 38.0, "cd": 0.35,
             "reference_area_m2": 0.012, "mass_flow_kgps": 5.0, "exhaust_velocity_mps": 2300.0,
             "ignition_delay_s": 2.0, "separates": True},
        ],
        "payload": {"mass_kg": 12.0, "cd": 0.25, "reference_area_m2": 0.005},
        "launch": {"rail_length_m": 8.0, "elevation_deg": 84.0, "altitude_m": 0.001},
    }


def error_of(data, tmp_path=None):
    with pytest.raises(ScenarioError) as info:
        scenario_from_dict(data, source=str(tmp_path / "s.toml") if tmp_path else "<dict>")
    text = str(info.value)
    assert "\n" not in text
    return text


def with_change(path, value, base=None):
    """``two_stage()`` with one value changed: path like ("stage", 0, "cd"); value None deletes."""
    d = copy.deepcopy(base or two_stage())
    t = d
    for k in path[:-1]:
        t = t.setdefault(k, {}) if isinstance(k, str) else t[k]
    if value is None:
        del t[path[-1]]
    else:
        t[path[-1]] = value
    return d


def test_two_stage_leaves_and_model():
    s = scenario_from_dict(two_stage())
    m = s.solver.model
    assert m == ModelConfig(vehicle="stages", stage_thrust=("curve", "constant"),
                            last_stage_separates=True, rail=True, pressure_thrust=False,
                            stage_names=("booster", "sustainer"))
    assert s.stage_names == ("booster", "sustainer")
    p = s.params()
    assert isinstance(p, FlightParams)
    np.testing.assert_array_equal(p.stage_dry_mass_kg, [60.0, 20.0])
    np.testing.assert_array_equal(p.stage_propellant_mass_kg, [80.0, 38.0])
    np.testing.assert_array_equal(p.stage_ignition_delay_s, [0.0, 2.0])
    np.testing.assert_array_equal(p.stage_thrust_scale, [1.0, 1.0])
    assert p.stage_thrust_time_s.shape == (2, 4) and p.stage_aero_mach.shape == (2, 0)
    np.testing.assert_array_equal(p.stage_mass_flow_kgps, [0.0, 5.0])
    assert p.rail_length_m == 8.0 and p.payload_mass_kg == 12.0
    # a rail starts at rest; the [vehicle] leaves are not flown (NaN)
    assert p.speed_mps == 0.0 and math.isnan(p.initial_mass_kg) and math.isnan(p.cd)
    assert dict(s.vehicle) == {}
    # default dispersion with stages: the angles and each stage's cd_scale
    assert s.dispersion.names() == ("azimuth_deg", "elevation_deg", "stage.booster.cd_scale",
                                    "stage.sustainer.cd_scale")
    assert [e.sigma for e in s.dispersion.entries] == [0.05, 0.01, 0.01, 0.01]
    # a round trip through the dict keeps it equal
    assert scenario_from_dict(s.to_dict()) == s


def test_curve_padding_and_cd_tables():
    d = two_stage()
    d["stage"][1] = {**d["stage"][1], "aerodynamics": {"mach": [0.0, 1.0, 2.0],
                                                        "cd": [0.3, 0.5, 0.4]}}
    del d["stage"][1]["cd"]
    d["stage"][0]["thrust_time_s"] = [0.0, 1.0]
    d["stage"][0]["thrust_n"] = [1000.0, 1000.0]  # a cutoff at the last point
    d["stage"][0]["propellant_mass_kg"] = 0.4
    d["stage"][1].pop("mass_flow_kgps")
    d["stage"][1].pop("exhaust_velocity_mps")
    d["stage"][1]["thrust_time_s"] = [0.0, 0.5, 2.0]
    d["stage"][1]["thrust_n"] = [0.0, 300.0, 0.0]
    d["stage"][1]["propellant_mass_kg"] = 0.2
    p = scenario_from_dict(d).params()
    # the shorter curve repeats its last point
    np.testing.assert_array_equal(p.stage_thrust_time_s, [[0.0, 1.0, 1.0], [0.0, 0.5, 2.0]])
    np.testing.assert_array_equal(p.stage_thrust_n, [[1000.0, 1000.0, 1000.0],
                                                     [0.0, 300.0, 0.0]])
    # a stage without a table in a tabled stack: [0, inf, ...] of ones, its cd in stage_cd
    np.testing.assert_array_equal(p.stage_aero_mach, [[0.0, np.inf, np.inf], [0.0, 1.0, 2.0]])
    np.testing.assert_array_equal(p.stage_aero_cd, [[1.0, 1.0, 1.0], [0.3, 0.5, 0.4]])
    np.testing.assert_array_equal(p.stage_cd, [0.45, 1.0])


def test_vehicle_mode_keeps_the_vehicle_leaves():
    s = scenario_from_dict({"guidance": {"time_s": [0.0, 10.0], "elevation_deg": [80.0, 70.0],
                                         "azimuth_deg": [90.0, 95.0]},
                            "earth": {"ground_height_m": -50.0}})
    assert s.solver.model.vehicle == "vehicle" and s.stage_names == ("vehicle",)
    p = s.params()
    assert p.cd == 0.3 and p.initial_mass_kg == 4500.0 and np.size(p.stage_dry_mass_kg) == 0
    assert p.ground_height_m == -50.0 and p.altitude_m == pytest.approx(-49.999)
    assert p.guidance_azimuth_ref_deg == 90.0 and p.guidance_elevation_ref_deg == 60.0
    # the dispersion and sensitivity names stay the [vehicle] ones
    assert s.dispersion.names() == ("cd", "azimuth_deg", "elevation_deg")
    assert vehicle_sections.sensitivity_inputs(s.vehicle_spec) is None
    assert scenario_from_dict(s.to_dict()) == s


def test_seed_scenarios_are_untouched():
    s = scenario_from_dict({})
    assert s.vehicle_spec is None and s.solver.model == ModelConfig()
    assert s.to_dict() == scenario_from_dict({"vehicle": {}}).to_dict()
    assert "stage" not in s.to_dict() and "payload" not in s.to_dict()
    # [payload] casualty_area_m2 alone is a risk input: no flight change
    c = scenario_from_dict({"payload": {"casualty_area_m2": 2.5}})
    assert c.solver.model == ModelConfig() and c.params().payload_casualty_area_m2 == 2.5
    assert c.params()._replace(payload_casualty_area_m2=0.0) == s.params()


def test_motor_file_stage(tmp_path):
    s = load_scenario(SCENARIOS / "solid_m1670.toml")
    (st,) = s.vehicle_spec.stages
    assert st.thrust == "curve" and st.propellant_mass_kg == 3.101
    assert st.reference_pressure_pa == 101325.0  # static tests at sea level
    assert st.motor.name == "M1670-BS" and st.motor.case_mass_kg == pytest.approx(2.13)
    assert st.thrust_time_s[0] == 0.0 and st.thrust_time_s[-1] == 3.9  # the implied (0, 0)
    assert st.total_impulse_ns == pytest.approx(6026.35)
    assert [f.section for f in s.files] == ["scenario", "stage.sustainer.motor_file"]
    assert s.params().ground_height_m == 1400.0 and s.params().altitude_m == 1400.001
    # the round trip writes the curve inline
    again = scenario_from_dict(s.to_dict())
    assert again == s and again.vehicle_spec.stages[0].motor is None


def test_the_three_study_scenarios_load():
    names = {}
    for f in ("solid_m1670", "two_stage_dart", "three_stage_launcher"):
        s = load_scenario(SCENARIOS / f"{f}.toml")
        names[f] = s.stage_names
        assert scenario_from_dict(s.to_dict()) == s
    assert names["two_stage_dart"] == ("booster", "sustainer")
    assert names["three_stage_launcher"] == ("first", "second", "kick")
    s = load_scenario(SCENARIOS / "three_stage_launcher.toml")
    assert s.solver.model.pressure_thrust and s.params().speed_mps == 0.0
    assert s.vehicle_spec.stages[1].thrust == "constant"


BAD = [
    # structure and names
    ((("stage",), {"name": "x"}), "[stage] must be an array of tables"),
    ((("stage", 0, "name"), None), "[[stage]] #1 needs a name"),
    ((("stage", 0, "name"), "Booster"), "#1 name = \"Booster\" must be lower-case"),
    ((("stage", 0, "name"), "payload"), "is reserved"),
    ((("stage", 1, "name"), "booster"), "is already the name of stage #1"),
    ((("stage", 0, "colour"), "red"), 'unknown key [[stage]] "booster" colour'),
    ((("stage", 0, "dry_mass_kg"), None), '"booster" needs dry_mass_kg'),
    ((("stage", 0, "reference_area_m2"), None), '"booster" needs reference_area_m2'),
    ((("stage", 0, "cd"), None), '"booster" needs cd'),
    ((("payload",), None), "[[stage]] needs a [payload] section"),
    ((("vehicle",), {"cd": 0.3}), "[[stage]] and [vehicle] both"),
    ((("aerodynamics",), {"mach": [0, 1], "cd": [0.3, 0.4]}), "[aerodynamics] cannot be given"),
    ((("parachute",), [{"name": "drogue"}]), '[[parachute]] "drogue" needs body (one of payload, '
                                              'booster, sustainer'),
    # ranges
    ((("stage", 0, "dry_mass_kg"), -1.0), '"booster" dry_mass_kg = -1 must be >= 0'),
    ((("stage", 0, "propellant_mass_kg"), 0.0), "propellant_mass_kg = 0 must be > 0"),
    ((("stage", 0, "cd"), "high"), "cd must be a number, got string"),
    ((("stage", 0, "ignition_delay_s"), -0.1), "ignition_delay_s = -0.1 must be in [0, 100000]"),
    ((("stage", 0, "separation_delay_s"), math.inf), "separation_delay_s must be finite"),
    ((("stage", 0, "nozzle_exit_area_m2"), -0.2), "nozzle_exit_area_m2 = -0.2 must be >= 0"),
    ((("stage", 0, "separates"), False), "every stage but the last separates"),
    ((("stage", 1, "separates"), "yes"), "separates must be true or false"),
    # thrust forms
    ((("stage", 0, "mass_flow_kgps"), 5.0), "gives the thrust twice"),
    ((("stage", 1, "exhaust_velocity_mps"), None), "mass_flow_kgps needs exhaust_velocity_mps"),
    ((("stage", 1, "mass_flow_kgps"), None), '"sustainer" needs a thrust'),
    ((("stage", 0, "thrust_n"), None), "needs both thrust_time_s and thrust_n"),
    ((("stage", 0, "thrust_n"), [0.0, 5.0, 1.0]), "must have equal lengths"),
    ((("stage", 0, "thrust_n"), [0.0, -5.0, 3.0, 0.0]), "thrust_n[1] = -5 must be >= 0"),
    ((("stage", 0, "thrust_n"), [0.0, 0.0, 0.0, 0.0]), "has no impulse"),
    ((("stage", 0, "thrust_time_s"), [0.5, 1.0, 3.0, 4.0]), "thrust_time_s[0] = 0.5 must be 0"),
    ((("stage", 0, "thrust_time_s"), [0.0, 1.0, 1.0, 4.0]), "must be strictly increasing"),
    ((("stage", 0, "thrust_time_s"), [0.0]), "thrust_time_s needs at least 2 points"),
    ((("stage", 0, "propellant_mass_kg"), None), "needs propellant_mass_kg (or exhaust_velocity"),
    ((("stage", 0, "exhaust_velocity_mps"), 1000.0), "differ by more than 1 %"),
    ((("stage", 1, "propellant_mass_kg"), None), '"sustainer" needs propellant_mass_kg'),
    # payload
    ((("payload", "mass_kg"), None), "[payload] needs mass_kg"),
    ((("payload", "mass_kg"), 0.0), "must be > 0 when the last stage separates"),
    ((("payload", "cd"), None), "[payload] needs cd when the last stage separates"),
    ((("payload", "reference_area_m2"), -1.0), "[payload] reference_area_m2 = -1 must be > 0"),
    ((("payload", "mass"), 3.0), "unknown key [payload] mass (did you mean mass_kg?)"),
    # launch, rail, ground
    ((("launch", "rail_length_m"), 0.0), "[launch] rail_length_m = 0 must be in (0, 10000]"),
    ((("launch", "speed_mps"), 20.0), "a rail launch starts at rest"),
    ((("earth", "ground_height_m"), 20000.0), "ground_height_m = 20000 must be in"),
    ((("earth", "ground_height_m"), 20.0), "[launch] altitude_m = 0.001 is below [earth]"),
    ((("earth", "height"), 20.0), "unknown key [earth] height"),
    # dispersion
    ((("dispersion",), {"cd": 0.01}), "[dispersion] cd is a [vehicle] key"),
    ((("dispersion",), {"speed_mps": 1.0}), "speed_mps cannot be dispersed on a rail"),
    ((("dispersion",), {"stage": {"booster": {"cd": 0.01}}}),
     '[dispersion] stage.booster.cd must be quoted: "stage.booster.cd"'),
    ((("dispersion",), {"stage.core.cd": 0.01}), 'there is no stage named "core"'),
    ((("dispersion",), {"stage.booster.colour": 0.01}), 'unknown key [dispersion] "stage.booster'),
    ((("dispersion",), {"payload.area": 0.01}), 'unknown key [dispersion] "payload.area"'),
    ((("dispersion",), {"stage.booster.thrust_scale": 1.5}), "one sigma from the nominal 1"),
    ((("dispersion",), {"stage.booster.ignition_delay_s": 0.1}), "reaches -0.1"),
    ((("dispersion",), {"stage.booster.thrust_scale": {"uniform": [0.0, 1.1]}}),
     "uniform low = 0 must be > 0"),
    ((("dispersion",), {"rail_length_m": -1.0}), "must be >= 0 (a one-sigma)"),
    ((("dispersion", "correlation"), {"azimuth_deg,stage.booster.cd": 0.5}),
     "stage.booster.cd is not dispersed"),
]


@pytest.mark.parametrize("change, expected", BAD, ids=[b[1][:40] for b in BAD])
def test_bad_input(change, expected):
    path, value = change
    if path == ("stage",):
        d = two_stage()
        d["stage"] = value
    else:
        d = with_change(path, value)
    if path[:1] == ("dispersion",) and path != ("dispersion", "correlation"):
        d = two_stage()
        d["dispersion"] = value
    elif path == ("dispersion", "correlation"):
        d = two_stage()
        d["dispersion"] = {"azimuth_deg": 0.1, "correlation": value}
    assert expected in error_of(d)


def test_cross_rules_with_vehicle_and_rest():
    # [payload] needs [[stage]] beyond a casualty area
    assert "needs [[stage]]" in error_of({"payload": {"mass_kg": 3.0}})
    # a launch at rest needs a rail or a guidance table covering the first ignition
    assert "speed_mps = 0 without a rail" in error_of({"launch": {"speed_mps": 0.0},
                                                       "earth": {"ground_height_m": 0.0}})
    d = two_stage()
    del d["launch"]["rail_length_m"]
    d["launch"]["speed_mps"] = 0.0
    d["guidance"] = {"time_s": [1.0, 30.0], "elevation_deg": [85.0, 60.0],
                     "azimuth_deg": [90.0, 90.0]}
    assert "covering the first ignition at t = 0 s" in error_of(d)
    d["stage"][0]["ignition_delay_s"] = 1.0  # the table now covers it
    s = scenario_from_dict(d)
    assert s.params().speed_mps == 0.0
    # the wind's lift-off rule holds only where the thrust follows the air at t = 0
    wind = {"altitude_m": [0.0, 1000.0], "east_mps": [0.2, 0.2], "north_mps": [0.0, 0.0]}
    assert "relative to the air" in error_of({"wind": wind, "launch": {"speed_mps": 0.5}})
    rail = scenario_from_dict({"wind": wind, "launch": {"rail_length_m": 5.0}})
    assert rail.params().speed_mps == 0.0
    # guidance values
    g = {"time_s": [0.0, 10.0], "elevation_deg": [95.0, 60.0], "azimuth_deg": [90.0, 90.0]}
    assert "elevation_deg[0] = 95 must be in [-90, 90]" in error_of({"guidance": g})
    g = {"time_s": [0.0, 10.0, 5.0], "elevation_deg": [85, 80, 60], "azimuth_deg": [9, 9, 9]}
    assert "[guidance] time_s must be strictly increasing" in error_of({"guidance": g})
    g = {"time_s": [0.0, 10.0], "elevation_deg": [85.0, 80.0]}
    assert "missing azimuth_deg" in error_of({"guidance": g})
    g = {"time_s": [0.0, 10.0], "elevation_deg": [85.0, 80.0, 70.0], "azimuth_deg": [1.0, 2.0]}
    assert "must have equal lengths" in error_of({"guidance": g})


def test_refused_until_the_kernel_flies_them(monkeypatch):
    monkeypatch.setattr(vehicle_sections, "KERNEL_FLIES", False)
    assert "[[stage]] is not flown yet" in error_of(two_stage())
    assert "rail_length_m is not flown yet" in error_of({"launch": {"rail_length_m": 3.0}})
    assert "[[stage]] \"booster\" dry_mass_kg = -1" in error_of(
        with_change(("stage", 0, "dry_mass_kg"), -1.0))  # validated first


def test_dispersion_and_input_names():
    d = two_stage()
    d["dispersion"] = {"azimuth_deg": 0.1, "stage.booster.thrust_scale": 0.02,
                       "stage.sustainer.ignition_delay_s": {"uniform": [1.5, 2.5]},
                       "payload.mass_kg": 0.5, "rail_length_m": 0.1,
                       "correlation": {"stage.booster.thrust_scale,payload.mass_kg": 0.3}}
    s = scenario_from_dict(d)
    assert s.dispersion.names() == ("azimuth_deg", "stage.booster.thrust_scale",
                                    "stage.sustainer.ignition_delay_s", "payload.mass_kg",
                                    "rail_length_m")
    assert s.dispersion.correlation == (("stage.booster.thrust_scale", "payload.mass_kg", 0.3),)
    assert scenario_from_dict(s.to_dict()) == s
    p = s.params()
    assert s.input_value(p, "stage.sustainer.ignition_delay_s") == 2.0
    assert s.input_value(p, "payload.mass_kg") == 12.0
    assert "stage.booster.dry_mass_kg" in s.input_names() and "cd" not in s.input_names()
    assert vehicle_sections.sensitivity_inputs(s.vehicle_spec) == (
        "azimuth_deg", "elevation_deg", "rail_length_m",
        "stage.booster.dry_mass_kg", "stage.booster.propellant_mass_kg",
        "stage.booster.thrust_scale", "stage.booster.isp_scale", "stage.booster.cd",
        "stage.sustainer.dry_mass_kg", "stage.sustainer.propellant_mass_kg",
        "stage.sustainer.thrust_scale", "stage.sustainer.isp_scale", "stage.sustainer.cd")
    # batch values by name: a stage input becomes its whole leaf
    leaves = s.batch_leaves({"stage.booster.thrust_scale": np.array([0.9, 1.1]),
                             "azimuth_deg": np.array([1.0, 2.0])})
    np.testing.assert_array_equal(leaves["stage_thrust_scale"], [[0.9, 1.0], [1.1, 1.0]])
    np.testing.assert_array_equal(leaves["azimuth_deg"], [1.0, 2.0])
    # replace() takes the dotted names of the file's keys
    r = s.replace(**{"stage.booster.dry_mass_kg": 61.0, "rail_length_m": 9.0})
    assert r.params().stage_dry_mass_kg[0] == 61.0 and r.params().rail_length_m == 9.0
    with pytest.raises(ScenarioError, match="is a scale with no scenario key"):
        s.replace(**{"stage.booster.thrust_scale": 1.1})
    # the drawn-value ranges of the new keys
    rng = vehicle_sections.dispersion_range
    assert not rng("stage.x.thrust_scale").contains(0.0)
    assert rng("stage.x.dry_mass_kg").contains(0.0) and not rng("rail_length_m").contains(0.0)
    assert rng("cd_scale") is None  # the global scale keeps its own range


# --------------------------------------------------------------------------------------------
# Motor files
# --------------------------------------------------------------------------------------------

RSE = """<engine-database>
 <engine-list>
  <engine code="M1670-BS" mfg="CTI" propWt="3101" initWt="5231" dia="75." len="757.">
   <data>
    <eng-data t="0.055" f="100." m="3000."/>
    <eng-data t="0.5" f="1950."/>
    <eng-data t="3.3" f="530."/>
    <eng-data t="3.9" f="0."/>
   </data>
  </engine>
 </engine-list>
</engine-database>
"""


def test_eng_file():
    m = motors.read_motor(M1670)
    assert (m.name, m.manufacturer) == ("M1670-BS", "CTI")
    assert m.propellant_mass_kg == 3.101 and m.total_mass_kg == 5.231
    assert m.time_s[:2].tolist() == [0.0, 0.055] and m.thrust_n[-1] == 0.0
    assert len(m.time_s) == 16 and m.total_impulse_ns == pytest.approx(6026.35)
    # the first motor of a file with two; a curve starting at (0, F) gets no implied point
    text = ("; two motors\nA8 18 70 3 0.0033 0.0163 E\n0 2.0\n0.3 10.0\n0.7 0.0\n"
            "B6 18 70 4 0.006 0.019 E\n0.1 5\n0.8 0\n")
    a = motors.parse_eng(text, "two.eng")
    assert a.name == "A8" and a.time_s.tolist() == [0.0, 0.3, 0.7]


def test_rse_file(tmp_path):
    f = tmp_path / "m.rse"
    f.write_text(RSE)
    m = motors.read_motor(f)
    assert m.name == "M1670-BS" and m.propellant_mass_kg == pytest.approx(3.101)
    assert m.case_mass_kg == pytest.approx(2.13)
    assert m.time_s.tolist() == [0.0, 0.055, 0.5, 3.3, 3.9]
    from rocketjax.reference import motors as ref_motors

    t, fth, prop, total = ref_motors.read_curve(f)
    assert t == m.time_s.tolist() and fth == m.thrust_n.tolist() and prop == pytest.approx(3.101)
    t, fth, prop, total = ref_motors.read_curve(M1670)
    m = motors.read_motor(M1670)
    assert t == m.time_s.tolist() and fth == m.thrust_n.tolist() and total == 5.231


BAD_ENG = [
    ("A8 18 70 3 0.0033 0.0163 E\n0.1 2\n0.2 -1\n0.5 0\n", "line 3: thrust = -1 N must be >= 0"),
    ("A8 18 70 3 0.0033 0.0163 E\n0.1 2\n0.5 4\n", "line 3: the last point's thrust = 4 N"),
    ("A8 18 70 3 0.0033 0.0163 E\n", "line 1: the motor has no thrust points"),
    ("; nothing\n", "no motor in the file"),
    ("A8 18 70 3 0.0033\n0.1 2\n0.5 0\n", "line 1: the header needs 7 fields"),
    ("A8 18 70 3 x 0.0163 E\n0.1 2\n0.5 0\n", 'line 1: propellant mass (5th header field) = "x"'),
    ("A8 18 70 3 0.02 0.0163 E\n0.1 2\n0.5 0\n", "exceeds the total mass"),
    ("A8 18 70 3 0.0033 0.0163 E\n0.1 2 3\n0.5 0\n", "line 2: a point needs 2 fields"),
    ("A8 18 70 3 0.0033 0.0163 E\n0.3 2\n0.2 1\n0.5 0\n", "line 3: time = 0.2 s must be greater"),
    ("A8 18 70 3 0.0033 0.0163 E\n0.1 abc\n0.5 0\n", 'line 2: thrust = "abc" is not a number'),
    ("A8 18 70 3 0.0033 0.0163 E\n0.1 0\n0.5 0\n", "has no impulse"),
]


@pytest.mark.parametrize("text, expected", BAD_ENG, ids=[b[1][:30] for b in BAD_ENG])
def test_bad_eng(tmp_path, text, expected):
    f = tmp_path / "bad.eng"
    f.write_text(text)
    with pytest.raises(motors.MotorFileError) as info:
        motors.read_motor(f)
    assert expected in str(info.value) and str(f) in str(info.value)
    # through a scenario: one line naming the stage's key and the file and line
    d = two_stage()
    d["stage"][0] = {k: v for k, v in d["stage"][0].items() if not k.startswith("thrust")}
    d["stage"][0]["motor_file"] = "bad.eng"
    msg = error_of(d, tmp_path)
    assert '[[stage]] "booster" motor_file = "bad.eng"' in msg and expected in msg


def test_bad_rse_and_missing_files(tmp_path):
    f = tmp_path / "bad.rse"
    f.write_text(RSE.replace('f="0."', 'f="12."'))
    with pytest.raises(motors.MotorFileError, match="line 8: the last point's thrust = 12 N"):
        motors.read_motor(f)
    f.write_text(RSE.replace("</engine-list>", ""))
    with pytest.raises(motors.MotorFileError, match="malformed XML"):
        motors.read_motor(f)
    f.write_text(RSE.replace('propWt="3101"', ""))
    with pytest.raises(motors.MotorFileError, match="no propWt attribute"):
        motors.read_motor(f)
    d = two_stage()
    d["stage"][0] = {k: v for k, v in d["stage"][0].items() if not k.startswith("thrust")}
    d["stage"][0]["motor_file"] = "absent.eng"
    assert "absent.eng: no such file" in error_of(d, tmp_path)


# --------------------------------------------------------------------------------------------
# The vehicle inputs in the batch machinery (draws, validity, leaves, samples.csv columns)
# --------------------------------------------------------------------------------------------


def test_draws_validity_and_leaves_of_stage_inputs():
    from rocketjax.analysis import dispersion
    from rocketjax.core.inputs import with_inputs
    from rocketjax.core.params import input_value
    from rocketjax.io.tables import csv_columns

    d = two_stage()
    d["dispersion"] = {"stage.booster.thrust_scale": 0.3, "stage.sustainer.dry_mass_kg": 1.0,
                       "rail_length_m": {"uniform": [7.0, 9.0]}}
    s = scenario_from_dict(d)
    base = s.params()
    v = dispersion.sample_inputs(s.dispersion, base, 7, 0, 4000)
    assert set(v) == {"stage.booster.thrust_scale", "stage.sustainer.dry_mass_kg",
                      "rail_length_m"}
    assert np.mean(v["stage.sustainer.dry_mass_kg"]) == pytest.approx(20.0, abs=0.1)
    assert np.std(v["stage.booster.thrust_scale"]) == pytest.approx(0.3, rel=0.05)
    assert 7.0 <= v["rail_length_m"].min() and v["rail_length_m"].max() <= 9.0
    ok = dispersion.valid_mask(v, base)
    # a drawn thrust_scale <= 0 is invalid_input (a 3.3-sigma tail: a few of 4000)
    np.testing.assert_array_equal(ok, v["stage.booster.thrust_scale"] > 0.0)
    assert 0 < np.sum(~ok) < 10
    assert dispersion.input_mean(s.dispersion, base)["stage.sustainer.dry_mass_kg"] == 20.0
    # the leaves a batch flies: whole stage_* leaves with the stage's column set
    q, fields = with_inputs(base, {k: x[:3] for k, x in v.items()}, s.stage_names)
    assert fields == ("stage_thrust_scale", "stage_dry_mass_kg", "rail_length_m")
    np.testing.assert_array_equal(np.asarray(q.stage_dry_mass_kg)[:, 0], [60.0] * 3)
    np.testing.assert_array_equal(np.asarray(q.stage_dry_mass_kg)[:, 1],
                                  v["stage.sustainer.dry_mass_kg"][:3])
    assert input_value(base, "stage.booster.thrust_scale", s.stage_names) == 1.0
    # samples.csv: the [launch] keys, then every dispersed key; no [vehicle] keys with stages
    cols = csv_columns(s.dispersion.names(), stages=True)
    assert "cd" not in cols and "initial_mass_kg" not in cols
    assert cols[cols.index("elevation_deg") + 1:cols.index("status")] == (
        "stage.booster.thrust_scale", "stage.sustainer.dry_mass_kg", "rail_length_m")
    assert csv_columns(("cd",)) == csv_columns()  # the seed's columns unchanged


def test_sweep_and_sensitivity_names():
    from rocketjax.analysis import sensitivity
    from rocketjax.analysis.sweep import check_grid_values

    s = scenario_from_dict(two_stage())
    check_grid_values("stage.booster.propellant_mass_kg", [70.0, 90.0], s)
    with pytest.raises(ValueError, match="must be > 0"):
        check_grid_values("stage.booster.thrust_scale", [0.0, 1.0], s)
    with pytest.raises(ValueError, match="not a numeric input of the scenario"):
        check_grid_values("cd", [0.3, 0.4], s)
    with pytest.raises(ValueError, match="not a numeric"):
        check_grid_values("stage.booster.cd", [0.3, 0.4])  # no scenario: the seed's keys
    names = sensitivity.scenario_inputs(s)
    assert names[:3] == ("azimuth_deg", "elevation_deg", "rail_length_m")
    rail = sensitivity.scenario_inputs(scenario_from_dict({"launch": {"rail_length_m": 5.0}}))
    assert "rail_length_m" in rail and "speed_mps" not in rail and "cd" in rail
    assert "stage.sustainer.isp_scale" in names
    sensitivity._check_names(names, ("range_km",), s.stage_names)
    with pytest.raises(ValueError, match="not a differentiable input"):
        sensitivity._check_names(("stage.core.cd",), ("range_km",), s.stage_names)
    x, rest = sensitivity.split(s.params(), ("stage.sustainer.ignition_delay_s",
                                             "payload.mass_kg"), s.stage_names)
    np.testing.assert_array_equal(x, [2.0, 12.0])
    q = sensitivity.combine(x + 1.0, rest, ("stage.sustainer.ignition_delay_s",
                                            "payload.mass_kg"), s.stage_names)
    np.testing.assert_array_equal(q.stage_ignition_delay_s, [0.0, 3.0])
    assert float(q.payload_mass_kg) == 13.0


def test_docs_give_every_vehicle_key():
    doc = (Path(__file__).resolve().parents[1] / "docs" / "scenario.md").read_text()
    own = doc[doc.index("## Your own vehicle"):doc.index("## `[dispersion]`")]
    for key in vehicle_sections.STAGE_KEYS:
        shown = "[stage.aerodynamics]" if key == "aerodynamics" else key
        assert f"`{shown}`" in own, key
    for key in vehicle_sections.PAYLOAD_KEYS + vehicle_sections.GUIDANCE_KEYS:
        assert f"`{key}`" in own, key
    for key in vehicle_sections.STAGE_DISPERSION_KEYS:
        assert f'"stage.NAME.{key}"' in own, key
    for key in ("rail_length_m", "ground_height_m", '"payload.mass_kg"', "no_liftoff", "orbit"):
        assert key in own, key


def test_nominal_report_prints_the_motor_case_mass():
    from rocketjax.cli.nominal import format_motors, motor_checks

    (m,) = motor_checks(load_scenario(SCENARIOS / "solid_m1670.toml"))
    assert m["case_mass_kg"] == pytest.approx(2.13) and m["stage"] == "sustainer"
    assert "implied case mass 2.13 kg" in format_motors([m])
    assert motor_checks(scenario_from_dict(two_stage())) == []
    assert motor_checks(scenario_from_dict({})) == []


CLI_BAD = [
    ('[[stage]]\nname = "a"\ndry_mass_kg = 1\nreference_area_m2 = 0.1\ncd = 0.3\n'
     'motor_file = "m.eng"\n[payload]\nmass_kg = 1\n', "m.eng: line 3: thrust = -2 N"),
    ('[[stage]]\nname = "a"\n[payload]\nmass_kg = 1\n', '"a" needs dry_mass_kg'),
    ("[[parachute]]\nname = \"drogue\"\n", '[[parachute]] "drogue" needs cd_area_m2'),
    ('[dispersion]\nstage.a.cd = 0.1\n', "stage.a.cd must be quoted"),
    ("[launch]\nrail_length_m = -3\n", "rail_length_m = -3"),
]


@pytest.mark.parametrize("text, needle", CLI_BAD, ids=[c[1][:24] for c in CLI_BAD])
def test_command_line_bad_vehicle_input_exits_2(tmp_path, capsys, text, needle):
    from rocketjax.cli import main

    (tmp_path / "m.eng").write_text("X 10 100 0 0.01 0.02 Z\n0.1 3\n0.2 -2\n0.3 0\n")
    path = tmp_path / "bad.toml"
    path.write_text(text)
    assert main(["nominal", str(path)]) == 2
    out, err = capsys.readouterr()
    lines = err.strip().splitlines()
    assert out == "" and len(lines) == 1 and needle in lines[0] and "Traceback" not in err


def test_command_line_refuses_unflown_sections(tmp_path, capsys, monkeypatch):
    from rocketjax.cli import main

    monkeypatch.setattr(vehicle_sections, "KERNEL_FLIES", False)
    assert main(["nominal", str(SCENARIOS / "two_stage_dart.toml")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "[[stage]] is not flown yet" in err[0]


def test_pad_vehicle_leaves_for_batches():
    from rocketjax.core.params import pad_vehicle_leaves

    d = two_stage()
    d["guidance"] = {"time_s": [0.0, 10.0], "elevation_deg": [84.0, 70.0],
                     "azimuth_deg": [90.0, 90.0]}
    p = scenario_from_dict(d).params()
    q = pad_vehicle_leaves(p, curve_points=6, cd_nodes=3, guidance_points=4)
    np.testing.assert_array_equal(q.stage_thrust_time_s[0], [0.0, 0.1, 3.0, 4.0, 4.0, 4.0])
    np.testing.assert_array_equal(q.stage_thrust_n[0], [0.0, 5e4, 5e4, 0.0, 0.0, 0.0])
    np.testing.assert_array_equal(q.stage_aero_mach, [[0.0, np.inf, np.inf]] * 2)
    np.testing.assert_array_equal(q.stage_aero_cd, np.ones((2, 3)))
    np.testing.assert_array_equal(q.guidance_time_s, [0.0, 10.0, 10.0, 10.0])
    assert all(np.array_equal(a, b, equal_nan=True) for a, b in zip(pad_vehicle_leaves(p), p))
    with pytest.raises(ValueError, match="cannot pad a table of 4 points to 3"):
        pad_vehicle_leaves(p, curve_points=3)


def test_the_features_the_kernel_flies(monkeypatch):
    """Every feature flies (each checked against the reference); one not in KERNEL_FLIES is
    refused in one line."""
    monkeypatch.undo()  # the module's own value, not the autouse fixture's
    assert frozenset(vehicle_sections.FEATURES) == vehicle_sections.KERNEL_FLIES
    monkeypatch.setattr(vehicle_sections, "KERNEL_FLIES",
                        frozenset({"stages", "guidance", "ground_height"}))
    d = two_stage()
    del d["launch"]["rail_length_m"]
    d["launch"]["speed_mps"] = 30.0
    d["earth"] = {"ground_height_m": -10.0}
    assert vehicle_sections.features_of(scenario_from_dict(d).vehicle_spec) == (
        "stages", "ground_height")
    assert "[launch] rail_length_m is not flown yet" in error_of(two_stage())


def test_readme_vehicle_example_is_a_valid_scenario(tmp_path):
    import shutil

    readme = (Path(__file__).resolve().parents[1] / "README.md").read_text()
    part = readme[readme.index("## Your own vehicle"):]
    text = part[part.index("```toml") + 7:part.index("```", part.index("```toml") + 7)]
    shutil.copytree(SCENARIOS / "motors", tmp_path / "motors")
    (tmp_path / "rocket.toml").write_text(text)
    s = load_scenario(tmp_path / "rocket.toml")
    assert s.vehicle_spec.stages[0].motor.name == "M1670-BS"
    # the study's rocket
    same = load_scenario(SCENARIOS / "solid_m1670.toml")
    assert all(np.array_equal(a, b, equal_nan=True) for a, b in zip(s.params(), same.params()))


def test_a_ground_below_zero_puts_the_default_station_at_the_launch_site():
    """A ground height below 0 (the Dead Sea's shore) lowers the launch's and the default
    ground station's lowest height alike: the station stands at the launch site."""
    d = {"vehicle": {"initial_mass_kg": 60.0, "fuel_mass_kg": 20.0, "mass_flow_kgps": 4.0,
                     "exhaust_velocity_mps": 2000.0, "reference_area_m2": 0.02, "cd": 0.4},
         "launch": {"latitude_deg": 31.5, "longitude_deg": 35.5, "speed_mps": 40.0,
                    "azimuth_deg": 100.0, "elevation_deg": 80.0, "altitude_m": -400.0},
         "earth": {"ground_height_m": -400.0}}
    sc = scenario_from_dict(d)
    assert sc.ground_station == {"latitude_deg": 31.5, "longitude_deg": 35.5,
                                 "altitude_m": -400.0}
