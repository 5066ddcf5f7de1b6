"""Robust adaptation for triangular chains (docs/theory.md §10, §13).

σ: θ̂' = Γ(τ − σ(θ̂ − θ0)) for the shared tuning-function estimate and for every step's estimate
of adaptive backstepping; e1: the smooth leakage ν√(z² + ε²), z the first chain's first error
(tuning functions) or each chain's own first error (adaptive backstepping); projection for
adaptive backstepping (each law C^k where the recursion differentiates it k times) and for
tuning functions (chains of length 1 here; longer chains in test_triangular_tf_projection.py).
Every claim is
proven exactly, a sign-flipped modification fails, and the loop stays inside the proven
bound."""
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import sympy as sp

import lyapgen
from lyapgen.design import design
from lyapgen.plant import plant_from_text
from lyapgen.sim.core import ultimate_bound_value
from lyapgen.verify import symbolic_identity, verify
from tests.symbolic.test_triangular import chains_plant, chains_text

SIGMA = "  adaptation: {modification: sigma, sigma: 0.1}\n"
EXAMPLES = Path(__file__).resolve().parents[2] / "examples"


@pytest.mark.parametrize("method", ["tuning_functions", "adaptive_backstepping"])
@pytest.mark.parametrize("lengths,shared", [((1, 1), True), ((2, 2), True), ((2, 1), False),
                                            ((1, 2, 2), True), ((3, 1), False)], ids=str)
def test_sigma_ultimate_bound_proven(method, lengths, shared):
    d = design(chains_plant(lengths, method, True, shared, extra=SIGMA))
    report = verify(d, points=2)
    assert report.ok, report.lines()
    assert all(c.passed for c in report.checks), report.lines()     # nothing merely assumed
    assert symbolic_identity(d).passed
    assert d.claim.relation == "<=" and "c0 = Min(" in d.claim.text
    assert d.ultimate_bound is not None and not d.rate_check
    assert "sigma" in [g.name for g in d.gains]




E1 = "  adaptation: {modification: e1, nu: 0.2}\n"
PROJ = "  adaptation: {modification: projection}\n"
LENGTHS = [((1, 1), True), ((2, 2), True), ((2, 1), False), ((1, 2, 2), True), ((3, 1), False)]


def bounded_plant(lengths, method, shared=True, extra=PROJ, bounds="[-1, 2]"):
    """chains_plant with bounds on every unknown."""
    text = chains_text(lengths, method, True, shared, extra=extra)
    return plant_from_text(text.replace("nominal: 0.1}", f"nominal: 0.1, bounds: {bounds}}}"),
                           "tri.yaml")


@pytest.mark.parametrize("method", ["tuning_functions", "adaptive_backstepping"])
@pytest.mark.parametrize("lengths,shared", LENGTHS, ids=str)
def test_smooth_e1_ultimate_bound_proven(method, lengths, shared):
    """V' ≤ −c0V + d with the leakage ν√(z² + ε²): every slack term proven, nothing assumed;
    adaptive backstepping spends half of each chain's first gain c, tuning functions the
    first chain's only."""
    d = design(chains_plant(lengths, method, True, shared, extra=E1))
    report = verify(d, points=2)
    assert report.ok, report.lines()
    assert all(c.passed for c in report.checks), report.lines()
    assert d.claim.relation == "<=" and "c0 = Min(" in d.claim.text
    assert d.ultimate_bound is not None and not d.rate_check
    assert {"nu", "epsilon"} <= {g.name for g in d.gains}
    assert not any(sp.sympify(e).has(sp.Abs) for e in d.xi_dot)
    firsts = [sum(lengths[:j]) + 1 for j in range(len(lengths))]
    (c0,) = d.ultimate_bound.atoms(sp.Min)
    halved = firsts if method == "adaptive_backstepping" else firsts[:1]
    names = {str(a) for a in c0.args}
    for k in range(1, sum(lengths) + 1):
        assert (f"c{k}" in names) == (k in halved), (k, c0)
    norms = [v for v in d.graph.symbol_table() if str(v).startswith("e1_norm")]
    assert len(norms) == (len(lengths) if method == "adaptive_backstepping" else 1)


@pytest.mark.parametrize("method", ["tuning_functions", "adaptive_backstepping"])
@pytest.mark.parametrize("modification,gain", [("sigma", "sigma"), ("e1", "nu")])
def test_sign_flipped_leakage_fails(method, modification, gain):
    """σ or ν with its sign flipped in the update law: the proof fails."""
    extra = {"sigma": SIGMA, "e1": E1}[modification]
    d = design(chains_plant((2, 2), method, True, True, extra=extra))
    g = next(g.symbol for g in d.gains if g.name == gain)
    bad = replace(d, xi_dot=tuple(sp.sympify(e).xreplace({g: -g}) for e in d.xi_dot))
    assert not verify(bad, points=2).ok


def test_e1_wrong_square_fails():
    """r ≤ |z| + ε/2 is false: that slack term with ε halved is not proven."""
    d = design(chains_plant((2, 1), "adaptive_backstepping", True, False, extra=E1))
    eps = sp.Symbol("epsilon", positive=True)
    slack = list(d.claim.slack)
    k = next(i for i, t in enumerate(slack) if t.term.has(sp.Abs) and t.term.has(eps))
    slack[k] = replace(slack[k], term=slack[k].term.xreplace({eps: eps / 2}))
    assert not verify(replace(d, claim=replace(d.claim, slack=tuple(slack))), points=2).ok


@pytest.mark.parametrize("lengths,shared", LENGTHS, ids=str)
def test_projection_proven_given_the_bounds(lengths, shared):
    d = design(bounded_plant(lengths, "adaptive_backstepping", shared))
    report = verify(d, points=2)
    assert report.ok, report.lines()
    slack = [c for c in report.checks if c.name.startswith("slack")]
    assert slack and not any(c.failed for c in slack)
    assert any(c.status.name == "ASSUMED" for c in report.checks)       # θ ∈ Ω is assumed
    box = [c for c in report.checks if c.name == "invariant set"]          # θ̂ ∈ Ω_ε proven
    assert len(box) == len(d.controller_states) and all(c.passed for c in box)
    assert symbolic_identity(d).passed
    assert d.ultimate_bound is not None and d.ultimate_bound.is_positive is not False


@pytest.mark.parametrize("mutant", ["min", "negated"])
def test_ramp_slack_proven_with_opaque_arguments_and_mutants_fail(mutant):
    """s⁺(θ − θ̂_2)·max(0, w_2 z_2) is proven with w_2 and z_2 as free real symbols (the ramp
    is ≥ 0 whatever w_2 z_2 is); with min for max, or negated, the sign argument fails."""
    from lyapgen.verify import slack_check
    d = design(bounded_plant((2, 2), "adaptive_backstepping", True))
    k = next(i for i, t in enumerate(d.claim.slack) if t.term.has(sp.Max) and
             "theta_hat2_up1_" in {v.name for v in t.term.free_symbols})
    good = d.claim.slack[k]
    c = slack_check(d, good)
    assert c.status.name == "ASSUMED" and "max/min arguments as free real symbols" in c.detail
    term = good.term.replace(sp.Max, sp.Min) if mutant == "min" else -good.term
    assert slack_check(d, replace(good, term=term)).failed


@pytest.mark.parametrize("lengths,expected", [
    ((2, 2), [None, None, None, None]),
    ((3, 1), [1, None, None, None]),
    ((1, 3), [None, 1, None, None]),
    ((4, 1), [2, 1, None, None, None]),
], ids=str)
def test_projection_smoothness_is_what_the_recursion_differentiates(lengths, expected):
    """θ̂_k' is differentiated ρ − i − 2 times (step i of a chain of length ρ, 0-based; here no
    later chain uses an earlier chain's states): C^k then, the Lipschitz ramps where never; the
    emitted law holds no Max/Min/Heaviside where a derivative was taken."""
    from lyapgen.design.triangular import projection_orders
    plant = bounded_plant(lengths, "adaptive_backstepping", False)
    orders = projection_orders(plant, plant.options)
    assert [orders.get(k) for k in range(sum(lengths))] == expected
    d = design(plant)
    G = d.graph
    for k, want in enumerate(expected):
        up = G.symbol_named(f"theta_hat{k + 1}_up1_")
        body = sp.sympify(G.definition(up))
        if want is None:
            assert body.has(sp.Max)
        else:
            assert isinstance(body, sp.Piecewise) and body.args[1][0].exp == want + 1
    for _, e in G.assignments(list(d.control) + list(d.xi_dot)):
        assert not sp.sympify(e).has(sp.Heaviside, sp.DiracDelta, sp.Derivative)
    from lyapgen.verify import invariance_checks
    box = invariance_checks(d)                     # the C^k and the Lipschitz laws alike
    assert len(box) == len(d.controller_states) and all(c.passed for c in box)


def test_projection_smoothness_through_a_later_chain():
    """triangular2_projection's chain 2 uses x2 (chain 1's last state): α_4 differentiates
    α_3 along x2' = u1, which holds θ̂_1' undifferentiated — measured, still Lipschitz."""
    from lyapgen.design.triangular import projection_orders
    p = plant_from_text((EXAMPLES / "triangular2_projection.yaml").read_text(), "t.yaml")
    assert projection_orders(p, p.options) == {}


def test_sign_flipped_projection_fails():
    d = design(bounded_plant((2, 1), "adaptive_backstepping", False))
    flip = {v: -v for e in d.xi_dot for v in sp.sympify(e).free_symbols
            if v.name.rstrip("_").endswith(("_up1", "_dn1"))}
    assert flip
    assert not verify(replace(d, xi_dot=tuple(sp.sympify(e).xreplace(flip)
                                              for e in d.xi_dot)), points=2).ok


def test_tuning_functions_projection_with_chains_of_length_1():
    d = design(bounded_plant((1, 1), "tuning_functions"))
    report = verify(d, points=2)
    assert report.ok, report.lines()
    assert d.ultimate_bound is not None


def test_example_stays_within_the_proven_bound():
    d = design(plant_from_text((EXAMPLES / "triangular2_sigma.yaml").read_text(),
                               "triangular2_sigma.yaml"))
    bound = ultimate_bound_value(d, float(d.plant.simulation.t_final))
    assert bound is not None and np.isfinite(bound)
    sim = lyapgen.simulate(d)
    assert sim.passed, sim.checks
    assert np.max(sim.V) <= max(sim.V[0], bound) * (1 + 1e-6)


DAMP = "  damping: 0.5\n"


@pytest.mark.parametrize("method,extra", [("backstepping", ""), ("tuning_functions", ""),
                                          ("adaptive_backstepping", ""),
                                          ("tuning_functions", SIGMA),
                                          ("adaptive_backstepping", E1),
                                          ("tuning_functions", E1)], ids=str)
@pytest.mark.parametrize("lengths,shared", [((2, 2), True), ((2, 1), False), ((1, 2, 2), True)],
                         ids=str)
def test_damping_proven(method, extra, lengths, shared):
    """−κ_k|ψ_k|²z_k, ψ_k = ∂z_k/∂x over every state (other chains' included): x' = f + δ
    gives V' ≤ … + Σ_k Σ_v δ_v²/(4κ_k), proven; an ultimate bound with known parameters, σ
    or e1, the claimed rate (no level: θ̂ may drift) with the pure gradient law."""
    d = design(chains_plant(lengths, method, True, shared, extra=extra + DAMP))
    report = verify(d, points=2)
    assert report.ok, report.lines()
    assert all(c.passed for c in report.checks), report.lines()
    n = sum(lengths)
    assert len(d.uncertain) == len(d.disturbance_map) == n
    assert [k for _, k in d.disturbance_map] == list(range(n))
    assert {f"kappa{k + 1}" for k in range(n)} <= {g.name for g in d.gains}
    if method == "backstepping" or extra:
        assert d.ultimate_bound is not None and not d.rate_check
        assert d.ultimate_bound.has(*d.uncertain[:1])
    else:
        assert d.ultimate_bound is None and d.rate_check


def test_damping_with_projection_proven():
    d = design(bounded_plant((2, 1), "adaptive_backstepping", False, extra=PROJ + DAMP))
    report = verify(d, points=2)
    assert report.ok and not any(c.failed for c in report.checks), report.lines()
    assert d.ultimate_bound.has(*d.uncertain)


@pytest.mark.parametrize("method", ["backstepping", "tuning_functions"])
def test_sign_flipped_damping_fails(method):
    d = design(chains_plant((2, 2), method, True, True, extra=DAMP))
    G = d.graph
    flip = {g.symbol: -g.symbol for g in d.gains if g.name.startswith("kappa")}
    for a in d.quantities["alpha"]:
        G.redefine(a, G.definition(a).xreplace(flip))
    assert not verify(d, points=2).ok
