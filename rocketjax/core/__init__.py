"""The bottom layer: what every other layer may import.

Parameter types (``params``: ``FlightParams``, ``SolverConfig``, ``ModelConfig``), physical
constants, a flight's status codes, the seed report's time scales (Julian day, sidereal time),
and the small helpers shared by the JAX kernels and the NumPy statistics (``common``: degrees,
angle wrapping, the local east/north map; ``vecmath``: unrolled selects and small vector algebra).

May import: nothing of rocketjax outside ``core``.
"""
