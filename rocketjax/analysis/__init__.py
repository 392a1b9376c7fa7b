"""What is built from many flights or their derivatives.

Dispersion sampling (``dispersion``), the chunked batch runner (``runner``), Monte Carlo and
linear footprints and their statistics (``footprint``, ``footprint_stats``, ``linear``),
sensitivities and wind weighting (``sensitivity``, ``weighting``), grid sweeps (``sweep``),
targeting and robust aiming (``targeting``, ``aiming``), IIP corridors (``corridor``), hazard
zones (``zones``), the one-flight report (``report``) and the geographiclib geodesics that the
outputs and statistics use (``geodesy_host``).

May import: ``rocketjax.solver``, ``rocketjax.model``, ``rocketjax.scenario``, ``rocketjax.core``.
"""
