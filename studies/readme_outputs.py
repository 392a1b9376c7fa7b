"""The README's example outputs against what the program prints: check them, or refresh them.

    python3 studies/readme_outputs.py            # check: list every line that drifted (exit 1)
    python3 studies/readme_outputs.py --write    # rewrite README.md's example outputs

Two kinds of example are found in README.md:

* a fenced block whose first line is ``$ rocketjax ARGS`` (continued on the next line after a
  trailing backslash): the command is run (in this process, through ``rocketjax.cli.main``)
  and the block's other lines are its printed stdout (a block of the command alone is left
  out). A line
  ``...`` (indented or not) stands for any number of printed lines, and a line ending in
  ``, ...`` or `` ...`` for a printed line that starts with the text before it;
* a ```` ```python ```` block followed by a line ``prints`` and a fenced block: the code is run
  (in a temporary folder, for the files it writes) and the second block is everything it
  prints.

Timings vary from run to run and are compared as ``<t>`` (``TIMINGS``: ``4 flights in all,
2.16 s)``, ``elapsed 1.23 s``, ``12345 flights/s (compilation 2.10 s excluded)``); every other
digit is compared exactly. ``--write`` keeps each block's structure (its ``...`` lines) and
replaces each run of shown lines by the printed lines from the one of its first line's shape to
the one of its last line's shape (the shape: the line with every number masked and the spaces
collapsed), keeping the README's timings.
"""

from __future__ import annotations

import contextlib
import io
import os
import re
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
README = REPO / "README.md"

TIMINGS = (
    re.compile(r"(?<=flights, )\d+(?:\.\d+)? s\)"),
    re.compile(r"(?<=flights in all, )\d+(?:\.\d+)? s\)"),
    re.compile(r"(?<=elapsed )\d+(?:\.\d+)? s"),
    re.compile(r"\d+ flights/s \(compilation \d+(?:\.\d+)? s excluded\)"),
)
_NUMBER = re.compile(r"[-+]?\d[\d,]*(?:\.\d+)?(?:e[-+]?\d+)?")


@dataclass
class Example:
    """One README example: ``kind`` "command" (``source`` the argv) or "python" (``source`` the
    code); ``expected`` the README's lines of its output, at ``lines[start:end]`` of the file."""

    kind: str
    source: object
    expected: list
    start: int
    end: int


def find_examples(text: str) -> list[Example]:
    """Every command and Python example of a README text, in order."""
    lines = text.split("\n")
    out, i = [], 0
    while i < len(lines):
        if lines[i].strip() == "```" and i + 1 < len(lines) and lines[i + 1].startswith(
                "$ rocketjax"):
            j = lines.index("```", i + 1)
            k = i + 1  # the command, with its continuation lines (a trailing backslash)
            command = lines[k][len("$ rocketjax"):]
            while command.rstrip().endswith("\\") and k + 1 < j:
                k += 1
                command = command.rstrip()[:-1] + " " + lines[k]
            if k + 1 < j:  # a command shown without its output is not compared
                out.append(Example("command", command.split(), lines[k + 1:j], k + 1, j))
            i = j + 1
            continue
        if lines[i].strip() == "```python":
            j = lines.index("```", i + 1)
            k = j + 1
            while k < len(lines) and not lines[k].strip():
                k += 1
            if k + 1 < len(lines) and lines[k].strip() == "prints" and lines[k + 2] == "```":
                end = lines.index("```", k + 3)
                out.append(Example("python", "\n".join(lines[i + 1:j]),
                                   lines[k + 3:end], k + 3, end))
                i = end + 1
                continue
            i = j + 1
            continue
        i += 1
    return out


def run_example(ex: Example) -> list[str]:
    """The lines the example prints (stdout only)."""
    buf = io.StringIO()
    with tempfile.TemporaryDirectory() as tmp:
        cwd = os.getcwd()
        os.chdir(tmp)
        try:
            with contextlib.redirect_stdout(buf), contextlib.redirect_stderr(io.StringIO()):
                if ex.kind == "command":
                    from rocketjax.cli import main

                    code = main(list(ex.source))
                    if code != 0:
                        raise RuntimeError(f"rocketjax {' '.join(ex.source)} exited {code}")
                else:
                    exec(compile(ex.source, "<README example>", "exec"), {"__name__": "readme"})
        finally:
            os.chdir(cwd)
    return buf.getvalue().rstrip("\n").split("\n")


def mask_timings(line: str) -> str:
    for pattern in TIMINGS:
        line = pattern.sub("<t>", line)
    return line


def shape(line: str) -> str:
    """A line with every number masked and the spaces collapsed: what stays when digits
    drift."""
    return re.sub(r"\s+", " ", _NUMBER.sub("#", line)).strip()


def _is_gap(line: str) -> bool:
    return line.strip() == "..."


def _prefix(line: str) -> str | None:
    """The text before a trailing ``...`` of a shown line (None for a whole line)."""
    if not _is_gap(line) and line.rstrip().endswith("..."):
        return line.rstrip()[:-3].rstrip()
    return None


def _matches(line: str, printed_line: str) -> bool:
    """Whether a printed line has the shape of a README line (a prefix line: starts with it)."""
    prefix = _prefix(line)
    if prefix is not None:
        return shape(printed_line).startswith(shape(prefix))
    return shape(printed_line) == shape(line)


def segments(expected: list[str]) -> list[tuple[list[str], bool, bool]]:
    """The runs of shown lines between ``...`` gaps: (lines, gap before, gap after)."""
    return [(expected[a:b], a > 0, b < len(expected)) for a, b in _runs(expected)]


def _runs(expected: list[str]) -> list[tuple[int, int]]:
    """(first, end) indices of the runs of shown lines of ``expected``."""
    runs, a = [], None
    for k, line in enumerate(expected + ["..."]):
        if _is_gap(line):
            if a is not None:
                runs.append((a, k))
            a = None
        elif a is None:
            a = k
    return runs


def align(expected: list[str], printed: list[str]) -> list[tuple[list, int | None, int | None]]:
    """Each segment of ``expected`` with the printed lines it stands for, ``printed[start:end +
    1]``: its first line found (right at the start of the block, or anywhere after a gap), its
    last line the next printed line of that line's shape (None where none is found)."""
    out, p = [], 0
    for seg, gap_before, _ in segments(expected):
        start = None
        for j in range(p, len(printed) if gap_before or p == 0 else p + 1):
            if _matches(seg[0], printed[j]):
                start = j
                break
        end = None
        if start is not None:
            for j in range(start + len(seg) - 1 if len(seg) == 1 else start + 1, len(printed)):
                if _matches(seg[-1], printed[j]):
                    end = j
                    break
        out.append((seg, start, end))
        if end is not None:
            p = end + 1
    return out


def _same(line: str, printed_line: str) -> bool:
    want, got = mask_timings(line), mask_timings(printed_line)
    prefix = _prefix(want)
    return got.startswith(prefix) if prefix is not None else got == want


def compare(expected: list[str], printed: list[str]) -> list[str]:
    """The mismatches of one example, as readable lines (empty when the README is right)."""
    problems = []
    segs = segments(expected)
    for (seg, start, end), (_, gap_before, gap_after) in zip(align(expected, printed), segs):
        if start is None or end is None:
            problems.append(f"  README:  {seg[0 if start is None else -1]!r}\n  printed: no "
                            "line of this shape where it belongs")
            continue
        got = printed[start:end + 1]
        if len(got) != len(seg):
            problems.append(f"  the README shows {len(seg)} lines from {seg[0]!r}, the program "
                            f"prints {len(got)}:\n" + "\n".join(f"    {x}" for x in got))
            continue
        for a, b in zip(seg, got):
            if not _same(a, b):
                problems.append(f"  README:  {a!r}\n  printed: {b!r}")
        if not gap_before and start != 0:
            problems.append(f"  the block starts at printed line {start + 1}, not the first")
        if not gap_after and end != len(printed) - 1:
            problems.append(f"  the program prints more lines after {seg[-1]!r} (end the "
                            "block with ... to leave them out)")
    return problems


def refreshed(expected: list[str], printed: list[str]) -> list[str]:
    """``expected`` with each run of shown lines replaced by the printed lines it stands for
    (the gaps kept; a last line shown as a prefix keeps as many comma-separated parts)."""
    out, last = [], 0
    for (a, b), (seg, start, end) in zip(_runs(expected), align(expected, printed)):
        out += expected[last:a]  # the gap lines before this run
        last = b
        if start is None or end is None:
            out += seg
            continue
        new = list(printed[start:end + 1])
        if len(new) == len(seg):  # a refreshed line keeps the README's timings
            new = [_keep_timings(a, b) for a, b in zip(seg, new)]
        prefix = _prefix(seg[-1])
        if prefix is not None:
            n, pos = prefix.count(","), -1
            for _ in range(n):
                pos = new[-1].find(",", pos + 1)
            head = new[-1][:pos + 1] if n and pos >= 0 else new[-1][:len(prefix)]
            new[-1] = head.rstrip() + " ..."
        out += new
    return out + expected[last:]


def _keep_timings(old: str, new: str) -> str:
    """``new`` with each timing (``TIMINGS``) that ``old`` also shows taken from ``old``."""
    for pattern in TIMINGS:
        mo, mn = pattern.search(old), pattern.search(new)
        if mo and mn:
            new = new[:mn.start()] + mo.group() + new[mn.end():]
    return new


def main(argv=None) -> int:
    args = sys.argv[1:] if argv is None else argv
    write = "--write" in args
    text = README.read_text()
    lines = text.split("\n")
    examples = find_examples(text)
    bad = 0
    for ex in reversed(examples):  # from the end, so the line numbers stay valid
        printed = run_example(ex)
        what = ("$ rocketjax " + " ".join(ex.source)) if ex.kind == "command" else \
            f"the Python example before line {ex.start + 1}"
        if ex.kind == "python":
            new = printed
            problems = [] if ex.expected == printed else [
                f"  README:  {a!r}\n  printed: {b!r}" for a, b in
                zip(ex.expected + [""] * len(printed), printed + [""] * len(ex.expected))
                if a != b][:len(max(ex.expected, printed, key=len))]
        else:
            new = refreshed(ex.expected, printed)
            problems = compare(ex.expected, printed)
        if problems:
            bad += 1
            print(f"{what}:\n" + "\n".join(problems))
        if write:
            lines[ex.start:ex.end] = new
    if write:
        README.write_text("\n".join(lines))
        print(f"README.md: {len(examples)} examples refreshed ({bad} had drifted)")
        return 0
    print(f"{len(examples)} examples, {bad} drifted" + (": run with --write" if bad else ""))
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
