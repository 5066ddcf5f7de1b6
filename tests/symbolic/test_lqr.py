"""lqr: known answer, exact certificate, and the proof of V' = -xᵀMx."""
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import sympy as sp

from lyapgen.design import design
from lyapgen.design.lyap import exact_matrix, is_positive_definite
from lyapgen.errors import DesignError, PlantError
from lyapgen.plant import plant_from_text
from lyapgen.verify import verify

EX = Path(__file__).resolve().parents[2] / "examples"

DOUBLE = """
name: di
states: [x1, x2]
inputs: [u]
dynamics: {x1: x2, x2: u}
design: {method: lqr, Q: [1, 1], R: 1}
"""


def test_double_integrator_known_answer(example_design):
    d = example_design("lqr_double_integrator")
    K = np.array([float(v) for v in d.quantities["K"]])
    P = np.array([float(v) for v in d.quantities["P"]]).reshape(2, 2)
    assert np.allclose(K, [1.0, np.sqrt(3.0)], atol=1e-12, rtol=0)
    assert np.allclose(P, [[np.sqrt(3), 1], [1, np.sqrt(3)]], atol=1e-12, rtol=0)
    u = d.control[0]
    assert float(u.coeff(d.states[0])) == pytest.approx(-1.0, abs=1e-12)
    assert float(u.coeff(d.states[1])) == pytest.approx(-np.sqrt(3.0), abs=1e-12)


def test_verify_proves_exact_claim_and_certificate(example_design):
    d = example_design("lqr_double_integrator")
    report = verify(d)
    assert report.passed, report.lines()
    M = sp.Matrix(2, 2, d.quantities["M"])
    assert all(v.is_Rational for v in M)
    assert is_positive_definite(M)
    # M is computed from the emitted (rounded) P and K exactly
    P = exact_matrix(sp.Matrix(2, 2, d.quantities["P"]))
    K = exact_matrix(sp.Matrix(1, 2, d.quantities["K"]))
    A = sp.Matrix([[0, 1], [0, 0]])
    B = sp.Matrix([0, 1])
    Acl = A - B * K
    assert M == -(P * Acl + Acl.T * P)
    # close to Q + PBR^-1BᵀP but not equal (rounding): the claim is for the rounded numbers
    ideal = sp.eye(2) + P * B * B.T * P
    assert 0 < max(abs(float(v)) for v in (M - ideal)) < 1e-10


def test_wrong_claim_is_caught():
    d = design(plant_from_text(DOUBLE))
    x1 = d.states[0]
    wrong = d.claim.V_dot + sp.Rational(1, 10 ** 12) * x1 ** 2
    bad = replace(d, claim=replace(d.claim, V_dot=wrong))
    report = verify(bad)
    assert not report.passed


def test_three_state_two_input_weights():
    text = """
name: lq3
states: [x1, x2, x3]
inputs: [u1, u2]
dynamics: {x1: x2, x2: x3 + u1, x3: 2*x1 - x3 + u2}
design:
  method: lqr
  Q: [[2, 0.5, 0], [0.5, 1, 0], [0, 0, 3]]
  R: [1, 0.5]
"""
    d = design(plant_from_text(text))
    assert verify(d).passed
    from scipy.linalg import solve_continuous_are
    A = np.array([[0, 1, 0], [0, 0, 1], [2, 0, -1.0]])
    B = np.array([[0, 0], [1, 0], [0, 1.0]])
    Q = np.array([[2, .5, 0], [.5, 1, 0], [0, 0, 3]])
    R = np.diag([1, .5])
    P = solve_continuous_are(A, B, Q, R)
    K = np.linalg.solve(R, B.T @ P)
    Kd = np.array([float(v) for v in d.quantities["K"]]).reshape(2, 3)
    assert np.allclose(Kd, K, rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("design_keys, msg", [
    ("Q: [1, -1]", "positive semidefinite"),
    ("Q: [[1, 2], [0, 1]]", "symmetric"),
    ("Q: [1, 1, 1]", "2 diagonal entries"),
    ("R: 0", "positive definite"),
])
def test_bad_weights_refused(design_keys, msg):
    text = DOUBLE.replace("design: {method: lqr, Q: [1, 1], R: 1}",
                          "design:\n  method: lqr\n  " + design_keys)
    with pytest.raises(PlantError) as exc:
        design(plant_from_text(text))
    assert msg in str(exc.value)
    assert "design." in str(exc.value)


def test_nonlinear_term_refused():
    text = DOUBLE.replace("x2: u", "x2: u + x1**2")
    with pytest.raises(DesignError) as exc:
        design(plant_from_text(text))
    s = str(exc.value)
    assert "dynamics.x2" in s and "x1**2" in s and "linear" in s


def test_unstabilisable_refused():
    text = DOUBLE.replace("x1: x2, x2: u", "x1: x1, x2: u")
    with pytest.raises(DesignError) as exc:
        design(plant_from_text(text))
    assert "not stabilisable" in str(exc.value)
