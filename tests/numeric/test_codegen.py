"""Generated NumPy and C controllers against independent evaluations of the design's law."""
from __future__ import annotations

import random
from pathlib import Path

import numpy as np
import pytest
import sympy as sp

from lyapgen.codegen import generate, load_module
from lyapgen.codegen.cbuild import load_c
from lyapgen.design import design
from lyapgen.plant import load_plant
from lyapgen.verify.evaluate import HighPrecision, Singular, evaluate

ROOT = Path(__file__).resolve().parents[2]
EXAMPLES = sorted((ROOT / "examples").glob("*.yaml"))


def _ids(paths):
    return [p.stem for p in paths]


@pytest.fixture(scope="module", params=EXAMPLES, ids=_ids(EXAMPLES))
def built(request, tmp_path_factory):
    plant = load_plant(request.param)
    d = design(plant)
    out = tmp_path_factory.mktemp(plant.name)
    generate(d, out)
    mod = load_module(out / f"{plant.name}.py")
    return d, mod, out


def _reference_values(d, outputs, point):
    """Evaluate outputs at a point with mpmath (40 digits), through the design graph."""
    dom = HighPrecision(40)
    G = d.graph
    env = {s: dom.const(sp.Rational(v)) for s, v in point.items()}
    cache = {}
    for s, e in G.assignments(outputs):
        env[s] = evaluate(e, env, dom, cache)
    return [float(evaluate(sp.sympify(o), env, dom, cache)[0]) for o in outputs]


def _points(d, count, seed):
    rng = random.Random(seed)
    syms = list(d.states) + list(d.controller_states) + list(d.reference) + list(d.parameters)
    for _ in range(count):
        pt = {s: sp.Rational(rng.randint(-400, 400), 1000) for s in syms}
        pt.update({g.symbol: g.default for g in d.gains})
        yield pt


def _arrays(d, pt):
    x = np.array([float(pt[s]) for s in d.states])
    xi = np.array([float(pt[s]) for s in d.controller_states])
    r = np.array([float(pt[s]) for s in d.reference])
    th = np.array([float(pt[s]) for s in d.parameters])
    return x, xi, r, th


def test_numpy_equals_the_symbolic_law(built):
    d, mod, _ = built
    checked = 0
    for pt in _points(d, 12, seed=1):
        try:
            ref_u = _reference_values(d, list(d.control), pt)
            ref_xi = _reference_values(d, list(d.xi_dot), pt)
            ref_v = _reference_values(d, [d.lyapunov], pt)[0]
        except Singular:
            continue
        x, xi, r, th = _arrays(d, pt)
        np.testing.assert_allclose(mod.control(x, xi, r), ref_u, rtol=1e-10, atol=1e-12)
        np.testing.assert_allclose(mod.xi_dot(x, xi, r), ref_xi, rtol=1e-10, atol=1e-12)
        np.testing.assert_allclose(mod.lyapunov(x, xi, r, th), ref_v, rtol=1e-10, atol=1e-12)
        checked += 1
    assert checked >= 6


def _batch(d, n, seed):
    rng = np.random.default_rng(seed)
    return (rng.uniform(-0.4, 0.4, (n, len(d.states))),
            rng.uniform(-0.4, 0.4, (n, len(d.controller_states))),
            rng.uniform(-0.4, 0.4, (n, len(d.reference))),
            rng.uniform(-0.4, 0.4, (n, len(d.parameters))))


def test_batch_equals_single_calls(built):
    d, mod, _ = built
    x, xi, r, th = _batch(d, 1000, 2)
    U = mod.control(x, xi, r)
    XD = mod.xi_dot(x, xi, r)
    V = mod.lyapunov(x, xi, r, th)
    assert U.shape == (1000, len(d.inputs))
    assert XD.shape == (1000, len(d.controller_states))
    assert V.shape == (1000,)
    # a single state takes the Python-float path, a batch the NumPy kernels: they agree
    # to rounding (different operation orders)
    for i in range(0, 1000, 37):
        np.testing.assert_allclose(U[i], mod.control(x[i], xi[i], r[i]), rtol=1e-11, atol=1e-13)
        np.testing.assert_allclose(XD[i], mod.xi_dot(x[i], xi[i], r[i]), rtol=1e-11, atol=1e-13)
        np.testing.assert_allclose(V[i], mod.lyapunov(x[i], xi[i], r[i], th[i]), rtol=1e-11,
                                   atol=1e-14)
    # a large batch takes the chunked path and must agree too
    xb = np.tile(x, (10, 1))
    np.testing.assert_allclose(mod.control(xb, np.tile(xi, (10, 1)), np.tile(r, (10, 1)))[:1000], U,
                               rtol=1e-13, atol=1e-14)
    # leading dimensions broadcast
    U2 = mod.control(x.reshape(10, 100, -1), xi.reshape(10, 100, -1), r.reshape(10, 100, -1))
    np.testing.assert_allclose(U2.reshape(1000, -1), U, rtol=1e-13, atol=1e-14)


def test_c_equals_numpy(built):
    d, mod, out = built
    c = load_c(out / f"{d.plant.name}.c")
    x, xi, r, th = _batch(d, 400, 3)
    np.testing.assert_allclose(c.control(x, xi, r), mod.control(x, xi, r), rtol=1e-12, atol=1e-13)
    np.testing.assert_allclose(c.control(x[5], xi[5], r[5]), mod.control(x[5], xi[5], r[5]),
                               rtol=1e-12, atol=1e-13)
    np.testing.assert_allclose(c.xi_dot(x, xi, r), mod.xi_dot(x, xi, r), rtol=1e-12, atol=1e-13)
    np.testing.assert_allclose(c.lyapunov(x, xi, r, th), mod.lyapunov(x, xi, r, th), rtol=1e-12,
                               atol=1e-13)
    if d.gains:
        g = {d.gains[0].name: float(d.gains[0].default) * 1.5}
        np.testing.assert_allclose(c.control(x, xi, r, gains=g), mod.control(x, xi, r, gains=g),
                                   rtol=1e-12, atol=1e-13)


def test_closed_loop_equals_control_and_xi_dot(built):
    """closed_loop (one evaluation of the shared prefix) gives control and xi_dot, in NumPy
    and C, for a batch, leading batch dimensions, other gains and single states."""
    d, mod, out = built
    c = load_c(out / f"{d.plant.name}.c")
    x, xi, r, _ = _batch(d, 400, 4)
    m, n_xi = len(d.inputs), len(d.controller_states)
    gains = [None] + ([{g.name: float(g.default) * 1.5 for g in d.gains}] if d.gains else [])
    for lib in (mod, c):
        for g in gains:
            u, xd = lib.closed_loop(x, xi, r, g)
            assert u.shape == (400, m) and xd.shape == (400, n_xi)
            np.testing.assert_allclose(u, mod.control(x, xi, r, g), rtol=1e-12, atol=1e-13)
            np.testing.assert_allclose(xd, mod.xi_dot(x, xi, r, g), rtol=1e-12, atol=1e-13)
        u, xd = lib.closed_loop(x.reshape(20, 20, -1), xi.reshape(20, 20, -1),
                                r.reshape(20, 20, -1))
        assert u.shape == (20, 20, m) and xd.shape == (20, 20, n_xi)
        np.testing.assert_allclose(u.reshape(400, m), mod.control(x, xi, r), rtol=1e-12,
                                   atol=1e-13)
        for i in (0, 7, 399):
            u, xd = lib.closed_loop(x[i], xi[i], r[i])
            assert u.shape == (m,) and xd.shape == (n_xi,)
            np.testing.assert_allclose(u, mod.control(x[i], xi[i], r[i]), rtol=1e-12,
                                       atol=1e-13)
            np.testing.assert_allclose(xd, mod.xi_dot(x[i], xi[i], r[i]), rtol=1e-12,
                                       atol=1e-13)


def test_module_constants_follow_the_design(built):
    d, mod, _ = built
    assert mod.STATES == tuple(s.name for s in d.states)
    assert mod.INPUTS == tuple(s.name for s in d.inputs)
    assert mod.CONTROLLER_STATES == tuple(s.name for s in d.controller_states)
    assert mod.REFERENCE == tuple(s.name for s in d.reference)
    assert mod.PARAMETERS == tuple(s.name for s in d.parameters)
    assert list(mod.GAINS) == [g.name for g in d.gains]
    assert all(isinstance(v, float) for v in mod.GAINS.values())
    assert len(mod.XI0) == len(d.controller_states)


def test_gain_overrides_and_shape_errors(example_design):
    d = example_design("chain3")
    out = Path(__import__("tempfile").mkdtemp())
    generate(d, out, target="numpy")
    mod = load_module(out / "chain3.py")
    x, xi, r = [0.1, 0.0, 0.0], [0.0], [0.0, 1.0, 0.0, -1.0]
    base = mod.control(x, xi, r)
    assert not np.allclose(mod.control(x, xi, r, gains={"c1": 5.0}), base)
    np.testing.assert_allclose(mod.control(x, xi, r, gains={"c1": 2.0}), base)
    with pytest.raises(KeyError, match="unknown gain 'c9'"):
        mod.control(x, xi, r, gains={"c9": 1.0})
    with pytest.raises(ValueError, match=r"x must have shape \(\.\.\., 3\)"):
        mod.control([0.1, 0.2], xi, r)
    with pytest.raises(ValueError, match="r must have shape"):
        mod.control(x, xi, [0.0])
