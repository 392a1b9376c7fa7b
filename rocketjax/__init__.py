"""rocketjax: a differentiable batch simulator of point-mass rocket flight, in JAX.

Importing rocketjax sets two JAX options for the whole process:

* float64 (``jax_enable_x64``) unless the environment variable ``JAX_ENABLE_X64`` is set:
  launch-site positions of 6.4e6 m need float64 for metre accuracy. Set ``JAX_ENABLE_X64=0``
  before importing to run in float32 (for GPU experiments only; landing errors grow to
  kilometres).
* the persistent compilation cache in a user cache folder (``rocketjax.cache``), so a second
  process loads compiled flights instead of compiling them again; ``ROCKETJAX_CACHE=0`` turns it
  off, ``ROCKETJAX_CACHE_DIR`` moves it.

The package is layered (each subpackage's docstring says what it may import):

* ``rocketjax.core``: parameter types, constants, status codes, time scales, small helpers;
* ``rocketjax.model``: the physics of one flight (frames, geodesy, atmospheres, air, dynamics);
* ``rocketjax.solver``: the RK4 integrator with its located events, ``fly`` and its batches;
* ``rocketjax.scenario``: scenario files, their sections and the input ranges;
* ``rocketjax.analysis``: what is built from many flights (footprints, sensitivities,
  targeting, sweeps, IIP corridors, zones, the report);
* ``rocketjax.io`` (files and figures) and ``rocketjax.cli`` (the command line);
* ``rocketjax.reference``: the independent NumPy/SciPy path that checks the JAX one.

The flat module paths of earlier versions (``rocketjax.footprint``, ``rocketjax.integrator``)
still import, as aliases of the moved modules.
"""

import os as _os

import jax as _jax

if _os.environ.get("JAX_ENABLE_X64") is None:
    _jax.config.update("jax_enable_x64", True)

from rocketjax._version import __version__  # noqa: E402, F401
from rocketjax.solver.cache import enable_compilation_cache  # noqa: E402

enable_compilation_cache()

from rocketjax import _compat  # noqa: E402

_compat.install()

from rocketjax.analysis.footprint import MonteCarloResult, monte_carlo  # noqa: E402
from rocketjax.analysis.footprint_stats import mc_statistics  # noqa: E402
from rocketjax.analysis.report import NominalResult, nominal  # noqa: E402
from rocketjax.analysis.runner import run_samples  # noqa: E402
from rocketjax.analysis.sensitivity import (  # noqa: E402
    SensitivityResult,
    batch_jacobian,
    jacobian,
    sensitivities,
)
from rocketjax.analysis.sweep import SweepResult, grid_sweep  # noqa: E402
from rocketjax.analysis.targeting import AimResult, aim, solve_range, solve_target, solve_targets  # noqa: E402
from rocketjax.core.params import FlightParams, SolverConfig  # noqa: E402
from rocketjax.core.status import STATUS_NAMES  # noqa: E402
from rocketjax.scenario.loader import (  # noqa: E402
    Scenario,
    ScenarioError,
    default_scenario,
    load_scenario,
    scenario_from_dict,
)
from rocketjax.solver.cpu import configure_cpu  # noqa: E402
from rocketjax.solver.flight import (  # noqa: E402
    FlightHistory,
    FlightSummary,
    as_params,
    batch_axes,
    fly,
    fly_batch,
    fly_history,
    fly_jit,
    initial_state,
    landing_in_frame,
    status_name,
)

__all__ = [
    "AimResult",
    "FlightHistory",
    "FlightParams",
    "FlightSummary",
    "MonteCarloResult",
    "NominalResult",
    "STATUS_NAMES",
    "Scenario",
    "ScenarioError",
    "SensitivityResult",
    "SolverConfig",
    "SweepResult",
    "aim",
    "as_params",
    "batch_axes",
    "batch_jacobian",
    "configure_cpu",
    "default_scenario",
    "enable_compilation_cache",
    "fly",
    "fly_batch",
    "fly_history",
    "fly_jit",
    "grid_sweep",
    "initial_state",
    "jacobian",
    "landing_in_frame",
    "load_scenario",
    "mc_statistics",
    "monte_carlo",
    "nominal",
    "run_samples",
    "scenario_from_dict",
    "sensitivities",
    "solve_range",
    "solve_target",
    "solve_targets",
    "status_name",
]


def __getattr__(name):  # rocketjax.footprint etc.: the moved modules under their old names
    if name in _compat.MOVED:
        return _compat.module(name)
    raise AttributeError(f"module 'rocketjax' has no attribute {name!r}")
