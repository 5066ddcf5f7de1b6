"""Backstepping for (parametric) strict-feedback plants (docs/theory.md §1–3).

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

from .. import progress
from ..plant.model import Plant
from ..plant.options import AdaptiveBacksteppingOptions, BacksteppingOptions
from . import adaptation as ad
from .gains import given_gain, later_products, matrix_gain, step_gains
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
    kappa: tuple = ()      # nonlinear damping gains κ_i (empty: no damping)
    delta: tuple = ()      # per-state disturbance symbols δ_k (with damping)
    psi: list = None       # ψ_i: the disturbance's regressor in the z_i equation
    weight: tuple = ()     # κ_2..κ_n of eq. 149 (V_i = κ_i V_{i−1} + z_i²/2); () = all 1
    rho: tuple = ()        # ρ_i = Π_{j>i} κ_j: V = Σ ρ_i z_i²/2


def _setup(plant: Plant, options: BacksteppingOptions, *, adaptive: bool, method: str) -> _Setup:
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
    kappa = _damping_gains(options.damping, n)
    gains.extend(kappa)
    opt = options.adaptation if adaptive else None
    # the disturbance x' = f + δ enters the claim with damping (any n), and for n = 1 with a
    # robust modification (its regressor in z_1' is 1: absorbed by half of c_1)
    robust_1 = n == 1 and opt is not None and opt.modification != "none"
    delta = tuple(sp.Symbol(f"delta_{v.name}", real=True) for v in x) \
        if kappa or robust_1 else ()
    weights = _weight_gains(options.weights)
    gains.extend(weights)
    wsym = (sp.Integer(1),) + tuple(w.symbol for w in weights) if weights else \
        (sp.Integer(1),) * n
    rho = later_products(wsym)
    return _Setup(plant, options, sf, graph, x, n, u, yr, reference, rates,
                  tuple(gn.symbol for gn in gains), gains, f, g, phi,
                  tuple(k.symbol for k in kappa), delta, [], wsym, rho)


_WEIGHTED_TEXT = "V' = -Σ ρ_i c_i z_i², ρ_i = Π_{j>i} κ_j (weighted, eq. 149)"


def _weighted(s: _Setup) -> bool:
    return any(w != 1 for w in s.weight[1:])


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
    """Backstepping for a strict-feedback plant with known parameters (docs/theory.md §1).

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
    law_rates = {x[k]: s.f[k] + s.g[k] * (x[k + 1] if k < n - 1 else s.u) for k in range(n)}
    rates = {v: r + _delta(s, k) for k, (v, r) in enumerate(law_rates.items())}  # true plant
    z, alpha, slack = [], [], []
    for i in range(n):
        progress.step(i + 1, n)
        if i == 0:
            zi = G.define("z1", x[0] - s.yr[0])
        else:
            zi = G.define(f"z{i + 1}", x[i] - alpha[i - 1])
        z.append(zi)
        h, why = _selective_terms(s, i, zi, s.sf.f[i])
        if why:
            slack.append((s.rho[i] * zi * h, why))
        num = -s.c[i] * zi - (s.f[i] - h) + _damp(s, i, zi, alpha[i - 1] if i else 0)
        if i == 0:
            num += s.yr[1]
        else:
            prev = alpha[i - 1]
            num += -s.weight[i] * s.g[i - 1] * z[i - 1]      # eq. 149: κ_i g_{i−1} z_{i−1}
            num += sp.Add(*[G.diff(prev, x[k]) * law_rates[x[k]] for k in range(i)])
            num += _reference_terms(s, prev)
        alpha.append(G.define(f"alpha{i + 1}", num / s.g[i]))
    u = alpha[-1]
    V = sp.Rational(1, 2) * sp.Add(*[r * zi ** 2 for r, zi in zip(s.rho, z)])
    V_dot = -sp.Add(*[r * ci * zi ** 2 for r, ci, zi in zip(s.rho, s.c, z)])
    claim = Claim(V_dot, _claim_text(slack) if not _weighted(s) else _WEIGHTED_TEXT,
                  slack=tuple(slack), assumptions=("g_i(x̄_i) ≠ 0",))
    claim, bound, summary = _robust_claim(s, ad.Robust("none"), [], [], z, V, claim)
    plan = ProofPlan(
        rates=dict(rates, **{}),
        subs={x[k + 1]: z[k + 1] + alpha[k] for k in range(n - 1)},
        keep=_opaque(s, z), keep_derivatives_of=_opaque(s, alpha),
        description="exact symbolic identity in the z-coordinates "
                    "(x_{i+1} = z_{i+1} + α_i; partial derivatives kept as symbols)")
    return _finish(s, "backstepping", (u,), (), (), V, claim, plan,
                   dict(z=tuple(z), alpha=tuple(alpha)), summary=summary, ultimate_bound=bound)


def _adaptive_common(plant: Plant, options: AdaptiveBacksteppingOptions, method: str):
    s = _setup(plant, options, adaptive=True, method=method)
    p = len(s.sf.theta)
    Gamma, ggains, gsubs = matrix_gain(options.gains, "gamma", p, DEFAULT_GAMMA)
    s.gains.extend(ggains)
    return s, p, Gamma, gsubs


def _finish(s: _Setup, method, control, xi, xi_dot, V, claim, plan, quantities,
            xi0=(), summary=(), ultimate_bound=None):
    plant = s.plant
    theta = s.sf.theta
    return Design(
        method=method, plant=plant, states=s.x, inputs=plant.inputs,
        controller_states=tuple(xi), xi0=tuple(xi0), reference=s.reference,
        reference_rates=s.reference_rates,
        reference_map=tuple((0, k) for k in range(len(s.reference))),
        parameters=theta, gains=tuple(s.gains),
        graph=s.graph, control=tuple(control), xi_dot=tuple(xi_dot), lyapunov=V,
        claim=claim, plant_rhs=tuple(f + _delta(s, k) for k, f in enumerate(plant.dynamics)),
        quantities=quantities, proof_plan=plan, summary=tuple(summary),
        ultimate_bound=ultimate_bound, uncertain=s.delta,
        disturbance_map=tuple((d, k) for k, d in enumerate(s.delta)),
        rate_check=ultimate_bound is None and _modified(s))


def _estimates(plant: Plant, suffix: str):
    unknown = plant.unknown_parameters
    syms = tuple(sp.Symbol(f"{p.name}_hat{suffix}", real=True) for p in unknown)
    return syms, tuple(p.nominal for p in unknown)


def _adaptive_claim_and_plan(s: _Setup, z, alpha, slack, gsubs):
    """V' = −Σ c_i z_i² and its z-coordinate proof plan, shared by both adaptive methods."""
    x, n, yr, p = s.x, s.n, s.yr, len(s.sf.theta)
    V_dot = -sp.Add(*[r * ci * zi ** 2 for r, ci, zi in zip(s.rho, s.c, z)])
    claim = Claim(V_dot, _claim_text(slack) if not _weighted(s) else _WEIGHTED_TEXT,
                  slack=tuple(slack), assumptions=("Γ = Γᵀ > 0", "β(x) ≠ 0"), proof_subs=gsubs)
    rates = {x[k]: (x[k + 1] if k < n - 1 else s.g[-1] * s.u)
             + sum((s.phi[k][j] * s.sf.theta[j] for j in range(p)), sp.Integer(0)) + s.f[k]
             + _delta(s, k) for k in range(n)}
    plan = ProofPlan(rates=rates,
                     subs={x[k + 1]: z[k + 1] + yr[k + 1] + alpha[k] for k in range(n - 1)},
                     keep=_opaque(s, z), keep_derivatives_of=_opaque(s, alpha),
                     description="exact symbolic identity in the z-coordinates "
                                 "(x_{i+1} = z_{i+1} + y_r^(i) + α_i; partial derivatives "
                                 "kept as symbols)")
    return claim, plan


def tuning_functions(plant: Plant, options: AdaptiveBacksteppingOptions) -> Design:
    """Adaptive backstepping with tuning functions: one estimate θ̂ (docs/theory.md §2).

    Returns
    -------
    Design
        z_i = x_i − y_r^(i−1) − α_{i−1}, u = (α_n + y_r^(n))/β, θ̂' = Γτ_n,
        V = ½Σz_i² + ½θ̃ᵀΓ⁻¹θ̃, V' = −Σc_i z_i². With ``weights`` (eq. 149, docs/theory.md
        §12): V = ½Σρ_i z_i² + ½θ̃ᵀΓ⁻¹θ̃, τ_i = τ_{i−1} + ρ_i w_i z_i, V' = −Σρ_i c_i z_i².
        With projection at n ≥ 2 (docs/theory.md §10): θ̂' = Proj(Γτ_n), α_i holds
        ∂α_{i−1}/∂θ̂ Proj(Γτ_i) and w_i∘e_i in its cross terms (:func:`_proj_increment`), so
        that Proj(Γτ_n) − Proj(Γτ_i) = Σ_{j>i} ρ_j z_j Γ(w_j∘e_j) cancels as Γτ_n − Γτ_i does;
        V' = −Σρ_i c_i z_i² + the projection's slack (≤ 0 given θ in its bounds).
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
        progress.step(i + 1, n)
        zi = G.define(f"z{i + 1}", x[i] - yr[i] - (alpha[i - 1] if i else 0))
        z.append(zi)
        if i == 0:
            rob = _robust(s, Gamma, "tuning_functions", zi)
            leak = ad.leakage(rob, ad.Estimate(th_hat, s.sf.theta, nominal, Gamma, None))
            proj = rob.mode == "projection" and n > 1
            if proj:        # Proj(Γτ_i) in α_i: the C^(n−2) layers, named once (§10)
                smooth = n - 2
                ramps = ad.projection_layers(G, ad.Estimate(
                    th_hat, s.sf.theta, nominal, Gamma, None, bounds=rob.bounds,
                    smoothness=smooth), "theta_hat")
                roots = []
        prev = alpha[i - 1] if i else sp.Integer(0)
        dprev_dx = [G.diff(prev, x[k]) for k in range(i)]
        wi = []
        for j in range(p):
            wij = s.phi[i][j] - sp.Add(*[dprev_dx[k] * s.phi[k][j] for k in range(i)])
            wi.append(G.define(f"w{i + 1}" + (f"_{s.sf.theta[j].name}" if p > 1 else ""), wij))
        w.append(sp.Matrix(wi))
        prev_tau = tau[i - 1] if i else sp.zeros(p, 1)
        # weighted (eq. 149): τ_i = τ_{i−1} + ρ_i w_i z_i, since V ⊃ Σ ρ_i z_i²/2
        tau.append(sp.Matrix([G.define(f"tau{i + 1}" + (f"_{s.sf.theta[j].name}" if p > 1 else ""),
                                       prev_tau[j] + s.rho[i] * w[i][j] * zi) for j in range(p)]))
        if proj:
            sfx = [f"_{t.name}" if p > 1 else "" for t in s.sf.theta]
            roots.append([G.define(f"tau{i + 1}_root{sfx[j]}",
                                   sp.sqrt(tau[i][j] ** 2 + ad.PROJECTION_SMOOTHING ** 2))
                          for j in range(p)])
        h, why = _selective_terms(s, i, zi, s.sf.f0[i])
        if why:
            slack.append((s.rho[i] * zi * h, why))
        a = -(s.weight[i] * z[i - 1] if i else 0) - s.c[i] * zi - (w[i].T * TH)[0] - (s.f[i] - h)
        a += _damp(s, i, zi, prev)
        if i:
            a += sp.Add(*[dprev_dx[k] * (x[k + 1] + s.f[k]) for k in range(i)])
            a += _reference_terms(s, prev)
            dth = sp.Matrix([[G.diff(prev, t) for t in th_hat]])
            if proj:
                # Proj(Γτ_i) in place of Γτ_i, and w_i scaled by e_i = 1 − s⁺D⁺_i − s⁻D⁻_i,
                # Proj(Γτ_i) − Proj(Γτ_(i−1)) = ρ_i z_i Γ(w_i∘e_i) (D± the divided differences
                # of g±(τ) = (τ ± √(τ² + m²))/2 between τ_(i−1) and τ_i): the cross terms
                # cancel as for Γτ_i (docs/theory.md §10)
                a += (dth * _proj_rate(Gamma, ramps, tau[i], roots[i]))[0]
                wi_k = w[i] if i < 2 else _proj_increment(
                    G, ramps, w[i], tau[i - 1], tau[i], roots[i - 1], roots[i], f"e{i + 1}", sfx)
            else:
                a += (dth * Gamma * (tau[i] - leak))[0]     # θ̂' with τ_n replaced by τ_i
                wi_k = w[i]
            for k in range(1, i):            # Σ_{k=2}^{i-1} ρ_k z_k ∂α_{k-1}/∂θ̂ Γ w_i
                a += s.rho[k] * z[k] * (dadth[k] * Gamma * wi_k)[0]
            dadth.append(dth)
        else:
            dadth.append(sp.zeros(1, p))
        alpha.append(G.define(f"alpha{i + 1}", a))
    u = G.define("u", (alpha[-1] + yr[n]) / s.g[-1])
    est = ad.Estimate(th_hat, s.sf.theta, nominal, Gamma, tau[-1], bounds=rob.bounds,
                      smoothness=smooth if proj else None)
    xi_dot, layers = ad.update(G, rob, est, "theta_hat", ramps=ramps if proj else None)
    err = theta - TH
    V = sp.Rational(1, 2) * sp.Add(*[r * zi ** 2 for r, zi in zip(s.rho, z)]) + \
        sp.Rational(1, 2) * (err.T * Gamma.inv() * err)[0]
    claim, plan = _adaptive_claim_and_plan(s, z, alpha, slack, gsubs)
    claim, bound, summary = _robust_claim(s, rob, [est], [layers], z, V, claim)
    return _finish(s, "tuning_functions", (u,), th_hat, tuple(xi_dot), V, claim, plan,
                   dict(z=tuple(z), alpha=tuple(alpha), w=tuple(tuple(c) for c in w),
                        tau=tuple(tuple(c) for c in tau)), xi0=nominal, summary=summary,
                   ultimate_bound=bound)


def _proj_rate(Gamma, ramps, tau_i, root_i) -> sp.Matrix:
    """Proj(Γτ_i) = Γ(τ_i − s⁺g⁺(τ_i) − s⁻g⁻(τ_i)) componentwise, g± = (τ ± √(τ² + m²))/2."""
    return sp.Matrix([Gamma[j, j] * (t - up * (t + r) / 2 - dn * (t - r) / 2)
                      for j, ((up, dn), t, r) in enumerate(zip(ramps, tau_i, root_i))])


def _proj_increment(G, ramps, w_i, tau_a, tau_b, root_a, root_b, name, sfx) -> sp.Matrix:
    """w_i∘e_i with e_i = 1 − s⁺D⁺ − s⁻D⁻ and D± = (1 ± (τ_a + τ_b)/(r_a + r_b))/2: the
    divided differences (g±(τ_b) − g±(τ_a))/(τ_b − τ_a), since r_b − r_a = (τ_b² − τ_a²)/(r_a
    + r_b) (r² = τ² + m²; r_a + r_b ≥ 2m > 0, no division by τ_b − τ_a = ρ_i w_i z_i)."""
    out = []
    for j, ((up, dn), w, a, b, ra, rb) in enumerate(zip(ramps, w_i, tau_a, tau_b, root_a,
                                                        root_b)):
        q = G.define(f"{name}_ratio{sfx[j]}", (a + b) / (ra + rb))
        e = G.define(f"{name}{sfx[j]}", 1 - up * (1 + q) / 2 - dn * (1 - q) / 2)
        out.append(w * e)
    return sp.Matrix(out)


def adaptive_backstepping(plant: Plant, options: AdaptiveBacksteppingOptions) -> Design:
    """Overparameterised adaptive backstepping: an estimate θ̂_i per step (docs/theory.md §3).

    Returns
    -------
    Design
        θ̂_i' = Γ w_i z_i, V = ½Σ(z_i² + θ̃_iᵀΓ⁻¹θ̃_i), V' = −Σc_i z_i². With ``weights``
        (eq. 149): V = ½Σρ_i(z_i² + θ̃_iᵀΓ⁻¹θ̃_i), the same law, V' = −Σρ_i c_i z_i².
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
    z, alpha, w, upd, slack, ests, layers = [], [], [], [], [], [], []
    for i in range(n):
        progress.step(i + 1, n)
        zi = G.define(f"z{i + 1}", x[i] - yr[i] - (alpha[i - 1] if i else 0))
        z.append(zi)
        prev = alpha[i - 1] if i else sp.Integer(0)
        dprev_dx = [G.diff(prev, x[k]) for k in range(i)]
        wi = sp.Matrix([G.define(f"w{i + 1}" + (f"_{s.sf.theta[j].name}" if p > 1 else ""),
                                 s.phi[i][j] - sp.Add(*[dprev_dx[k] * s.phi[k][j]
                                                        for k in range(i)]))
                        for j in range(p)])
        w.append(wi)
        if i == 0:
            rob = _robust(s, Gamma, "adaptive_backstepping", zi)
        # weighted (eq. 149): V_i = κ_i V_{i−1} + ½(z_i² + θ̃_iᵀΓ⁻¹θ̃_i), so θ̃_i carries ρ_i
        # α_{i+2}..α_n differentiate θ̂_i' (n − i − 2 times, 0-based i): from n = 3 the
        # projection is C^k, k = n − i − 2 (n ≤ 2: the Lipschitz ramps, never differentiated)
        ests.append(ad.Estimate(est[i][0], s.sf.theta, est[i][1], Gamma, wi * zi,
                                mu=s.rho[i], bounds=rob.bounds, law=Gamma * wi * zi,
                                smoothness=max(0, n - i - 2) if n > 2 else None))
        law, lay = ad.update(G, rob, ests[-1], f"theta_hat{i + 1}")
        upd.append(sp.Matrix(law))
        layers.append(lay)
        h, why = _selective_terms(s, i, zi, s.sf.f0[i])
        if why:
            slack.append((s.rho[i] * zi * h, why))
        a = -(s.weight[i] * z[i - 1] if i else 0) - s.c[i] * zi - (wi.T * TH[i])[0] - (s.f[i] - h)
        a += _damp(s, i, zi, prev)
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
    V = sp.Integer(0)
    for i in range(n):
        err = theta - TH[i]
        V += s.rho[i] * sp.Rational(1, 2) * (z[i] ** 2 + (err.T * Ginv * err)[0])
    claim, plan = _adaptive_claim_and_plan(s, z, alpha, slack, gsubs)
    claim, bound, summary = _robust_claim(s, rob, ests, layers, z, V, claim)
    return _finish(s, "adaptive_backstepping", (u,), xi, xi_dot, V, claim, plan,
                   dict(z=tuple(z), alpha=tuple(alpha), w=tuple(tuple(c) for c in w)), xi0=xi0,
                   summary=summary, ultimate_bound=bound)


# -- robust adaptation (docs/theory.md §10) --------------------------------------------------------
def _robust(s: _Setup, Gamma, method, z1):
    """The ``design.adaptation`` modification, checked against the order: the recursion
    differentiates θ̂' (through α_i) n − 2 times (adaptive backstepping; tuning functions:
    the leakage through Γ(τ_i − ρ(θ̂ − θ0))), so above n = 2 the law must be smooth: e1 uses
    ν|z_1| up to n = 2 and ν√(z_1² + ε²) above (or whenever ``epsilon`` is given); adaptive
    backstepping's projection is C^k from n = 3 (see :func:`ad.update`); tuning functions
    use Proj(Γτ_i) in α_i from n = 2 with C^(n−2) layers (:func:`tuning_functions`)."""
    opt = s.options.adaptation
    # e1 above order 2 (or with epsilon given): the smooth leakage ν√(z1² + ε²), C^∞
    smooth = opt.modification == "e1" and (s.n > 2 or opt.epsilon is not None)
    rob = ad.robust(opt, z1, graph=s.graph, smooth=smooth)
    bounds = None
    if rob.mode == "projection":
        bounds = ad.check_projection(s.plant, rob, Gamma)
    return ad.Robust(rob.mode, rob.rho, rob.gains, rob.origin, bounds) if bounds else rob


def _modified(s: _Setup) -> bool:
    """Damping or a σ/e1 leakage: the claim is a bound that may be positive."""
    opt = getattr(s.options, "adaptation", None)
    return bool(s.kappa) or (opt is not None and opt.modification in ("sigma", "e1"))


def _robust_claim(s: _Setup, rob, ests, layers, z, V, claim):
    """The claim of the modified law and the damping: (Claim, ultimate bound in V or None,
    summary lines). The disturbance δ (if the design carries it) enters every case."""
    if not rob.active and not s.kappa:
        return claim, None, ()
    s.gains.extend(rob.gains)
    sel = tuple(claim.slack)

    def make(V_dot, text, slack, extra_assumptions=()):
        return Claim(V_dot, text, slack=sel + tuple(slack),
                     assumptions=tuple(claim.assumptions) + tuple(extra_assumptions),
                     proof_subs=claim.proof_subs)
    if rob.mode == "e1" and s.delta and not s.kappa and rob.norm is None:
        return _e1_claim_1(s, rob, ests, z, make)
    d_dist, dslack, rates = _damping_claim(s, z)
    if rob.norm is not None:
        lc = ad.smooth_e1_claim(rob, ests, V, rates, d_extra=d_dist)
        new = make(lc.V_dot, lc.text + (" (nonlinear damping)" if s.kappa else ""),
                   lc.slack + dslack)
        if lc.c0 is None:
            return new, None, (new.text,)
        return new, lc.d / lc.c0, (f"e1-modification (smooth leakage ν√(z1² + ε²)): V' ≤ -c0 V "
                                   f"+ d with c0 = {lc.c0}, d = {lc.d}; ultimate bound V ≤ d/c0",)
    W = sp.Add(*[c * q for c, _, q in rates])
    damp = " (nonlinear damping)" if s.kappa else ""
    if rob.mode == "projection":
        extra = [x for e, lay in zip(ests, layers) for x in ad.projection_slack(e, lay)] + \
            list(dslack)
        boxes = "; ".join(f"{p.name}_hat ∈ [{lo}, {hi}]" for p, ((lo, hi), _) in
                          zip(s.plant.unknown_parameters, ad.projection_boxes(ests[0])))
        text = (f"V' ≤ {-W + d_dist}, θ̂ ∈ Ω_ε always ({boxes}: the bounds widened by the "
                f"boundary layer), given θ in the box of the bounds{damp}")
        new = make(-W + d_dist, text, extra, ("θ ∈ Ω (the box of bounds)", "Γ diagonal"))
        # θ̂ ∈ Ω_ε and θ ∈ Ω bound V_θ ≤ M; W ≥ c0(V − V_θ) ≥ c0(V − M): V' ≤ 0 for V ≥ M + d/c0
        c0 = sp.Min(*[w / v for w, v, _ in rates])
        M = sum((ad.theta_error_bound(e) for e in ests), sp.Integer(0))
        bound = M + d_dist / c0
        return new, bound, (f"projection onto the bounds: {boxes} (boundary layer "
                            f"{ad.PROJECTION_LAYER} of each width); V' ≤ 0 whenever V > "
                            f"{bound} (θ̃ bounded by the boxes)",)
    if not rob.active and ests:
        new = make(-W + d_dist, f"V' ≤ {-W + d_dist}{damp}; {ad.NO_LEVEL_DRIFT}", dslack)
        return new, None, ("nonlinear damping: " + new.text,)
    if not rob.active:
        lc = ad.decay_claim(rates, V, d_dist)
    else:
        lc = ad.leak_claim(rob, ests, V, rates, d_extra=d_dist)
    new = make(lc.V_dot, lc.text + damp, lc.slack + dslack)
    if lc.c0 is not None:
        what = "σ-modification" if rob.active else "nonlinear damping"
        return new, lc.d / lc.c0, (f"{what}: V' ≤ -c0 V + d with c0 = {lc.c0}, d = {lc.d}; "
                                   f"ultimate bound V ≤ d/c0",)
    if rob.mode == "e1" and not s.kappa:
        bound = _e1_level(s, rob, ests)
        if bound is not None:
            return new, bound, ("e1-modification: V' ≤ 0 whenever V > " + str(bound),)
    why = ("the damping's d does not vanish with z1 while the e1 leakage does"
           if rob.mode == "e1" and s.kappa else "Γ is not diagonal")
    new = make(lc.V_dot, f"{new.text}; {ad.no_level(why)}", lc.slack + dslack)
    return new, None, (new.text,)


def _e1_claim_1(s: _Setup, rob, ests, z, make):
    """n = 1, e1, disturbed: V' = −c z² + zδ − (ν|z|/2)(|θ̃|² − D²) − (ν|z|/2)|θ̂ − θ0|²
    ≤ −|z|(c|z| + (ν/2)|θ̃|² − (ν/2)D² − |δ|) (zδ ≤ |z||δ|). V' > 0 needs
    c|z| + (ν/2)|θ̃|² < K = (ν/2)D² + |δ|: |z| < K/c, |θ̃|² < 2K/ν, so V' ≤ 0 whenever
    V > K²/(2c²) + K/(ν min γ_j)."""
    (est,) = ests
    c, z1, d1 = s.c[0], z[0], s.delta[0]
    decay, dd, sl = ad.leak_terms(rob, est)
    V_dot = -c * z1 ** 2 - decay + dd + sp.Abs(z1) * sp.Abs(d1)
    slack = (sl, (z1 * d1 - sp.Abs(z1) * sp.Abs(d1), "z1·δ ≤ |z1||δ|"))
    new = make(V_dot, f"V' ≤ {V_dot} (e1-modification, disturbed)", slack)
    nu = rob.gains[0].symbol
    D2 = sp.Add(*[(t - t0) ** 2 for t, t0 in zip(est.true, est.nominal)])
    K = nu * D2 / 2 + sp.Abs(d1)
    Gm = est.Gamma
    if not ad.diagonal(Gm):
        new = make(V_dot, f"{new.text}; {ad.no_level('Γ is not diagonal')}", slack)
        return new, None, (new.text,)
    gmin = sp.Min(*[Gm[j, j] for j in range(Gm.rows)])
    bound = K ** 2 / (2 * c ** 2) + K / (nu * gmin)
    return new, bound, (f"e1-modification: V' ≤ 0 whenever V > {bound} "
                        f"(with |{d1}| its supremum)",)


def _e1_level(s: _Setup, rob, ests):
    """V̄ with V' ≤ 0 whenever V > V̄, for ρ = ν|z_1|.

    With V = Σρ_i z_i²/2 + Σ_k (μ_k/2)θ̃_kᵀΓ⁻¹θ̃_k (ρ_i the eq. 149 weights, μ_k the estimate's
    weight), V' ≤ −Σρ_i c_i z_i² − (ν|z_1|/2)Σ_k μ_k(|θ̃_k|² − D²), D = |θ − θ0|, M = Σ_k μ_k.
    V' > 0 needs Σ_k μ_k|θ̃_k|² < M D² and Σρ_i c_i z_i² < ν|z_1| M D²/2, so |z_1| < r =
    νMD²/(2ρ_1c_1) and Σρ_i c_i z_i² < ρ_1c_1 r²: V < ρ_1c_1 r²/(2 min c_i) + M D²/(2 min γ_j).
    """
    nu = rob.gains[0].symbol
    M = sp.Add(*[e.mu for e in ests])
    D2 = sp.Add(*[(t - t0) ** 2 for t, t0 in zip(ests[0].true, ests[0].nominal)])
    r1 = s.rho[0] * s.c[0]
    r = nu * M * D2 / (2 * r1)
    Gm = ests[0].Gamma
    gmin = sp.Min(*[Gm[j, j] for j in range(Gm.rows)]) if ad.diagonal(Gm) else None
    if gmin is None:
        return None
    return r1 * r ** 2 / (2 * sp.Min(*s.c)) + M * D2 / (2 * gmin)


# -- nonlinear damping (docs/theory.md §11) --------------------------------------------------------
def _damping_gains(damping, n: int) -> list:
    """``design.damping: κ`` (a scalar or one per step) as gains kappa1..kappan, or []."""
    if damping is None:
        return []
    return [given_gain(f"kappa{i + 1}", v) for i, v in enumerate(damping.values)]


def _delta(s: _Setup, k: int):
    return s.delta[k] if s.delta else sp.Integer(0)


def _damp(s: _Setup, i: int, zi, prev):
    """−κ_i|ψ_i|² z_i, ψ_i = ∂z_i/∂x (the regressor of x' = f + δ in the z_i equation):
    (−∂α_{i−1}/∂x_1, …, −∂α_{i−1}/∂x_{i−1}, 1, 0, …)."""
    if not s.kappa:
        return sp.Integer(0)
    psi = [-s.graph.diff(prev, s.x[k]) for k in range(i)] + [sp.Integer(1)] + \
        [sp.Integer(0)] * (s.n - i - 1)
    s.psi.append(psi)
    sq = s.graph.define(f"psi{i + 1}_sq", sp.Add(*[p ** 2 for p in psi]))
    return -s.kappa[i] * sq * zi


def _damping_claim(s: _Setup, z):
    """(d, slack, rates) of the disturbance x' = f + δ: with damping, z_iψ_iᵀδ − κ_i|ψ_i|²z_i² =
    −κ_i|ψ_i z_i − δ/(2κ_i)|² + |δ|²/(4κ_i), d = Σ_i |δ|²/(4κ_i); for n = 1 without damping
    z_1δ_1 − (c_1/2)z_1² = −(c_1/2)(z_1 − δ_1/c_1)² + δ_1²/(2c_1), leaving c_1/2 for the decay.
    ``rates``: the (w_i, v_i, q_i) left for the comparison with V (see ad.leak_claim)."""
    half = sp.Rational(1, 2)
    rho = s.rho or (sp.Integer(1),) * s.n
    rates = [(r * ci, r * half, zi ** 2) for r, ci, zi in zip(rho, s.c, z)]
    if not s.delta:
        return sp.Integer(0), (), rates
    if not s.kappa:
        c, z1, d1 = s.c[0], z[0], s.delta[0]
        slack = ((-(c / 2) * (z1 - d1 / c) ** 2,
                  "−(c1/2)(z1 − δ_x1/c1)² ≤ 0 (half of c1 absorbs the disturbance)"),)
        return d1 ** 2 / (2 * c), slack, [(c / 2, half, z1 ** 2)]
    d, slack = ad.damping_squares(
        (r, k, [(p * zi, dk) for p, dk in zip(psi, s.delta)], _DAMPING_SQUARE.format(i=i + 1))
        for i, (r, k, psi, zi) in enumerate(zip(rho, s.kappa, s.psi, z)))
    return d, slack, rates


#: the slack text of step i's completed damping square (one chain, triangular chains)
_DAMPING_SQUARE = "−κ{i}|ψ{i} z{i} − δ/(2κ{i})|² ≤ 0 (completing the square of the damping term)"


# -- weighted Lyapunov functions (eq. 149) -------------------------------------------------------
def _weight_gains(weights) -> list:
    """``design.weights``: κ_2..κ_n of eq. 149 as gains weight2..weightn, or []."""
    if weights is None:
        return []
    return [given_gain(f"weight{i + 2}", v) for i, v in enumerate(weights.values)]
