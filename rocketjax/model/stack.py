"""The vehicle's stack as uniform per-stage arrays, from the flight's parameter leaves (traced).

One layout for both vehicle modes of ``ModelConfig.vehicle`` (``rocketjax.core.params``):

* "stages": the ``stage_*`` and ``payload_*`` leaves as they are;
* "vehicle": the ``[vehicle]`` leaves as one non-separating stage of the constant-thrust form
  (dry mass = ``initial_mass_kg - fuel_mass_kg``, propellant ``fuel_mass_kg``, ``mass_flow_kgps``,
  ``exhaust_velocity_mps``, ``cd`` or the ``[aerodynamics]`` table, ``reference_area_m2``), scales
  1, no delays, no nozzle area, payload mass 0. Built with ``jnp`` from the leaves, so
  derivatives and batches of the ``[vehicle]`` leaves reach the stage.

The physics of the arrays (docs/scenario.md): stage i's drag coefficient while it is the lowest
is ``cd[i] * table_i(Mach) * cd_scale[i]`` times the global ``cd_scale`` (``table_i`` = 1 when
``aero_mach`` has no columns; a stage without a table in a tabled stack has the row
``[0, inf, ...]`` of ones); a curve stage flies ``k s F(s tau)`` with mass flow
``s F(s tau) m_prop / I``, a constant stage ``k mdot s c`` with mass flow ``mdot s``.
"""

from typing import NamedTuple

import jax.numpy as jnp


class Stack(NamedTuple):
    """Per-stage arrays (S,) unless noted; payload scalars."""

    dry_mass_kg: jnp.ndarray
    propellant_mass_kg: jnp.ndarray
    cd: jnp.ndarray
    cd_scale: jnp.ndarray
    reference_area_m2: jnp.ndarray
    aero_mach: jnp.ndarray  # (S, M); M = 0: constant cd
    aero_cd: jnp.ndarray  # (S, M)
    mass_flow_kgps: jnp.ndarray  # constant form (0 for a curve)
    exhaust_velocity_mps: jnp.ndarray
    thrust_time_s: jnp.ndarray  # (S, K) curves, padded by repeating the last point; K = 0: none
    thrust_n: jnp.ndarray  # (S, K)
    thrust_scale: jnp.ndarray
    isp_scale: jnp.ndarray
    nozzle_exit_area_m2: jnp.ndarray
    reference_pressure_pa: jnp.ndarray
    ignition_delay_s: jnp.ndarray
    separation_delay_s: jnp.ndarray
    payload_mass_kg: jnp.ndarray  # ()
    payload_cd: jnp.ndarray  # ()
    payload_reference_area_m2: jnp.ndarray  # ()


def stack_from_params(p, model) -> Stack:
    """The ``Stack`` of a flight (``FlightParams`` ``p``, static ``ModelConfig`` ``model``).

    Raises:
        ValueError: ``model.vehicle`` is "seed" (the seed's model has no stack).
    """
    if model.vehicle == "stages":
        f = {name: jnp.asarray(getattr(p, "stage_" + name)) for name in Stack._fields[:17]}
        return Stack(**f, payload_mass_kg=jnp.asarray(p.payload_mass_kg),
                     payload_cd=jnp.asarray(p.payload_cd),
                     payload_reference_area_m2=jnp.asarray(p.payload_reference_area_m2))
    if model.vehicle != "vehicle":
        raise ValueError(f"no stack in vehicle mode {model.vehicle!r}")

    def one(x):
        return jnp.reshape(jnp.asarray(x), (1,))

    mach = jnp.asarray(p.aero_mach)
    dtype = jnp.result_type(p.initial_mass_kg, float)
    zero, unit = jnp.zeros((1,), dtype), jnp.ones((1,), dtype)
    table = mach.shape[-1] > 0
    return Stack(
        dry_mass_kg=one(p.initial_mass_kg - p.fuel_mass_kg),
        propellant_mass_kg=one(p.fuel_mass_kg),
        cd=unit if table else one(p.cd),
        cd_scale=unit,
        reference_area_m2=one(p.reference_area_m2),
        aero_mach=jnp.reshape(mach, (1, -1)).astype(dtype),
        aero_cd=jnp.reshape(jnp.asarray(p.aero_cd), (1, -1)).astype(dtype),
        mass_flow_kgps=one(p.mass_flow_kgps),
        exhaust_velocity_mps=one(p.exhaust_velocity_mps),
        thrust_time_s=jnp.zeros((1, 0), dtype),
        thrust_n=jnp.zeros((1, 0), dtype),
        thrust_scale=unit,
        isp_scale=unit,
        nozzle_exit_area_m2=zero,
        reference_pressure_pa=zero,
        ignition_delay_s=zero,
        separation_delay_s=zero,
        payload_mass_kg=jnp.zeros((), dtype),
        payload_cd=jnp.zeros((), dtype),
        payload_reference_area_m2=jnp.zeros((), dtype),
    )
