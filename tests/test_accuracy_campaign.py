"""A small accuracy campaign (studies/accuracy_campaign.py, another seed than the study's): random
vehicles and launches over the whole input range, and random staged vehicles, rocketjax with its
error estimates against the reference path. No flight may be reported as trustworthy (landed,
impact_powered, no_impact; for staged vehicles orbit and no_liftoff too) and be outside the
accuracy goals."""

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "studies"))
import accuracy_campaign  # noqa: E402

N, SEED = 120, 1001  # the study draws 500 with seed 2
N_NEAR = 120  # near-orbital flights beside them


@pytest.fixture(scope="module")
def campaign():
    """The general draw and a near-orbital class (exhaust velocity 4-4.5 km/s, propellant
    fraction 0.86-0.92, elevation 5-45 deg): scenarios and their reference flights."""
    scenarios = accuracy_campaign.draw_scenarios(N, SEED)
    near = accuracy_campaign.near_orbital_scenarios(N_NEAR, SEED)
    refs = accuracy_campaign.reference_flights(scenarios + near, workers=1)
    return scenarios, near, refs[:N], refs[N:]


@pytest.fixture(scope="module")
def estimated(campaign):
    """Both draws flown with their error estimates (``jax_flights``' estimate mode), once."""
    scenarios, near, _, _ = campaign
    return accuracy_campaign.jax_flights(scenarios), accuracy_campaign.jax_flights(near)


@pytest.fixture(scope="module")
def rows(campaign, estimated):
    _, _, refs, _ = campaign
    return accuracy_campaign.classify(estimated[0], refs)


def test_no_false_result(rows):
    false = [r for r in rows if r["class"] == "false"]
    assert not false, false


def test_no_false_result_in_batch_mode(campaign, estimated):
    """Flown as a footprint or a sweep flies its samples (fly_batch, checked by default), the
    general and the near-orbital draws are never wrong, and the statuses are those of the
    error estimate's."""
    scenarios, near, refs, refs_near = campaign
    for sc, rf, est in ((scenarios, refs, estimated[0]), (near, refs_near, estimated[1])):
        jx = accuracy_campaign.jax_flights(sc, mode="batch")
        batch = accuracy_campaign.classify(jx, rf)
        false = [r for r in batch if r["class"] == "false"]
        assert not false, false
        assert (jx["status"] == est["status"]).all()


def test_no_false_result_unchecked(campaign):
    """Without the check (as batches flew before it), the general draw is still never wrong:
    the step control alone holds it."""
    scenarios, _, refs, _ = campaign
    batch = accuracy_campaign.classify(accuracy_campaign.jax_flights(scenarios, mode="unchecked"),
                                       refs)
    false = [r for r in batch if r["class"] == "false"]
    assert not false, false


def test_near_orbital_class_with_its_estimate(campaign, estimated):
    """The near-orbital class: no false result with the error estimate, and with the time-to-go
    term of the cap almost all within the goals even without it (unchecked)."""
    _, near, _, refs = campaign
    est = accuracy_campaign.classify(estimated[1], refs)
    false = [r for r in est if r["class"] == "false"]
    assert not false, false
    batch = accuracy_campaign.summarise(accuracy_campaign.classify(
        accuracy_campaign.jax_flights(near, mode="unchecked"), refs))
    assert batch["within"] >= 0.97 * N_NEAR, batch


def test_almost_all_within_the_goals(rows):
    s = accuracy_campaign.summarise(rows)
    assert s["within"] >= 0.98 * N, s
    assert s["within"] + s["flagged"] == N


def test_the_draw_covers_the_range():
    """The draw spans the ranges: light and heavy, short and long burns, draggy and clean."""
    sc = accuracy_campaign.draw_scenarios(N, SEED)
    m0 = [d["vehicle"]["initial_mass_kg"] for d in sc]
    tb = [d["vehicle"]["fuel_mass_kg"] / d["vehicle"]["mass_flow_kgps"] for d in sc]
    cd = [d["vehicle"]["cd"] for d in sc]
    assert min(m0) < 200 and max(m0) > 5000
    assert min(tb) < 5 and max(tb) > 50
    assert min(cd) < 0.2 and max(cd) > 1.2


def _group(d):
    return (d["earth"]["model"], d["atmosphere"]["model"], "aerodynamics" in d, "wind" in d)


@pytest.fixture(scope="module")
def physics_rows():
    """Random physics too (the study's --physics draw), kept to two model groups so that the
    test compiles two batches: WGS84 with the 1976 atmosphere, a cd(Mach) table and a wind; the
    sphere with a tabulated atmosphere and a cd(Mach) table in still air."""
    keep = {("wgs84", "ussa1976", True, True): [], ("sphere", "table", True, False): []}
    for d in accuracy_campaign.draw_scenarios(900, SEED + 1, physics=True):
        g = keep.get(_group(d))
        if g is not None and len(g) < 25:
            g.append(d)
    scenarios = [d for g in keep.values() for d in g]
    assert len(scenarios) >= 40
    jx = accuracy_campaign.jax_flights(scenarios)
    refs = accuracy_campaign.reference_flights(scenarios, workers=1)
    return accuracy_campaign.classify(jx, refs)


@pytest.mark.slow  # 28 s of compiles; CI keeps the campaign without the random physics
def test_no_false_result_with_random_physics(physics_rows):
    false = [r for r in physics_rows if r["class"] == "false"]
    assert not false, false
    s = accuracy_campaign.summarise(physics_rows)
    assert s["within"] >= 0.95 * s["n"], s


# The staged vehicles (the study's --staged draw: vehicle_accuracy's random vehicles, a quarter of
# each of its four structures).
N_STAGED = 24

# A draw of the study (--n 0 --staged 400 --seed 2, flight 64): a 0.1 s motor pushes the vehicle
# about 2 m up its 12.7 m rail, where it slows to rest after burnout. The reference holds it there
# (the speed along the rail is never negative) and ends it no_liftoff; the kernel lets it slide
# back down the rail and reports it landed at the launch point.
REST_AGAIN_ON_RAIL = {
    "stage": [{"name": "s1", "dry_mass_kg": 0.091, "cd": 0.243, "reference_area_m2": 0.145042,
               "propellant_mass_kg": 0.5, "separates": False,
               "thrust_time_s": [0.0, 0.002457, 0.009513, 0.022739, 0.034660, 0.042362,
                                 0.055252, 0.068219, 0.090438, 0.100624],
               "thrust_n": [0.0, 8654.086, 11881.165, 13691.308, 10873.702, 15743.178,
                            11189.285, 14608.338, 13254.026, 0.0]}],
    "payload": {"mass_kg": 158.1298, "cd": 0.494, "reference_area_m2": 0.101529},
    "launch": {"latitude_deg": 62.9413, "longitude_deg": 14.3742, "azimuth_deg": 199.542,
               "elevation_deg": 86.692, "rail_length_m": 12.651},
    "earth": {"ground_height_m": 1226.7},
}


# A strong motor whose last thrust-curve piece tapers to 0 N over 9.4 s (drawn by the campaign:
# --staged 800 --seed 21, flight 116): the time-scale cap took the mass's tangent at the piece's
# start, which reached 0 kg before the piece's end, and the steps shrank to 4e-10 s there
# (step_limit at 15,248 steps, 12.4996 s of the 12.5047 s burn); the reference lands it at 82 s.
TAPERED_CURVE = {
    "stage": [{"name": "s1", "dry_mass_kg": 1.6121, "propellant_mass_kg": 12.1192, "cd": 0.554,
               "reference_area_m2": 0.036545, "separates": False,
               "thrust_time_s": [0.0, 1.701058, 3.120685, 12.504698],
               "thrust_n": [2118.554, 2864.536, 3607.611, 0.0]}],
    "payload": {"mass_kg": 6.343, "cd": 0.55, "reference_area_m2": 0.025582},
    "launch": {"latitude_deg": 1.6458, "longitude_deg": 52.3169, "azimuth_deg": 262.718,
               "elevation_deg": 65.843, "rail_length_m": 9.884},
    "earth": {"ground_height_m": 1840.89},
}


def _staged(group=None):
    """The vehicles of ``staged_scenarios(N_STAGED, SEED)`` (of one structure: ``group``)."""
    drawn = accuracy_campaign.staged_scenarios(N_STAGED, SEED)
    groups = accuracy_campaign.staged_groups(N_STAGED)
    return [d for d, g in zip(drawn, groups) if group in (None, g)]


def _staged_rows(scenarios):
    """Flown with their error estimates (the statuses a batch's default check gives) and
    without the check, as one batch per structure: {mode: rows}, and the estimate mode's
    flights."""
    refs = accuracy_campaign.reference_flights(scenarios, workers=1)
    kinds = ["staged"] * len(scenarios)
    est = accuracy_campaign.jax_flights(scenarios)
    unchecked = accuracy_campaign.jax_flights(scenarios, mode="unchecked")
    return {"estimate": accuracy_campaign.classify(est, refs, kinds),
            "unchecked": accuracy_campaign.classify(unchecked, refs, kinds)}, est


def _assert_no_false(rows_by_mode):
    """Never wrong, most within the goals (a flagged flight is not wrong)."""
    for mode, rows in rows_by_mode.items():
        false = [r for r in rows if r["class"] == "false"]
        assert not false, (mode, false)
        assert accuracy_campaign.summarise(rows)["within"] >= 0.8 * len(rows), mode


@pytest.fixture(scope="module")
def curve_rail():
    """One structure (a single stage on a random thrust curve, a rail, a ground height: the
    cheapest kernel to compile), then ``TAPERED_CURVE`` and ``REST_AGAIN_ON_RAIL``, as one
    batch."""
    scenarios = _staged("curve rail")
    assert len(scenarios) == N_STAGED // 4
    assert all("rail_length_m" in d["launch"] and "earth" in d for d in scenarios)
    return _staged_rows(scenarios + [TAPERED_CURVE, REST_AGAIN_ON_RAIL])


def test_staged_draw_spreads_over_the_structures():
    drawn = accuracy_campaign.staged_scenarios(10, SEED)
    groups = accuracy_campaign.staged_groups(10)
    assert [len(d["stage"]) for d in drawn] == [1, 1, 1, 2, 2, 2, 3, 3, 2, 2]
    assert len(set(groups)) == 4
    # a smaller draw is the first vehicles of each structure of a larger one
    small = accuracy_campaign.staged_scenarios(4, SEED)
    assert small == [drawn[0], drawn[3], drawn[6], drawn[8]]


def test_no_false_result_on_staged_vehicles(curve_rail):
    rows, est = curve_rail
    assert est["n_batches"] == 1
    _assert_no_false({mode: r[:-2] for mode, r in rows.items()})


def test_vehicle_at_rest_again_on_its_rail_ends_no_liftoff(curve_rail):
    """A 0.1 s motor moves the vehicle up its rail, which it never leaves: it comes to rest
    there (its speed along the rail never below 0), no_liftoff at the stop (it slid back down
    the rail before and 'landed' at the launch point)."""
    rows, _ = curve_rail
    for mode, r in rows.items():
        assert r[-1]["ref_status"] == "no_liftoff"
        assert (r[-1]["status"], r[-1]["class"]) == ("no_liftoff", "within"), mode


def test_a_thrust_curve_tapering_to_zero_lands(curve_rail):
    rows, _ = curve_rail
    for mode, r in rows.items():
        assert r[-2]["ref_status"] == "landed"
        assert (r[-2]["status"], r[-2]["class"]) == ("landed", "within"), mode
        assert r[-2]["n_steps"] < 1000


@pytest.mark.slow  # four structures, four compiled batches
def test_no_false_result_on_staged_vehicles_of_every_structure():
    """1-3 stages, constant thrust and curves, rails, launches at speed and at rest under
    guidance tables, nozzle exit areas, ground heights, WGS84 + 1976 + winds."""
    rows, est = _staged_rows(_staged())
    assert est["n_batches"] == 4
    _assert_no_false(rows)
