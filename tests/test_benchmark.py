"""studies/benchmark.py: the worker environment sets exactly the XLA host device count asked for."""

import importlib.util
import sys
from pathlib import Path

STUDIES = Path(__file__).resolve().parents[1] / "studies"


def _study(name):
    """The study script studies/NAME.py, imported once as the module rj_NAME."""
    key = f"rj_{name}"
    if key not in sys.modules:
        spec = importlib.util.spec_from_file_location(key, STUDIES / f"{name}.py")
        mod = importlib.util.module_from_spec(spec)
        sys.modules[key] = mod
        spec.loader.exec_module(mod)
    return sys.modules[key]


def _benchmark():
    return _study("benchmark")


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


def test_speed_study_scenarios_are_valid_and_render():
    """studies/speed.py: every physics variant is a valid scenario with the section it names, and
    the report renders from a result of the shape its workers write."""
    from rocketjax import scenario_from_dict

    s = _study("speed")
    models = {name: scenario_from_dict(d).solver.model for name, d in s.variants().items()}
    assert models["seed"] == scenario_from_dict({}).solver.model
    assert models["seed, wgs84"].earth == "wgs84"
    assert models["seed, ussa1976 + cd(Mach)"].atmosphere == "ussa1976"
    run = {"n": 10, "mean_steps": 2.0, "wall_s": 1.0, "flights_per_s": 10.0, "ns_per_step": 5e7}
    side = {"runs": {"footprint": run}, "n_devices": 2, "all_flights_per_s": [10.0],
            "nominal_steps": 2, "nominal_landing_error_m": 1.0}
    res = {"n": 10, "reps": 1, "loadavg_start": (0.0,), "loadavg_end": (0.0,), "commit_rev": "abc",
           "commit": {"now": side, "then": side, "pair_ratios": [1.5, 0.9, 1.2]},
           "total_s": 1.0,
           "small": {"runs": {"1000": run, "100000": run}},
           "jacobian": {"runs": {"forward": run, "batch_jacobian": run}},
           "physics": {"runs": {name: run for name in s.variants()}, "n_devices": 2}}
    md = s.render(res)
    assert "1.00x" in md and "Per-flight rate of 1,000 over 100,000: 1.00" in md
    assert "interleaved pairs 1.50, 0.90, 1.20 (median 1.20x)" in md
    assert "one pinned core" not in md
    # --physics-only, with the pinned rows: the sounding rocket's wind row at twice the cost
    slow = dict(run, flights_per_s=5.0, ns_per_step=1e8)
    runs = {name: (slow if name == "sounding rocket, 50-level wind" else run)
            for name in s.variants()}
    only = {k: res[k] for k in ("n", "reps", "loadavg_start", "loadavg_end", "total_s")}
    only.update(commit="c30f753", physics={"runs": runs, "n_devices": 2},
                physics_pinned={"runs": runs, "n_devices": 1})
    md = s.render(only)
    assert "against an earlier commit" not in md and md.count("one pinned core") == 1
    row = "| sounding rocket, 50-level wind | 5 | 2.0 | 100000000.0 | 2.00x | 2.00x |"
    assert md.count(row) == 2


def test_scipy_rows_run():
    """The SciPy rows of benchmark.py (the reference path in a loop, and its integration alone)
    run against the reference path's current signatures, on two flights."""
    bench = _benchmark()
    import rocketjax as rj
    from rocketjax.reference.flight import reference_flight

    base = rj.default_scenario().params()
    ref = reference_flight(base, rtol=1e-13)
    out = bench.bench_scipy(base, ref, 2, 1)
    assert out["nominal_landing_error_m"] <= bench.LANDING_TOL_M
    assert out["all_landed"] and out["flights_per_s"] > 0
    assert out["integrate_only"]["flights_per_s"] > 0


def test_benchmark_physics_rows_render():
    """benchmark.py's physics section: speed.py's table of its pinned worker's runs."""
    b, s = _benchmark(), _study("speed")
    run = {"n": 10, "mean_steps": 2.0, "wall_s": 1.0, "flights_per_s": 10.0, "ns_per_step": 5e7}
    runs = {name: run for name in s.variants()}
    runs["seed, 50-level wind"] = dict(run, flights_per_s=8.0, ns_per_step=6.25e7)
    assert b.physics_rows({}) == []
    md = "\n".join(b.physics_rows({"physics": {"runs": runs, "n": 1024, "reps": 4}}))
    assert "one pinned core, 1,024 flights" in md and "best of 4" in md
    assert "| seed, 50-level wind | 8 | 2.0 | 62500000.0 | 1.25x | 1.25x |" in md
    assert md.count("| 1.00x | 1.00x |") == len(runs) - 1


def test_speed_staged_rows_render():
    """studies/speed.py --staged-only: the runner's rows count every body's steps in their own
    columns (the spent stages' flights are in the time), the kernel rows the payload's alone."""
    s = _study("speed")
    names = list(s.staged_variants())
    run = {"n": 10, "mean_steps": 100.0, "wall_s": 1.0, "flights_per_s": 10.0,
           "ns_per_step": 100.0, "cpu_ns_per_step": 100.0, "mean_steps_every_body": 100.0}
    runs = {name: dict(run) for name in names}
    dart = names[3]
    runs[dart].update(cpu_ns_per_step=200.0, mean_steps_every_body=160.0)
    runs["kernel: " + dart] = {k: v for k, v in run.items() if k != "mean_steps_every_body"}
    md = "\n".join(s._render_staged({"reps": 1, "staged_pinned": {"runs": runs}}))
    # 200 ns per payload step over 100 steps is 125 ns per step of every body's 160
    assert f"| {dart} | 100.0 | 20.0 | 200.0 | 100.0 | 2.00x | 160.0 | 125.0 | 1.25x |" in md
    assert f"| kernel: {dart} | 100.0 | 10.0 | 100.0 | 100.0 | 1.00x | | | |" in md
