"""Exceptions raised by lyapgen.

Every error a user can cause with a plant file is a :class:`LyapgenError`; the
command line maps it to exit status 2. A failed proof or simulation claim is a
:class:`ClaimError` (exit status 1).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Iterable, Optional


@dataclass(frozen=True)
class Problem:
    """One thing wrong with a plant file, located as precisely as we can."""

    file: Optional[str]
    path: str          # YAML path, e.g. ``dynamics.x1``; "" for the whole file
    line: Optional[int]
    message: str

    def __str__(self) -> str:
        where = self.file or "<plant>"
        if self.line is not None:
            where += f":{self.line}"
        key = f" {self.path}" if self.path else ""
        line = f" (line {self.line})" if self.line is not None and self.path else ""
        return f"{where}:{key}{line}: {self.message}" if key else f"{where}: {self.message}"


class LyapgenError(Exception):
    """Base class of every error caused by bad input (exit status 2)."""

    exit_status = 2


class PlantError(LyapgenError, ValueError):
    """A plant file that cannot be used: syntax, schema, symbols or structure.

    Carries one or more :class:`Problem` records; ``str()`` prints one line each.
    """

    def __init__(self, problems: Iterable[Problem] | Problem | str, *, file=None, path="",
                 line=None):
        if isinstance(problems, str):
            problems = [Problem(file, path, line, problems)]
        elif isinstance(problems, Problem):
            problems = [problems]
        self.problems = tuple(problems)
        super().__init__("\n".join(str(p) for p in self.problems))


class DesignError(PlantError):
    """The plant does not have the structure the chosen method needs."""


class OutputError(LyapgenError):
    """An output path the command cannot write: a missing or unwritable directory, a file
    name that is a directory, an unknown figure format (exit status 2, checked before any
    long work)."""


class InternalError(RuntimeError):
    """A state lyapgen's own mathematics should make impossible: a bug (exit status 3)."""


class ClaimError(Exception):
    """A verification or simulation claim failed (exit status 1)."""

    exit_status = 1
