"""Expression printers for the generated NumPy and C code.

Small, explicit printers over the expression kinds a design can produce, so that
the output is stable across SymPy versions and deterministic: integer powers
become products, rationals become float literals, ``Piecewise`` becomes
``np.where`` (with every branch's denominators, square roots and logarithms
guarded by the branch's mask, so no branch warns or produces 0/0) or a C
conditional (only the selected branch runs).
"""
from __future__ import annotations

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


class _Printer:
    functions: dict = {}
    lang = ""

    def __init__(self):
        self._guard = None     # current Piecewise branch mask (NumPy)

    # -- entry -----------------------------------------------------------------
    def doprint(self, expr) -> str:
        return self._p(sp.sympify(expr))[0]

    def _wrap(self, expr, prec) -> str:
        s, p = self._p(expr)
        return f"({s})" if p < prec else s

    def _p(self, e):
        if e.is_Symbol:
            return e.name, _PREC_ATOM
        if e.is_Number:
            s = number_literal(e)
            return (s, _PREC_ATOM) if not s.startswith("-") else (s, _PREC_ADD)
        if e is sp.pi:
            return self.pi(), _PREC_ATOM
        if e is sp.E:
            return self.call("exp", [number_literal(1)]), _PREC_ATOM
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
            elif f.is_Rational and f.q != 1:
                if f.p != 1:
                    num.append(sp.Integer(f.p))
                den.append(sp.Integer(f.q))
            else:
                num.append(f)
        num_s = "*".join(self._wrap(f, _PREC_MUL) for f in num) if num else number_literal(1)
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
                return f"{number_literal(1)}/{self._guarded(self._wrap(b ** (-k), _PREC_POW + 1))}", _PREC_MUL
            if k <= MAX_PRODUCT_POWER:
                bs = self._wrap(b, _PREC_POW + 1)
                return "*".join([bs] * k), _PREC_MUL
            return self.call("pow", [self.doprint(b), number_literal(k)]), _PREC_ATOM
        if x == sp.Rational(1, 2):
            return self.call("sqrt", [self._guarded_arg(self.doprint(b))]), _PREC_ATOM
        if x == sp.Rational(-1, 2):
            return (f"{number_literal(1)}/"
                    f"{self._guarded(self.call('sqrt', [self._guarded_arg(self.doprint(b))]))}"), _PREC_MUL
        if x.is_Rational and x.q == 2 and x.p > 0:
            k = int(x.p // 2)
            return self._p(sp.Mul(b ** k, sp.sqrt(b), evaluate=False))
        return self.call("pow", [self._guarded_arg(self.doprint(b)), self.doprint(x)]), _PREC_ATOM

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

    def minmax(self, e):
        fn = "np.minimum" if isinstance(e, sp.Min) else "np.maximum"
        args = [self.doprint(a) for a in e.args]
        out = args[0]
        for a in args[1:]:
            out = f"{fn}({out}, {a})"
        return out

    def logic(self, e):
        if e is sp.true:
            return "True"
        if e is sp.false:
            return "False"
        if isinstance(e, sp.Not):
            return f"np.logical_not({self.doprint(e.args[0])})"
        fn = "np.logical_and" if isinstance(e, sp.And) else "np.logical_or"
        args = [self.doprint(a) for a in e.args]
        out = args[0]
        for a in args[1:]:
            out = f"{fn}({out}, {a})"
        return out

    def piecewise(self, e):
        # masks m_k = c_k and not any earlier c_j; the last branch must be unconditional
        pieces = list(e.args)
        if pieces[-1][1] is not sp.true:
            raise ValueError("a Piecewise in a law needs a final unconditional branch")
        outer = self._guard
        conds = [self.doprint(c) for _, c in pieces[:-1]]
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
        out = values[-1]
        for c, v in zip(reversed(conds), reversed(values[:-1])):
            out = f"np.where({c}, {v}, {out})"
        return out


class CPrinter(_Printer):
    lang = "C"
    functions = {"sin": "sin", "cos": "cos", "tan": "tan", "exp": "exp", "log": "log",
                 "sqrt": "sqrt", "tanh": "tanh", "sinh": "sinh", "cosh": "cosh", "atan": "atan",
                 "atan2": "atan2", "asin": "asin", "acos": "acos", "Abs": "fabs", "pow": "pow"}

    def pi(self):
        return "3.141592653589793"

    def call(self, name, args):
        if name == "sign":
            a = args[0]
            return f"(double)(({a}) > 0.0) - (double)(({a}) < 0.0)"
        return f"{self.functions[name]}({', '.join(args)})"

    def _p(self, e):
        if isinstance(e, sp.sign):
            a = self.doprint(e.args[0])
            return f"((double)(({a}) > 0.0) - (double)(({a}) < 0.0))", _PREC_ATOM
        return super()._p(e)

    def minmax(self, e):
        fn = "fmin" if isinstance(e, sp.Min) else "fmax"
        args = [self.doprint(a) for a in e.args]
        out = args[0]
        for a in args[1:]:
            out = f"{fn}({out}, {a})"
        return out

    def logic(self, e):
        if e is sp.true:
            return "1"
        if e is sp.false:
            return "0"
        if isinstance(e, sp.Not):
            return f"(!({self.doprint(e.args[0])}))"
        op = " && " if isinstance(e, sp.And) else " || "
        return "(" + op.join(f"({self.doprint(a)})" for a in e.args) + ")"

    def piecewise(self, e):
        pieces = list(e.args)
        if pieces[-1][1] is not sp.true:
            raise ValueError("a Piecewise in a law needs a final unconditional branch")
        out = f"({self.doprint(pieces[-1][0])})"
        for expr, c in reversed(pieces[:-1]):
            out = f"(({self.doprint(c)}) ? ({self.doprint(expr)}) : {out})"
        return out
