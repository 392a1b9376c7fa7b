"""Multi-process footprints (rocketjax.cli.distributed): two processes on this machine (CPU).

Every run is a real pair of ``rocketjax footprint`` processes joined by ``jax.distributed`` on a
free localhost port, on a coarse accepted [solver] so that the module stays lean.
"""

import json
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from rocketjax.analysis.runner import OUTPUT_FIELDS, Chunk
from rocketjax.cli.distributed import Cluster, _deal, chunk_from_bytes, chunk_to_bytes

REPO = Path(__file__).resolve().parents[1]
SMALL_SOLVER = "[solver]\npowered_steps = 100\ncoast_step_s = 4.0\n"
CHUNK = 1024
N = 16 * CHUNK  # 16 chunks: long enough to stop a run part-way
LOGS = {}  # the folder the runs' failure logs go to (TMPDIR), set by the scen fixture


def _env():
    env = {k: v for k, v in os.environ.items()
           if not k.startswith(("SLURM_", "OMPI_", "PMI_", "JAX_COORDINATOR"))}
    env["ROCKETJAX_CPU_DEVICES"] = "1"
    # one device per process: an XLA_FLAGS device count left by an in-process command line run
    # of another test (configure_cpu writes it for child processes) would win over the above
    env.pop("XLA_FLAGS", None)
    if "dir" in LOGS:
        env["TMPDIR"] = str(LOGS["dir"])
    return env


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _cmd(scen, out, *extra):
    return [sys.executable, "-m", "rocketjax", "footprint", str(scen), "--samples", str(N),
            "--chunk", str(CHUNK), "--seed", "7", "--out", str(out), *map(str, extra)]


def _start(scen, out, pid, port, *extra, timeout_s=20):
    return subprocess.Popen(
        _cmd(scen, out, "--num-processes", 2, "--process-id", pid, "--coordinator",
             f"localhost:{port}", "--distributed-timeout", timeout_s, *extra),
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=REPO, env=_env())


def _pair(scen, out, *extra):
    port = _free_port()
    procs = [_start(scen, out if pid == 0 else out.parent / f"{out.name}_w", pid, port, *extra)
             for pid in (0, 1)]
    got = [p.communicate(timeout=300) for p in procs]
    return [(p.returncode, *g) for p, g in zip(procs, got)]


def _wait_chunks(out: Path, k: int, deadline_s: float = 120.0):
    t_end = time.time() + deadline_s
    while time.time() < t_end:
        if len(list((out / "chunks").glob("chunk_*.npz"))) >= k:
            return
        time.sleep(0.02)
    raise AssertionError(f"fewer than {k} chunk files in {out} after {deadline_s} s")


def _one_line(err: str) -> str:
    """The one error line of stderr, where every line is the command's own (progress lines
    aside, no runtime log, no traceback)."""
    lines = [ln for ln in err.splitlines() if ln.strip()]
    errors = [ln for ln in lines if ln.startswith("rocketjax: error: ")]
    assert len(errors) == 1 and all(ln.startswith("rocketjax: ") for ln in lines), err
    return errors[0]


@pytest.fixture(scope="module")
def scen(tmp_path_factory):
    p = tmp_path_factory.mktemp("dist") / "small.toml"
    p.write_text(SMALL_SOLVER)
    LOGS["dir"] = tmp_path_factory.mktemp("logs")
    return p


@pytest.fixture(scope="module")
def reference(scen, tmp_path_factory):
    """samples.csv of a one-process run of the same N and seed."""
    out = tmp_path_factory.mktemp("dist") / "one"
    r = subprocess.run(_cmd(scen, out), capture_output=True, text=True, cwd=REPO, env=_env(),
                       timeout=300)
    assert r.returncode == 0, r.stderr
    return (out / "samples.csv").read_bytes()


def test_chunk_bytes_round_trip():
    rng = np.random.default_rng(1)
    ch = Chunk(3, 3072, 5, {"cd": rng.random(5), "azimuth_deg": rng.random(5)},
               {k: (rng.integers(0, 9, 5).astype(np.int32) if k == "status" else rng.random(5))
                for k in OUTPUT_FIELDS})
    back = chunk_from_bytes(chunk_to_bytes(ch), ("cd", "azimuth_deg"))
    assert (back.index, back.start, back.count) == (3, 3072, 5)
    for d, e in ((back.inputs, ch.inputs), (back.outputs, ch.outputs)):
        for k in e:
            assert d[k].dtype == e[k].dtype and d[k].tobytes() == e[k].tobytes()


def test_chunks_dealt_out_in_turn_skipping_finished_ones():
    assert _deal(7, [], 3) == {0: 0, 1: 1, 2: 2, 3: 0, 4: 1, 5: 2, 6: 0}
    assert _deal(6, [0, 3, 4], 2) == {1: 0, 2: 1, 5: 0}
    assert Cluster(4, 2, "h:1").name() == "process 2 of 4"


def test_two_processes_byte_identical_to_one(scen, reference, tmp_path):
    out = tmp_path / "two"
    (rc0, o0, e0), (rc1, o1, e1) = _pair(scen, out, "--json")
    assert rc0 == 0 and rc1 == 0, e0 + e1
    assert (out / "samples.csv").read_bytes() == reference
    doc, worker = json.loads(o0), json.loads(o1)
    assert doc["n_processes"] == 2 and doc["n_devices"] == 2
    assert worker["n_flown"] == 8 * CHUNK and doc["n_flown"] == 8 * CHUNK  # dealt in turn
    assert not (tmp_path / "two_w").exists() or not any((tmp_path / "two_w").rglob("*.*"))
    assert "Traceback" not in e0 + e1 and "rocketjax-phase" not in e0 + e1


# three pairs of runs and a silent process's timeout: about a minute (run in CI: it is the
# multi-process resume and failure test)
def test_stopped_processes_stop_the_others_and_the_run_resumes(scen, reference, tmp_path):
    out = tmp_path / "killed"
    # 1. process 0 dies: process 1 stops with one line, in bounded time
    port = _free_port()
    p0 = _start(scen, out, 0, port, timeout_s=15)
    p1 = _start(scen, tmp_path / "w", 1, port, timeout_s=15)
    _wait_chunks(out, 1)
    p0.send_signal(signal.SIGKILL)  # its child dies with it
    t0 = time.time()
    _, err = p1.communicate(timeout=60)
    assert p1.returncode == 5 and time.time() - t0 < 45
    assert "process 1 of 2: lost the coordinator" in _one_line(err)
    p0.communicate()
    first = len(list((out / "chunks").glob("chunk_*.npz")))
    assert 1 <= first < 16
    # 2. resumed, then process 1 dies: process 0 stops with one line, keeps what reached it
    port = _free_port()
    p0 = _start(scen, out, 0, port, "--resume", timeout_s=15)
    p1 = _start(scen, tmp_path / "w", 1, port, "--resume", timeout_s=15)
    _wait_chunks(out, first + 2)
    p1.send_signal(signal.SIGKILL)
    t0 = time.time()
    _, err = p0.communicate(timeout=60)
    assert p0.returncode == 5 and time.time() - t0 < 45
    line = _one_line(err)
    assert "process 1 of 2 stopped" in line and "--resume" in line
    p1.communicate()
    second = len(list((out / "chunks").glob("chunk_*.npz")))
    assert first + 2 <= second < 16
    assert not json.loads((out / "run.json").read_text())["complete"]
    # 3. resumed again: complete, byte-identical to the one-process run
    port = _free_port()
    p0 = _start(scen, out, 0, port, "--resume", "--json")
    p1 = _start(scen, tmp_path / "w", 1, port, "--resume")
    o0, e0 = p0.communicate(timeout=300)
    _, e1 = p1.communicate(timeout=300)
    assert p0.returncode == 0 and p1.returncode == 0, e0 + e1
    assert json.loads(o0)["n_resumed"] == second * CHUNK
    assert (out / "samples.csv").read_bytes() == reference


def test_coordinator_out_of_reach_one_line_in_bounded_time(scen, tmp_path):
    t0 = time.time()
    r = subprocess.run(_cmd(scen, tmp_path / "w", "--num-processes", 2, "--process-id", 1,
                            "--coordinator", f"localhost:{_free_port()}",
                            "--distributed-timeout", 2),
                       capture_output=True, text=True, cwd=REPO, env=_env(), timeout=120)
    assert r.returncode == 5 and time.time() - t0 < 60
    assert "cannot reach the coordinator" in _one_line(r.stderr)


def test_process_zero_alone_one_line_in_bounded_time(scen, tmp_path):
    t0 = time.time()
    r = subprocess.run(_cmd(scen, tmp_path / "lone", "--num-processes", 2, "--process-id", 0,
                            "--coordinator", f"localhost:{_free_port()}",
                            "--distributed-timeout", 2),
                       capture_output=True, text=True, cwd=REPO, env=_env(), timeout=120)
    assert r.returncode == 5 and time.time() - t0 < 60
    line = _one_line(r.stderr)
    assert "not every process joined" in line
    log = Path(line.rsplit("the runtime's log: ", 1)[1].rstrip(")"))
    assert log.parent == LOGS["dir"] and log.read_text().strip()  # the runtime's own words
    assert not (tmp_path / "lone").exists()  # nothing written


@pytest.mark.parametrize("extra, needle", [
    (["--num-processes", "2", "--process-id", "2", "--coordinator", "h:1"], "--process-id"),
    (["--num-processes", "2"], "--process-id"),
    (["--num-processes", "2", "--process-id", "1", "--coordinator", "nohost"], "--coordinator"),
    (["--distributed"], "no cluster detected"),
    (["--num-processes", "2", "--process-id", "0", "--coordinator", "h:1", "--method",
      "linear"], "--method linear"),
])
def test_bad_multi_process_options(extra, needle, monkeypatch, capsys):
    from rocketjax.cli import main

    for k in list(os.environ):
        if k.startswith(("SLURM_", "OMPI_", "PMI_")):
            monkeypatch.delenv(k)
    assert main(["footprint", "--samples", "10", *extra]) == 2
    assert needle in _one_line(capsys.readouterr().err)


def test_processes_with_other_arguments_stop_with_one_line(scen, tmp_path):
    port = _free_port()
    p0 = _start(scen, tmp_path / "a", 0, port)
    p1 = _start(scen, tmp_path / "b", 1, port, "--seed", 8)  # the last --seed counts
    _, e1 = p1.communicate(timeout=120)
    _, e0 = p0.communicate(timeout=120)
    assert p1.returncode == 2 and p0.returncode == 2, e0 + e1
    for err in (e0, e1):
        assert "process 1 of 2: --seed 8 differs from process 0's (--seed 7)" in _one_line(err)


def test_process_zero_refusing_its_input_stops_the_others_with_one_line(scen, tmp_path):
    port = _free_port()
    p0 = _start(scen, tmp_path / "empty", 0, port, "--resume")  # nothing there to resume
    p1 = _start(scen, tmp_path / "w", 1, port)
    _, e0 = p0.communicate(timeout=120)
    _, e1 = p1.communicate(timeout=120)
    assert p0.returncode == 2 and "--resume: no run to resume" in _one_line(e0)
    assert p1.returncode == 5
    assert "process 1 of 2: process 0 stopped before the run was complete" in _one_line(e1)


def test_child_report_is_found_among_other_output():
    """The supervisor takes the JSON document that starts a line of the child's stdout and
    sends anything else there to the log (a stray line must not lose a finished run)."""
    from rocketjax.cli.distributed import _json_report

    assert _json_report('{"a": 1}\n') == ({"a": 1}, "")
    doc, stray = _json_report('a stray line\n{"a": [1,\n 2]}\n')
    assert doc == {"a": [1, 2]} and stray == "a stray line"
    assert _json_report('[progress]{\n "a": 2}')[0] == {"a": 2}
    assert _json_report("no document")[0] is None


@pytest.mark.slow  # 16 s; CI keeps the other multi-process tests
def test_text_report_alone_on_stdout_with_several_devices_per_process(scen, tmp_path):
    """Two devices per process start the runtime's CPU collectives (Gloo), whose C++ code writes
    "[Gloo] Rank 0 is connected ..." to the process's stdout file descriptor: stdout must hold
    the report alone (the runtime's lines go to its log)."""
    env = _env()
    env["ROCKETJAX_CPU_DEVICES"] = "2"
    port = _free_port()
    procs = [subprocess.Popen(
        [sys.executable, "-m", "rocketjax", "footprint", str(scen), "--samples", str(2 * CHUNK),
         "--chunk", str(CHUNK), "--num-processes", "2", "--process-id", str(pid),
         "--coordinator", f"localhost:{port}", "--distributed-timeout", "60"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=REPO, env=env)
        for pid in (0, 1)]
    (o0, e0), (o1, e1) = [p.communicate(timeout=300) for p in procs]
    assert procs[0].returncode == 0 and procs[1].returncode == 0, e0 + e1
    assert "Gloo" not in o0 + o1 and "Gloo" not in e0 + e1
    assert o0.startswith("Landing footprint: ")
    assert all(ln.startswith(("Landing footprint: ", "  ")) for ln in o0.splitlines()), o0
    assert o1.splitlines() == [o1.strip()] and o1.startswith("rocketjax footprint: process 1 of 2")
    assert "on 2 device(s)" in o1
