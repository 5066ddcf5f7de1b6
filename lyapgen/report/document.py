"""The report as a format-neutral list of blocks (headings, prose, equations, tables, figures).

Prose is a list of parts: plain strings, :class:`M` (a SymPy expression shown as math)
and :class:`N` (a display node of :mod:`.notation`). The three writers in
:mod:`.formats` print the same blocks as HTML with MathML, Markdown with LaTeX math, and
LaTeX.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Optional


@dataclass(frozen=True)
class M:
    """Inline math: a SymPy expression."""

    expr: object


@dataclass(frozen=True)
class N:
    """Inline math: a display node (a symbol with its textbook notation)."""

    node: object


@dataclass(frozen=True)
class Heading:
    level: int
    text: str


@dataclass(frozen=True)
class Para:
    parts: tuple


@dataclass(frozen=True)
class Eq:
    """A displayed relation ``lhs rel rhs`` with an optional label (what the quantity is)."""

    lhs: object                 # a SymPy expression or a display node
    rhs: object                 # a SymPy expression
    rel: str = "="              # "=", "<=", "==" (≡)
    label: str = ""


@dataclass(frozen=True)
class Items:
    items: tuple                # each a tuple of parts


@dataclass(frozen=True)
class Table:
    header: tuple               # strings
    rows: tuple                 # each a tuple of cells, each a tuple of parts


@dataclass(frozen=True)
class Figure:
    png: bytes
    caption: str
    name: str                   # file name when the format cannot embed it


@dataclass
class Document:
    title: str
    blocks: list = field(default_factory=list)
    notation: Optional[object] = None

    def add(self, *blocks) -> None:
        self.blocks.extend(blocks)

    def para(self, *parts) -> None:
        self.blocks.append(Para(tuple(parts)))

    def heading(self, level: int, text: str) -> None:
        self.blocks.append(Heading(level, text))
