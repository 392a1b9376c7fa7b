"""The flat module paths of rocketjax 0.x before the subpackages (``rocketjax.footprint``,
``from rocketjax import integrator``) as aliases of the moved modules.

An alias is the moved module itself (one entry in ``sys.modules`` under both names), so code
that patches ``rocketjax.runner.X`` still reaches ``rocketjax.analysis.runner``. Modules are
imported only when an old path is first used.
"""

from __future__ import annotations

import importlib
import importlib.abc
import importlib.util
import sys

MOVED = {
    **{n: f"rocketjax.core.{n}" for n in (
        "constants", "params", "common", "vecmath", "timescales")},
    **{n: f"rocketjax.model.{n}" for n in ("frames", "geodesy", "atmosphere", "ussa1976", "air",
                                           "dynamics", "orbit", "tracking", "iip")},
    **{n: f"rocketjax.solver.{n}" for n in ("integrator", "flight", "dispatch", "cpu", "cache")},
    **{n: f"rocketjax.analysis.{n}" for n in (
        "dispersion", "runner", "footprint", "footprint_stats", "linear", "sensitivity",
        "weighting", "sweep", "targeting", "aiming", "corridor", "zones", "report",
        "geodesy_host")},
    "sections": "rocketjax.scenario.sections",
    "inputs": "rocketjax.scenario.ranges",
    "reference_air": "rocketjax.reference.air",
    "reference_earth": "rocketjax.reference.earth",
    "reference_iip": "rocketjax.reference.iip",
}


class _AliasLoader(importlib.abc.Loader):
    def __init__(self, target: str):
        self.target = target

    def create_module(self, spec):
        module = importlib.import_module(self.target)
        self._spec = module.__spec__
        return module

    def exec_module(self, module):
        module.__spec__ = self._spec  # the import system set the alias's spec: restore the module's


class _AliasFinder(importlib.abc.MetaPathFinder):
    def find_spec(self, fullname, path=None, target=None):
        head, _, name = fullname.rpartition(".")
        if head != "rocketjax" or name not in MOVED:
            return None
        return importlib.util.spec_from_loader(fullname, _AliasLoader(MOVED[name]))


def install() -> None:
    if not any(isinstance(f, _AliasFinder) for f in sys.meta_path):
        sys.meta_path.append(_AliasFinder())


def module(name: str):
    """The moved module under its old name ``rocketjax.<name>`` (for the package's __getattr__)."""
    return importlib.import_module(f"rocketjax.{name}")
