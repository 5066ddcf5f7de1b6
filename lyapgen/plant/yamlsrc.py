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

MAX_NODES = 200_000


@dataclass(eq=False)
class YNode:
    """A YAML value with its position: ``value`` is a dict, list or scalar."""

    value: Any
    line: Optional[int]
    path: str
    file: Optional[str] = None
    key_lines: dict = field(default_factory=dict)

    # -- convenience -------------------------------------------------------
    def error(self, message: str) -> PlantError:
        return PlantError(Problem(self.file, self.path, self.line, message))

    def problem(self, message: str) -> Problem:
        return Problem(self.file, self.path, self.line, message)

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

    def missing(self, key: str) -> PlantError:
        return PlantError(Problem(self.file, self.child_path(key), self.line,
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
                problems.append(Problem(self.file, node.path, self.key_lines.get(key, node.line), msg))
        for key in required:
            if key not in self.value:
                problems.append(Problem(self.file, self.child_path(key), self.line,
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
    """Parse YAML text into a :class:`YNode` tree; raise :class:`PlantError` with a line."""
    loader = yaml.SafeLoader(text)
    try:
        try:
            node = loader.get_single_node()
        except yaml.MarkedYAMLError as exc:
            mark = exc.problem_mark or exc.context_mark
            line = mark.line + 1 if mark is not None else None
            msg = (exc.problem or exc.context or "invalid YAML").strip()
            raise PlantError(Problem(file, "", line, f"not valid YAML: {msg}")) from None
        except yaml.YAMLError as exc:
            raise PlantError(Problem(file, "", None, f"not valid YAML: {exc}")) from None
        if node is None:
            raise PlantError(Problem(file, "", 1, "the file is empty"))
        counter = [0]
        return _convert(node, loader, "", file, counter)
    finally:
        loader.dispose()


def _convert(node, loader, path, file, counter) -> YNode:
    counter[0] += 1
    if counter[0] > MAX_NODES:
        raise PlantError(Problem(file, path, node.start_mark.line + 1,
                                 f"the file has more than {MAX_NODES} YAML values "
                                 "(alias expansion?); refusing to read it"))
    line = node.start_mark.line + 1
    if isinstance(node, yaml.MappingNode):
        out: dict = {}
        key_lines: dict = {}
        for knode, vnode in node.value:
            if not isinstance(knode, yaml.ScalarNode):
                raise PlantError(Problem(file, path, knode.start_mark.line + 1,
                                         "mapping keys must be plain names"))
            if knode.tag == "tag:yaml.org,2002:merge":
                raise PlantError(Problem(file, path, knode.start_mark.line + 1,
                                         "YAML merge keys ('<<') are not supported"))
            key = loader.construct_object(knode)
            key = key if isinstance(key, str) else str(key)
            kline = knode.start_mark.line + 1
            child = f"{path}.{key}" if path else key
            if key in out:
                raise PlantError(Problem(file, child, kline,
                                         f"duplicate key '{key}' (first given on line {key_lines[key]})"))
            out[key] = _convert(vnode, loader, child, file, counter)
            key_lines[key] = kline
        return YNode(out, line, path, file, key_lines)
    if isinstance(node, yaml.SequenceNode):
        items = [_convert(v, loader, f"{path}[{i}]", file, counter) for i, v in enumerate(node.value)]
        return YNode(items, line, path, file)
    try:
        value = loader.construct_object(node)
    except yaml.YAMLError as exc:
        raise PlantError(Problem(file, path, line, f"cannot read this value: {exc}")) from None
    if not isinstance(value, (str, int, float, bool, type(None))):
        value = str(node.value)
    return YNode(value, line, path, file)
