"""The generated module's plant_rhs(x, u, theta) and reference(t) against the harness's own
plant and reference (lambdified from the design), for every bundled example."""
from pathlib import Path

import numpy as np
import pytest

import lyapgen
from lyapgen.codegen import generate, load_module
from lyapgen.sim.core import References, TruePlant

ROOT = Path(__file__).resolve().parents[2]
EXAMPLES = sorted(p.stem for p in (ROOT / "examples").glob("*.yaml"))


@pytest.fixture(scope="module")
def modules(tmp_path_factory):
    out = {}
    for name in EXAMPLES:
        d = lyapgen.design(ROOT / "examples" / f"{name}.yaml")
        work = tmp_path_factory.mktemp(name)
        generate(d, work, target="numpy")
        out[name] = (d, load_module(work / f"{name}.py"))
    return out


@pytest.mark.parametrize("name", EXAMPLES)
def test_plant_rhs_equals_the_design_model(name, modules):
    d, mod = modules[name]
    rng = np.random.default_rng(3)
    N = 50
    x = rng.uniform(-1, 1, (N, len(mod.STATES)))
    u = rng.uniform(-1, 1, (N, len(mod.INPUTS)))
    theta = rng.uniform(0.5, 1.5, (N, len(mod.PARAMETERS)))
    if d.uncertain:       # the generated model leaves unknown signals out (delta = 0)
        d = _without_disturbance(d)
    want = TruePlant(d)(x, u, theta, np.zeros(N))
    got = mod.plant_rhs(x, u, theta)
    assert got.shape == (N, len(mod.STATES))
    np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-12)
    one = mod.plant_rhs(x[0], u[0], theta[0])           # one state: the Python-float path
    np.testing.assert_allclose(one, want[0], rtol=1e-12, atol=1e-12)
    grid = mod.plant_rhs(x.reshape(5, 10, -1), u.reshape(5, 10, -1), theta[0])   # broadcasting
    np.testing.assert_allclose(grid.reshape(N, -1), want if theta.shape[1] == 0 else
                               TruePlant(d)(x, u, np.broadcast_to(theta[0], theta.shape),
                                            np.zeros(N)), rtol=1e-12, atol=1e-12)


def _without_disturbance(d):
    import dataclasses
    spec = dataclasses.replace(d.plant.simulation, disturbance=None)
    return dataclasses.replace(d, plant=dataclasses.replace(d.plant, simulation=spec))


@pytest.mark.parametrize("name", EXAMPLES)
def test_reference_equals_the_harness_reference(name, modules):
    d, mod = modules[name]
    spec = d.plant.simulation
    has = bool(d.reference) and spec is not None and spec.reference is not None
    assert hasattr(mod, "reference") == has
    if not has:
        return
    t = np.linspace(0.0, float(spec.t_final), 97)
    want = References(d)(t)
    got = mod.reference(t)
    assert got.shape == (t.size, len(mod.REFERENCE))
    np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(mod.reference(t[5]), want[5], rtol=1e-12, atol=1e-12)
    assert mod.reference(t.reshape(1, -1)).shape == (1, t.size, len(mod.REFERENCE))
