"""The expression printers: Min/Max, logic and Piecewise from each printer's Syntax table."""
import sympy as sp

from lyapgen.codegen.printers import CFloatPrinter, CPrinter, MathPrinter, NumPyPrinter

x, y, z = sp.symbols("x y z", real=True)
MINMAX = sp.Min(x, y, z)
LOGIC = sp.Piecewise((x, sp.And(x > 0, sp.Not(y > 1))), (y, sp.Or(y < 0, z < 0)), (z, True))


def test_minmax_nested_or_variadic():
    assert NumPyPrinter().doprint(MINMAX) == "np.minimum(np.minimum(x, y), z)"
    assert CPrinter().doprint(sp.Max(x, y, z)) == "fmax(fmax(x, y), z)"
    assert CFloatPrinter().doprint(MINMAX) == "fminf(fminf(x, y), z)"
    assert MathPrinter().doprint(MINMAX) == "min(x, y, z)"


def test_logic_and_piecewise_per_language():
    assert CPrinter().doprint(LOGIC) == (
        "((((y <= 1.0) && (x > 0.0))) ? (x) : ((((y < 0.0) || (z < 0.0))) ? (y) : (z)))")
    assert MathPrinter().doprint(LOGIC) == (
        "((x) if (((y <= 1.0) and (x > 0.0))) else "
        "((y) if (((y < 0.0) or (z < 0.0))) else (z)))")
    assert NumPyPrinter().doprint(LOGIC) == (
        "np.where(np.logical_and(y <= 1.0, x > 0.0), x, "
        "np.where(np.logical_or(y < 0.0, z < 0.0), y, z))")
    neither = sp.Not(sp.And(x > 0, y > 0), evaluate=False)
    assert CPrinter().logic(neither) == "(!(((x > 0.0) && (y > 0.0))))"
    assert MathPrinter().logic(neither) == "(not (((x > 0.0) and (y > 0.0))))"
    assert NumPyPrinter().logic(neither) == "np.logical_not(np.logical_and(x > 0.0, y > 0.0))"
    assert [P().logic(sp.true) for P in (CPrinter, MathPrinter, NumPyPrinter)] == \
        ["1", "True", "True"]


def test_numpy_branches_guarded_by_their_masks():
    e = sp.Piecewise((1 / x, x > 1), (sp.log(y), y > 0), (x, True))
    s = NumPyPrinter().doprint(e)
    assert s == ("np.where(x > 1.0, 1.0/np.where((x > 1.0), x, 1.0), "
                 "np.where(y > 0.0, np.log(np.where(np.logical_and(np.logical_not((x > 1.0)), "
                 "y > 0.0), y, 1.0)), x))")
    assert "np.where" not in CPrinter().doprint(e)
