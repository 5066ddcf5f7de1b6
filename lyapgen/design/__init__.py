"""Design methods: each is ``f(plant, options) -> Design`` (a frozen :class:`Design`).

The method table (:data:`lyapgen.plant.methods.METHODS`) names each method's options
class and its design function as ``"module:function"`` in this package.
"""
from __future__ import annotations

import importlib
from typing import Callable, Optional

from ..plant.methods import METHODS
from ..plant.model import Plant
from ..plant.options import DesignOptions
from .result import Assumption, Claim, Design, Gain, ProofPlan, Slack  # noqa: F401

__all__ = ["design", "design_function", "Assumption", "Claim", "Design", "Gain", "ProofPlan",
           "Slack"]


def design_function(method: str) -> Callable:
    """The design function the method table names for ``method``."""
    module, func = METHODS[method].design.split(":")
    return getattr(importlib.import_module(f".{module}", __name__), func)


def design(plant: Plant, options: Optional[DesignOptions] = None) -> Design:
    """Run the method named in the plant file with its typed options.

    ``options`` defaults to ``plant.options`` (the file's ``design:`` block).

    Raises
    ------
    DesignError
        If the plant does not fit the method or an option is refused.
    """
    options = plant.options if options is None else options
    return design_function(options.method)(plant, options)
