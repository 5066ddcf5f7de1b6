"""Every bundled example against its true plant, with the generated NumPy and C
controllers; a broken controller is caught; a batch equals its members run alone."""
import dataclasses
from pathlib import Path

import numpy as np
import pytest
import sympy as sp

from lyapgen.sim import checks, make_setup, metrics, simulate
from lyapgen.sim.batch import draw_batch
from lyapgen.sim.core import References, TruePlant, generate_controller
from tests.helpers import example_design

ROOT = Path(__file__).resolve().parents[2]
EXAMPLES = sorted((ROOT / "examples").glob("*.yaml"))

# Nominal runs that take tens of seconds here (large robot laws, long transients):
# run with `pytest -m slow`.
HEAVY = {"arm3", "arm2"}


def _design(path):
    return example_design(Path(path).stem)


def _params():
    out = []
    for p in EXAMPLES:
        marks = []
        if p.stem in HEAVY:
            marks.append(pytest.mark.slow)
        out.append(pytest.param(p, id=p.stem, marks=marks))
    return out


def test_examples_were_found():
    assert any(p.stem == "chain3" for p in EXAMPLES)


@pytest.mark.parametrize("path", _params())
def test_example_passes_its_checks_with_numpy_and_c_and_they_agree(path):
    d = _design(path)
    if d.plant.simulation is None:
        pytest.skip("no simulation block")
    runs = {}
    for kind in ("numpy", "c"):
        setup = make_setup(d, kind)
        assert setup.controller.kind == kind
        run = simulate(setup)
        failed = [c.line() for c in checks(run) if not c.passed]
        assert not failed, f"{kind}: " + "; ".join(failed)
        runs[kind] = run
    a, b = runs["numpy"], runs["c"]
    for sig in ("x", "xi", "u", "V"):
        va, vb = getattr(a, sig), getattr(b, sig)
        scale = max(1.0, float(np.max(np.abs(va)))) if va.size else 1.0
        assert np.max(np.abs(va - vb), initial=0.0) <= 1e-6 * scale, sig


def _flip_control_sign(text: str) -> str:
    """Negate the first control output of the generated module (every evaluation path)."""
    assert "\ndef control(x, xi, r, gains=None):" in text, "generated module layout changed"
    assert "\ndef closed_loop(x, xi, r, gains=None):" in text, "generated module layout changed"
    return text + (
        "\n\n_lg_unflipped_control = control\n\n\n"
        "def control(x, xi, r, gains=None):\n"
        "    u = np.array(_lg_unflipped_control(x, xi, r, gains), dtype=float)\n"
        "    u[..., 0] = -u[..., 0]\n"
        "    return u\n"
        "\n\n_lg_unflipped_closed_loop = closed_loop\n\n\n"
        "def closed_loop(x, xi, r, gains=None):\n"
        "    u, xd = _lg_unflipped_closed_loop(x, xi, r, gains)\n"
        "    u = np.array(u, dtype=float)\n"
        "    u[..., 0] = -u[..., 0]\n"
        "    return u, xd\n")


@pytest.mark.parametrize("name", ["lqr_double_integrator", "adaptive2"])
def test_a_controller_with_one_sign_flipped_fails_the_V_check(name):
    d = _design(ROOT / "examples" / f"{name}.yaml")
    good = {c.name: c for c in checks(simulate(make_setup(d, "numpy")))}
    assert good["V non-increasing"].passed
    broken = generate_controller(d, "numpy", edit=_flip_control_sign)
    bad = {c.name: c for c in checks(simulate(make_setup(d, broken)))}
    assert not bad["V non-increasing"].passed, bad["V non-increasing"].line()


def _short(setup, t_final):
    return dataclasses.replace(setup, t_final=t_final)


@pytest.fixture(scope="module")
def chain3_short():
    return _short(make_setup(_design(ROOT / "examples" / "chain3.yaml"), "numpy"), 2.0)


def test_batch_equals_the_members_run_one_by_one():
    s = make_setup(_design(ROOT / "examples" / "adaptive2.yaml"), "numpy")
    x0, theta = draw_batch(s, 3, seed=3, vary_parameters=0.2)
    assert len({tuple(r) for r in theta}) == 3
    batch = simulate(s, x0, theta, method="dopri45", samples=121)
    assert batch.solution.ok
    for i in range(3):
        alone = simulate(s, x0[i], theta[i], method="dopri45", samples=121)
        assert int(alone.solution.steps[0]) == int(batch.solution.steps[i])
        np.testing.assert_allclose(batch.x[i], alone.x[0], rtol=1e-9, atol=1e-9)
        np.testing.assert_allclose(batch.V[i], alone.V[0], rtol=1e-9, atol=1e-12)
        # and a tight solve_ivp reference agrees to the batch tolerance
        ref = simulate(s, x0[i], theta[i], method="solve_ivp", rtol=1e-10, atol=1e-12, samples=121)
        scale = max(1.0, np.max(np.abs(ref.x[0])))
        assert np.max(np.abs(batch.x[i] - ref.x[0])) < 1e-4 * scale
    # the batch metrics are the members' metrics
    m = metrics(batch)
    for i in range(3):
        mi = metrics(batch.member(i))
        assert m.v_rise[i] == mi.v_rise[0] and m.peak_u[i] == mi.peak_u[0]


def test_references_are_the_symbolic_derivatives(chain3_short):
    refs = chain3_short.refs
    t = np.array([0.0, 0.4, 2.0])
    np.testing.assert_allclose(refs(t), np.stack([np.sin(t), np.cos(t), -np.sin(t), -np.cos(t)], 1),
                               atol=1e-15)


def test_the_true_plant_uses_the_simulation_block():
    d = _design(ROOT / "examples" / "redesign_sign.yaml")
    spec = d.plant.simulation
    assert d.uncertain and spec.disturbance is not None
    plant = TruePlant(d)
    rng = np.random.default_rng(0)
    x = rng.normal(size=(5, len(d.states)))
    u = rng.normal(size=(5, len(d.inputs)))
    t = rng.uniform(0, 5, size=5)
    theta = np.tile([float(spec.parameters[p]) for p in d.parameters], (5, 1)) if d.parameters \
        else np.zeros((5, 0))
    got = plant(x, u, theta, t)
    for k in range(5):
        subs = {d.plant.t: t[k]}
        subs.update(dict(zip(d.states, x[k])))
        subs.update(dict(zip(d.inputs, u[k])))
        subs.update(dict(zip(d.parameters, theta[k])))
        delta = spec.disturbance.xreplace(subs)
        expect = [float(sp.sympify(e).xreplace({s: delta for s in d.uncertain}).xreplace(subs))
                  for e in d.plant_rhs]
        np.testing.assert_allclose(got[k], expect, rtol=1e-12, atol=1e-12)
    # References of a regulation design are empty
    assert References(d)(t).shape == (5, len(d.reference))
