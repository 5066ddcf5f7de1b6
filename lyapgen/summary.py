"""The text `lyapgen design` prints: method, steps, V, the proven V', emitted size."""
from __future__ import annotations

import textwrap

import sympy as sp


def _short(e, n=200) -> str:
    s = str(e)
    return s if len(s) <= n else s[:n] + " ..."


DIGITS = 6          # significant digits of computed numbers in the summary


def _display(e):
    """Show intermediates by their textbook names (z1 for the symbol z1_), and computed
    numbers (floats, rationals with long numerators or denominators such as an exact
    Riccati certificate) to ``DIGITS`` significant digits."""
    e = sp.sympify(e)
    rep = {s: sp.Symbol(s.name[:-1]) for s in e.free_symbols if s.name.endswith("_")}
    for a in e.atoms(sp.Number):
        if a.is_Float or (a.is_Rational and (a.q > 1000 or abs(a.p) > 10 ** 6)):
            rep[a] = sp.Float(float(a), DIGITS)
    return e.xreplace(rep) if rep else e


def _gain_lines(gains) -> list:
    """``gains: c1 = 2 (default), gamma = 1/2``: every gain used, the defaulted ones marked."""
    if not gains:
        return ["  gains: none (GAINS is empty)"]
    items = [f"{g.name} = {g.default}" + (" (default)" if g.defaulted else "") for g in gains]
    defaulted = sum(g.defaulted for g in gains)
    tail = ("all defaulted" if defaulted == len(gains) else
            "none defaulted" if not defaulted else f"{defaulted} of {len(gains)} defaulted")
    text = f"gains ({tail}): " + ", ".join(items)
    return ["  " + line for line in textwrap.wrap(text, 96, subsequent_indent="  ")]


def _condition(c) -> str:
    if isinstance(c, sp.Eq):
        return f"{_display(c.lhs)} = {_display(c.rhs)}"
    if isinstance(c, sp.Ne):
        return f"{_display(c.lhs)} ≠ {_display(c.rhs)}"
    return str(_display(c))


def _readable(e) -> str:
    """A Piecewise as its branches ("a where b = 0; −√(...) otherwise"), else _display."""
    e = sp.sympify(e)
    if isinstance(e, sp.Piecewise):
        parts = []
        for expr, cond in e.args:
            where = "otherwise" if cond == sp.true else f"where {_condition(cond)}"
            parts.append(f"{_display(expr)} {where}")
        return "; ".join(parts)
    return str(_display(e))


def design_summary(design, result, report=None) -> str:
    plant = design.plant
    lines = [f"lyapgen design {plant.name}: method {design.method}, {len(design.states)} states, "
             f"{len(design.inputs)} input(s), {design.steps} step(s)"]
    if design.controller_states:
        lines.append(f"  controller states ξ: "
                     f"{', '.join(s.name for s in design.controller_states)}")
    if design.reference:
        lines.append(f"  reference r: {', '.join(s.name for s in design.reference)}")
    lines.extend(_gain_lines(design.gains))
    lines.append(f"  V  = {_short(_readable(design.lyapunov))}")
    vdot = design.claim.V_dot + design.claim.slack_sum
    verdict = report.verdict() if report is not None else "claimed, not verified"
    lines.append(f"  V' = {_short(_readable(vdot))}   [{verdict}]")
    lines.append(f"  claim: {design.claim.text}")
    if report is not None:
        for line in report.lines():
            lines.append("    " + line)
    for note in design.summary:
        lines.extend("  " + part for part in textwrap.wrap(note, 96))
    ir = result.ir
    lines.append(f"  emitted: {ir.total_ops} operations "
                 f"({', '.join(f'{f.name} {f.ops}' for f in ir.functions)}), "
                 f"{design.graph.count_needed(design.control)} named intermediates in u")
    for path in result.files:
        differs = path.name in result.changed
        if getattr(result, "checked", False):
            state = "differs: would be rewritten" if differs else "up to date"
        else:
            state = "written" if differs else "unchanged"
        lines.append(f"  {path}  {result.sizes[path.name]} bytes ({state})")
    return "\n".join(lines)
