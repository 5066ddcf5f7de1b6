"""A weighted adaptive design for a vanishing input gain (eq. 150–158, corrected) —
method ``structured_adaptive``.

Plant (two states, one input, one unknown θ of known sign ``positive``, λ > 0 known):

    x1' = θ(x2 − λx1),    x2' = f20(x) + θ f21(x) + g(x) u

where g may vanish (the survey's example: λ = 1, f2 = 0, g = −x1). The generic
recursion divides by g; this design never does. With 0 < c < λ, a weight κ > 0
(eq. 149: V_2 = κV_1 + z2²/2) and k = κ + c(λ − c):

    z1 = x1,  α1 = c x1 (keeps the helpful −λθx1),  z2 = x2 − c x1,
    z1' = θz2 − (λ − c)θz1,   z2' = −cθz2 + c(λ − c)θx1 + f20 + θf21 + g u,
    V = κz1²/2 + z2²/2 + θ̃²/(2γ),
    V' = −κ(λ − c)θz1² − cθz2² + z2(f20 + θ(f21 + k x1) + g u) − θ̃θ̂'/γ.

Every term u must cancel is a multiple of g: q0 = f20/g and q1 = (f21 + k x1)/g are
smooth (checked exactly, each of f20, f21 and x1 separately, since k is a gain), and

    u = −q0 − θ̂ q1,   θ̂' = γ g q1 z2,   V' = −κ(λ − c)θz1² − cθz2² ≤ 0  (θ > 0).

The survey's example gives u = kθ̂, θ̂' = γk x1 z2 (docs/theory.md §12). (The survey's printed
α1 = −c0 z1 gives V' = +c0θz2² + …: wrong.) Where a term is not a multiple of g no such
design exists along this route, and the plant is refused naming the term.
"""
from __future__ import annotations

import sympy as sp

from ..plant.model import Plant
from ..plant.model import design_error as _err
from ..plant.options import StructuredOptions
from . import adaptation as ad
from .gains import given_gain, scalar_gain
from .graph import Graph
from .result import Assumption, Claim, Design, Gain

METHOD = "structured_adaptive"


def _key(x):
    return f"dynamics.{x.name}"


def _smooth_quotient(plant, num, g, x, what):
    """num/g if it is smooth on the whole state space (no denominator that can vanish)."""
    if num == 0:
        return sp.Integer(0)
    q = sp.cancel(sp.together(num / g))
    den = sp.denom(q)
    if den.free_symbols & set(x):
        sgn = den.is_positive or den.is_negative
        if not sgn:
            raise _err(plant, _key(x[1]),
                       f"u must cancel {what} in z2', which is not a multiple of the input gain "
                       f"{g} ({what}/({g}) = {q} is not defined where {den} = 0); no design "
                       f"without division by the vanishing gain exists along this route")
    return q


def structured_adaptive(plant: Plant, options: StructuredOptions) -> Design:
    """The corrected eq. 150–158 design (see the module docstring).

    Raises
    ------
    DesignError
        Not of the form above (the equation and term named), θ without ``sign: positive``,
        gains outside 0 < c < λ, a term of z2' that the input gain does not divide.
    """
    x = plant.states
    if len(x) != 2 or len(plant.inputs) != 1:
        raise _err(plant, "states", f"method {METHOD} takes two states and one input")
    u = plant.inputs[0]
    unknown = plant.unknown_parameters
    if len(unknown) != 1:
        raise _err(plant, "parameters", f"method {METHOD} takes exactly one unknown parameter θ "
                                        f"(the gain of x1'), got {len(unknown)}")
    par = unknown[0]
    th = par.symbol
    if par.sign != "positive":
        raise _err(plant, f"parameters.{par.name}",
                   f"method {METHOD} needs sign: positive for {par.name}: with θ < 0 (or an "
                   "unknown sign) x1' = θ(x2 − λx1) is destabilised by every α1 = c·x1")
    x1, x2 = x
    f1, f2 = plant.dynamics
    q1 = sp.expand(f1 / th)
    if sp.expand(f1 - th * q1) != 0 or q1.has(th) or q1.has(u):
        raise _err(plant, _key(x1), f"x1' = {f1} is not θ·(x2 − λ·x1) with θ = {th}")
    lam = -sp.diff(q1, x1)
    if sp.expand(q1 - (x2 - lam * x1)) != 0 or lam.free_symbols:
        extra = sp.expand(q1 - x2 + lam * x1)
        raise _err(plant, _key(x1), f"x1' = {f1} is not θ·(x2 − λ·x1) with a constant λ: the term "
                                    f"{th}*({extra if extra != 0 else q1}) breaks it")
    if not lam > 0:
        raise _err(plant, _key(x1), f"x1' = θ(x2 − λx1) needs λ > 0 (the helpful drift), got "
                                    f"λ = {lam}")
    g = sp.diff(f2, u)
    if g.has(u) or g.has(th):
        raise _err(plant, _key(x2), f"x2' is not affine in {u.name} with a known gain (the "
                                    f"coefficient of {u.name} is {g})")
    if g == 0:
        raise _err(plant, _key(x2), f"the input {u.name} does not enter x2'")
    rest = sp.expand(f2 - g * u)
    f21 = sp.diff(rest, th)
    f20 = sp.expand(rest - th * f21)
    if f21.has(th):
        raise _err(plant, _key(x2), f"x2' is not affine in {th}")

    options.refuse("cancellation")
    c = scalar_gain(options.gains, "c", lam / 2)
    if not c.default < lam:
        raise _err(plant, "design.gains.c", f"the gain c must satisfy 0 < c < λ = {lam} "
                                            f"(α1 = c·x1 keeps part of the drift −λθx1)")
    gamma = scalar_gain(options.gains, "gamma", 1)
    kappa = _weight(options.weights)
    k = kappa.symbol + c.symbol * (lam - c.symbol)
    q0 = _smooth_quotient(plant, f20, g, x, f"the term {f20}") if f20 != 0 else sp.Integer(0)
    qa = _smooth_quotient(plant, f21, g, x, f"θ·({f21})") if f21 != 0 else sp.Integer(0)
    qb = _smooth_quotient(plant, x1, g, x, f"θ·(κ + c(λ − c))·{x1.name}")
    th_hat = sp.Symbol(f"{par.name}_hat", real=True)
    G = Graph([x1, x2, th_hat])
    z1 = G.define("z1", x1, keep=True)
    a1 = G.define("alpha1", c.symbol * x1, keep=True)
    z2 = G.define("z2", x2 - a1)
    Q0 = G.define("q0", q0)
    Q1 = G.define("q1", qa + k * qb, keep=True)
    control = G.define("u", -Q0 - th_hat * Q1)
    gG = G.define("g", g)
    rob = ad.robust(options.adaptation, z1)
    bounds = ad.check_projection(plant, rob, sp.Matrix([[gamma.symbol]])) \
        if rob.mode == "projection" else None
    est = ad.Estimate((th_hat,), (th,), (par.nominal,), sp.Matrix([[gamma.symbol]]),
                      sp.Matrix([gG * Q1 * z2]), bounds=bounds)
    law, layers = ad.update(G, rob, est, f"{par.name}_hat")
    V = kappa.symbol * z1 ** 2 / 2 + z2 ** 2 / 2 + (th - th_hat) ** 2 / (2 * gamma.symbol)
    W1 = kappa.symbol * (lam - c.symbol) * th
    W2 = c.symbol * th
    V_dot = -W1 * z1 ** 2 - W2 * z2 ** 2
    assumptions = (Assumption(f"{th} > 0 (its declared sign): V' ≤ 0"), f"0 < c < λ = {lam}")
    gains = [c, kappa, gamma] + list(rob.gains)
    summary = [f"x1' = θ(x2 − λx1) with λ = {lam}; input gain g = {g} (may vanish); "
               f"q0 = f20/g = {q0}, q1 = (f21 + k·x1)/g = {qa + k * qb} (k = κ + c(λ − c))"]
    bound = None
    text = "V' = -κ(λ - c)θ z1² - cθ z2² ≤ 0 (θ > 0, 0 < c < λ)"
    slack = ()
    if rob.mode == "projection":
        slack = ad.projection_slack(est, layers)
        text = "V' ≤ -κ(λ - c)θ z1² - cθ z2², θ̂ in the box of the bounds widened by ε"

    elif rob.leaks:
        lc = ad.leak_claim(rob, [est], V, [(W1, kappa.symbol / 2, z1 ** 2),
                                           (W2, sp.Rational(1, 2), z2 ** 2)])
        V_dot, slack, text = lc.V_dot, lc.slack, lc.text
        if lc.c0 is not None:
            bound = lc.d / lc.c0
            summary.append(f"σ-modification: c0 = {lc.c0}, d = {lc.d}")
    claim = Claim(V_dot, text, slack=tuple(slack), assumptions=assumptions)
    return Design(
        method=METHOD, plant=plant, states=x, inputs=plant.inputs,
        controller_states=(th_hat,), xi0=(par.nominal,), reference=(), reference_rates=(),
        parameters=(th,), gains=tuple(gains), graph=G, control=(control,),
        xi_dot=tuple(law), lyapunov=V, claim=claim, plant_rhs=plant.dynamics,
        quantities=dict(z=(z1, z2), alpha=(a1,), q=(Q0, Q1)),
        summary=tuple(summary), ultimate_bound=bound)


def _weight(weights) -> Gain:
    """κ2 of V_2 = κ2·V_1 + z2²/2 from ``design.weights: [κ2]`` (default 1)."""
    if weights is None:
        return Gain("weight2", sp.Symbol("weight2", positive=True), sp.Integer(1), True)
    return given_gain("weight2", weights.values[0])
