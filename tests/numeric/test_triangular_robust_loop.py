"""Robust adaptation for triangular chains in closed loop (docs/theory.md §10, §13).

Projection: every estimate stays in its box widened by the boundary layer at every RK4 step,
with the generated NumPy module and the compiled C, while a constant disturbance the design
does not know pushes the estimates to the edge (the Lipschitz ramps of triangular2_projection,
the C^1 law of a (3, 1) pair of chains, and the projected tuning functions of
triangular2_tf_projection, one estimate with C^1 layers). e1: undisturbed, V stays inside the proven
ultimate bound with the example's disturbance on x1' and x3' (nonlinear damping brings it into
the claim); and the estimates stay bounded where the pure gradient law drifts.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import lyapgen
from lyapgen.codegen import generate, load_module
from lyapgen.design import design
from lyapgen.plant import plant_from_text
from lyapgen.sim.core import ultimate_bound_value
from tests.helpers import highest_estimates_in_box, rk4_steps
from tests.symbolic.test_triangular_robust import bounded_plant

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"


def _controller(d, tmp_path, kind):
    generate(d, tmp_path)
    if kind == "numpy":
        return load_module(tmp_path / f"{d.plant.name}.py")
    from lyapgen.codegen.cbuild import load_c
    return load_c(tmp_path / f"{d.plant.name}.c")


def _example(name, adaptation=None):
    text = (EXAMPLES / f"{name}.yaml").read_text()
    if adaptation is not None:
        text = text.replace("{modification: e1, nu: 0.2, epsilon: 0.1}", adaptation)
        text = text.replace("  damping: 0.5\n", "")
    return design(plant_from_text(text, f"{name}.yaml"))


def _two_chains(ctl, a, b, d1, d3, r):
    """The plant of examples/triangular2_*.yaml with constant disturbances on x1', x3'."""
    def f(y):
        x, xi = y[:4], y[4:]
        u1, u2 = np.asarray(ctl.control(x, xi, r)).reshape(-1)
        return np.concatenate([[x[1] + a * x[0] ** 2 + d1, u1,
                                x[3] + 0.5 * x[1] + b * x[2] + d3, (1 + x[2] ** 2) * u2 + u1],
                               np.asarray(ctl.xi_dot(x, xi, r)).reshape(-1)])
    return f


@pytest.mark.parametrize("kind", ["numpy", "c"])
def test_projection_example_never_leaves_the_box(kind, tmp_path):
    d = _example("triangular2_projection")
    ctl = _controller(d, tmp_path, kind)
    lo = np.array([-1.3, -1.3, -2.3, -2.3])          # a_hat1, a_hat2, b_hat3, b_hat4
    hi = np.array([2.3, 2.3, 1.3, 1.3])
    f = _two_chains(ctl, 1.5, -0.5, 0.8, 0.8, np.zeros(3))
    y0 = np.concatenate([[0.3, 0.0, 0.2, 0.0], np.zeros(4)])
    top = highest_estimates_in_box(f, y0, lo, hi, 0.005, 40, 4)
    assert top[0] > 2.25 or top[1] > 2.25, top       # the disturbance pushes a_hat to the edge


@pytest.mark.parametrize("kind", ["numpy", "c"])
def test_smooth_projection_never_leaves_the_box(kind, tmp_path):
    """Chains (3, 1): θ̂_1' is differentiated once (C^1 layer), the others never."""
    d = design(bounded_plant((3, 1), "adaptive_backstepping", False))
    ctl = _controller(d, tmp_path, kind)
    th1, th2, delta = 1.5, 0.5, 0.3
    r = np.zeros(len(d.reference))

    def f(y):
        x, xi = y[:4], y[4:]
        u1, u2 = np.asarray(ctl.control(x, xi, r)).reshape(-1)
        return np.concatenate([[x[1] + th1 * x[0] ** 2 + delta, x[2] + th1 * x[1] ** 2,
                                (2 + np.cos(x[0])) * u1 + th1 * x[2] ** 2,
                                (2 + np.cos(x[3])) * u2 + x[0] * u1 + th2 * x[3] ** 2],
                               np.asarray(ctl.xi_dot(x, xi, r)).reshape(-1)])
    y0 = np.concatenate([[0.3, 0.0, 0.0, 0.2], np.zeros(len(d.controller_states))])
    top = -np.inf
    for t, y in rk4_steps(f, y0, 0.005, 30):
        xi = y[4:]
        assert np.all(xi >= -1.3) and np.all(xi <= 2.3), (t, xi)
        assert np.all(np.isfinite(y))
        top = max(top, float(np.max(xi)))
    assert top > 2.25, top


@pytest.mark.parametrize("x0", ["[0.3, 0, 0.2, 0]", "[1.2, 0, -1, 0]"])
def test_e1_example_stays_within_the_proven_bound(x0):
    """With the disturbance {x1: 0.2 + 0.1 sin 2t, x3: 0.1}, judged against the bound with the
    disturbances' suprema; from the second x0, V(0) is above the bound and must come down."""
    text = (EXAMPLES / "triangular2_e1.yaml").read_text()
    text = text.replace("x0: [0.3, 0, 0.2, 0]", f"x0: {x0}")
    d = design(plant_from_text(text, "triangular2_e1.yaml"))
    bound = ultimate_bound_value(d, float(d.plant.simulation.t_final))
    assert bound is not None and np.isfinite(bound)
    sim = lyapgen.simulate(d)
    assert sim.passed, sim.checks
    assert any(c.name == "V non-increasing" and not c.info for c in sim.checks)
    assert np.max(sim.V) <= max(sim.V[0], bound) * (1 + 1e-6)
    if x0 != "[0.3, 0, 0.2, 0]":
        assert sim.V[0] > bound > sim.V[-1], (sim.V[0], bound, sim.V[-1])


def _estimates_under_disturbance(d, tmp_path, T):
    ctl = _controller(d, tmp_path, "c")
    f = _two_chains(ctl, 0.8, -0.5, 0.5, 0.5, np.zeros(len(d.reference)))
    y0 = np.concatenate([[0.3, 0.0, 0.2, 0.0], np.zeros(2)])
    peak, y = 0.0, y0
    for _, y in rk4_steps(f, y0, 0.01, T):
        assert np.all(np.isfinite(y))
        peak = max(peak, float(np.max(np.abs(y[4:]))))
    return peak, y[4:]


def test_e1_keeps_the_estimates_bounded_where_the_gradient_law_drifts(tmp_path):
    """Constant disturbances 0.5 on x1' and x3', no damping (outside the claim): with e1 the
    estimates
    settle (max |θ̂| ≈ 2.8 by t = 50, the same at t = 200); the pure gradient law drifts
    (≈ 32 at t = 50, ≈ 70 at t = 200)."""
    e1, _ = _estimates_under_disturbance(
        _example("triangular2_e1", "{modification: e1, nu: 0.2, epsilon: 0.1}"), tmp_path / "e1",
        50)
    pure, _ = _estimates_under_disturbance(
        _example("triangular2_e1", "{modification: none}"), tmp_path / "none", 50)
    assert e1 < 4 and pure > 20, (e1, pure)


@pytest.mark.parametrize("kind", ["numpy", "c"])
def test_tuning_functions_projection_example_never_leaves_the_box(kind, tmp_path):
    """triangular2_tf_projection (one estimate (a, b), Proj(Γτ_s) in α_s, C^1 layers): a
    constant disturbance the design does not know pushes â to the edge; (â, b̂) stays in
    [-1.3, 2.3] × [-2.3, 1.3] at every RK4 step."""
    d = _example("triangular2_tf_projection")
    ctl = _controller(d, tmp_path, kind)
    a, b, d1, d3 = 1.5, -0.5, 0.8, 0.8
    r = np.zeros(len(d.reference))

    def f(y):
        x, xi = y[:4], y[4:]
        u1, u2 = np.asarray(ctl.control(x, xi, r)).reshape(-1)
        return np.concatenate([[x[1] + a * x[0] ** 2 + d1, u1,
                                x[3] + 0.5 * x[0] + a * x[2] + b * x[2] ** 2 + d3,
                                (1 + x[2] ** 2) * u2 + u1],
                               np.asarray(ctl.xi_dot(x, xi, r)).reshape(-1)])
    lo, hi = np.array([-1.3, -2.3]), np.array([2.3, 1.3])
    y0 = np.concatenate([[0.3, 0.0, 0.2, 0.0], np.zeros(2)])
    top = highest_estimates_in_box(f, y0, lo, hi, 0.005, 40, 4)
    assert top[0] > 2.25, top       # the disturbance pushes a_hat to the edge
