"""Backstepping, adaptive backstepping and tuning functions: V' claims and closed forms."""
import pytest
import sympy as sp

from lyapgen.design import design
from lyapgen.plant import plant_from_text
from lyapgen.verify import randomized_identity, symbolic_identity, verify
from tests.helpers import chain_plant, expanded_residual

METHODS = ("backstepping", "adaptive_backstepping", "tuning_functions")


@pytest.mark.parametrize("method", METHODS)
@pytest.mark.parametrize("n", [1, 2, 3, 4])
@pytest.mark.parametrize("tracking", [False, True], ids=["regulation", "tracking"])
def test_claim_is_an_identity(method, n, tracking):
    d = design(chain_plant(n, method, tracking))
    exact = symbolic_identity(d)
    assert exact.passed, exact.detail
    assert "z-coordinates" in exact.detail
    rnd = randomized_identity(d, points=3, seed=n)
    assert rnd.passed, rnd.detail
    assert rnd.kind == "randomised exact identity test"


@pytest.mark.parametrize("method", METHODS)
@pytest.mark.parametrize("n", [1, 2, 3])
@pytest.mark.parametrize("tracking", [False, True], ids=["regulation", "tracking"])
def test_independent_full_expansion(method, n, tracking):
    """Inline everything and let SymEngine differentiate: an independent check of the chain rule."""
    if method == "tuning_functions" and n == 3 and tracking:
        pytest.skip("covered by the regulation case; full expansion takes ~1.5 s here")
    d = design(chain_plant(n, method, tracking))
    assert expanded_residual(d) == 0


def test_matrix_gamma_two_parameters():
    text = """name: two
states: [x1, x2]
inputs: [u]
parameters:
  a: {unknown: true, nominal: 0.5}
  b: {unknown: true}
dynamics:
  x1: x2 + a*x1**2 + b*sin(x1)
  x2: (2 + cos(x1))*u + b*x1*x2 + x1
output: x1
design:
  method: tuning_functions
  gains:
    c: 1.5
    gamma: [[2, 0.5], [0.5, 1]]
"""
    d = design(plant_from_text(text))
    assert [g.name for g in d.gains] == ["c1", "c2", "gamma_1_1", "gamma_1_2", "gamma_2_1",
                                         "gamma_2_2"]
    report = verify(d)
    assert report.passed, report.lines()
    assert report.checks[1].kind == "randomised high-precision identity test"
    assert expanded_residual(d) == 0


def test_state_dependent_gains_backstepping():
    text = """name: g
states: [x1, x2, x3]
inputs: [u]
dynamics:
  x1: x1**2 + (1 + x1**2)*x2
  x2: x1*x2 + exp(x1)*x3
  x3: x3*x1 + (2 + x2**2)*u
output: x1
design:
  method: backstepping
"""
    d = design(plant_from_text(text))
    report = verify(d)
    assert report.passed, report.lines()


# -- the survey's closed forms --------------------------------------------------

def _law(d):
    return sp.simplify(d.graph.inline([d.control[0]])[0])


def test_eq_64_70_known_theta_corrected():
    """n = 2, g = 1, x1' = x2 + θω(x1): u = −c2 z2 − z1 + ∂α1/∂x1 (x2 + θω)."""
    text = """name: s
states: [x1, x2]
inputs: [u]
parameters: {theta: 3}
dynamics:
  x1: x2 + theta*x1**2
  x2: u
design:
  method: backstepping
"""
    d = design(plant_from_text(text))
    x1, x2 = d.states
    c1, c2 = (g.symbol for g in d.gains)
    theta, omega = 3, x1 ** 2
    alpha1 = -c1 * x1 - theta * omega                     # eq. 64
    z1, z2 = x1, x2 - alpha1
    u = -c2 * z2 - z1 + sp.diff(alpha1, x1) * (x2 + theta * omega)   # eq. 70 corrected
    assert sp.expand(_law(d) - u) == 0


def test_eq_72_76_79_83_overparameterised():
    text = """name: s
states: [x1, x2]
inputs: [u]
parameters: {theta: {unknown: true}}
dynamics:
  x1: x2 + theta*x1**2
  x2: u
design:
  method: adaptive_backstepping
"""
    d = design(plant_from_text(text))
    x1, x2 = d.states
    th1, th2 = d.controller_states
    c1, c2, gamma = (g.symbol for g in d.gains)
    omega = x1 ** 2
    alpha1 = -c1 * x1 - th1 * omega                       # eq. 72
    th1_dot = gamma * omega * x1                          # eq. 76 (z1 = x1)
    z2 = x2 - alpha1
    w2 = -sp.diff(alpha1, x1) * omega
    u = (-c2 * z2 - x1 + sp.diff(alpha1, x1) * x2 - w2 * th2
         + sp.diff(alpha1, th1) * th1_dot)                # eq. 79
    th2_dot = gamma * w2 * z2                              # eq. 83
    assert sp.expand(_law(d) - u) == 0
    xi = d.graph.inline(list(d.xi_dot))
    assert sp.expand(xi[0] - th1_dot) == 0
    assert sp.expand(xi[1] - th2_dot) == 0


def test_eq_85_92_93_tuning_functions():
    text = """name: s
states: [x1, x2]
inputs: [u]
parameters: {theta: {unknown: true}}
dynamics:
  x1: x2 + theta*x1**2
  x2: u
design:
  method: tuning_functions
"""
    d = design(plant_from_text(text))
    x1, x2 = d.states
    (th,) = d.controller_states
    c1, c2, gamma = (g.symbol for g in d.gains)
    omega = x1 ** 2
    alpha1 = -c1 * x1 - th * omega                        # eq. 85
    z2 = x2 - alpha1
    tau2 = omega * x1 - sp.diff(alpha1, x1) * omega * z2
    th_dot = gamma * tau2                                 # eq. 93
    u = (-x1 - c2 * z2 + sp.diff(alpha1, x1) * (x2 + omega * th)
         + sp.diff(alpha1, th) * th_dot)                  # eq. 92
    assert sp.expand(_law(d) - u) == 0
    assert sp.expand(d.graph.inline([d.xi_dot[0]])[0] - th_dot) == 0


def test_eq_144_146_selective_cancellation():
    text = """name: sel
states: [x]
inputs: [u]
dynamics:
  x: 2*cos(x) - x**3 + u
design:
  method: backstepping
  cancellation: {mode}
  gains: {{c: 1}}
"""
    full = design(plant_from_text(text.format(mode="full")))
    sel = design(plant_from_text(text.format(mode="selective")))
    (x,) = sel.states
    c = sel.gains[0].symbol
    assert sp.expand(_law(full).subs(c, 1) - (-2 * sp.cos(x) + x ** 3 - x)) == 0
    assert sp.expand(_law(sel).subs(c, 1) - (-2 * sp.cos(x) - x)) == 0
    report = verify(sel)
    assert report.passed, report.lines()
    assert sel.claim.relation == "<="
    # V' = −x² − x⁴ for c = 1 (eq. 146)
    vdot = (sel.claim.V_dot + sum(s for s, _ in sel.claim.slack)).subs(c, 1)
    assert sp.expand(sel.graph.inline([vdot])[0] - (-x ** 2 - x ** 4)) == 0


# -- a wrong law is caught --------------------------------------------------------

@pytest.mark.parametrize("method", METHODS)
def test_flipped_sign_in_alpha_is_caught(method):
    d = design(chain_plant(3, method, True))
    G = d.graph
    alpha2 = d.quantities["alpha"][1]
    # flip the sign of one term of α2's definition
    terms = sp.Add.make_args(G.definition(alpha2))
    G.redefine(alpha2, sp.Add(*terms[1:]) - terms[0])
    report = verify(d)
    assert not report.passed
    assert all(not c.passed for c in report.checks[:2])
