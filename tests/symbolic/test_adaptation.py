"""Robust adaptation, nonlinear damping and the eq. 150–158 design: every claim proven exactly,
a sign-flipped modification fails its proof, refusals name the reason (docs/theory.md §10–12)."""
from dataclasses import replace

import pytest
import sympy as sp

from lyapgen.design import design
from lyapgen.errors import DesignError, LyapgenError
from lyapgen.plant import plant_from_text
from lyapgen.verify import randomized_identity, symbolic_identity, verify
from tests.helpers import chain_plant, install_projection_mutant

SIGMA = "  adaptation: {modification: sigma, sigma: 0.1}\n"
E1 = "  adaptation: {modification: e1, nu: 0.2}\n"
PROJ = "  adaptation: {modification: projection}\n"


def _chain(n, method, extra, bounds=False):
    if not bounds:
        return chain_plant(n, method, True, extra=extra)
    dyn = "\n".join(f"  x{i + 1}: {'x%d' % (i + 2) if i < n - 1 else 'u'} + theta*x{i + 1}**2"
                    for i in range(n))
    text = f"""name: chainb
states: [{', '.join(f'x{i + 1}' for i in range(n))}]
inputs: [u]
parameters:
  theta: {{unknown: true, nominal: 0.1, bounds: [-1, 2]}}
dynamics:
{dyn}
output: x1
design:
  method: {method}
{extra}"""
    return plant_from_text(text, "chainb.yaml")


def _proven(d):
    report = verify(d, points=2)
    assert report.ok, report.lines()
    assert symbolic_identity(d).passed
    return report


@pytest.mark.parametrize("method", ["tuning_functions", "adaptive_backstepping"])
@pytest.mark.parametrize("n", [1, 2, 3, 4])
def test_sigma_ultimate_bound_proven(method, n):
    d = design(_chain(n, method, SIGMA))
    report = _proven(d)
    assert all(c.passed for c in report.checks), report.lines()      # nothing merely assumed
    assert "c0 = Min(" in d.claim.text and d.ultimate_bound is not None
    assert d.claim.relation == "<="
    gains = [g.name for g in d.gains]
    assert "sigma" in gains


@pytest.mark.parametrize("method", ["backstepping", "tuning_functions", "adaptive_backstepping"])
@pytest.mark.parametrize("n", [1, 2, 3, 4])
def test_damping_claim_proven(method, n):
    d = design(_chain(n, method, "  damping: 0.5\n"))
    _proven(d)
    assert len(d.uncertain) == n
    assert [f"kappa{i + 1}" for i in range(n)] == [g.name for g in d.gains if g.name[0] == "k"]
    if method == "backstepping":
        assert d.ultimate_bound is not None           # V' ≤ −c0 V + Σ|δ|²/(4κ_i)


@pytest.mark.parametrize("n", [1, 2, 3, 4])
def test_sigma_with_damping_proven(n):
    d = design(_chain(n, "tuning_functions", SIGMA + "  damping: 1\n"))
    _proven(d)
    assert d.ultimate_bound.has(sp.Symbol("delta_x1", real=True))


@pytest.mark.parametrize("method", ["tuning_functions", "adaptive_backstepping"])
@pytest.mark.parametrize("n", [1, 2])
def test_e1_proven(method, n):
    d = design(_chain(n, method, E1))
    _proven(d)
    assert d.ultimate_bound is not None


@pytest.mark.parametrize("method,n", [("tuning_functions", 1), ("adaptive_backstepping", 1),
                                      ("adaptive_backstepping", 2), ("adaptive_backstepping", 3),
                                      ("adaptive_backstepping", 4)])
def test_projection_proven_given_the_bounds(method, n):
    d = design(_chain(n, method, PROJ, bounds=True))
    report = _proven(d)
    assumed = [c for c in report.checks if c.status.name == "ASSUMED"]
    assert any("theta ∈ [-1, 2]" in c.detail for c in assumed)
    slack = [c for c in report.checks if c.name.startswith("slack")]
    assert slack and not any(c.failed for c in slack)


@pytest.mark.parametrize("method", ["tuning_functions", "adaptive_backstepping"])
@pytest.mark.parametrize("n", [3, 4])
def test_smooth_e1_ultimate_bound_proven(method, n):
    """Above order 2 the e1 leakage is ν√(z1² + ε²) (C^∞): V' ≤ −c0V + d, every step proven
    (r ≥ ε and r ≤ |z1| + ε by comparing squares, one completed square), nothing assumed."""
    d = design(_chain(n, method, E1))
    report = _proven(d)
    assert all(c.passed for c in report.checks), report.lines()
    assert "c0 = Min(" in d.claim.text and "epsilon*gamma*nu" in d.claim.text
    assert d.ultimate_bound is not None and d.ultimate_bound.has(sp.Symbol("epsilon",
                                                                           positive=True))
    assert {"nu", "epsilon"} <= {g.name for g in d.gains}
    assert not any(e.has(sp.Abs) for e in d.xi_dot)


@pytest.mark.parametrize("method", ["tuning_functions", "adaptive_backstepping"])
def test_smooth_e1_by_epsilon_at_low_order(method):
    """``epsilon`` asks for the smooth leakage at any order (n = 1 with the disturbance)."""
    d = design(_chain(1, method, "  adaptation: {modification: e1, nu: 0.2, epsilon: 0.05}\n"))
    report = _proven(d)
    assert all(c.passed for c in report.checks), report.lines()
    assert [g.default for g in d.gains if g.name == "epsilon"] == [sp.Rational(1, 20)]
    assert d.ultimate_bound.has(sp.Symbol("delta_x1", real=True))
    lipschitz = design(_chain(2, method, E1))                  # n ≤ 2 without epsilon: ν|z1|
    assert "epsilon" not in {g.name for g in lipschitz.gains}


@pytest.mark.parametrize("method", ["tuning_functions", "adaptive_backstepping"])
def test_sign_flipped_smooth_e1_fails(method):
    d = design(_chain(3, method, E1))
    nu = sp.Symbol("nu", positive=True)
    bad = replace(d, xi_dot=tuple(e.xreplace({nu: -nu}) for e in d.xi_dot))
    assert not verify(bad, points=2).ok


def test_smooth_e1_wrong_square_fails():
    """r ≤ |z1| + ε/2 is false: the slack with ε halved is not proven."""
    d = design(_chain(3, "tuning_functions", E1))
    eps = sp.Symbol("epsilon", positive=True)
    slack = list(d.claim.slack)
    k = next(i for i, t in enumerate(slack) if t.term.has(sp.Abs) and t.term.has(eps))
    slack[k] = replace(slack[k], term=slack[k].term.xreplace({eps: eps / 2}))
    bad = replace(d, claim=replace(d.claim, slack=tuple(slack)))
    assert not verify(bad, points=2).ok


def test_epsilon_refused_where_e1_is_not_smoothed():
    from pathlib import Path
    text = (Path(__file__).resolve().parents[2] / "examples" / "mrac_second_order.yaml").read_text()
    text = text.replace("\ndesign:\n", "\ndesign:\n  adaptation: {modification: e1, nu: 0.2, "
                                       "epsilon: 0.1}\n", 1)
    with pytest.raises(LyapgenError, match="epsilon.*single-chain") as err:
        design(plant_from_text(text, "m.yaml"))
    assert "design.adaptation.epsilon" in str(err.value)


@pytest.mark.parametrize("n", [2, 3, 4])
def test_tuning_functions_projection_proven(n):
    """Proj(Γτ_i) in α_i and w_i∘e_i in the cross terms: V' = −Σc_iz_i² + the projection's
    slack, proven exactly (the slack assumed given θ in its bounds), θ̂'s box a proven line."""
    d = design(_chain(n, "tuning_functions", PROJ, bounds=True))
    report = _proven(d)
    assert [c.status.name for c in report.checks if c.name == "invariant set"] == ["PASSED"]
    assert {c.status.name for c in report.checks if c.name.startswith("slack")} == {"ASSUMED"}
    names = set(d.graph.symbol_table())
    assert "theta_hat_up1_" in names and "theta_hat_up12_" not in names   # the layers once
    assert ("e3_" in names) == (n >= 3)


@pytest.mark.parametrize("mutant", ["rate", "increment", "flip"])
def test_tuning_functions_projection_mutants_fail(mutant, monkeypatch):
    """Γτ_i in α_i (the unprojected tuning function), w_i without e_i, or the projection's
    ramps with their signs flipped in e_i: the exact identity fails, and so does the
    randomised one, whose points put θ̂ inside the boundary layers too."""
    import importlib
    sf = importlib.import_module("lyapgen.design.strict_feedback")
    install_projection_mutant(sf, mutant, monkeypatch)
    d = design(_chain(3, "tuning_functions", PROJ, bounds=True))
    assert not symbolic_identity(d).passed
    assert not randomized_identity(d).passed
    assert not verify(d, points=2).ok


def test_randomised_identity_evaluates_the_projection_layers():
    """Two of the four points put θ̂ inside its upper and lower boundary layers (where the
    projected branches act), and the report says so; the correct law passes there."""
    d = design(_chain(3, "tuning_functions", PROJ, bounds=True))
    r = randomized_identity(d)
    assert r.passed and "2 with every projected estimate inside a boundary layer" in r.detail


def _smooth_projection(n):
    d = design(_chain(n, "adaptive_backstepping", PROJ, bounds=True))
    G = d.graph
    ups = [v for e in d.xi_dot for v in e.free_symbols if v.name.rstrip("_").endswith("_up1")]
    return d, G, sorted(ups, key=lambda v: v.name)


@pytest.mark.parametrize("n", [3, 4])
def test_smooth_projection_is_differentiable_where_the_recursion_needs_it(n):
    """θ̂_i' is C^(n−i−1) (1-based i): H(s) = max(0, s)^(k+1) as a Piecewise, and the law and u
    hold no Max/Min/Abs/Heaviside/DiracDelta/Derivative at all."""
    d, G, ups = _smooth_projection(n)
    powers = [sp.sympify(G.definition(u)).args[1][0] for u in ups]
    assert [p.exp if p.is_Pow else 1 for p in powers] == [max(1, n - i - 1) for i in range(n)]
    for _, e in G.assignments(list(d.control) + list(d.xi_dot)):
        e = sp.sympify(e)
        assert not e.has(sp.Max, sp.Min, sp.Abs, sp.Heaviside, sp.DiracDelta, sp.Derivative)


@pytest.mark.parametrize("n", [3, 4])
def test_smooth_projection_keeps_the_box(n):
    """At θ̂_i = hi + ε the rate is ≤ 0 for every τ (and ≥ 0 at lo − ε), proven by the sign
    prover: γ(τ − g⁺(τ)) = γ(τ − √(τ² + m²))/2."""
    from lyapgen.verify.sign import prove_nonpositive
    d, G, _ = _smooth_projection(n)
    for th, rate in zip(d.controller_states, d.xi_dot):
        for end, sign in ((sp.Rational(23, 10), 1), (sp.Rational(-13, 10), -1)):
            e = G.inline([rate], keep=lambda v: v.name.rstrip("_").endswith(("_tau1", "_tn1")))[0]
            e = e.xreplace({th: end})
            assert prove_nonpositive(sign * e, G).proven, (th, end)
            assert not prove_nonpositive(-sign * e, G).proven, (th, end)


def test_sign_flipped_smooth_projection_fails():
    d, G, ups = _smooth_projection(3)
    flip = {u: -u for u in ups}
    flip.update({v: -v for e in d.xi_dot for v in e.free_symbols
                 if v.name.rstrip("_").endswith("_dn1")})
    assert not verify(replace(d, xi_dot=tuple(e.xreplace(flip) for e in d.xi_dot)), points=2).ok
    # g⁺ replaced by g⁻ in a slack term: its sign argument must fail
    slack = list(d.claim.slack)
    k = next(i for i, t in enumerate(slack) if t.term.has(ups[0]))
    tn = next(v for v in slack[k].term.free_symbols if v.name.rstrip("_").endswith("_tn1"))
    slack[k] = replace(slack[k], term=slack[k].term.xreplace({tn: -tn}))
    assert not verify(replace(d, claim=replace(d.claim, slack=tuple(slack))), points=2).ok


def test_projection_needs_bounds():
    with pytest.raises(LyapgenError, match="bounds"):
        design(chain_plant(1, "tuning_functions", True, extra=PROJ))


@pytest.mark.parametrize("n", [1, 3])
def test_sign_flipped_sigma_fails(n):
    d = design(_chain(n, "tuning_functions", SIGMA))
    sig = sp.Symbol("sigma", positive=True)
    bad = replace(d, xi_dot=tuple(e.xreplace({sig: -sig}) for e in d.xi_dot))
    assert not verify(bad, points=2).ok


def test_sign_flipped_projection_fails():
    d = design(_chain(1, "tuning_functions", PROJ, bounds=True))
    flipped = tuple(e.replace(sp.Max, lambda *a: sp.Min(*a)) for e in d.xi_dot)
    assert not verify(replace(d, xi_dot=flipped), points=2).ok


def test_sign_flipped_damping_fails():
    d = design(_chain(2, "backstepping", "  damping: 0.5\n"))
    G = d.graph
    k2 = sp.Symbol("kappa2", positive=True)
    alpha2 = d.quantities["alpha"][1]
    G.redefine(alpha2, G.definition(alpha2).xreplace({k2: -k2}))
    assert not symbolic_identity(d).passed


SURVEY = """name: survey150
states: [x1, x2]
inputs: [u]
parameters:
  theta: {{unknown: true, nominal: 0.5, sign: positive}}
dynamics:
  x1: theta*x2 - theta*x1
  x2: {x2}
design:
  method: structured_adaptive
  gains: {{c: {c}, gamma: 2}}
  weights: [{kappa}]
"""


@pytest.mark.parametrize("c,kappa", [("0.5", "2"), ("0.25", "1")])
def test_eq150_closed_form(c, kappa):
    d = design(plant_from_text(SURVEY.format(x2="-x1*u", c=c, kappa=kappa), "s.yaml"))
    _proven(d)
    G = d.graph
    (th_hat,), (x1, x2), (th,) = d.controller_states, d.states, d.parameters
    c_, k_, g_ = (g.symbol for g in d.gains)
    k = k_ + c_ - c_ ** 2
    u, law = G.inline([d.control[0], d.xi_dot[0]])
    assert sp.simplify(u - k * th_hat) == 0                               # u = (κ + c − c²)θ̂
    assert sp.simplify(law - g_ * k * (x2 - c_ * x1) * x1) == 0           # θ̂' = γ k z2 x1
    V_dot = G.inline([d.claim.V_dot])[0]
    assert sp.expand(V_dot + k_ * (1 - c_) * th * x1 ** 2 + c_ * th * (x2 - c_ * x1) ** 2) == 0
    # no division by the vanishing gain: finite at x1 = 0
    assert not any(sp.denom(sp.together(e)).has(x1) for e in (u, law))


def test_eq150_general_gain_with_drift():
    d = design(plant_from_text(SURVEY.format(x2="x1*x2 - x1*(1 + x2**2)*u", c="0.5", kappa="1"),
                               "s.yaml"))
    _proven(d)


def test_eq150_no_design_refused_naming_the_term():
    with pytest.raises(DesignError, match=r"not a multiple of the input gain -x1\*\*2"):
        design(plant_from_text(SURVEY.format(x2="-x1**2*u", c="0.5", kappa="1"), "s.yaml"))


def test_eq150_needs_positive_sign():
    text = SURVEY.format(x2="-x1*u", c="0.5", kappa="1").replace(", sign: positive", "")
    with pytest.raises(DesignError, match="sign: positive"):
        design(plant_from_text(text, "s.yaml"))


def test_eq150_gain_outside_range_refused():
    with pytest.raises(DesignError, match="0 < c < λ"):
        design(plant_from_text(SURVEY.format(x2="-x1*u", c="1.5", kappa="1"), "s.yaml"))


@pytest.mark.parametrize("n", [1, 2, 3, 4])
def test_weighted_backstepping_proven(n):
    w = ", ".join(str(k + 2) for k in range(n - 1))
    extra = f"  weights: [{w}]\n  damping: 0.5\n" if n > 1 else "  damping: 0.5\n"
    d = design(_chain(n, "backstepping", extra))
    _proven(d)
    assert [g.name for g in d.gains if g.name.startswith("weight")] == \
        [f"weight{k + 2}" for k in range(n - 1)]


def test_flipped_weight_fails():
    d = design(_chain(3, "backstepping", "  weights: [2, 3]\n"))
    G = d.graph
    w3 = next(g.symbol for g in d.gains if g.name == "weight3")
    alpha3 = d.quantities["alpha"][2]
    G.redefine(alpha3, G.definition(alpha3).xreplace({w3: 1 / w3}))
    assert not symbolic_identity(d).passed


ADAPTIVE = ["tuning_functions", "adaptive_backstepping"]


def _weights(n):
    return "  weights: [" + ", ".join(str(k + 2) for k in range(n - 1)) + "]\n"


@pytest.mark.parametrize("method", ADAPTIVE)
@pytest.mark.parametrize("n", [2, 3, 4])
@pytest.mark.parametrize("extra", ["", SIGMA, "  damping: 0.5\n"])
def test_weighted_adaptive_proven(method, n, extra):
    d = design(_chain(n, method, _weights(n) + extra))
    report = _proven(d)
    assert all(c.passed for c in report.checks), report.lines()
    rho = [sp.Mul(*[sp.Symbol(f"weight{j + 1}", positive=True) for j in range(i + 1, n)])
           for i in range(n)]
    z = d.quantities["z"]
    c = [sp.Symbol(f"c{i + 1}", positive=True) for i in range(n)]
    if not extra:        # V' = −Σ ρ_i c_i z_i² exactly, V ⊃ Σ ρ_i z_i²/2
        assert sp.expand(d.claim.V_dot + sum(r * ci * zi ** 2 for r, ci, zi in zip(rho, c, z))) \
            == 0
        assert sp.expand(d.lyapunov).coeff(z[0] ** 2) == rho[0] / 2
    if extra == SIGMA:
        assert d.ultimate_bound is not None


@pytest.mark.parametrize("method", ADAPTIVE)
def test_weighted_e1_proven(method):
    d = design(_chain(2, method, _weights(2) + E1))
    _proven(d)
    assert d.ultimate_bound.has(sp.Symbol("weight2", positive=True))     # ρ_1 = κ_2 in the level


def test_weighted_projection_proven():
    d = design(_chain(2, "adaptive_backstepping", _weights(2) + PROJ, bounds=True))
    _proven(d)
    assert d.ultimate_bound is not None


@pytest.mark.parametrize("method", ADAPTIVE)
def test_flipped_weight_in_the_cross_term_fails(method):
    d = design(_chain(3, method, _weights(3)))
    G = d.graph
    w3 = next(g.symbol for g in d.gains if g.name == "weight3")
    alpha3 = d.quantities["alpha"][2]
    G.redefine(alpha3, G.definition(alpha3).xreplace({w3: 1 / w3}))
    assert not symbolic_identity(d).passed


def test_unweighted_tuning_function_fails():
    """τ_1 = w_1z_1 instead of ρ_1w_1z_1: the θ̃ terms of V' no longer cancel."""
    d = design(_chain(3, "tuning_functions", _weights(3)))
    G = d.graph
    tau1 = d.quantities["tau"][0][0]
    w2 = next(g.symbol for g in d.gains if g.name == "weight2")
    G.redefine(tau1, G.definition(tau1).xreplace({w2: 1}))
    assert not symbolic_identity(d).passed
