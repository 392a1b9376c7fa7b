from rocketjax.solver.cpu import configure_cpu

# The XLA CPU setup of the command line (512-bit vectors on AVX-512), on one device: tests that
# need several devices start their own processes.
configure_cpu(devices=1)

import jax  # noqa: E402

jax.config.update("jax_enable_x64", True)
# Start the backend now, on that one device: a command line run in-process before the first
# computation (the first test of a test process may be one) would otherwise set it up with one
# device per core and leave that device count in XLA_FLAGS for every process started later.
jax.devices()

import pytest  # noqa: E402


@pytest.fixture(scope="session")
def nominal_reference():
    """The reference path's seed nominal flight (DOP853, rtol 1e-13), computed once."""
    from rocketjax.reference.flight import reference_flight
    from rocketjax.scenario.loader import default_scenario

    return reference_flight(default_scenario().params())


@pytest.fixture(autouse=True, scope="module")
def _release_compiled_functions():
    """After each test module, drop the compiled functions it made (JAX's in-memory caches and the
    shared batch functions): the persistent compilation cache reloads what a later module needs,
    and the suite's memory stays that of one module instead of growing with every one."""
    yield
    from rocketjax.solver import dispatch

    dispatch._SHARED.clear()
    jax.clear_caches()


@pytest.fixture
def interrupt_dispatch(monkeypatch):
    """Ctrl-C in the middle of a chunked run: ``interrupt_dispatch(n)`` lets the first n block
    dispatches of ``dispatch.BlockedBatch`` run and makes the next one raise KeyboardInterrupt;
    ``interrupt_dispatch(None)`` puts the real dispatch back."""
    from rocketjax.solver import dispatch

    real = dispatch.BlockedBatch.dispatch

    def arm(after):
        if after is None:
            monkeypatch.setattr(dispatch.BlockedBatch, "dispatch", real)
            return
        calls = {"n": 0}

        def interrupted(self, *args, **kw):
            calls["n"] += 1
            if calls["n"] > after:
                raise KeyboardInterrupt
            return real(self, *args, **kw)

        monkeypatch.setattr(dispatch.BlockedBatch, "dispatch", interrupted)

    return arm


BODIES_SCENARIO = "tests/data/bodies_chute.toml"  # booster (spent, canopy) + payload (drogue)
BODIES_SAMPLES = 16


@pytest.fixture(scope="session")
def bodies_footprint(tmp_path_factory):
    """(scenario, footprint result, its chunk folder) of a ``BODIES_SAMPLES``-sample footprint,
    method "both", of ``BODIES_SCENARIO`` (two bodies: the payload under a drogue and the spent
    booster under its canopy), flown once for the per-body output tests."""
    from pathlib import Path

    from rocketjax.analysis.footprint import monte_carlo
    from rocketjax.analysis.runner import ChunkStore
    from rocketjax.scenario.loader import load_scenario

    scenario = load_scenario(Path(__file__).resolve().parents[1] / BODIES_SCENARIO)
    out = tmp_path_factory.mktemp("bodies_run")
    result = monte_carlo(scenario, BODIES_SAMPLES, seed=5, method="both", chunk=8,
                         store=ChunkStore(out), progress=False)
    return scenario, result, out
