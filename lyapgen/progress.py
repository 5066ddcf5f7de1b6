"""Progress of long computations, for whoever listens (the CLI prints it on stderr).

The recursive designs call :func:`step` at every step of the recursion and the proof
calls :func:`phase` before each of its arguments; with no listener (the Python API, the
tests) both do nothing. The CLI's listener prints a line only once a command has run
for a few seconds, so a fast run prints nothing.
"""
from __future__ import annotations

from contextlib import contextmanager

_listener = None


def phase(text: str) -> None:
    """Tell the listener, if any, that ``text`` is under way."""
    if _listener is not None:
        _listener(text)


def step(k: int, n: int, what: str = "deriving") -> None:
    """Step ``k`` of ``n`` (1-based) of a recursive design is under way."""
    if _listener is not None:
        _listener(f"{what} step {k}/{n}")


@contextmanager
def labelled(label: str):
    """Within the block, every message reads ``label: <message>`` (a first derivation that
    only measures something, so its steps are not taken for the design's own)."""
    old = _listener
    if old is None:
        yield
        return

    def relabel(text: str) -> None:
        old(f"{label}: {text}")

    with listening(relabel):
        yield


@contextmanager
def listening(listener):
    """Send :func:`phase` and :func:`step` to ``listener(text)`` within the block."""
    global _listener
    old, _listener = _listener, listener
    try:
        yield
    finally:
        _listener = old
