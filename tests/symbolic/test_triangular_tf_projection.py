"""Tuning functions with projection on triangular chains longer than one state (docs/theory.md
§10, §13): one θ̂ and one running τ over every chain in design order; α_s holds Proj(Γτ_s) and
its cross terms w_s∘e_s with e_s from τ_(s−1) and τ_s, so the proof is the exact identity
V' = −Σ c z² + the projection's slack (assumed: θ in its bounds), θ̂'s box proven, and the
layers as smooth as the recursion's measured derivatives need."""
from __future__ import annotations

import importlib

import pytest
import sympy as sp

from lyapgen.design import design
from lyapgen.verify import invariance_checks, symbolic_identity, verify
from tests.helpers import install_projection_mutant
from tests.symbolic.test_triangular_robust import PROJ, bounded_plant

tri = importlib.import_module("lyapgen.design.triangular")

METHOD = "tuning_functions"


@pytest.mark.parametrize("lengths,shared", [((2, 1), False), ((2, 2), True), ((1, 2, 2), True),
                                            ((3, 1), False)],
                         ids=str)
def test_proven_given_the_bounds(lengths, shared):
    d = design(bounded_plant(lengths, METHOD, shared))
    report = verify(d, points=2)
    assert report.ok, report.lines()
    assert not any(c.failed for c in report.checks), report.lines()
    slack = [c for c in report.checks if c.name.startswith("slack")]
    assert slack and {c.status.name for c in slack} == {"ASSUMED"}         # θ ∈ Ω assumed
    box = [c for c in report.checks if c.name == "invariant set"]          # θ̂ ∈ Ω_ε proven
    assert len(box) == len(d.controller_states) == (1 if shared else 2)
    assert all(c.passed for c in box)
    assert symbolic_identity(d).passed
    assert d.ultimate_bound is not None
    names = set(d.graph.symbol_table())
    assert "theta_hat_up1_" in names or "theta_hat_up1" in names     # the layers, named once
    assert not any(n.startswith("theta_hat_up1_") and n != "theta_hat_up1_" for n in names
                   if not n.startswith("dtheta"))


@pytest.mark.parametrize("lengths,shared,order", [
    ((2, 1), False, 0), ((2, 2), True, 1), ((2, 2), False, 0), ((3, 1), False, 1),
    ((1, 2, 2), True, 1)], ids=str)
def test_layer_smoothness_is_what_the_recursion_differentiates(lengths, shared, order):
    """Measured, not assumed: (2, 1) never differentiates the layers (α_2 holds them, the
    second chain's one step only uses u_1); with one θ for both chains of length 2 the second
    chain's first step already holds them (its cross term z_2 ∂α_1/∂θ̂ Γ w_3∘e_3) and its
    second step differentiates that once, as the third step of a chain of length 3 does; with
    θ1, θ2 that cross term is 0 (∂α_1/∂θ̂_2 = 0, w_3 has no θ1 entry). The layers are
    H = max(0, s)^(m+1) and the law, u and every α hold no Max/Min/Heaviside."""
    plant = bounded_plant(lengths, METHOD, shared)
    assert tri.tf_projection_order(plant, plant.options) == order
    d = design(plant)
    G = d.graph
    for j, th in enumerate(d.controller_states, 1):
        up = G.symbol_named(f"theta_hat_up{j}_")
        body = sp.sympify(G.definition(up))
        assert isinstance(body, sp.Piecewise) and sp.degree(body.args[1][0], th) == order + 1
    assert max(G.derivative_order(G.symbol_named(f"theta_hat_{s}{j}_")) or 0
               for j in range(1, len(d.controller_states) + 1) for s in ("up", "dn")) == order
    for _, e in G.assignments(list(d.control) + list(d.xi_dot)):
        assert not sp.sympify(e).has(sp.Max, sp.Min, sp.Heaviside, sp.DiracDelta, sp.Derivative)
    box = invariance_checks(d)
    assert len(box) == len(d.controller_states) and all(c.passed for c in box)


@pytest.mark.parametrize("mutant", ["rate", "increment", "flip"])
def test_broken_variants_fail(mutant, monkeypatch):
    """Γτ_s in α_s (the unprojected tuning function), w_s without e_s in the cross terms, or the
    ramps' signs flipped in e_s: the exact identity fails, and so does the randomised one."""
    install_projection_mutant(tri, mutant, monkeypatch)
    d = design(bounded_plant((2, 1), METHOD, True))     # step 3 has a cross term: e_3
    report = verify(d, points=2)
    assert not report.ok
    identity = [c for c in report.checks if c.name == "V' identity"]
    assert [c.kind for c in identity] == ["exact symbolic", "randomised high-precision "
                                          "identity test"]
    assert all(c.failed for c in identity), report.lines()


def test_chains_of_length_1_keep_the_lipschitz_ramps():
    """No α holds θ̂': the law is the Lipschitz projection, no divided differences."""
    d = design(bounded_plant((1, 1), METHOD))
    assert sp.sympify(d.graph.definition(d.graph.symbol_named("theta_hat_up1_"))).has(sp.Max)
    assert not any(str(v).startswith("e2") for v in d.graph.symbol_table())
    assert verify(d, points=2).ok


@pytest.mark.parametrize("lengths,weights,extra", [((2, 2), "[[3], [2]]", ""),
                                                   ((2, 1), "[[2], []]", "  damping: 0.5\n")],
                         ids=["weighted", "weighted+damping"])
def test_weighted_proven(lengths, weights, extra):
    """With ``weights`` τ_s = τ_(s−1) + ρ_s w_s z_s, so Proj(Γτ_s) − Proj(Γτ_(s−1)) =
    ρ_s z_s Γ(w_s∘e_s) and the cross terms carry ρ_s z_s: V' = −Σρ_k c_k z_k² (+ the damping's
    d) + the projection's slack, proven."""
    plant = bounded_plant(lengths, METHOD, True, extra=PROJ + f"  weights: {weights}\n" + extra)
    d = design(plant)
    report = verify(d, points=2)
    assert report.ok, report.lines()
    assert not any(c.failed for c in report.checks), report.lines()
    w = [g.symbol for g in d.gains if g.name.startswith("weight")]
    assert w and d.claim.V_dot.has(*w) and d.lyapunov.has(*w)
    assert all(c.passed for c in report.checks if c.name == "invariant set")
