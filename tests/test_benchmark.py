"""studies/benchmark.py: the worker environment sets exactly the XLA host device count asked for."""

import importlib.util
import sys
from pathlib import Path

STUDIES = Path(__file__).resolve().parents[1] / "studies"


def _benchmark():
    if "rj_benchmark" not in sys.modules:
        spec = importlib.util.spec_from_file_location("rj_benchmark", STUDIES / "benchmark.py")
        mod = importlib.util.module_from_spec(spec)
        sys.modules["rj_benchmark"] = mod
        spec.loader.exec_module(mod)
    return sys.modules["rj_benchmark"]


def test_worker_env_device_count():
    b = _benchmark()
    flag = "--xla_force_host_platform_device_count"
    env = b.worker_env(1, {"XLA_FLAGS": f"{flag}=8", "HOME": "/h"})
    assert "XLA_FLAGS" not in env and env["HOME"] == "/h" and env["ROCKETJAX_CPU_DEVICES"] == "1"
    env = b.worker_env(1, {"XLA_FLAGS": f"--xla_cpu_foo=1 {flag}=8"})
    assert env["XLA_FLAGS"] == "--xla_cpu_foo=1"
    env = b.worker_env(2, {"XLA_FLAGS": f"{flag}=8 --xla_cpu_foo=1"})
    assert env["XLA_FLAGS"] == f"--xla_cpu_foo=1 {flag}=2"
    assert env["ROCKETJAX_CPU_DEVICES"] == "2"
    assert b.worker_env(3, {})["XLA_FLAGS"] == f"{flag}=3"


def test_elevations_share_prefix():
    b = _benchmark()
    assert (b.elevations(10)[:5] == b.elevations(5)).all()
