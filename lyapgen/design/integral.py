"""Adaptive control with an integral Lyapunov function (docs/theory.md §8, eq. 125–141, corrected).

Plant: the chain x_i' = x_{i+1} (i < n), m(x) x_n' = f(x) + u (n = 1: m(x) x' = f(x) + u),
with m = θᵀω_m + m_0 > 0 and f = θᵀω_f + f_0 linear in the unknown θ, weighting
α(x) > 0. With e_k = x_{k+1} − y_d^(k), the filtered error s = e_{n−1} + Σ_{k<n−1} λ_k e_k
(λ_k the coefficients of (p + Λ)^{n−1}; s = e for n = 1) and ν = y_d^(n−1) − Σ λ_k e_k,
x_n = s + ν and, with m_α = m α,

    V_0 = ∫_0^s σ m_α(x̄_{n−1}, σ + ν) dσ,            V_0' = sα[θᵀω + ω_0 + u],
    ω   = ω_f − (ν'/α) J + (1/α) Σ_{i<n} x_{i+1} K_i,
    J   = ∫_0^1 ω_m α(x̄, ν + s t) dt,   K_i = s ∫_0^1 t ∂_{x_i}(ω_m α)(x̄, ν + s t) dt,
    u   = −k s/α − θ̂ᵀω − ω_0,   θ̂' = Γ ω α s,
    V   = V_0 + ½ θ̃ᵀΓ⁻¹θ̃,     V' = −k s².

(ω_0 the same with f_0, m_0 α; ν' = y_d^(n) − Σ λ_k e_{k+1} is known; for n = 1,
ν = y_d and there are no K_i.) After σ = s·t no law divides by s; the integrals are
emitted in closed form or by Gauss–Legendre quadrature (:mod:`.integrals`).

What is proven. The exact symbolic identity keeps V_0, J, K opaque and uses only the
identities of the exact integrals (differentiation under the integral sign and the
fundamental theorem of calculus): ∂V_0/∂x_n = s α m; ∂V_0/∂x_i = s θᵀK_i + λ_{i−1} s θᵀJ
(i < n); ∂V_0/∂y_d^(k) = −λ_k s θᵀJ (k < n−1), −s θᵀJ (k = n−1); θᵀ(·) includes the
known part. So V' = −k s² is proven for the exact integrals whatever their form; the
randomised test evaluates the exact integrals (mpmath quadrature). The emitted
quadrature differs from them by its error, which the summary reports as measured at
sample points; the claim's assumptions say so.
"""
from __future__ import annotations

import random

import sympy as sp

from ..plant.model import Plant
from ..plant.model import design_error as _err
from ..plant.options import IntegralOptions
from . import adaptation as ad
from .gains import matrix_gain, scalar_gain
from .graph import Graph
from .integrals import NU_VAR, QUADRATURE_NODES, S_VAR, Integrals
from .result import Claim, Design, ProofPlan
from .structure import check_linear_in

DEFAULT_K = 1
DEFAULT_GAMMA = 1
DEFAULT_LAMBDA = 1
SAMPLES = 201


def _key_expr(options: IntegralOptions, key: str):
    """The expression of ``design.<key>`` (inertia, force, weighting), or None."""
    opt = getattr(options, key)
    return None if opt is None else opt.expr


def _affine(plant: Plant, key: str, expr, theta, what: str):
    """expr = Σ θ_j w_j + w_0 with w free of θ; refuse otherwise."""
    check_linear_in(plant, key, expr, theta, what)
    w = [sp.expand(sp.diff(expr, th)) for th in theta]
    w0 = sp.expand(expr - sp.Add(*[th * wj for th, wj in zip(theta, w)]))
    if any(wj.has(*theta) for wj in w) or w0.has(*theta):
        raise _err(plant, key, f"{what} is not linear in the unknown parameters")
    return [sp.simplify(wj) if sp.count_ops(wj) < 60 else wj for wj in w], w0


def _decompose(plant: Plant, options: IntegralOptions, x, u, theta, index: int = 0):
    """(m, f, where) with x' = (f + u)/m, from the keys or derived from the dynamics
    (``x`` is the state whose dynamics, ``plant.dynamics[index]``, carry the input)."""
    dyn = plant.dynamics[index]
    if not sp.expand(sp.diff(dyn, u, 2)) == 0 or sp.diff(dyn, u) == 0:
        raise _err(plant, f"dynamics.{x.name}", "the dynamics must be affine in the input: "
                                                "m(x) x' = f(x) + u")
    b = sp.cancel(sp.diff(dyn, u))
    a = sp.cancel(dyn - b * u)
    m_key, f_key = _key_expr(options, "inertia"), _key_expr(options, "force")
    m = sp.cancel(1 / b) if m_key is None else m_key
    if f_key is None:
        f = sp.cancel(a * m)
    else:
        f = f_key
    # the decomposition must reproduce the dynamics
    diff = sp.cancel(sp.together((f + u) / m - dyn))
    if diff != 0 and sp.simplify(diff) != 0:
        key = "design.force" if f_key is not None else "design.inertia"
        raise _err(plant, key, f"(force + u)/inertia = ({f} + {u})/({m}) is not the plant's "
                               f"{x.name}' = {dyn}")
    if m_key is None:
        m = sp.factor_terms(sp.expand(m))
    return m, f, ("design.inertia" if m_key is not None else f"dynamics.{x.name}",
                  "design.force" if f_key is not None else f"dynamics.{x.name}")


def _positive(plant: Plant, key: str, expr, xs, what: str, values: dict, where: str):
    """Refuse ``expr`` ≤ 0 somewhere; return how positivity was established.

    Proven when SymPy's sign rules decide it; otherwise sampled: for one state on a
    grid of ``SAMPLES`` points of [-10, 10], for several at the origin and random points
    of [-10, 10]^n (not a proof; the note says so).
    """
    e = expr.xreplace(values)
    names = xs[0].name if len(xs) == 1 else "(" + ", ".join(v.name for v in xs) + ")"
    box = "[-10, 10]" + (f"^{len(xs)}" if len(xs) > 1 else "")
    if e.is_positive:
        return f"{what} > 0 for every real {names} ({where}; SymPy sign argument)"
    f = sp.lambdify(list(xs), e, modules="math")
    rng = random.Random(3)
    for k in range(SAMPLES):
        if len(xs) == 1:
            pt = [-10 + 20 * k / (SAMPLES - 1)]
        else:
            pt = [0.0] * len(xs) if k == 0 else [rng.uniform(-10, 10) for _ in xs]
        try:
            val = float(f(*pt))
        except (ZeroDivisionError, OverflowError, ValueError):
            val = float("nan")
        if not val > 0:
            at = ", ".join(f"{v.name} = {p:.4g}" for v, p in zip(xs, pt))
            raise _err(plant, key, f"{what} = {expr} must be positive, but at {where} it is "
                                   f"{val:.4g} at {at}")
    return f"{what} > 0 at {where} on {SAMPLES} samples of {names} ∈ {box} (not proven)"


def _smaller(e):
    return sp.simplify(e) if sp.count_ops(e) < 80 else e


def integral_adaptive(plant: Plant, options: IntegralOptions) -> Design:
    """Adaptive control of the chain x_i' = x_{i+1}, m(x)x_n' = f(x) + u (docs/theory.md §8).

    Parameters
    ----------
    plant : Plant
        n states in the chain form of eq. 140–141 (n = 1: m(x)x' = f(x) + u), one input
        u, unknown θ with m, f linear in θ; design keys ``inertia`` (m), ``force`` (f) —
        checked against the dynamics, derived from them when omitted — and
        ``weighting`` (α(x) > 0, default 1); gains k, gamma and (n ≥ 2) Lambda.
        ``output: x1`` tracks y_d(t) (REFERENCE yr, yr_d1, ..., yr_dn); without it x → 0.

    Returns
    -------
    Design
        u = −k s/α − θ̂ᵀω − ω_0, θ̂' = Γωαs, V = V_0 + ½θ̃ᵀΓ⁻¹θ̃, V' = −k s²
        (see the module docstring; s = e for n = 1).

    Raises
    ------
    DesignError
        More than one input, not the chain form, dynamics not affine in u, m or f not
        linear in θ, m or α not positive, a decomposition that does not reproduce the
        dynamics, Lambda for one state, an estimate name that clashes.
    """
    options.refuse("cancellation")
    if len(plant.inputs) != 1:
        raise _err(plant, "inputs", "integral_adaptive takes one input: m(x) x' = f(x) + u, or "
                                    "the chain form of eq. 140-141")
    xs = tuple(plant.states)
    n = len(xs)
    u = plant.inputs[0]
    if n == 1 and "Lambda" in options.gains:
        raise options.gains.get("Lambda").error("Lambda (the filtered-error polynomial "
                                                "(p + Lambda)^(n-1)) needs the chain form with "
                                                "n >= 2 states; this plant has one")
    for i in range(n - 1):
        if sp.expand(plant.dynamics[i] - xs[i + 1]) != 0:
            raise _err(plant, f"dynamics.{xs[i].name}",
                       f"integral_adaptive with {n} states needs the chain form of eq. 140-141 "
                       f"({xs[i].name}' = {xs[i + 1].name}, the input only in "
                       f"{xs[-1].name}'), got {xs[i].name}' = {plant.dynamics[i]}")
    xn = xs[-1]
    theta = plant.unknowns
    if not theta:
        raise _err(plant, "parameters", "integral_adaptive estimates unknown parameters, but none "
                                        "is declared unknown")
    m, f, (m_key, f_key) = _decompose(plant, options, xn, u, theta, index=n - 1)
    wm, m0 = _affine(plant, m_key, m, theta, "the inertia m(x)")
    wf, f0 = _affine(plant, f_key, f, theta, "the force f(x)")
    alpha = _key_expr(options, "weighting")
    alpha = sp.Integer(1) if alpha is None else alpha
    if alpha.has(*theta):
        raise _err(plant, "design.weighting", "the weighting α(x) must not depend on unknown "
                                              "parameters")
    nominal = {p.symbol: p.nominal for p in plant.unknown_parameters}
    notes = [_positive(plant, "design.weighting", alpha, xs, "the weighting α(x)", {}, "every x")]
    if m.is_positive:
        notes.append(f"m(x) > 0 for every real {xs[0].name if n == 1 else 'x'} and every θ of "
                     "the declared signs (SymPy sign argument)")
    else:
        notes.append(_positive(plant, m_key, m, xs, "the inertia m(x)", nominal,
                               "the nominal parameters"))
        if plant.simulation is not None:
            notes.append(_positive(plant, m_key, m, xs, "the inertia m(x)",
                                   dict(plant.simulation.parameters),
                                   "the true parameters of simulation.parameters"))
        notes.append("m(x) > 0 is assumed for the true parameters (not provable from the file)")

    # reference y_d, y_d', ..., y_d^(n) (the law needs ν', hence y_d^(n))
    if plant.output is not None:
        if plant.output != xs[0]:
            raise _err(plant, "output", f"the tracked output must be the first state "
                                        f"{xs[0].name}")
        reference = tuple(sp.Symbol("yr" if k == 0 else f"yr_d{k}", real=True)
                          for k in range(n + 1))
        rates = tuple(list(reference[1:]) + [sp.Symbol(f"yr_d{n + 1}", real=True)])
        rmap = tuple((0, k) for k in range(n + 1))
        yd = list(reference)
    else:
        reference, rates, rmap = (), (), ()
        yd = [sp.Integer(0)] * (n + 1)

    k_gain = scalar_gain(options.gains, "k", DEFAULT_K)
    l_gain = scalar_gain(options.gains, "Lambda", DEFAULT_LAMBDA) if n > 1 else None
    Gamma, g_gains, g_subs = matrix_gain(options.gains, "gamma", len(theta), DEFAULT_GAMMA)
    k = k_gain.symbol
    lam = [sp.binomial(n - 1, j) * l_gain.symbol ** (n - 1 - j) for j in range(n - 1)]
    hats = tuple(sp.Symbol(f"{pp.name}_hat", real=True) for pp in plant.unknown_parameters)
    for h in hats:
        if h.name in plant.names():
            raise _err(plant, "parameters", f"the estimate name '{h.name}' clashes with a declared "
                                            "name")
    xi0 = tuple(pp.nominal for pp in plant.unknown_parameters)

    graph = Graph(list(xs) + list(reference) + list(hats))
    e_expr = [xs[j] - yd[j] for j in range(n)]                 # e_k = x_{k+1} − y_d^(k)
    e_sym = [graph.define("e" if j == 0 else f"e_d{j}", e_expr[j]) for j in range(n)]
    s_expr = e_expr[n - 1] + sp.Add(*[lam[j] * e_expr[j] for j in range(n - 1)])
    nu_expr = yd[n - 1] - sp.Add(*[lam[j] * e_expr[j] for j in range(n - 1)])
    if n == 1:                                  # s = e, ν = y_d, ν' = y_d'
        s, nu_dot = e_sym[0], yd[1]
    else:
        s = graph.define("s", e_sym[n - 1] + sp.Add(*[lam[j] * e_sym[j] for j in range(n - 1)]))
        nu_dot = graph.define("nu_dot", yd[n] - sp.Add(*[lam[j] * e_sym[j + 1]
                                                         for j in range(n - 1)]))
    ints = Integrals(graph, xn, {S_VAR: s_expr, NU_VAR: nu_expr})

    g = [_smaller(w * alpha) for w in wm]            # ω_m,j α
    g0 = _smaller(m0 * alpha) if m0 != 0 else sp.Integer(0)
    J = [ints.emit(f"J_{th.name}", [(1, f"J_{th.name}", gj)], "J", keep_empty=n == 1)
         for th, gj in zip(theta, g)]
    J0 = ints.emit("J_0", [(1, "J_0", g0)], "J") if g0 != 0 else sp.Integer(0)
    K = [[ints.emit(f"K_{xs[i].name}_{th.name}",
                    [(1, f"K_{xs[i].name}_{th.name}", _smaller(sp.diff(gj, xs[i])))], "K")
          for th, gj in zip(theta, g)] for i in range(n - 1)]
    K0 = [ints.emit(f"K_{xs[i].name}_0", [(1, f"K_{xs[i].name}_0", _smaller(sp.diff(g0, xs[i])))],
                    "K") if g0 != 0 else sp.Integer(0) for i in range(n - 1)]
    V0 = ints.emit("V0", [(th, f"V0 (part of {th.name})", gj) for th, gj in zip(theta, g)]
                   + [(1, "V0 (known part)", g0)], "V", keep_empty=n == 1)

    alpha_ = graph.define("alpha", alpha, keep=True)
    m_ = graph.define("m", m, keep=True)
    f_ = graph.define("f", f, keep=True)
    omega = [graph.define(f"omega_{th.name}", wf[j] - nu_dot * J[j] / alpha_
                          + sp.Add(*[xs[i + 1] * K[i][j] for i in range(n - 1)]) / alpha_)
             for j, th in enumerate(theta)]
    omega0 = graph.define("omega_0", f0 - nu_dot * J0 / alpha_
                          + sp.Add(*[xs[i + 1] * K0[i] for i in range(n - 1)]) / alpha_)
    TH = sp.Matrix(hats)
    W = sp.Matrix(omega)
    u_law = graph.define("u", -k * s / alpha_ - (TH.T * W)[0] - omega0)
    rob = ad.robust(options.adaptation, s)
    est = ad.Estimate(hats, tuple(theta), xi0, Gamma, W * alpha_ * s,
                      law=Gamma * W * alpha_ * s)
    if rob.mode == "projection":
        bounds = ad.check_projection(plant, rob, Gamma)
        est = ad.Estimate(hats, tuple(theta), xi0, Gamma, est.tau, est.mu, bounds)
    law, layers = ad.update(graph, rob, est, "theta_hat")
    xi_dot = tuple(law)
    err = sp.Matrix(theta) - TH
    V = V0 + sp.Rational(1, 2) * (err.T * Gamma.inv() * err)[0]
    claim = Claim(-k * s ** 2, _claim_text(n), proof_subs=g_subs,
                  assumptions=tuple(notes) + _assumptions(n, ints))
    if rob.active:
        # V_0 is not a quadratic form: σ/e1 claim V' ≤ −ks² − (ρ/2)|θ̃|² + d (no c0·V)
        V_dot2, slack, text, _, _ = ad.modified_claim(
            rob, [est], [layers], claim.V_dot, claim.text,
            why="V_0 is an integral of the weighted inertia, not compared with ks²")
        claim = Claim(V_dot2, text, slack=slack, proof_subs=g_subs,
                      assumptions=claim.assumptions)

    # proof: V_0's partial derivatives by the exact integrals' identities; J, K, α, m opaque
    subs = {}
    if graph.is_intermediate(V0):
        JJ = sp.Add(*[th * Jj for th, Jj in zip(theta, J)]) + J0
        KK = [sp.Add(*[th * Kij for th, Kij in zip(theta, K[i])]) + K0[i] for i in range(n - 1)]
        want = {xn: s * alpha_ * m_}
        for i in range(n - 1):
            want[xs[i]] = s * KK[i] + lam[i] * s * JJ
        if reference:
            for j in range(n - 1):
                want[reference[j]] = -lam[j] * s * JJ
            want[reference[n - 1]] = -s * JJ
        for v, val in want.items():
            pv = graph.partial(V0, v)
            if graph.is_intermediate(pv):
                subs[pv] = val
    keep = tuple(v for v in list(J) + [J0] + [Kij for row in K for Kij in row] + list(K0)
                 + [V0, alpha_, m_] if graph.is_intermediate(v))
    rates_plan = {xs[i]: xs[i + 1] for i in range(n - 1)}
    rates_plan[xn] = (f_ + u) / m_
    plan = ProofPlan(
        rates=rates_plan, subs=subs, keep=keep,
        keep_derivatives_of=tuple(v for v in (V0,) if graph.is_intermediate(v)),
        description=_plan_text(n), exact=ints.exact)
    if n == 1:
        summary = ["integrals (σ = e·s, so no division by e): " + "; ".join(ints.forms),
                   f"m(x) = {m}, f(x) = {f}, α(x) = {alpha}"]
    else:
        summary = ["integrals (σ = s·t, so no division by s): " + "; ".join(ints.forms),
                   f"m(x) = {m}, f(x) = {f}, α(x) = {alpha}; s = e^({n - 1}) + "
                   + " + ".join(f"{lam[j]}·e^({j})" for j in range(n - 1))]
    if ints.quadratures:
        summary.append(ints.quadrature_error(plant, ("e", "y_d") if n == 1 else ("s", "ν"),
                                             extra=xs[:-1]))
    quantities = dict(e=(e_sym[0],), omega=tuple(omega), J=tuple(J), V0=(V0,))
    if n > 1:
        quantities["s"] = (s,)
    return Design(
        method="integral_adaptive", plant=plant, states=xs, inputs=(u,),
        controller_states=hats, xi0=xi0, reference=reference, reference_rates=rates,
        reference_map=rmap, parameters=theta,
        gains=(k_gain,) + ((l_gain,) if l_gain else ()) + tuple(g_gains) + tuple(rob.gains),
        graph=graph, control=(u_law,), xi_dot=xi_dot, lyapunov=V, claim=claim,
        plant_rhs=tuple(plant.dynamics[i] for i in range(n - 1)) + ((f + u) / m,),
        quantities=quantities, proof_plan=plan, summary=tuple(summary), error=(e_sym[0],),
        rate_check=rob.leaks)


def _claim_text(n: int) -> str:
    return "V' = -k e² ≤ 0" if n == 1 else "V' = -k s² ≤ 0 (s the filtered tracking error)"


def _assumptions(n: int, ints: Integrals) -> tuple:
    if ints.quadratures:
        how = ("; the emitted law evaluates " + ", ".join(nm for nm, *_ in ints.quadratures)
               + f" by {QUADRATURE_NODES}-point Gauss–Legendre quadrature, exact up to its error")
    else:
        how = "; every integral is emitted in closed form"
    if n == 1:
        return ("Γ = Γᵀ ≻ 0, k > 0",
                "proven for the exact integrals V_0 and J (identities ∂V_0/∂x = eαm, "
                "∂V_0/∂y_d = -eθᵀJ)" + how)
    return ("Γ = Γᵀ ≻ 0, k > 0, Λ > 0 (s = 0 is the Hurwitz filter (d/dt + Λ)^(n-1) e = 0)",
            "proven for the exact integrals V_0, J, K (∂V_0/∂x_n = sαm, ∂V_0/∂x_i = sθᵀK_i + "
            "λ_{i-1} sθᵀJ, ∂V_0/∂y_d^(k) = -λ_k sθᵀJ)" + how)


def _plan_text(n: int) -> str:
    if n == 1:
        return ("exact symbolic identity with V_0, J, α, m opaque; ∂V_0/∂x = eαm and "
                "∂V_0/∂y_d = -eθᵀJ (the exact integrals' identities)")
    return ("exact symbolic identity with V_0, J, K, α, m opaque; ∂V_0 by the exact "
            "integrals' identities (∂V_0/∂x_n = sαm, ∂V_0/∂x_i = sθᵀK_i + λ_{i-1}sθᵀJ, "
            "∂V_0/∂y_d^(k) = -λ_k sθᵀJ)")
