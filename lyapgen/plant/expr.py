"""A safe expression parser: plant-file text -> SymPy expression.

The text is parsed with :mod:`ast` and only the constructs that docs/plant-file.md §1 lists are
accepted: declared names, numbers, ``+ - * / **``, parentheses, calls of a fixed
set of functions, and ``pi``. Nothing of the text is ever evaluated as Python,
and no SymPy parser sees it. Decimal literals become exact rationals
(``0.7`` -> ``7/10``) so that proofs are exact.
"""
from __future__ import annotations

import ast
import math
import warnings
from typing import Mapping

import sympy as sp

from ..errors import PlantError, Problem

FUNCTIONS = {
    "sin": (sp.sin, 1), "cos": (sp.cos, 1), "tan": (sp.tan, 1), "exp": (sp.exp, 1),
    "log": (sp.log, 1), "sqrt": (sp.sqrt, 1), "tanh": (sp.tanh, 1), "sinh": (sp.sinh, 1),
    "cosh": (sp.cosh, 1), "atan": (sp.atan, 1), "atan2": (sp.atan2, 2), "asin": (sp.asin, 1),
    "acos": (sp.acos, 1), "Abs": (sp.Abs, 1), "sign": (sp.sign, 1),
    "Min": (sp.Min, None), "Max": (sp.Max, None),
}
CONSTANTS = {"pi": sp.pi}
RESERVED = set(FUNCTIONS) | set(CONSTANTS)

MAX_LENGTH = 20_000
MAX_DEPTH = 60
MAX_EXPONENT = 1000
MAX_LITERAL_DIGITS = 300
MAX_NUMBER_DIGITS = 1000     # of any exact number built from literals (10**300 * 10**300 ...)
MAX_EXPANDED_TERMS = 20_000  # terms of the expression once multiplied out (design expands)

_NODE_NAMES = {
    ast.Attribute: "attribute access", ast.Subscript: "subscripts", ast.Lambda: "lambdas",
    ast.ListComp: "comprehensions", ast.SetComp: "comprehensions", ast.DictComp: "comprehensions",
    ast.GeneratorExp: "comprehensions", ast.Compare: "comparisons", ast.BoolOp: "boolean operators",
    ast.IfExp: "conditional expressions", ast.List: "lists", ast.Tuple: "tuples", ast.Dict: "dicts",
    ast.Set: "sets", ast.JoinedStr: "string literals", ast.Starred: "starred arguments",
    ast.NamedExpr: "assignment expressions", ast.Await: "await", ast.Yield: "yield",
}


class ExprError(Exception):
    """Raised inside the parser; converted to PlantError with a location."""


class _Undeclared(ExprError):
    def __init__(self, name):
        super().__init__(f"name '{name}' is not declared")
        self.name = name


def parse_expression(text, names: Mapping[str, sp.Symbol], *, file=None, path="", line=None,
                     allowed_hint: str = "",
                     unavailable: Mapping[str, str] | None = None) -> sp.Expr:
    """Parse ``text`` (a string or a YAML number) into a SymPy expression.

    Parameters
    ----------
    text : str | int | float
        The expression as written in the plant file.
    names : mapping
        The names this expression may use, mapped to their SymPy symbols.
    file, path, line :
        Where the text comes from, for error messages.
    allowed_hint : str
        Appended to the message for an undeclared name.
    unavailable : mapping, optional
        Names that exist in the plant file but may not be used here, mapped to
        the reason (e.g. ``{"t": "t may appear only in simulation.reference ..."}``).

    Raises
    ------
    PlantError
        For any construct outside docs/plant-file.md §1, an undeclared name, or absurd sizes.
    """
    try:
        return _parse(text, names)
    except _Undeclared as exc:
        if unavailable and exc.name in unavailable:
            msg = f"name '{exc.name}' cannot be used here: {unavailable[exc.name]}"
        else:
            msg = str(exc)
            if allowed_hint:
                msg += f" ({allowed_hint})"
        raise PlantError(Problem(file, path, line, msg)) from None
    except ExprError as exc:
        raise PlantError(Problem(file, path, line, str(exc))) from None


def _parse(text, names) -> sp.Expr:
    if isinstance(text, bool):
        raise ExprError(f"expected an expression or a number, got the boolean {str(text).lower()}")
    if text is None:
        raise ExprError("expected an expression or a number, got nothing (null)")
    if isinstance(text, int):
        if len(str(abs(text))) > MAX_LITERAL_DIGITS:
            raise ExprError(f"integer with more than {MAX_LITERAL_DIGITS} digits")
        return sp.Integer(text)
    if isinstance(text, float):
        return _float(text)
    if not isinstance(text, str):
        raise ExprError(f"expected an expression, got {type(text).__name__}")
    if len(text) > MAX_LENGTH:
        raise ExprError(f"expression is {len(text)} characters long (limit {MAX_LENGTH})")
    if not text.strip():
        raise ExprError("empty expression")
    depth = 0
    for ch in text:
        if ch in "([{":
            depth += 1
            if depth > MAX_DEPTH:
                raise ExprError(f"expression nested more than {MAX_DEPTH} levels deep")
        elif ch in ")]}":
            depth -= 1
    try:
        with warnings.catch_warnings():      # e.g. "invalid decimal literal" for 2x1
            warnings.simplefilter("ignore")
            tree = ast.parse(text.strip(), mode="eval")
    except SyntaxError as exc:
        raise ExprError(f"cannot parse {text!r}: {exc.msg}") from None
    except (RecursionError, MemoryError):
        raise ExprError("expression too deeply nested") from None
    except ValueError as exc:   # e.g. Python's limit on digits of int literals
        raise ExprError(f"cannot parse {text!r}: {exc}") from None
    try:
        expr = _Builder(names).build(tree.body, 0)
    except RecursionError:
        raise ExprError("expression too deeply nested") from None
    _check_result(expr)
    return expr


def _check_result(expr) -> None:
    """Refuse results that are not finite real expressions, or absurdly large."""
    bad = {sp.zoo: "is infinite (e.g. log(0) or tan(pi/2))", sp.oo: "is infinite",
           -sp.oo: "is infinite", sp.nan: "is undefined (nan)"}
    for node in sp.preorder_traversal(expr):
        if node in bad:
            raise ExprError(f"the expression {bad[node]}")
        if node is sp.I:
            raise ExprError("the expression is complex (e.g. sqrt(-1), log(-1) or acos(2)); "
                            "only real expressions are allowed")
        if node.is_Pow and node.exp.is_number and node.exp.is_real:
            if abs(node.exp) > MAX_EXPONENT:
                raise ExprError(f"exponent {_short(node.exp)} is too large (limit {MAX_EXPONENT})")
        if node.is_Rational:
            if _digits(node.p) + _digits(node.q) > MAX_NUMBER_DIGITS:
                raise ExprError("a number in the expression has more than "
                                f"{MAX_NUMBER_DIGITS} digits")
    for node in sp.preorder_traversal(expr):
        if node.is_number and not node.is_Atom and node.is_real is False:
            raise ExprError(f"the expression is complex ({node} is not real); "
                            "only real expressions are allowed")
    _check_constants(expr)
    if _expanded_terms(expr) > MAX_EXPANDED_TERMS:
        raise ExprError(f"the expression would have more than {MAX_EXPANDED_TERMS} terms once "
                        "multiplied out; simplify it or lower the exponents")


_MATH = {sp.sin: math.sin, sp.cos: math.cos, sp.tan: math.tan, sp.exp: math.exp,
         sp.log: math.log, sp.tanh: math.tanh, sp.sinh: math.sinh, sp.cosh: math.cosh,
         sp.atan: math.atan, sp.atan2: math.atan2, sp.asin: math.asin, sp.acos: math.acos,
         sp.Abs: abs, sp.sign: lambda v: math.copysign(1.0, v) if v else 0.0,
         sp.Min: min, sp.Max: max}


def _float_value(expr):
    """The double-precision value of a constant, by plain float arithmetic (no evalf, which
    can take minutes on exp(exp(exp(100)))). Raises OverflowError/ValueError/ZeroDivisionError
    where a double cannot hold the value; None where the form is not one we evaluate."""
    if expr.is_Rational:
        return int(expr.p) / int(expr.q)
    if expr is sp.pi:
        return math.pi
    if expr is sp.E:
        return math.e
    args = [_float_value(a) for a in expr.args]
    if any(a is None for a in args):
        return None
    if expr.is_Add:
        return math.fsum(args)
    if expr.is_Mul:
        return math.prod(args)
    if expr.is_Pow:
        v = math.pow(args[0], args[1])
        return v
    func = _MATH.get(expr.func)
    if func is None:
        return None
    return float(func(*args))


def _check_constants(expr) -> None:
    """Refuse constant subexpressions that no double holds (exp(10**300), 10**400, ...)."""
    if expr.is_number:
        try:
            value = _float_value(expr)
        except (OverflowError, ValueError, ZeroDivisionError):
            value = math.inf
        if value is not None and not (math.isfinite(value) and abs(value) <= 1e300):
            shown = str(expr)
            shown = shown if len(shown) <= 40 else shown[:37] + "..."
            raise ExprError(f"the constant {shown} is too large for double precision")
        return
    for arg in expr.args:
        _check_constants(arg)


def _digits(n: int) -> int:
    return max(1, (abs(int(n)).bit_length() * 30103) // 100000 + 1)


def _short(value) -> str:
    text = str(value)
    if len(text) <= 30:
        return text
    if getattr(value, "is_Rational", False):
        return text[:12] + "..." + f" ({_digits(value.p)} digits)"
    return text[:12] + "..."


def _expanded_terms(expr, cap=10 ** 9) -> int:
    """An upper bound on the number of terms of ``sp.expand(expr)`` (capped)."""
    from math import comb
    if expr.is_Add:
        return min(cap, sum(_expanded_terms(a, cap) for a in expr.args))
    if expr.is_Mul:
        out = 1
        for a in expr.args:
            out = min(cap, out * _expanded_terms(a, cap))
        return out
    if expr.is_Pow and expr.exp.is_Integer and expr.exp > 1:
        k = _expanded_terms(expr.base, cap)
        n = int(expr.exp)
        if k <= 1:
            return 1
        if n > 10_000:
            return cap
        return min(cap, comb(n + k - 1, k - 1))
    if expr.is_Function:
        return 1 if all(_expanded_terms(a, cap) <= MAX_EXPANDED_TERMS for a in expr.args) else cap
    return 1


def _float(value: float) -> sp.Expr:
    if value != value or value in (float("inf"), float("-inf")):
        raise ExprError(f"{value} is not a finite number")
    return sp.Rational(repr(value))


class _Builder:
    def __init__(self, names):
        self.names = names

    def build(self, node, depth):
        if depth > MAX_DEPTH:
            raise ExprError(f"expression nested more than {MAX_DEPTH} levels deep")
        d = depth + 1
        if isinstance(node, ast.Constant):
            v = node.value
            if isinstance(v, bool) or not isinstance(v, (int, float)):
                kind = "string literals" if isinstance(v, (str, bytes)) else f"the constant {v!r}"
                raise ExprError(f"not allowed in expressions: {kind}")
            if isinstance(v, int):
                if len(str(abs(v))) > MAX_LITERAL_DIGITS:
                    raise ExprError("integer literal too long")
                return sp.Integer(v)
            return _float(v)
        if isinstance(node, ast.Name):
            if node.id in self.names:
                return self.names[node.id]
            if node.id in CONSTANTS:
                return CONSTANTS[node.id]
            if node.id in FUNCTIONS:
                raise ExprError(f"'{node.id}' is a function; call it as {node.id}(...)")
            raise _Undeclared(node.id)
        if isinstance(node, ast.UnaryOp):
            operand = self.build(node.operand, d)
            if isinstance(node.op, ast.USub):
                return -operand
            if isinstance(node.op, ast.UAdd):
                return operand
            raise ExprError(f"operator '{type(node.op).__name__}' is not allowed")
        if isinstance(node, ast.BinOp) and \
                isinstance(node.op, (ast.Add, ast.Sub, ast.Mult, ast.Div)):
            return self.chain(node, depth)
        if isinstance(node, ast.BinOp):
            left = self.build(node.left, d)
            right = self.build(node.right, d)
            op = node.op
            if isinstance(op, ast.Add):
                return left + right
            if isinstance(op, ast.Sub):
                return left - right
            if isinstance(op, ast.Mult):
                return left * right
            if isinstance(op, ast.Div):
                if right == 0:
                    raise ExprError("division by zero")
                return left / right
            if isinstance(op, ast.Pow):
                return self.power(left, right)
            raise ExprError(f"operator '{_opname(op)}' is not allowed (only + - * / **)")
        if isinstance(node, ast.Call):
            if not isinstance(node.func, ast.Name):
                raise ExprError("only calls of the functions " + ", ".join(FUNCTIONS)
                                + " are allowed")
            fname = node.func.id
            if fname not in FUNCTIONS:
                raise ExprError(f"function '{fname}' is not allowed; allowed: "
                                f"{', '.join(FUNCTIONS)}")
            if node.keywords:
                raise ExprError(f"{fname}() takes no keyword arguments")
            if any(isinstance(a, ast.Starred) for a in node.args):
                raise ExprError("starred arguments are not allowed")
            func, arity = FUNCTIONS[fname]
            if arity is not None and len(node.args) != arity:
                raise ExprError(f"{fname}() takes {arity} argument{'s' if arity > 1 else ''}, "
                                f"got {len(node.args)}")
            if arity is None and len(node.args) < 2:
                raise ExprError(f"{fname}() takes at least 2 arguments")
            args = [self.build(a, d) for a in node.args]
            return func(*args)
        kind = _NODE_NAMES.get(type(node), type(node).__name__)
        raise ExprError(f"not allowed in expressions: {kind}")

    def chain(self, node, depth):
        """``a + b - c + ...`` or ``a * b / c ...``: a long chain is long, not deep.

        Python parses them as left-nested BinOps; walk the left spine iteratively so that a
        sum of many terms is not refused as "nested", and build one Add/Mul at the end.
        """
        additive = isinstance(node.op, (ast.Add, ast.Sub))
        ops = (ast.Add, ast.Sub) if additive else (ast.Mult, ast.Div)
        rights = []
        while isinstance(node, ast.BinOp) and isinstance(node.op, ops):
            rights.append((node.op, node.right))
            node = node.left
        first = self.build(node, depth + 1)
        terms = [first]
        for op, rnode in reversed(rights):
            right = self.build(rnode, depth + 1)
            if isinstance(op, ast.Add) or isinstance(op, ast.Mult):
                terms.append(right)
            elif isinstance(op, ast.Sub):
                terms.append(-right)
            else:
                if right == 0:
                    raise ExprError("division by zero")
                terms.append(1 / right)
        return sp.Add(*terms) if additive else sp.Mul(*terms)

    @staticmethod
    def power(base, exponent):
        if exponent.is_number:
            if not exponent.is_real:
                raise ExprError("complex exponents are not allowed")
            if abs(exponent) > MAX_EXPONENT:
                raise ExprError(f"exponent {_short(exponent)} is too large (limit {MAX_EXPONENT})")
            if base.is_number and base != 0:
                import math
                b = abs(sp.N(base, 15))
                if b.is_infinite or b > sp.Float("1e300") or b < sp.Float("1e-300"):
                    raise ExprError("numeric power too large")
                mag = abs(float(exponent)) * abs(math.log10(float(b)))
                if mag > 300:
                    raise ExprError("numeric power too large")
        if base == 0 and exponent.is_number and exponent.is_negative:
            raise ExprError("division by zero")
        return base ** exponent


def _opname(op) -> str:
    return {ast.FloorDiv: "//", ast.Mod: "%", ast.MatMult: "@", ast.BitAnd: "&", ast.BitOr: "|",
            ast.BitXor: "^", ast.LShift: "<<", ast.RShift: ">>"}.get(type(op), type(op).__name__)
