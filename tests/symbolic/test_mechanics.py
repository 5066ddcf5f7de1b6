"""Mechanics of the robot examples: D, C, G, Ḋ − 2C skew, the regressor and its base parameters."""
import random
from pathlib import Path

import numpy as np
import pytest
import sympy as sp

from lyapgen.design.mechanics import canonical, mechanics, regressor
from lyapgen.plant import load_plant
from lyapgen.plant.loader import plant_from_text

EX = Path(__file__).resolve().parents[2] / "examples"
ROBOTS = ["arm2", "arm3", "arm1_payload", "arm2_pd"]


@pytest.fixture(scope="module", params=ROBOTS)
def robot(request):
    plant = load_plant(EX / f"{request.param}.yaml")
    mech = mechanics(plant)
    return plant, mech


def test_skew_symmetry(robot):
    plant, mech = robot
    assert mech.skew_residual().is_zero_matrix
    # and C is not trivially zero for a multi-link arm, so the test has teeth
    if mech.n > 1:
        assert not mech.C.is_zero_matrix


def test_inertia_symmetric_and_velocity_free(robot):
    plant, mech = robot
    assert mech.D == mech.D.T
    assert not mech.D.has(*mech.qd)


def test_regressor_identity(robot):
    plant, mech = robot
    if not plant.unknowns:
        pytest.skip("no unknown parameters")
    reg = regressor(plant, mech)
    W = mech.D * sp.Matrix(reg.a) + mech.C * sp.Matrix(reg.v) + mech.G
    lhs = reg.Y * sp.Matrix(reg.lumped) + reg.Y0
    assert all(sp.expand(e) == 0 for e in lhs - W)


def _rank(reg, mech, samples=30, seed=3):
    vars_ = list(mech.q) + list(mech.qd) + list(reg.v) + list(reg.a)
    f = sp.lambdify(vars_, reg.Y, modules="numpy")
    rng = random.Random(seed)
    rows = [np.array(f(*[rng.uniform(-2, 2) for _ in vars_]), dtype=float) for _ in range(samples)]
    return np.linalg.matrix_rank(np.vstack(rows), tol=1e-9)


def test_base_parameters_minimal(robot):
    plant, mech = robot
    if not plant.unknowns:
        pytest.skip("no unknown parameters")
    reg = regressor(plant, mech)
    assert _rank(reg, mech) == reg.Y.shape[1]


def test_two_link_inertia_matches_textbook():
    plant = load_plant(EX / "arm2.yaml")
    mech = mechanics(plant)
    m1, m2 = plant.unknowns
    q2 = plant.coordinates[1]
    l1, l2 = 1, sp.Rational(4, 5)
    D = sp.Matrix([[(m1 + m2) * l1**2 + m2 * l2**2 + 2 * m2 * l1 * l2 * sp.cos(q2),
                    m2 * l2**2 + m2 * l1 * l2 * sp.cos(q2)],
                   [m2 * l2**2 + m2 * l1 * l2 * sp.cos(q2), m2 * l2**2]])
    assert (mech.D - D).applyfunc(sp.expand).is_zero_matrix
    # textbook Coriolis matrix with h = m2 l1 l2 sin q2
    q1d, q2d = plant.velocities
    h = m2 * l1 * l2 * sp.sin(q2)
    C = sp.Matrix([[-h * q2d, -h * (q1d + q2d)], [h * q1d, 0]])
    assert (mech.C - C).applyfunc(sp.expand).is_zero_matrix


def test_three_link_merges_dependent_columns():
    plant = load_plant(EX / "arm3.yaml")
    reg = regressor(plant, mechanics(plant))
    assert len(reg.monomials) == 6 and reg.Y.shape[1] == 5
    I1, m1 = plant.parameter("I1").symbol, plant.parameter("m1").symbol
    assert sp.expand(reg.lumped[0] - (I1 + m1 / 4)) == 0


UNKNOWN_LENGTH = """
name: arm2_lengths
coordinates: [q1, q2]
inputs: [tau1, tau2]
parameters:
  m1: {unknown: true, nominal: 1, sign: positive}
  m2: {unknown: true, nominal: 1, sign: positive}
  l2: {unknown: true, nominal: 1, sign: positive}
  l1: 1
inertia_matrix:
  - [m1*l1**2 + m2*(l1**2 + l2**2 + 2*l1*l2*cos(q2)), m2*(l2**2 + l1*l2*cos(q2))]
  - [m2*(l2**2 + l1*l2*cos(q2)), m2*l2**2]
potential_energy: 0
design: {method: robot_adaptive}
"""


def test_products_of_parameters_become_lumped_base_parameters():
    plant = plant_from_text(UNKNOWN_LENGTH)
    mech = mechanics(plant)
    reg = regressor(plant, mech)
    m1, m2, l2 = plant.unknowns
    # horizontal two-link arm: base parameters m1 + m2 (l1 = 1), m2*l2**2, m2*l2
    got = {sp.expand(t) for t in reg.lumped}
    assert got == {sp.expand(m1 + m2), m2 * l2**2, m2 * l2}
    assert _rank(reg, mech) == 3
    W = mech.D * sp.Matrix(reg.a) + mech.C * sp.Matrix(reg.v) + mech.G
    assert all(sp.expand(e) == 0 for e in reg.Y * sp.Matrix(reg.lumped) + reg.Y0 - W)


def test_canonical_trig_form():
    q1, q2 = sp.symbols("q1 q2", real=True)
    assert canonical(sp.sin(q1)**2 + sp.cos(q1)**2, (q1, q2)) == 1
    e = sp.sin(q1) * sp.sin(q1 + q2) + sp.cos(q1) * sp.cos(q1 + q2)
    assert canonical(e, (q1, q2)) == sp.cos(q2)
