"""Exact and high-precision evaluation of expression DAGs, with forward-mode tangents.

Used by the randomised identity test of :mod:`lyapgen.verify`: the design's
Lyapunov function is evaluated with dual numbers (value, d/dt) at random points,
which gives V' along the closed loop without using the design's own symbolic
differentiation. Three domains:

* :class:`ModP` — exact arithmetic in the field of integers modulo the prime
  2⁶¹ − 1 (rational expressions only);
* :class:`HighPrecision` — mpmath floats at a chosen number of digits (any
  expression of docs/plant-file.md §1);
* :class:`Degree` — total-degree bounds (numerator, denominator) of rational
  functions, for the Schwartz–Zippel error bound.
"""
from __future__ import annotations

import math

import mpmath
import sympy as sp

P61 = (1 << 61) - 1
NEG = -math.inf


class NotRational(Exception):
    """The expression leaves the rational functions (a function call, a root)."""


class Singular(Exception):
    """Division by zero at this point."""


def is_rational_expression(exprs) -> bool:
    for e in exprs:
        for node in sp.preorder_traversal(sp.sympify(e)):
            if isinstance(node, (sp.Function, sp.Min, sp.Max)) or node.is_Function:
                return False
            if node.is_Pow and not node.exp.is_Integer:
                return False
            if node in (sp.pi, sp.E) or isinstance(node, (sp.Piecewise, sp.Integral)):
                return False
    return True


class ModP:
    """Dual numbers (a, b) over GF(2⁶¹ − 1)."""

    p = P61

    def const(self, r):
        r = sp.Rational(r) if not isinstance(r, sp.Float) else sp.Rational(repr(float(r)))
        num, den = int(r.p) % self.p, int(r.q) % self.p
        if den == 0:
            raise Singular()
        return (num * pow(den, -1, self.p) % self.p, 0)

    def add(self, a, b):
        return ((a[0] + b[0]) % self.p, (a[1] + b[1]) % self.p)

    def mul(self, a, b):
        return (a[0] * b[0] % self.p, (a[0] * b[1] + a[1] * b[0]) % self.p)

    def inv(self, a):
        if a[0] % self.p == 0:
            raise Singular()
        ia = pow(a[0], -1, self.p)
        return (ia, (-a[1] * ia * ia) % self.p)

    def powi(self, a, k):
        if k < 0:
            return self.powi(self.inv(a), -k)
        v = pow(a[0], k, self.p)
        d = k * pow(a[0], k - 1, self.p) * a[1] % self.p if k else 0
        return (v, d)

    def pow(self, a, e):
        if not e.is_Integer:
            raise NotRational()
        return self.powi(a, int(e))

    def func(self, name, args):
        raise NotRational()

    def is_zero(self, a, scale=None):
        return a % self.p == 0


class HighPrecision:
    """Dual numbers over mpmath floats."""

    def __init__(self, dps=60):
        self.ctx = mpmath.mp.clone() if hasattr(mpmath.mp, "clone") else mpmath.mp
        self.dps = dps

    def const(self, r):
        with mpmath.workdps(self.dps):
            if isinstance(r, sp.Float):       # a Float denotes the rational its repr prints as
                r = sp.Rational(repr(float(r)))
            return (mpmath.mpf(sp.N(r, self.dps + 10).__str__()) if not r.is_Rational
                    else mpmath.mpf(int(r.p)) / int(r.q), mpmath.mpf(0))

    def add(self, a, b):
        return (a[0] + b[0], a[1] + b[1])

    def mul(self, a, b):
        return (a[0] * b[0], a[0] * b[1] + a[1] * b[0])

    def inv(self, a):
        if a[0] == 0:
            raise Singular()
        return (1 / a[0], -a[1] / (a[0] * a[0]))

    def powi(self, a, k):
        if k < 0:
            return self.powi(self.inv(a), -k)
        if k == 0:
            return (mpmath.mpf(1), mpmath.mpf(0))
        return (a[0] ** k, k * a[0] ** (k - 1) * a[1])

    def pow(self, a, e):
        if e.is_Integer:
            return self.powi(a, int(e))
        ev = self.const(e)[0]
        if a[0] <= 0:
            raise Singular()
        v = a[0] ** ev
        return (v, ev * v / a[0] * a[1])

    def func(self, name, args):
        m = mpmath
        a = args[0]
        x, dx = a
        if name == "sin":
            return (m.sin(x), m.cos(x) * dx)
        if name == "cos":
            return (m.cos(x), -m.sin(x) * dx)
        if name == "tan":
            t = m.tan(x)
            return (t, (1 + t * t) * dx)
        if name == "exp":
            e = m.exp(x)
            return (e, e * dx)
        if name == "log":
            if x <= 0:
                raise Singular()
            return (m.log(x), dx / x)
        if name == "tanh":
            t = m.tanh(x)
            return (t, (1 - t * t) * dx)
        if name == "sinh":
            return (m.sinh(x), m.cosh(x) * dx)
        if name == "cosh":
            return (m.cosh(x), m.sinh(x) * dx)
        if name == "atan":
            return (m.atan(x), dx / (1 + x * x))
        if name == "asin":
            if abs(x) >= 1:
                raise Singular()
            return (m.asin(x), dx / m.sqrt(1 - x * x))
        if name == "acos":
            if abs(x) >= 1:
                raise Singular()
            return (m.acos(x), -dx / m.sqrt(1 - x * x))
        if name == "Abs":
            if x == 0:
                raise Singular()
            return (abs(x), m.sign(x) * dx)
        if name == "sign":
            if x == 0:
                raise Singular()
            return (m.sign(x), mpmath.mpf(0))
        if name == "atan2":
            (y, dy), (xx, dxx) = args
            r2 = xx * xx + y * y
            if r2 == 0:
                raise Singular()
            return (m.atan2(y, xx), (xx * dy - y * dxx) / r2)
        if name in ("Min", "Max"):
            pick = min if name == "Min" else max
            best = pick(args, key=lambda t: t[0])
            if sum(1 for t in args if t[0] == best[0]) > 1:
                raise Singular()
            return best
        raise NotRational(name)

    def is_zero(self, a, scale):
        return abs(a) <= mpmath.mpf(10) ** (-(self.dps - 15)) * max(scale, 1)


class Degree:
    """(numerator degree, denominator degree) bounds of value and tangent."""

    def const(self, r):
        return ((0, 0), (NEG, 0))

    def add(self, a, b):
        return (_dadd(a[0], b[0]), _dadd(a[1], b[1]))

    def mul(self, a, b):
        (n1, d1), (tn1, td1) = a
        (n2, d2), (tn2, td2) = b
        return ((n1 + n2, d1 + d2), _dadd((tn1 + n2, td1 + d2), (n1 + tn2, d1 + td2)))

    def inv(self, a):
        (n, d), (tn, td) = a
        # a = N/D, a' = T/S: 1/a = D/N, (1/a)' = -a'/a² = -T D²/(S N²)
        return ((d, n), (tn + 2 * d, td + 2 * n) if tn != NEG else (NEG, 0))

    def powi(self, a, k):
        (n, d), (tn, td) = a
        if k == 0:
            return ((0, 0), (NEG, 0))
        if k < 0:
            return self.powi(self.inv(a), -k)
        return ((k * n, k * d), ((k - 1) * n + tn, (k - 1) * d + td) if tn != NEG else (NEG, 0))

    def pow(self, a, e):
        return self.powi(a, int(e))

    def func(self, name, args):
        raise NotRational()


def _dadd(a, b):
    (n1, d1), (n2, d2) = a, b
    if n1 == NEG:
        return b
    if n2 == NEG:
        return a
    return (max(n1 + d2, n2 + d1), d1 + d2)


def evaluate(expr, env: dict, dom, cache: dict):
    """Evaluate a SymPy expression in domain ``dom``; symbols are looked up in ``env``."""
    hit = cache.get(expr)
    if hit is not None:
        return hit
    if expr.is_Symbol:
        try:
            val = env[expr]
        except KeyError:
            raise KeyError(f"no value for {expr}") from None
    elif expr.is_Number:
        val = dom.const(expr)
    elif expr in (sp.pi, sp.E):
        if isinstance(dom, (ModP, Degree)):
            raise NotRational()
        with mpmath.workdps(dom.dps):
            val = (+mpmath.pi if expr == sp.pi else mpmath.e, mpmath.mpf(0))
    elif expr.is_Add:
        args = [evaluate(a, env, dom, cache) for a in expr.args]
        val = args[0]
        for a in args[1:]:
            val = dom.add(val, a)
    elif expr.is_Mul:
        args = [evaluate(a, env, dom, cache) for a in expr.args]
        val = args[0]
        for a in args[1:]:
            val = dom.mul(val, a)
    elif expr.is_Pow:
        base = evaluate(expr.base, env, dom, cache)
        val = dom.pow(base, expr.exp)
    elif isinstance(expr, sp.Piecewise):
        val = None
        for e, c in expr.args:
            if _condition(c, env, dom, cache):
                val = evaluate(e, env, dom, cache)
                break
        if val is None:
            raise Singular()
    elif isinstance(expr, sp.Integral):
        val = _integral(expr, env, dom)
    elif isinstance(expr, (sp.Function, sp.Min, sp.Max)):
        args = [evaluate(a, env, dom, cache) for a in expr.args]
        val = dom.func(type(expr).__name__, args)
    else:
        raise NotRational(type(expr).__name__)
    cache[expr] = val
    return val


def _condition(c, env, dom, cache) -> bool:
    if c is sp.true or c == True:  # noqa: E712
        return True
    if c is sp.false or c == False:  # noqa: E712
        return False
    if not isinstance(dom, HighPrecision):
        raise NotRational()
    if isinstance(c, sp.And):
        return all(_condition(a, env, dom, cache) for a in c.args)
    if isinstance(c, sp.Or):
        return any(_condition(a, env, dom, cache) for a in c.args)
    if isinstance(c, sp.Not):
        return not _condition(c.args[0], env, dom, cache)
    if isinstance(c, sp.core.relational.Relational):
        a = evaluate(c.lhs, env, dom, cache)[0]
        b = evaluate(c.rhs, env, dom, cache)[0]
        op = c.rel_op
        return {"==": a == b, "!=": a != b, "<": a < b, "<=": a <= b, ">": a > b,
                ">=": a >= b}[op]
    raise NotRational(type(c).__name__)


def _integral(expr, env, dom):
    """A definite integral over one variable with numeric limits, value and tangent,
    by mpmath's tanh-sinh quadrature at the domain's precision (HighPrecision only)."""
    if not isinstance(dom, HighPrecision) or len(expr.limits) != 1 or len(expr.limits[0]) != 3:
        raise NotRational("Integral")
    var, lo, hi = expr.limits[0]
    lo, hi = dom.const(sp.sympify(lo))[0], dom.const(sp.sympify(hi))[0]
    f = expr.function

    def at(s, part):
        local = dict(env)
        local[var] = (mpmath.mpf(s), mpmath.mpf(0))
        return evaluate(f, local, dom, {})[part]
    with mpmath.workdps(dom.dps + 10):
        value = mpmath.quad(lambda s: at(s, 0), [lo, hi])
        tangent = mpmath.quad(lambda s: at(s, 1), [lo, hi])
    return (value, tangent)
