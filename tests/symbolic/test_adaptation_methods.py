"""σ, e1 and projection for MRAC, adaptive redesign (one input and several), Slotine–Li and
the integral design: each modified claim proven (the projection's given the bounds), a flipped
leakage refused by the proof, projection without bounds refused (docs/theory.md §10)."""
import re
from dataclasses import replace
from pathlib import Path

import pytest
import sympy as sp

from lyapgen.design import design
from lyapgen.errors import LyapgenError
from lyapgen.plant import plant_from_text
from lyapgen.verify import verify

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"
MODS = {"sigma": "{modification: sigma, sigma: 0.05}", "e1": "{modification: e1, nu: 0.1}",
        "projection": "{modification: projection}"}
CASES = ["mrac_second_order", "mrac_nonlinear", "redesign_adaptive", "redesign_adaptive2",
         "arm1_payload", "integral_survey", "integral_chain2"]


def _plant(name, mod, bounds=True):
    text = (EXAMPLES / f"{name}.yaml").read_text()
    text = text.replace("\ndesign:\n", f"\ndesign:\n  adaptation: {MODS[mod]}\n", 1)
    if bounds:
        # every unknown gets bounds [-1, 5] (block or flow style)
        text = re.sub(r"(unknown: true)(, nominal: [-\d.]+)?(, sign: positive)?}",
                      r"\1\2\3, bounds: [-1, 5]}", text)
        text = re.sub(r"(\n    unknown: true\n)", r"\1    bounds: [-1, 5]\n", text)
        if name == "mrac_second_order":      # k* = (a − a_m)/g needs g bounded away from 0
            text = text.replace("bounds: [-1, 5]\n    sign: positive",
                                "bounds: [0.5, 5]\n    sign: positive")
    return plant_from_text(text, f"{name}.yaml")


@pytest.mark.parametrize("mod", list(MODS))
@pytest.mark.parametrize("name", CASES)
def test_modified_claim_proven(name, mod):
    d = design(_plant(name, mod))
    report = verify(d, points=2)
    assert report.ok, report.lines()
    assert any(g.name in ("sigma", "nu") for g in d.gains) or mod == "projection"
    if mod == "projection":
        assert any("∈ [" in c.detail for c in report.checks if c.status.name == "ASSUMED")
    if mod == "sigma" and name.startswith(("mrac", "redesign")):
        assert d.ultimate_bound is not None and "c0 = Min(" in d.claim.text


@pytest.mark.parametrize("name", ["mrac_nonlinear", "redesign_adaptive", "redesign_adaptive2",
                                  "integral_survey"])
def test_flipped_leakage_fails(name):
    d = design(_plant(name, "sigma", bounds=False))
    sig = next(g.symbol for g in d.gains if g.name == "sigma")
    bad = replace(d, xi_dot=tuple(sp.sympify(e).xreplace({sig: -sig}) for e in d.xi_dot))
    assert not verify(bad, points=2).ok


@pytest.mark.parametrize("name", CASES)
def test_projection_needs_bounds(name):
    with pytest.raises(LyapgenError, match="bounds"):
        design(_plant(name, "projection", bounds=False))
