"""Adaptive Lyapunov redesign with two inputs: Ω from G ω = ∂x'/∂θ, proof, mutation, refusals."""
from dataclasses import replace
from pathlib import Path

import pytest
import sympy as sp

from lyapgen.design import design
from lyapgen.errors import PlantError
from lyapgen.plant import load_plant, plant_from_text
from lyapgen.verify import verify

ROOT = Path(__file__).resolve().parents[2]
EXAMPLE = ROOT / "examples" / "redesign_adaptive2.yaml"


def test_omega_is_solved_from_the_input_matrix_and_the_claim_is_proven():
    d = design(load_plant(str(EXAMPLE)))
    px, py, vx, vy = d.states
    omega = d.graph.inline(list(d.quantities["omega"]))
    assert [sp.simplify(o) for o in omega] == [px ** 2, 0, 0, sp.sin(vy)]
    assert [s.name for s in d.controller_states] == ["theta1_hat", "theta2_hat"]
    assert len(d.control) == 2
    assert verify(d).passed


def test_update_law_with_a_flipped_sign_is_caught():
    d = design(load_plant(str(EXAMPLE)))
    bad = replace(d, xi_dot=(-d.xi_dot[0], d.xi_dot[1]))
    assert not verify(bad).passed


TEXT = """name: r
states: [x1, x2, x3]
inputs: [u1, u2]
parameters:
  a: {unknown: true}
dynamics:
  x1: x2
  x2: u1 + a*x1**2
  x3: u2 + x1
design:
  method: lyapunov_redesign
  uncertainty: adaptive
"""


def _refused(text, fragment):
    with pytest.raises(PlantError) as info:
        design(plant_from_text(text, "r.yaml"))
    assert fragment in str(info.value), str(info.value)


def test_unmatched_uncertainty_is_refused():
    _refused(TEXT.replace("x1: x2", "x1: x2 + a*x3"), "the uncertainty is not matched")


def test_robust_mode_with_two_inputs_is_refused():
    _refused(TEXT.replace("uncertainty: adaptive", "uncertainty: {bound: 1, mode: sign}").replace(
        "  a: {unknown: true}\n", "  a: 1\n"), "takes one input in this version")


def test_nominal_from_the_file_with_two_inputs_is_refused():
    _refused(TEXT + "  nominal: {control: -x1, lyapunov: x1**2 + x2**2 + x3**2}\n",
             "omit 'nominal'")
