"""Rational expression DAGs in SymEngine as straight-line programs, evaluated modulo p.

The randomised identity test (:mod:`lyapgen.verify`) evaluates the design's
intermediates, V, the claim and the closed-loop rates at random points of
GF(p), p = 2⁶¹ − 1, and V' by forward-mode tangents. For a rational design
this module does it on the graph's SymEngine definitions directly: every
distinct node becomes one instruction (a symbol, a constant, a sum, a product
or an integer power of earlier instructions), so a point costs one pass over
the instructions for the values and one over the part V needs for the tangents,
and nothing is converted to SymPy. :func:`degrees` bounds the total degrees of
the same program (for the Schwartz–Zippel bound).
"""
from __future__ import annotations

import math

import symengine as se

from .evaluate import P61, NotRational, Singular, _dadd

SYM, CONST, ADD, MUL, POW = range(5)
NEG = -math.inf


class Program:
    """Instructions ``(kind, operand)`` in evaluation order.

    ``SYM``: a base variable by name; ``CONST``: (numerator, denominator);
    ``ADD``/``MUL``: a tuple of instruction indices; ``POW``: (index, integer exponent).
    """

    def __init__(self):
        self.ops: list = []
        self._memo: dict = {}          # SymEngine node -> instruction index
        self.symbols: dict = {}        # base variable name -> instruction index

    def bind(self, symbol, expr) -> int:
        """Compile ``expr`` and let the SymEngine ``symbol`` (an intermediate) denote it.
        (The recursion's depth is that of one definition: intermediates are symbols.)"""
        i = self.add(expr)
        self._memo[symbol] = i
        return i

    def add(self, e) -> int:
        """Compile the SymEngine expression ``e``; raises :class:`NotRational` outside
        the rational functions with rational (or floating-point) coefficients."""
        memo = self._memo
        hit = memo.get(e)
        if hit is not None:
            return hit
        kind = _KIND.get(type(e))
        if kind is ADD or kind is MUL:
            add = self.add
            i = self._emit(kind, tuple([add(a) for a in e.args]))
        elif kind is POW:
            base, ex = e.args
            if not isinstance(ex, se.Integer):
                raise NotRational("power")
            i = self._emit(POW, (self.add(base), int(ex)))
        elif kind is SYM or isinstance(e, se.Symbol):
            i = self.symbols[str(e)] = self._emit(SYM, str(e))
        elif e.is_Number:
            i = self._emit(CONST, _rational(e))
        else:
            raise NotRational(type(e).__name__)
        memo[e] = i
        return i

    def _emit(self, kind, operand) -> int:
        self.ops.append((kind, operand))
        return len(self.ops) - 1

    def reach(self, roots) -> list:
        """Indices of the instructions ``roots`` depend on, in evaluation order."""
        ops = self.ops
        seen = set()
        stack = list(roots)
        while stack:
            i = stack.pop()
            if i in seen:
                continue
            seen.add(i)
            kind, arg = ops[i]
            if kind in (ADD, MUL):
                stack.extend(arg)
            elif kind == POW:
                stack.append(arg[0])
        return sorted(seen)


_KIND = {se.Add: ADD, se.Mul: MUL, se.Pow: POW, se.Symbol: SYM}


def _rational(e):
    if isinstance(e, se.Integer):
        return int(e), 1
    if isinstance(e, se.Rational):
        p, q = e.get_num_den()
        return int(p), int(q)
    if isinstance(e, se.RealDouble):          # a float denotes the rational its repr prints as
        from fractions import Fraction
        f = Fraction(repr(float(e)))
        return f.numerator, f.denominator
    raise NotRational(type(e).__name__)


def values_mod_p(prog: Program, point: dict, p: int = P61) -> list:
    """The value of every instruction at ``point`` (name -> residue); raises
    :class:`Singular` on a division by zero."""
    val = [0] * len(prog.ops)
    for i, (kind, arg) in enumerate(prog.ops):
        if kind == ADD:
            s = 0
            for j in arg:
                s += val[j]
            val[i] = s % p
        elif kind == MUL:
            m = 1
            for j in arg:
                m = m * val[j] % p
            val[i] = m
        elif kind == POW:
            b, k = val[arg[0]], arg[1]
            if k < 0 and b == 0:
                raise Singular()
            val[i] = pow(b, k, p)
        elif kind == SYM:
            val[i] = point[arg] % p
        else:
            num, den = arg
            den %= p
            if den == 0:
                raise Singular()
            val[i] = num * pow(den, -1, p) % p
    return val


def tangents_mod_p(prog: Program, order: list, val: list, seed: dict, p: int = P61) -> dict:
    """d/dt of the instructions ``order`` (from :meth:`Program.reach`) with the base
    variables' derivatives ``seed`` (name -> residue, 0 if absent) and values ``val``."""
    ops = prog.ops
    tan: dict = {}
    for i in order:
        kind, arg = ops[i]
        if kind == ADD:
            s = 0
            for j in arg:
                s += tan[j]
            tan[i] = s % p
        elif kind == MUL:
            j0 = arg[0]
            v, t = val[j0], tan[j0]
            for j in arg[1:]:
                t = (v * tan[j] + t * val[j]) % p
                v = v * val[j] % p
            tan[i] = t
        elif kind == POW:
            j, k = arg
            tan[i] = k * pow(val[j], k - 1, p) * tan[j] % p if k else 0
        elif kind == SYM:
            tan[i] = seed.get(arg, 0) % p
        else:
            tan[i] = 0
    return tan


def degrees(prog: Program, order: list, rate_of: dict) -> tuple:
    """Total-degree bounds (numerator, denominator) of every instruction's value, and of
    the tangents of ``order`` when a base variable's derivative is the value of the
    instruction ``rate_of[name]`` (a base variable has degree 1, a constant 0)."""
    ops = prog.ops
    deg = [None] * len(ops)
    for i, (kind, arg) in enumerate(ops):
        if kind == ADD:
            d = deg[arg[0]]
            for j in arg[1:]:
                d = _dadd(d, deg[j])
            deg[i] = d
        elif kind == MUL:
            deg[i] = (sum(deg[j][0] for j in arg), sum(deg[j][1] for j in arg))
        elif kind == POW:
            (n, d), k = deg[arg[0]], arg[1]
            deg[i] = (k * n, k * d) if k >= 0 else (-k * d, -k * n)
        elif kind == SYM:
            deg[i] = (1, 0)
        else:
            deg[i] = (0, 0)
    tan: dict = {}
    none = (NEG, 0)
    for i in order:
        kind, arg = ops[i]
        if kind == ADD:
            t = tan[arg[0]]
            for j in arg[1:]:
                t = _dadd(t, tan[j])
            tan[i] = t
        elif kind == MUL:
            j0 = arg[0]
            v, t = deg[j0], tan[j0]
            for j in arg[1:]:
                w, tj = deg[j], tan[j]
                t = _dadd((t[0] + w[0], t[1] + w[1]) if t[0] != NEG else none,
                          (v[0] + tj[0], v[1] + tj[1]) if tj[0] != NEG else none)
                v = (v[0] + w[0], v[1] + w[1])
            tan[i] = t
        elif kind == POW:
            j, k = arg
            (n, d), (tn, td) = deg[j], tan[j]
            if k == 0 or tn == NEG:
                tan[i] = none
            elif k > 0:
                tan[i] = ((k - 1) * n + tn, (k - 1) * d + td)
            else:
                # (1/a)^m, m = -k: with a = N/D and a' = T/S, 1/a = D/N and
                # (1/a)' = -a'/a² = -T D²/(S N²)
                m = -k
                tan[i] = ((m - 1) * d + tn + 2 * d, (m - 1) * n + td + 2 * n)
        elif kind == SYM:
            r = rate_of.get(arg)
            tan[i] = deg[r] if r is not None else none
        else:
            tan[i] = none
    return deg, tan
