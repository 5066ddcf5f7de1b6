"""Structure tests for the linear, canonical, matched and control-affine plant classes.

Used by ``lqr``, ``mrac``, ``lyapunov_redesign`` and ``sontag`` (docs/theory.md §4–6).
Each function returns a decomposition of the plant's dynamics or raises
:class:`DesignError` naming the key, its line and the term that breaks the form.
"""
from __future__ import annotations

from dataclasses import dataclass

import sympy as sp

from ..plant.model import Plant
from ..plant.model import design_error as _err
from .structure import check_linear_in, single_input


def _key(x) -> str:
    return f"dynamics.{x.name}"


def _terms(expr):
    e = sp.expand(expr) if sp.count_ops(expr) < 2000 else expr
    return sp.Add.make_args(e)


def _no_unknowns(plant: Plant, method: str, why: str = ""):
    if plant.unknowns:
        p = plant.unknowns[0]
        raise _err(plant, f"parameters.{p.name}", f"parameter {p.name} is unknown, but method "
                                                  f"{method} needs every parameter known{why}")


# -- linear plants ------------------------------------------------------------------------
def linear_system(plant: Plant, *, method: str):
    """x' = Ax + Bu with constant (exact) A, B.

    Raises
    ------
    DesignError
        For an unknown parameter, a term that is not (number)·(state or input),
        or a constant offset.
    """
    _no_unknowns(plant, method, " (use mrac or lyapunov_redesign for unknown parameters)")
    x, u = plant.states, plant.inputs
    vars_ = list(x) + list(u)
    A = sp.zeros(len(x), len(x))
    B = sp.zeros(len(x), len(u))
    for i, (xi, e) in enumerate(zip(x, plant.dynamics)):
        for term in _terms(e):
            coeff, var = _linear_term(term, vars_)
            if var is None:
                what = ("a constant offset" if not term.free_symbols else
                        "not linear in the states and inputs")
                raise _err(plant, _key(xi), f"{xi.name}' has the term {term}, {what}; method "
                                            f"{method} needs a linear plant x' = Ax + Bu")
            if var in x:
                A[i, x.index(var)] += coeff
            else:
                B[i, u.index(var)] += coeff
    return A, B


def _linear_term(term, vars_):
    """(c, v) if term = c·v with c a real number and v one of ``vars_``; else (None, None)."""
    syms = term.free_symbols
    if len(syms) != 1:
        return None, None
    v = next(iter(syms))
    if v not in vars_:
        return None, None
    c = sp.diff(term, v)
    if c.free_symbols or not c.is_real or sp.expand(term - c * v) != 0:
        return None, None
    return c, v


def linearisation(plant: Plant, f: tuple, G: sp.Matrix, *, method: str):
    """A = ∂f/∂x(0), B = G(0) for x' = f(x) + G(x)u, after checking f(0) = 0."""
    x = plant.states
    zero = {s: sp.Integer(0) for s in x}
    for xi, fi in zip(x, f):
        v = sp.simplify(fi.xreplace(zero)) if fi.xreplace(zero) != 0 else 0
        if v != 0:
            raise _err(plant, _key(xi), f"the origin is not an equilibrium of the unforced plant: "
                                        f"{xi.name}' = {v} at x = 0, u = 0 (method {method} "
                                        "stabilises x = 0; shift the coordinates or add a "
                                        "feedforward first)")
    A = sp.Matrix([[sp.diff(fi, xj).xreplace(zero) for xj in x] for fi in f])
    B = G.xreplace(zero)
    for M, what in ((A, "A"), (B, "B")):
        for v in M:
            if not (v.is_number and v.is_real and v.is_finite):
                raise _err(plant, "dynamics", f"the linearisation at x = 0 is not defined "
                                              f"({what} has the entry {v})")
    return sp.Matrix(A), sp.Matrix(B)


# -- control-affine plants ------------------------------------------------------------------
@dataclass(frozen=True)
class ControlAffine:
    """x' = f(x) + G(x) u with G an n×m matrix (columns: inputs)."""

    f: tuple
    G: sp.Matrix


def control_affine(plant: Plant, *, method: str, allow_unknowns: bool = False) -> ControlAffine:
    """Split the dynamics into f(x) + G(x)u; refuse terms nonlinear in u."""
    if not allow_unknowns:
        _no_unknowns(plant, method)
    x, u = plant.states, plant.inputs
    G = sp.zeros(len(x), len(u))
    f = []
    for i, (xi, e) in enumerate(zip(x, plant.dynamics)):
        for j, uj in enumerate(u):
            gij = sp.diff(e, uj)
            bad = [v for v in u if gij.has(v)]
            if bad:
                term = next((t for t in _terms(e) if t.has(uj) and sp.diff(t, uj).has(*u)), e)
                raise _err(plant, _key(xi), f"{xi.name}' is not affine in the input {uj.name}: "
                                            f"the term {term}; method {method} needs "
                                            "x' = f(x) + g(x)u")
            G[i, j] = gij
        fi = e.xreplace({v: sp.Integer(0) for v in u})
        f.append(sp.expand(fi) if sp.count_ops(fi) < 200 else fi)
    if all(v == 0 for v in G):
        raise _err(plant, "dynamics", "no dynamics depends on an input")
    return ControlAffine(tuple(f), G)


# -- matched uncertainty -------------------------------------------------------------------
@dataclass(frozen=True)
class Matched:
    """x' = f(x) + g(x)[u + ω(x)ᵀθ] (single input); ``omega`` empty without θ."""

    f: tuple
    g: tuple
    omega: tuple
    theta: tuple


def matched(plant: Plant, *, method: str, adaptive: bool) -> Matched:
    """Find the matched decomposition of a single-input plant.

    The unknown parameters θ must enter linearly and only through the input
    channel: ∂F/∂θ_j = g(x) ω_j(x) with g = ∂F/∂u.

    Raises
    ------
    DesignError
        For a multi-input plant, a term nonlinear in u or θ, an unknown in the
        input gain, or a θ-term in a state equation the input does not reach
        (unmatched), or one that is not proportional to g.
    """
    x = plant.states
    u = single_input(plant, method)
    theta = plant.unknowns
    if theta and not adaptive:
        raise _err(plant, f"parameters.{theta[0].name}",
                   f"parameter {theta[0].name} is unknown; with uncertainty: {{bound: ...}} the "
                   "uncertainty is the matched signal δ(x, t) (simulation.disturbance), so every "
                   "parameter must be known; use uncertainty: adaptive for unknown parameters")
    if adaptive and not theta:
        raise _err(plant, "design.uncertainty", "uncertainty: adaptive estimates unknown "
                                                "parameters, but no parameter is declared "
                                                "unknown")
    ca = control_affine(plant, method=method, allow_unknowns=True)
    g = tuple(ca.G[:, 0])
    f = []
    for xi, gi, e in zip(x, g, plant.dynamics):
        if any(gi.has(t) for t in theta):
            raise _err(plant, _key(xi), f"an unknown parameter enters the input gain of "
                                        f"{xi.name}' ({gi}); the matched form needs a known g(x)")
        if theta:
            check_linear_in(plant, _key(xi), e, theta, f"{xi.name}'")
        f0 = e.xreplace({u: sp.Integer(0)}).xreplace({t: sp.Integer(0) for t in theta})
        f.append(sp.expand(f0) if sp.count_ops(f0) < 200 else f0)
    omega = []
    for th in theta:
        d = [sp.diff(e, th) for e in plant.dynamics]
        w = None
        for xi, gi, di in zip(x, g, d):
            if di == 0:
                continue
            if gi == 0:
                term = next((t for t in _terms(plant.dynamics[x.index(xi)]) if t.has(th)), di * th)
                raise _err(plant, _key(xi), f"the uncertainty is not matched: {xi.name}' contains "
                                            f"the term {term} with the unknown {th.name}, but the "
                                            f"input {u.name} does not enter {xi.name}'; "
                                            "lyapunov_redesign needs x' = f(x) + g(x)[u + ω(x)ᵀθ]")
            w = sp.cancel(di / gi)
            break
        if w is None:
            raise _err(plant, f"parameters.{th.name}", f"parameter {th.name} does not appear in "
                                                       "the dynamics")
        for xi, gi, di in zip(x, g, d):
            if sp.cancel(di - gi * w) != 0:
                raise _err(plant, _key(xi), f"the uncertainty is not matched: in {xi.name}' the "
                                            f"{th.name}-term {sp.factor(di)}·{th.name} is not "
                                            f"g·ω = ({gi})·({w}) as in the other equations")
        omega.append(w)
    return Matched(tuple(f), g, tuple(omega), theta)


# -- MRAC: controllable canonical form --------------------------------------------------------
@dataclass(frozen=True)
class Companion:
    """x_i' = x_{i+1} (i < n), and the last row.

    LTI form: x_n' = Σ c_i x_i + g u (``lti`` True; ``coeffs`` = c_i = −a_i, ``gain`` = g,
    expressions in the unknown parameters). Nonlinear form: x_n' = f0(x) + φ(x)ᵀθ + β u
    (``phi``, ``f0``, ``gain`` = β a known nonzero number).
    """

    lti: bool
    coeffs: tuple
    gain: sp.Expr
    sign: int
    phi: tuple = ()
    f0: sp.Expr = sp.Integer(0)
    theta: tuple = ()


def companion(plant: Plant, *, method: str) -> Companion:
    """Decompose a plant in controllable canonical form (MRAC, eq. 17–18 and 30–31)."""
    x = plant.states
    n = len(x)
    u = single_input(plant, method)
    theta = plant.unknowns
    for i in range(n - 1):
        e = plant.dynamics[i]
        if sp.expand(e - x[i + 1]) != 0:
            extra = [t for t in _terms(e - x[i + 1])]
            raise _err(plant, _key(x[i]), f"{x[i].name}' = {e} is not {x[i + 1].name}: the term "
                                          f"{extra[0]} breaks the controllable canonical form "
                                          f"x_i' = x_(i+1) that method {method} needs")
    last = plant.dynamics[-1]
    key = _key(x[-1])
    gain = sp.diff(last, u)
    if gain.has(u) or any(gain.has(s) for s in x):
        raise _err(plant, key, f"{x[-1].name}' is not affine in {u.name} with a constant gain "
                               f"(the coefficient of {u.name} is {gain})")
    if gain == 0:
        raise _err(plant, key, f"the input {u.name} does not enter {x[-1].name}'")
    rest = sp.expand(last - gain * u)
    lti = True
    coeffs = []
    for term in sp.Add.make_args(rest):
        if not term.free_symbols & set(x):
            if term != 0:
                raise _err(plant, key, f"{x[-1].name}' has the offset term {term} (no state "
                                       f"factor); method {method} needs x_n' = Σ c_i x_i + g u "
                                       "or φ(x)ᵀθ + u")
    for xi in x:
        c = sp.diff(rest, xi)
        if c.free_symbols & set(x):
            lti = False
            break
        coeffs.append(c)
    if lti:
        if gain.is_positive:
            sign = 1
        elif gain.is_negative:
            sign = -1
        else:
            unk = [t.name for t in theta if gain.has(t)]
            hint = (f"; declare 'sign: positive' or 'sign: negative' for {', '.join(unk)}"
                    if unk else "")
            raise _err(plant, key, f"the sign of the input gain g = {gain} is not known{hint}; "
                                   f"method {method} needs it")
        return Companion(True, tuple(coeffs), gain, sign, theta=theta)
    # nonlinear form x_n' = f0(x) + φ(x)ᵀθ + β u
    if gain.free_symbols:
        raise _err(plant, key, f"{x[-1].name}' is nonlinear in the states, and the input gain "
                               f"{gain} is unknown; the nonlinear MRAC form is "
                               f"{x[-1].name}' = φ(x)ᵀθ + f0(x) + β·{u.name} with a known β")
    if not theta:
        raise _err(plant, key, f"{x[-1].name}' is nonlinear in the states and has no unknown "
                               f"parameter; the nonlinear MRAC form is {x[-1].name}' = φ(x)ᵀθ + u "
                               "with θ unknown (use sontag or lqr for known plants)")
    check_linear_in(plant, key, rest, theta, f"{x[-1].name}'")
    phi = tuple(sp.diff(rest, t) for t in theta)
    f0 = sp.expand(rest.xreplace({t: sp.Integer(0) for t in theta}))
    return Companion(False, (), gain, 1 if gain > 0 else -1, phi=phi, f0=f0, theta=theta)


def sample_points(plant: Plant, count: int = 200, seed: int = 0, scale: float = 2.0):
    """Deterministic random state points for sanity checks of user-given functions."""
    import random
    rng = random.Random(seed)
    return [{s: rng.uniform(-scale, scale) for s in plant.states} for _ in range(count)]


def first_violation(expr, points, predicate):
    """The first sample point where ``predicate(value)`` fails (None if none)."""
    syms = sorted(sp.sympify(expr).free_symbols, key=lambda s: s.name)
    f = sp.lambdify(syms, expr, "math")
    for pt in points:
        try:
            v = float(f(*[pt[s] for s in syms]))
        except (ValueError, ZeroDivisionError, OverflowError, TypeError):
            continue
        if v != v or not predicate(v):
            return pt, v
    return None
