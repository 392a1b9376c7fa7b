"""A small accuracy campaign (studies/accuracy_campaign.py, another seed than the study's): random
vehicles and launches over the whole input range, rocketjax with its error estimates against the
reference path. No flight may be reported as trustworthy (landed, impact_powered, no_impact) and
be outside the accuracy goals."""

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "studies"))
import accuracy_campaign  # noqa: E402

N, SEED = 120, 1001  # the study draws 500 with seed 2


@pytest.fixture(scope="module")
def rows():
    scenarios = accuracy_campaign.draw_scenarios(N, SEED)
    jx = accuracy_campaign.jax_flights(scenarios)
    refs = accuracy_campaign.reference_flights(scenarios, workers=1)
    return accuracy_campaign.classify(jx, refs)


def test_no_false_result(rows):
    false = [r for r in rows if r["class"] == "false"]
    assert not false, false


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


def test_no_false_result_with_random_physics(physics_rows):
    false = [r for r in physics_rows if r["class"] == "false"]
    assert not false, false
    s = accuracy_campaign.summarise(physics_rows)
    assert s["within"] >= 0.95 * s["n"], s
