"""Adaptive control with an integral Lyapunov function (THEORY §8, eq. 125–139, corrected).

Plant m(x) x' = f(x) + u with m = θᵀω_m + m_0 > 0 and f = θᵀω_f + f_0 linear in
the unknown θ, weighting α(x) > 0, e = x − y_d:

    V_0 = ∫_0^e σ m(σ + y_d) α(σ + y_d) dσ,            V_0' = eα[θᵀω + ω_0 + u]
    ω   = ω_f − (y_d'/α) J,   J = ∫_0^1 ω_m α(y_d + e s) ds,
    u   = −k e/α − θ̂ᵀω − ω_0,   θ̂' = Γ ω α e,
    V   = V_0 + ½ θ̃ᵀΓ⁻¹θ̃,     V' = −k e².

J is (1/e)∫_0^e ω_m α(σ + y_d) dσ after the substitution σ = e·s, so the law never
divides by e. Each integral is emitted in closed form when SymPy integrates it to
an expression that is finite at e = 0 without a limit (polynomial integrands, or
V_0 = e²∫_0^1 s m_α(y_d + e s) ds whose antiderivative is regular), and otherwise
by Gauss–Legendre quadrature on [0, 1]: a finite sum with numeric nodes.

What is proven. The exact symbolic identity keeps V_0 and J opaque and uses only
the identities of the exact integrals, ∂V_0/∂x = e α(x) m(x) and ∂V_0/∂y_d =
−e θᵀJ (differentiation under the integral sign and the fundamental theorem of
calculus), so V' = −k e² is proven for the exact integrals whatever their form;
the randomised test evaluates the exact integrals (mpmath quadrature). The
emitted quadrature differs from them by its error, which the summary reports as
measured at sample points; the claim's assumptions say so.
"""
from __future__ import annotations

import random

import sympy as sp

from ..plant.expr import parse_expression
from ..plant.model import Plant
from ..plant.structure import check_linear_in
from .gains import matrix_gain, scalar_gain
from .graph import Graph
from .result import Claim, Design, ProofPlan
from ..plant.model import design_error as _err

DEFAULT_K = 1
DEFAULT_GAMMA = 1
QUADRATURE_NODES = 12
SAMPLES = 201


def _key_expr(plant: Plant, key: str):
    node = plant.design_node.get(key)
    if node is None:
        return None
    if node.is_map or node.is_seq:
        raise node.error("expected an expression (a string or a number)")
    names = {s.name: s for s in plant.states}
    names.update({p.name: p.symbol for p in plant.parameters})
    e = parse_expression(node.value, names, file=plant.file, path=node.path, line=node.line,
                         allowed_hint="it may use the states and the parameters")
    return e.xreplace(plant.known_values)


def _affine(plant: Plant, key: str, expr, theta, what: str):
    """expr = Σ θ_j w_j + w_0 with w free of θ; refuse otherwise."""
    check_linear_in(plant, key, expr, theta, what)
    w = [sp.expand(sp.diff(expr, th)) for th in theta]
    w0 = sp.expand(expr - sp.Add(*[th * wj for th, wj in zip(theta, w)]))
    if any(wj.has(*theta) for wj in w) or w0.has(*theta):
        raise _err(plant, key, f"{what} is not linear in the unknown parameters")
    return [sp.simplify(wj) if sp.count_ops(wj) < 60 else wj for wj in w], w0


def _decompose(plant: Plant, x, u, theta, index: int = 0):
    """(m, f, where) with x' = (f + u)/m, from the keys or derived from the dynamics
    (``x`` is the state whose dynamics, ``plant.dynamics[index]``, carry the input)."""
    dyn = plant.dynamics[index]
    if not sp.expand(sp.diff(dyn, u, 2)) == 0 or sp.diff(dyn, u) == 0:
        raise _err(plant, f"dynamics.{x.name}", "the dynamics must be affine in the input: "
                                                "m(x) x' = f(x) + u")
    b = sp.cancel(sp.diff(dyn, u))
    a = sp.cancel(dyn - b * u)
    m_key, f_key = _key_expr(plant, "inertia"), _key_expr(plant, "force")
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


def _positive(plant: Plant, key: str, expr, x, what: str, values: dict, where: str):
    """Refuse ``expr`` ≤ 0 somewhere; return how positivity was established."""
    e = expr.xreplace(values)
    if e.is_positive:
        return f"{what} > 0 for every real {x.name} ({where}; SymPy sign argument)"
    f = sp.lambdify([x], e, modules="math")
    worst = None
    for k in range(SAMPLES):
        xv = -10 + 20 * k / (SAMPLES - 1)
        try:
            val = float(f(xv))
        except (ZeroDivisionError, OverflowError, ValueError):
            val = float("nan")
        if not val > 0:
            worst = (xv, val)
            break
    if worst is not None:
        raise _err(plant, key, f"{what} = {expr} must be positive, but at {where} it is "
                               f"{worst[1]:.4g} at {x.name} = {worst[0]:.4g}")
    return f"{what} > 0 at {where} on {SAMPLES} samples of {x.name} ∈ [-10, 10] (not proven)"


def _regular_at_zero(expr, e) -> bool:
    """True if ``expr`` has no denominator that vanishes at e = 0 and no Piecewise/complex part."""
    if expr.has(sp.Piecewise, sp.I, sp.Integral, sp.zoo, sp.nan, sp.oo):
        return False
    for p in sp.preorder_traversal(expr):
        if p.is_Pow and p.exp.is_negative and p.base.has(e):
            if sp.simplify(p.base.subs(e, 0)) == 0:
                return False
        if isinstance(p, sp.log) and p.args[0].has(e) and sp.simplify(p.args[0].subs(e, 0)) == 0:
            return False
    return True


def _closed_form(g, x, kind, evar, dvar):
    """The integral in closed form, regular at e = 0, or None.

    J: (H(y_d + e) − H(y_d))/e with H' = g; V: K(e) − K(0) with K'(σ) = σ g(σ + y_d).
    Each antiderivative is checked by differentiation (SymPy's integrator is not
    trusted blindly), and the result must be finite at e = 0 without a limit.
    """
    z = sp.Symbol("lg_z", real=True)
    if kind == "J":
        integrand = g.xreplace({x: z})
    else:
        integrand = z * g.xreplace({x: z + dvar})
    try:
        H = sp.integrate(integrand, z)
    except Exception:  # pragma: no cover - SymPy's integrator can raise on odd input
        return None
    if H.has(sp.Integral, sp.Piecewise, sp.I, sp.RootSum, sp.Sum):
        return None
    check = sp.diff(H, z) - integrand
    if sp.cancel(sp.together(check)) != 0 and sp.simplify(check) != 0:
        return None
    if kind == "J":
        r = sp.cancel((H.xreplace({z: dvar + evar}) - H.xreplace({z: dvar})) / evar)
    else:
        r = H.xreplace({z: evar}) - H.xreplace({z: 0})
    r = sp.expand(r) if sp.count_ops(r) < 200 else r
    return r if _regular_at_zero(r, evar) else None


def _gauss_legendre(n):
    import numpy as np
    xs, ws = np.polynomial.legendre.leggauss(n)
    return [(sp.Float(repr(float((xi + 1) / 2))), sp.Float(repr(float(wi / 2)))) for xi, wi in zip(xs, ws)]


def integral_adaptive(plant: Plant) -> Design:
    """Adaptive control of m(x)x' = f(x) + u with an integral Lyapunov function (THEORY §8).

    Parameters
    ----------
    plant : Plant
        One state x (more states: the chain form, see :func:`_chain_adaptive`),
        one input u, unknown θ with m, f linear in θ; design keys
        ``inertia`` (m), ``force`` (f) — checked against the dynamics, derived
        from them when omitted — and ``weighting`` (α(x) > 0, default 1).
        ``output: x`` tracks y_d(t) (REFERENCE yr, yr_d1); without it x → 0.

    Returns
    -------
    Design
        u = −k e/α − θ̂ᵀω − ω_0, θ̂' = Γωαe, V = V_0 + ½θ̃ᵀΓ⁻¹θ̃, V' = −k e².

    Raises
    ------
    DesignError
        More than one input, dynamics not affine in u, m or f not linear in θ, m or α not positive,
        or a decomposition that does not reproduce the dynamics.
    """
    if len(plant.inputs) != 1:
        raise _err(plant, "inputs", "integral_adaptive takes one input: m(x) x' = f(x) + u, or "
                                    "the chain form of eq. 140-141")
    if len(plant.states) > 1:
        return _chain_adaptive(plant)
    if plant.design_node.get("gains") is not None and plant.design_node.get("gains").get("Lambda") \
            is not None:
        raise _err(plant, "design.gains.Lambda", "Lambda (the filtered-error polynomial "
                                                 "(p + Lambda)^(n-1)) needs the chain form with "
                                                 "n >= 2 states; this plant has one")
    x, u = plant.states[0], plant.inputs[0]
    theta = plant.unknowns
    if not theta:
        raise _err(plant, "parameters", "integral_adaptive estimates unknown parameters, but none "
                                        "is declared unknown")
    m, f, (m_key, f_key) = _decompose(plant, x, u, theta)
    wm, m0 = _affine(plant, m_key, m, theta, "the inertia m(x)")
    wf, f0 = _affine(plant, f_key, f, theta, "the force f(x)")
    alpha = _key_expr(plant, "weighting")
    alpha = sp.Integer(1) if alpha is None else alpha
    if alpha.has(*theta):
        raise _err(plant, "design.weighting", "the weighting α(x) must not depend on unknown "
                                              "parameters")
    nominal = {p.symbol: p.nominal for p in plant.unknown_parameters}
    notes = [_positive(plant, "design.weighting", alpha, x, "the weighting α(x)", {}, "every x")]
    m_sym = m.is_positive
    if m_sym:
        notes.append(f"m(x) > 0 for every real {x.name} and every θ of the declared signs "
                     "(SymPy sign argument)")
    else:
        notes.append(_positive(plant, m_key, m, x, "the inertia m(x)", nominal,
                               "the nominal parameters"))
        if plant.simulation is not None:
            notes.append(_positive(plant, m_key, m, x, "the inertia m(x)",
                                   dict(plant.simulation.parameters),
                                   "the true parameters of simulation.parameters"))
        notes.append("m(x) > 0 is assumed for the true parameters (not provable from the file)")

    # reference
    if plant.output is not None:
        if plant.output != x:  # pragma: no cover - one state
            raise _err(plant, "output", "output must be the state")
        yr, yr1 = sp.Symbol("yr", real=True), sp.Symbol("yr_d1", real=True)
        reference, rates = (yr, yr1), (yr1, sp.Symbol("yr_d2", real=True))
        rmap = ((0, 0), (0, 1))
    else:
        yr, yr1 = sp.Integer(0), sp.Integer(0)
        reference, rates, rmap = (), (), ()

    k_gain = scalar_gain(plant, "k", DEFAULT_K)
    p = len(theta)
    Gamma, g_gains, g_subs = matrix_gain(plant, "gamma", p, DEFAULT_GAMMA)
    k = k_gain.symbol
    hats = tuple(sp.Symbol(f"{pp.name}_hat", real=True) for pp in plant.unknown_parameters)
    for h in hats:
        if h.name in plant.names():
            raise _err(plant, "parameters", f"the estimate name '{h.name}' clashes with a declared "
                                            "name")
    xi0 = tuple(pp.nominal for pp in plant.unknown_parameters)

    graph = Graph([x] + list(reference) + list(hats))
    e = graph.define("e", x - yr)
    evar = sp.Symbol("lg_e", real=True)
    dvar = sp.Symbol("lg_yd", real=True)
    svar = sp.Symbol("lg_s", real=True)
    nodes = _gauss_legendre(QUADRATURE_NODES)
    back = {evar: x - yr, dvar: yr}

    def weighted(w):
        return sp.simplify(w * alpha) if sp.count_ops(w * alpha) < 80 else w * alpha

    g = [weighted(w) for w in wm]            # ω_m,j α
    g0 = weighted(m0) if m0 != 0 else sp.Integer(0)
    forms = []
    exact_defs = {}
    quad_used = []

    def integral(label, integrand_z, kind):
        """(emitted, exact) for J-type ∫_0^1 g(y_d + e s) ds or V-type
        ∫_0^e σ g(σ + y_d) dσ = e²∫_0^1 s g(y_d + e s) ds (in lg_e, lg_yd)."""
        z = dvar + evar * svar
        inner = integrand_z.xreplace({x: z}) * (1 if kind == "J" else svar)
        exact = sp.Integral(inner, (svar, 0, 1)) * (1 if kind == "J" else evar ** 2)
        closed = _closed_form(integrand_z, x, kind, evar, dvar)
        if closed is not None:
            forms.append(f"{label}: closed form")
            return closed, None
        quad = sp.Add(*[w * inner.xreplace({svar: sn}) for sn, w in nodes])
        if kind == "V":
            quad = evar ** 2 * quad
        forms.append(f"{label}: {QUADRATURE_NODES}-point Gauss–Legendre quadrature on [0, 1]")
        quad_used.append((label, quad, exact))
        return quad, exact

    def emit(name, parts, kind):
        """Define Σ coefficient·∫(…) as one intermediate; record its exact form if approximated."""
        emitted, exact, approx = [], [], False
        for coeff, label, gz in parts:
            if gz == 0:
                continue
            em, ex = integral(label, gz, kind)
            emitted.append(coeff * em)
            exact.append(coeff * (em if ex is None else ex))
            approx = approx or ex is not None
        sym = graph.define(name, sp.Add(*emitted).xreplace(back), keep=True)
        if approx:
            exact_defs[sym] = sp.Add(*exact).xreplace(back)
        return sym

    J = [emit(f"J_{th.name}", [(1, f"J_{th.name}", gj)], "J") for th, gj in zip(theta, g)]
    J0 = emit("J_0", [(1, "J_0", g0)], "J") if g0 != 0 else sp.Integer(0)
    V0 = emit("V0", [(th, f"V0 (part of {th.name})", gj) for th, gj in zip(theta, g)]
              + [(1, "V0 (known part)", g0)], "V")

    a_ = graph.define("alpha", alpha, keep=True)
    m_ = graph.define("m", m, keep=True)
    f_ = graph.define("f", f, keep=True)
    omega = [graph.define(f"omega_{th.name}", wfj - yr1 * Jj / a_) for th, wfj, Jj in zip(theta, wf, J)]
    omega0 = graph.define("omega_0", f0 - yr1 * J0 / a_)
    TH = sp.Matrix(hats)
    W = sp.Matrix(omega)
    uu = graph.define("u", -k * e / a_ - (TH.T * W)[0] - omega0)
    xi_dot = tuple(Gamma * W * a_ * e)
    err = sp.Matrix(theta) - TH
    V = V0 + sp.Rational(1, 2) * (err.T * Gamma.inv() * err)[0]
    claim = Claim(-k * e ** 2, "V' = -k e² ≤ 0", assumptions=tuple(notes) + (
        "Γ = Γᵀ ≻ 0, k > 0",
        "proven for the exact integrals V_0 and J (identities ∂V_0/∂x = eαm, ∂V_0/∂y_d = -eθᵀJ)"
        + ("; the emitted law evaluates " + ", ".join(n for n, *_ in quad_used)
           + f" by {QUADRATURE_NODES}-point Gauss–Legendre quadrature, exact up to its error"
           if quad_used else "; every integral is emitted in closed form"),), proof_subs=g_subs)

    # proof: V_0's partial derivatives by the integral identities, J, α, m kept opaque
    dV0_dx = graph.partial(V0, x) if graph.is_intermediate(V0) else None
    subs = {}
    if dV0_dx is not None and graph.is_intermediate(dV0_dx):
        subs[dV0_dx] = e * a_ * m_
    if reference and graph.is_intermediate(V0):
        dV0_dy = graph.partial(V0, yr)
        if graph.is_intermediate(dV0_dy):
            subs[dV0_dy] = -e * (sp.Add(*[th * Jj for th, Jj in zip(theta, J)]) + J0)
    keep = tuple(v for v in list(J) + [J0, V0, a_, m_] if graph.is_intermediate(v))
    plan = ProofPlan(
        rates={x: (f_ + u) / m_}, subs=subs, keep=keep,
        keep_derivatives_of=tuple(v for v in (V0,) if graph.is_intermediate(v)),
        description="exact symbolic identity with V_0, J, α, m opaque; ∂V_0/∂x = eαm and "
                    "∂V_0/∂y_d = -eθᵀJ (the exact integrals' identities)",
        exact=exact_defs)
    summary = ["integrals (σ = e·s, so no division by e): " + "; ".join(forms),
               f"m(x) = {m}, f(x) = {f}, α(x) = {alpha}"]
    if quad_used:
        summary.append(_quadrature_error(quad_used, evar, dvar, svar, theta, plant))
    return Design(
        method="integral_adaptive", plant=plant, states=(x,), inputs=(u,),
        controller_states=hats, xi0=xi0, reference=reference, reference_rates=rates,
        reference_map=rmap, parameters=theta, gains=(k_gain,) + tuple(g_gains), graph=graph,
        control=(uu,), xi_dot=xi_dot, lyapunov=V, claim=claim,
        plant_rhs=((f + u) / m,),
        quantities=dict(e=(e,), omega=tuple(omega), J=tuple(J), V0=(V0,)), proof_plan=plan,
        summary=tuple(summary))


def _quadrature_error(quad_used, evar, dvar, svar, theta, plant, extra=()) -> str:
    """Largest |quadrature − exact| over sample points (e, y_d) ∈ [-2, 2]², θ at simulation values."""
    import mpmath
    vals = dict(plant.simulation.parameters) if plant.simulation is not None else \
        {p.symbol: p.nominal for p in plant.unknown_parameters}
    rng = random.Random(7)
    worst = 0.0
    for _ in range(20):
        ev, dv = rng.uniform(-2, 2), rng.uniform(-2, 2)
        others = {v: rng.uniform(-2, 2) for v in extra}
        for name, quad, exact in quad_used:
            sub = {evar: ev, dvar: dv, **others, **vals}
            q = float(quad.xreplace(sub).evalf(20))
            integrand = sp.lambdify([svar], exact.xreplace(sub).atoms(sp.Integral).pop().function,
                                    modules="mpmath")
            scale = exact.xreplace(sub).as_independent(sp.Integral)[0]
            ex = float(scale) * float(mpmath.quad(integrand, [0, 1]))
            worst = max(worst, abs(q - ex) / max(1.0, abs(ex)))
    if extra:
        names = ", ".join(v.name for v in extra)
        return (f"quadrature: largest relative error {worst:.1e} over 20 samples of (s, ν, {names})"
                f" in [-2, 2]^{2 + len(extra)} (θ at the simulation values)")
    return (f"quadrature: largest relative error {worst:.1e} over 20 samples of (e, y_d) in "
            "[-2, 2]² (θ at the simulation values)")


DEFAULT_LAMBDA = 1


def _positive_n(plant: Plant, key: str, expr, xs, what: str, values: dict, where: str):
    """Like :func:`_positive` for a function of several states (random samples in [-10, 10]^n)."""
    e = expr.xreplace(values)
    names = ", ".join(v.name for v in xs)
    if e.is_positive:
        return f"{what} > 0 for every real ({names}) ({where}; SymPy sign argument)"
    f = sp.lambdify(list(xs), e, modules="math")
    rng = random.Random(3)
    for k in range(SAMPLES):
        pt = [0.0] * len(xs) if k == 0 else [rng.uniform(-10, 10) for _ in xs]
        try:
            val = float(f(*pt))
        except (ZeroDivisionError, OverflowError, ValueError):
            val = float("nan")
        if not val > 0:
            at = ", ".join(f"{v.name} = {p:.4g}" for v, p in zip(xs, pt))
            raise _err(plant, key, f"{what} = {expr} must be positive, but at {where} it is "
                                   f"{val:.4g} at {at}")
    return (f"{what} > 0 at {where} on {SAMPLES} samples of ({names}) ∈ [-10, 10]^{len(xs)} "
            "(not proven)")


def _chain_adaptive(plant: Plant) -> Design:
    """The chain form of eq. 140–141 with an integral Lyapunov function of the filtered error.

    x_i' = x_{i+1} (i < n), m(x) x_n' = f(x) + u, m = θᵀω_m + m_0 > 0, f = θᵀω_f + f_0.
    With e_k = x_{k+1} − y_d^(k), the filtered error s = e_{n−1} + Σ_{k<n−1} λ_k e_k
    (λ_k the coefficients of (p + Λ)^{n−1}) and ν = y_d^(n−1) − Σ λ_k e_k, x_n = s + ν and

        V_0 = ∫_0^s σ m_α(x̄_{n−1}, σ + ν) dσ,   m_α = m α,
        V_0' = sα[θᵀω + ω_0 + u],
        ω = ω_f − (ν'/α) J + (1/α) Σ_{i<n} x_{i+1} K_i,
        J = ∫_0^1 ω_m α(x̄, ν + s t) dt,   K_i = s ∫_0^1 t ∂_{x_i}(ω_m α)(x̄, ν + s t) dt,
        u = −k s/α − θ̂ᵀω − ω_0,   θ̂' = Γ ω α s,   V = V_0 + ½θ̃ᵀΓ⁻¹θ̃,   V' = −k s².

    (ω_0 the same with f_0, m_0 α.) ν' = y_d^(n) − Σ λ_k e_{k+1} is known. Partial
    derivatives of V_0 in the base variables (the exact integrals' identities):
    ∂V_0/∂x_n = s α m; ∂V_0/∂x_i = s θᵀK_i + λ_{i−1} s θᵀJ (i < n);
    ∂V_0/∂y_d^(k) = −λ_k s θᵀJ (k < n−1), −s θᵀJ (k = n−1); θᵀ(·) includes the known part.
    """
    xs = tuple(plant.states)
    n = len(xs)
    u = plant.inputs[0]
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
    m, f, (m_key, f_key) = _decompose(plant, xn, u, theta, index=n - 1)
    wm, m0 = _affine(plant, m_key, m, theta, "the inertia m(x)")
    wf, f0 = _affine(plant, f_key, f, theta, "the force f(x)")
    alpha = _key_expr(plant, "weighting")
    alpha = sp.Integer(1) if alpha is None else alpha
    if alpha.has(*theta):
        raise _err(plant, "design.weighting", "the weighting α(x) must not depend on unknown "
                                              "parameters")
    nominal = {p.symbol: p.nominal for p in plant.unknown_parameters}
    notes = [_positive_n(plant, "design.weighting", alpha, xs, "the weighting α(x)", {}, "every x")]
    if m.is_positive:
        notes.append("m(x) > 0 for every real x and every θ of the declared signs "
                     "(SymPy sign argument)")
    else:
        notes.append(_positive_n(plant, m_key, m, xs, "the inertia m(x)", nominal,
                                 "the nominal parameters"))
        if plant.simulation is not None:
            notes.append(_positive_n(plant, m_key, m, xs, "the inertia m(x)",
                                     dict(plant.simulation.parameters),
                                     "the true parameters of simulation.parameters"))
        notes.append("m(x) > 0 is assumed for the true parameters (not provable from the file)")

    # reference y_d, y_d', ..., y_d^(n) (the law needs ν', hence y_d^(n))
    if plant.output is not None:
        if plant.output != xs[0]:
            raise _err(plant, "output", f"in the chain form the tracked output must be the first "
                                        f"state {xs[0].name}")
        reference = tuple(sp.Symbol("yr" if k == 0 else f"yr_d{k}", real=True) for k in range(n + 1))
        rates = tuple(list(reference[1:]) + [sp.Symbol(f"yr_d{n + 1}", real=True)])
        rmap = tuple((0, k) for k in range(n + 1))
        yd = list(reference)
    else:
        reference, rates, rmap = (), (), ()
        yd = [sp.Integer(0)] * (n + 1)

    k_gain = scalar_gain(plant, "k", DEFAULT_K)
    l_gain = scalar_gain(plant, "Lambda", DEFAULT_LAMBDA)
    p = len(theta)
    Gamma, g_gains, g_subs = matrix_gain(plant, "gamma", p, DEFAULT_GAMMA)
    k, L = k_gain.symbol, l_gain.symbol
    lam = [sp.binomial(n - 1, j) * L ** (n - 1 - j) for j in range(n - 1)]   # (p + Λ)^{n−1}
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
    s = graph.define("s", e_sym[n - 1] + sp.Add(*[lam[j] * e_sym[j] for j in range(n - 1)]))
    nu_dot = graph.define("nu_dot", yd[n] - sp.Add(*[lam[j] * e_sym[j + 1] for j in range(n - 1)]))

    evar = sp.Symbol("lg_e", real=True)       # s
    dvar = sp.Symbol("lg_yd", real=True)      # ν
    svar = sp.Symbol("lg_s", real=True)       # t ∈ [0, 1]
    nodes = _gauss_legendre(QUADRATURE_NODES)
    back = {evar: s_expr, dvar: nu_expr}

    def weighted(w):
        return sp.simplify(w * alpha) if sp.count_ops(w * alpha) < 80 else w * alpha

    g = [weighted(w) for w in wm]            # ω_m,j α
    g0 = weighted(m0) if m0 != 0 else sp.Integer(0)
    forms, exact_defs, quad_used = [], {}, []

    def integral(label, gz, kind):
        """(emitted, exact) in lg_e (s), lg_yd (ν): J ∫_0^1 g(ν + s t) dt,
        V s²∫_0^1 t g(ν + s t) dt, K s∫_0^1 t g(ν + s t) dt; g a function of x̄ and x_n."""
        z = dvar + evar * svar
        inner = gz.xreplace({xn: z}) * (1 if kind == "J" else svar)
        scale = {"J": 1, "V": evar ** 2, "K": evar}[kind]
        exact = scale * sp.Integral(inner, (svar, 0, 1))
        closed = _closed_form(gz, xn, "J" if kind == "J" else "V", evar, dvar)
        if closed is not None and kind == "K":
            closed = sp.cancel(closed / evar)
            closed = sp.expand(closed) if sp.count_ops(closed) < 200 else closed
            if not _regular_at_zero(closed, evar):
                closed = None
        if closed is not None:
            forms.append(f"{label}: closed form")
            return closed, None
        quad = scale * sp.Add(*[w * inner.xreplace({svar: sn}) for sn, w in nodes])
        forms.append(f"{label}: {QUADRATURE_NODES}-point Gauss–Legendre quadrature on [0, 1]")
        quad_used.append((label, quad, exact))
        return quad, exact

    def emit(name, parts, kind):
        emitted, exact, approx = [], [], False
        for coeff, label, gz in parts:
            if gz == 0:
                continue
            em, ex = integral(label, gz, kind)
            emitted.append(coeff * em)
            exact.append(coeff * (em if ex is None else ex))
            approx = approx or ex is not None
        sym = graph.define(name, sp.Add(*emitted).xreplace(back), keep=bool(emitted))
        if approx:
            exact_defs[sym] = sp.Add(*exact).xreplace(back)
        return sym

    def d(gz, xi):
        r = sp.diff(gz, xi)
        return sp.simplify(r) if sp.count_ops(r) < 80 else r

    J = [emit(f"J_{th.name}", [(1, f"J_{th.name}", gj)], "J") for th, gj in zip(theta, g)]
    J0 = emit("J_0", [(1, "J_0", g0)], "J") if g0 != 0 else sp.Integer(0)
    K = [[emit(f"K_{xs[i].name}_{th.name}", [(1, f"K_{xs[i].name}_{th.name}", d(gj, xs[i]))], "K")
          for th, gj in zip(theta, g)] for i in range(n - 1)]
    K0 = [emit(f"K_{xs[i].name}_0", [(1, f"K_{xs[i].name}_0", d(g0, xs[i]))], "K")
          if g0 != 0 else sp.Integer(0) for i in range(n - 1)]
    V0 = emit("V0", [(th, f"V0 (part of {th.name})", gj) for th, gj in zip(theta, g)]
              + [(1, "V0 (known part)", g0)], "V")

    a_ = graph.define("alpha", alpha, keep=True)
    m_ = graph.define("m", m, keep=True)
    f_ = graph.define("f", f, keep=True)
    omega = [graph.define(f"omega_{th.name}", wf[j] - nu_dot * J[j] / a_
                          + sp.Add(*[xs[i + 1] * K[i][j] for i in range(n - 1)]) / a_)
             for j, th in enumerate(theta)]
    omega0 = graph.define("omega_0", f0 - nu_dot * J0 / a_
                          + sp.Add(*[xs[i + 1] * K0[i] for i in range(n - 1)]) / a_)
    TH = sp.Matrix(hats)
    W = sp.Matrix(omega)
    uu = graph.define("u", -k * s / a_ - (TH.T * W)[0] - omega0)
    xi_dot = tuple(Gamma * W * a_ * s)
    err = sp.Matrix(theta) - TH
    V = V0 + sp.Rational(1, 2) * (err.T * Gamma.inv() * err)[0]
    claim = Claim(-k * s ** 2, "V' = -k s² ≤ 0 (s the filtered tracking error)",
                  assumptions=tuple(notes) + (
        "Γ = Γᵀ ≻ 0, k > 0, Λ > 0 (s = 0 is the Hurwitz filter (d/dt + Λ)^(n-1) e = 0)",
        "proven for the exact integrals V_0, J, K (∂V_0/∂x_n = sαm, ∂V_0/∂x_i = sθᵀK_i + "
        "λ_{i-1} sθᵀJ, ∂V_0/∂y_d^(k) = -λ_k sθᵀJ)"
        + ("; the emitted law evaluates " + ", ".join(nm for nm, *_ in quad_used)
           + f" by {QUADRATURE_NODES}-point Gauss–Legendre quadrature, exact up to its error"
           if quad_used else "; every integral is emitted in closed form"),), proof_subs=g_subs)

    subs = {}
    if graph.is_intermediate(V0):
        JJ = sp.Add(*[th * Jj for th, Jj in zip(theta, J)]) + J0
        KK = [sp.Add(*[th * Kij for th, Kij in zip(theta, K[i])]) + K0[i] for i in range(n - 1)]
        want = {xn: s * a_ * m_}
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
                 + [V0, a_, m_] if graph.is_intermediate(v))
    rates_plan = {xs[i]: xs[i + 1] for i in range(n - 1)}
    rates_plan[xn] = (f_ + u) / m_
    plan = ProofPlan(
        rates=rates_plan, subs=subs, keep=keep,
        keep_derivatives_of=tuple(v for v in (V0,) if graph.is_intermediate(v)),
        description="exact symbolic identity with V_0, J, K, α, m opaque; ∂V_0 by the exact "
                    "integrals' identities (∂V_0/∂x_n = sαm, ∂V_0/∂x_i = sθᵀK_i + λ_{i-1}sθᵀJ, "
                    "∂V_0/∂y_d^(k) = -λ_k sθᵀJ)",
        exact=exact_defs)
    summary = ["integrals (σ = s·t, so no division by s): " + "; ".join(forms),
               f"m(x) = {m}, f(x) = {f}, α(x) = {alpha}; s = e^({n - 1}) + "
               + " + ".join(f"{lam[j]}·e^({j})" for j in range(n - 1))]
    if quad_used:
        summary.append(_quadrature_error(quad_used, evar, dvar, svar, theta, plant,
                                         extra=xs[:-1]))
    return Design(
        method="integral_adaptive", plant=plant, states=xs, inputs=(u,),
        controller_states=hats, xi0=xi0, reference=reference, reference_rates=rates,
        reference_map=rmap, parameters=theta, gains=(k_gain, l_gain) + tuple(g_gains),
        graph=graph, control=(uu,), xi_dot=xi_dot, lyapunov=V, claim=claim,
        plant_rhs=tuple(plant.dynamics[i] for i in range(n - 1)) + ((f + u) / m,),
        quantities=dict(e=(e_sym[0],), s=(s,), omega=tuple(omega), J=tuple(J), V0=(V0,)),
        proof_plan=plan, summary=tuple(summary))
