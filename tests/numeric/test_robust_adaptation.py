"""Robust adaptation and nonlinear damping in closed loop (docs/theory.md §10–11).

The drift example x1' = θx1 + u + δ with δ = 0.5: the pure gradient law lets θ̂ grow
without bound; σ and e1 keep V inside the proven ultimate bound; projection keeps θ̂ in
its box at every integrator step, with the generated NumPy module and the compiled C.
A chain with a disturbance on x1' stays inside the damping design's proven bound.
"""
from __future__ import annotations

import numpy as np
import pytest
import sympy as sp

from lyapgen.codegen import generate, load_module
from lyapgen.design import design
from lyapgen.plant import plant_from_text
from lyapgen.sim.core import ultimate_bound_value
from tests.helpers import highest_estimates_in_box, rk4_steps

DRIFT = """name: drift_{tag}
states: [x1]
inputs: [u]
parameters:
  theta: {{unknown: true, nominal: 0.0, bounds: [-2, 3]}}
dynamics:
  x1: theta*x1 + u
design:
  method: tuning_functions
  gains: {{c: 1, gamma: 2}}
{adapt}
simulation:
  parameters: {{theta: 1.0}}
  x0: [1.0]
  t_final: 400
  disturbance: 0.5
"""

ADAPT = {"none": "", "sigma": "  adaptation: {modification: sigma, sigma: 0.1}",
         "e1": "  adaptation: {modification: e1, nu: 0.2}",
         "projection": "  adaptation: {modification: projection}"}
THETA, DELTA = 1.0, 0.5


def _drift(tag):
    return design(plant_from_text(DRIFT.format(tag=tag, adapt=ADAPT[tag]), f"drift_{tag}.yaml"))


def _controller(d, tmp_path, kind):
    generate(d, tmp_path)
    if kind == "numpy":
        return load_module(tmp_path / f"{d.plant.name}.py")
    from lyapgen.codegen.cbuild import load_c
    return load_c(tmp_path / f"{d.plant.name}.c")


def _rk4(ctl, T, h=0.01, each=None):
    """Fixed-step RK4 of x1' = θx1 + u + δ, θ̂' = xi_dot; ``each(t, x, xi)`` after every step."""
    r = np.zeros(0)

    def f(y):
        x, xi = y[:1], y[1:]
        u = np.asarray(ctl.control(x, xi, r)).reshape(-1)[0]
        return np.concatenate([[THETA * x[0] + u + DELTA],
                               np.asarray(ctl.xi_dot(x, xi, r)).reshape(-1)])
    out = []
    for t, y in rk4_steps(f, np.array([1.0, 0.0]), h, T):
        if each is not None:
            each(t, y[:1], y[1:])
        out.append((t, y.copy()))
    return out


def test_unmodified_estimate_drifts(tmp_path):
    d = _drift("none")
    mod = _controller(d, tmp_path, "numpy")
    traj = _rk4(mod, 400, h=0.02)
    th = {round(t): y[1] for t, y in traj if abs(t - round(t)) < 1e-9 and round(t) in (50, 400)}
    assert th[400] > th[50] + 1.0, th          # still growing (the issue: 5.4 at 100, 11.5 at 1000)
    assert th[400] > 8.0


@pytest.mark.parametrize("tag", ["sigma", "e1"])
def test_leakage_stays_within_the_proven_bound(tag, tmp_path):
    d = _drift(tag)
    bound = ultimate_bound_value(d, 400.0)
    assert bound is not None and np.isfinite(bound)
    mod = _controller(d, tmp_path, "numpy")
    theta = np.array([THETA])
    V0 = float(mod.lyapunov(np.array([1.0]), np.array([0.0]), np.zeros(0), theta))
    worst = []

    def each(t, x, xi):
        worst.append(float(mod.lyapunov(x, xi, np.zeros(0), theta)))
    traj = _rk4(mod, 400, h=0.02, each=each)
    assert max(worst) <= max(V0, bound) * (1 + 1e-9)
    # θ̂ bounded by the bound itself: (θ − θ̂)²/(2γ) ≤ V
    th_final = traj[-1][1][1]
    assert abs(THETA - th_final) <= np.sqrt(2 * 2 * max(V0, bound)) + 1e-9
    assert abs(traj[-1][1][1] - traj[len(traj) // 2][1][1]) < 0.05      # no drift


@pytest.mark.parametrize("kind", ["numpy", "c"])
def test_projection_never_leaves_the_box(kind, tmp_path):
    d = _drift("projection")
    ctl = _controller(d, tmp_path, kind)
    lo, hi = -2.5, 3.5                   # bounds [-2, 3] widened by the boundary layer 0.5
    seen = []

    def each(t, x, xi):
        assert lo <= xi[0] <= hi, (t, xi[0])
        seen.append(xi[0])
    _rk4(ctl, 50, h=0.01, each=each)
    assert max(seen) > 3.4               # the disturbance does push θ̂ to the edge of the box


CHAIN = """name: damped{tag}
states: [x1, x2, x3]
inputs: [u]
parameters:
  a: 0.5
dynamics:
  x1: x2 + a*x1**2
  x2: x3
  x3: u
design:
  method: backstepping
  gains: {{c: 1}}
{damp}
"""


def _chain_run(damp, tmp_path, T=30.0):
    d = design(plant_from_text(CHAIN.format(tag=int(bool(damp)), damp=damp), "damped.yaml"))
    mod = _controller(d, tmp_path, "numpy")
    from scipy.integrate import solve_ivp
    rhs = [sp.sympify(e).xreplace({s: 0 for s in d.uncertain}) for e in d.plant_rhs]
    f = sp.lambdify(list(d.states) + list(d.inputs), rhs, "numpy")
    delta = 0.4                                            # δ on x1' (unmatched)

    def dyn(t, y):
        u = float(np.asarray(mod.control(y, np.zeros(0), np.zeros(0))).reshape(-1)[0])
        dy = np.array(f(*y, u), dtype=float)
        dy[0] += delta * np.sin(t)
        return dy
    ts = np.linspace(0, T, 3001)
    sol = solve_ivp(dyn, (0, T), [0.5, 0.0, 0.0], t_eval=ts, rtol=1e-9, atol=1e-11)
    V = np.array([float(mod.lyapunov(sol.y[:, k], np.zeros(0), np.zeros(0), np.zeros(0)))
                  for k in range(ts.size)])
    return d, sol, V, delta


def test_damping_keeps_the_chain_in_the_proven_bound(tmp_path):
    d, sol, V, delta = _chain_run("  damping: 1", tmp_path)
    b = sp.sympify(d.ultimate_bound).xreplace(d.gain_defaults)
    b = float(b.xreplace({s: (delta if s.name == "delta_x1" else 0) for s in d.uncertain}))
    assert np.all(V <= max(V[0], b) * (1 + 1e-6))
    late = sol.t > 15
    assert np.max(V[late]) <= b
    err_damped = np.max(np.abs(sol.y[0][late]))
    _, sol0, _, _ = _chain_run("", tmp_path / "plain")
    err_plain = np.max(np.abs(sol0.y[0][sol0.t > 15]))
    assert err_damped < err_plain, (err_damped, err_plain)


WEIGHTED = """name: weighted_{method}
states: [x1, x2, x3]
inputs: [u]
parameters:
  theta: {{unknown: true, nominal: 0.0}}
dynamics:
  x1: x2 + theta*x1**2
  x2: x3
  x3: u
output: x1
design:
  method: {method}
  gains: {{c: 1, gamma: 2}}
  weights: [4, 2]
  damping: 0.5
  adaptation: {{modification: sigma, sigma: 0.1}}
simulation:
  parameters: {{theta: 0.8}}
  x0: [0.3, 0, 0]
  t_final: 40
  reference: 0.5*sin(t)
  disturbance: {{x1: 0.3*sin(3*t) + 0.2}}
"""


@pytest.mark.parametrize("method", ["tuning_functions", "adaptive_backstepping"])
def test_weighted_design_stays_within_the_proven_bound(method):
    """eq. 149 weights with σ and damping, an unmatched disturbance on x1': the harness checks
    V against the proven V' ≤ −c0V + d (d = Σρ_i|δ|²/(4κ_i) + σ Σ_k ρ_k|θ − θ0|²/2), and the
    trajectory's V computed here never exceeds max(V(0), d/c0)."""
    import lyapgen
    d = design(plant_from_text(WEIGHTED.format(method=method), f"weighted_{method}.yaml"))
    bound = ultimate_bound_value(d, 40.0)
    assert bound is not None and np.isfinite(bound)
    sim = lyapgen.simulate(d)
    assert sim.passed, sim.checks
    judged = {c.name: c for c in sim.checks}
    assert not judged["V non-increasing"].info
    assert np.max(sim.V) <= max(sim.V[0], bound) * (1 + 1e-6)
    assert sim.V[-1] <= bound


@pytest.mark.parametrize("mod", ["{modification: sigma, sigma: 0.1}",
                                 "{modification: e1, nu: 0.2}"])
def test_multi_input_redesign_stays_within_the_proven_bound(mod):
    """Two-input adaptive redesign with σ or e1: V ≤ max(V(0), the proven level)."""
    from pathlib import Path

    import lyapgen
    text = (Path(__file__).resolve().parents[2] / "examples" / "redesign_adaptive2.yaml") \
        .read_text().replace("\ndesign:\n", f"\ndesign:\n  adaptation: {mod}\n", 1)
    d = design(plant_from_text(text, "redesign_adaptive2.yaml"))
    bound = ultimate_bound_value(d, 20.0)
    assert bound is not None and np.isfinite(bound) and not d.rate_check
    sim = lyapgen.simulate(d)
    assert sim.passed, sim.checks
    assert np.max(sim.V) <= max(sim.V[0], bound) * (1 + 1e-6)


CHAIN3_PROJ = """name: proj3
states: [x1, x2, x3]
inputs: [u]
parameters:
  theta: {unknown: true, nominal: 0.0, bounds: [-1, 2]}
dynamics:
  x1: x2 + theta*x1
  x2: x3
  x3: u
design:
  method: adaptive_backstepping
  gains: {c: 1, gamma: 4}
  adaptation: {modification: projection}
"""


@pytest.mark.parametrize("kind", ["numpy", "c"])
def test_smooth_projection_never_leaves_the_box_at_order_3(kind, tmp_path):
    """Adaptive backstepping at n = 3 (the C^1 projection of θ̂_1, the ramps of θ̂_2, θ̂_3 made
    smooth): x1' = x2 + θx1 + δ with a constant δ that the design does not know drives the
    estimates up, and every estimate stays in [lo − ε, hi + ε] = [−1.3, 2.3] at every step."""
    d = design(plant_from_text(CHAIN3_PROJ, "proj3.yaml"))
    # h = 0.01 is too coarse for RK4 here (γ·τ is large early)
    assert _highest_estimate_in_box(d, kind, tmp_path, h=0.005) > 2.25   # pushed to the edge


def _highest_estimate_in_box(d, kind, tmp_path, h):
    """RK4 at step h over t = 0..20 of the chain of order 3 with θ = 1.5 and the constant
    δ = 0.8 on x1' that the design does not know, from x = (0.5, 0, 0), ξ = 0: asserts at
    every step that every estimate is in [−1.3, 2.3] and the state finite; returns the
    highest estimate reached."""
    ctl = _controller(d, tmp_path, kind)
    th, delta = 1.5, 0.8
    r = np.zeros(0)

    def f(y):
        x, xi = y[:3], y[3:]
        u = np.asarray(ctl.control(x, xi, r)).reshape(-1)[0]
        return np.concatenate([[x[1] + th * x[0] + delta, x[2], u],
                               np.asarray(ctl.xi_dot(x, xi, r)).reshape(-1)])
    p = len(d.controller_states)
    y0 = np.zeros(3 + p)
    y0[0] = 0.5
    return float(np.max(highest_estimates_in_box(f, y0, np.full(p, -1.3), np.full(p, 2.3),
                                                 h, 20, 3)))


@pytest.mark.parametrize("kind", ["numpy", "c"])
def test_tuning_functions_projection_never_leaves_the_box_at_order_3(kind, tmp_path):
    """Tuning functions at n = 3 (Proj(Γτ_i) in α_i, C^1 layers): the constant δ on x1' that
    the design does not know drives θ̂ up, and θ̂ stays in [lo − ε, hi + ε] = [−1.3, 2.3] at
    every RK4 step (h = 0.001: in the layer u varies by ~3000 per unit of θ̂ here, and RK4 at
    h = 0.002 diverges; LSODA at rtol 1e-8 gives the same end state)."""
    text = CHAIN3_PROJ.replace("adaptive_backstepping", "tuning_functions").replace(
        "name: proj3", "name: tfproj3")
    d = design(plant_from_text(text, "tfproj3.yaml"))
    assert len(d.controller_states) == 1
    assert _highest_estimate_in_box(d, kind, tmp_path, h=0.001) > 2.25   # pushed to the edge
