"""Gain records from the typed ``design.gains`` option (docs/interface.md §3 names).

The loader has read every gain and checked its signs
(:func:`lyapgen.plant.design_options.read_gains`); here each design asks for the
gains it uses, with their sizes and defaults, and gets :class:`Gain` records
that say whether the value was given or defaulted. Size errors point at the
gain's key.
"""
from __future__ import annotations

import sympy as sp

from ..plant.options import Gains
from .result import Gain


def _default(value) -> sp.Expr:
    return sp.nsimplify(value)


def given_gain(name: str, value) -> Gain:
    """The positive gain ``name`` with a value the plant file gave (an option's number:
    σ, ν, a weight κ_i, a damping κ_i), exact."""
    return Gain(name, sp.Symbol(name, positive=True), sp.nsimplify(value))


def later_products(kappa) -> tuple:
    """ρ_i = Π_(j>i) κ_j for the κ_1..κ_r of one chain of steps: V = Σ ρ_i|z_i|²/2 is eq. 149's
    V_i = κ_i V_(i−1) + |z_i|²/2 unrolled (κ_1 never enters)."""
    return tuple(sp.Mul(*kappa[i + 1:]) for i in range(len(kappa)))


def step_gains(gains: Gains, name: str, n: int, default) -> list:
    """``c: [2, 2, 2]`` or ``c: 2`` -> Gains c1..cn (each > 0)."""
    spec = gains.get(name)
    if spec is None:
        values = [_default(default)] * n
    elif spec.form == "list":
        if len(spec.value) != n:
            raise spec.error(f"{name} needs {n} values (one per step), got {len(spec.value)}")
        values = list(spec.value)
    else:
        values = [spec.value] * n
    return [Gain(f"{name}{i + 1}", sp.Symbol(f"{name}{i + 1}", positive=True), v, spec is None)
            for i, v in enumerate(values)]


def scalar_gain(gains: Gains, name: str, default) -> Gain:
    """A positive scalar gain ``name`` (a list or a matrix is refused at its key)."""
    spec = gains.get(name)
    if spec is not None and spec.form != "scalar":
        raise spec.error(f"gain {name} is a number, got a list")
    v = _default(default) if spec is None else spec.value
    return Gain(name, sp.Symbol(name, positive=True), v, spec is None)


def matrix_gain(gains: Gains, name: str, size: int, default):
    """A symmetric positive definite gain matrix.

    Accepted forms: a scalar (``gamma: 2`` -> γ·I, one gain ``gamma``), a list
    (a diagonal, gains ``name1..``), or a list of rows (gains ``name_i_j``,
    row-major). Returns ``(Matrix, [Gain, ...], proof_subs)`` where
    ``proof_subs`` maps each entry below the diagonal to its mirror image, so
    that proofs use the symmetry the design relies on.
    """
    spec = gains.get(name)
    if spec is None or spec.form == "scalar":
        g = scalar_gain(gains, name, default)
        return sp.eye(size) * g.symbol, [g], {}
    if spec.form == "list":
        if len(spec.value) != size:
            raise spec.error(f"{name} needs {size} diagonal entries, got {len(spec.value)}")
        gains_ = [Gain(f"{name}{i + 1}", sp.Symbol(f"{name}{i + 1}", positive=True), v, False)
                  for i, v in enumerate(spec.value)]
        return sp.diag(*[g.symbol for g in gains_]), gains_, {}
    rows = spec.value
    if len(rows) != size or any(len(r) != size for r in rows):
        raise spec.error(f"{name} must be a {size}x{size} matrix (a list of {size} rows of {size})")
    vals = sp.Matrix(rows)
    if vals != vals.T:
        raise spec.error(f"{name} must be symmetric")
    try:
        import numpy as np
        ok = bool(np.all(np.linalg.eigvalsh(np.array(vals.evalf(), dtype=float)) > 0))
    except Exception:  # pragma: no cover
        ok = False
    if not ok:
        raise spec.error(f"{name} must be positive definite")
    gains_, syms = [], []
    for i in range(size):
        row = []
        for j in range(size):
            s = sp.Symbol(f"{name}_{i + 1}_{j + 1}", real=True)
            gains_.append(Gain(s.name, s, vals[i, j], False))
            row.append(s)
        syms.append(row)
    M = sp.Matrix(syms)
    subs = {M[i, j]: M[j, i] for i in range(size) for j in range(size) if i > j}
    return M, gains_, subs
