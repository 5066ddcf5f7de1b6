"""The plant as lyapgen sees it after reading: symbols, expressions, options."""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Optional

import sympy as sp

from ..errors import DesignError, Problem
from .yamlsrc import YNode


@dataclass(frozen=True)
class Parameter:
    """A constant of the plant. Known ones carry ``value``; unknown ones are estimated."""

    name: str
    symbol: sp.Symbol
    unknown: bool
    value: Optional[sp.Rational] = None      # known parameters
    nominal: sp.Rational = sp.Integer(0)     # initial estimate of an unknown one
    sign: Optional[str] = None               # "positive" | "negative" | None
    bounds: Optional[tuple] = None           # (lo, hi) rationals


@dataclass(frozen=True)
class SimulationSpec:
    parameters: dict           # Symbol -> Rational: the true values of unknown parameters
    x0: tuple                  # Rationals, one per state
    xi0: Optional[tuple]       # Rationals or None (use the design's XI0)
    t_final: sp.Rational
    reference: Optional[object]  # Expr in t; for mechanical plants a tuple, one per coordinate
    disturbance: Optional[sp.Expr]
    node: YNode = field(repr=False, compare=False, default=None)


@dataclass(frozen=True)
class Plant:
    """A validated plant file.

    ``dynamics`` holds x' = f(x, u, θ) with the known parameters replaced by
    their values and the unknown ones as symbols (``unknowns``), in ``states``
    order. Mechanical plants (``kind == "mechanical"``) have ``dynamics = None``
    and carry ``coordinates``, ``velocities`` and the energies instead; their
    state vector is ``coordinates + velocities``.
    """

    name: str
    description: str
    file: str
    sha256: str
    kind: str
    states: tuple
    inputs: tuple
    parameters: tuple
    dynamics: Optional[tuple]
    output: Optional[sp.Symbol]
    method: str
    cancellation: str
    design_node: YNode = field(repr=False)
    root: YNode = field(repr=False)
    simulation: Optional[SimulationSpec] = None
    coordinates: tuple = ()
    velocities: tuple = ()
    kinetic_energy: Optional[sp.Expr] = None
    potential_energy: Optional[sp.Expr] = None
    inertia_matrix: Optional[sp.Matrix] = None
    t: sp.Symbol = sp.Symbol("t", real=True)
    outputs: tuple = ()        # every tracked output (``output`` is the first); () regulates

    # -- helpers --------------------------------------------------------------
    @property
    def unknowns(self) -> tuple:
        return tuple(p.symbol for p in self.parameters if p.unknown)

    @property
    def unknown_parameters(self) -> tuple:
        return tuple(p for p in self.parameters if p.unknown)

    @property
    def known_values(self) -> dict:
        return {p.symbol: p.value for p in self.parameters if not p.unknown}

    def parameter(self, name: str) -> Parameter:
        for p in self.parameters:
            if p.name == name:
                return p
        raise KeyError(name)

    def node(self, dotted: str) -> Optional[YNode]:
        """The YAML node at a dotted path (``dynamics.x1``), or None."""
        node = self.root
        for part in dotted.split("."):
            if node is None or not node.is_map:
                return None
            node = node.get(part)
        return node

    def line(self, dotted: str) -> Optional[int]:
        """The line of the key at a dotted path (for a block value, its key's line)."""
        node = self.node(dotted)
        return node.head_line if node is not None else None

    def names(self) -> dict:
        """Every symbol a dynamics expression may use, by name."""
        out = {s.name: s for s in self.states}
        out.update({s.name: s for s in self.inputs})
        out.update({p.name: p.symbol for p in self.parameters})
        return out


def design_error(plant: Plant, key: str, message: str) -> DesignError:
    """A DesignError located at the YAML key ``key`` (dotted path) of ``plant``'s file."""
    return DesignError(Problem(plant.file, key, plant.line(key), message))
