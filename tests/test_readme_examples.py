"""Every README example prints what the README says it prints: each `$ rocketjax ...` block and
each Python example followed by "prints", line by line, every digit but the timings
(studies/readme_outputs.py; `python3 studies/readme_outputs.py --write` refreshes them)."""

import importlib.util
import sys
from pathlib import Path

import pytest

STUDIES = Path(__file__).resolve().parents[1] / "studies"


def _tool():
    key = "rj_readme_outputs"
    if key not in sys.modules:
        spec = importlib.util.spec_from_file_location(key, STUDIES / "readme_outputs.py")
        mod = importlib.util.module_from_spec(spec)
        sys.modules[key] = mod
        spec.loader.exec_module(mod)
    return sys.modules[key]


EXAMPLES = _tool().find_examples(_tool().README.read_text())


def test_the_readme_has_its_examples():
    kinds = [e.kind for e in EXAMPLES]
    assert kinds.count("command") >= 3 and kinds.count("python") >= 2
    assert ["nominal"] in [e.source for e in EXAMPLES]


@pytest.mark.parametrize("example", EXAMPLES, ids=[
    " ".join(e.source) if e.kind == "command" else f"python@{e.start}" for e in EXAMPLES])
def test_readme_example_prints_what_the_readme_shows(example):
    tool = _tool()
    printed = tool.run_example(example)
    if example.kind == "python":
        assert printed == example.expected, "python3 studies/readme_outputs.py --write"
    else:
        problems = tool.compare(example.expected, printed)
        assert not problems, "\n".join(problems) + "\n(python3 studies/readme_outputs.py --write)"


def test_the_comparison_catches_a_last_digit_and_allows_timings():
    tool = _tool()
    expected = ["a 1.25 m", "  ...", "b 2 (4 flights, 2.16 s)", "c 3, ..."]
    printed = ["a 1.25 m", "x", "y", "b 2 (4 flights, 0.06 s)", "c 3, d 4", "e"]
    assert tool.compare(expected + ["..."], printed) == []
    assert tool.compare(["a 1.26 m", "..."], printed)  # one digit off
    assert tool.compare(expected, printed)  # printed more than shown, without a last "..."
    assert tool.refreshed(["a 1.26 m", "..."], printed) == ["a 1.25 m", "..."]
