"""Block strict feedback: vector backstepping through square state-dependent G_i."""
from pathlib import Path

import pytest
import sympy as sp

from lyapgen.design import design
from lyapgen.errors import PlantError
from lyapgen.plant import load_plant, plant_from_text
from lyapgen.verify import randomized_identity, symbolic_identity, verify

ROOT = Path(__file__).resolve().parents[2]


def _example():
    return design(load_plant(str(ROOT / "examples" / "block2.yaml")))


def test_block2_is_proven_and_names_its_blocks():
    d = _example()
    assert d.summary[:2] == ("block 1: (x1, x2)", "block 2: (x3, x4)")
    exact = symbolic_identity(d)
    assert exact.passed and "block z-coordinates" in exact.detail, exact.detail
    assert randomized_identity(d, points=3, seed=1).passed
    assert [r.name for r in d.reference] == ["yr1", "yr1_d1", "yr1_d2", "yr2", "yr2_d1",
                                             "yr2_d2"]
    assert any("det G_1 ≠ 0" in a for a in d.claim.assumptions)


def test_first_virtual_control_solves_the_2x2_system():
    """α_1 = G_1⁻¹(−C z_1 − f_1 + y_r'): G_1 α_1 reproduces the right-hand side."""
    d = _example()
    x1, x2, x3, x4 = d.states
    G = d.graph
    a1, a2 = G.inline(list(d.quantities["alpha"][:2]))
    G1 = sp.Matrix([[2 + sp.cos(x1), sp.sin(x2) / 2], [sp.sin(x1) / 2, 2 + sp.cos(x2)]])
    c1, c2 = (g.symbol for g in d.gains[:2])
    yr1, yr1_d1, _, yr2, yr2_d1, _ = d.reference
    rhs = sp.Matrix([-c1 * (x1 - yr1) - x1 ** 2 + yr1_d1, -c2 * (x2 - yr2) - sp.sin(x1) + yr2_d1])
    res = G1 * sp.Matrix([a1, a2]) - rhs
    pt = {x1: sp.Rational(3, 10), x2: sp.Rational(-1, 5), yr1: sp.Rational(1, 7),
          yr1_d1: sp.Rational(1, 2), yr2: sp.Rational(1, 5), yr2_d1: 0, c1: 2, c2: 3}
    for e in res:
        assert abs(sp.N(e.subs(pt), 40)) < 1e-30


def test_flipped_sign_in_a_block_alpha_is_caught():
    d = _example()
    G = d.graph
    alpha = d.quantities["alpha"][0]
    e = G.definition(alpha)
    G.redefine(alpha, -e)
    report = verify(d)
    assert not report.passed


BLOCK = """name: b
states: [x1, x2, x3, x4]
inputs: [u1, u2]
dynamics:
  x1: {x1}
  x2: {x2}
  x3: u1 + u2
  x4: u1 - u2
design:
  method: backstepping
"""


def test_refuses_a_singular_block_matrix():
    text = BLOCK.format(x1="x3 + x1*x4", x2="x2 + x3 + x4")
    with pytest.raises(PlantError) as info:
        design(plant_from_text(text, "b.yaml"))
    msg = str(info.value)
    assert "the inputs do not enter triangularly" in msg
    assert "nor is it a block strict-feedback plant" in msg
    assert "det G_1" in msg and "vanishes at x1 = 1" in msg


def test_refuses_a_block_equation_that_skips_ahead():
    text = BLOCK.format(x1="x3 + x4 + u1", x2="x3 - x4")
    with pytest.raises(PlantError) as info:
        design(plant_from_text(text, "b.yaml"))
    assert "nor is it a block strict-feedback plant" in str(info.value)


def test_block_plant_with_unknown_parameters_is_refused_for_adaptive_methods():
    text = BLOCK.format(x1="x3 + x4 + theta*x1", x2="x3 - x4").replace(
        "design:\n  method: backstepping", "parameters:\n  theta: {unknown: true}\ndesign:\n"
        "  method: tuning_functions")
    with pytest.raises(PlantError) as info:
        design(plant_from_text(text, "b.yaml"))
    assert "the inputs do not enter triangularly" in str(info.value)
