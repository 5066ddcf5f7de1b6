"""``lyapgen design`` on a bad file nominal law with two inputs (example redesign_nominal2):
exit 2, one line naming the file, the line and the key, no file written."""
from __future__ import annotations

from pathlib import Path

import pytest

from tests.helpers import assert_design_refused

ROOT = Path(__file__).resolve().parents[2]
GOOD = (ROOT / "examples" / "redesign_nominal2.yaml").read_text()
SECOND = "      - 0.2*sin(py) - py - vy\n"


@pytest.mark.parametrize("text, key, fragment, at", [
    (GOOD.replace(SECOND, ""), "design.nominal.control", "one u0_j(x) per input (2), got a "
     "list of 1", "control:"),
    (GOOD.replace(SECOND, "      - -0.2*sin(py) + py + vy\n"), "design.nominal",
     "does not make V0 decrease", "nominal:"),
    (GOOD.replace("lyapunov: 1.5*px**2", "lyapunov: -1.5*px**2"), "design.nominal.lyapunov",
     "not positive definite", "lyapunov:"),
], ids=["count", "increasing", "indefinite"])
def test_bad_nominal_exit_2(tmp_path, text, key, fragment, at):
    assert text != GOOD
    assert_design_refused(tmp_path, text, key, fragment, at)
