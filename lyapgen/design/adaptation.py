"""Robust modifications of an adaptive update law θ̂' = Γτ (survey §6).

Every adaptive method builds its unmodified law θ̂' = Γτ and its claim V' = −W with
V = V_x + Σ_k (μ_k/2) θ̃_kᵀΓ_k⁻¹θ̃_k (θ̃ = θ − θ̂, μ_k > 0 a constant of the method).
This module changes the law and the claim, the same way for every method.

**σ-modification** θ̂' = Γ(τ − σ(θ̂ − θ0)) and **e1-modification** θ̂' = Γ(τ − ν|e|(θ̂ − θ0))
(θ0 the nominal estimate, e the method's error). With a = θ − θ0 and b = θ̂ − θ0 the
leakage ρ (σ or ν|e|) adds μρθ̃ᵀb to V', and completing the square gives the identity

    μρ θ̃ᵀb = −(μρ/2)|θ̃|² + (μρ/2)|θ − θ0|² − (μρ/2)|θ̂ − θ0|².

With σ constant and Γ diagonal: if W ≥ Σ_i a_i V_i (V_x = Σ V_i, a_i > 0) then
V' ≤ −c0 V + d with c0 = min(a_i, σγ_j) and d = Σ_k (μ_kσ/2)|θ_k − θ0_k|²: every
difference V' − (−c0V + d) is a sum of terms −(coefficient)·(square), each coefficient
(a − min(..., a, ...)) ≥ 0. So V(t) ≤ max(V(0), d/c0): an ultimate bound, whatever θ̂'s
drift would have been. With e1 the leakage vanishes with the error: V' ≤ 0 outside a
level set the method states. A recursion that differentiates the law (backstepping from
n = 3) uses the smooth leakage ρ = ν√(e² + ε²) instead, which gives V' ≤ −c0V + d
(:func:`smooth_e1_claim`).

**Projection** onto the box Ω = Π[lo_j, hi_j] of the unknowns' ``bounds`` (Γ diagonal, so
that removing the outward component of one coordinate is a projection in the Γ⁻¹
metric): with a boundary layer of width ε_j = (hi_j − lo_j)/10 outside the box,

    θ̂_j' = γ_j(τ_j − s⁺_j max(τ_j, 0) − s⁻_j min(τ_j, 0)),
    s⁺_j = max(0, (θ̂_j − hi_j)/ε_j),   s⁻_j = max(0, (lo_j − θ̂_j)/ε_j).

The law is Lipschitz; at θ̂_j = hi_j + ε_j it is γ_j min(τ_j, 0) ≤ 0 (and ≥ 0 at lo_j − ε_j),
so θ̂_j never leaves [lo_j − ε_j, hi_j + ε_j] (inside it s±_j ∈ [0, 1]). V' gains
μΣ_j θ̃_j (s⁺_j max(τ_j, 0) + s⁻_j min(τ_j, 0)): s⁺_j > 0 only where θ̂_j > hi_j ≥ θ_j
(θ̃_j < 0), s⁻_j > 0 only where θ̂_j < lo_j ≤ θ_j (θ̃_j > 0), so the term is ≤ 0 for θ ∈ Ω
and V' ≤ −W still holds. A recursion that differentiates the law k times (adaptive
backstepping from n = 3, tuning functions from n = 2, whose α_i hold Proj(Γτ_i)) uses the C^k
form of :func:`update` instead: the ramps s±_j raised
to the power k + 1 and max/min(τ_j, 0) replaced by (τ_j ± √(τ_j² + m²))/2, with the same
invariance and the same sign argument.

References: P. Ioannou, J. Sun, *Robust Adaptive Control*, 1996, ch. 8; M. Krstić,
I. Kanellakopoulos, P. Kokotović, *Nonlinear and Adaptive Control Design*, 1995, App. E.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Optional

import sympy as sp

from .gains import given_gain
from .result import Assumption, Gain, Invariance, Slack

#: boundary layer of the smooth projection, as a fraction of each box's width
PROJECTION_LAYER = sp.Rational(1, 10)
#: m of the smooth projection's g±(τ) = (τ ± √(τ² + m²))/2 (C^∞, g⁺ ≥ max(τ, 0))
PROJECTION_SMOOTHING = sp.Rational(1, 10)
#: ε of the smooth e1 leakage ν√(e² + ε²) when ``adaptation.epsilon`` is not given
E1_EPSILON = sp.Rational(1, 10)


@dataclass(frozen=True)
class Estimate:
    """One estimate vector θ̂ of a method, with what its claim needs.

    ``rate`` is the unmodified law θ̂' = Γτ as ``tau`` (a column); ``true`` the
    values θ̂ converges to (expressions in the true parameters); ``mu`` the
    constant of V ⊃ (μ/2)θ̃ᵀΓ⁻¹θ̃; ``bounds`` one (lo, hi) per component or None.
    """

    hat: tuple
    true: tuple
    nominal: tuple
    Gamma: sp.Matrix
    tau: sp.Matrix
    mu: sp.Expr = sp.Integer(1)
    bounds: Optional[tuple] = None
    law: Optional[sp.Matrix] = None  # the unmodified Γτ as the method writes it (default Γ·τ)
    smoothness: Optional[int] = None  # projection: None Lipschitz ramps; k ≥ 0 the C^k form

    @property
    def error(self) -> sp.Matrix:
        return sp.Matrix(self.true) - sp.Matrix(self.hat)

    @property
    def offset(self) -> sp.Matrix:
        """θ̂ − θ0."""
        return sp.Matrix(self.hat) - sp.Matrix(self.nominal)


@dataclass(frozen=True)
class Robust:
    """The modification a design applies: the leakage ρ or the projection, and its gains."""

    mode: str                       # "none" | "sigma" | "e1" | "projection"
    rho: sp.Expr = sp.Integer(0)    # σ or ν|e| (0 for none and projection)
    gains: tuple = ()               # the Gain records it adds (sigma or nu)
    origin: object = field(default=None, compare=False, repr=False)
    bounds: Optional[tuple] = None  # projection: (lo, hi) per unknown parameter
    norm: Optional[tuple] = None    # smooth e1: (r, e, ε) with r = √(e² + ε²) named, ρ = νr

    @property
    def leaks(self) -> bool:
        return self.mode in ("sigma", "e1")

    @property
    def active(self) -> bool:
        return self.mode != "none"


def robust(adaptation, error=None, *, graph=None, smooth=False) -> Robust:
    """The :class:`Robust` modification the ``adaptation`` option asks for.

    ``adaptation`` has ``modification`` ("none", "sigma", "e1", "projection"),
    ``sigma``, ``nu`` and ``epsilon`` (positive numbers, validated by the plant reader);
    ``error`` is the method's error e (an expression, or a sequence for a vector
    e; |e| is its Euclidean norm) — needed by e1. With ``smooth`` (e1 only; ``error`` one
    symbol, ``graph`` the design's graph) the leakage is ρ = ν√(e² + ε²), with
    ε = ``epsilon`` or :data:`E1_EPSILON`: C^∞, for a recursion that differentiates the law
    (see :func:`smooth_e1_claim`). A method that does not smooth refuses ``epsilon``.
    """
    mode = getattr(adaptation, "modification", "none") if adaptation is not None else "none"
    if mode == "sigma":
        g = given_gain("sigma", adaptation.sigma)
        return Robust(mode, g.symbol, (g,), adaptation)
    if mode == "e1":
        g = given_gain("nu", adaptation.nu)
        eps_value = getattr(adaptation, "epsilon", None)
        if smooth:
            eps = Gain("epsilon", sp.Symbol("epsilon", positive=True),
                       sp.nsimplify(eps_value) if eps_value is not None else E1_EPSILON,
                       eps_value is None)
            r = graph.define("e1_norm", sp.sqrt(error ** 2 + eps.symbol ** 2))
            return Robust(mode, g.symbol * r, (g, eps), adaptation, norm=(r, error, eps.symbol))
        if eps_value is not None:
            raise adaptation.error("epsilon (the smooth e1 leakage nu*sqrt(e^2 + epsilon^2)) "
                                   "is used by adaptive_backstepping and tuning_functions only "
                                   "(single-chain and triangular); this method's e1 law nu*|e| "
                                   "is not differentiated, so remove epsilon", "epsilon")
        if isinstance(error, (tuple, list)):
            norm = sp.sqrt(sp.Add(*[e ** 2 for e in error])) if len(error) > 1 else sp.Abs(error[0])
        else:
            norm = sp.Abs(error)
        return Robust(mode, g.symbol * norm, (g,), adaptation)
    return Robust(mode, origin=adaptation)


def leakage(rob: Robust, est: Estimate) -> sp.Matrix:
    """ρ(θ̂ − θ0): what the σ/e1 law subtracts from τ (zeros otherwise)."""
    if not rob.leaks:
        return sp.zeros(len(est.hat), 1)
    return rob.rho * est.offset


def diagonal(Gamma: sp.Matrix) -> bool:
    return all(Gamma[i, j] == 0 for i in range(Gamma.rows) for j in range(Gamma.cols) if i != j)


def projection_boxes(est: Estimate):
    """((lo − ε, hi + ε), ε) per component: the set θ̂ never leaves."""
    out = []
    for lo, hi in est.bounds:
        eps = (hi - lo) * PROJECTION_LAYER
        out.append(((lo - eps, hi + eps), eps))
    return tuple(out)


def projection_layers(G, est: Estimate, name: str) -> tuple:
    """The C^k layers (s⁺_j, s⁻_j) of :func:`update` (k = ``est.smoothness``), named in ``G``;
    a design whose recursion uses them before the law (tuning functions: Proj(Γτ_i) in α_i)
    defines them once here and passes them to :func:`update`."""
    return tuple(_layer_pair(G, est, name, j) for j in range(len(est.hat)))


def _layer_pair(G, est: Estimate, name: str, j: int) -> tuple:
    (lo, hi), ((_, _), eps) = est.bounds[j], projection_boxes(est)[j]
    th, k = est.hat[j], est.smoothness
    return (G.define(f"{name}_up{j + 1}", smooth_layer((th - hi) / eps, k)),
            G.define(f"{name}_dn{j + 1}", smooth_layer((lo - th) / eps, k)))


def update(G, rob: Robust, est: Estimate, name: str, ramps=None):
    """The modified law θ̂' as a list of expressions (named intermediates of ``G``),
    and the projection's (s⁺_j, s⁻_j, g⁺_j, g⁻_j, inv) per component (None without
    projection), ``inv`` the :class:`~.result.Invariance` of [lo_j − ε_j, hi_j + ε_j] with the
    law written in a symbol for τ_j (the intermediate τ_j of the C^k form):
    θ̂_j' = γ_j(τ_j − s⁺_j g⁺_j − s⁻_j g⁻_j). Without ``est.smoothness`` the Lipschitz ramps
    s⁺_j = max(0, (θ̂_j − hi_j)/ε_j), g⁺_j = max(τ_j, 0); with k = ``est.smoothness`` the form
    that is C^k in (θ̂, τ): s⁺_j = H_k((θ̂_j − hi_j)/ε_j) (:func:`smooth_layer`) and
    g±_j = (τ_j ± √(τ_j² + m²))/2, m = :data:`PROJECTION_SMOOTHING` (g⁺ ≥ max(τ, 0), g⁺ ≥ 0,
    g⁻ = −g⁺(−τ)). Both keep θ̂_j in [lo_j − ε_j, hi_j + ε_j]: there s⁺_j ≥ 1 and s⁻_j = 0, so
    θ̂_j' = γ_j(τ_j − s⁺_j g⁺_j) ≤ γ_j(τ_j − g⁺_j) ≤ 0 (g⁺_j ≥ 0, g⁺_j ≥ τ_j; the lower end
    likewise). ``ramps``: the (s⁺_j, s⁻_j) of :func:`projection_layers`, if already named."""
    tau = est.tau
    if rob.mode == "projection":
        out, layers = [], []
        for j, ((lo, hi), ((a, b), eps)) in enumerate(zip(est.bounds, projection_boxes(est))):
            th = est.hat[j]
            k = est.smoothness
            if k is None:
                up = G.define(f"{name}_up{j + 1}", sp.Max(0, (th - hi) / eps))
                dn = G.define(f"{name}_dn{j + 1}", sp.Max(0, (lo - th) / eps))
                t = sp.Dummy(f"tau{j + 1}", real=True)      # τ_j in the law (the invariance)
                law = est.Gamma[j, j] * (t - up * sp.Max(t, 0) - dn * sp.Min(t, 0))
                value = tau[j]
                rate = law.xreplace({t: value})
                gp, gm = sp.Max(value, 0), sp.Min(value, 0)
            else:
                up, dn = ramps[j] if ramps else _layer_pair(G, est, name, j)
                t = value = G.define(f"{name}_tau{j + 1}", tau[j])
                r = G.define(f"{name}_tn{j + 1}", sp.sqrt(t ** 2 + PROJECTION_SMOOTHING ** 2))
                gp, gm = (t + r) / 2, (t - r) / 2
                rate = law = est.Gamma[j, j] * (t - up * gp - dn * gm)
            out.append(rate)
            inv = Invariance(th, a, b, law, t, value,
                             f"{th} ∈ [{a}, {b}] (its bounds [{lo}, {hi}] widened by ε = {eps})",
                             eps)
            layers.append((up, dn, gp, gm, inv))
        return out, tuple(layers)
    if not rob.leaks:
        return list(est.law if est.law is not None else est.Gamma * tau), None
    return list(est.Gamma * (tau - leakage(rob, est))), None


def smooth_layer(s, k: int) -> sp.Expr:
    """H(s) = 0 for s ≤ 0, s^(k+1) for s > 0: C^k, its k-th derivative (k+1)!·max(0, s)
    Lipschitz, H(1) = 1. A Piecewise, which SymEngine differentiates branch by branch (no
    Heaviside or DiracDelta), and which the sign prover splits where s = 0."""
    return sp.Piecewise((sp.Integer(0), s <= 0), (s ** (k + 1), True))


def theta_error_bound(est: Estimate) -> sp.Expr:
    """max (μ/2)θ̃ᵀΓ⁻¹θ̃ over θ ∈ Ω, θ̂ ∈ Ω_ε (Γ diagonal): |θ̃_j| ≤ hi_j − lo_j + ε_j."""
    out = sp.Integer(0)
    for j, ((lo, hi), (_, eps)) in enumerate(zip(est.bounds, projection_boxes(est))):
        out += est.mu * (hi - lo + eps) ** 2 / (2 * est.Gamma[j, j])
    return out


def projection_slack(est: Estimate, layers) -> tuple:
    """The terms μθ̃_j s⁺_j g⁺_j and μθ̃_j s⁻_j g⁻_j (g⁺_j = max(τ_j, 0) or its smooth form,
    g⁺_j ≥ 0 ≥ g⁻_j) the projection adds to V' (``layers``: the (s⁺_j, s⁻_j, g⁺_j, g⁻_j) that
    :func:`update` returned), each ≤ 0 given
    lo_j ≤ θ_j ≤ hi_j: s⁺_j > 0 only where θ̂_j > hi_j ≥ θ_j, s⁻_j > 0 only where
    θ̂_j < lo_j ≤ θ_j. A θ_j that is a number inside its box (an entry of MRAC's θ* that no
    parameter enters) needs no assumption."""
    out = []
    err = est.error
    for j, ((up, dn, gp, gm, _), (lo, hi)) in enumerate(zip(layers, est.bounds)):
        theta = est.true[j]
        box = Assumption(f"{theta} ∈ [{lo}, {hi}] (its bounds)",
                         bound=(theta, (lo, hi)) if theta.is_Symbol else None)
        given = () if theta.is_number and lo <= theta <= hi else (box,)
        g = "" if est.smoothness is None else \
            f"; g⁺ = (τ + √(τ² + m²))/2 ≥ 0 (m = {PROJECTION_SMOOTHING})"
        out.append(Slack(est.mu * err[j] * up * gp,
                         f"projection: s⁺ > 0 only where {est.hat[j]} > {hi} ≥ {theta}{g}",
                         given))
        out.append(Slack(est.mu * err[j] * dn * gm,
                         f"projection: s⁻ > 0 only where {est.hat[j]} < {lo} ≤ {theta}"
                         f"{g.replace('g⁺ = (τ +', 'g⁻ = (τ −').replace('≥ 0', '≤ 0')}",
                         given))
    return tuple(out) + tuple(lay[4] for lay in layers)


def leak_terms(rob: Robust, est: Estimate):
    """(decay, d, slack) of the leakage identity for one estimate:
    μρθ̃ᵀ(θ̂ − θ0) = −decay + d + slack with decay = (μρ/2)|θ̃|², d = (μρ/2)|θ − θ0|²,
    slack = −(μρ/2)|θ̂ − θ0|² (≤ 0)."""
    k = est.mu * rob.rho / 2
    err = est.error
    a = sp.Matrix(est.true) - sp.Matrix(est.nominal)
    b = est.offset
    decay = k * sp.Add(*[e ** 2 for e in err])
    d = k * sp.Add(*[e ** 2 for e in a])
    slack = (-k * sp.Add(*[e ** 2 for e in b]),
             f"−({est.mu * rob.rho}/2)|θ̂ − θ0|² ≤ 0 (completing the square in the leakage)")
    return decay, d, slack


@dataclass(frozen=True)
class LeakClaim:
    """The claim of a leakage-modified design: ``V_dot`` (the bound) and its slack terms."""

    V_dot: sp.Expr
    slack: tuple
    c0: Optional[sp.Expr]
    d: sp.Expr
    text: str


def leak_claim(rob: Robust, estimates, V, rates, *, d_extra=sp.S.Zero):
    """The claim of a σ/e1 design.

    ``rates`` lists (w_i, v_i, q_i): the unmodified V' = −W with W = Σ w_i q_i and
    V_x = Σ v_i q_i, each q_i ≥ 0 (a square) and w_i, v_i > 0 constants (e.g.
    w_i = c_i, v_i = 1/2, q_i = z_i²), so a_i = w_i/v_i; or (a_i, W_i, V_i, reason): a
    quadratic form W_i with W_i − a_i V_i ≥ 0 for the stated (checked) reason and V_i ≥ 0
    (e.g. MRAC's eᵀQ̂e ≥ a·eᵀPe by exact LDLᵀ of Q̂ − aP). ``d_extra`` adds a constant
    (disturbance) term that the caller's own slack accounts for.
    For σ with diagonal Γ: V' ≤ −c0 V + d (c0 = min(a_i, σγ_j)); otherwise
    V' ≤ −W − Σ(μρ/2)|θ̃|² + d.
    """
    decay, d, slack = sp.Integer(0), sp.sympify(d_extra), []
    for est in estimates:
        de, dd, sl = leak_terms(rob, est)
        decay += de
        d += dd
        slack.append(sl)
    W = sp.Add(*[r[0] * r[2] if len(r) == 3 else r[1] for r in rates])
    if rob.mode == "sigma" and all(diagonal(e.Gamma) for e in estimates):
        sig = rob.rho
        c0 = sp.Min(*([r[0] / r[1] if len(r) == 3 else r[0] for r in rates] +
                      [sig * e.Gamma[j, j] for e in estimates for j in range(len(e.hat))]))
        slack.extend(_comparison_slack(rates, c0))
        for e in estimates:
            err = e.error
            for j in range(len(e.hat)):
                gj = e.Gamma[j, j]
                slack.append((-(e.mu / 2) * (sig - c0 / gj) * err[j] ** 2,
                              f"σ − c0/{gj} ≥ 0 since c0 = min(...) ≤ σ·{gj}"))
        V_dot = -c0 * V + d
        text = (f"V' ≤ −c0·V + d, c0 = {c0}, d = {d}: V ≤ max(V(0), d/c0) "
                f"(ultimate bound; σ-modification)")
        return LeakClaim(V_dot, tuple(slack), c0, d, text)
    V_dot = -W - decay + d
    what = "σ" if rob.mode == "sigma" else "e1"
    text = (f"V' ≤ −W − ({what} leakage/2)|θ̃|² + d, d = {d} ({what}-modification: "
            f"V' ≤ 0 outside a bounded set of (z, θ̃))")
    return LeakClaim(V_dot, tuple(slack), None, d, text)


def smooth_e1_claim(rob: Robust, estimates, V, rates, *, d_extra=sp.S.Zero,
                    groups=None) -> LeakClaim:
    """The claim of the smooth e1 law ρ = ν r, r = √(e² + ε²) (``rob.norm`` = (r, e, ε)).

    ``rates`` as in :func:`leak_claim`, all (w_i, v_i, q_i), the first with q_1 = e². With
    A = Σ_k μ_k|θ_k − θ0_k|² the leakage identity gives V' = −W − Σ_k(μ_kρ/2)|θ̃_k|² + νrA/2
    − Σ_k(μ_kρ/2)|θ̂_k − θ0_k|² (the last ≤ 0), and three proven steps bound the rest:

    * r ≥ ε:             −(μ_kνr/2)|θ̃_k|² = −(μ_kνε/2)|θ̃_k|² − (μ_kν/2)(r − ε)|θ̃_k|²;
    * r ≤ |e| + ε:       νrA/2 = (ν/2)(|e| + ε)A + (ν/2)(r − |e| − ε)A;
    * a square:          (ν/2)|e|A = (w_1/2)e² + ν²A²/(8w_1) − (w_1/2)(|e| − νA/(2w_1))².

    So V' ≤ −(w_1/2)e² − Σ_{i≥2} w_i q_i − Σ_k(μ_kνε/2)|θ̃_k|² + d, d = νεA/2 + ν²A²/(8w_1)
    (+ ``d_extra``), and with Γ diagonal V' ≤ −c0V + d, c0 = min(w_1/(2v_1), w_i/v_i, νεγ_j):
    an ultimate bound V ≤ max(V(0), d/c0). The signs of r − ε and r − |e| − ε are proven
    by comparing squares (r² = e² + ε², :mod:`lyapgen.verify.sign`).

    ``groups`` (instead of ``rob``, ``estimates``): several leakages [(rob_g, estimates_g,
    i_g)], each estimate of ``estimates_g`` leaking with ν r_g, r_g = √(e_g² + ε²), and
    ``rates[i_g]`` = (w, v, e_g²) (distinct i_g): the three steps per group, each taking half
    of its own w_(i_g), d = Σ_g (νεA_g/2 + ν²A_g²/(8w_(i_g))) (the triangular chains: one
    group per chain, e_g its first error)."""
    if groups is None:
        groups = [(rob, tuple(estimates), 0)]
    nu = groups[0][0].gains[0].symbol
    left = list(rates)
    slack, d, errors, every = [], sp.sympify(d_extra), [], []
    for rob_g, ests, i in groups:
        r, e, eps = rob_g.norm
        w1, v1, q1 = rates[i]
        if sp.expand(q1 - e ** 2) != 0:                 # pragma: no cover - caller's contract
            raise ValueError("smooth e1: the group's rate must be (w, v, e²)")
        A = sp.Add(*[est.mu * sp.Add(*[(t - t0) ** 2 for t, t0 in zip(est.true, est.nominal)])
                     for est in ests])
        for est in ests:
            err2 = sp.Add(*[x ** 2 for x in est.error])
            slack.append(leak_terms(rob_g, est)[2])
            slack.append((-(est.mu * nu / 2) * (r - eps) * err2,
                          f"r = √({e}² + ε²) ≥ ε, so −(μν/2)(r − ε)|θ̃|² ≤ 0"))
        # one term per square of A: the sign prover sees (r − |e| − ε)·(square) directly
        parts = [est.mu * (t - t0) ** 2 for est in ests for t, t0 in zip(est.true, est.nominal)]
        for part in [x for x in parts if x != 0] or [A]:
            slack.append(((nu / 2) * (r - sp.Abs(e) - eps) * part,
                          f"r = √({e}² + ε²) ≤ |{e}| + ε (compare the squares: r² = {e}² + ε² "
                          f"≤ ({e}² + 2ε|{e}| + ε²))"))
        slack.append((-(w1 / 2) * (sp.Abs(e) - nu * A / (2 * w1)) ** 2,
                      f"(ν/2)|{e}|A ≤ ({w1}/2){e}² + ν²A²/(8·{w1}) (completing the square)"))
        d += nu * eps * A / 2 + nu ** 2 * A ** 2 / (8 * w1)
        left[i] = (w1 / 2, v1, q1)
        errors.append(e)
        every.extend(ests)
    eps = groups[0][0].norm[2]
    e = errors[0] if len(errors) == 1 else "e_j"
    per = "" if len(errors) == 1 else \
        f" per chain, e_j = {', '.join(str(x) for x in errors)} the chains' first errors"
    q1 = rates[groups[0][2]][2]
    if all(diagonal(est.Gamma) for est in every):
        c0 = sp.Min(*([w / v for w, v, _ in left] +
                      [nu * eps * est.Gamma[j, j] for est in every
                       for j in range(len(est.hat))]))
        slack.extend(_comparison_slack(left, c0))
        for est in every:
            err = est.error
            for j in range(len(est.hat)):
                gj = est.Gamma[j, j]
                slack.append((-(est.mu / 2) * (nu * eps - c0 / gj) * err[j] ** 2,
                              f"ν·ε − c0/{gj} ≥ 0 since c0 = min(...) ≤ ν·ε·{gj}"))
        text = (f"V' ≤ −c0·V + d, c0 = {c0}, d = {d}: V ≤ max(V(0), d/c0) (ultimate bound; "
                f"e1-modification with the smooth leakage ν√({e}² + ε²){per})")
        return LeakClaim(-c0 * V + d, tuple(slack), c0, d, text)
    W = sp.Add(*[w * q for w, _, q in left])
    decay = sp.Add(*[(est.mu * nu * eps / 2) * sp.Add(*[x ** 2 for x in est.error])
                     for est in every])
    halved = q1 if len(errors) == 1 else "e_j²"
    text = (f"V' ≤ −W' − (νε/2)|θ̃|² + d, d = {d} (e1-modification with the smooth leakage "
            f"ν√({e}² + ε²){per}; W' is W with half of its {halved} term); "
            f"{no_level('Γ is not diagonal')}")
    return LeakClaim(-W - decay + d, tuple(slack), None, d, text)


def no_level(why: str) -> str:
    """The sentence a claim without a level of V ends with: what the harness checks instead."""
    return (f"no level of V follows ({why}): lyapgen simulate checks this rate bound itself, "
            "V − ∫(bound) dt non-increasing along the trajectory")


NO_LEVEL_DRIFT = no_level("the pure gradient law lets θ̂ drift under the disturbance, so θ̃ is "
                          "not bounded by the claim")


def check_projection(plant, rob: Robust, Gamma: sp.Matrix, key="design.adaptation"):
    """Projection needs every unknown's ``bounds`` and a diagonal Γ (the box projection is a
    projection in the Γ⁻¹ metric only then). Returns the bounds, one per unknown."""
    from ..plant.model import design_error
    missing = [p.name for p in plant.unknown_parameters if p.bounds is None]
    if missing:
        raise design_error(plant, key, "projection needs bounds: [lo, hi] for every unknown "
                                       "parameter; missing for " + ", ".join(missing))
    if not diagonal(Gamma):
        raise design_error(plant, "design.gains.gamma",
                           "projection onto the box of the bounds needs a diagonal gamma (a box "
                           "projection is not a projection in the metric of a full Γ⁻¹)")
    return tuple(p.bounds for p in plant.unknown_parameters)


def _comparison_slack(rates, c0) -> list:
    """−(W_i − c0 V_i) ≤ 0 for each entry of ``rates`` (see :func:`leak_claim`)."""
    out = []
    for r in rates:
        if len(r) == 3:
            w, v, q = r
            out.append((-(w - c0 * v) * q,
                        f"{w} − c0·{v} ≥ 0 since c0 = min(...) ≤ {w / v}; {q} ≥ 0"))
        else:
            a, Wf, Vf, why = r
            out.append((-(Wf - a * Vf), why))
            out.append((-(a - c0) * Vf, f"c0 = min(...) ≤ {a} and {Vf} ≥ 0"))
    return out


def decay_claim(rates, V, d) -> LeakClaim:
    """V' = −Σ w_i q_i + d ≤ −c0 V + d for V = Σ v_i q_i, c0 = min(w_i/v_i) (see
    :func:`leak_claim` for ``rates``)."""
    c0 = sp.Min(*[r[0] / r[1] if len(r) == 3 else r[0] for r in rates])
    slack = tuple(_comparison_slack(rates, c0))
    return LeakClaim(-c0 * V + d, slack, c0, d,
                     f"V' ≤ −c0·V + d, c0 = {c0}, d = {d}: V ≤ max(V(0), d/c0) (ultimate bound)")


def damping_squares(steps) -> tuple:
    """(d, slack) of nonlinear damping (docs/theory.md §11) for x' = f + δ. ``steps``: per step
    (ρ, κ, pairs, why), ``pairs`` the (y_v, δ_v) over the states v of the step's disturbance
    regressor, y_v = (Ψᵀz)_v (ψ_v·z for a scalar step):
    ρ(Σ_v y_vδ_v − κΣ_v y_v²) = −ρκΣ_v(y_v − δ_v/(2κ))² + ρΣ_v δ_v²/(4κ), so
    d = Σ ρΣ_v δ_v²/(4κ), and each step's square is one slack term ≤ 0 with the text ``why``."""
    d, slack = sp.Integer(0), []
    for r, k, pairs, why in steps:
        d += r * sp.Add(*[dv ** 2 for _, dv in pairs]) / (4 * k)
        slack.append((-r * k * sp.Add(*[(y - dv / (2 * k)) ** 2 for y, dv in pairs]), why))
    return d, tuple(slack)


def sum_of_squares(vec, M: sp.Matrix) -> sp.Expr:
    """vᵀMv as Σ_k d_k (l_kᵀv)² from the exact LDLᵀ of a rational M ≻ 0 (d_k > 0): the same
    polynomial, written so that a sign argument sees a sum of nonnegative terms."""
    L, D = M.LDLdecomposition()
    v = sp.Matrix(list(vec))
    return sp.Add(*[D[k, k] * ((L[:, k].T * v)[0]) ** 2 for k in range(M.rows)])


def form_ratio(Wm: sp.Matrix, Vm: sp.Matrix):
    """A rational a > 0 with Wm − a·Vm ⪰ 0, proven by exact LDLᵀ (Wm, Vm ≻ 0 exact), a within
    10⁻⁶ of the smallest generalised eigenvalue λ_min(Vm⁻¹Wm); None if not found."""
    import numpy as np
    from scipy.linalg import eigh

    from .lyap import is_positive_semidefinite, to_numpy
    lam = float(np.min(eigh(to_numpy(Wm), to_numpy(Vm), eigvals_only=True)))
    if not lam > 0:
        return None
    for shrink in (sp.Rational(999999, 1000000), sp.Rational(99, 100), sp.Rational(1, 2)):
        a = sp.nsimplify(lam, rational=True, tolerance=lam * 1e-9) * shrink
        a = sp.Rational(a).limit_denominator(10 ** 12)
        if a > 0 and is_positive_semidefinite(Wm - a * Vm):
            return a
    return None


def modified_claim(rob: Robust, estimates, layers, V_dot, text, *, rates=None, V=None,
                   why="W is not compared with the non-parameter part of V"):
    """(V_dot, slack, text, c0, d) of a design whose unmodified claim is V' = V_dot (= −W),
    described by ``text``.

    Projection keeps V_dot and adds its slack; σ with ``rates`` (a decomposition of W, see
    :func:`leak_claim`) gives V' ≤ −c0V + d; otherwise V' ≤ V_dot − Σ(μρ/2)|θ̃|² + d."""
    if rob.mode == "projection":
        slack = tuple(x for e, lay in zip(estimates, layers) for x in projection_slack(e, lay))
        return V_dot, slack, "V' ≤ −W, θ̂ in the box of the bounds widened by ε (projection; " \
            f"unmodified: {text})", None, sp.Integer(0)
    if rates is not None and rob.mode == "sigma":
        lc = leak_claim(rob, estimates, V, rates)
        return lc.V_dot, lc.slack, lc.text, lc.c0, lc.d
    decay, d, slack = sp.Integer(0), sp.Integer(0), []
    for est in estimates:
        de, dd, sl = leak_terms(rob, est)
        decay += de
        d += dd
        slack.append(sl)
    what = "σ" if rob.mode == "sigma" else "e1"
    return V_dot - decay + d, tuple(slack), \
        f"V' ≤ −W − ({what} leakage/2)|θ̃|² + d, d = {d} (unmodified: {text}); {no_level(why)}", \
        None, d


def interval_bounds(plant, exprs):
    """(lo, hi) of each expression over the box of the unknowns' bounds (interval arithmetic,
    an over-approximation), or None if an unknown has no bounds or an interval is unbounded."""
    if any(p.bounds is None for p in plant.unknown_parameters):
        return None
    box = {p.symbol: sp.AccumBounds(*p.bounds) for p in plant.unknown_parameters}
    out = []
    for e in exprs:
        v = sp.sympify(e).xreplace(box)
        v = sp.simplify(v) if not isinstance(v, (sp.AccumBounds, sp.Number)) else v
        if isinstance(v, sp.AccumBounds):
            lo, hi = v.min, v.max
        elif v.is_number:
            lo = hi = v
        else:
            return None
        if not (lo.is_finite and hi.is_finite):
            return None
        if lo == hi:
            lo, hi = lo - sp.Rational(1, 2), hi + sp.Rational(1, 2)
        out.append((sp.nsimplify(lo), sp.nsimplify(hi)))
    return tuple(out)


def e1_level(rob: Robust, estimates, lo_W, hi_V, push=sp.S.Zero):
    """V̄ with V' ≤ 0 whenever V > V̄ for the e1 law ρ = ν|e|, given W ≥ lo_W|e|² and
    V_x ≤ hi_V|e|² (rational bounds, proven by the caller).

    V' ≤ −lo_W|e|² − |e|Σ_k (μ_kν/2)(|θ̃_k|² − D_k²), D_k = |θ_k − θ0_k|. V' > 0 needs
    Σμ_k|θ̃_k|² < Σμ_kD_k² and |e| < r = Σ_k(μ_kν/2)D_k²/lo_W, so
    V < hi_V r² + Σ_k μ_kD_k²/(2 γ_min) (Γ_k diagonal). None for a full Γ.

    ``push`` (≥ 0): a term V' ≤ … + push·|e| more (a disturbance, e.g. 2eᵀPδ ≤ push·|e|).
    With K = Σ_k(μ_kν/2)D_k² + push, V' > 0 needs |e| < r = K/lo_W and Σμ_k|θ̃_k|² < 2K/ν,
    so V < hi_V r² + K/(ν γ_min) (the same level for push = 0)."""
    if not all(diagonal(e.Gamma) for e in estimates):
        return None
    nu = rob.gains[0].symbol
    mD = sp.Add(*[e.mu * sp.Add(*[(t - t0) ** 2 for t, t0 in zip(e.true, e.nominal)])
                  for e in estimates])
    gmin = sp.Min(*[e.Gamma[j, j] for e in estimates for j in range(len(e.hat))])
    r = (nu * mD / 2 + push) / lo_W
    return hi_V * r ** 2 + (mD / 2 + push / nu) / gmin
