"""rocketjax: a differentiable batch simulator of point-mass rocket flight, in JAX.

Importing rocketjax turns on JAX's float64 (``jax_enable_x64``) unless the environment variable
``JAX_ENABLE_X64`` is set: launch-site positions of 6.4e6 m need float64 for metre accuracy. Set
``JAX_ENABLE_X64=0`` before importing to run in float32 (for GPU experiments only; landing errors
grow to kilometres).
"""

import os as _os

import jax as _jax

if _os.environ.get("JAX_ENABLE_X64") is None:
    _jax.config.update("jax_enable_x64", True)

from .flight import (  # noqa: E402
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
from .cpu import configure_cpu  # noqa: E402
from .footprint_stats import mc_statistics  # noqa: E402
from .integrator import STATUS_NAMES  # noqa: E402
from .params import FlightParams, SolverConfig  # noqa: E402
from .runner import run_samples  # noqa: E402
from .scenario import Scenario, ScenarioError, default_scenario, load_scenario, scenario_from_dict  # noqa: E402
from .sensitivity import batch_jacobian, jacobian  # noqa: E402
from .targeting import solve_range, solve_target, solve_targets  # noqa: E402

__version__ = "0.1.0"

__all__ = [
    "FlightHistory",
    "FlightParams",
    "FlightSummary",
    "STATUS_NAMES",
    "Scenario",
    "ScenarioError",
    "SolverConfig",
    "as_params",
    "batch_axes",
    "batch_jacobian",
    "configure_cpu",
    "default_scenario",
    "fly",
    "fly_batch",
    "fly_history",
    "fly_jit",
    "initial_state",
    "jacobian",
    "landing_in_frame",
    "load_scenario",
    "mc_statistics",
    "run_samples",
    "scenario_from_dict",
    "solve_range",
    "solve_target",
    "solve_targets",
    "status_name",
]
