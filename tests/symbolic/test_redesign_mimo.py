"""Lyapunov redesign with two inputs. Adaptive: Ω from G ω = ∂x'/∂θ, proof, mutation,
refusals. Robust (sign, saturation with a boundary layer): the exact identity, the proven
slack wᵀu_r + Δ|w| (− Δε/4) ≤ 0, the assumed slack wᵀδ − Δ|w| ≤ 0 (Cauchy–Schwarz and
|δ| ≤ Δ), mutations, the ultimate bound, refusals."""
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import sympy as sp

from lyapgen.design import design
from lyapgen.design.result import Claim, Slack
from lyapgen.errors import PlantError
from lyapgen.plant import load_plant, plant_from_text
from lyapgen.verify import ASSUMPTION, IDENTITY, SLACK, Status, slack_check, verify
from lyapgen.verify.sign import prove_nonpositive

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


ROBUST = TEXT.replace("uncertainty: adaptive", "uncertainty: {bound: 1, mode: sign}").replace(
    "  a: {unknown: true}\n", "  a: 1\n")


def test_robust_mode_with_an_unknown_parameter_is_refused():
    _refused(TEXT.replace("uncertainty: adaptive", "uncertainty: {bound: 1, mode: sign}"),
             "every parameter must be known")


def test_robust_bound_with_one_entry_per_input_is_refused():
    # Δ bounds the Euclidean norm of δ ∈ R^m: one expression, not a list
    _refused(ROBUST.replace("bound: 1", "bound: [1, 2]"), "got a list of 2")


def test_unmatched_disturbance_is_refused():
    # x1' = x2 is reached by no input: a disturbance there is not G(x)δ
    text = ROBUST + "simulation:\n  x0: [1, 0, 0]\n  t_final: 1\n  disturbance: {x1: 0.1}\n"
    _refused(text, "is not matched")


def test_disturbance_list_of_the_wrong_length_is_refused():
    text = ROBUST + "simulation:\n  x0: [1, 0, 0]\n  t_final: 1\n  disturbance: [0.1]\n"
    _refused(text, "2 expressions, got 1")


def test_disturbance_outside_the_euclidean_bound_is_refused():
    # each entry is within 1, the norm sqrt(0.8² + 0.8²) = 1.13 is not
    text = ROBUST + "simulation:\n  x0: [1, 0, 0]\n  t_final: 1\n  disturbance: [0.8, 0.8]\n"
    _refused(text, "the disturbance leaves the declared bound")
    # a single expression is the same δ on both inputs: |δ| = √2·0.75 > 1
    text = ROBUST + "simulation:\n  x0: [1, 0, 0]\n  t_final: 1\n  disturbance: 0.75\n"
    _refused(text, "the disturbance leaves the declared bound")


# -- robust redesign -----------------------------------------------------------------------
def _robust(name):
    return design(load_plant(str(ROOT / "examples" / f"{name}.yaml")))


@pytest.mark.parametrize("name", ["redesign_sign2", "redesign_saturation2"])
def test_robust_claim_is_proven_and_the_bound_is_assumed(name):
    d = _robust(name)
    rep = verify(d)
    assert rep.ok, rep.lines()
    assert all(c.passed for c in rep.checks if c.name == IDENTITY)
    slack = [c for c in rep.checks if c.name == SLACK]
    # wᵀu_r + Δ|w| (− Δε/4) ≤ 0: proven outright; wᵀδ − Δ|w| ≤ 0: given |δ| ≤ Δ
    assert [c.status for c in slack] == [Status.PASSED, Status.ASSUMED]
    assert "Cauchy–Schwarz" in slack[1].detail
    assumed = [c for c in rep.checks if c.name == ASSUMPTION]
    assert len(assumed) == 1 and "Euclidean norm" in assumed[0].detail
    assert d.claim.relation == "<="
    assert [s.name for s in d.uncertain] == ["delta_fx", "delta_fy"]
    assert d.discontinuous == (name == "redesign_sign2")


def test_the_assumed_slack_needs_the_bound():
    d = _robust("redesign_sign2")
    s = d.claim.slack[1]
    assert not prove_nonpositive(s.term, d.graph).proven
    assert prove_nonpositive(s.term, d.graph, s.given).used == s.given


@pytest.mark.parametrize("name", ["redesign_sign2", "redesign_saturation2"])
def test_a_sign_flipped_robust_term_fails(name):
    d = _robust(name)
    # flip u_r inside its definition: the identity still holds (the slack names u_r), the
    # proven slack wᵀu_r + Δ|w| ≤ 0 does not
    for r in d.quantities["u_r"]:
        d.graph.redefine(r, -d.graph.definition(r))
    rep = verify(d)
    assert all(c.passed for c in rep.checks if c.name == IDENTITY)
    assert slack_check(d, d.claim.slack[0]).status is Status.FAILED
    assert not rep.ok


@pytest.mark.parametrize("name", ["redesign_sign2", "redesign_saturation2"])
def test_a_flipped_control_breaks_the_identity(name):
    d = _robust(name)
    u0 = d.quantities["u0"]
    bad = replace(d, control=tuple(2 * a - u for a, u in zip(u0, d.control)))   # u0 − u_r
    assert not verify(bad).ok


def test_the_boundary_layer_bound_cannot_be_tightened():
    # V0' ≤ W + Δε/4 is tight (|w| = ε/2): claiming Δε/8 leaves a slack that is not ≤ 0
    d = _robust("redesign_saturation2")
    Delta, eps = sp.Rational(1, 2), sp.Rational(1, 20)
    s1, s2 = d.claim.slack
    half = Delta * eps / 8
    claim = Claim(d.claim.V_dot - half, d.claim.text, slack=(Slack(s1.term + half, s1.reason),
                                                             s2), assumptions=d.claim.assumptions)
    bad = replace(d, claim=claim)
    rep = verify(bad)
    assert all(c.passed for c in rep.checks if c.name == IDENTITY)
    assert slack_check(bad, bad.claim.slack[0]).status is Status.FAILED


def test_the_saturation_ultimate_bound():
    d = _robust("redesign_saturation2")
    x = d.states
    P = np.array(sp.hessian(d.lyapunov, x) / 2, dtype=float)
    W = d.graph.inline([d.claim.V_dot])[0] - sp.Rational(1, 2) * sp.Rational(1, 20) / 4
    M = -np.array(sp.hessian(W, x) / 2, dtype=float)
    fW = sp.lambdify(x, W, "numpy")
    pt = np.array([0.3, -0.2, 0.1, 0.4])
    assert fW(*pt) == pytest.approx(-pt @ M @ pt, rel=1e-9)     # W = −xᵀMx
    expected = max(np.linalg.eigvalsh(P)) * 0.5 * 0.05 / 4 / min(np.linalg.eigvalsh(M))
    assert float(d.ultimate_bound) >= expected
    assert float(d.ultimate_bound) == pytest.approx(expected, rel=1e-5)
    # the sign mode has no ultimate bound: V0' ≤ W
    assert _robust("redesign_sign2").ultimate_bound is None


def test_robust_slacks_hold_at_samples():
    # independent of the prover: both slacks ≤ 0 at random w and |δ| ≤ Δ, w = 0 included
    d = _robust("redesign_saturation2")
    G = d.graph
    terms = [G.inline([s.term])[0] for s in d.claim.slack]
    syms = list(d.states) + list(d.uncertain)
    fs = [sp.lambdify(syms, t, "numpy") for t in terms]
    rng = np.random.default_rng(4)
    X = rng.uniform(-0.2, 0.2, (4, 3000))
    X[:, :50] = 0.0
    ang = rng.uniform(0, 2 * np.pi, 3000)
    rad = 0.5 * np.sqrt(rng.uniform(0, 1, 3000))
    D = np.array([rad * np.cos(ang), rad * np.sin(ang)])
    for f in fs:
        assert np.all(np.asarray(f(*X, *D)) <= 1e-12)


# u0 puts (x1, x2) in x1'' = −x1 − x1' and x3 in x3' = −x3; V0 = xᵀPx with P from the
# Lyapunov equation for Q = I on the first block: W = −x1² − x2² − 2x3²
NOMINAL = ("  nominal:\n    control: [-x1 - x2 - a_nom*x1**2, -x3 - x1]\n"
           "    lyapunov: 1.5*x1**2 + x1*x2 + x2**2 + x3**2\n")


def test_nominal_from_the_file_with_two_inputs_adaptive():
    """The file's u0 (one entry per input) and V0 replace LQR's; the claim V' = W is proven,
    W is the file pair's nominal derivative, and a flipped update still fails."""
    text = TEXT.replace("  a: {unknown: true}\n", "  a: {unknown: true}\n  a_nom: 0\n")
    d = design(plant_from_text(text + NOMINAL, "r.yaml"))
    x1, x2, x3 = d.states
    u0 = [sp.expand(e) for e in d.graph.inline(list(d.quantities["u0"]))]
    assert u0 == [-x1 - x2, -x3 - x1]
    assert d.quantities["V0"][0] == sp.Rational(3, 2) * x1 ** 2 + x1 * x2 + x2 ** 2 + x3 ** 2
    assert sp.expand(d.graph.inline([d.claim.V_dot])[0]) == -x1 ** 2 - x2 ** 2 - 2 * x3 ** 2
    assert "nominal u0 and V0 from the plant file" in d.summary
    assert verify(d).passed
    assert not verify(replace(d, xi_dot=(-d.xi_dot[0],))).passed


@pytest.mark.parametrize("control, fragment", [
    ("-x1 - x2", "one u0_j(x) per input (2), got one expression"),
    ("[-x1 - x2]", "one u0_j(x) per input (2), got a list of 1"),
    ("[]", "empty list"),
    ("[-x1 - x2, x3 - x1]", "does not make V0 decrease"),
])
def test_nominal_from_the_file_with_two_inputs_bad(control, fragment):
    _refused(TEXT + NOMINAL.replace("[-x1 - x2 - a_nom*x1**2, -x3 - x1]", control), fragment)


def test_nominal_from_the_file_robust_saturation_example():
    """Example redesign_nominal2: a feedback-linearising u0 from the file; its W is quadratic,
    so the ultimate level is computed as for the LQR nominal."""
    d = design(load_plant(str(ROOT / "examples" / "redesign_nominal2.yaml")))
    report = verify(d)
    assert report.ok, report.lines()
    assert d.ultimate_bound is not None and 0 < float(d.ultimate_bound) < 0.05
    px, py, vx, vy = d.states
    W = sp.expand(d.graph.inline([d.claim.V_dot])[0]) - sp.Rational(1, 40)   # − Δε/4
    assert W == -px ** 2 - py ** 2 - vx ** 2 - vy ** 2
