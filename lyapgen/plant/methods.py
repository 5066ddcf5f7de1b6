"""The table of design methods (docs/plant-file.md §2): the one place that names, per
method, the plant kind, the options class (whose fields are the keys allowed under
``design:``), the gain names, the checks across keys, and the design function.

The design function is named as ``"module:function"`` inside :mod:`lyapgen.design`, which
resolves it (the plant layer never imports the design layer).

To add a method: write ``f(plant, options) -> Design`` in a module of lyapgen/design/, pick
or add an options class in :mod:`lyapgen.plant.options`, and add one row here.
"""
from __future__ import annotations

from dataclasses import dataclass

from . import options as o


@dataclass(frozen=True)
class Method:
    name: str
    kind: str                 # "state" (states/dynamics) or "mechanical" (coordinates)
    options: type             # a DesignOptions subclass: its fields are the design: keys
    gains: tuple              # gain names allowed under design.gains
    design: str               # "module:function" in lyapgen.design
    checks: tuple = ()        # (ctx, options) -> None, run after every key is read

    @property
    def keys(self) -> tuple:
        """The keys allowed directly under ``design:``."""
        return self.options.keys()


def _checks():
    from .design_options import adaptation_needs_estimates, require
    return {
        "mrac": (require("reference_model", "method mrac needs 'reference_model': {poles: [...]} "
                                            "or {coefficients: [a_m1, ..., a_mn], gain: g_m}"),),
        "lyapunov_redesign": (require("uncertainty", "method lyapunov_redesign needs "
                                                     "'uncertainty': adaptive, or {bound: Δ(x), "
                                                     "mode: sign | saturation, epsilon: ε}"),
                              adaptation_needs_estimates),
    }


def _table():
    checks = _checks()
    rows = (
        ("backstepping", "state", o.BacksteppingOptions, ("c",),
         "chains:backstepping"),
        ("adaptive_backstepping", "state", o.AdaptiveBacksteppingOptions, ("c", "gamma"),
         "chains:adaptive_backstepping"),
        ("tuning_functions", "state", o.AdaptiveBacksteppingOptions, ("c", "gamma"),
         "chains:tuning_functions"),
        ("mrac", "state", o.MracOptions, ("gamma",), "mrac:mrac"),
        ("lyapunov_redesign", "state", o.RedesignOptions, ("gamma",),
         "redesign:lyapunov_redesign"),
        ("sontag", "state", o.SontagOptions, (), "sontag:sontag"),
        ("lqr", "state", o.LqrOptions, (), "linear:lqr"),
        ("robot_pd", "mechanical", o.RobotPdOptions, ("Kp", "Kd"), "robot:robot_pd"),
        ("robot_adaptive", "mechanical", o.RobotAdaptiveOptions, ("Lambda", "K", "gamma"),
         "robot:robot_adaptive"),
        ("integral_adaptive", "state", o.IntegralOptions, ("k", "gamma", "Lambda"),
         "integral:integral_adaptive"),
    )
    return {name: Method(name, kind, cls, gains, func, checks.get(name, ()))
            for name, kind, cls, gains, func in rows}


METHODS = _table()
