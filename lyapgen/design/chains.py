"""The strict-feedback methods as the method table names them: one chain
(:mod:`lyapgen.design.strict_feedback`) or, for several inputs, triangular chains
(:mod:`lyapgen.design.triangular`, eq. 143); ``backstepping`` falls back to block strict
feedback (:mod:`lyapgen.design.block`) when the inputs do not enter triangularly.

A single-input plant refused by the one-chain design gets a hint when it would fit
the triangular form with its inputs reordered (:func:`triangular.order_hint`).
"""
from __future__ import annotations

from ..errors import DesignError, Problem
from ..plant.model import Plant
from ..plant.options import AdaptiveBacksteppingOptions, BacksteppingOptions
from . import strict_feedback, triangular
from .result import Design


def _run(name: str, plant: Plant, options) -> Design:
    adaptive = name != "backstepping"
    if len(plant.inputs) > 1:
        # triangular chains take σ, e1, projection, damping and weights (one list per
        # chain); an error at a design key is the option's, not the plant's form, so it is
        # not retried as block strict feedback
        try:
            return getattr(triangular, name)(plant, options)
        except DesignError as exc:
            if adaptive or exc.problems[0].path.startswith("design."):
                raise
            from . import block
            try:
                return block.block_backstepping(plant, options)
            except DesignError as other:
                p, q = exc.problems[0], other.problems[0]
                if q.path.startswith("design."):
                    raise          # a block plant whose option is wrong: the option's error
                note = f"; nor is it a block strict-feedback plant: {q.message}"
                raise DesignError((Problem(p.file, p.path, p.line, p.message + note),)
                                  + exc.problems[1:]) from None
    try:
        return getattr(strict_feedback, name)(plant, options)
    except DesignError as exc:
        hint = triangular.order_hint(plant, name)
        if hint is None:
            raise
        p = exc.problems[0]
        raise DesignError((Problem(p.file, p.path, p.line, p.message + "; " + hint),)
                          + exc.problems[1:]) from None


def backstepping(plant: Plant, options: BacksteppingOptions) -> Design:
    """Backstepping (docs/theory.md §1): one chain, or triangular chains for several inputs."""
    return _run("backstepping", plant, options)


def adaptive_backstepping(plant: Plant, options: AdaptiveBacksteppingOptions) -> Design:
    """Adaptive backstepping, one estimate per step (docs/theory.md §3): one chain or triangular."""
    return _run("adaptive_backstepping", plant, options)


def tuning_functions(plant: Plant, options: AdaptiveBacksteppingOptions) -> Design:
    """Tuning functions, one estimate of θ (docs/theory.md §2): one chain or triangular."""
    return _run("tuning_functions", plant, options)
