"""Weights (eq. 149) and nonlinear damping (docs/theory.md §11, vector form) for block strict
feedback (docs/theory.md §13): V = Σ ρ_i|z_i|²/2, α_i cancels κ_i G_(i−1)ᵀz_(i−1); with
damping v_i gets −κ_iΨ_iΨ_iᵀz_i, Ψ_i = ∂z_i/∂x, and V' ≤ −c0V + d for x' = f + δ. Every claim
is proven exactly; a flipped sign fails; bad keys are refused at their line."""
from __future__ import annotations

from pathlib import Path

import pytest
import sympy as sp

from lyapgen.design import design
from lyapgen.errors import DesignError
from lyapgen.plant import plant_from_text
from lyapgen.verify import symbolic_identity, verify
from tests.cli.test_cli_errors import line_of

ROOT = Path(__file__).resolve().parents[2]
BLOCK2 = (ROOT / "examples" / "block2.yaml").read_text()

#: three blocks of two states, G_1 and G_2 state dependent, G_3 constant
BLOCK3 = """name: block3
states: [x1, x2, x3, x4, x5, x6]
inputs: [u1, u2]
dynamics:
  x1: x1**2 + (2 + cos(x1))*x3 + x4/2
  x2: x3 + 2*x4
  x3: x1*x2 + x5
  x4: sin(x3) + x5/2 + (1 + x1**2)*x6
  x5: x2*x6 + u1 + u2
  x6: -u1 + 2*u2
output: [x1, x2]
design:
  method: backstepping
  gains: {c: 2}
"""


#: one block: x' = f(x) + G(x)u with a full 2 × 2 input matrix
BLOCK1 = """name: block1
states: [x1, x2]
inputs: [u1, u2]
dynamics:
  x1: x1**2 + (2 + cos(x1))*u1 + u2/2
  x2: sin(x1) + u1/2 + (2 + cos(x2))*u2
output: [x1, x2]
design:
  method: backstepping
  gains: {c: 2}
"""


def _block1(extra):
    return design(plant_from_text(BLOCK1 + extra, "block1.yaml"))


def _block2(extra):
    return design(plant_from_text(BLOCK2.replace("    c: 2\n", "    c: 2\n" + extra),
                                  "block2.yaml"))


def _block3(extra):
    return design(plant_from_text(BLOCK3 + extra, "block3.yaml"))


def _proven(d):
    report = verify(d, points=2)
    assert report.ok, report.lines()
    assert all(c.passed for c in report.checks), report.lines()     # nothing merely assumed
    return report


def _rho_of(d, blocks, kappas):
    """ρ per state: the product of the weights of the later blocks."""
    out = {}
    for i, b in enumerate(blocks):
        for s in b:
            out[s] = sp.Mul(*kappas[i + 1:])
    return out


@pytest.mark.parametrize("make,blocks,weights", [
    (_block2, [["x1", "x2"], ["x3", "x4"]], [3]),
    (_block3, [["x1", "x2"], ["x3", "x4"], ["x5", "x6"]], [2, 5]),
], ids=["r2", "r3"])
def test_weighted_blocks_proven(make, blocks, weights):
    d = make("  weights: [" + ", ".join(map(str, weights)) + "]\n")
    _proven(d)
    w = [sp.Symbol(f"weight{i + 2}", positive=True) for i in range(len(weights))]
    assert [g.name for g in d.gains if g.name.startswith("weight")] == [str(s) for s in w]
    rho = _rho_of(d, blocks, [1] + w)
    x = {s.name: s for s in d.states}
    z = dict(zip(d.states, d.quantities["z"]))
    c = {s: sp.Symbol(f"c{k + 1}", positive=True) for k, s in enumerate(d.states)}
    want = -sum(rho[n] * c[x[n]] * z[x[n]] ** 2 for b in blocks for n in b)
    assert sp.expand(d.claim.V_dot - want) == 0
    V = sp.expand(d.lyapunov)
    for b in blocks:
        for n in b:
            assert V.coeff(z[x[n]], 2) == rho[n] / 2


@pytest.mark.parametrize("make,extra", [
    (_block1, "  damping: 0.5\n"),
    (_block2, "  damping: 0.5\n"),
    (_block2, "  damping: [0.5, 1]\n  weights: [3]\n"),
    (_block3, "  damping: 0.5\n  weights: [2, 5]\n"),
], ids=["r1", "r2", "r2-weights", "r3-weights"])
def test_damping_ultimate_bound_proven(make, extra):
    d = make(extra)
    _proven(d)
    assert d.claim.relation == "<=" and "c0 = Min(" in d.claim.text
    assert d.ultimate_bound is not None and not d.rate_check
    assert len(d.disturbance_map) == len(d.states)
    r = len(d.states) // 2
    assert [g.name for g in d.gains if g.name.startswith("kappa")] == \
        [f"kappa{i + 1}" for i in range(r)]
    # d = Σ_i ρ_i Σ_v δ_v²/(4κ_i): every state's δ in the bound, through the last block's Ψ
    for s in d.states:
        assert d.ultimate_bound.has(sp.Symbol(f"delta_{s.name}", real=True))


def _flip(d, sym, new, k):
    """Redefine v_k (the step's numerator before G⁻¹) with ``sym`` -> ``new``."""
    G = d.graph
    table = G.symbol_table()
    v = table.get(f"v{k}_", table.get(f"v{k}"))
    assert G.definition(v).has(sym)
    G.redefine(v, G.definition(v).xreplace({sym: new}))
    return d


def test_damping_with_the_wrong_sign_fails():
    d = _block2("  damping: 0.5\n")
    k2 = sp.Symbol("kappa2", positive=True)
    _flip(d, k2, -k2, 3)
    assert not symbolic_identity(d).passed


def test_weight_on_the_wrong_side_fails():
    d = _block3("  weights: [2, 5]\n")
    w3 = sp.Symbol("weight3", positive=True)
    _flip(d, w3, 1 / w3, 5)
    assert not symbolic_identity(d).passed


def test_damping_claim_without_its_square_fails():
    """The claim's d without the ρ weight of the first block: the identity no longer holds."""
    d = _block2("  damping: 0.5\n  weights: [3]\n")
    w2 = sp.Symbol("weight2", positive=True)
    bad = d.claim.V_dot.xreplace({w2: 1})
    from dataclasses import replace
    d = replace(d, claim=replace(d.claim, V_dot=bad))
    assert not symbolic_identity(d).passed


@pytest.mark.parametrize("extra,on_line,path,fragment", [
    ("  weights: [[3], []]\n", "weights: [[3], []]", "design.weights",
     "block strict feedback takes one list κ_2..κ_2"),
    ("  weights: [3, 4]\n", "weights: [3, 4]", "design.weights",
     "block strict feedback with 2 blocks needs 1 weights"),
    ("  damping: [1, 2, 3]\n", "damping: [1, 2, 3]", "design.damping",
     "one κ per block (the vector term −κ_iΨ_iΨ_iᵀz_i of step i): 2 values, got 3"),
    ("  weights: []\n", "weights: []", "design.weights",
     "block strict feedback with 2 blocks needs 1 weights κ_2..κ_2"),
    ("  cancellation: selective\n", "cancellation: selective", "design.cancellation",
     "cancellation 'selective' is not available for method backstepping"),
])
def test_bad_keys_refused_at_their_line(extra, on_line, path, fragment):
    text = BLOCK2.replace("    c: 2\n", "    c: 2\n" + extra)
    with pytest.raises(DesignError) as info:
        design(plant_from_text(text, "block2.yaml"))
    prob = info.value.problems[0]
    assert prob.path == path and fragment in prob.message, prob
    assert prob.line == line_of(text, on_line)


def test_triangular_damping_list_length_checked_by_the_design():
    """With several inputs the reader leaves a damping list's length to the design: one per
    state on triangular chains."""
    text = (ROOT / "examples" / "triangular2.yaml").read_text().replace(
        "    c: 2\n", "    c: 2\n  damping: [1, 2]\n")
    with pytest.raises(DesignError) as info:
        design(plant_from_text(text, "triangular2.yaml"))
    prob = info.value.problems[0]
    assert prob.path == "design.damping" and "needs 4 values (one per state" in prob.message
    assert prob.line == line_of(text, "damping: [1, 2]")


def test_damping_keeps_the_blocks_in_the_proven_bound_and_reduces_the_error():
    """examples/block2_damping (δ on x1', x2', x4'): V stays below max(V(0), d/c0) at every
    output point, and the same plant without damping, under the same disturbance, tracks worse."""
    import numpy as np

    from lyapgen.sim import checks, make_setup, simulate
    from lyapgen.sim.core import ultimate_bound_value
    text = (ROOT / "examples" / "block2_damping.yaml").read_text()
    d = design(plant_from_text(text, "block2_damping.yaml"))
    run = simulate(make_setup(d, "numpy"))
    assert all(c.passed for c in checks(run)), [c.line() for c in checks(run)]
    bound = ultimate_bound_value(d, float(run.t[-1]))
    assert np.all(run.V[0] <= max(run.V[0][0], bound) * (1 + 1e-6))
    late = run.t > 5
    damped = np.max(run.error[0][late])
    plain_d = design(plant_from_text(text.replace("  damping: 0.5\n", ""), "block2_plain.yaml"))
    plain = simulate(make_setup(plain_d, "numpy"))
    undamped = np.max(plain.error[0][late])
    assert damped < undamped, (damped, undamped)
