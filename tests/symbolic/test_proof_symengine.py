"""The proof on the graph's SymEngine definitions: the z-coordinate identity, the
straight-line mod-p test and its degree bound, against the SymPy routes they replace."""
import importlib

import pytest
import symengine as se
import sympy as sp

from lyapgen.design import design
from lyapgen.verify import randomized_identity, symbolic_identity
from lyapgen.verify.evaluate import Degree
from lyapgen.verify.program import Program, degrees, tangents_mod_p, values_mod_p
from tests.helpers import chain_plant

verify_mod = importlib.import_module("lyapgen.verify")


def _flip_first_term(d, k):
    G = d.graph
    alpha = d.quantities["alpha"][k]
    terms = sp.Add.make_args(G.definition(alpha))
    G.redefine(alpha, sp.Add(*terms[1:]) - terms[0])


@pytest.mark.parametrize("method", ["backstepping", "adaptive_backstepping", "tuning_functions"])
def test_symengine_route_decides_the_chain(method, monkeypatch):
    """The z-coordinate identity and the mod-p test of a chain run in SymEngine (no SymPy
    fallback), and give what the SymPy routes give."""
    d = design(chain_plant(4, method, True))
    calls = []
    real = verify_mod._z_identity_se
    monkeypatch.setattr(verify_mod, "_z_identity_se",
                        lambda *a: calls.append(real(*a)) or calls[-1])
    exact = symbolic_identity(d)
    assert exact.passed and calls == [True]
    assert verify_mod._randomized_mod_p_se(d, points=1, seed=0, t0=0.0) is not None
    fast = randomized_identity(d, points=3, seed=1)
    monkeypatch.setattr(verify_mod, "_randomized_mod_p_se", lambda *a, **k: None)
    slow = randomized_identity(d, points=3, seed=1)
    assert fast.passed and slow.passed
    # the same error bound: the same degree of the same rational function
    assert fast.detail.split("degree")[1] == slow.detail.split("degree")[1]


def test_wrong_law_fails_both_checks_at_order_6():
    """A flipped term deep in a 6th-order tuning-function law: SymEngine does not reduce the
    residual to 0, SymPy confirms it is not 0, the randomised test finds it too."""
    d = design(chain_plant(6, "tuning_functions", True, nominal=None))
    _flip_first_term(d, 4)
    exact = symbolic_identity(d)
    assert exact.failed and "residual" in exact.detail
    rnd = randomized_identity(d, points=4)
    assert rnd.failed and "nonzero modulo" in rnd.detail


def test_wrong_law_in_the_last_step_fails():
    d = design(chain_plant(5, "adaptive_backstepping", True))
    G = d.graph
    u = d.control[0]
    G.redefine(u, G.definition(u) * sp.Rational(101, 100))
    assert symbolic_identity(d).failed
    assert randomized_identity(d).failed


def test_inverse_degree_bound():
    """(1/a)' = −a'/a²: with a = N/D its numerator has degree deg T + 2 deg D, not 2 deg N.
    a = x⁻⁵ with x' = w: (1/a)' = 5x⁴w, degree 5."""
    x, w, a = se.symbols("x w a_")
    prog = Program()
    prog.bind(a, x ** -5)
    root = prog.add(1 / a)
    iw = prog.add(w)
    order = prog.reach([root])
    deg, tan = degrees(prog, order, {"x": iw})
    assert deg[root] == (5, 0)
    assert tan[root][0] >= 5
    # the SymPy evaluation's Degree domain agrees
    xd = ((1, 0), (1, 0))
    inv5 = Degree().powi(xd, -5)
    assert Degree().inv(inv5)[1][0] >= 5
    # and the values: (1/a)' = 5 x⁴ w mod p
    val = values_mod_p(prog, {"x": 3, "w": 7})
    t = tangents_mod_p(prog, order, val, {"x": val[iw]})
    assert t[root] == 5 * 3 ** 4 * 7


def test_program_refuses_what_is_not_rational():
    x = se.Symbol("x")
    from lyapgen.verify.evaluate import NotRational
    for e in (se.sin(x), x ** se.Rational(1, 2), se.Abs(x) + 1):
        with pytest.raises(NotRational):
            Program().add(e)
