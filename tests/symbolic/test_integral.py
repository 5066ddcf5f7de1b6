"""integral_adaptive: decomposition, integrals without division by e, the proven claim."""
import dataclasses
import importlib.util
from pathlib import Path

import mpmath
import numpy as np
import pytest
import sympy as sp

from lyapgen.design import design
from lyapgen.errors import DesignError
from lyapgen.plant.loader import plant_from_text
from lyapgen.verify import randomized_identity, symbolic_identity, verify

EX = Path(__file__).resolve().parents[2] / "examples"


@pytest.fixture(scope="module")
def survey(example_design):
    return example_design("integral_survey")


def test_survey_claim_proven(survey):
    report = verify(survey)
    assert report.passed, report.lines()
    k = survey.gains[0].symbol
    assert sp.expand(survey.claim.V_dot + k * survey.quantities["e"][0] ** 2) == 0


def test_wrong_update_sign_fails(survey):
    bad = dataclasses.replace(survey, xi_dot=tuple(-e for e in survey.xi_dot))
    assert not symbolic_identity(bad).passed
    assert not randomized_identity(bad).passed


def test_law_never_divides_by_e(survey):
    G = survey.graph
    x, yr, _ = survey.states[0], *survey.reference
    u = G.inline(list(survey.control))[0]
    e = sp.Symbol("E", real=True)
    ue = u.xreplace({x: yr + e})
    for p in sp.preorder_traversal(ue):
        if p.is_Pow and p.exp.is_negative:
            assert p.base.xreplace({e: 0}) != 0 or not p.base.has(e)
    # J uses quadrature (SymPy's closed form divides by e), V0 a checked closed form
    forms = survey.summary[0]
    assert "J_theta1: 12-point Gauss" in forms and "V0 (part of theta1): closed form" in forms


def test_V0_closed_form_is_the_integral(survey):
    G = survey.graph
    V0 = G.inline([survey.quantities["V0"][0]])[0]
    x, yr = survey.states[0], survey.reference[0]
    th = dict(zip(survey.parameters, (1, 2, sp.Rational(-1, 2))))
    for xv, dv in ((0.7, 0.3), (-1.1, 0.4), (2.0, -1.5)):
        got = float(V0.xreplace({x: xv, yr: dv, **th}))
        want = mpmath.quad(lambda s, dv=dv: (s - dv) * (1 + 2 * s**2) / (1 + s**2), [dv, xv])
        assert abs(got - float(want)) < 1e-12


POLY = """
name: poly_integral
states: [x]
inputs: [u]
parameters:
  a: {unknown: true, nominal: 1, sign: positive}
  b: {unknown: true, nominal: 0}
dynamics:
  x: (b*x + u)/(a + x**2)
output: x
design:
  method: integral_adaptive
simulation:
  parameters: {a: 2, b: -1}
  x0: [0.1]
  t_final: 5
  reference: sin(t)
"""


def test_derived_decomposition_and_closed_forms():
    d = design(plant_from_text(POLY))
    assert "quadrature" not in d.summary[0]
    assert not d.proof_plan.exact
    assert verify(d).passed
    assert "m(x) = a + x**2" in d.summary[1]


def test_regulation_without_output():
    text = POLY.replace("output: x\n", "").replace("  reference: sin(t)\n", "")
    d = design(plant_from_text(text))
    assert d.reference == ()
    assert verify(d).passed


@pytest.mark.parametrize("change,match", [
    (("design:\n  method: integral_adaptive\n",
      "design:\n  method: integral_adaptive\n  weighting: 1 - x**2\n"), "must be positive"),
    (("design:\n  method: integral_adaptive\n",
      "design:\n  method: integral_adaptive\n  inertia: a + 2*x**2\n"), "is not the plant's"),
    (("x: (b*x + u)/(a + x**2)", "x: b*x + u/a"), "nonlinearly"),
    (("x: (b*x + u)/(a + x**2)", "x: (b*x + u)/(a - 2)"), "must be positive"),
])
def test_refusals(change, match):
    with pytest.raises(DesignError, match=match):
        design(plant_from_text(POLY.replace(*change)))


def _module(tmp_path, d):
    codegen = pytest.importorskip("lyapgen.codegen")
    if not hasattr(codegen, "generate"):
        pytest.skip("code generator not available")
    codegen.generate(d, tmp_path, target="numpy")
    spec = importlib.util.spec_from_file_location(d.plant.name, tmp_path / f"{d.plant.name}.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_generated_law_finite_at_zero_error(survey, tmp_path):
    mod = _module(tmp_path, survey)
    yd = np.array([-1.3, 0.0, 0.4, 2.0])
    x = np.stack([yd, yd + 1e-9, yd - 1e-300], axis=0).reshape(-1, 1)
    r = np.stack([np.tile(yd, 3), np.full(12, 0.8)], axis=1)
    xi = np.tile([0.5, 0.5, 0.1], (12, 1))
    u = mod.control(x, xi, r)
    xd = mod.xi_dot(x, xi, r)
    V = mod.lyapunov(x, xi, r, np.tile([1.0, 2.0, -0.5], (12, 1)))
    assert np.all(np.isfinite(u)) and np.all(np.isfinite(xd)) and np.all(np.isfinite(V))
    # continuity through e = 0 and θ̂' = 0 there
    assert np.allclose(u[:4], u[4:8], atol=1e-6)
    assert np.all(xd[:4] == 0)
    # the law equals the exact one (closed form J = (atan(x) - atan(y_d))/e) away from e = 0
    xs = yd + 0.7
    r2 = np.stack([yd, np.full(4, 0.8)], axis=1)
    th = np.array([0.5, 0.5, 0.1])
    u2 = mod.control(xs[:, None], np.tile(th, (4, 1)), r2)[:, 0]
    e = xs - yd
    alpha = np.exp(xs**2) / (1 + xs**2)
    J1 = (np.arctan(xs) - np.arctan(yd)) / e
    J2 = 1 - J1
    w = np.stack([-0.8 * J1 / alpha, -0.8 * J2 / alpha, xs**2], axis=1)
    exact = -mod.GAINS["k"] * e / alpha - w @ th
    assert np.allclose(u2, exact, rtol=1e-10, atol=1e-12)
