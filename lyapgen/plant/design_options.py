"""Read ``design:`` into the typed options of :mod:`lyapgen.plant.options`.

One reader per YAML key (:data:`READERS`); the options class the method table
names says which keys a method takes (its fields). Readers check types, signs,
lengths that the plant alone fixes, and the names an expression may use; the
design checks what depends on its own analysis (matrix sizes, definiteness,
positivity on the state space) and raises through the option's ``error``.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Optional

import sympy as sp

from .options import (
    MODIFICATIONS,
    Adaptation,
    Cancellation,
    Damping,
    DesignOptions,
    Expression,
    Gains,
    Nominal,
    Numbers,
    Origin,
    ReferenceModel,
    Setpoint,
    Uncertainty,
    Weights,
)
from .read import expression, number, positive
from .yamlsrc import YNode, describe


@dataclass(frozen=True)
class Context:
    """What the option readers need to know about the plant (read before ``design:``)."""

    file: Optional[str]
    method: object                   # the Method row (lyapgen.plant.methods)
    design: YNode                    # the design: mapping
    states: tuple
    parameters: tuple                # Parameter records
    inputs: tuple = ()

    @property
    def known_values(self) -> dict:
        return {p.symbol: p.value for p in self.parameters if not p.unknown}

    def origin(self, key: str) -> Origin:
        """The origin of ``design.<key>``: the lines of its subtree (empty if absent)."""
        node = self.design.get(key)
        lines = {} if node is None else subtree_lines(node)
        return Origin(self.file, f"design.{key}", lines, self.design.head_line)


def subtree_lines(node: YNode) -> dict:
    """Dotted path -> line (its key's line for a block) of ``node`` and everything in it."""
    out = {}
    stack = [node]
    while stack:
        n = stack.pop()
        out[n.path] = n.head_line
        if n.is_map:
            stack.extend(n.value.values())
        elif n.is_seq:
            stack.extend(n.value)
    return out


def read_options(ctx: Context) -> DesignOptions:
    """The options object of ``ctx.method`` (its keys were checked by the loader)."""
    cls = ctx.method.options
    kw = {}
    for key in cls.keys()[1:]:
        node = ctx.design.get(key)
        kw[key] = READERS[key](ctx, node, ctx.origin(key))
    opts = cls(method=ctx.method.name, origin=Origin(ctx.file, "design", subtree_lines(ctx.design)),
               **kw)
    for check in ctx.method.checks:
        check(ctx, opts)
    return opts


# -- one reader per key: (ctx, node or None, origin) -> option ----------------------------------
def _numbers(node: YNode, origin: Origin, what: str, entry: Callable) -> Numbers:
    """A number, a list of numbers or a list of equally long rows, each read by ``entry``."""
    if node.is_map:
        raise node.error(f"{what} must be a number or a list, got a mapping")
    if not node.is_seq:
        return Numbers("scalar", entry(node), origin=origin)
    items = node.value
    if not items:
        raise node.error(f"{what} is an empty list")
    rows = [i for i in items if i.is_seq]
    if not rows:
        return Numbers("list", tuple(entry(i) for i in items), origin=origin)
    if len(rows) != len(items):
        raise node.error(f"{what} mixes numbers and rows; give a list of numbers "
                         "(a diagonal) or a list of rows (a matrix)")
    return Numbers("rows", tuple(tuple(entry(c) for c in r.value) for r in items), origin=origin)


def read_gains(ctx: Context, node: Optional[YNode], origin: Origin) -> Gains:
    """``design.gains``: each gain a number > 0, a list of them, or a matrix (diagonal > 0)."""
    if node is None or node.value is None:
        return Gains(origin=origin)
    node.require_map("a mapping of gain names to values")
    names = ctx.method.gains
    if not names and node.value:
        raise node.error(f"method {ctx.method.name} takes no gains under design.gains")
    node.check_keys(names)
    values = []
    for name, gnode in node.value.items():
        values.append((name, _gain(gnode, name, Origin(ctx.file, gnode.path, subtree_lines(gnode),
                                                       gnode.head_line))))
    return Gains(values=tuple(values), origin=origin)


def _gain(node: YNode, name: str, origin: Origin) -> Numbers:
    what = f"gain {name}"
    if node.is_seq and any(i.is_seq for i in node.value) and name == "c":
        raise node.error("gain c is one value per step: a number or a list of numbers")
    if not (node.is_seq and node.value and all(i.is_seq for i in node.value)):
        return _numbers(node, origin, what, lambda n: positive(n, what))
    items = node.value
    for i, row in enumerate(items):
        if len(row.value) != len(items):
            raise row.error(f"gain {name} must be a square matrix: {len(items)} rows, "
                            f"but row {i + 1} has {len(row.value)} entries")
    g = _numbers(node, origin, what, lambda n: number(n, f"gain {name}: a number in each entry"))
    for i, row in enumerate(g.value):
        if not row[i] > 0:
            raise items[i].value[i].error(f"gain {name} must be positive definite, but its "
                                          f"diagonal entry [{i + 1}][{i + 1}] is not positive")
    return g


def read_cancellation(ctx: Context, node: Optional[YNode], origin: Origin) -> Cancellation:
    if node is None:
        return Cancellation(origin=origin)
    if node.value not in ("full", "selective"):
        raise node.error(f"cancellation must be 'full' or 'selective', got {describe(node.value)}")
    return Cancellation(node.value, origin=origin)


def read_weight(ctx: Context, node: Optional[YNode], origin: Origin) -> Optional[Numbers]:
    """``Q`` / ``R``: a number (·I), a list (a diagonal) or a list of rows."""
    if node is None:
        return None
    key = origin.key.rsplit(".", 1)[1]
    if node.is_map:
        raise node.error(f"{key} must be a number, a list (the diagonal) or a list of rows")
    return _numbers(node, origin, key, lambda n: number(n))


def _state_names(ctx: Context, unknown: bool) -> dict:
    names = {s.name: s for s in ctx.states}
    names.update({p.name: p.symbol for p in ctx.parameters if unknown or not p.unknown})
    return names


def _state_expression(ctx: Context, node: YNode, what: str, *, unknown=False) -> sp.Expr:
    """An expression in the states and the known (``unknown``: all) parameters."""
    hint = ("it may use the states and the parameters" if unknown
            else f"{what} may use the states and known parameters")
    if node.is_map or node.is_seq:
        raise node.error(f"{what} must be an expression (a string or a number)")
    return expression(node, _state_names(ctx, unknown), hint).xreplace(ctx.known_values)


def read_clf(ctx: Context, node: Optional[YNode], origin: Origin) -> Optional[Expression]:
    if node is None:
        return None
    return Expression(_state_expression(ctx, node, "clf"), origin=origin)


def _read_decomposition(ctx: Context, node: Optional[YNode], origin: Origin):
    """``inertia`` / ``force`` / ``weighting``: expressions in the states and all parameters."""
    if node is None:
        return None
    if node.is_map or node.is_seq:
        raise node.error("expected an expression (a string or a number)")
    return Expression(_state_expression(ctx, node, origin.key, unknown=True), origin=origin)


def read_reference_model(ctx: Context, node: Optional[YNode], origin: Origin):
    """``{poles: [...]}`` (each < 0) or ``{coefficients: [...]}``, optional ``gain`` ≠ 0."""
    if node is None:
        return None
    node.require_map("a mapping {poles: [...]}, {coefficients: [...], gain: g_m} or {A: A_m, "
                     "B: B_m}")
    node.check_keys(("poles", "coefficients", "gain", "A", "B"))
    an, bn = node.get("A"), node.get("B")
    if an is not None or bn is not None:
        if an is None or bn is None:
            raise node.error("give both 'A' and 'B' (x_m' = A x_m + B r)")
        if any(node.get(k) is not None for k in ("poles", "coefficients", "gain")):
            raise node.error("give either {A, B} or poles / coefficients (with gain)")
        mats = []
        for mn, what in ((an, "A"), (bn, "B")):
            rows = mn.require_seq(f"{what}: a list of rows")
            if not rows or not all(r.is_seq for r in rows):
                raise mn.error(f"{what} must be a list of rows (lists of numbers)")
            width = len(rows[0].value)
            if width == 0 or any(len(r.value) != width for r in rows):
                raise mn.error(f"{what}: every row needs the same number of entries")
            mats.append(tuple(tuple(number(c, f"an entry of {what}") for c in r.value)
                              for r in rows))
        return ReferenceModel(A=mats[0], B=mats[1], origin=origin)
    pn, cn, gn = node.get("poles"), node.get("coefficients"), node.get("gain")
    if (pn is None) == (cn is None):
        raise node.error("give exactly one of 'poles' and 'coefficients'")
    poles = coefficients = gain = None
    if pn is not None:
        items = pn.require_seq("a list of poles")
        poles = tuple(number(i, "a pole (a real number)") for i in items)
        for p, item in zip(poles, items):
            if not p < 0:
                raise item.error(f"pole {p} is not in the open left half plane")
    else:
        items = cn.require_seq("a list [a_m1, ..., a_mn]")
        coefficients = tuple(number(i, "a coefficient (a real number)") for i in items)
    if gn is not None:
        gain = number(gn, "the gain g_m (a real number)")
        if gain == 0:
            raise gn.error("the reference model gain g_m must be nonzero")
    return ReferenceModel(poles, coefficients, gain, origin=origin)


UNCERTAINTY_MODES = ("sign", "saturation")


def read_uncertainty(ctx: Context, node: Optional[YNode], origin: Origin):
    """``adaptive`` or ``{bound: Δ(x), mode: sign | saturation, epsilon: ε > 0}``."""
    if node is None:
        return None
    if node.is_scalar:
        if node.value != "adaptive":
            raise node.error(f"uncertainty must be 'adaptive' or a mapping {{bound, mode, "
                             f"epsilon}}, got {node.value!r}")
        return Uncertainty("adaptive", origin=origin)
    if node.is_seq:
        raise node.error("uncertainty must be 'adaptive' or a mapping {bound, mode, epsilon}")
    node.check_keys(("bound", "mode", "epsilon"), required=("bound",))
    mnode, enode = node.get("mode"), node.get("epsilon")
    mode = "saturation" if mnode is None else mnode.value
    if mode not in UNCERTAINTY_MODES:
        raise mnode.error(f"mode must be 'sign' or 'saturation', got {mode!r}")
    eps = None
    if mode == "sign" and enode is not None:
        raise enode.error("epsilon belongs to mode: saturation (mode: sign has no boundary layer)")
    if mode == "saturation":
        if enode is None:
            raise node.missing("epsilon")
        eps = number(enode, "epsilon (a positive number)")
        if not eps > 0:
            raise enode.error(f"epsilon must be a positive number, got {enode.value!r}")
    bnode = node.get("bound")
    if not bnode.is_scalar:
        n = len(bnode.value) if bnode.is_seq else None
        raise bnode.error("bound is one expression Δ(x) ≥ |δ(x, t)|, a bound on the Euclidean "
                          "norm of the matched uncertainty δ ∈ R^m (one number for every "
                          "input, not one per input)" +
                          (f"; got a list of {n}" if n is not None else "; got a mapping"))
    bound = _state_expression(ctx, bnode, "the bound Δ(x)")
    if bound.is_number and not bound >= 0:
        raise bnode.error(f"the bound Δ(x) must be nonnegative, got {bound}")
    return Uncertainty("robust", mode, eps, bound, origin=origin)


def read_nominal(ctx: Context, node: Optional[YNode], origin: Origin) -> Optional[Nominal]:
    """``{control: u0(x), lyapunov: V0(x)}``; with several inputs ``control`` is a list, one
    u0_j(x) per input in the order of ``inputs`` (its length is checked by the design)."""
    if node is None:
        return None
    node.require_map("a mapping {control: u0(x), lyapunov: V0(x)}")
    node.check_keys(("control", "lyapunov"), required=("control", "lyapunov"))
    cnode = node.get("control")
    if cnode.is_seq:
        if not cnode.value:
            raise cnode.error("nominal.control is an empty list: give one u0_j(x) per input")
        u0 = tuple(_state_expression(ctx, item, f"nominal.control[{i}]")
                   for i, item in enumerate(cnode.value))
    else:
        u0 = _state_expression(ctx, cnode, "nominal.control")
    V0 = _state_expression(ctx, node.get("lyapunov"), "nominal.lyapunov")
    return Nominal(u0, V0, origin=origin)


def read_setpoint(ctx: Context, node: Optional[YNode], origin: Origin) -> Optional[Setpoint]:
    """One number per coordinate."""
    if node is None:
        return None
    n = len(ctx.states) // 2
    items = node.require_seq(f"a list of {n} numbers, one per coordinate")
    if len(items) != n:
        names = ", ".join(s.name for s in ctx.states[:n])
        raise node.error(f"setpoint needs {n} values (one per coordinate {names}), "
                         f"got {len(items)}")
    return Setpoint(tuple(number(i) for i in items), origin=origin)


def read_adaptation(ctx: Context, node: Optional[YNode], origin: Origin) -> Adaptation:
    """``{modification: none | sigma | e1 | projection, sigma: σ > 0, nu: ν > 0, epsilon: ε > 0}``
    (``epsilon``: e1 only, the smoothing of the leakage ν√(|e|² + ε²))."""
    if node is None:
        return Adaptation(origin=origin)
    node.require_map("a mapping {modification: none | sigma | e1 | projection, sigma, nu, "
                     "epsilon}")
    node.check_keys(("modification", "sigma", "nu", "epsilon"), required=("modification",))
    mnode = node.get("modification")
    mod = mnode.value
    if not isinstance(mod, str) or mod not in MODIFICATIONS:
        raise mnode.error(f"modification must be one of {', '.join(MODIFICATIONS)}; got "
                          f"{describe(mod)}")
    values = {}
    for key, owner in (("sigma", "sigma"), ("nu", "e1")):
        knode = node.get(key)
        if mod == owner and knode is None:
            raise node.missing(key)
        if knode is not None:
            if mod != owner:
                raise knode.error(f"{key} belongs to modification: {owner}, not {mod}")
            values[key] = positive(knode, key)
    enode = node.get("epsilon")
    if enode is not None:
        if mod != "e1":
            raise enode.error(f"epsilon belongs to modification: e1 (the smooth leakage "
                              f"nu*sqrt(e^2 + epsilon^2)), not {mod}")
        values["epsilon"] = positive(enode, "epsilon")
    if mod == "projection":
        unknown = [p for p in ctx.parameters if p.unknown]
        if not unknown:
            raise mnode.error("projection keeps the estimates of the unknown parameters in their "
                              "bounds, but no parameter is unknown")
        for p in unknown:
            if p.bounds is None:
                raise mnode.error(f"projection needs bounds on every unknown parameter; give "
                                  f"parameters.{p.name}.bounds: [lower, upper]")
    return Adaptation(mod, values.get("sigma"), values.get("nu"), values.get("epsilon"),
                      origin=origin)


def read_damping(ctx: Context, node: Optional[YNode], origin: Origin) -> Optional[Damping]:
    """κ > 0, or one κ_i > 0 per step: per state for one chain (checked here); with several
    inputs the design checks the length (triangular chains: one per state; block strict
    feedback: one per block)."""
    if node is None:
        return None
    n = len(ctx.states)
    if node.is_map or node.is_seq and any(i.is_seq for i in node.value):
        raise node.error(f"damping must be a number or a list of {n} numbers (one per step)")
    d = _numbers(node, origin, "damping", lambda v: positive(v, "damping"))
    if d.form == "scalar":
        return Damping((d.value,) * n, True, origin=origin)
    if len(ctx.inputs) < 2 and len(d.value) != n:
        raise node.error(f"damping needs {n} values (one per step), got {len(d.value)}")
    return Damping(d.value, False, origin=origin)


def read_weights(ctx: Context, node: Optional[YNode], origin: Origin) -> Optional[Weights]:
    """κ_2..κ_n > 0 (``V_i = κ_i V_(i−1) + z_i²/2``): one per step after the first.

    With several inputs the plant is triangular chains or block strict feedback, whose step
    count only the design knows: a list of lists (one list κ_2..κ_ρ per chain, in the order
    of ``inputs``; :mod:`lyapgen.design.triangular`) or a flat list (one κ per block after the
    first; :mod:`lyapgen.design.block`), each entry > 0; the design checks the lengths."""
    if node is None:
        return None
    n = len(ctx.states)
    m = len(ctx.inputs)
    what = f"a list of {n - 1} numbers κ_2..κ_{n} (V_i = κ_i V_(i-1) + z_i²/2)" if m < 2 else \
        (f"a list of {m} lists (one list κ_2..κ_ρ per chain, in the order of inputs) or a list "
         f"of numbers (one per block after the first)")
    items = node.require_seq(what)
    if m >= 2:
        if items and all(i.is_seq for i in items):
            if len(items) != m:
                raise node.error(f"weights for triangular chains needs one list per input's "
                                 f"chain ({m} inputs), got {len(items)} lists")
            per = tuple(tuple(positive(v, "weight") for v in i.value) for i in items)
            return Weights((), per_chain=per, origin=origin)
        return Weights(tuple(positive(i, "weight") for i in items), origin=origin)
    if n < 2:
        raise node.error("weights need at least two steps (V_i = κ_i V_(i-1) + z_i²/2, i ≥ 2)")
    if len(items) != n - 1:
        raise node.error(f"weights needs {n - 1} values κ_2..κ_{n} (one per step after the "
                         f"first), got {len(items)}")
    return Weights(tuple(positive(i, "weight") for i in items), origin=origin)


READERS = {
    "gains": read_gains,
    "cancellation": read_cancellation,
    "Q": read_weight,
    "R": read_weight,
    "clf": read_clf,
    "inertia": _read_decomposition,
    "force": _read_decomposition,
    "weighting": _read_decomposition,
    "reference_model": read_reference_model,
    "uncertainty": read_uncertainty,
    "nominal": read_nominal,
    "setpoint": read_setpoint,
    "adaptation": read_adaptation,
    "damping": read_damping,
    "weights": read_weights,
}
"""YAML key under ``design:`` -> reader ``(ctx, node or None, origin) -> option``."""


# -- checks across keys, per method (named by the method table) ---------------------------------
def require(key: str, message: str):
    """A check: the method needs ``design.<key>`` (``message`` says what to give)."""
    def check(ctx: Context, opts: DesignOptions) -> None:
        if getattr(opts, key) is None:
            raise opts.error("", message)
    return check


def adaptation_needs_estimates(ctx: Context, opts: DesignOptions) -> None:
    """``lyapunov_redesign``: an adaptation modification needs ``uncertainty: adaptive``."""
    unc = opts.uncertainty
    if opts.adaptation.given and unc is not None and unc.kind != "adaptive":
        raise opts.adaptation.error("adaptation modifies the update law of uncertainty: "
                                    "adaptive; the robust modes estimate nothing")
