"""Named intermediate quantities with chain-rule differentiation.

Backstepping differentiates each virtual control again at every step. Expanded,
the law grows exponentially with the order; kept as a directed acyclic graph of
named quantities (z_i, α_i, their partial derivatives) it grows polynomially.
:class:`Graph` keeps an ordered list of definitions ``s = expr(base, earlier s)``
and differentiates through them:

    ∂e/∂v = (∂e/∂v)|explicit + Σ_s (∂e/∂s) · ∂s/∂v,

where every ∂s/∂v is itself a named, memoised quantity. Mixed partials are
memoised by the multiset of variables, so ∂²α/∂x1∂x2 is built once.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Iterable, Sequence

import symengine as se
import sympy as sp

from ..errors import DesignError


@dataclass(frozen=True)
class _Def:
    symbol: sp.Symbol
    expr: sp.Expr
    deps: frozenset          # base variables it depends on
    stem: str                # quantity it is a derivative of (its own name if none)
    wrt: tuple               # derivative multiset, canonical order


class Graph:
    """An ordered DAG of named intermediates over a set of base variables."""

    def __init__(self, base: Sequence[sp.Symbol] = ()):
        self._defs: dict = {}          # symbol -> _Def, insertion (= topological) order
        self._by_name: dict = {}
        self._order: dict = {}         # base variable -> canonical index
        self._partials: dict = {}      # (stem, wrt) -> Expr
        self._stems: dict = {}         # stem -> the underived symbol
        self._positions: dict = {}     # symbol -> position in definition order
        self._grads: dict = {}         # symbol -> {free symbol: ∂expr/∂symbol}
        for b in base:
            self.add_base(b)

    # -- building ---------------------------------------------------------------
    def add_base(self, var: sp.Symbol) -> None:
        if var not in self._order:
            self._order[var] = len(self._order)

    def define(self, name: str, expr, *, keep: bool = False) -> sp.Expr:
        """Name ``expr`` as the intermediate ``<name>_`` and return its symbol.

        Atoms (numbers, symbols) are returned as they are, unless ``keep``.
        """
        expr = sp.sympify(expr)
        if expr.has(sp.DiracDelta):
            raise DesignError(f"the design needs the derivative of a non-smooth function in "
                              f"{name}; backstepping needs smooth dynamics")
        if not keep and (expr.is_Atom or (expr.is_Mul and len(expr.args) == 2
                                         and expr.args[0] == -1 and expr.args[1].is_Symbol)):
            return expr
        return self._new(name, expr, stem=None, wrt=())

    def _new(self, name, expr, stem, wrt) -> sp.Symbol:
        sym_name = name + "_"
        k = 2
        while sym_name in self._by_name:
            sym_name = f"{name}{k}_"
            k += 1
        sym = sp.Symbol(sym_name, real=True)
        d = _Def(sym, expr, self.deps(expr), stem or sym_name, wrt)
        self._defs[sym] = d
        self._positions[sym] = len(self._positions)
        self._by_name[sym_name] = sym
        if stem is None:
            self._stems[sym_name] = sym
        return sym

    # -- queries ---------------------------------------------------------------
    def is_intermediate(self, s) -> bool:
        return s in self._defs

    def definition(self, s: sp.Symbol) -> sp.Expr:
        return self._defs[s].expr

    def stem(self, s: sp.Symbol) -> sp.Symbol:
        """The underived quantity ``s`` is a partial derivative of (``s`` itself if none)."""
        return self._stems[self._defs[s].stem]

    def is_derivative(self, s: sp.Symbol) -> bool:
        return bool(self._defs[s].wrt)

    def deps(self, expr) -> frozenset:
        """Base variables ``expr`` depends on, through the intermediates."""
        out = set()
        for s in sp.sympify(expr).free_symbols:
            d = self._defs.get(s)
            if d is not None:
                out |= d.deps
            else:
                out.add(s)
        return frozenset(out)

    def intermediates_in(self, expr) -> list:
        syms = [s for s in sp.sympify(expr).free_symbols if s in self._defs]
        return sorted(syms, key=self._index)

    def _index(self, s) -> int:
        return self._positions[s]

    def __len__(self) -> int:
        return len(self._defs)

    # -- differentiation -------------------------------------------------------
    def diff(self, expr, var: sp.Symbol) -> sp.Expr:
        """Total partial derivative of ``expr`` with respect to the base variable ``var``."""
        expr = sp.sympify(expr)
        if var in self._defs:
            raise ValueError(f"{var} is an intermediate, not a base variable")
        if var not in self.deps(expr):
            return sp.Integer(0)
        if expr in self._defs:
            return self.partial(expr, var)
        return self._chain(_gradient(expr), var)

    def _chain(self, grad: dict, var) -> sp.Expr:
        terms = []
        for sym, g in grad.items():
            if sym == var:
                terms.append(g)
            elif sym in self._defs and var in self._defs[sym].deps:
                d = self.partial(sym, var)
                if d != 0:
                    terms.append(g * d)
        return sp.Add(*terms)

    def partial(self, s: sp.Symbol, var: sp.Symbol) -> sp.Expr:
        """∂s/∂var for an intermediate ``s``, named and memoised."""
        d = self._defs[s]
        if var not in d.deps:
            return sp.Integer(0)
        self.add_base(var)
        wrt = tuple(sorted(d.wrt + (var,), key=lambda v: (self._order.get(v, 1 << 30), v.name)))
        key = (d.stem, wrt)
        if key not in self._partials:
            grad = self._grads.get(s)
            if grad is None:
                grad = self._grads[s] = _gradient(d.expr)
            value = self._chain(grad, var)
            stem_name = d.stem[:-1]
            name = "d" + stem_name + "".join(f"_d{v.name}" for v in wrt)
            if value.is_Atom:
                self._partials[key] = value
            else:
                self._partials[key] = self._new(name, value, stem=d.stem, wrt=wrt)
        return self._partials[key]

    def gradient(self, expr, variables: Iterable[sp.Symbol]) -> list:
        return [self.diff(expr, v) for v in variables]

    def total_derivative(self, expr, rates: dict) -> sp.Expr:
        """d/dt expr along ``rates`` (base variable -> its time derivative)."""
        return sp.Add(*[self.diff(expr, v) * rate for v, rate in rates.items() if rate != 0])

    # -- output ----------------------------------------------------------------
    def assignments(self, outputs: Iterable) -> list:
        """The definitions ``outputs`` need, as (symbol, expr) pairs in dependency order."""
        need = set()
        stack = [s for e in outputs for s in sp.sympify(e).free_symbols if s in self._defs]
        while stack:
            s = stack.pop()
            if s in need:
                continue
            need.add(s)
            stack.extend(t for t in self._defs[s].expr.free_symbols if t in self._defs and t not in need)
        return [(s, d.expr) for s, d in self._defs.items() if s in need]

    def inline(self, exprs: Sequence, only: Iterable | None = None, keep=None) -> list:
        """Substitute definitions into ``exprs``.

        All of them by default; only those in ``only`` if given; none for which
        the predicate ``keep(symbol)`` is true.
        """
        exprs = [sp.sympify(e) for e in exprs]
        only = None if only is None else set(only)
        values: dict = {}
        for s, e in self.assignments(exprs):
            if (only is None or s in only) and not (keep is not None and keep(s)):
                values[s] = e.xreplace(values)
        return [e.xreplace(values) for e in exprs]


def _gradient(expr: sp.Expr) -> dict:
    """∂expr/∂s for every free symbol s of expr, in a deterministic order.

    SymEngine differentiates some 50 times faster than SymPy; the results come
    back as SymPy expressions over the original symbols. Anything SymEngine
    cannot differentiate cleanly (an unevaluated derivative) falls back to SymPy.
    """
    syms = sorted(expr.free_symbols, key=lambda v: v.name)
    by_name = {v.name: v for v in syms}
    out = {}
    try:
        se_expr = se.sympify(expr)
    except Exception:  # pragma: no cover - SymEngine lacks a function
        se_expr = None
    for v in syms:
        d = None
        if se_expr is not None:
            try:
                raw = se_expr.diff(se.Symbol(v.name))
                d = _from_symengine(raw, by_name)
            except Exception:  # pragma: no cover
                d = None
            if d is not None and d.has(sp.Derivative, sp.Subs):
                d = None
        if d is None:
            d = expr.diff(v)
        if d != 0:
            out[v] = d
    return out


def _from_symengine(raw, by_name: dict) -> sp.Expr:
    e = sp.sympify(raw)
    rename = {s: by_name[s.name] for s in e.free_symbols if s.name in by_name and s != by_name[s.name]}
    return e.xreplace(rename) if rename else e
