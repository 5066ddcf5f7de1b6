"""Reading gains from ``design.gains`` into :class:`Gain` records (SPEC §3 names)."""
from __future__ import annotations

import sympy as sp

from ..plant.model import Plant
from .result import Gain


def _node(plant: Plant, name: str):
    g = plant.design_node.get("gains")
    return None if g is None else g.get(name)


def _number(node, plant) -> sp.Rational:
    from ..plant.expr import parse_expression
    if node.is_map or node.is_seq:
        raise node.error("expected a number")
    v = parse_expression(node.value, {}, file=plant.file, path=node.path, line=node.line)
    if not v.is_number or not v.is_real:
        raise node.error(f"expected a number, got {node.value!r}")
    return sp.nsimplify(v) if not v.is_Rational else v


def _positive(value, node, name):
    if not value > 0:
        raise node.error(f"gain {name} must be positive, got {value}")


def step_gains(plant: Plant, name: str, n: int, default) -> list:
    """``c: [2, 2, 2]`` or ``c: 2`` -> Gains c1..cn (each > 0)."""
    node = _node(plant, name)
    if node is None:
        values = [sp.nsimplify(default)] * n
    elif node.is_seq:
        if len(node.value) != n:
            raise node.error(f"{name} needs {n} values (one per step), got {len(node.value)}")
        values = [_number(v, plant) for v in node.value]
        for v, item in zip(values, node.value):
            _positive(v, item, name)
    else:
        v = _number(node, plant)
        _positive(v, node, name)
        values = [v] * n
    return [Gain(f"{name}{i + 1}", sp.Symbol(f"{name}{i + 1}", positive=True), v)
            for i, v in enumerate(values)]


def scalar_gain(plant: Plant, name: str, default, *, positive=True, nonnegative=False) -> Gain:
    node = _node(plant, name)
    v = sp.nsimplify(default) if node is None else _number(node, plant)
    if node is not None:
        if positive and not nonnegative:
            _positive(v, node, name)
        if nonnegative and v < 0:
            raise node.error(f"gain {name} must be nonnegative, got {v}")
    sym = sp.Symbol(name, positive=True) if positive and not nonnegative else \
        sp.Symbol(name, nonnegative=True) if nonnegative else sp.Symbol(name, real=True)
    return Gain(name, sym, v)


def matrix_gain(plant: Plant, name: str, size: int, default, *, list_is_diagonal=True):
    """A symmetric positive definite gain matrix.

    Accepted forms: a scalar (``gamma: 2`` -> γ·I, one gain ``gamma``), a list
    (a diagonal, gains ``name1..``), or a list of rows (gains ``name_i_j``,
    row-major). Returns ``(Matrix, [Gain, ...], proof_subs)`` where
    ``proof_subs`` maps each entry below the diagonal to its mirror image, so
    that proofs use the symmetry the design relies on.
    """
    node = _node(plant, name)
    if node is None or not node.is_seq:
        g = scalar_gain(plant, name, default)
        return sp.eye(size) * g.symbol, [g], {}
    items = node.value
    if items and all(not i.is_seq for i in items):
        if not list_is_diagonal:
            raise node.error(f"{name} must be a scalar or a {size}x{size} matrix (list of rows)")
        if len(items) != size:
            raise node.error(f"{name} needs {size} diagonal entries, got {len(items)}")
        gains = []
        for i, item in enumerate(items):
            v = _number(item, plant)
            _positive(v, item, name)
            gains.append(Gain(f"{name}{i + 1}", sp.Symbol(f"{name}{i + 1}", positive=True), v))
        return sp.diag(*[g.symbol for g in gains]), gains, {}
    if len(items) != size or any(not r.is_seq or len(r.value) != size for r in items):
        raise node.error(f"{name} must be a {size}x{size} matrix (a list of {size} rows of {size})")
    vals = sp.Matrix([[_number(c, plant) for c in r.value] for r in items])
    if vals != vals.T:
        raise node.error(f"{name} must be symmetric")
    try:
        import numpy as np
        ok = bool(np.all(np.linalg.eigvalsh(np.array(vals.evalf(), dtype=float)) > 0))
    except Exception:  # pragma: no cover
        ok = False
    if not ok:
        raise node.error(f"{name} must be positive definite")
    gains, syms = [], []
    for i in range(size):
        row = []
        for j in range(size):
            s = sp.Symbol(f"{name}_{i + 1}_{j + 1}", real=True)
            gains.append(Gain(s.name, s, vals[i, j]))
            row.append(s)
        syms.append(row)
    M = sp.Matrix(syms)
    subs = {M[i, j]: M[j, i] for i in range(size) for j in range(size) if i > j}
    return M, gains, subs
