"""Inputs by name set into the flight's parameters, for batches and derivatives (host or traced).

A run names the inputs it varies as the scenario does (``azimuth_deg``, ``"stage.NAME.KEY"``,
``"parachute.NAME.KEY"``, ``"payload.KEY"``, ``rail_length_m``;
``rocketjax.core.params.input_leaf``); a stage's (a canopy's) input is one column of a
``stage_*`` (``parachute_*``) leaf, so setting it sets that column of the whole leaf.
"""

import jax.numpy as jnp

from rocketjax.core.params import input_leaf

__all__ = ["with_inputs"]


def with_inputs(p, values, stage_names=(), parachute_names=()):
    """``p`` with the inputs ``values`` ({name: array}) set, and the fields they batch.

    A stage's input sets its column of the whole ``stage_*`` leaf: that leaf becomes
    (..., S), its other columns from ``p`` (a canopy's likewise its ``parachute_*`` leaf, (...,
    C)); works on host (NumPy) and traced (JAX) values alike. ``stage_names`` may be a
    ``ModelConfig`` (its stages and canopies resolve the names: ``params.input_leaf``).

    Returns:
        (FlightParams, tuple of the fields set, in first-seen order).
    """
    fields: dict = {}
    for name, value in values.items():
        leaf, index = input_leaf(name, stage_names, parachute_names)
        if index is None:
            fields[leaf] = value
            continue
        v = jnp.asarray(value)
        row = fields.get(leaf)
        if row is None:
            row = jnp.asarray(getattr(p, leaf), v.dtype)
            row = jnp.broadcast_to(row, v.shape + row.shape[-1:])
        fields[leaf] = row.at[..., index].set(v)
    return p._replace(**fields), tuple(fields)
