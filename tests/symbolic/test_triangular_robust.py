"""σ-modification for triangular chains (docs/theory.md §10, §13): θ̂' = Γ(τ − σ(θ̂ − θ0)) for the
shared tuning-function estimate and for every step's estimate of adaptive backstepping; the
claim V' ≤ −c0V + d is proven exactly, a sign-flipped leakage fails, e1 and projection are
refused naming why, and the loop stays inside the proven bound."""
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import sympy as sp

import lyapgen
from lyapgen.design import design
from lyapgen.errors import DesignError
from lyapgen.plant import plant_from_text
from lyapgen.sim.core import ultimate_bound_value
from lyapgen.verify import symbolic_identity, verify
from tests.symbolic.test_triangular import chains_plant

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


@pytest.mark.parametrize("method", ["tuning_functions", "adaptive_backstepping"])
def test_sign_flipped_sigma_fails(method):
    d = design(chains_plant((2, 2), method, True, True, extra=SIGMA))
    sig = next(g.symbol for g in d.gains if g.name == "sigma")
    bad = replace(d, xi_dot=tuple(sp.sympify(e).xreplace({sig: -sig}) for e in d.xi_dot))
    assert not verify(bad, points=2).ok


@pytest.mark.parametrize("mod", ["{modification: e1, nu: 0.1}", "{modification: projection}"])
def test_nonsmooth_laws_refused_naming_why(mod):
    text = (EXAMPLES / "triangular2_sigma.yaml").read_text()
    text = text.replace("{modification: sigma, sigma: 0.05}", mod)
    text = text.replace("nominal: 0.0}", "nominal: 0.0, bounds: [-2, 2]}")
    with pytest.raises(DesignError, match="only Lipschitz; use sigma") as info:
        design(plant_from_text(text, "t.yaml"))
    assert info.value.problems[0].path == "design.adaptation"


def test_example_stays_within_the_proven_bound():
    d = design(plant_from_text((EXAMPLES / "triangular2_sigma.yaml").read_text(),
                               "triangular2_sigma.yaml"))
    bound = ultimate_bound_value(d, float(d.plant.simulation.t_final))
    assert bound is not None and np.isfinite(bound)
    sim = lyapgen.simulate(d)
    assert sim.passed, sim.checks
    assert np.max(sim.V) <= max(sim.V[0], bound) * (1 + 1e-6)
