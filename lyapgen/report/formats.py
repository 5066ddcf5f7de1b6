"""Writers of a :class:`~lyapgen.report.document.Document`: HTML (MathML), Markdown, LaTeX.

The HTML is self-contained (inline style, MathML, the figure as a ``data:`` URI) and
well-formed XML, so it renders offline in a current browser. Markdown carries LaTeX math
(``$…$``, ``$$…$$``) and LaTeX compiles with a plain ``pdflatex`` (packages amsmath,
amssymb, graphicx); both reference the figure as a PNG file written beside them.
"""
from __future__ import annotations

import base64
import html
import re
import unicodedata

import sympy as sp
from sympy.printing.latex import LatexPrinter

from .document import Eq, Figure, Heading, Items, M, N, Para, Table
from .notation import Node

_REL_TEX = {"=": "=", "<=": r"\le", "==": r"\equiv"}
_REL_MML = {"=": "=", "<=": "≤", "==": "≡"}
_SPLIT = 60         # printed width beyond which a long sum is broken over lines
_LINE = 50


def _width(tex: str) -> int:
    """Rough printed width of a LaTeX string (a fraction ∂α/∂x counts a few characters)."""
    t = re.sub(r"\\(frac|left|right|quad|mathit|hat|dot|ddot)", "", tex)
    t = re.sub(r"\\[A-Za-z]+", "x", t)
    return len(re.sub(r"[{}^_\s]", "", t))


def _terms(nt, expr):
    """The lines of a long sum: lists of (sign, term), sign '+' or '-' (first: '' or '-')."""
    expr = sp.sympify(expr)
    if not isinstance(expr, sp.Add) or _width(nt.latex(expr)) <= _SPLIT:
        return None
    terms = LatexPrinter()._as_ordered_terms(expr)
    lines, cur, width = [], [], 0
    for k, t in enumerate(terms):
        neg = t.could_extract_minus_sign()
        body = -t if neg else t
        sign = "-" if neg else ("+" if k else "")
        w = _width(nt.latex(body)) + 2
        if cur and width + w > _LINE:
            lines.append(cur)
            cur, width = [], 0
        cur.append((sign, body))
        width += w
    if cur:
        lines.append(cur)
    return lines


def _tex_math(nt, x) -> str:
    return x.tex() if isinstance(x, Node) else nt.latex(x)


_PLAIN_LABEL = re.compile(r"^[A-Za-z0-9 ,;:().'-]*$")


def _tex_eq_body(nt, eq: Eq, *, aligned: bool) -> str:
    lhs = _tex_math(nt, eq.lhs)
    rel = _REL_TEX[eq.rel]
    if aligned:     # Markdown math (MathJax, KaTeX): only plain labels inside \text
        label = rf"\qquad\text{{({eq.label})}}" if _PLAIN_LABEL.match(eq.label) and eq.label \
            else ""
    else:
        label = rf"\qquad\text{{({tex_text(eq.label)})}}" if eq.label else ""
    lines = _terms(nt, eq.rhs)
    if lines is None:
        return f"{lhs} {rel} {nt.latex(eq.rhs)}{label}"
    rows = []
    for i, line in enumerate(lines):
        body = " ".join((f"{s} " if s else "") + nt.latex(t) for s, t in line)
        rows.append((f"{lhs} &{rel} " if i == 0 else r"&\quad ") + body)
    rows[-1] += label
    env = "aligned" if aligned else "align*"
    return rf"\begin{{{env}}}" + " \\\\\n".join(rows) + rf"\end{{{env}}}"


# ---------------------------------------------------------------------------- HTML
_CSS = """
body { font-family: Georgia, 'Times New Roman', serif; max-width: 60em; margin: 2em auto;
       padding: 0 1em; line-height: 1.45; color: #111; }
h1 { font-size: 1.6em; } h2 { font-size: 1.3em; border-bottom: 1px solid #ccc; }
h3 { font-size: 1.1em; }
math { font-size: 1.08em; font-family: "STIX Two Math", "Latin Modern Math", "Cambria Math",
       math; }
.eq { display: flex; align-items: center; justify-content: space-between; gap: 1em;
      overflow-x: auto; margin: 0.3em 0; }
.eq math { margin: 0.2em 0; }
.label { color: #666; font-size: 0.85em; white-space: nowrap; }
table { border-collapse: collapse; margin: 0.6em 0; }
td, th { border: 1px solid #ccc; padding: 0.25em 0.6em; vertical-align: top; text-align: left; }
th { background: #f3f3f3; }
figure { margin: 1em 0; } figure img { max-width: 100%; }
figcaption { color: #555; font-size: 0.9em; }
"""


def _h(text: str) -> str:
    return html.escape(text, quote=True)


def _mml(nt, x) -> str:
    return nt.node_mathml(x) if isinstance(x, Node) else nt.mathml(x)


def _html_parts(nt, parts) -> str:
    out = []
    for p in parts:
        if isinstance(p, M):
            out.append(f"<math>{nt.mathml(p.expr)}</math>")
        elif isinstance(p, N):
            out.append(f"<math>{nt.node_mathml(p.node)}</math>")
        else:
            out.append(_h(str(p)))
    return "".join(out)


def _html_eq(nt, eq: Eq) -> str:
    lhs = _mml(nt, eq.lhs)
    rel = f"<mo>{_REL_MML[eq.rel]}</mo>"
    lines = _terms(nt, eq.rhs)
    if lines is None:
        body = f"<mrow>{lhs}{rel}{nt.mathml(eq.rhs)}</mrow>"
    else:
        rows = []
        for i, line in enumerate(lines):
            cells = "".join((f"<mo>{'−' if s == '-' else '+'}</mo>" if s else "") + nt.mathml(t)
                            for s, t in line)
            left = lhs if i == 0 else ""
            mid = rel if i == 0 else "<mspace width=\"1em\"></mspace>"
            rows.append(f"<mtr><mtd>{left}</mtd><mtd><mrow>{mid}{cells}</mrow></mtd></mtr>")
        body = "<mtable columnalign=\"right left\" displaystyle=\"true\">" + "".join(rows) + \
            "</mtable>"
    label = f"<span class=\"label\">{_h(eq.label)}</span>" if eq.label else ""
    return f"<div class=\"eq\"><math display=\"block\">{body}</math>{label}</div>"


def to_html(doc) -> str:
    nt = doc.notation
    out = ["<!DOCTYPE html>", "<html lang=\"en\">", "<head>", "<meta charset=\"utf-8\"/>",
           f"<title>{_h(doc.title)}</title>", f"<style>{_CSS}</style>", "</head>", "<body>",
           f"<h1>{_h(doc.title)}</h1>"]
    for b in doc.blocks:
        if isinstance(b, Heading):
            out.append(f"<h{b.level}>{_h(b.text)}</h{b.level}>")
        elif isinstance(b, Para):
            out.append(f"<p>{_html_parts(nt, b.parts)}</p>")
        elif isinstance(b, Eq):
            out.append(_html_eq(nt, b))
        elif isinstance(b, Items):
            out.append("<ul>" + "".join(f"<li>{_html_parts(nt, i)}</li>" for i in b.items)
                       + "</ul>")
        elif isinstance(b, Table):
            head = "".join(f"<th>{_h(c)}</th>" for c in b.header)
            body = "".join("<tr>" + "".join(f"<td>{_html_parts(nt, c)}</td>" for c in row)
                           + "</tr>" for row in b.rows)
            out.append(f"<table><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>")
        elif isinstance(b, Figure):
            data = base64.b64encode(b.png).decode("ascii")
            out.append(f"<figure><img alt=\"{_h(b.caption)}\" "
                       f"src=\"data:image/png;base64,{data}\"/>"
                       f"<figcaption>{_h(b.caption)}</figcaption></figure>")
    out += ["</body>", "</html>", ""]
    return "\n".join(out)


# ---------------------------------------------------------------------------- Markdown
def _md_text(s: str) -> str:
    return re.sub(r"([\\`*_\[\]<>|#])", r"\\\1", s)


def _md_parts(nt, parts, *, cell: bool = False) -> str:
    """Prose with inline math; in a table ``cell`` a ``|`` of the math (|x|) is escaped."""
    out = []
    for p in parts:
        if isinstance(p, (M, N)):
            tex = nt.latex(p.expr) if isinstance(p, M) else p.node.tex()
            out.append("$" + (tex.replace("|", r"\|") if cell else tex) + "$")
        else:
            out.append(_md_text(str(p)))
    return "".join(out)


def to_markdown(doc, figure_names=None) -> str:
    nt = doc.notation
    out = [f"# {_md_text(doc.title)}", ""]
    for b in doc.blocks:
        if isinstance(b, Heading):
            out += ["#" * b.level + " " + _md_text(b.text), ""]
        elif isinstance(b, Para):
            out += [_md_parts(nt, b.parts), ""]
        elif isinstance(b, Eq):
            out += ["$$", _tex_eq_body(nt, b, aligned=True), "$$", ""]
            if b.label and not _PLAIN_LABEL.match(b.label):
                out += [f"({_md_text(b.label)})", ""]
        elif isinstance(b, Items):
            out += ["- " + _md_parts(nt, i) for i in b.items] + [""]
        elif isinstance(b, Table):
            out.append("| " + " | ".join(_md_text(c) for c in b.header) + " |")
            out.append("|" + "---|" * len(b.header))
            for row in b.rows:
                out.append("| " + " | ".join(_md_parts(nt, c, cell=True).replace("\n", " ")
                                             for c in row)
                           + " |")
            out.append("")
        elif isinstance(b, Figure):
            out += [f"![{_md_text(b.caption)}]({b.name})", ""]
    return "\n".join(out).rstrip("\n") + "\n"


# ---------------------------------------------------------------------------- LaTeX
_TEX_SPECIAL = {"\\": r"\textbackslash{}", "&": r"\&", "%": r"\%", "$": r"\$", "#": r"\#",
                "_": r"\_", "{": r"\{", "}": r"\}", "~": r"\textasciitilde{}",
                "^": r"\textasciicircum{}", "<": r"\textless{}", ">": r"\textgreater{}",
                "|": r"\textbar{}"}
_TEX_MATH_CHARS = {
    "≤": r"\le", "≥": r"\ge", "≠": r"\ne", "≡": r"\equiv", "≻": r"\succ", "≽": r"\succeq",
    "≺": r"\prec", "≼": r"\preceq", "∂": r"\partial", "∫": r"\int", "√": r"\surd",
    "·": r"\cdot", "×": r"\times", "→": r"\to", "≈": r"\approx", "‖": r"\|", "∈": r"\in",
    "∞": r"\infty", "∇": r"\nabla", "±": r"\pm", "⊂": r"\subset", "∀": r"\forall",
    "∃": r"\exists", "∧": r"\wedge", "∨": r"\vee", "⟨": r"\langle", "⟩": r"\rangle",
    "−": "-", "ᵀ": r"^{\mathsf T}", "⁻": "^{-}", "⁺": "^{+}", "′": "'", "∘": r"\circ",
    "≪": r"\ll", "≫": r"\gg", "∑": r"\sum", "∏": r"\prod", "⊗": r"\otimes", "↦": r"\mapsto",
    "⇒": r"\Rightarrow", "⇔": r"\Leftrightarrow", "∖": r"\setminus", "∩": r"\cap",
    "∪": r"\cup", "∅": r"\emptyset", "ℝ": r"\mathbb{R}", "⋯": r"\cdots", "⋮": r"\vdots",
}
_TEX_TEXT_CHARS = {"…": r"\ldots{}", "–": "--", "—": "---", "’": "'", "‘": "`", "“": "``",
                   "”": "''", "é": r"\'e", "è": r"\`e", "ö": r'\"o', "ü": r'\"u', "ä": r'\"a',
                   "ć": r"\'c", "š": r"\v{s}", "ž": r"\v{z}", "\u00a0": "~",
                   "°": r"\ensuremath{^\circ}", "§": r"\S{}", "¶": r"\P{}"}
_SUP = dict(zip("⁰¹²³⁴⁵⁶⁷⁸⁹", "0123456789"))
_SUB = dict(zip("₀₁₂₃₄₅₆₇₈₉ᵢⱼₖₙ₊₋", "0123456789ijkn+-"))
_COMBINING = {"\u0302": r"\hat", "\u0307": r"\dot", "\u0304": r"\bar", "\u0303": r"\tilde",
              "\u0308": r"\ddot", "\u0301": r"\acute", "\u0300": r"\grave"}


def _tex_char_math(ch: str):
    from .notation import _GREEK_TEX
    if ch in _GREEK_TEX:
        return _GREEK_TEX[ch]
    if ch in _TEX_MATH_CHARS:
        return _TEX_MATH_CHARS[ch]
    if ch in _SUP:
        return "^{" + _SUP[ch] + "}"
    if ch in _SUB:
        return "_{" + _SUB[ch] + "}"
    if ch.isascii() and ch.isalnum():
        return ch
    return None


def tex_text(s: str) -> str:
    """Plain text (which may hold Unicode math such as θ̂, Σ, ≤, x²) as ASCII LaTeX."""
    # accented letters (Ḋ) as letter + combining accent; symbols (≠) stay whole
    s = "".join(unicodedata.normalize("NFD", c) if c.isalpha() else c
                for c in unicodedata.normalize("NFC", s))
    out = []
    i = 0
    while i < len(s):
        ch = s[i]
        nxt = s[i + 1] if i + 1 < len(s) else ""
        if nxt in _COMBINING:
            base = _tex_char_math(ch) or ch
            out.append(rf"\ensuremath{{{_COMBINING[nxt]}{{{base}}}}}")
            i += 2
            continue
        if ch in _TEX_SPECIAL:
            out.append(_TEX_SPECIAL[ch])
        elif ch.isascii():
            out.append(ch)
        elif ch in _TEX_TEXT_CHARS:
            out.append(_TEX_TEXT_CHARS[ch])
        else:
            m = _tex_char_math(ch)
            out.append(rf"\ensuremath{{{m}}}" if m is not None
                       else rf"\lyapgenunknown{{{ord(ch):04X}}}")
        i += 1
    return "".join(out)


def _tex_parts(nt, parts) -> str:
    out = []
    for p in parts:
        if isinstance(p, M):
            out.append(f"${nt.latex(p.expr)}$")
        elif isinstance(p, N):
            out.append(f"${p.node.tex()}$")
        else:
            out.append(tex_text(str(p)))
    return "".join(out)


_TEX_PREAMBLE = r"""\documentclass[11pt]{article}
\usepackage[T1]{fontenc}
\usepackage{amsmath,amssymb}
\usepackage{graphicx}
\usepackage{array}
\addtolength{\textwidth}{4cm}\addtolength{\oddsidemargin}{-2cm}
\addtolength{\evensidemargin}{-2cm}
\addtolength{\textheight}{3cm}\addtolength{\topmargin}{-1.5cm}
\allowdisplaybreaks
\setlength{\parindent}{0pt}\setlength{\parskip}{0.5em}
\newcommand{\lyapgenunknown}[1]{[U+#1]}
"""


def to_latex(doc) -> str:
    nt = doc.notation
    out = [_TEX_PREAMBLE.rstrip("\n"), rf"\title{{{tex_text(doc.title)}}}", r"\date{}",
           r"\begin{document}", r"\maketitle"]
    for b in doc.blocks:
        if isinstance(b, Heading):
            cmd = {2: "section*", 3: "subsection*"}.get(b.level, "paragraph*")
            out.append(rf"\{cmd}{{{tex_text(b.text)}}}")
        elif isinstance(b, Para):
            out += [_tex_parts(nt, b.parts), ""]
        elif isinstance(b, Eq):
            body = _tex_eq_body(nt, b, aligned=False)
            out.append(body if body.startswith(r"\begin{align*}") else rf"\[ {body} \]")
        elif isinstance(b, Items):
            out.append(r"\begin{itemize}")
            out += [r"\item " + _tex_parts(nt, i) for i in b.items]
            out.append(r"\end{itemize}")
        elif isinstance(b, Table):
            k = len(b.header)
            width = 0.92 / k
            col = rf">{{\raggedright\arraybackslash}}p{{{width:.2f}\textwidth}}"
            spec = "|" + "|".join(col for _ in range(k)) + "|"
            out.append(r"\begin{center}\small")
            out.append(rf"\begin{{tabular}}{{{spec}}}\hline")
            out.append(" & ".join(rf"\textbf{{{tex_text(c)}}}" for c in b.header) + r" \\\hline")
            for row in b.rows:
                out.append(" & ".join(_tex_parts(nt, c) for c in row)
                           + r" \\\hline")
            out.append(r"\end{tabular}\end{center}")
        elif isinstance(b, Figure):
            out += [r"\begin{figure}[ht]\centering",
                    rf"\includegraphics[width=\textwidth]{{{b.name}}}",
                    rf"\par\small {tex_text(b.caption)}",
                    r"\end{figure}"]
    out += [r"\end{document}", ""]
    return "\n".join(out)
