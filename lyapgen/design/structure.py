"""Structure tests: does a plant have the form a method needs? Decompose it.

Each function either returns the decomposition or raises :class:`DesignError`
naming the term that breaks the form, with the file, key and line.
"""
from __future__ import annotations

import random
from dataclasses import dataclass

import sympy as sp

from ..plant.model import Plant
from ..plant.model import design_error as _err


def single_input(plant: Plant, method: str) -> sp.Symbol:
    """The plant's one input; refuse a plant with several."""
    if len(plant.inputs) != 1:
        raise _err(plant, "inputs", f"method {method} takes one input, got {len(plant.inputs)}")
    return plant.inputs[0]


def _names(syms) -> str:
    return ", ".join(s.name for s in syms)


@dataclass(frozen=True)
class StrictFeedback:
    """x_i' = f_i(x̄_i) + g_i(x̄_i) x_{i+1},  x_n' = f_n(x) + g_n(x) u.

    With unknown parameters θ (adaptive methods) ``f_i = φ_iᵀθ + f0_i`` and
    ``phi[i]`` is the tuple of ∂f_i/∂θ_j; otherwise ``phi`` is empty.
    """

    f: tuple
    g: tuple
    phi: tuple
    f0: tuple
    theta: tuple


def _nonlinear_term(expr, theta):
    """A term of ``expr`` in which some θ_j enters nonlinearly, or None."""
    for term in sp.Add.make_args(sp.expand(expr)):
        for th in theta:
            if term.has(th):
                d = sp.diff(term, th)
                if any(d.has(t) for t in theta):
                    return term
    return None


def check_linear_in(plant: Plant, key: str, expr, theta, what: str):
    """Refuse ``expr`` unless it is affine in every parameter of ``theta``."""
    for th in theta:
        d = sp.diff(expr, th)
        if any(d.has(t) for t in theta):
            term = _nonlinear_term(expr, theta)
            shown = f" ({term})" if term is not None else ""
            raise _err(plant, key, f"parameter {th.name} enters {what} nonlinearly{shown}; "
                                   "adaptive designs need dynamics linear in the unknown "
                                   "parameters")


def nonvanishing(plant: Plant, key: str, gain, what: str, variables, *, equation=None) -> None:
    """Refuse an input gain that is zero somewhere we can find (or identically).

    ``equation`` (e.g. ``"x2' = x1*u"``) prefixes the message when given.
    """
    gain = sp.sympify(gain)
    lead = f"{equation}: " if equation else ""
    if gain == 0:
        raise _err(plant, key, f"{lead}{what} is identically zero")
    if gain.is_number:
        return
    if gain.is_positive or gain.is_negative:
        return
    variables = sorted(gain.free_symbols & set(variables), key=lambda s: s.name)
    at0 = gain.subs({v: 0 for v in variables})
    if at0 == 0:
        zero = ", ".join(f"{v.name} = 0" for v in variables)
        raise _err(plant, key, f"{lead}{what} = {gain} vanishes at {zero}; the design "
                               "divides by it")
    if len(variables) == 1 and gain.is_polynomial(variables[0]):
        try:
            roots = sp.Poly(gain, variables[0]).real_roots()
        except (sp.PolynomialError, NotImplementedError, ValueError):
            roots = []
        if roots:
            raise _err(plant, key, f"{lead}{what} = {gain} vanishes at {variables[0].name} = "
                                   f"{roots[0]}; the design divides by it")
    # look for a sign change on random points (seeded: messages are deterministic)
    rng = random.Random(0)
    try:
        f = sp.lambdify(variables, gain, "math")
    except Exception:  # noqa: BLE001 - a printer gap must not crash the check
        return
    ref = None
    for _ in range(200):
        pt = [rng.uniform(-5, 5) for _ in variables]
        try:
            val = float(f(*pt))
        except Exception:  # noqa: BLE001 - math domain errors, functions math lacks
            continue
        if val == 0 or (ref is not None and (val > 0) != ref):
            where = ", ".join(f"{v.name} = {p:.3g}" for v, p in zip(variables, pt))
            raise _err(plant, key, f"{lead}{what} = {gain} changes sign (e.g. near {where}); "
                                   "the design needs it bounded away from 0")
        ref = val > 0 if ref is None else ref


def chain_order(plant: Plant, u) -> "list | None":
    """The order of the states that makes the plant a strict-feedback chain, or None.

    Walks the chain backwards: the last state is the one whose equation holds the input,
    each earlier one the only remaining state whose equation holds its successor; the
    order found must then be triangular (x_i' uses only x_1..x_{i+1}).
    """
    deps = {s: plant.dynamics[i].free_symbols for i, s in enumerate(plant.states)}
    remaining = list(plant.states)
    order = []
    nxt = u
    while remaining:
        cand = [s for s in remaining if nxt in deps[s]]
        if len(cand) != 1:
            return None
        order.insert(0, cand[0])
        remaining.remove(cand[0])
        nxt = cand[0]
    states = set(plant.states)
    for i, s in enumerate(order):
        allowed = set(order[: i + 2]) | ({u} if i == len(order) - 1 else set())
        if (deps[s] & (states | {u})) - allowed:
            return None
    return order


def _reorder_hint(plant: Plant, u) -> str:
    order = chain_order(plant, u)
    if order is None or list(order) == list(plant.states):
        return ""
    names = ", ".join(s.name for s in order)
    return f"; the states in the order [{names}] would be (reorder 'states')"


def split_equation(plant: Plant, key: str, xi, e, nxt, gi, theta, variables, *, last: bool,
                   adaptive: bool):
    """Split ``xi' = e = f_i + g_i nxt`` (``gi`` = ∂e/∂nxt, already known affine) into
    (f_i, φ_i, f_i0) with f_i = φ_iᵀθ + f_i0, refusing an unknown or vanishing gain, a
    non-unit gain of a virtual control in an adaptive design, and f_i nonlinear in θ.
    φ_i and f_i0 are None when there are no unknowns."""
    fi = sp.expand(e - gi * nxt) if sp.count_ops(e) < 200 else e.subs(nxt, 0)
    if any(gi.has(t) for t in theta):
        raise _err(plant, key, f"an unknown parameter enters the gain of {nxt.name} in "
                               f"{xi.name}' ({gi}); the input gains must be known")
    what = (f"the {'input' if last else 'virtual-control'} gain of {xi.name}' "
            f"(coefficient of {nxt.name})")
    nonvanishing(plant, key, gi, what, variables, equation=f"{xi.name}' = {e}")
    if adaptive and not last and gi != 1:
        raise _err(plant, key, f"{xi.name}' = ... + ({gi})*{nxt.name}: adaptive designs here "
                               f"need the form {xi.name}' = {nxt.name} + φᵀθ + f0 (unit gain)")
    if not theta:
        return fi, None, None
    check_linear_in(plant, key, fi, theta, f"{xi.name}'")
    phi = tuple(sp.diff(fi, t) for t in theta)
    f0i = fi.subs({t: 0 for t in theta})
    return fi, phi, (sp.expand(f0i) if sp.count_ops(f0i) < 200 else f0i)


def unknowns_for(plant: Plant, method: str, adaptive: bool) -> tuple:
    """The plant's unknown parameters, refused for a method that does not estimate them
    (and none for one that does)."""
    theta = plant.unknowns
    if theta and not adaptive:
        raise _err(plant, f"parameters.{theta[0].name}",
                   f"unknown parameter {theta[0].name} with method {method}: "
                   "use adaptive_backstepping or tuning_functions")
    if adaptive and not theta:
        raise _err(plant, "parameters", f"method {method} estimates unknown parameters, but none "
                                        "is declared unknown; use backstepping")
    return theta


def strict_feedback(plant: Plant, *, method: str, adaptive: bool) -> StrictFeedback:
    """Decompose a plant in (parametric) strict-feedback form.

    Raises
    ------
    DesignError
        Naming the state equation and the term that breaks the form.
    """
    x = plant.states
    n = len(x)
    u = single_input(plant, method)
    theta = unknowns_for(plant, method, adaptive)
    f, g, phi, f0 = [], [], [], []
    for i, (xi, e) in enumerate(zip(x, plant.dynamics)):
        key = f"dynamics.{xi.name}"
        last = i == n - 1
        nxt = u if last else x[i + 1]
        allowed = set(x[: i + 1]) | {nxt} | set(theta)
        extra = sorted(e.free_symbols - allowed,
                       key=lambda s: (x.index(s) if s in x else n, s.name))
        if extra:
            bad = extra[0]
            if bad == u:
                raise _err(plant, key, f"{xi.name}' depends on the input {u.name}; strict-feedback "
                                       f"form has {u.name} only in {x[-1].name}'"
                                       + _reorder_hint(plant, u))
            raise _err(plant, key, f"{xi.name}' depends on {bad.name}, so the plant is not in "
                                   f"strict-feedback form: it allows {_names(x[: i + 1])}"
                                   f"{'' if last else ', ' + nxt.name} here"
                                   + _reorder_hint(plant, u))
        gi = sp.diff(e, nxt)
        if gi.has(nxt):
            raise _err(plant, key, f"{xi.name}' is not affine in {nxt.name} (its coefficient {gi} "
                                   f"depends on {nxt.name})")
        fi, ph, f0i = split_equation(plant, key, xi, e, nxt, gi, theta, x, last=last,
                                     adaptive=adaptive)
        if theta:
            phi.append(ph)
            f0.append(f0i)
        f.append(fi)
        g.append(gi)
    if plant.output is not None and plant.output != x[0]:
        raise _err(plant, "output", f"for method {method} the output must be the first state of "
                                    f"the chain ({x[0].name}), got {plant.output.name}")
    return StrictFeedback(tuple(f), tuple(g), tuple(phi), tuple(f0), theta)
