"""mrac: matching gains, the reference model in ξ, and V' = -eᵀQ̂e."""
from pathlib import Path

import sympy as sp

from lyapgen.design import design
from lyapgen.design.lyap import is_positive_definite
from lyapgen.plant import plant_from_text
from lyapgen.verify import verify

EX = Path(__file__).resolve().parents[2] / "examples"


def test_lti_matching_gains_and_model_following(example_design):
    d = example_design("mrac_second_order")
    a1, a2, g = d.parameters
    x1, x2 = d.states
    r = d.reference[0]
    assert [s.name for s in d.controller_states] == ["x1_m", "x2_m", "k1_hat", "k2_hat", "kr_hat"]
    assert d.reference_map == ((0, 0),)
    # poles -2, -3: s² + 5s + 6, a_m = (6, 5), g_m = a_m1 = 6 (unit DC gain)
    assert d.quantities["a_m"] == (6, 5)
    k1, k2 = d.quantities["k_star"]
    assert sp.simplify(k1 - (a1 - 6) / g) == 0
    assert sp.simplify(k2 - (a2 - 5) / g) == 0
    assert sp.simplify(d.quantities["kr_star"][0] - sp.Rational(6) / g) == 0
    # with the ideal gains the plant IS the reference model (x' = A_m x + g_m b r)
    ideal = dict(zip(d.controller_states[2:], [k1, k2, d.quantities["kr_star"][0]]))
    u = d.control[0].xreplace(ideal)
    rhs = [sp.simplify(e.xreplace({d.inputs[0]: u})) for e in d.plant_rhs]
    assert rhs[0] == x2
    assert sp.expand(rhs[1] - (-6 * x1 - 5 * x2 + 6 * r)) == 0
    # V vanishes at e = 0 with exact estimates; the reference model is integrated in ξ
    V = d.graph.inline([d.lyapunov])[0]
    at = {x1: d.controller_states[0], x2: d.controller_states[1], **ideal}
    assert sp.simplify(V.xreplace(at)) == 0
    assert d.xi_dot[1] == -6 * d.controller_states[0] - 5 * d.controller_states[1] + 6 * r
    # the nominal estimates (a = 0, g = 1) are the default initial ξ
    assert tuple(d.xi0) == (0, 0, -6, -5, 6)


def test_lti_verify_and_exact_qhat(example_design):
    d = example_design("mrac_second_order")
    rep = verify(d)
    assert rep.passed, rep.lines()
    Qhat = sp.Matrix(2, 2, d.quantities["Q_hat"])
    assert is_positive_definite(Qhat)
    assert max(abs(float(v)) for v in (Qhat - 20 * sp.eye(2))) < 1e-11


def test_negative_input_gain_flips_the_update():
    text = """
name: mneg
states: [x1]
inputs: [u]
parameters:
  a: {unknown: true}
  g: {unknown: true, sign: negative, nominal: -1}
dynamics: {x1: -a*x1 + g*u}
design:
  method: mrac
  reference_model: {poles: [-1]}
"""
    d = design(plant_from_text(text))
    assert verify(d).passed
    # θ̂' = -sgn(g) Γ φ eᵀPb = +Γ φ eᵀPb for g < 0: V holds |g| = -g
    V = d.graph.inline([d.lyapunov])[0]
    g = d.parameters[1]
    assert V.has(g)
    pt = {s: sp.Rational(1, 3) for s in V.free_symbols if s != g}
    assert V.xreplace(pt).subs(g, -2) > 0


def test_nonlinear_form(example_design):
    d = example_design("mrac_nonlinear")
    assert verify(d).passed
    x1, x2 = d.states
    th_hat = d.controller_states[2:]
    u = d.graph.inline(d.control)[0]
    r = d.reference[0]
    expected = -2 * x1 - 3 * x2 - x1 ** 3 * th_hat[0] - x2 * sp.Abs(x2) * th_hat[1] + 2 * r
    assert sp.expand(u - expected) == 0


def test_wrong_sign_of_adaptation_is_caught(example_design):
    from dataclasses import replace
    d = example_design("mrac_second_order")
    bad = replace(d, xi_dot=d.xi_dot[:2] + tuple(-v for v in d.xi_dot[2:]))
    assert not verify(bad).passed
