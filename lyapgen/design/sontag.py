"""Sontag's universal formula for control-affine plants (docs/theory.md §6, eq. 6, 147) —
``sontag``.

For x' = f(x) + G(x)u and a control Lyapunov function V, with a = L_fV = ∇V·f
and the row b = L_GV = ∇V·G (β = |b|²):

    u = −κ bᵀ,   κ = (a + √(a² + β²)) / β   (β ≠ 0),   κ = 0   (β = 0),

so that V' = a + bu = −√(a² + |b|⁴) wherever b ≠ 0, and V' = a where b = 0
(negative there exactly when V is a CLF). The emitted κ is the numerically safe
form: for a ≤ 0 the identity a + √(a² + β²) = β²/(√(a² + β²) − a) gives
κ = β/(√(a² + β²) − a) with no cancellation, and the origin (a = β = 0) has its
own branch, so there is no 0/0 anywhere.

References
----------
E. D. Sontag, "A 'universal' construction of Artstein's theorem on nonlinear
stabilization", Systems & Control Letters 13 (1989) 117–123.
"""
from __future__ import annotations

import sympy as sp

from ..plant.model import Plant
from ..plant.options import SontagOptions
from .graph import Graph
from .linear import lqr_on_linearisation, lqr_summary
from .lyap import exact_matrix, quadratic_form
from .result import Claim, Design
from .structure_matched import control_affine, first_violation, linearisation, sample_points


def sontag_kappa(a, beta):
    """κ(a, β) of the universal formula in its numerically safe Piecewise form."""
    root = sp.sqrt(a ** 2 + beta ** 2)
    return sp.Piecewise((sp.Integer(0), sp.Eq(beta, 0)),
                        (beta / (root - a), a <= 0),
                        ((a + root) / beta, True))


def _clf_condition(plant: Plant, a, b) -> str:
    """Try to prove L_fV ≤ 0 on {L_GV = 0}; return a sentence for the assumptions."""
    x = plant.states
    if len(b) == 1 and sp.count_ops(b[0]) < 60:
        for xk in x:
            try:
                sols = sp.solve(b[0], xk, dict=False)
            except Exception:  # noqa: BLE001 - solve may raise anything; we only try
                continue
            if not sols and b[0].has(xk):
                continue
            if sols and all(sp.simplify(a.xreplace({xk: s})).is_nonpositive for s in sols):
                sol_txt = ", ".join(f"{xk.name} = {s}" for s in sols)
                return (f"CLF condition proven: L_gV = 0 only at {sol_txt}, where L_fV ≤ 0; so "
                        "V' = -√(a² + |b|⁴) everywhere")
    return ("V is a CLF: L_fV < 0 wherever L_gV = 0, x ≠ 0 (not proven symbolically; where it "
            "fails V' = L_fV)")


def sontag(plant: Plant, options: SontagOptions) -> Design:
    """Sontag's universal formula (single or multi-input).

    Parameters
    ----------
    plant : Plant
        x' = f(x) + G(x)u, known parameters, f(0) = 0.
    options : SontagOptions
        ``clf``: V(x); omitted: V = xᵀPx from LQR on the linearisation (``Q``, ``R``).

    Returns
    -------
    Design
        u = −κ(a, |b|²) bᵀ; claim V' = −√(a² + |b|⁴) where b ≠ 0 and V' = a where b = 0.

    Raises
    ------
    DesignError
        Not control-affine, unknown parameters, f(0) ≠ 0, a clf that is not
        positive at sample points or not 0 at the origin, or (without clf) a
        linearisation that is not stabilisable.
    """
    if plant.output is not None:
        raise plant.error("output", "method sontag regulates x to 0; remove 'output'")
    options.refuse("cancellation")
    x, u = plant.states, plant.inputs
    ca = control_affine(plant, method="sontag")
    summary = []
    if options.clf is not None:
        linearisation(plant, ca.f, ca.G, method="sontag")        # checks f(0) = 0
        V = options.clf.expr
        at0 = sp.simplify(V.xreplace({s: sp.Integer(0) for s in x}))
        if at0 != 0:
            raise options.clf.error(f"the clf must vanish at x = 0; it is {at0} there")
        bad = first_violation(V, sample_points(plant), lambda v: v > 0)
        if bad is not None:
            pt, v = bad
            where = ", ".join(f"{s.name} = {pt[s]:.3g}" for s in x)
            raise options.clf.error(f"the clf is not positive definite: V = {v:.3g} at {where}")
        source = "clf from the plant file"
    else:
        sol, A, B = lqr_on_linearisation(plant, options, ca.f, ca.G, method="sontag")
        # the rationals the emitted P denotes: L_fV, L_gV are then formed exactly (a Float
        # times the plant's rational coefficients would be rounded, and the law would not be
        # exactly Sontag's for this V)
        V = quadratic_form(x, exact_matrix(sol.P))
        source = "V = xᵀPx from LQR on the linearisation"
        summary.extend(lqr_summary(sol))
    G = Graph(list(x))
    grad = [sp.diff(V, s) for s in x]
    a = G.define("LfV", sp.Add(*[gi * fi for gi, fi in zip(grad, ca.f)]), keep=True)
    bs = []
    for j, uj in enumerate(u):
        bj = sp.Add(*[gi * ca.G[i, j] for i, gi in enumerate(grad)])
        bs.append(G.define("LgV" if len(u) == 1 else f"LgV_{uj.name}", bj, keep=True))
    beta = G.define("LgV_sq", sp.Add(*[bj ** 2 for bj in bs]), keep=True)
    kappa = G.define("kappa", sontag_kappa(a, beta), keep=True)
    control = tuple(-kappa * bj for bj in bs)
    root = sp.sqrt(a ** 2 + beta ** 2)
    V_dot = sp.Piecewise((a, sp.Eq(beta, 0)), (-root, True))
    cond = _clf_condition(plant, G.inline([a])[0], G.inline(bs))
    claim = Claim(V_dot, "V' = -√(a² + |b|⁴) where b = L_gV ≠ 0; V' = a = L_fV where b = 0",
                  assumptions=(cond,))
    summary.insert(0, f"{source}; a = L_fV, b = L_gV, κ = (a + √(a² + |b|⁴))/|b|² "
                      "(safe form for a ≤ 0: |b|²/(√(a² + |b|⁴) − a); κ = 0 at b = 0)")
    summary.append(cond)
    return Design(
        method="sontag", plant=plant, states=x, inputs=u, controller_states=(), xi0=(),
        reference=(), reference_rates=(), parameters=(), gains=(), graph=G,
        control=control, xi_dot=(), lyapunov=V, claim=claim, plant_rhs=plant.dynamics,
        quantities=dict(a=(a,), b=tuple(bs), kappa=(kappa,)), summary=tuple(summary))
