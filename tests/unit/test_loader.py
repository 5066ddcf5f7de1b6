"""The plant loader (docs/plant-file.md §1): every refusal names the file, the YAML path and
the line.

Each bad plant is the valid BASE with one edit; the edited line carries a ``#!`` marker and
the test checks that the message points at exactly that line.
"""
from __future__ import annotations

import time

import pytest
import sympy as sp

from lyapgen.errors import LyapgenError, PlantError
from lyapgen.plant import load_plant, plant_from_text

BASE = """\
name: chain2
description: a test plant
states: [x1, x2]
inputs: [u]
parameters:
  theta:
    unknown: true
    nominal: 0.5
    sign: positive
    bounds: [0, 5]
  m: 2.0
dynamics:
  x1: x2 + theta*x1**2
  x2: m*u
output: x1
design:
  method: tuning_functions
  gains:
    c: [2, 2]
    gamma: 1.0
simulation:
  parameters: {theta: 0.7}
  x0: [0.5, 0]
  t_final: 20
  reference: sin(t)
"""

MECH = """\
name: arm
coordinates: [q1, q2]
inputs: [tau1, tau2]
parameters:
  m1: 1.0
  l1: 0.5
  g: 9.81
kinetic_energy: 0.5*m1*l1**2*q1_dot**2 + 0.5*q2_dot**2
potential_energy: m1*g*l1*(1 - cos(q1))
design:
  method: robot_pd
  gains:
    Kp: [10, 10]
    Kd: [5, 5]
simulation:
  x0: [0.1, 0, 0, 0]
  t_final: 5
  reference: {q1: sin(t), q2: 0.5*cos(t)}
"""


def edit(base: str, old: str, new: str) -> str:
    assert base.count(old) == 1, f"{old!r} must occur once in the base text"
    return base.replace(old, new)


def marked_line(text: str) -> int:
    lines = [i + 1 for i, line in enumerate(text.splitlines()) if "#!" in line]
    assert len(lines) == 1, "mark exactly one line with #!"
    return lines[0]


def refuse(tmp_path, text: str, path: str, fragment: str, line: int | None = None) -> str:
    """Load ``text`` from a file; check the refusal's file, line, YAML path and message."""
    f = tmp_path / "plant.yaml"
    f.write_text(text)
    with pytest.raises(PlantError) as info:
        load_plant(f)
    msg = str(info.value)
    if line is None:
        line = marked_line(text)
    prefix = f"{f}:{line}: {path} (line {line}): " if path else f"{f}:{line}: "
    assert any(m.startswith(prefix) and fragment in m for m in msg.splitlines()), \
        f"expected a line starting {prefix!r} containing {fragment!r}, got:\n{msg}"
    assert isinstance(info.value, (LyapgenError, ValueError))
    return msg


# -- the valid plants ------------------------------------------------------------------------
def test_base_loads(tmp_path):
    f = tmp_path / "plant.yaml"
    f.write_text(BASE)
    p = load_plant(f)
    x1, x2, u = p.states + p.inputs
    theta = p.parameter("theta").symbol
    assert p.name == "chain2" and p.method == "tuning_functions" and p.file == str(f)
    assert [s.name for s in p.states] == ["x1", "x2"] and p.output == x1
    assert p.dynamics == (x2 + theta * x1**2, 2 * u)      # known m replaced by its value
    assert p.unknowns == (theta,) and theta.is_positive
    assert p.parameter("theta").bounds == (0, 5)
    assert p.parameter("theta").nominal == sp.Rational(1, 2)
    assert p.simulation.parameters == {theta: sp.Rational(7, 10)}
    assert p.simulation.x0 == (sp.Rational(1, 2), 0) and p.simulation.t_final == 20
    assert p.simulation.reference == sp.sin(p.t)
    assert p.line("dynamics.x1") == 13
    import hashlib
    assert p.sha256 == hashlib.sha256(BASE.encode()).hexdigest()


def test_plant_from_text_matches_load_plant(tmp_path):
    f = tmp_path / "plant.yaml"
    f.write_text(BASE)
    assert plant_from_text(BASE).dynamics == load_plant(f).dynamics


def test_yaml_strings_that_are_numbers_work():
    """PyYAML reads 1e-3 (no dot) and 1.0e3 (no exponent sign) as strings."""
    text = edit(BASE, "gamma: 1.0", "gamma: 1e-3")
    text = edit(text, "nominal: 0.5", "nominal: 5e-1")
    text = edit(text, "m: 2.0", "m: 2.0e0")
    text = edit(text, "t_final: 20", "t_final: 2E1")
    p = plant_from_text(text)
    assert p.parameter("theta").nominal == sp.Rational(1, 2)
    assert p.dynamics[1] == 2 * p.inputs[0]
    assert p.simulation.t_final == 20
    gamma = p.options.gains.get("gamma")
    assert gamma.form == "scalar" and gamma.value == sp.Rational(1, 1000)


def test_known_parameter_forms():
    text = edit(BASE, "  m: 2.0", "  m: {value: 2}")
    assert not plant_from_text(text).parameter("m").unknown
    text = edit(BASE, "  m: 2.0", "  m: {unknown: false, value: 1/2}")
    assert plant_from_text(text).parameter("m").value == sp.Rational(1, 2)
    text = edit(BASE, "  m: 2.0", "  m: sqrt(2)")
    assert plant_from_text(text).parameter("m").value == sp.sqrt(2)


def test_yaml_booleans_and_optional_blocks():
    text = edit(BASE, "unknown: true", "unknown: yes")
    assert plant_from_text(text).parameter("theta").unknown
    text = edit(BASE, "description: a test plant", "description:")
    assert plant_from_text(text).description == ""
    text = BASE.split("simulation:")[0]
    assert plant_from_text(text).simulation is None


def test_mechanical_plant_loads():
    p = plant_from_text(MECH)
    assert p.kind == "mechanical"
    assert [s.name for s in p.states] == ["q1", "q2", "q1_dot", "q2_dot"]
    assert p.dynamics is None and p.kinetic_energy.has(p.velocities[0])
    assert len(p.simulation.reference) == 2


def test_inertia_matrix_form():
    text = edit(MECH, "kinetic_energy: 0.5*m1*l1**2*q1_dot**2 + 0.5*q2_dot**2",
                "inertia_matrix: [[m1*l1**2, cos(q2)], [cos(q2), 1]]")
    p = plant_from_text(text)
    assert p.inertia_matrix.shape == (2, 2) and p.inertia_matrix[0, 0] == sp.Rational(1, 4)


# -- invalid YAML, file problems ----------------------------------------------------------------
@pytest.mark.parametrize("old, new, fragment", [
    ("output: x1", "output: x1: x2  #!", "mapping values are not allowed"),
    ("states: [x1, x2]", "states: [x1, x2]\n\tinputs: [u]  #!", "not valid YAML"),
    ("  x2: m*u", "  x2: m*u\n  x2: u  #!", "duplicate key 'x2' (first given on line 14)"),
    ("name: chain2", "name: chain2\nname: other  #!", "duplicate key 'name'"),
    ("design:", "base: &b {method: backstepping}\nextra:\n  <<: *b  #!\ndesign:", "merge keys"),
])
def test_invalid_yaml_has_a_line(tmp_path, old, new, fragment):
    text = edit(BASE, old, new)
    path = "name" if "name: other" in new else "dynamics.x2" if "x2: u  #!" in new else \
        "extra" if "<<" in new else ""
    refuse(tmp_path, text, path, fragment)


def test_unclosed_flow_names_both_lines(tmp_path):
    text = edit(BASE, "  x2: m*u", "  x2: [m*u")
    refuse(tmp_path, text, "", "not valid YAML: expected ',' or ']', but got ':' "
                               "(while parsing a flow sequence on line 14)", line=15)


def test_missing_file_not_utf8_empty_directory(tmp_path):
    with pytest.raises(PlantError, match=r"cannot read the plant file"):
        load_plant(tmp_path / "nope.yaml")
    f = tmp_path / "bin.yaml"
    f.write_bytes(b"name: \xff\xfe\n")
    with pytest.raises(PlantError, match=r"not UTF-8"):
        load_plant(f)
    f = tmp_path / "empty.yaml"
    f.write_text("# nothing\n")
    with pytest.raises(PlantError, match=r"empty.yaml:1: the file is empty"):
        load_plant(f)
    with pytest.raises(PlantError, match=r"is a directory"):
        load_plant(tmp_path)
    with pytest.raises(PlantError, match=r"expected a mapping of plant keys"):
        plant_from_text("- just\n- a list\n")


# -- unknown keys (with hints) and missing keys ----------------------------------------------------
@pytest.mark.parametrize("old, new, path, fragment", [
    ("dynamics:", "dynamcs:  #!", "dynamcs", "unknown key 'dynamcs'; did you mean 'dynamics'?"),
    ("  gains:", "  gain:  #!", "design.gain", "did you mean 'gains'?"),
    ("    nominal: 0.5", "    nominl: 0.5  #!", "parameters.theta.nominl",
     "did you mean 'nominal'?"),
    ("  t_final: 20", "  t_fnal: 20  #!", "simulation.t_fnal", "did you mean 't_final'?"),
    ("    gamma: 1.0", "    gama: 1.0  #!", "design.gains.gama", "did you mean 'gamma'?"),
    ("  x2: m*u", "  x2: m*u\n  x3: u  #!", "dynamics.x3",
     "unknown key 'x3'; allowed here: x1, x2"),
    ("  method: tuning_functions", "  method: tuning_function  #!", "design.method",
     "unknown method 'tuning_function'; did you mean 'tuning_functions'?"),
    ("  method: tuning_functions", "  method: tuning_functions\n  Q: 1  #!", "design.Q",
     "unknown key 'Q'"),
    ("  reference: sin(t)", "  reference: sin(t)\n  plot: yes  #!", "simulation.plot",
     "allowed here: parameters, x0, xi0, t_final, reference, disturbance"),
    ("  parameters: {theta: 0.7}", "  parameters: {thetа: 0.7}  #!", "simulation.parameters.thetа",
     "did you mean 'theta'?"),
])
def test_unknown_keys_with_hint(tmp_path, old, new, path, fragment):
    refuse(tmp_path, edit(BASE, old, new), path, fragment)


@pytest.mark.parametrize("drop, path, line", [
    ("design:\n  method: tuning_functions\n  gains:\n    c: [2, 2]\n    gamma: 1.0\n", "design", 1),
    ("name: chain2\n", "name", 1),
    ("inputs: [u]\n", "inputs", 1),
    ("  method: tuning_functions\n", "design.method", 16),
    ("  x2: m*u\n", "dynamics.x2", 12),
    ("  x0: [0.5, 0]\n", "simulation.x0", 21),
    ("  t_final: 20\n", "simulation.t_final", 21),
    ("dynamics:\n  x1: x2 + theta*x1**2\n  x2: m*u\n", "dynamics", 1),
    ("  m: 2.0\n", "dynamics.x2", 13),   # m is now undeclared
])
def test_missing_keys(tmp_path, drop, path, line):
    text = edit(BASE, drop, "")
    fragment = "is not declared" if path == "dynamics.x2" and "m:" in drop else "missing key"
    refuse(tmp_path, text, path, fragment, line=line)


def test_all_unknown_keys_reported_at_once(tmp_path):
    text = edit(BASE, "output: x1", "outptu: x1")
    text = edit(text, "description: a test plant", "desc: a test plant")
    f = tmp_path / "plant.yaml"
    f.write_text(text)
    with pytest.raises(PlantError) as info:
        load_plant(f)
    assert len(info.value.problems) == 2
    assert [p.line for p in info.value.problems] == [2, 15]


# -- names: undeclared, duplicate, reserved -------------------------------------------------------
@pytest.mark.parametrize("old, new, path, fragment", [
    ("  x1: x2 + theta*x1**2", "  x1: x2 + y*x1  #!", "dynamics.x1",
     "name 'y' is not declared (declare it under states, inputs or parameters)"),
    ("  x1: x2 + theta*x1**2", "  x1: x2 + t  #!", "dynamics.x1",
     "name 't' cannot be used here: t may appear only in simulation.reference"),
    ("  x1: x2 + theta*x1**2", "  x1: x2 + __import__('os').system('true')  #!", "dynamics.x1",
     "only calls of the functions sin, cos"),
    ("  x1: x2 + theta*x1**2", "  x1: x2 + eval('1')  #!", "dynamics.x1",
     "function 'eval' is not allowed"),
    ("  x1: x2 + theta*x1**2", "  x1: x2.real  #!", "dynamics.x1", "attribute access"),
    ("  x1: x2 + theta*x1**2", "  x1: x1**999999999  #!", "dynamics.x1", "too large"),
    ("  x1: x2 + theta*x1**2", "  x1: [x2]  #!", "dynamics.x1", "expected an expression"),
    ("  x1: x2 + theta*x1**2", "  x1: true  #!", "dynamics.x1", "boolean"),
    ("  x1: x2 + theta*x1**2", "  x1:  #!", "dynamics.x1", "null"),
    ("  reference: sin(t)", "  reference: sin(x1*t)  #!", "simulation.reference",
     "name 'x1' is not declared (a reference may use only t)"),
    ("  reference: sin(t)", "  reference: {x1: sin(t)}  #!", "simulation.reference",
     "expected one expression in t"),
    ("  reference: sin(t)", "  reference: sin(t)\n  disturbance: u*t  #!", "simulation.disturbance",
     "name 'u' is not declared (a disturbance may use the states and t)"),
    ("states: [x1, x2]", "states: [x1, x1]  #!", "states[1]", "name 'x1' is declared twice"),
    ("inputs: [u]", "inputs: [x2]  #!", "inputs[0]",
     "name 'x2' is declared twice (also at states[1])"),
    ("  m: 2.0", "  x1: 2.0  #!", "parameters.x1", "name 'x1' is declared twice"),
    ("states: [x1, x2]", "states: [x1, sin]  #!", "states[1]", "name 'sin' is reserved"),
    ("states: [x1, x2]", "states: [x1, pi]  #!", "states[1]", "name 'pi' is reserved"),
    ("states: [x1, x2]", "states: [x1, t]  #!", "states[1]", "name 't' is reserved"),
    ("states: [x1, x2]", "states: [x1, lambda]  #!", "states[1]", "Python or C keyword"),
    ("states: [x1, x2]", "states: [x1, double]  #!", "states[1]", "Python or C keyword"),
    ("states: [x1, x2]", "states: [x1, x_]  #!", "states[1]",
     "reserved for lyapgen's intermediate"),
    ("states: [x1, x2]", "states: [x1, lg_x]  #!", "states[1]",
     "reserved for lyapgen's intermediate"),
    ("states: [x1, x2]", "states: [x1, yr_d1]  #!", "states[1]", "name 'yr_d1' is reserved"),
    ("states: [x1, x2]", "states: [x1, theta_hat]  #!", "states[1]",
     "name the parameter estimates"),
    ("states: [x1, x2]", "states: [x1, c2]  #!", "states[1]", "has a gain 'c'"),
    ("  m: 2.0", "  gamma: 2.0  #!", "parameters.gamma", "has a gain 'gamma'"),
    ("states: [x1, x2]", "states: [x1, 2x]  #!", "states[1]", "must be identifiers"),
    ("states: [x1, x2]", "states: [x1, on]  #!", "states[1]", "YAML read this one as the boolean"),
    ("states: [x1, x2]", "states: [x1, " + "x" * 70 + "]  #!", "states[1]", "limit 64"),
    ("states: [x1, x2]", "states: []  #!", "states", "no states declared: the list is empty"),
    ("name: chain2", "name: ../evil  #!", "name", "must be a Python identifier"),
    ("name: chain2", "name: class  #!", "name", "must be a Python identifier"),
    ("name: chain2", "name: numpy  #!", "name", "shadows the Python module 'numpy'"),
    ("name: chain2", "name: os  #!", "name", "shadows the Python module 'os'"),
    ("name: chain2", "name: 12  #!", "name", "got the number 12"),
])
def test_names(tmp_path, old, new, path, fragment):
    refuse(tmp_path, edit(BASE, old, new), path, fragment)


# -- wrong types --------------------------------------------------------------------------------
@pytest.mark.parametrize("old, new, path, fragment", [
    ("states: [x1, x2]", "states: x1  #!", "states",
     "expected a list of state names, got the text 'x1'"),
    ("dynamics:\n  x1: x2 + theta*x1**2\n  x2: m*u", "dynamics: [x2, u]  #!", "dynamics",
     "expected a mapping: one expression per state, got a list"),
    ("output: x1", "output: 3  #!", "output",
     "output must be one of the states (x1, x2), got the number 3"),
    ("output: x1", "output: u  #!", "output", "output must be one of the states"),
    ("description: a test plant", "description: [a]  #!", "description",
     "description must be text"),
    ("  method: tuning_functions", "  method: [a]  #!", "design.method", "got a list"),
    ("design:\n  method: tuning_functions\n  gains:\n    c: [2, 2]\n    gamma: 1.0",
     "design: backstepping  #!", "design", "expected a mapping with at least 'method'"),
    ("    unknown: true", "    unknown: maybe  #!", "parameters.theta.unknown",
     "unknown must be true or false, got the text 'maybe'"),
    ("  t_final: 20", "  t_final: true  #!", "simulation.t_final",
     "expected a number, got the boolean True"),
    ("  t_final: 20", "  t_final: ten  #!", "simulation.t_final", "name 'ten' is not declared"),
    ("  x0: [0.5, 0]", "  x0: [0.5, no]  #!", "simulation.x0[1]", "boolean"),
    ("  x0: [0.5, 0]", "  x0: [0.5, [0]]  #!", "simulation.x0[1]", "got a list"),
    ("  x0: [0.5, 0]", "  x0: 0.5  #!", "simulation.x0", "expected a list of initial states"),
    ("  x0: [0.5, 0]", "  x0: [0.5, 0]\n  xi0: 3  #!", "simulation.xi0", "expected a list or null"),
    ("  t_final: 20", "  t_final: !!python/object/apply:os.system ['true']  #!",
     "simulation.t_final",
     "YAML tag"),
    ("  t_final: 20", "  t_final: !!python/name:os.system  #!", "simulation.t_final", "YAML tag"),
    ("  t_final: 20", "  t_final: !custom 20  #!", "simulation.t_final", "YAML tag '!custom'"),
    ("  t_final: 20", "  t_final: !!binary aGVsbG8=  #!", "simulation.t_final", "YAML tag"),
    ("  cancellation: full", None, None, None),
])
def test_wrong_types(tmp_path, old, new, path, fragment):
    if new is None:
        text = edit(BASE, "  method: tuning_functions",
                    "  method: tuning_functions\n  cancellation: some  #!")
        refuse(tmp_path, text, "design.cancellation", "cancellation must be 'full' or 'selective'")
        return
    refuse(tmp_path, edit(BASE, old, new), path, fragment)


# -- parameter blocks ------------------------------------------------------------------------------
@pytest.mark.parametrize("old, new, path, fragment", [
    ("    bounds: [0, 5]", "    bounds: [5, 0]  #!", "parameters.theta.bounds", "lower < upper"),
    ("    bounds: [0, 5]", "    bounds: [1]  #!", "parameters.theta.bounds",
     "bounds must be [lower, upper]"),
    ("    bounds: [0, 5]", "    bounds: 5  #!", "parameters.theta.bounds",
     "expected a list [lower, upper]"),
    ("    bounds: [0, 5]", "    bounds: [-5, -1]  #!", "parameters.theta.bounds",
     "contradict sign: positive"),
    ("    bounds: [0, 5]", "    bounds: [0, x1]  #!", "parameters.theta.bounds[1]", "not declared"),
    ("    sign: positive", "    sign: up  #!", "parameters.theta.sign",
     "sign must be 'positive' or 'negative'"),
    ("    nominal: 0.5", "    nominal: -0.5  #!", "parameters.theta.nominal",
     "contradicts sign: positive"),
    ("    nominal: 0.5", "    nominal: abc  #!", "parameters.theta.nominal",
     "name 'abc' is not declared"),
    ("    nominal: 0.5", "    nominal: 0.5\n    value: 1  #!", "parameters.theta.value",
     "an unknown parameter has no 'value'"),
    ("  m: 2.0", "  m: {unknown: false, value: 2, nominal: 1}  #!", "parameters.m.nominal",
     "'nominal' is for unknown parameters"),
    ("  m: 2.0", "  m: {unknown: false}  #!", "parameters.m.value", "missing key 'value'"),
    ("  m: 2.0", "  m:  #!", "parameters.m",
     "parameter m: a number (a known constant) or a mapping"),
    ("  m: 2.0", "  m: [2]  #!", "parameters.m", "got a list"),
    ("  m: 2.0", "  m: 2*x1  #!", "parameters.m", "name 'x1' is not declared"),
    ("  m: 2.0", "  m: {value: 2, colour: red}  #!", "parameters.m.colour",
     "allowed here: unknown"),
    ("parameters:\n  theta:\n    unknown: true\n    nominal: 0.5\n    sign: positive\n"
     "    bounds: [0, 5]\n  m: 2.0", "parameters: [theta, m]  #!", "parameters",
     "expected a mapping of parameter names"),
])
def test_parameter_blocks(tmp_path, old, new, path, fragment):
    refuse(tmp_path, edit(BASE, old, new), path, fragment)


def test_nominal_outside_bounds(tmp_path):
    text = edit(BASE, "    nominal: 0.5", "    nominal: 0.5  #!")
    text = edit(text, "    bounds: [0, 5]", "    bounds: [1, 5]")
    refuse(tmp_path, text, "parameters.theta.nominal", "lies outside the bounds")


# -- the simulation block --------------------------------------------------------------------------
@pytest.mark.parametrize("old, new, path, fragment", [
    ("  x0: [0.5, 0]", "  x0: [0.5, 0, 0]  #!", "simulation.x0",
     "x0 needs 2 values (one per state x1, x2), got 3"),
    ("  t_final: 20", "  t_final: -1  #!", "simulation.t_final", "t_final must be positive"),
    ("  t_final: 20", "  t_final: 1e9  #!", "simulation.t_final", "absurdly long"),
    ("  parameters: {theta: 0.7}", "  parameters: {theta: -0.7}  #!", "simulation.parameters.theta",
     "contradicts the declared sign of theta"),
    ("  parameters: {theta: 0.7}", "  parameters: {theta: 7}  #!", "simulation.parameters.theta",
     "lies outside its declared bounds [0, 5]"),
    ("  parameters: {theta: 0.7}", "  parameters: {m: 3}  #!", "simulation.parameters.m",
     "'m' is a known parameter"),
    ("  parameters: {theta: 0.7}", "  parameters: {phi: 3}  #!", "simulation.parameters.phi",
     "unknown key 'phi'"),
    ("  parameters: {theta: 0.7}", "  parameters: {theta: yes}  #!", "simulation.parameters.theta",
     "boolean"),
    ("  parameters: {theta: 0.7}", "  parameters: 0.7  #!", "simulation.parameters",
     "expected a mapping of unknown parameter names"),
    ("simulation:", "simulation: 3  #!\nold_simulation:", "simulation", "expected a mapping"),
    ("  reference: sin(t)", "  reference: log(t - t)  #!", "simulation.reference", "infinite"),
])
def test_simulation_block(tmp_path, old, new, path, fragment):
    text = edit(BASE, old, new)
    if "old_simulation" in text:
        text = text.split("old_simulation:")[0]
    refuse(tmp_path, text, path, fragment)


# -- gains -----------------------------------------------------------------------------------------
@pytest.mark.parametrize("old, new, path, fragment", [
    ("    c: [2, 2]", "    c: [2, -1]  #!", "design.gains.c[1]", "gain c must be positive, got -1"),
    ("    c: [2, 2]", "    c: 0  #!", "design.gains.c", "gain c must be positive, got 0"),
    ("    c: [2, 2]", "    c: [[2, 0], [0, 2]]  #!", "design.gains.c", "one value per step"),
    ("    c: [2, 2]", "    c: []  #!", "design.gains.c", "empty list"),
    ("    c: [2, 2]", "    c: [2, x1]  #!", "design.gains.c[1]", "name 'x1' is not declared"),
    ("    gamma: 1.0", "    gamma: true  #!", "design.gains.gamma", "got the boolean True"),
    ("    gamma: 1.0", "    gamma: {a: 1}  #!", "design.gains.gamma", "got a mapping"),
    ("    gamma: 1.0", "    gamma: [[1, 0], [0]]  #!", "design.gains.gamma[1]", "square matrix"),
    ("    gamma: 1.0", "    gamma: [[1, 0], 2]  #!", "design.gains.gamma",
     "mixes numbers and rows"),
    ("    gamma: 1.0", "    gamma: [[-1]]  #!", "design.gains.gamma[0][0]", "positive definite"),
    ("    gamma: 1.0", "    gamma: 1.0\n    Kp: 3  #!", "design.gains.Kp",
     "allowed here: c, gamma"),
    ("  gains:", "  gains: 3  #!\n  old_gains:", "design.gains",
     "expected a mapping of gain names"),
])
def test_gains(tmp_path, old, new, path, fragment):
    text = edit(BASE, old, new)
    if "old_gains" in text:
        text = text.replace("  old_gains:\n    c: [2, 2]\n    gamma: 1.0\n", "")
    refuse(tmp_path, text, path, fragment)


def test_gains_in_yaml_string_form_and_matrix():
    text = edit(BASE, "    gamma: 1.0", "    gamma: [[1e-1, 0], [0, 2]]")
    plant_from_text(text)


# -- mechanical plants --------------------------------------------------------------------------
@pytest.mark.parametrize("old, new, path, fragment", [
    ("coordinates: [q1, q2]", "coordinates: [q1, q2]\nstates: [q1]  #!", "states",
     "takes a mechanical plant"),
    ("potential_energy: m1*g*l1*(1 - cos(q1))\n", "", "potential_energy", "missing key"),
    ("kinetic_energy: 0.5*m1*l1**2*q1_dot**2 + 0.5*q2_dot**2\n", "", "", None),
    ("inputs: [tau1, tau2]", "inputs: [tau1]  #!", "inputs",
     "one generalised force per coordinate"),
    ("potential_energy: m1*g*l1*(1 - cos(q1))", "potential_energy: q1_dot**2  #!",
     "potential_energy",
     "name 'q1_dot' cannot be used here"),
    ("potential_energy: m1*g*l1*(1 - cos(q1))", "potential_energy: tau1*q1  #!", "potential_energy",
     "cannot depend on the inputs"),
    ("kinetic_energy: 0.5*m1*l1**2*q1_dot**2 + 0.5*q2_dot**2",
     "kinetic_energy: 0.5*q1_dot**2\ninertia_matrix: [[1, 0], [0, 1]]  #!", "inertia_matrix",
     "either 'kinetic_energy' or 'inertia_matrix'"),
    ("kinetic_energy: 0.5*m1*l1**2*q1_dot**2 + 0.5*q2_dot**2",
     "inertia_matrix: [[1, q2], [0, 1]]  #!", "inertia_matrix[0][1]", "must be symmetric"),
    ("kinetic_energy: 0.5*m1*l1**2*q1_dot**2 + 0.5*q2_dot**2",
     "inertia_matrix: [[1, 0]]  #!", "inertia_matrix", "needs 2 rows"),
    ("kinetic_energy: 0.5*m1*l1**2*q1_dot**2 + 0.5*q2_dot**2",
     "inertia_matrix: [[1, 0], [0, q1_dot]]  #!", "inertia_matrix[1][1]", "not on the velocities"),
    ("coordinates: [q1, q2]", "coordinates: [q1, q2]\noutput: q1  #!", "output",
     "mechanical plants track every coordinate"),
    ("  reference: {q1: sin(t), q2: 0.5*cos(t)}", "  reference: {q1: sin(t)}  #!",
     "simulation.reference.q2", "missing key 'q2'"),
    ("  x0: [0.1, 0, 0, 0]", "  x0: [0.1, 0]  #!", "simulation.x0", "x0 needs 4 values"),
    ("inputs: [tau1, tau2]", "inputs: [tau1, q1_dot]  #!", "inputs[1]", "declared twice"),
    ("inputs: [tau1, tau2]", "inputs: [tau1, q1_d]  #!", "inputs[1]", "reference of a coordinate"),
    ("  g: 9.81", "  Kp: 9.81  #!", "parameters.Kp", "has a gain 'Kp'"),
])
def test_mechanical(tmp_path, old, new, path, fragment):
    text = edit(MECH, old, new)
    if fragment is None:
        refuse(tmp_path, text, "", "needs 'kinetic_energy' or 'inertia_matrix'", line=1)
        return
    if fragment == "missing key":
        refuse(tmp_path, text, path, fragment, line=1)
        return
    refuse(tmp_path, text, path, fragment)


def test_mechanical_keys_refused_for_state_plants(tmp_path):
    text = edit(BASE, "output: x1", "output: x1\ncoordinates: [q1]  #!")
    refuse(tmp_path, text, "coordinates", "belongs to mechanical plants")


# -- absurd sizes: refused quickly ----------------------------------------------------------------
def _fast_refusal(tmp_path, text, fragment, budget=10.0):
    """The loader refuses the file by its guard (the message names it), before any
    expansion: a generous CPU-time bound (not wall time, which a loaded machine
    inflates) only catches an exponential blow-up, which would take minutes."""
    f = tmp_path / "plant.yaml"
    f.write_text(text)
    t0 = time.process_time()
    with pytest.raises(PlantError) as info:
        load_plant(f)
    assert time.process_time() - t0 < budget
    assert str(info.value).startswith(str(f)), str(info.value)
    assert fragment in str(info.value), str(info.value)


def test_giant_file(tmp_path):
    _fast_refusal(tmp_path, BASE + "#" * 2_000_000 + "\n", "a plant file may have at most")


def test_billion_laughs(tmp_path):
    lines = ["a0: &a0 [x, x, x, x, x, x, x, x, x, x]"]
    for i in range(1, 9):
        lines.append(f"a{i}: &a{i} [" + ", ".join([f"*a{i - 1}"] * 10) + "]")
    _fast_refusal(tmp_path, "\n".join(lines) + "\n" + BASE, "more than 50000 YAML values")


def test_recursive_alias(tmp_path):
    _fast_refusal(tmp_path, "a: &a [*a]\n" + BASE, "recursive alias")


def test_deep_yaml_nesting(tmp_path):
    _fast_refusal(tmp_path, "a: " + "[" * 100_000 + "]" * 100_000 + "\n" + BASE, "nested more than")
    _fast_refusal(tmp_path, "a:\n  " + "- " * 3000 + "x\n", "nested")
    deep = "".join("  " * i + f"k{i}:\n" for i in range(300)) + "  " * 300 + "v\n"
    _fast_refusal(tmp_path, deep, "nested")


def test_huge_integer_and_expression_in_file(tmp_path):
    _fast_refusal(tmp_path, edit(BASE, "  t_final: 20", "  t_final: " + "9" * 5000), "cannot read")
    _fast_refusal(tmp_path, edit(BASE, "  x2: m*u", "  x2: m*u + (x1 + x2 + 1)**9000"),
                  "too large")
    _fast_refusal(tmp_path, edit(BASE, "  x2: m*u", "  x2: m*u + " + "+".join(["x1"] * 20000)),
                  "characters long")


def test_alias_of_valid_values_is_fine():
    text = edit(BASE, "    c: [2, 2]", "    c: &c [2, 2]")
    text = edit(text, "  x0: [0.5, 0]", "  x0: *c")
    assert plant_from_text(text).simulation.x0 == (2, 2)


def test_block_values_are_located_at_their_key(tmp_path):
    """A refusal of a block (list or mapping written over several lines) points at its key."""
    text = edit(BASE, "  x0: [0.5, 0]", "  x0:  #!\n    - 0.5\n    - 0\n    - 1")
    refuse(tmp_path, text, "simulation.x0", "x0 needs 2 values")
    text = edit(BASE, "states: [x1, x2]", "states:  #!\n  a: x1")
    refuse(tmp_path, text, "states", "expected a list of state names, got a mapping")


def test_random_edits_only_ever_raise_plant_error():
    """Seeded fuzz: a few random character edits of a valid plant give a Plant or a
    PlantError — never a crash with another exception (TypeError, AttributeError, ...)."""
    import random
    rng = random.Random(1)
    alphabet = list("x12u()[]{}:,-'\"!&*#\n .e0") + ["  ", "\n  ", "true", "null", "[]", "{}",
                                                     "- ", "1e5", "x3", "theta"]
    outcomes = {"plant": 0, "refused": 0}
    for base in (BASE, MECH):
        for _ in range(300):
            chars = list(base)
            for _ in range(rng.randint(1, 3)):
                k = rng.randrange(len(chars))
                op = rng.random()
                if op < 0.4:
                    del chars[k]
                elif op < 0.8:
                    chars.insert(k, rng.choice(alphabet))
                else:
                    chars[k] = rng.choice(alphabet)
            try:
                plant_from_text("".join(chars))
                outcomes["plant"] += 1
            except PlantError:
                outcomes["refused"] += 1
    assert outcomes["plant"] > 0 and outcomes["refused"] > 0
