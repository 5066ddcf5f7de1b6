"""The integrals of the integral Lyapunov design, written so that no law divides by the error.

For a function g of the states, with x_n replaced by ν + s·t (s the error, ν the
offset: y_d for the first-order design, ν for the chain form), the design needs

    J = ∫_0^1 g(ν + s t) dt,   V = s² ∫_0^1 t g(ν + s t) dt,   K = s ∫_0^1 t g(ν + s t) dt

(V = ∫_0^s σ g(σ + ν) dσ after σ = s·t; J = (1/s)∫_0^s g(σ + ν) dσ). Each is emitted
in closed form when SymPy integrates it to an expression that is finite at s = 0
without a limit (the antiderivative is checked by differentiation), and otherwise by
Gauss–Legendre quadrature on [0, 1]: a finite sum with numeric nodes, whose exact
form (a SymPy Integral) the randomised proof evaluates instead.
"""
from __future__ import annotations

import random

import sympy as sp

QUADRATURE_NODES = 12

# the integration variables: upper limit s (the error), offset ν, and t ∈ [0, 1]
S_VAR = sp.Symbol("lg_e", real=True)
NU_VAR = sp.Symbol("lg_yd", real=True)
T_VAR = sp.Symbol("lg_s", real=True)


def regular_at_zero(expr, s) -> bool:
    """True if ``expr`` has no denominator that vanishes at s = 0 and no Piecewise/complex part."""
    if expr.has(sp.Piecewise, sp.I, sp.Integral, sp.zoo, sp.nan, sp.oo):
        return False
    for p in sp.preorder_traversal(expr):
        if p.is_Pow and p.exp.is_negative and p.base.has(s):
            if sp.simplify(p.base.subs(s, 0)) == 0:
                return False
        if isinstance(p, sp.log) and p.args[0].has(s) and sp.simplify(p.args[0].subs(s, 0)) == 0:
            return False
    return True


def closed_form(g, x, kind):
    """The integral of ``kind`` "J" or "V" of g (a function of the state x) in closed form, or None.

    J: (H(ν + s) − H(ν))/s with H' = g; V: K(s) − K(0) with K'(σ) = σ g(σ + ν).
    Each antiderivative is checked by differentiation (SymPy's integrator is not
    trusted blindly), and the result must be finite at s = 0 without a limit.
    """
    z = sp.Symbol("lg_z", real=True)
    if kind == "J":
        integrand = g.xreplace({x: z})
    else:
        integrand = z * g.xreplace({x: z + NU_VAR})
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
        r = sp.cancel((H.xreplace({z: NU_VAR + S_VAR}) - H.xreplace({z: NU_VAR})) / S_VAR)
    else:
        r = H.xreplace({z: S_VAR}) - H.xreplace({z: 0})
    r = sp.expand(r) if sp.count_ops(r) < 200 else r
    return r if regular_at_zero(r, S_VAR) else None


def gauss_legendre(n):
    """Nodes and weights of the n-point Gauss–Legendre rule on [0, 1], as exact-repr Floats."""
    import numpy as np
    xs, ws = np.polynomial.legendre.leggauss(n)
    return [(sp.Float(repr(float((xi + 1) / 2))), sp.Float(repr(float(wi / 2))))
            for xi, wi in zip(xs, ws)]


class Integrals:
    """Emits the design's integrals as graph intermediates and records how each was done.

    ``x`` is the state the integrand's last argument is (x_n), ``back`` maps
    (S_VAR, NU_VAR) to their expressions in the base variables (the error and the
    offset). ``forms`` lists "label: closed form / quadrature" for the summary,
    ``exact`` the exact definitions of approximated intermediates (for
    :attr:`~lyapgen.design.result.ProofPlan.exact`), ``quadratures`` the
    (label, quadrature, exact) triples for :meth:`quadrature_error`.
    """

    def __init__(self, graph, x, back):
        self.graph, self.x, self.back = graph, x, back
        self.nodes = gauss_legendre(QUADRATURE_NODES)
        self.forms: list = []
        self.exact: dict = {}
        self.quadratures: list = []

    def integral(self, label, g, kind):
        """(emitted, exact or None): the ``kind`` "J", "V" or "K" integral of g in S_VAR, NU_VAR."""
        inner = g.xreplace({self.x: NU_VAR + S_VAR * T_VAR}) * (1 if kind == "J" else T_VAR)
        scale = {"J": 1, "V": S_VAR ** 2, "K": S_VAR}[kind]
        exact = scale * sp.Integral(inner, (T_VAR, 0, 1))
        closed = closed_form(g, self.x, "J" if kind == "J" else "V")
        if closed is not None and kind == "K":
            closed = sp.cancel(closed / S_VAR)
            closed = sp.expand(closed) if sp.count_ops(closed) < 200 else closed
            if not regular_at_zero(closed, S_VAR):
                closed = None
        if closed is not None:
            self.forms.append(f"{label}: closed form")
            return closed, None
        quad = scale * sp.Add(*[w * inner.xreplace({T_VAR: t}) for t, w in self.nodes])
        self.forms.append(f"{label}: {QUADRATURE_NODES}-point Gauss–Legendre quadrature on [0, 1]")
        self.quadratures.append((label, quad, exact))
        return quad, exact

    def emit(self, name, parts, kind, *, keep_empty=False):
        """Define Σ coefficient·∫(…) over ``parts`` ((coefficient, label, g), ...) as one
        intermediate; record its exact form if any part is approximated. An empty sum is
        kept opaque only if ``keep_empty``."""
        emitted, exact, approx = [], [], False
        for coeff, label, g in parts:
            if g == 0:
                continue
            em, ex = self.integral(label, g, kind)
            emitted.append(coeff * em)
            exact.append(coeff * (em if ex is None else ex))
            approx = approx or ex is not None
        sym = self.graph.define(name, sp.Add(*emitted).xreplace(self.back),
                                keep=bool(emitted) or keep_empty)
        if approx:
            self.exact[sym] = sp.Add(*exact).xreplace(self.back)
        return sym

    def quadrature_error(self, plant, names=("e", "y_d"), extra=()) -> str:
        """Largest |quadrature − exact| at random (s, ν, extra) in [-2, 2]^k, θ as simulated."""
        import mpmath
        vals = dict(plant.simulation.parameters) if plant.simulation is not None else \
            {p.symbol: p.nominal for p in plant.unknown_parameters}
        rng = random.Random(7)
        worst = 0.0
        for _ in range(20):
            sv, nv = rng.uniform(-2, 2), rng.uniform(-2, 2)
            others = {v: rng.uniform(-2, 2) for v in extra}
            for _label, quad, exact in self.quadratures:
                sub = {S_VAR: sv, NU_VAR: nv, **others, **vals}
                q = float(quad.xreplace(sub).evalf(20))
                integrand = sp.lambdify([T_VAR], exact.xreplace(sub).atoms(sp.Integral).pop()
                                        .function, modules="mpmath")
                scale = exact.xreplace(sub).as_independent(sp.Integral)[0]
                ex = float(scale) * float(mpmath.quad(integrand, [0, 1]))
                worst = max(worst, abs(q - ex) / max(1.0, abs(ex)))
        if extra:
            return (f"quadrature: largest relative error {worst:.1e} over 20 samples of "
                    f"({', '.join(names + tuple(v.name for v in extra))}) in "
                    f"[-2, 2]^{2 + len(extra)} (θ at the simulation values)")
        return (f"quadrature: largest relative error {worst:.1e} over 20 samples of "
                f"({', '.join(names)}) in [-2, 2]² (θ at the simulation values)")
