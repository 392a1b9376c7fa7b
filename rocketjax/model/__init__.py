"""What one flight obeys: the physics, as pure JAX functions of parameters and state.

Frames and geodesy (sphere and WGS 84), the atmospheres (the seed's NASA Glenn fit, the 1976
standard, tables), drag and winds (``air``), the equations of motion and their model pieces
(``dynamics``), how a piece declares its events (``events``), Kepler elements (``orbit``),
ground-station tracking (``tracking``) and the closed-form instantaneous impact point (``iip``).

May import: ``rocketjax.core``.
"""
