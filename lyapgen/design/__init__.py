"""Design methods: each takes a Plant and returns a frozen :class:`Design`."""
from __future__ import annotations

from ..errors import DesignError, PlantError, Problem
from ..plant.model import Plant
from .result import Assumption, Claim, Design, Gain, ProofPlan, Slack  # noqa: F401

__all__ = ["design", "Assumption", "Claim", "Design", "Gain", "ProofPlan", "Slack"]


def _strict_feedback(name: str):
    """The single-chain design, or the triangular multi-input one for several inputs."""
    from . import strict_feedback, triangular

    def run(plant: Plant) -> Design:
        if len(plant.inputs) > 1:
            return getattr(triangular, name)(plant)
        try:
            return getattr(strict_feedback, name)(plant)
        except DesignError as exc:
            hint = triangular.order_hint(plant, name)
            if hint is None:
                raise
            p = exc.problems[0]
            raise DesignError((Problem(p.file, p.path, p.line, p.message + "; " + hint),)
                              + exc.problems[1:]) from None
    run.__name__ = name
    return run


def _registry():
    reg = {name: _strict_feedback(name)
           for name in ("backstepping", "adaptive_backstepping", "tuning_functions")}
    import importlib
    for method, (module, func) in _OPTIONAL.items():
        try:
            mod = importlib.import_module(f".{module}", __name__)
        except ModuleNotFoundError as exc:
            if exc.name != f"{__name__}.{module}":
                raise
            continue
        reg[method] = getattr(mod, func)
    return reg


# methods whose modules land separately: method -> (module, function)
_OPTIONAL = {
    "lqr": ("linear", "lqr"),
    "mrac": ("mrac", "mrac"),
    "lyapunov_redesign": ("redesign", "lyapunov_redesign"),
    "sontag": ("sontag", "sontag"),
    "robot_pd": ("robot", "robot_pd"),
    "robot_adaptive": ("robot", "robot_adaptive"),
    "integral_adaptive": ("integral", "integral_adaptive"),
}


def design(plant: Plant) -> Design:
    """Run the method named in the plant file.

    Raises
    ------
    PlantError
        If the method is not implemented yet or the plant does not fit it.
    """
    reg = _registry()
    func = reg.get(plant.method)
    if func is None:
        node = plant.design_node.get("method")
        raise PlantError(Problem(plant.file, "design.method", node.line if node else None,
                                 f"method '{plant.method}' is not implemented in this version of "
                                 f"lyapgen; implemented: {', '.join(sorted(reg))}"))
    return func(plant)
