"""Robust Lyapunov redesign with two inputs in closed loop: the matched disturbance of the
simulation block is applied (one δ_j per input), V stays within the claim (non-increasing
for the sign mode, inside the ultimate bound for the boundary layer), and the generated
NumPy and C laws agree, at w = Gᵀ∇V0 = 0 included (no NaN, no warning)."""
import dataclasses
import warnings
from pathlib import Path

import numpy as np
import pytest
import sympy as sp

from lyapgen.codegen import generate, load_module
from lyapgen.codegen.cbuild import load_c
from lyapgen.design import design
from lyapgen.plant import load_plant
from lyapgen.sim import checks, make_setup, simulate

ROOT = Path(__file__).resolve().parents[2]
NAMES = ["redesign_sign2", "redesign_saturation2"]


def _design(name):
    return design(load_plant(str(ROOT / "examples" / f"{name}.yaml")))


@pytest.fixture(scope="module", params=NAMES)
def loop(request):
    d = _design(request.param)
    return d, simulate(make_setup(d, "numpy"))


def test_the_disturbance_enters_each_input(loop):
    d, run = loop
    rhs = make_setup(d, "numpy").plant.rhs
    t = d.plant.t
    px = d.states[0]
    fx, fy = d.inputs
    # vx' = fx + δ_fx + 0.5 (fy + δ_fy) with δ = (0.3 sin 2t, 0.35 cos 3t cos px)
    d1, d2 = 0.3 * sp.sin(2 * t), 0.35 * sp.cos(3 * t) * sp.cos(px)
    want = fx + d1 + sp.Rational(1, 2) * (fy + d2)
    assert sp.simplify(sp.nsimplify(rhs[2] - want)) == 0
    # and the disturbance changes the trajectory
    quiet = dataclasses.replace(d.plant, simulation=dataclasses.replace(d.plant.simulation,
                                                                        disturbance=None))
    run0 = simulate(make_setup(dataclasses.replace(d, plant=quiet), "numpy"))
    assert np.max(np.abs(run0.x - run.x)) > 1e-3


def test_every_check_passes_with_the_disturbance(loop):
    d, run = loop
    got = {c.name: c for c in checks(run)}
    assert all(c.passed for c in got.values()), [c.line() for c in got.values()]
    assert not got["V non-increasing"].info      # judged: the claim covers the disturbance


def test_V_within_the_claimed_bound(loop):
    d, run = loop
    V = run.V[0]
    runmin = np.minimum.accumulate(V)
    if d.ultimate_bound is None:
        # sign mode: V0' ≤ W ≤ 0; fixed-step integration of the discontinuous law chatters
        assert np.max(V - runmin) <= 1e-3 * V[0]
    else:
        b = float(d.ultimate_bound)
        assert np.max(V - np.maximum(runmin, b)) <= 1e-6 * V[0]
        assert V[-1] <= b
    assert V[-1] < 0.01 * V[0]


@pytest.fixture(scope="module", params=NAMES)
def built(request, tmp_path_factory):
    d = _design(request.param)
    out = tmp_path_factory.mktemp(request.param)
    generate(d, out)
    return d, load_module(out / f"{request.param}.py"), load_c(out / f"{request.param}.c")


def _nominal(d, x):
    u0 = d.graph.inline(list(d.quantities["u0"]))
    f = sp.lambdify(d.states, u0, "numpy")
    return np.array(f(*x), dtype=float)


def test_numpy_and_c_agree_at_w_zero(built):
    d, mod, c = built
    n, m = len(d.states), len(d.inputs)
    empty = np.zeros(0)
    zero = np.zeros(n)
    with warnings.catch_warnings():
        warnings.simplefilter("error")           # no division warning in either branch
        with np.errstate(all="raise"):
            u_py = mod.control(zero, empty, empty)
            u_batch = mod.control(np.zeros((3, n)), np.zeros((3, 0)), np.zeros((3, 0)))
    u_c = c.control(zero, empty, empty)
    # at x = 0, w = 0: u_r = 0 (the sign mode's 0/0 is guarded), so u = u0 = 0
    for u in (u_py, u_c, *u_batch):
        assert np.all(np.isfinite(u)) and np.array_equal(u, np.zeros(m))
    # w = 2 GᵀP x = 0 on a plane through 0: u_r is 0 there (up to rounding of w: the sign
    # mode's unit vector then has magnitude Δ in some direction, the saturation's ~0)
    P = np.array(sp.hessian(d.lyapunov, d.states) / 2, dtype=float)
    G = np.array(d.quantities["g"], dtype=float).reshape(n, m)
    null = np.linalg.svd(G.T @ P)[2][m:]
    X = np.vstack([np.zeros(n), 0.3 * null[0], -0.2 * null[1] + 0.1 * null[0],
                   np.random.default_rng(5).uniform(-1, 1, (40, n))])
    E = np.zeros((len(X), 0))
    np.testing.assert_allclose(c.control(X, E, E), mod.control(X, E, E), rtol=1e-12, atol=1e-13)
    for x in X[:3]:
        du = mod.control(x, empty, empty) - _nominal(d, x)
        lim = 0.5 if d.discontinuous else 1e-9
        assert np.linalg.norm(du) <= lim + 1e-12
    # away from w = 0 the robust term has magnitude Δ = 0.5 outside the boundary layer
    far = X[3:]
    du = mod.control(far, E[3:], E[3:]) - np.array([_nominal(d, x) for x in far])
    w = 2 * far @ P @ G
    outside = np.linalg.norm(w, axis=1) >= 0.05
    np.testing.assert_allclose(np.linalg.norm(du[outside], axis=1), 0.5, rtol=1e-10)
    # direction −w/|w|
    np.testing.assert_allclose(du[outside], -0.5 * w[outside] /
                               np.linalg.norm(w[outside], axis=1)[:, None], rtol=1e-9, atol=1e-12)
