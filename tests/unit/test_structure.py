"""Strict-feedback classification (lyapgen.design.structure): refusals name the breaking term."""
from __future__ import annotations

import pytest
import sympy as sp

from lyapgen.design.structure import strict_feedback
from lyapgen.errors import DesignError, PlantError
from lyapgen.plant import plant_from_text

TEMPLATE = """\
name: sf
states: [x1, x2, x3]
inputs: [u]
parameters:
  theta: {{unknown: true}}
dynamics:
  x1: {f1}
  x2: {f2}
  x3: {f3}
{output}design:
  method: {method}
"""
_TEXTS = {}   # id(plant) -> its source text, to find the expected line independently


def line_of(p, key) -> int:
    """The line of ``key`` ("dynamics.x1" -> the line "  x1: ...") in the plant's text."""
    leaf = key.split(".")[-1]
    lines = _TEXTS[id(p)].splitlines()
    return next(i + 1 for i, text in enumerate(lines) if text.strip().startswith(leaf + ":"))


def plant(f1="x2", f2="x3", f3="u", method="adaptive_backstepping", output="", params=True):
    text = TEMPLATE.format(f1=f1, f2=f2, f3=f3, method=method, output=output)
    if not params:
        text = text.replace("parameters:\n  theta: {unknown: true}\n", "")
    p = plant_from_text(text, file="sf.yaml")
    _TEXTS[id(p)] = text
    return p


def decompose(p):
    adaptive = p.method != "backstepping"
    return strict_feedback(p, method=p.method, adaptive=adaptive)


def refusal(p, key, line=None):
    with pytest.raises(DesignError) as info:
        decompose(p)
    assert isinstance(info.value, PlantError)       # exit status 2 like every plant error
    msg = str(info.value)
    line = line_of(p, key) if line is None else line
    assert msg.startswith(f"sf.yaml:{line}: {key} (line {line}): "), msg
    return msg


# -- plants that fit ----------------------------------------------------------------------------
def test_parametric_strict_feedback_decomposition():
    p = plant(f1="x2 + theta*x1**2", f2="x3 + theta*sin(x1)*x2", f3="(2 + x1**2)*u + x3 + theta")
    x1, x2, x3 = p.states
    th = p.parameter("theta").symbol
    sf = decompose(p)
    assert sf.theta == (th,)
    assert sf.g == (1, 1, 2 + x1**2)
    assert [row[0] for row in sf.phi] == [x1**2, sp.sin(x1) * x2, 1]
    assert sf.f0 == (0, 0, x3)
    for fi, phi, f0 in zip(sf.f, sf.phi, sf.f0):
        assert sp.expand(fi - (phi[0] * th + f0)) == 0


def test_backstepping_with_known_parameters():
    p = plant(f1="x2 - x1**3", f2="(1 + x1**2)*x3", f3="exp(x2)*u", method="backstepping",
              params=False)
    x1, x2, x3 = p.states
    sf = decompose(p)
    assert sf.g == (1, 1 + x1**2, sp.exp(x2)) and sf.f[0] == -x1**3 and sf.phi == ()


# -- refusals, each naming the term ----------------------------------------------------------------
def test_depends_on_a_later_state():
    msg = refusal(plant(f1="x2 + x3"), "dynamics.x1")
    assert "x1' depends on x3, so the plant is not in strict-feedback form: it allows x1, x2 here" \
        in msg


def test_later_state_in_the_middle():
    msg = refusal(plant(f2="x3 + u*0 + x1*x3 + sin(x3)**0 + x2", f1="x2 + x3**2"), "dynamics.x1")
    assert "x1' depends on x3" in msg


def test_input_outside_the_last_equation():
    msg = refusal(plant(f2="x3 + u"), "dynamics.x2")
    assert "x2' depends on the input u; strict-feedback form has u only in x3'" in msg


def test_input_gain_vanishing_at_zero():
    text = """\
name: sf
states: [x1, x2]
inputs: [u]
dynamics:
  x1: x2
  x2: x1*u
design:
  method: backstepping
"""
    p = plant_from_text(text, file="sf.yaml")
    with pytest.raises(DesignError) as info:
        decompose(p)
    msg = str(info.value)
    assert msg.startswith("sf.yaml:6: dynamics.x2 (line 6): "), msg
    assert "x2' = u*x1: the input gain of x2' (coefficient of u) = x1 vanishes at x1 = 0" in msg


@pytest.mark.parametrize("gain, fragment", [
    ("x1 - 1", "vanishes at x1 = 1"),
    ("x1 + x2 - 1", "changes sign (e.g. near x1 = "),
    ("(x1 - 1)**2", "vanishes at x1 = 1"),
    ("x1**2 + x2**2", "vanishes at x1 = 0, x2 = 0"),
    ("sin(x1) + 2*0", "vanishes at x1 = 0"),
    ("cos(x1)", "changes sign"),
    ("0", "identically zero"),
])
def test_input_gain_refusals(gain, fragment):
    f3 = "u*0 + x1" if gain == "0" else f"({gain})*u"
    msg = refusal(plant(f3=f3, method="backstepping", params=False), "dynamics.x3")
    assert fragment in msg
    assert "the input gain of x3'" in msg


@pytest.mark.parametrize("gain", ["2 + sin(x1)", "1 + x1**2", "exp(x2)", "3", "cosh(x1)"])
def test_input_gains_bounded_away_from_zero_pass(gain):
    decompose(plant(f3=f"({gain})*u", method="backstepping", params=False))


def test_virtual_gain_vanishing():
    msg = refusal(plant(f1="x1*x2", method="backstepping", params=False), "dynamics.x1")
    assert "virtual-control gain of x1' (coefficient of x2) = x1 vanishes at x1 = 0" in msg


def test_parameter_entering_nonlinearly():
    msg = refusal(plant(f1="x2 + theta**2*x1"), "dynamics.x1")
    assert "parameter theta enters x1' nonlinearly (theta**2*x1)" in msg
    msg = refusal(plant(f2="x3 + sin(theta)*x2"), "dynamics.x2")
    assert "parameter theta enters x2' nonlinearly" in msg and "sin(theta)" in msg


def test_unknown_parameter_with_backstepping():
    msg = refusal(plant(f1="x2 + theta*x1", method="backstepping"), "parameters.theta")
    assert "unknown parameter theta with method backstepping: use adaptive_backstepping or " \
           "tuning_functions" in msg


def test_adaptive_method_without_unknowns():
    p = plant(method="tuning_functions", params=False)
    with pytest.raises(DesignError, match=r"none is declared unknown; use backstepping"):
        decompose(p)


def test_not_affine_in_the_next_state():
    msg = refusal(plant(f1="x2**3", method="backstepping", params=False), "dynamics.x1")
    assert "x1' is not affine in x2 (its coefficient 3*x2**2 depends on x2)" in msg
    msg = refusal(plant(f3="sin(u)", method="backstepping", params=False), "dynamics.x3")
    assert "x3' is not affine in u" in msg


def test_unknown_parameter_in_an_input_gain():
    msg = refusal(plant(f3="theta*u + x1"), "dynamics.x3")
    assert "an unknown parameter enters the gain of u in x3' (theta)" in msg


def test_adaptive_needs_unit_virtual_gains():
    msg = refusal(plant(f1="2*x2 + theta*x1"), "dynamics.x1")
    assert "adaptive designs here need the form x1' = x2 + φᵀθ + f0 (unit gain)" in msg


def test_output_must_be_the_first_state():
    p = plant(output="output: x2\n")
    with pytest.raises(DesignError) as info:
        decompose(p)
    msg = str(info.value)
    assert msg.startswith("sf.yaml:10: output (line 10): "), msg
    assert "the output must be the first state of the chain (x1), got x2" in msg


def test_one_input_only():
    text = TEMPLATE.format(f1="x2", f2="x3", f3="u + v", method="backstepping", output="")
    text = text.replace("inputs: [u]", "inputs: [u, v]").replace("parameters:\n  theta: {unknown: "
                                                                 "true}\n", "")
    with pytest.raises(DesignError, match=r"sf.yaml:3: inputs \(line 3\): method backstepping "
                                          r"takes "
                                          r"one input, got 2"):
        decompose(plant_from_text(text, file="sf.yaml"))


def test_design_entry_point_raises_the_same_error():
    from lyapgen.design import design
    with pytest.raises(DesignError, match=r"x1' depends on x3"):
        design(plant(f1="x2 + x3"))


def test_parameter_block_refusal_points_at_the_parameter_key():
    text = """\
name: sf
states: [x1, x2]
inputs: [u]
parameters:
  theta:
    unknown: true
    nominal: 1
dynamics:
  x1: x2 + theta*x1
  x2: u
design:
  method: backstepping
"""
    with pytest.raises(DesignError) as info:
        decompose(plant_from_text(text, file="sf.yaml"))
    assert str(info.value).startswith("sf.yaml:5: parameters.theta (line 5): unknown parameter "
                                      "theta")
