"""Expression printers for the generated NumPy and C code.

Small, explicit printers over the expression kinds a design can produce, so that
the output is stable across SymPy versions and deterministic: integer powers
become products, rationals become float literals, ``Piecewise`` becomes
``np.where`` (with every branch's denominators, square roots and logarithms
guarded by the branch's mask, so no branch warns or produces 0/0) or a C
conditional (only the selected branch runs).

``Min``/``Max``, the logical connectives and ``Piecewise`` are printed by one
code path from each printer's :class:`Syntax` table.  The three-address NumPy
kernels built on :class:`NumPyPrinter` are in :mod:`lyapgen.codegen.kernel`.
"""
from __future__ import annotations

from dataclasses import dataclass

import sympy as sp

MAX_PRODUCT_POWER = 16

_PREC_ATOM, _PREC_POW, _PREC_MUL, _PREC_ADD, _PREC_CMP = 5, 4, 3, 2, 1


def number_literal(value) -> str:
    """A round-trip float literal (``repr``) for a SymPy number or float."""
    v = float(value)
    if v != v or v in (float("inf"), float("-inf")):
        raise ValueError(f"non-finite constant {value} in a generated law")
    s = repr(v)
    if "e" not in s and "." not in s:
        s += ".0"
    return s


def long_decimal(r) -> bool:
    """A rational that is a decimal of more than six places (q divides 10^k, q > 10^6), such
    as a rounded Riccati solution made exact: printed as its decimal literal, which gives the
    same double as the division p/q would, in one constant instead of a division."""
    q = int(r.q)
    if q <= 10 ** 6:
        return False
    for f in (2, 5):
        while q % f == 0:
            q //= f
    return q == 1


@dataclass(frozen=True)
class Syntax:
    """How a printer spells ``Min``/``Max``, the logical connectives and a conditional.

    ``min``/``max`` are function names (with ``{s}`` for the printer's <math.h> suffix);
    ``variadic`` calls them once on all arguments, otherwise as nested binary calls.
    ``and_``/``or_`` are a function name (nested binary calls) or, with ``infix``, the
    operator joining the parenthesised operands.  ``not_`` and ``conditional`` are format
    templates; ``last`` formats the final (unconditional) branch of a ``Piecewise``.
    """

    min: str
    max: str
    variadic: bool
    true: str
    false: str
    not_: str
    and_: str
    or_: str
    infix: bool
    conditional: str       # fields {c} (condition), {v} (its value), {out} (otherwise)
    last: str = "({v})"


def _nested(fn, args) -> str:
    """``fn(fn(a, b), c)``: an n-ary function as nested binary calls."""
    out = args[0]
    for a in args[1:]:
        out = f"{fn}({out}, {a})"
    return out


class _Printer:
    functions: dict = {}
    lang = ""
    syntax: Syntax
    suffix = ""           # of the <math.h> functions: "" (double) or "f" (float)

    def __init__(self):
        self._guard = None     # current Piecewise branch mask (NumPy)

    # -- entry -----------------------------------------------------------------
    def doprint(self, expr) -> str:
        return self._p(sp.sympify(expr))[0]

    def number(self, value) -> str:
        """The literal of a constant (a round-trip double by default)."""
        return number_literal(value)

    def _wrap(self, expr, prec) -> str:
        s, p = self._p(expr)
        return f"({s})" if p < prec else s

    def _p(self, e):
        if e.is_Symbol:
            return e.name, _PREC_ATOM
        if e.is_Number:
            s = self.number(e)
            return (s, _PREC_ATOM) if not s.startswith("-") else (s, _PREC_ADD)
        if e is sp.pi:
            return self.pi(), _PREC_ATOM
        if e is sp.E:
            return self.call("exp", [self.number(1)]), _PREC_ATOM
        if e.is_Add:
            return self._add(e)
        if e.is_Mul:
            return self._mul(e)
        if e.is_Pow:
            return self._pow(e)
        if isinstance(e, sp.Piecewise):
            return self.piecewise(e), _PREC_ATOM
        if isinstance(e, sp.core.relational.Relational):
            op = {"==": "==", "!=": "!=", "<": "<", "<=": "<=", ">": ">", ">=": ">="}[e.rel_op]
            return f"{self._wrap(e.lhs, _PREC_ADD)} {op} {self._wrap(e.rhs, _PREC_ADD)}", _PREC_CMP
        if isinstance(e, (sp.And, sp.Or, sp.Not)) or e in (sp.true, sp.false):
            return self.logic(e), _PREC_ATOM
        if isinstance(e, (sp.Min, sp.Max)):
            return self.minmax(e), _PREC_ATOM
        if isinstance(e, sp.Function):
            name = type(e).__name__
            if name not in self.functions:
                raise ValueError(f"cannot print function {name} in {self.lang}")
            return self.call(name, [self.doprint(a) for a in e.args]), _PREC_ATOM
        raise ValueError(f"cannot print {type(e).__name__} ({e}) in {self.lang}")

    def _add(self, e):
        parts = []
        for i, term in enumerate(e.args):
            neg = term.could_extract_minus_sign()
            body = self._wrap(-term if neg else term, _PREC_ADD + (1 if i or neg else 0))
            if i == 0:
                parts.append(f"-{self._wrap(-term, _PREC_MUL)}" if neg else body)
            else:
                parts.append(f" - {body}" if neg else f" + {body}")
        return "".join(parts), _PREC_ADD

    def _mul(self, e):
        coeff, rest = e.as_coeff_Mul()
        if coeff.is_negative:
            inner = self._wrap(-e, _PREC_MUL)
            return f"-{inner}", _PREC_ADD
        num, den = [], []
        for f in sp.Mul.make_args(e):
            if f.is_Pow and f.exp.is_Rational and f.exp.is_negative:
                den.append(f.base ** (-f.exp))
            elif f.is_Rational and f.q != 1 and not long_decimal(f):
                if f.p != 1:
                    num.append(sp.Integer(f.p))
                den.append(sp.Integer(f.q))
            else:
                num.append(f)
        num_s = "*".join(self._wrap(f, _PREC_MUL) for f in num) if num else self.number(1)
        if not den:
            return num_s, _PREC_MUL
        den_s = [self._guarded(self._wrap(f, _PREC_POW + 1) if len(den) == 1 else
                               self._wrap(f, _PREC_MUL)) for f in den]
        if len(den) == 1:
            d = den_s[0]
        else:
            d = "(" + "*".join(den_s) + ")"
        return f"{num_s}/{d}", _PREC_MUL

    def _pow(self, e):
        b, x = e.base, e.exp
        if x.is_Integer:
            k = int(x)
            if k < 0:
                den = self._guarded(self._wrap(b ** (-k), _PREC_POW + 1))
                return f"{self.number(1)}/{den}", _PREC_MUL
            if k <= MAX_PRODUCT_POWER:
                bs = self._wrap(b, _PREC_POW + 1)
                return "*".join([bs] * k), _PREC_MUL
            return self.call("pow", [self.doprint(b), self.number(k)]), _PREC_ATOM
        if x == sp.Rational(1, 2):
            return self.call("sqrt", [self._guarded_arg(self.doprint(b))]), _PREC_ATOM
        if x == sp.Rational(-1, 2):
            den = self._guarded(self.call("sqrt", [self._guarded_arg(self.doprint(b))]))
            return f"{self.number(1)}/{den}", _PREC_MUL
        if x.is_Rational and x.q == 2 and x.p > 0:
            k = int(x.p // 2)
            return self._p(sp.Mul(b ** k, sp.sqrt(b), evaluate=False))
        return self.call("pow", [self._guarded_arg(self.doprint(b)), self.doprint(x)]), _PREC_ATOM

    # -- table-driven: Min/Max, logic, Piecewise -------------------------------------
    def minmax(self, e):
        t = self.syntax
        fn = (t.min if isinstance(e, sp.Min) else t.max).format(s=self.suffix)
        args = [self.doprint(a) for a in e.args]
        return f"{fn}({', '.join(args)})" if t.variadic else _nested(fn, args)

    def logic(self, e):
        t = self.syntax
        if e is sp.true:
            return t.true
        if e is sp.false:
            return t.false
        if isinstance(e, sp.Not):
            return t.not_.format(self.doprint(e.args[0]))
        op = t.and_ if isinstance(e, sp.And) else t.or_
        if t.infix:
            return "(" + op.join(f"({self.doprint(a)})" for a in e.args) + ")"
        return _nested(op, [self.doprint(a) for a in e.args])

    def piecewise(self, e):
        """Fold the branches into the table's conditional; the last branch must be
        unconditional.  ``_branch_values`` prints each branch's value (NumPy guards it)."""
        pieces = list(e.args)
        if pieces[-1][1] is not sp.true:
            raise ValueError("a Piecewise in a law needs a final unconditional branch")
        conds = [self.doprint(c) for _, c in pieces[:-1]]
        values = self._branch_values(pieces, conds)
        t = self.syntax
        out = t.last.format(v=values[-1])
        for c, v in zip(reversed(conds), reversed(values[:-1])):
            out = t.conditional.format(c=c, v=v, out=out)
        return out

    def _branch_values(self, pieces, conds):
        return [self.doprint(expr) for expr, _ in pieces]

    # hooks for guarded evaluation (NumPy); identity by default
    def _guarded(self, s):
        return s

    def _guarded_arg(self, s):
        return s


class NumPyPrinter(_Printer):
    lang = "NumPy"
    functions = {"sin": "np.sin", "cos": "np.cos", "tan": "np.tan", "exp": "np.exp",
                 "log": "np.log", "sqrt": "np.sqrt", "tanh": "np.tanh", "sinh": "np.sinh",
                 "cosh": "np.cosh", "atan": "np.arctan", "atan2": "np.arctan2",
                 "asin": "np.arcsin", "acos": "np.arccos", "Abs": "np.abs", "sign": "np.sign",
                 "pow": "np.power"}
    # np.where evaluates every branch: each is printed under its mask (_branch_values)
    syntax = Syntax(min="np.minimum", max="np.maximum", variadic=False, true="True",
                    false="False", not_="np.logical_not({})", and_="np.logical_and",
                    or_="np.logical_or", infix=False, conditional="np.where({c}, {v}, {out})",
                    last="{v}")

    def pi(self):
        return "np.pi"

    def call(self, name, args):
        if name == "log" and self._guard is not None:
            args = [self._guarded_arg(a) for a in args]
        return f"{self.functions[name]}({', '.join(args)})"

    def _guarded(self, s):
        if self._guard is None:
            return s
        return f"np.where({self._guard}, {s}, 1.0)"

    def _guarded_arg(self, s):
        return self._guarded(s)

    def _branch_values(self, pieces, conds):
        # masks m_k = c_k and not any earlier c_j, within the enclosing branch's mask
        outer = self._guard
        masks, taken = [], None
        for c in conds:
            m = f"({c})" if taken is None else f"np.logical_and(np.logical_not({taken}), {c})"
            masks.append(m)
            taken = f"({c})" if taken is None else f"np.logical_or({taken}, {c})"
        masks.append(f"np.logical_not({taken})")
        if outer is not None:
            masks = [f"np.logical_and({outer}, {m})" for m in masks]
        values = []
        for (expr, _), m in zip(pieces, masks):
            self._guard = m
            values.append(self.doprint(expr))
        self._guard = outer
        return values


class CPrinter(_Printer):
    lang = "C"
    functions = {"sin": "sin", "cos": "cos", "tan": "tan", "exp": "exp", "log": "log",
                 "sqrt": "sqrt", "tanh": "tanh", "sinh": "sinh", "cosh": "cosh", "atan": "atan",
                 "atan2": "atan2", "asin": "asin", "acos": "acos", "Abs": "fabs", "pow": "pow"}

    syntax = Syntax(min="fmin{s}", max="fmax{s}", variadic=False, true="1", false="0",
                    not_="(!({}))", and_=" && ", or_=" || ", infix=True,
                    conditional="(({c}) ? ({v}) : {out})")

    real = "double"

    def pi(self):
        return self.number(sp.pi)

    def _sign(self, a):
        zero, T = self.number(0), self.real
        return f"(({T})(({a}) > {zero}) - ({T})(({a}) < {zero}))"

    def call(self, name, args):
        if name == "sign":
            return self._sign(args[0])
        return f"{self.functions[name]}{self.suffix}({', '.join(args)})"

    def _p(self, e):
        if isinstance(e, sp.sign):
            return self._sign(self.doprint(e.args[0])), _PREC_ATOM
        return super()._p(e)


class CFloatPrinter(CPrinter):
    """C in single precision: ``float`` literals (``1.5f``) and the f-suffixed <math.h>
    functions (``sinf``, ``fabsf``, ``fminf``), so nothing is promoted to double."""

    real = "float"
    suffix = "f"

    def number(self, value) -> str:
        return float_literal(value)


def float_literal(value) -> str:
    """The shortest literal that rounds to the same IEEE single as ``value`` (``0.1f``)."""
    import numpy as np
    v = np.float32(float(value))
    if not np.isfinite(v):
        raise ValueError(f"constant {value} is not finite in single precision")
    s = repr(float(v)) if float(v).is_integer() and abs(v) < 1e16 else np.format_float_positional(
        v, unique=True, trim="0") if 1e-4 <= abs(v) < 1e16 else np.format_float_scientific(
        v, unique=True, trim="0")
    if "e" not in s and "." not in s:
        s += ".0"
    if s.endswith("."):
        s += "0"
    return s + "f"


class MathPrinter(_Printer):
    """Python floats and the ``math`` module: the single-state fast path.

    Like C, a conditional evaluates only its selected branch.
    """

    lang = "Python math"
    functions = {"sin": "math.sin", "cos": "math.cos", "tan": "math.tan", "exp": "math.exp",
                 "log": "math.log", "sqrt": "math.sqrt", "tanh": "math.tanh", "sinh": "math.sinh",
                 "cosh": "math.cosh", "atan": "math.atan", "atan2": "math.atan2",
                 "asin": "math.asin", "acos": "math.acos", "Abs": "abs", "pow": "math.pow"}
    syntax = Syntax(min="min", max="max", variadic=True, true="True", false="False",
                    not_="(not ({}))", and_=" and ", or_=" or ", infix=True,
                    conditional="(({v}) if ({c}) else {out})")

    def pi(self):
        return "math.pi"

    def call(self, name, args):
        return f"{self.functions[name]}({', '.join(args)})"

    def _p(self, e):
        if isinstance(e, sp.sign):
            a = self.doprint(e.args[0])
            return f"(float(({a}) > 0.0) - float(({a}) < 0.0))", _PREC_ATOM
        return super()._p(e)
