"""Multi-input MRAC x' = Ax + BΛu: matching gains, proof, mutation, refusals."""
from dataclasses import replace
from pathlib import Path

import pytest
import sympy as sp

from lyapgen.design import design
from lyapgen.errors import PlantError
from lyapgen.plant import load_plant, plant_from_text
from lyapgen.verify import verify

ROOT = Path(__file__).resolve().parents[2]
EXAMPLE = ROOT / "examples" / "mrac_two_inputs.yaml"


def test_matching_gains_known_answer_and_proof():
    d = design(load_plant(str(EXAMPLE)))
    a1, a2, l1, l2 = d.parameters
    # A = [[a1, 1/2], [1, -a2]], B = I, Λ = diag(l1, l2), A_m = diag(-2, -3), B_m = diag(2, 3)
    K = sp.Matrix(2, 2, list(d.quantities["K_star"]))
    Kr = sp.Matrix(2, 2, list(d.quantities["Kr_star"]))
    A = sp.Matrix([[a1, sp.Rational(1, 2)], [1, -a2]])
    Lam = sp.diag(l1, l2)
    assert (A + Lam * K - sp.diag(-2, -3)).applyfunc(sp.simplify) == sp.zeros(2, 2)
    assert (Lam * Kr - sp.diag(2, 3)).applyfunc(sp.simplify) == sp.zeros(2, 2)
    assert [r.name for r in d.reference] == ["r1", "r2"]
    assert len(d.controller_states) == 2 + 2 * (2 + 2)
    assert verify(d).passed


def test_a_flipped_update_law_is_caught():
    d = design(load_plant(str(EXAMPLE)))
    xi_dot = list(d.xi_dot)
    xi_dot[2] = -xi_dot[2]                        # k1_1_hat' with the wrong sign
    assert not verify(replace(d, xi_dot=tuple(xi_dot))).passed


TEXT = """name: m
states: [x1, x2]
inputs: [u1, u2]
parameters:
  a: {unknown: true}
  l1: {unknown: true, nominal: 1, sign: positive}
  l2: {unknown: true, nominal: 1, sign: positive}
dynamics:
  x1: a*x1 + l1*u1
  x2: x1 + l2*u2
design:
  method: mrac
  reference_model:
    A: [[-1, 0], [0, -2]]
    B: [[1, 0], [0, 2]]
"""


def _refused(text, fragment):
    with pytest.raises(PlantError) as info:
        design(plant_from_text(text, "m.yaml"))
    assert fragment in str(info.value), str(info.value)


def test_design_of_the_base_plant():
    assert verify(design(plant_from_text(TEXT))).passed


def test_unknown_sign_of_an_input_gain_is_refused():
    _refused(TEXT.replace("l2: {unknown: true, nominal: 1, sign: positive}",
                          "l2: {unknown: true, nominal: 1}"), "needs its sign")


def test_matching_condition_failure_is_refused():
    text = TEXT.replace("states: [x1, x2]", "states: [x1, x2, x3]").replace(
        "  x2: x1 + l2*u2\n", "  x2: x1 + l2*u2\n  x3: x1 - x3\n").replace(
        "A: [[-1, 0], [0, -2]]", "A: [[-1, 0, 0], [0, -2, 0], [0, 0, -3]]").replace(
        "B: [[1, 0], [0, 2]]", "B: [[1, 0], [0, 2], [0, 0]]")
    _refused(text, "the matching condition fails")


def test_two_unknowns_in_one_input_column_are_refused():
    _refused(TEXT.replace("x2: x1 + l2*u2", "x2: x1 + l2*u2 + a*u1"), "holds the unknowns")


def test_multi_input_mrac_needs_matrices():
    _refused(TEXT.replace("""    A: [[-1, 0], [0, -2]]
    B: [[1, 0], [0, 2]]""", "    poles: [-1, -2]"), "give the reference model as matrices")
