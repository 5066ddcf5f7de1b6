"""Claims V' ≤ B without a level of V (docs/theory.md §10): the harness checks the claim itself,
F = V − ∫B dt non-increasing, with ∫B integrated alongside the closed loop; a claim that
understates V' fails the check, and the compiled sweep (which cannot check it) refuses."""
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

import lyapgen
from lyapgen.design import design
from lyapgen.plant import plant_from_text

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"

DAMPED = """name: dampedtf
states: [x1, x2]
inputs: [u]
parameters:
  theta: {unknown: true, nominal: 0.0}
dynamics:
  x1: x2 + theta*x1**2
  x2: u
design:
  method: tuning_functions
  gains: {c: 1, gamma: 2}
  damping: 0.5
simulation:
  parameters: {theta: 0.8}
  x0: [0.3, 0]
  t_final: 30
  disturbance: {x1: 0.3*sin(3*t) + 0.2}
"""


def _example(name, mod):
    text = (EXAMPLES / f"{name}.yaml").read_text()
    text = text.replace("\ndesign:\n", f"\ndesign:\n  adaptation: {mod}\n", 1)
    return design(plant_from_text(text, f"{name}.yaml"))


def _rate_check(sim):
    (c,) = [c for c in sim.checks if c.name == "V' ≤ claimed rate"]
    return c


def test_damping_without_sigma_checks_its_rate():
    d = design(plant_from_text(DAMPED, "dampedtf.yaml"))
    assert d.rate_check and d.ultimate_bound is None
    assert "no level of V" in d.claim.text
    sim = lyapgen.simulate(d)
    c = _rate_check(sim)
    assert sim.passed and c.passed and not c.info, c
    assert np.max(np.diff(sim.V)) > 0          # V itself does rise: the plain check would not fit


def test_understated_rate_fails():
    """The same run with B stripped of the disturbance term d: V' ≤ −W is false here."""
    d = design(plant_from_text(DAMPED, "dampedtf.yaml"))
    bad = replace(d, claim=replace(d.claim, V_dot=d.claim.V_dot.xreplace(
        {s: 0 for s in d.uncertain})))
    c = _rate_check(lyapgen.simulate(bad))
    assert not c.passed, c


@pytest.mark.parametrize("name,mod", [("arm1_payload", "{modification: sigma, sigma: 0.05}"),
                                      ("integral_survey", "{modification: sigma, sigma: 0.05}"),
                                      ("integral_chain2", "{modification: e1, nu: 0.1}")])
def test_robot_and_integral_leakage_check_their_rate(name, mod):
    d = _example(name, mod)
    assert d.rate_check and "no level of V" in d.claim.text
    sim = lyapgen.simulate(d)
    c = _rate_check(sim)
    assert c.passed and not c.info, c


def test_understated_leakage_rate_fails():
    """arm1_payload with σ: B without the leakage's constant d = (σ/2)|θ − θ0|² is violated
    while θ̂ is near θ0 (V' − (B − d) = (σ/2)(|θ − θ0|² − |θ̂ − θ0|²) > 0 there)."""
    import sympy as sp
    d = _example("arm1_payload", "{modification: sigma, sigma: 0.5}")
    sig = next(g.symbol for g in d.gains if g.name == "sigma")
    lumped = d.quantities["lumped"]
    const = sig / 2 * sp.Add(*[(t - t0) ** 2 for t, t0 in zip(lumped, d.xi0)])
    assert sp.expand(d.claim.V_dot - const) != sp.expand(d.claim.V_dot)
    bad = replace(d, claim=replace(d.claim, V_dot=d.claim.V_dot - const))
    c = _rate_check(lyapgen.simulate(bad))
    assert not c.passed, c


@pytest.mark.parametrize("name", ["robust_sigma", "robust_e1", "damping_chain3",
                                  "weighted_tuning3"])
def test_designs_with_a_level_or_equality_keep_the_plain_check(name):
    d = design(plant_from_text((EXAMPLES / f"{name}.yaml").read_text(), f"{name}.yaml"))
    assert not d.rate_check


def test_sweep_refuses_a_rate_claim():
    from lyapgen.sim.sweep import SweepError, sweep
    d = design(plant_from_text(DAMPED, "dampedtf.yaml"))
    with pytest.raises(SweepError, match="no level of V"):
        sweep(d, n=2, progress=False)
