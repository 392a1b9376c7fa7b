"""The independent reference path: the same physics in NumPy/SciPy, to check the JAX path.

``flight`` flies one trajectory with SciPy's DOP853 at rtol 1e-13, restarted at every
discontinuity (``reference_flight``); ``vehicle`` flies real vehicles (stages, thrust curves,
pressure thrust, guidance, the rail, ground height: ``reference_vehicle_flight``), reading the
vehicle sections and motor files itself (``motors``), and with ``bodies`` every body that comes
down (each spent stage from its separation, the ``[[parachute]]`` canopies of every body: the
result's ``bodies`` list); ``glenn``, ``air`` and ``earth`` are its
own atmospheres, drag and winds, and WGS 84 geodesy and J2 gravity; ``iip`` its vacuum impact
point. It shares no physics or integration code with the JAX path.

The names of ``flight`` are importable from here (``from rocketjax.reference import
reference_flight``).

May import: ``rocketjax.core`` only (parameter types, constants, time scales).
"""

from rocketjax.reference import flight as _flight
from rocketjax.reference.flight import (
    atmosphere_density_kgpm3,
    initial_state_eci,
    layer_of_altitude,
    reference_flight,
)
from rocketjax.reference.vehicle import reference_vehicle_flight

__all__ = ["atmosphere_density_kgpm3", "initial_state_eci", "layer_of_altitude", "reference_flight",
           "reference_vehicle_flight"]


def __getattr__(name):  # the flight module's other names, as before the package existed
    try:
        return getattr(_flight, name)
    except AttributeError:
        raise AttributeError(f"module 'rocketjax.reference' has no attribute {name!r}") from None
