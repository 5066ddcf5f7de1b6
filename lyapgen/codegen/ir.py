"""Design -> ControllerIR: an ordered, JSON-able description of the emitted code.

The IR holds, for each generated function, the inputs it reads, a straight-line
list of assignments (the design graph's named intermediates, then one pass of
common-subexpression elimination over the whole list) and the outputs. The
printers and templates see only this, never the Design.
"""
from __future__ import annotations

import json
from dataclasses import asdict, dataclass, field

import sympy as sp

from .. import __version__
from ..design.result import Design


@dataclass(frozen=True)
class Assignment:
    name: str
    expr: sp.Expr


@dataclass(frozen=True)
class FunctionIR:
    name: str                       # control | xi_dot | lyapunov
    reads: dict                     # array name -> [(index, symbol name), ...] actually read
    gains: list                     # [(index, gain name)] actually read
    assignments: list               # [Assignment]
    outputs: list                   # [Expr]
    ops: int


@dataclass(frozen=True)
class ControllerIR:
    name: str
    method: str
    description: str
    plant_file: str                 # base name only (no directories: bytes must not depend on cwd)
    plant_sha256: str
    version: str
    states: tuple
    inputs: tuple
    controller_states: tuple
    xi0: tuple
    reference: tuple
    parameters: tuple
    gains: tuple                    # ((name, default float), ...)
    functions: tuple                # FunctionIR
    lyapunov_text: str
    claim_text: str
    notes: tuple = field(default_factory=tuple)
    # NumPy-only companions of the law: plant_rhs(x, u, theta) and, where the plant file
    # gives a reference, reference(t) (not counted in total_ops, not emitted in C)
    model: tuple = field(default_factory=tuple)

    @property
    def total_ops(self) -> int:
        return sum(f.ops for f in self.functions)

    def function(self, name) -> FunctionIR:
        for f in self.functions:
            if f.name == name:
                return f
        raise KeyError(name)

    def to_json(self) -> str:
        def conv(o):
            if isinstance(o, sp.Basic):
                return sp.srepr(o)
            raise TypeError(type(o))
        d = asdict(self)
        return json.dumps(d, default=conv, indent=1, sort_keys=True)


def _ops(exprs) -> int:
    return int(sum(sp.count_ops(e, visual=False) for e in exprs))


def _split_power_bases(assigns, outputs, prefix):
    """Give non-atomic bases of integer powers their own name (printed as products)."""
    counter = [0]
    new_assigns = []
    cache = {}

    def visit(e):
        def repl(node):
            if node.is_Pow and node.exp.is_Integer and abs(int(node.exp)) >= 2 \
                    and not node.base.is_Atom:
                base = cache.get(node.base)
                if base is None:
                    base = sp.Symbol(f"{prefix}{counter[0]}_", real=True)
                    counter[0] += 1
                    cache[node.base] = base
                    new_assigns.append(Assignment(base.name, node.base))
                return base ** node.exp
            return None
        return e.replace(lambda n: repl(n) is not None, repl) if e.has(sp.Pow) else e

    out_assigns = []
    for a in assigns:
        expr = visit(a.expr)
        out_assigns.extend(new_assigns)
        new_assigns.clear()
        out_assigns.append(Assignment(a.name, expr))
    outs = []
    for e in outputs:
        ee = visit(e)
        out_assigns.extend(new_assigns)
        new_assigns.clear()
        outs.append(ee)
    return out_assigns, outs


def _propagate_copies(assigns, outputs):
    """Drop assignments that only rename a symbol or hold a number; substitute them."""
    subs = {}
    kept = []
    for a in assigns:
        e = a.expr.xreplace(subs) if subs else a.expr
        if e.is_Symbol or e.is_Number:
            subs[sp.Symbol(a.name, real=True)] = e
            continue
        kept.append(Assignment(a.name, e))
    if not subs:
        return assigns, outputs
    # symbols in the graph may carry other assumptions: match by name
    by_name = {k.name: v for k, v in subs.items()}

    def fix(e):
        rep = {s: by_name[s.name] for s in e.free_symbols if s.name in by_name}
        return e.xreplace(rep) if rep else e
    return [Assignment(a.name, fix(a.expr)) for a in kept], [fix(sp.sympify(e)) for e in outputs]


def build_function(design: Design, name: str, outputs, arrays: dict,
                   cse: bool = True) -> FunctionIR:
    G = design.graph
    outputs = [sp.sympify(e) for e in outputs]
    pairs = G.assignments(outputs)
    syms = [s for s, _ in pairs]
    exprs = [e for _, e in pairs]
    if cse and (exprs or outputs):
        gen = sp.numbered_symbols("cse", cls=lambda n: sp.Symbol(n + "_", real=True))
        repl, reduced = sp.cse(exprs + outputs, symbols=gen, order="none")
        # interleave: each CSE temp must come before its first use
        all_assigns = []
        done = set()
        deps = {s: e for s, e in repl}
        order = {s: i for i, (s, _) in enumerate(repl)}

        def emit_temps(expr):
            need = sorted((s for s in expr.free_symbols if s in deps and s not in done),
                          key=lambda s: order[s])
            for s in need:
                emit_temps(deps[s])
                if s not in done:
                    done.add(s)
                    all_assigns.append(Assignment(s.name, deps[s]))
        for s, e in zip(syms, reduced[: len(exprs)]):
            emit_temps(e)
            all_assigns.append(Assignment(s.name, e))
        outs = list(reduced[len(exprs):])
        for e in outs:
            emit_temps(e)
    else:
        all_assigns = [Assignment(s.name, e) for s, e in zip(syms, exprs)]
        outs = outputs
    all_assigns, outs = _propagate_copies(all_assigns, outs)
    all_assigns, outs = _split_power_bases(all_assigns, outs, f"{name}_b")
    used = set()
    for a in all_assigns:
        used |= {s.name for s in a.expr.free_symbols}
    for e in outs:
        used |= {s.name for s in sp.sympify(e).free_symbols}
    assigned = {a.name for a in all_assigns}
    reads = {}
    for arr, symbols in arrays.items():
        reads[arr] = [(i, s.name) for i, s in enumerate(symbols) if s.name in used]
    gains = [(i, g.name) for i, g in enumerate(design.gains) if g.name in used]
    known = assigned | {n for r in reads.values() for _, n in r} | {g for _, g in gains}
    missing = sorted(used - known)
    if missing:
        raise ValueError(f"{name}: the law uses symbols that are not inputs: {', '.join(missing)}")
    return FunctionIR(name, reads, gains, all_assigns, outs,
                      _ops([a.expr for a in all_assigns] + outs))


def build_ir(design: Design) -> ControllerIR:
    from pathlib import Path
    plant = design.plant
    arrays = {"x": design.states, "xi": design.controller_states, "r": design.reference}
    control = build_function(design, "control", design.control, arrays)
    xi_dot = build_function(design, "xi_dot", design.xi_dot, arrays)
    lyap = build_function(design, "lyapunov", [design.lyapunov],
                          dict(arrays, theta=design.parameters))
    gains = tuple((g.name, float(g.default)) for g in design.gains)
    model = [_plant_function(design)]
    ref = _reference_function(design)
    if ref is not None:
        model.append(ref)
    return ControllerIR(
        name=plant.name, method=design.method, description=(plant.description or "").strip(),
        plant_file=Path(plant.file).name, plant_sha256=plant.sha256, version=__version__,
        states=tuple(s.name for s in design.states), inputs=tuple(s.name for s in design.inputs),
        controller_states=tuple(s.name for s in design.controller_states),
        xi0=tuple(float(v) for v in design.xi0),
        reference=tuple(s.name for s in design.reference),
        parameters=tuple(s.name for s in design.parameters), gains=gains,
        functions=(control, xi_dot, lyap),
        lyapunov_text=_short(design.lyapunov), claim_text=design.claim.text,
        notes=tuple(design.summary), model=tuple(model))


def _plant_function(design: Design) -> FunctionIR:
    """x' = f(x, u, θ): the design's plant model, unknown signals (δ of a robust
    redesign) set to 0, known parameters as numbers, θ the true unknown parameters."""
    rhs = [sp.sympify(e) for e in design.plant_rhs]
    if any(design.graph.is_intermediate(s) for e in rhs for s in e.free_symbols):
        rhs = design.graph.inline(rhs)
    zero = {s: sp.Integer(0) for s in design.uncertain}
    rhs = [e.xreplace(zero) if zero else e for e in rhs]
    arrays = {"x": design.states, "u": design.inputs, "theta": design.parameters}
    return build_function(design, "plant_rhs", rhs, arrays)


def reference_signals(design: Design) -> tuple:
    """The simulation block's reference signals (expressions in t), () if it has none."""
    spec = design.plant.simulation
    ref = spec.reference if spec is not None else None
    if ref is None:
        return ()
    if isinstance(ref, (tuple, list)):
        return tuple(sp.sympify(r) for r in ref)
    return (sp.sympify(ref),)


def _reference_function(design: Design):
    """r(t): every entry of REFERENCE, the derivative ``reference_map`` names of the
    simulation block's reference; None without a reference or a tracking design."""
    signals = reference_signals(design)
    if not signals or not design.reference or len(design.reference_map) != len(design.reference):
        return None
    t = design.plant.t
    if max(s for s, _ in design.reference_map) >= len(signals):
        return None
    entries = [sp.diff(signals[s], t, k) if k else signals[s] for s, k in design.reference_map]
    return build_function(design, "reference", entries, {"t": (t,)})


def _short(e, n=300):
    s = str(e)
    return s if len(s) <= n else s[:n] + " ..."


__all__ = ["ControllerIR", "FunctionIR", "Assignment", "build_ir"]
