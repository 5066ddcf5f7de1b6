"""The safe expression parser (lyapgen.plant.expr): what it accepts, what it refuses.

Nothing of a plant file may ever be executed: the injection tests arm a canary (a file the
payload would create, and builtins that record any call) and check it never fires.
"""
from __future__ import annotations

import builtins
import time

import pytest
import sympy as sp

from lyapgen.errors import PlantError
from lyapgen.plant import expr as expr_mod
from lyapgen.plant.expr import parse_expression

x1, x2, u, theta = (sp.Symbol(n, real=True) for n in ("x1", "x2", "u", "theta"))
NAMES = {"x1": x1, "x2": x2, "u": u, "theta": theta}


def parse(text, names=NAMES, **kw):
    return parse_expression(text, names, **kw)


def refused(text, names=NAMES):
    with pytest.raises(PlantError) as info:
        parse(text, names, file="p.yaml", path="dynamics.x1", line=7)
    msg = str(info.value)
    assert msg.startswith("p.yaml:7: dynamics.x1 (line 7): "), msg
    return msg


# -- allowed constructs ---------------------------------------------------------------------
@pytest.mark.parametrize("text, expected", [
    ("x1**2", x1**2),
    ("x2 + theta*x1**2", x2 + theta * x1**2),
    ("-x1 + +x2", -x1 + x2),
    ("(x1 - x2)/3", (x1 - x2) / 3),
    ("sin(x1)*cos(x2) + tan(u)", sp.sin(x1) * sp.cos(x2) + sp.tan(u)),
    ("exp(-x1**2) + log(2 + x1**2) + sqrt(1 + x2**2)",
     sp.exp(-x1**2) + sp.log(2 + x1**2) + sp.sqrt(1 + x2**2)),
    ("tanh(x1) + sinh(x1) + cosh(x1) + atan(x1)",
     sp.tanh(x1) + sp.sinh(x1) + sp.cosh(x1) + sp.atan(x1)),
    ("atan2(x1, x2) + asin(x1/2)*0 + acos(0)", sp.atan2(x1, x2) + sp.pi / 2),
    ("Abs(x1) + sign(x2)", sp.Abs(x1) + sp.sign(x2)),
    ("Min(x1, x2, 1) + Max(x1, 0)", sp.Min(x1, x2, 1) + sp.Max(x1, 0)),
    ("pi*x1", sp.pi * x1),
    ("x1**(1/3)", x1 ** sp.Rational(1, 3)),
    ("2**-3", sp.Rational(1, 8)),
    ("  x1  ", x1),
])
def test_allowed(text, expected):
    assert sp.simplify(parse(text) - expected) == 0


@pytest.mark.parametrize("text, expected", [
    ("0.7", sp.Rational(7, 10)),
    ("0.1 + 0.2", sp.Rational(3, 10)),
    ("1e-3", sp.Rational(1, 1000)),     # YAML 1.1 reads 1e-3 as a string
    ("2.5E2", sp.Integer(250)),
    ("1_000", sp.Integer(1000)),
    (0.7, sp.Rational(7, 10)),          # a YAML float
    (1e-3, sp.Rational(1, 1000)),
    (3, sp.Integer(3)),
])
def test_decimals_become_exact_rationals(text, expected):
    got = parse(text)
    assert got == expected
    assert got.is_Rational


def test_decimal_coefficient_is_exact():
    got = parse("0.1*x1")
    assert got == sp.Rational(1, 10) * x1
    assert not got.atoms(sp.Float)


def test_long_sum_is_long_not_deep():
    text = " + ".join(f"{i}*x1" for i in range(1, 1001))
    t0 = time.process_time()
    assert parse(text) == sum(range(1, 1001)) * x1
    assert time.process_time() - t0 < 10
    assert parse(" - ".join(["x1"] * 100)) == -98 * x1
    assert parse("*".join(["x1"] * 100) + "/x1") == x1**99


def test_symbols_are_the_given_ones():
    assert parse("theta*x1").free_symbols == {theta, x1}


# -- forbidden constructs -------------------------------------------------------------------
@pytest.mark.parametrize("text, word", [
    ("x1.real", "attribute access"),
    ("x1.__class__", "attribute access"),
    ("(lambda: 1)()", "calls of the functions"),
    ("lambda: 1", "lambdas"),
    ("[x1 for x1 in (1, 2)]", "comprehensions"),
    ("{x1 for x1 in (1, 2)}", "comprehensions"),
    ("sum(x for x in (1,))", "function 'sum' is not allowed"),
    ("x1[0]", "subscripts"),
    ("'abc'", "string literals"),
    ("b'abc'", "string literals"),
    ("f'{x1}'", "string literals"),
    ("x1 < x2", "comparisons"),
    ("x1 == x2", "comparisons"),
    ("x1 and x2", "boolean operators"),
    ("x1 if x2 else u", "conditional expressions"),
    ("sin(x=x1)", "keyword arguments"),
    ("Min(*[x1, x2])", "starred"),
    ("(y := 3)", "assignment expressions"),
    ("[x1, x2]", "lists"),
    ("(x1, x2)", "tuples"),
    ("{'a': 1}", "dicts"),
    ("x1 // x2", "'//' is not allowed"),
    ("x1 % 2", "'%' is not allowed"),
    ("x1 @ x2", "'@' is not allowed"),
    ("x1 ^ 2", "'^' is not allowed"),
    ("~x1", "not allowed"),
    ("not x1", "not allowed"),
    ("True", "the constant True"),
    ("None", "the constant None"),
    ("...", "the constant Ellipsis"),
    ("1j*x1", "not allowed"),
    ("exp", "'exp' is a function"),
    ("sin(x1, x2)", "takes 1 argument"),
    ("Max(x1)", "at least 2 arguments"),
    ("eval('1')", "function 'eval' is not allowed"),
    ("open('/etc/passwd')", "function 'open' is not allowed"),
    ("E", "name 'E' is not declared"),
    ("x3 + x1", "name 'x3' is not declared"),
    ("x1 +", "cannot parse"),
    ("import os", "cannot parse"),
    ("x1; x2", "cannot parse"),
    ("", "empty expression"),
    ("   ", "empty expression"),
])
def test_forbidden(text, word):
    assert word in refused(text)


@pytest.mark.parametrize("value, word", [
    (True, "boolean"), (False, "boolean"), (None, "null"), ([1], "expected an expression"),
])
def test_non_text_values(value, word):
    assert word in refused(value)


@pytest.mark.parametrize("text, word", [
    ("x1/0", "division by zero"),
    ("x1/(x2 - x2)", "division by zero"),
    ("0**-1", "division by zero"),
    ("log(0)*x1", "infinite"),
    ("tan(pi/2) + x1", "infinite"),
    ("sqrt(-1)*x1", "complex"),
    ("log(-1) + x1", "complex"),
    ("acos(2) + x1", "complex"),
    (float("inf"), "not a finite number"),
    (float("nan"), "not a finite number"),
])
def test_not_a_finite_real_expression(text, word):
    assert word in refused(text)


def test_undeclared_name_hints():
    msg = refused("x1 + t")
    assert "name 't' is not declared" in msg
    with pytest.raises(PlantError, match=r"declare it under states"):
        parse("q", allowed_hint="declare it under states")
    with pytest.raises(PlantError, match=r"name 't' cannot be used here: only in the reference"):
        parse("t", unavailable={"t": "only in the reference"})


# -- injection: nothing executes ------------------------------------------------------------
PAYLOADS = [
    "__import__('os').system('touch {canary}')",
    "__import__('os').system('echo pwned > {canary}')",
    "open('{canary}', 'w').write('pwned')",
    "exec(\"open('{canary}', 'w')\")",
    "eval(\"open('{canary}', 'w')\")",
    "(lambda: open('{canary}', 'w'))()",
    "[open('{canary}', 'w') for _ in (1,)]",
    "().__class__.__base__.__subclasses__()",
    "sin.__globals__['__builtins__']['open']('{canary}', 'w')",
    "x1.__class__.__init__.__globals__",
    "sin(open('{canary}', 'w'))",
    "Min(x1, (y := open('{canary}', 'w')))",
    "f\"{{open('{canary}', 'w')}}\"",
    "sin(x1)[open('{canary}', 'w')]",
    "x1 if open('{canary}', 'w') else x2",
    "sin(*open('{canary}', 'w'))",
    "sin(x=open('{canary}', 'w'))",
]


@pytest.fixture
def armed(tmp_path, monkeypatch):
    """A canary path plus builtins that record any call of eval/exec/open/__import__ on the
    payload, and any compile() to code objects (ast.parse compiles to an AST only: allowed)."""
    import ast
    canary = tmp_path / "pwned"
    calls = []
    for name in ("eval", "exec", "open", "__import__", "compile"):
        real = getattr(builtins, name)

        def spy(*a, _real=real, _name=name, **k):
            flags = a[3] if len(a) > 3 else k.get("flags", 0)
            ast_only = _name == "compile" and flags & ast.PyCF_ONLY_AST
            if not ast_only and any("pwned" in str(x) for x in a):
                calls.append(_name)
            return _real(*a, **k)
        monkeypatch.setattr(builtins, name, spy)
    return canary, calls


@pytest.mark.parametrize("payload", PAYLOADS)
def test_injection_never_executes(payload, armed):
    canary, calls = armed
    text = payload.format(canary=canary)
    with pytest.raises(PlantError):
        parse(text)
    assert not canary.exists()
    assert calls == []


def test_canary_would_fire(armed):
    """The canary works: executing a payload for real does create the file (so the test above
    can fail)."""
    canary, calls = armed
    exec(PAYLOADS[2].format(canary=canary))   # noqa: S102 - the control experiment
    assert canary.exists()
    assert calls


def test_no_sympy_parser_or_eval_is_used(monkeypatch):
    def boom(*a, **k):
        raise AssertionError("a SymPy text parser was called on user text")
    monkeypatch.setattr(sp, "sympify", boom)
    monkeypatch.setattr(sp, "parse_expr", boom, raising=False)
    import sympy.parsing.sympy_parser as spp
    monkeypatch.setattr(spp, "parse_expr", boom)
    assert parse("sin(x1) + 0.5*x2**2") == sp.sin(x1) + x2**2 / 2


# -- absurd sizes: refused quickly ------------------------------------------------------------
@pytest.mark.parametrize("text, word", [
    ("x1**999999999", "exponent 999999999 is too large"),
    ("x1**-999999999", "too large"),
    ("x1**(10**10)", "too large"),
    ("x1**1e308", "too large"),
    ("9**9**9", "too large"),
    ("2**(2**(2**(2**2)))", "too large"),
    ("x1**2**2**2**2**2", "too large"),
    ("(x1**100)**100", "exponent 10000 is too large"),
    ("10**10**10", "too large"),
    ("0.5**100000", "too large"),
    ("(x1 + x2 + u + 1)**500", "terms once multiplied out"),
    ("exp(10**300)*x1", "too large for double precision"),
    ("exp(exp(exp(100)))*x1", "too large for double precision"),
    ("x1**(pi*10**40)", "too large"),
    ("x1**(10**40/3)", "(41 digits) is too large"),
    ("*".join(["9" * 299] * 10) + "*x1", "more than 1000 digits"),
    ("9" * 301, "integer literal too long"),
    ("9" * 5000, "cannot parse"),
], ids=lambda v: v[:40] if isinstance(v, str) else str(v))
def test_huge_sizes_refused_fast(text, word):
    t0 = time.process_time()
    msg = refused(text)
    assert time.process_time() - t0 < 10, text  # CPU s: catches a blow-up, not load
    assert word in msg


DEEP = {
    "parens61": ("(" * 61 + "x1" + ")" * 61, "nested more than 60 levels"),
    "parens5000": ("(" * 5000 + "x1" + ")" * 5000, "nested more than 60 levels"),
    "sin80": ("sin(" * 80 + "x1" + ")" * 80, "nested more than 60 levels"),
    "unary5000": ("-" * 5000 + "x1", "too deeply nested"),
    "brackets5000": ("[" * 5000, "nested more than 60 levels"),
    "powers3000": ("x1**" * 3000 + "2", "nested"),
    "parens10000": ("(" * 10000 + "x1" + ")" * 10000, "characters long"),
}


@pytest.mark.parametrize("key", sorted(DEEP))
def test_deep_nesting_refused_fast(key):
    text, word = DEEP[key]
    t0 = time.process_time()
    msg = refused(text)
    assert time.process_time() - t0 < 10     # CPU s: catches a blow-up, not load
    assert word in msg


def test_length_limit():
    text = "+".join(["x1"] * (expr_mod.MAX_LENGTH // 3 + 10))
    assert "characters long" in refused(text)


def test_moderate_sizes_still_work():
    assert parse("x1**1000") == x1**1000
    assert parse("(x1 + x2)**50").is_Pow
    assert parse("(" * 50 + "x1" + ")" * 50) == x1


def test_random_token_soup_only_ever_raises_plant_error(recwarn):
    """Seeded fuzz: any text gives an expression or a PlantError — never another exception,
    never a warning printed at the user, never slow."""
    import random
    rng = random.Random(2)
    tokens = ["x1", "x2", "u", "(", ")", "**", "*", "/", "+", "-", "sin(", "exp(", "log(", "sqrt(",
              "atan2(", "Min(", "Abs(", ",", "0", "1", "9", "0.5", "1e-3", "1e308", "pi", "[", "]",
              "'", "lambda", ":", "__import__", ".", "=", "<", "if", "else", "j", "_", "e", "-1",
              "tan(", "acos(", "2x1"]
    t0 = time.process_time()
    accepted = 0
    for _ in range(3000):
        text = "".join(rng.choice(tokens) for _ in range(rng.randint(1, 12)))
        try:
            result = parse(text)
        except PlantError:
            continue
        accepted += 1
        assert isinstance(result, sp.Expr)
        assert result.free_symbols <= {x1, x2, u}
    assert accepted > 50            # the soup does contain valid expressions
    assert time.process_time() - t0 < 60
    assert not [w for w in recwarn if issubclass(w.category, SyntaxWarning)]
