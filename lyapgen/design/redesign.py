"""Lyapunov redesign for matched uncertainty (docs/theory.md §5, eq. 41–60) — ``lyapunov_redesign``.

Plant x' = f(x) + g(x)[u + δ], single input (several inputs: :mod:`.redesign_mimo`, to
which :func:`lyapunov_redesign` hands them). A nominal law u_0 with Lyapunov
function V_0 for x' = f + g u_0 comes from the file (``nominal: {control,
lyapunov}``) or from LQR on the linearisation (V_0 = xᵀPx). With
W = ∂V_0/∂x (f + g u_0) (the nominal derivative) and L_gV_0 = ∂V_0/∂x g:

* ``uncertainty: adaptive`` — δ = ω(x)ᵀθ, θ the unknown parameters, ω found
  from the dynamics: u = u_0 − ωᵀθ̂, θ̂' = Γ ω L_gV_0, V = V_0 + ½θ̃ᵀΓ⁻¹θ̃,
  V' = W (eq. 49–55).
* ``uncertainty: {bound: Δ(x), mode: sign}`` — u = u_0 − Δ sgn(L_gV_0):
  V_0' = W + L_gV_0(δ − Δ sgn L_gV_0) ≤ W since |δ| ≤ Δ (eq. 56; discontinuous).
* ``uncertainty: {bound: Δ(x), mode: saturation, epsilon: ε}`` —
  u = u_0 − Δ (L_gV_0 Δ)/(|L_gV_0 Δ| + ε): V_0' ≤ W + ε (eq. 57–60), so x is
  ultimately bounded; with quadratic V_0 = xᵀPx and W = −xᵀMx the ball of
  eq. 58 lies inside {V_0 ≤ λ_max(P) ε / λ_min(M)} (``ultimate_bound``).

In the robust modes the true δ is the symbol ``delta`` of ``Design.uncertain``;
the simulation block's ``disturbance`` gives δ(x, t).
"""
from __future__ import annotations

import sympy as sp

from ..plant.model import Plant
from ..plant.model import design_error as _err
from ..plant.options import RedesignOptions
from . import adaptation as ad
from .gains import matrix_gain
from .graph import Graph
from .linear import lqr_on_linearisation, lqr_summary
from .lyap import eig_bounds, exact_matrix, is_positive_definite
from .result import Assumption, Claim, Design, Slack
from .structure_matched import Matched, first_violation, matched, sample_points

DEFAULT_GAMMA = 1


def _nominal(plant: Plant, options: RedesignOptions, md: Matched, summary: list):
    """(u_0, V_0, source) from the file or LQR on the linearisation."""
    x = plant.states
    nominal = options.nominal
    if nominal is None:
        sol, A, B = lqr_on_linearisation(plant, options, md.f, sp.Matrix(md.g),
                                         method="lyapunov_redesign")
        from .lyap import quadratic_form
        # exact rationals (those the emitted floats denote): ∂V0/∂x (f + g u0) and the
        # redesign terms are then formed without rounding Float products
        u0 = -(exact_matrix(sol.K) * sp.Matrix(x))[0]
        V0 = quadratic_form(x, exact_matrix(sol.P))
        summary.extend(lqr_summary(sol))
        return u0, V0, "nominal u0 = -Kx, V0 = xᵀPx from LQR on the linearisation"
    (u0,), V0 = nominal.controls(1), nominal.lyapunov
    check_nominal(plant, nominal, md.f, sp.Matrix(md.g), (u0,))
    return u0, V0, "nominal u0 and V0 from the plant file"


def check_nominal(plant: Plant, nominal, f, G: sp.Matrix, u0: tuple) -> None:
    """Refuse, at the key, a nominal pair from the file unless V0 vanishes at 0 (exactly), is
    positive away from 0 and decreases along x' = f + G u0 (∂V0/∂x (f + G u0) < 0) at the
    sample points. These are checks of the input before any long work; the claim itself (V'
    against the nominal derivative W, whatever W is) is proven by the verifier."""
    x, V0 = plant.states, nominal.lyapunov
    at0 = sp.simplify(V0.xreplace({s: sp.Integer(0) for s in x}))
    if at0 != 0:
        raise nominal.error(f"V0 must vanish at x = 0; it is {at0} there", "lyapunov")
    pts = sample_points(plant)
    bad = first_violation(V0, pts, lambda v: v > 0)
    if bad is not None:
        where = ", ".join(f"{s.name} = {bad[0][s]:.3g}" for s in x)
        raise nominal.error(f"V0 is not positive definite: V0 = {bad[1]:.3g} at {where}",
                            "lyapunov")
    grad = sp.Matrix([[sp.diff(V0, s) for s in x]])
    W = (grad * (sp.Matrix(f) + G * sp.Matrix(u0)))[0]
    bad = first_violation(W, pts, lambda v: v <= 1e-12)
    if bad is not None:
        where = ", ".join(f"{s.name} = {bad[0][s]:.3g}" for s in x)
        gu = "g u0" if G.cols == 1 else "G u0"
        raise nominal.error(f"the nominal law does not make V0 decrease: "
                            f"∂V0/∂x (f + {gu}) = {bad[1]:.3g} > 0 at {where}")


def check_disturbance(plant: Plant, bound, delta_node_path="simulation.disturbance"):
    """Refuse a simulation disturbance outside the declared bound: |δ(x, t)| ≤ Δ(x) at 400
    sample points (|δ| the Euclidean norm of δ ∈ R^m; one expression is the same δ on every
    input, a list one δ_j per input)."""
    sim = plant.simulation
    if sim is None or sim.disturbance is None or isinstance(sim.disturbance, dict):
        return          # a per-state mapping is not matched: the claim does not cover it
    import math
    import random
    rng = random.Random(1)
    x, t = plant.states, plant.t
    m = len(plant.inputs)
    dist = sim.disturbance
    parts = list(dist) if isinstance(dist, tuple) else [dist] * m
    syms = list(x) + [t]
    fd = [sp.lambdify(syms, d, "math") for d in parts]
    fb = sp.lambdify(list(x), bound, "math")
    tf = float(sim.t_final)
    scale = max([2.0] + [2 * abs(float(v)) for v in sim.x0])
    for _ in range(400):
        pt = [rng.uniform(-scale, scale) for _ in x]
        tt = rng.uniform(0, tf)
        try:
            d = math.sqrt(sum(float(f(*pt, tt)) ** 2 for f in fd))
            b = float(fb(*pt))
        except (ValueError, ZeroDivisionError, OverflowError):
            continue
        if d > b * (1 + 1e-9) + 1e-12:
            where = ", ".join(f"{s.name} = {v:.3g}" for s, v in zip(x, pt))
            raise _err(plant, delta_node_path, f"the disturbance leaves the declared bound: "
                                               f"|δ| = {d:.3g} > Δ = {b:.3g} at {where}, "
                                               f"t = {tt:.3g}; the robust claim assumes |δ| ≤ Δ(x)")


def robust_bound(plant: Plant, unc):
    """The bound Δ(x) of ``uncertainty: {bound: ...}``, refused if negative at a sample point
    or if the simulation disturbance leaves it."""
    bound = unc.bound
    if not bound.is_nonnegative:
        bad = first_violation(bound, sample_points(plant), lambda v: v >= 0)
        if bad is not None:
            where = ", ".join(f"{s.name} = {bad[0][s]:.3g}" for s in plant.states)
            raise unc.error(f"the bound Δ(x) must be nonnegative; Δ = {bad[1]:.3g} at "
                            f"{where}", "bound")
    check_disturbance(plant, bound)
    return bound


def fresh_name(plant: Plant, stem: str) -> str:
    """``stem``, or ``stem2``, ``stem3``… if a declared name already uses it."""
    names = ({s.name for s in plant.states} | {s.name for s in plant.inputs}
             | {p.name for p in plant.parameters})
    name, k = stem, 2
    while name in names:
        name = f"{stem}{k}"
        k += 1
    return name


def ultimate_level(x, V0, W, r):
    """For V0' ≤ W + r with V0 = xᵀPx and W = −xᵀMx (exact, both ≻ 0): V0' < 0 outside the
    ball |x|² ≤ r/λ_min(M) (eq. 58), which lies in V0 ≤ λ_max(P) r / λ_min(M). Returns
    (that level, λ_min(M) lower bound, λ_max(P) upper bound), or None if V0 or W is not
    such a quadratic form."""
    forms = _quadratic_forms(x, V0, W)
    if forms is None:
        return None
    P, M = forms
    lo_M, _ = eig_bounds(M)
    _, hi_P = eig_bounds(P)
    return hi_P * r / lo_M, lo_M, hi_P


def _robust(plant: Plant, adaptation, est, G, x, V0, W, V, gsubs, summary):
    """θ̂' with the ``design.adaptation`` modification and its claim: (law, Claim, ultimate
    bound or None, extra gains). σ gives V' ≤ −c0V + d when V0 = xᵀPx and the nominal
    derivative is −xᵀMx (rational a with M − aP ⪰ 0, exact)."""
    text = "V' = ∂V0/∂x (f + g u0)  (the nominal derivative; θ̃ terms cancel)"
    assumptions = ("Γ = Γᵀ > 0", "δ = ω(x)ᵀθ matched: found from the dynamics")
    rob = ad.robust(adaptation, list(x))
    if rob.mode == "projection":
        bounds = ad.check_projection(plant, rob, est.Gamma)
        est = ad.Estimate(est.hat, est.true, est.nominal, est.Gamma, est.tau, est.mu, bounds)
    law, layers = ad.update(G, rob, est, "theta_hat")
    if not rob.active:
        return tuple(law), Claim(W, text, assumptions=assumptions, proof_subs=gsubs), None, []
    rates = None
    forms = _quadratic_forms(x, V0, G.inline([W])[0])
    if rob.mode == "sigma" and forms is not None:
        P, M = forms  # V0 = xᵀPx, W = −xᵀMx
        a = ad.form_ratio(M, P)
        if a is not None:
            rates = [(a, ad.sum_of_squares(x, M - a * P) + a * ad.sum_of_squares(x, P),
                      ad.sum_of_squares(x, P), f"M − {a}·P ≻ 0 (exact LDLᵀ: a sum of squares), "
                                              "−xᵀMx the nominal derivative")]
    V_dot, slack, text2, c0, d = ad.modified_claim(rob, [est], [layers], W, text, rates=rates, V=V)
    extra = ("θ ∈ Ω (the box of bounds)",) if rob.mode == "projection" else ()
    claim = Claim(V_dot, text2, slack=slack, assumptions=assumptions + extra, proof_subs=gsubs)
    bound = None
    if c0 is not None:
        summary.append(f"σ-modification: V' ≤ -c0 V + d, c0 = {c0}, d = {d}")
        bound = d / c0
    if rob.mode == "e1" and forms is not None:
        bound = ad.e1_level(rob, [est], eig_bounds(forms[1])[0], eig_bounds(forms[0])[1])
    if bound is not None:
        summary.append(f"{rob.mode}-modification: V' ≤ 0 whenever V > {bound}")
    return tuple(law), claim, bound, list(rob.gains)


def _quadratic_forms(x, V0, W):
    """(P, M) exact with V0 = xᵀPx, W = −xᵀMx, both ≻ 0; or None."""
    V0e, We = exact_matrix(sp.Matrix([V0]))[0], exact_matrix(sp.Matrix([W]))[0]
    P = sp.hessian(V0e, x) / 2
    M = -sp.hessian(We, x) / 2
    X = sp.Matrix(x)
    if P.free_symbols or M.free_symbols:
        return None
    if sp.expand(V0e - (X.T * P * X)[0]) != 0 or sp.expand(We + (X.T * M * X)[0]) != 0:
        return None
    if not (is_positive_definite(P) and is_positive_definite(M)):
        return None
    return P, M


def lyapunov_redesign(plant: Plant, options: RedesignOptions) -> Design:

    """Adaptive or robust Lyapunov redesign of a nominal law (docs/theory.md §5).

    Parameters
    ----------
    plant : Plant
        x' = f(x) + g(x)[u + δ]; with several inputs see :mod:`.redesign_mimo`.
    options : RedesignOptions
        ``uncertainty`` (``adaptive`` or ``{bound, mode, epsilon}``), ``nominal``
        ({control, lyapunov}; omitted: LQR on the linearisation with ``Q``,
        ``R``), gain ``gamma``.

    Returns
    -------
    Design
        See the module docstring for the laws and claims.

    Raises
    ------
    DesignError
        Unmatched or nonlinear uncertainty, a nominal pair that does not make
        V_0 decrease at sample points, an unstabilisable linearisation, a
        negative bound, or a simulation disturbance outside the bound.
    """
    if plant.output is not None:
        raise _err(plant, "output", "method lyapunov_redesign regulates x to 0; remove 'output'")
    options.refuse("cancellation")
    if len(plant.inputs) > 1:
        from .redesign_mimo import multi_input
        return multi_input(plant, options)
    unc = options.uncertainty
    kind, mode, eps = unc.kind, unc.mode, unc.epsilon
    md = matched(plant, method="lyapunov_redesign", adaptive=kind == "adaptive")
    x, u = plant.states, plant.inputs[0]
    summary = []
    u0_expr, V0, source = _nominal(plant, options, md, summary)
    G = Graph(list(x))
    u0 = G.define("u0", u0_expr, keep=True)
    LgV0 = G.define("LgV0", sp.Add(*[sp.diff(V0, s) * gi for s, gi in zip(x, md.g)]), keep=True)
    grad = [sp.diff(V0, s) for s in x]
    W = sp.Add(*[gr * (fi + gi * u0) for gr, fi, gi in zip(grad, md.f, md.g)])
    gains, xi, xi0, xi_dot, parameters, uncertain = [], (), (), (), (), ()
    discontinuous, ultimate, leaks = False, None, False
    plant_rhs = plant.dynamics
    quantities = dict(u0=(u0,), LgV0=(LgV0,), V0=(V0,), g=md.g, f=md.f)
    if kind == "adaptive":
        if plant.simulation is not None and plant.simulation.disturbance is not None:
            raise _err(plant, "simulation.disturbance",
                       "with uncertainty: adaptive the uncertainty is ω(x)ᵀθ from the dynamics; "
                       "simulation.disturbance belongs to uncertainty: {bound: ...}")
        p = len(md.theta)
        Gamma, ggains, gsubs = matrix_gain(options.gains, "gamma", p, DEFAULT_GAMMA)
        gains.extend(ggains)
        th_hat = tuple(sp.Symbol(f"{t.name}_hat", real=True) for t in md.theta)
        omega = [G.define("omega" + (f"_{t.name}" if p > 1 else ""), w)
                 for t, w in zip(md.theta, md.omega)]
        Om, TH = sp.Matrix(omega), sp.Matrix(th_hat)
        control = (u0 - (Om.T * TH)[0],)
        xi, xi0 = th_hat, tuple(pp.nominal for pp in plant.unknown_parameters)
        err = sp.Matrix(md.theta) - TH
        V = V0 + sp.Rational(1, 2) * (err.T * Gamma.inv() * err)[0]
        parameters = md.theta
        est = ad.Estimate(th_hat, tuple(md.theta), xi0, Gamma, Om * LgV0,
                          law=Gamma * Om * LgV0)
        xi_dot, claim, ultimate, extra = _robust(
            plant, options.adaptation, est, G, x, V0, W, V, gsubs, summary)
        gains.extend(extra)
        leaks = bool(extra)                 # σ/e1 (projection adds no gain)
        quantities["omega"] = tuple(omega)
        summary.append("δ = ω(x)ᵀθ with ω = (" + ", ".join(str(w) for w in md.omega) + ")")
    else:
        bound = robust_bound(plant, unc)
        dname = fresh_name(plant, "delta")
        delta = sp.Symbol(dname, real=True)
        uncertain = (delta,)
        plant_rhs = tuple(e.xreplace({u: u + delta}) for e in plant.dynamics)
        Delta = G.define("Delta", bound, keep=not bound.is_Atom)
        V = V0
        bounded = Assumption("|δ(x, t)| ≤ Δ(x)", bound=(delta, Delta))
        if mode == "sign":
            u_r = -Delta * sp.sign(LgV0)
            discontinuous = True
            term = LgV0 * (delta - Delta * sp.sign(LgV0))
            claim = Claim(W, "V' ≤ ∂V0/∂x (f + g u0)  (V is V0; robust redesign, sign mode)",
                          slack=(Slack(term, "|δ| ≤ Δ(x) gives L_gV0·δ ≤ |L_gV0|·Δ = "
                                             "L_gV0·Δ·sgn(L_gV0)", given=(bounded,)),),
                          assumptions=(bounded,))
        else:
            w = G.define("LgV0_Delta", LgV0 * Delta)
            u_r = -Delta * w / (sp.Abs(w) + eps)
            term = LgV0 * (u_r + delta) - eps
            claim = Claim(W + eps, f"V' ≤ ∂V0/∂x (f + g u0) + ε  (V is V0, ε: {eps}; robust "
                                   "redesign, saturation mode: ultimately bounded)",
                          slack=(Slack(term, "|δ| ≤ Δ(x): L_gV0(u_r + δ) ≤ w − w²/(w + ε) = "
                                             "wε/(w + ε) ≤ ε with w = |L_gV0|Δ ≥ 0",
                                       given=(bounded,)),),
                          assumptions=(bounded,))
            ub = ultimate_level(x, V0, G.inline([W])[0], eps)
            if ub is not None:
                ultimate, lo_M, hi_P = ub
                summary.append(f"ultimately bounded: W = -xᵀMx, λ_min(M) ≥ {float(lo_M):.6g}, "
                               f"λ_max(P) ≤ {float(hi_P):.6g} (exact LDLᵀ); the ball "
                               f"|x|² ≤ ε/λ_min(M) (eq. 58) lies in V0 ≤ {float(ultimate):.6g}")
            else:
                summary.append("ultimate bound not computed: V0 or the nominal derivative is not a "
                               "quadratic form")
        control = (u0 + u_r,)
        quantities["Delta"] = (Delta,)
        summary.append(f"robust redesign, mode {mode}; δ enters as the symbol {dname} "
                       "(simulation.disturbance gives δ(x, t))")
    summary.insert(0, source)
    return Design(
        method="lyapunov_redesign", plant=plant, states=x, inputs=plant.inputs,
        controller_states=tuple(xi), xi0=tuple(xi0), reference=(), reference_rates=(),
        parameters=tuple(parameters), gains=tuple(gains), graph=G, control=control,
        xi_dot=tuple(xi_dot), lyapunov=V, claim=claim, plant_rhs=tuple(plant_rhs),
        quantities=quantities, summary=tuple(summary), uncertain=uncertain,
        discontinuous=discontinuous, ultimate_bound=ultimate,
        # no level of V: σ/e1 where V0 is not a quadratic form, saturation likewise (V' ≤ W + ε)
        rate_check=ultimate is None and (leaks or (kind != "adaptive" and mode == "saturation")))
