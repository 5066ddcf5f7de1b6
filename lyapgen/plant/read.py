"""The one number reader and the one expression reader of the plant layer.

Every number and every expression of a plant file (parameters, simulation values,
gains, design options) is read by :func:`number` or :func:`expression`; both go
through the safe parser of :mod:`lyapgen.plant.expr` and raise a
:class:`~lyapgen.errors.PlantError` at the value's file, key and line.
"""
from __future__ import annotations

from typing import Mapping, Optional

import sympy as sp

from .expr import parse_expression
from .yamlsrc import YNode, describe


def number(node: YNode, what: str = "a number") -> sp.Expr:
    """An exact real number (``0.7`` -> 7/10, ``pi/2``) written at ``node``."""
    v = node.value
    if isinstance(v, bool) or v is None or node.is_map or node.is_seq:
        raise node.error(f"expected {what}, got {describe(v)}")
    expr = parse_expression(v, {}, file=node.file, path=node.path, line=node.line)
    if not expr.is_number or not expr.is_real:
        raise node.error(f"expected {what}, got {v!r}")
    return expr


def positive(node: YNode, what: str) -> sp.Expr:
    """A number > 0 (``what`` names it in the messages: "gain c", "sigma")."""
    v = number(node, f"{what}: a number")
    if not v > 0:
        raise node.error(f"{what} must be positive, got {v}")
    return v


def expression(node: YNode, names: Mapping[str, sp.Symbol], hint: str = "",
               unavailable: Optional[Mapping[str, str]] = None) -> sp.Expr:
    """An expression in ``names`` written at ``node`` (a string or a number).

    ``hint`` is appended to the message for an undeclared name; ``unavailable``
    maps names that exist elsewhere in the file to why they cannot be used here.
    """
    if node.is_map or node.is_seq:
        raise node.error(f"expected an expression (a string or a number), got "
                         f"{describe(node.value)}")
    return parse_expression(node.value, names, file=node.file, path=node.path,
                            line=node.line, allowed_hint=hint, unavailable=unavailable)
