"""integral_adaptive on the chain form of eq. 140–141: filtered error s, proof, s = 0, refusals."""
import dataclasses
import importlib.util
from pathlib import Path

import numpy as np
import pytest
import sympy as sp

from lyapgen.design import design
from lyapgen.errors import DesignError, LyapgenError
from lyapgen.plant import load_plant
from lyapgen.plant.loader import plant_from_text
from lyapgen.verify import randomized_identity, symbolic_identity, verify

EX = Path(__file__).resolve().parents[2] / "examples"


@pytest.fixture(scope="module")
def chain2():
    return design(load_plant(EX / "integral_chain2.yaml"))


# α and m depend on x1 and x2, so V_0 depends on x1 through m_α and on ν; J and K by quadrature
QUAD = """
name: quad_chain
states: [x1, x2]
inputs: [u]
parameters:
  theta1: {unknown: true, nominal: 0.5, sign: positive}
  theta2: {unknown: true, nominal: 0.5, sign: positive}
  theta3: {unknown: true, nominal: 0.0}
dynamics:
  x1: x2
  x2: (theta3*x1**2 + u)*exp(x2**2)/(theta1 + theta2*x1**2*x2**2)
output: x1
design:
  method: integral_adaptive
  inertia: exp(-x2**2)*(theta1 + theta2*x1**2*x2**2)
  force: theta3*x1**2
  weighting: exp(x2**2)/(1 + x1**2*x2**2)
"""

CHAIN3 = """
name: chain3_integral
states: [x1, x2, x3]
inputs: [u]
parameters:
  a: {unknown: true, nominal: 1, sign: positive}
  b: {unknown: true, nominal: 0}
dynamics:
  x1: x2
  x2: x3
  x3: (b*x1*x3 + sin(x2) + u)/(a + x1**2*x3**2 + x2**2)
output: x1
design:
  method: integral_adaptive
  gains: {Lambda: 3}
"""


def test_chain2_claim_proven(chain2):
    report = verify(chain2)
    assert report.passed, report.lines()
    assert len(chain2.states) == 2 and len(chain2.reference) == 3
    G = chain2.graph
    k = chain2.gains[0].symbol
    L = [g.symbol for g in chain2.gains if g.name == "Lambda"][0]
    x1, x2 = chain2.states
    yr, yr1, _ = chain2.reference
    s = G.inline([chain2.quantities["s"][0]])[0]
    assert sp.expand(s - (x2 - yr1 + L * (x1 - yr))) == 0
    assert sp.expand(chain2.claim.V_dot + k * chain2.quantities["s"][0] ** 2) == 0
    assert "quadrature" not in chain2.summary[0]


@pytest.mark.parametrize("text", [QUAD, CHAIN3, CHAIN3.replace("output: x1\n", "")],
                         ids=["quadrature", "n3", "n3-regulation"])
def test_other_chains_proven(text):
    d = design(plant_from_text(text))
    report = verify(d)
    assert report.passed, report.lines()


def test_quadrature_chain_keeps_exact_integrals():
    d = design(plant_from_text(QUAD))
    assert "J_theta1: 12-point Gauss" in d.summary[0]
    assert "K_x1_theta1: 12-point Gauss" in d.summary[0]
    assert d.proof_plan.exact


def test_flipped_signs_fail(chain2):
    bad = dataclasses.replace(chain2, xi_dot=tuple(-e for e in chain2.xi_dot))
    assert not symbolic_identity(bad).passed
    assert not randomized_identity(bad).passed
    assert not verify(bad).passed
    # a wrong sign on the chain-rule terms of ω (the ∂V_0/∂x_1 part) is caught as well
    G = chain2.graph
    om = [w for w in G.intermediates_in(G.definition(chain2.control[0]))
          if w.name.startswith("omega_theta2")][0]
    d = chain2.graph.definition(om)
    Ksym = [t for t in d.free_symbols if t.name.startswith("K_x1")][0]
    G.redefine(om, d.xreplace({Ksym: -Ksym}))
    try:
        assert not symbolic_identity(chain2).passed
        assert not randomized_identity(chain2).passed
    finally:
        G.redefine(om, d)
    assert verify(chain2).passed


def _module(tmp_path, d):
    codegen = pytest.importorskip("lyapgen.codegen")
    if not hasattr(codegen, "generate"):
        pytest.skip("code generator not available")
    codegen.generate(d, tmp_path, target="numpy")
    spec = importlib.util.spec_from_file_location(d.plant.name, tmp_path / f"{d.plant.name}.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.mark.parametrize("which", ["chain2", "quadrature"])
def test_generated_law_finite_at_zero_s(which, chain2, tmp_path):
    d = chain2 if which == "chain2" else design(plant_from_text(QUAD))
    mod = _module(tmp_path, d)
    L = float(dict((g.name, g.default) for g in d.gains)["Lambda"])
    yd = np.array([-1.3, 0.0, 0.4, 2.0])
    yd1 = np.array([0.8, -0.5, 0.0, 1.1])
    x1 = yd + np.array([0.3, -0.2, 0.0, 0.5])
    x2s0 = yd1 - L * (x1 - yd)                      # s = 0 exactly
    x = np.concatenate([np.stack([x1, x2s0 + dx], axis=1) for dx in (0.0, 1e-9, -1e-300)])
    r = np.tile(np.stack([yd, yd1, np.full(4, 0.3)], axis=1), (3, 1))
    xi = np.tile([0.5, 0.5, 0.1], (12, 1))
    u = mod.control(x, xi, r)
    xd = mod.xi_dot(x, xi, r)
    V = mod.lyapunov(x, xi, r, np.tile([1.0, 2.0, -0.5], (12, 1)))
    assert np.all(np.isfinite(u)) and np.all(np.isfinite(xd)) and np.all(np.isfinite(V))
    assert np.allclose(u[:4], u[4:8], atol=1e-6)
    assert np.all(xd[:4] == 0)                      # θ̂' = Γωαs vanishes at s = 0
    # and the module agrees with the design away from s = 0 (exact ω through SymPy)
    G = d.graph
    uexpr = G.inline(list(d.control))[0].xreplace(d.gain_defaults)
    args = list(d.states) + list(d.controller_states) + list(d.reference)
    f = sp.lambdify(args, uexpr, modules="numpy")
    xs = x[:4] + np.array([0.0, 0.4])
    want = f(*xs.T, *xi[:4].T, *r[:4].T)
    got = mod.control(xs, xi[:4], r[:4])[:, 0]
    assert np.allclose(got, want, rtol=1e-9, atol=1e-12)


@pytest.mark.parametrize("change,match", [
    (("  x1: x2\n", "  x1: x2 + x1\n"), "chain form"),
    (("  x1: x2\n", "  x1: u\n"), "chain form"),
    (("output: x1\n", "output: x2\n"), "first state"),
    (("  weighting: exp(x2**2)/(1 + x1**2*x2**2)\n", "  weighting: 1 - x1**2\n"), "must be "
                                                                                  "positive"),
])
def test_refusals(change, match):
    with pytest.raises(DesignError, match=match):
        design(plant_from_text(QUAD.replace(*change)))


def test_lambda_needs_a_chain():
    one = """
name: one_state
states: [x]
inputs: [u]
parameters:
  a: {unknown: true, nominal: 1, sign: positive}
dynamics:
  x: u/a
output: x
design:
  method: integral_adaptive
  gains: {Lambda: 2}
"""
    with pytest.raises(LyapgenError, match="Lambda"):
        design(plant_from_text(one))
