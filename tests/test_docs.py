"""What the README and docs/ must tell a user (statements a new user missed)."""

from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
README = (REPO / "README.md").read_text()


def section(text, heading):
    """The text of a markdown section, from its heading to the next one of the same level."""
    start = text.index(heading)
    level = heading.split(" ")[0] + " "
    end = text.find("\n" + level, start + len(heading))
    return text[start:] if end < 0 else text[start:end]


def test_readme_python_section_says_float64_for_the_whole_process():
    python = section(README, "## Python")
    assert "for the whole" in python and "jax_enable_x64" in python
    assert "JAX_ENABLE_X64=0" in python  # and how to keep float32


def test_readme_install_uses_a_virtual_environment():
    first = README[:README.index("## What it computes")]
    assert "python3 -m venv .venv && . .venv/bin/activate" in first
    assert first.index("python3 -m venv") < first.index("pip install .")


def test_every_output_file_is_documented():
    outputs = (REPO / "docs" / "outputs.md").read_text()
    for name in ("samples.csv", "summary.json", "run.json", "chunks/", "target.json",
                 "sensitivity.json", "nominal.json", "footprint.kml", "footprint.geojson",
                 "histograms.png", "sweep.png", "trajectory.csv", "ground_track.csv"):
        assert name in outputs, name
        assert name.split("/")[0] in README, name
    assert "then `status`, `landing_lat_deg`," in outputs  # the csv columns


def test_solver_keys_are_explained_with_their_accuracy_rule():
    from rocketjax.scenario.ranges import SOLVER_RANGES

    scenario = (REPO / "docs" / "scenario.md").read_text()
    solver = section(scenario, "## `[solver]`")
    readme = README[README.index("**`[solver]`**"):]
    for key in SOLVER_RANGES:
        assert f"| `{key}` |" in solver, key
        assert f"`{key}`" in readme[:1500], key
    assert "refused" in solver and "inaccurate" in solver and "landing_error_estimate_m" in solver
    assert "refused" in readme[:1500] and "flagged" in readme[:1500]


def test_numerics_documents_step_control_energy_check_estimate_and_every_status():
    from rocketjax.solver.integrator import FLYING, STATUS_NAMES

    numerics = (REPO / "docs" / "numerics.md").read_text()
    for heading in ("### The energy check", "### The error estimate", "### Statuses"):
        assert heading in numerics
    assert "time-scale cap" in numerics and "16/15" in numerics
    statuses = section(numerics, "### Statuses")
    for code, name in STATUS_NAMES.items():
        if code != FLYING:
            assert f"| `{name}` |" in statuses, name
    assert "| `invalid_input` |" in statuses
