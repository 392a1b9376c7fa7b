"""[[parachute]]: parsing, validation (one line naming the table and key), the leaves and the
static model choices, bodies, input names, the dispersion keys and their invalid_input draws,
and that a scenario without canopies keeps exactly its parameters and model. No flights."""

import copy
import math
import pickle

import numpy as np
import pytest

from rocketjax.analysis import dispersion
from rocketjax.core import params
from rocketjax.core.inputs import with_inputs
from rocketjax.core.params import (
    FlightParams,
    ModelConfig,
    body_names,
    input_leaf,
    input_value,
    parachute_names,
)
from rocketjax.scenario import vehicle as vehicle_sections
from rocketjax.scenario.loader import ScenarioError, scenario_from_dict


@pytest.fixture(autouse=True)
def _kernel_flies(monkeypatch):
    """Validate as the loader will once the kernel flies the sections."""
    monkeypatch.setattr(vehicle_sections, "KERNEL_FLIES", True)


def two_stage(chutes=True):
    d = {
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
    if chutes:
        d["parachute"] = [
            {"name": "booster_chute", "body": "booster", "cd_area_m2": 3.0,
             "trigger": {"after_burnout_s": 8.0}, "lag_s": 1.0},
            {"name": "drogue", "body": "payload", "cd_area_m2": 1.2, "trigger": "apogee",
             "lag_s": 1.5},
            {"name": "main", "body": "payload", "cd_area_m2": 15.0,
             "trigger": {"altitude_m": 450.0}},
        ]
    return d


def vehicle_chutes():
    """[vehicle] (the seed's) with a drogue at apogee and a main 30 s later."""
    return {"parachute": [
        {"name": "drogue", "cd_area_m2": 0.8, "trigger": "apogee", "lag_s": 2.0},
        {"name": "main", "body": "payload", "cd_area_m2": 9.0, "trigger": {"after_s": 30.0}},
    ]}


def error_of(data):
    with pytest.raises(ScenarioError) as info:
        scenario_from_dict(data)
    text = str(info.value)
    assert "\n" not in text
    return text


def test_stage_and_payload_canopies_leaves_and_model():
    s = scenario_from_dict(two_stage())
    m = s.solver.model
    assert m.parachutes == (("booster_chute", "booster", "after_burnout"),
                            ("drogue", "payload", "apogee"), ("main", "payload", "altitude"))
    assert s.parachute_names == parachute_names(m) == ("booster_chute", "drogue", "main")
    # the last stage separates: three bodies, the payload first
    assert s.body_names == body_names(m) == ("payload", "booster", "sustainer")
    assert params.parachute_bodies(m) == (1, 0, 0)
    p = s.params()
    np.testing.assert_array_equal(p.parachute_cd_area_m2, [3.0, 1.2, 15.0])
    np.testing.assert_array_equal(p.parachute_lag_s, [1.0, 1.5, 0.0])  # lag default 0
    np.testing.assert_array_equal(p.parachute_trigger_value, [8.0, 0.0, 450.0])
    assert all(np.asarray(v).dtype == np.float64 for v in p[-3:])
    # the fields the kernel reads, at the end, in the assert's order
    assert FlightParams._fields[-3:] == ("parachute_cd_area_m2", "parachute_lag_s",
                                         "parachute_trigger_value")
    assert params.VEHICLE_SECTION_KEYS[-3:] == FlightParams._fields[-3:]
    # as the kernel takes them, and untouched by the table padding
    import rocketjax as rj

    q = rj.as_params(p)
    assert all(np.shape(getattr(q, f)) == (3,) for f in FlightParams._fields[-3:])
    padded = params.pad_vehicle_leaves(params.host_params(p), curve_points=6, cd_nodes=2)
    assert all(np.array_equal(getattr(padded, f), getattr(p, f))
               for f in FlightParams._fields[-3:])


def test_canopies_change_nothing_but_their_own_leaves_and_model_entry():
    with_c, without = scenario_from_dict(two_stage()), scenario_from_dict(two_stage(False))
    p, q = with_c.params(), without.params()
    for f in FlightParams._fields:
        if f.startswith("parachute_"):
            assert getattr(q, f) == ()
            continue
        assert np.array_equal(getattr(p, f), getattr(q, f), equal_nan=True), f
    assert with_c.solver.model._replace(parachutes=()) == without.solver.model
    assert without.solver.model == ModelConfig(
        vehicle="stages", stage_thrust=("curve", "constant"), last_stage_separates=True,
        rail=True, pressure_thrust=False, stage_names=("booster", "sustainer"))
    assert hash(without.solver) == hash(without.solver._replace(
        model=without.solver.model._replace(parachutes=())))
    assert without.parachute_names == () and without.dispersion.parachute_names == ()
    # the seed's scenario: the default model and no canopy leaves
    seed = scenario_from_dict({})
    assert seed.solver.model == ModelConfig() and seed.vehicle_spec is None
    assert seed.parachute_names == () and seed.body_names == () == body_names(ModelConfig())
    assert all(getattr(seed.params(), f) == () for f in FlightParams._fields[-3:])


def test_vehicle_with_canopies_is_mode_vehicle():
    s = scenario_from_dict(vehicle_chutes())
    m = s.solver.model
    assert m.vehicle == "vehicle" and m.stage_names == ("vehicle",)
    assert m.parachutes == (("drogue", "payload", "apogee"), ("main", "payload", "after"))
    assert s.body_names == body_names(m) == ("payload",)
    assert params.parachute_bodies(m) == (0, 0)
    p = s.params()
    # the [vehicle] leaves stay the flown ones
    assert p.cd == 0.3 and p.initial_mass_kg == 4500.0
    np.testing.assert_array_equal(p.parachute_trigger_value, [0.0, 30.0])
    np.testing.assert_array_equal(p.parachute_lag_s, [2.0, 0.0])
    assert vehicle_sections.features_of(s.vehicle_spec) == ("parachutes",)
    # every body's ground defaults to [earth] ground_height_m, the payload's in mode vehicle too
    d = vehicle_chutes()
    d["earth"] = {"ground_height_m": 1400.0}
    p = scenario_from_dict(d).params()
    assert p.payload_impact_height_m == p.ground_height_m == 1400.0
    d = two_stage()
    d["earth"] = {"ground_height_m": 1400.0}
    d["launch"]["altitude_m"] = 1400.001
    d["stage"][0]["impact_height_m"] = -5.0
    p = scenario_from_dict(d).params()
    assert p.payload_impact_height_m == 1400.0
    np.testing.assert_array_equal(p.stage_impact_height_m, [-5.0, 1400.0])


def test_body_defaults_to_the_payload_only_where_it_is_the_only_body():
    d = two_stage()
    d["stage"] = d["stage"][1:]  # one stage that does not separate: the payload's body only
    d["stage"][0].pop("ignition_delay_s")
    d["stage"][0]["separates"] = False
    d["parachute"] = [{"name": "drogue", "cd_area_m2": 1.0, "trigger": "apogee"}]
    s = scenario_from_dict(d)
    assert s.body_names == ("payload",) and s.solver.model.parachutes[0][1] == "payload"
    d["stage"][0]["separates"] = True
    assert "needs body (one of payload, sustainer" in error_of(d)
    d["parachute"][0]["body"] = "sustainer"
    assert scenario_from_dict(d).solver.model.parachutes == (("drogue", "sustainer", "apogee"),)
    # two stages, the last one kept: the booster and the payload are the bodies
    d = two_stage()
    d["stage"][1]["separates"] = False
    s = scenario_from_dict(d)
    assert s.body_names == body_names(s.solver.model) == ("payload", "booster")
    d["parachute"][1]["body"] = "sustainer"
    assert ('[[parachute]] "drogue" body = "sustainer": that stage does not separate (it stays '
            'in the payload\'s body: body = "payload")') in error_of(d)


def test_round_trip_and_replace():
    for d in (two_stage(), vehicle_chutes()):
        s = scenario_from_dict(d)
        assert scenario_from_dict(s.to_dict()) == s
        assert hash(scenario_from_dict(s.to_dict())) == hash(s)
    s = scenario_from_dict(two_stage())
    assert pickle.loads(pickle.dumps(s)) == s and copy.deepcopy(s) == s
    r = s.replace(**{"parachute.main.cd_area_m2": 20.0, "parachute.drogue.lag_s": 0.5})
    np.testing.assert_array_equal(r.params().parachute_cd_area_m2, [3.0, 1.2, 20.0])
    np.testing.assert_array_equal(r.params().parachute_lag_s, [1.0, 0.5, 0.0])
    assert '"main" cd_area_m2 = -1 must be > 0' in str(pytest.raises(
        ScenarioError, s.replace, **{"parachute.main.cd_area_m2": -1.0}).value)
    # two canopies differing only in a trigger's value are different scenarios
    other = copy.deepcopy(two_stage())
    other["parachute"][2]["trigger"] = {"altitude_m": 300.0}
    assert scenario_from_dict(other) != s


def _chute(**change):
    d = two_stage()
    d["parachute"][1].update(change)
    for k, v in list(change.items()):
        if v is None:
            del d["parachute"][1][k]
    return d


BAD = [
    # structure and names
    ({"parachute": {"name": "drogue"}}, "[parachute] must be an array of tables"),
    ({"parachute": []}, "[[parachute]] must be one or more tables"),
    ({"parachute": ["drogue"]}, "[[parachute]] #1 must be a table, got string"),
    (_chute(name=None), "[[parachute]] #2 needs a name"),
    (_chute(name="Drogue"), '[[parachute]] #2 name = "Drogue" must be lower-case'),
    (_chute(name="any"), '[[parachute]] #2 name = "any" is reserved'),
    (_chute(name="liftoff"), "is reserved"),
    (_chute(name="booster"), '#2 name = "booster" is already the name of stage #1 (stages and '
                             "parachutes share one namespace)"),
    (_chute(name="booster_chute"), "is already the name of parachute #1"),
    (_chute(colour="red"), 'unknown key [[parachute]] "drogue" colour'),
    (_chute(lag=1.0), 'unknown key [[parachute]] "drogue" lag (did you mean lag_s?)'),
    # bodies
    (_chute(body=None), '[[parachute]] "drogue" needs body (one of payload, booster, sustainer'),
    (_chute(body="boster"), 'body = "boster" is not a body (one of payload, booster, sustainer)'
                            " (did you mean booster?)"),
    (_chute(body=1), '[[parachute]] "drogue" body must be a body\'s name'),
    ({**vehicle_chutes(), "parachute": [{"name": "d", "body": "vehicle", "cd_area_m2": 1.0,
                                         "trigger": "apogee"}]},
     '[[parachute]] "d" body = "vehicle": [vehicle] flies as the payload\'s body'),
    ({**vehicle_chutes(), "parachute": [{"name": "d", "body": "booster", "cd_area_m2": 1.0,
                                         "trigger": "apogee"}]},
     'body = "booster" is not a body (one of payload)'),
    # values
    (_chute(cd_area_m2=None), '[[parachute]] "drogue" needs cd_area_m2'),
    (_chute(cd_area_m2=0.0), '[[parachute]] "drogue" cd_area_m2 = 0 must be > 0'),
    (_chute(cd_area_m2="big"), "cd_area_m2 must be a number, got string"),
    (_chute(cd_area_m2=math.nan), "cd_area_m2 must be finite"),
    (_chute(lag_s=-0.5), '[[parachute]] "drogue" lag_s = -0.5 must be in [0, 100000]'),
    (_chute(lag_s=True), "lag_s must be a number, got boolean"),
    # triggers
    (_chute(trigger=None), '[[parachute]] "drogue" needs trigger ("apogee", { altitude_m = X }'),
    (_chute(trigger="apogeee"), 'trigger = "apogeee" is not a trigger'),
    (_chute(trigger=3.0), '[[parachute]] "drogue" trigger must be "apogee", { altitude_m = X }'),
    (_chute(trigger={}), "trigger must give exactly one of altitude_m, after_s, "
                         "after_burnout_s, got nothing"),
    (_chute(trigger={"altitude_m": 400.0, "after_s": 2.0}), "exactly one of altitude_m"),
    (_chute(trigger={"height_m": 400.0}), 'unknown key [[parachute]] "drogue" trigger.height_m'),
    (_chute(trigger={"altitude_m": -1.0}),
     '[[parachute]] "drogue" trigger.altitude_m = -1 must be in [0, 100000]'),
    (_chute(trigger={"after_s": -1.0}), "trigger.after_s = -1 must be in [0, 100000]"),
    (_chute(trigger={"after_burnout_s": "8"}), "trigger.after_burnout_s must be a number"),
]


@pytest.mark.parametrize("data, needle", BAD, ids=[b[1][:40] for b in BAD])
def test_bad_parachute_is_one_line_naming_the_key(data, needle):
    text = error_of(data)
    assert needle in text, text


def test_zero_values_and_the_range_ends_are_allowed():
    d = _chute(lag_s=0.0, trigger={"altitude_m": 0.0})
    assert scenario_from_dict(d).params().parachute_trigger_value[1] == 0.0
    d = _chute(trigger={"after_s": 1.0e5})
    assert scenario_from_dict(d).params().parachute_trigger_value[1] == 1.0e5


def test_input_names_resolve_canopies():
    s = scenario_from_dict(two_stage())
    m = s.solver.model
    names = ("booster", "sustainer")
    chutes = ("booster_chute", "drogue", "main")
    assert input_leaf("parachute.main.cd_area_m2", names, chutes) == ("parachute_cd_area_m2", 2)
    assert input_leaf("parachute.drogue.lag_s", m) == ("parachute_lag_s", 1)
    assert input_leaf("stage.sustainer.cd", m) == ("stage_cd", 1)  # a ModelConfig resolves both
    assert input_leaf("payload.mass_kg", m) == ("payload_mass_kg", None)
    with pytest.raises(KeyError, match="no parachute named 'reserve'"):
        input_leaf("parachute.reserve.lag_s", m)
    with pytest.raises(KeyError, match="a parachute's inputs are cd_area_m2, lag_s"):
        input_leaf("parachute.main.trigger_value", m)
    p = s.params()
    assert input_value(p, "parachute.main.cd_area_m2", names, chutes) == 15.0
    assert s.input_value(p, "parachute.booster_chute.lag_s") == 1.0
    assert "parachute.main.cd_area_m2" in s.input_names()
    assert "parachute.drogue.lag_s" in s.input_names()
    # batches: the whole (n, C) leaf, the other canopies' columns from the base
    leaves = s.batch_leaves({"parachute.drogue.cd_area_m2": [1.0, 2.0],
                             "parachute.drogue.lag_s": [0.0, 3.0], "azimuth_deg": [80.0, 90.0]})
    np.testing.assert_array_equal(leaves["parachute_cd_area_m2"], [[3.0, 1.0, 15.0],
                                                                   [3.0, 2.0, 15.0]])
    np.testing.assert_array_equal(leaves["parachute_lag_s"], [[1.0, 0.0, 0.0], [1.0, 3.0, 0.0]])
    q, fields = with_inputs(p, {"parachute.main.lag_s": np.array([0.5, 1.5])}, m)
    assert fields == ("parachute_lag_s",)
    np.testing.assert_array_equal(np.asarray(q.parachute_lag_s), [[1.0, 1.5, 0.5],
                                                                  [1.0, 1.5, 1.5]])
    q, _ = with_inputs(p, {"parachute.main.lag_s": 2.5}, names, chutes)
    np.testing.assert_array_equal(np.asarray(q.parachute_lag_s), [1.0, 1.5, 2.5])


def test_sensitivity_and_sweep_take_the_canopy_names():
    from rocketjax.analysis import sensitivity, sweep

    s = scenario_from_dict(two_stage())
    m = s.solver.model
    assert sensitivity._is_input("parachute.main.cd_area_m2", m)
    assert not sensitivity._is_input("parachute.main.trigger_value", m)
    assert not sensitivity._is_input("parachute.main.cd_area_m2", ("booster", "sustainer"))
    sweep.check_grid_values("parachute.main.cd_area_m2", [5.0, 20.0], s)
    with pytest.raises(ValueError, match="parachute.main.cd_area_m2 values must be > 0"):
        sweep.check_grid_values("parachute.main.cd_area_m2", [0.0, 20.0], s)
    with pytest.raises(ValueError, match="parachute.main.lag_s values must be >= 0"):
        sweep.check_grid_values("parachute.main.lag_s", [-1.0, 2.0], s)
    with pytest.raises(ValueError, match="not a numeric input"):
        sweep.check_grid_key("parachute.main.trigger_value", s)


def with_dispersion(table, base=None):
    d = copy.deepcopy(base or two_stage())
    d["dispersion"] = table
    return d


def test_dispersion_keys_and_their_draws():
    table = {"azimuth_deg": 0.1, "parachute.main.cd_area_m2": 1.5,
             "parachute.drogue.lag_s": {"uniform": [0.5, 2.5]},
             "correlation": {"parachute.main.cd_area_m2,azimuth_deg": 0.3}}
    s = scenario_from_dict(with_dispersion(table))
    spec = s.dispersion
    assert spec.names() == ("azimuth_deg", "parachute.drogue.lag_s",
                            "parachute.main.cd_area_m2")
    assert spec.parachute_names == ("booster_chute", "drogue", "main")
    base = s.params()
    mean = dispersion.input_mean(spec, base)
    assert mean["parachute.main.cd_area_m2"] == 15.0 and mean["parachute.drogue.lag_s"] == 1.5
    assert dispersion.linear_entries(spec).parachute_names == spec.parachute_names
    # a draw with cd_area_m2 <= 0 or lag_s < 0 is invalid_input; 0 lag is a valid draw
    values = {"parachute.main.cd_area_m2": np.array([15.0, 0.0, -1.0, 2.0, 3.0]),
              "parachute.drogue.lag_s": np.array([1.0, 1.0, 1.0, -0.1, 0.0])}
    np.testing.assert_array_equal(dispersion.valid_mask(values, base),
                                  [True, False, False, False, True])
    assert scenario_from_dict(s.to_dict()) == s


def test_vehicle_mode_disperses_its_canopies():
    s = scenario_from_dict(with_dispersion({"cd": 0.01, "parachute.main.lag_s": {
        "uniform": [0.0, 4.0]}}, vehicle_chutes()))
    assert s.dispersion.names() == ("cd", "parachute.main.lag_s")
    assert vehicle_sections.dispersion_keys(s.vehicle_spec) == (
        "parachute.drogue.cd_area_m2", "parachute.drogue.lag_s", "parachute.main.cd_area_m2",
        "parachute.main.lag_s")


BAD_DISPERSION = [
    ({"parachute": {"main": {"cd_area_m2": 0.1}}},
     '[dispersion] parachute.main.cd_area_m2 must be quoted: "parachute.main.cd_area_m2"'),
    ({"parachute.reserve.lag_s": 0.1},
     '[dispersion] "parachute.reserve.lag_s": there is no parachute named "reserve" '
     "(parachutes: booster_chute, drogue, main)"),
    ({"parachute.main.trigger": 0.1},
     'unknown key [dispersion] "parachute.main.trigger" (a parachute disperses cd_area_m2, '
     "lag_s)"),
    ({"parachute.main.cd_area_m2": 15.0},
     '"parachute.main.cd_area_m2" = 15: one sigma from the nominal 15 reaches 0, outside the '
     "key's range > 0"),
    ({"parachute.drogue.lag_s": 2.0},
     '"parachute.drogue.lag_s" = 2: one sigma from the nominal 1.5 reaches -0.5'),
    ({"parachute.main.lag_s": {"normal": 0.5}}, "from the nominal 0 reaches -0.5"),
    ({"parachute.main.cd_area_m2": {"uniform": [0.0, 10.0]}},
     "parachute.main.cd_area_m2.uniform low = 0 must be > 0"),
    ({"parachute.main.lag_s": {"uniform": [-1.0, 1.0]}},
     "parachute.main.lag_s.uniform low = -1 must be >= 0"),
]


@pytest.mark.parametrize("table, needle", BAD_DISPERSION, ids=[b[1][:40] for b in BAD_DISPERSION])
def test_bad_parachute_dispersion(table, needle):
    text = error_of(with_dispersion(table))
    assert needle in text, text


def test_parachute_dispersion_without_canopies():
    text = error_of({"dispersion": {"parachute.main.lag_s": 0.1}})
    assert "[dispersion] parachute.main.lag_s needs [[stage]] or [[parachute]] sections" in text
    text = error_of(with_dispersion({"parachute.main.lag_s": 0.1}, two_stage(False)))
    assert 'there is no parachute named "main" (parachutes: none)' in text


def test_the_kernel_switch(monkeypatch):
    """The kernel flies the canopies: a scenario with them loads; were they not in KERNEL_FLIES
    it would be refused in one line, after its validation."""
    monkeypatch.undo()
    assert scenario_from_dict(vehicle_chutes()).parachute_names == ("drogue", "main")
    monkeypatch.setattr(vehicle_sections, "KERNEL_FLIES",
                        vehicle_sections.KERNEL_FLIES - {"parachutes"})
    assert "[[parachute]] is not flown yet by this version of rocketjax (the scenario is " \
           "valid)" in error_of(vehicle_chutes())
    assert "cd_area_m2 = 0 must be > 0" in error_of(_chute(cd_area_m2=0.0))


def test_command_line_bad_parachute_exits_2(tmp_path, capsys, monkeypatch):
    from rocketjax.cli import main

    path = tmp_path / "bad.toml"
    path.write_text('[[parachute]]\nname = "main"\ncd_area_m2 = 9.0\n'
                    'trigger = { altitude_m = -3 }\n')
    assert main(["nominal", str(path)]) == 2
    _, err = capsys.readouterr()
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "trigger.altitude_m = -3 must be in [0, 100000]" in lines[0]
    assert str(path) in lines[0]


def test_docs_name_every_key():
    from pathlib import Path

    doc = (Path(__file__).resolve().parents[1] / "docs" / "scenario.md").read_text()
    own = doc[doc.index("### `[[parachute]]`"):]
    for key in vehicle_sections.PARACHUTE_KEYS:
        assert f"| `{key}` |" in own, key
    for key in vehicle_sections.PARACHUTE_TRIGGER_KEYS:
        assert f"`{{ {key} = X }}`" in own, key
    for key in vehicle_sections.PARACHUTE_DISPERSION_KEYS:
        assert f'"parachute.NAME.{key}"' in doc, key
    assert "not supported yet" not in doc


def test_the_docs_example_is_a_valid_file(tmp_path):
    from pathlib import Path

    from rocketjax.scenario.loader import load_scenario

    doc = (Path(__file__).resolve().parents[1] / "docs" / "scenario.md").read_text()
    own = doc[doc.index("### `[[parachute]]`"):]
    text = own[own.index("```toml") + 7:own.index("```", own.index("```toml") + 7)]
    (tmp_path / "chutes.toml").write_text(text)
    s = load_scenario(tmp_path / "chutes.toml")
    assert s.solver.model.parachutes == (("drogue", "payload", "apogee"),
                                         ("main", "payload", "altitude"))
    np.testing.assert_array_equal(s.params().parachute_trigger_value, [0.0, 450.0])
