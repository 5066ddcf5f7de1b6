"""The text `lyapgen design` prints: method, steps, V, the proven V', emitted size."""
from __future__ import annotations

import textwrap

import sympy as sp


def _short(e, n=200) -> str:
    s = str(e)
    return s if len(s) <= n else s[:n] + " ..."


def _display(e):
    """Show intermediates by their textbook names (z1 for the symbol z1_)."""
    e = sp.sympify(e)
    rep = {s: sp.Symbol(s.name[:-1]) for s in e.free_symbols if s.name.endswith("_")}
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
    lines.append(f"  V  = {_short(_display(design.lyapunov))}")
    vdot = design.claim.V_dot + design.claim.slack_sum
    verdict = report.verdict() if report is not None else "claimed, not verified"
    lines.append(f"  V' = {_short(_display(vdot))}   [{verdict}]")
    lines.append(f"  claim: {design.claim.text}")
    if report is not None:
        for line in report.lines():
            lines.append("    " + line)
    for note in design.summary:
        lines.extend("  " + part for part in textwrap.wrap(note, 96))
    ir = result.ir
    lines.append(f"  emitted: {ir.total_ops} operations "
                 f"({', '.join(f'{f.name} {f.ops}' for f in ir.functions)}), "
                 f"{len(design.graph.assignments(design.control))} named intermediates in u")
    for path in result.files:
        state = "changed" if path.name in result.changed else "unchanged"
        lines.append(f"  {path}  {result.sizes[path.name]} bytes ({state})")
    return "\n".join(lines)
