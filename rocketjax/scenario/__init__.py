"""Scenario files: the TOML input, its optional sections and the input ranges.

``loader`` reads a scenario (``load_scenario``, ``scenario_from_dict``, ``default_scenario``)
into a ``Scenario``; ``sections`` parses the optional physics sections (``[earth]``,
``[atmosphere]``, ``[aerodynamics]``, ``[wind]``); ``ranges`` holds every input's stated range
and the dispersion specification; ``errors`` the one exception, ``ScenarioError``.

The names of ``loader`` are importable from here (``from rocketjax.scenario import
load_scenario``).

May import: ``rocketjax.core``.
"""

from rocketjax.scenario import loader as _loader
from rocketjax.scenario.loader import *  # noqa: F403
from rocketjax.scenario.loader import __all__  # noqa: F401


def __getattr__(name):  # the loader module's other names, as before the package existed
    try:
        return getattr(_loader, name)
    except AttributeError:
        raise AttributeError(f"module 'rocketjax.scenario' has no attribute {name!r}") from None
