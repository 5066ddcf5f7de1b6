"""LQR and Sontag with several inputs: known answers of the bundled examples, a mutation."""
from dataclasses import replace
from pathlib import Path

import numpy as np
import sympy as sp

from lyapgen.design import design
from lyapgen.plant import load_plant
from lyapgen.verify import verify

ROOT = Path(__file__).resolve().parents[2]


def _design(name):
    return design(load_plant(str(ROOT / "examples" / f"{name}.yaml")))


def test_lqr_planar_mass_known_answer():
    d = _design("lqr_planar_mass")
    assert len(d.inputs) == len(d.control) == 2
    K = np.array([float(v) for v in d.quantities["K"]]).reshape(2, 4)
    r3 = np.sqrt(3.0)
    assert np.allclose(K, [[1, 0, r3, 0], [0, 1, 0, r3]], atol=1e-12)
    P = np.array([float(v) for v in d.quantities["P"]]).reshape(4, 4)
    assert np.allclose(P, [[r3, 0, 1, 0], [0, r3, 0, 1], [1, 0, r3, 0], [0, 1, 0, r3]],
                       atol=1e-12)
    assert verify(d).passed


def test_sontag_two_inputs_is_the_universal_formula_and_a_wrong_input_is_caught():
    d = _design("sontag_two_inputs")
    x1, x2 = d.states
    a = x1 * (x1 * x2) + x2 * sp.sin(x1)
    b = [x1, (1 + x1 ** 2) * x2]
    beta = b[0] ** 2 + b[1] ** 2
    u = d.graph.inline(list(d.control))
    for pt in ({x1: sp.Rational(3, 10), x2: sp.Rational(-7, 10)},
               {x1: sp.Rational(-2), x2: sp.Rational(1, 3)}):
        kappa = ((a + sp.sqrt(a ** 2 + beta ** 2)) / beta).subs(pt)
        for uj, bj in zip(u, b):
            assert abs(sp.N(uj.subs(pt) + kappa * bj.subs(pt), 40)) < 1e-30
    assert verify(d).passed
    flipped = replace(d, control=(d.control[0], -d.control[1]))
    assert not verify(flipped).passed
