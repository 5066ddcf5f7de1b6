"""robot_pd and robot_adaptive: the designs, their interface and their proven V' claims."""
import dataclasses
from pathlib import Path

import pytest
import sympy as sp

from lyapgen.design import design
from lyapgen.errors import DesignError
from lyapgen.plant.loader import plant_from_text
from lyapgen.verify import randomized_identity, symbolic_identity, verify

EX = Path(__file__).resolve().parents[2] / "examples"


@pytest.fixture(scope="module")
def designs(example_design):
    return {n: example_design(n)
            for n in ("arm2", "arm3", "arm1_payload", "arm2_pd")}


@pytest.mark.parametrize("name", ["arm2", "arm3", "arm1_payload", "arm2_pd"])
def test_claim_proven(designs, name):
    report = verify(designs[name])
    assert report.passed, report.lines()
    kinds = {c.kind for c in report.checks}
    assert "exact symbolic" in kinds and any(k.startswith("randomised") for k in kinds)
    assert all("skipped" not in c.detail for c in report.checks)


def test_claims_are_the_textbook_ones(designs):
    d = designs["arm2"]
    s = d.quantities["s"]
    K = [g for g in d.gains if g.name.startswith("K")]
    assert sp.expand(d.claim.V_dot + sum(g.symbol * si**2 for g, si in zip(K, s))) == 0
    pd = designs["arm2_pd"]
    kd = [g.symbol for g in pd.gains if g.name.startswith("Kd")]
    qd = pd.plant.velocities
    assert sp.expand(pd.claim.V_dot + kd[0] * qd[0]**2 + kd[1] * qd[1]**2) == 0
    assert any("LaSalle" in line for line in pd.summary)


@pytest.mark.parametrize("field,change", [
    ("xi_dot", lambda d: tuple(-e for e in d.xi_dot)),                 # the uncorrected sign
    ("control", lambda d: tuple(u + d.quantities["s"][0] for u in d.control)),
])
def test_wrong_law_fails_both_checks(designs, field, change):
    d = designs["arm2"]
    bad = dataclasses.replace(d, **{field: change(d)})
    assert not symbolic_identity(bad).passed
    assert not randomized_identity(bad).passed


def test_wrong_claim_fails(designs):
    d = designs["arm2_pd"]
    bad = dataclasses.replace(d, claim=dataclasses.replace(d.claim, V_dot=2 * d.claim.V_dot))
    assert not symbolic_identity(bad).passed
    assert not randomized_identity(bad).passed


def test_interface(designs):
    d = designs["arm2"]
    assert [r.name for r in d.reference] == ["q1_d", "q2_d", "q1_d_d1", "q2_d_d1",
                                             "q1_d_d2", "q2_d_d2"]
    assert d.reference_map == ((0, 0), (1, 0), (0, 1), (1, 1), (0, 2), (1, 2))
    assert [r.name for r in d.reference_rates] == ["q1_d_d1", "q2_d_d1", "q1_d_d2", "q2_d_d2",
                                                   "q1_d_d3", "q2_d_d3"]
    assert [p.name for p in d.parameters] == ["m1", "m2"]          # physical, not lumped
    assert [g.name for g in d.gains] == ["Lambda1", "Lambda2", "K1", "K2", "gamma"]
    assert d.xi0 == (sp.Rational(1, 2), 2)                          # the nominal values
    pd = designs["arm2_pd"]
    assert [r.name for r in pd.reference] == ["q1_d", "q2_d"] and pd.reference_rates == (0, 0)
    assert pd.controller_states == () and pd.parameters == ()


def test_lumped_estimates_and_physical_lyapunov(designs):
    """V uses θ̃ = θ_lumped(physical) − θ̂: V at θ̂ = θ_lumped(true) is ½ sᵀDs."""
    d = designs["arm3"]
    G = d.graph
    true = d.plant.simulation.parameters
    lumped = [sp.sympify(t).xreplace(true) for t in d.quantities["lumped"]]
    V = G.inline([d.lyapunov])[0].xreplace(dict(zip(d.controller_states, lumped))).xreplace(true)
    from lyapgen.design.mechanics import mechanics
    D = mechanics(d.plant).D.xreplace(true)
    s = sp.Matrix(G.inline(list(d.quantities["s"])))
    assert sp.expand(V - (s.T * D * s)[0] / 2) == 0
    # nominal lumped estimate of I1 + m1/4 is 0.05 + 1/4
    assert d.xi0[0] == sp.Rational(3, 10)


def test_full_matrix_gain_and_unknown_lengths():
    text = (Path(__file__).with_name("test_mechanics.py").read_text()
            .split('UNKNOWN_LENGTH = """')[1].split('"""')[0])
    text = text.replace("design: {method: robot_adaptive}",
                        "design:\n  method: robot_adaptive\n  gains:\n    K: [[5, 1], [1, 4]]\n")
    d = design(plant_from_text(text))
    K = [g.name for g in d.gains if g.name.startswith("K")]
    assert K == ["K_1_1", "K_1_2", "K_2_1", "K_2_2"]
    assert len(d.controller_states) == 3
    assert verify(d).passed


SETPOINT = """
name: pd_setpoint
coordinates: [q1]
inputs: [tau]
parameters: {m: 2, l: 0.5, g: 9.81}
kinetic_energy: m*l**2/2*q1_dot**2
potential_energy: -m*g*l*cos(q1)
design:
  method: robot_pd
  setpoint: [0.7]
  gains: {Kp: 9, Kd: 3}
"""


def test_pd_design_setpoint():
    d = design(plant_from_text(SETPOINT))
    assert d.reference == ()
    assert verify(d).passed
    G = d.graph
    u = G.inline(list(d.control))[0]
    q, qd = d.states
    # at rest at the set point the law only holds the gravity load
    hold = u.xreplace({q: sp.Rational(7, 10), qd: 0}).xreplace(d.gain_defaults)
    weight = 2 * sp.Rational(981, 100) * sp.Rational(1, 2) * sp.sin(sp.Rational(7, 10))
    assert sp.simplify(hold - weight) == 0


def test_pd_refuses_time_varying_reference():
    text = SETPOINT.replace("  setpoint: [0.7]\n", "") + \
        "simulation:\n  x0: [0, 0]\n  t_final: 5\n  reference: {q1: sin(t)}\n"
    with pytest.raises(DesignError, match="depends on t"):
        design(plant_from_text(text))
