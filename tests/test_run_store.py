"""The run folder of footprint and iip --samples: a folder holding another run is refused unless
--resume or --overwrite, run.json records every argument and every file read, interrupted runs
do not say "done", resumed runs say so (and their rate leaves the loaded chunks out), absurd
--samples and runs projected above a day are refused, options that do nothing are refused."""

import hashlib
import json

import pytest

from rocketjax import cli
from rocketjax.analysis import runner
from rocketjax.cli import runstore

SMALL_SOLVER = "[solver]\npowered_steps = 100\ncoast_step_s = 4.0\n"  # test_footprint's
ZONES = {"type": "FeatureCollection", "features": [{
    "type": "Feature", "properties": {"name": "box"},
    "geometry": {"type": "Polygon", "coordinates": [[[80.0, 15.0], [95.0, 15.0], [95.0, 28.0],
                                                     [80.0, 28.0], [80.0, 15.0]]]}}]}


@pytest.fixture(scope="module")
def small_toml(tmp_path_factory):
    p = tmp_path_factory.mktemp("scen") / "small.toml"
    p.write_text(SMALL_SOLVER)
    return p


def _run(argv, capsys):
    code = cli.main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


def _one_error(err: str) -> str:
    lines = [ln for ln in err.splitlines() if ln.startswith("rocketjax: error:")]
    assert len(lines) == 1, err
    return lines[0]


@pytest.fixture(scope="module")
def finished(small_toml, tmp_path_factory):
    """A finished footprint run with --zones and --probability: (folder, argv)."""
    d = tmp_path_factory.mktemp("finished")
    zones = d / "zones.geojson"
    zones.write_text(json.dumps(ZONES))
    out = d / "run"
    argv = ["footprint", small_toml, "--samples", 32, "--chunk", 8, "--seed", 4, "--zones",
            zones, "--probability", 0.99, "--out", out, "--json"]
    assert cli.main([str(a) for a in argv]) == 0
    return out, argv, zones


def test_run_json_records_every_argument_and_file(finished, small_toml):
    out, argv, zones = finished
    rec = json.loads((out / "run.json").read_text())
    assert rec["complete"] is True and rec["command"] == "footprint"
    args = rec["arguments"]
    assert args["method"] == "mc" and args["probability"] == [0.99]
    assert args["zones"] == str(zones) and args["samples"] == 32 and args["seed"] == 4
    assert args["chunk"] == 8 and args["scenario"] == str(small_toml)
    for key in ("resume", "overwrite", "yes", "num_processes", "out", "json"):
        assert key in args
    sha = {f["section"]: f["sha256"] for f in rec["files"]}
    assert sha["zones"] == hashlib.sha256(zones.read_bytes()).hexdigest()
    assert sha["scenario"] == hashlib.sha256(small_toml.read_bytes()).hexdigest()


def test_folder_of_another_run_is_refused_unless_resume_or_overwrite(finished, capsys):
    out, argv, _ = finished
    chunks = sorted((out / "chunks").glob("chunk_*.npz"))
    stamps = [p.stat().st_mtime_ns for p in chunks]
    # another run into the folder (here with other --samples): refused, nothing touched
    code, _, err = _run(["footprint", argv[1], "--samples", 16, "--out", out], capsys)
    assert code == 2
    line = _one_error(err)
    assert "--resume" in line and "--overwrite" in line and "finished footprint run" in line
    assert [p.stat().st_mtime_ns for p in chunks] == stamps
    # iip --samples into it: refused too, the footprint's chunks kept
    code, _, err = _run(["iip", argv[1], "--every-s", 38, "--samples", 4, "--out", out], capsys)
    assert code == 2 and "--overwrite" in _one_error(err)
    assert sorted((out / "chunks").glob("chunk_*.npz")) == chunks
    # --resume of the finished run: it says so and flies nothing
    code, text, err = _run(argv + ["--resume"], capsys)
    assert code == 0, err
    assert "resuming the run in" in err and "32 of 32 samples are finished" in err
    assert json.loads(text)["n_resumed"] == 32
    # both at once: bad input; --overwrite without --out: bad input
    code, _, err = _run(argv + ["--resume", "--overwrite"], capsys)
    assert code == 2 and "--overwrite" in _one_error(err)
    code, _, err = _run(["footprint", argv[1], "--samples", 16, "--overwrite"], capsys)
    assert code == 2 and "--out" in _one_error(err)


def test_overwrite_replaces_the_run(small_toml, tmp_path, capsys):
    out = tmp_path / "over"
    assert _run(["footprint", small_toml, "--samples", 16, "--chunk", 8, "--out", out],
                capsys)[0] == 0
    code, _, err = _run(["footprint", small_toml, "--samples", 8, "--out", out, "--overwrite"],
                        capsys)
    assert code == 0, err
    rec = json.loads((out / "run.json").read_text())
    assert rec["n_samples"] == 8 and rec["complete"] is True
    assert len(list((out / "chunks").glob("chunk_*.npz"))) == 1


def test_interrupted_run_does_not_say_done_and_the_resumed_one_says_resumed(
        small_toml, tmp_path, capsys, monkeypatch, interrupt_dispatch):
    monkeypatch.setattr(runner, "PROGRESS_EVERY_S", 0.0)
    out = tmp_path / "stopped"
    argv = ["footprint", small_toml, "--samples", 64, "--chunk", 8, "--out", out, "--json"]
    interrupt_dispatch(4)
    code, _, err = _run(argv, capsys)
    assert code == 130
    assert "done in" not in err and err.rstrip().endswith("rocketjax: interrupted")
    assert " of 64 flights" in err  # it did print progress lines
    interrupt_dispatch(None)
    n_done = runstore.finished_count(out, 64, 8)
    assert 0 < n_done < 64
    code, text, err = _run(argv + ["--resume"], capsys)
    assert code == 0, err
    assert f"resuming the run in {out}: {n_done} of 64 samples are finished" in err
    assert json.loads(text)["n_resumed"] == n_done
    code, text, err = _run(argv[:-1] + ["--resume"], capsys)  # the text report says it too
    assert "  resumed: 64 samples loaded from the run's finished chunks, 0 flown now" in text


def test_progress_rate_leaves_resumed_chunks_out(monkeypatch):
    clock = {"t": 0.0}
    monkeypatch.setattr(runner.time, "perf_counter", lambda: clock["t"])
    monkeypatch.setattr(runner, "PROGRESS_EVERY_S", 0.0)
    lines = []

    class Stream:
        def write(self, s):
            if s.strip():
                lines.append(s.strip())

        def flush(self):
            pass

    bar = runner.LineProgress(1000, stream=Stream())
    bar.update(500, flown=False)  # loaded from a resumed run's chunks, at once
    clock["t"] = 10.0
    bar.update(100)  # the first flown chunk (compilation): no rate yet
    clock["t"] = 20.0
    bar.update(100)  # 100 flights in 10 s
    assert "10 flights/s" in lines[-1] and "(70.0 %)" in lines[-1]
    assert "about 30 s left" in lines[-1]
    bar.close(completed=False)
    assert "done in" not in lines[-1]
    bar.close()
    assert "done in" in lines[-1]


def test_run_projected_above_a_day_needs_yes(small_toml, tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(runstore, "LONG_RUN_S", 0.0)  # every run is "longer than a day"
    out = tmp_path / "long"
    argv = ["footprint", small_toml, "--samples", 32, "--chunk", 8, "--out", out]
    code, _, err = _run(argv, capsys)
    assert code == 2
    line = _one_error(err)
    assert "--yes" in line and "more than a day" in line and "--resume --yes" in line
    assert "done in" not in err
    kept = runstore.finished_count(out, 32, 8)
    assert kept == 16  # stopped at the first rate: after the second chunk
    assert json.loads((out / "run.json").read_text())["complete"] is False
    code, text, err = _run(argv + ["--resume", "--yes", "--json"], capsys)
    assert code == 0, err
    assert json.loads(text)["n_resumed"] == 16
    # without --out: refused with the reason it could not be resumed; with --yes a warning
    code, _, err = _run(["footprint", small_toml, "--samples", 32, "--chunk", 8], capsys)
    assert code == 2 and "cannot be resumed" in _one_error(err)
    code, _, err = _run(["footprint", small_toml, "--samples", 32, "--chunk", 8, "--yes"],
                        capsys)
    assert code == 0
    assert "rocketjax: warning: the run will take about" in err and "cannot be resumed" in err


@pytest.mark.parametrize("argv,needle", [
    (["footprint", "--samples", str(runstore.MAX_SAMPLES + 1)], "--samples"),
    (["iip", "--samples", "1000000000000"], "--samples"),
    (["footprint", "--method", "linear", "--samples", "10"], "--samples"),
    (["footprint", "--method", "linear", "--seed", "3"], "--seed"),
    (["footprint", "--method", "linear", "--chunk", "8"], "--chunk"),
    (["footprint", "--method", "linear", "--yes"], "--yes"),
    (["footprint", "--method", "linear", "--resume", "--out", "x"], "--resume"),
    (["footprint", "--samples", "8", "--distributed-timeout", "30"], "--distributed-timeout"),
    (["iip", "--chunk", "10"], "--chunk"),
    (["iip", "--seed", "3"], "--seed"),
    (["iip", "--yes"], "--yes"),
    (["iip", "--overwrite", "--out", "x"], "--overwrite"),
    (["iip", "--samples", "4", "--overwrite"], "--overwrite"),
    (["iip", "--resume", "--out", "x"], "--resume"),
    (["iip", "--samples", "10000000", "--out", "x"], "more than 100,000,000"),  # x 77 cut times
])
def test_options_that_do_nothing_are_refused(argv, needle, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    code, out, err = _run(argv, capsys)
    assert code == 2 and out == ""
    assert needle in _one_error(err) and "Traceback" not in err
    assert not (tmp_path / "x").exists()
