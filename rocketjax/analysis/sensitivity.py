"""Exact derivatives of a flight's summary with respect to its scenario parameters.

:func:`jacobian` differentiates ``flight.fly`` at one flight with ``jax.jacfwd`` (through the
early-exit loop) or in reverse mode (``jax.vjp`` through the fixed-length scan); the chosen
``FlightParams`` leaves are split off as one vector and recombined inside the differentiated
function, so the rest of the pytree is a constant. :func:`batch_jacobian` gives one Jacobian per
flight of a batch; :func:`sensitivities` the Jacobian at a scenario's nominal and its linear
variance budget. Event times carry their sensitivities and the landing longitude is taken in a
wrap-safe form (docs/numerics.md, "Derivatives"). Units are those in the names (per degree for
angle inputs).
"""


from __future__ import annotations

import time
from functools import partial
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from rocketjax.analysis import linear
from rocketjax.analysis.dispersion import linear_entries
from rocketjax.core.common import has_impact_point
from rocketjax.core.inputs import with_inputs
from rocketjax.core.params import (
    FlightParams,
    SolverConfig,
    input_leaf,
    input_value,
)
from rocketjax.scenario import vehicle as vehicle_sections
from rocketjax.solver import integrator
from rocketjax.solver.dispatch import block_size, shared_batch
from rocketjax.solver.flight import as_params, fly, fly_jit, fly_with_estimate_jit
from rocketjax.solver.flight import summary_outputs as _summary_outputs

# Differentiable inputs, by scenario name (every numeric [launch] and [vehicle] key).
INPUTS = (
    "azimuth_deg",
    "elevation_deg",
    "speed_mps",
    "initial_mass_kg",
    "fuel_mass_kg",
    "mass_flow_kgps",
    "exhaust_velocity_mps",
    "cd",
    "reference_area_m2",
    "latitude_deg",
    "longitude_deg",
    "altitude_m",
)

# Differentiable outputs, by FlightSummary name (docs/outputs.md).
OUTPUTS = (
    "landing_lat_deg",
    "landing_lon_deg",
    "range_km",
    "flight_time_s",
    "apogee_km",
    "max_q_pa",
    "max_speed_mps",
)

_UNIT_SUFFIXES = (("_kgps", "kg/s"), ("_mps", "m/s"), ("_kg", "kg"), ("_deg", "deg"),
                  ("_km", "km"), ("_m2", "m^2"), ("_pa", "Pa"), ("_s", "s"), ("_m", "m"))

ROUND_STEPS = 256  # reverse-mode scan lengths are rounded up to a multiple of this
STEP_MARGIN = 64  # iterations added to a forward run's step count for the reverse scan


def unit_of(name: str) -> str:
    """The unit a scenario/summary name carries in its suffix ("1" for none, e.g. ``cd``)."""
    for suffix, unit in _UNIT_SUFFIXES:
        if name.endswith(suffix):
            return unit
    return "1"


def summary_outputs(s, outputs=OUTPUTS):
    """The named outputs of a ``FlightSummary`` as one (len(outputs),) vector
    (``rocketjax.solver.flight.summary_outputs`` with ``OUTPUTS`` by default)."""
    return _summary_outputs(s, outputs)


def _is_input(name, stage_names) -> bool:
    try:
        leaf, _ = input_leaf(name, stage_names)
    except KeyError:
        return False
    return leaf in FlightParams._fields and leaf != "gmst0_deg"


def _check_names(inputs, outputs, stage_names=()):
    bad_in = [k for k in inputs if not _is_input(k, stage_names)]
    if bad_in:
        raise ValueError(f"not a differentiable input: {bad_in}; choose from {INPUTS}")
    bad_out = [k for k in outputs if k not in OUTPUTS]
    if bad_out:
        raise ValueError(f"not a differentiable output: {bad_out}; choose from {OUTPUTS}")


def _leaf_value(p, name, stage_names):
    leaf, index = input_leaf(name, stage_names)
    v = jnp.asarray(getattr(p, leaf))
    return v if index is None else v[..., index]


def split(p, inputs, stage_names=()):
    """(x, rest): the ``inputs`` of ``p`` as one (n,) vector (a stage's input
    ``"stage.NAME.KEY"`` is its entry of the ``stage_*`` leaf), and ``p`` itself."""
    return jnp.stack([_leaf_value(p, k, stage_names) for k in inputs]), p


def combine(x, rest, inputs, stage_names=()):
    """``rest`` with the ``inputs`` replaced by the entries of ``x``."""
    return with_inputs(rest, {k: x[i] for i, k in enumerate(inputs)}, stage_names)[0]


def _fn(x, rest, inputs, outputs, cfg, early_exit, n_max):
    # forward mode (early_exit) flies the rolled RK4 stages: cheaper tangents, the same flight
    s = fly(combine(x, rest, inputs, cfg.model), cfg, bodies=False, early_exit=early_exit,
            n_max=n_max, stage_loop=early_exit)
    return summary_outputs(s, outputs)


@partial(jax.jit, static_argnames=("inputs", "outputs", "cfg", "mode", "n_max"))
def _jacobian(p, inputs, outputs, cfg, mode, n_max):
    x, rest = split(p, inputs, cfg.model)
    if mode == "fwd":
        f = partial(_fn, rest=rest, inputs=inputs, outputs=outputs, cfg=cfg, early_exit=True,
                    n_max=n_max)
        return jax.jacfwd(f)(x)
    f = partial(_fn, rest=rest, inputs=inputs, outputs=outputs, cfg=cfg, early_exit=False,
                n_max=n_max)
    # One reverse sweep per output row, run in sequence (lax.map) over the stored forward pass:
    # the same numbers as jax.jacrev, which vmaps the sweep and compiles about twice as long.
    y, vjp = jax.vjp(f, x)
    return jax.lax.map(lambda ct: vjp(ct)[0], jnp.eye(y.shape[0], dtype=y.dtype))


_EXTREMA_OUTPUTS = ("apogee_km", "max_q_pa", "max_speed_mps")


def _batch_jacobian(p, names, wrt, outputs, cfg):
    """(n, len(outputs), len(wrt)) Jacobians of the flights ``p`` (leaves ``names`` are (n,))."""
    extrema = any(o in _EXTREMA_OUTPUTS for o in outputs)

    model = cfg.model  # resolves the stages' and canopies' input names

    def flights(xs):  # the (n,) values of ``wrt`` -> ((n, len(outputs)), status (n,))
        q, _ = with_inputs(p, dict(zip(wrt, xs)), model)
        fields = {input_leaf(k, model)[0] for k in names}
        axes = FlightParams(*(0 if f in fields else None for f in FlightParams._fields))

        def one(qq):
            s = fly(qq, cfg, extrema=extrema, stage_loop=True, bodies=False)
            return summary_outputs(s, outputs), s.status

        return jax.vmap(one, in_axes=(axes,))(q)

    xs = tuple(_leaf_value(p, f, model) for f in wrt)

    def push(e):  # e: one-hot (len(wrt),); tangent of every flight along its own input
        # Only the ``wrt`` leaves carry tangents: the other parameters stay constants, so no
        # tangent arithmetic is spent on them (explicit zero tangents would be computed).
        _, tangent, status = jax.jvp(flights, (xs,), (tuple(e[i] * jnp.ones_like(x) for i, x in
                                                           enumerate(xs)),), has_aux=True)
        return tangent, status

    # Tangent-major: vmap over the input directions outside the flight batch, so the batch stays
    # the minor (vectorised) axis of every tangent array and the primal flight, which does not
    # depend on the direction, is computed once; vmap(jacfwd(fly)) puts the directions minor
    # instead and runs several times slower.
    tangents, status = jax.vmap(push)(jnp.eye(len(wrt)))
    jac = jnp.moveaxis(tangents, 0, -1)
    # A flight that did not come down (no_impact, nonfinite, step_limit) has no landing point:
    # its row is NaN, as the runner's landing outputs are, not the derivative of a horizon state.
    return jnp.where(has_impact_point(status[0])[:, None, None], jac, jnp.nan)


def batch_jacobian(base, batched, wrt=("azimuth_deg", "elevation_deg"),
                   outputs=("landing_lat_deg", "landing_lon_deg"), cfg=SolverConfig(), *,
                   devices=None):
    """Per-flight Jacobians of a batch of flights, by forward mode.

    The flights go through ``dispatch.BlockedBatch``: one compiled block of
    ``dispatch.block_size(n, len(devices))`` flights (at most ``dispatch.LANES_PER_DEVICE`` per
    device, which keeps the tangent arrays of one step in cache), the last one padded with the
    base flight, each block sharded over ``devices``, the blocks dispatched asynchronously.

    Args:
      base: ``FlightParams`` of the unbatched values.
      batched: name -> (n,) values, as for ``fly_batch``; every name in ``wrt`` must be batched.
      wrt: the inputs to differentiate with respect to.
      outputs: ``FlightSummary`` outputs (see ``OUTPUTS``); the extrema are tracked only when one
        of them is asked for.
      devices: the devices to shard each block over; default ``jax.devices()`` (on the command
        line, one CPU device per core).
    Returns:
      (n, len(outputs), len(wrt)) NumPy array in the named units; NaN rows for the flights that
      have no ground impact point (``common.has_impact_point``: status no_impact, nonfinite or
      step_limit).
    """
    wrt, outputs = tuple(wrt), tuple(outputs)
    _check_names(wrt, outputs, cfg.model)
    missing = [k for k in wrt if k not in batched]
    if missing:
        raise ValueError(f"batch_jacobian: every input in wrt must be batched; missing {missing}")
    base = as_params(base)
    names = tuple(sorted(batched))
    vals = {k: np.asarray(v, np.float64).reshape(-1) for k, v in batched.items()}
    sizes = {v.shape[0] for v in vals.values()}
    if len(sizes) != 1:
        raise ValueError(f"batch_jacobian: batched inputs differ in length: "
                         f"{ {k: v.shape[0] for k, v in vals.items()} }")
    n = sizes.pop()
    if n == 0:
        return np.zeros((0, len(outputs), len(wrt)))
    devices = list(devices or jax.devices())

    model = cfg.model  # resolves the stages' and canopies' input names

    def make():
        def f(base, cols):
            q, _ = with_inputs(base, dict(zip(names, cols)), model)
            return _batch_jacobian(q, names, wrt, outputs, cfg)
        return f

    fn, _ = shared_batch(("jacobian", names, wrt, outputs, cfg), make,
                         block_size(n, len(devices)), devices)
    base_host = FlightParams(*(np.float64(v) for v in base))
    return fn(base_host, tuple(vals[k] for k in names),
              fill=tuple(input_value(base_host, k, model) for k in names))


def reverse_steps(n_steps: int) -> int:
    """Static scan length for reverse mode: ``n_steps`` plus a margin, rounded up to 256."""
    n = int(n_steps) + STEP_MARGIN
    return -(-n // ROUND_STEPS) * ROUND_STEPS


def jacobian(params, cfg=SolverConfig(), inputs=INPUTS, outputs=OUTPUTS, mode="fwd", n_max=None):
    """Jacobian of flight outputs with respect to flight inputs at one flight.

    Args:
      params: ``FlightParams`` (scalar leaves).
      cfg: ``SolverConfig`` (static).
      inputs: names of ``FlightParams`` leaves to differentiate (default ``INPUTS``).
      outputs: names from ``OUTPUTS``.
      mode: ``"fwd"`` (``jax.jacfwd`` through the early-exit loop) or ``"rev"``
        (reverse mode, ``jax.vjp`` through the fixed-length scan, one sweep per output).
      n_max: static iteration budget. For ``"rev"`` the default is a forward run's step count
        plus a margin, rounded up to a multiple of 256 (``reverse_steps``; each distinct value
        compiles anew, so pass one value for many flights); a given ``n_max`` shorter than the
        flight raises ``ValueError``. For ``"fwd"`` the default is ``cfg``'s.
    Returns:
      (len(outputs), len(inputs)) float64 array: d output / d input in the named units.
    """
    inputs, outputs = tuple(inputs), tuple(outputs)
    _check_names(inputs, outputs, cfg.model)
    if mode not in ("fwd", "rev"):
        raise ValueError(f"mode must be 'fwd' or 'rev', got {mode!r}")
    p = as_params(params)
    if mode == "rev":
        n_steps = int(fly_jit(p, cfg).n_steps)
        if n_max is None:
            n_max = reverse_steps(n_steps)
        elif int(n_max) < n_steps:
            raise ValueError(f"n_max = {n_max} is too short for this flight ({n_steps} steps)")
    return _jacobian(p, inputs, outputs, cfg, mode, None if n_max is None else int(n_max))


# Scale factors that a scenario's sensitivity adds to its inputs when they are dispersed (the
# ensemble member ``wind_member`` has no derivative and is never an input).
SCALE_INPUTS = ("density_scale", "cd_scale", "wind_scale", "wind_direction_deg")


def scenario_inputs(scenario) -> tuple:
    """The differentiable inputs of a scenario's sensitivity: ``INPUTS``, with ``cd_scale``
    in place of ``cd`` when an ``[aerodynamics]`` table replaces the constant cd, then every
    dispersed key of ``SCALE_INPUTS`` not already there (so the variance budget covers it)."""
    names = list(INPUTS)
    staged = vehicle_sections.sensitivity_inputs(scenario.vehicle_spec)
    if staged is not None:  # [[stage]]: the launch angles, speed or rail, each stage's keys
        names = list(staged)
    elif scenario.aerodynamics is not None:
        names[names.index("cd")] = "cd_scale"
    spec = scenario.vehicle_spec
    if spec is not None and spec.rail_length_m is not None and "speed_mps" in names:
        names[names.index("speed_mps")] = "rail_length_m"  # a rail launch starts at rest
    names += [n for n in scenario.dispersion.names() if n in SCALE_INPUTS and n not in names]
    return tuple(names)


def landing_budget(jac, landing_lat_deg, spec, inputs=INPUTS,
                   earth="sphere") -> dict:
    """The linear variance budget (``linear.budget_summary``) of the dispersion ``spec`` from
    the ``(OUTPUTS, inputs)`` Jacobian of one flight landing at ``landing_lat_deg`` (east/north
    in the tangent plane of ``earth``: ``linear.east_north_jacobian_km``).

    Only the differentiable entries count (``dispersion.linear_entries``: an ensemble member is
    left out); the budget's ``excluded_inputs`` names the dispersed keys left out."""
    inputs = tuple(inputs)
    lin = linear_entries(spec)
    names = tuple(n for n in lin.names() if n in inputs)
    jen = linear.east_north_jacobian_km(jac, OUTPUTS, landing_lat_deg, earth)
    jen = jen[:, [inputs.index(n) for n in names]]
    out = linear.budget_summary(linear.landing_covariance(jen, lin, names))
    out["excluded_inputs"] = [n for n in spec.names() if n not in names]
    return out


class SensitivityResult(NamedTuple):
    """Exact derivatives at a scenario's nominal flight (``INPUTS`` x ``OUTPUTS``, forward mode)."""

    scenario: object  # rocketjax.scenario.Scenario
    status: str  # of the nominal flight, judged by its error estimate ("inaccurate" possible)
    jacobian: np.ndarray  # (len(OUTPUTS), len(INPUTS)), in the named units
    nominal: dict  # OUTPUTS name -> value of the nominal flight
    variance_budget: dict | None  # linear.budget_summary of the dispersion (None without one)
    elapsed_s: float  # the flight and its Jacobian, compilation included
    landing_error_estimate_m: float = float("nan")  # the nominal's, from fly_with_estimate
    inputs: tuple = INPUTS  # the Jacobian's columns (``scenario_inputs``)
    wind_weighting: list | None = None  # ``weighting.wind_weighting`` with a [wind] profile

    def to_dict(self) -> dict:
        """The JSON document of ``rocketjax sensitivity``."""
        doc = {
            "status": self.status,
            "inputs": list(self.inputs),
            "outputs": list(OUTPUTS),
            "input_units": [unit_of(k) for k in self.inputs],
            "output_units": [unit_of(k) for k in OUTPUTS],
            "jacobian": self.jacobian.tolist(),
            "nominal": self.nominal,
            "mode": "jacfwd",
            "elapsed_s": self.elapsed_s,
            "landing_error_estimate_m": self.landing_error_estimate_m,
        }
        if self.variance_budget is not None:
            doc["variance_budget"] = self.variance_budget
        if self.wind_weighting is not None:
            doc["wind_weighting"] = self.wind_weighting
        return doc


def sensitivities(scenario) -> SensitivityResult:
    """The Jacobian of ``OUTPUTS`` with respect to the scenario's inputs
    (:func:`scenario_inputs`) at its nominal flight, the linear landing variance budget of its
    dispersion (``linear``) and, with a ``[wind]`` profile, the wind-weighting table
    (``weighting.wind_weighting``, member 0 of an ensemble). The nominal is flown with its error
    estimate (``flight.fly_with_estimate``), so its status is ``inaccurate`` where the
    integration misses the accuracy goals (its derivatives are then no better)."""
    from rocketjax.analysis.weighting import wind_weighting  # weighting imports this module

    cfg = scenario.solver
    p = as_params(scenario.params())
    inputs = scenario_inputs(scenario)
    t0 = time.perf_counter()
    s, est = jax.device_get(fly_with_estimate_jit(p, cfg))
    status = integrator.STATUS_NAMES[int(s.status)]
    jac = np.asarray(jacobian(p, cfg, inputs, OUTPUTS, mode="fwd"))
    elapsed = time.perf_counter() - t0
    nominal = {k: float(getattr(s, k)) for k in OUTPUTS}
    budget = (landing_budget(jac, nominal["landing_lat_deg"], scenario.dispersion, inputs,
                             cfg.model.earth)
              if scenario.dispersion.entries else None)
    weights = wind_weighting(p, cfg) if scenario.wind is not None else None
    return SensitivityResult(scenario, status, jac, nominal, budget, elapsed,
                             float(est.landing_m), inputs, weights)


__all__ = ["INPUTS", "OUTPUTS", "SCALE_INPUTS", "SensitivityResult", "scenario_inputs",
           "jacobian", "batch_jacobian", "summary_outputs", "split", "combine", "reverse_steps",
           "landing_budget", "sensitivities", "unit_of"]
