"""lyapunov_redesign: adaptive, sign and saturation modes."""
from pathlib import Path

import numpy as np
import pytest
import sympy as sp

from lyapgen.verify import verify

EX = Path(__file__).resolve().parents[2] / "examples"


def test_adaptive_redesign(example_design):
    d = example_design("redesign_adaptive")
    rep = verify(d)
    assert rep.passed, rep.lines()
    x1, x2 = d.states
    assert d.quantities["omega"] and d.graph.inline(d.quantities["omega"]) == [x1 ** 2, sp.sin(x2)]
    assert [s.name for s in d.controller_states] == ["theta1_hat", "theta2_hat"]
    assert [p.name for p in d.parameters] == ["theta1", "theta2"]
    # V' = ∂V0/∂x (f + g u0): no θ or θ̂ in the claim
    W = d.graph.inline([d.claim.V_dot])[0]
    assert not (W.free_symbols - {x1, x2})
    assert not d.claim.slack


def test_sign_redesign(example_design):
    d = example_design("redesign_sign")
    rep = verify(d)
    assert rep.passed, rep.lines()
    assert d.discontinuous
    assert len(d.uncertain) == 1 and d.uncertain[0].name == "delta"
    assert d.claim.relation == "<="
    (term, why), = d.claim.slack
    assert "|δ| ≤ Δ" in why
    # the slack term is ≤ 0 whenever |δ| ≤ Δ = 0.4 (sampled; the reason is the proof)
    f = sp.lambdify(list(d.states) + [d.uncertain[0]], d.graph.inline([term])[0], "numpy")
    rng = np.random.default_rng(0)
    X = rng.uniform(-3, 3, (2, 1000))
    D = rng.uniform(-0.4, 0.4, 1000)
    assert np.all(f(X[0], X[1], D) <= 1e-12)
    # nominal from the file: W = -x1² - x2²
    W = sp.expand(d.graph.inline([d.claim.V_dot])[0])
    assert W == -d.states[0] ** 2 - d.states[1] ** 2


def test_saturation_redesign_and_ultimate_bound(example_design):
    d = example_design("redesign_saturation")
    rep = verify(d)
    assert rep.passed, rep.lines()
    assert not d.discontinuous
    assert d.ultimate_bound is not None and d.ultimate_bound.is_Rational
    P = np.array([float(v) for v in (sp.hessian(d.lyapunov, d.states) / 2)]).reshape(2, 2)
    W = d.graph.inline([d.claim.V_dot])[0] - sp.Rational(1, 20)
    M = -np.array([float(v) for v in (sp.hessian(W, d.states) / 2)]).reshape(2, 2)
    expected = max(np.linalg.eigvalsh(P)) * 0.05 / min(np.linalg.eigvalsh(M))
    assert float(d.ultimate_bound) == pytest.approx(expected, rel=1e-5)
    assert float(d.ultimate_bound) >= expected
    (term, why), = d.claim.slack
    f = sp.lambdify(list(d.states) + [d.uncertain[0]], d.graph.inline([term])[0], "numpy")
    rng = np.random.default_rng(1)
    X = rng.uniform(-3, 3, (2, 2000))
    bound = 0.5 + 0.5 * np.abs(X[0])
    D = rng.uniform(-1, 1, 2000) * bound
    assert np.all(f(X[0], X[1], D) <= 1e-12)
