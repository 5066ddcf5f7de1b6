"""Shared fixtures and options.

* ``example_design(name)``: the design of ``examples/<name>.yaml``, derived once per test
  session and shared; tests must not mutate it (use ``dataclasses.replace`` or a fresh
  ``design(...)`` for a test that redefines intermediates).
* ``pytest --update-golden``: the golden tests rewrite ``generated/`` instead of failing.
"""
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))


def pytest_addoption(parser):
    parser.addoption("--update-golden", action="store_true", default=False,
                     help="rewrite generated/ from the bundled examples instead of comparing")


@pytest.fixture(scope="session")
def update_golden(request) -> bool:
    return request.config.getoption("--update-golden")


@pytest.fixture(scope="session")
def example_design():
    """A function name -> Design of examples/<name>.yaml, each derived once per session
    (:func:`tests.helpers.example_design`)."""
    from tests.helpers import example_design
    return example_design
