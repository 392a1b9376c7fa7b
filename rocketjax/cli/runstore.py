"""The run folder of a chunked Monte Carlo command (``footprint``, ``iip --samples``): its
``run.json`` and ``chunks/``, what guards them, and the limits on a run's size.

``run.json`` records the command, every argument of the command line, the scenario's hash and
the SHA-256 of every file the run read (the scenario's, ``--zones``). A folder that holds another
run's chunks is not reused silently: ``--resume`` continues that run, ``--overwrite`` replaces
it. ``--samples`` is capped at :data:`MAX_SAMPLES`; a run projected (from its first chunks) to
take longer than :data:`LONG_RUN_S` stops with one line unless ``--yes`` is given.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import sys
from pathlib import Path

from rocketjax.analysis.runner import ChunkStore, _duration, sample_names
from rocketjax.cli.shell import UsageError
from rocketjax.io.jsonfile import remove_stale_temporaries, write_json
from rocketjax.scenario.loader import scenario_hash

__all__ = ["MAX_SAMPLES", "LONG_RUN_S", "add_arguments", "check_samples", "run_arguments",
           "file_record", "prepare_run_store", "finished_count", "resume_line", "long_run_guard"]

MAX_SAMPLES = 10_000_000_000  # --samples at most (about 3 days at 40,000 flights/s)
LONG_RUN_S = 86_400.0  # a run projected longer than this (one day) needs --yes


def add_arguments(p) -> None:
    """``--overwrite`` and ``--yes``, beside a command's ``--resume``."""
    p.add_argument("--overwrite", action="store_true",
                   help="with --out DIR: replace the run whose chunks DIR holds (without it, and "
                        "without --resume, such a folder is refused)")
    p.add_argument("--yes", action="store_true",
                   help="run even when the run is projected (from its first chunks) to take "
                        "longer than a day")


def check_samples(n: int) -> None:
    """``--samples`` above :data:`MAX_SAMPLES` is a one-line UsageError."""
    if n > MAX_SAMPLES:
        raise UsageError(f"--samples must be at most {MAX_SAMPLES:,}, got {n:,}")


def _plain(v):
    if isinstance(v, Path):
        return str(v)
    if isinstance(v, (list, tuple)):
        return [_plain(x) for x in v]
    return v if v is None or isinstance(v, (str, int, float, bool)) else None


def run_arguments(args) -> dict:
    """Every argument of the parsed command line (option name -> value), for ``run.json``."""
    skip = {"run", "argv", "progress"}
    return {k: _plain(v) for k, v in sorted(vars(args).items())
            if k not in skip and not callable(v)}


def file_record(section: str, path) -> dict:
    """``{section, path, sha256}`` of a file the run read (the resolved path)."""
    p = Path(path)
    return {"section": section, "path": str(p.resolve()),
            "sha256": hashlib.sha256(p.read_bytes()).hexdigest()}


def _chunk_indices(out: Path) -> list[int]:
    found = []
    for p in (out / "chunks").glob("chunk_*.npz"):
        try:
            found.append(int(p.stem.split("_", 1)[1]))
        except ValueError:
            pass
    return sorted(found)


def finished_count(out: Path, rows: int, chunk: int) -> int:
    """The rows (flights) that the chunk files in ``out/chunks`` hold, for a run of ``rows``
    rows in chunks of ``chunk`` (from the files' names)."""
    n_chunks = -(-rows // chunk) if rows else 0
    return sum(min(chunk, rows - i * chunk) for i in _chunk_indices(out) if 0 <= i < n_chunks)


def _other_run(out: Path) -> str | None:
    """What run ``out`` holds (None: no run.json and no chunk files)."""
    k = len(_chunk_indices(out))
    run_path = out / "run.json"
    if not k and not run_path.exists():
        return None
    what = "a run"
    try:
        old = json.loads(run_path.read_text())
        state = "finished" if old.get("complete") else "interrupted"
        what = (f"a {state} {old.get('command', '')} run of {int(old['n_samples']):,} samples"
                .replace("  ", " "))
    except (OSError, ValueError, KeyError, TypeError):
        pass
    return f"{what} ({k:,} finished chunk(s) in {out / 'chunks'})"


def prepare_run_store(out: Path, scenario, n, seed, chunk_arg, resume, chunk_default, *,
                      command, outputs, extra=None, rows=None, overwrite=False, arguments=None,
                      files=()):
    """Validate (``resume``) or start the ``run.json`` of a chunked Monte Carlo run in ``out``
    and its chunk store (``runner.ChunkStore``). Returns (store, chunk, record).

    ``record`` holds the command, ``n_samples`` = ``n``, the seed, the scenario's hash, source,
    dispersed keys, ``arguments`` (every argument of the command line, ``run_arguments``),
    ``files`` (the scenario's files and ``files``, ``file_record`` dicts), ``extra`` (name ->
    (value, option): settings a resumed run must repeat, e.g. the cut times of ``iip``) and the
    chunk (``chunk_arg``, else ``chunk_default``, at most ``rows`` (default ``n``), the number
    of flights). Temporary files that a killed run left behind (of ``outputs``, ``run.json`` and
    the chunks; of processes no longer running) are removed first. A resumed run with other
    arguments, and a new run into a folder that holds another run's ``run.json`` or chunks
    without ``overwrite``, are one-line UsageErrors."""
    remove_stale_temporaries(out, tuple(outputs) + ("run.json",))
    remove_stale_temporaries(out / "chunks", ("chunk_*.npz",))
    run_path = out / "run.json"
    extra = dict(extra or {})
    record = {"command": command, "format": 1, "n_samples": int(n), "seed": int(seed),
              "scenario_sha256": scenario_hash(scenario), "scenario_source": scenario.source,
              "dispersed": list(sample_names(scenario.dispersion)),
              "arguments": dict(arguments or {}),
              "files": [dataclasses.asdict(f) for f in scenario.files] + list(files)}
    record.update({k: v for k, (v, _) in extra.items()})
    if resume:
        if not run_path.exists():
            raise UsageError(f"--resume: no run to resume in {out} (no run.json)")
        try:
            old = json.loads(run_path.read_text())
        except (OSError, ValueError):
            raise UsageError(f"--resume: {run_path} is unreadable") from None
        if old.get("command") != command or old.get("format") != 1:
            raise UsageError(f"--resume: {run_path} is not a {command} run")
        options = [("n_samples", "--samples"), ("seed", "--seed")]
        options += [(k, opt) for k, (_, opt) in extra.items()]
        for key, opt in options:
            if old.get(key) != record[key]:
                raise UsageError(f"--resume: {opt} {record[key]} differs from the run in {out} "
                                 f"({opt} {old.get(key)})")
        if old.get("scenario_sha256") != record["scenario_sha256"]:
            raise UsageError(f"--resume: the scenario differs from the one of the run in {out}")
        chunk = old.get("chunk")
        if chunk_arg is not None and chunk_arg != chunk:
            raise UsageError(f"--resume: --chunk {chunk_arg} differs from the run in {out} "
                             f"(--chunk {chunk})")
        store = ChunkStore(out)
        record["chunk"] = chunk
    else:
        other = None if overwrite else _other_run(out)
        if other:
            raise UsageError(f"--out {out} holds {other}: give --resume to continue it or "
                             "--overwrite to replace it")
        chunk = chunk_default if chunk_arg is None else int(chunk_arg)
        chunk = max(1, min(chunk, int(n if rows is None else rows)))
        store = ChunkStore(out)
        store.clear()
        record["chunk"] = chunk
    record["complete"] = False
    write_json(run_path, record)
    return store, chunk, record


def resume_line(out: Path, done: int, total: int, unit: str = "samples") -> str:
    """The stderr line of a resumed run, before it flies."""
    return (f"rocketjax: resuming the run in {out}: {done:,} of {total:,} {unit} are finished "
            f"(loaded from its chunks), {total - done:,} to fly")


def long_run_guard(n_samples: int, unit: str, out: Path | None, yes: bool, stream=None):
    """A ``runner.run_batches`` guard: at the first rate measured (after the second chunk flown),
    a run projected longer than :data:`LONG_RUN_S` stops with a one-line UsageError unless
    ``yes``; with ``yes`` and no ``out`` one warning says that it cannot be resumed."""
    state = {"checked": False}

    def guard(left: int, rate: float) -> None:
        if state["checked"] or not rate > 0:
            return
        state["checked"] = True
        eta = left / rate
        if eta <= LONG_RUN_S:
            return
        about = (f"about {_duration(eta)} more at {rate:,.0f} {unit}/s (measured on its first "
                 "chunks)")
        if not yes:
            text = (f"--samples {n_samples:,}: the run would take {about}, more than a day: give "
                    "--yes to run it")
            if out is not None:
                text += f" (its finished chunks stay in {out / 'chunks'}: --resume --yes goes on)"
            else:
                text += ("; without --out DIR a run that stops cannot be resumed: give --out DIR "
                         "too")
            raise UsageError(text)
        if out is None:
            print(f"rocketjax: warning: the run will take {about}; without --out DIR it cannot "
                  "be resumed if it stops", file=stream or sys.stderr, flush=True)

    return guard
