"""Shared test helpers: programmatic plants and independent checks."""
from __future__ import annotations

import functools
from pathlib import Path

import numpy as np
import symengine as se
import sympy as sp

from lyapgen.design import design
from lyapgen.plant import load_plant, plant_from_text
from lyapgen.verify import base_rates

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


@functools.lru_cache(maxsize=None)
def example_design(name: str):
    """The design of examples/<name>.yaml, derived once per test session and shared:
    do not mutate it (``dataclasses.replace`` makes a changed copy)."""
    return design(load_plant(EXAMPLES / f"{name}.yaml"))


def chain_plant(n: int, method: str = "tuning_functions", tracking: bool = True,
                name: str = "chain", extra: str = "", nominal="0.1"):
    """x_i' = x_{i+1} + θ x_i², x_n' = u + θ x_n² (the benchmark chain; also used by
    benchmarks/derive.py and benchmarks/evaluate.py). θ is unknown with the given nominal
    value (None: the default), or known θ = 0.7 for ``backstepping``."""
    return plant_from_text(chain_text(n, method, tracking, name, extra, nominal), f"{name}.yaml")


def chain_text(n: int, method: str = "tuning_functions", tracking: bool = True,
               name: str = "chain", extra: str = "", nominal="0.1") -> str:
    """The plant file of :func:`chain_plant`."""
    dyn = "\n".join(f"  x{i + 1}: {'x%d' % (i + 2) if i < n - 1 else 'u'} + theta*x{i + 1}**2"
                    for i in range(n))
    theta = "{unknown: true}" if nominal is None else f"{{unknown: true, nominal: {nominal}}}"
    params = f"parameters:\n  theta: {theta}\n" if method != "backstepping" \
        else "parameters:\n  theta: 0.7\n"
    text = f"""name: {name}
states: [{', '.join(f'x{i + 1}' for i in range(n))}]
inputs: [u]
{params}dynamics:
{dyn}
{'output: x1' if tracking else ''}
design:
  method: {method}
{extra}"""
    return text


def expanded_residual(design) -> se.Basic:
    """V' − claim − Σslack computed independently of the design graph's chain rule.

    Every intermediate is inlined, V is differentiated by SymEngine along the inlined
    closed loop, and the result is expanded. Feasible for small orders only.
    """
    G = design.graph
    rates = base_rates(design)
    target = design.claim.V_dot + sp.Add(*[s for s, _ in design.claim.slack])
    V, tgt, *rh = G.inline([design.lyapunov, target] + list(rates.values()))
    subs = {se.Symbol(a.name): se.Symbol(b.name) for a, b in design.claim.proof_subs.items()}
    Vs = se.sympify(V)
    R = -se.sympify(tgt)
    for v, r in zip(rates, rh):
        R += Vs.diff(se.Symbol(v.name)) * se.sympify(r)
    if subs:
        R = R.subs(subs)
    R = se.expand(R)
    if R != 0 and subs:
        # a matrix Γ: Γ⁻¹ leaves terms over det Γ; compare numerators
        num = sp.fraction(sp.together(sp.sympify(R)))[0]
        R = se.expand(se.sympify(num))
    return R


def rk4_steps(f, y, h: float, T: float):
    """Classical fixed-step RK4 of y' = f(y) from t = 0: yields (t, y) after every step up to
    T, so that a test can check a property at each step (not only at output samples)."""
    for k in range(int(round(T / h))):
        k1 = f(y)
        k2 = f(y + h / 2 * k1)
        k3 = f(y + h / 2 * k2)
        k4 = f(y + h * k3)
        y = y + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        yield (k + 1) * h, y


def highest_estimates_in_box(f, y0, lo, hi, h: float, T: float, n_states: int):
    """RK4 of y' = f(y), y = (x, ξ) with the first ``n_states`` entries the plant's: asserts
    at every step that ξ stays in [lo, hi] and y is finite; returns the highest ξ reached."""
    top = np.full(len(lo), -np.inf)
    for t, y in rk4_steps(f, y0, h, T):
        xi = y[n_states:]
        assert np.all(xi >= lo) and np.all(xi <= hi), (t, xi)
        assert np.all(np.isfinite(y))
        top = np.maximum(top, xi)
    return top


def install_projection_mutant(module, mutant: str, monkeypatch) -> None:
    """Break the projected tuning functions of ``module`` (which calls ``_proj_rate`` and
    ``_proj_increment``): ``rate`` — Γτ_i in α_i unprojected; ``increment`` — w_i without
    e_i in the cross terms; ``flip`` — the ramps' signs flipped in e_i."""
    if mutant == "rate":
        monkeypatch.setattr(module, "_proj_rate", lambda Gamma, ramps, tau_i, root_i: Gamma * tau_i)
    elif mutant == "increment":
        monkeypatch.setattr(module, "_proj_increment", lambda G, ramps, w_i, *a: w_i)
    else:
        orig = module._proj_increment
        monkeypatch.setattr(module, "_proj_increment", lambda G, ramps, *a: orig(
            G, tuple((-up, -dn) for up, dn in ramps), *a))


def assert_design_refused(tmp_path, text: str, key: str, fragment: str, at: str) -> None:
    """``lyapgen design`` of ``text`` (written to bad.yaml) in a subprocess: exit 2, one line
    naming the file, the line of the first line holding ``at`` and ``key``, with
    ``fragment``; no traceback and no output directory."""
    import os
    import subprocess
    import sys
    plant = tmp_path / "bad.yaml"
    plant.write_text(text)
    out = tmp_path / "out"
    root = Path(__file__).resolve().parents[1]
    env = dict(os.environ)
    env["PYTHONPATH"] = str(root) + os.pathsep + env.get("PYTHONPATH", "")
    r = subprocess.run([sys.executable, "-m", "lyapgen", "design", str(plant), "-o", str(out)],
                       cwd=tmp_path, env=env, capture_output=True, text=True, timeout=120)
    line = next(i + 1 for i, s in enumerate(text.splitlines()) if at in s)
    assert r.returncode == 2, (r.returncode, r.stderr)
    assert f"bad.yaml:{line}: {key} " in r.stderr, r.stderr
    assert fragment in r.stderr and "Traceback" not in r.stderr
    assert not out.exists()
