"""sontag: eq. 147, the safe form at b = 0, multi-input, and the proof."""
import importlib.util
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import sympy as sp

from lyapgen.design import design
from lyapgen.design.sontag import sontag_kappa
from lyapgen.errors import PlantError
from lyapgen.plant import plant_from_text
from lyapgen.verify import verify

EX = Path(__file__).resolve().parents[2] / "examples"


def _law(d):
    return sp.lambdify(d.states, d.graph.inline(d.control)[0], "mpmath")


def test_eq_147_known_answer(example_design):
    d = example_design("sontag_cubic")
    x = d.states[0]
    u = d.graph.inline(d.control)[0]
    expected = x ** 3 - x * sp.sqrt(x ** 4 + 1)
    f = sp.lambdify(x, u, "mpmath")
    g = sp.lambdify(x, expected, "mpmath")
    import mpmath
    with mpmath.workdps(40):
        for v in ["0.001", "0.3", "1", "-1.7", "5", "-40"]:
            assert abs(f(mpmath.mpf(v)) - g(mpmath.mpf(v))) < mpmath.mpf(10) ** -30
    assert f(0) == 0
    # the claim reduces to V' = -x² √(x⁴ + 1) away from 0
    V_dot = d.graph.inline([d.claim.V_dot])[0]
    assert sp.simplify(V_dot.subs(x, 2) + 4 * sp.sqrt(17)) == 0
    assert "CLF condition proven" in d.claim.assumptions[0]


def test_verify_passes_and_detects_a_wrong_claim(example_design):
    d = example_design("sontag_cubic")
    assert verify(d).passed
    a = d.quantities["a"][0]
    bad = replace(d, claim=replace(d.claim, V_dot=d.claim.V_dot + a / 10 ** 9))
    rep = verify(bad)
    assert not rep.checks[0].passed and not rep.checks[1].passed


def test_kappa_safe_form_has_no_cancellation_or_zero_division():
    a, b = sp.symbols("a b", real=True)
    k = sp.lambdify((a, b), sontag_kappa(a, b), "math")
    assert k(0.0, 0.0) == 0.0
    assert k(-1.0, 0.0) == 0.0
    # a ≪ 0, tiny β: the textbook form (a + √(a²+β²))/β cancels to 0 in floating point
    val = k(-1e8, 1e-3)
    assert val == pytest.approx(1e-3 / 2e8, rel=1e-12)
    assert k(2.0, 1.0) == pytest.approx((2 + np.sqrt(5)) / 1.0)


def test_generated_numpy_is_finite_at_zero(tmp_path, example_design):
    pytest.importorskip("lyapgen.codegen")
    from lyapgen.codegen import generate
    d = example_design("sontag_cubic")
    generate(d, tmp_path, target="numpy")
    spec = importlib.util.spec_from_file_location("sontag_cubic", tmp_path / "sontag_cubic.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    xs = np.array([[0.0], [1e-300], [-1e-200], [1.0], [1e6]])
    with np.errstate(divide="raise", invalid="raise", over="raise", under="ignore"):
        u = mod.control(xs, np.zeros((5, 0)), np.zeros((5, 0)))
    assert np.all(np.isfinite(u))
    assert u[0, 0] == 0.0
    assert u[3, 0] == pytest.approx(1 - np.sqrt(2), rel=1e-14)


MULTI = """
name: sontag_mi
states: [x1, x2]
inputs: [u1, u2]
dynamics:
  x1: x2 - x1**3 + u1
  x2: -sin(x1) + x1*u2
design:
  method: sontag
  clf: x1**2 + x2**2
"""


def test_multi_input_formula():
    d = design(plant_from_text(MULTI))
    assert len(d.control) == 2
    assert verify(d).passed
    x1, x2 = d.states
    u = d.graph.inline(d.control)
    a = 2 * x1 * (x2 - x1 ** 3) + 2 * x2 * (-sp.sin(x1))
    b = [2 * x1, 2 * x2 * x1]
    beta = b[0] ** 2 + b[1] ** 2
    pt = {x1: sp.Rational(3, 10), x2: sp.Rational(-7, 10)}
    kappa = ((a + sp.sqrt(a ** 2 + beta ** 2)) / beta).subs(pt)
    for uj, bj in zip(u, b):
        assert abs(sp.N(uj.subs(pt) + kappa * bj.subs(pt), 40)) < 1e-30


def test_clf_from_lqr_on_linearisation():
    text = """
name: sontag_lqr
states: [x1, x2]
inputs: [u]
dynamics:
  x1: x2
  x2: sin(x1) + u
design:
  method: sontag
"""
    d = design(plant_from_text(text))
    assert verify(d).passed
    assert any("LQR" in s for s in d.summary)


@pytest.mark.parametrize("change, msg", [
    (("x2: -sin(x1) + x1*u2", "x2: -sin(x1) + x1*u2**2"), "not affine in the input"),
    (("x1: x2 - x1**3 + u1", "x1: x2 - x1**3 + u1 + 1"), "not an equilibrium"),
    (("clf: x1**2 + x2**2", "clf: x1**2 - x2**2"), "not positive definite"),
    (("clf: x1**2 + x2**2", "clf: x1**2 + u1"), "not declared"),
])
def test_refusals(change, msg):
    with pytest.raises(PlantError) as exc:
        design(plant_from_text(MULTI.replace(*change)))
    assert msg in str(exc.value)
