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
    plant_class: str = ""     # the plants it designs for, in one line (``lyapgen methods``)

    @property
    def keys(self) -> tuple:
        """The keys allowed directly under ``design:``."""
        return self.options.keys()


# The plant class of each method, as ``lyapgen methods`` prints it.
PLANT_CLASSES = {
    "backstepping": "strict feedback x_i' = f_i(x1..xi) + g_i(x1..xi) x_{i+1}, x_n' = f_n(x) "
                    "+ g_n(x) u, known parameters (also m triangular chains)",
    "adaptive_backstepping": "parametric strict feedback f_i = phi_i(x1..xi)^T theta + f_i0, "
                             "unknown theta, one estimate of theta per step",
    "tuning_functions": "parametric strict feedback, a single estimate of theta (tuning "
                        "functions tau_i)",
    "mrac": "LTI controllable canonical form with unknown coefficients and input gain of "
            "known sign, or x_n' = phi(x)^T theta + u; a reference model",
    "lyapunov_redesign": "matched x' = f(x) + g(x)[u + delta(x)]: delta = omega(x)^T theta "
                         "(adaptive) or |delta| <= Delta(x) (sign | saturation); m inputs: "
                         "G(x) with m columns, delta in R^m (Euclidean |delta|)",
    "sontag": "control-affine x' = f(x) + g(x) u with f(0) = 0 and a control Lyapunov "
              "function (default x^T P x from LQR)",
    "lqr": "linear x' = A x + B u; V = x^T P x from the Riccati equation",
    "robot_pd": "mechanical (coordinates, energies or inertia matrix): PD plus gravity "
                "compensation, regulation to a setpoint (with actuators: through the motor "
                "currents)",
    "robot_tracking": "mechanical, every parameter known: Slotine-Li tracking of a joint "
                      "trajectory (with actuators: through the motor currents)",
    "robot_adaptive": "mechanical with unknown physical parameters: Slotine-Li adaptive "
                      "tracking, regressor derived (with actuators: through the motor "
                      "currents, unknowns outside the inertia matrix)",
    "integral_adaptive": "m(x) x' = f(x) + u (or the chain form) with m, f linear in theta, "
                         "m > 0: integral Lyapunov function",
    "structured_adaptive": "x1' = theta (x2 - lambda x1), x2' = f20 + theta f21 + g(x) u with "
                           "theta > 0 declared and an input gain g that may vanish (eq. 150-158)",
}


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
        ("robot_pd", "mechanical", o.RobotPdOptions, ("Kp", "Kd", "Kz"), "robot:robot_pd"),
        ("robot_tracking", "mechanical", o.RobotTrackingOptions, ("Lambda", "K", "Kz"),
         "robot:robot_tracking"),
        ("robot_adaptive", "mechanical", o.RobotAdaptiveOptions, ("Lambda", "K", "gamma", "Kz"),
         "robot:robot_adaptive"),
        ("integral_adaptive", "state", o.IntegralOptions, ("k", "gamma", "Lambda"),
         "integral:integral_adaptive"),
        ("structured_adaptive", "state", o.StructuredOptions, ("c", "gamma"),
         "structured:structured_adaptive"),
    )
    return {name: Method(name, kind, cls, gains, func, checks.get(name, ()),
                         PLANT_CLASSES[name])
            for name, kind, cls, gains, func in rows}


METHODS = _table()
