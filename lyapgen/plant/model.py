"""The plant as lyapgen sees it after reading: symbols, expressions, options."""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Mapping, Optional

import sympy as sp

from ..errors import DesignError, Problem
from .options import DesignOptions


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
class Actuator:
    """The motor of one coordinate (``actuators:``): L i' = −R i + v, torque K_t i.

    ``inductance`` > 0, ``resistance`` ≥ 0 and ``torque_constant`` ≠ 0 are exact numbers
    (checked by the loader); ``current`` is the motor current's state symbol.
    """

    coordinate: sp.Symbol
    current: sp.Symbol
    inductance: sp.Expr
    resistance: sp.Expr
    torque_constant: sp.Expr


@dataclass(frozen=True)
class SimulationSpec:
    parameters: dict           # Symbol -> Rational: the true values of unknown parameters
    x0: tuple                  # Rationals, one per state
    xi0: Optional[tuple]       # Rationals or None (use the design's XI0)
    t_final: sp.Rational
    reference: Optional[object]  # Expr in t; for mechanical plants a tuple, one per coordinate
    disturbance: Optional[object]  # matched δ(x, t) (u + δ), or {state Symbol: additive term}
    checks: dict = field(default_factory=dict)  # simulation.checks: name -> positive Rational


@dataclass(frozen=True)
class Plant:
    """A validated plant file.

    ``dynamics`` holds x' = f(x, u, θ) with the known parameters replaced by
    their values and the unknown ones as symbols (``unknowns``), in ``states``
    order. Mechanical plants (``kind == "mechanical"``) have ``dynamics = None``
    and carry ``coordinates``, ``velocities`` and the energies instead; their
    state vector is ``coordinates + velocities`` (``+ currents`` with ``actuators``: one
    :class:`Actuator` per coordinate, and the inputs are then the motor voltages).

    ``options`` are the typed ``design:`` options (:mod:`lyapgen.plant.options`);
    ``lines`` maps every dotted path of the file (``dynamics.x1``,
    ``design.gains.c[1]``) to its line, for errors located at a key.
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
    options: DesignOptions = field(repr=False)
    lines: Mapping[str, int] = field(default_factory=dict, repr=False, compare=False)
    simulation: Optional[SimulationSpec] = None
    coordinates: tuple = ()
    velocities: tuple = ()
    kinetic_energy: Optional[sp.Expr] = None
    potential_energy: Optional[sp.Expr] = None
    inertia_matrix: Optional[sp.Matrix] = None
    t: sp.Symbol = sp.Symbol("t", real=True)
    outputs: tuple = ()        # every tracked output (``output`` is the first); () regulates
    actuators: tuple = ()      # Actuator records, coordinate order; () = inputs are the forces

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

    def line(self, dotted: str) -> Optional[int]:
        """The line of the key at a dotted path (for a block value, its key's line)."""
        return self.lines.get(dotted)

    def error(self, dotted: str, message: str) -> DesignError:
        """A DesignError located at the key ``dotted`` (``dynamics.x1``, ``output``)."""
        return DesignError(Problem(self.file, dotted, self.line(dotted), message))

    def names(self) -> dict:
        """Every symbol a dynamics expression may use, by name."""
        out = {s.name: s for s in self.states}
        out.update({s.name: s for s in self.inputs})
        out.update({p.name: p.symbol for p in self.parameters})
        return out


def design_error(plant: Plant, key: str, message: str) -> DesignError:
    """A DesignError located at the YAML key ``key`` (dotted path) of ``plant``'s file."""
    return plant.error(key, message)
