"""One Monte Carlo campaign over several processes or machines, on ``jax.distributed``.

N processes run the same ``rocketjax footprint`` command with ``--num-processes N --process-id I
--coordinator HOST:PORT`` (or ``--distributed``, where ``jax.distributed.initialize`` detects the
cluster: SLURM, Open MPI, ...). ``jax.distributed.initialize`` connects them; process 0 hosts the
coordination service. The campaign's chunks are dealt out rather than one global device mesh:

* process 0 prepares the run as a one-process run does (the chunk size, ``run.json``, the chunk
  store and, with ``--resume``, the chunks already finished) and publishes it as a plan;
* the chunks still to fly are dealt out in turn, the k-th to process k mod N; every process flies
  its own on its local devices with the one-process code. A chunk's values depend only on the
  seed and its index, and every chunk flies as the same fixed blocks of lanes, so where a chunk
  flies changes no bit of it: ``samples.csv`` is byte-identical to a one-process run;
* the other processes send each finished chunk to process 0 through the runtime's key-value store
  (no shared filesystem), at most :data:`WINDOW` chunks ahead of what process 0 has taken, so
  memory stays bounded; process 0 takes the chunks in order, saves each one to its chunk store
  (what ``--resume`` continues from) and writes every file; the others write nothing.

Failures. The runtime aborts a process that loses the coordinator (or that cannot join it) with a
long log, so the command runs the distributed work in a child process and watches it: the user
sees one line (``rocketjax: error: process I of N ...``), the runtime's log goes to a file named
in that line, and the exit status is ``EXIT_PROCESS_LOST`` (5). A process other than 0 first
waits, at most ``--distributed-timeout`` seconds, for the coordinator's port to answer. The other
processes send process 0 a heartbeat through the key-value store every :data:`HEARTBEAT_S`;
process 0 counts one silent for ``--distributed-timeout`` as stopped, saves the chunks that
reached it, tells the others to stop, and stops with one line; the finished chunks stay
resumable. A process that loses process 0 stops as soon as the runtime notices (at once when the
connection breaks, else after the runtime's heartbeat timeout, ``--distributed-timeout``).
"""

from __future__ import annotations

import atexit
import io
import json
import math
import os
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from rocketjax.analysis.runner import Chunk, ChunkStore
from rocketjax.cli.shell import (
    EXIT_BAD_INPUT,
    EXIT_INTERRUPTED,
    EXIT_NOT_CONVERGED,
    EXIT_OK,
    EXIT_PROCESS_LOST,
    EXIT_TERMINATED,
    EXIT_UNREACHABLE,
    CommandResult,
    RunFailed,
    UsageError,
    positive_int,
)

__all__ = [
    "DEFAULT_TIMEOUT_S",
    "WINDOW",
    "Cluster",
    "add_arguments",
    "requested",
    "resolve",
    "in_child",
    "supervise",
    "join",
    "Coordinator",
    "run_worker",
    "chunk_to_bytes",
    "chunk_from_bytes",
]

DEFAULT_TIMEOUT_S = 120.0  # joining, reaching the coordinator, and the runtime's heartbeats
WINDOW = 2  # chunks a process may send ahead of those process 0 has taken
POLL_MS = 500  # process 0 checks the other processes this often while it waits for a chunk
HEARTBEAT_S = 0.5  # the other processes tell process 0 they are alive this often
CHILD_ENV = "ROCKETJAX_DISTRIBUTED_PROCESS"  # the watched child's cluster (JSON)
PHASE = "rocketjax-phase: "  # the child's stage, told to the watching command on stderr
KEY = "rocketjax/"  # prefix of the run's keys in the runtime's key-value store


@dataclass(frozen=True)
class Cluster:
    """Where this process stands in a multi-process run."""

    num_processes: int
    process_id: int
    coordinator: str  # HOST:PORT of process 0's coordination service
    timeout_s: float = DEFAULT_TIMEOUT_S
    local_device_ids: tuple | None = None  # from the cluster's detection (GPUs), else None

    def name(self) -> str:
        return f"process {self.process_id} of {self.num_processes}"


def add_arguments(p) -> None:
    """The multi-process options of ``rocketjax footprint`` (an argument group of parser ``p``)."""
    g = p.add_argument_group(
        "more than one process or machine",
        "N processes share one campaign over jax.distributed: each flies its share of the chunks "
        "on its local devices, process 0 gathers them and writes every file (the others write "
        "nothing; no shared filesystem needed); samples.csv is byte-identical to a one-process "
        "run. Exit status 5 when a process stops or the coordinator is out of reach.")
    g.add_argument("--num-processes", metavar="N", type=positive_int("--num-processes"),
                   default=None, help="processes sharing the campaign")
    g.add_argument("--process-id", metavar="I", type=int, default=None,
                   help="this process, 0 <= I < N (process 0 runs the coordinator and writes "
                        "the files)")
    g.add_argument("--coordinator", metavar="HOST:PORT", default=None,
                   help="process 0's address, the same for every process (process 0 listens on "
                        "PORT)")
    g.add_argument("--distributed", action="store_true",
                   help="take N, I and the coordinator from the cluster "
                        "(jax.distributed.initialize's detection: SLURM, Open MPI, ...)")
    g.add_argument("--distributed-timeout", metavar="S", type=float, default=None,
                   help="seconds to wait for every process to join (and for the coordinator to "
                        "answer); a process silent this long counts as stopped (default: "
                        f"{DEFAULT_TIMEOUT_S:g})")


def requested(args) -> bool:
    """Whether the command line asks for a multi-process run."""
    return bool(getattr(args, "distributed", False)
                or getattr(args, "num_processes", None) is not None
                or getattr(args, "process_id", None) is not None
                or getattr(args, "coordinator", None) is not None)


def in_child() -> bool:
    """Whether this process is the watched child that does the distributed work."""
    return bool(os.environ.get(CHILD_ENV))


def _host_port(text: str) -> tuple[str, int]:
    host, sep, port = str(text).rpartition(":")
    if not sep or not host or not port.isdigit() or not 0 < int(port) < 65536:
        raise UsageError(f"--coordinator must be HOST:PORT, got {text!r}")
    return host.strip("[]"), int(port)


def resolve(args) -> Cluster:
    """The cluster of the command line (bad input: a one-line ``UsageError``)."""
    given = getattr(args, "distributed_timeout", None)
    timeout = DEFAULT_TIMEOUT_S if given is None else float(given)
    if not (math.isfinite(timeout) and timeout > 0):
        raise UsageError(f"--distributed-timeout must be positive, got {args.distributed_timeout}")
    if getattr(args, "method", "mc") == "linear":
        raise UsageError("--method linear flies no Monte Carlo samples to share between processes")
    n, i, addr, ids = args.num_processes, args.process_id, args.coordinator, None
    if args.distributed:
        if None in (n, i, addr):
            from jax._src.clusters import ClusterEnv

            addr, n, i, ids = ClusterEnv.auto_detect_unset_distributed_params(
                addr, n, i, None, None, int(timeout))
        if None in (n, i, addr):
            raise UsageError("--distributed: no cluster detected (SLURM, Open MPI, ...); give "
                             "--num-processes N --process-id I --coordinator HOST:PORT")
    else:
        missing = [o for o, v in (("--num-processes", n), ("--process-id", i),
                                  ("--coordinator", addr)) if v is None]
        if missing:
            raise UsageError(f"a multi-process run needs {', '.join(missing)} too (or "
                             "--distributed on a cluster)")
    n, i = int(n), int(i)
    if not 0 <= i < n:
        raise UsageError(f"--process-id must be in [0, {n}) for --num-processes {n}, got {i}")
    _host_port(addr)
    return Cluster(n, i, str(addr), timeout, tuple(int(d) for d in ids) if ids else None)


# ---------------------------------------------------------------------------------------------
# The watching command: one line for whatever happens to the child
# ---------------------------------------------------------------------------------------------


def _wait_reachable(cl: Cluster) -> None:
    """Wait until the coordinator's port accepts a connection (at most ``timeout_s``)."""
    host, port = _host_port(cl.coordinator)
    deadline = time.monotonic() + cl.timeout_s
    reason = "no answer"
    while True:
        left = deadline - time.monotonic()
        try:
            with socket.create_connection((host, port), timeout=max(0.1, min(2.0, left))):
                return
        except OSError as e:
            reason = e.strerror or type(e).__name__
        if time.monotonic() + 0.25 >= deadline:
            raise RunFailed(f"{cl.name()}: cannot reach the coordinator {cl.coordinator} within "
                            f"{cl.timeout_s:g} s ({reason.lower()}): is process 0 running?")
        time.sleep(0.25)


def _die_with_parent() -> None:  # pragma: no cover - runs in the child before exec
    """The child dies with the watching command (Linux), so no orphan flies on."""
    try:
        import ctypes

        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG
    except Exception:
        pass


_OWN_CODES = (EXIT_OK, EXIT_BAD_INPUT, EXIT_UNREACHABLE, EXIT_NOT_CONVERGED, EXIT_PROCESS_LOST,
              EXIT_INTERRUPTED, EXIT_TERMINATED)


def _failure_line(cl: Cluster, phase: str, rc: int, args) -> str:
    how = f"signal {-rc}" if rc < 0 else f"exit status {rc}"
    if phase in ("starting", "connecting"):
        if cl.process_id == 0:
            return (f"{cl.name()}: not every process joined at {cl.coordinator} within "
                    f"{cl.timeout_s:g} s (start all {cl.num_processes} with the same "
                    "--num-processes and --coordinator)")
        return (f"{cl.name()}: could not join the run at {cl.coordinator} within "
                f"{cl.timeout_s:g} s (is process 0 running with --num-processes "
                f"{cl.num_processes}?)")
    aborted = rc in (-signal.SIGABRT, 128 + signal.SIGABRT)  # the runtime's abort
    if cl.process_id and aborted:
        return (f"{cl.name()}: lost the coordinator at {cl.coordinator} (process 0 stopped or "
                "cannot be reached)")
    if aborted:
        text = f"{cl.name()}: the distributed runtime stopped the run ({how})"
    else:
        text = f"{cl.name()}: stopped unexpectedly ({how})"
    if cl.process_id:
        return text
    if getattr(args, "out", None) is not None:
        text += (f"; the finished chunks stay in {Path(args.out) / 'chunks'}: run the same "
                 "command with --resume")
    return text


def _json_report(text: str):
    """(the JSON document on a child's stdout, whatever else was there): the document is the
    one that starts at the start of a line, or at a "{" that ends one (after text written without
    a newline); (None, text) when there is none."""
    dec = json.JSONDecoder()
    starts = [0] + [i + 1 for i, ch in enumerate(text) if ch == "\n"]
    starts += [i for i in range(len(text) - 1) if text[i] == "{" and text[i + 1] == "\n"]
    for i in starts:
        if text[i:i + 1] in ("{", "["):
            try:
                doc, end = dec.raw_decode(text, i)
            except ValueError:
                continue
            return doc, (text[:i] + text[end:]).strip()
    return None, text


def supervise(args, cl: Cluster) -> CommandResult:
    """Run this process's share in a watched child (``python -m rocketjax`` with the same
    arguments) and turn whatever becomes of it into one line and an exit status.

    The child's report (stdout) is handed back as the command's; its ``rocketjax:`` lines on
    stderr are passed on, everything else there (the runtime's logs) goes to a file named in the
    failure line. Raises ``RunFailed`` when the child did not succeed."""
    if cl.process_id:
        _wait_reachable(cl)
    env = dict(os.environ)
    env[CHILD_ENV] = json.dumps(asdict(cl))
    log_path = Path(tempfile.gettempdir()) / (f"rocketjax-process{cl.process_id}-"
                                              f"{os.getpid()}.log")
    argv = list(getattr(args, "argv", None) or sys.argv[1:])
    proc = subprocess.Popen([sys.executable, "-m", "rocketjax", *argv], stdin=subprocess.DEVNULL,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=env,
                            preexec_fn=_die_with_parent if sys.platform.startswith("linux")
                            else None)
    state = {"phase": "starting", "relay": True}
    out = []

    def pump_stderr():
        with open(log_path, "w", encoding="utf-8", errors="replace") as log:
            for raw in proc.stderr:
                line = raw.decode("utf-8", errors="replace")
                if line.startswith(PHASE):
                    state["phase"] = line[len(PHASE):].strip()
                elif line.startswith("rocketjax: "):
                    if state["relay"]:
                        sys.stderr.write(line)
                        sys.stderr.flush()
                else:
                    log.write(line)
                    log.flush()

    def pump_stdout():
        out.append(proc.stdout.read().decode("utf-8", errors="replace"))

    threads = [threading.Thread(target=f, daemon=True) for f in (pump_stderr, pump_stdout)]
    for t in threads:
        t.start()
    try:
        rc = proc.wait()
    except KeyboardInterrupt as e:  # Ctrl-C or SIGTERM: the child stops too, then this command
        state["relay"] = False
        sig = signal.SIGINT if type(e) is KeyboardInterrupt else signal.SIGTERM
        try:  # Ctrl-C reached the child too (one process group); SIGTERM is passed on
            proc.wait(timeout=3 if sig == signal.SIGINT else 0.01)
        except subprocess.TimeoutExpired:
            proc.send_signal(sig)
            try:  # a child inside the runtime's C++ (joining) does not see it: kill it then
                proc.wait(timeout=5)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
        log_path.unlink(missing_ok=True)
        raise
    for t in threads:
        t.join(timeout=10)
    text = out[0] if out else ""
    if rc in _OWN_CODES:  # the child said what happened
        if rc in (EXIT_OK, EXIT_UNREACHABLE, EXIT_NOT_CONVERGED):
            doc, stray = {}, ""
            if getattr(args, "json", False) and text.strip():
                doc, stray = _json_report(text)
            if stray:  # anything else on the child's stdout goes to the log, not the user
                with open(log_path, "a", encoding="utf-8") as log:
                    log.write("\n[stdout]\n" + stray + "\n")
            else:
                log_path.unlink(missing_ok=True)
            if doc is None:
                raise RunFailed(f"process {cl.process_id} of {cl.num_processes}: its report was "
                                f"not a JSON document (the runtime's log: {log_path})",
                                EXIT_PROCESS_LOST)
            return CommandResult(json=doc, text=text, exit_code=rc)
        log_path.unlink(missing_ok=True)
        raise RunFailed("", rc)  # the child printed its own line
    raise RunFailed(_failure_line(cl, state["phase"], rc, args) + f" (the runtime's log: "
                    f"{log_path})")


# ---------------------------------------------------------------------------------------------
# The child: joining, the key-value store, process 0's gathering, the other processes' share
# ---------------------------------------------------------------------------------------------


def _phase(name: str) -> None:
    print(PHASE + name, file=sys.stderr, flush=True)


class _Link:
    """This process's client of the runtime's key-value store."""

    def __init__(self, cl: Cluster, client):
        self.cl, self.client = cl, client
        self.done = False  # process 0: the run ended here as planned (or told the others why not)

    def put(self, key: str, value: bytes | str) -> None:
        if isinstance(value, str):
            value = value.encode()
        self.client.key_value_set_bytes(KEY + key, value)

    def try_get(self, key: str) -> bytes | None:
        try:
            return self.client.key_value_try_get_bytes(KEY + key)
        except Exception:  # not there (NOT_FOUND)
            return None

    def delete(self, key: str) -> None:
        try:
            self.client.key_value_delete(KEY + key)
        except Exception:
            pass

    def wait(self, key: str, check) -> bytes:
        """The value of ``key`` once it is set; ``check()`` runs between polls (it raises to
        stop waiting)."""
        while True:
            try:
                return self.client.blocking_key_value_get_bytes(KEY + key, POLL_MS)
            except Exception:  # not yet (DEADLINE_EXCEEDED)
                pass
            check()

    def dir(self, key: str) -> list:
        try:
            return list(self.client.key_value_dir_get_bytes(KEY + key))
        except Exception:
            return []


def _stdout_for_the_report_only() -> None:
    """Keep this process's stdout for the command's report: the runtime's C++ code writes to file
    descriptor 1 directly (the CPU collectives' Gloo prints "[Gloo] Rank 0 is connected to 1 peer
    ranks ..." as the processes connect), so descriptor 1 becomes a copy of stderr, whose lines
    the watching command sends to the runtime's log, and ``sys.stdout`` writes to a duplicate of
    the original stdout, which only the report reaches."""
    sys.stdout.flush()
    report = os.dup(1)
    os.dup2(2, 1)
    sys.stdout = open(report, "w", encoding=sys.stdout.encoding or "utf-8",
                      errors=sys.stdout.errors or "strict", closefd=True)


def join(args) -> tuple[Cluster, _Link]:
    """Join the run (in the watched child): ``jax.distributed.initialize`` with the cluster the
    watching command resolved. Call it before the first JAX computation. From then on only the
    report reaches this process's stdout (:func:`_stdout_for_the_report_only`)."""
    import jax

    _stdout_for_the_report_only()
    cl = Cluster(**json.loads(os.environ[CHILD_ENV]))
    cl = Cluster(cl.num_processes, cl.process_id, cl.coordinator, cl.timeout_s,
                 tuple(cl.local_device_ids) if cl.local_device_ids else None)
    _phase("connecting")
    try:  # process 0 outlives a process that stops (and the other way round it cannot)
        jax.config.update("jax_enable_recoverability", True)
    except Exception:  # pragma: no cover - a JAX without the option
        pass
    timeout = max(1, int(math.ceil(cl.timeout_s)))
    try:
        jax.distributed.initialize(
            cl.coordinator, cl.num_processes, cl.process_id,
            local_device_ids=list(cl.local_device_ids) if cl.local_device_ids else None,
            cluster_detection_method="deactivate", initialization_timeout=timeout,
            heartbeat_timeout_seconds=timeout, shutdown_timeout_seconds=min(timeout, 30))
    except RuntimeError as e:
        raise RunFailed(f"{cl.name()}: jax.distributed did not start: "
                        f"{str(e).splitlines()[0] if str(e) else type(e).__name__}") from None
    jax.devices()  # the backend starts on every process together (they exchange topologies)
    _phase("running")
    from jax._src.distributed import global_state

    link = _Link(cl, global_state.client)
    if cl.process_id == 0:
        atexit.register(_abort_unless_done, link)  # runs before JAX's own shutdown
    return cl, link


def _abort_unless_done(link: _Link) -> None:
    """At process 0's exit before the end of the run (bad input, an error, an interrupt): tell
    the others, so that they stop with that line rather than by losing the coordinator."""
    if link.done:
        return
    try:
        link.put("abort", "process 0 stopped before the run was complete (its own output says "
                          "why)")
        time.sleep(2 * HEARTBEAT_S + POLL_MS / 1000)
    except Exception:
        pass


def chunk_to_bytes(ch: Chunk) -> bytes:
    """A finished chunk as bytes (``np.savez``: its index, range, inputs and outputs)."""
    buf = io.BytesIO()
    arrays = {"index": np.int64(ch.index), "start": np.int64(ch.start),
              "count": np.int64(ch.count)}
    arrays.update({"in_" + k: np.asarray(v) for k, v in ch.inputs.items()})
    arrays.update({"out_" + k: np.asarray(v) for k, v in ch.outputs.items()})
    np.savez(buf, **arrays)
    return buf.getvalue()


def chunk_from_bytes(data: bytes, names) -> Chunk:
    """The chunk of :func:`chunk_to_bytes` (every output it holds: each body's too)."""
    with np.load(io.BytesIO(data), allow_pickle=False) as z:
        outputs = {k[len("out_"):]: z[k] for k in z.files if k.startswith("out_")}
        return Chunk(int(z["index"]), int(z["start"]), int(z["count"]),
                     {k: z["in_" + k] for k in names}, outputs)


def _deal(n_chunks: int, done, num_processes: int) -> dict:
    """Chunk index -> the process that flies it: the chunks not ``done``, dealt out in turn."""
    done = set(done)
    todo = [i for i in range(n_chunks) if i not in done]
    return {i: k % num_processes for k, i in enumerate(todo)}


def _plan_of(scenario, n, seed, chunk, method, done, check="estimate") -> dict:
    from rocketjax.scenario.loader import scenario_hash

    return {"n_samples": int(n), "seed": int(seed), "chunk": int(chunk), "method": method,
            "check": check,
            "scenario_sha256": scenario_hash(scenario), "done": sorted(int(i) for i in done)}


class Coordinator:
    """Process 0's side: publishes the plan, takes every other process's chunks in order (the
    ``remote`` of ``runner.run_batches``), stops the run with one line when a process stops."""

    def __init__(self, cl: Cluster, link: _Link, scenario, n: int, seed: int, chunk: int,
                 method: str, names, store: ChunkStore | None, out: Path | None,
                 check: str = "estimate"):
        self.cl, self.link, self.store, self.out = cl, link, store, out
        self.names = tuple(names)
        self.n, self.chunk = int(n), int(chunk)
        n_chunks = -(-self.n // self.chunk)
        done = [] if store is None else [
            i for i in range(n_chunks)
            if store.has(i, i * self.chunk, min(self.chunk, self.n - i * self.chunk), self.names)]
        self.owner = _deal(n_chunks, done, cl.num_processes)
        self.taken = set()
        self.beats = {}  # process -> (its last heartbeat, when it changed here)
        link.put("plan", json.dumps(_plan_of(scenario, n, seed, chunk, method, done, check)))

    def __call__(self, index: int, start: int, count: int) -> Chunk | None:
        """Chunk ``index`` from the process that flew it (None: this process flies it)."""
        who = self.owner.get(index, 0)
        if who == 0:
            return None
        key = f"chunk/{index}"
        ch = chunk_from_bytes(self.link.wait(key, lambda: self._check(who, index)), self.names)
        self.link.delete(key)
        self.link.put(f"ack/{index}", b"1")
        self.taken.add(index)
        return ch

    def _check(self, who: int, index: int) -> None:
        for _key, value in self.link.dir("error/"):
            self._stop(value.decode(errors="replace"), EXIT_BAD_INPUT)
        now = time.monotonic()
        beat = self.link.try_get(f"alive/{who}")
        last = self.beats.get(who)
        if last is None or last[0] != beat:
            self.beats[who] = (beat, now)
        elif now - last[1] > self.cl.timeout_s and self.link.try_get(f"chunk/{index}") is None:
            self._stop(f"process {who} of {self.cl.num_processes} stopped (silent for "
                       f"{now - last[1]:.0f} s) before it sent chunk {index}")

    def _stop(self, reason: str, code: int = EXIT_PROCESS_LOST):
        """Save the chunks that reached this process, tell the others to stop, raise."""
        saved = 0
        if self.store is not None:
            for i, who in self.owner.items():
                if who and i not in self.taken:
                    data = self.link.try_get(f"chunk/{i}")
                    if data is not None:
                        self.store.save(chunk_from_bytes(data, self.names))
                        saved += 1
        self.link.put("abort", f"process 0 stopped the run: {reason}")
        self.link.done = True
        time.sleep(2 * HEARTBEAT_S)  # the others see it between their chunks
        text = reason
        if self.store is not None:
            n_done = len(list(self.store.dir.glob("chunk_*.npz")))
            text += (f"; {n_done} finished chunk(s) stay in {self.store.dir}: run the same command "
                     "with --resume")
        raise RunFailed(text, code)

    def finish(self) -> None:
        """Every chunk is in: let the other processes go, and wait (briefly) until they have."""
        self.link.put("finished", b"1")
        self.link.done = True
        deadline = time.monotonic() + min(30.0, self.cl.timeout_s)
        for i in range(1, self.cl.num_processes):
            while self.link.try_get(f"bye/{i}") is None and time.monotonic() < deadline:
                time.sleep(0.05)
        time.sleep(0.5)  # their runtime clients disconnect before this process's service stops


def run_worker(scenario, args, cl: Cluster, link: _Link) -> CommandResult:
    """A process other than 0: fly its share of the plan's chunks and send them to process 0.
    Writes no file. Returns its own small report (``process_id``, ``n_flown`` ...)."""
    import jax

    from rocketjax.analysis.runner import RunStats, run_samples

    t0 = time.perf_counter()

    def check():
        reason = link.try_get("abort")
        if reason is not None:
            raise RunFailed(f"{cl.name()}: {reason.decode(errors='replace')}")

    plan = json.loads(link.wait("plan", check))
    mine = _plan_of(scenario, args.samples, args.seed, plan["chunk"], args.method, plan["done"],
                    getattr(args, "check", "estimate"))
    for key, opt in (("n_samples", "--samples"), ("seed", "--seed"), ("method", "--method"),
                     ("check", "--check")):
        if mine[key] != plan[key]:
            msg = f"{cl.name()}: {opt} {mine[key]} differs from process 0's ({opt} {plan[key]})"
            link.put(f"error/{cl.process_id}", msg)
            raise UsageError(msg)
    if mine["scenario_sha256"] != plan["scenario_sha256"]:
        msg = f"{cl.name()}: the scenario {scenario.source} differs from process 0's"
        link.put(f"error/{cl.process_id}", msg)
        raise UsageError(msg)
    n, chunk = int(plan["n_samples"]), int(plan["chunk"])
    owner = _deal(-(-n // chunk), plan["done"], cl.num_processes)
    share = [i for i, who in owner.items() if who == cl.process_id]
    stats = RunStats()
    devices = jax.local_devices()
    beating = threading.Event()

    def heartbeat():  # process 0 counts a process silent for timeout_s as stopped
        k = 0
        while not beating.wait(HEARTBEAT_S):
            k += 1
            try:
                link.put(f"alive/{cl.process_id}", str(k))
            except Exception:
                return

    beat = threading.Thread(target=heartbeat, daemon=True)
    beat.start()
    chunks = run_samples(scenario, n, int(plan["seed"]), chunk, store=None, progress=False,
                         check=plan.get("check", "estimate"),
                         stats=stats, devices=devices, indices=share)
    try:
        for k, ch in enumerate(chunks):
            if k >= WINDOW:  # at most WINDOW chunks ahead of process 0
                link.wait(f"ack/{share[k - WINDOW]}", check)
                link.delete(f"ack/{share[k - WINDOW]}")
            check()
            link.put(f"chunk/{ch.index}", chunk_to_bytes(ch))
        link.wait("finished", check)
    finally:
        beating.set()
        beat.join()
    link.put(f"bye/{cl.process_id}", b"1")
    jax.distributed.shutdown()  # while process 0 waits for it
    doc = {"process_id": cl.process_id, "num_processes": cl.num_processes,
           "n_chunks": len(share), "n_flown": stats.n_flown, "n_devices": len(devices),
           "flights_per_s": stats.flights_per_s, "compile_s": stats.compile_s,
           "elapsed_s": time.perf_counter() - t0}
    text = (f"rocketjax footprint: {cl.name()} flew {len(share)} chunk(s), {stats.n_flown:,} "
            f"samples on {len(devices)} device(s); process 0 writes the results\n")
    return CommandResult(json=doc, text=text)

