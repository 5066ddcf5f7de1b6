"""Typed design options (lyapgen.plant.options): located values, defaults, the new keys of
docs/plant-file.md §2 (adaptation, damping, weights).

Each bad plant is a valid base with one edit; the edited line carries a ``#!`` marker and
the refusal must point at exactly that line and key.
"""
from __future__ import annotations

import dataclasses

import pytest
import sympy as sp

from lyapgen.design import design, design_function
from lyapgen.errors import DesignError, PlantError
from lyapgen.plant import options as o
from lyapgen.plant import plant_from_text
from lyapgen.plant.methods import METHODS
from tests.unit.test_loader import BASE, MECH, edit, refuse

SF = edit(BASE, "    gamma: 1.0\n", "    gamma: 1.0\n{extra}")     # tuning_functions, 2 states

MRAC = """\
name: m2
states: [x1, x2]
inputs: [u]
parameters:
  a: {unknown: true, nominal: 0}
dynamics:
  x1: x2
  x2: a*x1 + u
design:
  method: mrac
  reference_model: {poles: [-2, -3]}
{extra}"""

REDESIGN = """\
name: r1
states: [x1]
inputs: [u]
parameters:
  theta: {unknown: true, nominal: 0}
dynamics:
  x1: x1 + u + theta*x1**2
design:
  method: lyapunov_redesign
  uncertainty: adaptive
{extra}"""


def fill(template: str, extra: str) -> str:
    return template.replace("{extra}", extra)


def sf(extra: str) -> str:
    return fill(SF, extra)


def load(text: str):
    return plant_from_text(text, "p.yaml")


# -- the method table -------------------------------------------------------------------------
def test_every_method_names_an_options_class_and_a_two_argument_design_function():
    for name, m in METHODS.items():
        assert issubclass(m.options, o.DesignOptions)
        assert m.keys[0] == "method" and "gains" in m.keys and "cancellation" in m.keys
        f = design_function(name)
        assert f.__code__.co_varnames[:2] == ("plant", "options"), name


def test_options_are_frozen_and_typed():
    p = load(BASE)
    opts = p.options
    assert isinstance(opts, o.AdaptiveBacksteppingOptions) and opts.method == "tuning_functions"
    with pytest.raises(dataclasses.FrozenInstanceError):
        opts.gains = None
    c = opts.gains.get("c")
    assert c.form == "list" and c.value == (2, 2) and c.key == "design.gains.c"
    assert opts.gains.get("gamma").value == 1 and "gamma" in opts.gains
    assert opts.gains.get("k") is None
    assert opts.damping is None and opts.weights is None
    assert opts.adaptation.modification == "none" and not opts.adaptation.given
    assert opts.cancellation.mode == "full" and not opts.cancellation.given


def test_option_errors_carry_file_key_and_line():
    p = load(BASE)
    c = p.options.gains.get("c")
    assert c.origin.line() == 19
    err = c.error("too large", "[1]")
    assert isinstance(err, DesignError)
    assert str(err) == "p.yaml:19: design.gains.c[1] (line 19): too large"
    # a defaulted block points at the design: line
    err = p.options.adaptation.error("no")
    assert str(err) == "p.yaml:16: design.adaptation (line 16): no"
    assert p.options.error("Q", "x").problems[0].line == 16


def test_plant_has_no_yaml_tree():
    p = load(BASE)
    names = {f.name for f in dataclasses.fields(p)}
    assert not names & {"design_node", "root"}
    assert p.line("design.gains.gamma") == 20 and p.line("dynamics.x2") == 14


def test_gains_report_defaults():
    p = load(edit(BASE, "    c: [2, 2]\n", ""))
    d = design(p)
    by_name = {g.name: g for g in d.gains}
    assert by_name["c1"].defaulted and by_name["c2"].defaulted
    assert by_name["c1"].default == 2
    assert not by_name["gamma"].defaulted


def test_design_accepts_explicit_options():
    p = load(BASE)
    opts = dataclasses.replace(p.options, gains=o.Gains(origin=p.options.gains.origin))
    d = design(p, opts)
    assert all(g.defaulted for g in d.gains)


# -- existing keys: refusals located at the key ----------------------------------------------
@pytest.mark.parametrize("edit_from, edit_to, path, fragment", [
    ("    c: [2, 2]", "    c: [2, -1]  #!", "design.gains.c[1]", "gain c must be positive"),
    ("    c: [2, 2]", "    c: [[1, 0], [0, 1]]  #!", "design.gains.c", "one value per step"),
    ("    gamma: 1.0", "    gamma: abc  #!", "design.gains.gamma", "not declared"),
    ("    gamma: 1.0", "    gamma: [[1, 2], [2]]  #!", "design.gains.gamma[1]", "square matrix"),
])
def test_gain_refusals(tmp_path, edit_from, edit_to, path, fragment):
    text = edit(BASE, edit_from, edit_to)
    # list items sit on the key's line here (flow style)
    refuse(tmp_path, text, path, fragment)


def test_gain_size_is_checked_by_the_design_at_the_key():
    p = load(edit(BASE, "    c: [2, 2]", "    c: [2, 2, 2]"))
    with pytest.raises(DesignError, match=r"p.yaml:19: design.gains.c \(line 19\): c needs 2"):
        design(p)


def test_reference_model_and_q(tmp_path):
    p = load(fill(MRAC, "  Q: [3, 4]\n"))
    rm = p.options.reference_model
    assert rm.poles == (-2, -3) and rm.coefficients is None and rm.gain is None
    assert p.options.Q.form == "list" and p.options.Q.value == (3, 4)
    refuse(tmp_path, fill(MRAC, "").replace("[-2, -3]}", "[-2, 3]}  #!"),
           "design.reference_model.poles[1]", "not in the open left half plane")
    refuse(tmp_path, fill(MRAC, "  Q: {a: 1}  #!\n"), "design.Q", "must be a number")
    text = fill(MRAC, "").replace("  reference_model: {poles: [-2, -3]}\n", "")
    with pytest.raises(PlantError, match="needs 'reference_model'"):
        load(text)


def test_expression_options_use_the_allowed_names(tmp_path):
    r = fill(REDESIGN, "  nominal: {control: -2*x1, lyapunov: x1**2}\n")
    p = load(r)
    x1 = p.states[0]
    assert p.options.nominal.control == -2 * x1 and p.options.nominal.lyapunov == x1 ** 2
    bad = fill(REDESIGN, "  nominal:\n    control: -2*x1 - theta  #!\n    lyapunov: x1**2\n")
    refuse(tmp_path, bad, "design.nominal.control", "name 'theta' is not declared")
    robust = REDESIGN.replace("uncertainty: adaptive",
                              "uncertainty: {bound: Abs(x1), mode: sat}  #!")
    refuse(tmp_path, fill(robust, ""), "design.uncertainty.mode",
           "mode must be 'sign' or 'saturation'")


# -- the new keys: parsed, validated, refused until implemented -------------------------------
def test_adaptation_parsed():
    p = load(sf("  adaptation: {modification: sigma, sigma: 0.05}\n"))
    a = p.options.adaptation
    assert a.modification == "sigma" and a.sigma == sp.Rational(1, 20) and a.nu is None
    assert a.given and a.origin.line() == 21
    p = load(sf("  adaptation:\n    modification: e1\n    nu: 1/4\n"))
    assert p.options.adaptation.nu == sp.Rational(1, 4) and p.options.adaptation.epsilon is None
    p = load(sf("  adaptation: {modification: e1, nu: 1, epsilon: 0.05}\n"))
    assert p.options.adaptation.epsilon == sp.Rational(1, 20)
    p = load(sf("  adaptation: {modification: projection}\n"))   # theta has bounds in BASE
    assert p.options.adaptation.modification == "projection"
    p = load(sf("  adaptation: {modification: none}\n"))
    assert p.options.adaptation.is_default


@pytest.mark.parametrize("extra, path, fragment", [
    ("  adaptation: {modification: leak}  #!\n", "design.adaptation.modification",
     "modification must be one of none, sigma, e1, projection"),
    ("  adaptation: {modification: sigma}  #!\n", "design.adaptation.sigma", "missing key"),
    ("  adaptation: {modification: sigma, sigma: -1}  #!\n", "design.adaptation.sigma",
     "sigma must be positive"),
    ("  adaptation: {modification: sigma, sigma: 1, nu: 1}  #!\n", "design.adaptation.nu",
     "nu belongs to modification: e1"),
    ("  adaptation: {modification: e1, nu: 0}  #!\n", "design.adaptation.nu",
     "nu must be positive"),
    ("  adaptation: {modification: e1, nu: 1, epsilon: -0.1}  #!\n",
     "design.adaptation.epsilon", "epsilon must be positive"),
    ("  adaptation: {modification: sigma, sigma: 1, epsilon: 0.1}  #!\n",
     "design.adaptation.epsilon", "epsilon belongs to modification: e1"),
    ("  adaptation: {modification: sigma, sigma: 1, rho: 1}  #!\n", "design.adaptation.rho",
     "unknown key 'rho'"),
    ("  adaptation: sigma  #!\n", "design.adaptation", "expected a mapping"),
    ("  damping: 0  #!\n", "design.damping", "damping must be positive"),
    ("  damping: [1, 2, 3]  #!\n", "design.damping", "damping needs 2 values"),
    ("  damping: {a: 1}  #!\n", "design.damping", "a number or a list of 2"),
    ("  weights: [1, 2]  #!\n", "design.weights", "weights needs 1 values"),
    ("  weights: [-1]  #!\n", "design.weights[0]", "weight must be positive"),
    ("  weights: 2  #!\n", "design.weights", "expected a list"),
])
def test_new_keys_validated(tmp_path, extra, path, fragment):
    refuse(tmp_path, sf(extra), path, fragment)


def test_projection_needs_bounds_on_every_unknown(tmp_path):
    text = edit(sf("  adaptation: {modification: projection}  #!\n"), "    bounds: [0, 5]\n", "")
    refuse(tmp_path, text, "design.adaptation.modification",
           "projection needs bounds on every unknown parameter; give parameters.theta.bounds")


def test_damping_and_weights_parsed():
    p = load(sf("  damping: 0.5\n  weights: [4]\n"))
    assert p.options.damping.values == (sp.Rational(1, 2),) * 2 and p.options.damping.uniform
    assert p.options.weights.values == (4,)
    p = load(sf("  damping: [1, 2]\n"))
    assert p.options.damping.values == (1, 2) and not p.options.damping.uniform


def test_new_keys_only_where_the_method_takes_them(tmp_path):
    refuse(tmp_path, fill(MRAC, "  damping: 1  #!\n"), "design.damping", "unknown key")
    text = MECH.replace("    Kd: [5, 5]\n",
                        "    Kd: [5, 5]\n  adaptation: {modification: none}  #!\n")
    refuse(tmp_path, text, "design.adaptation", "unknown key")
    robust = REDESIGN.replace("uncertainty: adaptive", "uncertainty: {bound: 1, mode: sign}")
    refuse(tmp_path, fill(robust, "  adaptation: {modification: sigma, sigma: 1}  #!\n"),
           "design.adaptation", "the robust modes estimate nothing")


@pytest.mark.parametrize("text, path, fragment", [
    (fill(MRAC, "  cancellation: selective\n"), "design.cancellation",
     "cancellation 'selective' is not available for method mrac"),
])
def test_non_default_values_refused_until_implemented(text, path, fragment):
    p = load(text)
    with pytest.raises(DesignError) as info:
        design(p)
    prob = info.value.problems[0]
    assert prob.path == path and fragment in prob.message and prob.line is not None
    assert prob.line == p.line(path)


@pytest.mark.parametrize("text, gain", [
    (sf("  adaptation: {modification: sigma, sigma: 0.1}\n"), "sigma"),
    (sf("  damping: 1\n"), "kappa2"),
    (fill(MRAC, "  adaptation: {modification: e1, nu: 1}\n"), "nu"),
    (fill(REDESIGN, "  adaptation: {modification: sigma, sigma: 1}\n"), "sigma"),
])
def test_implemented_values_of_new_keys_are_designed(text, gain):
    d = design(load(text))
    assert gain in [g.name for g in d.gains]


def test_default_values_of_new_keys_are_accepted():
    p = load(sf("  adaptation: {modification: none}\n"))
    assert design(p).method == "tuning_functions"


# -- records crossing layers are typed ------------------------------------------------------------
def test_error_signal_and_implicit_rates_are_explicit_fields(example_design):
    from lyapgen.design.result import ImplicitRates
    mrac = example_design("mrac_second_order")
    assert mrac.error == mrac.quantities["e"] and len(mrac.error) == 2
    pd = example_design("arm2_pd")
    assert pd.error and all(isinstance(e, ImplicitRates) for e in pd.proof_plan.implicit)
    entry = pd.proof_plan.implicit[0]
    assert len(entry.rates) == len(entry.rhs) == len(entry.multiplier) == entry.matrix.rows
    assert example_design("chain3").error == ()
