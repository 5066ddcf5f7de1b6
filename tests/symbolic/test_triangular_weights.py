"""Weighted Lyapunov functions (eq. 149) on triangular chains (docs/theory.md §12, §13).

``design.weights`` is one list κ_2..κ_ρ per input's chain, in the order of ``inputs``;
V = Σ ρ_k z_k²/2 (+ the estimates' terms), ρ_k the product of κ over the later steps of z_k's
chain, and every claim (V' = −Σρ_k c_k z_k², and with σ, e1, projection, damping the bounds)
is proven exactly. A weight on the wrong side or not cancelled fails the proof; a bad key is
refused at its line (exit 2, nothing written)."""
from __future__ import annotations

import os
import subprocess
import sys

import pytest
import sympy as sp
import yaml

from lyapgen.design import design
from lyapgen.errors import DesignError, PlantError
from lyapgen.plant import plant_from_text
from lyapgen.verify import symbolic_identity, verify
from tests.cli.test_cli_errors import ROOT, check_refusal, line_of
from tests.symbolic.test_triangular import chains_text

SIGMA = "  adaptation: {modification: sigma, sigma: 0.1}\n"
E1 = "  adaptation: {modification: e1, nu: 0.2}\n"
PROJ = "  adaptation: {modification: projection}\n"
DAMP = "  damping: 0.5\n"
#: chain lengths and their weights (one list per chain, in the order of the inputs)
CASES = [((2, 2), "[[3], [2]]"), ((3, 1), "[[2, 3], []]"), ((1, 2, 2), "[[], [2], [5]]")]


def _plant(lengths, method, weights, extra="", shared=True, bounds=False):
    text = chains_text(lengths, method, True, shared, extra=f"  weights: {weights}\n" + extra)
    if bounds:
        text = text.replace("nominal: 0.1}", "nominal: 0.1, bounds: [-1, 2]}")
    return plant_from_text(text, "tri.yaml")


def _rho(lengths, weights):
    """ρ_k per state from the weights text, by hand: the product of the later κ of its chain."""
    lists = [[sp.nsimplify(v) for v in row] for row in yaml.safe_load(weights)]
    out = []
    for rho, kap in zip(lengths, lists):
        full = [1] + kap
        out.extend(sp.Mul(*full[i + 1:]) for i in range(rho))
    return out


def _proven(d, given_bounds=False):
    """Every check passed; with projection the sign of the projection's slack is proven given
    θ in its bounds (the claim's stated assumption), which the report says is assumed."""
    report = verify(d, points=2)
    assert report.ok, report.lines()
    for c in report.checks:
        assert c.passed or (given_bounds and c.status.name == "ASSUMED" and
                            ("projection" in c.detail or "its bounds" in c.detail)), c.line()
    return report


@pytest.mark.parametrize("method", ["backstepping", "adaptive_backstepping", "tuning_functions"])
@pytest.mark.parametrize("lengths,weights", CASES, ids=str)
def test_weighted_chains_proven(method, lengths, weights):
    d = design(_plant(lengths, method, weights))
    _proven(d)
    n = sum(lengths)
    names = [g.name for g in d.gains]
    rho_val = _rho(lengths, weights)
    # one gain weight<k> per state after its chain's first, named by the state's index
    firsts = {sum(lengths[:j]) for j in range(len(lengths))}
    assert [x for x in names if x.startswith("weight")] == \
        [f"weight{k + 1}" for k in range(n) if k not in firsts]
    vals = {g.symbol: g.default for g in d.gains if g.name.startswith("weight")}
    z = d.quantities["z"]
    c = [sp.Symbol(f"c{k + 1}", positive=True) for k in range(n)]
    V = sp.expand(d.lyapunov)
    for k in range(n):
        assert V.coeff(z[k], 2).subs(vals) == rho_val[k] / 2, k
    # V' = −Σ ρ_k c_k z_k² exactly, with the ρ_k of the file
    assert sp.expand(d.claim.V_dot.subs(vals) +
                     sum(r * ck * zk ** 2 for r, ck, zk in zip(rho_val, c, z))) == 0
    assert "weighted, eq. 149" in d.claim.text


@pytest.mark.parametrize("method,extra,bounds", [
    ("backstepping", DAMP, False),
    ("tuning_functions", SIGMA + DAMP, False),
    ("adaptive_backstepping", SIGMA, False),
    ("tuning_functions", E1, False),
    ("adaptive_backstepping", E1 + DAMP, False),
], ids=lambda v: str(v).strip().replace("\n", ";") if isinstance(v, str) else str(v))
@pytest.mark.parametrize("lengths,weights", CASES[:2], ids=str)
def test_weighted_robust_options_proven(method, extra, bounds, lengths, weights):
    _robust_case(method, extra, bounds, lengths, weights)


@pytest.mark.parametrize("extra", [PROJ + DAMP, PROJ], ids=["damping", "plain"])
def test_weighted_projection_proven(extra):
    """Adaptive backstepping's projection (each θ̃_k weighted by ρ_k in V and in the slack)."""
    _robust_case("adaptive_backstepping", extra, True, *CASES[0])


def _robust_case(method, extra, bounds, lengths, weights):
    d = design(_plant(lengths, method, weights, extra, bounds=bounds))
    _proven(d, given_bounds=bounds)
    assert d.claim.relation == "<="
    assert d.ultimate_bound is not None and not d.rate_check
    w = [g.symbol for g in d.gains if g.name.startswith("weight")]
    assert d.ultimate_bound.has(*w) or d.claim.V_dot.has(*w)


def test_weights_on_chains_of_one_state_refused():
    """Every list empty (every chain one state): no κ exists, refused at the key."""
    text = chains_text((1, 1), "tuning_functions", True, extra="  weights: [[], []]\n")
    with pytest.raises(DesignError, match="every chain has one state") as info:
        design(plant_from_text(text, "tri.yaml"))
    assert info.value.problems[0].path == "design.weights"


def _alpha_of_second_step(d, k):
    return d.quantities["alpha"][k]


@pytest.mark.parametrize("method", ["backstepping", "adaptive_backstepping", "tuning_functions"])
def test_weight_on_the_wrong_side_fails(method):
    """α_2 of the first chain cancels κ_2 z_1 (g_1 z_1); with 1/κ_2 (weight on the wrong side
    of V_2 = κ_2V_1 + z_2²/2) the cross term no longer cancels."""
    d = design(_plant((2, 2), method, "[[3], [2]]"))
    G = d.graph
    w2 = sp.Symbol("weight2", positive=True)
    a2 = _alpha_of_second_step(d, 1)
    assert G.definition(a2).has(w2)
    G.redefine(a2, G.definition(a2).xreplace({w2: 1 / w2}))
    assert not symbolic_identity(d).passed


@pytest.mark.parametrize("method", ["backstepping", "adaptive_backstepping", "tuning_functions"])
def test_weight_not_cancelled_in_the_second_chain_fails(method):
    d = design(_plant((2, 2), method, "[[3], [2]]"))
    G = d.graph
    w4 = sp.Symbol("weight4", positive=True)
    a4 = _alpha_of_second_step(d, 3)
    G.redefine(a4, G.definition(a4).xreplace({w4: 1}))
    assert not symbolic_identity(d).passed


def test_unweighted_tuning_function_across_chains_fails():
    """τ of the second chain's first step without its ρ: the θ̃ terms of V' stay."""
    d = design(_plant((2, 2), "tuning_functions", "[[3], [2]]"))
    G = d.graph
    tau3 = d.quantities["tau"][2][0]
    w4 = sp.Symbol("weight4", positive=True)
    assert G.definition(tau3).has(w4)
    G.redefine(tau3, G.definition(tau3).xreplace({w4: 1}))
    assert not symbolic_identity(d).passed


def test_correction_term_carries_rho():
    """The correction ρ_q z_q ∂α/∂θ̂ Γ w_s of tuning functions with a chain of three: dropping
    ρ_2 = κ_3 from it (α_3 of the chain x11 → x12 → x13) fails the proof."""
    d = design(_plant((3, 1), "tuning_functions", "[[2, 3], []]"))
    G = d.graph
    w3 = sp.Symbol("weight3", positive=True)
    a3 = d.quantities["alpha"][2]
    assert G.definition(a3).has(w3)
    G.redefine(a3, G.definition(a3).xreplace({w3: 1}))
    assert not symbolic_identity(d).passed


# -- bad keys: exit 2 at the key's line, nothing written -------------------------------------
BAD = {
    "flat": ("[3, 2]", "weights: [3, 2]", "design.weights",
             "one list κ_2..κ_ρ per input's chain, in the order of inputs"),
    "short": ("[[3], []]", "weights: [[3], []]", "design.weights[1]",
              "the chain of u2 (x21 → x22 ← u2) has 2 states: its list needs 1 values"),
    "count": ("[[3]]", "weights: [[3]]", "design.weights",
              "needs one list per input's chain (2 inputs), got 1 lists"),
    "negative": ("[[3], [-2]]", "weights: [[3], [-2]]", "design.weights[1][0]",
                 "weight must be positive"),
}
CLI = ("flat", "short")        # through ``lyapgen design`` (the others through the API)


def _bad_text(case):
    return chains_text((2, 2), "backstepping", True, extra=f"  weights: {BAD[case][0]}\n")


@pytest.fixture(scope="module")
def refusals(tmp_path_factory):
    """``lyapgen design -o DIR`` on each CLI case, run concurrently."""
    jobs = {}
    env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    for case in CLI:
        work = tmp_path_factory.mktemp(case)
        text = _bad_text(case)
        plant = work / "tri.yaml"
        plant.write_text(text)
        out = work / "out"
        cmd = [sys.executable, "-m", "lyapgen", "design", str(plant), "-o", str(out)]
        jobs[case] = (plant, text, out, subprocess.Popen(cmd, cwd=work, env=env, text=True,
                                                         stdout=subprocess.PIPE,
                                                         stderr=subprocess.PIPE))
    done = {}
    for case, (plant, text, out, proc) in jobs.items():
        stdout, stderr = proc.communicate(timeout=120)
        done[case] = (plant, text, out,
                      subprocess.CompletedProcess(proc.args, proc.returncode, stdout, stderr))
    return done


@pytest.mark.parametrize("case", CLI)
def test_bad_weights_refused_by_the_cli(refusals, case):
    plant, text, out, r = refusals[case]
    _, on_line, path, fragment = BAD[case]
    check_refusal(r, plant, text, path, on_line, fragment)
    assert not out.exists()


@pytest.mark.parametrize("case", sorted(set(BAD) - set(CLI)))
def test_bad_weights_refused(case):
    text = _bad_text(case)
    _, on_line, path, fragment = BAD[case]
    with pytest.raises((DesignError, PlantError)) as info:
        design(plant_from_text(text, "tri.yaml"))
    prob = info.value.problems[0]
    assert prob.path == path and fragment in prob.message, prob
    assert prob.line == line_of(text, on_line)
