"""Backstepping for (parametric) strict-feedback plants (THEORY.md §1–3).

Three methods share one recursion:

* ``backstepping`` — known parameters, x_i' = f_i + g_i x_{i+1} (eq. 61–71, 95);
* ``adaptive_backstepping`` — one estimate θ̂_i per step (eq. 72–84, 96–99);
* ``tuning_functions`` — a single estimate θ̂ and tuning functions τ_i (eq. 85–94, 100–104).

Every virtual control α_i, error z_i and partial derivative ∂α_{i-1}/∂(·) is a
named quantity of a :class:`~lyapgen.design.graph.Graph`, so the derivation and
the emitted law grow polynomially with the order instead of exponentially.

References
----------
M. Krstić, I. Kanellakopoulos, P. Kokotović, *Nonlinear and Adaptive Control
Design*, Wiley, 1995, ch. 3–4.
"""
from __future__ import annotations

from dataclasses import dataclass

import sympy as sp

from ..plant.model import Plant
from ..plant.options import AdaptiveBacksteppingOptions, BacksteppingOptions
from .gains import matrix_gain, step_gains
from .graph import Graph
from .result import Claim, Design, ProofPlan
from .structure import StrictFeedback, strict_feedback

DEFAULT_C = 2
DEFAULT_GAMMA = 1


@dataclass
class _Setup:
    plant: Plant
    options: BacksteppingOptions
    sf: StrictFeedback
    graph: Graph
    x: tuple
    n: int
    u: sp.Symbol
    yr: tuple              # y_r, y_r', ..., y_r^(n) as symbols (zeros when regulating)
    reference: tuple       # the REFERENCE symbols (empty when regulating)
    reference_rates: tuple
    c: tuple
    gains: list
    f: tuple               # opaque symbols (or atoms) for f_i / f_i0
    g: tuple               # opaque symbols for g_i (β at the last step)
    phi: tuple             # phi[i][j] opaque symbols


def _setup(plant: Plant, options: BacksteppingOptions, *, adaptive: bool, method: str) -> _Setup:
    options.refuse("damping", "weights", *(("adaptation",) if adaptive else ()))
    sf = strict_feedback(plant, method=method, adaptive=adaptive)
    x = plant.states
    n = len(x)
    u = plant.inputs[0]
    if plant.output is not None:
        reference = tuple(sp.Symbol("yr" if k == 0 else f"yr_d{k}", real=True)
                          for k in range(n + 1))
        rates = tuple(list(reference[1:]) + [sp.Symbol(f"yr_d{n + 1}", real=True)])
        yr = reference
    else:
        reference, rates = (), ()
        yr = tuple(sp.Integer(0) for _ in range(n + 1))
    gains = step_gains(options.gains, "c", n, DEFAULT_C)
    graph = Graph(list(x))
    f_src = sf.f0 if adaptive else sf.f
    f = tuple(graph.define(f"f{i + 1}" + ("0" if adaptive else ""), e) for i, e in enumerate(f_src))
    g = tuple(graph.define("beta" if (adaptive and i == n - 1) else f"g{i + 1}", e)
              for i, e in enumerate(sf.g))
    phi = tuple(tuple(graph.define(f"phi{i + 1}" + (f"_{th.name}" if len(sf.theta) > 1 else ""), e)
                      for th, e in zip(sf.theta, row))
                for i, row in enumerate(sf.phi))
    return _Setup(plant, options, sf, graph, x, n, u, yr, reference, rates,
                  tuple(gn.symbol for gn in gains), gains, f, g, phi)


def _claim_text(slack) -> str:
    if not slack:
        return "V' = -Σ c_i z_i²"
    return ("V' = -Σ c_i z_i² + Σ z_i h_i ≤ -Σ c_i z_i²  (h_i: drift terms kept by selective "
            "cancellation)")


def _opaque(s: _Setup, extra) -> tuple:
    """Intermediates a z-coordinate proof keeps as symbols: the plant's functions + ``extra``."""
    syms = list(extra) + list(s.f) + list(s.g) + [v for row in s.phi for v in row]
    return tuple(v for v in syms if s.graph.is_intermediate(v))


def _selective_terms(s: _Setup, i: int, z_i, source) -> tuple:
    """Terms h of the i-th drift with z_i·h ≤ 0 provable (kept, not cancelled)."""
    if s.options.cancellation.mode != "selective":
        return sp.Integer(0), None
    z_val = s.graph.inline([z_i])[0]
    if sp.count_ops(z_val) > 40:
        return sp.Integer(0), None
    kept = []
    for term in sp.Add.make_args(sp.expand(source)):
        prod = sp.expand(z_val * term)
        if prod != 0 and prod.is_nonpositive:
            kept.append(term)
    if not kept:
        return sp.Integer(0), None
    h = sp.Add(*kept)
    prod = sp.factor(sp.expand(z_val * h))
    return h, f"z{i + 1}·({h}) = {prod} ≤ 0 (SymPy: nonpositive for real arguments)"


def _reference_terms(s: _Setup, alpha):
    """Σ_k ∂α/∂y_r^(k) y_r^(k+1) over the reference derivatives α depends on."""
    if not s.reference:
        return sp.Integer(0)
    deps = s.graph.deps(alpha)
    return sp.Add(*[s.graph.diff(alpha, s.yr[k]) * s.yr[k + 1]
                    for k in range(len(s.yr) - 1) if s.yr[k] in deps])


def backstepping(plant: Plant, options: BacksteppingOptions) -> Design:
    """Backstepping for a strict-feedback plant with known parameters (THEORY §1).

    Parameters
    ----------
    plant : Plant
        x_i' = f_i(x̄_i) + g_i(x̄_i) x_{i+1}, x_n' = f_n(x) + g_n(x) u, g_i ≠ 0.

    Returns
    -------
    Design
        z_i = x_i − α_{i−1} (z_1 = x_1 − y_r), u = α_n, V = ½Σz_i², V' = −Σc_i z_i².
    """
    s = _setup(plant, options, adaptive=False, method="backstepping")
    G, x, n = s.graph, s.x, s.n
    for r in s.reference:
        G.add_base(r)
    rates = {x[k]: s.f[k] + s.g[k] * (x[k + 1] if k < n - 1 else s.u) for k in range(n)}
    z, alpha, slack = [], [], []
    for i in range(n):
        if i == 0:
            zi = G.define("z1", x[0] - s.yr[0])
        else:
            zi = G.define(f"z{i + 1}", x[i] - alpha[i - 1])
        z.append(zi)
        h, why = _selective_terms(s, i, zi, s.sf.f[i])
        if why:
            slack.append((zi * h, why))
        num = -s.c[i] * zi - (s.f[i] - h)
        if i == 0:
            num += s.yr[1]
        else:
            prev = alpha[i - 1]
            num += -s.g[i - 1] * z[i - 1]
            num += sp.Add(*[G.diff(prev, x[k]) * rates[x[k]] for k in range(i)])
            num += _reference_terms(s, prev)
        alpha.append(G.define(f"alpha{i + 1}", num / s.g[i]))
    u = alpha[-1]
    V = sp.Rational(1, 2) * sp.Add(*[zi ** 2 for zi in z])
    V_dot = -sp.Add(*[ci * zi ** 2 for ci, zi in zip(s.c, z)])
    claim = Claim(V_dot, _claim_text(slack),
                  slack=tuple(slack), assumptions=("g_i(x̄_i) ≠ 0",))
    plan = ProofPlan(
        rates=dict(rates, **{}),
        subs={x[k + 1]: z[k + 1] + alpha[k] for k in range(n - 1)},
        keep=_opaque(s, z), keep_derivatives_of=_opaque(s, alpha),
        description="exact symbolic identity in the z-coordinates "
                    "(x_{i+1} = z_{i+1} + α_i; partial derivatives kept as symbols)")
    return _finish(s, "backstepping", (u,), (), (), V, claim, plan,
                   dict(z=tuple(z), alpha=tuple(alpha)))


def _adaptive_common(plant: Plant, options: AdaptiveBacksteppingOptions, method: str):
    s = _setup(plant, options, adaptive=True, method=method)
    p = len(s.sf.theta)
    Gamma, ggains, gsubs = matrix_gain(options.gains, "gamma", p, DEFAULT_GAMMA)
    s.gains.extend(ggains)
    return s, p, Gamma, gsubs


def _finish(s: _Setup, method, control, xi, xi_dot, V, claim, plan, quantities,
            xi0=(), summary=()):
    plant = s.plant
    theta = s.sf.theta
    return Design(
        method=method, plant=plant, states=s.x, inputs=plant.inputs,
        controller_states=tuple(xi), xi0=tuple(xi0), reference=s.reference,
        reference_rates=s.reference_rates,
        reference_map=tuple((0, k) for k in range(len(s.reference))),
        parameters=theta, gains=tuple(s.gains),
        graph=s.graph, control=tuple(control), xi_dot=tuple(xi_dot), lyapunov=V,
        claim=claim, plant_rhs=plant.dynamics, quantities=quantities, proof_plan=plan,
        summary=tuple(summary))


def _estimates(plant: Plant, suffix: str):
    unknown = plant.unknown_parameters
    syms = tuple(sp.Symbol(f"{p.name}_hat{suffix}", real=True) for p in unknown)
    return syms, tuple(p.nominal for p in unknown)


def _adaptive_claim_and_plan(s: _Setup, z, alpha, slack, gsubs):
    """V' = −Σ c_i z_i² and its z-coordinate proof plan, shared by both adaptive methods."""
    x, n, yr, p = s.x, s.n, s.yr, len(s.sf.theta)
    V_dot = -sp.Add(*[ci * zi ** 2 for ci, zi in zip(s.c, z)])
    claim = Claim(V_dot, _claim_text(slack),
                  slack=tuple(slack), assumptions=("Γ = Γᵀ > 0", "β(x) ≠ 0"), proof_subs=gsubs)
    rates = {x[k]: (x[k + 1] if k < n - 1 else s.g[-1] * s.u)
             + sum((s.phi[k][j] * s.sf.theta[j] for j in range(p)), sp.Integer(0)) + s.f[k]
             for k in range(n)}
    plan = ProofPlan(rates=rates,
                     subs={x[k + 1]: z[k + 1] + yr[k + 1] + alpha[k] for k in range(n - 1)},
                     keep=_opaque(s, z), keep_derivatives_of=_opaque(s, alpha),
                     description="exact symbolic identity in the z-coordinates "
                                 "(x_{i+1} = z_{i+1} + y_r^(i) + α_i; partial derivatives "
                                 "kept as symbols)")
    return claim, plan


def tuning_functions(plant: Plant, options: AdaptiveBacksteppingOptions) -> Design:
    """Adaptive backstepping with tuning functions: one estimate θ̂ (THEORY §2).

    Returns
    -------
    Design
        z_i = x_i − y_r^(i−1) − α_{i−1}, u = (α_n + y_r^(n))/β, θ̂' = Γτ_n,
        V = ½Σz_i² + ½θ̃ᵀΓ⁻¹θ̃, V' = −Σc_i z_i².
    """
    s, p, Gamma, gsubs = _adaptive_common(plant, options, "tuning_functions")
    G, x, n, yr = s.graph, s.x, s.n, s.yr
    th_hat, nominal = _estimates(plant, "")
    for v in th_hat + s.reference:
        G.add_base(v)
    theta = sp.Matrix(s.sf.theta)
    TH = sp.Matrix(th_hat)
    z, alpha, w, tau, slack = [], [], [], [], []
    dadth = []          # ∂α_{i}/∂θ̂ as row vectors
    for i in range(n):
        zi = G.define(f"z{i + 1}", x[i] - yr[i] - (alpha[i - 1] if i else 0))
        z.append(zi)
        prev = alpha[i - 1] if i else sp.Integer(0)
        dprev_dx = [G.diff(prev, x[k]) for k in range(i)]
        wi = []
        for j in range(p):
            wij = s.phi[i][j] - sp.Add(*[dprev_dx[k] * s.phi[k][j] for k in range(i)])
            wi.append(G.define(f"w{i + 1}" + (f"_{s.sf.theta[j].name}" if p > 1 else ""), wij))
        w.append(sp.Matrix(wi))
        prev_tau = tau[i - 1] if i else sp.zeros(p, 1)
        tau.append(sp.Matrix([G.define(f"tau{i + 1}" + (f"_{s.sf.theta[j].name}" if p > 1 else ""),
                                       prev_tau[j] + w[i][j] * zi) for j in range(p)]))
        h, why = _selective_terms(s, i, zi, s.sf.f0[i])
        if why:
            slack.append((zi * h, why))
        a = -(z[i - 1] if i else 0) - s.c[i] * zi - (w[i].T * TH)[0] - (s.f[i] - h)
        if i:
            a += sp.Add(*[dprev_dx[k] * (x[k + 1] + s.f[k]) for k in range(i)])
            a += _reference_terms(s, prev)
            dth = sp.Matrix([[G.diff(prev, t) for t in th_hat]])
            a += (dth * Gamma * tau[i])[0]
            for k in range(1, i):            # Σ_{k=2}^{i-1} z_k ∂α_{k-1}/∂θ̂ Γ w_i
                a += z[k] * (dadth[k] * Gamma * w[i])[0]
            dadth.append(dth)
        else:
            dadth.append(sp.zeros(1, p))
        alpha.append(G.define(f"alpha{i + 1}", a))
    u = G.define("u", (alpha[-1] + yr[n]) / s.g[-1])
    xi_dot = tuple(Gamma * tau[-1])
    err = theta - TH
    V = sp.Rational(1, 2) * sp.Add(*[zi ** 2 for zi in z]) + \
        sp.Rational(1, 2) * (err.T * Gamma.inv() * err)[0]
    claim, plan = _adaptive_claim_and_plan(s, z, alpha, slack, gsubs)
    return _finish(s, "tuning_functions", (u,), th_hat, xi_dot, V, claim, plan,
                   dict(z=tuple(z), alpha=tuple(alpha), w=tuple(tuple(c) for c in w),
                        tau=tuple(tuple(c) for c in tau)), xi0=nominal)


def adaptive_backstepping(plant: Plant, options: AdaptiveBacksteppingOptions) -> Design:
    """Overparameterised adaptive backstepping: an estimate θ̂_i per step (THEORY §3).

    Returns
    -------
    Design
        θ̂_i' = Γ w_i z_i, V = ½Σ(z_i² + θ̃_iᵀΓ⁻¹θ̃_i), V' = −Σc_i z_i².
    """
    s, p, Gamma, gsubs = _adaptive_common(plant, options, "adaptive_backstepping")
    G, x, n, yr = s.graph, s.x, s.n, s.yr
    theta = sp.Matrix(s.sf.theta)
    est = [_estimates(plant, str(i + 1)) for i in range(n)]
    TH = [sp.Matrix(e[0]) for e in est]
    for e in est:
        for v in e[0]:
            G.add_base(v)
    for v in s.reference:
        G.add_base(v)
    z, alpha, w, upd, slack = [], [], [], [], []
    for i in range(n):
        zi = G.define(f"z{i + 1}", x[i] - yr[i] - (alpha[i - 1] if i else 0))
        z.append(zi)
        prev = alpha[i - 1] if i else sp.Integer(0)
        dprev_dx = [G.diff(prev, x[k]) for k in range(i)]
        wi = sp.Matrix([G.define(f"w{i + 1}" + (f"_{s.sf.theta[j].name}" if p > 1 else ""),
                                 s.phi[i][j] - sp.Add(*[dprev_dx[k] * s.phi[k][j]
                                                        for k in range(i)]))
                        for j in range(p)])
        w.append(wi)
        upd.append(Gamma * wi * zi)
        h, why = _selective_terms(s, i, zi, s.sf.f0[i])
        if why:
            slack.append((zi * h, why))
        a = -(z[i - 1] if i else 0) - s.c[i] * zi - (wi.T * TH[i])[0] - (s.f[i] - h)
        if i:
            a += sp.Add(*[dprev_dx[k] * (x[k + 1] + s.f[k]) for k in range(i)])
            a += _reference_terms(s, prev)
            for j in range(i):
                a += (sp.Matrix([[G.diff(prev, t) for t in TH[j]]]) * upd[j])[0]
        alpha.append(G.define(f"alpha{i + 1}", a))
    u = G.define("u", (alpha[-1] + yr[n]) / s.g[-1])
    xi = tuple(v for e in est for v in e[0])
    xi0 = tuple(v for e in est for v in e[1])
    xi_dot = tuple(v for col in upd for v in col)
    Ginv = Gamma.inv()
    V = sp.Rational(1, 2) * sp.Add(*[zi ** 2 for zi in z])
    for i in range(n):
        err = theta - TH[i]
        V += sp.Rational(1, 2) * (err.T * Ginv * err)[0]
    claim, plan = _adaptive_claim_and_plan(s, z, alpha, slack, gsubs)
    return _finish(s, "adaptive_backstepping", (u,), xi, xi_dot, V, claim, plan,
                   dict(z=tuple(z), alpha=tuple(alpha), w=tuple(tuple(c) for c in w)), xi0=xi0)
