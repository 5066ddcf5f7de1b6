"""robot_adaptive through the motors (``actuators:``) with the unknowns outside D: one
estimate, the tuning function τ = −Yᵀs + wᵀMᵀLz, and the exact proof of
V' = −sᵀKs − zᵀK_z z; broken variants (no θ̂' in the voltage law, τ without its current
part) fail both proofs."""
import dataclasses
from pathlib import Path

import pytest
import sympy as sp

from lyapgen.design import design
from lyapgen.design.mechanics import mechanics
from lyapgen.plant import load_plant
from lyapgen.plant.loader import plant_from_text
from lyapgen.verify import randomized_identity, symbolic_identity, verify
from tests.helpers import example_design

ROOT = Path(__file__).resolve().parents[2]

# a motor-driven pendulum with an unknown gravity torque mgl and an unknown constant load tl
PENDULUM = """name: pendulum_adaptive_motor
coordinates: [th]
inputs: [v]
parameters:
  J: 0.5
  mgl: {unknown: true, nominal: 2}
  tl: {unknown: true, nominal: 0}
kinetic_energy: J/2*th_dot**2
potential_energy: -mgl*cos(th) - tl*th
actuators:
  th: {current: ia, inductance: 0.1, resistance: 0.5, torque_constant: 3}
design:
  method: robot_adaptive
  gains: {Lambda: 4, K: 5, Kz: 8, gamma: [10, 10]}
simulation:
  parameters: {mgl: 4.9, tl: 0.3}
  x0: [0, 0, 0]
  t_final: 15
  reference: {th: sin(t)}
"""


def _pendulum(extra=""):
    text = PENDULUM if not extra else PENDULUM.replace("  gains:", f"  {extra}\n  gains:")
    return design(plant_from_text(text))


@pytest.fixture(scope="module")
def pend():
    return _pendulum()


@pytest.fixture(scope="module")
def arm():
    return example_design("arm2_adaptive_motors")


def _proven_twice(d):
    report = verify(d)
    assert report.passed, report.lines()
    ids = report.identity_checks()
    assert len(ids) == 2 and all(c.passed for c in ids), report.lines()
    assert {c.kind for c in ids} >= {"exact symbolic"}


def test_one_link_is_proven(pend):
    _proven_twice(pend)
    assert [s.name for s in pend.states] == ["th", "th_dot", "ia"]
    assert [x.name for x in pend.controller_states] == ["mgl_hat", "tl_hat"]
    assert [r.name for r in pend.reference][-1] == "th_d_d3"


def test_two_link_is_proven(arm):
    _proven_twice(arm)
    assert [x.name for x in arm.controller_states] == ["g1_hat", "g2_hat"]
    assert [g.name for g in arm.gains] == ["Lambda1", "Lambda2", "K1", "K2", "gamma1", "gamma2",
                                           "Kz1", "Kz2"]


def test_one_link_fully_expanded_without_the_plan(pend):
    """SymPy differentiates V along the plant itself (no proof plan, nothing kept)."""
    check = symbolic_identity(dataclasses.replace(pend, proof_plan=None))
    assert check.passed and "fully expanded" in check.detail, check.detail


def test_claim_lyapunov_and_tuning_function_are_the_derived_ones(pend):
    G = pend.graph
    gain = {g.name: g.symbol for g in pend.gains}
    th, thd, ia = pend.states
    mgl, tl = pend.parameters
    mh, th_hat = pend.controller_states
    s, z = pend.quantities["s"][0], pend.quantities["z_motor"][0]
    assert sp.expand(pend.claim.V_dot + gain["K"] * s ** 2 + gain["Kz"] * z ** 2) == 0
    Vx = sp.Rational(1, 4) * s ** 2 + sp.Rational(1, 20) * z ** 2 \
        + (mgl - mh) ** 2 / (2 * gain["gamma1"]) + (tl - th_hat) ** 2 / (2 * gain["gamma2"])
    assert sp.expand(G.inline([pend.lyapunov - Vx])[0]) == 0
    # the current part of τ: wᵀ M L z with w = D⁻¹ ∂G/∂θ = (sin th, −1)/J, M = ∂i_d/∂q'
    i_d = G.inline([pend.quantities["i_des"][0]])[0]
    M = sp.diff(i_d, thd)
    L = sp.Rational(1, 10)
    zz = G.inline([z])[0]
    w = [sp.sin(th) * 2, -sp.Integer(2)]
    for j, tz in enumerate(pend.quantities["tau_z"]):
        assert sp.expand(G.inline([tz])[0] - w[j] * M * L * zz) == 0
    # θ̂' = Γ(−Yᵀs + τ_z), Y = (sin th, −1)
    Y = [sp.sin(th), -sp.Integer(1)]
    S = G.inline([s])[0]
    for j, (rate, g) in enumerate(zip(pend.xi_dot, ("gamma1", "gamma2"))):
        tz = G.inline([pend.quantities["tau_z"][j]])[0]
        assert sp.expand(G.inline([rate])[0] - gain[g] * (-Y[j] * S + tz)) == 0


def test_plant_is_the_true_motor_driven_pendulum(pend):
    th, thd, ia = pend.states
    mgl, tl = pend.parameters
    v = pend.inputs[0]
    assert sp.simplify(pend.plant_rhs[1] - (3 * ia - mgl * sp.sin(th) + tl) * 2) == 0
    assert sp.simplify(pend.plant_rhs[2] - (-sp.Rational(1, 2) * ia + v) * 10) == 0


def _without_theta_hat_rate(d):
    """i_d' without ∂i_d/∂θ̂ · θ̂' (the voltage law no longer cancels the estimate's motion)."""
    G = d.graph
    for k, idd in enumerate(d.quantities["i_des_dot"]):
        i_d = d.quantities["i_des"][k]
        drop = sp.Add(*[G.diff(i_d, h) * r for h, r in zip(d.controller_states, d.xi_dot)])
        assert drop != 0
        G.redefine(idd, G.definition(idd) - drop)


def _without_current_tuning(d):
    """τ = −Yᵀs only: the current step's wᵀMᵀLz left out of the update law."""
    G = d.graph
    for tz in d.quantities["tau_z"]:
        G.redefine(tz, sp.Integer(0))


@pytest.mark.parametrize("mutation", [_without_theta_hat_rate, _without_current_tuning])
def test_broken_one_link_fails_both_checks(mutation):
    d = _pendulum()                       # own copy: its graph is mutated
    mutation(d)
    assert not symbolic_identity(d).passed
    assert not randomized_identity(d).passed


@pytest.mark.parametrize("mutation", [_without_theta_hat_rate, _without_current_tuning])
def test_broken_two_link_fails_the_randomised_check(mutation):
    """(The exact check of a wrong two-link law falls back to SymPy and takes tens of
    seconds; the one-link tests above run it.)"""
    d = design(load_plant(ROOT / "examples" / "arm2_adaptive_motors.yaml"))   # own copy
    mutation(d)
    assert not randomized_identity(d).passed


def test_wrong_claim_fails(pend):
    bad = dataclasses.replace(pend, claim=dataclasses.replace(
        pend.claim, V_dot=pend.claim.V_dot + pend.quantities["z_motor"][0] ** 2 / 2))
    assert not symbolic_identity(bad).passed
    assert not randomized_identity(bad).passed


@pytest.mark.parametrize("mod", ["{modification: sigma, sigma: 0.1}",
                                 "{modification: e1, nu: 0.1}"])
def test_leakage_modifications_are_proven(mod):
    d = _pendulum(f"adaptation: {mod}")
    report = verify(d)
    assert report.passed, report.lines()
    assert "(unmodified: V' = -sᵀ K s - zᵀ K_z z ≤ 0)" in d.claim.text


def test_inertia_is_known_in_the_example(arm):
    D = mechanics(arm.plant).D
    assert not D.has(*arm.parameters)
