"""Robots driven by motors (``actuators:``): the designs, their proofs, mutations, interface."""
import dataclasses
import importlib.util
from pathlib import Path

import numpy as np
import pytest
import sympy as sp

from lyapgen.design import design
from lyapgen.plant import load_plant
from lyapgen.plant.loader import plant_from_text
from lyapgen.verify import randomized_identity, symbolic_identity, verify
from tests.helpers import example_design

ROOT = Path(__file__).resolve().parents[2]

PD_MOTORS = """name: pd_motors
coordinates: [q1, q2]
inputs: [v1, v2]
parameters: {a: 2.6, b: 0.8, c: 0.64, g1: 21.6, g2: 7.85}
inertia_matrix:
  - [a + 2*b*cos(q2), c + b*cos(q2)]
  - [c + b*cos(q2), c]
potential_energy: g1*sin(q1) + g2*sin(q1 + q2)
actuators:
  q1: {inductance: 0.05, resistance: 1.2, torque_constant: 8}
  q2: {inductance: 0.05, resistance: 1.5, torque_constant: -5}
design:
  method: robot_pd
  gains: {Kp: [60, 40], Kd: [15, 10], Kz: [[4, 1], [1, 3]]}
simulation:
  x0: [0, 0, 0, 0, 0, 0]
  t_final: 10
  reference: {q1: 1.0, q2: -0.5}
"""

PENDULUM = """name: pendulum_motor
coordinates: [th]
inputs: [v]
parameters: {m: 2, l: 0.5, g: 9.81}
kinetic_energy: m*l**2/2*th_dot**2
potential_energy: -m*g*l*cos(th)
actuators:
  th: {current: ia, inductance: 0.1, resistance: 0, torque_constant: 3}
design:
  method: robot_tracking
simulation:
  x0: [0, 0, 0]
  t_final: 5
  reference: {th: sin(t)}
"""


@pytest.fixture(scope="module")
def arm():
    return example_design("arm2_motors")


@pytest.fixture(scope="module")
def pd():
    return design(plant_from_text(PD_MOTORS))


@pytest.mark.parametrize("which", ["arm", "pd", "pendulum"])
def test_claim_proven_exactly_and_randomised(arm, pd, which):
    d = {"arm": arm, "pd": pd}.get(which) or design(plant_from_text(PENDULUM))
    report = verify(d)
    assert report.passed, report.lines()
    ids = report.identity_checks()
    assert {c.kind for c in ids} >= {"exact symbolic"} and all(c.passed for c in ids)
    assert len(ids) == 2


def test_state_input_and_reference_names(arm):
    assert [s.name for s in arm.states] == ["q1", "q2", "q1_dot", "q2_dot", "i1", "i2"]
    assert [u.name for u in arm.inputs] == ["v1", "v2"]
    assert [r.name for r in arm.reference][-2:] == ["q1_d_d3", "q2_d_d3"]
    assert [r.name for r in arm.reference_rates][-2:] == ["q1_d_d4", "q2_d_d4"]
    assert [g.name for g in arm.gains] == ["Lambda1", "Lambda2", "K1", "K2", "Kz1", "Kz2"]
    assert arm.controller_states == () and arm.parameters == ()


def test_claims_and_lyapunov_are_the_textbook_ones(arm, pd):
    G = arm.graph
    s, z = arm.quantities["s"], arm.quantities["z_motor"]
    gain = {g.name: g.symbol for g in arm.gains}
    assert sp.expand(arm.claim.V_dot + gain["K1"] * s[0] ** 2 + gain["K2"] * s[1] ** 2
                     + gain["Kz1"] * z[0] ** 2 + gain["Kz2"] * z[1] ** 2) == 0
    # V = ½ sᵀ D s + ½ Σ L_k z_k², z = i − τ_d / K_t with τ_d = D q_r'' + C q_r' + G − K s
    from lyapgen.design.mechanics import mechanics
    mech = mechanics(arm.plant)
    S = sp.Matrix(G.inline(list(s)))
    qr1 = sp.Matrix(G.inline(list(arm.quantities["qr_d1"])))
    qr2 = sp.Matrix(G.inline(list(arm.quantities["qr_d2"])))
    K = sp.diag(gain["K1"], gain["K2"])
    tau = mech.D * qr2 + mech.C * qr1 + mech.G - K * S
    i1, i2 = arm.states[4:]
    Z = [i1 - tau[0] / 8, i2 - tau[1] / 5]
    V = G.inline([arm.lyapunov])[0]
    expect = (S.T * mech.D * S)[0] / 2 + sp.Rational(1, 40) * (Z[0] ** 2 + Z[1] ** 2)
    assert sp.expand(V - expect) == 0
    # PD: V' = −q'ᵀK_Dq' − zᵀK_z z with a full symmetric K_z
    kd = {g.name: g.symbol for g in pd.gains}
    qd = pd.plant.velocities
    zp = pd.quantities["z_motor"]
    kz = sp.Matrix([[kd["Kz_1_1"], kd["Kz_1_2"]], [kd["Kz_2_1"], kd["Kz_2_2"]]])
    zz = sp.Matrix(zp)
    assert sp.expand(pd.claim.V_dot + kd["Kd1"] * qd[0] ** 2 + kd["Kd2"] * qd[1] ** 2
                     + (zz.T * kz * zz)[0]) == 0


def test_plant_is_the_motor_driven_arm(arm):
    """plant_rhs: D q'' + C q' + G = K_t i and L i' = −R i + v, checked at a point."""
    from lyapgen.design.mechanics import mechanics
    mech = mechanics(arm.plant)
    x = dict(zip(arm.states, [sp.Rational(3, 10), sp.Rational(-1, 5), sp.Rational(1, 2),
                              sp.Rational(-2, 3), sp.Rational(7, 5), sp.Rational(-1, 4)]))
    v = dict(zip(arm.inputs, [sp.Integer(3), sp.Integer(-2)]))
    f = [e.xreplace(x).xreplace(v) for e in arm.plant_rhs]
    qdd = sp.Matrix(f[2:4])
    lhs = (mech.D * qdd + mech.C * sp.Matrix(arm.plant.velocities) + mech.G).xreplace(x)
    torque = sp.Matrix([8 * x[arm.states[4]], 5 * x[arm.states[5]]])
    assert all(abs(float(e)) < 1e-12 for e in (lhs - torque))
    assert sp.nsimplify(f[4]) == (-sp.Rational(6, 5) * sp.Rational(7, 5) + 3) * 20
    assert sp.nsimplify(f[5]) == (sp.Rational(3, 2) * sp.Rational(1, 4) - 2) * 20


@pytest.mark.parametrize("mutation", ["cross_term", "current_gain", "acceleration"])
def test_mutated_law_fails_both_checks(mutation):
    d = design(load_plant(ROOT / "examples" / "arm2_motors.yaml"))   # own copy: mutated
    G = d.graph
    if mutation == "cross_term":            # without −K_tᵀ s in v1
        bad = dataclasses.replace(d, control=(d.control[0] + 8 * d.quantities["s"][0],
                                              d.control[1]))
    elif mutation == "current_gain":         # −K_z z with the wrong sign in v2
        z2 = d.quantities["z_motor"][1]
        bad = dataclasses.replace(d, control=(d.control[0], d.control[1] + 10 * z2))
    else:                                    # i_d' along a model without C q'
        b1 = next(s for s, _ in G.assignments(list(d.quantities["q_ddot"])) if s.name == "b1_")
        body = G.definition(b1)
        G.redefine(b1, body.xreplace({s: 0 for s in body.free_symbols if s.name == "Cqd1_"}))
        assert G.definition(b1) != body
        bad = d
    assert not symbolic_identity(bad).passed
    assert not randomized_identity(bad).passed


def test_wrong_claim_fails(pd):
    bad = dataclasses.replace(pd, claim=dataclasses.replace(
        pd.claim, V_dot=pd.claim.V_dot + pd.quantities["z_motor"][0] ** 2))
    assert not symbolic_identity(bad).passed
    assert not randomized_identity(bad).passed


def test_generated_module_interface(arm, tmp_path):
    spec = importlib.util.spec_from_file_location("arm2_motors_gen",
                                                  ROOT / "generated" / "arm2_motors.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    assert mod.STATES == ("q1", "q2", "q1_dot", "q2_dot", "i1", "i2")
    assert mod.INPUTS == ("v1", "v2")
    rng = np.random.default_rng(0)
    x = rng.uniform(-1, 1, (5, 3, 6))
    r = rng.uniform(-1, 1, (5, 3, len(mod.REFERENCE)))
    u = mod.control(x, np.zeros((5, 3, 0)), r)
    assert u.shape == (5, 3, 2)
    # one member equals the symbolic law
    G = arm.graph
    vals = dict(zip(arm.states, x[0, 0]))
    vals.update(zip(arm.reference, r[0, 0]))
    vals.update(arm.gain_defaults)
    law = [float(e.xreplace(vals)) for e in G.inline(list(arm.control))]
    assert np.allclose(u[0, 0], law, rtol=1e-10, atol=1e-10)


def test_robot_tracking_without_motors_is_slotine_li_with_the_known_model():
    text = (ROOT / "examples" / "arm2_motors.yaml").read_text()
    head, rest = text.split("actuators:")
    text = head.replace("inputs: [v1, v2]", "inputs: [tau1, tau2]") + "design:" + \
        rest.split("design:")[1].replace("    Kz: [5, 5]\n", "").replace(
            "x0: [0.3, -0.2, 0, 0, 0, 0]", "x0: [0.3, -0.2, 0, 0]")
    d = design(plant_from_text(text))
    assert [s.name for s in d.states] == ["q1", "q2", "q1_dot", "q2_dot"]
    assert [r.name for r in d.reference][-2:] == ["q1_d_d2", "q2_d_d2"]   # no q_d''' needed
    assert verify(d).passed
    gain = {g.name: g.symbol for g in d.gains}
    s = d.quantities["s"]
    assert sp.expand(d.claim.V_dot + gain["K1"] * s[0] ** 2 + gain["K2"] * s[1] ** 2) == 0
    bad = dataclasses.replace(d, control=(d.control[0] + s[1], d.control[1]))
    assert not symbolic_identity(bad).passed and not randomized_identity(bad).passed
