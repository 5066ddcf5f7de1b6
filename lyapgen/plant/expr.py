"""A safe expression parser: plant-file text -> SymPy expression.

The text is parsed with :mod:`ast` and only the constructs that SPEC §1 lists are
accepted: declared names, numbers, ``+ - * / **``, parentheses, calls of a fixed
set of functions, and ``pi``. Nothing of the text is ever evaluated as Python,
and no SymPy parser sees it. Decimal literals become exact rationals
(``0.7`` -> ``7/10``) so that proofs are exact.
"""
from __future__ import annotations

import ast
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


def parse_expression(text, names: Mapping[str, sp.Symbol], *, file=None, path="", line=None,
                     allowed_hint: str = "") -> sp.Expr:
    """Parse ``text`` (a string or a YAML number) into a SymPy expression.

    Parameters
    ----------
    text : str | int | float
        The expression as written in the plant file.
    names : mapping
        The names this expression may use, mapped to their SymPy symbols.
    file, path, line :
        Where the text comes from, for error messages.

    Raises
    ------
    PlantError
        For any construct outside SPEC §1, an undeclared name, or absurd sizes.
    """
    try:
        return _parse(text, names)
    except ExprError as exc:
        msg = str(exc)
        if allowed_hint and "is not declared" in msg:
            msg += f" ({allowed_hint})"
        raise PlantError(Problem(file, path, line, msg)) from None


def _parse(text, names) -> sp.Expr:
    if isinstance(text, bool) or text is None:
        raise ExprError(f"expected an expression, got {text!r}")
    if isinstance(text, int):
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
        tree = ast.parse(text.strip(), mode="eval")
    except SyntaxError as exc:
        raise ExprError(f"cannot parse {text!r}: {exc.msg}") from None
    except (RecursionError, MemoryError, ValueError):
        raise ExprError("expression too deeply nested") from None
    return _Builder(names).build(tree.body, 0)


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
            raise ExprError(f"name '{node.id}' is not declared")
        if isinstance(node, ast.UnaryOp):
            operand = self.build(node.operand, d)
            if isinstance(node.op, ast.USub):
                return -operand
            if isinstance(node.op, ast.UAdd):
                return operand
            raise ExprError(f"operator '{type(node.op).__name__}' is not allowed")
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
                raise ExprError("only calls of the functions " + ", ".join(FUNCTIONS) + " are allowed")
            fname = node.func.id
            if fname not in FUNCTIONS:
                raise ExprError(f"function '{fname}' is not allowed; allowed: {', '.join(FUNCTIONS)}")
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

    @staticmethod
    def power(base, exponent):
        if exponent.is_number:
            if not exponent.is_real:
                raise ExprError("complex exponents are not allowed")
            if abs(float(exponent)) > MAX_EXPONENT:
                raise ExprError(f"exponent {exponent} is too large (limit {MAX_EXPONENT})")
            if base.is_number and base != 0:
                import math
                mag = abs(float(exponent)) * abs(math.log10(abs(float(sp.N(base, 15))) or 1.0))
                if mag > 300:
                    raise ExprError("numeric power too large")
        if base == 0 and exponent.is_number and exponent.is_negative:
            raise ExprError("division by zero")
        return base ** exponent


def _opname(op) -> str:
    return {ast.FloorDiv: "//", ast.Mod: "%", ast.MatMult: "@", ast.BitAnd: "&", ast.BitOr: "|",
            ast.BitXor: "^", ast.LShift: "<<", ast.RShift: ">>"}.get(type(op), type(op).__name__)
