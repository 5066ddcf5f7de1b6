"""Textbook notation for lyapgen's symbol names, printed as LaTeX and presentation MathML.

A symbol name such as ``theta_hat``, ``alpha2_``, ``yr_d2`` or ``Kp1`` becomes θ̂, α₂,
ÿ_r, K_{p,1}; a partial derivative the design's :class:`~lyapgen.design.graph.Graph`
named ``dalpha1_dx1_`` becomes ∂α₁/∂x₁ (built from the graph's record of what it is a
derivative of, not from the name). The display is a small tree of :class:`Node` objects
that prints to both LaTeX and MathML, and :func:`latex` / :func:`mathml` print SymPy
expressions with it.
"""
from __future__ import annotations

import re
from dataclasses import dataclass
from html.entities import html5
from typing import Optional

import sympy as sp
from sympy.printing.latex import LatexPrinter
from sympy.printing.mathml import MathMLPresentationPrinter

GREEK = {
    "alpha": "α", "beta": "β", "gamma": "γ", "delta": "δ", "epsilon": "ε", "zeta": "ζ",
    "eta": "η", "theta": "θ", "iota": "ι", "kappa": "κ", "lambda": "λ", "lamda": "λ", "mu": "μ",
    "nu": "ν", "xi": "ξ", "pi": "π", "rho": "ρ", "sigma": "σ", "tau": "τ", "upsilon": "υ",
    "phi": "φ", "chi": "χ", "psi": "ψ", "omega": "ω",
    "Gamma": "Γ", "Delta": "Δ", "Theta": "Θ", "Lambda": "Λ", "Xi": "Ξ", "Pi": "Π",
    "Sigma": "Σ", "Phi": "Φ", "Psi": "Ψ", "Omega": "Ω",
}
_GREEK_TEX = {v: "\\" + ("lambda" if k == "lamda" else k) for k, v in GREEK.items()}
_GREEK_TEX["φ"] = r"\varphi"

# whole names with a conventional notation
_SPECIAL = {
    "LfV": "L_f V", "LgV": "L_g V", "LgV0": "L_g V_0", "ePb": "eᵀPb", "LgV0_Delta": "L_g V_0 Δ",
}


# ---------------------------------------------------------------------------- display tree
class Node:
    def tex(self) -> str:  # pragma: no cover - interface
        raise NotImplementedError

    def mml(self, dom):  # pragma: no cover - interface
        raise NotImplementedError


def _el(dom, tag, *children, text=None, **attrs):
    e = dom.createElement(tag)
    for k, v in attrs.items():
        e.setAttribute(k, v)
    if text is not None:
        e.appendChild(dom.createTextNode(text))
    for c in children:
        e.appendChild(c)
    return e


@dataclass(frozen=True)
class Ident(Node):
    text: str

    def tex(self):
        if self.text in _GREEK_TEX:
            return _GREEK_TEX[self.text]
        if len(self.text) == 1:
            return self.text
        return r"\mathit{" + self.text + "}"

    def mml(self, dom):
        return _el(dom, "mi", text=self.text)


@dataclass(frozen=True)
class Num(Node):
    text: str

    def tex(self):
        return self.text

    def mml(self, dom):
        return _el(dom, "mn", text=self.text)


@dataclass(frozen=True)
class Op(Node):
    text: str
    tex_text: str

    def tex(self):
        return self.tex_text

    def mml(self, dom):
        return _el(dom, "mo", text=self.text)


@dataclass(frozen=True)
class Row(Node):
    items: tuple

    def tex(self):
        return " ".join(i.tex() for i in self.items) if len(self.items) > 1 else \
            self.items[0].tex()

    def mml(self, dom):
        if len(self.items) == 1:
            return self.items[0].mml(dom)
        return _el(dom, "mrow", *[i.mml(dom) for i in self.items])


@dataclass(frozen=True)
class Scripts(Node):
    base: Node
    sub: Optional[Node] = None
    sup: Optional[Node] = None

    def tex(self):
        b = self.base.tex()
        if isinstance(self.base, Scripts):
            b = "{" + b + "}"
        out = b
        if self.sub is not None:
            out += "_{" + self.sub.tex() + "}"
        if self.sup is not None:
            out += "^{" + self.sup.tex() + "}"
        return out

    def mml(self, dom):
        b = self.base.mml(dom)
        if self.sub is not None and self.sup is not None:
            return _el(dom, "msubsup", b, self.sub.mml(dom), self.sup.mml(dom))
        if self.sub is not None:
            return _el(dom, "msub", b, self.sub.mml(dom))
        return _el(dom, "msup", b, self.sup.mml(dom))


_ACCENTS = {"hat": ("ˆ", r"\hat"), "dot": ("˙", r"\dot"), "ddot": ("¨", r"\ddot"),
            "tilde": ("~", r"\tilde"), "bar": ("¯", r"\bar")}


@dataclass(frozen=True)
class Accent(Node):
    base: Node
    kind: str

    def tex(self):
        return _ACCENTS[self.kind][1] + "{" + self.base.tex() + "}"

    def mml(self, dom):
        # dots as over-scripts (not accents): fonts without math metrics draw an accent
        # dot on top of the letter, where it cannot be seen
        attrs = {} if self.kind in ("dot", "ddot") else {"accent": "true"}
        return _el(dom, "mover", self.base.mml(dom), _el(dom, "mo", text=_ACCENTS[self.kind][0]),
                   **attrs)


@dataclass(frozen=True)
class Frac(Node):
    num: Node
    den: Node

    def tex(self):
        return r"\frac{" + self.num.tex() + "}{" + self.den.tex() + "}"

    def mml(self, dom):
        return _el(dom, "mfrac", self.num.mml(dom), self.den.mml(dom))


def _accent(node: Node, kind: str) -> Node:
    """Put an accent on the kernel of ``node`` (θ̂_1, not (θ_1)^)."""
    if isinstance(node, Scripts):
        return Scripts(_accent(node.base, kind), node.sub, node.sup)
    return Accent(node, kind)


def _join_sub(parts) -> Node:
    items = []
    for i, p in enumerate(parts):
        if i:
            items.append(Op(",", ","))
        items.append(p)
    return Row(tuple(items))


def _add_sub(node: Node, extra: list) -> Node:
    if not extra:
        return node
    if isinstance(node, Scripts) and node.sup is None:
        old = list(node.sub.items) if isinstance(node.sub, Row) else [node.sub]
        old = [o for o in old if not (isinstance(o, Op) and o.text == ",")]
        return Scripts(node.base, _join_sub(old + extra), None)
    if isinstance(node, Scripts):
        return Scripts(node.base, _join_sub(([node.sub] if node.sub else []) + extra), node.sup)
    return Scripts(node, _join_sub(extra))


_HEAD = re.compile(r"^([A-Za-z]+?)(\d*)$")


def _head(tok: str) -> Node:
    """``theta1`` -> θ_1, ``Kp1`` -> K_{p,1}, ``x`` -> x, ``yr`` -> y_r."""
    m = _HEAD.match(tok)
    if not m:
        return Ident(tok)
    letters, digits = m.groups()
    subs = []
    if letters in GREEK:
        base: Node = Ident(GREEK[letters])
    elif len(letters) == 1:
        base = Ident(letters)
    elif len(letters) == 2 and letters[1].islower() and letters[0].isalpha():
        base = Ident(letters[0])
        subs.append(Ident(letters[1]))
    else:
        base = Ident(letters)
    if digits:
        subs.append(Num(digits))
    return Scripts(base, _join_sub(subs)) if subs else base


def _derivative(node: Node, k: int) -> Node:
    if k == 1:
        return _accent(node, "dot")
    if k == 2:
        return _accent(node, "ddot")
    sup = Row((Op("(", "("), Num(str(k)), Op(")", ")")))
    if isinstance(node, Scripts) and node.sup is None:
        return Scripts(node.base, node.sub, sup)
    return Scripts(node, None, sup)


def name_node(name: str) -> Node:
    """The display of a plain symbol name (no graph knowledge)."""
    if name.endswith("_") and len(name) > 1:
        name = name[:-1]
    if name.startswith("lg_") and len(name) > 3:   # generator-private names (lg_s: a dummy s)
        name = name[3:]
    if name in _SPECIAL:
        return _special(_SPECIAL[name])
    m = re.fullmatch(r"det([A-Z])(\d*)", name)         # determinant detG1 -> det G_1
    if m:
        mat = Scripts(Ident(m.group(1)), Num(m.group(2))) if m.group(2) else Ident(m.group(1))
        return Row((Op("det", r"\det"), mat))
    m = re.fullmatch(r"([A-Za-z])(\d+)_m", name)      # reference-model state x1_m -> x_{m,1}
    if m:
        return Scripts(Ident(m.group(1)), _join_sub([Ident("m"), Num(m.group(2))]))
    toks = name.split("_")
    if toks[0] in _SPECIAL:
        node = _special(_SPECIAL[toks[0]])
    else:
        node = _head(toks[0]) if toks[0] else Ident(name)
    extra = []
    for tok in toks[1:]:
        if tok == "":
            continue
        if tok in ("hat", "dot", "ddot", "tilde", "bar"):
            node = _add_sub(node, extra)
            extra = []
            node = _accent(node, tok)
        elif re.fullmatch(r"hat\d+", tok):
            node = _accent(_add_sub(node, extra), "hat")
            extra = [Num(tok[3:])]
        elif re.fullmatch(r"d\d+", tok):
            node = _derivative(_add_sub(node, extra), int(tok[1:]))
            extra = []
        elif tok == "star":
            node = _add_sub(node, extra)
            extra = []
            node = Scripts(node.base, node.sub, Op("*", "*")) if isinstance(node, Scripts) \
                else Scripts(node, None, Op("*", "*"))
        elif tok == "sq":
            node = Row((Op("|", "|"), _add_sub(node, extra), Op("|", "|")))
            node = Scripts(node, None, Num("2"))
            extra = []
        elif tok.isdigit():
            extra.append(Num(tok))
        elif len(tok) == 1 and tok.isalpha():
            extra.append(Ident(tok))
        else:
            extra.append(name_node(tok))
    return _add_sub(node, extra)


def _special(text: str) -> Node:
    """``L_g V_0`` style: space-separated pieces, each ``base_sub``."""
    items = []
    for piece in text.split(" "):
        if piece == "eᵀPb":
            items.extend([Scripts(Ident("e"), None, Ident("T")), Ident("P"), Ident("b")])
            continue
        base, _, sub = piece.partition("_")
        items.append(Scripts(Ident(base), Ident(sub) if not sub.isdigit() else Num(sub))
                     if sub else Ident(base))
    return Row(tuple(items))


# ---------------------------------------------------------------------------- notation
class Notation:
    """Maps the symbols of one design to their display nodes."""

    def __init__(self, graph=None, extra: Optional[dict] = None):
        self.graph = graph
        self.extra = dict(extra or {})
        self._cache: dict = {}

    def node(self, sym: sp.Symbol) -> Node:
        hit = self._cache.get(sym)
        if hit is not None:
            return hit
        if sym in self.extra:
            out = self.extra[sym]
            out = out if isinstance(out, Node) else name_node(str(out))
        elif self.graph is not None and self.graph.is_intermediate(sym) \
                and self.graph.is_derivative(sym):
            out = self._partial(sym)
        else:
            out = name_node(sym.name)
        self._cache[sym] = out
        return out

    def _partial(self, sym) -> Node:
        stem = self.graph.stem(sym)
        wrt = self.graph.wrt(sym)
        order = len(wrt)
        d = Op("∂", r"\partial")
        num = [d] if order == 1 else [Scripts(d, None, Num(str(order)))]
        num.append(self.node(stem))
        den = []
        counts: dict = {}
        for v in wrt:
            counts[v] = counts.get(v, 0) + 1
        for v, k in counts.items():
            den.append(d)
            den.append(self.node(v) if k == 1 else Scripts(self.node(v), None, Num(str(k))))
        return Frac(Row(tuple(num)), Row(tuple(den)))

    def latex(self, expr, **settings) -> str:
        return _TexPrinter(self, settings).doprint(readable(expr))

    def mathml(self, expr) -> str:
        """Presentation MathML of ``expr`` (no ``<math>`` wrapper), numeric entities only."""
        return _numeric_entities(_MathMLPrinter(self).doprint(readable(expr)))

    def node_mathml(self, node: Node) -> str:
        p = _MathMLPrinter(self)
        p.dom = __import__("xml.dom.minidom", fromlist=["Document"]).Document()
        return _numeric_entities(node.mml(p.dom).toxml())


def readable(expr):
    """``expr`` for display: exact rationals with long denominators (the exact values of
    rounded floats, e.g. 5000000000001/2500000000000) shown as floats."""
    expr = sp.sympify(expr)
    if not isinstance(expr, sp.Basic):
        return expr
    long = {r: sp.Float(float(r)) for r in expr.atoms(sp.Rational)
            if not r.is_Integer and r.q > 1000}
    return expr.xreplace(long) if long else expr


class _TexPrinter(LatexPrinter):
    def __init__(self, notation: Notation, settings):
        settings = dict(settings)
        settings.setdefault("full_prec", False)
        settings.setdefault("mul_symbol", None)
        super().__init__(settings)
        self._notation = notation

    def _print_Symbol(self, expr, style="plain"):
        return self._notation.node(expr).tex()

    def _print_Float(self, expr):
        return _short_float(expr)

    def _print_Pow(self, expr):
        if _compound_power(self._notation, expr):
            base = self._notation.node(expr.base).tex()
            return r"\left(" + base + r"\right)^{" + self._print(expr.exp) + "}"
        return super()._print_Pow(expr)


class _MathMLPrinter(MathMLPresentationPrinter):
    def __init__(self, notation: Notation):
        super().__init__({})
        self._notation = notation

    def _print_Symbol(self, sym, style="plain"):
        return self._notation.node(sym).mml(self.dom)

    def _print_Float(self, expr):
        return _el(self.dom, "mn", text=_short_float(expr))

    def _print_Pow(self, expr):
        if _compound_power(self._notation, expr):
            base = _el(self.dom, "mrow", _el(self.dom, "mo", text="("),
                       self._notation.node(expr.base).mml(self.dom),
                       _el(self.dom, "mo", text=")"))
            return _el(self.dom, "msup", base, self._print(expr.exp))
        return super()._print_Pow(expr)

    def _print_Piecewise(self, expr):
        rows = []
        for e, c in expr.args:
            cond = _el(self.dom, "mtext", text="otherwise") if c == sp.true else \
                _el(self.dom, "mrow", _el(self.dom, "mtext", text="if\u00a0"), self._print(c))
            rows.append(_el(self.dom, "mtr", _el(self.dom, "mtd", self._print(e)),
                            _el(self.dom, "mtd", cond)))
        table = _el(self.dom, "mtable", *rows, columnalign="left left")
        return _el(self.dom, "mrow", _el(self.dom, "mo", text="{"), table)


def _compound_power(notation, expr) -> bool:
    """A power of a symbol whose display is more than a letter with a subscript
    (∂α₁/∂x₁, L_gV, |L_gV|², x⁽³⁾): it needs parentheses, (∂α₁/∂x₁)²."""
    if not (expr.base.is_Symbol and expr.exp.is_Integer and expr.exp > 1):
        return False
    node = notation.node(expr.base)
    return isinstance(node, (Row, Frac)) or (isinstance(node, Scripts) and node.sup is not None)


def _short_float(f) -> str:
    """A float as the shortest repr of its double (1.7320508075689, not 1.73205080756890000)."""
    v = float(f)
    s = repr(v)
    if s.endswith(".0"):
        s = s[:-2] + ".0"
    return s


_ENTITY = re.compile(r"&([A-Za-z][A-Za-z0-9]*);")


def _numeric_entities(text: str) -> str:
    """Named HTML entities (``&InvisibleTimes;``) as numeric ones, so the result is XML."""
    def rep(m):
        name = m.group(1)
        if name in ("amp", "lt", "gt", "quot", "apos"):
            return m.group(0)
        ch = html5.get(name + ";")
        return "".join(f"&#{ord(c)};" for c in ch) if ch else m.group(0)
    return _ENTITY.sub(rep, text)
