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
