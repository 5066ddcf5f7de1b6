"""YAML reading that keeps line numbers.

PyYAML's composer gives every node its source position; we convert the node tree
into :class:`YNode` objects (value + line + YAML path) so that every later error
can name the file, the key and the line. Only the safe YAML subset is read
(``yaml.SafeLoader``): no Python objects, no tags beyond the standard ones.
"""
from __future__ import annotations

import difflib
from dataclasses import dataclass, field
from typing import Any, Iterable, Optional

import yaml

from ..errors import PlantError, Problem

MAX_NODES = 50_000          # YAML values after alias expansion (a plant has a few hundred)
MAX_DEPTH = 40              # nesting of mappings/lists (a plant needs about 5)
MAX_BYTES = 1_000_000       # size of a plant file (a plant is a few kB)

_STANDARD_TAGS = {
    "tag:yaml.org,2002:map", "tag:yaml.org,2002:seq", "tag:yaml.org,2002:str",
    "tag:yaml.org,2002:int", "tag:yaml.org,2002:float", "tag:yaml.org,2002:bool",
    "tag:yaml.org,2002:null",
}


@dataclass(eq=False)
class YNode:
    """A YAML value with its position: ``value`` is a dict, list or scalar."""

    value: Any
    line: Optional[int]
    path: str
    file: Optional[str] = None
    key_lines: dict = field(default_factory=dict)
    key_line: Optional[int] = None    # line of the key this value belongs to (None at the root)

    # -- convenience -------------------------------------------------------
    def error(self, message: str) -> PlantError:
        """A :class:`PlantError` about this value, at its key's line (``dynamics:``)."""
        return PlantError(Problem(self.file, self.path, self.head_line, message))

    @property
    def is_map(self) -> bool:
        return isinstance(self.value, dict)

    @property
    def is_seq(self) -> bool:
        return isinstance(self.value, list)

    @property
    def is_scalar(self) -> bool:
        return not (self.is_map or self.is_seq)

    def get(self, key: str) -> Optional["YNode"]:
        if not self.is_map:
            return None
        return self.value.get(key)

    def require_map(self, what: str = "a mapping") -> dict:
        if not self.is_map:
            raise self.error(f"expected {what}, got {describe(self.value)}")
        return self.value

    def require_seq(self, what: str = "a list") -> list:
        if not self.is_seq:
            raise self.error(f"expected {what}, got {describe(self.value)}")
        return self.value

    def child_path(self, key) -> str:
        if isinstance(key, int):
            return f"{self.path}[{key}]"
        return f"{self.path}.{key}" if self.path else str(key)

    @property
    def head_line(self) -> Optional[int]:
        """The line a reader looks at for this value: its key's line (``dynamics:``)."""
        return self.key_line if self.key_line is not None else self.line

    def missing(self, key: str) -> PlantError:
        return PlantError(Problem(self.file, self.child_path(key), self.head_line,
                                  f"missing key '{key}'"))

    def check_keys(self, allowed: Iterable[str], required: Iterable[str] = ()) -> None:
        """Refuse unknown keys (with a "did you mean" hint) and missing required ones."""
        allowed = list(allowed)
        problems = []
        for key, node in self.require_map().items():
            if key not in allowed:
                hint = difflib.get_close_matches(key, allowed, n=1)
                msg = f"unknown key '{key}'"
                if hint:
                    msg += f"; did you mean '{hint[0]}'?"
                else:
                    msg += f"; allowed here: {', '.join(allowed)}"
                line = self.key_lines.get(key, node.line)
                problems.append(Problem(self.file, node.path, line, msg))
        for key in required:
            if key not in self.value:
                problems.append(Problem(self.file, self.child_path(key), self.head_line,
                                        f"missing key '{key}'"))
        if problems:
            raise PlantError(problems)


def describe(value: Any) -> str:
    if isinstance(value, dict):
        return "a mapping"
    if isinstance(value, list):
        return "a list"
    if value is None:
        return "nothing (null)"
    if isinstance(value, bool):
        return f"the boolean {value}"
    if isinstance(value, (int, float)):
        return f"the number {value}"
    return f"the text {str(value)!r}"


def load_yaml(text: str, file: Optional[str]) -> YNode:
    """Parse YAML text into a :class:`YNode` tree; raise :class:`PlantError` with a line.

    Refuses, quickly and with a message: files over ``MAX_BYTES``, nesting deeper
    than ``MAX_DEPTH``, more than ``MAX_NODES`` values after alias expansion
    ("billion laughs"), recursive aliases, merge keys and non-standard tags.
    """
    if len(text) > MAX_BYTES:
        raise PlantError(Problem(file, "", None, f"the file is {len(text)} characters long; "
                                 f"a plant file may have at most {MAX_BYTES}"))
    _check_flow_depth(text, file)
    loader = yaml.SafeLoader(text)
    try:
        try:
            node = loader.get_single_node()
        except yaml.MarkedYAMLError as exc:
            mark = exc.problem_mark or exc.context_mark
            line = mark.line + 1 if mark is not None else None
            msg = (exc.problem or exc.context or "invalid YAML").strip()
            cmark = exc.context_mark
            if exc.problem and exc.context and cmark is not None and mark is not None \
                    and cmark.line != mark.line:
                msg += f" ({exc.context.strip()} on line {cmark.line + 1})"
            raise PlantError(Problem(file, "", line, f"not valid YAML: {msg}")) from None
        except yaml.YAMLError as exc:
            raise PlantError(Problem(file, "", None, f"not valid YAML: {exc}")) from None
        except RecursionError:
            raise PlantError(Problem(file, "", None, "not valid YAML: nested too deeply "
                                     f"(limit {MAX_DEPTH} levels)")) from None
        if node is None:
            raise PlantError(Problem(file, "", 1, "the file is empty"))
        counter = [0]
        return _convert(node, loader, "", file, counter, ())
    finally:
        loader.dispose()


def _check_flow_depth(text: str, file) -> None:
    """Refuse deep ``[[[...]]]`` / ``{{...}}`` nesting before PyYAML recurses into it.

    Brackets inside quoted scalars or comments may be counted too; that only
    matters past ``MAX_DEPTH`` unmatched levels, which no plant file reaches.
    """
    depth = 0
    line = 1
    for ch in text:
        if ch == "\n":
            line += 1
        elif ch in "[{":
            depth += 1
            if depth > MAX_DEPTH:
                raise PlantError(Problem(file, "", line, f"the YAML is nested more than "
                                         f"{MAX_DEPTH} levels deep; refusing to read it"))
        elif ch in "]}":
            depth = max(depth - 1, 0)


def _tag_error(node, file, path):
    return PlantError(Problem(file, path, node.start_mark.line + 1,
                              f"YAML tag '{node.tag}' is not allowed in a plant file "
                              "(only plain mappings, lists, text and numbers)"))


def _convert(node, loader, path, file, counter, ancestors) -> YNode:
    counter[0] += 1
    line = node.start_mark.line + 1
    if counter[0] > MAX_NODES:
        raise PlantError(Problem(file, path, line,
                                 f"the file has more than {MAX_NODES} YAML values "
                                 "(alias expansion?); refusing to read it"))
    if len(ancestors) > MAX_DEPTH:
        raise PlantError(Problem(file, path, line, f"the YAML is nested more than {MAX_DEPTH} "
                                 "levels deep; refusing to read it"))
    if any(a is node for a in ancestors):
        raise PlantError(Problem(file, path, line, "a YAML alias refers to a value that contains "
                                 "it (a recursive alias); refusing to read it"))
    inner = ancestors + (node,)
    if isinstance(node, yaml.MappingNode):
        if node.tag != "tag:yaml.org,2002:map":
            raise _tag_error(node, file, path)
        out: dict = {}
        key_lines: dict = {}
        for knode, vnode in node.value:
            if not isinstance(knode, yaml.ScalarNode):
                raise PlantError(Problem(file, path, knode.start_mark.line + 1,
                                         "mapping keys must be plain names"))
            if knode.tag == "tag:yaml.org,2002:merge":
                raise PlantError(Problem(file, path, knode.start_mark.line + 1,
                                         "YAML merge keys ('<<') are not supported"))
            if knode.tag not in _STANDARD_TAGS:
                raise _tag_error(knode, file, path)
            # Keys are names: take the text as written, so that `on:`, `1:` or `null:`
            # stay the names the user typed instead of True, 1 or None.
            key = str(knode.value)
            kline = knode.start_mark.line + 1
            child = f"{path}.{key}" if path else key
            if key in out:
                raise PlantError(Problem(file, child, kline,
                                         f"duplicate key '{key}' (first given on line "
                                         f"{key_lines[key]})"))
            out[key] = _convert(vnode, loader, child, file, counter, inner)
            out[key].key_line = kline
            key_lines[key] = kline
        return YNode(out, line, path, file, key_lines)
    if isinstance(node, yaml.SequenceNode):
        if node.tag != "tag:yaml.org,2002:seq":
            raise _tag_error(node, file, path)
        items = [_convert(v, loader, f"{path}[{i}]", file, counter, inner)
                 for i, v in enumerate(node.value)]
        return YNode(items, line, path, file)
    if node.tag not in _STANDARD_TAGS:
        raise _tag_error(node, file, path)
    try:
        value = loader.construct_object(node)
    except (yaml.YAMLError, ValueError, OverflowError) as exc:
        raise PlantError(Problem(file, path, line, f"cannot read this value: {exc}")) from None
    if not isinstance(value, (str, int, float, bool, type(None))):
        value = str(node.value)
    if isinstance(value, int) and not isinstance(value, bool) and len(node.value) > 300:
        raise PlantError(Problem(file, path, line, "integer with more than 300 digits"))
    return YNode(value, line, path, file)
