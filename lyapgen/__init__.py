"""lyapgen: symbolic Lyapunov-based controller design and code generation.

The pipeline is one-way::

    plant.yaml --load_plant--> Plant --design--> Design --verify--> proof report
               --generate--> generated/<name>.py, <name>.c, <name>.h
               --simulate--> closed-loop checks against the true plant

The functions of that pipeline live in :mod:`lyapgen.api` and are available here
(``lyapgen.design(...)``, ``lyapgen.verify(...)``). The subpackages of the same
names hold the machinery: ``lyapgen.design`` and ``lyapgen.verify`` are always the
functions; import the packages by their full names
(``from lyapgen.design.result import Design``, ``importlib.import_module("lyapgen.design")``).

Examples
--------
>>> import lyapgen
>>> d = lyapgen.design("examples/lqr_double_integrator.yaml")
>>> lyapgen.verify(d).passed
True
"""
import sys as _sys
import types as _types

__version__ = "0.1.0"

from .api import (  # noqa: E402
    Simulation,
    design,
    generate,
    load_plant,
    plant_from_text,
    simulate,
    to_control,
    verify,
)
from .errors import ClaimError, DesignError, LyapgenError, PlantError  # noqa: E402

__all__ = ["load_plant", "plant_from_text", "design", "verify", "generate", "simulate",
           "to_control", "Simulation", "LyapgenError", "PlantError", "DesignError", "ClaimError",
           "__version__"]

# Subpackages share names with the API functions (lyapgen.design, lyapgen.verify). Importing
# a subpackage binds it as an attribute of its parent; keep the function instead (the
# subpackage stays reachable through sys.modules and ``from lyapgen.design import ...``).
_FACADE = frozenset({"design", "verify"})


class _Package(_types.ModuleType):
    def __setattr__(self, name, value):
        if name in _FACADE and isinstance(value, _types.ModuleType):
            return
        super().__setattr__(name, value)


_sys.modules[__name__].__class__ = _Package
